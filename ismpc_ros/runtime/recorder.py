"""rosbag2 recording of the standalone runtime: metadata version 9, MCAP storage, sim time.

What `ros2 bag record` would write for the same graph: one connection per topic (resolved name,
type, the publishers' offered QoS), CDR payloads, receive stamps in simulated time.
"""

from pathlib import Path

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
        self.message_counts: dict[str, int] = {}

    def add_topic(self, topic: str, msgtype: str, qos: Qos) -> None:
        """Register a topic (once; later publishers of the same topic add nothing)."""
        if topic in self.exclude or topic in self._connections:
            return
        self._connections[topic] = self._writer.add_connection(
            topic, msgtype, typestore=self._typestore, offered_qos_profiles=[qos])
        self.message_counts[topic] = 0

    def wants(self, topic: str) -> bool:
        """Whether messages of this topic are recorded."""
        return topic in self._connections

    def write(self, topic: str, timestamp_ns: int, data: bytes | memoryview) -> None:
        """Append one serialised message stamped at `timestamp_ns` (simulated time)."""
        self._writer.write(self._connections[topic], timestamp_ns, data)
        self.message_counts[topic] += 1

    def close(self) -> None:
        """Finish the MCAP file and write metadata.yaml."""
        if self._writer is not None:
            self._writer.close()
            self._writer = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
