"""The recorder: every topic of a run into one rosbag2 bag (MCAP), like ``ros2 bag record -a``.

Every ``discovery_period`` (0.5 s, steady clock) the node lists the graph's topics
(``get_topic_names_and_types``) and subscribes, with ``raw=True`` (the CDR bytes go to the bag
untouched), to each new one that has a publisher, whose name matches ``include`` and not
``exclude`` (Python regular expressions, ``re.search``; default: everything except
``/rosout`` and ``/parameter_events``), that is not lock-step bookkeeping (unless
``record_lockstep:=true``), and whose type it can describe (ROS 2 Jazzy's standard types,
``swarm_msgs``, or any installed package's ``.msg``).

Lock-step bookkeeping is what the simulator's lock step waits for, not the experiment: each
agent's ``/epuck_<k>/tick`` (std_msgs/Header, one per control cycle: a seventh of a run's
messages) and ``/sim/lockstep`` (and topics under it). ``LOCKSTEP_TOPICS`` matches them: any
topic whose last name is ``tick``, and ``/sim/lockstep[/...]``. ``/clock`` is not bookkeeping:
it is the run's sim time, which ``ros2 bag play`` republishes, and is recorded.

The bag's MCAP chunks are compressed (``compression``: ``zstd``, the default, ``lz4`` or
``none``; see ``bagio`` and docs/bags.md): zstd makes a run's bag about 5 times smaller for
about 1 us of CPU per message, against the 40-100 us the rest of recording a message costs.

The subscription's QoS follows the publishers (``get_publishers_info_by_topic``), as rosbag2
does: reliable only if every publisher is reliable (a reliable subscription never matches a
best-effort publisher), transient local only if every publisher is (a transient-local
subscription never matches a volatile publisher; so a latched ``/swarm/goal`` published
before the recorder started is still recorded), keep-last 100. When a later publisher needs
a weaker QoS, the subscription is made again with it. The publishers' offered profiles go to
the bag's metadata, so ``ros2 bag play`` republishes with them.

Each message is stamped with its receive time on the node clock (sim time with
``use_sim_time:=true``). Messages published before the recorder has discovered a topic (up
to one discovery period) are not recorded, as with ``ros2 bag record``.

SIGINT and SIGTERM stop spinning; messages already queued are still taken until none came
for 0.2 s (at most ``drain_time``, 1 s; a second signal cuts this short); then the bag is
closed (``metadata.yaml`` written, the ``.mcap`` summary finished) and the number of messages
per topic is logged. The first message on each topic is logged at debug level
(``--log-level recorder:=debug``), to see when a topic's recording really began.

The node spins on rclpy's EventsExecutor by default (``executor:=single`` for the
SingleThreadedExecutor): on a loaded machine the recorder's CPU per message decides how far
its receive times lag behind the publishers (measured here: about 40 us per message against
110 us; 95-105 us with the machine's two cores loaded by other runs, docs/bags.md).

The scene (``scene_robot_ids`` set; the runner sets it in every simulated run): the recorder
also feeds the messages it records of the ground truth, the targets, the goal and those robots'
estimates and radio copies to a ``scene_node.Scene`` and publishes what it makes
(``/swarm/markers``, ``/swarm/formation_error``, ``/swarm/lambda2``), which it then records
like any topic. It has every one of those messages anyway, so the scene costs their parsing and
its drawing, not a second delivery of each (scene_node's docstring has the numbers).

Parameters (all read-only): ``output`` (bag directory, must not exist), ``include``,
``exclude``, ``record_lockstep`` (bool, default false), ``compression`` (``zstd`` | ``lz4`` |
``none``), ``discovery_period`` (s), ``drain_time`` (s), ``executor``, ``depth``
(subscription queue), ``scene_robot_ids`` and ``scene_ref_offset``, ``scene_robot_radius``,
``scene_rate_hz``, ``scene_link_window``, ``scene_frame_id`` (as scene_node's).
"""

from __future__ import annotations

import importlib
import re
import signal
import sys
import threading
import time
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSDurabilityPolicy, QoSHistoryPolicy, QoSProfile, QoSReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from swarm_common.node_util import EXECUTORS, make_executor
from swarm_sim_pkg.bagio import COMPRESSIONS, DEFAULT_COMPRESSION, BagError, BagWriter, make_qos
from swarm_sim_pkg.scene_node import Scene, ScenePublishers, declare_scene_params, scene_from, scene_topics

