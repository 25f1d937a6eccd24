# ros__parameters of the state_estimator node (walk/com_state, odom and TF odom -> base_link from
# joint_states, imu and sensors/fsr only). The estimator.* parameters are
# ismpc_core.estimation.EstimatorConfig's fields (read-only: restart to change).
/**/state_estimator:  # any namespace (rcl wildcard)
  ros__parameters:
    use_ground_truth: false    # DEBUGGING ONLY: republish sim/ground_truth/{com,odom}
    frame_id: odom
    base_frame_id: base_link
    publish_tf: true           # TF odom -> base_link on /tf
    input_timeout: 0.05        # [s] older imu / sensors/fsr samples: hold the estimate
    urdf: ''                   # empty: the NAO model of ismpc_sim_bridge.model
    driver_timeout: 3.0        # [s] no joint_states / imu by then: an error naming nao_lola >= 1.2.0
    estimator:
      accelerometer: auto      # auto (found standing still: +g or -g on the torso's z), sim
                               # (specific force, the simulated bridge's default) or lola
                               # (LoLA's raw sign, what nao_lola_client forwards)
      max_tilt: 0.6            # [rad] |roll| or |pitch| beyond: the estimate is not valid
      min_com_height: 0.15     # [m] CoM above the ground below this: not valid
      max_com_height: 0.0      # [m] above this: not valid (0: the model's straight legs + 2 cm)
      max_gravity_deviation: 2.0  # [m/s^2] low-passed |a| this far from g: not valid
      yaw_source: gyro         # gyro (integrated: sees a sole turning under a push, which
                               # gait_planner.yaml's heading_feedback_gain turns back) or
                               # kinematics (the support sole keeps its yaw: blind to slip)
      gyro_bias_time_constant: 1.0  # [s] the gyro bias, measured while standing still
      gyro_still_time: 0.3          # [s] both feet in contact this long = standing
      gyro_still_rate: 0.03         # [rad/s] an axis faster than this is moving
      velocity_model: lip      # lip (CoM filter with the FSR CoP as input) or constant_velocity
      use_angle: true          # roll/pitch from the imu orientation when it is given
      contact_load: 0.3        # [kg] FSR load of a foot in contact
      switch_fraction: 0.6     # fraction of the total load that takes over support
      com_measurement_std: 0.001      # [m]
      com_acceleration_density: 1.0   # [m^2/s^3]
      # The torso's tilt: kinematics (support sole flat + the low-passed IMU offset, 0.03 s:
      # a sole rolling over its edge under a push shows in the CoM estimate within ~30 ms) or
      # gyro (the gyro's rates pulled toward the IMU angle). tilt_fusion gyro with 0.1 s,
      # pivot_on_cop (the support sole turns about its FSR centre of pressure) and the offset
      # carried over at a support switch take the DCM error after pushes from 14.5-51 mm rms
      # to 3.7-11.8 (python benchmarks/dcm_estimate.py), but with the planner's feedback tuned
      # on the old estimate 4 of that benchmark's 12 pushes then fall and the push margins
      # move both ways (docs/push-recovery.md#the-estimate-after-a-push): not on the robot yet
      tilt_fusion: kinematics
      tilt_fusion_time_constant: 0.03 # [s]
      pivot_on_cop: false
      rebase_tilt_offset: false
      initial_torso_xy: [0.0, 0.0]    # [m] torso in odom at the first sample
      initial_yaw: 0.0                # [rad]
