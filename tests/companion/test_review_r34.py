"""Review r34 of the companion: fence containment, clear errors instead of tracebacks, the flight
record never overwritten, the GPX time base, and the smaller settings and ingest checks."""

from __future__ import annotations

import hashlib
import json
import logging
import math
from datetime import UTC, datetime
from pathlib import Path

import pytest

from companion.__main__ import build_parser
from companion.__main__ import main as companion_main
from companion.config import ConfigError, from_args

POLICIES = str(Path(__file__).with_name("policies_for_tests.py"))


def parse(*argv):
    return from_args(build_parser().parse_args(["fly", *argv]))


def run_main(argv, caplog):
    """``python -m companion ARGV`` in this process: (exit code, the error lines it logged)."""
    caplog.clear()
    with caplog.at_level(logging.INFO):
        rc = companion_main(list(argv))
    return rc, "\n".join(r.getMessage() for r in caplog.records if r.levelno >= logging.ERROR)


# -- item 3: a fence must contain home, with its margin -----------------------------------------

@pytest.mark.parametrize("text", [
    "radius_m = 100\ncenter_east_m = 100000\n",   # the review's: 100 km away
    "radius_m = 500\ncenter_north_m = 470\n",     # home inside the fence but in its 40 m margin
    "radius_m = 10\n",                             # smaller than its 40 m margin
    "radius_m = 40\n",                             # exactly the margin: nothing left
])
def test_a_geofence_whose_allowed_disc_does_not_hold_home_is_refused(tmp_path, text):
    g = tmp_path / "fence.toml"
    g.write_text(text)
    with pytest.raises(ConfigError) as err:
        parse("--geofence", str(g))
    assert "key 'geofence'" in str(err.value) and str(g) in str(err.value)
    site = tmp_path / "site.toml"
    site.write_text(f'geofence = "{g}"\n')
    with pytest.raises(ConfigError, match=f"{site}: key 'geofence'"):
        parse("--config", str(site))


def test_a_search_radius_not_larger_than_the_margin_is_refused_and_a_fair_fence_is_kept(tmp_path):
    with pytest.raises(ConfigError, match="command line: key 'search_radius_m'.*margin"):
        parse("--search-radius-m", "30")
    # the margin is one slot of flight: 10 m/s x 2 s = 20 m leaves room in 30 m
    assert parse("--search-radius-m", "30", "--speed-m-s", "10").search_radius_m == 30.0
    g = tmp_path / "fence.toml"
    g.write_text("radius_m = 500\ncenter_east_m = 300\ncenter_north_m = -100\n")  # home 316 m in, < 460
    assert parse("--geofence", str(g)).fence().center_en_m == (300.0, -100.0)


# -- item 7: clear errors, exit 2, no traceback ---------------------------------------------------

@pytest.mark.parametrize("what", ["binary", "folder"])
@pytest.mark.parametrize("flag", ["--config", "--geofence"])
def test_an_unreadable_config_or_geofence_file_is_a_config_error_naming_it(tmp_path, caplog, what, flag):
    f = tmp_path / "x.toml"
    if what == "binary":
        f.write_bytes(b"\xff\xfe")
    else:
        f.mkdir()
    with pytest.raises(ConfigError) as err:
        parse(flag, str(f))
    assert str(f) in str(err.value) and "cannot read" in str(err.value)
    if flag == "--geofence":
        assert "key 'geofence'" in str(err.value)
    rc, logged = run_main([flag, str(f)], caplog)
    assert rc == 2 and str(f) in logged


def test_a_policy_file_that_fails_at_import_or_names_no_class_is_a_policy_load_error(tmp_path, caplog):
    from companion.policy_loader import PolicyLoadError, load_policy

    boom = tmp_path / "boom.py"
    boom.write_text("class Foo:\n    pass\nraise RuntimeError('boom')\n")
    syn = tmp_path / "syn.py"
    syn.write_text("syntax error here(\n")
    notcls = tmp_path / "notcls.py"
    notcls.write_text("Foo = 3\n")
    for name, why in ((f"{boom}:Foo", "boom"), (f"{syn}:Foo", "SyntaxError"), (f"{notcls}:Foo", "not a class"),
                      ("os:path", "not a class")):
        with pytest.raises(PolicyLoadError, match=why):
            load_policy(name)
        with pytest.raises(ConfigError, match="command line: key 'policy'"):
            parse("--policy", name)
        rc, logged = run_main(["--policy", name], caplog)
        assert rc == 2 and "key 'policy'" in logged


