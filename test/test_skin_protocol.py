"""TacSuit wire protocol (imp_ros.core.skin.protocol, docs/tacsuit_protocol.md): frames round-trip,
the spec's example and tables match the code, the encoder refuses what the format cannot carry, and
the decoder counts every bad input, in exactly the counter the spec names, without ever raising, on
datagrams and on a resynchronising byte stream (hypothesis fuzz over more than 10,000 mutated frames).
"""

from __future__ import annotations

import re
import struct
import zlib
from dataclasses import fields

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from imp_ros import paths
from imp_ros.core.skin import protocol
from imp_ros.core.skin.protocol import (
    MAX_FRAME_SIZE,
    MAX_TAXELS,
    PROXIMITY_NONE,
    RAW_MAX,
    REJECT_KINDS,
    STATUS_FAULT,
    STATUS_FORCE_SATURATED,
    STATUS_PROXIMITY_SATURATED,
    DecoderCounters,
    FrameDecoder,
    ProtocolError,
    SkinFrame,
    encode_frame,
)

SPEC = (paths.repo_root() / "docs" / "tacsuit_protocol.md").read_text()


def fuzz(max_examples: int) -> settings:
    """Reproducible hypothesis settings: derandomized, no example database, no deadline."""
    return settings(max_examples=max_examples, deadline=None, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.too_slow])


# --- helpers written from the spec, independent of the codec --------------------------------------


def forge(sequence: int, time_us: int, proximity, force, status, version: int = 1, count: int | None = None) -> bytes:
    """A frame laid out as the spec's table says, with a correct CRC (any values, even impossible ones)."""
    n = len(status)
    body = b"\xa5\x5a" + struct.pack("<BBIQH", version, 0, sequence, time_us, n if count is None else count)
    body += struct.pack(f"<{n}H{n}H{n}B", *proximity, *force, *status)
    return body + struct.pack("<I", zlib.crc32(body))


def spec_verdict(data: bytes) -> str:
    """The counter the spec's receiver-rules table names for the datagram ``data`` (no layout count)."""
    if len(data) >= 2 and data[:2] != b"\xa5\x5a":
        return "bad_start"
    if len(data) < 18:
        return "truncated"
    if data[2] != 1:
        return "bad_version"
    count = int.from_bytes(data[16:18], "little")
    if count > 1024:
        return "too_many_taxels"
    if len(data) != 22 + 5 * count:
        return "truncated" if len(data) < 22 + 5 * count else "oversized"
    if zlib.crc32(data[:-4]) != int.from_bytes(data[-4:], "little"):
        return "bad_crc"
    return "frames_ok"


def random_frame(taxels: int, seed: int, sequence: int = 0, time_us: int = 0) -> SkinFrame:
    """A valid frame: counts anywhere in 0..RAW_MAX, a fifth of the proximities PROXIMITY_NONE, any defined status."""
    rng = np.random.default_rng(seed)
    proximity = rng.integers(0, RAW_MAX + 1, taxels).astype(np.uint16)
    proximity[rng.random(taxels) < 0.2] = PROXIMITY_NONE
    force = rng.integers(0, RAW_MAX + 1, taxels).astype(np.uint16)
    status = rng.integers(0, protocol.STATUS_DEFINED + 1, taxels).astype(np.uint8)
    return SkinFrame(sequence, time_us / 1e6, proximity, force, status)


def assert_same(frame: SkinFrame, other: SkinFrame) -> None:
    assert frame.sequence == other.sequence
    assert frame.device_time == other.device_time
    for name in ("raw_proximity", "raw_force", "status", "valid"):
        np.testing.assert_array_equal(getattr(frame, name), getattr(other, name), err_msg=name)


def only_counter(counters: DecoderCounters) -> str:
    """The name of the one reject counter at 1 (all the others, and frames_ok, at 0)."""
    nonzero = {name: getattr(counters, name) for name in REJECT_KINDS + ("frames_ok",) if getattr(counters, name)}
    assert len(nonzero) == 1 and set(nonzero.values()) == {1}, nonzero
    return next(iter(nonzero))


@st.composite
def frames(draw, max_taxels: int = MAX_TAXELS) -> SkinFrame:
    taxels = draw(st.one_of(st.integers(0, max_taxels), st.sampled_from([0, 1, max_taxels])))
    return random_frame(taxels, draw(st.integers(0, 2**32 - 1)), draw(st.integers(0, 2**32 - 1)),
                        draw(st.integers(0, 2**51 - 1)))


# --- round trip ---------------------------------------------------------------------------------


