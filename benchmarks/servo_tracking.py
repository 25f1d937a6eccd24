"""How closely the simulated NAO's leg servos follow their targets in a walk (a benchmark).

Walks a scenario in the standalone runtime with the physics in this process (`ismpc walk
--plant pybullet`, deterministic) and compares, every LoLA cycle after the first 2 s, the
retained position target of each leg joint (hip roll and pitch, knee, ankle pitch and roll,
both legs: what the servos followed during the cycle) with its measured position at the
cycle's end. Prints the RMS and largest error over the ten joints [mrad], and for LKneePitch
the shift of the measured trace, in whole cycles, that fits the target best, with the RMS
error at that shift and at none. A physics change that keeps these is a servo that tracks as
before. Prints; no asserts.

    python benchmarks/servo_tracking.py [--scenario config/scenarios/straight.yaml]
"""

import argparse
import json
from pathlib import Path
import sys
import tempfile

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this tree, not an installed copy

from ismpc_core.scenario import load_scenario
from ismpc_ros.runs import standalone
from ismpc_sim_bridge import model, physics

REPO = Path(__file__).resolve().parents[1]
SETTLE = 2.0  # [s] left out: standing up and the first step
LEGS = [model.LOLA_INDEX[f'{side}{joint}'] for side in 'LR'
        for joint in ('HipRoll', 'HipPitch', 'KneePitch', 'AnkleRoll', 'AnklePitch')]
KNEE = model.LOLA_INDEX['LKneePitch']


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--scenario', default=str(REPO / 'config/scenarios/straight.yaml'))
    args = parser.parse_args()
    targets, measured = [], []
    step_cycle = physics.NaoSim.step_cycle

    def recording_step_cycle(sim):
        target = sim.lola.positions  # retained for this cycle (a copy)
        sample = step_cycle(sim)
        targets.append(target)
        measured.append(sample.sensors.joint_positions.copy())
        return sample

    physics.NaoSim.step_cycle = recording_step_cycle
    with tempfile.TemporaryDirectory() as out:
        summary = standalone.run_walk(load_scenario(args.scenario), out, plant='pybullet',
                                plots=False, physics_process=False)
    physics.NaoSim.step_cycle = step_cycle
    start = int(round(SETTLE / 0.012))
    target, actual = np.array(targets)[start:], np.array(measured)[start:]
    error = (actual - target)[:, LEGS]
    knee_rms = {}
    for shift in range(8):
        a, b = target[:len(target) - shift, KNEE], actual[shift:, KNEE]
        knee_rms[shift] = float(np.sqrt(np.mean((b - a) ** 2)))
    best = min(knee_rms, key=knee_rms.get)
    result = {'scenario': args.scenario, 'fell': summary['fell'],
              'leg_rms_error_mrad': 1e3 * float(np.sqrt(np.mean(error ** 2))),
              'leg_max_error_mrad': 1e3 * float(np.max(np.abs(error))),
              'knee_best_shift_cycles': best, 'knee_rms_at_best_shift_mrad': 1e3 * knee_rms[best],
              'knee_rms_unshifted_mrad': 1e3 * knee_rms[0]}
    print(json.dumps(result, indent=1))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
