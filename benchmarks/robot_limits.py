"""Limits of the walking robot in the whole suite (`ismpc walk --plant pybullet`): a benchmark.

1. Push margins: the largest push (force for 0.1 s on the torso) the robot survives while
   walking at 0.08 m/s, by bisection on the force, for every direction and phase below, with
   the planner's state feedback as configured (config/gait_planner.yaml, `on`) and switched
   off (`off`: the planner runs on its own LIP). The walk starts at 0.5 s, the first touchdown
   is 0.1 s later and a step lasts 0.25 s (0.05 s double support, config/gait_planner.yaml),
   so the 0.1 s push is centred on
   - 4.0 s (from 3.95 s): mid single support on the left foot (the right foot swings),
   - 4.25 s (from 4.2 s): mid single support on the right foot (the left foot swings),
   - 4.125 s (from 4.075 s): the double support from the left to the right foot, 4.1-4.15 s
     (the left foot swings next).
   Directions in the walking frame (the robot walks along +x): `forward` +x, `backward` -x,
   `toward_swing` towards the foot that swings (next), `away_from_swing` the other way.
   `--variant NAME:key=value,...` adds a column with those planner overrides. Every fallen
   push is printed with what the walk did between the push and the fall (`fall_diagnosis`):
   how far the next planned footstep moved against the same walk unpushed, the planner's
   recovery (nominal QP infeasible) and fallback ticks, the share of the time the true CoP was
   at the support polygon's edge, and the joint most often at its torque limit or range.
2. Speeds: each command of `SPEED_COMMANDS` (the planner's limits alone, forward, backward,
   sideways both ways, turning both ways; every sign combination of the three at 80 % of the
   limits) from standing for 10 s, then the stop. Walkable = no fall and the true CoP in the
   true support polygon in at least 95 % of the contact samples (`ismpc walk`'s acceptance).
   Printed with the achieved velocity (torso, robot frame, over the last 7 s of the command)
   and, when the command is not walkable, the joints that saturate: the fraction of samples
   with the measured torque at 95 % of the joint's effort limit or more, and the samples
   within 0.02 rad of the joint's range.

    python benchmarks/robot_limits.py [--push-only | --speed-only] [--feedback on off]
        [--variant NAME:KEY=VALUE,...] [--directions ...] [--phases ...] [--json FILE]
        [--write-scenarios DIR]

`--write-scenarios DIR` writes the speed commands as scenario files (config/scenarios/limits/
holds them): `ismpc walk --scenario config/scenarios/limits/<name>.yaml --out out/<name>`
reproduces one row of the speed table. Prints every run; no asserts.
"""

import argparse
from concurrent.futures import ProcessPoolExecutor
import json
import math
import multiprocessing
import os
from pathlib import Path
import pickle
import sys
import tempfile

import numpy as np
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this tree, not an installed copy

from ismpc_core.geometry import convex_hull
from ismpc_core.scenario import Command, Push, Scenario
from ismpc_core.types import PlannerStatus, VelocityReference
from ismpc_ros.bags import reading
from ismpc_ros.runs.standalone import run_walk
from ismpc_ros.sweeps.push_map import PushCell, bisect_limits
from ismpc_ros.wire import msgs
from ismpc_sim_bridge import model
from ismpc_sim_bridge.physics import NaoSimConfig, dc_motor_torque_limit

PUSH_DURATION = 0.1  # [s]
WALK_SPEED = 0.08  # [m/s] during the pushes
# phase -> (push start [s], lateral sign of the swing foot: -1 = the right foot, +1 = left)
PHASES = {'left_single': (3.95, -1.0), 'double': (4.075, 1.0), 'right_single': (4.2, 1.0)}
DIRECTIONS = ('away_from_swing', 'toward_swing', 'forward', 'backward')
FEEDBACK = {'on': {}, 'off': {'feedback_mode': 'state', 'state_feedback_position': 0.0,
                              'state_feedback_velocity': 0.0}}
# the planner's limits (config/gait_planner.yaml: max_forward_velocity, max_lateral_velocity,
# max_yaw_rate) and the 80 % combinations
LIMITS = (0.2, 0.1, 0.6)  # [m/s, m/s, rad/s]
HOLD = 10.0  # [s] each command
SATURATION_TORQUE = 0.95  # fraction of the effort limit
SATURATION_RANGE = 0.02  # [rad] from a joint limit
JOINT_WINDOW_END = 0.1  # [s] before a fall (which saturates every joint itself)
COP_EDGE = 0.003  # [m] a true CoP this close to the support polygon's edge is at the edge


