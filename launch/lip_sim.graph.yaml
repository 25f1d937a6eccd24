# sim.launch.py's node set for the standalone runtime: `ismpc run-graph launch/lip_sim.graph.yaml`
# (the runtime's clock replaces the plant's /clock; add a scenario_player to drive cmd_vel).
# The planner runs with the LIP plant's own parameters (gait_planner_lip.yaml: state feedback
# 1, com_height 0.26, the paper's loop), not the robot's. The lip_plant's com_height,
# reference_period and integration_period are taken from that file (ismpc_ros.suite.graph applies
# ismpc_ros.suite.config.lip_plant_overrides to a lip_plant beside a gait_planner): 0.26 m, 0.01 s.
duration: 5.0
namespace: ''
nodes:
  - executable: lip_plant
    parameter_files: [../config/lip_plant.yaml]
  - executable: gait_planner
    parameter_files: [../config/gait_planner_lip.yaml]
  - executable: walk_visualizer
    parameter_files: [../config/walk_visualizer.yaml]
