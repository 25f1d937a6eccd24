# sim.launch.py's node set (plant:=pybullet) for the standalone runtime:
# `ismpc run-graph launch/nao_sim.graph.yaml` (the runtime's clock replaces the bridge's /clock;
# add a scenario_player, or use `ismpc walk`, to drive cmd_vel).
duration: 5.0
namespace: ''
nodes:
  - executable: nao_sim_bridge
    parameter_files: [../config/nao_sim_bridge.yaml]
  - executable: state_estimator
    parameter_files: [../config/state_estimator.yaml]
  - executable: gait_planner
    parameter_files: [../config/gait_planner.yaml]
  - executable: whole_body
    parameter_files: [../config/whole_body.yaml]
  - executable: walk_visualizer
    parameter_files: [../config/walk_visualizer.yaml]
  - executable: robot_state
    parameter_files: [../config/robot_state.yaml]
