"""The sercom codec and the emulated robot's protocol, against the byte strings of EPUCK.md. ROS-free."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest

from epuck_bridge_pkg import sercom
from epuck_bridge_pkg.bridge import Odometry
from epuck_bridge_pkg.emulator import SercomDevice
from epuck_bridge_pkg.sercom import (
    GET_COUNTERS,
    GET_PROXIMITY,
    GET_SPEEDS,
    SET_COUNTERS,
    SET_SPEED,
    LineReader,
    SercomError,
)
from swarm_sim_pkg.core.epuck import EpuckModel


class FakeRobot:
    """A robot whose state is set by hand: the protocol is tested, not physics."""

    def __init__(self) -> None:
        self.wheels = (0, 0)
        self.count = (0, 0)
        self.prox = tuple(range(100, 108))
        self.polls = 0

    def set_speeds(self, left: int, right: int) -> None:
        self.wheels = (left, right)

    def speeds(self) -> tuple[int, int]:
        return self.wheels

    def counters(self) -> tuple[int, int]:
        return self.count

    def set_counters(self, left: int, right: int) -> None:
        self.count = (left, right)

    def proximity(self) -> tuple[int, ...]:
        return self.prox

    def polled(self) -> None:
        self.polls += 1


# -- codec ----------------------------------------------------------------------------------
def test_binary_codes_are_minus_the_letters() -> None:
    assert (SET_SPEED, SET_COUNTERS, GET_COUNTERS, GET_SPEEDS, GET_PROXIMITY) == (0xBC, 0xB0, 0xAF, 0xBB, 0xB2)
    for letter in "DPQEN":
        assert struct.unpack("b", bytes([sercom.binary_code(letter)]))[0] == -ord(letter)


def test_encode_binary_matches_epuck_md_example() -> None:
    for left, right in ((300, -300), (1000, 1000), (-1, 0), (32767, -32768)):
        want = b"\xBC" + struct.pack("<hh", left, right) + b"\xAF" + b"\x00"
        assert sercom.encode_binary([(SET_SPEED, left, right), (GET_COUNTERS,)]) == want
    assert sercom.encode_binary([(SET_COUNTERS, 5, -5)]) == b"\xB0\x05\x00\xfb\xff\x00"
    assert sercom.encode_binary([(GET_SPEEDS,), (GET_PROXIMITY,)]) == b"\xBB\xB2\x00"


@pytest.mark.parametrize("bad", [[(0x41,)], [(SET_SPEED, 1)], [(SET_SPEED, 1, 40000)], [(GET_COUNTERS, 3)]])
def test_encode_binary_rejects_bad_commands(bad: list[tuple[int, ...]]) -> None:
    with pytest.raises(SercomError):
        sercom.encode_binary(bad)


def test_decode_binary_in_request_order() -> None:
    codes = [SET_SPEED, GET_COUNTERS, GET_SPEEDS, GET_PROXIMITY]
    data = struct.pack("<hh", -2, 32767) + struct.pack("<hh", 5, 6) + struct.pack("<8h", *range(8))
    assert sercom.binary_reply_size(codes) == 24
    assert sercom.decode_binary(codes, data) == [(-2, 32767), (5, 6), tuple(range(8))]
    with pytest.raises(SercomError, match="expected 24 bytes, got 23"):
        sercom.decode_binary(codes, data[:-1])


def test_ascii_encode_and_parse() -> None:
    assert sercom.encode_ascii("D", 100, -100) == b"D,100,-100\r"
    assert sercom.encode_ascii("Q") == b"Q\r"
    assert sercom.parse_ascii(b"q,-5,32767", "Q", 2) == (-5, 32767)
    assert sercom.parse_ascii(b"d", "D", 0) == ()
    assert sercom.parse_ascii(b"v,Version 1.2.2 August 2008 GCtronic", "V", None) == ()
    for line, why in ((b"q,1", "expected 2 values"), (b"e,1,2", "start with 'q'"), (b"q,a,b", "not integers"),
                      (b"q,\xff,1", "not ASCII")):
        with pytest.raises(SercomError, match=why):
            sercom.parse_ascii(line, "Q", 2)


def test_line_reader_partial_reads_and_all_line_ends() -> None:
    r = LineReader()
    stream = b"\x0c\x07WELCOME to the SerCom\r\nq,1,2\r\nd\r\n\r\nz,Command not found\rn,1\n"
    got = [line for i in range(len(stream)) for line in r.feed(stream[i:i + 1])]  # one byte at a time
    assert got == [b"\x0c\x07WELCOME to the SerCom", b"q,1,2", b"d", b"z,Command not found", b"n,1"]
    assert sercom.is_banner(got[0]) and not any(sercom.is_banner(g) for g in got[1:])
    r.feed(b"x" * 300)  # no line end: dropped, the buffer stays bounded
    assert r.dropped_bytes == 300 and not r.buf


def test_clamp_speed() -> None:
    assert [sercom.clamp_speed(v) for v in (-5000, -1000, 0, 999, 1001)] == [-1000, -1000, 0, 999, 1000]


# -- counter wrap in the bridge's odometry -----------------------------------------------------
def test_odometry_unwraps_the_16_bit_counters() -> None:
    model = EpuckModel(wheel_radius_std=0.0, axle_std=0.0, slip_std=0.0)
    odo = Odometry(model)
    odo.resync((32700, 32700), t=0.0, wall=0.0)
    assert odo.update((32700 + 100 - 65536, 32700 + 100 - 65536), t=1.0, wall=1.0, slack=0.0)
    np.testing.assert_allclose(odo.pose[0], [100 * model.step_length, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(odo.twist, [100 * model.step_length, 0.0], atol=1e-12)
    # a jump no wheel can make in the time that passed is rejected, the reference is kept
    assert not odo.update((0, 0), t=1.1, wall=1.1, slack=0.0)
    np.testing.assert_array_equal(odo.ref, [32800, 32800])


def test_odometry_integrates_an_arc_like_the_simulator() -> None:
    model = EpuckModel(wheel_radius_std=0.0, axle_std=0.0, slip_std=0.0)
    state = model.init_state(np.zeros((1, 3)))
    odo = Odometry(model)
    odo.resync((0, 0), 0.0, 0.0)
    t = 0.0
    for _ in range(50):  # 5 s of a left-turning arc at 0.1 s per reading
        state = model.step(state, np.array([[0.05, 0.8]]), 0.1)
        t += 0.1
        c = state.counters[0]
        assert odo.update((int(c[0]), int(c[1])), t, t, slack=0.0)
    np.testing.assert_allclose(odo.pose[0], state.odom[0], atol=1e-12)


# -- the emulated robot's protocol ----------------------------------------------------------
def test_device_binary_set_speed_and_get_counters_in_one_request() -> None:
    robot = FakeRobot()
    robot.count = (-32768, 1234)
    dev = SercomDevice(robot)
    req = b"\xBC" + struct.pack("<hh", 300, -2000) + b"\xAF" + b"\x00"
    assert dev.feed(req) == struct.pack("<hh", -32768, 1234)
    assert robot.wheels == (300, -1000)  # clamped to the firmware's limit
    assert robot.polls == 1


def test_device_binary_request_in_pieces_replies_after_the_terminator() -> None:
    robot = FakeRobot()
    dev = SercomDevice(robot)
    req = b"\xBC" + struct.pack("<hh", 0, 256) + b"\xAF\xBB\xB2\xB0" + struct.pack("<hh", 7, 8) + b"\x00"
    # the speed argument 256 holds a 0x00 byte: it must not be taken for the terminator
    out = b"".join(dev.feed(req[i:i + 1]) for i in range(len(req) - 1))
    assert out == b""
    out = dev.feed(req[-1:])
    assert out == struct.pack("<hh", 0, 0) + struct.pack("<hh", 0, 256) + struct.pack("<8h", *robot.prox)
    assert robot.count == (7, 8)


def test_device_ascii_commands() -> None:
    robot = FakeRobot()
    dev = SercomDevice(robot, hw_version="HW version: test")
    assert dev.feed(b"D,100,-1500\r") == b"d\r\n"
    assert robot.wheels == (100, -1000)
    assert dev.feed(b"E\r") == b"e,100,-1000\r\n"
    robot.count = (-3, 32767)
    assert dev.feed(b"\r\nq\r") == b"q,-3,32767\r\n"  # leading line ends skipped, letter upper-cased
    assert dev.feed(b"P,10,-10\r") == b"p\r\n" and robot.count == (10, -10)
    assert dev.feed(b"N\r") == b"n," + b",".join(str(v).encode() for v in robot.prox) + b"\r\n"
    assert dev.feed(b"L,3,1\r") == b"l\r\n" and dev.leds[3] == 1
    assert dev.feed(b"L,9,2\r") == b"l\r\n" and dev.leds == [1, 1, 1, 0, 1, 1, 1, 1]
    assert dev.feed(b"S\r") == b"s\r\n" and robot.wheels == (0, 0) and dev.leds == [0] * 8
    assert dev.feed(b"V\r") == b"v,Version 1.2.2 August 2008 GCtronic\r\nHW version: test\r\n"
    assert dev.feed(b"X\r") == b"z,Command not found\r\n"
    assert dev.feed(b"D,abc,1\r") == b"z,Command not found\r\n"
    assert dev.feed(b"D,1") == b""  # incomplete: waits for the line end
    assert dev.feed(b"2,3\r") == b"d\r\n" and robot.wheels == (12, 3)


def test_device_mixed_ascii_and_binary_stream() -> None:
    robot = FakeRobot()
    dev = SercomDevice(robot)
    robot.count = (1, 2)
    out = dev.feed(b"Q\r\xAF\x00E\r")
    assert out == b"q,1,2\r\n" + struct.pack("<hh", 1, 2) + b"e,0,0\r\n"


# -- the emulator's proximity model, against the geometry worked out here ----------------------
def test_proximity_sees_a_wall_ahead_and_a_robot_in_its_cone() -> None:
    from epuck_bridge_pkg.emulator import proximity_readings

    r = 0.035
    # a robot at the origin facing +x, a wall 0.1 m ahead (arena 0.2 m wide, very tall)
    got = proximity_readings([0.0, 0.0, 0.0], np.zeros((0, 2)), r, (0.0, 0.0, 0.2, 10.0))
    for i, deg in ((0, -17.0), (7, 17.0), (1, -49.0), (6, 49.0)):
        a = math.radians(deg)
        gap = (0.1 - r * math.cos(a)) / math.cos(a)  # along the sensor's axis to the wall x = 0.1
        want = 40 + (3700 * math.exp(-gap / 0.008) if gap < 0.06 else 0.0)
        assert got[i] == round(want), (i, got[i], want)
    # behind, the wall x = -0.1 is 8 cm along the +-150 degree axes: out of reach; sideways 5 m
    assert (0.1 + r * math.cos(math.radians(150))) / -math.cos(math.radians(150)) > 0.06
    assert got[2:6] == (40, 40, 40, 40)
    # no walls in reach; another robot 9 cm ahead: a 2 cm gap in the front sensors' cones
    got = proximity_readings([0.0, 0.0, math.pi / 2], np.array([[0.0, 0.09]]), r, (0.0, 0.0, 10.0, 10.0))
    start = np.array([r * math.cos(math.pi / 2 - math.radians(17)), r * math.sin(math.pi / 2 - math.radians(17))])
    gap = math.hypot(*(np.array([0.0, 0.09]) - start)) - r
    assert got[0] == got[7] == round(40 + 3700 * math.exp(-gap / 0.008))
    assert got[2:6] == (40, 40, 40, 40)
