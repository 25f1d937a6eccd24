# robot_state: the link frames on /tf and the URDF on /robot_description
/**/robot_state:
  ros__parameters:
    urdf: ''                  # empty: the NAO model the PyBullet bridge simulates
    publish_rate: 30.0        # [Hz] link transforms from the latest joint_states
    root_frame: base_link     # child of the state estimator's odom -> base_link
