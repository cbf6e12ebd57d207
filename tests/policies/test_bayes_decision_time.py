"""`scripts/bayes_decision_time.py`: arms parse like `--set`, a bad one is refused by name, and
the entry point prints one row per arm for the same searches."""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

import pytest
from scripts_testlib import load_script

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "scripts" / "bayes_decision_time.py"
bdt = load_script("bayes_decision_time")


def test_an_arm_reads_its_options_like_set_and_a_malformed_one_is_refused():
    assert bdt.parse_arm("dense=terrain_subcells_max=4; terrain_subcell_m=37.5") == \
        ("dense", {"terrain_subcells_max": 4, "terrain_subcell_m": 37.5})
    assert bdt.parse_arm("defaults=") == ("defaults", {})
    assert bdt.parse_arm("e=exponents=[2.0, 2.5]") == ("e", {"exponents": (2.0, 2.5)})
    for bad in ("no-options", "=temper=0.4", "x=temper"):
        with pytest.raises(argparse.ArgumentTypeError):
            bdt.parse_arm(bad)


def test_the_script_prints_a_row_per_arm_and_names_an_unknown_option():
    out = subprocess.run([sys.executable, str(SCRIPT), "--episodes", "1", "--max-slots", "4", "--no-default-arms",
                          "--arm", "defaults=", "--arm", "cooler=temper=0.4"],
                         cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    rows = [ln for ln in out.stdout.splitlines() if ln.startswith("| defaults") or ln.startswith("| cooler")]
    assert len(rows) == 2 and rows[0].split("|")[2].strip() == rows[1].split("|")[2].strip()  # same slots
    assert rows[0].rstrip().endswith("| 1.00 |")
    bad = subprocess.run([sys.executable, str(SCRIPT), "--episodes", "1", "--arm", "x=nope=1"],
                         cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "nope" in bad.stderr