def _speed_commands():
    vx, vy, wz = LIMITS
    rows = {'forward': (vx, 0.0, 0.0), 'backward': (-0.15, 0.0, 0.0),
            'left': (0.0, vy, 0.0), 'right': (0.0, -vy, 0.0),
            'turn_left': (0.0, 0.0, wz), 'turn_right': (0.0, 0.0, -wz)}
    for sx in (1, -1):
        for sy in (1, -1):
            for sw in (1, -1):
                name = 'combined_{}{}{}'.format(*('+' if s > 0 else '-' for s in (sx, sy, sw)))
                x = 0.8 * (vx if sx > 0 else 0.15)
                rows[name] = (sx * x, sy * 0.8 * vy, sw * 0.8 * wz)
    return rows


SPEED_COMMANDS = _speed_commands()


def _run(scenario, joints: bool = False):
    with tempfile.TemporaryDirectory() as out:
        summary = run_walk(scenario, out, plant='pybullet', plots=False)
        run = reading.read_run(f'{out}/bag')
        saturation = None
        if joints:
            # the walk, up to 0.3 s before a fall
            end = summary['fall_time'] - 0.3 if summary['fell'] else math.inf
            saturation = joint_saturation(f'{out}/bag', 0.5, end)
    return summary, run, saturation


def joint_saturation(bag, t_from: float = 0.0, t_to: float = math.inf) -> dict:
    """Per leg joint: fraction of joint_states samples at the torque limit and at the range.

    Only samples stamped in [t_from, t_to] count (a fall saturates every joint: end the window
    before it).

    Returns:
        {joint: (torque fraction, range fraction, largest |torque| / limit)}, leg joints only;
        the limit is the torque available at the joint's measured speed.
    """
    from rosbags.highlevel import AnyReader
    names = [n for n in model.LOLA_JOINT_NAMES if 'Hip' in n or 'Knee' in n or 'Ankle' in n]
    rows = []
    with AnyReader([Path(bag)], default_typestore=msgs.typestore()) as reader:
        connections = [c for c in reader.connections if c.topic.endswith('joint_states')]
        for connection, stamp, raw in reader.messages(connections=connections):
            if not t_from <= stamp * 1e-9 <= t_to:
                continue
            m = reader.deserialize(raw, connection.msgtype)
            index = {n: i for i, n in enumerate(m.name)}
            if not all(n in index for n in names) or len(m.effort) != len(m.name):
                continue
            rows.append([(m.position[index[n]], m.velocity[index[n]], m.effort[index[n]])
                         for n in names])
    if not rows:
        return {}
    data = np.array(rows)  # (samples, joints, (position, velocity, effort))
    sim = NaoSimConfig()
    efficiency = sim.gear_efficiency
    result = {}
    for j, n in enumerate(names):
        spec = model.JOINT_SPECS[n]
        motor = model.LEG_MOTORS.get(n)
        # the torque the joint can give at its speed: the current limit (stiffness 1) cut by
        # the DC motor's speed-torque line (ismpc_sim_bridge.physics)
        limit = spec.effort if motor is None else dc_motor_torque_limit(
            spec.effort, data[:, j, 1], efficiency * motor.stall_torque, motor.no_load_speed,
            sim.joint_friction)
        torque = np.abs(data[:, j, 2]) / np.maximum(limit, 1e-6)
        position = data[:, j, 0]
        at_range = (position <= spec.lower + SATURATION_RANGE) | \
            (position >= spec.upper - SATURATION_RANGE)
        result[n] = (float(np.mean(torque >= SATURATION_TORQUE)), float(np.mean(at_range)),
                     float(torque.max()))
    return result


def _saturation_text(saturation: dict, count: int = 3) -> str:
    worst = sorted(saturation.items(), key=lambda kv: -max(kv[1][0], kv[1][1]))[:count]
    return ', '.join(f'{n} torque {t:.0%} (max {m:.2f} of limit) range {r:.0%}'
                     for n, (t, r, m) in worst)


