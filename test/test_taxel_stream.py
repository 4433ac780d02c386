"""The skin stream without ROS (imp_ros.core.skin.taxel_stream): frames of a simulated device → calibrated
taxels in the world frame, stamped when sensed; every bad input dropped and counted, the stream going on;
stale when the frames stop; the tare from recent frames."""

from __future__ import annotations

import math
import zlib

import numpy as np
import pytest

from imp_ros import paths
from imp_ros.core.skin.calibration import TareRefused, from_si, load_calibration
from imp_ros.core.skin.layout import default_layout_path, load_layout
from imp_ros.core.skin.protocol import STATUS_FAULT, SkinFrame, encode_frame
from imp_ros.core.skin.taxel_kinematics import TaxelKinematics
from imp_ros.core.skin.taxel_stream import (
    STATUS_CONTACT,
    STATUS_NEAR,
    STATUS_VALID,
    StreamError,
    StreamParams,
    TaxelStream,
    arrival_estimate,
    joint_index,
)

OFFSET = 1234.5  # s, ROS time at device time 0
DRIFT = 50e-6  # the device clock runs 50 ppm slow: t = d (1 + DRIFT) + OFFSET
LATENCY = 0.0002  # s, the stream's transport_latency: the least sensing-to-arrival delay
T0 = 1300.0  # s, ROS time of the first tick (device time ≈ 65.5 s)
ROBOT_JOINTS = ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint",
                "wrist_3_joint")


@pytest.fixture(scope="module")
def layout():
    return load_layout(default_layout_path())


@pytest.fixture(scope="module")
def calibration():
    return load_calibration(paths.repo_root() / "config" / "skin" / "calibration.yaml")


@pytest.fixture
def stream(layout, calibration, robot) -> TaxelStream:
    return TaxelStream(layout, calibration, robot, StreamParams(transport_latency=LATENCY))


def joints(t: float) -> np.ndarray:
    """The arm's joint positions [rad] at ROS time t: linear in t, so interpolation is exact."""
    return np.array([0.1, -1.2, 1.5, -1.9, -1.57, 0.0]) + 0.2 * (t - T0) * np.array([1.0, -0.5, 0.3, 0.7, 1.0, -1.0])


class Device:
    """A simulated skin controller: its clock reads d = (t − offset) / (1 + DRIFT) at ROS time t [s]."""

    def __init__(self, layout, calibration) -> None:
        self.layout, self.calibration = layout, calibration
        self.offset = OFFSET  # s
        self.sequence = 0
        self.proximity = np.full(layout.count, np.inf)  # m
        self.force = np.zeros(layout.count)  # N
        self.status = np.zeros(layout.count, np.uint8)

    def skin_frame(self, t: float, count: int | None = None) -> SkinFrame:
        """The next frame sensed at ROS time t [s], of the first ``count`` taxels (default: all)."""
        raw_p, raw_f = from_si(self.calibration, self.proximity, self.force, self.layout.proximity_range)
        n = self.layout.count if count is None else count
        frame = SkinFrame(self.sequence, (t - self.offset) / (1.0 + DRIFT), raw_p[:n], raw_f[:n], self.status[:n])
        self.sequence += 1
        return frame

    def frame(self, t: float) -> bytes:
        """The next frame's bytes, sensed at ROS time t [s]."""
        return encode_frame(self.skin_frame(t))


def run(stream: TaxelStream, device: Device, start: float, duration: float, jitter=None,
        joint_states: bool = True) -> list[tuple[float, object]]:
    """Joint states at 1 kHz (one just before ``start`` too) and frames at 200 Hz from ``start`` [s] for
    ``duration`` [s]; each frame arrives LATENCY (+ ``jitter(k)``) after it was sensed, and is handled at
    once (steady time = arrival time). (sensed time, reading or None) per frame."""
    out = []
    if joint_states:
        stream.add_joint_state(start - 0.001, ROBOT_JOINTS, joints(start - 0.001))
    for k in range(int(round(duration * 1000))):
        t = start + k * 0.001
        if joint_states:
            stream.add_joint_state(t, ROBOT_JOINTS, joints(t))
        if k % 5 == 0:
            arrival = t + LATENCY + (0.0 if jitter is None else jitter(k))
            out.append((t, stream.receive_datagram(device.frame(t), arrival, arrival)))
    return out


