"""Reading a bag whose recording was cut short: no metadata.yaml, no MCAP footer.

A process killed hard (SIGKILL, power loss) leaves its MCAP file as far as it was written:
the header, the closed chunks and possibly a record cut in the middle; rosbag2's
metadata.yaml (written on close) and the MCAP summary and footer are missing. `ros2 bag
reindex` rebuilds the metadata by streaming the file; `RecoveredReader` does the same in memory,
without writing into the bag: it walks the records from the start
(https://mcap.dev/spec: opcode u8, length u64, body), takes the schemas and channels, and yields
the messages of every complete chunk (and of loose message records) in time order. A record
that is not well formed (a bit flip, a block of the disk overwritten) is skipped: the scan
goes on at the next chunk that is well formed, and a chunk whose records stop making sense
keeps the messages before the damage; a message whose bytes do not deserialise is left out by
the caller. A record that runs past the end of the file ends the scan (the tail of a file cut
short); what is left is counted and reported. Messages of the chunk that was still being
filled in memory when the process died were never written and cannot be recovered.

The file must be a regular file of at most `MAX_BAG_BYTES` (`ismpc_core.files`).

The reader has what `ismpc_ros.bags.reading` uses of rosbags' `AnyReader`: `connections` (topic,
msgtype, msgcount), `messages()` and `deserialize(raw, msgtype)`.
"""

from dataclasses import dataclass
from pathlib import Path
import struct

from ismpc_core.errors import IsmpcError
from ismpc_core.files import check_regular_file

MAX_BAG_BYTES = 8 << 30  # [bytes] a bag read into memory (a 600 s robot walk is 0.5 GB)
_COMPRESSIONS = ('', 'zstd', 'lz4')
MAGIC = b'\x89MCAP0\r\n'
_U16 = struct.Struct('<H')
_U32 = struct.Struct('<I')
_U64 = struct.Struct('<Q')
_RECORD = struct.Struct('<BQ')  # opcode, body length
_MESSAGE = struct.Struct('<HIQQ')  # channel id, sequence, log time, publish time
_CHUNK = struct.Struct('<QQQI')  # start time, end time, uncompressed size, crc
OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 0x03, 0x04, 0x05, 0x06


class RecoveryError(IsmpcError):
    """The file is not an MCAP file (or not even its header survived)."""


@dataclass(frozen=True)
class RecoveredConnection:
    """A channel of the file, as rosbags' `Connection` names its fields."""

    id: int
    topic: str
    msgtype: str
    msgcount: int


def _string(body: bytes, offset: int) -> tuple[str, int]:
    (size,) = _U32.unpack_from(body, offset)
    offset += 4
    if offset + size > len(body):
        raise ValueError('string runs past its record')
    return body[offset:offset + size].decode('utf-8'), offset + size


def _decompress(data: bytes, compression: str, size: int) -> bytes:
    if compression == '':
        return data
    from rosbags.rosbag2.storage_mcap import decompress  # zstd / lz4, as rosbags reads them
    return decompress(data, compression, size, 0)


