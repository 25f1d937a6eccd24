"""ROS 2 parameter files (`<node name pattern>: {ros__parameters: {...}}`): the one reader.

The files in config/ serve `ros2 launch` and every launcher of this package alike, so they are
read the way rcl reads a `--params-file`: rcl's `*` and `/**` wildcards in the node keys, every
matching entry applied in file order (later ones win), nested keys joined with '.'. Which node
gets which files is `ismpc_ros.suite.description`'s business, not this module's.
"""

from pathlib import Path
import re

from ismpc_core.errors import InputFileError
from ismpc_core.files import excerpt, load_yaml


class ParameterFileError(InputFileError):
    """A parameter file is missing or not in the ros__parameters format (names the file)."""


def flatten(values: dict, prefix: str = '') -> dict:
    flat = {}
    for key, value in values.items():
        if isinstance(value, dict):
            flat.update(flatten(value, f'{prefix}{key}.'))
        else:
            flat[f'{prefix}{key}'] = value
    return flat


def node_key_matches(key: str, fully_qualified_name: str) -> bool:
    """Whether a ros__parameters file key applies to a node, with rcl's wildcard rules.

    A key is a node's fully qualified name, a leading '/' implied (`gait_planner` is
    `/gait_planner`); `*` stands for any part of one name token and `/**` for any number of
    namespace tokens, none included (`/**/gait_planner` matches `/gait_planner` and
    `/robot/gait_planner`; `/**` matches every node).
    """
    key = '/' + key.lstrip('/')
    pattern = []
    for token in key.split('/')[1:]:
        if token == '**':
            pattern.append('(?:/[^/]+)*')
        else:
            pattern.append('/' + '[^/]*'.join(re.escape(part) for part in token.split('*')))
    return re.fullmatch(''.join(pattern), fully_qualified_name) is not None


def read_parameter_file(path: Path | str) -> dict:
    """A ros__parameters file's mapping, read by `ismpc_core.files.load_yaml` (a regular file,
    capped, no key twice, no alias bomb).

    Raises:
        ParameterFileError: unreadable, not YAML, or not a mapping.
    """
    content = load_yaml(path, what='parameter file', error=ParameterFileError)
    if content is None:
        return {}
    if not isinstance(content, dict):
        raise ParameterFileError(f'{path}: expected a mapping of node names to ros__parameters')
    return content


def load_ros_parameters(path: Path | str, node_name: str, namespace: str = '/') -> dict:
    """The flat `{name: value}` a ros__parameters file gives a node.

    Every entry whose key matches the node's fully qualified name (`node_key_matches`)
    applies, in file order, later ones winning, as rclpy applies a `--params-file`.

    Raises:
        ParameterFileError: the file is missing, not a regular file, too large, or not in the
            ros__parameters format.
    """
    path = Path(path)
    content = read_parameter_file(path)
    fqn = namespace.rstrip('/') + '/' + node_name
    result = {}
    for key, entry in content.items():
        if not isinstance(key, str) or not node_key_matches(key, fqn):
            continue
        if not isinstance(entry, dict) or 'ros__parameters' not in entry:
            raise ParameterFileError(f'{path}: key {excerpt(key)} must hold a ros__parameters '
                                     'mapping')
        values = entry['ros__parameters']
        if values is None:
            continue
        if not isinstance(values, dict):
            raise ParameterFileError(f'{path}: {key}.ros__parameters must be a mapping, got '
                                     f'{excerpt(values)}')
        result.update(flatten(values))
    return result
