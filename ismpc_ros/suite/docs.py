"""The generated pages of docs/: every node's parameters, and the suite's messages.

    python -m ismpc_ros.suite.docs            # rewrite docs/parameters.md and docs/messages.md
    python -m ismpc_ros.suite.docs --check    # exit 1 if either is out of date (a test runs this)

`docs/parameters.md` is read from the nodes themselves, not from a list: every executable of
`ismpc_ros.suite.graph.EXECUTABLES` is built in the standalone runtime (the bridge without its
physics process), and every `declare_parameter` call it makes is recorded with its default and
its ParameterDescriptor (range, read-only, description), as `ros2 param describe` would show
them. Next to each default stands the value of the node's file in `config/`, which launch files
and `ismpc walk` pass (`gait_planner` has two: the robot's and the LIP's). A parameter a node
adds, drops or changes shows up here at the next generation, and the test fails until then.

`docs/messages.md` holds the `.msg` files of `msg_defs/` verbatim.
"""

import argparse
import contextlib
import math
import os
from pathlib import Path
import sys

from ismpc_ros.wire.typestore import MESSAGES, find_message_dir

DOCS_DIR = Path(__file__).resolve().parents[2] / 'docs'
PARAMETERS_PAGE = 'parameters.md'
MESSAGES_PAGE = 'messages.md'
_REQUIRED = {'scenario_player': {'scenario': 'scenarios/straight.yaml'},
             'nao_sim_bridge': {'physics_process': False}}  # to build the node at all


def _recording(node):
    """Wrap a runtime node's declare_parameter so that each call's default is kept."""
    declared = []
    original = node.declare_parameter

    def declare(name, value=None, descriptor=None, ignore_override=False):
        declared.append((name, value, descriptor))
        return original(name, value, descriptor, ignore_override)
    node.declare_parameter = declare
    return declared


def _flush_c_stdio() -> None:
    try:
        import ctypes
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):  # no C library to ask: nothing buffered there to lose
        pass


@contextlib.contextmanager
def _quiet_stdout():
    """fd 1 and 2 to /dev/null (PyBullet's C code prints its banner there on import)."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = (os.dup(1), os.dup(2))
    try:
        with open(os.devnull, 'w', encoding='utf-8') as null:
            os.dup2(null.fileno(), 1)
            os.dup2(null.fileno(), 2)
            yield
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        _flush_c_stdio()  # C's stdout buffer (a pipe is block-buffered) while fd 1 is null
        for fd, copy in zip((1, 2), saved):
            os.dup2(copy, fd)
            os.close(copy)


def declared_parameters(executable: str) -> list:
    """(name, default, descriptor) of every parameter an executable's node declares."""
    from ismpc_ros.runtime import Runtime
    from ismpc_ros.suite import config
    from ismpc_ros.suite.graph import node_class
    overrides = dict(_REQUIRED.get(executable, {}))
    if 'scenario' in overrides:
        overrides['scenario'] = str(config.config_dir() / overrides['scenario'])
    with _quiet_stdout():
        runtime = Runtime()
        try:
            handle = runtime.create_node(executable, parameter_overrides=overrides)
            declared = _recording(handle)
            instance = node_class(executable)(handle)
            close = getattr(instance, 'close', None)
            if close is not None:
                close()
        finally:
            runtime.close()
    return declared


def _file_values(executable: str) -> list[tuple[str, dict]]:
    from ismpc_ros.suite import description
    return [(f'config/{path.name}',
             description.SuiteNode(executable, 'docs', (path,)).values())
            for path in description.shipped_files(executable)]


def _value(value) -> str:
    if isinstance(value, str):
        return f"`'{value}'`"
    if isinstance(value, bool):
        return f'`{str(value).lower()}`'
    if isinstance(value, (list, tuple)):
        return '`[' + ', '.join(_number(v) for v in value) + ']`'
    return f'`{_number(value)}`'


def _number(value) -> str:
    if isinstance(value, float):
        return f'{value:g}' if math.isfinite(value) else str(value)
    return str(value)


def _type(value) -> str:
    if isinstance(value, bool):
        return 'bool'
    if isinstance(value, int):
        return 'int'
    if isinstance(value, float):
        return 'double'
    if isinstance(value, str):
        return 'string'
    return 'double[]'


def _range(descriptor) -> str:
    for bounds in list(descriptor.floating_point_range) + list(descriptor.integer_range):
        low, high = bounds.from_value, bounds.to_value
        low = '' if abs(low) in (math.inf, 2 ** 63) else _number(low)
        high = '' if abs(high) in (math.inf, 2 ** 63 - 1) else _number(high)
        return f'{low} .. {high}'
    return ''


