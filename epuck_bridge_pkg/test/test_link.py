"""The serial link against the emulated robot over real pseudo-terminals (no ROS)."""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from epuck_bridge_pkg.emulator import PtyPort, PtyServer, SercomDevice, WallClockRobot
from epuck_bridge_pkg.link import BadReplyError, LinkError, LinkLostError, LinkTimeoutError, SerialLink
from epuck_bridge_pkg.robots import RobotsFileError, check_ports, load_robots_file


@pytest.fixture
def served(tmp_path: Path) -> Iterator[tuple[PtyServer, PtyPort, WallClockRobot]]:
    robot = WallClockRobot()
    server = PtyServer().start()
    port = PtyPort(tmp_path / "epuck_0", SercomDevice(robot), banner_delay=0.05)
    server.add(0, port)
    deadline = time.monotonic() + 5
    while not (tmp_path / "epuck_0").exists() and time.monotonic() < deadline:
        time.sleep(0.01)
    yield server, port, robot
    server.stop()


def _call(server: PtyServer, fn: object) -> None:
    import threading

    done = threading.Event()
    server.call(fn)  # type: ignore[arg-type]
    server.call(done.set)
    assert done.wait(5)


def _wait_written(server: PtyServer, port: PtyPort, timeout: float = 5.0) -> None:
    """Until the emulated robot has written every reply and banner it had due (an event, not a
    sleep: a loaded machine only makes it come later)."""
    deadline = time.monotonic() + timeout
    box: list[bool] = []
    while True:
        _call(server, lambda: box.append(not port.pending))
        if box[-1]:
            return
        assert time.monotonic() < deadline, "the emulator never wrote what it had due"
        time.sleep(0.01)


@pytest.mark.parametrize("mode", ["binary", "ascii"])
def test_exchange_sets_speeds_and_reads_counters(served: tuple[PtyServer, PtyPort, WallClockRobot], mode: str) -> None:
    server, port, robot = served
    link = SerialLink(str(port.link), mode=mode, timeout=0.5)
    link.open()
    assert link.version().startswith("Version 1.2.2")
    t0 = time.monotonic()
    counters, rtt = link.exchange(400, -200)
    assert robot.wheels == (400, -200) and 0 < rtt <= time.monotonic() - t0  # the exchange's own time
    time.sleep(0.3)
    counters, _ = link.exchange(0, 0)
    c = robot.counters()
    assert counters == c and c[0] >= 400 * 0.3 - 1 and c[1] <= -200 * 0.3 + 1  # at least 0.3 s at 400 / -200 steps/s
    _wait_written(server, port)  # the banner came 50 ms after the open: never taken for a reply
    assert link.exchange(0, 0)[0] == c
    link.close()


def test_garbage_in_front_of_a_reply_is_rejected_and_the_stream_resynchronised(
        served: tuple[PtyServer, PtyPort, WallClockRobot]) -> None:
    server, port, robot = served
    link = SerialLink(str(port.link), timeout=0.5)
    link.open()
    link.version()
    _wait_written(server, port)  # after the banner
    good = link.exchange(0, 0)[0]
    for n in (1, 3, 4, 8, 11):  # 4 and 8 bytes: as long as a counters field / the whole reply
        _call(server, lambda n=n: setattr(port, "corrupt", n))
        before = link.bytes_rejected
        with pytest.raises(BadReplyError):
            link.exchange(0, 0)
        assert link.bytes_rejected >= before + n
        _call(server, lambda: setattr(port, "corrupt", 0))
        assert link.exchange(0, 0)[0] == good  # aligned again at once
    assert robot.counters() == good


def test_late_reply_times_out_then_is_discarded(served: tuple[PtyServer, PtyPort, WallClockRobot]) -> None:
    server, port, robot = served
    link = SerialLink(str(port.link), timeout=0.1)
    link.open()
    link.version()
    _wait_written(server, port)  # after the banner
    link.exchange(0, 0)
    _call(server, lambda: setattr(port, "delay", 0.3))
    with pytest.raises(LinkTimeoutError):
        link.exchange(100, 100)
    _call(server, lambda: setattr(port, "delay", 0.0))
    _wait_written(server, port)  # the late reply has arrived, before the next request
    counters, _ = link.exchange(0, 0)
    assert counters == robot.counters()
    assert link.bytes_rejected >= 8


def test_vanished_device_and_reopen_by_path(served: tuple[PtyServer, PtyPort, WallClockRobot]) -> None:
    server, port, _ = served
    link = SerialLink(str(port.link), timeout=0.2)
    link.open()
    link.exchange(0, 0)
    old = port.link.resolve()
    _call(server, port.drop)
    with pytest.raises(LinkLostError):
        link.exchange(0, 0)
    assert not link.is_open
    with pytest.raises(LinkError, match="no such device"):
        link.open()
    _call(server, port.restore)
    link.open()  # the same path, now a new pseudo-terminal
    assert link.version().startswith("Version")
    assert port.link.exists() and port.opens == 2
    del old


def test_busy_port_is_named(served: tuple[PtyServer, PtyPort, WallClockRobot]) -> None:
    _, port, _ = served
    first = SerialLink(str(port.link))
    first.open()
    with pytest.raises(LinkError, match=f"{port.link}: busy"):
        SerialLink(str(port.link)).open()
    first.close()


def test_robots_file_checks(tmp_path: Path, served: tuple[PtyServer, PtyPort, WallClockRobot]) -> None:
    server, port, _ = served
    f = tmp_path / "robots.yaml"
    f.write_text(f"0: {port.link}\n1: {tmp_path}/nothing\n")
    with pytest.raises(RobotsFileError, match=r"no such device for 1: .*nothing"):
        load_robots_file(f, [0, 1])
    with pytest.raises(RobotsFileError, match="entry 1: unknown robot id"):
        load_robots_file(f, [0])
    with pytest.raises(RobotsFileError, match="no device for robot"):
        load_robots_file(f, [0, 1, 2], check_devices=False)
    f.write_text("zero: /dev/x\n")
    with pytest.raises(RobotsFileError, match="must be an integer"):
        load_robots_file(f, [0])
    f.write_text(f"0: {port.link}\n1: {port.link}\n")
    with pytest.raises(RobotsFileError, match="both name"):
        load_robots_file(f, [0, 1])
    with pytest.raises(RobotsFileError, match="entries 0 and 1: both name"):  # named before the missing ones
        load_robots_file(f, [0, 1, 2, 3], check_devices=False)
    f.write_text(f"0: {port.link}\n0: /dev/other\n")  # PyYAML alone keeps the last silently
    with pytest.raises(RobotsFileError, match=r"not valid YAML: line 2: key 0 is given twice \(first on line 1\)"):
        load_robots_file(f, [0])
    f.write_text(f"0: {port.link}\n")
    assert load_robots_file(f, [0]) == {0: str(port.link)}
    assert check_ports({0: str(port.link)}, timeout=2.0)[0] == "Version 1.2.2 August 2008 GCtronic"
    _call(server, lambda: setattr(port, "muted", True))  # a robot that is on the line but does not answer
    res = check_ports({0: str(port.link), 1: str(tmp_path / "gone")}, timeout=0.5)
    assert isinstance(res[0], LinkTimeoutError) and "no answer to V" in str(res[0])
    assert isinstance(res[1], LinkError) and "no such device" in str(res[1])
