"""The pip route's build helpers and the config lookup, without ROS (pure file work)."""

from pathlib import Path

import pytest

from ismpc_ros.suite import config, description
from ismpc_ros.wire import ros_env


def _cmake(root: Path, package: str, text: str) -> Path:
    path = root / 'share' / package / 'cmake' / f'{package}__rosidl_generator_pyExport.cmake'
    path.parent.mkdir(parents=True)
    path.write_text(text, encoding='utf-8')
    return path


def test_fix_wheel_paths_rewrites_only_missing_build_machine_paths(tmp_path):
    import sysconfig

    import numpy
    broken = _cmake(tmp_path, 'std_msgs', (
        'INTERFACE_INCLUDE_DIRECTORIES "/opt/python/cp311-cp311/include/python3.11;'
        '/opt/python/cp312-cp312/lib/python3.12/site-packages/numpy/_core/include"\n'))
    clean = _cmake(tmp_path, 'geometry_msgs', 'INTERFACE_INCLUDE_DIRECTORIES "/usr/include"\n')
    assert ros_env.fix_wheel_paths(tmp_path, dry_run=True) == [broken]
    assert '/opt/python' in broken.read_text()              # a dry run writes nothing
    assert ros_env.fix_wheel_paths(tmp_path) == [broken]
    text = broken.read_text()
    assert '/opt/python' not in text
    assert sysconfig.get_paths()['include'] in text and numpy.get_include() in text
    assert clean.read_text() == 'INTERFACE_INCLUDE_DIRECTORIES "/usr/include"\n'
    assert ros_env.fix_wheel_paths(tmp_path) == []            # idempotent


def test_stand_ins_carry_the_runtime_definitions(tmp_path):
    from ismpc_ros.wire.typestore import NAO_LOLA_MESSAGES
    for package in ros_env.STAND_INS:
        root = ros_env.write_stand_in(package, tmp_path)
        assert (root / 'package.xml').read_text().count(f'<name>{package}</name>') == 1
        assert 'rosidl_generate_interfaces' in (root / 'CMakeLists.txt').read_text()
    for full, text in NAO_LOLA_MESSAGES.items():
        package, _, name = full.split('/')
        assert (tmp_path / package / 'msg' / f'{name}.msg').read_text() == text
    assert 'TransformStamped[] transforms' in (
        tmp_path / 'tf2_msgs' / 'msg' / 'TFMessage.msg').read_text()
    assert 'DEPENDENCIES geometry_msgs' in (tmp_path / 'tf2_msgs' / 'CMakeLists.txt').read_text()


def test_real_message_packages_are_used_where_installed(tmp_path):
    # a prefix whose ament index registers nao_lola_sensor_msgs: no stand-in for it
    index = tmp_path / 'ws' / 'share' / 'ament_index' / 'resource_index' / 'packages'
    index.mkdir(parents=True)
    (index / 'nao_lola_sensor_msgs').write_text('')
    env = {'AMENT_PREFIX_PATH': str(tmp_path / 'ws')}
    own = tmp_path / 'own' / 'install'
    missing = ros_env.missing_message_packages(env, own=own)
    assert 'nao_lola_sensor_msgs' not in missing
    assert 'nao_lola_command_msgs' in missing
    # our own earlier build does not count as installed: its stand-ins are rebuilt
    own_index = own / 'share' / 'ament_index' / 'resource_index' / 'packages'
    own_index.mkdir(parents=True)
    (own_index / 'tf2_msgs').write_text('')
    env['AMENT_PREFIX_PATH'] += f':{own}'
    assert 'tf2_msgs' in ros_env.missing_message_packages(env, own=own)


def test_child_environment_finds_a_build_without_sourcing(tmp_path):
    install = tmp_path / 'install'
    module = install / 'lib' / 'python3.11' / 'site-packages' / 'ismpc' / 'msg'
    module.mkdir(parents=True)
    (module / '__init__.py').write_text('')
    assert ros_env.is_built(install)
    env = ros_env.child_environment({'PATH': '/bin'}, install=install)
    assert env['AMENT_PREFIX_PATH'].split(':')[0] == str(install)
    assert env['LD_LIBRARY_PATH'].split(':')[0] == str(install / 'lib')
    assert env['PYTHONPATH'].split(':')[0] == str(module.parents[1])
    # no build: the environment is left as it is (a sourced workspace needs nothing)
    assert ros_env.child_environment({'PATH': '/bin'}, install=tmp_path / 'none') == {
        'PATH': '/bin'}


def test_prefix_follows_the_environment(monkeypatch, tmp_path):
    monkeypatch.setenv(ros_env.PREFIX_ENV, str(tmp_path / 'p'))
    assert ros_env.prefix() == tmp_path / 'p'
    assert ros_env.install_dir() == tmp_path / 'p' / 'install'


def test_config_lookup_order_and_missing_files(monkeypatch, tmp_path):
    monkeypatch.delenv(config.CONFIG_DIR_ENV, raising=False)
    assert config.config_dir() == config.SOURCE_CONFIG_DIR      # the checkout's config/
    assert description.planner_file('lip').name == 'gait_planner_lip.yaml'
    assert description.planner_file('pybullet').name == 'gait_planner.yaml'
    with pytest.raises(config.ConfigFileError, match='unknown plant'):
        description.planner_file('gazebo')
    monkeypatch.setenv(config.CONFIG_DIR_ENV, str(tmp_path))
    assert config.config_dir() == tmp_path
    with pytest.raises(config.ConfigFileError, match='does not exist'):
        config.config_file('whole_body.yaml')                  # never a run with defaults
    monkeypatch.setenv(config.CONFIG_DIR_ENV, str(tmp_path / 'nowhere'))
    with pytest.raises(config.ConfigFileError, match='is not a folder'):
        config.config_dir()


def test_lip_plant_takes_its_pendulum_from_the_planner_parameters():
    overrides = description.lip_plant_overrides({'planner.com_height': 0.3,
                                            'planner.sampling_period': 0.005})
    assert overrides == {'com_height': 0.3, 'reference_period': 0.005,
                         'integration_period': 0.005}
    from ismpc_core.planner import GaitPlannerConfig
    assert description.lip_plant_overrides({})['com_height'] == GaitPlannerConfig().com_height


def test_a_node_executable_without_rclpy_says_so_and_exits_2(repo):
    import importlib.util
    import subprocess
    import sys
    if importlib.util.find_spec('rclpy') is not None:
        pytest.skip('rclpy is installed here')
    result = subprocess.run([sys.executable, str(repo / 'scripts' / 'gait_planner')],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    assert 'rclpy is not installed' in result.stderr and 'Traceback' not in result.stderr
