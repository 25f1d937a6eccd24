"""ROS packaging: package.xml, colcon, CMakeLists/launch/setup references, message files."""

import argparse
import ast
import importlib
import os
from pathlib import Path
import re
import shutil
import subprocess
import sys

import pytest

from ismpc_ros.wire.typestore import MESSAGES, NAO_LOLA_MESSAGES

REPO = Path(__file__).resolve().parents[2]

# docs/interface.md section 3: (constants, fields) per message, as (type, name).
EXPECTED_FIELDS = {
    'CoMState': [('std_msgs/Header', 'header'), ('geometry_msgs/Point', 'position'),
                 ('geometry_msgs/Vector3', 'velocity'), ('geometry_msgs/Vector3', 'acceleration')],
    'Footstep': [('uint8', 'side'), ('geometry_msgs/Pose', 'pose'),
                 ('builtin_interfaces/Time', 'touchdown'), ('builtin_interfaces/Time', 'liftoff')],
    'FootstepPlan': [('std_msgs/Header', 'header'), ('int32', 'phase'), ('Footstep[]', 'steps')],
    'MpcStatus': [('std_msgs/Header', 'header'), ('uint8', 'status'), ('float64', 'solve_time'),
                  ('float64', 'tick_time'), ('int32', 'iterations'), ('float64', 'cost'),
                  ('float64', 'stability_residual'), ('string', 'message'),
                  ('float64', 'com_divergence'), ('float64', 'support_divergence')],
    'Push': [('std_msgs/Header', 'header'), ('string', 'link'),
             ('geometry_msgs/Vector3', 'force'), ('float64', 'duration')],
}
EXPECTED_CONSTANTS = {
    'Footstep': {'LEFT': 0, 'RIGHT': 1},
    'FootstepPlan': {'LEFT_STANCE': 0, 'RIGHT_STANCE': 1, 'DOUBLE_STANCE': 2},
    'MpcStatus': {'OK': 0, 'INACCURATE': 1, 'FALLBACK': 2, 'STOPPED': 3},
}


def _cmake() -> str:
    return (REPO / 'CMakeLists.txt').read_text()


def test_package_xml_parses_with_catkin_pkg():
    from catkin_pkg.package import parse_package
    package = parse_package(str(REPO / 'package.xml'))
    package.validate()
    assert package.name == 'ismpc'
    assert package.package_format == 3
    assert package.get_build_type() == 'ament_cmake'
    assert 'rosidl_interface_packages' in [g.name for g in package.member_of_groups]
    buildtool = {d.name for d in package.buildtool_depends}
    assert {'ament_cmake', 'ament_cmake_python', 'rosidl_default_generators'} <= buildtool
    exec_deps = {d.name for d in package.exec_depends}
    assert {'rosidl_default_runtime', 'rclpy', 'launch_ros', 'nao_lola_client'} <= exec_deps


def test_every_cmake_find_package_is_a_package_xml_dependency():
    from catkin_pkg.package import parse_package
    package = parse_package(str(REPO / 'package.xml'))
    declared = {d.name for group in (package.buildtool_depends, package.build_depends,
                                     package.test_depends) for d in group}
    found = set(re.findall(r'find_package\((\w+)', _cmake()))
    assert found and found <= declared, found - declared


def test_interface_package_name_is_not_a_python_package_of_ours():
    # rosidl generates a Python module named after the ROS package.
    assert not (REPO / 'ismpc').exists()


def _colcon_packages(workspace: Path, base_path: str = 'src') -> list[tuple[str, str]]:
    """(name, type) of the packages colcon discovers in `workspace/base_path`."""
    colcon = shutil.which('colcon')
    if colcon:
        done = subprocess.run([colcon, '--log-base', os.devnull, 'list', '--base-paths',
                               base_path], cwd=workspace, capture_output=True, text=True)
        if done.returncode == 0:
            rows = [line.split('\t') for line in done.stdout.splitlines() if line.strip()]
            return sorted((row[0], row[2].strip('()')) for row in rows)
    # Without colcon-package-information (the `list` verb): colcon's own discovery API.
    from colcon_core.package_discovery import add_package_discovery_arguments, discover_packages
    from colcon_core.package_identification import get_package_identification_extensions
    parser = argparse.ArgumentParser()
    add_package_discovery_arguments(parser)
    cwd = os.getcwd()
    try:
        os.chdir(workspace)
        args = parser.parse_args(['--base-paths', base_path])
        found = discover_packages(args, get_package_identification_extensions())
    finally:
        os.chdir(cwd)
    return sorted((d.name, d.type) for d in found)


