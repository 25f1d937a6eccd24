"""Struct-based CDR writers and readers for the runtime's message facades.

rosbags' generated (de)serialisers call one `pack_into` / `unpack_from` per primitive field and
one function per nested message, so a suite message (a header, a few nested vectors) costs
several microseconds each way, a large part of the standalone runtime's cost per planner tick.
Here every message type is compiled, once, into straight-line code:

- a writer gathers all the field values of a message (strings encoded, primitive arrays as
  bytes) and packs them with a single `struct.Struct`, chosen by the lengths of its strings and
  sequences (a small per-type cache: a topic's messages mostly share their lengths);
- a reader unpacks each run of consecutive primitive fields (across nested messages, string
  and sequence lengths included) with one `unpack_from`, the padding of a run that follows a
  string or a sequence being chosen by the position modulo 8, and builds the facade objects
  without their `__init__` (`msgs` `_ismpc_build`).

The layout is rosbags' (XCDR1, little endian, positions aligned relative to the payload, no
trailing padding): every primitive aligned to its size, string and sequence lengths to 4, the
elements of an empty sequence not aligned. The bytes are those of
`Typestore.serialize_cdr`, and the messages those of `Typestore.deserialize_cdr` (arrays are
read-only views of the payload, as rosbags makes them), which the tests check for every type of
the typestore. Anything unusual (a field of the wrong type, malformed or big-endian data, a
big-endian host) makes these functions raise, and `msgs.serialize` / `msgs.deserialize` then
use rosbags, so errors are rosbags' own.
"""

import struct
import sys

import numpy as np
from rosbags.typesys.store import Typestore

from ismpc_core.errors import IsmpcError

CDR_LE_HEADER = b'\x00\x01\x00\x00'  # CDR encapsulation, little endian, no options
_BASE, _NAME, _ARRAY, _SEQUENCE = 1, 2, 3, 4  # rosbags' Nodetype values
_SIZES = {'bool': 1, 'byte': 1, 'char': 1, 'int8': 1, 'uint8': 1, 'int16': 2, 'uint16': 2,
          'int32': 4, 'uint32': 4, 'int64': 8, 'uint64': 8, 'float32': 4, 'float64': 8}
# rosbags' struct codes (byte is packed signed, as rosbags does) and numpy dtypes of arrays.
_CODES = {'bool': '?', 'byte': 'b', 'char': 'B', 'int8': 'b', 'uint8': 'B', 'int16': 'h',
          'uint16': 'H', 'int32': 'i', 'uint32': 'I', 'int64': 'q', 'uint64': 'Q',
          'float32': 'f', 'float64': 'd'}
_NDTYPES = {'bool': np.bool_, 'char': np.uint8, 'byte': np.byte}
_CACHE_LIMIT = 256  # Structs kept per message type (lengths seen); cleared when exceeded
_SUPPORTED = sys.byteorder == 'little'
SUPPORTED = _SUPPORTED  # the writers, readers and packers work on this host (little endian)


class FastPathError(IsmpcError, ValueError):
    """The message or the data is not one the fast path takes (the caller then uses rosbags)."""


def _ndtype(typ: str):
    return _NDTYPES.get(typ) or getattr(np, typ)


# --- layout ---------------------------------------------------------------------------------
# A type is described by a tree of tuples:
#   ('prim', typ) | ('str',) | ('msg', name, ((field, node), ...)) | ('parr', typ, n)
#   | ('arr', node, n) | ('pseq', typ) | ('seq', node)
# where 'parr'/'pseq' hold numeric primitives, and 'arr'/'seq' strings or messages.

def _tree(store: Typestore, name: str) -> tuple:
    fields = tuple((fname, _node(store, desc)) for fname, desc in store.fielddefs[name][1])
    return ('msg', name, fields)