def with_crc(body: bytes) -> bytes:
    """``body`` (a frame without its CRC) with a correct CRC appended."""
    return body + zlib.crc32(body).to_bytes(4, "little")


# --- values, stamps, positions -------------------------------------------------------------------


def test_robot_joint_names_are_the_test_order(robot):
    assert tuple(robot.joint_names) == ROBOT_JOINTS


def test_si_values_round_trip_through_the_device_counts_within_quantisation(stream, layout, calibration):
    device = Device(layout, calibration)
    rng = np.random.default_rng(1)
    device.proximity = rng.uniform(0.0, 0.09, layout.count)
    device.proximity[::5] = np.inf
    device.force = np.where(rng.random(layout.count) < 0.3, rng.uniform(0.5, 15.0, layout.count), 0.0)
    readings = [r for _, r in run(stream, device, T0, 0.1)]
    reading = readings[-1]
    assert reading is not None and np.array_equal(reading.ids, layout.ids)
    finite = np.isfinite(device.proximity)
    assert np.all(np.isinf(reading.proximity[~finite]))
    quantum = calibration.proximity_gain[finite] * 0.51
    assert np.all(np.abs(reading.proximity[finite] - device.proximity[finite]) <= quantum)
    assert np.all(np.abs(reading.force - device.force) <= calibration.force_gain * 0.51)
    assert np.all(reading.status & STATUS_VALID)
    assert np.array_equal((reading.status & STATUS_NEAR) != 0, finite)
    assert np.array_equal((reading.status & STATUS_CONTACT) != 0, device.force > 0)
    contacts = reading.contacts()
    assert np.array_equal(contacts.ids, layout.ids[device.force > 0])
    assert contacts.positions.shape == (contacts.ids.size, 3)
    level = np.abs(reading.normals[:, 2]) <= np.sin(np.radians(45.0))
    sensing = reading.sensing(np.radians(45.0))
    assert np.array_equal(sensing.ids, layout.ids[(device.force > 0) | (finite & level)])
    assert (finite & ~level).any() and (finite & level).any(), "steep rays seeing something are left out, level ones kept"


def test_stamps_are_the_sensed_time_through_the_device_offset_and_drift(stream, layout, calibration):
    device = Device(layout, calibration)
    rng = np.random.default_rng(2)
    jitter = lambda k: 0.0 if k % 50 == 0 else float(rng.exponential(0.5e-3))  # noqa: E731
    results = run(stream, device, T0, 6.0, jitter)
    errors = np.array([r.stamp - t for t, r in results])
    assert np.all(np.abs(errors) < DRIFT * 6.0 + 1e-6), "before the fit: drift 0, least a − d"
    assert np.max(np.abs(errors[-200:])) < 5e-6, "once the envelope is fit, stamps are the sensed times"
    health = stream.health(T0 + 6.0)
    assert health.values["alignment_ready"] is True
    assert abs(health.values["alignment_drift_ppm"] - DRIFT * 1e6) < 1.0


def test_arrival_estimate_is_the_later_of_the_clock_and_the_advanced_joint_state():
    assert arrival_estimate(10.000, 10.002, 5.0, 5.0005) == pytest.approx(10.0025)  # sim time: the clock lags
    assert arrival_estimate(10.010, 10.002, 5.0, 5.0005) == 10.010  # system time: the clock is later
    assert arrival_estimate(10.000, -math.inf, -math.inf, 5.0) == 10.000  # no joint state yet
    assert arrival_estimate(10.000, 10.002, -math.inf, 5.0) == 10.000  # its arrival time unknown