def test_weights_for_a_policy_that_takes_none_is_refused_naming_weights(tmp_path, caplog):
    from companion.policy_loader import PolicyLoadError, load_policy

    for name in ("greedy", f"{POLICIES}:AlwaysEast"):
        with pytest.raises(PolicyLoadError) as err:
            load_policy(name, weights="/nonexistent/w.pt")
        assert err.value.key == "weights"
    rc, logged = run_main(["--weights", "/nonexistent/w.pt", "--policy", "greedy"], caplog)
    assert rc == 2 and "command line: key 'weights'" in logged
    f = tmp_path / "c.toml"
    f.write_text('weights = "/abs/w.pt"\n')
    rc, logged = run_main(["--config", str(f)], caplog)
    assert rc == 2 and f"{f}: key 'weights'" in logged


def test_replay_of_a_record_whose_flight_jsonl_is_a_folder_exits_2(tmp_path, caplog):
    (tmp_path / "flight.jsonl").mkdir()
    rc, logged = run_main(["replay", str(tmp_path)], caplog)
    assert rc == 2 and "flight.jsonl" in logged


# -- item 8: the flight record is never overwritten -----------------------------------------------

def test_a_record_folder_that_holds_a_flight_record_is_refused_before_anything_connects(tmp_path, caplog):
    from companion.record import FlightRecord

    old = tmp_path / "rec"
    old.mkdir()
    (old / "flight.jsonl").write_text('{"type": "header"}\n{"type": "slot", "slot": 0}\n')
    digest = hashlib.md5((old / "flight.jsonl").read_bytes()).hexdigest()
    rc, logged = run_main(["--record", str(old), "--health-timeout-s", "1"], caplog)
    assert rc == 2 and "key 'record'" in logged and str(old) in logged
    assert hashlib.md5((old / "flight.jsonl").read_bytes()).hexdigest() == digest
    with pytest.raises(FileExistsError, match="key 'record'"):
        FlightRecord(old)
    assert hashlib.md5((old / "flight.jsonl").read_bytes()).hexdigest() == digest
    # an empty one (a mission that failed before its first line) holds nothing: reused
    empty = tmp_path / "empty"
    empty.mkdir()
    (empty / "flight.jsonl").write_text("")
    assert parse("--record", str(empty)).record == str(empty)
    FlightRecord(empty).finish({"fence": {}, "start_utc": None})
    assert (empty / "flight.jsonl").read_text().startswith('{"type": "end"')


# -- item 9: GPX times count from the search start's UTC -------------------------------------------

def test_gpx_times_start_at_the_search_start_not_the_process_start(tmp_path):
    import dataclasses

    from companion.record import FlightRecord
    from policies.api import SearchContext

    rec = FlightRecord(tmp_path)
    long_ago = "2000-01-01T00:00:00+00:00"  # the process start, a whole startup earlier
    rec.begin(config={"weights": None}, policy="greedy", seed=0, start_utc=long_ago)
    rec.header(context=dataclasses.asdict(SearchContext()), t0_s=100.0, home_lat_deg=47.0, home_lon_deg=8.0)
    before = datetime.now(UTC).timestamp()
    for k in range(3):  # slot k written 0.5 s (vehicle clock) after its boundary
        rec.slot({"slot": k, "t_s": 2.0 * k, "t_boot_s": 100.0 + 2.0 * k + 0.5, "lat_deg": 47.0, "lon_deg": 8.0,
                  "alt_m": 300.0})
    after = datetime.now(UTC).timestamp()
    rec.finish({"fence": {}, "start_utc": long_ago})
    header = json.loads((tmp_path / "flight.jsonl").read_text().splitlines()[0])
    t0 = datetime.fromisoformat(header["t0_utc"]).timestamp()
    assert before - 0.5 - 0.1 <= t0 <= after - 0.5 + 0.1
    gpx = (tmp_path / "track.gpx").read_text()
    times = [datetime.strptime(s.split("</time>")[0], "%Y-%m-%dT%H:%M:%S.%fZ").replace(tzinfo=UTC).timestamp()
             for s in gpx.split("<time>")[1:]]
    assert len(times) == 3 and times[0] == pytest.approx(t0, abs=1e-3)
    assert times[2] - times[0] == pytest.approx(4.0, abs=1e-3)