@fuzz(200)
@given(frame=frames())
def test_round_trip_frames_written_parse_to_the_same_values(frame: SkinFrame):
    data = encode_frame(frame)
    assert data == forge(frame.sequence, round(frame.device_time * 1e6), frame.raw_proximity, frame.raw_force,
                         frame.status)
    decoder = FrameDecoder(expected_taxels=frame.count)
    assert_same(decoder.decode_datagram(data), frame)
    (streamed,) = decoder.feed(data)
    assert_same(streamed, frame)
    assert encode_frame(streamed) == data
    assert decoder.counters == DecoderCounters(frames_ok=2)


def test_round_trip_at_the_limits_of_every_field():
    taxels = MAX_TAXELS
    proximity = np.full(taxels, RAW_MAX, np.uint16)
    proximity[::2] = PROXIMITY_NONE
    frame = SkinFrame(2**32 - 1, (2**51 - 1) / 1e6, proximity, np.full(taxels, RAW_MAX, np.uint16),
                      np.full(taxels, protocol.STATUS_DEFINED, np.uint8))
    data = encode_frame(frame)
    assert len(data) == MAX_FRAME_SIZE == 5142
    assert_same(FrameDecoder().decode_datagram(data), frame)
    empty = SkinFrame(0, 0.0, np.zeros(0, np.uint16), np.zeros(0, np.uint16), np.zeros(0, np.uint8))
    assert_same(FrameDecoder().decode_datagram(encode_frame(empty)), empty)


def test_decoded_frame_does_not_change_when_the_callers_buffer_is_reused():
    frame = random_frame(8, seed=1)
    buffer = bytearray(encode_frame(frame))
    decoded = FrameDecoder().decode_datagram(buffer)
    buffer[18:34] = bytes(16)
    assert_same(decoded, frame)


# --- the spec matches the code ------------------------------------------------------------------


def test_spec_worked_example_is_what_the_encoder_writes_and_its_crc():
    block = re.search(r"The frame, 32 bytes.*?```\n(.*?)\n```", SPEC, re.S).group(1)
    crc = int(re.search(r"CRC = \*\*0x([0-9A-F]{8})\*\*", SPEC).group(1), 16)
    frame = SkinFrame(1, 1.0, np.array([0x0123, 0xFFFF], np.uint16), np.array([0x0FFF, 0x0010], np.uint16),
                      np.array([STATUS_FORCE_SATURATED, 0], np.uint8))
    data = encode_frame(frame)
    assert data == bytes.fromhex(block)
    assert zlib.crc32(data[:-4]) == crc == int.from_bytes(data[-4:], "little")
    assert zlib.crc32(b"123456789") == 0xCBF43926  # the check value the spec states


def test_spec_receiver_rules_name_every_decoder_counter():
    table = SPEC.split("## Receiver rules")[1].split("##")[0]
    named = set(re.findall(r"`([a-z_]+)`", "".join(line.rsplit("|", 2)[-2] for line in table.splitlines()
                                                    if line.startswith("| "))))
    assert named == {f.name for f in fields(DecoderCounters)}


def test_spec_limits_and_status_bits_are_the_codes_constants():
    limits = re.findall(r"^\| `([A-Z_]+)` \| (0x[0-9A-F]+|\d+) \|", SPEC, re.M)
    bits = [(name, mask) for mask, name in re.findall(r"^\| \d \| (0x[0-9A-F]{2}) \| `([A-Z_]+)` \|", SPEC, re.M)]
    assert len(limits) == 4 and len(bits) == 3
    for name, value in limits + bits:
        assert getattr(protocol, name) == int(value, 0), name
    assert "MAX_FRAME_SIZE` = 5142" in SPEC and protocol.frame_size(MAX_TAXELS) == 5142


# --- the encoder refuses what the format cannot carry ---------------------------------------------


def frame_with(**changes: object) -> SkinFrame:
    values = dict(sequence=3, device_time=0.5, raw_proximity=np.array([10, 20], np.uint16),
                  raw_force=np.array([30, 40], np.uint16), status=np.array([0, 0], np.uint8))
    values.update(changes)
    return SkinFrame(**values)


