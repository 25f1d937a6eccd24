# Outcome of one gait planner tick (published every tick).
uint8 OK=0
uint8 INACCURATE=1                  # solved, to reduced accuracy
uint8 FALLBACK=2                    # QP failed: the shifted previous plan was used
uint8 STOPPED=3                     # cannot continue safely: coming to rest
uint8 NO_STATE=4                    # no fresh state estimate: holding, not planning
uint8 FALLEN=5                      # the robot has fallen (torso tilt): not planning until ~/reset
uint8 STANDING_UP=6                 # planned standing: whole_body is not standing the robot yet (walk/ready)
std_msgs/Header header
uint8 status
float64 solve_time                  # [s] solver only
float64 tick_time                   # [s] whole planner tick: read inputs, build, solve, publish
int32 iterations
float64 cost                        # NaN: not computed (no plan this tick)
float64 stability_residual          # [m] |lhs - rhs| of the stability constraint; NaN: not computed
string message
float64 com_divergence              # [m] measured CoM from the planned one (bias removed); NaN: not computed
float64 support_divergence          # [m] measured support foot from the planned one at the last re-anchoring; NaN: not computed