def test_colcon_finds_one_ament_cmake_package(tmp_path):
    # The Jazzy workflow: the clone in <workspace>/src, `colcon build` in the workspace.
    pytest.importorskip('colcon_core')
    pytest.importorskip('colcon_ros')
    (tmp_path / 'src').mkdir()
    (tmp_path / 'src' / 'ismpc').symlink_to(REPO, target_is_directory=True)
    assert _colcon_packages(tmp_path) == [('ismpc', 'ros.ament_cmake')]
    # The clone used as the workspace itself finds the same single package.
    assert _colcon_packages(REPO, '.') == [('ismpc', 'ros.ament_cmake')]


def test_the_root_package_generates_the_messages():
    # colcon does not descend into a package, so a package.xml below the root (say in
    # msg_defs/) would never be built: the root package must be the interface package.
    from catkin_pkg.package import parse_package
    # (a folder with a COLCON_IGNORE is never crawled: third_party/'s vendored package is built
    # only where `ismpc ros-build` copies it)
    ignored = [p.parent for p in REPO.rglob('COLCON_IGNORE')]
    nested = [p for p in REPO.rglob('package.xml') if p.parent != REPO and
              not {'build', 'install', 'log', '.git'} & set(p.relative_to(REPO).parts) and
              not any(folder in p.parents for folder in ignored)]
    assert nested == []
    assert (REPO / 'third_party' / 'COLCON_IGNORE').is_file()
    package = parse_package(str(REPO / 'package.xml'))
    assert 'rosidl_interface_packages' in [g.name for g in package.member_of_groups]
    assert 'rosidl_default_generators' in {d.name for d in package.buildtool_depends}
    assert 'rosidl_default_runtime' in {d.name for d in package.exec_depends}
    cmake = _cmake()
    assert re.search(r'project\(ismpc\)', cmake)
    assert re.search(r'rosidl_generate_interfaces\(\$\{PROJECT_NAME\}', cmake)
    # ament_cmake_python and rosidl both install Python; ours must not shadow rosidl's module.
    installed = set(re.findall(r'ament_python_install_package\((\w+)\)', cmake))
    assert package.name not in installed


def test_cmake_generates_every_message_from_msg_defs():
    cmake = _cmake()
    listed = re.search(r'set\(ismpc_MESSAGES ([\w ]+)\)', cmake).group(1).split()
    assert sorted(listed) == sorted(MESSAGES)
    for name in listed:
        assert (REPO / 'msg_defs' / f'{name}.msg').is_file()
    # rosidl's "<absolute base>:<relative path>" tuple with a msg/ parent folder.
    assert '"${CMAKE_CURRENT_BINARY_DIR}:msg/${_msg}.msg"' in cmake
    assert sorted(p.stem for p in (REPO / 'msg_defs').glob('*.msg')) == sorted(MESSAGES)


def test_cmake_installs_existing_python_packages_programs_and_directories():
    cmake = _cmake()
    for package in re.findall(r'ament_python_install_package\((\w+)\)', cmake):
        assert (REPO / package / '__init__.py').is_file(), package
    assert set(re.findall(r'ament_python_install_package\((\w+)\)', cmake)) == {
        'ismpc_core', 'ismpc_ros', 'ismpc_sim_bridge'}
    programs = re.search(r'install\(PROGRAMS(.*?)DESTINATION lib/\$\{PROJECT_NAME\}', cmake,
                         re.S).group(1).split()
    assert programs
    for program in programs:
        path = REPO / program
        assert path.is_file() and os.access(path, os.X_OK), program
    for directory in re.search(r'install\(DIRECTORY (.*?) DESTINATION', cmake).group(1).split():
        assert (REPO / directory).is_dir(), directory
    assert (REPO / 'test' / 'ros').is_dir()


