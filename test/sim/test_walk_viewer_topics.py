"""The bag of `ismpc walk` opens in Foxglove or RViz as it is: markers, every link on /tf, the
robot description (a short PyBullet walk with a push)."""

import math

import numpy as np
import pytest
from rosbags.highlevel import AnyReader
import yaml

from ismpc_core.scenario import Command, Push, Scenario
from ismpc_core.types import VelocityReference
from ismpc_ros.nodes.markers import is_finite_marker
from ismpc_ros.nodes.urdf_tree import UrdfTree
from ismpc_ros.runs.standalone import run_walk
from ismpc_ros.wire import msgs
from ismpc_ros.wire.conversions import time_from_msg
from ismpc_sim_bridge.model import urdf_path

PUSH_T, PUSH_DURATION = 2.0, 0.1  # [s]


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    out = tmp_path_factory.mktemp('viewer_walk')
    scenario = Scenario(duration=3.0, commands=(
        Command(0.0, VelocityReference(0.0, 0.0, 0.0)),
        Command(0.5, VelocityReference(0.08, 0.0, 0.0))),
        pushes=(Push(PUSH_T, (0.0, 8.0, 0.0), PUSH_DURATION, ''),), name='viewer')
    summary = run_walk(scenario, out, plant='pybullet', plots=False)
    assert not summary['fell']
    messages = {}
    with AnyReader([out / 'bag'], default_typestore=msgs.typestore()) as reader:
        for connection, stamp, raw in reader.messages():
            if connection.topic in ('/walk/markers', '/tf', '/robot_description',
                                    '/sim/ground_truth/feet'):
                messages.setdefault(connection.topic, []).append(
                    (stamp * 1e-9, reader.deserialize(raw, connection.msgtype)))
    metadata = yaml.safe_load((out / 'bag' / 'metadata.yaml').read_text(encoding='utf-8'))
    return messages, metadata, out


def test_the_bag_holds_the_robot_description_offered_transient_local(bag):
    messages, metadata, _ = bag
    with open(urdf_path(), encoding='utf-8') as f:
        assert [m.data for _, m in messages['/robot_description']] == [f.read()]
    topics = {t['topic_metadata']['name']: t['topic_metadata']
              for t in metadata['rosbag2_bagfile_information']['topics_with_message_count']}
    qos = topics['/robot_description']['offered_qos_profiles']
    assert 'transient_local' in str(qos).lower()


def test_the_bag_holds_every_link_frame_on_tf_hanging_from_odom(bag):
    messages, _, _ = bag
    with open(urdf_path(), encoding='utf-8') as f:
        links = set(UrdfTree.from_text(f.read()).links)
    parents = {}
    for _, message in messages['/tf']:
        for t in message.transforms:
            parents[t.child_frame_id] = t.header.frame_id
    assert links <= set(parents) | {'odom'}
    assert parents['base_link'] == 'odom'
    for link in links:           # every link reaches odom, without loops
        frame, hops = link, 0
        while frame != 'odom':
            frame, hops = parents[frame], hops + 1
            assert hops < 50, link


def _latest_transforms(messages, until: float) -> dict:
    latest = {}
    for t, message in messages['/tf']:
        if t > until:
            break
        for tr in message.transforms:
            latest[tr.child_frame_id] = tr
    return latest


def _matrix(tr) -> np.ndarray:
    q, v = tr.transform.rotation, tr.transform.translation
    x, y, z, w = q.x, q.y, q.z, q.w
    m = np.eye(4)
    m[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                 [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                 [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
    m[:3, 3] = [v.x, v.y, v.z]
    return m


def test_the_soles_on_tf_are_where_the_simulator_has_them(bag):
    messages, _, _ = bag
    for t_true, feet in messages['/sim/ground_truth/feet'][::40]:
        latest = _latest_transforms(messages, t_true)
        if 'l_sole' not in latest:
            continue
        for pose, sole in zip(feet.poses[:2], ('l_sole', 'r_sole')):
            frame, transform = sole, np.eye(4)
            while frame != 'odom':
                transform = _matrix(latest[frame]) @ transform
                frame = latest[frame].header.frame_id
            # the estimate's odom -> base_link and a joint state up to 1/30 s old
            assert np.linalg.norm(transform[:3, 3] - [pose.position.x, pose.position.y,
                                                      pose.position.z]) < 0.02, (t_true, sole)


def test_the_markers_come_at_15_hz_finite_with_the_push_while_it_acts(bag):
    messages, _, _ = bag
    arrays = messages['/walk/markers']
    stamps = np.array([t for t, _ in arrays])
    assert np.median(np.diff(stamps)) == pytest.approx(1 / 15, rel=0.02)
    namespaces = set()
    for t, array in arrays:
        assert all(is_finite_marker(m) for m in array.markers)
        shown = {m.ns for m in array.markers}
        namespaces |= shown
        assert ('push' in shown) == (PUSH_T - 1e-6 <= time_from_msg(
            array.markers[0].header.stamp) < PUSH_T + 0.2), t   # push_min_display 0.2 s
    assert {'footsteps', 'footstep_numbers', 'support_polygon', 'zmp_prediction',
            'com_prediction', 'zmp_ref', 'com_ref', 'push'} <= namespaces
    numbers = [int(m.text) for _, a in arrays for m in a.markers if m.ns == 'footstep_numbers']
    assert max(numbers) >= 6 and not math.isnan(max(numbers))   # 2.5 s of 0.3 s steps


def test_the_run_plots_show_the_push_and_the_actual_soles(bag):
    from ismpc_ros.bags.reading import read_run
    from ismpc_ros.plots.walk import plot_run, run_trace
    _, _, out = bag
    run = read_run(out / 'bag')
    trace = run_trace(run, 'viewer (pybullet plant)')
    assert [p[0] for p in trace.pushes] == [pytest.approx(PUSH_T)]
    assert len(trace.actual) >= 6 and len(trace.footsteps) >= 6
    assert trace.title.startswith('viewer (pybullet plant) - 3.0 s')
    for path in plot_run(run, out / 'plots', 'viewer'):
        assert path.stat().st_size > 20_000


def test_every_topic_the_viewer_configurations_use_is_in_the_bag(bag):
    import json
    from pathlib import Path
    repo = Path(__file__).resolve().parents[2]
    _, metadata, _ = bag
    recorded = {t['topic_metadata']['name']
                for t in metadata['rosbag2_bagfile_information']['topics_with_message_count']}
    layout = json.loads((repo / 'config' / 'ismpc.foxglove.json').read_text())
    used = set()
    for panel in layout['configById'].values():
        used |= {p['value'].split('.')[0] for p in panel.get('paths', [])}
        used |= {t for t, c in panel.get('topics', {}).items() if c.get('visible')}
        used |= {layer['topic'] for layer in panel.get('layers', {}).values() if 'topic' in layer}
    rviz = yaml.safe_load((repo / 'config' / 'ismpc.rviz').read_text())

    def topics(node):
        if isinstance(node, dict):
            for key, value in node.items():
                if key in ('Topic', 'Description Topic') and isinstance(value, dict):
                    yield value['Value']
                else:
                    yield from topics(value)
        elif isinstance(node, list):
            for item in node:
                yield from topics(item)
    used |= set(topics(rviz))
    assert {'/walk/markers', '/robot_description'} <= used
    assert used <= recorded, used - recorded
