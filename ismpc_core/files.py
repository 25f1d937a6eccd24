"""The one way ismpc reads a file it is given: capped, never blocking, YAML without surprises.

Every input of the CLI (scenarios, sweep specs, graph files, parameter files, bag metadata)
is read here:

* `read_capped` opens the path without blocking (`O_NONBLOCK`: a FIFO with no writer does not
  hang the open), refuses anything but a regular file (a FIFO, `/dev/zero`, a socket, a
  directory) from its `fstat`, before reading a byte, and refuses a file larger than the cap
  from its size, then reads at most cap + 1 bytes (a file that grows meanwhile is refused too);
* `load_yaml` decodes UTF-8 and parses one YAML document with YAML 1.2's numbers (`1e6` is a
  float), refuses a mapping that repeats a key (PyYAML keeps the last one silently), refuses a
  document whose aliases expand to more than `MAX_YAML_NODES` nodes (a 400-byte "billion
  laughs" expands to 10^9 values: what formats or copies it never ends), and turns every
  failure of the parser (too deep, a 5000-digit integer) into the caller's error;
* `excerpt` is what an error message quotes of a value: at most a short line.

The errors are the caller's class (`ScenarioError`, `SweepError`, ...): each message names the
file and says what is wrong.
"""

import math
import os
from pathlib import Path
import re
import stat

import yaml

from ismpc_core.errors import InputFileError

MAX_YAML_BYTES = 1 << 20  # [bytes] a scenario, spec or parameter file is a few KB
MAX_YAML_NODES = 100_000  # nodes of a document with its aliases expanded
EXCERPT_CHARS = 60  # what a message quotes of a value

_KINDS = ((stat.S_ISDIR, 'a directory'), (stat.S_ISFIFO, 'a FIFO (named pipe)'),
          (stat.S_ISCHR, 'a character device'), (stat.S_ISBLK, 'a block device'),
          (stat.S_ISSOCK, 'a socket'))


def excerpt(value, limit: int = EXCERPT_CHARS) -> str:
    """`repr(value)` cut to `limit` characters ('...' and the length when cut).

    Safe on anything YAML makes: a huge integer (Python refuses to print more than 4300
    digits), a list of a million items (only the start is formatted).
    """
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) >= 10**limit:
        return f'an integer of {_digits(value)} digits'
    if isinstance(value, (list, tuple)) and len(value) > limit:
        head = excerpt(list(value[:3]), limit)
        return f'{head[:-1]}, ...] ({len(value)} items)'
    if isinstance(value, dict) and len(value) > limit:
        return f'a mapping of {len(value)} keys'
    try:
        text = repr(value)
    except ValueError:  # an integer beyond Python's printing limit, inside a container
        text = f'<{type(value).__name__}>'
    if len(text) > limit:
        return f'{text[:limit]}... ({len(text)} characters)'
    return text


def shorten(text: str, limit: int = 200) -> str:
    """A message (an exception's text) cut to `limit` characters."""
    text = str(text)
    return text if len(text) <= limit else f'{text[:limit]}... ({len(text)} characters)'


def _digits(value: int) -> int:
    """Decimal digits of a (huge) integer without printing it."""
    return max(1, int(abs(value).bit_length() * math.log10(2)) + 1)


