"""Config: defaults, TOML, command line precedence, errors naming the key and the file."""

from pathlib import Path

import pytest

from companion.__main__ import build_parser
from companion.config import CompanionConfig, ConfigError, from_args


def parse(*argv):
    return from_args(build_parser().parse_args(["fly", *argv]))


def test_defaults_work_against_sitl_run():
    cfg = parse()
    assert cfg.mavlink == "udpin://127.0.0.1:14540"
    assert (cfg.altitude_m, cfg.speed_m_s, cfg.slot_s, cfg.max_mission_s) == (300.0, 20.0, 2.0, 1200.0)
    assert cfg.start == "takeoff"


def test_toml_then_command_line_wins(tmp_path):
    f = tmp_path / "c.toml"
    f.write_text('policy = "bayes"\naltitude_m = 250\nspeed-m-s = 15.0\nlost_lora_slots = 7\n')
    cfg = parse("--config", str(f), "--altitude-m", "320", "--wait-for-handover")
    assert cfg.policy == "bayes" and cfg.speed_m_s == 15.0 and cfg.lost_lora_slots == 7
    assert cfg.altitude_m == 320.0 and cfg.start == "handover"


@pytest.mark.parametrize("text, key, also", [
    ("altitude_m = 'high'\n", "altitude_m", ""),
    ("no_such_thing = 1\n", "no_such_thing", ""),
    ("speed_m_s = -3\n", "speed_m_s", ""),
    ("on_found = 'dance'\n", "on_found", ""),
    ("lost_lora_slots = 2.5\n", "lost_lora_slots", ""),
    ("policy = 'bayes'\npolicy_options = 'low_ground_prior'\n", "policy_options", ""),
    ("policy = 'x.py:P'\npolicy_options = 'low_ground_prior=0'\n", "policy_options", ""),
    # a TOML value is typed: a quoted number is a slip (float('20') would read it as 20), not a
    # number, and the error says how to write it
    ("speed_m_s = '20'\n", "speed_m_s", "string"),
    ("lost_lora_slots = \"7\"\n", "lost_lora_slots", "string"),
    ("simulation = true\ntruth_en_m = ['1', '2']\n", "truth_en_m", "string"),
    ("simulation = true\ntruth_en_m = '1 2'\n", "truth_en_m", "string"),
    # a whole-number setting is a TOML integer: 1e30 and 9.6e3 are floats (int(1e30) switched the
    # lost-LoRa handling off)
    ("lost_lora_slots = 1e30\n", "lost_lora_slots", "float"),
    ("baud = 9.6e3\n", "baud", "float"),
    ("seed = 3.0\n", "seed", "float"),
    ("policy = 'nosuchpolicy'\n", "policy", "unknown policy"),
    ("terrain_seed = 3\n", "terrain_seed", "terrain"),
])
def test_bad_config_names_key_and_file(tmp_path, text, key, also):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(ConfigError) as err:
        parse("--config", str(f))
    assert key in str(err.value) and "bad.toml" in str(err.value) and also in str(err.value)


def test_relative_paths_in_a_config_file_are_taken_from_its_folder(tmp_path, monkeypatch):
    """A service runs from its own working directory (the example unit: /opt/lorasar), so
    "fence.toml" next to /etc/lorasar/companion.toml must mean that file, not one in the cwd.
    Names that are not paths stay as they are."""
    etc = tmp_path / "etc"
    etc.mkdir()
    (etc / "fence.toml").write_text("radius_m = 700.0\n")
    (etc / "companion.toml").write_text(
        'geofence = "fence.toml"\nrecord = "flights/{utc}"\nterrain = "canyon"\n'
        'handover_confirm = "offboard"\nweights = "/abs/w.pt"\n')
    elsewhere = tmp_path / "cwd"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    cfg = parse("--config", str(etc / "companion.toml"))
    assert cfg.geofence == str(etc / "fence.toml") and cfg.fence().radius_m == 700.0
    assert cfg.record == str(etc / "flights/{utc}")
    assert cfg.terrain == "canyon" and cfg.handover_confirm == "offboard" and cfg.weights == "/abs/w.pt"
    (etc / "c2.toml").write_text('handover_confirm = "go.flag"\npolicy = "mine.py:P"\n')
    from companion.config import load_toml
    got = load_toml(str(etc / "c2.toml"))
    assert got["handover_confirm"] == str(etc / "go.flag") and got["policy"] == f"{etc / 'mine.py'}:P"
    # on the command line a relative path is the working directory's, as in any tool
    (elsewhere / "fence.toml").write_text("radius_m = 600.0\n")
    assert parse("--geofence", "fence.toml").fence().radius_m == 600.0


