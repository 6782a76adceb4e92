"""A point-to-point link with delay and loss between two network namespaces, in user space.

Stands in for ``tc netem`` where the kernel has no ``sch_netem`` (this machine's: "Specified
qdisc kind is unknown"). Two TUN devices are made here, one moved into each namespace with the
other end's address as its peer, and a thread carries every IP packet from one to the other
after ``delay`` seconds, dropping each with probability ``loss`` (its own seeded generator).
The link carries unicast only (no multicast: DDS discovers over static peers on it).
"""

from __future__ import annotations

import fcntl
import heapq
import os
import select
import struct
import subprocess
import threading
import time
from types import TracebackType

import numpy as np

_TUNSETIFF = 0x400454CA
_IFF_TUN, _IFF_NO_PI = 0x0001, 0x1000


def _tun(name: str) -> int:
    fd = os.open("/dev/net/tun", os.O_RDWR | os.O_NONBLOCK)
    try:
        fcntl.ioctl(fd, _TUNSETIFF, struct.pack("16sH", name.encode(), _IFF_TUN | _IFF_NO_PI))
    except OSError:
        os.close(fd)
        raise
    return fd


class TunLink:
    """``with TunLink(((ns_a, if_a, ip_a), (ns_b, if_b, ip_b)), delay=0.005, loss=0.01):`` a link from
    ``ip_a`` in ``ns_a`` to ``ip_b`` in ``ns_b``. ``carried`` and ``dropped`` count packets."""

    def __init__(self, ends: tuple[tuple[str, str, str], tuple[str, str, str]], *, delay: float, loss: float,
                 seed: int = 0) -> None:
        if delay < 0.0 or not 0.0 <= loss < 1.0:
            raise ValueError(f"delay >= 0 and loss in [0, 1) expected, got {delay}, {loss}")
        self.ends, self.delay, self.loss = ends, delay, loss
        self.rng = np.random.default_rng(seed)
        self.carried = self.dropped = 0
        self._fds: list[int] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True, name="tun-link")

    def __enter__(self) -> TunLink:
        try:
            for (ns, itf, ip), (_, _, peer) in (self.ends, self.ends[::-1]):
                self._fds.append(_tun(itf))
                for args in (["link", "set", itf, "netns", ns], ["-n", ns, "addr", "add", ip, "peer", peer, "dev", itf],
                             ["-n", ns, "link", "set", itf, "up"]):
                    subprocess.run(["ip", *args], check=True, capture_output=True, timeout=20)
        except BaseException:
            self._close()
            raise
        self._thread.start()
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        self._close()

    def _close(self) -> None:
        for fd in self._fds:  # closing the last fd removes the device
            os.close(fd)
        self._fds.clear()

    def _run(self) -> None:
        queue: list[tuple[float, int, int, bytes]] = []  # (due, order, to fd, packet)
        order = 0
        other = {self._fds[0]: self._fds[1], self._fds[1]: self._fds[0]}
        while not self._stop.is_set():
            now = time.monotonic()
            while queue and queue[0][0] <= now:
                _, _, fd, pkt = heapq.heappop(queue)
                try:
                    os.write(fd, pkt)
                    self.carried += 1
                except OSError:  # the device is down (a namespace going away): the packet is lost
                    self.dropped += 1
            timeout = min(0.05, max(0.0, queue[0][0] - now)) if queue else 0.05
            ready, _, _ = select.select(list(other), [], [], timeout)
            for fd in ready:
                while True:
                    try:
                        pkt = os.read(fd, 65536)
                    except (BlockingIOError, OSError):
                        break
                    if self.rng.random() < self.loss:
                        self.dropped += 1
                        continue
                    order += 1
                    heapq.heappush(queue, (time.monotonic() + self.delay, order, other[fd], pkt))
