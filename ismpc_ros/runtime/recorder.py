"""rosbag2 recording of the standalone runtime: metadata version 9, MCAP storage, sim time.

What `ros2 bag record` would write for the same graph: one connection per topic (resolved name,
type, the publishers' offered QoS), CDR payloads, receive stamps in simulated time.

rosbags' `Writer` writes the bag. Its `write` costs several microseconds a message (a BytesIO
per record, min/max and counter updates in two objects, a connection lookup in a list), a
large share of the runtime's cost per message, so `BagRecorder` appends each MCAP message
record to rosbags' open chunk itself, with one `struct` pack, exactly as rosbags'
`McapWriter.write` would (same bytes, same chunking; tested against `Writer.write`), closes a
full chunk itself as `McapWriter.close_chunk` would (its message indexes packed a channel at a
time, not two integers per message), and hands the per-connection counts and time bounds to
the writer when the bag is closed. That path relies on rosbags' MCAP writer internals (0.11):
when they are not as expected (another version, compression), every message goes through
`Writer.write` instead.

Closing a full chunk (about 1 MB: its message indexes and a write) takes about a millisecond.
With `defer_chunk_close` (the runtime sets it) `append` only marks the chunk full, and the
runtime calls `flush` between callbacks: the node whose publication filled the chunk does not
pay for the bag's I/O, as with `ros2 bag record`, which records in a process of its own.
"""

from collections import defaultdict
from collections.abc import Sequence
from io import BytesIO
import itertools
from pathlib import Path
import struct

from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys.store import Typestore

from ismpc_core.errors import IsmpcError

BAG_VERSION = 9
# An MCAP Message record up to its data: opcode, record length, channel id, sequence,
# log time, publish time (https://mcap.dev/spec#message-op0x05).
_MESSAGE_RECORD = struct.Struct('<BQHIQQ')
_MESSAGE_RECORD_FIELDS = 2 + 4 + 8 + 8  # the record length counts these and the data
_CHUNK_LIMIT = 2**20  # rosbags' McapWriter closes a chunk once it exceeds this [bytes]
# A Chunk record up to its compression's name: message start and end time, uncompressed size,
# CRC (0: none); a Message Index record up to its entries: opcode, record length, channel id,
# entries' length (https://mcap.dev/spec#chunk-op0x06, #message-index-op0x07).
_CHUNK_HEAD = struct.Struct('<QQQI')
_INDEX_HEAD = struct.Struct('<BQHI')


class RecorderError(IsmpcError):
    """The bag cannot be written (e.g. the directory exists)."""


def offered_qos(depth: int, reliable: bool = True, transient_local: bool = False) -> Qos:
    """A publisher's QoS as rosbag2 stores it in metadata.yaml."""
    infinite = QosTime(sec=2147483647, nsec=4294967295)
    return Qos(
        history=QosHistory.KEEP_LAST, depth=int(depth),
        reliability=QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
        durability=(QosDurability.TRANSIENT_LOCAL if transient_local
                    else QosDurability.VOLATILE),
        deadline=infinite, lifespan=infinite, liveliness=QosLiveliness.AUTOMATIC,
        liveliness_lease_duration=infinite, avoid_ros_namespace_conventions=False)


