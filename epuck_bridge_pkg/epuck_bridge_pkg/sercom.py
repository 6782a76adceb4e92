"""The e-puck1 "advanced sercom" protocol: encoding and decoding of both sides. ROS-free.

Facts (``shared/EPUCK.md``; GCtronic e-puck library ``Asercom.c``):

- 115200 8N1. A first byte > 0 starts an **ASCII** command, a negative (signed) byte a
  **binary** one.
- ASCII: the robot skips leading ``\\r``/``\\n``, reads to ``\\r`` or ``\\n`` and upper-cases the
  first letter; commands are terminated with a single ``\\r``. A reply starts with the
  lower-case letter, has comma-separated decimals and ends with ``\\r\\n``
  (``D,l,r`` -> ``d``; ``Q`` -> ``q,l,r``; ``V`` -> ``v,Version ...`` and a ``HW version`` line;
  unknown -> ``z,Command not found``).
- Binary: command bytes ``-ord(letter)`` (two's complement) each followed by its arguments,
  then a ``0x00`` terminator; the replies of all commands come back together after the
  terminator, little-endian int16 values.

| binary command | byte | arguments | reply |
|---|---|---|---|
| set speed | 0xBC (``D``) | ``<hh`` left, right (steps/s) | none |
| set counters | 0xB0 (``P``) | ``<hh`` | none |
| get counters | 0xAF (``Q``) | - | ``<hh`` |
| get speeds | 0xBB (``E``) | - | ``<hh`` |
| get proximity | 0xB2 (``N``) | - | 8 x ``<h`` |

The robot clamps speeds to +-1000 steps/s; step counters are signed 16 bit and wrap.
``LineReader`` takes a byte stream in arbitrary pieces (partial reads).
"""

from __future__ import annotations

import struct
from collections.abc import Iterable, Sequence

__all__ = [
    "BANNER",
    "BAUD",
    "BINARY_ARGS",
    "BINARY_REPLY",
    "GET_COUNTERS",
    "GET_PROXIMITY",
    "GET_SPEEDS",
    "MAX_SPEED",
    "SET_COUNTERS",
    "SET_SPEED",
    "VERSION_REPLY",
    "LineReader",
    "SercomError",
    "binary_code",
    "clamp_speed",
    "decode_binary",
    "encode_ascii",
    "encode_binary",
    "is_banner",
    "parse_ascii",
]

BAUD = 115200
MAX_SPEED = 1000
"""Wheel speed limit of the e-puck1 firmware (steps/s); ``D`` clamps to it."""


def binary_code(letter: str) -> int:
    """The binary command byte of a letter: ``-ord(letter)`` as an unsigned byte (``D`` -> 0xBC)."""
    if len(letter) != 1 or not "A" <= letter <= "Z":
        raise SercomError(f"letter: expected one upper-case letter, got {letter!r}")
    return (-ord(letter)) & 0xFF


SET_SPEED = binary_code("D")  # 0xBC
SET_COUNTERS = binary_code("P")  # 0xB0
GET_COUNTERS = binary_code("Q")  # 0xAF
GET_SPEEDS = binary_code("E")  # 0xBB
GET_PROXIMITY = binary_code("N")  # 0xB2

BINARY_ARGS: dict[int, int] = {SET_SPEED: 2, SET_COUNTERS: 2, GET_COUNTERS: 0, GET_SPEEDS: 0, GET_PROXIMITY: 0}
"""Binary command byte -> number of int16 arguments it takes."""
BINARY_REPLY: dict[int, int] = {SET_SPEED: 0, SET_COUNTERS: 0, GET_COUNTERS: 2, GET_SPEEDS: 2, GET_PROXIMITY: 8}
"""Binary command byte -> number of int16 values it answers with."""

VERSION_REPLY = "v,Version 1.2.2 August 2008 GCtronic"
BANNER = b"\x0c\x07WELCOME to the SerCom protocol on e-Puck\r\nthe EPFL education robot type \"H\" for help\r\n"
"""The boot banner (form feed, bell, text): never a reply."""


class SercomError(ValueError):
    """A command that cannot be encoded or a reply that is not what was asked for."""


def clamp_speed(v: int) -> int:
    """A wheel speed clamped to the firmware's +-1000 steps/s."""
    return max(-MAX_SPEED, min(MAX_SPEED, int(v)))


def _int16(name: str, v: int) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or not -32768 <= v <= 32767:
        raise SercomError(f"{name}: expected an int16 value, got {v!r}")
    return v


