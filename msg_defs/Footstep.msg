# One foot placement with its timing.
uint8 LEFT=0
uint8 RIGHT=1
uint8 side
geometry_msgs/Pose pose             # sole frame: centre of the sole, on the ground
builtin_interfaces/Time touchdown   # when this foot lands here; {sec: 0, nanosec: 0}: it was
                                    # on the ground before the plan began
builtin_interfaces/Time liftoff     # when it leaves again; "never" (it does not lift off within
                                    # the plan: a standing foot) is the largest time,
                                    # {sec: 2147483647, nanosec: 999999999}
