"""The one place that talks to rclpy: run a node class of ours as a ROS 2 process.

Node classes of `ismpc_ros.nodes` take a node handle (rclpy's `Node` here, the standalone
runtime's `Node` elsewhere) and only use the API both share. Jazzy style: `rclpy.init()`, spin
in a try, `destroy_node()` and `rclpy.try_shutdown()` in finally (Jazzy has no
`with rclpy.init():`).
"""

import sys

from ismpc_core.errors import IsmpcError


def run_node(node_class, node_name: str, args=None) -> int:
    """Create an rclpy node named `node_name`, wrap it in `node_class`, spin until shutdown.

    Args:
        node_class: callable `node_class(node)` building the node's logic on an rclpy node.
        node_name: default node name (`--ros-args -r __node:=...` renames it).
        args: command-line arguments (default `sys.argv`), `--ros-args` included.

    Returns:
        The process exit code: 0 on a normal shutdown, 1 when the node refused to start
        (e.g. a parameter out of range; the reason is logged as FATAL).
    """
    import rclpy
    from rclpy.executors import ExternalShutdownException

    rclpy.init(args=sys.argv if args is None else args)
    node = rclpy.create_node(node_name)
    code = 0
    shell = None  # the node's logic: keeps its publishers, subscriptions and timers alive
    try:
        shell = node_class(node)
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except IsmpcError as exc:
        node.get_logger().fatal(str(exc))
        code = 1
    finally:
        if hasattr(shell, 'close'):
            shell.close()  # the bridge's physics process
        node.destroy_node()
        rclpy.try_shutdown()
    return code


def run_lifecycle_node(node_class, node_name: str, args=None) -> int:
    """Like run_node, as a managed (lifecycle) node: the node's logic is built on `configure`,
    `activate` calls its `activate()` (the whole-body node's stiffness ramp), `deactivate`
    stops its commands (LoLA keeps the last posture). With the node's `autostart` parameter
    true (the default) it configures and activates itself at startup; set it false to drive
    the transitions with `ros2 lifecycle set <node> configure|activate|deactivate`.

    Returns:
        0 on a normal shutdown, 1 when configuring failed (the reason is logged as FATAL).
    """
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn

    class _Managed(LifecycleNode):
        shell = None
        autostart = True

        def on_configure(self, state):
            if self.shell is not None:  # configured again after a cleanup: same parameters
                return TransitionCallbackReturn.SUCCESS
            try:
                self.shell = node_class(self)
            except IsmpcError as exc:
                self.get_logger().fatal(str(exc))
                return TransitionCallbackReturn.FAILURE
            # activation is the lifecycle's from here on, not the first joint state's
            self.autostart = bool(self.shell.params.autostart)
            self.shell.manual_activation()
            return TransitionCallbackReturn.SUCCESS

        def on_activate(self, state):
            self.shell.activate()
            return super().on_activate(state)

        def on_deactivate(self, state):
            self.shell.deactivate()
            return super().on_deactivate(state)

    rclpy.init(args=sys.argv if args is None else args)
    node = _Managed(node_name)
    code = 0
    try:
        # rclpy turns an exception in a transition callback into ERROR: stop on anything
        # but SUCCESS rather than activating an unconfigured node
        if node.trigger_configure() != TransitionCallbackReturn.SUCCESS:
            code = 1
        else:
            if node.autostart:
                node.trigger_activate()
            rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return code
