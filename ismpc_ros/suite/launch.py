"""The launch files' building blocks: arguments, checks and nodes, in one place.

launch/sim.launch.py, launch/robot.launch.py and launch/suite.launch.py are each a list of
`DeclareLaunchArgument`s (only the arguments that file honours) and one `OpaqueFunction`
(`sim_actions`, `robot_actions`, `suite_actions`). The function runs at launch time, with the
arguments' values, and returns the nodes:

- it checks every argument first and raises `LaunchArgumentError` (launch prints it as
  "Caught exception in launch ...: <message>", stops, exit code 1) before any node starts:
  a scenario file that does not load, a boolean that is neither true nor false, record:=true
  without rosbag2 (`ros2 bag record --help` must answer and offer MCAP) or with an existing bag
  directory, the robot's driver package missing. `plant` is checked by launch itself (its
  `choices`).
- the nodes and their parameter files are the suite's (`ismpc_ros.suite.description`, which
  `ismpc walk` runs too; a missing file is an error, never a node on its defaults): the
  planner's file is the plant's, the LIP plant's pendulum is read from it, and a scenario's
  `planner:` overrides reach both.
- the suite nodes (state_estimator, gait_planner, whole_body, and for RViz and Foxglove
  walk_visualizer and robot_state) are the same in simulation and on the robot; only the
  driver and use_sim_time differ. With the LIP plant: gait_planner and walk_visualizer.
  The whole-body node measures the robot before it commands: it ramps its stiffness only
  after a joint state and the reported `sensors/joint_stiffnesses` (its own rule, on the
  robot as in simulation), so no launch file overrides its initial stiffness or its
  activation.
- sim.launch.py's bridge_startup:= and bridge_accelerometer:= are the simulated NAO's driver
  behaviour (`nao_sim_bridge`'s `startup`, standing | limp, and `accelerometer`, sim | lola,
  as a scenario's `bridge:` section sets them; docs/real-nao-v6.md): an argument given wins
  over the scenario's key, an empty one leaves it (or the bridge's default). A value not
  among those, or either argument with plant:=lip (no NAO there), is refused.
- record:=true runs `ros2 bag record` (every topic but /clock, MCAP) and watches it: if it
  exits with an error while the launch runs, the launch stops (exit code 1) with a message
  saying why, so a run never goes on without the bag that was asked for.

This module imports `launch` and `launch_ros`, so only a launch file (or a test with
stand-ins for them) imports it.
"""

from pathlib import Path
import shutil
import subprocess

from launch.actions import (
    DeclareLaunchArgument,
    ExecuteProcess,
    LogInfo,
    OpaqueFunction,
    RegisterEventHandler,
)
from launch.event_handlers import OnProcessExit
from launch_ros.actions import Node

from ismpc_core.errors import IsmpcError, ScenarioError
from ismpc_core.scenario import BRIDGE_OPTIONS
from ismpc_ros.ros.adapter import NICENESS_ENV
from ismpc_ros.suite import description

PACKAGE = 'ismpc'
PLANTS = description.PLANTS  # ('pybullet', 'lip'): the choices of plant:=
DRIVER_PACKAGE = 'nao_lola_client'
# Every topic but /clock (topics only: Jazzy's --all adds service events), MCAP storage.
RECORD_COMMAND = ['ros2', 'bag', 'record', '--all-topics', '--exclude-regex', '^/clock$',
                  '--storage', 'mcap', '--output']
RECORDER_NAME = 'ros2_bag_record'
# launch's own boolean words (launch.conditions.evaluate_condition_expression)
TRUE_WORDS = ('true', '1')
FALSE_WORDS = ('false', '0')


class LaunchArgumentError(IsmpcError, ValueError):
    """A launch argument cannot be honoured; the message names the argument and the value."""


class RecorderError(IsmpcError, RuntimeError):
    """The bag recorder exited while the launch was running: the bag is not being recorded."""


# --- arguments ----------------------------------------------------------------------------

