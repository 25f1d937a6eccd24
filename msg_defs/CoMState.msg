# Centre-of-mass state in the header's frame (odom unless stated otherwise).
std_msgs/Header header
geometry_msgs/Point position        # [m]
geometry_msgs/Vector3 velocity      # [m/s]
geometry_msgs/Vector3 acceleration  # [m/s^2]
