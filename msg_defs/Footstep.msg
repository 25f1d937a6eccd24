# One foot placement with its timing.
uint8 LEFT=0
uint8 RIGHT=1
uint8 side
geometry_msgs/Pose pose             # sole frame: centre of the sole, on the ground
builtin_interfaces/Time touchdown   # when this foot lands here
builtin_interfaces/Time liftoff     # when it leaves again