__all__ = ["DEFAULT_EXCLUDE", "LOCKSTEP_TOPICS", "RecorderNode", "is_lockstep_topic", "main", "message_class",
           "policy_profile", "regex_param", "subscription_policy", "topic_wanted"]

DEFAULT_EXCLUDE = r"^/rosout$|/parameter_events$|^/camera/image_raw$|^/localizer/annotated$"
LOCKSTEP_TOPICS = r"/tick$|^/sim/lockstep(?:/|$)"
"""Lock-step bookkeeping (re.search): every ``.../tick`` (the agents' ``/epuck_<k>/tick``) and
``/sim/lockstep`` with the topics under it."""
_LOCKSTEP_RE = re.compile(LOCKSTEP_TOPICS)
DRAIN_QUIET = 0.2
"""Draining ends when no message came for this long (s, wall)."""


@dataclass(frozen=True)
class Policy:
    """What the recorder's subscription to one topic asks for."""

    reliable: bool
    transient_local: bool

    def weaker_than(self, other: Policy) -> bool:
        """Whether this policy asks for less than ``other`` in some respect."""
        return (other.reliable and not self.reliable) or (other.transient_local and not self.transient_local)

    def meet(self, other: Policy) -> Policy:
        return Policy(self.reliable and other.reliable, self.transient_local and other.transient_local)


def subscription_policy(reliabilities: Iterable[int], durabilities: Iterable[int]) -> Policy:
    """The subscription QoS that matches every publisher (rmw enum values of their offers).

    Reliable only if every publisher offers reliable; transient local only if every publisher
    offers transient local (a subscription asking for more than a publisher offers does not
    match it). No publishers: reliable, volatile.
    """
    rel = [int(r) for r in reliabilities]
    dur = [int(d) for d in durabilities]
    return Policy(
        reliable=all(r == QoSReliabilityPolicy.RELIABLE.value for r in rel),
        transient_local=bool(dur) and all(d == QoSDurabilityPolicy.TRANSIENT_LOCAL.value for d in dur),
    )


def policy_profile(policy: Policy, depth: int) -> QoSProfile:
    """The keep-last ``depth`` subscription profile of ``policy``."""
    return QoSProfile(
        history=QoSHistoryPolicy.KEEP_LAST, depth=depth,
        reliability=QoSReliabilityPolicy.RELIABLE if policy.reliable else QoSReliabilityPolicy.BEST_EFFORT,
        durability=QoSDurabilityPolicy.TRANSIENT_LOCAL if policy.transient_local else QoSDurabilityPolicy.VOLATILE,
    )


def topic_wanted(name: str, include: re.Pattern[str] | None, exclude: re.Pattern[str] | None) -> bool:
    """``include`` (if any) matches somewhere in ``name`` and ``exclude`` (if any) does not."""
    if include is not None and include.search(name) is None:
        return False
    return exclude is None or exclude.search(name) is None


def is_lockstep_topic(name: str) -> bool:
    """Whether ``name`` is lock-step bookkeeping (``LOCKSTEP_TOPICS``), left out unless asked for."""
    return _LOCKSTEP_RE.search(name) is not None


def message_class(msgtype: str) -> Any:
    pkg, kind, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def _ns(duration: Any) -> int:
    return int(getattr(duration, "nanoseconds", 0))


def regex_param(name: str, pattern: str) -> re.Pattern[str] | None:
    if not pattern:
        return None
    try:
        return re.compile(pattern)
    except re.error as exc:
        raise ValueError(f"parameter {name}: expected a Python regular expression, got {pattern!r}: {exc}") from exc


