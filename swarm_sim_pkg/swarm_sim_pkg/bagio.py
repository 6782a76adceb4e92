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
the bag. What a run's bag means to the metrics (true poses, estimates, radio, targets) is
``swarm_sim_pkg.rundata``.
"""

from __future__ import annotations

import math
import re
import struct
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any

from rosbags.interfaces import Connection, Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import CompressionFormat, CompressionMode, Reader, StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

__all__ = [
    "BAG_VERSION",
    "COMPRESSIONS",
    "DEFAULT_COMPRESSION",
    "BagError",
    "BagStats",
    "BagWriter",
    "bag_size_bytes",
    "bag_stats",
    "deserialize",
    "make_qos",
    "make_typestore",
    "normalize_msgtype",
    "read_bag",
    "swarm_msgs_dir",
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
