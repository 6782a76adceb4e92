"""One e-puck's serial link (pyserial, 115200 8N1): open, one exchange per cycle, version. ROS-free.

``SerialLink.exchange(left, right)`` sets the wheel speeds and reads the step counters in one
round trip. Binary (the default) sends ``set speed, get counters, get speeds, 0x00`` and gets
8 bytes back: the counters and the speeds the robot now runs. The speeds echo what was just
set, so a reply that is shifted by garbage in front of it (or a late reply from an earlier
request) is recognised and rejected instead of being read as counters. ASCII sends
``D,l,r\\r`` and ``Q\\r`` and waits for ``d`` and ``q,l,r``.

Stream hygiene, every exchange: bytes already waiting before the request (the welcome
banner, which can arrive shortly after any open of the port; a late reply; garbage) are read
and discarded; a reply with bytes beyond its length, or whose echo does not match, is
rejected and the stream resynchronised (read until it stays quiet); every discarded byte is
counted in ``bytes_rejected``.

Errors name the port: ``LinkError`` when the port cannot be opened (missing, busy,
permission), ``LinkLostError`` when the device vanishes (pyserial raises ``SerialException``, and
``termios.error`` from some calls, on a pseudo-terminal or Bluetooth device that went away),
``LinkTimeoutError`` when no complete reply comes within ``timeout``, ``BadReplyError`` for a reply that
is not one.
"""

from __future__ import annotations

import contextlib
import errno
import termios
import time
from typing import Any

import serial

from epuck_bridge_pkg import sercom
from epuck_bridge_pkg.sercom import GET_COUNTERS, GET_SPEEDS, SET_SPEED

__all__ = ["MODES", "BadReplyError", "LinkError", "LinkLostError", "LinkTimeoutError", "SerialLink", "probe_version"]

MODES = ("binary", "ascii")
_IO_ERRORS: tuple[type[BaseException], ...] = (serial.SerialException, termios.error, OSError)


class LinkError(Exception):
    """The port cannot be used; the message names it and says what to check."""


class LinkLostError(LinkError):
    """The device went away (read/write failed)."""


class LinkTimeoutError(LinkError):
    """No complete reply within the read timeout."""


class BadReplyError(LinkError):
    """A reply that is not the answer to the request (garbage, misaligned, wrong echo)."""


def describe_open_error(port: str, exc: BaseException) -> str:
    """A message for a port that failed to open: missing, busy or not permitted, with what to do."""
    text = str(exc)
    code = getattr(exc, "errno", None)
    if code == errno.ENOENT or "No such file" in text:
        return (f"{port}: no such device (robot switched off or not paired? for Bluetooth bind it first, "
                f"e.g. 'sudo rfcomm bind 0 <MAC> 1')")
    if code in (errno.EBUSY, errno.EAGAIN) or "exclusively lock" in text or "busy" in text.lower():
        return f"{port}: busy, another program has it open ({text})"
    if code == errno.EACCES or "Permission denied" in text:
        return f"{port}: permission denied (add yourself to the dialout group) ({text})"
    return f"{port}: cannot open: {text}"