def finite_float(value) -> float | None:
    """`value` as a finite float, or None: not a number (a bool, a string), infinite, NaN, or an
    integer beyond the float range (`10**400`)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    try:
        number = float(value)
    except OverflowError:
        return None
    return number if math.isfinite(number) else None


def _kind(mode: int) -> str | None:
    for test, name in _KINDS:
        if test(mode):
            return name
    return None if stat.S_ISREG(mode) else 'not a regular file'


def read_capped(path: Path | str, limit: int, what: str = 'file',
                error: type[Exception] = InputFileError) -> bytes:
    """The bytes of a regular file of at most `limit` bytes.

    Args:
        path: the file.
        limit: [bytes] the largest file accepted.
        what: what the file is, for the messages ('scenario file').
        error: the exception class raised (its message names the file).

    Raises:
        error: missing or unreadable, not a regular file, or larger than `limit`.
    """
    path = Path(path)
    flags = os.O_RDONLY | getattr(os, 'O_NONBLOCK', 0) | getattr(os, 'O_NOCTTY', 0) | \
        getattr(os, 'O_CLOEXEC', 0)
    try:
        fd = os.open(path, flags)
    except OSError as exc:
        raise error(f'{path}: cannot read {what}: {exc.strerror}') from exc
    try:
        info = os.fstat(fd)
        kind = _kind(info.st_mode)
        if kind is not None:
            raise error(f'{path}: is {kind}, not a regular file: not a {what}')
        if info.st_size > limit:
            raise error(f'{path}: {info.st_size} bytes, larger than the {limit} a {what} may '
                        'have')
        chunks, size = [], 0
        while size <= limit:
            chunk = os.read(fd, limit + 1 - size)
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
    except OSError as exc:
        raise error(f'{path}: cannot read {what}: {exc.strerror}') from exc
    finally:
        os.close(fd)
    data = b''.join(chunks)
    if len(data) > limit:
        raise error(f'{path}: larger than the {limit} bytes a {what} may have')
    return data


def check_regular_file(path: Path | str, what: str = 'file', limit: int | None = None,
                       error: type[Exception] = InputFileError) -> int:
    """The size of a regular file, for a reader of its own (a bag's MCAP file).

    Raises:
        error: missing, not a regular file (a FIFO, a device), or larger than `limit`.
    """
    path = Path(path)
    try:
        info = os.stat(path)
    except OSError as exc:
        raise error(f'{path}: cannot read {what}: {exc.strerror}') from exc
    kind = _kind(info.st_mode)
    if kind is not None:
        raise error(f'{path}: is {kind}, not a regular file: not a {what}')
    if limit is not None and info.st_size > limit:
        raise error(f'{path}: {info.st_size} bytes, larger than the {limit} a {what} may have')
    return info.st_size


def read_text(path: Path | str, limit: int, what: str = 'file',
              error: type[Exception] = InputFileError) -> str:
    """`read_capped`, decoded as UTF-8.

    Raises:
        error: as `read_capped`, or not UTF-8 (the message gives the byte).
    """
    raw = read_capped(path, limit, what, error)
    try:
        return raw.decode('utf-8')
    except UnicodeDecodeError as exc:
        raise error(f'{path}: not UTF-8 text (byte {exc.start}): not a {what}') from exc


class DuplicateKeyError(yaml.constructor.ConstructorError):
    """A mapping repeats a key."""


class AliasBombError(yaml.composer.ComposerError):
    """A document's aliases expand to more than `MAX_YAML_NODES` nodes."""


class SafeLoader(yaml.SafeLoader):
    """PyYAML's safe loader with YAML 1.2's float syntax, duplicate keys refused and a cap on
    the nodes a document's aliases expand to.

    YAML 1.1 (PyYAML) needs a dot and a signed exponent, so `1e6` and `1.0e6` load as strings;
    YAML 1.2 reads both as floats, as every YAML 1.2 parser and JSON do.
    """

    max_nodes = MAX_YAML_NODES

    def compose_document(self):
        node = super().compose_document()
        _check_expansion(node, self.max_nodes)
        return node

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            seen = {}
            for key_node, _ in node.value:
                if key_node.tag == 'tag:yaml.org,2002:merge':
                    continue
                key = self.construct_object(key_node, deep=True)
                try:
                    hash(key)
                except TypeError:
                    continue  # PyYAML itself refuses an unhashable key, with its mark
                if key in seen:
                    raise DuplicateKeyError(
                        'while constructing a mapping', node.start_mark,
                        f'found the key {excerpt(key)} twice (line {seen[key].line + 1} and '
                        f'line {key_node.start_mark.line + 1}): YAML keeps only the last one',
                        key_node.start_mark)
                seen[key] = key_node.start_mark
        return super().construct_mapping(node, deep=deep)


SafeLoader.add_implicit_resolver(
    'tag:yaml.org,2002:float',
    re.compile(r'^(?:[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?'
               r'|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$'),
    list('-+0123456789.'))


def _check_expansion(root, limit: int) -> None:
    """Refuse a node graph whose aliases expand to more than `limit` nodes, or that holds
    itself (a recursive alias). Each node's expanded size is computed once, so the check is
    linear in the document, whatever the expansion."""
    if root is None:
        return
    sizes: dict[int, int] = {}  # id -> expanded size; -1: on the current path
    stack = [(root, False)]
    while stack:
        node, done = stack.pop()
        if isinstance(node, yaml.ScalarNode):
            sizes[id(node)] = 1
            continue
        children = ([n for pair in node.value for n in pair]
                    if isinstance(node, yaml.MappingNode) else list(node.value))
        if done:
            total = 1 + sum(sizes[id(child)] for child in children)
            if total > limit:
                raise AliasBombError(None, None, f'its aliases expand to more than {limit} '
                                     'values (an alias bomb?)', node.start_mark)
            sizes[id(node)] = total
            continue
        if id(node) in sizes:
            continue  # met before through another alias: its size is known
        sizes[id(node)] = -1
        stack.append((node, True))
        for child in children:
            if sizes.get(id(child)) == -1:
                raise AliasBombError(None, None, 'a recursive alias (a value that holds '
                                     'itself)', child.start_mark)
            if id(child) not in sizes:
                stack.append((child, False))


def load_yaml(path: Path | str, *, limit: int = MAX_YAML_BYTES, what: str = 'YAML file',
              error: type[Exception] = InputFileError, text: str | None = None):
    """One YAML document of a capped, regular, UTF-8 file (see the module docstring); None
    for an empty document.

    Args:
        path: the file (named by the messages).
        limit: [bytes] the largest file accepted.
        what: what the file is ('scenario file').
        error: the exception class raised.
        text: the file's text when already read (then `path` only names it).

    Raises:
        error: unreadable, not a regular file, too large, not UTF-8, not YAML, a key twice,
            aliases that expand too far, nested too deeply, a number Python cannot hold.
    """
    if text is None:
        text = read_text(path, limit, what, error)
    try:
        return yaml.load(text, Loader=SafeLoader)  # noqa: S506 (a SafeLoader subclass)
    except yaml.YAMLError as exc:
        raise error(f'{path}: not a valid {what}: {_short_yaml_error(exc)}') from exc
    except RecursionError as exc:
        raise error(f'{path}: YAML nested too deeply: not a {what}') from exc
    except (ValueError, OverflowError, MemoryError) as exc:  # int('9' * 5000), ...
        raise error(f'{path}: a value YAML cannot hold ({shorten(exc, 80)}): not a '
                    f'{what}') from exc


def _short_yaml_error(exc: yaml.YAMLError) -> str:
    """'line L, column C: what is wrong' (PyYAML's own message quotes the file's line)."""
    problem = getattr(exc, 'problem', None)
    mark = getattr(exc, 'problem_mark', None) or getattr(exc, 'context_mark', None)
    if problem is None:
        return shorten(exc, 200)
    context = getattr(exc, 'context', None)
    where = f'line {mark.line + 1}, column {mark.column + 1}: ' if mark is not None else ''
    return f'{where}{problem}' + (f' ({context})' if context else '')
