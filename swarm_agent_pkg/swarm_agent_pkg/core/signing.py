"""Radio packets signed with the run's key (HMAC-SHA256), ROS-free (docs/multi-host.md).

On a LAN any machine in the run's ROS domain may publish on the agents' topics (these ROS 2
wheels have no SROS2). With a key (the run's, from its join file) every agent signs what it
broadcasts and drops what does not verify: a packet from a machine without the key, one signed
with another run's key, or one altered on the way (any field the receiver uses). The signed bytes
are the sender's robot id (the radio overwrites ``sender`` with the id of the topic it took the
packet from, so a packet published on another robot's ``radio/tx`` fails), the stamp, the
sequence number, the reference point, the degree and every block's name, size and value, each
in a fixed binary form (:func:`signed_bytes`).
"""

from __future__ import annotations

import hashlib
import hmac
import struct
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from swarm_common.validate import CoreValueError

__all__ = ["KEY_BYTES", "load_key", "sign", "signed_bytes", "verify"]

#: the key's length (bytes): 64 hexadecimal digits in the key file
KEY_BYTES = 32
_HEAD = struct.Struct("<IdIddI")  # sender, stamp (s), seq, x, y, degree


def load_key(path: str | Path) -> bytes:
    """The key in a key file (hexadecimal, one line); ``CoreValueError`` naming the file."""
    try:
        text = Path(path).read_text().strip()
    except OSError as exc:
        raise CoreValueError(f"{path}: cannot read the radio key file ({exc.strerror})") from exc
    try:
        key = bytes.fromhex(text)
    except ValueError as exc:
        raise CoreValueError(f"{path}: the radio key file holds no hexadecimal key") from exc
    if len(key) < KEY_BYTES:
        raise CoreValueError(f"{path}: a radio key of {len(key)} bytes; expected at least {KEY_BYTES}")
    return key


def signed_bytes(sender: int, stamp: float, seq: int, ref: Sequence[float], degree: int, names: Sequence[str],
                 sizes: Sequence[int], data: Sequence[float]) -> bytes:
    """The bytes a packet's signature covers (module docstring)."""
    head = _HEAD.pack(int(sender), float(stamp), int(seq), float(ref[0]), float(ref[1]), int(degree))
    layout = "\x00".join(names).encode("utf-8") + b"\x01" + np.asarray(sizes, dtype="<u4").tobytes()
    return head + layout + np.asarray(data, dtype="<f8").tobytes()


def sign(key: bytes, *fields: object) -> bytes:
    """HMAC-SHA256 of :func:`signed_bytes` of ``fields`` (its arguments, in order)."""
    return hmac.new(key, signed_bytes(*fields), hashlib.sha256).digest()  # type: ignore[arg-type]


def verify(key: bytes, signature: bytes, *fields: object) -> bool:
    """Whether ``signature`` is ``fields``' under ``key`` (constant time)."""
    return hmac.compare_digest(sign(key, *fields), bytes(signature))
