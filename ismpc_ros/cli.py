"""The `ismpc` console script: `ismpc <subcommand> ...` (see `ismpc --help`)."""

import argparse
import importlib
import pkgutil
import sys

from ismpc_core.errors import IsmpcError
import ismpc_ros.commands


def _commands():
    modules = []
    for info in pkgutil.iter_modules(ismpc_ros.commands.__path__):
        module = importlib.import_module(f'ismpc_ros.commands.{info.name}')
        if hasattr(module, 'NAME') and hasattr(module, 'run'):
            modules.append(module)
    return sorted(modules, key=lambda m: m.NAME)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='ismpc', description='Intrinsically Stable MPC gait generation for NAO-class robots.')
    sub = parser.add_subparsers(dest='command', required=True, metavar='<command>')
    for module in _commands():
        p = sub.add_parser(module.NAME, help=module.HELP, description=module.HELP)
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args._run(args) or 0)
    except IsmpcError as exc:
        print(f'ismpc {args.command}: error: {exc}', file=sys.stderr)
        return 2


if __name__ == '__main__':
    sys.exit(main())
