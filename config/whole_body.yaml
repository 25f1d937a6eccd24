# ros__parameters of the whole_body node (ismpc_ros/nodes/whole_body.py).
# `ros2 param describe /whole_body <name>` shows each parameter's range and unit. The controller.*
# parameters are ismpc_core.wholebody.WholeBodyConfig's fields (read-only: restart to change);
# controller.max_reference_age is replaced by the node's max_reference_age.
/**/whole_body:  # any namespace (rcl wildcard), so namespace:=NS keeps these values
  ros__parameters:
    joint_input: joint_states     # or sensors/joint_positions (LoLA order, no stamp)
    max_reference_age: 0.05       # [s] older walk/com_ref or walk/footsteps: hold the posture
    reference_lead: 0.01          # [s] walk/com_ref holds the CoM for stamp + this (planner delta)
    stiffness: 1.0                # walking stiffness
    initial_stiffness: 0.0        # ramp start if sensors/joint_stiffnesses never arrived
    stiffness_timeout: 0.1        # [s] wait for sensors/joint_stiffnesses after the first
                                  # joint state before ramping from initial_stiffness
    ramp_duration: 1.0            # [s] a full 0 -> 1 stiffness ramp on activation, posture
                                  # held (a smaller change: proportionally shorter)
    height_settle_duration: 1.0   # [s] CoM height: measured -> planner's, after the ramp
    autostart: true               # activate as soon as the robot is measured
    urdf: ''                      # empty: the suite's NAO model (ismpc_sim_bridge.model)
    controller:
      control_period: 0.012       # [s] LoLA cycle: one step per joint state
      swing_apex_height: 0.015    # [m] (0.03 m makes the PyBullet NAO fall, see pybullet_walk)
      convergence_gain: 0.5       # fraction of the task error corrected per cycle
      posture_gain: 0.05
      joint_velocity_scale: 0.8   # fraction of the velocity limits the IK may use
      tracking_tolerance: 0.02    # [m] larger CoM/sole errors are reported
      tilt_compensation_gain: 0.75  # torso reference leans with the IMU roll/pitch (0 = off)
      # a push can leave the robot rocking on its sole edges (torso roll +-0.11 rad, the walk
      # slowed to 0.045 m/s): the stance ankle rolls += damping x the gyro's roll rate, scaled
      # in as the rate's rms over the window rises from onset to full, so that a fast walk's
      # roll on flat soles (rms <= 0.4 rad/s) is left alone (the rocking: 0.96). 24 of 24
      # pushes back within 3 s, every speed limit walkable (docs/push-recovery.md)
      ankle_roll_damping: 0.08        # [s] 0 = off
      ankle_roll_damping_onset: 0.45  # [rad/s]
      ankle_roll_damping_full: 0.65   # [rad/s]
      ankle_roll_damping_window: 0.5  # [s]