def _programs() -> list[Path]:
    cmake = _cmake()
    block = re.search(r'install\(PROGRAMS(.*?)DESTINATION', cmake, re.S).group(1)
    return [REPO / p for p in block.split()]


@pytest.mark.parametrize('program', _programs(), ids=lambda p: p.name)
def test_every_executable_entry_point_imports(program):
    tree = ast.parse(program.read_text())
    imports = [n for n in tree.body if isinstance(n, ast.ImportFrom)]
    targets = [(n.module, alias.name) for n in imports for alias in n.names
               if n.module.startswith('ismpc_ros')]
    assert targets, f'{program} imports no entry point'
    for module, name in targets:
        assert callable(getattr(importlib.import_module(module), name))
    assert program.read_text().startswith('#!/usr/bin/env python3')


def test_setup_console_script_imports():
    setup = (REPO / 'setup.py').read_text()
    for module, name in re.findall(r"'\w+ = ([\w.]+):(\w+)'", setup):
        assert callable(getattr(importlib.import_module(module), name))


def _launch_files() -> list[Path]:
    return sorted((REPO / 'launch').glob('*.launch.py'))


LAUNCH_MODULE = REPO / 'ismpc_ros' / 'suite' / 'launch.py'


def _installed_dirs() -> list[str]:
    return re.search(r'install\(DIRECTORY (.*?) DESTINATION share/\$\{PROJECT_NAME\}',
                     _cmake()).group(1).split()


@pytest.mark.parametrize('launch_file', _launch_files(), ids=lambda p: p.name)
def test_launch_files_build_on_the_installed_launch_module(launch_file):
    tree = ast.parse(launch_file.read_text())
    functions = {n.name for n in tree.body if isinstance(n, ast.FunctionDef)}
    assert 'generate_launch_description' in functions
    imported = {(n.module, a.name) for n in tree.body if isinstance(n, ast.ImportFrom)
                for a in n.names}
    # the launch files run from share/ismpc/launch: the module must be an installed package's
    assert ('ismpc_ros.suite', 'launch') in imported
    assert 'ament_python_install_package(ismpc_ros)' in _cmake()
    assert 'launch' in _installed_dirs()
    attributes = {n.attr for n in ast.walk(tree) if isinstance(n, ast.Attribute)
                  and isinstance(n.value, ast.Name) and n.value.id == 'suite_launch'}
    module = ast.parse(LAUNCH_MODULE.read_text())
    defined = {n.name for n in module.body if isinstance(n, ast.FunctionDef)}
    assert attributes and attributes <= defined


def test_the_suite_description_references_existing_files_and_executables():
    tree = ast.parse((REPO / 'ismpc_ros' / 'suite' / 'description.py').read_text())
    strings = [n.value for n in ast.walk(tree) if isinstance(n, ast.Constant)
               and isinstance(n.value, str)]
    yamls = [name for name in strings if name.endswith('.yaml') and name != '.yaml']
    assert yamls and 'config' in _installed_dirs()
    for name in yamls:  # found through ismpc_ros.suite.config: config/ or share/ismpc/config
        if name.endswith('.graph.yaml'):
            assert (REPO / 'launch' / name).is_file(), name
            continue
        assert (REPO / 'config' / name).is_file(), name
    from ismpc_ros.suite.description import PLANNER_FILES
    for name in PLANNER_FILES.values():
        assert (REPO / 'config' / name).is_file(), name
    installed = {p.name for p in _programs()}
    executables = [call.args[0].value for call in ast.walk(tree)
                   if isinstance(call, ast.Call) and getattr(call.func, 'id', '') == 'node'
                   and call.args and isinstance(call.args[0], ast.Constant)]
    assert set(executables) == {'nao_sim_bridge', 'lip_plant', 'scenario_player',
                                'state_estimator', 'gait_planner', 'whole_body',
                                'walk_visualizer', 'robot_state'}
    assert set(executables) <= installed


def _real_launch_context(**arguments):
    from launch import LaunchContext
    context = LaunchContext()
    context.launch_configurations.update(arguments)
    return context