def _node(store: Typestore, desc) -> tuple:
    kind, detail = desc
    if kind == _BASE:
        return ('str',) if detail[0] == 'string' else ('prim', detail[0])
    if kind == _NAME:
        return _tree(store, detail)
    sub, size = detail
    element = _node(store, sub)
    numeric = element[0] == 'prim'
    if kind == _ARRAY:
        return ('parr', element[1], size) if numeric else ('arr', element, size)
    return ('pseq', element[1]) if numeric else ('seq', element)


def _variable(node: tuple) -> bool:
    kind = node[0]
    if kind in ('str', 'pseq', 'seq'):
        return True
    if kind == 'msg':
        return any(_variable(child) for _, child in node[2])
    if kind == 'arr':
        return _variable(node[1])
    return False


def _pad(pos: int, alignment: int) -> int:
    return (-pos) % alignment


class _Format:
    """Accumulates a struct format while tracking the payload position."""

    def __init__(self, pos: int):
        self.pos = pos
        self.codes: list[str] = []

    def add(self, code: str, size: int, alignment: int) -> None:
        pad = _pad(self.pos, alignment)
        if pad:
            self.codes.append(f'{pad}x')
        self.codes.append(code)
        self.pos += pad + size

    def text(self) -> str:
        # Collapse repeats ('d', 'd', 'd' -> '3d') to keep long formats short.
        out: list[str] = []
        count = 0
        for i, code in enumerate(self.codes):
            count += 1
            if i + 1 < len(self.codes) and self.codes[i + 1] == code and len(code) == 1:
                continue
            out.append(f'{count}{code}' if count > 1 else code)
            count = 0
        return ''.join(out)


def _writer_format(node: tuple, lengths, out: _Format) -> None:
    """The layout of one value of `node`, the lengths of its variable parts from `lengths`
    (an iterator, in the order the generated writer records them)."""
    kind = node[0]
    if kind == 'prim':
        size = _SIZES[node[1]]
        out.add(_CODES[node[1]], size, size)
    elif kind == 'str':
        out.add('I', 4, 4)
        length = next(lengths)
        out.add(f'{length + 1}s', length + 1, 1)
    elif kind == 'msg':
        for _, child in node[2]:
            _writer_format(child, lengths, out)
    elif kind == 'parr':
        size = _SIZES[node[1]]
        out.add(f'{size * node[2]}s', size * node[2], size)
    elif kind == 'arr':
        for _ in range(node[2]):
            _writer_format(node[1], lengths, out)
    elif kind == 'pseq':
        out.add('I', 4, 4)
        count = next(lengths)
        size = _SIZES[node[1]]
        # the writer passes the bytes even when empty ('0s'); no alignment then (rosbags')
        out.add(f'{size * count}s', size * count, size if count else 1)
    else:
        out.add('I', 4, 4)
        for _ in range(next(lengths)):
            _writer_format(node[1], lengths, out)


# --- writer code generation -----------------------------------------------------------------

