"""A run directory (`ismpc walk --out DIR`, `ismpc sweep --out DIR`, and the directories that
`plot`, `lip-compare`, `lip-walk` and `bench --json FILE` write into): its lock and its manifest.

* The lock, `DIR/.ismpc.lock`: an advisory `flock` that the run holds from before it looks at
  the directory until it is done, with its pid, host and command in the file. A second run
  into DIR sees it and is refused (exit 2) before it touches anything. A lock left by a run
  that died is stale: the kernel released its `flock` with the process, and where `flock`
  does not work (some network file systems) the pid in the file, no longer running, says so.
* The manifest, `DIR/.ismpc-run.json`: what the run wrote, each entry recorded before it is
  written (a run killed with SIGKILL leaves a manifest that covers what it left). An entry is a
  file, or a directory the run created with the patterns of the files it holds
  (`bag/`: `*.mcap`, `metadata.yaml`, `metadata.yaml.tmp`).

A directory that several commands write into is opened `shared` (`ismpc plot` into a walk's
run directory, `ismpc bench --json FILE` into any directory): the entries that previous runs
recorded and this run does not write stay as they are (and stay in the manifest); only those
this run writes count as a previous run.

`--overwrite` removes exactly what the previous run's manifest lists (shared: of what this
run writes), and only when every
entry is what the manifest says (a regular file; a directory holding only files of its
patterns) and can be removed; the entries are first moved aside together
(`DIR/.ismpc-removing-<pid>/`, moved back if one move fails), then deleted, so a removal
never stops half-way with the directory half gone. Anything else in DIR is the user's: it is
never removed nor replaced, and a run refuses a directory where one of its outputs would
replace such a file.
"""

import contextlib
from dataclasses import dataclass
import datetime
import errno
import fcntl
import fnmatch
import json
import os
from pathlib import Path
import shutil
import socket
import time
import traceback

from ismpc_core.errors import IsmpcError
from ismpc_core.files import read_capped

LOCK = '.ismpc.lock'
MANIFEST = '.ismpc-run.json'
REMOVING = '.ismpc-removing-'  # + pid: entries being removed (a left-over one is ours)
ERROR_LOG = 'error.log'  # the traceback of an internal error
ANY = '**'  # the pattern of a directory whose whole content is the run's (a sweep's points/)
_MANIFEST_BYTES = 1 << 20


class OutputDirError(IsmpcError):
    """The output directory cannot take the run (it is in use by another run, it holds a
    previous run or files a run did not write where the run would write, it is a file, or it
    cannot be written)."""


@dataclass(frozen=True)
class Output:
    """What a run may write: a file (`patterns` None) or a directory of files matching
    `patterns` (`ANY`: anything below it)."""

    name: str
    patterns: tuple[str, ...] | None = None

    @property
    def directory(self) -> bool:
        return self.patterns is not None


def _now() -> str:
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec='seconds')


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _listing(names, limit: int = 5) -> str:
    names = list(names)
    more = f', ... ({len(names)} in all)' if len(names) > limit else ''
    return ', '.join(names[:limit]) + more


def check_output_path(out_dir: Path | str) -> Path:
    """An output directory that can be a run directory: not empty, not the root.

    Raises:
        OutputDirError: '' or the root directory.
    """
    text = os.fspath(out_dir)
    if not text.strip():
        raise OutputDirError("--out '' names no directory: give one (use . for the current "
                             'directory)')
    path = Path(text)
    if path.resolve() == Path(path.resolve().anchor):
        raise OutputDirError(f'{text} is the root directory: choose a directory of its own')
    return path


