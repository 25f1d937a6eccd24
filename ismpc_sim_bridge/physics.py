"""The ROS-free NAO simulator core: PyBullet physics stepped in 12 ms LoLA cycles.

:class:`NaoSim` owns one PyBullet world (DIRECT by default, real-time off, fixed physics step)
holding a flat ground and the NAO model of :mod:`ismpc_sim_bridge.model`. Each call of
:meth:`NaoSim.step_cycle` re-applies the retained LoLA commands (:mod:`ismpc_sim_bridge.lola`),
advances one LoLA cycle of physics substeps and returns a :class:`SimSample`: the sensor readings
of docs/interface.md section 1 (with seeded noise), the ground truth of its section 2 and the fall
status of docs/outputs.md. The ROS bridge node only converts these to messages.
"""

from dataclasses import dataclass, field
import math
from pathlib import Path
import tempfile

import numpy as np

from ismpc_sim_bridge.quiet import c_output_silenced

with c_output_silenced():  # PyBullet prints its build time on import
    import pybullet
    from pybullet_utils import bullet_client

from ismpc_sim_bridge import model
from ismpc_sim_bridge.lola import LolaCommandState
from ismpc_sim_bridge.model.posture import DEFAULT_COM_HEIGHT, standing_posture
from ismpc_sim_bridge.model.urdf import write_urdf

STANDARD_GRAVITY = 9.80665  # [m/s^2], the unit of the FSR readings (kg)


@dataclass(frozen=True)
class NaoSimConfig:
    """Parameters of the simulator.

    Attributes:
        physics_dt: Physics step [s] (at most 2 ms; the LoLA cycle must be a whole number of
            steps). 2 ms (6 steps a LoLA cycle) with 30 solver iterations costs about 0.63x
            the CPU of 1 ms with 15 (standing, same run) and rests a loaded leg joint 1.78 mrad
            from its target (1 ms: 2.11 at 15 iterations, 1.79 at 20; the dead band is 1.5);
            at 15 iterations a 2 ms step leaves 3.45 mrad and the hip yaw-pitch pair 0.34 mrad
            apart, hence the iterations. The soft contacts are the same spring and damper at
            any step (Bullet turns stiffness and damping into the step's ERP and CFM). The
            walks, pushes and servo tests before and after are in docs/simulation-fidelity.md.
        lola_cycle: LoLA cycle [s] (12 ms on the real robot).
        gravity: Gravity magnitude [m/s^2].
        solver_iterations: Bullet constraint solver iterations per step. At the 2 ms step,
            30 (see physics_dt). At 1 ms, 15 tracked a loaded servo as 50 do (a 0.1 rad
            crouch of both knees standing: within 0.05 mrad; 12 left 1.4 mrad, 10 left 3.5).
            Foot slip is not converged at any of these: at 1 ms the straight scenario's 20 s
            walk ended with a heading of -0.004, 0.045, 0.086 and 0.012 rad at 15, 20, 30 and
            50 iterations.
        contact_stiffness: Stiffness of each robot-ground contact point [N/m], or 0 for Bullet's
            rigid contacts; finite stiffness makes the load split over the sole determinate
            (rigid contacts spread the weight arbitrarily over the corners).
        contact_damping: Damping of each contact point [N s/m].
        standing_com_height: CoM height of the initial standing posture [m].
        initial_stiffness: Stiffness of every joint after a reset, in [0, 1].
        servo_time_constant: Time constant of the position servos [s]: an error e is closed at
            the speed e / servo_time_constant, within the torque the motor has (see
            :meth:`NaoSim._servo_legs`). An assumption (no published NAO step response):
            0.02 s, with 12 ms LoLA cycles and the bridge's one-cycle command latency, puts the
            measured joint about 3 cycles behind its command, as SPL teams describe the NAO.
        servo_dead_band: Dead band of the leg joints' position servos [rad]: an error within it
            gets no torque, so a loaded joint rests this far from its target (backlash of the
            gear train and the quantisation of its 12-bit encoder: 2 pi / 4096 = 1.5 mrad).
            An assumption; its effect is measured in docs/history.md (the model's changes).
        gear_efficiency: eta of the leg gearboxes: a leg joint's torque is at most
            ``stiffness x effort`` (the firmware's current limit, scaled by the LoLA stiffness
            as NAOqi documents it: a fraction of the maximum current) and at most
            ``eta tau_stall (1 - |omega| / omega_0)``, its DC motor's speed-torque line
            (:data:`ismpc_sim_bridge.model.LEG_MOTORS`). An assumption: 0.7, a multi-stage
            spur gear train's typical efficiency; its effect is measured in docs/history.md.
        continuous_torque_factor: 0 (default) or a cap of every leg joint's torque at this
            multiple of its motor's nominal continuous torque (2.47 or 1.61 N m at the joint):
            a stand-in for the thermal protection of a robot that has been walking a while.
        joint_friction: Coulomb friction torque of every joint's gearbox [N m]: a limp joint
            (stiffness 0) still resists motion with this torque, as the real NAO's gears do.
        foot_friction: Coulomb friction coefficient of the feet on the ground (Bullet
            multiplies the two bodies' coefficients; the ground's is 1). 0.7: NAO soles on
            carpet (the SPL team data of model/table.py); 1.0 was this model's old value.
        link_friction: Friction coefficient of the other links on the ground.
        joint_position_noise: Standard deviation of the joint encoder noise [rad].
        accelerometer_noise: Standard deviation of the accelerometer noise [m/s^2].
        gyroscope_noise: Standard deviation of the gyroscope noise [rad/s].
        gyroscope_bias: Constant offset of the gyroscope, IMU axes [rad/s] (0: an ideal
            gyro; a real one has one, which the state estimator measures while standing).
        angle_noise: Standard deviation of the torso angle noise [rad].
        fsr_noise: Standard deviation of the noise of each FSR cell [kg] (readings stay >= 0).
        fall_tilt: Fall when the torso tilt (angle of its z axis from vertical) exceeds this [rad].
        fall_height_fraction: Fall when the torso height drops below this fraction of the
            nominal height.
        nominal_torso_height: Nominal (walking) torso height above the ground [m]; None = the
            torso height of the standing posture.
        hold_force: The hand of a limp start (`NaoSim.reset` with ``hold``): the largest force
            (and torque, in N m) it holds the torso with [N]. A limp NAO that nobody holds
            falls flat within half a second (its joints only have their gearbox friction), so
            on the robot a person holds it by the torso while the driver starts
            (docs/real-nao-v6.md); 200 N is four times the robot's weight.
        hold_sag: How far the hand lets the limp robot sink (torso lowered from the standing
            posture, upright, x, y and yaw kept) [m]: the knees and hips give way under it.
        hold_sag_time: Over how long it sinks, from the reset [s].
        hold_release_stiffness: The hand lets go at the first cycle boundary at which every
            leg joint's commanded stiffness is at least this (the robot carries itself).
    """

    physics_dt: float = 0.002
    lola_cycle: float = 0.012
    gravity: float = 9.81
    solver_iterations: int = 30
    contact_stiffness: float = 1e5
    contact_damping: float = 1000.0
    standing_com_height: float = DEFAULT_COM_HEIGHT
    initial_stiffness: float = 1.0
    servo_time_constant: float = 0.02
    servo_dead_band: float = 0.0015
    gear_efficiency: float = 0.7
    continuous_torque_factor: float = 0.0
    joint_friction: float = 0.05
    foot_friction: float = 0.7
    link_friction: float = 0.8
    joint_position_noise: float = 2e-4
    accelerometer_noise: float = 0.02
    gyroscope_noise: float = 0.002
    gyroscope_bias: tuple[float, float, float] = (0.0, 0.0, 0.0)
    angle_noise: float = 0.001
    fsr_noise: float = 0.005
    fall_tilt: float = 0.5
    fall_height_fraction: float = 0.6
    nominal_torso_height: float | None = None
    hold_force: float = 200.0
    hold_sag: float = 0.03
    hold_sag_time: float = 0.5
    hold_release_stiffness: float = 0.8

    def __post_init__(self):
        if not 0.0 < self.physics_dt <= 0.002:
            raise ValueError(f'physics_dt: must be in (0, 0.002] s, got {self.physics_dt}')
        ratio = self.lola_cycle / self.physics_dt
        if not (self.lola_cycle > 0.0 and abs(ratio - round(ratio)) < 1e-6 and round(ratio) >= 1):
            raise ValueError(f'lola_cycle: must be a positive multiple of physics_dt, got '
                             f'{self.lola_cycle} s with physics_dt {self.physics_dt} s')
        if not self.gravity > 0.0:
            raise ValueError(f'gravity: must be > 0, got {self.gravity}')
        if self.solver_iterations < 1:
            raise ValueError(f'solver_iterations: must be >= 1, got {self.solver_iterations}')
        if not 0.15 <= self.standing_com_height <= 0.3:
            raise ValueError(f'standing_com_height: must be in [0.15, 0.3] m, got '
                             f'{self.standing_com_height}')
        if not 0.0 <= self.initial_stiffness <= 1.0:
            raise ValueError(f'initial_stiffness: must be in [0, 1], got {self.initial_stiffness}')
        if not self.servo_time_constant >= self.physics_dt:
            raise ValueError(f'servo_time_constant: must be >= physics_dt, got '
                             f'{self.servo_time_constant}')
        if not (self.contact_stiffness >= 0.0 and self.contact_damping > 0.0):
            raise ValueError('contact_stiffness: contact stiffness must be >= 0 (0 = rigid) and '
                             'damping > 0')
        if not 0.0 < self.gear_efficiency <= 1.0:
            raise ValueError(f'gear_efficiency: must be in (0, 1], got {self.gear_efficiency}')
        for name in ('joint_friction', 'foot_friction', 'link_friction', 'joint_position_noise',
                     'accelerometer_noise', 'gyroscope_noise', 'angle_noise', 'fsr_noise',
                     'servo_dead_band', 'continuous_torque_factor'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f'{name}: must be finite and >= 0, got {value}')
        if len(self.gyroscope_bias) != 3 or not all(
                isinstance(v, (int, float)) and math.isfinite(v) for v in self.gyroscope_bias):
            raise ValueError(f'gyroscope_bias: must be three finite numbers [rad/s], got '
                             f'{self.gyroscope_bias!r}')
        if not 0.0 < self.fall_tilt < math.pi:
            raise ValueError(f'fall_tilt: must be in (0, pi) rad, got {self.fall_tilt}')
        if not 0.0 < self.fall_height_fraction < 1.0:
            raise ValueError(f'fall_height_fraction: must be in (0, 1), got '
                             f'{self.fall_height_fraction}')
        for name in ('hold_force', 'hold_sag', 'hold_sag_time'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f'{name}: must be finite and >= 0, got {value}')
        if not 0.0 < self.hold_release_stiffness <= 1.0:
            raise ValueError(f'hold_release_stiffness: must be in (0, 1], got '
                             f'{self.hold_release_stiffness}')
        if self.nominal_torso_height is not None and not self.nominal_torso_height > 0.0:
            raise ValueError(f'nominal_torso_height: must be > 0 m, got '
                             f'{self.nominal_torso_height}')

    @property
    def substeps(self) -> int:
        """Physics steps per LoLA cycle."""
        return int(round(self.lola_cycle / self.physics_dt))