def push_vector(direction: str, phase: str, force: float) -> tuple[float, float, float]:
    """World-frame force [N] of a push `direction` in `phase` (walking along +x)."""
    _, swing = PHASES[phase]
    return {'forward': (force, 0.0, 0.0), 'backward': (-force, 0.0, 0.0),
            'toward_swing': (0.0, swing * force, 0.0),
            'away_from_swing': (0.0, -swing * force, 0.0)}[direction]


def push_scenario(direction: str, phase: str, force: float, planner: dict) -> Scenario:
    """Walk at WALK_SPEED from 0.5 s, the push in `phase` (none if force is 0)."""
    start, _ = PHASES[phase]
    pushes = (Push(start, push_vector(direction, phase, force), PUSH_DURATION),) \
        if force > 0.0 else ()
    return Scenario(duration=start + 2.5,
                    commands=(Command(0.0, VelocityReference()),
                              Command(0.5, VelocityReference(WALK_SPEED))),
                    pushes=pushes, planner=dict(planner), name='push')


def footstep_change(plans, reference, t_from: float, t_to: float) -> float:
    """Largest distance [m] between the next planned footstep (the first not on the ground)
    of two runs' plans over [t_from, t_to], same foot and touchdown (the closed-loop test's
    measure, test/sim/test_closed_loop.py)."""
    def next_step(plan):
        _, phase, steps = plan
        on_ground = 2 if phase == 2 else 1
        return steps[on_ground] if len(steps) > on_ground else None

    times = [p[0] for p in reference]
    largest = 0.0
    for plan in plans:
        if not t_from <= plan[0] <= t_to:
            continue
        i = int(np.searchsorted(times, plan[0] - 1e-9))
        if i >= len(reference):
            break
        step, other = next_step(plan), next_step(reference[i])
        if step is None or other is None:
            continue
        if step[0] == other[0] and abs(step[4] - other[4]) < 1e-3:
            largest = max(largest, math.hypot(step[1] - other[1], step[2] - other[2]))
    return largest


def _edge_distance(point, feet) -> float:
    """Signed distance [m] of a point from the support polygon's nearest edge line
    (negative inside; the largest signed distance to the edges' lines)."""
    hull = convex_hull(np.vstack([reading.foot_corners(f[1], f[2], f[3]) for f in feet]))
    p = np.asarray(point, dtype=float)[:2]
    worst = -math.inf
    for a, b in zip(hull, np.roll(hull, -1, axis=0)):
        edge = b - a
        normal = np.array([edge[1], -edge[0]]) / max(float(np.linalg.norm(edge)), 1e-15)
        worst = max(worst, float(normal @ (p - a)))
    return worst


def fall_diagnosis(bag, run, summary, push_start: float, reference_plans) -> dict:
    """What a fallen push walk did between the push and the fall.

    Returns:
        {'footstep_change': [m] largest move of the next planned footstep against the same
        walk unpushed, within 0.3 s of the push and up to the fall (None without a reference),
        'recovery_ticks' / 'fallback_ticks': planner ticks with status INACCURATE (recovery
        plan: nominal QP infeasible) / FALLBACK (no QP solved),
        'cop_at_edge': fraction of the true CoP samples within COP_EDGE of the true support
        polygon's edge or beyond, 'saturation': joint_saturation's worst joint, (name, torque
        fraction, range fraction, largest |torque| / limit), up to JOINT_WINDOW_END before the
        fall (at least over the push)}.
    """
    fall = summary['fall_time'] if summary['fell'] else push_start + 2.0
    result = {'footstep_change': None, 'recovery_ticks': 0, 'fallback_ticks': 0,
              'cop_at_edge': None, 'saturation': None}
    if reference_plans is not None:
        result['footstep_change'] = footstep_change(run.plans, reference_plans, push_start,
                                                    min(push_start + 0.3, fall))
    if run.status is not None:
        t = np.asarray(run.status.t)
        status = np.asarray(run.status.values['status'])[(t >= push_start) & (t <= fall)]
        result['recovery_ticks'] = int(np.sum(status == PlannerStatus.INACCURATE))
        result['fallback_ticks'] = int(np.sum(status == PlannerStatus.FALLBACK))
    if run.cop is not None and run.true_feet is not None and len(run.true_feet):
        near, total = 0, 0
        for t, point in zip(run.cop.t, run.cop.values['point']):
            if not push_start <= t <= fall - 0.05:
                continue
            feet = reading.true_support_feet(run, float(t))
            if not feet:
                continue
            total += 1
            near += _edge_distance(point, feet) >= -COP_EDGE
        result['cop_at_edge'] = near / total if total else None
    saturation = joint_saturation(bag, push_start, max(fall - JOINT_WINDOW_END,
                                                       push_start + PUSH_DURATION))
    if saturation:
        name, (torque, at_range, largest) = max(saturation.items(),
                                                key=lambda kv: max(kv[1][0], kv[1][1]))
        result['saturation'] = (name, torque, at_range, largest)
    return result


