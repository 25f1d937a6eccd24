# The current support and the planned footsteps, with timing.
int32 LEFT_STANCE=0                 # same constants as biped_interfaces/Phase
int32 RIGHT_STANCE=1
int32 DOUBLE_STANCE=2
std_msgs/Header header
int32 phase
Footstep[] steps                    # the current support foot (or feet) first, then planned steps in order
