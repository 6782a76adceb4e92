"""ROS 2 topics out over the Foxglove WebSocket protocol (``foxglove-sdk``), ROS-free.

``FoxgloveOut`` is a Foxglove WebSocket server whose channels carry ROS 2 messages as they
are on the wire and in the bag: ``cdr`` bytes with a ``ros2msg`` schema (the message's full
definition with its dependencies, as rosbag2 writes it into MCAP; ``schema_text``), so the
Foxglove app decodes them with its ROS 2 decoder, exactly as when it opens the bag. It also
broadcasts the run's time (``Capability.Time``: sim time in a run), so the app's clock is the
run's. The live node (``live_node``) and the replay (``tools/view.py``) both serve through it.

The server never blocks its caller: ``log`` hands the bytes to the SDK, which queues them per
client (``message_backlog_size`` messages; a slow client loses the oldest, the run is never
held up). Clients that subscribe or unsubscribe are reported to ``on_subscribe(topic)`` /
``on_unsubscribe(topic)`` callbacks (from the server's thread), so a producer can fetch only
what somebody watches.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

import foxglove
from foxglove.websocket import Capability, ServerListener

from swarm_sim_pkg.bagio import make_typestore, normalize_msgtype

__all__ = ["FoxgloveOut", "schema_text"]

SUBPROTOCOL = "foxglove.sdk.v1"  # what foxglove-sdk 0.30 speaks (docs/viewing.md)
_STORE: Any = None


def schema_text(msgtype: str, store: Any = None) -> str:
    """The ``ros2msg`` schema of ``msgtype`` (``pkg/msg/Name``): its definition and those of the
    types it uses, separated as in rosbag2's MCAP files (raises KeyError for an unknown type)."""
    global _STORE
    if store is None:
        if _STORE is None:
            _STORE = make_typestore()
        store = _STORE
    text, _ = store.generate_msgdef(normalize_msgtype(msgtype), ros_version=2)
    return str(text)


class _Listener(ServerListener):
    def __init__(self, out: FoxgloveOut) -> None:
        self.out = out

    def on_subscribe(self, client: Any, channel: Any) -> None:
        self.out._subscribed(str(channel.topic), +1)

    def on_unsubscribe(self, client: Any, channel: Any) -> None:
        self.out._subscribed(str(channel.topic), -1)


class FoxgloveOut:
    """A Foxglove WebSocket server for ROS 2 topics (module docstring).

    Args:
        host, port: where to listen (port 0: any free port; ``port`` tells which).
        name: the server's name, shown by the app.
        on_subscribe, on_unsubscribe: called with a topic when its first client subscribes / its
            last one leaves.
        backlog: messages queued per client before the oldest is dropped.
    """

    def __init__(self, *, host: str = "127.0.0.1", port: int = 8765, name: str = "swarm",
                 on_subscribe: Callable[[str], None] | None = None,
                 on_unsubscribe: Callable[[str], None] | None = None, backlog: int = 4096) -> None:
        self.context = foxglove.Context()
        self.channels: dict[str, foxglove.Channel] = {}
        self.types: dict[str, str] = {}
        self.watchers: dict[str, int] = {}
        self.lock = threading.Lock()
        self.on_subscribe, self.on_unsubscribe = on_subscribe, on_unsubscribe
        try:
            self.server = foxglove.start_server(
                name=name, host=host, port=port, capabilities=[Capability.Time], server_listener=_Listener(self),
                context=self.context, message_backlog_size=backlog)
        except RuntimeError as exc:  # FoxgloveError: e.g. the port is taken
            raise ValueError(f"port {port} on {host}: cannot serve there ({exc}); pick another with --port") from None
        self.host = host

    @property
    def port(self) -> int:
        return int(self.server.port)

    @property
    def url(self) -> str:
        return f"ws://{self.host}:{self.port}"

    def advertise(self, topic: str, msgtype: str, schema: str | None = None) -> bool:
        """A channel for ``topic`` (once; False if it has one or its type has no schema here)."""
        if topic in self.channels:
            return False
        try:
            text = schema if schema is not None else schema_text(msgtype)
        except KeyError:
            return False
        self.channels[topic] = foxglove.Channel(
            topic, schema=foxglove.Schema(name=normalize_msgtype(msgtype), encoding="ros2msg",
                                          data=text.encode()),
            message_encoding="cdr", context=self.context)
        self.types[topic] = normalize_msgtype(msgtype)
        return True

    def log(self, topic: str, data: bytes, t_ns: int) -> None:
        """One message (its CDR bytes) on ``topic`` at ``t_ns`` (the run's time)."""
        ch = self.channels.get(topic)
        if ch is not None:
            ch.log(data, log_time=int(t_ns))

    def time(self, t_ns: int) -> None:
        """The run's time, to every client."""
        self.server.broadcast_time(int(t_ns))

    def watched(self, topic: str) -> bool:
        with self.lock:
            return self.watchers.get(topic, 0) > 0

    def _subscribed(self, topic: str, change: int) -> None:
        with self.lock:
            before = self.watchers.get(topic, 0)
            self.watchers[topic] = max(0, before + change)
            after = self.watchers[topic]
        if before == 0 and after > 0 and self.on_subscribe is not None:
            self.on_subscribe(topic)
        elif before > 0 and after == 0 and self.on_unsubscribe is not None:
            self.on_unsubscribe(topic)

    def close(self) -> None:
        self.server.stop()
