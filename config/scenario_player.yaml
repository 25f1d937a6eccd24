# ros__parameters of the scenario_player node (plays a scenario's cmd_vel and sim/push).
/**/scenario_player:  # any namespace (rcl wildcard), so namespace:=NS keeps these values
  ros__parameters:
    scenario: ''               # path of a config/scenarios/*.yaml file (required)
    command_rate: 20.0         # [Hz] cmd_vel rate
    push_check_period: 0.01    # [s]
