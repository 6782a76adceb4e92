"""rosbag2 (MCAP) writing and reading with the pure-Python ``rosbags`` library; no rclpy.

The typestore is ROS 2 Jazzy's (``std_msgs``, ``geometry_msgs``, ``nav_msgs``,
``rosgraph_msgs``, ...) plus this project's ``swarm_msgs``, parsed from the ``.msg`` files of
the *installed* package (``get_package_share_directory('swarm_msgs')/msg/*.msg``), so a bag
carries exactly the definitions the running nodes were built from.

Bags are rosbag2 directories (``metadata.yaml`` + one ``.mcap`` file) in metadata version 9,
the version ROS 2 Jazzy's rosbag2 (0.26) itself writes; ``ros2 bag info`` / ``play`` on Jazzy
and Foxglove read them. ``BagWriter.write`` takes the raw CDR bytes a ``raw=True``
subscription delivers (or ``rclpy.serialization.serialize_message`` produces), so recording
never deserializes.

Compression is MCAP chunk compression (``compression="zstd"``, the default, ``"lz4"`` or
``"none"``): rosbags buffers about 1 MiB of records in memory and writes it as one compressed
chunk, followed by its (uncompressed) message indexes; as with ``ros2 bag record``'s MCAP
storage, the bag's ``metadata.yaml`` keeps ``compression_format``/``compression_mode`` empty
(that pair is rosbag2's *file*/*message* compression), and every MCAP reader (rosbags,
``mcap``, Foxglove, rosbag2's MCAP plugin) decompresses the chunks itself. Each channel's schema
is its type's ``ros2msg`` definition with the definitions it depends on appended after
``====`` separators (``MSG: pkg/Type``), which Foxglove's ``mcap_ros2`` decoder reads.

``read_bag`` yields ``(topic, t_ns, message)`` with the messages deserialized by rosbags
(attribute access like the rclpy classes; arrays of numbers are numpy arrays). Types a bag
contains that the typestore lacks, or whose stored definition differs from the installed one
(the bag was recorded with an older ``swarm_msgs``), are decoded with the definition stored in
the bag. ``load_run`` turns a run's bag into the arrays ``core.metrics`` takes; its true poses
are ``/sim/ground_truth``'s, or, in a bag without them (real e-pucks: no simulator), the
overhead camera's ``/epuck_<k>/camera_pose`` (``camera_truth``). It also carries the radio
model in effect over the run (``/radio/state``, ``RadioStates``; ``radio_states`` reads only
that) and every named block of the agents' estimates (``BlockSeries``, e.g. ``lambda2``).
``targets`` reads the targets' true positions (``/sim/targets``, ``TargetSeries``) and
``target_measurements`` every robot's sensor readings (``/epuck_<k>/target_measurements``,
``RobotReadings``).
"""

from __future__ import annotations

import math
import re
import struct
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
import numpy.typing as npt
from rosbags.interfaces import Connection, Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import CompressionFormat, CompressionMode, Reader, StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from swarm_sim_pkg.core.connectivity_metrics import BlockSeries, RadioStates
from swarm_sim_pkg.core.localization_metrics import TargetTruth
from swarm_sim_pkg.core.metrics import Counters, Estimates, Goals, GroundTruth, MetricsError

__all__ = [
    "BAG_VERSION",
    "COMPRESSIONS",
    "DEFAULT_COMPRESSION",
    "BagError",
    "BagStats",
    "BagWriter",
    "RobotReadings",
    "RunData",
    "TargetSeries",
    "bag_size_bytes",
    "bag_stats",
    "camera_pose_topics",
    "camera_truth",
    "deserialize",
    "load_run",
    "make_qos",
    "make_typestore",
    "normalize_msgtype",
    "radio_states",
    "read_bag",
    "swarm_msgs_dir",
    "target_measurements",
    "targets",
    "topic_counts",
]

BAG_VERSION = 9
"""rosbag2 metadata version written (ROS 2 Jazzy's rosbag2 0.26 writes and reads 9)."""

COMPRESSIONS = ("zstd", "lz4", "none")
"""MCAP chunk compressions ``BagWriter`` writes."""
DEFAULT_COMPRESSION = "zstd"
"""zstd (level 3, rosbags' choice): a 100 s fig5_pi run's bag is 5.2 times smaller than without
compression and a quarter smaller than with lz4 (7.1 / 37.0 / 9.4 MB), for 0.8 us of CPU per
message against lz4's 0.3 us, both within the noise of the recorder's ~100 us (docs/bags.md)."""

_TYPE_RE = re.compile(r"^([A-Za-z][A-Za-z0-9_]*)/(?:(msg|srv|action)/)?([A-Za-z][A-Za-z0-9_]*)$")

TOPIC_GROUND_TRUTH = "/sim/ground_truth"
TOPIC_GOAL = "/swarm/goal"
TOPIC_RADIO_STATS = "/radio/stats"
TOPIC_CONTACTS = "/sim/contacts"
TOPIC_RADIO_STATE = "/radio/state"
"""The radio model in effect (``swarm_msgs/RadioConfig``, latched), published by ``radio_node``."""
TYPE_RADIO_CONFIG = "swarm_msgs/msg/RadioConfig"
TYPE_ESTIMATE = "swarm_msgs/msg/AgentEstimate"
TOPIC_CAMERA_POSE = "/epuck_<k>/camera_pose"
"""The overhead camera's (external localizer's) pose of robot ``k``, as error messages name it."""
CAMERA_POSE_RE = re.compile(r"^/epuck_(0|[1-9][0-9]*)/camera_pose$")
"""A camera-pose topic; group 1 is the robot id (a decimal integer without leading zeros)."""
TYPE_CAMERA_POSE = "geometry_msgs/msg/PoseWithCovarianceStamped"
TOPIC_TARGETS = "/sim/targets"
"""The targets' true positions (``swarm_msgs/SwarmState``), published by the simulator with the ground truth."""
TARGET_MEASUREMENTS_RE = re.compile(r"^/epuck_(0|[1-9][0-9]*)/target_measurements$")
"""A robot's target-sensor topic; group 1 is the robot id."""
TYPE_TARGET_MEASUREMENTS = "swarm_msgs/msg/TargetMeasurements"
CAMERA_STALE_S = 3.0
"""A robot whose latest camera pose is more than this old (s) is inactive in ``camera_truth``:
three periods of the 1 Hz camera, so one or two missed frames do not switch it off."""


class BagError(ValueError):
    """A bag cannot be written or read as asked; the message says what was expected."""


def normalize_msgtype(msgtype: str) -> str:
    """``pkg/Type`` or ``pkg/msg/Type`` -> ``pkg/msg/Type``.

    Raises:
        BagError: not a ROS 2 interface type name.
    """
    m = _TYPE_RE.match(msgtype)
    if m is None:
        raise BagError(f"msgtype: expected 'pkg/msg/Type' or 'pkg/Type', got {msgtype!r}")
    return f"{m.group(1)}/{m.group(2) or 'msg'}/{m.group(3)}"


