"""The package layout's rules (docs/README.md draws the tree): rooms, not loose modules; the
arrows between the rooms point one way; nodes never read bags; one suite description."""

import ast
from pathlib import Path
import subprocess

import pytest

REPO = Path(__file__).resolve().parents[1]
ROS = REPO / 'ismpc_ros'


def _imports(path: Path) -> set[str]:
    """Every module a file imports (absolute names; relative ones resolved)."""
    tree = ast.parse(path.read_text(encoding='utf-8'))
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            module = node.module or ''
            if node.level:
                base = path.relative_to(REPO).with_suffix('').parts[:-node.level]
                module = '.'.join((*base, module)) if module else '.'.join(base)
            names.add(module)
            names.update(f'{module}.{alias.name}' for alias in node.names)
    return names


def _room(module: str) -> str | None:
    parts = module.split('.')
    return parts[1] if parts[0] == 'ismpc_ros' and len(parts) > 1 else None


def test_ismpc_ros_has_rooms_and_no_loose_module_but_the_cli():
    entries = sorted(p.name for p in ROS.iterdir() if p.name != '__pycache__')
    assert len(entries) <= 14, entries
    loose = [e for e in entries if e.endswith('.py') and e not in ('__init__.py', 'cli.py')]
    assert loose == []
    for entry in entries:
        if not entry.endswith('.py'):
            assert (ROS / entry / '__init__.py').is_file(), entry


def test_no_node_reads_bags():
    for path in (ROS / 'nodes').glob('*.py'):
        imported = _imports(path)
        assert not any(m == 'rosbags' or m.startswith(('rosbags.', 'ismpc_ros.bags'))
                       for m in imported), path.name


def test_ismpc_core_knows_nothing_of_ros():
    for path in (REPO / 'ismpc_core').rglob('*.py'):
        assert not any(m.startswith(('ismpc_ros', 'rclpy', 'rosbags')) for m in _imports(path)), \
            path


# the rooms bottom-up: a room imports only rooms of the layers below its own (imports deferred
# into functions count too: they are arrows all the same). Nothing imports the commands but
# the CLI; the nodes know nothing of what runs them (suite, runs, sweeps, commands).
LAYERS = (('wire',), ('params', 'runtime', 'bags'), ('ros', 'plots'), ('nodes',), ('suite',),
          ('runs',), ('sweeps',), ('commands',))
LAYER = {room: i for i, rooms in enumerate(LAYERS) for room in rooms}


def test_every_room_has_a_layer():
    rooms = {p.name for p in ROS.iterdir() if p.is_dir() and p.name != '__pycache__'}
    assert rooms == set(LAYER)


@pytest.mark.parametrize('room', sorted(LAYER))
def test_no_room_imports_a_room_above_it(room):
    for path in (ROS / room).rglob('*.py'):
        for module in _imports(path):
            other = _room(module)
            if other is None or other == room or other in ('cli', '__init__'):
                continue
            assert LAYER[other] < LAYER[room], f'{path.relative_to(REPO)} imports {module}'


def test_parameter_files_are_named_in_at_most_two_modules():
    out = subprocess.run(['grep', '-rlE', 'planner_file|gait_planner.yaml', 'ismpc_ros',
                          '--include=*.py'], cwd=REPO, capture_output=True, text=True).stdout
    assert len(out.split()) <= 2, out
    readers = [p for p in ROS.rglob('*.py') if 'load_ros_parameters(' in p.read_text()]
    assert sorted(p.relative_to(ROS).as_posix() for p in readers) == [
        'params/files.py', 'suite/description.py']