def diagnosis_text(d: dict) -> str:
    parts = []
    if d['footstep_change'] is not None:
        parts.append(f'next footstep moved {d["footstep_change"] * 1e3:.1f} mm')
    parts.append(f'recovery {d["recovery_ticks"]} / fallback {d["fallback_ticks"]} ticks')
    if d['cop_at_edge'] is not None:
        parts.append(f'CoP at the edge {d["cop_at_edge"]:.0%}')
    if d['saturation'] is not None:
        name, torque, at_range, largest = d['saturation']
        parts.append(f'{name} torque-saturated {torque:.0%} (max {largest:.2f}), at range '
                     f'{at_range:.0%}')
    return ', '.join(parts)


def push_outcome(direction: str, phase: str, force: float, planner: dict,
                 reference_plans=None) -> tuple[bool, dict | None]:
    """(survived, the fall's diagnosis or None) of one pushed walk."""
    start, _ = PHASES[phase]
    with tempfile.TemporaryDirectory() as out:
        summary = run_walk(push_scenario(direction, phase, force, planner), out,
                           plant='pybullet', plots=False)
        diagnosis = None
        if summary['fell']:
            run = reading.read_run(f'{out}/bag')
            diagnosis = fall_diagnosis(f'{out}/bag', run, summary, start, reference_plans)
    if summary['fell']:
        outcome = f'FELL at {summary["fall_time"]:.2f} s: {diagnosis_text(diagnosis)}'
    else:
        outcome = 'survived'
    print(f'    {direction}, {phase}, {force:5.1f} N: {outcome}', flush=True)
    return not summary['fell'], diagnosis


def push_survived(direction: str, phase: str, force: float, feedback: str) -> bool:
    return push_outcome(direction, phase, force, FEEDBACK[feedback])[0]


def unpushed_plans(phase: str, planner: dict, path: str) -> str:
    """Walk `phase`'s scenario without the push, pickle its plans to `path`."""
    with tempfile.TemporaryDirectory() as out:
        run_walk(push_scenario('forward', phase, 0.0, planner), out, plant='pybullet',
                 plots=False)
        plans = reading.read_run(f'{out}/bag').plans
    with open(path, 'wb') as f:
        pickle.dump(plans, f)
    return path


def _push_cell(direction: str, phase: str, feedback: str) -> PushCell:
    """The sweep's push-map cell of a push: direction [deg] in the walking frame (0 forward,
    90 left), phase = its start time [s], variant = the feedback."""
    x, y, _ = push_vector(direction, phase, 1.0)
    return PushCell(math.degrees(math.atan2(y, x)) % 360.0, PHASES[phase][0], feedback)


def _outcome(job):
    (direction, phase, _), force, planner, reference = job
    plans = None
    if reference is not None:
        with open(reference, 'rb') as f:
            plans = pickle.load(f)
    return push_outcome(direction, phase, force, planner, plans)


def _unpushed(job):
    return unpushed_plans(*job)