class RunDirectory:
    """A locked run directory; see the module docstring. Use `open`, then `close` (or `with`).

    Attributes:
        path: the directory.
        created: this run created it.
        previous: the entries a previous run left that this run keeps (a resumed sweep).
    """

    def __init__(self, path: Path, option: str = '--out'):
        self.path = path
        self.option = option  # the command's option naming the directory, for the messages
        self.created = False
        self.previous: dict = {}
        self._fd = None
        self._manifest = None

    @classmethod
    def open(cls, out_dir: Path | str, outputs, *, overwrite: bool = False,
             resume: bool = False, command: str = '', shared: bool = False,
             option: str = '--out', adopt=None) -> 'RunDirectory':
        """Lock the directory and make it ready for a run that writes `outputs`.

        Nothing is touched unless every check passes (but the lock and, for a directory that
        did not exist, the directory itself, both removed again on a refusal).

        Args:
            out_dir: the directory (created with its parents when missing).
            outputs: the `Output`s the run may write.
            overwrite: remove what the previous run's manifest lists.
            resume: keep what the previous run's manifest lists (a sweep that goes on).
            command: what runs (named by the lock file and the manifest).
            shared: keep what previous runs recorded that this run does not write (see the
                module docstring).
            option: the option that names the directory (in the messages).
            adopt: for a directory that an older ismpc wrote without a manifest: a callable
                given the directory, true when its entries, all of them among `outputs`, are
                that command's (they are then taken as a previous run's).

        Raises:
            OutputDirError: naming the directory (or the entry) and why.
        """
        out_dir = check_output_path(out_dir)
        if out_dir.exists() and not out_dir.is_dir():
            raise OutputDirError(f'{out_dir} exists and is not a directory: choose another '
                                 f'{option}')
        ancestor = out_dir
        while not ancestor.exists() and ancestor.parent != ancestor:
            ancestor = ancestor.parent
        if ancestor.exists() and not ancestor.is_dir():
            raise OutputDirError(f'{out_dir}: {ancestor} is a file, not a directory')
        if ancestor.exists() and not os.access(ancestor, os.W_OK | os.X_OK):
            raise OutputDirError(f'{out_dir}: {ancestor} is not writable (permission denied)')
        run = cls(out_dir, option)
        run.created = not out_dir.exists()
        try:
            out_dir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputDirError(f'{out_dir}: cannot create it: {exc.strerror}') from exc
        try:
            run._lock(command)
            run._prepare({o.name: o for o in outputs}, overwrite, resume, command, shared,
                         adopt)
        except BaseException:
            run._release(discard=True)
            raise
        _OPEN.append(run)
        return run

    # the lock

    def _lock(self, command: str) -> None:
        path = self.path / LOCK
        for _ in range(10):
            try:
                fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
            except OSError as exc:
                raise OutputDirError(f'{self.path}: cannot create its lock {LOCK}: '
                                     f'{exc.strerror}') from exc
            holder = self._holder(fd)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                raise OutputDirError(
                    f'{self.path} is in use by another run ({holder or "pid unknown"}): '
                    f'nothing was touched; wait for it, or choose another {self.option}'
                ) from None
            except OSError as exc:  # no flock here (a network file system): the pid decides
                if exc.errno not in (errno.ENOLCK, errno.EOPNOTSUPP, errno.ENOSYS):
                    os.close(fd)
                    raise OutputDirError(f'{self.path}: cannot lock it: {exc.strerror}') from exc
                pid = _holder_pid(holder)
                if pid is not None and pid != os.getpid() and _pid_alive(pid):
                    os.close(fd)
                    raise OutputDirError(
                        f'{self.path} is in use by another run ({holder}): nothing was '
                        f'touched; wait for it, or choose another {self.option}') from None
            try:
                same = os.fstat(fd).st_ino == os.stat(path).st_ino
            except FileNotFoundError:
                same = False
            if not same:  # the previous holder removed the file meanwhile: lock the new one
                os.close(fd)
                continue
            self._fd = fd
            os.ftruncate(fd, 0)
            os.write(fd, f'pid {os.getpid()} on {socket.gethostname()}: {command or "ismpc"}, '
                         f'since {_now()}\n'.encode())
            return
        raise OutputDirError(f'{self.path}: its lock keeps changing hands: choose another '
                             f'{self.option}')

    @staticmethod
    def _holder(fd: int) -> str:
        try:
            return os.pread(fd, 300, 0).decode('utf-8', 'replace').strip()
        except OSError:
            return ''

    def _release(self, discard: bool = False) -> None:
        if discard:
            self._discard()
        if self._fd is not None:
            try:
                (self.path / LOCK).unlink()
            except OSError:
                pass
            os.close(self._fd)
            self._fd = None
        if discard and self.created:
            try:
                self.path.rmdir()
            except OSError:
                pass
        if self in _OPEN:
            _OPEN.remove(self)

    # the manifest

    def _prepare(self, outputs: dict, overwrite: bool, resume: bool, command: str,
                 shared: bool = False, adopt=None) -> None:
        previous = _read_manifest(self.path)
        entries = previous.get('entries', {}) if previous else {}
        ignored = {LOCK, MANIFEST}
        ours, foreign, removing = {}, [], []
        try:
            names = sorted(p.name for p in self.path.iterdir())
        except OSError as exc:
            raise OutputDirError(f'{self.path}: cannot list it: {exc.strerror}') from exc
        present = [n for n in names if n not in ignored]
        if previous is None and adopt is not None and present and \
                all(n in outputs for n in present) and adopt(self.path):
            entries = {n: list(outputs[n].patterns) if outputs[n].directory else None
                       for n in present}  # an older ismpc's own, as its check says
        for name in names:
            path = self.path / name
            if name in ignored:
                continue
            if name.startswith(REMOVING) and path.is_dir() and not path.is_symlink():
                removing.append(path)  # a removal that was cut short: ours to finish
            elif name in entries:
                strange = _not_as_recorded(path, entries[name])
                if strange:
                    foreign.extend(strange)
                else:
                    ours[name] = entries[name]
            else:
                foreign.append(name + ('/' if path.is_dir() else ''))
        # never replace what no run recorded writing (error.log is written only where free)
        blocked = [_describe(self.path, f) for f in foreign if f.split('/')[0] in outputs
                   and f.split('/')[0] != ERROR_LOG]
        if blocked:
            raise OutputDirError(
                f'{self.path} holds {_listing(blocked)}, where this run writes, and no run '
                'recorded writing it: nothing was touched; move it away or choose another '
                f'{self.option}')
        others = {n: p for n, p in ours.items() if n not in outputs} if shared else {}
        ours = {n: p for n, p in ours.items() if n not in others}
        if ours and not (overwrite or resume):
            kept = _listing(name + ('/' if patterns is not None else '')
                            for name, patterns in ours.items())
            raise OutputDirError(f'{self.path} holds a previous run ({kept}): choose another '
                                 f'{self.option} or pass --overwrite')
        if overwrite:
            self._remove([self.path / n for n in ours] + removing)
            ours = {}
        self.previous = {**others, **ours}
        self._manifest = {'command': command, 'pid': os.getpid(), 'started': _now(),
                          'finished': None, 'entries': dict(self.previous)}
        self._write_manifest()

    def _remove(self, paths: list[Path]) -> None:
        """Remove these entries, all or none (see the module docstring)."""
        if not paths:
            return
        denied = [p for p in paths if p.is_dir() and not p.is_symlink()
                  and any(not os.access(d, os.W_OK | os.X_OK) for d in _directories(p))]
        if not os.access(self.path, os.W_OK | os.X_OK):
            denied.insert(0, self.path)
        if denied:
            raise OutputDirError(f'{denied[0]}: cannot remove the previous run there '
                                 '(permission denied): nothing was touched')
        aside = self.path / f'{REMOVING}{os.getpid()}'
        try:
            aside.mkdir()
        except OSError as exc:
            raise OutputDirError(f'{aside}: cannot make room to remove the previous run: '
                                 f'{exc.strerror}: nothing was touched') from exc
        moved = []
        try:
            for path in paths:
                target = aside / path.name
                os.rename(path, target)
                moved.append((path, target))
        except OSError as exc:
            for path, target in reversed(moved):
                os.rename(target, path)
            try:
                aside.rmdir()
            except OSError:
                pass
            raise OutputDirError(f'{path}: cannot remove it: {exc.strerror}: nothing was '
                                 'touched') from exc
        shutil.rmtree(aside, ignore_errors=True)

    def _write_manifest(self) -> None:
        path = self.path / MANIFEST
        temporary = self.path / f'{MANIFEST}.{os.getpid()}.tmp'
        try:
            temporary.write_text(json.dumps(self._manifest, indent=1) + '\n', encoding='utf-8')
            os.replace(temporary, path)
        except OSError as exc:
            try:
                temporary.unlink()
            except OSError:
                pass
            raise OutputDirError(f'{path}: cannot write the run manifest: {exc.strerror}'
                                 + (' (the disk is full)' if exc.errno == errno.ENOSPC
                                    else '')) from exc

    def will_write(self, output: Output) -> Path:
        """Record `output` in the manifest before it is written; its path."""
        entries = self._manifest['entries']
        patterns = list(output.patterns) if output.patterns is not None else None
        if entries.get(output.name, 0) != patterns:
            entries[output.name] = patterns
            self._write_manifest()
        return self.path / output.name

    def discard(self) -> None:
        """Remove what this run recorded (a run refused during its start-up), its manifest,
        its lock, and the directory when this run created it and it is left empty."""
        self._release(discard=True)

    def _discard(self) -> None:
        if self._manifest is None:
            return
        for name, patterns in self._manifest['entries'].items():
            if name in self.previous:
                continue
            path = self.path / name
            try:
                if patterns is None:
                    path.unlink()
                elif not _not_as_recorded(path, patterns):
                    shutil.rmtree(path)
            except OSError:
                pass
        try:
            (self.path / MANIFEST).unlink()
        except OSError:
            pass

    def write_error_log(self, exc: BaseException) -> Path | None:
        """The traceback of an internal error as DIR/error.log, recorded in the manifest and
        only where no such file is (a user's file is never replaced); None when not written."""
        if self._fd is None:
            return None
        path = self.path / ERROR_LOG
        text = ''.join(traceback.format_exception(type(exc), exc, exc.__traceback__))
        try:
            if path.exists() or path.is_symlink():
                return None
            self.will_write(Output(ERROR_LOG))
            with open(path, 'x', encoding='utf-8') as stream:
                stream.write(text)
        except (OSError, OutputDirError):
            return None
        return path

    def close(self) -> None:
        """The run is done: the manifest says when, and the lock is released."""
        if self._fd is None:
            return
        if self._manifest is not None:
            self._manifest['finished'] = _now()
            try:
                self._write_manifest()
            except OutputDirError:
                pass  # a full disk: the manifest of the start still lists every entry
        self._release()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