def declare_namespace() -> DeclareLaunchArgument:
    return DeclareLaunchArgument('namespace', default_value='',
                                 description='namespace of every node and topic (empty: none)')


def declare_record() -> DeclareLaunchArgument:
    return DeclareLaunchArgument(
        'record', default_value='false',
        description='true: record every topic but /clock with `ros2 bag record` (MCAP); '
                    'refused without rosbag2 (`ros2 bag record` with its MCAP storage)')


def declare_bag() -> DeclareLaunchArgument:
    return DeclareLaunchArgument('bag', default_value='ismpc_bag',
                                 description='output directory of the bag (must not exist)')


def declare_plant() -> DeclareLaunchArgument:
    return DeclareLaunchArgument(
        'plant', default_value='pybullet', choices=list(PLANTS),
        description='simulator: pybullet (the NAO: bridge, estimator, planner, whole-body) '
                    'or lip (the LIP plant and the planner only)')


def declare_scenario() -> DeclareLaunchArgument:
    return DeclareLaunchArgument(
        'scenario', default_value='',
        description='scenario file to play on cmd_vel and sim/push (empty: none; send '
                    'cmd_vel yourself)')


def bridge_argument(key: str) -> str:
    """The launch argument of a nao_sim_bridge option (`startup` -> `bridge_startup`)."""
    return f'bridge_{key}'


def declare_bridge() -> list:
    """bridge_startup, bridge_accelerometer: the keys of a scenario's `bridge:` section."""
    what = {'startup': 'the simulated NAO at start: limp = stiffness 0 until the first '
                       'command, as nao_lola_client starts the real robot (held upright until '
                       'the legs are stiff)',
            'accelerometer': "the bridge's accelerometer sign: lola = LoLA's raw one (z about "
                             '-9.8 upright) and no imu orientation, as on the real robot'}
    return [DeclareLaunchArgument(
        bridge_argument(key), default_value='',
        description=f'{" | ".join(values)}: {what[key]} (empty: the scenario\'s bridge: '
                    f'{key}, else {values[0]}; plant:=pybullet only)')
        for key, values in BRIDGE_OPTIONS.items()]


def declare_use_sim_time() -> DeclareLaunchArgument:
    return DeclareLaunchArgument(
        'use_sim_time', default_value='false',
        description='true: run on /clock (a simulator started apart); false: wall time')


def sim_arguments() -> list:
    return [declare_plant(), declare_scenario(), *declare_bridge(), declare_namespace(),
            declare_record(), declare_bag()]


def robot_arguments() -> list:
    return [declare_namespace(), declare_record(), declare_bag()]


def suite_arguments() -> list:
    return [declare_use_sim_time(), declare_namespace(), declare_record(), declare_bag()]


# --- reading and checking the arguments ---------------------------------------------------

def argument(context, name: str) -> str:
    """The value of launch argument `name` (declared, so always set at execution)."""
    return context.launch_configurations[name]


def boolean_argument(context, name: str) -> bool:
    """A boolean launch argument, in launch's words (true/false/1/0, any case).

    Raises:
        LaunchArgumentError: any other value.
    """
    value = argument(context, name)
    if value.strip().lower() in TRUE_WORDS:
        return True
    if value.strip().lower() in FALSE_WORDS:
        return False
    raise LaunchArgumentError(f'{name}:={value} is not a boolean: use true or false')


def scenario_file(value: str) -> tuple[str, dict, dict]:
    """Load and check a scenario for scenario_player, its planner overrides and its bridge.

    Args:
        value: the scenario:= argument (a path; relative to the launch's working directory).

    Returns:
        (absolute path for the scenario_player node, the scenario's `planner.<field>`
        parameter overrides of the gait planner, as `ismpc walk` applies them, and its
        `bridge:` section: the nao_sim_bridge's `startup` and `accelerometer`).

    Raises:
        LaunchArgumentError: the file does not load (the message is the loader's: file, key).
    """
    from ismpc_core.scenario import load_scenario
    path = Path(value).expanduser().resolve()
    try:
        scenario = load_scenario(path)
        overrides = description.planner_overrides(dict(scenario.planner), where=str(path))
    except ScenarioError as exc:
        raise LaunchArgumentError(f'scenario:={value}: {exc}') from exc
    return str(path), overrides, dict(scenario.bridge)