def largest_pushes(keys, high: float = 36.0, tolerance: float = 3.0,
                   workers: int | None = None, variants: dict | None = None) -> dict:
    """The largest survived force [N] of each (direction, phase, variant), by bisection,
    and the diagnosis of the smallest force that fell above it.

    The bisection is the sweep's (`ismpc_ros.sweeps.push_map.bisect_limits`): `high` first
    (surviving it means "at least that"), then halving [largest survived, smallest fallen]
    until it is `tolerance` wide, all keys' walks of a round run in parallel on `workers`
    processes (default: one per core). Each walk is deterministic, so the result is that of
    a sequential bisection. `variants` maps a key's third element to its planner overrides
    (default FEEDBACK); each (phase, variant) is first walked unpushed, the reference of the
    diagnosis' footstep change.

    Returns:
        {key: (largest survived [N], smallest fall [N] or None, its fall_diagnosis or None)}.
    """
    keys = list(keys)
    variants = FEEDBACK if variants is None else variants
    cells = {_push_cell(*key): key for key in keys}
    diagnoses = {}
    context = multiprocessing.get_context('spawn')
    with tempfile.TemporaryDirectory() as scratch, \
            ProcessPoolExecutor(max_workers=workers or os.cpu_count() or 1,
                                mp_context=context) as pool:
        pairs = sorted({(phase, variant) for _, phase, variant in keys})
        references = dict(zip(pairs, pool.map(_unpushed, [
            (phase, variants[variant], f'{scratch}/{phase}_{i}.pickle')
            for i, (phase, variant) in enumerate(pairs)])))

        def evaluate(points):
            jobs = [(cells[cell], force, variants[cells[cell][2]],
                     references[cells[cell][1], cells[cell][2]]) for cell, force in points]
            outcomes = list(pool.map(_outcome, jobs))
            for (cell, force), (_, diagnosis) in zip(points, outcomes):
                diagnoses[cell, force] = diagnosis
            return [survived for survived, _ in outcomes]

        limits = bisect_limits(list(cells), evaluate, max_force=high, tolerance=tolerance)
    return {cells[cell]: (lo, hi, diagnoses.get((cell, hi)))
            for cell, (lo, hi, _) in limits.items()}


def _variant(text: str) -> tuple[str, dict]:
    """'NAME:key=value,key=value' -> (NAME, planner overrides); values parsed as YAML."""
    name, _, rest = text.partition(':')
    overrides = {}
    for item in filter(None, rest.split(',')):
        key, _, value = item.partition('=')
        overrides[key.strip()] = yaml.safe_load(value)
    return name, overrides


def speed_scenario(name: str, command, planner=None) -> Scenario:
    """Stand 0.5 s, `command` for HOLD s, then stop and stand 3 s."""
    vx, vy, wz = command
    return Scenario(duration=0.5 + HOLD + 3.0,
                    commands=(Command(0.0, VelocityReference()),
                              Command(0.5, VelocityReference(vx, vy, wz)),
                              Command(0.5 + HOLD, VelocityReference())),
                    planner=dict(planner or {}), name=name,
                    description=f'speed limit {name}, (vx, vy, wz) = ({vx:.3f}, {vy:.3f}, '
                                f'{wz:.3f}) for {HOLD:.0f} s from standing, then stop '
                                f'(benchmarks/robot_limits.py --write-scenarios)')


def achieved_velocity(run, t_from: float, t_to: float):
    """Mean true torso velocity (forward, lateral in the robot frame; yaw rate) [m/s, rad/s]."""
    odom = run.true_yaw
    if odom is None:
        return None
    i, j = np.searchsorted(odom.t, [t_from, t_to])
    j = min(j, len(odom.t) - 1)
    if j <= i:
        return None
    yaw = np.unwrap(odom.values['yaw'][i:j + 1])
    step = np.diff(odom.values['position'][i:j + 1, :2], axis=0)
    c, s = np.cos(yaw[:-1]), np.sin(yaw[:-1])
    forward = np.sum(c * step[:, 0] + s * step[:, 1])
    lateral = np.sum(-s * step[:, 0] + c * step[:, 1])
    duration = odom.t[j] - odom.t[i]
    return (float(forward / duration), float(lateral / duration),
            float((yaw[-1] - yaw[0]) / duration))


def speed_walkable(name: str, command) -> dict:
    summary, run, saturation = _run(speed_scenario(name, command), joints=True)
    achieved = None if summary['fell'] else achieved_velocity(run, 3.5, 0.5 + HOLD)
    cop = summary['cop_in_support'] or 0.0
    ok = not summary['fell'] and cop >= 0.95
    text = (f'FELL at {summary["fall_time"]:.2f} s' if summary['fell'] else
            'achieved ({:+.3f}, {:+.3f}, {:+.3f})'.format(*achieved))
    print(f'  {name:15s} ({command[0]:+.3f}, {command[1]:+.3f}, {command[2]:+.3f}): {text}, '
          f'CoP in support {cop:.3f}, tick p99 {summary["mpc_tick_p99"] * 1e3:.1f} ms -> '
          f'{"walkable" if ok else "NOT walkable"}', flush=True)
    if not ok and saturation:
        print(f'      saturating: {_saturation_text(saturation)}', flush=True)
    return {'command': list(command), 'walkable': ok, 'fell': summary['fell'],
            'fall_time': summary['fall_time'], 'cop_in_support': cop, 'achieved': achieved,
            'tick_p99': summary['mpc_tick_p99'], 'saturation': saturation}