# -- binary ---------------------------------------------------------------------------------
def encode_binary(commands: Iterable[tuple[int, ...]]) -> bytes:
    """One binary request: each ``(code, *int16 args)`` in order, then the 0x00 terminator.

    Example: ``encode_binary([(SET_SPEED, l, r), (GET_COUNTERS,)])`` is
    ``b'\\xBC' + struct.pack('<hh', l, r) + b'\\xAF' + b'\\x00'``.
    """
    out = bytearray()
    for cmd in commands:
        code, args = cmd[0], cmd[1:]
        if code not in BINARY_ARGS:
            raise SercomError(f"binary command 0x{code:02X}: not one of "
                              f"{', '.join(f'0x{c:02X}' for c in BINARY_ARGS)}")
        if len(args) != BINARY_ARGS[code]:
            raise SercomError(f"binary command 0x{code:02X}: expected {BINARY_ARGS[code]} arguments, got {len(args)}")
        out.append(code)
        for i, a in enumerate(args):
            out += struct.pack("<h", _int16(f"0x{code:02X} argument {i}", a))
    out.append(0)
    return bytes(out)


def binary_reply_size(codes: Sequence[int]) -> int:
    """Bytes the robot answers a binary request made of these command bytes with."""
    return 2 * sum(BINARY_REPLY[c] for c in codes)


def decode_binary(codes: Sequence[int], data: bytes) -> list[tuple[int, ...]]:
    """The values of a binary reply, one tuple per reply-bearing command, in request order.

    Raises:
        SercomError: ``data`` is not exactly the reply size of ``codes``.
    """
    need = binary_reply_size(codes)
    if len(data) != need:
        raise SercomError(f"binary reply: expected {need} bytes, got {len(data)}")
    out: list[tuple[int, ...]] = []
    pos = 0
    for c in codes:
        k = BINARY_REPLY[c]
        if k:
            out.append(struct.unpack_from(f"<{k}h", data, pos))
            pos += 2 * k
    return out


# -- ASCII ----------------------------------------------------------------------------------
def encode_ascii(letter: str, *args: int) -> bytes:
    """An ASCII command terminated with a single ``\\r``: ``encode_ascii('D', 100, -100)`` is ``b'D,100,-100\\r'``."""
    binary_code(letter)  # validates the letter
    parts = [letter, *(str(_int16(f"{letter} argument {i}", a)) for i, a in enumerate(args))]
    return (",".join(parts) + "\r").encode("ascii")


def is_banner(line: bytes) -> bool:
    """The boot banner (or its second line): it starts with form feed / bell or names SerCom."""
    return line[:1] in (b"\x0c", b"\x07") or b"WELCOME" in line or line.startswith(b"the EPFL")


def parse_ascii(line: bytes, letter: str, count: int | None) -> tuple[int, ...]:
    """The integers of an ASCII reply line (without its ``\\r\\n``) to command ``letter``.

    Args:
        line: one reply line.
        letter: the command's upper-case letter; the reply must start with its lower case.
        count: the number of integers expected (None: the reply carries text, none parsed).

    Raises:
        SercomError: the line is not a reply to ``letter`` with ``count`` integers.
    """
    try:
        text = line.decode("ascii")
    except UnicodeDecodeError as exc:
        raise SercomError(f"reply to {letter}: not ASCII: {line!r}") from exc
    head, *fields = text.split(",")
    if head != letter.lower():
        raise SercomError(f"reply to {letter}: expected it to start with {letter.lower()!r}, got {line!r}")
    if count is None:
        return ()
    if len(fields) != count:
        raise SercomError(f"reply to {letter}: expected {count} values, got {line!r}")
    try:
        return tuple(int(f) for f in fields)
    except ValueError as exc:
        raise SercomError(f"reply to {letter}: not integers: {line!r}") from exc


class LineReader:
    """Splits a byte stream into lines at ``\\r\\n``, ``\\r`` or ``\\n``; pieces may come in any size.

    Empty lines are skipped; a line longer than ``max_line`` bytes is dropped (counted in
    ``dropped_bytes``) so that a stream of garbage without line ends cannot grow the buffer.
    """

    def __init__(self, max_line: int = 256) -> None:
        self.buf = bytearray()
        self.max_line = max_line
        self.dropped_bytes = 0

    def feed(self, data: bytes) -> list[bytes]:
        """Add bytes; return the lines they complete."""
        self.buf += data
        lines: list[bytes] = []
        while True:
            cut = [i for i in (self.buf.find(b"\r"), self.buf.find(b"\n")) if i >= 0]
            if not cut:
                break
            i = min(cut)
            line = bytes(self.buf[:i])
            del self.buf[: i + 1]
            if line:
                lines.append(line)
        if len(self.buf) > self.max_line:
            self.dropped_bytes += len(self.buf)
            self.buf.clear()
        return lines

    def clear(self) -> int:
        """Drop the incomplete line; return its length."""
        n = len(self.buf)
        self.buf.clear()
        return n