def bridge_arguments(context, plant: str, scenario_bridge: dict) -> dict:
    """The nao_sim_bridge's `startup` and `accelerometer`: the scenario's `bridge:` section
    with the bridge_*:= arguments given on top (empty: not given).

    Raises:
        LaunchArgumentError: a value not among the options, or an argument with a plant
            that has no NAO bridge.
    """
    bridge = dict(scenario_bridge)
    for key, values in BRIDGE_OPTIONS.items():
        name = bridge_argument(key)
        value = argument(context, name).strip()
        if not value:
            continue
        if value not in values:
            raise LaunchArgumentError(f'{name}:={value} is not one of {list(values)}')
        if plant != 'pybullet':
            raise LaunchArgumentError(f'{name}:={value} is for the simulated NAO (plant:='
                                      f'pybullet); plant:={plant} has no NAO bridge')
        bridge[key] = value
    return bridge


ROSBAG_CHECK = ['ros2', 'bag', 'record', '--help']  # what check_recording runs
ROSBAG_CHECK_TIMEOUT = 60.0  # [s] (the ros2 CLI loads its verbs: a few seconds)


def check_recording(bag: str, which=shutil.which, run=subprocess.run) -> None:
    """Refuse record:=true up front when it cannot produce the bag: rosbag2 itself must be
    there (`ros2 bag record --help` answers and offers the MCAP storage), not only `ros2`
    (ros2cli installed from its sources, the pip route, has no `bag` verb).

    Raises:
        LaunchArgumentError: `ros2` is not on PATH, its `bag record` does not run or has no
            mcap storage, bag:= is empty, or the bag exists.
    """
    if which('ros2') is None:
        raise LaunchArgumentError(
            'record:=true needs `ros2 bag record` (rosbag2), but there is no `ros2` on PATH: '
            'source a ROS 2 install with rosbag2, or run without record:=true')
    try:
        result = run(ROSBAG_CHECK, capture_output=True, text=True, timeout=ROSBAG_CHECK_TIMEOUT,
                     stdin=subprocess.DEVNULL, check=False)
        answer, failed = (result.stdout or '') + (result.stderr or ''), result.returncode != 0
    except (OSError, subprocess.TimeoutExpired) as exc:
        answer, failed = str(exc), True
    if failed:
        last = answer.strip().splitlines()[-1:] or ['(no output)']
        raise LaunchArgumentError(
            'record:=true needs rosbag2, but `ros2 bag record --help` failed ('
            f"{last[0][:200]}): install ROS 2 Jazzy's rosbag2 (ros-jazzy-rosbag2 with "
            'ros-jazzy-rosbag2-storage-mcap) or, on the pip route, which has no rosbag2, record '
            'with `ismpc walk --middleware rclpy` (its recorder writes MCAP), or run without '
            'record:=true')
    if 'mcap' not in answer:
        raise LaunchArgumentError(
            'record:=true records MCAP, but `ros2 bag record` offers no mcap storage: install '
            "rosbag2's MCAP plugin (ros-jazzy-rosbag2-storage-mcap), or run without "
            'record:=true')
    if not bag.strip():
        raise LaunchArgumentError('record:=true needs a bag:= directory')
    if Path(bag).expanduser().exists():
        raise LaunchArgumentError(f'bag:={bag} exists: `ros2 bag record` would refuse it; '
                                  'choose another bag:= or remove it')


