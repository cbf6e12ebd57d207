"""Record the link's byte stream, replay it to a pty, and read the same frames back with pyserial."""

from __future__ import annotations

import json

import numpy as np
import pytest

from sitl.link.lora_link import DroneState, LinkFaults, LoraLink
from sitl.link.record import RecordError, StreamRecorder, read_header, read_record, replay, replay_file
from sitl.wire.codec import FrameDecoder


def recorded_link(tmp_path, fake_channel, n_slots: int = 40):
    link = LoraLink(fake_channel(range_m=600.0), np.random.default_rng(8),
                    faults=LinkFaults(garbage_probability=0.3))
    path = tmp_path / "lora.jsonl"
    with StreamRecorder(path, scenario="fake", mode="onboard") as rec:
        for k in range(n_slots):
            out = link.step(k, DroneState(2.0 * k, (25.0 * k, 0.0, 300.0), 31.5, 50.0 + 1e-4 * k, 600.0))
            for ev in out.events:
                rec.write(ev.t_s, ev.data, truth={"slot": k, "received": out.beacon_received})
    return path


def test_record_then_replay_gives_the_same_frames(tmp_path, pty_reader, fake_channel, frame_reader) -> None:
    path = recorded_link(tmp_path, fake_channel)
    chunks = read_record(path)
    assert read_header(path)["scenario"] == "fake"
    direct = FrameDecoder().feed(b"".join(c.data for c in chunks))
    assert any(f.missed_beacon for f in direct) and any(not f.missed_beacon for f in direct)
    port, reader = pty_reader
    n = replay_file(path, port.write, speed=float("inf"))
    assert n == len(chunks)
    replayed = frame_reader(reader, len(direct))
    assert replayed == direct and len(direct) == 40


def test_replay_keeps_the_recorded_timing(tmp_path, fake_channel) -> None:
    chunks = read_record(recorded_link(tmp_path, fake_channel, n_slots=5))
    now = [100.0]
    writes: list[tuple[float, bytes]] = []

    def sleep(dt: float) -> None:
        now[0] += dt

    replay(chunks, lambda data: writes.append((now[0], data)), speed=4.0, clock=lambda: now[0], sleep=sleep)
    t0 = chunks[0].t_s
    assert [w[1] for w in writes] == [c.data for c in chunks]
    assert [w[0] - 100.0 for w in writes] == pytest.approx([(c.t_s - t0) / 4.0 for c in chunks])


def test_bad_record_lines_name_the_file_and_line(tmp_path) -> None:
    path = tmp_path / "bad.jsonl"
    with StreamRecorder(path) as rec:
        rec.write(0.0, b"\xa5\x5a")
    with path.open("a") as fh:
        fh.write(json.dumps({"kind": "bytes", "t_s": 1.0, "hex": "zz"}) + "\n")
    with pytest.raises(RecordError, match=r"bad\.jsonl:3"):
        read_record(path)
    other = tmp_path / "other.jsonl"
    other.write_text('{"kind": "header", "format": "something-else"}\n')
    with pytest.raises(RecordError, match="other.jsonl:1"):
        read_record(other)
