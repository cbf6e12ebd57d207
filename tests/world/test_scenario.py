import math
import subprocess
import sys

import pytest

from sitl.world.scenario import ScenarioError, builtin_scenarios, load_scenario


def test_builtins_load():
    names = builtin_scenarios()
    assert {"plain", "plain_08r", "canyon", "valley", "hills"} <= set(names)
    for n in names:
        sc = load_scenario(n)
        assert sc.name == n and not names[n].startswith("BROKEN")
        assert math.hypot(*sc.person_en_m) <= sc.area_radius_m


def test_paper_geometry():
    assert load_scenario("canyon").oracle_slots == 31
    plain = load_scenario("plain")
    assert plain.person_distance_m == pytest.approx(0.4 * plain.area_radius_m)
    assert load_scenario("plain_08r").oracle_slots == 300


@pytest.mark.parametrize(
    "text, key",
    [
        ("[radio]\nsf = 14\n", "radio"),
        ("[radio]\ntx_power = 3\n", "radio.tx_power"),
        ("[flight]\nspeed_m_s = 'fast'\n", "flight.speed_m_s"),
        ("[terrain]\nkind = 'moon'\n", "terrain.kind"),
        ("colour = 1\n", "colour"),
        ("[person]\ndistance_fraction = 0.5\neast_m = 3\n", "person"),
        ("[flight]\nslot_s = 0.1\n", "flight.slot_s"),
    ],
)
def test_broken_file_names_the_file_and_key(tmp_path, text, key):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(ScenarioError) as exc:
        load_scenario(f)
    assert str(f) in str(exc.value) and key in str(exc.value)


def test_unknown_builtin_and_bad_toml(tmp_path):
    with pytest.raises(ScenarioError, match="no built-in scenario"):
        load_scenario("atlantis")
    f = tmp_path / "x.toml"
    f.write_text("[radio\n")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load_scenario(f)


def test_cli_lists_and_maps(tmp_path):
    out = subprocess.run([sys.executable, "-m", "sitl", "scenarios"], capture_output=True, text=True, check=True)
    first = [line.split()[0] for line in out.stdout.strip().splitlines()]
    assert "canyon" in first and "plain" in first
    png = tmp_path / "x.png"
    subprocess.run([sys.executable, "-m", "sitl", "map", "canyon", "--out", str(png)], check=True,
                   capture_output=True)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000
    bad = subprocess.run([sys.executable, "-m", "sitl", "map", "nowhere", "--out", str(png)],
                         capture_output=True, text=True)
    assert bad.returncode == 2 and "no built-in scenario" in bad.stderr


def _write(tmp_path, text):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    return f


@pytest.mark.parametrize(
    "text, key, why",
    [(text, key, "") for text, key in [
        ("[radio]\nbw_hz = 0.0\n", "radio.bw_hz"),
        ("[radio]\nfreq_mhz = 0.0\n", "radio.freq_mhz"),
        ("[radio]\ndecorrelation_m = 0.0\n", "radio.decorrelation_m"),
        ("[radio]\nmap_cell_m = -20.0\n", "radio.map_cell_m"),
        ("[radio]\nmap_cell_m = 0.5\n", "radio.map_cell_m"),  # a 10 km terrain in 0.5 m map cells
        ("[radio]\nmap_cell_m = 1e6\n", "radio.map_cell_m"),  # a 1 x 1 map
        ("[radio]\nnakagami_m_nlos = 0.0\n", "radio.nakagami_m_nlos"),
        ("[radio]\nsigma_los_db = -5.0\n", "radio.sigma_los_db"),
        ("[radio]\nsigma_floor_nlos_db = -1.0\n", "radio.sigma_floor_nlos_db"),
        ("[radio]\nsnr_estimate_sigma_db = -0.5\n", "radio.snr_estimate_sigma_db"),
        ("[radio]\nsigma_elevation_deg = 0.0\n", "radio.sigma_elevation_deg"),
        ("[radio]\nfading_samples_per_packet = 0.5\n", "radio.fading_samples_per_packet"),
        ("[radio]\nn_nlos = 0.0\n", "radio.n_nlos"),
        ("[radio]\nmax_excess_loss_db = -1.0\n", "radio.max_excess_loss_db"),
        ("[radio]\nnoise_figure_db = -3.0\n", "radio.noise_figure_db"),
        ("[radio]\nantenna_height_m = -1.0\n", "radio.antenna_height_m"),
        ("[radio]\ncr = 0\n", "radio.cr"),
        ("[radio]\ntx_power_dbm = inf\n", "radio.tx_power_dbm"),
        ("[radio]\nrician_k_db = nan\n", "radio.rician_k_db"),
        ("[terrain]\nsize_m = 200.0\ncell_m = 500.0\n[flight]\narea_radius_m = 100.0\n", "terrain.cell_m"),
    ]]
    # LoRa settings the gateways' firmware and LoraLink's frame times do not implement (they are
    # SF9 / 125 kHz / CR 4/5 / preamble 8 only): the message also says it is the firmware's limit
    + [(f"[radio]\n{setting}\n", f"radio.{setting.split()[0]}", "firmware") for setting in (
        "sf = 12", "sf = 7", "bw_hz = 250000.0", "cr = 4", "preamble_symbols = 12", "payload_bytes = 20")],
)
def test_out_of_range_radio_and_terrain_values_name_the_file_and_key(tmp_path, text, key, why):
    f = _write(tmp_path, text)
    with pytest.raises(ScenarioError) as exc:
        load_scenario(f)
    assert str(f) in str(exc.value) and f"'{key}'" in str(exc.value) and why in str(exc.value)


