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
    wait_for_ready: true       # walk on cmd_vel only once whole_body stands the robot up
                               # (walk/ready); until then plan standing, status STANDING_UP
    planner:
      sampling_period: 0.01    # [s] the node's timer period
      com_height: 0.25         # [m] the PyBullet NAO: 0.26-0.28 m saturates knee and hip
                               # roll torques (benchmarks/pybullet_walk.py); the paper: 0.26
      # The paper's timing (0.3 s steps, 0.1 s double support) falls at 0.2 m/s (ankle pitch
      # torque); 0.05 s double support walks it with the CoP in support 94.4 % of the time,
      # 0.25 s steps 98.8 % (benchmarks/robot_limits.py)
      step_duration: 0.25      # [s]
      double_support_duration: 0.05  # [s]
      horizon_duration: 0.5    # [s] T_h = 2 T_step, S = 2 footsteps (as the paper)
      velocity_average_samples: 50  # nu of cost (15): one gait period
      # OSQP stops the nominal QP after 200 iterations (default 4000): the worst tick of a
      # 60 s walk needed 575 (3.4 ms here, ~14 ms on the robot's Atom), the p99 175. A stop
      # leaves a nearly feasible iterate (primal residual <= 1 mm: used, status INACCURATE)
      # or goes down the ladder: the recovery QP (osqp_recovery_max_iter stays 4000: after a
      # push a stop there was a fall on the LIP), then the shifted previous plan. 37 of a
      # 60 s walk's 5999 ticks stop at 200 (benchmarks/worst_tick.py, docs/performance.md;
      # the bounds: test/core/test_iteration_cap.py)
      osqp_max_iter: 200
      tail: periodic           # periodic (the paper), anticipative or truncated
      # the NAO's sole (ismpc_sim_bridge/model/table.py): 160 x 88.8 mm, its centre 30 mm
      # ahead of and 5.62 mm outward of the ankle; standing with the ankles under the hips
      # (100 mm apart), the sole centres are 111.2 mm apart
      foot_separation: 0.111   # [m] nominal lateral distance of the sole centres
      sole_length: 0.16        # [m] for the recovery plans
      sole_width: 0.0888       # [m]
      # the command limits (cmd_vel saturates here), each walkable for 10 s alone and at 80 %
      # combined (benchmarks/robot_limits.py; scenarios in config/scenarios/limits/)
      max_forward_velocity: 0.2    # [m/s]
      max_backward_velocity: 0.15  # [m/s]
      max_lateral_velocity: 0.1    # [m/s]
      max_yaw_rate: 0.6            # [rad/s]
      step_length_forward: 0.08    # [m] 0.06 m per step at 0.2 m/s, room for a push
      step_length_backward: 0.06   # [m] 0.045 m per step at 0.15 m/s
      # A stop from 0.15 m/s and more: the closing step beside the other foot is infeasible
      # (the CoM's momentum does not fit over that stance) and the stop is put off by one
      # step. stop_stagger > 0 lets it land up to that far ahead or behind first: with 0.06 a
      # silent teleop at 0.15-0.2 m/s stands 0.69 s after the last cmd_vel instead of 0.94.
      # Only the urgent stops do (stagger_stops: the cmd_vel timeout, a lost estimate): for a
      # zero command the stop of the 0.2 m/s limit walk then saturates the ankle pitch (CoP in
      # support 94.8 % instead of 99.5 %; docs/commands-and-recovery.md)
      stop_stagger: 0.06           # [m]
      stagger_stops: urgent
      # State feedback from walk/com_state (the estimator), as a disturbance: the measured CoM
      # against the CoM the planner sent feedback_delay earlier (the kinematic whole-body
      # controller's tracking lag, measured 0.04 s), minus its slow mean (estimator drift),
      # beyond a dead band (the tracking noise, 2.3 mm at most), times the gain. The QP plans
      # from its own state plus that deviation; the reference it sends is the plan minus the
      # deviation, so the controller does not chase a tilt it cannot undo. The velocity is not
      # fed back: the estimate's velocity error after a push (0.3 m/s) made the gait
      # oscillate (see ismpc_core/feedback.py, StateFeedback.state, and docs/robot-results.md). The divergent
      # component fed back instead (state_feedback_dcm, feedback_deadband_dcm; 0 here) and a
      # position gain of 0.6, freeze_time 0.02 or feedback_delay 0.02 gave no clearly larger
      # push margin (docs/push-recovery.md; the feedback off is as large or larger everywhere).
      feedback_mode: disturbance
      state_feedback_position: 0.3
      state_feedback_velocity: 0.0
      feedback_delay: 0.04               # [s]
      feedback_deadband_position: 0.003  # [m]
      feedback_bias_time_constant: 1.0   # [s]
      # Re-planning from the measured state beyond a divergence (replan_divergence) and
      # re-anchoring the support on the estimator's measured feet (anchor_distance) are both
      # off here: with them on, benchmarks/stalls.py measured more falls and deadlocks, not
      # fewer (docs/stalls.md): the estimator's feet are in its own drifting odom, and after
      # a stall of whole_body the plan re-anchored 47 mm away and the swing foot jumped.
      replan_divergence: 0.0             # [m] 0 = never
      anchor_distance: 0.0               # [m] 0 = never
      # the heading of the estimator's odom (its gyro-integrated yaw) against the commanded
      # one, averaged over a gait cycle (the torso's yaw sways with every step): a push that
      # turns the robot on its sole is turned back at wz_ref + gain x error (saturated at
      # max_yaw_rate); 1.5/s brings a diagonal 18 N push's 0.3 rad back within 2 s, without
      # overshoot (config/scenarios/diagonal_push.yaml; 1/s: 2.5 s; 2/s overshoots)
      heading_feedback_gain: 1.5         # [1/s] yaw rate per radian of heading error
      # Step timing adaptation (ismpc_core/timing.py: when a push makes the nominal QP
      # infeasible, the current step's single support anywhere in [0.15, 0.4] s, the smallest
      # change that solves) is off here: on the robot the QP stays feasible until the robot
      # falls (the disturbance feedback passes 0.3 of the deviation beyond its dead band, 0.04 s
      # late), so it never acted and the push margins of single support were the same with it
      # (away / toward the swing foot, forward: 20.2 / 20.2 / 18.0 N either way) and the
      # unpushed walks identical (docs/push-recovery.md#step-timing-adaptation). With the
      # position fed back in full it does act, and the push toward the swing foot falls sooner
      # (15.8 N instead of 20.2: long stances, fast short swings). On the LIP, which feeds the
      # full state back, it widens the single-support margins by 2.5-6.3 N.
      step_timing_adaptation: false
