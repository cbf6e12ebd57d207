"""Random garbage interleaved with frames: every good frame is recovered, the counters rise, and it is fast."""

from __future__ import annotations

import numpy as np
import pytest

from sitl.wire import codec
from sitl.wire.codec import FrameDecoder, RelayedReport, Report


def random_frame(rng: np.random.Generator) -> codec.Frame:
    missed = bool(rng.random() < 0.2)
    fix = bool(rng.random() < 0.9)
    report = Report(
        node_id=int(rng.integers(0, 256)), seq=int(rng.integers(0, 65536)), missed_beacon=missed,
        gps_fix_valid=fix, rssi_dbm=0 if missed else int(rng.integers(-196, 92)),
        snr_q=0 if missed else int(rng.integers(-128, 128)),
        lat_e7=int(rng.integers(-900_000_000, 900_000_001)) if fix else 0,
        lon_e7=int(rng.integers(-1_800_000_000, 1_800_000_001)) if fix else 0,
        alt_mm=int(rng.integers(-500_000, 9_000_000)) if fix else 0,
        gps_time_ms=int(rng.integers(0, 86_400_000)), mac=rng.bytes(4),
    )
    if rng.random() < 0.5:
        return RelayedReport(report, int(rng.integers(-150, 0)), int(rng.integers(-128, 128)))
    return report


def garbage(rng: np.random.Generator) -> bytes:
    """Random bytes, often laced with sync markers and plausible headers to tempt the decoder."""
    n = int(rng.integers(0, 60))
    data = bytearray(rng.bytes(n))
    for _ in range(int(rng.integers(0, 3))):
        lure = codec.SYNC + bytes((1, int(rng.integers(1, 3)), int(rng.choice([27, 30, 5]))))
        at = int(rng.integers(0, len(data) + 1))
        data[at:at] = lure[: int(rng.integers(1, len(lure) + 1))]
    return bytes(data)


def corrupt(frame: bytes, rng: np.random.Generator) -> bytes:
    """A damaged copy: a flipped bit, or cut short."""
    data = bytearray(frame)
    if rng.random() < 0.5:
        i = int(rng.integers(2, len(data)))
        data[i] ^= 1 << int(rng.integers(0, 8))
        return bytes(data)
    return bytes(data[: int(rng.integers(3, len(data)))])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_garbage_interleaved_frames_all_recovered(seed: int) -> None:
    rng = np.random.default_rng(seed)
    stream = bytearray()
    sent: list[codec.Frame] = []
    damaged = 0
    for _ in range(400):
        stream += garbage(rng)
        if rng.random() < 0.15:
            stream += corrupt(codec.encode_frame(random_frame(rng)), rng)
            damaged += 1
        frame = random_frame(rng)
        sent.append(frame)
        stream += codec.encode_frame(frame)
    dec = FrameDecoder()
    got: list[codec.Frame] = []
    pos = 0
    while pos < len(stream):
        step = int(rng.integers(1, 200))
        got += dec.feed(bytes(stream[pos : pos + step]))
        pos += step
    assert got == sent
    assert dec.frames_ok == len(sent)
    assert dec.errors >= damaged // 2
    assert dec.resyncs > 100
    assert dec.bytes_skipped + dec.buffered + sum(len(codec.encode_frame(f)) for f in got) == len(stream)


def test_random_bytes_never_raise_and_are_accounted_for() -> None:
    rng = np.random.default_rng(5)
    dec = FrameDecoder()
    total = 0
    for _ in range(200):
        chunk = rng.bytes(int(rng.integers(0, 300)))
        total += len(chunk)
        assert dec.feed(chunk) == []
    assert dec.frames_ok == 0
    assert dec.bytes_skipped + dec.buffered == total
    assert dec.buffered <= codec.RELAYED_REPORT_FRAME_LEN


def test_decoder_recovers_every_frame_of_a_long_stream() -> None:
    # speed is measured by `python -m sitl.wire.bench` (a benchmark, not a timed test)
    rng = np.random.default_rng(3)
    frames = [codec.encode_frame(random_frame(rng)) for _ in range(500)]
    blob = b"".join(frames) * 40  # 20 000 frames
    dec = FrameDecoder()
    n = sum(len(dec.feed(blob[i : i + 512])) for i in range(0, len(blob), 512))
    assert n == 20_000 and dec.counters()["bytes_skipped"] == 0


def test_counters_do_not_depend_on_how_the_stream_is_chunked() -> None:
    rng = np.random.default_rng(9)
    stream = b"".join(garbage(rng) + (corrupt(codec.encode_frame(random_frame(rng)), rng) if rng.random() < 0.3
                                      else codec.encode_frame(random_frame(rng))) for _ in range(60))
    results = []
    for chunking in ("whole", "bytes", "random"):
        dec = FrameDecoder()
        if chunking == "whole":
            frames = dec.feed(stream)
        elif chunking == "bytes":
            frames = [f for i in range(len(stream)) for f in dec.feed(stream[i : i + 1])]
        else:
            cuts = np.sort(rng.integers(0, len(stream), 40))
            parts = np.split(np.frombuffer(stream, dtype=np.uint8), cuts)
            frames = [f for p in parts for f in dec.feed(p.tobytes())]
        results.append((frames, dec.counters(), dec.buffered))
    assert results[0] == results[1] == results[2]
    assert results[0][1]["crc_errors"] + results[0][1]["length_errors"] > 0