def test_under_sim_time_a_lagging_clock_does_not_make_stamps_early(stream, layout, calibration):
    """Sim time as in the graph: /clock and joint states every 2 ms, reaching the bridge 0.4 ms after the
    UDP frame of the same instant; frames at 200 Hz sent with the state of their period's end. The node
    clock read at a frame's arrival is then the previous tick, 2 ms old."""
    device = Device(layout, calibration)
    dds = 0.0004  # s, joint state / clock delivery after the frame's arrival
    errors = []
    for k in range(3000):  # 6 s at 2 ms
        t = T0 + k * 0.002  # the state instant; frames sensed at 5 ms multiples are sent with it
        wall = t + 10.0  # steady clock of this instant (any offset)
        sensed = [s for s in (t - 0.001, t) if round(s * 1000) % 5 == 0]
        for ts in sensed:
            reading = stream.receive_datagram(device.frame(ts), t - 0.002, wall + LATENCY)  # clock: the previous tick
            if reading is not None:
                errors.append(reading.stamp - ts)
        stream.add_joint_state(t, ROBOT_JOINTS, joints(t), wall + dds)
    settled = np.abs(np.array(errors[-200:]))
    assert len(errors) > 1100
    assert settled.max() < dds + LATENCY + 1e-4, "stamps within the joint states' delivery time, not a /clock period"


def test_under_sim_time_frames_arriving_during_a_stall_are_not_fed_to_the_alignment(layout, calibration, robot):
    """A stall: the bridge gets no joint state (nor /clock) for 50 ms while frames queue up; when it runs
    again it reads them all with the stale clock. Those arrivals are guesses: with max_clock_age they
    are stamped from the estimate so far, and do not pull it."""
    stream = TaxelStream(layout, calibration, robot, StreamParams(transport_latency=0.0, max_clock_age=0.004))
    device = Device(layout, calibration)
    errors = []
    for k in range(5000):  # 10 s at 2 ms
        t = T0 + k * 0.002
        wall = t + 10.0
        stalled = k % 1000 >= 975  # the last 50 ms of every 2 s
        if round(t * 1000) % 5 == 0:
            if stalled:
                clock, steady = T0 + (k - k % 1000 + 974) * 0.002, wall  # the clock stopped at the stall's start
            else:
                clock, steady = t, wall + 1e-5
            reading = stream.receive_datagram(device.frame(t), clock, steady)
            if reading is not None and k > 1500:
                errors.append(reading.stamp - t)
        if not stalled:
            stream.add_joint_state(t, ROBOT_JOINTS, joints(t), wall)
    assert stream.counters.stale_clock >= 20
    assert np.max(np.abs(errors)) < 0.1e-3


def test_world_positions_are_the_taxel_kinematics_at_the_interpolated_joint_state(stream, layout, calibration, robot):
    device = Device(layout, calibration)
    results = run(stream, device, T0, 0.2, jitter=lambda k: 0.0003 * (k % 3))
    kinematics = TaxelKinematics(layout, robot)
    for t, reading in results[5:]:
        positions, normals = kinematics.world_taxels(joints(min(reading.stamp, t)))  # held past the newest state
        np.testing.assert_allclose(reading.positions, positions, atol=1e-9)
        np.testing.assert_allclose(reading.normals, normals, atol=1e-9)
    moved = np.linalg.norm(results[-1][1].positions - results[5][1].positions, axis=1).max()
    assert moved > 0.01, "the arm moves: positions must follow it"


def test_a_reading_carries_the_joint_state_interpolated_at_its_stamp(stream, layout, calibration):
    rate = np.array([0.3, -0.1, 0.2, 0.0, 0.5, -0.4])  # rad/s at T0, T0 + 2 ms: 2×, 3× that
    assert stream.add_joint_state(T0, ROBOT_JOINTS, joints(T0), velocities=2.0 * rate)
    assert stream.add_joint_state(T0 + 0.002, ROBOT_JOINTS, joints(T0 + 0.002), velocities=3.0 * rate)
    reading = stream.receive_datagram(Device(layout, calibration).frame(T0 + 0.001), T0 + 0.001 + LATENCY, 0.0)
    np.testing.assert_allclose(reading.joint_positions, joints(reading.stamp), atol=1e-12)
    weight = (reading.stamp - T0) / 0.002
    np.testing.assert_allclose(reading.joint_velocities, (2.0 + weight) * rate, atol=1e-12)
    assert not stream.add_joint_state(T0 + 0.003, ROBOT_JOINTS, joints(T0 + 0.003), velocities=rate[:5])
    assert not stream.add_joint_state(T0 + 0.003, ROBOT_JOINTS, joints(T0 + 0.003), velocities=rate * np.nan)


