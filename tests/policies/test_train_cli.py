"""``python -m policies train`` through the real entry point: resuming a checkpoint, a
finished run, the command a weights file records, and the errors for a bad scenario."""

from __future__ import annotations

import shlex
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from policies.learned.net import load_weights, read_blob

ROOT = Path(__file__).resolve().parents[2]
#: 8 drones x 4 slots = 32 slots an iteration; the tasks are resampled every 10 iterations
#: (``TrainConfig.resample_every``), and at a success rate of 0 the curriculum widens the start
#: range at every resample that has seen a few episodes end (20-slot budget: every drone ends two)
SMALL = ["--scenarios", "plain", "--max-slots", "20", "--n-envs", "8", "--chunk-len", "4", "--minibatches", "2",
         "--epochs", "1", "--curriculum-success", "0", "--seed", "1", "--no-progress"]
PER_ITER = 8 * 4


def _cli(*args: object, rc: int = 0) -> subprocess.CompletedProcess:
    proc = subprocess.run([sys.executable, "-m", "policies", *map(str, args)], cwd=ROOT, capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == rc, proc.stderr[-2000:]
    return proc


def _same_weights(a: Path, b: Path) -> bool:
    na, nb = load_weights(a, "rl")[0].state_dict(), load_weights(b, "rl")[0].state_dict()
    return all(torch.equal(na[k], nb[k]) for k in na)


@pytest.mark.slow
@pytest.mark.timeout(400)
def test_a_run_stopped_and_resumed_ends_as_the_run_that_never_stopped(tmp_path):
    whole, part = tmp_path / "whole.pt", tmp_path / "part.pt"
    _cli("train", "rl", "--steps", 20 * PER_ITER, "--out", whole, *SMALL)
    # stopped at iteration 10, where the tasks are resampled and the curriculum widens
    _cli("train", "rl", "--steps", 10 * PER_ITER, "--out", part, *SMALL)
    _cli("train", "rl", "--steps", 20 * PER_ITER, "--out", part, "--resume", part, *SMALL)
    a, b = read_blob(whole), read_blob(part)
    assert a["progress"]["frac_hi"] > 0.15  # the curriculum did widen, at the resume point
    assert b["progress"]["frac_hi"] == a["progress"]["frac_hi"]
    assert b["meta"]["recent_return"] == a["meta"]["recent_return"]  # the model card's numbers
    assert _same_weights(whole, part)
    for key in ("steps", "iterations", "episodes", "since_change", "recent"):
        assert a["progress"][key] == b["progress"][key], key


@pytest.mark.timeout(300)
def test_a_checkpoint_without_the_curriculum_state_resumes_and_says_so(tmp_path):
    out = tmp_path / "old.pt"
    _cli("train", "rl", "--steps", 2 * PER_ITER, "--out", out, *SMALL)
    blob = torch.load(out, weights_only=False)
    for key in ("since_change", "recent", "iterations"):  # the checkpoint format before they were kept
        blob["progress"].pop(key, None)
    torch.save(blob, out)
    proc = _cli("train", "rl", "--steps", 3 * PER_ITER, "--out", out, "--resume", out, *SMALL)
    assert "older checkpoint" in proc.stderr and "start empty" in proc.stderr
    assert read_blob(out)["progress"]["steps"] == 3 * PER_ITER


@pytest.mark.timeout(300)
def test_resuming_a_finished_run_trains_nothing_and_says_so(tmp_path):
    out, copy = tmp_path / "rl.pt", tmp_path / "copy.pt"
    args = ["train", "rl", "--steps", 2 * PER_ITER, *SMALL]
    _cli(*args, "--out", out)
    before = out.read_bytes()
    proc = _cli(*args, "--out", out, "--resume", out)
    assert "nothing trained" in proc.stdout
    assert out.read_bytes() == before
    # resumed into another file: the finished run is written there, unchanged
    proc = _cli(*args, "--out", copy, "--resume", out)
    assert "nothing trained" in proc.stdout and f"wrote {copy}" in proc.stdout
    assert read_blob(copy)["progress"]["steps"] == 2 * PER_ITER and _same_weights(out, copy)


def test_train_with_an_unknown_scenario_is_a_one_line_error():
    proc = _cli("train", "rl", "--scenarios", "plain,bogus", "--steps", PER_ITER, "--out", "never-written.pt",
                *SMALL[2:], rc=2)
    assert proc.stderr.strip().splitlines() == [proc.stderr.strip()]
    assert proc.stderr.startswith("policies train:") and "'bogus'" in proc.stderr
    assert not (ROOT / "never-written.pt").exists()


@pytest.mark.timeout(300)
def test_the_recorded_command_leaves_out_a_global_flag_and_replays(tmp_path):
    from policies.__main__ import build_parser
    from policies.cli.train import config_from_args

    out = tmp_path / "cmd.pt"
    argv = ["train", "rl", "--steps", str(PER_ITER), "--out", str(out), *SMALL]
    _cli("-v", *argv)
    cmd = read_blob(out)["meta"]["train_config"]["extra_meta"]["command"]
    assert cmd == shlex.join(["python", "-m", "policies", *argv])
    replay = config_from_args(build_parser().parse_args(shlex.split(cmd)[3:]))
    assert (replay.algo, replay.steps, replay.out, replay.scenarios) == ("rl", PER_ITER, str(out), ("plain",))


@pytest.mark.parametrize("flag, value, message", [
    ("--threads", "0", "threads must be a whole number >= 1"),
    ("--lr", "-1", "lr must be a finite number >= 0"),
    ("--lr", "nan", "lr must be a finite number >= 0"),
    ("--epochs", "0", "epochs must be a whole number >= 1"),
    ("--max-slots", "0", "max_slots must be a whole number >= 1"),
    ("--curriculum-success", "1.5", "curriculum_success must be in [0, 1]"),
    ("--clip", "-0.1", "clip must be a finite number >= 0"),
])
def test_a_training_value_out_of_range_is_refused_before_training(flag, value, message, tmp_path):
    """These passed argparse and then raised deep in the training (--threads 0, --lr -1), or
    wrote an untrained "trained" file (--epochs 0) or cut every episode at once (--max-slots 0)."""
    out = tmp_path / "t.pt"
    proc = _cli("train", "rl", *SMALL, "--steps", "32", "--out", out, flag, value, rc=2)
    assert message in proc.stderr and "Traceback" not in proc.stderr
    assert not out.exists()


def test_an_out_path_that_cannot_be_written_is_refused_before_training(tmp_path):
    """It had failed only at the first checkpoint (with the defaults some 330 k slots in), with a
    traceback."""
    blocker = tmp_path / "afile"
    blocker.write_text("not a folder")
    proc = _cli("train", "rl", *SMALL, "--steps", "32", "--out", blocker / "t.pt", rc=2)
    assert "--out" in proc.stderr and "cannot write there" in proc.stderr and "Traceback" not in proc.stderr
    assert "slots" not in proc.stdout  # nothing was trained
    proc = _cli("train", "rl", *SMALL, "--steps", "32", "--out", tmp_path, rc=2)
    assert "is a folder" in proc.stderr
    made = tmp_path / "new" / "folder" / "t.pt"  # a missing folder is made, as the checkpoint did
    _cli("train", "rl", *SMALL, "--steps", "32", "--out", made)
    assert made.is_file() and not list(made.parent.glob(".write-test-*"))


@pytest.mark.parametrize("scenario", ["valley", "plain_08r", "plain", "canyon"])
def test_training_starts_lie_inside_the_fence(scenario):
    """At the full start range some valley (10 %) and plain_08r (37 %) starts had lain beyond the
    fence, where the environment's clip moved the drone onto it in one slot."""
    import math

    import numpy as np

    from policies.train import TrainConfig, _radio_pool, sample_tasks

    cfg = TrainConfig(algo="rl", scenarios=(scenario,), tasks_per_env=40, start_bearing_deg=None)
    rng = np.random.default_rng(0)
    tasks = sample_tasks(cfg, rng, 1.0, _radio_pool(cfg, np.random.default_rng(1)))
    for t in tasks:
        off = math.dist(t.start_en_m, t.fence_center_en_m)
        assert off <= t.fence_radius_m - t.step_m + 1e-6, (scenario, t.start_en_m)