class _WriterCode:
    """Generates `write(msg) -> bytes` for one type (see the module docstring)."""

    def __init__(self, tree: tuple):
        self.tree = tree
        self.lines: list[str] = []
        self.args: list[str] = ['_HEADER']  # the final pack's arguments, in layout order
        self.keys: list[str] = []  # top-level length expressions (without loops)
        self.looped = False  # a sequence: lengths go to the runtime list _k
        self.pending: list[str] = []  # in-loop values not yet appended to the loop's list
        self.counter = 0

    def fresh(self, prefix: str) -> str:
        self.counter += 1
        return f'{prefix}{self.counter}'

    def source(self) -> str:
        self.looped = _has_sequence(self.tree)
        body: list[str] = []
        if self.looped:
            body.append('    _k = []')
        self.lines = body
        self.emit(self.tree, 'm', depth=1, sink=None)
        if not _variable(self.tree):
            body.append(f'    return _FIXED.pack({", ".join(self.args)})')
        else:
            if self.looped:
                body.append('    _key = tuple(_k)')
            elif len(self.keys) == 1:
                body.append(f'    _key = {self.keys[0]}')
            else:
                body.append(f'    _key = ({", ".join(self.keys)},)')
            body.append('    _s = _cache.get(_key)')
            body.append('    if _s is None:')
            body.append('        _s = _compile(_key)')
            body.append(f'    return _s.pack({", ".join(self.args)})')
        return '\n'.join(['def write(m):'] + body)

    def line(self, depth: int, text: str) -> None:
        self.lines.append('    ' * depth + text)

    def key(self, depth: int, expr: str, sink) -> None:
        if self.looped:
            self.line(depth, f'_k.append({expr})')
        else:
            self.keys.append(expr)

    def value(self, depth: int, expr: str, sink) -> None:
        if sink is None:
            self.args.append(expr)
        else:
            self.pending.append(expr)  # appended to the sink in one statement (`flush`)

    def flush(self, depth: int, sink) -> None:
        """Append the pending in-loop values to the loop's list (before anything else may)."""
        if self.pending:
            self.line(depth, f'{sink} += ({", ".join(self.pending)},)')
            self.pending = []

    def emit(self, node: tuple, expr: str, depth: int, sink) -> None:
        kind = node[0]
        if kind == 'prim':
            self.value(depth, expr, sink)
        elif kind == 'str':
            encoded, length = self.fresh('_b'), self.fresh('_n')
            self.line(depth, f'{encoded} = {expr}.encode()')
            self.line(depth, f'{length} = len({encoded})')
            self.key(depth, length, sink)
            self.value(depth, f'{length} + 1', sink)
            self.value(depth, encoded, sink)
        elif kind == 'msg':
            leaves = [child for _, child in node[2]]
            if len(leaves) > 1 and ('.' in expr or '[' in expr):
                local = self.fresh('_o')
                self.line(depth, f'{local} = {expr}')
                expr = local
            for fname, child in node[2]:
                self.emit(child, f'{expr}.{fname}', depth, sink)
        elif kind in ('parr', 'pseq'):
            array, data = self.fresh('_a'), self.fresh('_d')
            size = _SIZES[node[1]]
            self.line(depth, f'{array} = {expr}')
            # rosbags writes `array.view(numpy.uint8)`: the same acceptance, then a size check
            self.line(depth, f'{data} = {array}.view(_u8).tobytes()')
            if kind == 'parr':
                self.line(depth, f'if len({array}) != {node[2]} or len({data}) != '
                                 f'{size * node[2]}:')
                self.line(depth + 1, 'raise _Mismatch("array length")')
            else:
                count = self.fresh('_c')
                self.line(depth, f'{count} = len({array})')
                self.line(depth, f'if len({data}) != {count} * {size}:')
                self.line(depth + 1, 'raise _Mismatch("array item size")')
                self.key(depth, count, sink)
                self.value(depth, count, sink)
            self.value(depth, data, sink)
        elif kind == 'arr':
            array = self.fresh('_a')
            self.line(depth, f'{array} = {expr}')
            self.line(depth, f'if len({array}) != {node[2]}:')
            self.line(depth + 1, 'raise _Mismatch("array length")')
            for index in range(node[2]):
                self.emit(node[1], f'{array}[{index}]', depth, sink)
        else:  # a sequence of strings or messages: a loop filling a list
            array, item = self.fresh('_a'), self.fresh('_e')
            self.line(depth, f'{array} = {expr}')
            self.key(depth, f'len({array})', sink)
            self.value(depth, f'len({array})', sink)
            inner = sink
            if sink is None:
                inner = self.fresh('_l')
                self.line(depth, f'{inner} = []')
                self.args.append(f'*{inner}')
            else:
                self.flush(depth, sink)  # the loop below appends to the same list
            self.line(depth, f'for {item} in {array}:')
            self.emit(node[1], item, depth + 1, inner)
            self.flush(depth + 1, inner)


def _has_sequence(node: tuple) -> bool:
    kind = node[0]
    if kind in ('pseq', 'seq'):
        return True
    if kind == 'msg':
        return any(_has_sequence(child) for _, child in node[2])
    if kind == 'arr':
        return _has_sequence(node[1])
    return False


