# sim.launch.py's node set for the standalone runtime: `ismpc run-graph launch/lip_sim.graph.yaml`
# (the runtime's clock replaces the plant's /clock; add a scenario_player to drive cmd_vel).
duration: 5.0
namespace: ''
nodes:
  - executable: lip_plant
    parameter_files: [../config/lip_plant.yaml]
  - executable: gait_planner
    parameter_files: [../config/gait_planner.yaml]
