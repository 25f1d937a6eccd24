"""launch_testing: sim.launch.py brings up the planner's topics (needs an installed workspace).

Skipped without launch_testing / launch_testing_ros or without the built `ismpc` package
(`colcon build` + `source install/setup.bash`).
"""

import pytest

launch_testing = pytest.importorskip('launch_testing')
pytest.importorskip('launch_testing_ros')
ament_index = pytest.importorskip('ament_index_python.packages')

pytestmark = pytest.mark.ros


def _share():
    try:
        return ament_index.get_package_share_directory('ismpc')
    except ament_index.PackageNotFoundError:
        pytest.skip('the ismpc package is not built and sourced')


def test_sim_launch_publishes_the_planner_topics():
    import os

    from launch.launch_description_sources import PythonLaunchDescriptionSource
    from launch_testing_ros import WaitForTopics
    import rclpy

    from ismpc_ros import msgs
    import launch

    share = _share()
    description = launch.LaunchDescription([launch.actions.IncludeLaunchDescription(
        PythonLaunchDescriptionSource(os.path.join(share, 'launch', 'sim.launch.py')))])
    service = launch.LaunchService()
    service.include_launch_description(description)
    import threading
    thread = threading.Thread(target=service.run, daemon=True)
    thread.start()
    rclpy.init()
    try:
        topics = [('walk/mpc_status', msgs.get('ismpc/msg/MpcStatus')),
                  ('walk/com_ref', msgs.get('ismpc/msg/CoMState')),
                  ('walk/zmp_ref', msgs.get('geometry_msgs/msg/PointStamped')),
                  ('walk/footsteps', msgs.get('ismpc/msg/FootstepPlan'))]
        with WaitForTopics([('/' + t, c) for t, c in topics], timeout=60.0) as wait:
            assert wait.topics_received() == {'/' + t for t, _ in topics}
    finally:
        rclpy.try_shutdown()
        service.shutdown()
        thread.join(timeout=30.0)
