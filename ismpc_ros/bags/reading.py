"""Reading a run's bag (standalone runtime or `ros2 bag record`) and summarising it.

Topics are found by their relative name (`walk/com_state` matches `/walk/com_state` and
`/robot/walk/com_state`), so namespaced runs work too. The summary follows
docs/outputs.md; quantities that need topics the bag lacks are None.
"""

from dataclasses import dataclass, field
import math
from pathlib import Path

import numpy as np
from rosbags.highlevel import AnyReader

from ismpc_core.errors import IsmpcError
from ismpc_core.files import check_regular_file, excerpt, load_yaml, shorten
from ismpc_core.geometry import convex_hull, polygon_violation, rectangle_corners
from ismpc_ros.wire import msgs
from ismpc_ros.wire.conversions import quaternion_to_roll, quaternion_to_yaw, time_from_msg
from ismpc_ros.wire.sole import FOOT_LENGTH, FOOT_WIDTH

FALLBACK = 2  # ismpc/MpcStatus.FALLBACK
NO_STATE = 4  # ismpc/MpcStatus.NO_STATE
FALLEN = 5  # ismpc/MpcStatus.FALLEN
HOLDS = (NO_STATE, FALLEN)  # statuses of ticks that planned nothing (their tick times are not)


MAX_METADATA_BYTES = 16 << 20  # [bytes] a metadata.yaml (a 27-topic bag's is 20 KB)
# the types of the topics a walk's summary and plots read (a topic of such a name but of
# another type, from another suite, is listed and not read)
EXPECTED_TYPES = {
    'com_state': 'ismpc/msg/CoMState', 'true_com': 'ismpc/msg/CoMState',
    'com_ref': 'ismpc/msg/CoMState', 'zmp_ref': 'geometry_msgs/msg/PointStamped',
    'cop': 'geometry_msgs/msg/PointStamped', 'status': 'ismpc/msg/MpcStatus',
    'cmd_vel': 'geometry_msgs/msg/Twist', 'plans': 'ismpc/msg/FootstepPlan',
    'true_odom': 'nav_msgs/msg/Odometry', 'true_feet': 'geometry_msgs/msg/PoseArray',
    'pushes': 'ismpc/msg/Push'}


class BagError(IsmpcError):
    """The bag cannot be read (names the file and why)."""


@dataclass
class TopicInfo:
    """What `ismpc bag-info` prints per topic."""

    name: str
    msgtype: str
    count: int
    first: float | None  # [s] bag time of the first message
    last: float | None
    rate: float | None  # [Hz] mean rate


@dataclass
class Series:
    """Samples of one topic: bag times [s] and one value array per quantity."""

    t: np.ndarray
    values: dict[str, np.ndarray] = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.t.shape[0])


@dataclass
class RunData:
    """A run's quantities, as read from its bag."""

    topics: list[TopicInfo]
    com_state: Series | None = None
    true_com: Series | None = None
    com_ref: Series | None = None
    zmp_ref: Series | None = None
    cop: Series | None = None
    status: Series | None = None
    cmd_vel: Series | None = None
    true_yaw: Series | None = None    # sim/ground_truth/odom: torso 'yaw', 'roll', 'position'
    true_feet: Series | None = None   # sim/ground_truth/feet: 'left', 'right' = (x, y, z, yaw)
    plans: list[tuple[float, int, list[tuple[int, float, float, float, float, float]]]] = \
        field(default_factory=list)  # (t, phase, [(side, x, y, yaw, touchdown, liftoff)])
    recovered: str | None = None  # how a bag cut short was read (None: a complete bag)
    # topics of the walk's names but of other types, and messages that did not deserialise
    notes: list[str] = field(default_factory=list)
    # sim/push: (t [s], force (x, y, z) [N], duration [s], link)
    pushes: list[tuple[float, tuple, float, str]] = field(default_factory=list)


def _bag_path(path: Path | str) -> Path:
    """The bag directory: `path` or `path/bag`, with a metadata.yaml or an .mcap file."""
    path = Path(path)
    for candidate in (path, path / 'bag'):
        if (candidate / 'metadata.yaml').is_file() or _mcap_files(candidate):
            return candidate
    if not path.exists():
        raise BagError(f'{path} does not exist')
    raise BagError(f'{path} is not a rosbag2 directory (nor a run directory with bag/): no '
                   'metadata.yaml and no .mcap file in it')


