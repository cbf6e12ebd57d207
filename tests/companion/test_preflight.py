"""The preflight check (``python -m companion check``) on the tests' fake vehicle and a real pty:
each check's verdict, and that it asks nothing of the vehicle."""

from __future__ import annotations

import asyncio
import os

import pytest
from companion_testlib import FakeVehicle, Knobs

from companion.__main__ import main
from companion.config import CompanionConfig
from companion.preflight import Preflight, report_text


class Battery(FakeVehicle):
    """The fake with a battery reading (the fake itself reports none)."""

    fraction: float | None = None

    def start_streams(self, tg):
        self.state.battery_fraction = self.fraction
        return super().start_streams(tg)


def check(pty_pair, knobs=None, vehicle_cls=FakeVehicle, listen_s=1.0, **cfg_kw):
    master, slave = pty_pair
    kw = dict(lora=slave, policy="greedy", health_timeout_s=5.0)
    kw.update(cfg_kw)
    cfg = CompanionConfig(**kw)
    k = knobs or Knobs(rate=8.0)
    vehicle = vehicle_cls(k, master, cfg.slot_s)
    pre = Preflight(cfg, listen_s=listen_s, vehicle=vehicle)
    asyncio.run(pre.run())
    return pre, {c.name: c for c in pre.checks}, k


def test_a_ready_vehicle_passes_and_is_asked_nothing(pty_pair, tmp_path):
    pre, c, k = check(pty_pair, record=str(tmp_path / "rec"))
    assert pre.ready, report_text(pre.checks)
    assert c["lora"].status == "pass" and c["lora"].detail.startswith(tuple("123456789"))
    assert c["start"].status == "pass" and "on the ground" in c["autopilot"].detail
    assert c["record"].status == "pass" and not (tmp_path / "rec").exists()
    assert [n for n in k.names() if n != "mode"] == ["connect", "close"]  # the fake's start mode only
    assert not k.setpoints
    assert "READY to fly" in report_text(pre.checks)


def test_a_takeoff_start_over_a_flying_vehicle_fails_and_a_handover_passes(pty_pair):
    pre, c, k = check(pty_pair, Knobs(rate=8.0, armed=True, in_air=True), start="takeoff")
    assert not pre.ready and c["start"].status == "fail" and "--wait-for-handover" in c["start"].detail
    pre, c, k = check(pty_pair, Knobs(rate=8.0, armed=True, in_air=True), start="handover")
    assert pre.ready and c["start"].status == "pass"
    assert "NOT READY" not in report_text(pre.checks)
    pre, c, _ = check(pty_pair, Knobs(rate=8.0, landed_state_known=False), start="takeoff")
    assert c["start"].status == "fail" and "whether it is in the air" in c["start"].detail


def test_a_failsafe_mode_is_warned_of_in_a_handover(pty_pair):
    pre, c, _ = check(pty_pair, Knobs(rate=8.0, in_air=True, mode0="RETURN_TO_LAUNCH"), start="handover")
    assert c["start"].status == "warn" and "failsafe" in c["start"].detail


@pytest.mark.parametrize("fraction, status", [(None, "warn"), (0.2, "fail"), (0.25, "fail"), (0.9, "pass")])
def test_the_battery_against_the_reserve(pty_pair, fraction, status):
    cls = type("B", (Battery,), {"fraction": fraction})
    pre, c, _ = check(pty_pair, vehicle_cls=cls, battery_reserve=0.25)
    assert c["battery"].status == status
    assert pre.ready == (status != "fail")


def test_a_position_outside_the_geofence_fails(pty_pair):
    pre, c, _ = check(pty_pair, Knobs(rate=8.0, start_pos_ned_m=(0.0, 900.0, 0.0)), search_radius_m=500.0)
    assert c["position"].status == "fail" and "OUTSIDE" in c["position"].detail and not pre.ready


def test_bytes_that_do_not_decode_fail_the_link_and_silence_warns(pty_pair):
    master, _ = pty_pair

    class Garbage(FakeVehicle):
        async def _sim(self):  # a gateway at the wrong baud rate: bytes, no frames
            while True:
                os.write(self.fd, bytes(range(7, 250, 3)))
                await asyncio.sleep(0.05)

    pre, c, _ = check(pty_pair, vehicle_cls=Garbage)
    assert c["lora"].status == "fail" and "no report decodes" in c["lora"].detail and "9600" in c["lora"].detail

    class Silent(FakeVehicle):
        async def _sim(self):
            await asyncio.Event().wait()

    pre, c, _ = check(pty_pair, vehicle_cls=Silent)
    assert c["lora"].status == "warn" and "no report" in c["lora"].detail and pre.ready


