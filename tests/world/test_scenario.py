import math
import subprocess
import sys

import pytest

from sitl.world.scenario import ScenarioError, builtin_scenarios, load_scenario


def test_builtins_load():
    names = builtin_scenarios()
    assert {"plain", "plain_08r", "canyon", "valley"} <= set(names)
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
