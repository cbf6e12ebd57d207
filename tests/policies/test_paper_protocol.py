"""`scripts/paper_protocol.py`, the paper's protocol for rl vs meta, through its real entry point
at a tiny budget: rows per checkpoint, the merged table from saved rows, and its argument errors."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "scripts" / "paper_protocol.py"


@pytest.mark.timeout(300)
def test_tiny_protocol_run_writes_rows_table_and_figure(tmp_path):
    out = tmp_path / "pp"
    cmd = [sys.executable, str(SCRIPT), "--bearings", "30", "--steps", "8192", "--eval-every", "4096",
           "--eval-episodes", "4", "--jobs", "1", "--algos", "rl,meta", "--out", str(out)]
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=280)
    assert proc.returncode == 0, proc.stderr[-2000:]
    rows = [json.loads(line) for line in (out / "rows.jsonl").read_text().splitlines()]
    # a checkpoint before training and after each 4096 slots, for each arm
    assert [(r["algo"], r["train_slots"]) for r in rows] == [
        ("rl", 0), ("rl", 4096), ("rl", 8192), ("meta", 0), ("meta", 4096), ("meta", 8192)]
    for r in rows:
        assert r["eval_episodes"] == 4 and 0.0 <= r["success"] <= 1.0 and 1 <= r["slots_median"] <= 601
    assert (out / "learning_curves.png").stat().st_size > 10_000
    assert "| meta | 30° |" in proc.stdout
    # the table and the figure again from the saved rows, without training
    again = subprocess.run([sys.executable, str(SCRIPT), "--from-rows", str(out / "rows.jsonl"), "--out",
                            str(tmp_path / "merged")], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert again.returncode == 0, again.stderr[-2000:]
    assert again.stdout.count("| rl | 30° |") == 3


def test_ablation_arm_without_its_weights_is_a_usage_error(tmp_path):
    proc = subprocess.run([sys.executable, str(SCRIPT), "--algos", "rl+init", "--out", str(tmp_path)], cwd=ROOT,
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "--rl-init" in proc.stderr


def test_final_median_over_geometries_is_the_median_of_an_even_count(tmp_path):
    # the fresh-rl finals of the fourth round: 601 (not found), 174, 162, 315 -> median 244.5
    rows = [{"algo": "rl", "bearing_deg": float(b), "shadow_seed": 5, "train_slots": 600, "train_episodes": 9,
             "train_wall_s": 1.0, "success": 0.5, "slots_median": float(m), "eval_episodes": 4}
            for b, m in ((30, 601), (120, 174), (210, 162), (300, 315))]
    f = tmp_path / "rows.jsonl"
    f.write_text("".join(json.dumps(r) + "\n" for r in rows))
    proc = subprocess.run([sys.executable, str(SCRIPT), "--from-rows", str(f), "--out", str(tmp_path / "o")], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "median slots to find: 244.5;" in proc.stdout