class BagRecorder:
    """Writes topics to a new rosbag2 directory; use as a context manager or call `close`."""

    def __init__(self, path: Path | str, typestore: Typestore, exclude: tuple[str, ...] = ()):
        """Open a new bag.

        Args:
            path: the bag directory to create (must not exist).
            typestore: the types of the recorded topics (for the stored definitions).
            exclude: resolved topic names never recorded (e.g. '/clock').

        Raises:
            RecorderError: the directory exists or cannot be created.
        """
        self.path = Path(path)
        self.exclude = frozenset(exclude)
        self._typestore = typestore
        if self.path.exists():
            raise RecorderError(f'bag directory {self.path} exists already; choose a new one')
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._writer = Writer(self.path, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
        self._writer.open()
        self._connections = {}
        self._channels: dict[str, _Channel] = {}
        self._storage = self._writer.storage if _appendable(self._writer) else None
        self.defer_chunk_close = False  # True: append marks a full chunk, flush closes it
        self.chunk_full = False  # a full chunk waits for flush

    @property
    def message_counts(self) -> dict[str, int]:
        """Messages written so far per recorded topic."""
        return {topic: channel.count for topic, channel in self._channels.items()}

    def add_topic(self, topic: str, msgtype: str, qos: Qos | Sequence[Qos],
                  type_hash: str | None = None) -> None:
        """Register a topic (once; later publishers of the same topic add nothing).

        Args:
            topic: resolved topic name.
            msgtype: 'pkg/msg/Name'; its definition comes from the typestore.
            qos: the publisher's offered QoS, or one per publisher (as rosbag2 stores them).
            type_hash: the 'RIHS01_...' type description hash to store (rosbag2 stores the
                publishers'); None: the typestore's hash of `msgtype`.
        """
        if topic in self.exclude or topic in self._connections:
            return
        profiles = [qos] if isinstance(qos, Qos) else list(qos)
        if type_hash is None:
            connection = self._writer.add_connection(
                topic, msgtype, typestore=self._typestore, offered_qos_profiles=profiles)
        else:
            msgdef, _ = self._typestore.generate_msgdef(msgtype, ros_version=2)
            connection = self._writer.add_connection(
                topic, msgtype, msgdef=msgdef, rihs01=type_hash, offered_qos_profiles=profiles)
        self._connections[topic] = connection
        self._channels[topic] = _Channel(connection)

    def wants(self, topic: str) -> bool:
        """Whether messages of this topic are recorded."""
        return topic in self._connections

    def channel(self, topic: str) -> '_Channel | None':
        """The handle `append` takes for a registered topic (None: not recorded)."""
        return self._channels.get(topic)

    def write(self, topic: str, timestamp_ns: int, data: bytes | memoryview,
              publish_time_ns: int | None = None) -> None:
        """Append one serialised message stamped at `timestamp_ns` (simulated time).

        `publish_time_ns` is the MCAP publish time (rosbag2: the sender's DDS source
        timestamp); None: `timestamp_ns`. rosbags' own `Writer.write` path (see the module
        docstring) cannot store it and writes `timestamp_ns` there.
        """
        self.append(self._channels[topic], timestamp_ns, data, publish_time_ns)

    def append(self, channel: '_Channel', timestamp_ns: int, data: bytes | memoryview,
               publish_time_ns: int | None = None) -> None:
        """`write` to the topic of a `channel` handle (what the runtime calls)."""
        channel.count += 1
        storage = self._storage
        if storage is None:
            self._writer.write(channel.connection, timestamp_ns, data)
            return
        # invariant: the chunk, its message index and its time bounds are what
        # McapWriter.write leaves (see the module docstring); the counts and the bag's time
        # bounds are kept in the `_Channel`s and handed over in `close`.
        chunk = storage.chunk
        stream = chunk.bio
        chunk.msgs[channel.id].append((timestamp_ns, stream.tell()))
        stream.write(_MESSAGE_RECORD.pack(0x05, _MESSAGE_RECORD_FIELDS + len(data), channel.id,
                                          0, timestamp_ns,
                                          timestamp_ns if publish_time_ns is None
                                          else publish_time_ns))
        stream.write(data)
        if timestamp_ns < chunk.message_start_time:
            chunk.message_start_time = timestamp_ns
        if timestamp_ns > chunk.message_end_time:
            chunk.message_end_time = timestamp_ns
        if timestamp_ns < channel.first_ns:
            channel.first_ns = timestamp_ns
        if timestamp_ns > channel.last_ns:
            channel.last_ns = timestamp_ns
        if stream.tell() > _CHUNK_LIMIT:
            if self.defer_chunk_close:
                self.chunk_full = True
            else:
                _close_chunk(storage)

    def flush(self) -> None:
        """Close the chunk that `append` found full (with `defer_chunk_close`)."""
        if self.chunk_full:
            self.chunk_full = False
            _close_chunk(self._storage)

    def close(self) -> None:
        """Finish the MCAP file and write metadata.yaml."""
        if self._writer is None:
            return
        if self._storage is not None:
            self._hand_over_statistics()
        self._writer.close()
        self._writer = None

    def _hand_over_statistics(self) -> None:
        """Give rosbags' Writer and McapWriter the counts and time bounds `append` kept."""
        writer, storage = self._writer, self._storage
        for channel in self._channels.values():
            if not channel.count:
                continue
            writer.counts[channel.id] += channel.count
            storage.channel_stats[channel.id] += channel.count
            writer.min_timestamp = min(writer.min_timestamp, channel.first_ns)
            writer.max_timestamp = max(writer.max_timestamp, channel.last_ns)
            storage.message_start_time = min(storage.message_start_time, channel.first_ns)
            storage.message_end_time = max(storage.message_end_time, channel.last_ns)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class _Channel:
    """A recorded topic: its rosbags connection, its messages so far and their time bounds."""

    __slots__ = ('connection', 'id', 'count', 'first_ns', 'last_ns')

    def __init__(self, connection):
        self.connection = connection
        self.id = connection.id
        self.count = 0
        self.first_ns = 2**63 - 1  # rosbags' initial bounds
        self.last_ns = 0


def _close_chunk(storage) -> None:
    """What rosbags' `McapWriter.close_chunk` writes, byte for byte (its chunk, the chunk's
    message indexes, its chunk index entry kept for the summary), with each channel's index
    packed at once: rosbags writes two integers per message, one call each."""
    chunk = storage.chunk
    size = chunk.bio.tell()
    compression = storage.compression.encode()
    name = struct.pack('<I', len(compression)) + compression
    out = storage.bio
    chunk_start = out.tell()
    with chunk.bio.getbuffer() as records:  # (rosbags copies them twice)
        data = storage.compressor(records)
        data_size = len(data)
        head = (_CHUNK_HEAD.pack(chunk.message_start_time, chunk.message_end_time, size, 0)
                + name + struct.pack('<Q', data_size))
        out.write(struct.pack('<BQ', 0x06, len(head) + data_size) + head)
        out.write(data)
        del data
    chunk_end = out.tell()
    offsets = []
    for channel_id, entries in chunk.msgs.items():  # entries: (log time, offset in the chunk)
        offsets.append((channel_id, out.tell()))
        length = 16 * len(entries)
        out.write(_INDEX_HEAD.pack(0x07, 6 + length, channel_id, length))
        out.write(struct.pack(f'<{2 * len(entries)}Q', *itertools.chain.from_iterable(entries)))
    index = BytesIO()  # (rosbags writes these at close from the stream's position)
    index.write(struct.pack('<QQQQI', chunk.message_start_time, chunk.message_end_time,
                            chunk_start, chunk_end - chunk_start, 10 * len(offsets)))
    index.write(b''.join(struct.pack('<HQ', *entry) for entry in offsets))
    index.write(struct.pack('<Q', out.tell() - chunk_end) + name
                + struct.pack('<QQ', data_size, size))
    storage.chunks.append(index)
    storage.chunk = type(chunk)(2**63 - 1, 0, BytesIO(), defaultdict(list))


def _appendable(writer: Writer) -> bool:
    """Whether `BagRecorder.write` can append to the writer's MCAP chunk itself."""
    storage = getattr(writer, 'storage', None)
    chunk = getattr(storage, 'chunk', None)
    return (getattr(getattr(writer, 'compression_mode', None), 'name', None) == 'NONE'
            and type(storage).__name__ == 'McapWriter'
            and all(hasattr(writer, name) for name in ('counts', 'min_timestamp',
                                                        'max_timestamp'))
            and all(hasattr(storage, name) for name in (
                'channel_stats', 'message_start_time', 'message_end_time', 'close_chunk', 'bio',
                'chunks', 'compressor', 'compression'))
            and all(hasattr(chunk, name) for name in (
                'bio', 'msgs', 'message_start_time', 'message_end_time')))