def _mcap_files(directory: Path) -> list[Path]:
    """The regular .mcap files of a directory (a FIFO or a link to a device is none)."""
    try:
        return sorted(p for p in directory.glob('*.mcap') if p.is_file())
    except OSError:
        return []


def _match(connections, relative: str):
    wanted = '/' + relative.strip('/')
    matches = [c for c in connections if c.topic == wanted or c.topic.endswith(wanted)]
    return sorted(matches, key=lambda c: len(c.topic))[:1]


def _check_metadata(bag: Path) -> None:
    """metadata.yaml is a capped regular file of safe YAML (`ismpc_core.files`), and the
    files it lists are regular files inside the bag of at most `MAX_BAG_BYTES`, before
    rosbags reads them.

    Raises:
        BagError: naming the file and what is wrong.
    """
    from ismpc_ros.bags.recovery import MAX_BAG_BYTES
    data = load_yaml(bag / 'metadata.yaml', limit=MAX_METADATA_BYTES, what='bag metadata file',
                     error=BagError)
    info = data.get('rosbag2_bagfile_information') if isinstance(data, dict) else None
    files = info.get('relative_file_paths') if isinstance(info, dict) else None
    if not isinstance(files, list) or not all(isinstance(f, str) for f in files):
        raise BagError(f'{bag / "metadata.yaml"}: not rosbag2 metadata (no list of '
                       'relative_file_paths)')
    for name in files:
        if Path(name).is_absolute() or '..' in Path(name).parts:
            raise BagError(f'{bag / "metadata.yaml"}: lists {excerpt(name)}, outside the bag')
        check_regular_file(bag / name, 'bag file', MAX_BAG_BYTES, error=BagError)


def read_run(path: Path | str) -> RunData:
    """Read a bag (or a run directory holding bag/) into a RunData.

    A bag that was cut short (no metadata.yaml, or an MCAP file without its footer: the
    recorder was killed) or that rosbags cannot read (a bit flip, a foreign or damaged
    metadata.yaml) is recovered by streaming what is readable (`ismpc_ros.bags.recovery`:
    every well-formed chunk); `RunData.recovered` then says so. A topic of the walk's name
    but of another type (`EXPECTED_TYPES`) is listed but not read, and a message that does
    not deserialise is left out; `RunData.notes` says so.

    Raises:
        BagError: not a bag, or nothing in it is readable (the message names the file).
    """
    bag = _bag_path(path)
    failure = None
    if (bag / 'metadata.yaml').is_file():
        try:
            _check_metadata(bag)
            reader = AnyReader([bag], default_typestore=msgs.typestore())
            reader.open()
            try:
                collected = _collect(reader, tolerant=False)
            finally:
                reader.close()
        except Exception as exc:  # noqa: BLE001 (rosbags' many errors, a damaged file's too)
            failure = exc
        else:
            return _extract(*collected)
    files = _mcap_files(bag)
    if not files:
        raise BagError(f'cannot read the bag {bag}: {shorten(failure)}')
    return _recover(bag, files, failure)


def _recover(bag: Path, files: list[Path], failure: Exception | None = None) -> RunData:
    """Stream the bag's MCAP file(s) (see `read_run`); `failure`: why rosbags could not."""
    from ismpc_ros.bags.recovery import RecoveredReader, RecoveryError
    if len(files) > 1:
        raise BagError(f'cannot recover the bag {bag}: {len(files)} .mcap files without '
                       'usable metadata.yaml (one is expected)')
    try:
        reader = RecoveredReader(files[0], msgs.typestore())
    except (RecoveryError, OSError) as exc:
        raise BagError(f'cannot read the bag {bag}: {shorten(exc)}') from exc
    if not reader.connections and not reader.messages_read:
        raise BagError(f'{files[0]}: nothing in it is readable (no channel, no message): not '
                       'a bag the suite recorded, or damaged beyond recovery')
    collected = _collect(reader, tolerant=True)
    run = _extract(*collected)
    why = (f'rosbags cannot read it: {shorten(f"{type(failure).__name__}: {failure}", 120)}'
           if failure is not None else '')
    run.recovered = reader.note(why)
    return run