@pytest.mark.parametrize('launch_file', _launch_files(), ids=lambda p: p.name)
def test_launch_descriptions_build_when_launch_is_installed(launch_file):
    pytest.importorskip('launch_ros')
    spec = importlib.util.spec_from_file_location(launch_file.stem.replace('.', '_'),
                                                  launch_file)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    description = module.generate_launch_description()
    assert description.entities
    # what `ros2 launch --show-args` lists: the file's own arguments, nothing included
    listed = [a.name for a in description.get_launch_arguments()]
    expected = {'sim': ['plant', 'scenario', 'bridge_startup', 'bridge_accelerometer',
                        'namespace', 'record', 'bag'],
                'robot': ['namespace', 'record', 'bag'],
                'suite': ['use_sim_time', 'namespace', 'record', 'bag']}
    assert listed == expected[launch_file.name.split('.')[0]]


def test_launch_actions_build_on_the_real_launch_api():
    pytest.importorskip('launch_ros')
    from launch.actions import ExecuteProcess, RegisterEventHandler
    from launch_ros.actions import Node

    from ismpc_ros.suite import description
    from ismpc_ros.suite import launch as suite_launch
    base = {'namespace': 'robot', 'record': 'false', 'bag': 'b', 'scenario': ''}
    bridge = {'bridge_startup': '', 'bridge_accelerometer': ''}  # (empty: as the scenario)
    from launch.utilities import perform_substitutions

    from ismpc_ros.ros.adapter import NICENESS_ENV
    for plant in ('pybullet', 'lip'):  # every node of the suite (its viewers too), no player
        context = _real_launch_context(**base, **bridge, plant=plant)
        actions = suite_launch.sim_actions(context)
        assert len(actions) == len(description.suite(plant))
        assert all(isinstance(a, Node) for a in actions)
        # the simulated world and the viewers below the controllers (description.NICENESS),
        # set by each process itself: the launch's output keeps the executables' names
        nice = {a.node_executable: dict(
            (perform_substitutions(context, k), perform_substitutions(context, v))
            for k, v in (a.additional_env or [])).get(NICENESS_ENV) for a in actions}
        wanted = {n.executable: description.NICENESS[n.role] for n in description.suite(plant)}
        assert nice == {k: (str(v) if v else None) for k, v in wanted.items()}, nice
        assert nice['gait_planner'] is None and int(nice[actions[0].node_executable]) > 0
    actions = suite_launch.suite_actions(_real_launch_context(**base,
                                                                    use_sim_time='true'))
    assert len(actions) == len(description.suite(None))
    actions = suite_launch.recorder_actions('new_bag', use_sim_time=True)
    assert [type(a) for a in actions] == [ExecuteProcess, RegisterEventHandler]


def test_graph_file_references_existing_parameter_files():
    from ismpc_ros.suite.graph import load_graph
    spec = load_graph(REPO / 'launch' / 'lip_sim.graph.yaml')
    assert [n.executable for n in spec.nodes] == ['lip_plant', 'gait_planner', 'walk_visualizer']


def test_parameter_files_use_ros_parameters_format_for_any_namespace():
    import yaml

    from ismpc_ros.params.files import load_ros_parameters, node_key_matches
    from ismpc_ros.suite.graph import EXECUTABLES
    for path in sorted((REPO / 'config').glob('*.yaml')):
        content = yaml.safe_load(path.read_text())
        assert len(content) == 1 and 'ros__parameters' in list(content.values())[0], path
    for executable in EXECUTABLES:  # the nodes of ismpc_ros (one file each)
        path = REPO / 'config' / f'{executable}.yaml'
        content = yaml.safe_load(path.read_text())
        # rcl prefixes a key without '/' with '/', so `gait_planner:` would not reach
        # /robot/gait_planner under `namespace:=robot`: the files use `/**/<node>`.
        assert list(content) == [f'/**/{path.stem}'], path
        assert 'ros__parameters' in content[f'/**/{path.stem}']
        for namespace in ('/', '/robot', '/a/b'):
            assert load_ros_parameters(path, path.stem, namespace), (path, namespace)
        assert node_key_matches(list(content)[0], f'/robot/{path.stem}')
        assert not node_key_matches(list(content)[0], f'/robot/{path.stem}_2')