# -- item 10: no NaN placemark in the KML -----------------------------------------------------------

def test_kml_skips_an_estimate_whose_position_is_not_finite(tmp_path):
    from companion.record import write_kml

    track = [(47.0, 8.0, 300.0, 0.0)]
    write_kml(tmp_path / "a.kml", track, {"lat_deg": math.nan, "lon_deg": math.nan, "radius95_m": 40.0})
    text = (tmp_path / "a.kml").read_text()
    assert "nan" not in text.lower() and "person estimate" not in text
    write_kml(tmp_path / "b.kml", track, {"lat_deg": 47.001, "lon_deg": 8.002, "radius95_m": 40.0})
    assert "<coordinates>8.0020000,47.0010000,0</coordinates>" in (tmp_path / "b.kml").read_text()


# -- item 11: contradicting or ineffective settings ------------------------------------------------

def test_a_terrain_seed_without_a_terrain_is_refused():
    with pytest.raises(ConfigError, match="command line: key 'terrain_seed'"):
        parse("--terrain-seed", "3")


def test_a_handover_confirmation_with_a_takeoff_is_warned_about(caplog):
    with caplog.at_level(logging.WARNING, logger="companion.config"):
        cfg = parse("--handover-confirm", "key", "--takeoff")
    assert cfg.start == "takeoff"
    assert any("handover_confirm" in r.getMessage() and r.levelno == logging.WARNING for r in caplog.records)
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="companion.config"):
        parse("--handover-confirm", "key", "--wait-for-handover")
        parse("--takeoff")
    assert not caplog.records


@pytest.mark.parametrize("value", ["Key", "ofboard", "OFFBOARD", "keys", "/nonexistent-dir/go.flag"])
def test_a_handover_confirmation_that_is_a_typo_or_an_unreachable_file_is_refused(value):
    with pytest.raises(ConfigError, match="command line: key 'handover_confirm'"):
        parse("--wait-for-handover", "--handover-confirm", value)


def test_a_handover_flag_file_in_an_existing_folder_is_kept(tmp_path):
    flag = tmp_path / "go.flag"
    assert parse("--wait-for-handover", "--handover-confirm", str(flag)).handover_confirm == str(flag)
    f = tmp_path / "c.toml"
    f.write_text('handover_confirm = "go.flag"\nstart = "handover"\n')
    assert parse("--config", str(f)).handover_confirm == str(flag)
    f.write_text('handover_confirm = "Key"\n')
    with pytest.raises(ConfigError, match=f"{f}: key 'handover_confirm'"):
        parse("--config", str(f))


# -- item 12: integers, and an upper bound for lost_lora_slots --------------------------------------

def test_lost_lora_slots_beyond_the_missions_slots_is_refused(tmp_path):
    with pytest.raises(ConfigError, match="command line: key 'lost_lora_slots'.*600"):
        parse("--lost-lora-slots", "601")
    assert parse("--lost-lora-slots", "600").lost_lora_slots == 600
    # the default 5 is kept with a short test budget (3 slots)
    assert parse("--max-mission-s", "6").lost_lora_slots == 5
    f = tmp_path / "c.toml"
    f.write_text("lost_lora_slots = 100000000\n")
    with pytest.raises(ConfigError, match=f"{f}: key 'lost_lora_slots'"):
        parse("--config", str(f))


# -- item 13: policy errors from a file name the key and the file -----------------------------------

