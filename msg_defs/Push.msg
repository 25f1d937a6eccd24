# An external force applied to a link for a duration (simulation only).
std_msgs/Header header
string link                         # empty = torso
geometry_msgs/Vector3 force         # [N], in odom
float64 duration                    # [s]