def test_the_firmware_settings_written_out_are_accepted(tmp_path):
    f = _write(tmp_path, "[radio]\nsf = 9\nbw_hz = 125000.0\ncr = 1\npreamble_symbols = 8\npayload_bytes = 8\n")
    assert load_scenario(f).radio == load_scenario(_write(tmp_path, "")).radio


@pytest.mark.parametrize("slot_s, ok", [(0.5, False), (0.74, False), (0.75, True), (2.0, True)])
def test_slot_must_hold_beacon_and_report_in_half_a_slot(tmp_path, slot_s, ok):
    """The FL's half-duplex radio sends a missed-beacon REPORT half a slot after the beacon time:
    beacon (123.9 ms) + REPORT (246.8 ms) on air must end before the next beacon."""
    f = _write(tmp_path, f"[flight]\nslot_s = {slot_s}\n")
    if ok:
        assert load_scenario(f).slot_s == slot_s
        return
    with pytest.raises(ScenarioError) as exc:
        load_scenario(f)
    assert str(f) in str(exc.value) and "'flight.slot_s'" in str(exc.value) and "0.741" in str(exc.value)


@pytest.mark.parametrize(
    "text, key",
    [
        # a 1 km terrain under a 4 km search area: shadowing would be constant off the map
        ("[terrain]\nsize_m = 1000.0\ncell_m = 10.0\n[flight]\narea_radius_m = 4000.0\n"
         "[person]\neast_m = 3000.0\nnorth_m = 0.0\n", "terrain.size_m"),
        ("[terrain]\nsize_m = 7990.0\ncell_m = 10.0\n[flight]\narea_radius_m = 4000.0\n", "terrain.size_m"),
        ("[terrain]\nsize_m = 9000.0\n[flight]\narea_radius_m = 4000.0\n[start]\neast_m = 4600.0\n", "start"),
        ("[terrain]\nsize_m = 9000.0\n[flight]\narea_radius_m = 4000.0\n[station]\nnorth_m = -5000.0\n",
         "station"),
    ],
)
def test_terrain_smaller_than_the_search_area_is_refused(tmp_path, text, key):
    f = _write(tmp_path, text)
    with pytest.raises(ScenarioError) as exc:
        load_scenario(f)
    msg = str(exc.value)
    assert str(f) in msg and f"'{key}'" in msg
    if key == "terrain.size_m":
        assert "area_radius_m = 4000" in msg and "-4000 .. 4000 m" in msg
        assert ("-500 .. 500 m" if "1000.0" in text else "-3995 .. 3995 m") in msg


def test_terrain_exactly_covering_the_search_area_is_accepted(tmp_path):
    f = _write(tmp_path, "[terrain]\nsize_m = 8000.0\ncell_m = 10.0\n[flight]\narea_radius_m = 4000.0\n")
    sc = load_scenario(f)
    e0, e1, n0, n1 = sc.build_terrain().extent_m
    assert (e0, e1, n0, n1) == (-4000.0, 4000.0, -4000.0, 4000.0)