def check_driver_package(package: str = DRIVER_PACKAGE) -> None:
    """Refuse the robot launch when its driver package is not installed.

    Raises:
        LaunchArgumentError: `package` is not on AMENT_PREFIX_PATH.
    """
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix
    try:
        get_package_prefix(package)
    except (PackageNotFoundError, ValueError, LookupError) as exc:
        raise LaunchArgumentError(
            f'robot.launch.py runs the real NAO through the {package} package, which is not '
            f'installed here (not on AMENT_PREFIX_PATH): build ros-sports/nao_lola on the '
            f'robot, or use sim.launch.py') from exc


def _suite(plant: str | None, namespace: str, planner: dict | None = None,
           scenario: bool = False, bridge: dict | None = None) -> tuple:
    """`description.suite(...)`, its errors (a missing parameter file) as launch's.

    Raises:
        LaunchArgumentError: unknown plant, or a parameter file is missing or malformed.
    """
    try:
        return description.suite(plant, planner=planner, scenario=scenario, namespace=namespace,
                                 bridge=bridge)
    except IsmpcError as exc:
        raise LaunchArgumentError(str(exc)) from exc


def launch_node(node: description.SuiteNode, parameters: dict, nice: int = 0) -> Node:
    """A suite node as launch_ros starts it: its files, then its overrides and `parameters`
    (what the launch file adds: the clock, the scenario) in one dict; `nice` > 0 is added to
    its niceness (a simulated run's plant and player: description.NICENESS), by the process
    itself (`$ISMPC_NICENESS`: a `nice -n` prefix would label its output `[nice-1]`)."""
    return Node(package=PACKAGE, executable=node.executable, name=node.name,
                namespace=node.namespace, output='screen', emulate_tty=True,
                parameters=[*(str(f) for f in node.files), {**node.parameters, **parameters}],
                **({'additional_env': {NICENESS_ENV: str(int(nice))}} if nice > 0 else {}))


def started_nodes(nodes: tuple, use_sim_time: bool, scenario: str = '') -> list:
    """The launch_ros Nodes of a suite's nodes but its plant, the scenario_player last."""
    suite = [launch_node(n, {'use_sim_time': use_sim_time}, _nice(n, use_sim_time))
             for n in nodes if n.role in (description.SUITE, description.VIEWER)]
    return suite + [launch_node(n, {'use_sim_time': use_sim_time, 'scenario': scenario},
                                _nice(n, use_sim_time))
                    for n in nodes if n.role == description.PLAYER]


def _nice(node: description.SuiteNode, simulated: bool) -> int:
    """The niceness a node starts with: its role's in a simulation (description.NICENESS),
    none on the robot (wall time) but the viewer's."""
    if simulated or node.role == description.VIEWER:
        return description.NICENESS.get(node.role, 0)
    return 0


def plant_nodes(nodes: tuple, clock_subscribers: int) -> list:
    """The plant of a suite (the PyBullet NAO behind nao_lola_client's topics, or the LIP
    behind walk/com_state): on wall time, it is the clock.

    Args:
        clock_subscribers: sim time starts once /clock has this many subscribers (the nodes
            the launch starts on sim time), so none misses the first samples.
    """
    return [launch_node(n, {'use_sim_time': False, 'publish_clock': True,
                            'wait_for_clock_subscribers': int(clock_subscribers)},
                        _nice(n, True))
            for n in nodes if n.role == description.PLANT]


def recorder_actions(bag: str, use_sim_time: bool) -> list:
    """`ros2 bag record` to `bag` and the handler that stops the launch if it exits early.

    With use_sim_time the bag is stamped with /clock; on the robot there is no /clock (and
    --use-sim-time would record nothing), so it records on the wall clock.
    """
    recorder = ExecuteProcess(
        cmd=[*RECORD_COMMAND, bag, *(['--use-sim-time'] if use_sim_time else [])],
        name=RECORDER_NAME, output='screen',
        prefix=f'nice -n {description.RECORDER_NICENESS}')

    def exited(event, context):
        return recorder_exited(event.returncode, context.is_shutdown, bag)
    return [recorder, RegisterEventHandler(OnProcessExit(target_action=recorder,
                                                         on_exit=exited))]