_OPEN: list[RunDirectory] = []  # the run directories this process holds


@contextlib.contextmanager
def run_directory(out_dir: Path | str, outputs, *, overwrite: bool = False, command: str = '',
                  shared: bool = False, option: str = '--out', resume: bool = False,
                  adopt=None):
    """A command's output directory for the block: `RunDirectory.open`, then `close`; an
    internal error (not an `IsmpcError`) leaves its traceback as DIR/error.log where no such
    file is (`write_error_log`; the CLI names it).

    Raises:
        OutputDirError: as `RunDirectory.open`.
    """
    run_dir = RunDirectory.open(out_dir, outputs, overwrite=overwrite, command=command,
                                shared=shared, option=option, resume=resume, adopt=adopt)
    try:
        yield run_dir
    except Exception as exc:
        if not isinstance(exc, IsmpcError):  # a defect of ours: its traceback beside the output
            exc.ismpc_error_log = run_dir.write_error_log(exc)
        raise
    finally:
        run_dir.close()


def _holder_pid(holder: str) -> int | None:
    parts = holder.split()
    if len(parts) >= 2 and parts[0] == 'pid' and parts[1].isdigit():
        return int(parts[1])
    return None


def _describe(directory: Path, name: str) -> str:
    """'bag/ (holding thesis.tex)' for a directory, the name for a file."""
    path = directory / name
    if not name.endswith('/') or path.is_symlink():
        return name
    try:
        inside = sorted(p.name for p in path.iterdir())
    except OSError:
        return name
    return f'{name} (holding {_listing(inside, 3)})' if inside else name