def _collect(reader, tolerant: bool):
    """The bag's topics, their receive times and the walk's messages, deserialised.

    `tolerant`: a message that does not deserialise is counted and left out (else it
    raises, and `read_run` streams the file instead)."""
    infos, notes = [], []
    for c in sorted(reader.connections, key=lambda c: c.topic):
        infos.append(TopicInfo(c.topic, c.msgtype, c.msgcount, None, None, None))
    wanted = {}
    for key, relative in (('com_state', 'walk/com_state'), ('true_com', 'sim/ground_truth/com'),
                          ('com_ref', 'walk/com_ref'), ('zmp_ref', 'walk/zmp_ref'),
                          ('cop', 'sim/ground_truth/cop'), ('status', 'walk/mpc_status'),
                          ('cmd_vel', 'cmd_vel'), ('plans', 'walk/footsteps'),
                          ('true_odom', 'sim/ground_truth/odom'),
                          ('true_feet', 'sim/ground_truth/feet'), ('pushes', 'sim/push')):
        for c in _match(reader.connections, relative):
            if c.msgtype != EXPECTED_TYPES[key]:
                notes.append(f'{c.topic} is {c.msgtype}, not {EXPECTED_TYPES[key]}: not read')
                continue
            wanted[c.topic] = key
    samples: dict[str, list] = {key: [] for key in wanted.values()}
    times: dict[str, list] = {info.name: [] for info in infos}
    corrupt = 0
    for connection, timestamp, raw in reader.messages():
        key = wanted.get(connection.topic)
        if key is not None:
            try:
                message = reader.deserialize(raw, connection.msgtype)
            except Exception:  # noqa: BLE001 (a damaged message: rosbags' and struct's errors)
                if not tolerant:
                    raise
                corrupt += 1
                continue
            samples[key].append((timestamp * 1e-9, message))
        times.setdefault(connection.topic, []).append(timestamp * 1e-9)
    if corrupt:
        notes.append(f'{corrupt} messages did not deserialise (damaged): left out')
    return infos, times, samples, notes


def _extract(infos, times, samples, notes) -> RunData:
    by_topic = {info.name: info for info in infos}
    for name, stamps in times.items():
        info = by_topic[name]
        info.count = len(stamps)
        if stamps:
            info.first, info.last = stamps[0], stamps[-1]
            if len(stamps) > 1 and stamps[-1] > stamps[0]:
                info.rate = (len(stamps) - 1) / (stamps[-1] - stamps[0])
    run = RunData(topics=infos, notes=list(notes))
    for key in ('com_state', 'true_com', 'com_ref'):
        if samples.get(key):
            setattr(run, key, _series(samples[key], lambda m: {
                'position': [m.position.x, m.position.y, m.position.z],
                'velocity': [m.velocity.x, m.velocity.y, m.velocity.z]}))
    for key in ('zmp_ref', 'cop'):
        if samples.get(key):
            setattr(run, key, _series(samples[key], lambda m: {
                'point': [m.point.x, m.point.y, m.point.z]}))
    if samples.get('status'):
        run.status = _series(samples['status'], lambda m: {
            'status': m.status, 'tick_time': m.tick_time, 'solve_time': m.solve_time,
            'iterations': m.iterations})
    if samples.get('cmd_vel'):
        run.cmd_vel = _series(samples['cmd_vel'], lambda m: {
            'command': [m.linear.x, m.linear.y, m.angular.z]})
    if samples.get('true_odom'):
        run.true_yaw = _series(samples['true_odom'], lambda m: {
            'yaw': quaternion_to_yaw(m.pose.pose.orientation),
            'roll': quaternion_to_roll(m.pose.pose.orientation),
            'position': [m.pose.pose.position.x, m.pose.pose.position.y,
                         m.pose.pose.position.z]})
    if samples.get('true_feet'):
        def feet(m):
            poses = list(m.poses)[:2]
            rows = [[p.position.x, p.position.y, p.position.z, quaternion_to_yaw(p.orientation)]
                    for p in poses]
            return {'left': rows[0], 'right': rows[1]}
        run.true_feet = _series([(t, m) for t, m in samples['true_feet'] if len(m.poses) >= 2],
                                feet) if any(len(m.poses) >= 2
                                             for _, m in samples['true_feet']) else None
    run.pushes = [(time_from_msg(m.header.stamp), (m.force.x, m.force.y, m.force.z),
                   float(m.duration), m.link) for _, m in samples.get('pushes', [])]
    for t, m in samples.get('plans', []):
        steps = [(int(s.side), s.pose.position.x, s.pose.position.y,
                  quaternion_to_yaw(s.pose.orientation), time_from_msg(s.touchdown),
                  time_from_msg(s.liftoff)) for s in m.steps]
        run.plans.append((t, int(m.phase), steps))
    return run