@dataclass(frozen=True)
class LolaSensors:
    """One LoLA cycle of sensor readings (docs/interface.md section 1). Arrays are float64.

    Attributes:
        joint_positions: (25,) measured joint positions, LoLA order [rad].
        joint_stiffnesses: (25,) applied stiffnesses, LoLA order, in [0, 1].
        joint_velocities: (25,) joint velocities [rad/s] (sim extra for ``joint_states``).
        joint_efforts: (25,) motor torques [N m] (sim extra for ``joint_states``).
        fsr: (8,) FSR cell loads [kg], in :data:`ismpc_sim_bridge.model.FSR_FIELD_NAMES` order
            (l front_left, front_right, back_left, back_right, then r).
        accelerometer: (3,) specific force in the IMU frame [m/s^2] (+g on z standing).
        gyroscope: (3,) angular velocity of the torso in the IMU frame, its mean over the cycle
            (the rotation of the cycle over its duration, as an integrating MEMS gyro reports
            it; see `NaoSim._read`) [rad/s].
        angle: (2,) torso roll and pitch [rad].
        imu_orientation: (4,) orientation of the IMU frame in the world, quaternion (x, y, z, w)
            (noise-free; the real robot does not publish it).
    """

    joint_positions: np.ndarray
    joint_stiffnesses: np.ndarray
    joint_velocities: np.ndarray
    joint_efforts: np.ndarray
    fsr: np.ndarray
    accelerometer: np.ndarray
    gyroscope: np.ndarray
    angle: np.ndarray
    imu_orientation: np.ndarray

    def fsr_fields(self) -> dict[str, float]:
        """FSR readings keyed by the nao_lola_sensor_msgs/FSR field names [kg]."""
        return {name: float(v) for name, v in zip(model.FSR_FIELD_NAMES, self.fsr)}