def _make_writer(tree: tuple):
    source = _WriterCode(tree).source()
    cache: dict = {}

    def compile_key(key):
        lengths = iter(key if isinstance(key, tuple) else (key,))
        out = _Format(0)
        _writer_format(tree, lengths, out)
        layout = struct.Struct('<4s' + out.text())
        if len(cache) >= _CACHE_LIMIT:
            cache.clear()
        cache[key] = layout
        return layout

    namespace = {'_HEADER': CDR_LE_HEADER, '_cache': cache, '_compile': compile_key,
                 '_u8': np.uint8, '_Mismatch': FastPathError}
    if not _variable(tree):
        out = _Format(0)
        _writer_format(tree, iter(()), out)
        namespace['_FIXED'] = struct.Struct('<4s' + out.text())
    exec(source, namespace)  # noqa: S102 (field names come from parsed .msg files)
    write = namespace['write']
    write.source = source
    return write


# --- reader code generation -----------------------------------------------------------------

class _ReaderCode:
    """Generates `read(payload) -> (msg, end)` for one type (see the module docstring).

    `payload` is the data after the 4-byte encapsulation header; positions are relative to it.
    """

    def __init__(self, tree: tuple, builders: dict, max_sequence: int):
        self.tree = tree
        self.builders = builders  # type name -> `_ismpc_build` of its facade
        self.max_sequence = max_sequence
        self.namespace: dict = {'_frombuffer': np.frombuffer, '_Mismatch': FastPathError}
        self.lines: list[str] = []
        self.run: list[tuple[str, str]] = []  # pending primitives: (variable, typ)
        self.pos: int | None = 0  # the position when known at generation time
        self.counter = 0

    def fresh(self, prefix: str) -> str:
        self.counter += 1
        return f'{prefix}{self.counter}'

    def source(self) -> str:
        self.lines = ['def read(raw):', '    _len = len(raw)']
        result = self.emit(self.tree, depth=1)
        self.flush(1)
        self.lines.append(f'    return {result}, {self.position()}')
        return '\n'.join(self.lines)

    def line(self, depth: int, text: str) -> None:
        self.lines.append('    ' * depth + text)

    def position(self) -> str:
        return 'p' if self.pos is None else str(self.pos)

    def constant(self, prefix: str, value) -> str:
        name = self.fresh(prefix)
        self.namespace[name] = value
        return name

    def primitive(self, typ: str) -> str:
        variable = self.fresh('_v')
        self.run.append((variable, typ))
        return variable

    def flush(self, depth: int) -> None:
        """Unpack the pending run of primitives with one Struct."""
        if not self.run:
            return
        run, self.run = self.run, []
        targets = ', '.join(variable for variable, _ in run) + ','

        def layout(phase: int) -> struct.Struct:
            out = _Format(phase)
            for _, typ in run:
                out.add(_CODES[typ], _SIZES[typ], _SIZES[typ])
            return struct.Struct('<' + out.text())

        if self.pos is not None:
            fixed = layout(self.pos)
            name = self.constant('_R', fixed)
            self.line(depth, f'{targets} = {name}.unpack_from(raw, {self.pos})')
            self.pos += fixed.size
            return
        # The padding depends on the position modulo 8: one Struct per phase, each taking the
        # run from the unaligned position (so `.size` includes the leading padding).
        table = self.constant('_T', tuple(layout(phase) for phase in range(8)))
        self.line(depth, f'_s = {table}[p & 7]')
        self.line(depth, f'{targets} = _s.unpack_from(raw, p)')
        self.line(depth, 'p += _s.size')

    def dynamic(self, depth: int) -> None:
        """Flush and make `p` the runtime position (the layout now depends on the data)."""
        self.flush(depth)
        if self.pos is not None:
            self.line(depth, f'p = {self.pos}')
            self.pos = None

    def emit(self, node: tuple, depth: int) -> str:
        """Emit the reads of one value; return the expression that builds it."""
        kind = node[0]
        if kind == 'prim':
            return self.primitive(node[1])
        if kind == 'str':
            length = self.primitive('uint32')
            self.dynamic(depth)
            text = self.fresh('_t')
            # rosbags' check_string: a positive length within the data, NUL-terminated
            self.line(depth, f'_end = p + {length}')
            self.line(depth, f'if {length} < 1 or _end > _len or raw[_end - 1]:')
            self.line(depth + 1, 'raise _Mismatch("bad string")')
            self.line(depth, f'{text} = str(raw[p:_end - 1], "utf-8")')
            self.line(depth, 'p = _end')
            return text
        if kind == 'msg':
            parts = [self.emit(child, depth) for _, child in node[2]]
            builder = self.constant('_B', self.builders[node[1]])
            return f'{builder}({", ".join(parts)})'
        if kind == 'parr':
            return self.array(node[1], str(node[2]), depth, fixed=True)
        if kind == 'arr':
            return '[' + ', '.join(self.emit(node[1], depth) for _ in range(node[2])) + ']'
        count = self.primitive('uint32')
        self.dynamic(depth)
        if kind == 'pseq':
            minimum = _SIZES[node[1]]
        else:
            minimum = 5 if node[1][0] == 'str' else 1
        # rosbags' check_sequence (the count fits in the remaining data and the maximum)
        limit = f' or {count} > {self.max_sequence}' if self.max_sequence < 2**32 - 1 else ''
        self.line(depth, f'if p + {count} * {minimum} > _len{limit}:')
        self.line(depth + 1, 'raise _Mismatch("bad sequence length")')
        if kind == 'pseq':
            size = _SIZES[node[1]]
            if size > 4:
                self.line(depth, f'if {count}:')
                self.line(depth + 1, f'p = (p + {size - 1}) & -{size}')
            return self.array(node[1], count, depth, fixed=False)
        items = self.fresh('_l')
        if node[1][0] == 'str':
            # A sequence of strings (a JointState's names) mostly repeats the last one read
            # here: the same bytes at the same position parse to the same strings, so they are
            # compared (one memcmp) instead of decoded one by one. The cache is one tuple,
            # replaced whole: (position, bytes, strings).
            cache = self.constant('_C', [None])
            self.line(depth, f'_c = {cache}[0]')
            self.line(depth, f'if _c is not None and _c[0] == p and len(_c[2]) == {count} '
                             'and raw[p:p + len(_c[1])] == _c[1]:')
            self.line(depth + 1, f'{items} = list(_c[2])')
            self.line(depth + 1, 'p += len(_c[1])')
            self.line(depth, 'else:')
            depth += 1
            self.line(depth, '_start = p')
        self.line(depth, f'{items} = []')
        self.line(depth, f'for _ in range({count}):')
        saved_pos = self.pos
        value = self.emit(node[1], depth + 1)
        self.flush(depth + 1)
        self.line(depth + 1, f'{items}.append({value})')
        self.pos = saved_pos
        if node[1][0] == 'str':
            self.line(depth, f'{cache}[0] = (_start, bytes(raw[_start:p]), tuple({items}))')
        return items

    def array(self, typ: str, count: str, depth: int, fixed: bool) -> str:
        """A numpy view of `count` values of `typ` at the position (a fixed array aligns it
        here; a sequence, whose elements are aligned only when there are some, before)."""
        size = _SIZES[typ]
        self.flush(depth)
        dtype = self.constant('_D', _ndtype(typ))
        variable = self.fresh('_a')
        if self.pos is not None:
            self.pos += _pad(self.pos, size)
            self.line(depth, f'{variable} = _frombuffer(raw, dtype={dtype}, count={count}, '
                             f'offset={self.pos})')
            self.pos += size * int(count)
        else:
            if size > 1 and fixed:
                self.line(depth, f'p = (p + {size - 1}) & -{size}')
            self.line(depth, f'{variable} = _frombuffer(raw, dtype={dtype}, count={count}, '
                             'offset=p)')
            self.line(depth, f'p += {size} * {count}')
        return variable


