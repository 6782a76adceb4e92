"""marker_cdr writes what rclpy serializes for the same markers: the same length, and rclpy reads
back every field as set (the padding bytes differ: rclpy leaves them uninitialised, marker_cdr
zeroes them)."""

from __future__ import annotations

import math

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from geometry_msgs.msg import Point  # noqa: E402
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from visualization_msgs.msg import Marker, MarkerArray  # noqa: E402

from swarm_sim_pkg.core import scene  # noqa: E402
from swarm_sim_pkg.marker_cdr import KINDS, encode_markers  # noqa: E402


def reference(shapes: list[scene.Shape], sec: int, nanosec: int, frame_id: str) -> MarkerArray:
    """The same scene built field by field as rclpy messages."""
    clear = Marker(action=Marker.DELETEALL)
    clear.header.stamp.sec, clear.header.stamp.nanosec, clear.header.frame_id = sec, nanosec, frame_id
    out = [clear]
    for s in shapes:
        m = Marker(ns=s.ns, id=int(s.id), type=KINDS[s.kind], action=Marker.ADD, text=s.text)
        m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id = sec, nanosec, frame_id
        if s.points is None:
            m.pose.position.x, m.pose.position.y, m.pose.position.z = float(s.pose[0]), float(s.pose[1]), s.z
            m.pose.orientation.z, m.pose.orientation.w = math.sin(s.pose[2] / 2), math.cos(s.pose[2] / 2)
        else:
            m.points = [Point(x=float(p[0]), y=float(p[1]), z=s.z) for p in s.points]
        m.scale.x, m.scale.y, m.scale.z = (float(v) for v in s.scale)
        m.color.r, m.color.g, m.color.b, m.color.a = (float(v) for v in s.color)
        out.append(m)
    return MarkerArray(markers=out)


@pytest.mark.parametrize("seed", range(5))
def test_the_bytes_are_rclpys_for_random_scenes(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 12))
    goal = np.array([0.1, -0.2, 0.3, 0.01, 0.25])
    shapes = scene.build_scene(scene.SceneInput(
        ids=list(range(n)), active=list(rng.random(n) > 0.3), poses=np.column_stack(
            [rng.normal(size=(n, 2)), rng.uniform(-4, 4, n)]), goal=goal,
        views={k: goal * (1 + 0.1 * rng.random()) for k in range(n)},
        links=[(int(a), int(b)) for a, b in rng.integers(0, n, size=(3 * n, 2))],
        targets={7: (0.5, 0.5)}, target_estimates={7: [([0.4, 0.6], np.eye(2) * 0.01)]}))
    shapes.append(scene.Shape("ids", 99, "text", (0.1, 0.2, 0.3, 1.0), pose=(1.0, 2.0, 0.0), text="robot ü 99"))
    sec, nanosec = int(rng.integers(0, 2**31)), int(rng.integers(0, 10**9))
    frame = "world" if seed % 2 else "w"  # string lengths that leave different paddings
    mine = encode_markers(shapes, sec, nanosec, frame)
    ref = reference(shapes, sec, nanosec, frame)
    theirs = serialize_message(ref)
    assert len(mine) == len(theirs)
    back = deserialize_message(mine, MarkerArray)
    assert back == deserialize_message(theirs, MarkerArray)  # every field of every marker (colours as float32)
    assert len(back.markers) == len(shapes) + 1 and back.markers[0].action == Marker.DELETEALL
    assert back.markers[-1].text == "robot ü 99"


def test_rx_sender_reads_the_sender_of_any_radio_packet() -> None:
    from swarm_msgs.msg import RadioPacket
    from swarm_sim_pkg.scene_node import rx_sender

    for frame in ("", "a", "ab", "abc", "epuck_3/base_link"):  # every padding before the sender
        for sender in (0, 7, 2**32 - 2):
            m = RadioPacket(sender=sender, seq=5, x=1.0, y=2.0)
            m.header.frame_id = frame
            m.header.stamp.sec = 12
            assert rx_sender(serialize_message(m)) == sender
    with pytest.raises(ValueError, match="at least 20 bytes"):
        rx_sender(b"\x00\x01\x00\x00")
