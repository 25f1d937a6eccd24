"""Stand, sway and step in place in PyBullet through the whole-body controller (ROS-free).

The robot (ismpc_sim_bridge.physics.NaoSim, headless) is driven by
ismpc_core.wholebody.WholeBodyController with a hand-made reference, no MPC:

1. activation: stiffness ramp while holding the measured posture;
2. sway: the CoM moves side to side between the feet (both feet down);
3. step in place (or forward with --step-length) with a quasi-static scripted gait.

The state estimator (ismpc_core.estimation) runs on the sensors only and is compared with the
simulator's ground truth. Prints whether the robot stayed up, the CoM tracking and estimation
errors and the per-cycle cost of controller and estimator (no asserts: a benchmark).

    python benchmarks/stand_and_sway.py [--steps 6] [--step-length 0.0] [--gui] [--json FILE]
"""

import argparse
import json
import math
from pathlib import Path
import sys
import time

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this tree, not an installed copy

from ismpc_core.estimation import (
    EstimatorConfig,
    EstimatorInput,
    StateEstimator,
    rotation_of_quaternion,
    rpy_of,
)
from ismpc_core.types import PlannedFootstep, Side
from ismpc_core.wholebody import (
    RobotModel,
    StiffnessRamp,
    WholeBodyConfig,
    WholeBodyController,
    WholeBodyReference,
)
from ismpc_core.wholebody.scripted import ScriptedGait
from ismpc_sim_bridge import model as nao
from ismpc_sim_bridge.physics import NaoSim


class SwayThenStep:
    """Reference: hold, sway side to side with both feet down, then a scripted gait.

    Args:
        left, right: initial sole positions (x, y) [m].
        com_start: CoM (x, y, z) measured at the start [m].
        start: time the sway begins [s].
        sway_periods: number of side-to-side periods.
        sway_period: [s].
        sway_amplitude: lateral CoM amplitude [m].
        com_height: walking CoM height [m] (reached during the first second).
        gait: parameters of the stepping part (its start_time is set here).
    """

    def __init__(self, left, right, com_start, start, sway_periods, sway_period, sway_amplitude,
                 com_height, gait: ScriptedGait):
        self.left, self.right = np.asarray(left), np.asarray(right)
        self.middle = 0.5 * (self.left + self.right)
        self.com_start = np.asarray(com_start, dtype=float)
        self.start = start
        self.sway_end = start + sway_periods * sway_period
        self.sway_period = sway_period
        self.sway_amplitude = sway_amplitude
        self.com_height = com_height
        width = float(np.linalg.norm(self.left - self.right))
        self.gait = ScriptedGait(**{**gait.__dict__, 'start_time': self.sway_end + 0.3,
                                    'origin': (float(self.middle[0]), float(self.middle[1])),
                                    'feet_width': width, 'com_height': com_height})
        self.feet = (PlannedFootstep(Side.LEFT, self.left, 0.0, -math.inf, math.inf),
                     PlannedFootstep(Side.RIGHT, self.right, 0.0, -math.inf, math.inf))

    @property
    def end_time(self) -> float:
        return self.gait.end_time + 1.0

    def __call__(self, t: float) -> WholeBodyReference:
        if t < self.sway_end + 0.3:
            # settle from the measured CoM to the middle at the walking height (quintic), sway
            s = min(max((t - (self.start - 1.0)) / 1.0, 0.0), 1.0)
            blend = s * s * s * (10 - 15 * s + 6 * s * s)
            target = np.array([self.middle[0], self.middle[1], self.com_height])
            position = self.com_start + (target - self.com_start) * blend
            velocity = np.zeros(3)
            if self.start <= t < self.sway_end:
                phase = 2 * math.pi * (t - self.start) / self.sway_period
                # (1 - cos) ramp-in of the amplitude over the first period avoids a jerk
                envelope = min((t - self.start) / self.sway_period, 1.0)
                position[1] += self.sway_amplitude * envelope * math.sin(phase)
                velocity[1] = self.sway_amplitude * envelope * math.cos(phase) * 2 * math.pi \
                    / self.sway_period
            return WholeBodyReference(t, position, velocity, self.feet)
        return self.gait.reference(t)