def write_scenarios(directory: Path) -> None:
    directory.mkdir(parents=True, exist_ok=True)
    for name, (vx, vy, wz) in SPEED_COMMANDS.items():
        scenario = speed_scenario(name, (vx, vy, wz))
        text = (f"description: '{scenario.description}'\nduration: {scenario.duration}\n"
                f'commands:\n  - {{t: 0.0, vx: 0.0}}\n'
                f'  - {{t: 0.5, vx: {vx:.3f}, vy: {vy:.3f}, wz: {wz:.3f}}}\n'
                f'  - {{t: {0.5 + HOLD}, vx: 0.0}}\n')
        (directory / f'{name}.yaml').write_text(text)
    print(f'wrote {len(SPEED_COMMANDS)} scenarios to {directory}')


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--push-only', action='store_true')
    parser.add_argument('--speed-only', action='store_true')
    parser.add_argument('--feedback', nargs='*', choices=sorted(FEEDBACK), default=['on', 'off'])
    parser.add_argument('--variant', action='append', default=[], metavar='NAME:KEY=VALUE,...',
                        help='also bisect with these planner overrides (e.g. '
                             "'dcm:state_feedback_dcm=0.5,feedback_deadband_dcm=0.012')")
    parser.add_argument('--directions', nargs='+', choices=DIRECTIONS, default=list(DIRECTIONS))
    parser.add_argument('--phases', nargs='+', choices=sorted(PHASES), default=list(PHASES))
    parser.add_argument('--speeds', nargs='+', choices=sorted(SPEED_COMMANDS),
                        default=list(SPEED_COMMANDS))
    parser.add_argument('--workers', type=int, default=None,
                        help='parallel walks of a bisection round (default: one per core)')
    parser.add_argument('--json', help='write the results here')
    parser.add_argument('--write-scenarios', metavar='DIR',
                        help='write the speed commands as scenario files and exit')
    args = parser.parse_args()
    if args.write_scenarios:
        write_scenarios(Path(args.write_scenarios))
        return 0
    result = {'push': {}, 'speed': {}}
    if not args.speed_only:
        variants = dict(FEEDBACK)
        variants.update(_variant(text) for text in args.variant)
        names = list(args.feedback) + [_variant(text)[0] for text in args.variant]
        keys = [(direction, phase, name) for phase in args.phases
                for direction in args.directions for name in names]
        print(f'largest pushes ({PUSH_DURATION} s) of {len(keys)} direction/phase/feedback '
              f'cells, each round of the bisection in parallel:', flush=True)
        for name in names:
            print(f'  feedback {name}: {variants[name] or "config/gait_planner.yaml"}')
        limits = largest_pushes(keys, workers=args.workers, variants=variants)
        for (direction, phase, name), (force, fall, diagnosis) in limits.items():
            result['push'][f'{phase}/{direction}/{name}'] = {
                'force': force, 'fall_force': fall, 'diagnosis': diagnosis}
            text = f'; fell at {fall:.1f} N: {diagnosis_text(diagnosis)}' if diagnosis else ''
            print(f'  {direction}, from {PHASES[phase][0]} s ({phase}), feedback {name}: '
                  f'{force:.1f} N ({force * PUSH_DURATION:.2f} N s){text}', flush=True)
        print('\npush margins [N] (0.1 s, walking at 0.08 m/s; bisection in [0, 36] N to '
              '2.25 N, >= : the highest force tried survived):')
        print('| phase | direction | ' + ' | '.join(f'feedback {f}' for f in names) + ' |')
        print('|---|---|' + '---|' * len(names))
        for phase in args.phases:
            for direction in args.directions:
                forces = [result['push'][f'{phase}/{direction}/{f}']['force'] for f in names]
                cells = ' | '.join(('>= ' if force >= 36.0 else '') + f'{force:.1f}'
                                   for force in forces)
                print(f'| {phase} | {direction} | {cells} |')
    if not args.push_only:
        print(f'\ncommands for {HOLD} s from standing, then stop:', flush=True)
        for name in args.speeds:
            result['speed'][name] = speed_walkable(name, SPEED_COMMANDS[name])
    if args.json:
        with open(args.json, 'w') as f:
            json.dump(result, f, indent=2)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