def recorder_exited(returncode: int, shutting_down: bool, bag: str) -> list:
    """What the launch does when the recorder exits (an OnProcessExit handler's actions).

    While the launch stops, the recorder's exit is expected (0: the bag is closed). Before
    that, a non-zero exit means the bag is not being recorded: the launch stops, with an
    error and exit code 1 (an action that raises `RecorderError`: launch reports "Caught
    exception in launch ...: <reason>" and shuts every node down; a plain `Shutdown` action
    would end the launch with exit code 0).
    """
    if shutting_down:
        if returncode == 0:
            return [LogInfo(msg=f'recorder stopped, bag {bag} closed')]
        return [LogInfo(msg=f'recorder exited with code {returncode} while stopping: the bag '
                            f'{bag} may be incomplete')]
    if returncode == 0:
        return [LogInfo(msg=f'recorder exited (code 0): bag {bag} is closed; the rest of the '
                            'run is not recorded')]
    reason = (f'the recorder (`ros2 bag record`) exited with code {returncode}: bag {bag} is '
              'not being recorded (see its output above); stopping the launch')
    return [OpaqueFunction(function=_stop_launch, args=[reason])]


def _stop_launch(context, reason: str):
    raise RecorderError(reason)


# --- the three launch files -----------------------------------------------------------------

def sim_actions(context) -> list:
    """sim.launch.py: the plant (the clock), the scenario_player, the planner (and, with the
    robot, the estimator and the whole-body node), the recorder; all on sim time.

    Raises:
        LaunchArgumentError: see the module docstring.
    """
    plant = argument(context, 'plant')
    namespace = argument(context, 'namespace')
    record = boolean_argument(context, 'record')
    bag = argument(context, 'bag')
    scenario, overrides, bridge = ('', {}, {})
    if argument(context, 'scenario'):
        scenario, overrides, bridge = scenario_file(argument(context, 'scenario'))
    if plant not in PLANTS:  # launch checks its choices, but not for every caller
        raise LaunchArgumentError(f'plant:={plant} is not one of {list(PLANTS)}')
    bridge = bridge_arguments(context, plant, bridge)
    if record:
        check_recording(bag)
    nodes = _suite(plant, namespace, overrides, scenario=bool(scenario), bridge=bridge)
    actions = started_nodes(nodes, True, scenario)
    # every node started here on sim time subscribes /clock (the recorder too): the plant
    # holds sim time at 0 until they are all there
    actions = plant_nodes(nodes, len(actions) + (1 if record else 0)) + actions
    if record:
        actions += recorder_actions(bag, use_sim_time=True)
    return actions


def robot_actions(context) -> list:
    """robot.launch.py: nao_lola_client + the suite on wall time (+ the recorder).

    Raises:
        LaunchArgumentError: see the module docstring.
    """
    namespace = argument(context, 'namespace')
    record = boolean_argument(context, 'record')
    bag = argument(context, 'bag')
    check_driver_package()
    if record:
        check_recording(bag)
    actions = [Node(package=DRIVER_PACKAGE, executable=DRIVER_PACKAGE, name=DRIVER_PACKAGE,
                    namespace=namespace, output='screen'),
               *started_nodes(_suite(None, namespace), False)]
    if record:
        actions += recorder_actions(bag, use_sim_time=False)
    return actions


def suite_actions(context) -> list:
    """suite.launch.py: the suite alone (+ the recorder), for a driver started apart.

    Raises:
        LaunchArgumentError: see the module docstring.
    """
    use_sim_time = boolean_argument(context, 'use_sim_time')
    namespace = argument(context, 'namespace')
    record = boolean_argument(context, 'record')
    bag = argument(context, 'bag')
    if record:
        check_recording(bag)
    actions = started_nodes(_suite(None, namespace), use_sim_time)
    if record:
        actions += recorder_actions(bag, use_sim_time=use_sim_time)
    return actions