PREDICTION_TOPICS = {'com': 'walk/com_prediction', 'zmp': 'walk/zmp_prediction'}


def read_predictions(path: Path | str, t0: float, t1: float) -> dict[str, list]:
    """The planner's predictions (walk/com_prediction, walk/zmp_prediction) received in
    [t0, t1] [s]: {'com': [...], 'zmp': [...]}, each a list of (receive time, header stamp,
    pose stamps (n,), xy (n, 2)), in order.

    Separate from `read_run`, which does not read them (two nav_msgs/Path of 50 poses a tick
    would double its time): a plot of a push reads the window around it only. A bag that is
    cut short, a message that does not deserialise or a path that is not a prediction
    (`conversions.path_samples` refuses it) gives none, not an error.
    """
    from ismpc_ros.wire.conversions import path_samples
    out = {key: [] for key in PREDICTION_TOPICS}
    bag = _bag_path(path)
    if not (bag / 'metadata.yaml').is_file():
        return out
    try:
        with AnyReader([bag], default_typestore=msgs.typestore()) as reader:
            keys = {}
            for key, relative in PREDICTION_TOPICS.items():
                for c in _match(reader.connections, relative):
                    if c.msgtype == 'nav_msgs/msg/Path':
                        keys[c.topic] = key
            connections = [c for c in reader.connections if c.topic in keys]
            if not connections:
                return out
            for c, timestamp, raw in reader.messages(connections=connections,
                                                     start=int(t0 * 1e9),
                                                     stop=int(t1 * 1e9) + 1):
                try:
                    stamp, times, xy = path_samples(reader.deserialize(raw, c.msgtype))
                except Exception:  # noqa: BLE001 (damaged or not a prediction: left out)
                    continue
                out[keys[c.topic]].append((timestamp * 1e-9, stamp, times, xy))
    except Exception:  # noqa: BLE001 (rosbags' errors on a damaged bag: nothing to add)
        return {key: [] for key in PREDICTION_TOPICS}
    return out


def _series(samples, extract) -> Series:
    t = np.array([s[0] for s in samples])
    rows = [extract(m) for _, m in samples]
    values = {key: np.array([row[key] for row in rows], dtype=float) for key in rows[0]}
    return Series(t, values)


def support_feet(plan) -> list[tuple[int, float, float, float]]:
    """(side, x, y, yaw) of the feet on the ground in a plan (two in double stance)."""
    _, phase, steps = plan
    count = 2 if phase == 2 else 1
    return [(s[0], s[1], s[2], s[3]) for s in steps[:count]]


def landed_footsteps(run: RunData) -> list[tuple[int, float, float, float]]:
    """Every distinct footstep that was a support foot during the run, in order."""
    seen, result = set(), []
    for plan in run.plans:
        for foot in support_feet(plan):
            key = (foot[0], round(foot[1], 4), round(foot[2], 4))
            if key not in seen:
                seen.add(key)
                result.append(foot)
    return result


def foot_corners(x: float, y: float, yaw: float, length: float = FOOT_LENGTH,
                 width: float = FOOT_WIDTH) -> np.ndarray:
    """Corners (4, 2) of a sole rectangle centred at (x, y) with heading yaw."""
    return rectangle_corners((x, y), yaw, (length / 2, width / 2))


def in_support_polygon(point, feet, tolerance: float = 1e-3) -> bool:
    """Whether an (x, y) point lies in the convex hull of the given feet's soles (within
    tolerance [m])."""
    if not feet:
        return False
    hull = convex_hull(np.vstack([foot_corners(f[1], f[2], f[3]) for f in feet]))
    return polygon_violation(point, hull) <= tolerance


def plan_times(run: RunData) -> np.ndarray:
    """The receive times of `run.plans` [s], built once per run (not per lookup)."""
    times = getattr(run, '_plan_times', None)
    if times is None or len(times) != len(run.plans):
        times = np.array([p[0] for p in run.plans], dtype=float)
        run._plan_times = times
    return times


def _plan_at(run: RunData, t: float):
    times = plan_times(run)
    i = int(np.searchsorted(times, t + 1e-9, side='right')) - 1
    return run.plans[i] if i >= 0 else None


def _heading(run: RunData, t: float) -> float | None:
    if run.true_yaw is not None and len(run.true_yaw):
        i = min(int(np.searchsorted(run.true_yaw.t, t)), len(run.true_yaw) - 1)
        return float(run.true_yaw.values['yaw'][i])
    plan = _plan_at(run, t)
    if plan is None:
        return None
    yaws = [f[3] for f in support_feet(plan)]
    return math.atan2(sum(math.sin(y) for y in yaws), sum(math.cos(y) for y in yaws))