def swarm_msgs_dir() -> Path:
    """The installed ``swarm_msgs`` ``msg/`` directory (ament index).

    Raises:
        BagError: ``swarm_msgs`` is not installed / not on ``AMENT_PREFIX_PATH``.
    """
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

    try:
        share = Path(get_package_share_directory("swarm_msgs"))
    except PackageNotFoundError as exc:
        raise BagError(
            "swarm_msgs: expected an installed package on AMENT_PREFIX_PATH (build ros2_ws and source "
            "its install/setup.bash, or run through ./scripts/swarm exec), found none"
        ) from exc
    return share / "msg"


def make_typestore(msg_dirs: Iterable[Path] | None = None) -> Typestore:
    """ROS 2 Jazzy's typestore plus the types of every ``*.msg`` file in ``msg_dirs``.

    Args:
        msg_dirs: ``<package>/msg`` directories (the package name is the parent of ``msg``);
            default: the installed ``swarm_msgs``.
    """
    store = get_typestore(Stores.ROS2_JAZZY)
    dirs = [swarm_msgs_dir()] if msg_dirs is None else [Path(d) for d in msg_dirs]
    types: dict[str, Any] = {}
    for d in dirs:
        files = sorted(d.glob("*.msg"))
        if not files:
            raise BagError(f"msg_dirs: expected .msg files in {d}, found none")
        pkg = d.resolve().parent.name
        for f in files:
            types.update(get_types_from_msg(f.read_text(), f"{pkg}/msg/{f.stem}"))
    store.register(types)
    return store


_INFINITE_NS = 2**63 - 1
_RMW_INFINITE = QosTime(9223372036, 854775807)  # RMW_DURATION_INFINITE as Jazzy's rosbag2 stores it


