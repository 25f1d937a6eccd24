"""The suite's nodes: thin shells over core code that run under rclpy and the runtime alike.

Each module defines a class taking a node handle (`rclpy.node.Node` or
`ismpc_ros.runtime.Node`) and a `main()` for `ros2 run ismpc <module>`.
"""

QOS_DEPTH = 10  # reliable, keep-last 10, volatile: INTERFACE.md's default for the suite's topics

