"""``core.scene`` shapes straight to a serialized ``visualization_msgs/MarkerArray`` (CDR), ROS-free.

Profiled in a demo run (issue 23), the scene node spent most of its time turning a scene into
rclpy message objects and rclpy turning those into CDR: some forty ``Marker`` objects (0.16 ms
each to make, with their nested header, texture and mesh messages) and 300 ``Point`` objects
ten times a second, about 3 ms a scene. This module writes the same bytes directly (numpy for
the point arrays), for ``Publisher.publish``'s serialized path, in about a tenth of that; the
test suite checks them byte for byte against rclpy's own serialization of the same markers.

The layout is the Jazzy definition of ``visualization_msgs/msg/Marker`` (little-endian CDR with
the 4-byte encapsulation header; alignment counted from after it): header (stamp, frame_id),
ns, id, type, action, pose (7 float64), scale (3 float64), color (4 float32), lifetime, frame_locked,
points, colors (none), texture_resource, texture (an empty CompressedImage), uv_coordinates
(none), text, mesh_resource, mesh_file (empty), mesh_use_embedded_materials.
"""

from __future__ import annotations

import math
import struct

import numpy as np

from swarm_sim_pkg.core.scene import Shape

__all__ = ["KINDS", "encode_markers"]

#: ``Shape.kind`` -> ``Marker.type``
KINDS = {"arrow": 0, "sphere": 2, "disc": 3, "line_strip": 4, "line_list": 5, "text": 9}
ADD, DELETEALL = 0, 3


class _Writer:
    def __init__(self) -> None:
        self.b = bytearray(b"\x00\x01\x00\x00")  # CDR, little endian

    def align(self, n: int) -> None:
        pad = -(len(self.b) - 4) % n
        if pad:
            self.b += bytes(pad)

    def u32(self, v: int) -> None:
        self.align(4)
        self.b += struct.pack("<I", v)

    def i32s(self, *v: int) -> None:
        self.align(4)
        self.b += struct.pack(f"<{len(v)}i", *v)

    def f64s(self, *v: float) -> None:
        self.align(8)
        self.b += struct.pack(f"<{len(v)}d", *v)

    def f32s(self, *v: float) -> None:
        self.align(4)
        self.b += struct.pack(f"<{len(v)}f", *v)

    def string(self, s: str) -> None:
        data = s.encode() + b"\x00"
        self.u32(len(data))
        self.b += data

    def boolean(self, v: bool) -> None:
        self.b += b"\x01" if v else b"\x00"

    def header(self, sec: int, nanosec: int, frame_id: str) -> None:
        self.align(4)
        self.b += struct.pack("<iI", sec, nanosec)
        self.string(frame_id)

    def marker(self, sec: int, nanosec: int, frame_id: str, ns: str, ident: int, kind: int, action: int,
               pose: tuple[float, ...], scale: tuple[float, float, float], color: tuple[float, ...],
               points: np.ndarray | None, z: float, text: str) -> None:
        self.header(sec, nanosec, frame_id)
        self.string(ns)
        self.i32s(ident, kind, action)
        self.f64s(*pose, *scale)
        self.f32s(*color)
        self.i32s(0, 0)  # lifetime: forever
        self.boolean(False)  # frame_locked
        n = 0 if points is None else len(points)
        self.u32(n)
        if n:
            assert points is not None
            xyz = np.empty((n, 3), dtype="<f8")
            xyz[:, :2] = points
            xyz[:, 2] = z
            self.align(8)
            self.b += xyz.tobytes()
        self.align(4)
        self.b += _EMPTY_MIDDLE  # colors .. uv_coordinates: the same bytes for every marker
        self.string(text)
        self.string("")  # mesh_resource
        self.string("")  # mesh_file: filename, data
        self.u32(0)
        self.boolean(False)  # mesh_use_embedded_materials


def _empty_middle() -> bytes:
    """The fields from ``colors`` to ``uv_coordinates`` of a marker without them (no colours, no
    texture, no uv coordinates), written from a 4-aligned position (where they always start: after
    the point array, 8-aligned, or its count): no float64 in them, so their padding is fixed."""
    w = _Writer()
    w.u32(0)  # colors
    w.string("")  # texture_resource
    w.header(0, 0, "")  # texture: an empty sensor_msgs/CompressedImage
    w.string("")
    w.u32(0)
    w.u32(0)  # uv_coordinates
    return bytes(w.b[4:])


_EMPTY_MIDDLE = _empty_middle()


def encode_markers(shapes: list[Shape], sec: int, nanosec: int, frame_id: str) -> bytes:
    """A MarkerArray: a DELETEALL, then one ADD marker per shape, every one stamped
    ``(sec, nanosec)`` in ``frame_id``; a line shape's points at its ``z``, its pose the origin."""
    w = _Writer()
    w.u32(len(shapes) + 1)
    w.marker(sec, nanosec, frame_id, "", 0, 0, DELETEALL, (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0), (0.0, 0.0, 0.0),
             (0.0, 0.0, 0.0, 0.0), None, 0.0, "")
    for s in shapes:
        if s.points is None:
            x, y, yaw = s.pose
            pose: tuple[float, ...] = (float(x), float(y), float(s.z), 0.0, 0.0, math.sin(yaw / 2.0),
                                       math.cos(yaw / 2.0))
        else:
            pose = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)
        w.marker(sec, nanosec, frame_id, s.ns, int(s.id), KINDS[s.kind], ADD, pose,
                 (float(s.scale[0]), float(s.scale[1]), float(s.scale[2])), tuple(float(c) for c in s.color),
                 s.points, float(s.z), s.text)
    return bytes(w.b)