class LipWalk:
    """Reference from the IS-MPC with assigned footsteps (ismpc_core.mpc), run on its LIP.

    The MPC is run open loop on its own exact LIP plant (no feedback from the robot) for an
    evenly spaced straight walk; the resulting CoM trajectory and the plan's footsteps (support
    i lands at t_i, its foot lifts at t_(i+1) + T_ds) are the whole-body reference. This checks
    that the kinematic controller walks the robot at the paper's timing, not the planner.

    Args:
        origin: midpoint of the feet at the start (x, y) [m].
        start: touchdown time of support 1 (walking begins) [s].
        steps, stride, width, step_duration, double_support_duration: the plan.
        com_height: LIP height [m].
    """

    def __init__(self, origin, start, steps, stride, width, step_duration,
                 double_support_duration, com_height):
        from ismpc_core.footsteps import evenly_spaced_plan
        from ismpc_core.mpc import IsMpc, IsMpcConfig

        self.origin = np.asarray(origin, dtype=float)
        self.com_height = com_height
        plan = evenly_spaced_plan(steps, stride=stride, width=width, step_duration=step_duration,
                                  double_support_duration=double_support_duration,
                                  start_time=start, end_standing=True)
        mpc = IsMpc(IsMpcConfig(com_height=com_height), plan)
        state = np.zeros((3, 2))
        dt = mpc.dt
        self.end_time = plan.touchdowns[-1] + 2.0
        times, com, velocity = [0.0], [state[0].copy()], [state[1].copy()]
        t = 0.0
        while t < self.end_time:
            result = mpc.step(state, t)
            control = result.control if result.control is not None else np.zeros(2)
            state = mpc.advance(state, control)
            t += dt
            times.append(t)
            com.append(state[0].copy())
            velocity.append(state[1].copy())
        self._times, self._com, self._velocity = np.array(times), np.array(com), np.array(
            velocity)
        # footsteps: initial feet, then support i >= 1 (support 1 = first foot where it stands)
        half = width / 2.0
        ds = double_support_duration
        supports = [(Side(int(plan.sides[i])), plan.centres[i], plan.touchdowns[i - 1])
                    for i in range(1, len(plan.centres)) if plan.sides[i] >= 0]
        first = supports[0][0]
        other = first.other()
        other_y = half if other is Side.LEFT else -half
        steps_out = [PlannedFootstep(other, self.origin + np.array([0.0, other_y]), 0.0,
                                     -math.inf, supports[0][2] + ds)]
        for i, (side, centre, touchdown) in enumerate(supports):
            if i == 0:
                touchdown = -math.inf
            # lifts when the step after next begins its swing: t_(i+1) + T_ds
            liftoff = supports[i + 1][2] + ds if i + 1 < len(supports) else math.inf
            steps_out.append(PlannedFootstep(side, self.origin + centre, 0.0, touchdown,
                                             liftoff))
        self.footsteps = sorted(steps_out, key=lambda s: s.touchdown)

    def __call__(self, t: float) -> WholeBodyReference:
        x = np.interp(t, self._times, self._com[:, 0])
        y = np.interp(t, self._times, self._com[:, 1])
        vx = np.interp(t, self._times, self._velocity[:, 0])
        vy = np.interp(t, self._times, self._velocity[:, 1])
        plan = tuple(s for s in self.footsteps if s.liftoff > t)
        contact = tuple(s for s in plan if s.touchdown <= t)
        future = tuple(s for s in plan if s.touchdown > t)
        position = np.array([self.origin[0] + x, self.origin[1] + y, self.com_height])
        return WholeBodyReference(t, position, np.array([vx, vy, 0.0]), contact + future)


class Sequence:
    """First reference until `switch`, then the second."""

    def __init__(self, first, second, switch):
        self.first, self.second, self.switch = first, second, switch
        self.end_time = second.end_time

    def __call__(self, t):
        return self.first(t) if t < self.switch else self.second(t)