@pytest.mark.parametrize("changes, message", [
    ({"sequence": -1}, "sequence"),
    ({"sequence": 2**32}, "sequence"),
    ({"sequence": True}, "sequence"),
    ({"sequence": 1.0}, "sequence"),
    ({"device_time": -1e-3}, "device_time"),
    ({"device_time": float("nan")}, "device_time"),
    ({"device_time": float("inf")}, "device_time"),
    ({"device_time": "1.0"}, "device_time"),
    ({"device_time": None}, "device_time"),
    ({"device_time": 2.0**64 / 1e6}, "device_time"),
    ({"raw_proximity": np.array([10, RAW_MAX + 1])}, r"raw_proximity\[1\] = 4096"),
    ({"raw_force": np.array([PROXIMITY_NONE, 0])}, r"raw_force\[0\] = 65535"),
    ({"status": np.array([0, 0x08])}, r"status\[1\] = 8"),
    ({"status": np.array([0, 0x100])}, r"status\[1\] = 256"),
])
def test_encoder_refuses_values_the_format_cannot_carry(changes, message):
    with pytest.raises(ProtocolError, match=message):
        encode_frame(frame_with(**changes))


def test_encoder_refuses_more_than_max_taxels():
    too_many = MAX_TAXELS + 1
    frame = SkinFrame(0, 0.0, np.zeros(too_many, np.uint16), np.zeros(too_many, np.uint16),
                      np.zeros(too_many, np.uint8))
    with pytest.raises(ProtocolError, match="1025 exceeds MAX_TAXELS 1024"):
        encode_frame(frame)


@pytest.mark.parametrize("changes, message", [
    ({"raw_force": np.array([30.0, 40.0])}, "must hold integers"),
    ({"raw_force": np.array([30, 40, 50], np.uint16)}, "1-D of one length"),
    ({"status": np.zeros((2, 1), np.uint8)}, "1-D of one length"),
    ({"raw_proximity": np.uint16(7), "raw_force": np.uint16(7), "status": np.uint8(0)}, "1-D of one length"),
    ({"raw_proximity": np.array([5, -1])}, r"raw_proximity\[1\] = -1: counts and status bits are never negative"),
    ({"status": np.array([-2, 0])}, r"status\[0\] = -2"),
])
def test_a_frame_with_malformed_arrays_cannot_be_built(changes, message):
    with pytest.raises(ProtocolError, match=message):
        frame_with(**changes)


def test_decoder_refuses_an_impossible_layout_count():
    for bad in (-1, MAX_TAXELS + 1, 2.0, True):
        with pytest.raises(ProtocolError, match="expected_taxels"):
            FrameDecoder(expected_taxels=bad)


# --- taxel validity -----------------------------------------------------------------------------


def test_impossible_counts_and_faults_mark_taxels_invalid_and_the_frame_is_kept():
    proximity = [RAW_MAX, PROXIMITY_NONE, RAW_MAX + 1, 0xFFFE, 0, 5]
    force = [RAW_MAX, 0, 0, 0, RAW_MAX + 1, 5]
    status = [STATUS_PROXIMITY_SATURATED | STATUS_FORCE_SATURATED, 0, 0, 0, 0, STATUS_FAULT]
    decoder = FrameDecoder(expected_taxels=6)
    frame = decoder.decode_datagram(forge(9, 1, proximity, force, status))
    np.testing.assert_array_equal(frame.valid, [True, True, False, False, False, False])
    assert decoder.counters.frames_ok == 1 and decoder.counters.impossible_counts == 3
    (streamed,) = decoder.feed(forge(10, 2, proximity, force, status))
    np.testing.assert_array_equal(streamed.valid, frame.valid)
    assert decoder.counters.impossible_counts == 6


def test_reserved_status_bits_are_ignored_by_the_receiver():
    frame = FrameDecoder().decode_datagram(forge(0, 0, [1, 2], [3, 4], [0xF8, 0xF8 | STATUS_FAULT]))
    np.testing.assert_array_equal(frame.valid, [True, False])


# --- each kind of bad datagram, in its own counter ------------------------------------------------

GOOD = forge(5, 123, [1, 2, 3], [4, 5, 6], [0, 0, 0])


def with_byte(data: bytes, index: int, value: int) -> bytes:
    return data[:index] + bytes([value]) + data[index + 1 :]


def recrc(data: bytes) -> bytes:
    return data[:-4] + struct.pack("<I", zlib.crc32(data[:-4]))