def _cell(text: str) -> str:
    return text.replace('|', '\\|').replace('\n', ' ')


def _summary(executable: str) -> str:
    import importlib

    from ismpc_ros.suite.graph import EXECUTABLES
    module = importlib.import_module(EXECUTABLES[executable].partition(':')[0])
    first = (module.__doc__ or '').strip().split('\n\n')[0]
    return ' '.join(first.split())


def render_parameters() -> str:
    """The text of docs/parameters.md."""
    from ismpc_ros.suite.graph import EXECUTABLES
    lines = ['# Node parameters', '',
             "<!-- Generated by `python -m ismpc_ros.suite.docs` from the nodes' parameter "
             'declarations: do not edit by hand. -->', '',
             'Every parameter each node declares, with its type, its default (the value when '
             "nothing overrides it), the value of the node's file in `config/` (what the "
             'launch files and `ismpc walk` pass; empty: the file leaves the default), the '
             'range a value must lie in (checked at start-up and on `ros2 param set`), and '
             'whether it is read-only (fixed once the node runs). Prefixed groups '
             '(`planner.`, `estimator.`, `controller.`, `sim.`) are the fields of the core '
             'configuration the node builds.', '']
    lines += [f'- [`{name}`](#{name})' for name in sorted(EXECUTABLES)] + ['']
    for executable in sorted(EXECUTABLES):
        declared = declared_parameters(executable)
        files = _file_values(executable)
        lines += [f'## {executable}', '', _summary(executable), '']
        header = ['parameter', 'type', 'default'] + [f'`{f}`' for f, _ in files] + \
            ['range', 'read-only', 'description']
        lines.append('| ' + ' | '.join(header) + ' |')
        lines.append('|' + '---|' * len(header))
        for name, default, descriptor in declared:
            row = [f'`{name}`', _type(default), _value(default)]
            for _, values in files:
                row.append(_value(values[name]) if name in values and
                           values[name] != default else '')
            row += [_range(descriptor), 'yes' if descriptor.read_only else '',
                    _cell(descriptor.description)]
            lines.append('| ' + ' | '.join(row) + ' |')
        unknown = sorted({k for _, values in files for k in values} -
                         {name for name, _, _ in declared})
        if unknown:
            raise ValueError(f'config files of {executable} set undeclared parameters: '
                             f'{unknown}')
        lines.append('')
    return '\n'.join(lines)


def render_messages() -> str:
    """The text of docs/messages.md."""
    directory = find_message_dir()
    lines = ["# The suite's messages", '',
             '<!-- Generated by `python -m ismpc_ros.suite.docs` from msg_defs/: do not edit by '
             'hand. -->', '',
             'The ROS package `ismpc` generates these from `msg_defs/` (type names '
             '`ismpc/msg/<Name>`); the standalone runtime registers the same files with '
             'rosbags. Units are in the comments. How the topics use them: '
             '[interface.md](interface.md).', '']
    for name in MESSAGES:
        text = (directory / f'{name}.msg').read_text(encoding='utf-8').rstrip('\n')
        lines += [f'## {name}', '', '```', text, '```', '']
    return '\n'.join(lines)


PAGES = {PARAMETERS_PAGE: render_parameters, MESSAGES_PAGE: render_messages}


def stale_pages(directory: Path = DOCS_DIR) -> list[str]:
    """Names of the generated pages whose file differs from what would be generated."""
    stale = []
    for name, render in PAGES.items():
        path = directory / name
        if not path.is_file() or path.read_text(encoding='utf-8') != render():
            stale.append(name)
    return stale


def main(argv=None) -> int:
    """Write (or, with --check, compare) the generated pages; 0 ok, 1 stale."""
    parser = argparse.ArgumentParser(prog='python -m ismpc_ros.suite.docs',
                                     description='generate docs/parameters.md and '
                                     'docs/messages.md (exit codes: 0 ok, 1 stale with '
                                     '--check)')
    parser.add_argument('--check', action='store_true',
                        help='only compare with the files; exit 1 if any is out of date')
    parser.add_argument('--out', type=Path, default=DOCS_DIR,
                        help='directory of the pages (default: docs/ of this checkout)')
    args = parser.parse_args(argv)
    if args.check:
        stale = stale_pages(args.out)
        for name in stale:
            print(f'{args.out / name} is out of date: run python -m ismpc_ros.suite.docs',
                  file=sys.stderr)
        return 1 if stale else 0
    args.out.mkdir(parents=True, exist_ok=True)
    for name, render in PAGES.items():
        (args.out / name).write_text(render(), encoding='utf-8')
        print(args.out / name)
    return 0


if __name__ == '__main__':
    sys.exit(main())