def test_a_port_that_does_not_open_fails(pty_pair, tmp_path):
    pre, c, _ = check(pty_pair, lora=str(tmp_path / "no-such-port"))
    assert c["lora"].status == "fail" and "cannot be opened" in c["lora"].detail


def test_a_record_folder_holding_a_flight_fails(pty_pair, tmp_path):
    (tmp_path / "old").mkdir()
    (tmp_path / "old" / "flight.jsonl").write_text('{"type": "begin"}\n')
    pre, c, _ = check(pty_pair, record=str(tmp_path / "old"))
    assert c["record"].status == "fail" and "already holds a flight record" in c["record"].detail
    pre, c, _ = check(pty_pair, record=None)
    assert c["record"].status == "warn"


@pytest.mark.parametrize("altitude_m, status", [(300.0, "pass"), (200.0, "warn"), (150.0, "fail")])
def test_the_search_altitude_against_the_height_map(pty_pair, altitude_m, status):
    """The canyon's plateau stands 150 m over its datum, its roughness to about 177 m within 3 km."""
    pre, c, _ = check(pty_pair, terrain="canyon", search_radius_m=3000.0, altitude_m=altitude_m, policy="greedy")
    assert c["terrain"].status == status, c["terrain"].detail


def test_a_policy_that_cannot_be_built_fails(pty_pair, tmp_path):
    pre, c, _ = check(pty_pair, policy="rl", weights=str(tmp_path / "missing.pt"))
    assert c["policy"].status == "fail" and not pre.ready


def test_bad_settings_exit_2_and_a_failed_check_exits_1(tmp_path, capsys):
    assert main(["check", "--speed-m-s", "0", "--lora", str(tmp_path / "x")]) == 2
    with pytest.raises(SystemExit) as exc:
        main(["check", "--listen-s", "-1"])
    assert exc.value.code == 2
    rc = main(["check", "--lora", str(tmp_path / "x"), "--mavlink", "udpin://127.0.0.1:9", "--health-timeout-s", "1",
               "--listen-s", "0.2"])
    out = capsys.readouterr().out
    assert rc == 1 and "FAIL  autopilot" in out and "NOT READY: autopilot, lora" in out


def test_srtm_tiles_are_placed_at_the_vehicles_home_and_judged_against_the_altitude(pty_pair, tmp_path):
    from test_dem import write_tile

    at_home = Knobs(rate=8.0, home_latlon=(31.5, 50.5))
    write_tile(tmp_path, (31, 50))  # 1000 m ground and a 300 m hill 2 km north-east of home
    pre, c, _ = check(pty_pair, at_home, terrain=str(tmp_path), search_radius_m=3000.0,
                      altitude_m=250.0, policy="bayes")
    assert c["policy"].status == "pass", c["policy"].detail
    assert c["terrain"].status == "fail" and "above the ground at home" in c["terrain"].detail
    pre, c, _ = check(pty_pair, Knobs(rate=8.0, home_latlon=(31.5, 50.5)), terrain=str(tmp_path),
                      search_radius_m=3000.0, altitude_m=400.0, policy="bayes")
    assert c["terrain"].status == "pass" and pre.ready
    pre, c, _ = check(pty_pair, terrain=str(tmp_path), search_radius_m=3000.0, policy="bayes")  # home 47 N, 8 E
    assert c["terrain"].status == "fail" and "N46E007.hgt" in c["terrain"].detail
    assert c["policy"].status == "fail"


def test_an_error_of_the_check_itself_exits_2_and_says_so(pty_pair, monkeypatch, capsys):
    """The review: an exception from MAVSDK inside the vehicle checks had escaped as a
    traceback with exit 1, the code of a failed check."""
    import companion.preflight as pf

    class Broken(FakeVehicle):
        async def wait_healthy(self, timeout_s, need_armable):
            raise RuntimeError("grpc: the MAVSDK server went away")

    master, slave = pty_pair
    cfg = CompanionConfig(lora=slave, policy="greedy", health_timeout_s=5.0)
    real = pf.Preflight
    monkeypatch.setattr(pf, "Preflight", lambda c, s: real(c, s, vehicle=Broken(Knobs(rate=8.0), master, c.slot_s)))
    rc = pf.run_check(cfg, 0.5, as_json=False)
    out = capsys.readouterr().out
    assert rc == 2 and "FAIL  check" in out and "internal error" in out and "went away" in out
