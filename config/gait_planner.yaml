# ros__parameters of the gait_planner node (sim.launch.py, robot.launch.py, ismpc run-graph).
# `ros2 param describe /gait_planner <name>` shows each parameter's range and unit. The planner.*
# parameters are ismpc_core.planner.GaitPlannerConfig's fields (read-only: restart to change).
# This is the robot's file; the LIP plant (plant:=lip) has its own, gait_planner_lip.yaml
# (state feedback 1 and com_height 0.26: the paper's loop on the LIP).
/**/gait_planner:  # any namespace (rcl wildcard), so namespace:=NS keeps these values
  ros__parameters:
    frame_id: odom
    state_timeout: 0.05        # [s] an older walk/com_state is stale: hold, do not plan
    prediction_stride: 5       # publish every n-th predicted sample (and the last) on
                               # walk/*_prediction: 1 = all, 5 = every 50 ms
    planner:
      sampling_period: 0.01    # [s] the node's timer period
      com_height: 0.25         # [m] the PyBullet NAO: 0.26-0.28 m saturates knee and hip
                               # roll torques (benchmarks/pybullet_walk.py); the paper: 0.26
      step_duration: 0.3       # [s]
      double_support_duration: 0.1  # [s]
      horizon_duration: 0.6    # [s] T_h = 2 T_step, S = 2 footsteps (the paper)
      tail: periodic           # periodic (the paper), anticipative or truncated
      # the NAO's sole (ismpc_sim_bridge/model/table.py): 160 x 88.8 mm, its centre 30 mm
      # ahead of and 5.62 mm outward of the ankle; standing with the ankles under the hips
      # (100 mm apart), the sole centres are 111.2 mm apart
      foot_separation: 0.111   # [m] nominal lateral distance of the sole centres
      sole_length: 0.16        # [m] for the recovery plans
      sole_width: 0.0888       # [m]
      # The kinematic whole-body controller follows the reference a few cycles late; fed
      # back every tick (gain 1, the paper's loop on the LIP), that lag integrates and the
      # robot walks away from its plan. 0 = the planner runs on its own LIP (the whole-body
      # and tilt compensation absorb disturbances), as in benchmarks/pybullet_walk.py.
      # (planner.delay_compensation, default true, predicts a late walk/com_state to the tick
      # time; with feedback 0 that only matters for the first state after a reset.)
      state_feedback_position: 0.0
      state_feedback_velocity: 0.0