def test_ros_parameter_file_keys_follow_rcl_wildcards(tmp_path):
    from ismpc_ros.params.files import load_ros_parameters
    path = tmp_path / 'params.yaml'
    path.write_text(
        '/**:\n  ros__parameters: {a: 1, b: 1, c: 1}\n'
        'gait_planner:\n  ros__parameters: {b: 2}\n'
        '/robot/*:\n  ros__parameters: {c: 3, nested: {x: 0.5}}\n'
        '/robot/other:\n  ros__parameters: {c: 4}\n')
    assert load_ros_parameters(path, 'gait_planner') == {'a': 1, 'b': 2, 'c': 1}
    assert load_ros_parameters(path, 'gait_planner', '/robot') == {
        'a': 1, 'b': 1, 'c': 3, 'nested.x': 0.5}
    assert load_ros_parameters(path, 'gait_planner', '/robot/deeper') == {'a': 1, 'b': 1, 'c': 1}


DEBIAN_PYTHON = Path('/usr/bin/python3')
ROSIDL_APT = 'apt-get install -y python3-rosidl python3-empy'

# msg -> IDL with rosidl_adapter, then IDL -> definitions with rosidl_parser: the two steps
# rosidl_generate_interfaces runs before any generator (CMakeLists.txt feeds it <build>/msg/).
_IDL_SCRIPT = """
import json, pathlib, sys
from rosidl_adapter import convert_to_idl
from rosidl_parser.definition import AbstractNestedType, AbstractString, Message, NamespacedType
from rosidl_parser.parser import parse_idl_string
base, out = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2])
def name(t):
    if isinstance(t, AbstractNestedType):
        return name(t.value_type) + '[]'
    if isinstance(t, NamespacedType):
        return '/'.join(t.namespaced_name())
    return 'string' if isinstance(t, AbstractString) else t.typename
result = {}
for msg in sorted((base / 'msg').glob('*.msg')):
    idl = convert_to_idl(base, 'ismpc', msg.relative_to(base), out)
    (message,) = parse_idl_string(idl.read_text(encoding='utf-8')).get_elements_of_type(Message)
    result[message.structure.namespaced_type.name] = {
        'idl': str(idl.relative_to(out)),
        'fields': [[name(m.type), m.name] for m in message.structure.members],
        'constants': {c.name: c.value for c in message.constants}}
sys.stdout.write('JSON' + json.dumps(result))
"""
_IDL_BASIC = {'float64': 'double', 'float32': 'float', 'bool': 'boolean', 'byte': 'octet'}


def _debian_python(*modules: str) -> str:
    if not DEBIAN_PYTHON.exists():
        pytest.skip('no Debian /usr/bin/python3')
    probe = subprocess.run([str(DEBIAN_PYTHON), '-c', f'import {", ".join(modules)}'],
                           capture_output=True)
    if probe.returncode != 0:
        pytest.skip(f'Debian rosidl is not installed ({ROSIDL_APT})')
    return str(DEBIAN_PYTHON)