@pytest.mark.parametrize("data, kind", [
    (b"", "truncated"),
    (b"\xa5", "truncated"),
    (GOOD[:17], "truncated"),
    (GOOD[:-1], "truncated"),
    (GOOD + b"\x00", "oversized"),
    (GOOD + GOOD, "oversized"),
    (b"\x00" + GOOD, "bad_start"),
    (b"\x5a\xa5" + GOOD[2:], "bad_start"),
    (b"hello", "bad_start"),
    (recrc(with_byte(GOOD, 2, 2)), "bad_version"),
    (recrc(with_byte(GOOD, 2, 0)), "bad_version"),
    (recrc(GOOD[:16] + struct.pack("<H", MAX_TAXELS + 1) + GOOD[18:]), "too_many_taxels"),
    (GOOD[:16] + b"\xff\xff" + GOOD[18:], "too_many_taxels"),
    (GOOD[:16] + struct.pack("<H", MAX_TAXELS) + GOOD[18:], "truncated"),
    (GOOD[:16] + struct.pack("<H", 2) + GOOD[18:], "oversized"),
    (with_byte(GOOD, 20, GOOD[20] ^ 0x01), "bad_crc"),
    (with_byte(GOOD, len(GOOD) - 1, GOOD[-1] ^ 0x80), "bad_crc"),
    (forge(5, 123, [1, 2, 3, 4], [4, 5, 6, 7], [0, 0, 0, 0]), "count_mismatch"),
])
def test_each_bad_datagram_is_dropped_and_counted_once_in_its_counter(data, kind):
    decoder = FrameDecoder(expected_taxels=3)
    assert decoder.decode_datagram(data) is None
    assert only_counter(decoder.counters) == kind


def test_a_count_field_is_never_trusted_for_an_allocation():
    decoder = FrameDecoder()
    for count in (MAX_TAXELS + 1, 2**16 - 1):
        assert decoder.decode_datagram(GOOD[:16] + struct.pack("<H", count)) is None
        assert decoder.feed(b"\xa5\x5a\x01\x00" + bytes(12) + struct.pack("<H", count)) == []
    assert decoder.counters.too_many_taxels == 4 and decoder.buffered == 0


# --- fuzz: mutated datagrams --------------------------------------------------------------------

# Bit flips (1 to 3 bits, or a burst of at most 32) are always caught by CRC-32. The other mutations
# change the length, the version or the count, which the checks before the CRC catch, or shift bytes
# (and chains of two), which the CRC misses with odds of about 2**-32; the examples are derandomized,
# so the outcome is fixed.
MUTATIONS_PER_EXAMPLE = 25
FUZZ_EXAMPLES = 420
POSITION = st.integers(0, 2**20)  # reduced modulo the frame's length

mutation = st.one_of(
    st.tuples(st.just("bits"), st.lists(POSITION, min_size=1, max_size=3)),  # 1 to 3 flipped bits
    st.tuples(st.just("burst"), POSITION, st.integers(1, 2**32 - 1)),  # a burst of at most 32 bits
    st.tuples(st.just("truncate"), POSITION),
    st.tuples(st.just("extend"), st.binary(min_size=1, max_size=8)),
    st.tuples(st.just("insert"), POSITION, st.binary(min_size=1, max_size=4)),
    st.tuples(st.just("delete"), POSITION, st.integers(1, 4)),
    st.tuples(st.just("version"), st.integers(0, 255)),
    st.tuples(st.just("count"), st.integers(0, 2**16 - 1)),
)