def test_geofence_file(tmp_path):
    g = tmp_path / "fence.toml"
    g.write_text("center_east_m = 100.0\ncenter_north_m = -50.0\nradius_m = 800.0\n")
    fence = parse("--geofence", str(g)).fence()
    assert fence.center_en_m == (100.0, -50.0) and fence.radius_m == 800.0
    g.write_text("radius_m = '800'\n")
    with pytest.raises(ConfigError, match="fence.toml: key 'radius_m'.*string"):
        parse("--geofence", str(g))
    g.write_text("radius = 3\n")
    with pytest.raises(ConfigError, match="fence.toml: key 'radius'"):
        parse("--geofence", str(g))


def test_truth_only_in_simulation():
    with pytest.raises(ConfigError, match="truth_en_m"):
        parse("--truth-en-m", "1", "2")
    assert parse("--simulation", "--truth-en-m", "1", "2").truth_en_m == (1.0, 2.0)


def test_every_field_has_a_docstring_in_help():
    text = build_parser()._subparsers._group_actions[0].choices["fly"].format_help()
    import dataclasses
    for f in dataclasses.fields(CompanionConfig):
        if f.name in ("start", "simulation", "truth_en_m"):
            continue
        assert "--" + f.name.replace("_", "-") in text
    assert "(default: 300.0)" in text


def test_shipped_example_config_parses():
    from pathlib import Path

    example = Path(__file__).resolve().parents[2] / "companion" / "examples" / "companion.toml"
    cfg = parse("--config", str(example))
    assert cfg.start == "handover" and cfg.mavlink.startswith("serial://")
    assert "{utc}" in cfg.record
    service = example.with_name("lorasar-companion.service").read_text()
    exec_line = next(ln for ln in service.splitlines() if ln.startswith("ExecStart="))
    assert "--wait-for-handover" in exec_line and "--takeoff" not in exec_line
    assert "Restart=on-failure" in service


def test_terrain_setting_gives_the_policy_a_height_map(tmp_path):
    import json

    from companion.policy_loader import context_record, make_context

    cfg = parse("--terrain", "canyon", "--terrain-seed", "0")
    ctx = make_context(cfg, (0.0, 0.0))
    assert ctx.terrain is not None
    # the canyon's floor is below its rim: the map is the scenario's, not a flat stand-in
    import numpy as np

    h = ctx.terrain.height_at(np.array([0.0, 1073.87]), np.array([0.0, 620.0]))
    assert h[0] > 100.0 and h[1] < 10.0
    # the flight record's context leaves the map out (it is named by the setting) and is JSON
    rec = context_record(ctx)
    assert "terrain" not in rec and json.loads(json.dumps(rec))["altitude_m"] == 300.0
    assert make_context(parse(), (0.0, 0.0)).terrain is None
    with pytest.raises(ConfigError, match="key 'terrain'"):
        parse("--terrain", str(tmp_path / "missing.toml"))


def test_look_confirmation_is_simulation_only_and_tells_the_policy():
    from companion.policy_loader import make_context

    with pytest.raises(ConfigError, match="key 'look_confirm'"):
        parse("--look-confirm", "simulated-camera")  # no simulation, no truth
    with pytest.raises(ConfigError, match="key 'look_confirm'"):
        parse("--simulation", "--truth-en-m", "1", "2", "--look-confirm", "binoculars")
    cfg = parse("--simulation", "--truth-en-m", "1", "2", "--look-confirm", "simulated-camera")
    assert make_context(cfg, (0.0, 0.0)).look_feedback is True
    assert make_context(parse(), (0.0, 0.0)).look_feedback is False


class _Vehicle:
    def __init__(self, params):
        self.params, self.asked = params, []

    async def read_param_float(self, name):
        self.asked.append(name)
        return self.params.get(name)


def _facts(cfg, params):
    import asyncio

    from companion.startup import StartupMixin

    class Startup(StartupMixin):
        pass

    s = Startup()
    s.cfg, s.vehicle = cfg, _Vehicle(params)
    return asyncio.run(s._vehicle_facts()), s.vehicle.asked