def test_without_velocities_in_the_joint_states_a_reading_has_none(stream, layout, calibration):
    for t in (T0, T0 + 0.002):
        assert stream.add_joint_state(t, ROBOT_JOINTS, joints(t))
    reading = stream.receive_datagram(Device(layout, calibration).frame(T0 + 0.001), T0 + 0.001 + LATENCY, 0.0)
    assert reading.joint_velocities is None and reading.joint_positions is not None


def test_joint_states_in_another_order_are_reordered_by_name(stream, layout, calibration, robot):
    order = [3, 0, 5, 1, 4, 2]
    names = [ROBOT_JOINTS[i] for i in order] + ["gripper_joint"]
    q = joints(T0)
    assert stream.add_joint_state(T0, names, list(q[order]) + [float("nan")])  # another joint's NaN is not ours
    assert stream.add_joint_state(T0 + 0.002, names, list(q[order]) + [0.0])
    reading = stream.receive_datagram(Device(layout, calibration).frame(T0 + 0.001), T0 + 0.001 + LATENCY, 0.0)
    np.testing.assert_allclose(reading.positions, TaxelKinematics(layout, robot).world_taxels(q)[0], atol=1e-9)


def test_bad_joint_states_are_refused_and_counted(stream):
    q = joints(T0)
    assert stream.add_joint_state(T0, ROBOT_JOINTS, q)
    assert not stream.add_joint_state(T0 + 1, ROBOT_JOINTS[:5], q[:5])  # a joint missing
    assert not stream.add_joint_state(T0 + 1, ROBOT_JOINTS, q[:5])  # fewer positions than names
    assert not stream.add_joint_state(T0 + 1, ROBOT_JOINTS + ROBOT_JOINTS[:1], list(q) + [0.0])  # a name twice
    assert not stream.add_joint_state(T0 + 1, ROBOT_JOINTS, np.where(np.arange(6) == 2, np.nan, q))
    assert not stream.add_joint_state(math.inf, ROBOT_JOINTS, q)
    assert stream.counters.bad_joint_states == 5
    assert not stream.add_joint_state(T0, ROBOT_JOINTS, q)  # re-sent
    assert stream.counters.joint_states_out_of_order == 1
    assert stream.add_joint_state(T0 - 5.0, ROBOT_JOINTS, q)  # the clock restarted: history starts afresh
    assert stream.counters.joint_clock_resets == 1


def test_joint_index_finds_each_robot_joint_or_none():
    assert joint_index(["b", "a", "c"], ["a", "b"]).tolist() == [1, 0]
    assert joint_index(["a"], ["a", "b"]) is None
    assert joint_index(["a", "b", "a"], ["a", "b"]) is None


# --- bad input -----------------------------------------------------------------------------------


def test_each_bad_kind_is_counted_and_the_stream_goes_on(stream, layout, calibration):
    device = Device(layout, calibration)
    run(stream, device, T0, 0.05)
    t = T0 + 0.05
    stream.add_joint_state(t, ROBOT_JOINTS, joints(t))
    good = device.frame(t)
    bad = {
        "bad_start": b"\x00" + good[1:],
        "truncated": good[:-1],
        "oversized": good + b"\x00",
        "bad_version": good[:2] + b"\x02" + good[3:],
        "too_many_taxels": good[:16] + (2000).to_bytes(2, "little") + good[18:],
        "bad_crc": good[:30] + bytes([good[30] ^ 0x40]) + good[31:],
    }
    for data in bad.values():
        assert stream.receive_datagram(data, t + LATENCY, t) is None
    assert stream.receive_datagram(good, t + LATENCY, t) is not None
    assert stream.receive_datagram(good, t + LATENCY, t) is None  # the same datagram again
    assert stream.receive_datagram(encode_frame(device.skin_frame(t, count=10)), t + LATENCY, t) is None
    impossible = bytearray(device.frame(t))
    force_3 = 18 + 2 * layout.count + 2 * 3  # byte offset of taxel 3's raw force
    impossible[force_3 : force_3 + 2] = (0x1000).to_bytes(2, "little")
    marked = stream.receive_datagram(with_crc(bytes(impossible[:-4])), t + LATENCY, t)
    assert marked is not None and not marked.status[3] & STATUS_VALID and math.isnan(marked.force[3])
    faulty = device.skin_frame(t)
    faulty.status[7] = STATUS_FAULT
    faulted = stream.receive_datagram(encode_frame(faulty), t + LATENCY, t)
    assert faulted is not None and faulted.status[7] == 0 and math.isnan(faulted.proximity[7])
    values = stream.health(t).values
    for kind in [*bad, "count_mismatch", "duplicates", "impossible_counts"]:
        assert values[kind] == 1, kind
    assert values["invalid_taxels"] == 2 and values["lost"] == 1  # the frame of the wrong count
    later = [r for _, r in run(stream, device, t + 0.005, 0.05)]
    assert all(r is not None for r in later), "the stream goes on after the bad frames"


