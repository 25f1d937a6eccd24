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


def _installed(base: Path, package: str) -> list[Path]:
    """What a merged colcon install of a message package leaves (the files that matter)."""
    install = base / 'install'
    files = [install / 'lib' / f'lib{package}__rosidl_typesupport_c.so',
             install / 'lib' / 'python3.11' / 'site-packages' / package / 'msg' / '__init__.py',
             install / 'share' / package / 'package.xml',
             install / 'share' / 'ament_index' / 'resource_index' / 'packages' / package,
             install / 'share' / 'colcon-core' / 'packages' / package,
             base / 'build' / package / 'CMakeCache.txt']
    for path in files:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text('')
    return files


def test_a_stand_in_that_the_real_package_replaced_is_removed_from_our_install(tmp_path):
    base = tmp_path / 'build'
    stand_in = _installed(base, 'nao_lola_sensor_msgs')
    ours = _installed(base, 'ismpc')
    kept = _installed(base, 'nao_lola_command_msgs')
    # this build makes nao_lola_command_msgs again, the real nao_lola_sensor_msgs appeared
    building = ['nao_lola_command_msgs', 'tf2_msgs', 'composition_interfaces']
    assert ros_env.stale_packages(base, building) == ['nao_lola_sensor_msgs']
    removed = ros_env.remove_package('nao_lola_sensor_msgs', base)
    assert removed and not any(p.exists() for p in stand_in)
    assert all(p.exists() for p in ours + kept)
    assert ros_env.provided_by('nao_lola_sensor_msgs', [base / 'install']) is None
    assert ros_env.stale_packages(base, building) == []


def test_build_removes_the_stale_stand_in_before_it_builds(tmp_path, monkeypatch):
    base = tmp_path / 'build'
    stand_in = _installed(base, 'nao_lola_sensor_msgs')
    real = tmp_path / 'nao_lola_ws'
    (real / 'share' / 'ament_index' / 'resource_index' / 'packages').mkdir(parents=True)
    (real / 'share' / 'ament_index' / 'resource_index' / 'packages' /
     'nao_lola_sensor_msgs').write_text('')
    monkeypatch.setenv('AMENT_PREFIX_PATH', str(real))
    ran = []

    def colcon(command, **kwargs):  # the build itself: what it was given
        ran.append(sorted(p.name for p in (base / 'src').iterdir()))
        (base / 'install' / 'lib' / 'python3.11' / 'site-packages' / 'ismpc' / 'msg').mkdir(
            parents=True, exist_ok=True)
        (base / 'install' / 'lib' / 'python3.11' / 'site-packages' / 'ismpc' / 'msg' /
         '__init__.py').write_text('')

        class Done:
            returncode = 0
        return Done()
    monkeypatch.setattr(ros_env.subprocess, 'run', colcon)
    monkeypatch.setattr(ros_env, 'fix_wheel_paths', lambda: [])
    lines = []
    real_import = ros_env.importlib.import_module
    with monkeypatch.context() as patch:  # (rclpy and colcon need not be here for this)
        patch.setattr(ros_env.importlib, 'import_module',
                      lambda name: None if name in ('rclpy', 'colcon_core') else
                      real_import(name))
        ros_env.build(base, log=lines.append)
    assert not any(p.exists() for p in stand_in)
    assert 'nao_lola_sensor_msgs' not in ran[0]
    assert any('nao_lola_sensor_msgs: removed our earlier build' in line for line in lines)
    assert any('used as they are: nao_lola_sensor_msgs' in line for line in lines)
    assert (base / ros_env.SETUP_SCRIPT).is_file()


def test_composition_interfaces_is_vendored_and_built_when_absent(tmp_path):
    assert 'composition_interfaces' in ros_env.missing_message_packages(
        {'AMENT_PREFIX_PATH': ''}, own=tmp_path / 'own')
    root = ros_env.write_stand_in('composition_interfaces', tmp_path)
    assert sorted(p.name for p in (root / 'srv').iterdir()) == [
        'ListNodes.srv', 'LoadNode.srv', 'UnloadNode.srv']
    assert '<name>composition_interfaces</name>' in (root / 'package.xml').read_text()
    assert 'Apache License' in (root / 'LICENSE').read_text()
    assert 'DEPENDENCIES rcl_interfaces' in (root / 'CMakeLists.txt').read_text()
    # colcon never finds the vendored copy in the repository itself
    assert (ros_env.REPO / 'third_party' / 'COLCON_IGNORE').is_file()
    command = ros_env.colcon_command(tmp_path, ['composition_interfaces'])
    assert '-DBUILD_TESTING=OFF' in command and str(tmp_path / 'src') in command


def test_the_setup_script_sets_the_ros2_environment(tmp_path):
    import subprocess
    import sys
    install = tmp_path / 'install'
    module = install / 'lib' / 'python3.11' / 'site-packages' / 'ismpc' / 'msg'
    module.mkdir(parents=True)
    script = ros_env.write_setup_script(tmp_path)
    assert script == tmp_path / 'setup.sh'
    printed = subprocess.run(
        ['sh', '-c', f'AMENT_PREFIX_PATH=/elsewhere PATH=/usr/bin:/bin; . {script}; '
         'echo "$AMENT_PREFIX_PATH"; echo "$PYTHONPATH"; echo "$LD_LIBRARY_PATH"; '
         'echo "$PATH"; echo "$ROS_DISTRO"'],
        capture_output=True, text=True, check=True).stdout.splitlines()
    ament, python, libraries, path, distro = printed
    assert ament.split(':') == [str(install), sys.prefix, '/elsewhere']
    assert python.split(':')[0] == str(module.parents[1])
    assert libraries.split(':')[0] == str(install / 'lib')
    assert str(Path(sys.prefix) / 'lib') in libraries.split(':') or \
        not (Path(sys.prefix) / 'lib').is_dir()
    assert path.split(':')[0] == str(Path(sys.executable).parent)
    assert path.split(':')[-2:] == ['/usr/bin', '/bin']
    assert distro == 'jazzy'