class SerialLink:
    """The serial side of one robot.

    Args:
        port: device path (``/dev/rfcomm0``, a pseudo-terminal link ...); re-opened by path
            on every ``open``, so a path that points at a new device after a reconnect works.
        mode: ``binary`` (one combined request per exchange) or ``ascii``.
        baud: line speed (the e-puck's UART runs at 115200).
        timeout: read timeout of one exchange (s).
        verify_echo: binary mode reads the speeds back and checks them (rejects shifted replies).
        quiet_time: resynchronisation reads until the line stays quiet this long (s).
    """

    def __init__(self, port: str, *, mode: str = "binary", baud: int = sercom.BAUD, timeout: float = 0.1,
                 verify_echo: bool = True, quiet_time: float = 0.02) -> None:
        if mode not in MODES:
            raise ValueError(f"mode: expected one of {', '.join(MODES)}, got {mode!r}")
        if not timeout > 0:
            raise ValueError(f"timeout: expected > 0 s, got {timeout!r}")
        self.port, self.mode, self.baud, self.timeout = port, mode, baud, timeout
        self.verify_echo, self.quiet_time = verify_echo, quiet_time
        self.ser: Any = None
        self.bytes_rejected = 0
        self.codes = [SET_SPEED, GET_COUNTERS] + ([GET_SPEEDS] if verify_echo else [])
        self.reply_size = sercom.binary_reply_size(self.codes)

    # -- open / close ------------------------------------------------------------------------
    @property
    def is_open(self) -> bool:
        return self.ser is not None

    def open(self) -> None:
        """Open the configured path (raises ``LinkError`` naming it)."""
        self.close()
        try:
            self.ser = serial.Serial(self.port, self.baud, timeout=self.timeout, write_timeout=self.timeout,
                                     exclusive=True)
        except _IO_ERRORS as exc:
            self.ser = None
            raise LinkError(describe_open_error(self.port, exc)) from exc

    def close(self) -> None:
        if self.ser is not None:
            with contextlib.suppress(*_IO_ERRORS):
                self.ser.close()
            self.ser = None

    # -- primitives --------------------------------------------------------------------------
    def _io(self, what: str, fn: Any, *args: Any) -> Any:
        if self.ser is None:
            raise LinkLostError(f"{self.port}: not open")
        try:
            return fn(*args)
        except _IO_ERRORS as exc:
            self.close()
            raise LinkLostError(f"{self.port}: {what} failed, device gone? ({exc})") from exc

    def _discard_waiting(self) -> int:
        n = int(self._io("read", lambda: self.ser.in_waiting))
        if n:
            self._io("read", self.ser.read, n)
            self.bytes_rejected += n
        return n

    def resync(self, limit: float = 0.25) -> int:
        """Read and discard until the line is quiet for ``quiet_time`` (at most ``limit`` s)."""
        dropped = 0
        end = time.monotonic() + limit
        quiet_since = time.monotonic()
        while time.monotonic() < end:
            n = self._discard_waiting()
            dropped += n
            now = time.monotonic()
            if n:
                quiet_since = now
            elif now - quiet_since >= self.quiet_time:
                break
            time.sleep(0.002)
        return dropped

    def _write(self, data: bytes) -> None:
        self._io("write", self.ser.write, data)
        self._io("write", self.ser.flush)

    def _read_lines(self, reader: sercom.LineReader, want: int, deadline: float) -> list[bytes]:
        """Lines until ``want`` have arrived or the deadline passes (banner lines never count)."""
        lines: list[bytes] = []
        while len(lines) < want and time.monotonic() < deadline:
            n = int(self._io("read", lambda: self.ser.in_waiting))
            chunk = self._io("read", self.ser.read, max(n, 1))
            for line in reader.feed(chunk):
                if sercom.is_banner(line):
                    self.bytes_rejected += len(line) + 1
                    continue
                lines.append(line)
        return lines

    # -- one cycle ---------------------------------------------------------------------------
    def exchange(self, left: int, right: int) -> tuple[tuple[int, int], float]:
        """Set the wheel speeds (steps/s, clamped to +-1000) and read the step counters.

        Returns:
            ``((left, right) raw int16 counters, round-trip time in s)``.
        """
        left, right = sercom.clamp_speed(left), sercom.clamp_speed(right)
        self._discard_waiting()
        t0 = time.monotonic()
        if self.mode == "ascii":
            counters = self._exchange_ascii(left, right, t0 + self.timeout)
            return counters, time.monotonic() - t0
        self._write(sercom.encode_binary([(SET_SPEED, left, right), (GET_COUNTERS,)]
                                         + ([(GET_SPEEDS,)] if self.verify_echo else [])))
        data = self._io("read", self.ser.read, self.reply_size)
        rtt = time.monotonic() - t0
        if len(data) < self.reply_size:
            self.bytes_rejected += len(data)
            raise LinkTimeoutError(f"{self.port}: {len(data)} of {self.reply_size} reply bytes within "
                              f"{self.timeout * 1e3:.0f} ms")
        extra = int(self._io("read", lambda: self.ser.in_waiting))
        values = sercom.decode_binary(self.codes, data)
        if extra or (self.verify_echo and tuple(values[1]) != (left, right)):
            self.bytes_rejected += len(data)
            self.resync()
            why = f"{extra} bytes beyond the reply" if extra else f"speeds echoed {values[1]}, set ({left}, {right})"
            raise BadReplyError(f"{self.port}: reply rejected ({why}); stream resynchronised")
        c = values[0]
        return (int(c[0]), int(c[1])), rtt

    def _exchange_ascii(self, left: int, right: int, deadline: float) -> tuple[int, int]:
        reader = sercom.LineReader()
        self._write(sercom.encode_ascii("D", left, right) + sercom.encode_ascii("Q"))
        got_d, counters = False, None
        while (not got_d or counters is None) and time.monotonic() < deadline:
            for line in self._read_lines(reader, 1, deadline):
                if line == b"d":
                    got_d = True
                    continue
                try:
                    q = sercom.parse_ascii(line, "Q", 2)
                    counters = (q[0], q[1])
                except sercom.SercomError:
                    self.bytes_rejected += len(line) + 1
        if not got_d or counters is None:
            self.bytes_rejected += reader.clear()
            raise LinkTimeoutError(f"{self.port}: no {'d' if not got_d else 'q'} reply within "
                              f"{self.timeout * 1e3:.0f} ms")
        return counters

    def set_speeds(self, left: int, right: int) -> None:
        """Set the wheel speeds without reading anything back (the stop command)."""
        left, right = sercom.clamp_speed(left), sercom.clamp_speed(right)
        if self.mode == "ascii":
            self._write(sercom.encode_ascii("D", left, right))
            reader = sercom.LineReader()
            deadline = time.monotonic() + self.timeout
            while time.monotonic() < deadline:  # its "d" (a missing one is not an error)
                lines = self._read_lines(reader, 1, deadline)
                if b"d" in lines:
                    break
                self.bytes_rejected += sum(len(line) + 1 for line in lines)
        else:
            self._write(sercom.encode_binary([(SET_SPEED, left, right)]))

    def version(self, timeout: float = 2.0) -> str:
        """The firmware's answer to ``V`` (the text after ``v,``); works in either mode."""
        self._discard_waiting()
        reader = sercom.LineReader()
        self._write(sercom.encode_ascii("V"))
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            for line in self._read_lines(reader, 1, deadline):
                if line.startswith(b"v,"):
                    self.resync(limit=0.2)  # the HW version line follows
                    return line[2:].decode("ascii", "replace")
                self.bytes_rejected += len(line) + 1
        raise LinkTimeoutError(f"{self.port}: no answer to V within {timeout:g} s (robot off, or not running "
                          f"the advanced sercom: selector position?)")


def probe_version(port: str, timeout: float = 2.0) -> str:
    """Open ``port``, ask ``V``, close; the version text (raises ``LinkError`` naming the port)."""
    link = SerialLink(port, timeout=min(timeout, 0.5))
    link.open()
    try:
        return link.version(timeout)
    finally:
        link.close()