def make_qos(
    *,
    reliability: int = 1,
    durability: int = 2,
    history: int = 1,
    depth: int = 10,
    deadline_ns: int = 0,
    lifespan_ns: int = 0,
    liveliness: int = 1,
    liveliness_lease_duration_ns: int = 0,
    avoid_ros_namespace_conventions: bool = False,
) -> Qos:
    """A rosbags ``Qos`` (one of a topic's ``offered_qos_profiles``) from rmw policy values.

    The integers are the rmw / rclpy enum values (reliability 1 reliable, 2 best effort;
    durability 1 transient local, 2 volatile; history 1 keep last, 2 keep all; liveliness 1
    automatic, 3 manual by topic); durations in ns (0 = default, ``2**63 - 1`` = infinite).

    DDS discovery does not carry a publisher's history and depth (rclpy reports history
    "unknown", depth 0), and older rosbag2 readers reject "unknown" policies, so unknown or
    system-default history becomes keep-last, depth <= 0 becomes 10 (rclpy's default), and
    unknown liveliness becomes automatic.
    """

    def dur(ns: int) -> QosTime:
        n = int(ns)
        if n < 0:
            raise BagError(f"durations: expected ns >= 0, got {n}")
        if n >= _INFINITE_NS:
            return _RMW_INFINITE
        return QosTime(n // 1_000_000_000, n % 1_000_000_000)

    def pick(kind: Any, value: int, known: tuple[int, ...], fallback: Any) -> Any:
        return kind(int(value)) if int(value) in known else fallback

    return Qos(
        pick(QosHistory, history, (1, 2), QosHistory.KEEP_LAST),
        int(depth) if int(depth) > 0 else 10,
        pick(QosReliability, reliability, (0, 1, 2), QosReliability.RELIABLE),
        pick(QosDurability, durability, (0, 1, 2), QosDurability.VOLATILE),
        dur(deadline_ns),
        dur(lifespan_ns),
        pick(QosLiveliness, liveliness, (1, 3), QosLiveliness.AUTOMATIC),
        dur(liveliness_lease_duration_ns),
        bool(avoid_ros_namespace_conventions),
    )


class BagWriter:
    """A rosbag2 bag being written (MCAP storage, metadata version ``BAG_VERSION``).

    The bag directory is created on construction and must not exist. Use as a context manager
    or call ``close()``; until then the ``.mcap`` file has no summary and there is no
    ``metadata.yaml``. After ``close()`` (also after an error inside the ``with`` block) the
    bag is complete and readable.

    Args:
        path: bag directory to create.
        typestore: type definitions (default ``make_typestore()``).
        version: rosbag2 metadata version, 8 or 9.
        custom_data: string pairs for the metadata's ``custom_data`` (a ``writer`` entry is
            always added: rosbag2's C++ reader needs ``custom_data`` to be a mapping, and
            rosbags writes ``null`` when it is empty).
        compression: MCAP chunk compression, one of ``COMPRESSIONS`` (``"zstd"``, ``"lz4"``,
            ``"none"``).
    """

    def __init__(
        self, path: str | Path, *, typestore: Typestore | None = None, version: int = BAG_VERSION,
        custom_data: Mapping[str, str] | None = None, compression: str = DEFAULT_COMPRESSION,
    ):
        self.path = Path(path)
        if compression not in COMPRESSIONS:
            raise BagError(f"compression: expected one of {', '.join(COMPRESSIONS)}, got {compression!r}")
        if self.path.exists():
            raise BagError(f"path: expected a bag directory that does not exist yet, {self.path} exists")
        if version not in (8, 9):
            raise BagError(f"version: expected 8 or 9, got {version!r}")
        self.typestore = typestore if typestore is not None else make_typestore()
        self.compression = compression
        self._writer = Writer(self.path, version=version, storage_plugin=StoragePlugin.MCAP)  # type: ignore[arg-type]
        if compression != "none":
            # STORAGE: chunk compression inside the .mcap (rosbags compresses chunks with zstd)
            self._writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        self._writer.set_custom_data("writer", "swarm_sim_pkg.bagio")
        for key, value in (custom_data or {}).items():
            if not isinstance(key, str) or not isinstance(value, str):
                raise BagError(f"custom_data: expected str keys and values, got {key!r}: {value!r}")
            self._writer.set_custom_data(key, value)
        self._writer.open()
        _set_chunk_compression(self._writer, compression)
        self._connections: dict[str, Connection] = {}
        self._counts: dict[str, int] = {}
        self._closed = False

    @property
    def closed(self) -> bool:
        return self._closed

    @property
    def topics(self) -> dict[str, str]:
        """``{topic: msgtype}`` of the topics added so far."""
        return {t: c.msgtype for t, c in self._connections.items()}

    @property
    def counts(self) -> dict[str, int]:
        """Messages written per topic."""
        return dict(self._counts)

    def knows(self, msgtype: str) -> bool:
        """Whether the typestore can describe ``msgtype`` (so ``add_topic`` will accept it)."""
        try:
            return normalize_msgtype(msgtype) in self.typestore.fielddefs
        except BagError:
            return False

    def ensure_type(self, msgtype: str) -> bool:
        """Make ``msgtype`` known, from its installed ``.msg`` file (and its dependencies') if needed.

        Returns:
            Whether the typestore knows the type now.
        """
        return _ensure_type(self.typestore, normalize_msgtype(msgtype), set())

    def add_topic(self, name: str, msgtype: str, *, qos: Sequence[Qos] = ()) -> None:
        """Declare a topic before writing to it.

        Args:
            name: absolute topic name (``/epuck_1/odom``).
            msgtype: ``pkg/msg/Type`` (or ``pkg/Type``).
            qos: the publishers' offered QoS profiles (``make_qos``), stored in the metadata so
                ``ros2 bag play`` republishes with them.

        Raises:
            BagError: bag closed, topic already added, or a type the typestore does not know.
        """
        self._check_open()
        if not name.startswith("/"):
            raise BagError(f"name: expected an absolute topic name starting with '/', got {name!r}")
        if name in self._connections:
            raise BagError(f"name: topic {name!r} was already added (as {self._connections[name].msgtype})")
        mt = normalize_msgtype(msgtype)
        if mt not in self.typestore.fielddefs:
            raise BagError(f"msgtype: expected a type known to the typestore, got {mt!r} for {name}")
        self._connections[name] = self._writer.add_connection(
            name, mt, typestore=self.typestore, offered_qos_profiles=list(qos)
        )
        self._counts[name] = 0

    def write(self, topic: str, t_ns: int, data: bytes | bytearray | memoryview) -> None:
        """Append one message.

        Args:
            topic: a topic added with ``add_topic``.
            t_ns: receive time (ns; sim time when the recorder runs on sim time), >= 0.
            data: the serialized message (CDR with its 4-byte encapsulation header).
        """
        self._check_open()
        conn = self._connections.get(topic)
        if conn is None:
            raise BagError(f"topic: expected one of the added topics, got {topic!r}")
        if t_ns < 0:
            raise BagError(f"t_ns: expected a time >= 0 ns, got {t_ns}")
        self._writer.write(conn, int(t_ns), bytes(data))
        self._counts[topic] += 1

    def close(self) -> None:
        """Finish the ``.mcap`` file and write ``metadata.yaml``; idempotent."""
        if self._closed:
            return
        self._closed = True
        self._writer.close()

    def abort(self) -> None:
        """Stop without finishing (the bag stays incomplete); idempotent."""
        if not self._closed:
            self._closed = True
            self._writer.abort()

    def _check_open(self) -> None:
        if self._closed:
            raise BagError(f"bag {self.path}: expected an open bag, it is closed")

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        # close even after an error: everything written so far stays readable
        self.close()


def _set_chunk_compression(writer: Writer, compression: str) -> None:
    """Make an opened rosbags MCAP writer compress its chunks with ``compression``.

    rosbags (0.11) compresses MCAP chunks only with zstd; its MCAP storage holds the chunk
    compressor and the name written into each chunk record as two attributes, which lz4 (the
    MCAP spec's other chunk compression: LZ4 frame format, as rosbags' reader expects) replaces.

    Raises:
        BagError: the installed rosbags' MCAP writer does not have the expected attributes.
    """
    storage = writer.storage
    want = "" if compression == "none" else "zstd"
    if getattr(storage, "compression", None) != want or not callable(getattr(storage, "compressor", None)):
        writer.abort()
        raise BagError(
            f"compression: expected rosbags' MCAP writer to compress chunks with {want or 'nothing'!r} through "
            f"its 'compression' / 'compressor' attributes (rosbags 0.11), got {type(storage).__name__} "
            f"with compression {getattr(storage, 'compression', None)!r}"
        )
    if compression == "lz4":
        import lz4.frame  # type: ignore[import-untyped]  # rosbags' own dependency (its MCAP reader)

        storage.compression = "lz4"  # type: ignore[union-attr]
        storage.compressor = lz4.frame.compress  # type: ignore[union-attr]


def _names_in(tree: Any) -> Iterator[str]:
    """Type names a rosbags field-type tree refers to."""
    if isinstance(tree, str):
        if "/" in tree:
            yield tree
    elif isinstance(tree, tuple | list):
        for item in tree:
            yield from _names_in(item)


def _ensure_type(store: Typestore, msgtype: str, seen: set[str]) -> bool:
    if msgtype in store.fielddefs:
        return True
    pkg, kind, name = msgtype.split("/")
    if kind != "msg" or msgtype in seen:
        return False
    seen.add(msgtype)
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

    try:
        f = Path(get_package_share_directory(pkg)) / "msg" / f"{name}.msg"
    except PackageNotFoundError:
        return False
    if not f.is_file():
        return False
    try:
        types = get_types_from_msg(f.read_text(), msgtype)
        deps = {n for _, fields in types.values() for _, t in fields for n in _names_in(t)} - set(types)
        if not all(_ensure_type(store, d, seen) for d in sorted(deps)):
            return False
        store.register(types)
    except Exception:  # any parse / registration problem: the type stays unknown
        return False
    return msgtype in store.fielddefs


def _store_for(conn: Connection, base: Typestore, cache: dict[str, Typestore]) -> Typestore:
    """``base`` if it decodes ``conn``'s type as recorded, else a store of the bag's own definition."""
    mt = conn.msgtype
    if mt in base.fielddefs and (not conn.digest or base.hash_rihs01(mt) == conn.digest):
        return base
    key = f"{mt}|{conn.digest}"
    if key not in cache:
        if not conn.msgdef.data:
            raise BagError(f"bag connection {conn.topic}: type {mt} is unknown and the bag has no definition")
        store = get_typestore(Stores.ROS2_JAZZY)
        stored = get_types_from_msg(conn.msgdef.data, mt)
        # the bag's definitions win over the base store's for the types it describes
        store.fielddefs = {k: v for k, v in store.fielddefs.items() if k not in stored}
        store.register(stored)
        cache[key] = store
    return cache[key]


def deserialize(store: Typestore, raw: bytes | memoryview, msgtype: str) -> Any:
    """CDR bytes (with the 4-byte encapsulation header) -> a rosbags message.

    Like ``Typestore.deserialize_cdr`` but accepting up to 7 trailing padding bytes: rclpy /
    Fast DDS size some messages by their *estimated* serialized size (an empty ``float64[]``
    still counts its 8-byte alignment), which rosbags' exact size check rejects.

    Raises:
        BagError: not CDR, or bytes left over beyond padding.
    """
    data = bytes(raw)
    if len(data) < 4 or data[0] != 0 or data[1] not in (0, 1):
        raise BagError(f"{msgtype}: expected CDR data with an encapsulation header, got {data[:4].hex()}")
    msgdef = store.get_msgdef(msgtype)
    func = msgdef.deserialize_cdr_le if data[1] else msgdef.deserialize_cdr_be
    try:
        msg, pos = func(data[4:], 0, msgdef.cls, store)
    except (struct.error, UnicodeDecodeError, ValueError) as exc:
        raise BagError(f"{msgtype}: could not deserialize {len(data)} bytes: {exc}") from exc
    if len(data) - 4 - pos >= 8:
        raise BagError(f"{msgtype}: expected at most 7 padding bytes after the message, got {len(data) - 4 - pos}")
    return msg


def read_bag(
    path: str | Path, topics: Iterable[str] | None = None, *, typestore: Typestore | None = None
) -> Iterator[tuple[str, int, Any]]:
    """Messages of a rosbag2 bag in time order.

    Args:
        path: bag directory (with ``metadata.yaml``).
        topics: only these topics (default: all).
        typestore: default ``make_typestore()``.

    Yields:
        ``(topic, t_ns, message)``; ``t_ns`` is the time the message was recorded with.
    """
    p = Path(path)
    if not (p / "metadata.yaml").is_file():
        raise BagError(f"path: expected a rosbag2 directory with metadata.yaml, got {p}")
    base = typestore if typestore is not None else make_typestore()
    wanted = None if topics is None else set(topics)
    cache: dict[str, Typestore] = {}
    with Reader(p) as reader:
        conns = [c for c in reader.connections if wanted is None or c.topic in wanted]
        if not conns:
            return  # (rosbags reads every connection when given none)
        stores = {c.id: _store_for(c, base, cache) for c in conns}
        for conn, t_ns, raw in reader.messages(connections=conns):
            yield conn.topic, int(t_ns), deserialize(stores[conn.id], raw, conn.msgtype)


def topic_counts(path: str | Path) -> dict[str, tuple[str, int]]:
    """``{topic: (msgtype, message count)}`` from a bag's metadata."""
    with Reader(Path(path)) as reader:
        out: dict[str, tuple[str, int]] = {}
        for c in reader.connections:
            mt, n = out.get(c.topic, (c.msgtype, 0))
            out[c.topic] = (mt, n + c.msgcount)
        return out


def bag_size_bytes(path: str | Path) -> int:
    """Bytes a bag takes on disk: the files of its directory (``.mcap`` + ``metadata.yaml``).

    Args:
        path: bag directory, or a single file (its size).

    Raises:
        BagError: ``path`` does not exist.
    """
    p = Path(path)
    if p.is_file():
        return p.stat().st_size
    if not p.is_dir():
        raise BagError(f"path: expected a bag directory or file, {p} does not exist")
    return sum(f.stat().st_size for f in p.rglob("*") if f.is_file())


@dataclass(frozen=True)
class BagStats:
    """Size and extent of one bag (``bag_stats``).

    Attributes:
        size_bytes: the bag directory's files (``bag_size_bytes``).
        message_count: messages in the bag.
        duration_s: the time the size is spread over (s): given to ``bag_stats``, else the span
            of the bag's message times (sim time for a sim-time recording).
        compression: the chunk compression (``"zstd"``, ``"lz4"``, ``"none"``; ``"mixed"`` if
            chunks differ; ``"none"`` for a bag without chunks).
        chunk_bytes: the chunks' stored (compressed) bytes.
        chunk_raw_bytes: the chunks' uncompressed bytes (records of messages, schemas, channels).
    """

    size_bytes: int
    message_count: int
    duration_s: float
    compression: str
    chunk_bytes: int
    chunk_raw_bytes: int

    @property
    def size_mb(self) -> float:
        """``size_bytes`` in MB (10**6 bytes)."""
        return self.size_bytes / 1e6

    @property
    def mb_per_minute(self) -> float | None:
        """MB (10**6 bytes) per minute of ``duration_s``; ``None`` for a zero duration."""
        return self.size_mb / (self.duration_s / 60.0) if self.duration_s > 0 else None

    @property
    def bytes_per_message(self) -> float | None:
        """``size_bytes`` per message; ``None`` for an empty bag."""
        return self.size_bytes / self.message_count if self.message_count else None

    @property
    def compression_ratio(self) -> float | None:
        """Uncompressed over stored chunk bytes; ``None`` without chunks."""
        return self.chunk_raw_bytes / self.chunk_bytes if self.chunk_bytes else None

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready (``None`` where undefined), e.g. for a run's ``run.json``/``metrics.json``."""

        def r(v: float | None, n: int) -> float | None:
            return None if v is None else round(v, n)

        return {"size_bytes": self.size_bytes, "size_mb": round(self.size_mb, 3),
                "message_count": self.message_count, "duration_s": round(self.duration_s, 3),
                "mb_per_minute": r(self.mb_per_minute, 3), "bytes_per_message": r(self.bytes_per_message, 1),
                "compression": self.compression, "compression_ratio": r(self.compression_ratio, 2)}


def bag_stats(path: str | Path, *, duration_s: float | None = None) -> BagStats:
    """Size, message count and chunk compression of a closed bag.

    Args:
        path: bag directory (with ``metadata.yaml``).
        duration_s: the run's length (s), e.g. a scenario's sim-time duration, for
            ``mb_per_minute``; default: the span of the bag's message times.

    Raises:
        BagError: not a bag directory, or ``duration_s`` negative / not finite.
    """
    p = Path(path)
    if not (p / "metadata.yaml").is_file():
        raise BagError(f"path: expected a rosbag2 directory with metadata.yaml, got {p}")
    if duration_s is not None and not (math.isfinite(duration_s) and duration_s >= 0):
        raise BagError(f"duration_s: expected a finite time >= 0 s, got {duration_s!r}")
    with Reader(p) as reader:
        count = int(reader.message_count)
        span_ns = int(reader.duration) - 1 if count else 0  # rosbags adds 1 ns to the span
        # the directory reader's storages are rosbags' MCAP readers, which hold the chunk indexes
        chunks = [c for st in getattr(reader.storage, "storages", []) for c in getattr(st, "chunks", [])]
    kinds = {c.compression or "none" for c in chunks}
    return BagStats(
        size_bytes=bag_size_bytes(p), message_count=count,
        duration_s=float(duration_s) if duration_s is not None else max(span_ns, 0) * 1e-9,
        compression=(kinds.pop() if len(kinds) == 1 else "mixed") if kinds else "none",
        chunk_bytes=sum(int(c.compressed_size) for c in chunks),
        chunk_raw_bytes=sum(int(c.uncompressed_size) for c in chunks),
    )


# --------------------------------------------------------------------------- run data


@dataclass
class RunData:
    """What ``core.metrics`` needs from one run's bag (times in s since ``t0_ns``).

    Attributes:
        truth: the true poses: ``/sim/ground_truth``, or, without it, the ``/epuck_<k>/camera_pose``
            topics (``camera_truth``); ``None`` if the bag has neither.
        goals: ``/swarm/goal`` (``None`` if none).
        estimates: every ``swarm_msgs/AgentEstimate`` topic with a 5-vector ``f_hat``.
        blocks: ``{name: BlockSeries}`` of every named block of those topics' estimates
            (``layout_names`` / ``layout_sizes`` / ``data``), whatever their ``f_hat``.
        radio_states: ``/radio/state`` (``None`` if none): the radio model in effect.
        radio: ``/radio/stats`` cumulative counters (``None`` if none).
        contacts: ``/sim/contacts`` cumulative contact count (``None`` if absent).
        t0_ns: the time origin (ns) subtracted from every bag time.
        end_s: time of the last message of the bag (s since ``t0_ns``).
        topics: ``{topic: (msgtype, count)}``.
        skipped_estimates: estimates left out of ``estimates`` because ``f_hat`` was neither 5
            values nor empty (an empty ``f_hat``: an agent without the formation task).
        skipped_blocks: estimate blocks left out of ``blocks``: every block of a message whose
            layout is inconsistent, and a block whose size differs from the first of its name.
        stamps: how messages were timed (``load_run``'s ``stamps``).
        truth_source: where ``truth`` came from: ``"ground_truth"`` (``/sim/ground_truth``),
            ``"camera_pose"`` (the ``/epuck_<k>/camera_pose`` topics) or ``"none"`` (no truth).
    """

    truth: GroundTruth | None
    goals: Goals | None
    estimates: Estimates | None
    radio: Counters | None
    contacts: Counters | None
    t0_ns: int
    end_s: float
    topics: dict[str, tuple[str, int]] = field(default_factory=dict)
    skipped_estimates: int = 0
    stamps: str = "header"
    truth_source: str = "ground_truth"
    blocks: dict[str, BlockSeries] = field(default_factory=dict)
    radio_states: RadioStates | None = None
    skipped_blocks: int = 0


RADIO_FIELDS = ("sent", "delivered", "dropped_loss", "dropped_range", "dropped_invalid")
SIM_TIME_LIMIT_NS = 10**15
"""Bag times below this (about 11.6 days) are taken as sim time, whose origin is 0."""
CLOCK_MISMATCH_NS = 3600 * 10**9
"""A topic whose header stamps are this far from its receive times is stamped on another clock."""
STAMPS = ("header", "receive")


def _header_ns(msg: Any) -> int | None:
    header = getattr(msg, "header", None)
    stamp = getattr(header, "stamp", None)
    if stamp is None:
        return None
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def _times_for(rows: list[tuple[int, int | None, Any]], sim_bag: bool, stamps: str) -> list[int]:
    """One topic's message times (ns): header stamps or receive times (see ``load_run``)."""
    recv = [r[0] for r in rows]
    if stamps == "receive" or any(r[1] is None for r in rows):
        return recv
    hdr = [int(r[1]) for r in rows if r[1] is not None]
    nonzero = [(h, t) for h, t in zip(hdr, recv, strict=True) if h != 0]
    if nonzero and float(np.median([abs(h - t) for h, t in nonzero])) > CLOCK_MISMATCH_NS:
        return recv  # stamped on another clock than the recorder's
    if sim_bag and (nonzero or len(rows) == 1):
        return hdr  # 0 is sim time 0: published before the clock started
    return [h if h != 0 else t for h, t in zip(hdr, recv, strict=True)]


def _yaw(q: Any) -> float:
    """Yaw (rad) of a ``geometry_msgs/Quaternion`` ``(x, y, z, w)``; its norm does not matter."""
    x, y, z, w = float(q.x), float(q.y), float(q.z), float(q.w)
    return math.atan2(2.0 * (w * z + x * y), w * w + x * x - y * y - z * z)


def camera_pose_topics(counts: Mapping[str, tuple[str, int]]) -> dict[str, int]:
    """``{topic: robot id}`` of the ``/epuck_<k>/camera_pose`` topics of type
    ``geometry_msgs/msg/PoseWithCovarianceStamped`` in ``counts`` (``topic_counts``'s)."""
    out: dict[str, int] = {}
    for topic, (mt, _) in counts.items():
        m = CAMERA_POSE_RE.match(topic)
        if m is not None and mt == TYPE_CAMERA_POSE:
            out[topic] = int(m.group(1))
    return out


def load_run(
    path: str | Path, *, t0_ns: int | None = None, stamps: str = "header", typestore: Typestore | None = None,
    camera_stale_s: float = CAMERA_STALE_S,
) -> RunData:
    """Read a run's bag into metric inputs.

    The true poses are ``/sim/ground_truth``'s. A bag without ground-truth messages (real
    e-pucks: no simulator) but with ``/epuck_<k>/camera_pose`` topics (the overhead camera's /
    external localizer's poses, ``geometry_msgs/PoseWithCovarianceStamped``) gets its truth
    from those (``camera_truth``; ``RunData.truth_source`` says which). Camera topics are not
    read when the bag has ground truth: ground truth wins.

    Args:
        path: bag directory.
        t0_ns: time origin (ns). Default: 0 if the bag's times are sim time (below
            ``SIM_TIME_LIMIT_NS``: the simulator's clock starts at 0, and the run's time-line
            is in those seconds), else the first message's time (wall clock).
        stamps: ``"header"``: a message with a ``std_msgs/Header`` is timed by its stamp (when
            its publisher made it; the recorder's receive time lags behind under load). On a
            sim-time bag a zero stamp is sim time 0 (published before the clock started) unless
            every stamp of the topic is zero and it has several messages (an unstamped topic:
            receive times); on a wall-clock bag a zero stamp means unset (receive time). A
            topic stamped on another clock (stamps more than an hour from its receive times)
            uses receive times.
            ``"receive"``: every message is timed by the recorder's receive time.
            Each camera-pose topic is timed by these rules on its own.
        typestore: default ``make_typestore()``.
        camera_stale_s: ``camera_truth``'s staleness limit (s, > 0).
    """
    if stamps not in STAMPS:
        raise BagError(f"stamps: expected one of {', '.join(STAMPS)}, got {stamps!r}")
    if not (math.isfinite(camera_stale_s) and camera_stale_s > 0):
        raise BagError(f"camera_stale_s: expected a finite time > 0 s, got {camera_stale_s!r}")
    store = typestore if typestore is not None else make_typestore()
    counts = topic_counts(path)
    est_topics = [t for t, (mt, _) in counts.items() if mt == TYPE_ESTIMATE]
    topics = [t for t in (TOPIC_GROUND_TRUTH, TOPIC_GOAL, TOPIC_RADIO_STATS, TOPIC_CONTACTS) if t in counts]
    if counts.get(TOPIC_RADIO_STATE, ("", 0))[0] == TYPE_RADIO_CONFIG:
        topics.append(TOPIC_RADIO_STATE)
    has_truth = counts.get(TOPIC_GROUND_TRUTH, ("", 0))[1] > 0
    cam_topics = {} if has_truth else camera_pose_topics(counts)

    per_topic: dict[str, list[tuple[int, int | None, Any]]] = {}
    skipped = skipped_blocks = 0
    first = last = None
    for topic, t, msg in read_bag(path, [*topics, *est_topics, *cam_topics], typestore=store):
        first = t if first is None else min(first, t)
        last = t if last is None else max(last, t)
        if topic == TOPIC_GROUND_TRUTH:
            item: Any = ([int(i) for i in msg.ids], [bool(a) for a in msg.active], [float(v) for v in msg.x],
                         [float(v) for v in msg.y], [float(v) for v in msg.theta])
        elif topic == TOPIC_GOAL:
            item = ([float(v) for v in msg.f_star], int(msg.goal_id))
        elif topic == TOPIC_RADIO_STATS:
            item = [int(getattr(msg, k)) for k in RADIO_FIELDS]
        elif topic == TOPIC_CONTACTS:
            item = int(msg.data)
        elif topic == TOPIC_RADIO_STATE:
            item = _radio_fields(msg)
        elif topic in cam_topics:
            pose = msg.pose.pose
            item = (float(pose.position.x), float(pose.position.y), _yaw(pose.orientation))
        else:  # an agent's estimate: its f_hat (if a formation estimate) and its named blocks
            n_f = len(msg.f_hat)
            if n_f not in (0, 5):
                skipped += 1
            blocks = _blocks(msg)
            if blocks is None:
                skipped_blocks += len(msg.layout_names)
            item = (int(msg.id), [float(v) for v in msg.f_hat] if n_f == 5 else None, blocks or [])
        per_topic.setdefault(topic, []).append((t, _header_ns(msg), item))
    if first is None or last is None:
        first = last = 0
    sim_bag = first < SIM_TIME_LIMIT_NS
    if t0_ns is None:
        t0_ns = 0 if sim_bag else int(first)

    def rows_of(*names: str) -> list[tuple[float, Any]]:
        out: list[tuple[float, Any]] = []
        for name in names:
            rows = per_topic.get(name, [])
            out += [((tn - t0_ns) * 1e-9, r[2]) for tn, r in zip(_times_for(rows, sim_bag, stamps), rows, strict=True)]
        out.sort(key=lambda r: r[0])  # stable: equal times keep the bag's order
        return out

    truth_rows = _one_per_instant(rows_of(TOPIC_GROUND_TRUTH))
    truth = _truth(truth_rows) if truth_rows else None
    source = "ground_truth" if truth is not None else "none"
    if truth is None and cam_topics:
        truth = camera_truth({rid: rows_of(topic) for topic, rid in cam_topics.items()}, stale_s=camera_stale_s)
        source = "camera_pose" if truth is not None else "none"
    goals = None
    good_goals = [g for g in rows_of(TOPIC_GOAL) if len(g[1][0]) == 5]
    if good_goals:
        goals = Goals(t=np.array([g[0] for g in good_goals]),
                      f_star=np.array([g[1][0] for g in good_goals], dtype=float),
                      goal_id=np.array([g[1][1] for g in good_goals], dtype=np.int64))
    estimates = None
    all_est = rows_of(*est_topics)
    est_rows = [r for r in all_est if r[1][1] is not None]
    if est_rows:
        estimates = Estimates(t=np.array([r[0] for r in est_rows]),
                              ids=np.array([r[1][0] for r in est_rows], dtype=np.int64),
                              f_hat=np.array([r[1][1] for r in est_rows], dtype=float))
    block_series, n_bad = _block_series(all_est)
    skipped_blocks += n_bad
    states = _radio_states(rows_of(TOPIC_RADIO_STATE))
    radio = None
    radio_rows = rows_of(TOPIC_RADIO_STATS)
    if radio_rows:
        vals = np.array([r[1] for r in radio_rows], dtype=float)
        radio = Counters(t=np.array([r[0] for r in radio_rows]),
                         values={k: vals[:, i] for i, k in enumerate(RADIO_FIELDS)})
    contacts = None
    contact_rows = rows_of(TOPIC_CONTACTS)
    if contact_rows:
        contacts = Counters(t=np.array([r[0] for r in contact_rows]),
                            values={"contacts": np.array([r[1] for r in contact_rows], dtype=float)})
    return RunData(truth=truth, goals=goals, estimates=estimates, radio=radio, contacts=contacts,
                   t0_ns=int(t0_ns), end_s=(last - t0_ns) * 1e-9, topics=counts, skipped_estimates=skipped,
                   stamps=stamps, truth_source=source, blocks=block_series, radio_states=states,
                   skipped_blocks=skipped_blocks)


def _blocks(msg: Any) -> list[tuple[str, list[float]]] | None:
    """The named blocks of an estimate (``RadioPacket`` packing); ``None`` if its layout is inconsistent."""
    names, sizes, data = list(msg.layout_names), [int(v) for v in msg.layout_sizes], msg.data
    if len(names) != len(sizes) or sum(sizes) != len(data):
        return None
    out: list[tuple[str, list[float]]] = []
    at = 0
    for name, size in zip(names, sizes, strict=True):
        out.append((str(name), [float(v) for v in data[at:at + size]]))
        at += size
    return out


def _block_series(rows: list[tuple[float, Any]]) -> tuple[dict[str, BlockSeries], int]:
    """Estimate rows ``(t, (id, f_hat, blocks))`` -> ``{name: BlockSeries}`` and the blocks left out
    (a size other than the first of that name's)."""
    cols: dict[str, tuple[list[float], list[int], list[list[float]]]] = {}
    bad = 0
    for t, (aid, _, blocks) in rows:
        for name, vals in blocks:
            ts, ids, vs = cols.setdefault(name, ([], [], []))
            if vs and len(vals) != len(vs[0]):
                bad += 1
                continue
            ts.append(t)
            ids.append(aid)
            vs.append(vals)
    out = {name: BlockSeries(t=np.array(ts), ids=np.array(ids, dtype=np.int64),
                             values=np.array(vs, dtype=float).reshape(len(vs), len(vs[0])))
           for name, (ts, ids, vs) in cols.items()}
    return out, bad


_RADIO_STATE_FIELDS = ("range_m", "loss_prob", "latency_s", "jitter_s")


def _radio_fields(msg: Any) -> tuple[float, ...]:
    return tuple(float(getattr(msg, k)) for k in _RADIO_STATE_FIELDS)


def _radio_states(rows: Sequence[tuple[float, Sequence[float]]]) -> RadioStates | None:
    """``/radio/state`` rows ``(t, (range_m, loss_prob, latency_s, jitter_s))`` -> ``RadioStates``.

    ``radio_node`` fills every field; should a state still hold a "keep" marker (NaN or < 0, as
    ``/radio/config`` may), the value of the state before it is taken (a marker in the first
    state leaves the message out), and a ``range_m`` of 0 is all-to-all (inf), as on
    ``/radio/config``.

    Raises:
        BagError: a state with values no radio model has (e.g. a loss probability above 1).
    """
    out: list[tuple[float, list[float]]] = []
    for t, vals in rows:
        prev = out[-1][1] if out else None
        cur: list[float] = []
        for i, v in enumerate(vals):
            keep = math.isnan(v) or v < 0.0
            cur.append((math.nan if prev is None else prev[i]) if keep else v)
        if cur[0] == 0.0:
            cur[0] = math.inf
        if any(math.isnan(v) for v in cur):
            continue
        out.append((t, cur))
    if not out:
        return None
    arr = np.array([v for _, v in out], dtype=float)
    try:
        return RadioStates(t=np.array([t for t, _ in out]), range_m=arr[:, 0], loss_prob=arr[:, 1],
                           latency_s=arr[:, 2], jitter_s=arr[:, 3])
    except MetricsError as exc:
        raise BagError(f"{TOPIC_RADIO_STATE}: {exc}") from exc


def radio_states(
    path: str | Path, *, t0_ns: int = 0, stamps: str = "header", typestore: Typestore | None = None,
) -> RadioStates | None:
    """The radio model in effect over a run: its bag's ``/radio/state`` as a time series.

    Each state holds from its time until the next one's (``RadioStates.index_at``: before the
    first, the first). States are timed as ``load_run`` times messages (header stamps by
    default); ``load_run`` fills ``RunData.radio_states`` the same way on the run's time origin.

    Args:
        path: bag directory.
        t0_ns: time origin (ns) subtracted from every time (default 0: sim seconds on a
            sim-time bag, Unix seconds on a wall-clock one; pass ``RunData.t0_ns`` to line up
            with ``load_run``).
        stamps: ``"header"`` or ``"receive"`` (see ``load_run``).
        typestore: default ``make_typestore()``.

    Returns:
        ``None`` if the bag has no ``/radio/state`` messages.
    """
    if stamps not in STAMPS:
        raise BagError(f"stamps: expected one of {', '.join(STAMPS)}, got {stamps!r}")
    store = typestore if typestore is not None else make_typestore()
    rows = [(t, _header_ns(msg), _radio_fields(msg)) for _, t, msg in read_bag(path, [TOPIC_RADIO_STATE],
                                                                               typestore=store)]
    if not rows:
        return None
    sim_bag = min(r[0] for r in rows) < SIM_TIME_LIMIT_NS
    timed = [((tn - t0_ns) * 1e-9, r[2]) for tn, r in zip(_times_for(rows, sim_bag, stamps), rows, strict=True)]
    timed.sort(key=lambda r: r[0])
    return _radio_states(timed)


def camera_truth(
    poses: Mapping[int, Sequence[tuple[float, tuple[float, float, float]]]], *, stale_s: float = CAMERA_STALE_S
) -> GroundTruth | None:
    """True poses from per-robot camera poses, on one time grid (``load_run`` without ground truth).

    The grid is every time at which any robot's pose arrives (the union of the robots' pose
    times, each distinct time once; a localizer that stamps all robots of one camera frame
    alike, as the simulated one does, gives one sample per frame). In the sample at time ``t``
    each robot's pose is its latest pose at or before ``t`` (sample and hold; of several at
    the same time the last given):

    * a robot with no pose at or before ``t`` is absent (NaN pose, inactive);
    * a robot whose latest pose is more than ``stale_s`` older than ``t`` keeps that pose but
      is inactive (it stopped being seen: switched off, off the arena or lost by the camera),
      like a switched-off robot in ground truth; a new pose makes it active again;
    * otherwise it is active.

    Staleness is only judged at grid times, so while every robot is silent there are no
    samples. Poses with a non-finite coordinate are ignored (as if not received).

    Args:
        poses: ``{robot id: [(t, (x, y, yaw)), ...]}``, times in s.
        stale_s: the staleness limit (s).

    Returns:
        ``None`` if there is no pose at all.
    """
    series: dict[int, tuple[npt.NDArray[np.float64], list[tuple[float, float, float]]]] = {}
    for rid in sorted(poses):
        good = [(float(t), p) for t, p in poses[rid] if all(math.isfinite(v) for v in (t, *p))]
        good.sort(key=lambda r: r[0])  # stable: equal times keep their order
        if good:
            series[rid] = (np.array([t for t, _ in good]), [p for _, p in good])
    if not series:
        return None
    grid = np.unique(np.concatenate([ts for ts, _ in series.values()]))
    latest = {rid: np.searchsorted(ts, grid, side="right") - 1 for rid, (ts, _) in series.items()}
    rows: list[tuple[float, Any]] = []
    for k, t in enumerate(grid.tolist()):
        ids: list[int] = []
        act: list[bool] = []
        xs: list[float] = []
        ys: list[float] = []
        ths: list[float] = []
        for rid, (ts, ps) in series.items():
            j = int(latest[rid][k])
            if j < 0:
                continue
            ids.append(rid)
            act.append(bool(t - float(ts[j]) <= stale_s))
            xs.append(ps[j][0])
            ys.append(ps[j][1])
            ths.append(ps[j][2])
        rows.append((t, (ids, act, xs, ys, ths)))
    return _truth(rows)


def _one_per_instant(rows: list[tuple[float, Any]]) -> list[tuple[float, Any]]:
    """Time-sorted rows with a repeated instant's later copies left out: the simulator says an
    instant's state again while paused at t = 0 and while its lock step waits for a sensor."""
    return [r for k, r in enumerate(rows) if k == 0 or r[0] != rows[k - 1][0]]


def _truth(rows: list[tuple[float, Any]]) -> GroundTruth:
    """Ground-truth rows ``(t, (ids, active, x, y, theta))`` -> ``K x R`` arrays over the union of ids."""
    ids = sorted({i for _, r in rows for i in r[0]})
    col = {i: k for k, i in enumerate(ids)}
    K, R = len(rows), len(ids)
    x = np.full((K, R), math.nan)
    y = np.full((K, R), math.nan)
    th = np.full((K, R), math.nan)
    active = np.zeros((K, R), dtype=bool)
    for k, (_, (rid, act, rx, ry, rth)) in enumerate(rows):
        n = len(rid)
        if not (len(act) == len(rx) == len(ry) == len(rth) == n):
            raise BagError(
                f"{TOPIC_GROUND_TRUTH}: expected ids, active, x, y, theta of equal length, got "
                f"{n}, {len(act)}, {len(rx)}, {len(ry)}, {len(rth)} in message {k}"
            )
        cols = [col[i] for i in rid]
        x[k, cols], y[k, cols], th[k, cols] = rx, ry, rth
        active[k, cols] = act
    return GroundTruth(t=np.array([r[0] for r in rows]), ids=np.array(ids, dtype=np.int64),
                       x=x, y=y, theta=th, active=active)


# --------------------------------------------------------------------------- targets and their readings


@dataclass(frozen=True)
class TargetSeries:
    """The targets' true positions over a run (``/sim/targets``): ``K`` samples of ``M`` targets.

    Attributes:
        t: ``(K,)`` sample times (s since ``t0_ns``), non-decreasing.
        ids: the target ids (the union over the samples, sorted).
        xy: ``(K, M, 2)`` positions (m), NaN where a sample lacks the target or marks it inactive.

    The fields are those of ``core.localization_metrics.TargetTruth`` (``truth()`` makes one).
    """

    t: npt.NDArray[np.float64]
    ids: tuple[int, ...]
    xy: npt.NDArray[np.float64]

    def truth(self) -> TargetTruth:
        """The same samples as the localization metrics take them."""
        return TargetTruth(t=self.t, ids=self.ids, xy=self.xy)

    def track(self, target: int) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """``(t (k,), xy (k, 2))`` of one target: the samples that have it."""
        if target not in self.ids:
            raise BagError(f"target {target}: not in the bag's targets {list(self.ids)}")
        xy = self.xy[:, self.ids.index(target)]
        ok = np.all(np.isfinite(xy), axis=1)
        return self.t[ok], xy[ok]


@dataclass(frozen=True)
class RobotReadings:
    """One robot's target-sensor readings (``/epuck_<k>/target_measurements``), one row per reading.

    Attributes:
        robot: the robot id (from the topic name).
        kind: its sensor's kind (``range_bearing`` | ``range_only``; of its first message).
        t: ``(R,)`` each reading's time (its message's; s since ``t0_ns``).
        target_ids: ``(R,)`` the target read.
        ranges: ``(R,)`` range (m); bearings: ``(R,)`` body-frame bearing (rad; NaN for range-only).
        message_t: ``(K,)`` the time of every message, those without readings (no target in range) too.
    """

    robot: int
    kind: str
    t: npt.NDArray[np.float64]
    target_ids: npt.NDArray[np.int64]
    ranges: npt.NDArray[np.float64]
    bearings: npt.NDArray[np.float64]
    message_t: npt.NDArray[np.float64]


def _timed(rows: list[tuple[int, int | None, Any]], t0_ns: int, stamps: str) -> list[tuple[float, Any]]:
    """``(t_ns, header ns, item)`` rows of one topic -> ``(t (s), item)`` sorted by time (``load_run``'s rules)."""
    if not rows:
        return []
    sim_bag = min(r[0] for r in rows) < SIM_TIME_LIMIT_NS
    out = [((tn - t0_ns) * 1e-9, r[2]) for tn, r in zip(_times_for(rows, sim_bag, stamps), rows, strict=True)]
    out.sort(key=lambda r: r[0])
    return out


def targets(
    path: str | Path, *, t0_ns: int = 0, stamps: str = "header", typestore: Typestore | None = None,
) -> TargetSeries | None:
    """The targets' true positions over a run: the bag's ``/sim/targets``.

    Messages are timed as ``load_run`` times them (header stamps by default: the simulator's sim
    time); pass ``RunData.t0_ns`` as ``t0_ns`` to line up with ``load_run``.

    Returns:
        ``None`` if the bag has no ``/sim/targets`` messages.

    Raises:
        BagError: ``stamps`` unknown, or a message whose arrays differ in length.
    """
    if stamps not in STAMPS:
        raise BagError(f"stamps: expected one of {', '.join(STAMPS)}, got {stamps!r}")
    store = typestore if typestore is not None else make_typestore()
    rows: list[tuple[int, int | None, Any]] = []
    for k, (_, t, msg) in enumerate(read_bag(path, [TOPIC_TARGETS], typestore=store)):
        ids, act, x, y = list(msg.ids), list(msg.active), list(msg.x), list(msg.y)
        if not len(ids) == len(act) == len(x) == len(y):
            raise BagError(f"{TOPIC_TARGETS}: expected ids, active, x and y of equal length, got {len(ids)}, "
                           f"{len(act)}, {len(x)}, {len(y)} in message {k}")
        rows.append((t, _header_ns(msg), ([int(i) for i in ids], [bool(a) for a in act],
                                          [float(v) for v in x], [float(v) for v in y])))
    timed = _one_per_instant(_timed(rows, t0_ns, stamps))
    if not timed:
        return None
    all_ids = tuple(sorted({i for _, r in timed for i in r[0]}))
    col = {i: c for c, i in enumerate(all_ids)}
    xy = np.full((len(timed), len(all_ids), 2), math.nan)
    for k, (_, (ids, act, x, y)) in enumerate(timed):
        for i, a, xv, yv in zip(ids, act, x, y, strict=True):
            if a:
                xy[k, col[i]] = (xv, yv)
    return TargetSeries(t=np.array([t for t, _ in timed]), ids=all_ids, xy=xy)


def target_measurements(
    path: str | Path, *, t0_ns: int = 0, stamps: str = "header", typestore: Typestore | None = None,
) -> dict[int, RobotReadings]:
    """Every robot's target-sensor readings: the bag's ``/epuck_<k>/target_measurements`` topics
    (type ``swarm_msgs/msg/TargetMeasurements``), ``{robot id: RobotReadings}`` (robots without a
    message are absent). Timed as ``targets`` times its messages.

    Raises:
        BagError: ``stamps`` unknown, or a message whose arrays differ in length.
    """
    if stamps not in STAMPS:
        raise BagError(f"stamps: expected one of {', '.join(STAMPS)}, got {stamps!r}")
    store = typestore if typestore is not None else make_typestore()
    topics: dict[str, int] = {}
    for topic, (mt, _) in topic_counts(path).items():
        m = TARGET_MEASUREMENTS_RE.match(topic)
        if m is not None and mt == TYPE_TARGET_MEASUREMENTS:
            topics[topic] = int(m.group(1))
    per: dict[str, list[tuple[int, int | None, Any]]] = {}
    for topic, t, msg in read_bag(path, list(topics), typestore=store):
        ids, rng, brg = list(msg.target_ids), list(msg.ranges), list(msg.bearings)
        if not len(ids) == len(rng) == len(brg):
            raise BagError(f"{topic}: expected target_ids, ranges and bearings of equal length, got {len(ids)}, "
                           f"{len(rng)}, {len(brg)} at {t} ns")
        per.setdefault(topic, []).append((t, _header_ns(msg), (str(msg.kind), [int(i) for i in ids],
                                                               [float(v) for v in rng], [float(v) for v in brg])))
    out: dict[int, RobotReadings] = {}
    for topic, rows in per.items():
        timed = _timed(rows, t0_ns, stamps)
        out[topics[topic]] = RobotReadings(
            robot=topics[topic], kind=timed[0][1][0],
            t=np.array([tm for tm, r in timed for _ in r[1]], dtype=np.float64),
            target_ids=np.array([i for _, r in timed for i in r[1]], dtype=np.int64),
            ranges=np.array([v for _, r in timed for v in r[2]], dtype=np.float64),
            bearings=np.array([v for _, r in timed for v in r[3]], dtype=np.float64),
            message_t=np.array([tm for tm, _ in timed], dtype=np.float64))
    return dict(sorted(out.items()))
