"""What a message and a callback cost under rclpy: rosidl classes against the CDR transport,
SingleThreadedExecutor against EventsExecutor.

    python benchmarks/ros_transport.py [--count 3000]

Needs the pip route's ROS build (`pip install -e '.[ros]' && ismpc ros-build`). Prints CPU
microseconds per operation (process time, one run; quote them as ratios), with the load
average:

- building a 13-pose nav_msgs/Path (what walk/com_prediction carries) with rosidl's class and
  with the runtime's (`ismpc_ros.wire.msgs`' rosbags backend), and publishing it (no subscriber);
- the CPU per timer callback of an otherwise idle node spun by each executor;
- what the per-node CPU accounts (`ros_adapter.CpuAccounts`, always on in node processes)
  add to a callback: a wrapped empty callable against the bare one, and the EventsExecutor's
  timer callback with the wrapper.
"""

import argparse
import os
from pathlib import Path
import sys
import time

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this tree, not an installed copy


def per_call(function, count: int) -> float:
    """[us] CPU time per call of function()."""
    start = time.process_time()
    for _ in range(count):
        function()
    return (time.process_time() - start) / count * 1e6


def executor_cost(rclpy, make, seconds: float = 2.0, wrap=None) -> tuple[int, float]:
    """(callbacks, [us] CPU per callback) of a 0.5 ms timer on an idle node (its callback
    given to `wrap` first, if any)."""
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('bench_executor', context=context)
    executor = make(context)
    executor.add_node(node)
    count = [0]
    callback = lambda: count.__setitem__(0, count[0] + 1)  # noqa: E731
    node.create_timer(0.0005, callback if wrap is None else wrap(callback))
    cpu, wall = time.process_time(), time.perf_counter()
    while time.perf_counter() - wall < seconds:
        executor.spin_once(timeout_sec=0.05)
    cpu = time.process_time() - cpu
    node.destroy_node()
    rclpy.try_shutdown(context=context)
    return count[0], cpu / max(count[0], 1) * 1e6


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--count', type=int, default=3000)
    args = parser.parse_args()
    from ismpc_ros.wire import ros_env
    if not ros_env.activate():
        print("the suite's ROS messages are not built: run `ismpc ros-build`", file=sys.stderr)
        return 2
    import numpy as np
    import rclpy

    from ismpc_ros.wire import conversions, msgs
    print(f'load average before: {os.getloadavg()}')
    times, xy = np.arange(13) * 0.01, np.zeros((13, 2))
    rclpy.init()
    node = rclpy.create_node('bench_transport')
    publisher = node.create_publisher(msgs.rclpy_class('nav_msgs/msg/Path'), 'bench_path', 10)
    msgs.select_backend('rclpy')
    rosidl_path = conversions.path_msg(0.5, 'odom', times, xy)
    build_rosidl = per_call(lambda: conversions.path_msg(0.5, 'odom', times, xy), args.count)
    publish_rosidl = per_call(lambda: publisher.publish(rosidl_path), args.count)
    msgs.select_backend('rosbags')
    ours = conversions.path_msg(0.5, 'odom', times, xy)
    write = msgs.serializer('nav_msgs/msg/Path')
    build_ours = per_call(lambda: conversions.path_msg(0.5, 'odom', times, xy), args.count)
    publish_ours = per_call(lambda: publisher.publish(bytes(write(ours))), args.count)
    node.destroy_node()
    rclpy.try_shutdown()
    print(f'13-pose Path, rosidl class:   build {build_rosidl:6.1f} us, publish '
          f'{publish_rosidl:6.1f} us')
    print(f'13-pose Path, CDR transport:  build {build_ours:6.1f} us, serialize + publish '
          f'{publish_ours:6.1f} us')
    from ismpc_ros.ros.adapter import CpuAccounts
    accounts = CpuAccounts()
    bare = per_call(lambda: None, args.count * 100)
    timed = accounts.wrap('bench', lambda: None)
    wrapped = per_call(timed, args.count * 100)
    print(f'an empty callable: {bare:.2f} us bare, {wrapped:.2f} us timed by CpuAccounts '
          f'(+{wrapped - bare:.2f} us a callback)')
    from rclpy.executors import SingleThreadedExecutor
    single = executor_cost(rclpy, lambda c: SingleThreadedExecutor(context=c))
    print(f'SingleThreadedExecutor: {single[0]} timer callbacks, {single[1]:6.1f} us CPU each')
    try:
        from rclpy.experimental import EventsExecutor
    except ImportError:
        print('EventsExecutor: not in this rclpy')
    else:
        events = executor_cost(rclpy, lambda c: EventsExecutor(context=c))
        print(f'EventsExecutor:         {events[0]} timer callbacks, {events[1]:6.1f} us CPU '
              'each')
        accounted = executor_cost(rclpy, lambda c: EventsExecutor(context=c),
                                  wrap=lambda f: accounts.wrap('bench', f))
        print(f'EventsExecutor, CPU accounts: {accounted[0]} timer callbacks, '
              f'{accounted[1]:6.1f} us CPU each')
    print(f'load average after: {os.getloadavg()}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