def _directories(path: Path):
    yield path
    for root, dirs, _ in os.walk(path):
        for name in dirs:
            yield Path(root) / name


def _read_manifest(directory: Path) -> dict | None:
    path = directory / MANIFEST
    if not path.exists():
        return None
    try:
        data = json.loads(read_capped(path, _MANIFEST_BYTES, 'run manifest',
                                      error=OutputDirError).decode('utf-8'))
    except (ValueError, UnicodeDecodeError) as exc:
        raise OutputDirError(f'{path}: not a run manifest ({exc}): nothing was touched; '
                             'choose another --out') from exc
    entries = data.get('entries') if isinstance(data, dict) else None
    if not isinstance(entries, dict) or not all(
            isinstance(k, str) and '/' not in k and k not in ('', '.', '..')
            and (v is None or isinstance(v, list) and all(isinstance(p, str) for p in v))
            for k, v in entries.items()):
        raise OutputDirError(f'{path}: not a run manifest: nothing was touched; choose '
                             'another --out')
    return data


def _not_as_recorded(path: Path, patterns) -> list[str]:
    """What in an entry is not what the manifest says ([] when it is as recorded)."""
    name = path.name
    if path.is_symlink():
        return [name]
    if patterns is None:
        return [] if path.is_file() else [name + '/']
    if not path.is_dir():
        return [name]
    if ANY in patterns:
        return []
    strange = []
    try:
        children = sorted(path.iterdir())
    except OSError:
        return [name + '/']
    for child in children:
        if child.is_symlink() or not child.is_file() or \
                not any(fnmatch.fnmatchcase(child.name, p) for p in patterns):
            strange.append(f'{name}/{child.name}')
    return strange


def lock_holder(directory: Path | str) -> str | None:
    """Who holds a run directory's lock ('pid N on HOST: ismpc walk, since ...'), None when
    no live run does."""
    path = Path(directory) / LOCK
    try:
        fd = os.open(path, os.O_RDONLY | os.O_CLOEXEC)
    except OSError:
        return None
    try:
        holder = RunDirectory._holder(fd)
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            return holder or 'a run'
        except OSError:  # no flock here: the pid decides
            pid = _holder_pid(holder)
            return holder if pid is not None and _pid_alive(pid) else None
        return None
    finally:
        os.close(fd)


def wait_unlocked(directory: Path | str, timeout: float, period: float = 0.2) -> str | None:
    """Wait up to `timeout` seconds for no run to hold the directory; who still holds it
    then (None: no one)."""
    deadline = time.monotonic() + timeout
    while True:
        holder = lock_holder(directory)
        if holder is None or time.monotonic() >= deadline:
            return holder
        time.sleep(period)