def test_the_policy_is_told_the_vehicles_acceleration_limit():
    import json

    from companion.policy_loader import context_record, make_context

    # default: the vehicle's own MPC_ACC_HOR, with the configured time constant
    facts, asked = _facts(parse(), {"MPC_ACC_HOR": 3.0})
    assert facts == {"accel_m_s2": 3.0, "tau_s": 0.5} and asked == ["MPC_ACC_HOR"]
    # a configured limit wins and the vehicle is not asked; 0 or an unreadable parameter: the ideal move
    assert _facts(parse("--vehicle-accel-m-s2", "4", "--vehicle-tau-s", "0.3"), {}) == (
        {"accel_m_s2": 4.0, "tau_s": 0.3}, [])
    assert _facts(parse("--vehicle-accel-m-s2", "0"), {"MPC_ACC_HOR": 3.0})[0] == {}
    assert _facts(parse(), {})[0] == {}
    ctx = make_context(parse(), (0.0, 0.0), facts)
    assert ctx.vehicle == facts and json.loads(json.dumps(context_record(ctx)))["vehicle"] == facts
    assert make_context(parse(), (0.0, 0.0)).vehicle == {}
    with pytest.raises(ConfigError, match="key 'vehicle_accel_m_s2'"):
        parse("--vehicle-accel-m-s2", "-1")


def test_policy_options_reach_the_policy_and_a_bad_one_is_named(tmp_path):
    from companion.policy_loader import PolicyLoadError, load_policy, parse_policy_options

    f = tmp_path / "c.toml"
    f.write_text('policy = "bayes"\npolicy_options = "low_ground_prior=0; info_candidates=8; exponents=[2.0, 2.3, 2.6]"\n')
    cfg = parse("--config", str(f))
    opts = parse_policy_options(cfg.policy_options)
    assert opts == {"low_ground_prior": 0, "info_candidates": 8, "exponents": (2.0, 2.3, 2.6)}
    pol = load_policy(cfg.policy, cfg.seed, cfg.weights, opts)
    assert pol.params.grid.low_ground_prior == 0 and pol.params.info_candidates == 8
    assert pol.params.grid.exponents == (2.0, 2.3, 2.6)
    assert load_policy("bayes").params.grid.low_ground_prior == 0.5  # without options: the defaults
    cli = parse("--policy", "bayes", "--policy-options", "low_ground_prior=0.2")
    assert parse_policy_options(cli.policy_options) == {"low_ground_prior": 0.2}
    with pytest.raises(PolicyLoadError, match="no_such_knob"):
        load_policy("bayes", options={"no_such_knob": 1})
    with pytest.raises(PolicyLoadError, match="low_ground_prior"):
        load_policy("bayes", options={"low_ground_prior": 1.5})


POLICIES = str(Path(__file__).with_name("policies_for_tests.py"))


def test_a_policy_that_needs_the_truth_is_refused_outside_simulation_naming_the_key(tmp_path):
    for argv in (["--policy", "oracle", "--takeoff"], ["--policy", f"{POLICIES}:NeedsTruth"]):
        with pytest.raises(ConfigError, match="command line: key 'policy'.*simulation"):
            parse(*argv)
    with pytest.raises(ConfigError, match="key 'truth_en_m'"):
        parse("--policy", "oracle", "--simulation")
    f = tmp_path / "c.toml"
    f.write_text('policy = "oracle"\n')
    with pytest.raises(ConfigError, match="c.toml: key 'policy'"):
        parse("--config", str(f))
    assert parse("--policy", "oracle", "--simulation", "--truth-en-m", "1", "2").policy == "oracle"
    assert parse("--policy", f"{POLICIES}:AlwaysEast").policy.endswith(":AlwaysEast")


def test_a_bad_command_line_value_is_not_blamed_on_the_config_file(tmp_path):
    f = tmp_path / "good.toml"
    f.write_text('policy = "greedy"\nslot_s = -1\n')
    with pytest.raises(ConfigError) as err:
        parse("--config", str(f), "--slot-s", "2", "--speed-m-s", "-5")
    assert str(err.value).startswith("command line: key 'speed_m_s'") and "good.toml" not in str(err.value)
    with pytest.raises(ConfigError, match="good.toml: key 'slot_s'"):  # the file's own bad value
        parse("--config", str(f))


