"""Where the suite's parameter files are, and which ones a plant uses.

Lookup order of `config_dir()`:

1. `$ISMPC_CONFIG_DIR`, when set (it must hold the files);
2. the `config/` folder beside the Python packages (a checkout, `pip install -e .`, or a
   `colcon build --symlink-install`);
3. the ament share directory of the `ismpc` package (`share/ismpc/config`, found through
   `AMENT_PREFIX_PATH` as `ros2 launch` finds it): an installed package, whose Python
   modules sit in site-packages with no config/ beside them.

A parameter file that is not found is an error (`ConfigFileError`), never a silent run with a
node's defaults.

Which node gets which of these files is `ismpc_ros.suite.description`'s to say.
"""

import os
from pathlib import Path

from ismpc_core.errors import IsmpcError

PACKAGE = 'ismpc'
CONFIG_DIR_ENV = 'ISMPC_CONFIG_DIR'
SOURCE_CONFIG_DIR = Path(__file__).resolve().parents[2] / 'config'
MARKER = 'whole_body.yaml'  # a folder holding this file is a folder of the suite's files


class ConfigFileError(IsmpcError, FileNotFoundError):
    """A parameter file (or the folder of them) cannot be found."""


def _ament_config_dir() -> Path | None:
    try:
        from ament_index_python.packages import (
            PackageNotFoundError,
            get_package_share_directory,
        )
    except ImportError:
        return None
    try:
        share = Path(get_package_share_directory(PACKAGE))
    except (PackageNotFoundError, ValueError, LookupError):
        return None
    directory = share / 'config'
    return directory if (directory / MARKER).is_file() else None


def config_dir() -> Path:
    """The folder of the parameter files (see the module docstring for the order).

    Raises:
        ConfigFileError: `$ISMPC_CONFIG_DIR` is not a folder, or no folder is found.
    """
    override = os.environ.get(CONFIG_DIR_ENV)
    if override:
        directory = Path(override)
        if not directory.is_dir():
            raise ConfigFileError(f'{CONFIG_DIR_ENV}={override} is not a folder')
        return directory
    if (SOURCE_CONFIG_DIR / MARKER).is_file():
        return SOURCE_CONFIG_DIR
    directory = _ament_config_dir()
    if directory is not None:
        return directory
    raise ConfigFileError(
        f'cannot find the ismpc parameter files: no share/{PACKAGE}/config in '
        f'AMENT_PREFIX_PATH and no {SOURCE_CONFIG_DIR}; set {CONFIG_DIR_ENV}')


def config_file(name: str) -> Path:
    """A parameter file of the config folder, e.g. `config_file('whole_body.yaml')`.

    Raises:
        ConfigFileError: the file does not exist.
    """
    directory = config_dir()
    path = directory / name
    if not path.is_file():
        raise ConfigFileError(f'parameter file {path} does not exist')
    return path
