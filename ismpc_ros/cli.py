"""The `ismpc` console script: `ismpc <subcommand> ...` (see `ismpc --help`).

Exit codes mean one thing each (`exit_codes_text`, printed by every `--help`): 0 ok, 1 the robot
fell (or, for `lip-walk`, a scenario failed its checks), 2 bad input or usage (one line naming
the file, the key or the value; also what the machine refused: a full disk, a permission, memory),
3 a defect of ours only (one line on stderr, the traceback in a log file), 130 / 143 / 129
interrupted by SIGINT / SIGTERM / SIGHUP (but `ismpc suite`, a node process: 0).
"""

import argparse
import errno
import importlib
import importlib.metadata
import os
import pkgutil
import signal
import sys
import tempfile
import traceback

from ismpc_core.errors import IsmpcError
from ismpc_core.files import shorten
import ismpc_ros.commands
from ismpc_ros.runs.directory import ERROR_LOG  # the traceback of an internal error
from ismpc_ros.runtime.interrupt import exit_code, raising_on_signals

EXIT_OK, EXIT_FELL, EXIT_USAGE, EXIT_INTERNAL = 0, 1, 2, 3


def version() -> str:
    """The installed distribution's version ('unknown' when run from an uninstalled tree)."""
    try:
        return importlib.metadata.version('ismpc')
    except importlib.metadata.PackageNotFoundError:
        return 'unknown'


INTERRUPTED = ('  130  interrupted by SIGINT (Ctrl-C); 143: by SIGTERM; 129: by SIGHUP (the\n'
               '       terminal closed)')


def exit_codes_text(fell: str = 'the robot fell', stopped: str = INTERRUPTED) -> str:
    """The exit-code table of `--help`; `fell` says what 1 means for the command, `stopped`
    what a stop signal gives (a command's `EXIT_FELL` and `EXIT_STOPPED`)."""
    return ('exit codes:\n'
            '  0    ok\n'
            f'  1    {fell}\n'
            '  2    bad input or usage (one line naming the file, the key or the value), or\n'
            '       what the machine refused (a full disk, a permission, memory)\n'
            f'  3    a defect of ours, an internal error (one line on stderr; the traceback\n'
            f'       in {ERROR_LOG} of the run directory, or in a file under the temporary\n'
            '       directory)\n'
            f'{stopped}')


class _HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Keeps the epilog's line breaks and appends '(default: X)' where a default means
    something (not for flags, required options or defaults of None)."""

    def _get_help_string(self, action):
        text = action.help or ''
        if ('%(default)' in text or action.default in (None, False, argparse.SUPPRESS)
                or action.required or not action.option_strings):
            return text
        default = action.default
        if isinstance(default, (list, tuple)):
            default = ' '.join(str(v) for v in default)
        return f'{text} (default: {default})'


def _commands():
    modules = []
    for info in pkgutil.iter_modules(ismpc_ros.commands.__path__):
        module = importlib.import_module(f'ismpc_ros.commands.{info.name}')
        if hasattr(module, 'NAME') and hasattr(module, 'run'):
            modules.append(module)
    return sorted(modules, key=lambda m: m.NAME)


def build_parser() -> argparse.ArgumentParser:
    """The `ismpc` parser with one subparser per module of `ismpc_ros.commands`."""
    parser = argparse.ArgumentParser(
        prog='ismpc', description='Intrinsically Stable MPC gait generation for NAO-class robots.',
        epilog=exit_codes_text(), formatter_class=_HelpFormatter)
    parser.add_argument('--version', action='version', version=f'%(prog)s {version()}')
    sub = parser.add_subparsers(dest='command', required=True, metavar='<command>')
    for module in _commands():
        p = sub.add_parser(module.NAME, help=module.HELP, description=module.HELP,
                           formatter_class=_HelpFormatter,
                           epilog=exit_codes_text(getattr(module, 'EXIT_FELL',
                                                          'not used by this command'),
                                                  getattr(module, 'EXIT_STOPPED', INTERRUPTED)))
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def _write_traceback(args, exc: BaseException) -> str:
    """Where the traceback of an internal error is: the run directory's error log when the run
    wrote one there (`runs.directory.RunDirectory.write_error_log`: never over a file it did
    not write), else a new temporary file."""
    log = getattr(exc, 'ismpc_error_log', None)
    if log is not None:
        return str(log)
    text = ''.join(traceback.format_exception(type(exc), exc, exc.__traceback__))
    try:
        fd, path = tempfile.mkstemp(prefix=f'ismpc-{args.command}-', suffix='.log')
        with os.fdopen(fd, 'w', encoding='utf-8') as stream:
            stream.write(text)
        return path
    except OSError:
        return '(none: no writable place for it)'


def _os_error_line(exc: OSError) -> str:
    where = exc.filename if exc.filename is not None else ''
    what = exc.strerror or str(exc)
    what += {errno.ENOSPC: ' (the disk is full)', errno.EDQUOT: ' (the disk quota is used up)',
             errno.EFBIG: ' (the file-size limit, ulimit -f)'}.get(exc.errno, '')
    return f'{where}: {what}' if where else what


def _tell(line: str) -> None:
    """One line on stderr, cut short; nothing when stderr is gone (a closed terminal)."""
    try:
        print(shorten(line, 2000), file=sys.stderr)
    except (OSError, ValueError):
        pass


def main(argv=None) -> int:
    """Run `ismpc`; returns the exit code (see `exit_codes_text`)."""
    args = build_parser().parse_args(argv)
    prefix = f'ismpc {args.command}'
    with raising_on_signals():
        try:
            return int(args._run(args) or 0)
        except IsmpcError as exc:
            _tell(f'{prefix}: error: {exc}')
            return int(getattr(exc, 'exit_code', EXIT_USAGE))
        except KeyboardInterrupt as exc:
            code = exit_code(exc)
            _tell(f'{prefix}: interrupted by {signal.Signals(code - 128).name}')
            return code
        except OSError as exc:
            # the machine refused (disk full, permissions) where no check could say so first
            _tell(f'{prefix}: error: {_os_error_line(exc)}')
            return EXIT_USAGE
        except MemoryError as exc:  # the machine refused too: what was asked is too large
            _tell(f'{prefix}: error: out of memory{f" ({shorten(exc, 200)})" if str(exc) else ""}'
                  ': what was asked needs more memory than this process may have (ulimit -v, '
                  'the machine); ask for less')
            return EXIT_USAGE
        except Exception as exc:  # noqa: BLE001 (the last resort: one line, the rest in a log)
            log = _write_traceback(args, exc)
            _tell(f'{prefix}: internal error: {type(exc).__name__}: {shorten(exc, 300)} '
                  f'(traceback in {log})')
            return EXIT_INTERNAL


if __name__ == '__main__':
    sys.exit(main())