def gait_cycle(run: RunData) -> float | None:
    """Two step periods [s]: the median interval between planned touchdowns, doubled.

    None when the plans hold no two distinct finite touchdowns (standing).
    """
    touchdowns = sorted({round(step[4], 6) for _, _, steps in run.plans for step in steps
                         if math.isfinite(step[4]) and step[4] > 0.0})
    intervals = np.diff(touchdowns)
    intervals = intervals[intervals > 1e-6]
    return 2.0 * float(np.median(intervals)) if intervals.size else None


def world_velocity_windows(run: RunData, t_from: float, width: float = 0.5,
                           stride: float | None = None) -> list[tuple[float, float, float, float]]:
    """(t0 [s], vx, vy [m/s], wz [rad/s]) of the true CoM and torso yaw in the world frame,
    per window [t0, t0 + width] from t_from every `stride` (default: width) to the end.

    The velocities are the windows' mean (displacement over duration); a window of one gait
    cycle (two steps) averages the gait's sway out.
    """
    com, yaw = run.true_com, run.true_yaw
    headings = np.unwrap(yaw.values['yaw'])
    rows = []
    for t0 in np.arange(t_from, com.t[-1] - width + 1e-9, width if stride is None else stride):
        i, j = np.searchsorted(com.t, [t0, t0 + width])
        a, b = np.searchsorted(yaw.t, [t0, t0 + width])
        v = (com.values['position'][j - 1, :2] - com.values['position'][i, :2]) / (
            com.t[j - 1] - com.t[i])
        wz = (headings[b - 1] - headings[a]) / (yaw.t[b - 1] - yaw.t[a])
        rows.append((float(t0), float(v[0]), float(v[1]), float(wz)))
    return rows


def late_roll_range(run: RunData, seconds: float = 1.5) -> float:
    """Peak-to-peak true torso roll [rad] over the last `seconds` of the run (a rocking gait
    rolls 0.1-0.25 rad; walking unpushed, 0.013)."""
    late = run.true_yaw.t >= run.true_yaw.t[-1] - seconds
    return float(np.ptp(run.true_yaw.values['roll'][late]))


def velocity_errors(run: RunData, transient: float = 2.0, window: float | None = None) -> dict:
    """Mean |commanded - achieved| of vx, vy [m/s] and wz [rad/s] over windows after transients.

    Each constant command is judged on consecutive windows starting `transient` seconds after
    it begins; the achieved velocity is the CoM displacement over the window in the heading
    frame of the support feet, and the heading change for wz. The default window is the
    shortest whole number of gait cycles (`gait_cycle`) of at least 1 s, so the lateral sway
    of the gait averages out; 1 s when the plans hold no steps.
    """
    result = {'vx': None, 'vy': None, 'wz': None, 'windows': 0}
    if window is None:
        cycle = gait_cycle(run)
        window = cycle * math.ceil(1.0 / cycle - 1e-9) if cycle else 1.0
    result['window'] = float(window)
    com = run.true_com or run.com_state
    if run.cmd_vel is None or com is None or not run.plans:
        return result
    t_cmd, commands = run.cmd_vel.t, run.cmd_vel.values['command']
    changes = [0] + [i for i in range(1, len(t_cmd))
                     if not np.allclose(commands[i], commands[i - 1])]
    end_time = float(com.t[-1])
    errors = []
    for k, i in enumerate(changes):
        seg_end = float(t_cmd[changes[k + 1]]) if k + 1 < len(changes) else end_time
        start = float(t_cmd[i]) + transient
        while start + window <= seg_end + 1e-9:
            p0 = com.values['position'][np.searchsorted(com.t, start)][:2]
            p1 = com.values['position'][min(np.searchsorted(com.t, start + window),
                                            len(com) - 1)][:2]
            h0, h1 = _heading(run, start), _heading(run, start + window)
            if h0 is None or h1 is None:
                start += window
                continue
            mid = math.atan2(math.sin(h0) + math.sin(h1), math.cos(h0) + math.cos(h1))
            c, s = math.cos(mid), math.sin(mid)
            d = (p1 - p0) / window
            achieved = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1],
                                 math.remainder(h1 - h0, 2 * math.pi) / window])
            errors.append(np.abs(commands[i] - achieved))
            start += window
    if errors:
        mean = np.mean(errors, axis=0)
        result.update(vx=float(mean[0]), vy=float(mean[1]), wz=float(mean[2]),
                      windows=len(errors))
    return result