@dataclass(frozen=True)
class GroundTruth:
    """The true state (docs/interface.md section 2), world (= ``odom``) frame, noise-free.

    Attributes:
        torso_position: (3,) torso frame origin [m].
        torso_orientation: (4,) torso orientation, quaternion (x, y, z, w).
        torso_linear_velocity: (3,) velocity of the torso frame origin, world axes [m/s].
        torso_angular_velocity: (3,) torso angular velocity, world axes [rad/s].
        com_position: (3,) whole-body CoM [m].
        com_velocity: (3,) whole-body CoM velocity [m/s].
        com_acceleration: (3,) CoM acceleration averaged over the last cycle [m/s^2].
        cop: (3,) centre of pressure of all ground contacts averaged over the cycle [m], or None
            without contact.
        left_sole_position: (3,) l_sole frame origin [m].
        left_sole_orientation: (4,) l_sole orientation (x, y, z, w).
        right_sole_position: (3,) r_sole frame origin [m].
        right_sole_orientation: (4,) r_sole orientation (x, y, z, w).
        left_normal_force: Ground normal force on the left foot, cycle average [N].
        right_normal_force: Ground normal force on the right foot, cycle average [N].
        contact_links: Names of the links touching the ground during the cycle.
    """

    torso_position: np.ndarray
    torso_orientation: np.ndarray
    torso_linear_velocity: np.ndarray
    torso_angular_velocity: np.ndarray
    com_position: np.ndarray
    com_velocity: np.ndarray
    com_acceleration: np.ndarray
    cop: np.ndarray | None
    left_sole_position: np.ndarray
    left_sole_orientation: np.ndarray
    right_sole_position: np.ndarray
    right_sole_orientation: np.ndarray
    left_normal_force: float
    right_normal_force: float
    contact_links: tuple[str, ...]


@dataclass(frozen=True)
class FallStatus:
    """Fall detection of docs/outputs.md (latched: once fallen, stays fallen until reset).

    Attributes:
        fell: Whether the robot has fallen since the last reset.
        fall_time: Sim time of the first fall [s], or None.
        reason: Why ('tilt', 'height', 'contact:<link>'), empty if not fallen.
    """

    fell: bool = False
    fall_time: float | None = None
    reason: str = ''


@dataclass(frozen=True)
class SimSample:
    """What one LoLA cycle produces.

    Attributes:
        time: Sim time at the end of the cycle [s].
        sensors: Sensor readings (section 1).
        ground_truth: Ground truth (section 2).
        fall: Fall status (section 5).
    """

    time: float
    sensors: LolaSensors
    ground_truth: GroundTruth
    fall: FallStatus


@dataclass
class _Push:
    link_index: int
    force: np.ndarray
    end_time: float


@dataclass
class _CycleAccumulator:
    """Contact quantities summed over the substeps of one cycle (Python floats: they are
    summed a few values at a time, where numpy's per-element overhead dominates)."""

    fsr_newton: list = field(default_factory=lambda: [0.0] * 8)
    cop_moment: list = field(default_factory=lambda: [0.0] * 3)
    normal_total: float = 0.0
    foot_force: list = field(default_factory=lambda: [0.0] * 2)
    contact_links: set = field(default_factory=set)
    steps: int = 0


# the LoLA indexes of the leg joints (the hand of a limp start lets go once they are all stiff)
_LEG_LOLA_INDEXES = np.array([i for i, name in enumerate(model.LOLA_JOINT_NAMES)
                              if any(part in name for part in ('Hip', 'Knee', 'Ankle'))])


def fall_reason(torso_rotation: np.ndarray, torso_height: float, nominal_torso_height: float,
                non_foot_contacts, max_tilt: float = 0.5, height_fraction: float = 0.6) -> str:
    """The fall test of docs/outputs.md.

    Args:
        torso_rotation: (3, 3) torso orientation in the world.
        torso_height: Torso frame height above the ground [m].
        nominal_torso_height: Nominal walking torso height [m].
        non_foot_contacts: Names of links other than the feet touching the ground.
        max_tilt: Largest torso tilt (angle of its z axis from vertical) that is no fall [rad].
        height_fraction: Fall below this fraction of the nominal torso height.

    Returns:
        '' if not fallen, else 'tilt', 'height' or 'contact:<links>'.
    """
    tilt = math.acos(max(-1.0, min(1.0, float(torso_rotation[2, 2]))))
    if tilt > max_tilt:
        return 'tilt'
    if torso_height < height_fraction * nominal_torso_height:
        return 'height'
    if non_foot_contacts:
        return 'contact:' + ','.join(sorted(non_foot_contacts))
    return ''


class _BoundClient:
    """A BulletClient whose functions are bound once.

    BulletClient builds a new ``functools.partial`` on every attribute access; the physics
    loop makes about 70 calls a LoLA cycle, so the bound functions are kept.
    """

    def __init__(self, client: bullet_client.BulletClient):
        self._bullet = client

    def __getattr__(self, name: str):
        function = getattr(self._bullet, name)
        setattr(self, name, function)  # later lookups find it without __getattr__
        return function


def validate_push(force, duration: float, link: str, link_names) -> np.ndarray:
    """Check a push request (see :meth:`NaoSim.push`) without a simulator.

    Args:
        force: (3,) force in the world frame [N].
        duration: [s], finite and >= 0.
        link: '' (the torso) or one of `link_names`.
        link_names: The links that can be pushed (:attr:`NaoSim.link_names`).

    Returns:
        The force as a (3,) float array.

    Raises:
        ValueError: On an unknown link, a negative or non-finite duration or a bad force.
    """
    if link != '' and link not in link_names:
        raise ValueError(f'link: unknown link {link!r}; known: {tuple(link_names)}')
    force = np.asarray(force, dtype=float).reshape(-1)
    if force.shape[0] != 3 or not np.all(np.isfinite(force)):
        raise ValueError('force: need 3 finite values [N]')
    if not (math.isfinite(duration) and duration >= 0.0):
        raise ValueError(f'duration: must be finite and >= 0 s, got {duration}')
    return force


def dc_motor_torque_limit(current_limit, speed, line_torque, no_load_speed,
                          friction: float = 0.0) -> np.ndarray:
    """The torque a geared DC motor can give at a speed, within a current limit.

    tau_max = max(min(current_limit, line_torque (1 - |omega| / omega_0)), friction): the
    speed-torque line of a DC motor at full voltage (line_torque = eta tau_stall at the joint)
    cut by the current limit; never below the gearbox's friction torque, which a joint resists
    with even when its motor gives nothing (limp, or beyond no-load speed).

    Args:
        current_limit: Torque at the current limit [N m] (stiffness x effort).
        speed: Joint speed omega [rad/s] (its sign does not matter).
        line_torque: eta tau_stall, the line's torque at zero speed [N m].
        no_load_speed: omega_0 [rad/s].
        friction: Gearbox friction torque [N m].

    Returns:
        tau_max [N m], same shape as the broadcast inputs.
    """
    line = np.asarray(line_torque) * np.maximum(1.0 - np.abs(speed) / no_load_speed, 0.0)
    return np.maximum(np.minimum(current_limit, line), friction)