def _make_reader(tree: tuple, builders: dict, max_sequence: int):
    code = _ReaderCode(tree, builders, max_sequence)
    source = code.source()
    exec(source, code.namespace)  # noqa: S102 (field names come from parsed .msg files)
    read_payload = code.namespace['read']

    def read(data):
        view = memoryview(data)
        if view[0] != 0 or view[1] != 1:
            raise FastPathError('not little-endian CDR')
        message, end = read_payload(view[4:])
        if end + 4 + 3 < len(view):  # rosbags' size check
            raise FastPathError('trailing data')
        return message

    read.source = source
    return read


class Codecs:
    """The fast writer and reader of every type of a typestore, compiled on first use."""

    def __init__(self, store: Typestore):
        """Compile lazily from `store`, whose classes are `msgs`' facades (`_ismpc_build`).

        Args:
            store: the typestore; its `types` must be the facade classes.
        """
        self._store = store
        self._writers: dict[str, object] = {}
        self._readers: dict[str, object] = {}
        self._packers: dict[tuple, struct.Struct] = {}
        self._max_sequence = int(getattr(store, 'max_sequence_length', 2**32 - 1))

    def writer(self, name: str):
        """`write(msg) -> bytes`, the CDR of a `name` message; None when there is no fast
        writer (a big-endian host, a type this module cannot compile): use rosbags then.

        The writer raises (any exception) for a message it cannot write like rosbags.
        """
        write = self._writers.get(name)
        if write is None:
            write = self._writers[name] = self._compile(_make_writer, name)
        return write or None

    def reader(self, name: str):
        """`read(data) -> msg` from CDR bytes; None when there is no fast reader (as `writer`).

        The reader raises (any exception) for data it cannot read like rosbags.
        """
        read = self._readers.get(name)
        if read is None:
            read = self._readers[name] = self._compile(self._make_reader, name)
        return read or None

    def packer(self, name: str, lengths: tuple = ()) -> struct.Struct:
        """The `struct.Struct` that packs a `name` message's CDR from its flat field values,
        for code that has the values at hand and no message object (a node's hot publisher).

        `lengths` are those the writer keys its layout by, in field order, depth first: a
        string's length in bytes (UTF-8, without the NUL), a sequence's element count, each
        element's own lengths after that count. The pack's arguments are `CDR_LE_HEADER`,
        then every leaf in field order: a primitive's value; a string as its length + 1 and
        its encoded bytes; a primitive array or sequence as (the count, for a sequence) its
        bytes; a sequence of messages as its count, then the elements' leaves. This is the
        layout `writer` packs with (the same `_writer_format`), so the bytes are rosbags'.

        Raises:
            FastPathError: the host is big-endian, or `name` is not a type of the store.
            StopIteration: `lengths` is shorter than the layout needs.
        """
        key = (name, lengths)
        layout = self._packers.get(key)
        if layout is None:
            if not _SUPPORTED or name not in self._store.fielddefs:
                raise FastPathError(f'no packer for {name} on this host / typestore')
            out = _Format(0)
            _writer_format(_tree(self._store, name), iter(lengths), out)
            if len(self._packers) >= _CACHE_LIMIT:
                self._packers.clear()
            layout = self._packers[key] = struct.Struct('<4s' + out.text())
        return layout

    def _make_reader(self, tree: tuple):
        builders = {}
        _collect_builders(tree, self._store, builders)
        return _make_reader(tree, builders, self._max_sequence)

    def _compile(self, make, name: str):
        if not _SUPPORTED:
            return False
        try:
            return make(_tree(self._store, name))
        except Exception:  # noqa: BLE001 (e.g. a field named like a Python keyword: rosbags')
            return False


def _collect_builders(node: tuple, store: Typestore, builders: dict) -> None:
    kind = node[0]
    if kind == 'msg':
        if node[1] not in builders:
            builders[node[1]] = store.types[node[1]]._ismpc_build
        for _, child in node[2]:
            _collect_builders(child, store, builders)
    elif kind in ('arr', 'seq'):
        _collect_builders(node[1], store, builders)
