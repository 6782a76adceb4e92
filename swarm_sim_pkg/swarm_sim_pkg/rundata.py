"""A run's bag as the arrays the metrics take (ROS-free; the bag read with ``bagio``).

``load_run`` turns a run's bag into the arrays ``core.metrics`` takes; its true poses are
``/sim/ground_truth``'s, or, in a bag without them (real e-pucks: no simulator), the overhead
camera's ``/epuck_<k>/camera_pose`` (``camera_truth``). It also carries the radio model in effect
over the run (``/radio/state``, ``RadioStates``; ``radio_states`` reads only that) and every named
block of the agents' estimates (``BlockSeries``, e.g. ``lambda2``). ``targets`` reads the targets'
true positions (``/sim/targets``, ``TargetSeries``) and ``target_measurements`` every robot's
sensor readings (``/epuck_<k>/target_measurements``, ``RobotReadings``).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from rosbags.typesys.store import Typestore

from swarm_sim_pkg.bagio import BagError, make_typestore, read_bag, topic_counts
from swarm_sim_pkg.core.connectivity_metrics import BlockSeries, RadioStates
from swarm_sim_pkg.core.localization_metrics import TargetTruth
from swarm_sim_pkg.core.metrics import Counters, Estimates, Goals, GroundTruth, MetricsError

FloatArray = npt.NDArray[np.float64]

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


def _check_stamps(stamps: str) -> None:
    if stamps not in STAMPS:
        raise BagError(f"stamps: expected one of {', '.join(STAMPS)}, got {stamps!r}")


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
    _check_stamps(stamps)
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
    _check_stamps(stamps)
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
    _check_stamps(stamps)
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
    _check_stamps(stamps)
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