def _rotation(quaternion) -> np.ndarray:
    return np.array(pybullet.getMatrixFromQuaternion(quaternion)).reshape(3, 3)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """np.cross of two 3-vectors: its products and differences on the floats, in its order
    (a1 b2 - a2 b1, a2 b0 - a0 b2, a0 b1 - a1 b0), so the same bits at a thirtieth of its
    cost (15 us: twice a LoLA cycle)."""
    a0, a1, a2 = a.tolist()
    b0, b1, b2 = b.tolist()
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def rotation_vector(rotation: np.ndarray) -> np.ndarray:
    """The rotation vector theta * u of a rotation matrix (the log map of SO(3)) [rad].

    R = exp([theta u]x) has trace 1 + 2 cos(theta) and R - R^T = 2 sin(theta) [u]x, so
    theta u = theta / (2 sin(theta)) vee(R - R^T), with theta / sin(theta) -> 1 at 0 (its
    series, 1 + theta^2 / 6, below 1e-4 rad). Meant for the small rotation of one cycle
    (theta < pi: near pi the axis is ill-conditioned and not needed here).
    """
    # on Python floats (numpy's scalars give the same bits, ten times slower)
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = np.asarray(rotation, dtype=float).tolist()
    cos_theta = min(max(0.5 * (r00 + r11 + r22 - 1.0), -1.0), 1.0)
    theta = math.acos(cos_theta)
    vee = np.array([r21 - r12, r02 - r20, r10 - r01])
    scale = 0.5 * (1.0 + theta * theta / 6.0) if theta < 1e-4 else \
        0.5 * theta / math.sin(theta)
    return scale * vee


