"""Throughput of the TacSuit frame codec (imp_ros.core.skin.protocol) on one core, in frames/s."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from imp_ros.core.skin.protocol import PROXIMITY_NONE, RAW_MAX, FrameDecoder, SkinFrame, encode_frame

SERIAL_READ_SIZE = 1024  # bytes per feed() call: a serial read that splits frames anywhere


def _rate(step: Callable[[], int], seconds: float) -> float:
    """Frames/s of ``step`` (which returns the frames it handled), called repeatedly for ``seconds`` [s]."""
    frames = 0
    start = time.perf_counter()
    deadline = start + seconds
    while time.perf_counter() < deadline:
        frames += step()
    return frames / (time.perf_counter() - start)


def bench_parse(taxels: int = 256, seconds: float = 2.0) -> dict[str, float]:
    """Frames/s of decode_datagram, of feed (a stream in SERIAL_READ_SIZE reads) and of encode_frame.

    ``seconds`` [s] is the whole budget, shared equally by the three measurements.
    """
    rng = np.random.default_rng(0)
    proximity = rng.integers(0, RAW_MAX + 1, taxels).astype(np.uint16)
    proximity[::7] = PROXIMITY_NONE
    frame = SkinFrame(0, 0.0, proximity, rng.integers(0, RAW_MAX + 1, taxels).astype(np.uint16),
                      np.zeros(taxels, np.uint8))
    datagram = encode_frame(frame)
    stream = datagram * max(1, 64 * SERIAL_READ_SIZE // len(datagram))
    reads = [stream[i : i + SERIAL_READ_SIZE] for i in range(0, len(stream), SERIAL_READ_SIZE)]
    decoder = FrameDecoder(taxels)

    def decode_batch() -> int:
        for _ in range(100):
            decoder.decode_datagram(datagram)
        return 100

    def feed_stream() -> int:
        return sum(len(decoder.feed(read)) for read in reads)

    def encode_batch() -> int:
        for _ in range(100):
            encode_frame(frame)
        return 100

    share = seconds / 3.0
    rates = {
        "decode_datagram_fps": _rate(decode_batch, share),
        "feed_fps": _rate(feed_stream, share),
        "encode_fps": _rate(encode_batch, share),
    }
    if decoder.counters.rejected or decoder.counters.garbage_bytes:
        raise RuntimeError(f"the decoder refused benchmark frames: {decoder.counters}")
    return rates