def test_duplicated_and_out_of_order_frames_are_dropped(stream, layout, calibration):
    device = Device(layout, calibration)
    run(stream, device, T0, 0.05)
    t = T0 + 0.05
    stream.add_joint_state(t, ROBOT_JOINTS, joints(t))
    first, second = device.frame(t - 0.001), device.frame(t)
    assert stream.receive_datagram(second, t + LATENCY, t).sequence == device.sequence - 1
    assert stream.receive_datagram(first, t + LATENCY, t) is None
    assert stream.receive_datagram(second, t + LATENCY, t) is None
    values = stream.health(t).values
    assert (values["late"], values["duplicates"], values["lost"]) == (1, 1, 1)
    assert values["alignment_resets"] == 0, "dropped frames never reach the clock estimate"


def test_a_device_restart_re_bases_the_clock_map(stream, layout, calibration):
    device = Device(layout, calibration)
    run(stream, device, T0, 3.0)
    device.sequence, device.offset = 0, T0 + 3.0 - 0.01  # rebooted: its clock restarts from 10 ms
    results = run(stream, device, T0 + 3.0, 0.1)
    assert all(r is not None and abs(r.stamp - t) < DRIFT * 0.1 + 1e-6 for t, r in results)
    assert stream.health(T0 + 3.1).values["restarts"] == 1


def test_frames_without_a_joint_state_at_their_stamp_are_dropped_and_counted(stream, layout, calibration):
    device = Device(layout, calibration)
    assert all(r is None for _, r in run(stream, device, T0, 0.1, joint_states=False))
    assert all(r is not None for _, r in run(stream, device, T0 + 0.1, 0.1))
    held, *late = run(stream, device, T0 + 0.2, 0.1, joint_states=False)
    assert held[1] is not None, "1 ms after the newest state: held"
    assert all(r is None for _, r in late), "more than max_extrapolation after it: no joint state"
    assert stream.counters.no_joint_state == 20 + 19
    assert stream.counters.readings == 21


def test_frames_before_the_ros_clock_starts_are_dropped_and_counted(stream, layout, calibration):
    assert stream.receive_datagram(Device(layout, calibration).frame(T0), 0.0, 0.0) is None
    assert stream.counters.no_clock == 1


