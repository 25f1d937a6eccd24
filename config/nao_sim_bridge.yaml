# ros__parameters of the nao_sim_bridge node (the PyBullet NAO behind nao_lola_client's topics).
# `ros2 param describe /nao_sim_bridge <name>` shows each parameter's range and unit. The sim.*
# parameters are ismpc_sim_bridge.physics.NaoSimConfig's fields (read-only: restart to change).
# In ROS (sim.launch.py) the bridge is the clock: publish_clock true, use_sim_time false.
/**/nao_sim_bridge:  # any namespace (rcl wildcard)
  ros__parameters:
    gui: false                 # true: a PyBullet window; default headless (DIRECT)
    seed: 0                    # sensor noise
    publish_clock: false       # ROS: true (keep sim time, publish /clock, wall-clock pacing)
    real_time_factor: 1.0      # with publish_clock: sim seconds per wall second aimed at
    initial_x: 0.0             # [m] torso in odom after a reset
    initial_y: 0.0             # [m]
    initial_yaw: 0.0           # [rad]
    frame_id: odom
    base_frame_id: base_link
    imu_frame_id: ImuTorsoAccelerometer_frame
    publish_ground_truth: true # sim/ground_truth/{odom,com,cop,feet}
    startup: standing          # standing, or limp as nao_lola_client starts the robot (stiffness
                               # 0 until a command; held upright until the legs are stiff)
    accelerometer: sim         # sim (+9.81 on z upright, imu with orientation) or lola (LoLA's
                               # raw sign, -9.81 upright, imu without orientation: the driver's)
                               # (a scenario's bridge: section sets both)
    physics_process: true      # physics in a child process, in parallel (same samples)
    messages_in_physics_process: false  # true: the cycle's message bytes made in that
                               # child (more CPU in all; see docs/parameters.md)
    sim:
      physics_dt: 0.002        # [s] fixed physics step (<= 2 ms)
      lola_cycle: 0.012        # [s] LoLA cycle: the node's timer period (83.3 Hz)
      solver_iterations: 30       # PyBullet solver iterations per step (see NaoSimConfig)
      initial_stiffness: 1.0   # stiffness of every joint after a reset, in [0, 1]
      servo_time_constant: 0.02  # [s] position servos (an assumption, see NaoSimConfig)
      servo_dead_band: 0.0015    # [rad] leg servos (an assumption)
      gear_efficiency: 0.7       # leg gearboxes (an assumption): the DC motor line
      foot_friction: 0.7         # feet on the ground (NAO soles on carpet)
      joint_position_noise: 0.0002  # [rad] std
      accelerometer_noise: 0.02     # [m/s^2] std
      gyroscope_noise: 0.002        # [rad/s] std
      gyroscope_bias: [0.0, 0.0, 0.0]  # [rad/s] constant offset (the state estimator measures
                                       # it while the robot stands still)
      angle_noise: 0.001            # [rad] std
      fsr_noise: 0.005              # [kg] std
