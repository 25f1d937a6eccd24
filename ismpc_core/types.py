"""Plain data exchanged between the core and its users (nodes, CLI, tests).

These are the only core types the ROS layer converts to and from messages. Arrays are numpy
float arrays; positions are in the fixed `odom` frame, x forward, y left, z up.
"""

from dataclasses import KW_ONLY, dataclass, field
import enum
import math

import numpy as np


class Side(enum.IntEnum):
    """Foot side; values match ismpc/Footstep LEFT/RIGHT."""

    LEFT = 0
    RIGHT = 1

    def other(self) -> 'Side':
        return Side.RIGHT if self is Side.LEFT else Side.LEFT


class Phase(enum.IntEnum):
    """Support phase; values match ismpc/FootstepPlan (and biped_interfaces/Phase)."""

    LEFT_STANCE = 0
    RIGHT_STANCE = 1
    DOUBLE_STANCE = 2


class PlannerStatus(enum.IntEnum):
    """Planner tick outcome; values match ismpc/MpcStatus."""

    OK = 0
    INACCURATE = 1
    FALLBACK = 2
    STOPPED = 3


@dataclass(frozen=True)
class VelocityReference:
    """Walking velocity command, as a geometry_msgs/Twist carries it.

    Attributes:
        vx: forward velocity in the robot's heading frame [m/s].
        vy: lateral velocity in the robot's heading frame [m/s].
        wz: yaw rate [rad/s].
    """

    vx: float = 0.0
    vy: float = 0.0
    wz: float = 0.0


@dataclass(frozen=True)
class MeasuredFeet:
    """Where the feet are and which are on the ground, as the state estimator measures them.

    Attributes:
        left: left sole centre and heading (x, y, yaw) in odom [m, m, rad].
        right: right sole centre and heading (x, y, yaw) in odom.
        left_contact: the left foot carries load (the estimator's FSR contact).
        right_contact: the right foot carries load.
        stamp: when they were measured [s], on the planner's clock.
        left_touchdown: when the left foot last came down (its load rose) [s], for a foot on
            the ground; NaN: in the air, or not known.
        right_touchdown: the same for the right foot.
    """

    left: tuple[float, float, float]
    right: tuple[float, float, float]
    left_contact: bool
    right_contact: bool
    stamp: float | None = None
    left_touchdown: float = math.nan
    right_touchdown: float = math.nan

    def sole(self, side: Side) -> tuple[float, float, float]:
        return self.left if side is Side.LEFT else self.right

    def contact(self, side: Side) -> bool:
        return self.left_contact if side is Side.LEFT else self.right_contact

    def touchdown(self, side: Side) -> float:
        return self.left_touchdown if side is Side.LEFT else self.right_touchdown


@dataclass(frozen=True)
class PlannerObservation:
    """What the planner measures each tick (the velocity command is step()'s own argument).

    zmp, stamp and heading are given by keyword.

    Attributes:
        com_position: CoM (x, y) in odom [m].
        com_velocity: CoM (vx, vy) in odom [m/s].
        zmp: measured or previously commanded ZMP (x, y) in odom [m]; None = use the planner's
            own ZMP (the usual choice: the ZMP is a state of the planner's model).
        stamp: when the CoM position and velocity were measured [s], on the clock of the
            step's `time`; None = at the step's time. An older stamp (a loop delay) is
            predicted forward to the step's time (GaitPlanner, `delay_compensation`).
        heading: measured torso yaw in odom [rad] (e.g. the estimator's gyro-integrated yaw);
            None = not measured (GaitPlanner's `heading_feedback_gain` then does nothing).
        feet: the measured feet (None = not measured: the planner's own footsteps stand for
            where the feet are). With them the planner re-anchors its support foot at each
            touchdown (`ismpc_core.gait.GaitSchedule.anchor`).
    """

    com_position: np.ndarray
    com_velocity: np.ndarray
    _: KW_ONLY
    zmp: np.ndarray | None = None
    stamp: float | None = None
    heading: float | None = None
    feet: MeasuredFeet | None = None


@dataclass(frozen=True)
class PlannedFootstep:
    """One foot placement with its timing.

    Attributes:
        side: which foot.
        position: sole centre (x, y) on the ground, odom [m].
        yaw: sole heading in odom [rad].
        touchdown: time the foot lands here [s] (may be in the past for the support foot).
        liftoff: time it leaves again [s] (inf when it will not leave within the plan).
    """

    side: Side
    position: np.ndarray
    yaw: float
    touchdown: float
    liftoff: float


def planned_footstep(side: Side, position: np.ndarray, yaw: float, touchdown: float,
                     liftoff: float) -> PlannedFootstep:
    """PlannedFootstep(side, position, yaw, touchdown, liftoff), field for field the same
    object, without the frozen dataclass's __init__ (one object.__setattr__ per field: half
    the cost of the footsteps a planner tick reports, up to S + 2 of them). The arguments are
    taken as they are (the caller gives the types of the fields)."""
    step = _new_object(PlannedFootstep)
    step.__dict__.update(side=side, position=position, yaw=yaw, touchdown=touchdown,
                         liftoff=liftoff)
    return step


_new_object = object.__new__


@dataclass
class PlannerOutput:
    """Everything one planner tick produces.

    Attributes:
        time: the control instant t_k [s].
        com_position: CoM reference (x, y, z) for t_k + delta, odom [m] (z = the LIP height).
        com_velocity: CoM velocity reference (x, y, z) [m/s].
        com_acceleration: CoM acceleration (x, y, z) of the LIP [m/s^2].
        zmp: ZMP reference (x, y) [m].
        phase: support phase at the control instant.
        footsteps: current support foot (both in double support, the one lifting first),
            then the planned steps in order.
        prediction_times: times of the predicted samples [s], shape (N,).
        com_prediction: predicted CoM (x, y) over the horizon, shape (N, 2).
        zmp_prediction: predicted ZMP (x, y) over the horizon, shape (N, 2).
        status: solver outcome of this tick.
        solve_time: solver-only time [s].
        tick_time: whole planner tick time [s].
        iterations: solver iterations.
        cost: QP objective value.
        stability_residual: |lhs - rhs| of the stability constraint, worst axis [m].
        message: human-readable detail (empty when all is well).
        reference: the reference actually used (after validation and saturation).
        com_divergence: [m] how far the measured CoM was from the planner's own (the
            deviation the feedback compares, before its dead band); beyond
            `replan_divergence` the plan restarts from the measured state.
        support_divergence: [m] how far the measured support foot was from the planned one
            when the planner last re-anchored it (0 without measured feet).
    """

    time: float
    com_position: np.ndarray
    com_velocity: np.ndarray
    com_acceleration: np.ndarray
    zmp: np.ndarray
    phase: Phase
    footsteps: list[PlannedFootstep]
    prediction_times: np.ndarray
    com_prediction: np.ndarray
    zmp_prediction: np.ndarray
    status: PlannerStatus
    solve_time: float
    tick_time: float
    iterations: int
    cost: float
    stability_residual: float
    message: str = ''
    reference: VelocityReference = field(default_factory=VelocityReference)
    com_divergence: float = 0.0
    support_divergence: float = 0.0
