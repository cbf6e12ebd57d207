"""A mission file's ``[companion]`` table: the keys ``sitl mission`` sets itself, and names that are
no companion setting, are refused by the loader, naming the key, before any process starts (the
docs review: ``start = "handover"`` and ``simulation = true`` had reached the companion as options
it does not have, and it exited 2 mid-mission)."""

from __future__ import annotations

import pytest
from sitl_testlib import FAST_SCENARIO

from sitl.cli._mission_file import MissionFileError, load_mission


@pytest.mark.parametrize("body, why", [
    ('start = "handover"', "set by sitl mission itself"),
    ("simulation = true", "set by sitl mission itself"),
    ("truth_en_m = [0.0, 0.0]", "set by sitl mission itself"),
    ('record = "/tmp/x"', "set by sitl mission itself"),
    ("lost_lora_slot = 3", "not a python -m companion setting"),
    ("lost_lora_slots = true", "a string or a number expected"),
])
def test_companion_keys_the_mission_sets_or_the_companion_lacks_are_refused(tmp_path, body, why):
    f = tmp_path / "ms.toml"
    f.write_text(f'scenario = "{FAST_SCENARIO}"\n[companion]\n{body}\n')
    with pytest.raises(MissionFileError) as err:
        load_mission(str(f))
    key = body.split(" =")[0]
    assert f"'companion.{key}'" in str(err.value) and why in str(err.value)


def test_companion_settings_pass():
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as d:
        f = Path(d) / "ms.toml"
        f.write_text(f'scenario = "{FAST_SCENARIO}"\n[companion]\nlost_lora_slots = 3\nlook_confirm = "none"\n'
                     "battery_reserve = 0.2\n")
        assert load_mission(str(f))["companion"]["lost_lora_slots"] == 3
