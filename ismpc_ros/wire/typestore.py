"""Message definitions of the standalone runtime: rosbags' Jazzy typestore plus ours.

Registers, on top of rosbags' `Stores.ROS2_JAZZY` (std_msgs, geometry_msgs, nav_msgs, ...):

- the suite's messages, read from the `.msg` files of `msg_defs/` (ROS type `ismpc/msg/<Name>`),
- the released `nao_lola_sensor_msgs` / `nao_lola_command_msgs` types that the hardware contract
  uses (docs/interface.md section 1), whose field layouts are written out below,
- the request and response of the services the nodes offer (`SERVICES`: std_srvs/srv/Trigger),
  as messages 'pkg/srv/Name_Request' and 'pkg/srv/Name_Response' (rosbags' Jazzy store has
  no services); `ismpc_ros.wire.msgs.service` gives them as one service type.

Under ROS the same `.msg` files are compiled by rosidl (CMakeLists.txt); here rosbags parses them,
so the two backends share one definition of every field.
"""

import os
from pathlib import Path
import site
import sysconfig

from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from ismpc_core.errors import IsmpcError

PACKAGE = 'ismpc'  # the ROS package that generates msg_defs/ (types are ismpc/msg/<Name>)
MESSAGES = ('CoMState', 'Footstep', 'FootstepPlan', 'MpcStatus', 'Push')
MSG_DIR_ENV = 'ISMPC_MSG_DIR'  # overrides where the .msg files are looked for

# Field layouts of nao_lola (ros-sports/nao_lola, Jazzy release), docs/interface.md section 1.
NAO_LOLA_MESSAGES = {
    'nao_lola_sensor_msgs/msg/JointPositions': 'float32[25] positions\n',
    'nao_lola_sensor_msgs/msg/JointStiffnesses': 'float32[25] stiffnesses\n',
    'nao_lola_sensor_msgs/msg/FSR': (
        'float32 l_foot_front_left\nfloat32 l_foot_front_right\n'
        'float32 l_foot_back_left\nfloat32 l_foot_back_right\n'
        'float32 r_foot_front_left\nfloat32 r_foot_front_right\n'
        'float32 r_foot_back_left\nfloat32 r_foot_back_right\n'),
    'nao_lola_sensor_msgs/msg/Accelerometer': 'float32 x\nfloat32 y\nfloat32 z\n',
    'nao_lola_sensor_msgs/msg/Gyroscope': 'float32 x\nfloat32 y\nfloat32 z\n',
    'nao_lola_sensor_msgs/msg/Angle': 'float32 x\nfloat32 y\n',
    'nao_lola_command_msgs/msg/JointPositions': 'uint8[] indexes\nfloat32[] positions\n',
    'nao_lola_command_msgs/msg/JointStiffnesses': 'uint8[] indexes\nfloat32[] stiffnesses\n',
}


# Request and response layouts of std_srvs (Jazzy): an empty request is CDR's one dummy byte,
# as rosidl generates it (std_msgs/Empty's layout).
SERVICES = {
    'std_srvs/srv/Trigger': ('uint8 structure_needs_at_least_one_member\n',
                             'bool success\nstring message\n'),
}


class InterfaceError(IsmpcError):
    """A message definition file is missing or malformed."""


def message_dir_candidates() -> list[Path]:
    """Where the suite's `.msg` files may be, in order of preference.

    `$ISMPC_MSG_DIR`, the source tree's `msg_defs/` (editable install or checkout), the ROS
    install's `share/ismpc/msg/` (found through `$AMENT_PREFIX_PATH`), then the same folder
    under the Python installation's data prefixes (where a non-editable pip install puts the
    files, when setup.py installs them as data files).
    """
    candidates = []
    if os.environ.get(MSG_DIR_ENV):
        candidates.append(Path(os.environ[MSG_DIR_ENV]))
    candidates.append(Path(__file__).resolve().parents[2] / 'msg_defs')
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        if prefix:
            candidates.append(Path(prefix) / 'share' / PACKAGE / 'msg')
    for prefix in (sysconfig.get_path('data'), site.getuserbase()):
        candidates.append(Path(prefix) / 'share' / PACKAGE / 'msg')
    return candidates


def find_message_dir() -> Path:
    """The first candidate directory holding all of `MESSAGES`.

    Raises:
        InterfaceError: no candidate holds them all.
    """
    candidates = message_dir_candidates()
    for directory in candidates:
        if all((directory / f'{name}.msg').is_file() for name in MESSAGES):
            return directory
    raise InterfaceError(
        f'cannot find the ismpc .msg files ({", ".join(MESSAGES)}) in any of '
        f'{[str(c) for c in candidates]}; set {MSG_DIR_ENV}')


def suite_message_texts(directory: Path | None = None) -> dict[str, str]:
    """The suite's message definitions, `{'ismpc/msg/CoMState': text, ...}`."""
    directory = find_message_dir() if directory is None else Path(directory)
    return {f'{PACKAGE}/msg/{name}': (directory / f'{name}.msg').read_text(encoding='utf-8')
            for name in MESSAGES}


def register_definitions(typestore: Typestore, definitions: dict[str, str]) -> None:
    """Parse `.msg` texts with rosbags and add them to a typestore.

    Raises:
        InterfaceError: a definition does not parse (names the type).
    """
    types = {}
    for name, text in definitions.items():
        try:
            types.update(get_types_from_msg(text, name))
        except Exception as exc:  # rosbags raises several parser exception types
            raise InterfaceError(f'cannot parse the definition of {name}: {exc}') from exc
    typestore.register(types)


def register_services(typestore: Typestore, services: dict[str, tuple[str, str]]) -> None:
    """Add services' requests and responses (`SERVICES`' layout) as messages
    '<name>_Request' and '<name>_Response' (rosbags names a parsed type pkg/msg/...)."""
    types = {}
    for name, texts in services.items():
        package, _, short = name.split('/')
        for suffix, text in zip(('_Request', '_Response'), texts, strict=True):
            parsed = get_types_from_msg(text, f'{package}/msg/{short}{suffix}')
            types.update({f'{name}{suffix}': value for value in parsed.values()})
    typestore.register(types)


def build_typestore() -> Typestore:
    """A new typestore: Jazzy + nao_lola + ismpc messages + the services' requests and responses
    (see `ismpc_ros.wire.msgs.typestore`)."""
    store = get_typestore(Stores.ROS2_JAZZY)
    register_definitions(store, NAO_LOLA_MESSAGES)
    register_definitions(store, suite_message_texts())
    register_services(store, SERVICES)
    return store