def test_a_bad_baud_rate_is_a_config_error_naming_baud(tmp_path):
    with pytest.raises(ConfigError, match="command line: key 'baud'"):
        parse("--baud", "-1")
    f = tmp_path / "c.toml"
    f.write_text("baud = 0\n")
    with pytest.raises(ConfigError, match="c.toml: key 'baud'"):
        parse("--config", str(f))


@pytest.mark.parametrize("text, key", [
    ("center_east_m = nan\nradius_m = 3000.0\n", "center_east_m"),
    ("center_north_m = inf\nradius_m = 3000.0\n", "center_north_m"),
    ("radius_m = inf\n", "radius_m"),
    ("radius_m = nan\n", "radius_m"),
])
def test_a_geofence_with_a_number_that_is_not_finite_is_refused(tmp_path, text, key):
    g = tmp_path / "fence.toml"
    g.write_text(text)
    with pytest.raises(ConfigError, match=f"fence.toml: key '{key}'"):
        parse("--geofence", str(g))


@pytest.mark.parametrize("flag, key", [
    ("--search-radius-m", "search_radius_m"), ("--speed-m-s", "speed_m_s"), ("--altitude-m", "altitude_m"),
    ("--max-climb-m-s", "max_climb_m_s"), ("--alt-gain-per-s", "alt_gain_per_s"),
    ("--found-hover-tolerance-m", "found_hover_tolerance_m"), ("--vehicle-tau-s", "vehicle_tau_s"),
    ("--vehicle-accel-m-s2", "vehicle_accel_m_s2"),
])
@pytest.mark.parametrize("value", ["inf", "nan"])
def test_an_area_or_flight_number_that_is_not_finite_is_refused(flag, key, value):
    with pytest.raises(ConfigError, match=f"command line: key '{key}'"):
        parse(flag, value)


def test_top_level_help_lists_every_fly_option():
    text = build_parser().format_help()
    import dataclasses
    for f in dataclasses.fields(CompanionConfig):
        if f.name in ("start", "simulation", "truth_en_m"):
            continue
        assert "--" + f.name.replace("_", "-") in text, f.name
    for flag in ("--takeoff", "--wait-for-handover", "--simulation", "--truth-en-m", "fly --help", "replay"):
        assert flag in text


def test_a_bad_geofence_file_is_named_with_the_setting_and_the_place_that_named_it(tmp_path):
    """The fence file's own error named the fence file, not the ``geofence`` setting nor the config
    file (or command line) that pointed at it."""
    f = tmp_path / "site.toml"
    f.write_text(f'geofence = "{tmp_path / "missing_fence.toml"}"\n')
    with pytest.raises(ConfigError) as err:
        parse("--config", str(f))
    assert str(err.value).startswith(f"{f}: key 'geofence': ") and "missing_fence.toml" in str(err.value)
    g = tmp_path / "fence.toml"
    g.write_text("radius_m = -1\n")
    with pytest.raises(ConfigError) as err:
        parse("--config", str(f), "--geofence", str(g))
    assert str(err.value).startswith("command line: key 'geofence': ") and "key 'radius_m'" in str(err.value)


@pytest.mark.parametrize("value", ["", "  "])
def test_an_empty_handover_confirmation_is_refused(value):
    """``handover_confirm = ""`` was taken as a file path, Path("") is the working directory, which
    exists: the handover was confirmed as soon as the vehicle was airborne, with nobody asked."""
    with pytest.raises(ConfigError, match="key 'handover_confirm'"):
        parse("--wait-for-handover", "--handover-confirm", value)


def test_the_default_baud_is_the_gateways_uart_rate():
    """The firmware's USART runs at 9600 (firmware/Makefile, hal_avr.c); the companion read at
    115200 by default and in its field example. Over a pty the rate is ignored, so no flight in
    simulation could show it; on a real port no frame decodes."""
    import re
    import tomllib
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    make_baud = re.search(r"^BAUD\s*\?=\s*(\d+)", (root / "firmware/Makefile").read_text(), re.M)
    hal_baud = re.search(r"#define UART_BAUD (\d+)", (root / "firmware/src/hal_avr.c").read_text())
    example = tomllib.loads((root / "companion/examples/companion.toml").read_text())
    assert int(make_baud.group(1)) == int(hal_baud.group(1)) == CompanionConfig().baud == example["baud"]