class NaoSim:
    """PyBullet simulation of the NAO with LoLA semantics, stepped in LoLA cycles.

    Args:
        seed: Seed of the sensor noise generator.
        gui: Open a PyBullet GUI window instead of the default headless DIRECT mode.
        physics_dt: Physics step [s]; overrides ``config.physics_dt`` if given.
        config: Simulator parameters (default :class:`NaoSimConfig`).

    The world is reset to the standing posture on construction (see :meth:`reset`).
    """

    def __init__(self, seed: int = 0, gui: bool = False, physics_dt: float | None = None,
                 config: NaoSimConfig | None = None):
        config = NaoSimConfig() if config is None else config
        if physics_dt is not None:
            config = NaoSimConfig(**{**config.__dict__, 'physics_dt': physics_dt})
        self.config = config
        self._seed = seed
        self._rng = np.random.default_rng(seed)
        with c_output_silenced(not gui):  # PyBullet prints "argv[0]=" on connect
            self._bullet = bullet_client.BulletClient(
                connection_mode=pybullet.GUI if gui else pybullet.DIRECT)
        self._client = _BoundClient(self._bullet)
        self._hold = None  # the hand of a limp start (`reset` with hold)
        self._setup_world()
        self.lola = LolaCommandState()
        self._standing = standing_posture(config.standing_com_height)
        self.reset()

    # --- world -----------------------------------------------------------------------------------
    def _setup_world(self) -> None:
        c = self._client
        cfg = self.config
        c.setRealTimeSimulation(0)
        c.setGravity(0.0, 0.0, -cfg.gravity)
        c.setPhysicsEngineParameter(fixedTimeStep=cfg.physics_dt, numSubSteps=1,
                                    numSolverIterations=cfg.solver_iterations,
                                    deterministicOverlappingPairs=1)
        plane = c.createCollisionShape(pybullet.GEOM_PLANE)
        self.ground = c.createMultiBody(baseMass=0.0, baseCollisionShapeIndex=plane)
        c.changeDynamics(self.ground, -1, lateralFriction=1.0, restitution=0.0)
        # the model without its massless frame links, generated from the same table; the sole,
        # IMU and FSR frames are computed from the table's offsets
        with tempfile.TemporaryDirectory() as tmp:
            self.robot = c.loadURDF(
                str(write_urdf(Path(tmp) / 'nao_physics.urdf', frames=False)),
                basePosition=(0.0, 0.0, 0.5), flags=pybullet.URDF_USE_INERTIA_FROM_FILE)
        num = c.getNumJoints(self.robot)
        self._link_index = {model.TORSO_FRAME: -1, model.BASE_FRAME: -1, '': -1}
        joint_index = {}
        for i in range(num):
            info = c.getJointInfo(self.robot, i)
            joint_index[info[1].decode()] = i
            self._link_index[info[12].decode()] = i
        self._link_name = {i: n for n, i in self._link_index.items() if n}
        self._link_name[-1] = model.TORSO_FRAME
        missing = [n for n in model.URDF_JOINT_NAMES if n not in joint_index]
        if missing:
            raise RuntimeError(f'URDF joints missing in PyBullet: {missing}')
        self._joint_indices = [joint_index[n] for n in model.URDF_JOINT_NAMES]
        # measured LoLA joints: the URDF joint of the same name (LHipYawPitch for index 7)
        urdf_pos = {n: k for k, n in enumerate(model.URDF_JOINT_NAMES)}
        self._lola_from_urdf = np.array([urdf_pos[n] for n in model.LOLA_JOINT_NAMES])
        # the 25 measured joints' bodies in LoLA order: one read gives the sensors' order
        self._lola_bodies = [self._joint_indices[k] for k in self._lola_from_urdf]
        self._effort = np.array([model.JOINT_SPECS[n].effort for n in model.URDF_JOINT_NAMES])
        for k, name in zip(self._joint_indices, model.URDF_JOINT_NAMES):
            c.changeDynamics(self.robot, k, maxJointVelocity=model.JOINT_SPECS[name].velocity,
                             jointDamping=0.0)
        self._setup_actuators(joint_index)
        self._foot_indices = [self._link_index[n] for n in model.FOOT_LINKS]
        self._foot_slot = {index: k for k, index in enumerate(self._foot_indices)}
        self._sole_offset = [tuple(float(v) for v in model.SOLE_IN_ANKLE[side])
                             for side in ('l', 'r')]  # in _foot_indices order
        for link in range(-1, num):
            friction = (cfg.foot_friction if link in self._foot_indices else cfg.link_friction)
            # friction anchors: static friction holds the contact point; without them the feet
            # creep ~0.3 mm/s standing and the creep leaves internal stress that skews the FSR
            # split between cells
            c.changeDynamics(self.robot, link, lateralFriction=friction, restitution=0.0,
                             linearDamping=0.0, angularDamping=0.0, frictionAnchor=1)
            if cfg.contact_stiffness > 0.0:
                c.changeDynamics(self.robot, link, contactStiffness=cfg.contact_stiffness,
                                 contactDamping=cfg.contact_damping)
        self._masses = np.array([c.getDynamicsInfo(self.robot, i)[0] for i in range(-1, num)])
        self.total_mass = float(self._masses.sum())  # [kg]
        self._base_mass, *self._link_masses = self._masses.tolist()  # for _com's floats
        self._links = list(range(num))
        info = c.getDynamicsInfo(self.robot, -1)
        self._base_inertial_inverse = c.invertTransform(info[3], info[4])
        self._fsr_geometry = self._fsr_rectangles()
        self._gravity = np.array([0.0, 0.0, -cfg.gravity])
        self._gyroscope_bias = np.asarray(cfg.gyroscope_bias)
        # the sensors' noise: joint positions, FSR cells, accelerometer, gyroscope, angles
        sizes = (model.NUM_LOLA_JOINTS, 8, 3, 3, 2)
        self._noise_scale = np.repeat([cfg.joint_position_noise, cfg.fsr_noise,
                                       cfg.accelerometer_noise, cfg.gyroscope_noise,
                                       cfg.angle_noise], sizes)
        self._noise_split = np.cumsum(sizes[:-1]).tolist()

    def _setup_actuators(self, joint_index: dict[str, int]) -> None:
        """One hip yaw-pitch motor, and the leg motors' tables (see :meth:`_servo_legs`).

        The real NAO has one motor for LHipYawPitch and RHipYawPitch. Here a gear constraint
        (ratio -1 in Bullet's convention, i.e. q_R = q_L; rigid: 1 kN m, far above any load)
        makes them one joint, and only the left joint has a motor, whose torque limit is the
        one motor's: the right joint's motor is off (force 0) and never commanded.
        """
        c = self._client
        left, right = joint_index['LHipYawPitch'], joint_index['RHipYawPitch']
        self._hip_gear = c.createConstraint(self.robot, left, self.robot, right,
                                            pybullet.JOINT_GEAR, (1.0, 0.0, 0.0),
                                            (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        c.changeConstraint(self._hip_gear, gearRatio=-1.0, maxForce=1000.0, erp=0.8)
        names = model.URDF_JOINT_NAMES
        coupled = set(model.COUPLED_JOINTS)
        # leg joints with a motor of their own, servoed every physics step; the others
        # (head, arms, hands) keep one servo setting per LoLA cycle
        self._legs = np.array([k for k, n in enumerate(names)
                               if n in model.LEG_MOTORS and n not in coupled])
        self._others = np.array([k for k, n in enumerate(names) if n not in model.LEG_MOTORS])
        self._passive = [self._joint_indices[k] for k, n in enumerate(names) if n in coupled]
        self._leg_bodies = [self._joint_indices[k] for k in self._legs]
        self._other_bodies = [self._joint_indices[k] for k in self._others]
        motors = [model.LEG_MOTORS[names[k]] for k in self._legs]
        cfg = self.config
        self._leg_line = cfg.gear_efficiency * np.array([m.stall_torque for m in motors])
        self._leg_no_load = np.array([m.no_load_speed for m in motors])
        cap = self._effort[self._legs].copy()
        if cfg.continuous_torque_factor > 0.0:
            cap = np.minimum(cap, cfg.continuous_torque_factor
                             * np.array([m.nominal_torque for m in motors]))
        self._leg_effort = cap
        self._leg_gain = cfg.physics_dt / cfg.servo_time_constant
        self._leg_zero = [0.0] * len(self._legs)
        self._leg_one = [1.0] * len(self._legs)
        # (URDF index, torque at full stiffness) of the leg joints and of the others
        self._leg_effort_of = list(zip(self._legs.tolist(), self._leg_effort.tolist()))
        self._other_effort_of = list(zip(self._others.tolist(),
                                         self._effort[self._others].tolist()))
        self._other_zero = [0.0] * len(self._others)
        self._leg_motor_lines = (self._leg_line.tolist(), self._leg_no_load.tolist())
        self._other_one = [1.0] * len(self._others)

    @staticmethod
    def _fsr_rectangles() -> list[tuple[float, float, float, float]]:
        """Per foot, the (x_back, x_front, y_right, y_left) of the FSR cell rectangle [m, sole]."""
        out = []
        for side in ('l', 'r'):
            cells = model.FSR_POSITIONS_IN_SOLE[side]  # FL, FR, BL, BR
            out.append((0.5 * (cells[2, 0] + cells[3, 0]), 0.5 * (cells[0, 0] + cells[1, 0]),
                        0.5 * (cells[1, 1] + cells[3, 1]), 0.5 * (cells[0, 1] + cells[2, 1])))
        return out

    def close(self) -> None:
        """Disconnect from PyBullet (the object is unusable afterwards)."""
        if self._client is not None:
            self._bullet.disconnect()
            self._client = None

    def __enter__(self) -> 'NaoSim':
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def client(self) -> bullet_client.BulletClient:
        """The PyBullet client (for visualisation or debugging; not needed to drive the sim)."""
        return self._bullet

    @property
    def time(self) -> float:
        """Sim time since the last reset [s]."""
        return self._step_count * self.config.physics_dt

    @property
    def standing_posture(self) -> np.ndarray:
        """The standing posture used by :meth:`reset`, LoLA order [rad] (a copy)."""
        return self._standing.copy()

    @property
    def link_names(self) -> tuple[str, ...]:
        """Names of the links that can be pushed ('' and 'base_link' are the torso too)."""
        return tuple(sorted(n for n in self._link_index if n))

    # --- reset -----------------------------------------------------------------------------------
    def reset(self, posture=None, position_xy=(0.0, 0.0), yaw: float = 0.0,
              stiffness: float | None = None, seed: int | None = None,
              hold: bool = False) -> SimSample:
        """Put the robot at rest on the ground in a posture, feet flat, and restart the clock.

        The retained LoLA commands become the posture with the given stiffness; pushes are
        cleared and the fall status too.

        With `hold` (the bridge's limp start, with stiffness 0) a hand holds the torso upright
        at its x, y and yaw and lets it sink by ``config.hold_sag`` over
        ``config.hold_sag_time`` (a constraint of at most ``config.hold_force``), so that the
        limp joints go where gravity leaves them without the robot falling over, as a person
        holds a NAO while its driver starts; it lets go at the first cycle boundary at which
        every leg joint's retained stiffness is at least ``config.hold_release_stiffness``
        (`held` says whether it still holds).

        Args:
            posture: 25 joint positions, LoLA order [rad] (default: the standing posture at
                ``config.standing_com_height``). The torso is placed upright; the lowest sole
                touches the ground.
            position_xy: Torso x, y in the world [m].
            yaw: Torso yaw [rad].
            stiffness: Stiffness of every joint (default ``config.initial_stiffness``).
            seed: Re-seed the sensor noise (default: keep the generator running).
            hold: Hold the torso until the legs are stiff (see above).

        Returns:
            The sample of the initial state (time 0).

        Raises:
            ValueError: If the posture does not have 25 finite values or stiffness is outside
                [0, 1].
        """
        c = self._client
        q = self._standing if posture is None else np.asarray(posture, dtype=float).reshape(-1)
        if q.shape[0] != model.NUM_LOLA_JOINTS or not np.all(np.isfinite(q)):
            raise ValueError(f'posture: need {model.NUM_LOLA_JOINTS} finite joint positions')
        stiffness = self.config.initial_stiffness if stiffness is None else float(stiffness)
        if not 0.0 <= stiffness <= 1.0:
            raise ValueError(f'stiffness: must be in [0, 1], got {stiffness}')
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        self.lola.reset(q, np.full(model.NUM_LOLA_JOINTS, stiffness))
        q_urdf = self.lola.urdf_positions()  # clamped, RHipYawPitch coupled
        for k, value in zip(self._joint_indices, q_urdf):
            c.resetJointState(self.robot, k, float(value), 0.0)
        orientation = c.getQuaternionFromEuler((0.0, 0.0, yaw))
        self._set_torso_pose((0.0, 0.0, 1.0), orientation)
        soles = self._sole_poses()
        lowest = min(soles[0][0][2], soles[1][0][2])
        torso_z = 1.0 - lowest + 1e-4
        self._set_torso_pose((position_xy[0], position_xy[1], torso_z), orientation)
        c.resetBaseVelocity(self.robot, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        self._nominal_torso_height = (torso_z if self.config.nominal_torso_height is None
                                      else self.config.nominal_torso_height)
        self._step_count = 0
        self._pushes: list[_Push] = []
        self._fall = FallStatus()
        self._commands_dirty = True
        self._imu_velocity = np.zeros(3)
        self._torso_rotation = None  # the gyro's previous orientation (none: at rest)
        self._com_velocity = self._com()[1]
        self._release_hold()
        if hold:
            self._hold_start = c.getBasePositionAndOrientation(self.robot)
            self._hold = c.createConstraint(
                self.robot, -1, -1, -1, pybullet.JOINT_FIXED, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
                self._hold_start[0], childFrameOrientation=self._hold_start[1])
            c.changeConstraint(self._hold, maxForce=self.config.hold_force)
        sample = self._read(_CycleAccumulator(), self._imu_velocity, self._com_velocity,
                            dt=self.config.lola_cycle)
        self._last_sample = sample
        return sample

    @property
    def held(self) -> bool:
        """Whether the hand of a limp start (`reset` with ``hold``) still holds the torso."""
        return self._hold is not None

    def _release_hold(self) -> None:
        if self._hold is not None:
            self._client.removeConstraint(self._hold)
            self._hold = None

    def _update_hold(self) -> None:
        """At a cycle boundary: let go once the legs are stiff, else sink the hand."""
        stiffness = self.lola.stiffnesses[_LEG_LOLA_INDEXES]
        if float(stiffness.min()) >= self.config.hold_release_stiffness:
            self._release_hold()
            return
        cfg = self.config
        fraction = 1.0 if cfg.hold_sag_time <= 0.0 else min(1.0, self.time / cfg.hold_sag_time)
        (x, y, z), orientation = self._hold_start
        self._client.changeConstraint(self._hold, (x, y, z - cfg.hold_sag * fraction),
                                      jointChildFrameOrientation=orientation,
                                      maxForce=cfg.hold_force)

    def _set_torso_pose(self, position, orientation) -> None:
        """Place the torso *link frame* (PyBullet's base pose is its inertial frame)."""
        c = self._client
        info = c.getDynamicsInfo(self.robot, -1)
        pos, orn = c.multiplyTransforms(position, orientation, info[3], info[4])
        c.resetBasePositionAndOrientation(self.robot, pos, orn)

    # --- commands --------------------------------------------------------------------------------
    def apply_joint_positions(self, indexes, positions) -> None:
        """Merge an ``effectors/joint_positions`` command (see :class:`LolaCommandState`).

        Raises:
            LolaCommandError: If rejected (nothing applied).
        """
        self.lola.apply_positions(indexes, positions)
        self._commands_dirty = True

    def apply_joint_stiffnesses(self, indexes, stiffnesses) -> None:
        """Merge an ``effectors/joint_stiffnesses`` command (see :class:`LolaCommandState`).

        Raises:
            LolaCommandError: If rejected (nothing applied).
        """
        self.lola.apply_stiffnesses(indexes, stiffnesses)
        self._commands_dirty = True

    def push(self, force, duration: float, link: str = '') -> None:
        """Apply a constant external force at a link's CoM from now on for a duration.

        Args:
            force: (3,) force in the world (``odom``) frame [N].
            duration: How long [s] (rounded to physics steps; at least one step if > 0).
            link: Link name; '' (default), 'torso' or 'base_link' = the torso.

        Raises:
            ValueError: On an unknown link, a negative or non-finite duration or a bad force.
        """
        force = validate_push(force, duration, link, self.link_names)
        steps = max(1, int(round(duration / self.config.physics_dt))) if duration > 0 else 0
        self._pushes.append(_Push(self._link_index[link], force,
                                  (self._step_count + steps) * self.config.physics_dt))

    def _apply_motors(self) -> None:
        """Servo settings held for a LoLA cycle: head and arms, the passive hip joint.

        Stiffness s scales a joint's torque limit (NAOqi: the stiffness is a fraction of the
        motor's maximum current), not its servo gain; s = 0 leaves the gearbox friction.
        """
        friction = self.config.joint_friction
        gain = self._leg_gain
        # on Python floats (the same products and comparisons as numpy's, for 26 joints a
        # fraction of its per-call cost)
        stiffness = self.lola.urdf_stiffnesses().tolist()
        targets = self.lola.urdf_positions().tolist()
        current_cap = [stiffness[k] * effort for k, effort in self._leg_effort_of]
        # held for the cycle: _servo_legs works on them every physics step
        self._leg_servo = list(zip([targets[k] for k, _ in self._leg_effort_of], current_cap,
                                   *self._leg_motor_lines))
        self._leg_gains = [gain if cap > 0.0 else 0.0 for cap in current_cap]
        forces = [stiffness[k] * effort for k, effort in self._other_effort_of]
        self._client.setJointMotorControlArray(
            self.robot, self._other_bodies, pybullet.POSITION_CONTROL,
            targetPositions=[targets[k] for k, _ in self._other_effort_of],
            targetVelocities=self._other_zero,
            positionGains=[gain if stiffness[k] > 0.0 else 0.0 for k, _ in self._other_effort_of],
            velocityGains=self._other_one,
            # velocityGain 1 with positionGain 0 (limp) is a zero-velocity motor limited to the
            # friction torque: Coulomb joint friction (np.maximum(force, friction))
            forces=[force if force >= friction else friction for force in forces])
        self._client.setJointMotorControlArray(
            self.robot, self._passive, pybullet.VELOCITY_CONTROL,
            targetVelocities=[0.0] * len(self._passive), forces=[0.0] * len(self._passive))
        self._commands_dirty = False

    def _servo_legs(self) -> None:
        """Set the leg servos for the next physics step from the joints' state now.

        For each leg joint with target q*, measured (true) q and speed omega:

        - dead band d: the servo acts on e = sign(q* - q) max(|q* - q| - d, 0), i.e. its
          target is q + e (Bullet's position motor: speed e / servo_time_constant, implicit);
        - torque limit: |tau| <= min(s effort, eta tau_stall (1 - |omega| / omega_0)) (never
          below the gearbox friction): the current limit scaled by the stiffness s, and the
          DC motor's speed-torque line through the gearbox (eta, tau_stall, omega_0 of
          :data:`ismpc_sim_bridge.model.LEG_MOTORS`). The line is applied to both signs of
          the torque, which is conservative when the motor brakes.

        Both are :func:`dc_motor_torque_limit` and the dead band written out on Python floats,
        the same operations in the same order (so the same bits): for 11 joints numpy's
        per-call overhead was half of this method's time.
        """
        c = self._client
        band = self.config.servo_dead_band
        friction = self.config.joint_friction
        positions = []
        limits = []
        add_position, add_limit = positions.append, limits.append
        for (q, omega, _, _), (target, current_cap, line_torque, no_load) in zip(
                c.getJointStates(self.robot, self._leg_bodies), self._leg_servo):
            error = target - q
            if band > 0.0:
                excess = abs(error) - band
                error = 0.0 if excess <= 0.0 else (excess if error > 0.0 else -excess)
            add_position(q + error)
            speed = 1.0 - abs(omega) / no_load
            line = line_torque * (0.0 if speed < 0.0 else speed)  # max(speed, 0.0)
            cap = line if line < current_cap else current_cap
            add_limit(cap if cap > friction else friction)
        c.setJointMotorControlArray(
            self.robot, self._leg_bodies, pybullet.POSITION_CONTROL,
            targetPositions=positions, targetVelocities=self._leg_zero,
            positionGains=self._leg_gains, velocityGains=self._leg_one, forces=limits)

    # --- stepping --------------------------------------------------------------------------------
    def step_cycle(self) -> SimSample:
        """Advance one LoLA cycle (``config.substeps`` physics steps) and read the sensors.

        Returns:
            The sample at the end of the cycle.
        """
        c = self._client
        if self._commands_dirty:
            self._apply_motors()
        if self._hold is not None:
            self._update_hold()
        acc = _CycleAccumulator()
        for _ in range(self.config.substeps):
            if self._pushes:
                now = self._step_count * self.config.physics_dt
                self._pushes = [p for p in self._pushes if p.end_time > now + 1e-12]
            for p in self._pushes:
                if p.link_index == -1:
                    point = c.getBasePositionAndOrientation(self.robot)[0]
                else:
                    point = c.getLinkState(self.robot, p.link_index)[0]
                c.applyExternalForce(self.robot, p.link_index, p.force.tolist(), point,
                                     pybullet.WORLD_FRAME)
            self._servo_legs()
            c.stepSimulation()
            self._step_count += 1
            self._accumulate_contacts(acc)
        imu_velocity_before, com_velocity_before = self._imu_velocity, self._com_velocity
        sample = self._read(acc, imu_velocity_before, com_velocity_before,
                            dt=self.config.lola_cycle)
        self._last_sample = sample
        return sample

    def run(self, duration: float) -> SimSample:
        """Step whole LoLA cycles for (at least) a duration with the retained commands.

        Args:
            duration: Sim time to advance [s].

        Returns:
            The last sample.
        """
        sample = self._last_sample
        for _ in range(int(math.ceil(duration / self.config.lola_cycle - 1e-9))):
            sample = self.step_cycle()
        return sample

    @property
    def last_sample(self) -> SimSample:
        """The sample of the last cycle (or of the reset)."""
        return self._last_sample

    # --- readings --------------------------------------------------------------------------------
    def _torso_pose(self, base_pose=None):
        c = self._client
        pos, orn = c.getBasePositionAndOrientation(self.robot) if base_pose is None else base_pose
        return c.multiplyTransforms(pos, orn, *self._base_inertial_inverse)

    def _sole_poses(self):
        c = self._client
        # one read for both feet: the same poses as one getLinkState each (Bullet's forward
        # kinematics of the same state)
        states = c.getLinkStates(self.robot, self._foot_indices, computeForwardKinematics=1)
        return [c.multiplyTransforms(state[4], state[5], offset, (0.0, 0.0, 0.0, 1.0))
                for state, offset in zip(states, self._sole_offset)]

    def _com(self, base_position=None, base_velocity=None):
        """The whole-body CoM and its velocity [m, m/s], world frame, from the base's position
        and velocity (read here if not given) and the links' frames and velocities of the
        current state: Bullet's forward kinematics is run for them (its cached frames are
        those of the last forward kinematics, which only the contact sum's reads keep
        current: with no link on the ground they lag the state by a step; 1.1 mm for a
        robot lifted at 0.3 m/s). Less than a microsecond a cycle.

        On Python floats, numpy's ``(m[:, None] * X).sum(0) / total`` written out: the same
        products, summed row after row from the base's (a reduction over the outer axis), so
        the same bits at a quarter of its cost.
        """
        c = self._client
        if base_position is None:
            base_position = c.getBasePositionAndOrientation(self.robot)[0]
        if base_velocity is None:
            base_velocity = c.getBaseVelocity(self.robot)[0]
        m = self._base_mass
        (px, py, pz), (vx, vy, vz) = base_position, base_velocity
        px, py, pz, vx, vy, vz = m * px, m * py, m * pz, m * vx, m * vy, m * vz
        for m, state in zip(self._link_masses,
                            c.getLinkStates(self.robot, self._links, computeLinkVelocity=1,
                                            computeForwardKinematics=1)):
            (x, y, z), (dx, dy, dz) = state[0], state[6]
            px += m * x
            py += m * y
            pz += m * z
            vx += m * dx
            vy += m * dy
            vz += m * dz
        total = self.total_mass
        return (np.array([px / total, py / total, pz / total]),
                np.array([vx / total, vy / total, vz / total]))

    def _accumulate_contacts(self, acc: _CycleAccumulator) -> None:
        # plain Python floats: for the ~8 contact points numpy's per-call overhead dominates
        acc.steps += 1
        c = self._client
        contacts = c.getContactPoints(bodyA=self.robot, bodyB=self.ground)
        if not contacts:
            return
        soles = [None, None]  # per foot: its sole's origin and the columns x, y of its R
        foot_load = [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]  # per foot: force, moments in sole frame
        foot_slot = self._foot_slot
        add_link = acc.contact_links.add
        mx = my = mz = total = 0.0
        for contact in contacts:
            force = contact[9]
            if force <= 0.0:
                continue
            link = contact[3]
            px, py, pz = contact[6]
            add_link(link)
            mx += force * px
            my += force * py
            mz += force * pz
            total += force
            foot = foot_slot.get(link)
            if foot is None:
                continue
            sole = soles[foot]
            if sole is None:
                state = c.getLinkState(self.robot, link, computeForwardKinematics=1)
                r = c.getMatrixFromQuaternion(state[5])
                ox, oy, oz = self._sole_offset[foot]
                sole = soles[foot] = (state[4][0] + r[0] * ox + r[1] * oy + r[2] * oz,
                                      state[4][1] + r[3] * ox + r[4] * oy + r[5] * oz,
                                      state[4][2] + r[6] * ox + r[7] * oy + r[8] * oz,
                                      r[0], r[3], r[6], r[1], r[4], r[7])
            sx, sy, sz, r0, r3, r6, r1, r4, r7 = sole
            dx, dy, dz = px - sx, py - sy, pz - sz
            load = foot_load[foot]
            load[0] += force
            load[1] += force * (r0 * dx + r3 * dy + r6 * dz)  # R^T d: the point in the
            load[2] += force * (r1 * dx + r4 * dy + r7 * dz)  # sole frame, x and y
        fsr = acc.fsr_newton
        for foot, (force, moment_x, moment_y) in enumerate(foot_load):
            if force <= 0.0:
                continue
            # the sole as a plate on its four cells: split the foot's load at the foot's own
            # CoP, bilinearly over the cell rectangle (clamped to it), so the cells' CoP is the
            # true one whenever it lies between the cells
            x_back, x_front, y_right, y_left = self._fsr_geometry[foot]
            u = (moment_x / force - x_back) / (x_front - x_back)
            v = (moment_y / force - y_right) / (y_left - y_right)
            u = 0.0 if u < 0.0 else (1.0 if u > 1.0 else u)  # min(max(u, 0.0), 1.0)
            v = 0.0 if v < 0.0 else (1.0 if v > 1.0 else v)
            k = 4 * foot
            fsr[k] += force * u * v
            fsr[k + 1] += force * u * (1.0 - v)
            fsr[k + 2] += force * (1.0 - u) * v
            fsr[k + 3] += force * (1.0 - u) * (1.0 - v)
            acc.foot_force[foot] += force
        moment = acc.cop_moment
        moment[0] += mx
        moment[1] += my
        moment[2] += mz
        acc.normal_total += total

    def _read(self, acc: _CycleAccumulator, imu_velocity_before: np.ndarray,
              com_velocity_before: np.ndarray, dt: float) -> SimSample:
        c = self._client
        cfg = self.config
        rng = self._rng
        steps = max(acc.steps, 1)
        # joints, read in LoLA order
        q, qd, _, tau = zip(*c.getJointStates(self.robot, self._lola_bodies))
        q, qd, tau = np.array(q), np.array(qd), np.array(tau)
        # torso / IMU (the base's pose and velocity read once, for the torso and the CoM)
        base_pose = c.getBasePositionAndOrientation(self.robot)
        base_velocities = c.getBaseVelocity(self.robot)
        torso_pos, torso_orn = self._torso_pose(base_pose)
        rot = _rotation(torso_orn)
        base_pos = np.array(base_pose[0])
        base_vel, omega = (np.array(v) for v in base_velocities)
        torso_pos = np.array(torso_pos)
        imu_pos = torso_pos + rot @ model.IMU_IN_TORSO
        imu_velocity = base_vel + _cross(omega, imu_pos - base_pos)
        torso_velocity = base_vel + _cross(omega, torso_pos - base_pos)
        imu_acc = (imu_velocity - imu_velocity_before) / dt
        accelerometer = rot.T @ (imu_acc - self._gravity)
        # The gyro reports the cycle's mean body rate, omega_b = log(R_(k-1)^T R_k) / dt
        # (R_k = R_(k-1) exp([omega_b dt]x)), as the accelerometer reports the cycle's mean
        # acceleration. A point sample of the rate at the end of the cycle would alias: the
        # joint commands step once a cycle, so the torso's yaw rate repeats a +-0.017 rad/s
        # shape every 12 ms, and the end-of-cycle samples of a straight walk averaged
        # -0.018 rad/s against a true +0.0014 (integrated, 0.43 rad of false yaw in 24 s).
        if self._torso_rotation is None:
            gyroscope = rot.T @ omega
        else:
            gyroscope = rotation_vector(self._torso_rotation.T @ rot) / dt
        self._torso_rotation = rot
        roll = math.atan2(rot[2, 1], rot[2, 2])
        pitch = math.asin(max(-1.0, min(1.0, -rot[2, 0])))
        com, com_velocity = self._com(base_pose[0], base_velocities[0])
        com_acc = (com_velocity - com_velocity_before) / dt
        self._imu_velocity, self._com_velocity = imu_velocity, com_velocity
        fsr = np.array(acc.fsr_newton) / steps / STANDARD_GRAVITY
        # one draw for all the noise: rng.normal(0, s, n) is 0 + s z of the next n standard
        # normals, so the same bits as a call per sensor, in the sensors' order
        noise = rng.standard_normal(self._noise_scale.shape[0]) * self._noise_scale + 0.0
        j, f, a, g = self._noise_split
        sensors = LolaSensors(
            joint_positions=q + noise[:j],
            joint_stiffnesses=self.lola.stiffnesses,
            joint_velocities=qd,
            joint_efforts=tau,
            fsr=np.maximum(fsr + noise[j:f] * (fsr > 0.0), 0.0),
            accelerometer=accelerometer + noise[f:a],
            gyroscope=gyroscope + self._gyroscope_bias + noise[a:g],
            angle=np.array([roll, pitch]) + noise[g:],
            imu_orientation=np.array(torso_orn),
        )
        soles = self._sole_poses()
        cop = (np.array(acc.cop_moment) / acc.normal_total if acc.normal_total > 0.0
               else None)
        truth = GroundTruth(
            torso_position=torso_pos,
            torso_orientation=np.array(torso_orn),
            torso_linear_velocity=torso_velocity,
            torso_angular_velocity=omega,
            com_position=com,
            com_velocity=com_velocity,
            com_acceleration=com_acc,
            cop=cop,
            left_sole_position=np.array(soles[0][0]),
            left_sole_orientation=np.array(soles[0][1]),
            right_sole_position=np.array(soles[1][0]),
            right_sole_orientation=np.array(soles[1][1]),
            left_normal_force=float(acc.foot_force[0] / steps),
            right_normal_force=float(acc.foot_force[1] / steps),
            contact_links=tuple(sorted(self._link_name[i] for i in acc.contact_links)),
        )
        time = self.time
        if not self._fall.fell:
            reason = fall_reason(
                torso_rotation=rot, torso_height=float(torso_pos[2]),
                nominal_torso_height=self._nominal_torso_height,
                non_foot_contacts=[self._link_name[i] for i in acc.contact_links
                                   if i not in self._foot_indices],
                max_tilt=cfg.fall_tilt, height_fraction=cfg.fall_height_fraction)
            if reason:
                self._fall = FallStatus(True, time, reason)
        return SimSample(time, sensors, truth, self._fall)

    def urdf_joint_positions(self) -> dict[str, float]:
        """True positions of all 26 URDF revolute joints, including RHipYawPitch [rad]."""
        states = self._client.getJointStates(self.robot, self._joint_indices)
        return {name: float(st[0]) for name, st in zip(model.URDF_JOINT_NAMES, states)}

    @property
    def nominal_torso_height(self) -> float:
        """Torso height used by the fall test [m] (standing height unless configured)."""
        return self._nominal_torso_height