class RecoveredReader:
    """Streams an MCAP file without footer or summary; see the module docstring.

    Args:
        path: the .mcap file.
        typestore: rosbags typestore that deserialises the messages.

    Raises:
        RecoveryError: the file does not start with an MCAP header.
    """

    def __init__(self, path: Path | str, typestore):
        self.path = Path(path)
        self._typestore = typestore
        self.messages_read = 0
        self.dropped_bytes = 0  # the tail that was not a complete record
        self.skipped_bytes = 0  # damaged records inside the file, skipped
        self.chunks_read = 0
        self.damaged_chunks = 0  # chunks whose records stopped making sense part-way
        self._schemas: dict[int, str] = {}
        self._topics: dict[int, tuple[str, str]] = {}
        self._messages: list[tuple[int, int, bytes]] = []
        check_regular_file(self.path, 'MCAP file', MAX_BAG_BYTES, error=RecoveryError)
        self._scan(self.path.read_bytes())
        self._messages.sort(key=lambda m: m[1])  # receive time, as rosbags yields them
        counts: dict[int, int] = {}
        for channel, _, _ in self._messages:
            counts[channel] = counts.get(channel, 0) + 1
        self.connections = [RecoveredConnection(cid, topic, msgtype, counts.get(cid, 0))
                            for cid, (topic, msgtype) in sorted(self._topics.items())]
        self._by_id = {c.id: c for c in self.connections}

    def _scan(self, data: bytes) -> None:
        if not data.startswith(MAGIC):
            raise RecoveryError(f'{self.path}: not an MCAP file (no MCAP magic at its start)')
        offset = len(MAGIC)
        end = len(data)
        while offset < end:
            if data[offset:offset + len(MAGIC)] == MAGIC:  # the end magic: a complete file
                offset += len(MAGIC)
                break
            if offset + _RECORD.size > end:
                break
            op, length = _RECORD.unpack_from(data, offset)
            body_start = offset + _RECORD.size
            if body_start + length > end or not 0x01 <= op <= 0x0F:
                resume = _next_chunk(data, offset + 1)  # a damaged record, or the cut tail
                if resume is None:
                    break
                self.skipped_bytes += resume - offset
                offset = resume
                continue
            body = data[body_start:body_start + length]
            try:
                self._record(op, body)
            except (ValueError, struct.error, UnicodeDecodeError, LookupError):
                if op == OP_CHUNK:
                    self.damaged_chunks += 1  # what it held before the damage is kept
                else:
                    self.skipped_bytes += _RECORD.size + length
            offset = body_start + length
        self.dropped_bytes = end - offset

    def _record(self, op: int, body: bytes) -> None:
        if op == OP_SCHEMA:
            (sid,) = _U16.unpack_from(body, 0)
            name, _ = _string(body, 2)
            self._schemas[sid] = name
        elif op == OP_CHANNEL:
            cid, sid = struct.unpack_from('<HH', body, 0)
            topic, _ = _string(body, 4)
            self._topics[cid] = (topic, self._schemas.get(sid, ''))
        elif op == OP_MESSAGE:
            cid, _, log_time, _ = _MESSAGE.unpack_from(body, 0)
            self._messages.append((cid, log_time, body[_MESSAGE.size:]))
            self.messages_read += 1
        elif op == OP_CHUNK:
            _, _, size, _ = _CHUNK.unpack_from(body, 0)
            compression, offset = _string(body, _CHUNK.size)
            (compressed_size,) = _U64.unpack_from(body, offset)
            offset += 8
            if offset + compressed_size > len(body):
                raise ValueError('chunk data runs past its record')
            if compression not in _COMPRESSIONS:
                raise ValueError(f'unknown compression {compression!r}')
            records = _decompress(body[offset:offset + compressed_size], compression, size)
            self.chunks_read += 1
            inner = 0
            while inner + _RECORD.size <= len(records):
                op_inner, length = _RECORD.unpack_from(records, inner)
                start = inner + _RECORD.size
                if start + length > len(records):
                    raise ValueError('record runs past its chunk')
                self._record(op_inner, records[start:start + length])
                inner = start + length
        # other records (indexes, statistics, attachments, metadata) carry nothing we need

    def note(self, why: str = '') -> str:
        """One line saying what was recovered (`why`: why the bag's own index was not used)."""
        tail = (f'; the last {self.dropped_bytes} bytes, an incomplete record, dropped'
                if self.dropped_bytes else '')
        damage = ''
        if self.damaged_chunks:
            damage += (f'; {self.damaged_chunks} damaged chunk(s) kept only their messages '
                       'before the damage')
        if self.skipped_bytes:
            damage += f'; {self.skipped_bytes} bytes of damaged records skipped'
        why = why or 'no metadata.yaml or no MCAP footer: the recording was cut short'
        return (f'recovered by streaming {self.path.name} ({why}): {self.messages_read} '
                f'messages in {self.chunks_read} chunks{damage}{tail}')

    def messages(self):
        """(connection, timestamp [ns], raw CDR) in time order."""
        for cid, stamp, raw in self._messages:
            connection = self._by_id.get(cid)
            if connection is not None:
                yield connection, stamp, raw

    def deserialize(self, raw: bytes, msgtype: str):
        """A message of a type the typestore knows."""
        return self._typestore.deserialize_cdr(raw, msgtype)

    def close(self) -> None:
        """Nothing to close (the file was read at once)."""


def _next_chunk(data: bytes, start: int) -> int | None:
    """The offset of the next well-formed Chunk record at or after `start` (None: none).

    Well formed: its length fits in the file, its header is consistent (start time <= end
    time, a known compression, the compressed size filling the record, an uncompressed chunk
    as long as it says), so a stray 0x06 byte is not taken for one.
    """
    end = len(data)
    head = _RECORD.size + _CHUNK.size + 4
    position = data.find(b'\x06', start)
    while position != -1:
        if position + head > end:
            return None
        _, length = _RECORD.unpack_from(data, position)
        body = position + _RECORD.size
        if body + length <= end:
            first, last, size, _ = _CHUNK.unpack_from(data, body)
            (name_size,) = _U32.unpack_from(data, body + _CHUNK.size)
            name_end = body + _CHUNK.size + 4 + name_size
            if name_size <= 8 and first <= last and name_end + 8 <= body + length:
                name = data[body + _CHUNK.size + 4:name_end]
                (compressed,) = _U64.unpack_from(data, name_end)
                if name.decode('ascii', 'replace') in _COMPRESSIONS and \
                        name_end + 8 + compressed == body + length and \
                        (name or compressed == size):
                    return position
        position = data.find(b'\x06', position + 1)
    return None