def run(args) -> dict:
    sim = NaoSim(seed=args.seed, gui=args.gui)
    sample = sim.reset(stiffness=args.initial_stiffness)
    truth = sample.ground_truth
    robot = RobotModel.from_urdf(nao.urdf_path())
    controller = WholeBodyController(robot, WholeBodyConfig(
        swing_apex_height=args.apex_height, control_period=sim.config.lola_cycle))
    torso_yaw = rpy_of(rotation_of_quaternion(truth.torso_orientation))[2]
    estimator = StateEstimator(robot, EstimatorConfig(
        initial_torso_xy=(float(truth.torso_position[0]), float(truth.torso_position[1])),
        initial_yaw=torso_yaw, gravity=sim.config.gravity))
    ramp = StiffnessRamp(duration=args.ramp_duration)
    ramp.start(sample.time, initial=args.initial_stiffness)
    gait = ScriptedGait(steps=args.steps, step_length=args.step_length,
                        shift_duration=args.shift_duration, swing_duration=args.swing_duration,
                        sway_fraction=args.sway_fraction)
    reference = SwayThenStep(truth.left_sole_position[:2], truth.right_sole_position[:2],
                             truth.com_position, start=args.ramp_duration + 1.0,
                             sway_periods=args.sway_periods, sway_period=args.sway_period,
                             sway_amplitude=args.sway_amplitude, com_height=args.com_height,
                             gait=gait)
    if args.lip_walk:
        # after the sway, the robot walks on the IS-MPC's LIP trajectory (paper timing)
        start = reference.sway_end + 1.0
        middle = reference.middle
        walk = LipWalk(middle, start, args.lip_steps, args.stride,
                       float(np.linalg.norm(reference.left - reference.right)),
                       args.step_duration, args.double_support_duration, args.com_height)
        reference = Sequence(reference, walk, start - 0.5)
    hold = sample.sensors.joint_positions.copy()
    indexes = list(range(nao.NUM_LOLA_JOINTS))
    log = {'t': [], 'com_true': [], 'com_est': [], 'vel_true': [], 'vel_est': [], 'com_ref': [],
           'torso_true': [], 'torso_est': [], 'wbc_time': [], 'est_time': [], 'status': []}
    statuses: dict[str, int] = {}
    while sample.time < reference.end_time and not sample.fall.fell:
        t = sample.time
        sensors = sample.sensors
        if not ramp.done(t):
            sim.apply_joint_stiffnesses(indexes, [ramp.value(t)] * len(indexes))
            sim.apply_joint_positions(indexes, hold.tolist())
        else:
            if ramp.value(t) != sim.lola.urdf_stiffnesses().min():
                sim.apply_joint_stiffnesses(indexes, [ramp.target] * len(indexes))
            ref = reference(t)
            command = controller.step(sensors.joint_positions, ref, t)
            statuses[command.status.name] = statuses.get(command.status.name, 0) + 1
            log['wbc_time'].append(command.compute_time)
            log['com_ref'].append(ref.com_position)
            sim.apply_joint_positions(indexes, command.joint_positions.tolist())
        start = time.perf_counter()
        estimate = estimator.update(EstimatorInput(sensors.joint_positions, sensors.accelerometer,
                                                   sensors.gyroscope, sensors.fsr, sensors.angle),
                                    t)
        log['est_time'].append(time.perf_counter() - start)
        truth = sample.ground_truth
        log['t'].append(t)
        log['com_true'].append(truth.com_position)
        log['vel_true'].append(truth.com_velocity)
        log['com_est'].append(estimate.com_position)
        log['vel_est'].append(estimate.com_velocity)
        log['torso_true'].append(truth.torso_position)
        log['torso_est'].append(estimate.torso_position)
        sample = sim.step_cycle()
    sim.close()
    final_plan = reference(sample.time).footsteps
    final = {s.side: s.position for s in final_plan if s.liftoff == math.inf}
    truth = sample.ground_truth
    sole_drift = max(
        float(np.linalg.norm(truth.left_sole_position[:2] - final.get(Side.LEFT, np.nan))),
        float(np.linalg.norm(truth.right_sole_position[:2] - final.get(Side.RIGHT, np.nan))))

    com_true, com_est = np.array(log['com_true']), np.array(log['com_est'])
    vel_true, vel_est = np.array(log['vel_true']), np.array(log['vel_est'])
    torso_error = np.linalg.norm(np.array(log['torso_est']) - np.array(log['torso_true']), axis=1)
    position_error = np.linalg.norm(com_est - com_true, axis=1)
    velocity_error = np.linalg.norm(vel_est - vel_true, axis=1)
    n_ref = len(log['com_ref'])
    # CoM tracking: the true CoM against the reference it was commanded with (lagged one cycle)
    tracking = np.linalg.norm(com_true[-n_ref + 1:] - np.array(log['com_ref'])[:-1], axis=1) \
        if n_ref > 1 else np.zeros(1)
    wbc, est = np.array(log['wbc_time']) * 1e3, np.array(log['est_time']) * 1e3
    return {
        'fell': bool(sample.fall.fell), 'fall_time': sample.fall.fall_time,
        'fall_reason': sample.fall.reason, 'sim_time': float(sample.time),
        'steps': args.steps, 'step_length': args.step_length,
        'controller_status_counts': statuses,
        'com_tracking_error_max': float(tracking.max()),
        'com_tracking_error_rms': float(np.sqrt(np.mean(tracking ** 2))),
        'estimator_com_error_max': float(position_error.max()),
        'estimator_com_error_rms': float(np.sqrt(np.mean(position_error ** 2))),
        'estimator_com_velocity_error_rms': float(np.sqrt(np.mean(velocity_error ** 2))),
        'estimator_com_velocity_error_max': float(velocity_error.max()),
        'estimator_torso_error_max': float(torso_error.max()),
        'final_com_true': com_true[-1].tolist(), 'final_com_estimate': com_est[-1].tolist(),
        'final_sole_vs_plan_max': sole_drift,
        'wbc_ms_p50': float(np.percentile(wbc, 50)), 'wbc_ms_p99': float(np.percentile(wbc, 99)),
        'wbc_ms_max': float(wbc.max()),
        'estimator_ms_p50': float(np.percentile(est, 50)),
        'estimator_ms_p99': float(np.percentile(est, 99)),
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--gui', action='store_true')
    parser.add_argument('--steps', type=int, default=6)
    parser.add_argument('--step-length', type=float, default=0.0, help='[m]')
    parser.add_argument('--shift-duration', type=float, default=0.8, help='[s]')
    parser.add_argument('--swing-duration', type=float, default=0.5, help='[s]')
    parser.add_argument('--sway-fraction', type=float, default=0.85)
    parser.add_argument('--sway-periods', type=int, default=2)
    parser.add_argument('--sway-period', type=float, default=2.0, help='[s]')
    parser.add_argument('--sway-amplitude', type=float, default=0.035, help='[m]')
    parser.add_argument('--com-height', type=float, default=0.26, help='[m]')
    parser.add_argument('--apex-height', type=float, default=0.02, help='[m]')
    parser.add_argument('--initial-stiffness', type=float, default=0.3)
    parser.add_argument('--ramp-duration', type=float, default=0.5, help='[s]')
    parser.add_argument('--lip-walk', action='store_true',
                        help='after the sway, walk on the IS-MPC LIP trajectory instead of '
                        'the scripted quasi-static steps')
    parser.add_argument('--lip-steps', type=int, default=12)
    parser.add_argument('--stride', type=float, default=0.024, help='[m] (0.08 m/s)')
    parser.add_argument('--step-duration', type=float, default=0.3, help='[s]')
    parser.add_argument('--double-support-duration', type=float, default=0.1, help='[s]')
    parser.add_argument('--json', help='also write the results to this file')
    args = parser.parse_args(argv)
    results = run(args)
    for key, value in results.items():
        text = f'{value:.4f}' if isinstance(value, float) else str(value)
        print(f'{key:36s} {text}')
    if args.json:
        with open(args.json, 'w', encoding='utf-8') as handle:
            json.dump(results, handle, indent=2)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