def test_msg_files_parse_with_debian_rosidl():
    python = _debian_python('rosidl_adapter.parser')
    script = (
        'import json, sys\n'
        'from rosidl_adapter.parser import parse_message_file\n'
        'out = {}\n'
        'for path in sys.argv[1:]:\n'
        '    spec = parse_message_file("ismpc", path)\n'
        '    out[spec.base_type.type] = {\n'
        '        "fields": [[str(f.type), f.name] for f in spec.fields],\n'
        '        "constants": {c.name: c.value for c in spec.constants}}\n'
        'print(json.dumps(out))\n')
    paths = [str(REPO / 'msg_defs' / f'{name}.msg') for name in MESSAGES]
    done = subprocess.run([python, '-c', script, *paths], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    import json
    parsed = json.loads(done.stdout)
    for name, expected in EXPECTED_FIELDS.items():
        got = [(t.replace('/msg/', '/'), n) for t, n in parsed[name]['fields']]
        want = [(t if '/' in t or t[0].islower() else f'ismpc/{t}', n) for t, n in expected]
        assert got == want, name
        for key, value in EXPECTED_CONSTANTS.get(name, {}).items():
            assert parsed[name]['constants'][key] == value


def test_msg_files_convert_to_idl_and_parse_like_rosidl_generate_interfaces(tmp_path):
    python = _debian_python('rosidl_adapter.msg', 'rosidl_parser.parser', 'em')
    base = tmp_path / 'build'
    (base / 'msg').mkdir(parents=True)
    for name in MESSAGES:  # what CMakeLists.txt's configure_file(... COPYONLY) does
        shutil.copy(REPO / 'msg_defs' / f'{name}.msg', base / 'msg' / f'{name}.msg')
    done = subprocess.run([python, '-c', _IDL_SCRIPT, str(base), str(tmp_path / 'idl')],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    import json
    parsed = json.loads(done.stdout.split('JSON', 1)[1])
    assert sorted(parsed) == sorted(MESSAGES)
    for name, expected in EXPECTED_FIELDS.items():
        assert parsed[name]['idl'] == f'msg/{name}.idl'
        want = []
        for typ, field in expected:
            array = typ.endswith('[]')
            typ = typ.removesuffix('[]')
            if '/' in typ:
                typ = typ.replace('/', '/msg/')
            elif typ[0].isupper():
                typ = f'ismpc/msg/{typ}'
            else:
                typ = _IDL_BASIC.get(typ, typ)
            want.append([typ + ('[]' if array else ''), field])
        assert parsed[name]['fields'] == want, name
        for key, value in EXPECTED_CONSTANTS.get(name, {}).items():
            assert parsed[name]['constants'][key] == value


def test_nao_lola_layouts_match_interface():
    from ismpc_ros.wire import msgs
    store = msgs.typestore()
    assert set(NAO_LOLA_MESSAGES) <= set(store.fielddefs)
    joint_positions = msgs.get('nao_lola_sensor_msgs/msg/JointPositions')()
    assert joint_positions.positions.shape == (25,)
    fsr = [f[0] for f in store.fielddefs['nao_lola_sensor_msgs/msg/FSR'][1]]
    assert fsr == ['l_foot_front_left', 'l_foot_front_right', 'l_foot_back_left',
                   'l_foot_back_right', 'r_foot_front_left', 'r_foot_front_right',
                   'r_foot_back_left', 'r_foot_back_right']
    command = msgs.get('nao_lola_command_msgs/msg/JointStiffnesses')()
    assert command.indexes.dtype.name == 'uint8' and command.stiffnesses.dtype.name == 'float32'


def test_python_is_310_compatible_syntax():
    # ast with feature_version catches 3.11+ syntax in the ROS layer (Jazzy ships 3.12, but
    # the package claims 3.10+).
    for path in list((REPO / 'ismpc_ros').rglob('*.py')) + _launch_files():
        ast.parse(path.read_text(), feature_version=(3, 10))
    assert sys.version_info >= (3, 10)


def test_message_files_are_found_in_every_install_layout(tmp_path, monkeypatch):
    import sysconfig

    from ismpc_ros.wire import typestore
    # A non-editable pip install has no msg_defs/ beside the packages: setup.py must install
    # the files to <data prefix>/share/ismpc/msg, the same place as the ROS install.
    candidates = typestore.message_dir_candidates()
    assert Path(sysconfig.get_path('data')) / 'share' / 'ismpc' / 'msg' in candidates
    assert candidates[0] == REPO / 'msg_defs'
    # $ISMPC_MSG_DIR comes first, then the ROS install (AMENT_PREFIX_PATH).
    share = tmp_path / 'install' / 'share' / 'ismpc' / 'msg'
    share.mkdir(parents=True)
    for name in MESSAGES:
        shutil.copy(REPO / 'msg_defs' / f'{name}.msg', share)
    monkeypatch.setenv('AMENT_PREFIX_PATH', str(tmp_path / 'install'))
    assert share in typestore.message_dir_candidates()
    monkeypatch.setenv(typestore.MSG_DIR_ENV, str(share))
    assert typestore.find_message_dir() == share
    monkeypatch.setenv(typestore.MSG_DIR_ENV, str(tmp_path / 'nowhere'))
    assert typestore.find_message_dir() == REPO / 'msg_defs'


def test_every_script_is_an_installed_executable():
    # `ros2 run ismpc <node>` finds only what install(PROGRAMS ...) puts in lib/ismpc.
    scripts = {p.name for p in (REPO / 'scripts').iterdir() if p.is_file()}
    assert scripts == {p.name for p in _programs()}