def test_a_bad_policy_or_policy_option_from_a_file_names_the_key_and_the_file(tmp_path, caplog):
    f = tmp_path / "x.toml"
    f.write_text('policy = "nosuchpolicy"\n')
    rc, logged = run_main(["--config", str(f)], caplog)
    assert rc == 2 and f"{f}: key 'policy'" in logged and "nosuchpolicy" in logged
    f.write_text('policy = "bayes"\npolicy_options = "no_such_knob=1"\n')
    rc, logged = run_main(["--config", str(f)], caplog)
    assert rc == 2 and f"{f}: key 'policy_options'" in logged and "no_such_knob" in logged
    rc, logged = run_main(["--config", str(f), "--policy-options", "no_such_knob=2"], caplog)
    assert rc == 2 and "command line: key 'policy_options'" in logged


# -- item 14: impossible RSSI / SNR of a CRC-valid frame --------------------------------------------

def _report(seq, rssi=-110, snr_q=-20):
    from sitl.wire.codec import Report

    return Report(7, seq, False, True, rssi, snr_q, 315883330, 500269440, 300000, 1000 + seq)


def test_a_crc_valid_frame_with_an_impossible_rssi_is_counted_and_skipped():
    from companion.ingest import SerialIngest
    from sitl.wire.codec import encode_frame

    got = []
    ing = SerialIngest("/nonexistent", 115200, got.append)
    data = b"".join(encode_frame(_report(seq, rssi)) for seq, rssi in
                    ((1, 32767), (2, -32768), (3, 5), (4, -171), (5, -110), (6, 0), (7, -170)))
    out = ing.feed(data, 0.0)
    assert [r.seq for r in out] == [5, 6, 7] == [r.seq for r in got]
    snap = ing.snapshot()
    assert snap["field_errors"] == 4 and snap["frames"] == 3


def test_a_reading_with_an_snr_out_of_the_sx1278_range_is_not_plausible(monkeypatch):
    """The wire's int8 (0.25 dB) holds -32 .. 31.75 dB, the SX1278's PktSnrValue; a reading beyond it
    (or not finite) must not reach the policy, whatever let it through."""
    from companion import ingest
    from companion.ingest import Reading, SerialIngest, plausible

    def reading(seq, rssi, snr, received=True):
        return Reading(0.0, 7, seq, received, rssi, snr, ingest.prx_dbm(rssi, snr), "")

    assert plausible(reading(1, -110.0, -31.75)) and plausible(reading(1, -110.0, 31.75))
    assert not plausible(reading(1, -110.0, 50.0)) and not plausible(reading(1, -110.0, -33.0))
    assert not plausible(reading(1, math.nan, 0.0)) and not plausible(reading(1, -110.0, math.inf))
    assert plausible(reading(1, math.nan, math.nan, received=False))  # a missed beacon has no reading
    got = []
    ing = SerialIngest("/nonexistent", 115200, got.append)
    monkeypatch.setattr(ing.decoder, "feed", lambda data: [1, 2])
    monkeypatch.setattr(ingest, "reading_from_frame", lambda f, t: reading(f, -110.0, 50.0 if f == 1 else 5.0))
    assert [r.seq for r in ing.feed(b"x", 0.0)] == [2] == [r.seq for r in got]
    assert ing.counters.field_errors == 1


# -- item 15: companion.bench and --log-level -------------------------------------------------------

@pytest.mark.parametrize("argv, said", [
    (["--no-loop", "--scenario", "nosuch"], "--scenario"),
    (["--no-loop", "--policies", "nosuch", "--episodes", "1", "--max-slots", "2"], "--policies"),
])
def test_the_bench_refuses_an_unknown_scenario_or_policy_with_exit_2(capsys, argv, said):
    from companion import bench

    with pytest.raises(SystemExit) as exc:
        bench.main(argv)
    assert exc.value.code == 2 and said in capsys.readouterr().err


def test_the_bench_help_names_no_missing_flag_and_log_level_lists_error():
    from companion import bench

    assert "``--loop``" not in bench.__doc__ and "--no-loop" in bench.__doc__
    fly_help = build_parser()._subparsers._group_actions[0].choices["fly"].format_help()
    flat = " ".join(fly_help.split())
    assert "DEBUG, INFO, WARNING, ERROR" in flat
    assert parse("--log-level", "ERROR").log_level == "ERROR"
