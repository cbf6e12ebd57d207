"""LoraSink, the slot sink behind ``sitl run``: real scenario channel, pty, pyserial, run-record replay."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import serial

from sitl.link.lora_link import LinkConfigError
from sitl.link.record import chunks_from_run_record, read_record, replay
from sitl.link.sink import LoraSink
from sitl.vehicle.slots import VehicleSnapshot
from sitl.wire.codec import FrameDecoder, RelayedReport, Report
from sitl.wire.gateways import rssi_dbm_from_registers
from sitl.world import load_scenario


def snapshot(slot: int, east_m: float) -> VehicleSnapshot:
    return VehicleSnapshot(slot=slot, t_s=2.0 * slot, pos_enu_m=(east_m, 0.0, 300.0), vel_enu_m_s=(20.0, 0.0, 0.0),
                           lat_deg=31.5883, lon_deg=50.0269 + east_m * 1e-5, alt_amsl_m=300.0, mode="OFFBOARD",
                           armed=True, battery_fraction=0.9)


@pytest.mark.parametrize("mode", ["onboard", "ground"])
def test_sink_writes_frames_pyserial_reads_and_the_run_record_replays(tmp_path, mode, frame_reader) -> None:
    sc = load_scenario("plain")
    link_path = tmp_path / "ttyLORA"
    sink = LoraSink(sc, pty_link=link_path, seed=4, mode=mode, stream_record=tmp_path / "stream.jsonl",
                    utc_time_of_day_at_t0_s=3600.0)
    run_record = tmp_path / "run.jsonl"
    try:
        assert link_path.resolve() == Path(sink.pty_path).resolve()
        reader = serial.Serial(str(link_path), timeout=0.05)
        records = []
        with run_record.open("w") as fh:
            for k in range(12):
                rec = {"slot": k, **sink.on_slot(snapshot(k, 40.0 * k))}
                records.append(rec)
                fh.write(json.dumps(rec) + "\n")
        n_events = sum(len(r["lora"]["events"]) for r in records)
        frames = frame_reader(reader, n_events)
        reader.close()
    finally:
        sink.close()
    assert not link_path.exists()
    assert len(frames) == n_events > 0
    for frame, rec in zip(frames, [r for r in records if r["lora"]["events"]], strict=True):
        lo = rec["lora"]
        report = frame.report if isinstance(frame, RelayedReport) else frame
        assert isinstance(frame, RelayedReport if mode == "ground" else Report)
        assert report.seq == lo["seq"] and report.missed_beacon == (not lo["beacon_received"])
        if lo["beacon_received"]:
            assert report.snr_q == lo["pkt_snr"]
            assert report.rssi_dbm == rssi_dbm_from_registers(lo["pkt_rssi"], lo["pkt_snr"])
        assert report.gps_time_ms == 3_600_000 + 2000 * rec["slot"]
    # the stream record and the run record replay to the same frames
    for chunks in (read_record(tmp_path / "stream.jsonl"), chunks_from_run_record(run_record)):
        out = bytearray()
        replay(chunks, out.extend, speed=float("inf"))
        assert FrameDecoder().feed(bytes(out)) == frames


def test_sink_refuses_other_kinds() -> None:
    with pytest.raises(LinkConfigError, match="simavr"):
        LoraSink(load_scenario("plain"), kind="simavr")
