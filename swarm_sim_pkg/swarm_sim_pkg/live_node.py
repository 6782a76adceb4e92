"""The live view: a run's topics over the Foxglove WebSocket protocol (``swarm run --live``).

Every ``discovery_period`` (0.5 s, steady clock) the node lists the graph's topics, as the
recorder does (same ``include`` / ``exclude`` rules, lock-step bookkeeping left out), and
advertises each new one that has a publisher and a type it can describe as a channel of a
``FoxgloveOut`` server (``cdr`` with the ``ros2msg`` schema: the bag's encoding, so a live run
and its bag look the same in the app). It subscribes to a topic (``raw=True``: the CDR bytes go
out untouched) only while some client watches it, and drops the subscription when the last one
leaves; ``/clock``, the app's time (``broadcast_time``), likewise while anything is watched.
With no viewer the node subscribes to nothing: it costs the run its graph queries (twice a
second) alone. Each message goes out at its receive time on the node clock (sim time in a run),
as in the bag.

It takes no part in the lock step and never holds a publisher up: its subscriptions ask for no
more than the publishers offer (as the recorder's: reliable and transient local only where
every publisher is, so the latched goal and radio state reach a late viewer), keep-last
``depth``, and the SDK queues at most ``backlog`` messages per client before dropping a slow
client's oldest.

Parameters (read-only): ``host`` (default 127.0.0.1; 0.0.0.0 to let other machines watch),
``port`` (default 8765; 0: any free port, logged), ``include``, ``exclude`` (regexes as the
recorder's), ``discovery_period`` (s), ``depth``, ``backlog``.
"""

from __future__ import annotations

import queue
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg

from swarm_common import qos
from swarm_common.node_util import spin_node, stamp_ns
from swarm_sim_pkg.foxglove_out import FoxgloveOut
from swarm_sim_pkg.recorder_node import (
    DEFAULT_EXCLUDE,
    is_lockstep_topic,
    message_class,
    policy_profile,
    regex_param,
    subscription_policy,
    topic_wanted,
)

__all__ = ["LiveNode", "main"]


class LiveNode(Node):
    """Serves the graph's topics to Foxglove clients (module docstring)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("live", **kwargs)
        d = self.declare_parameter
        d("host", "127.0.0.1", ParameterDescriptor(description="address to listen on", read_only=True))
        d("port", 8765, ParameterDescriptor(
            description="WebSocket port (0: any free one)", read_only=True,
            integer_range=[IntegerRange(from_value=0, to_value=65535, step=1)]))
        d("include", "", ParameterDescriptor(description="serve only topics this regex matches", read_only=True))
        d("exclude", DEFAULT_EXCLUDE, ParameterDescriptor(description="never serve topics this regex matches",
                                                          read_only=True))
        d("discovery_period", 0.5, ParameterDescriptor(
            description="how often new topics are looked for (s)", read_only=True,
            floating_point_range=[FloatingPointRange(from_value=0.01, to_value=60.0)]))
        d("depth", 10, ParameterDescriptor(description="subscription queue depth (keep last)", read_only=True,
                                           integer_range=[IntegerRange(from_value=1, to_value=10000, step=1)]))
        d("backlog", 4096, ParameterDescriptor(
            description="messages queued per client before its oldest is dropped", read_only=True,
            integer_range=[IntegerRange(from_value=16, to_value=1_000_000, step=1)]))
        g = self.get_parameter
        self.include = regex_param("include", str(g("include").value))
        self.exclude = regex_param("exclude", str(g("exclude").value))
        self.depth = int(g("depth").value)
        self.requests: queue.SimpleQueue[tuple[str, bool]] = queue.SimpleQueue()  # from the server's thread
        self.out = FoxgloveOut(host=str(g("host").value), port=int(g("port").value), name="swarm live",
                               on_subscribe=lambda t: self.requests.put((t, True)),
                               on_unsubscribe=lambda t: self.requests.put((t, False)),
                               backlog=int(g("backlog").value))
        self.policies: dict[str, Any] = {}  # advertised topic -> the subscription QoS its publishers allow
        self.subs: dict[str, Any] = {}
        self.ignored: set[str] = set()
        self.forwarded = 0
        self.clock_sub: Any = None  # /clock, while anything is watched (the app's time)
        steady = Clock(clock_type=ClockType.STEADY_TIME)  # about the graph and the clients, not the run
        self.create_timer(float(g("discovery_period").value), self.discover, clock=steady)
        self.create_timer(0.05, self._apply_requests, clock=steady)
        self.get_logger().info(f"live view on {self.out.url} (Foxglove: Open connection, Foxglove WebSocket)")
        self.discover()

    def discover(self) -> None:
        for name, types in self.get_topic_names_and_types():
            if name in self.policies or name in self.ignored or not topic_wanted(name, self.include, self.exclude):
                continue
            if is_lockstep_topic(name) or len(types) != 1:
                continue
            pubs = self.get_publishers_info_by_topic(name)
            if not pubs:
                continue
            try:
                message_class(types[0])
            except (ImportError, AttributeError, ValueError):
                self.ignored.add(name)
                continue
            if not self.out.advertise(name, types[0]):
                self.ignored.add(name)
                self.get_logger().warning(f"not serving {name}: no definition of {types[0]}")
                continue
            self.policies[name] = subscription_policy((int(p.qos_profile.reliability) for p in pubs),
                                                      (int(p.qos_profile.durability) for p in pubs))
            if self.out.watched(name):  # a client asked for it before it was discovered here
                self.requests.put((name, True))

    def _apply_requests(self) -> None:
        while True:
            try:
                topic, on = self.requests.get_nowait()
            except queue.Empty:
                return
            if on and topic not in self.subs and topic in self.policies and self.out.watched(topic):
                self.subs[topic] = self.create_subscription(
                    message_class(self.out.types[topic]), topic, lambda data, t=topic: self._forward(t, data),
                    policy_profile(self.policies[topic], self.depth), raw=True)
            elif not on and topic in self.subs and not self.out.watched(topic):
                self.destroy_subscription(self.subs.pop(topic))
            if self.subs and self.clock_sub is None:
                self.clock_sub = self.create_subscription(ClockMsg, "/clock", self._on_clock, qos.SENSOR)
            elif not self.subs and self.clock_sub is not None:
                self.destroy_subscription(self.clock_sub)
                self.clock_sub = None

    def _forward(self, topic: str, data: bytes) -> None:
        self.out.log(topic, bytes(data), self.get_clock().now().nanoseconds)
        self.forwarded += 1

    def _on_clock(self, msg: ClockMsg) -> None:
        self.out.time(stamp_ns(msg.clock))

    def destroy_node(self) -> None:
        self.get_logger().info(f"{self.forwarded} messages served on {len(self.policies)} channels")
        self.out.close()
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    spin_node(LiveNode, args)


if __name__ == "__main__":
    main()
