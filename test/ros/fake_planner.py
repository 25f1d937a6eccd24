"""A tiny stand-in for ismpc_core.planner with the same API, for node tests.

It "plans" by putting the ZMP under the CoM moved by the commanded velocity over one period,
which keeps the LIP plant bounded; it records what it was called with.
"""

from dataclasses import asdict, dataclass, field

import numpy as np

from ismpc_core.errors import ConfigError
from ismpc_core.types import (
    Phase,
    PlannedFootstep,
    PlannerOutput,
    PlannerStatus,
    Side,
)


@dataclass(frozen=True)
class FakeConfig:
    """The fields the node uses, validated like the real config."""

    sampling_period: float = field(default=0.01, metadata={'minimum': 0.001, 'maximum': 0.1})
    com_height: float = 0.26
    step_duration: float = 0.3
    horizon_steps: int = 20
    solver: str = 'osqp'
    # the command limits the node saturates cmd_vel with (GaitPlannerConfig's defaults)
    max_forward_velocity: float = 0.15
    max_backward_velocity: float = 0.15
    max_lateral_velocity: float = 0.08
    max_yaw_rate: float = 0.6

    def __post_init__(self):
        if not self.sampling_period > 0:
            raise ConfigError('sampling_period', 'must be positive')
        if self.horizon_steps < 2:
            raise ConfigError('horizon_steps', f'must be at least 2, got {self.horizon_steps}')

    @classmethod
    def from_dict(cls, values: dict) -> 'FakeConfig':
        unknown = set(values) - set(asdict(cls()))
        if unknown:
            raise ConfigError(sorted(unknown)[0], 'unknown field')
        return cls(**values)


class FakePlanner:
    """Records resets and steps; outputs a plausible PlannerOutput."""

    def __init__(self, config: FakeConfig):
        self.config = config
        self.resets = []
        self.steps = []
        self.references = []
        self.urgent = []  # step()'s urgent per tick (a silent teleop, a lost estimate)
        self.status = PlannerStatus.OK

    def reset(self, time, com_position_xy, yaw=0.0):
        self.resets.append((time, np.array(com_position_xy, dtype=float), yaw))

    def step(self, observation, reference, time, urgent=False):
        self.steps.append((time, observation))
        self.references.append(reference)
        self.urgent.append(bool(urgent))
        dt = self.config.sampling_period
        ref = reference
        velocity = np.array([ref.vx, ref.vy])
        if observation is None:  # planning on from its own prediction (a stale estimate)
            last = self.steps[-2][1] if len(self.steps) > 1 else None
            self._own = getattr(self, '_own', np.zeros(2) if last is None else
                                np.asarray(last.com_position, dtype=float))
            com = self._own + velocity * dt
        else:
            com = observation.com_position + velocity * dt
        self._own = com
        n = self.config.horizon_steps
        times = time + dt * np.arange(1, n + 1)
        prediction = com + np.outer(np.arange(n), velocity * dt)
        feet = [PlannedFootstep(Side.LEFT, com + [0.0, 0.05], 0.0, time - 0.1, time + 0.2),
                PlannedFootstep(Side.RIGHT, com + [0.05, -0.05], 0.0, time + 0.3, np.inf)]
        return PlannerOutput(
            time=time, com_position=np.array([com[0], com[1], self.config.com_height]),
            com_velocity=np.array([velocity[0], velocity[1], 0.0]),
            com_acceleration=np.zeros(3), zmp=com.copy(), phase=Phase.DOUBLE_STANCE,
            footsteps=feet, prediction_times=times, com_prediction=prediction,
            zmp_prediction=prediction.copy(), status=self.status, solve_time=1e-4,
            tick_time=2e-4, iterations=5, cost=1.5, stability_residual=1e-9)