class RecorderNode(Node):
    """Subscribes to every (wanted) topic and writes the raw messages to a bag."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("recorder", **kwargs)
        d = self.declare_parameter
        d("output", "", ParameterDescriptor(description="bag directory to create (must not exist)",
                                            read_only=True))
        d("include", "", ParameterDescriptor(
            description="record only topics this regex matches (re.search; empty: all)", read_only=True))
        d("exclude", DEFAULT_EXCLUDE, ParameterDescriptor(
            description="never record topics this regex matches (re.search; empty: none)", read_only=True))
        d("record_lockstep", False, ParameterDescriptor(
            description="also record lock-step bookkeeping (.../tick, /sim/lockstep), left out by default",
            read_only=True))
        d("compression", DEFAULT_COMPRESSION, ParameterDescriptor(
            description=f"MCAP chunk compression: {' | '.join(COMPRESSIONS)}", read_only=True))
        d("discovery_period", 0.5, ParameterDescriptor(
            description="how often new topics are looked for (s)", read_only=True,
            floating_point_range=[FloatingPointRange(from_value=0.01, to_value=60.0)]))
        d("drain_time", 1.0, ParameterDescriptor(
            description="after a stop signal, keep taking queued messages for at most this long (s, wall)",
            read_only=True, floating_point_range=[FloatingPointRange(from_value=0.0, to_value=60.0)]))
        d("executor", "events", ParameterDescriptor(
            description="events (rclpy's EventsExecutor: about a third of the CPU per message) | single "
                        "(SingleThreadedExecutor)", read_only=True))
        d("depth", 100, ParameterDescriptor(
            description="subscription queue depth (keep last)", read_only=True,
            integer_range=[IntegerRange(from_value=1, to_value=100000, step=1)]))
        d("scene_robot_ids", Parameter.Type.INTEGER_ARRAY, ParameterDescriptor(
            description="publish the scene (/swarm/markers, scene_node.Scene) of these robots from the messages "
                        "recorded; unset: no scene", read_only=True))
        scene_values = declare_scene_params(self, "scene_")
        g = self.get_parameter
        output = str(g("output").value)
        if not output:
            raise ValueError("parameter output: expected a bag directory path, got an empty string")
        self.include = regex_param("include", str(g("include").value))
        self.exclude = regex_param("exclude", str(g("exclude").value))
        self.record_lockstep = bool(g("record_lockstep").value)
        compression = str(g("compression").value)
        if compression not in COMPRESSIONS:
            raise ValueError(f"parameter compression: expected one of {', '.join(COMPRESSIONS)}, got {compression!r}")
        self.depth = int(g("depth").value)
        self.drain_time = float(g("drain_time").value)
        self.executor_kind = str(g("executor").value)
        if self.executor_kind not in EXECUTORS:
            raise ValueError(f"parameter executor: expected one of {', '.join(EXECUTORS)}, got {self.executor_kind!r}")
        self.last_message = time.monotonic()
        self.bag = BagWriter(output, compression=compression)
        scene_ids = [int(v) for v in (self.get_parameter_or("scene_robot_ids").value or [])]
        self.scene: Scene | None = None
        self.scene_topics: set[str] = set()
        if scene_ids:
            try:
                self.scene = scene_from(scene_values, scene_ids)
            except ValueError as exc:
                raise ValueError(f"parameter scene_{exc}") from None
            self.scene_topics = scene_topics(scene_ids)
            self.scene_out = ScenePublishers(self)
        self._subs: dict[str, tuple[Any, Policy]] = {}
        self._n_pubs: dict[str, int] = {}
        self._ignored: set[str] = set()
        self._closed = False
        self._heard: set[str] = set()  # topics whose first message has come
        # discovery is about the graph, not the experiment: a steady-clock timer, so it runs before
        # /clock starts and at the same wall rate whatever the sim speed (rule 6 is for sim work)
        self.create_timer(float(g("discovery_period").value), self.discover,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f"recording to {self.bag.path} ({compression}; lock-step topics "
                               f"{'recorded' if self.record_lockstep else 'left out'})")
        self.discover()

    # ------------------------------------------------------------------ discovery
    def discover(self) -> None:
        """Subscribe to new topics; re-subscribe where a new publisher needs a weaker QoS."""
        if self._closed:
            return
        for name, types in self.get_topic_names_and_types():
            if name in self._ignored or not topic_wanted(name, self.include, self.exclude):
                continue
            if not self.record_lockstep and is_lockstep_topic(name):
                continue
            n_pubs = self.count_publishers(name)
            if name in self._subs and n_pubs == self._n_pubs.get(name):
                continue  # nothing new on a recorded topic (the cheap check; endpoint info is costly)
            self._n_pubs[name] = n_pubs
            pubs = self.get_publishers_info_by_topic(name) if n_pubs else []
            if not pubs:
                continue  # only subscribers so far: wait for a publisher (and its QoS)
            want = subscription_policy((int(p.qos_profile.reliability) for p in pubs),
                                       (int(p.qos_profile.durability) for p in pubs))
            if name in self._subs:
                sub, have = self._subs[name]
                if want.weaker_than(have):
                    self.destroy_subscription(sub)
                    self._subscribe(name, self.bag.topics[name], have.meet(want))
                    self.get_logger().info(f"{name}: a new publisher needs a weaker QoS; subscribed again")
                continue
            if len(types) != 1:
                self._ignore(name, f"has {len(types)} types ({', '.join(types)}); recording only one-type topics")
                continue
            msgtype = types[0]
            try:
                cls = message_class(msgtype)
            except (ImportError, AttributeError, ValueError) as exc:
                self._ignore(name, f"type {msgtype} cannot be imported ({exc})")
                continue
            if not self.bag.ensure_type(msgtype):
                self._ignore(name, f"type {msgtype} has no installed definition for the bag")
                continue
            offers = list(dict.fromkeys(self._offer(p.qos_profile) for p in pubs))
            self.bag.add_topic(name, msgtype, qos=offers)
            self._subscribe(name, msgtype, want, cls)

    def _ignore(self, name: str, why: str) -> None:
        self._ignored.add(name)
        self.get_logger().warning(f"not recording {name}: {why}")

    @staticmethod
    def _offer(q: Any) -> Any:
        return make_qos(
            reliability=int(q.reliability), durability=int(q.durability), history=int(q.history),
            depth=int(q.depth), deadline_ns=_ns(q.deadline), lifespan_ns=_ns(q.lifespan),
            liveliness=int(q.liveliness), liveliness_lease_duration_ns=_ns(q.liveliness_lease_duration),
            avoid_ros_namespace_conventions=bool(q.avoid_ros_namespace_conventions),
        )

    def _subscribe(self, name: str, msgtype: str, policy: Policy, cls: Any = None) -> None:
        profile = policy_profile(policy, self.depth)
        sub = self.create_subscription(cls if cls is not None else message_class(msgtype), name,
                                       lambda data, topic=name: self._on_message(topic, data), profile, raw=True)
        self._subs[name] = (sub, policy)
        self.get_logger().debug(f"recording {name} ({msgtype}, reliable={policy.reliable}, "
                                f"transient_local={policy.transient_local})")

    # ------------------------------------------------------------------ messages
    def _on_message(self, topic: str, data: bytes) -> None:
        if self._closed:
            return
        now = max(0, self.get_clock().now().nanoseconds)
        self.bag.write(topic, now, data)
        if self.scene is not None and topic in self.scene_topics:
            self.scene_out.publish(self.scene.raw(topic, data, now))
        self.last_message = time.monotonic()
        if topic not in self._heard:
            self._heard.add(topic)
            self.get_logger().debug(f"first message on {topic}")

    def close(self) -> dict[str, int]:
        """Stop recording, finish the bag and log the counts; idempotent. Returns the counts."""
        if not self._closed:
            self._closed = True
            for sub, _ in self._subs.values():
                self.destroy_subscription(sub)
            self._subs.clear()
            self.bag.close()
            counts = self.bag.counts
            lines = "".join(f"\n  {t}: {n}" for t, n in sorted(counts.items()))
            self.get_logger().info(f"bag {self.bag.path} closed: {sum(counts.values())} messages on "
                                   f"{len(counts)} topics{lines}")
            if self.scene is not None:
                self.get_logger().info(f"scene: {self.scene.summary()}")
        return self.bag.counts

    def destroy_node(self) -> None:
        self.close()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    """Spin until SIGINT / SIGTERM, then close the bag. Exit code 0, or 2 on a bad setup."""
    # rclpy's own handlers would shut the context down under us; ours only ask the loop to stop
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()

    def on_signal(signum: int, frame: Any) -> None:
        stop.set()

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    node = None
    code = 0
    try:
        node = RecorderNode()
        executor = make_executor(node.executor_kind)
        executor.add_node(node)
        while not stop.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
        # drain: messages already queued when the run stopped (the recorder lags under load)
        stop.clear()
        end = time.monotonic() + node.drain_time
        while not stop.is_set() and rclpy.ok() and time.monotonic() < end \
                and time.monotonic() - node.last_message < DRAIN_QUIET:
            executor.spin_once(timeout_sec=0.02)
    except (BagError, ValueError) as exc:
        print(f"recorder_node: error: {exc}", file=sys.stderr)
        code = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()  # closes the bag first
        rclpy.try_shutdown()
        for s, h in previous.items():
            signal.signal(s, h)
    return code


if __name__ == "__main__":
    sys.exit(main())