def mutate(data: bytes, change: tuple) -> bytes:
    """``data`` with one mutation applied (positions taken modulo its length)."""
    kind, *args = change
    size = max(len(data), 1)
    if kind == "bits":
        out = bytearray(data)
        for bit in {b % (8 * size) for b in args[0]}:
            if bit < 8 * len(out):
                out[bit // 8] ^= 1 << (bit % 8)
        return bytes(out)
    if kind == "burst":
        value = int.from_bytes(data, "little") ^ (args[1] << (args[0] % (8 * size)))
        return (value & ((1 << (8 * len(data))) - 1)).to_bytes(len(data), "little")
    if kind == "truncate":
        return data[: args[0] % size]
    if kind == "extend":
        return data + args[0]
    if kind == "insert":
        at = args[0] % (size + 1)
        return data[:at] + args[1] + data[at:]
    if kind == "delete":
        at = args[0] % size
        return data[:at] + data[at + args[1] :]
    if kind == "version":
        return data[:2] + bytes([args[0]]) + data[3:] if len(data) > 2 else data
    return data[:16] + struct.pack("<H", args[0]) + data[18:] if len(data) >= 18 else data  # count


def test_fuzz_every_mutated_datagram_is_parsed_or_counted_in_the_spec_counter():
    mutated = []

    @fuzz(FUZZ_EXAMPLES)
    @given(frame=frames(max_taxels=48) | frames(max_taxels=300), cases=st.lists(
        st.lists(mutation, min_size=1, max_size=2), min_size=MUTATIONS_PER_EXAMPLE, max_size=MUTATIONS_PER_EXAMPLE))
    def run(frame: SkinFrame, cases: list[list[tuple]]) -> None:
        original = encode_frame(frame)
        for changes in cases:
            data = original
            for change in changes:
                data = mutate(data, change)
            decoder = FrameDecoder()
            decoded = decoder.decode_datagram(data)
            expected = spec_verdict(data)
            assert only_counter(decoder.counters) == expected, (changes, data.hex())
            if data == original:
                assert_same(decoded, frame)
            else:
                assert decoded is None and expected != "frames_ok", "a changed frame passed every check"
            mutated.append(data)

    run()
    assert len(mutated) >= 10_000


# --- streams ------------------------------------------------------------------------------------


def stream_frames(count: int, taxels: int = 5) -> list[SkinFrame]:
    return [random_frame(taxels, seed=i, sequence=i, time_us=1000 * i) for i in range(count)]


def test_stream_frames_split_across_reads_byte_by_byte_are_all_recovered():
    sent = stream_frames(4)
    decoder = FrameDecoder(expected_taxels=5)
    received = [frame for byte in b"".join(map(encode_frame, sent)) for frame in decoder.feed(bytes([byte]))]
    assert len(received) == 4
    for got, frame in zip(received, sent):
        assert_same(got, frame)
    assert decoder.counters == DecoderCounters(frames_ok=4) and decoder.buffered == 0


def test_stream_recovers_the_frame_after_a_truncated_one():
    first, second = map(encode_frame, stream_frames(2))
    decoder = FrameDecoder()
    (got,) = decoder.feed(first[:-7] + second)
    assert got.sequence == 1
    assert decoder.counters.bad_crc == 1 and decoder.counters.garbage_bytes == len(first) - 7


def test_stream_skips_a_frame_of_the_wrong_count_whole():
    decoder = FrameDecoder(expected_taxels=5)
    got = decoder.feed(encode_frame(random_frame(3, seed=0)) + encode_frame(stream_frames(1)[0]))
    assert [f.sequence for f in got] == [0] and got[0].count == 5
    assert decoder.counters.count_mismatch == 1 and decoder.counters.garbage_bytes == 0


def test_stream_buffer_stays_below_one_largest_frame_under_false_starts():
    false_start = b"\xa5\x5a\x01\x00" + bytes(12) + struct.pack("<H", MAX_TAXELS) + b"\x00" * 100
    decoder = FrameDecoder()
    for _ in range(400):
        decoder.feed(false_start)
        assert decoder.buffered < MAX_FRAME_SIZE
    assert decoder.counters.bad_crc > 0 and decoder.counters.frames_ok == 0


@st.composite
def corrupted_frames(draw) -> bytes:
    """A frame cut short or with flipped bits, a wrong version or a wrong count: no valid frame inside."""
    change = draw(st.one_of(
        st.tuples(st.just("truncate"), POSITION),
        st.tuples(st.just("bits"), st.lists(POSITION, min_size=1, max_size=3)),
        st.tuples(st.just("burst"), POSITION, st.integers(1, 2**32 - 1)),
        st.tuples(st.just("version"), st.integers(0, 255)),
        st.tuples(st.just("count"), st.integers(0, 2**16 - 1)),
    ))
    return mutate(encode_frame(draw(frames(max_taxels=40))), change)


@fuzz(300)
@given(parts=st.lists(st.tuples(st.binary(max_size=40) | corrupted_frames(), frames(max_taxels=40)),
                      min_size=1, max_size=6),
       read_size=st.integers(1, 600))
def test_fuzz_stream_good_frames_between_garbage_are_all_recovered_in_order(parts, read_size):
    garbage = [g if spec_verdict(g) != "frames_ok" else b"" for g, _ in parts]  # an unchanged frame is not garbage
    stream = b"".join(g + encode_frame(frame) for g, (_, frame) in zip(garbage, parts))
    decoder = FrameDecoder()
    received = [f for i in range(0, len(stream), read_size) for f in decoder.feed(stream[i : i + read_size])]
    received += decoder.feed(bytes(MAX_FRAME_SIZE))  # zeros: completes any false start's window
    assert len(received) == len(parts)
    for got, (_, frame) in zip(received, parts):
        assert_same(got, frame)
    assert decoder.counters.garbage_bytes == sum(map(len, garbage)) + MAX_FRAME_SIZE
    assert decoder.buffered == 0
