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
2. Speeds: each command of `SPEED_COMMANDS` (the planner's limits alone, forward, backward,
   sideways both ways, turning both ways; every sign combination of the three at 80 % of the
   limits) from standing for 10 s, then the stop. Walkable = no fall and the true CoP in the
   true support polygon in at least 95 % of the contact samples (`ismpc walk`'s acceptance).
   Printed with the achieved velocity (torso, robot frame, over the last 7 s of the command)
   and, when the command is not walkable, the joints that saturate: the fraction of samples
   with the measured torque at 95 % of the joint's effort limit or more, and the samples
   within 0.02 rad of the joint's range.

    python benchmarks/robot_limits.py [--push-only | --speed-only] [--feedback on off]
        [--directions ...] [--phases ...] [--json FILE] [--write-scenarios DIR]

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
import tempfile

import numpy as np

from ismpc_core.scenario import Command, Push, Scenario
from ismpc_core.types import VelocityReference
from ismpc_ros import analysis, msgs
from ismpc_ros.sweep_push_map import PushCell, bisect_limits
from ismpc_ros.walk import run_walk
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
        run = analysis.read_run(f'{out}/bag')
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


def push_survived(direction: str, phase: str, force: float, feedback: str) -> bool:
    start, _ = PHASES[phase]
    scenario = Scenario(duration=start + 2.5,
                        commands=(Command(0.0, VelocityReference()),
                                  Command(0.5, VelocityReference(WALK_SPEED))),
                        pushes=(Push(start, push_vector(direction, phase, force),
                                     PUSH_DURATION),),
                        planner=dict(FEEDBACK[feedback]), name='push')
    summary, _, _ = _run(scenario)
    outcome = f'FELL at {summary["fall_time"]:.2f} s' if summary['fell'] else 'survived'
    print(f'    {force:5.1f} N: {outcome}', flush=True)
    return not summary['fell']


def _push_cell(direction: str, phase: str, feedback: str) -> PushCell:
    """The sweep's push-map cell of a push: direction [deg] in the walking frame (0 forward,
    90 left), phase = its start time [s], variant = the feedback."""
    x, y, _ = push_vector(direction, phase, 1.0)
    return PushCell(math.degrees(math.atan2(y, x)) % 360.0, PHASES[phase][0], feedback)


def _survived(point) -> bool:
    (direction, phase, feedback), force = point
    return push_survived(direction, phase, force, feedback)


def largest_pushes(keys, high: float = 36.0, tolerance: float = 3.0,
                   workers: int | None = None) -> dict:
    """The largest survived force [N] of each (direction, phase, feedback), by bisection.

    The bisection is the sweep's (`ismpc_ros.sweep_push_map.bisect_limits`): `high` first
    (surviving it means "at least that"), then halving [largest survived, smallest fallen]
    until it is `tolerance` wide, all keys' walks of a round run in parallel on `workers`
    processes (default: one per core). Each walk is deterministic, so the result is that of
    a sequential bisection.
    """
    keys = list(keys)
    cells = {_push_cell(*key): key for key in keys}

    def evaluate(points):
        jobs = [(cells[cell], force) for cell, force in points]
        with ProcessPoolExecutor(max_workers=workers or os.cpu_count() or 1,
                                 mp_context=multiprocessing.get_context('spawn')) as pool:
            return list(pool.map(_survived, jobs))

    limits = bisect_limits(list(cells), evaluate, max_force=high, tolerance=tolerance)
    return {cells[cell]: lo for cell, (lo, _, _) in limits.items()}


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
    parser.add_argument('--feedback', nargs='+', choices=sorted(FEEDBACK), default=['on', 'off'])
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
        keys = [(direction, phase, feedback) for phase in args.phases
                for direction in args.directions for feedback in args.feedback]
        print(f'largest pushes ({PUSH_DURATION} s) of {len(keys)} direction/phase/feedback '
              f'cells, each round of the bisection in parallel:', flush=True)
        for (direction, phase, feedback), force in largest_pushes(keys,
                                                                  workers=args.workers).items():
            result['push'][f'{phase}/{direction}/{feedback}'] = force
            print(f'  {direction}, from {PHASES[phase][0]} s ({phase}), feedback {feedback}: '
                  f'{force:.1f} N ({force * PUSH_DURATION:.2f} N s)', flush=True)
        print('\npush margins [N] (0.1 s, walking at 0.08 m/s; bisection in [0, 36] N to 3 N, '
              '>= : the highest force tried survived):')
        print('| phase | direction | ' + ' | '.join(f'feedback {f}' for f in args.feedback)
              + ' |')
        for phase in args.phases:
            for direction in args.directions:
                forces = [result['push'][f'{phase}/{direction}/{f}'] for f in args.feedback]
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