CONTACT_HEIGHT = 0.002  # [m] a true sole this close to the ground is a contact


def true_support_feet(run: RunData, t: float) -> list[tuple[int, float, float, float]]:
    """(side, x, y, yaw) of the true soles on the ground at t (sim/ground_truth/feet)."""
    feet = run.true_feet
    i = min(int(np.searchsorted(feet.t, t)), len(feet) - 1)
    result = []
    for side, key in ((0, 'left'), (1, 'right')):
        x, y, z, yaw = feet.values[key][i]
        if z < CONTACT_HEIGHT:
            result.append((side, x, y, yaw))
    return result


def cop_in_support(run: RunData) -> float | None:
    """Fraction of CoP samples inside the support polygon (None: no CoP).

    The true support polygon (the hull of the true soles within CONTACT_HEIGHT of the ground)
    when the bag has sim/ground_truth/feet; else the support feet of the plan in force.
    """
    if run.cop is None:
        return None
    if run.true_feet is not None and len(run.true_feet):
        inside, total = 0, 0
        for t, point in zip(run.cop.t, run.cop.values['point']):
            feet = true_support_feet(run, float(t))
            total += 1
            inside += in_support_polygon(point, feet)
        return inside / total if total else None
    if not run.plans:
        return None
    inside, total = 0, 0
    for t, point in zip(run.cop.t, run.cop.values['point']):
        plan = _plan_at(run, float(t))
        if plan is None:
            continue
        total += 1
        inside += in_support_polygon(point, support_feet(plan))
    return inside / total if total else None


def path_length(series: Series | None) -> float:
    """Length of the xy path of a position series [m]."""
    if series is None or len(series) < 2:
        return 0.0
    xy = series.values['position'][:, :2]
    return float(np.sum(np.linalg.norm(np.diff(xy, axis=0), axis=1)))


def displacement(series: Series | None) -> float:
    """Straight-line xy distance from the first to the last sample of a position series [m]."""
    if series is None or len(series) < 2:
        return 0.0
    xy = series.values['position'][:, :2]
    return float(np.linalg.norm(xy[-1] - xy[0]))


def _finite_or_none(value):
    return float(value) if value is not None and math.isfinite(value) else None


def summarize(run: RunData, *, duration: float, fall_time: float | None = None,
              real_time_factor: float | None = None) -> dict:
    """summary.json of docs/outputs.md (plus a few diagnostics).

    A blown-up run (a CoM at 1e295 m) gives inf or NaN values, without overflow warnings;
    `ismpc_ros.runs.standalone.json_safe` writes them as null.
    """
    with np.errstate(over='ignore', invalid='ignore'):
        return _summarize(run, duration=duration, fall_time=fall_time,
                          real_time_factor=real_time_factor)


def _summarize(run: RunData, *, duration: float, fall_time: float | None,
               real_time_factor: float | None) -> dict:
    ticks, fallbacks, counts = np.array([]), 0, {}
    if run.status is not None:
        status = run.status.values['status'].astype(int)
        ticks = run.status.values['tick_time'][~np.isin(status, HOLDS)]
        fallbacks = int(np.sum(status == FALLBACK))
        counts = {str(int(k)): int(v) for k, v in zip(*np.unique(status, return_counts=True))}
    return {
        'fell': fall_time is not None,
        'fall_time': _finite_or_none(fall_time),
        'duration': float(duration),
        # docs/outputs.md: the torso's xy path length (the true one when the bag has it)
        'distance': path_length(run.true_yaw or run.true_com or run.com_state),
        # start to end, without the sway the path length includes [m]
        'displacement': displacement(run.true_yaw or run.true_com or run.com_state),
        'velocity_error': velocity_errors(run),
        'cop_in_support': cop_in_support(run),
        'mpc_tick_p50': float(np.percentile(ticks, 50)) if ticks.size else None,
        'mpc_tick_p99': float(np.percentile(ticks, 99)) if ticks.size else None,
        'mpc_tick_max': float(np.max(ticks)) if ticks.size else None,
        'mpc_fallbacks': fallbacks,
        'mpc_status_counts': counts,
        'real_time_factor': _finite_or_none(real_time_factor),
        'topics': {t.name: {'type': t.msgtype, 'count': t.count, 'rate': t.rate}
                   for t in run.topics},
    }