def test_serial_stream_split_at_arbitrary_points_gives_every_frame(stream, layout, calibration, robot):
    device = Device(layout, calibration)
    rng = np.random.default_rng(3)
    reference = TaxelStream(layout, calibration, robot, StreamParams(transport_latency=LATENCY))
    for s in (stream, reference):
        for t in T0 - 0.01 + 0.001 * np.arange(250):
            s.add_joint_state(t, ROBOT_JOINTS, joints(t))
    data, sent, expected = bytearray(), [], []  # sent: (end offset, sensed time) of each frame
    for k in range(40):
        t = T0 + k * 0.005
        frame = device.frame(t)
        expected.append(reference.receive_datagram(frame, t + LATENCY, t))
        data += frame
        sent.append((len(data), t))
        data += rng.integers(0, 256, int(rng.integers(0, 30)), dtype=np.uint8).tobytes()  # garbage between
    cuts = np.sort(rng.integers(0, len(data), 60))
    readings = []
    for begin, end in zip(np.r_[0, cuts], np.r_[cuts, len(data)]):
        arrival = max([t for offset, t in sent if offset <= end], default=T0) + LATENCY
        readings += stream.receive_stream(bytes(data[begin:end]), arrival, arrival)
    assert [r.sequence for r in readings] == list(range(40))
    for ours, theirs in zip(readings, expected):
        np.testing.assert_array_equal(ours.force, theirs.force)
        np.testing.assert_array_equal(ours.status, theirs.status)
        assert theirs.stamp - 0.005 <= ours.stamp <= theirs.stamp + 0.005  # a frame waits at most one period
        np.testing.assert_allclose(ours.positions, theirs.positions, atol=2e-3)


# --- stale, tare, health -------------------------------------------------------------------------


def test_stale_after_stale_timeout_with_the_last_values_flagged_not_valid(stream, layout, calibration):
    device = Device(layout, calibration)
    device.force[4] = 3.0
    assert stream.stale(0.0) and stream.stale_reading() is None
    last = run(stream, device, T0, 0.1)[-1][1]
    steady = T0 + 0.095 + LATENCY
    assert not stream.stale(steady + 0.099)
    assert stream.stale(steady + 0.101)
    stale = stream.stale_reading()
    assert stale.stale and not last.stale
    assert stale.stamp == last.stamp and stale.sequence == last.sequence
    assert np.all(stale.status == 0) and last.status[4] & STATUS_CONTACT
    np.testing.assert_array_equal(stale.force, last.force)
    health = stream.health(steady + 0.2)
    assert health.stale and health.values["stale"] is True


def test_tare_re_zeroes_the_force_offsets_when_nothing_touches(stream, layout, calibration):
    device = Device(layout, calibration)
    device.force[:] = 0.1  # drifted zero: every taxel reads 0.1 N unloaded
    run(stream, device, T0, 0.6)
    result = stream.tare(T0 + 0.6)
    assert result.frames == 100 and result.taxels == layout.count
    assert stream.counters.tares == 1
    reading = run(stream, device, T0 + 0.6, 0.01)[-1][1]
    assert np.all(reading.force < calibration.force_gain)  # within one count of 0 N


def test_tare_is_refused_naming_the_pressed_taxel(stream, layout, calibration):
    device = Device(layout, calibration)
    device.force[12] = 2.0
    run(stream, device, T0, 0.5)
    with pytest.raises(TareRefused) as refusal:
        stream.tare(T0 + 0.5)
    assert refusal.value.reason == "touched" and refusal.value.taxel_ids == (int(layout.ids[12]),)
    assert str(layout.ids[12]) in str(refusal.value)
    assert stream.calibration is calibration and stream.counters.tares_refused == 1


def test_tare_is_refused_when_the_frames_stopped(stream, layout, calibration):
    run(stream, Device(layout, calibration), T0, 0.5)
    with pytest.raises(TareRefused, match="too few samples"):
        stream.tare(T0 + 2.0)


def test_health_counts_new_errors_and_the_frame_rate_per_call(stream, layout, calibration):
    device = Device(layout, calibration)
    run(stream, device, T0, 0.5)
    stream.health(T0 + 0.5)
    stream.receive_datagram(b"\xa5", T0 + 0.5, T0 + 0.5)
    run(stream, device, T0 + 0.5, 1.0)
    health = stream.health(T0 + 1.5)
    assert health.new_errors == 1 and not health.stale
    assert health.frame_rate == pytest.approx(200.0)
    stream.record_latency(0.001)
    assert stream.health(T0 + 1.5).new_errors == 0
    assert stream.health(T0 + 1.5).values["latency_p99_ms"] == pytest.approx(1.0)


def test_bad_stream_settings_are_refused():
    with pytest.raises(StreamError, match="stale_timeout"):
        StreamParams(stale_timeout=0.0)
    with pytest.raises(StreamError, match="contact_force_threshold"):
        StreamParams(contact_force_threshold=-1.0)
