"""``python -m policies eval`` through the real entry point."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from policies.evaluation import trajectory_gap_m

KEYS = {"policy", "scenario", "episodes", "success_rate", "slots_median", "slots_p90", "oracle_ratio_median",
        "trajectory_gap_m", "estimate_error_m"}


def _run(*args: str, timeout: float = 120.0) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "policies", *args], capture_output=True, text=True,
                          timeout=timeout)


def test_eval_json_and_figures(tmp_path):
    out = tmp_path / "figs"
    proc = _run("eval", "--policy", "oracle,greedy", "--scenario", "plain", "--episodes", "2", "--seed", "3",
                "--json", "--out", str(out), "--no-progress")
    assert proc.returncode == 0, proc.stderr
    rows = [json.loads(line) for line in proc.stdout.splitlines() if line.strip()]
    assert [r["policy"] for r in rows] == ["oracle", "greedy"]
    for r in rows:
        assert KEYS <= set(r) and r["scenario"] == "plain" and r["episodes"] == 2
    oracle = rows[0]
    assert oracle["success_rate"] == 1.0 and oracle["oracle_ratio_median"] == 1.0
    assert oracle["trajectory_gap_m"] == 0.0 and oracle["slots_median"] == 150
    for name in ("received_power", "distance", "trajectories"):
        png = out / f"plain_{name}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_eval_table_mentions_every_policy_and_the_loss(capsys):
    from policies.__main__ import main

    assert main(["eval", "--policy", "oracle,greedy", "--scenario", "canyon", "--episodes", "1", "--loss", "0.3",
                 "--no-progress"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert any("beacon loss 30%" in line for line in lines)
    assert any(line.startswith("oracle") for line in lines) and any(line.startswith("greedy") for line in lines)


def test_eval_refuses_an_unknown_policy_with_a_clear_error(capsys):
    from policies.__main__ import main

    assert main(["eval", "--policy", "oracle,frobnicate", "--episodes", "1", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "frobnicate" in err and "policies eval:" in err


@pytest.mark.parametrize("args, message", [
    (["--seed", "-1"], "--seed must be >= 0"),
    (["--loss", "1.5"], "--loss must be a probability in [0, 1]"),
    (["--loss", "-0.3"], "--loss must be a probability in [0, 1]"),
])
def test_eval_refuses_a_negative_seed_and_a_loss_outside_0_1(args, message, capsys):
    from policies.__main__ import main

    assert main(["eval", "--policy", "oracle", "--scenario", "plain", "--episodes", "1", "--no-progress",
                 *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith("policies eval:") and message in err and "scenario" not in err


def test_estimate_error_is_the_median_over_the_episodes_with_an_estimate():
    import math

    import numpy as np

    from policies.evaluation import PolicyRun, summarise
    from policies.rollout import EpisodeResult

    def episode(err):
        return EpisodeResult(True, 10, np.zeros((11, 2)), np.zeros(11), np.zeros(11), err, 10.0, np.zeros(10))

    oracle = PolicyRun("oracle", "x", [episode(0.0) for _ in range(5)], [10] * 5)
    some = PolicyRun("p", "x", [episode(e) for e in (20.0, 30.0, 40.0, 50.0, math.nan)], [10] * 5)
    assert summarise(some, oracle)["estimate_error_m"] == 35.0
    none = PolicyRun("p", "x", [episode(math.nan) for _ in range(5)], [10] * 5)
    assert summarise(none, oracle)["estimate_error_m"] is None


def test_eval_set_passes_an_option_to_one_policy_and_says_so():
    base = ("eval", "--policy", "oracle,greedy", "--scenario", "plain", "--episodes", "1", "--seed", "2", "--json",
            "--no-progress")
    plain = [json.loads(x) for x in _run(*base).stdout.splitlines() if x.strip()]
    proc = _run(*base, "--set", "greedy.p_sense=1.0", "--set", "greedy.cooldown_slots=3", "--per-episode")
    assert proc.returncode == 0, proc.stderr
    rows = [json.loads(x) for x in proc.stdout.splitlines() if x.strip()]
    assert rows[1]["options"] == {"p_sense": 1.0, "cooldown_slots": 3} and "options" not in rows[0]
    assert rows[0]["slots"] == [150] and "slots" not in plain[0]  # per episode only when asked
    assert rows[0]["final_distance_m"][0] <= 50.0 < rows[1]["final_distance_m"][0]  # found / not found
    assert rows[0]["trajectory_gap_m"] == plain[0]["trajectory_gap_m"] == 0.0  # the oracle is untouched
    # always sensing, greedy no longer flies the default's path
    assert rows[1]["trajectory_gap_m"] != plain[1]["trajectory_gap_m"]


@pytest.mark.parametrize("item, message", [
    ("greedy.nope=1", "nope"),
    ("greedy.p_sense=2", "p_sense must be in [0, 1]"),
    ("bayes.temper=0.3", "policy 'bayes' is not in --policy"),
    ("greedy=1", "expected POLICY.KEY=VALUE"),
])
def test_eval_set_refuses_a_bad_option_before_flying(item, message, capsys):
    from policies.__main__ import main

    assert main(["eval", "--policy", "oracle,greedy", "--episodes", "1", "--no-progress", "--set", item]) == 2
    err = capsys.readouterr().err
    assert "policies eval:" in err and message in err


def test_a_learned_policy_without_its_module_is_a_clear_error(monkeypatch, capsys):
    from policies import registry
    from policies.__main__ import main

    monkeypatch.setattr(registry, "_learned", lambda: {})
    assert main(["eval", "--policy", "rl", "--episodes", "1", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "'rl' is not available" in err and "policies/weights/" in err


def test_trajectory_gap_holds_the_last_position():
    import numpy as np

    a = np.array([[0.0, 0.0], [40.0, 0.0]])
    b = np.array([[0.0, 0.0], [0.0, 40.0], [0.0, 80.0]])
    # slots 0, 1, 2: gaps 0, hypot(40, 40), hypot(40, 80)
    assert trajectory_gap_m(a, b) == pytest.approx((0 + np.hypot(40, 40) + np.hypot(40, 80)) / 3)


def test_eval_checks_every_scenario_and_the_figure_folder_before_flying(tmp_path, capsys):
    """A typo in the second scenario, and an --out that cannot be a folder, had been found only
    after the first scenario's searches were flown (the figures after every search)."""
    from policies.__main__ import main

    assert main(["eval", "--policy", "greedy", "--scenario", "plain,nosuch", "--episodes", "1",
                 "--no-progress"]) == 2
    out = capsys.readouterr()
    assert "scenario 'nosuch'" in out.err and "greedy" not in out.out  # no table: nothing was flown
    blocker = tmp_path / "afile"
    blocker.write_text("x")
    assert main(["eval", "--policy", "greedy", "--episodes", "1", "--out", str(blocker / "figs"),
                 "--no-progress"]) == 2
    out = capsys.readouterr()
    assert "--out" in out.err and "greedy" not in out.out


def test_eval_names_each_policy_once_and_refuses_an_empty_list(capsys):
    from policies.__main__ import main

    assert main(["eval", "--policy", "greedy,greedy", "--episodes", "1", "--json", "--no-progress"]) == 0
    rows = [json.loads(line) for line in capsys.readouterr().out.splitlines() if line.strip()]
    assert [r["policy"] for r in rows] == ["greedy"]
    for flag in ("--policy", "--scenario"):
        assert main(["eval", flag, ",", "--episodes", "1", "--no-progress"]) == 2
        assert f"{flag} names nothing" in capsys.readouterr().err


def test_eval_refuses_a_seed_option_and_a_weights_folder(tmp_path, capsys):
    """--set POLICY.seed had been ignored (each search is seeded by the evaluation) or failed
    with numpy's message; a weights path that is a folder was said not to exist."""
    from policies.__main__ import main

    assert main(["eval", "--policy", "bayes", "--set", "bayes.seed=3", "--episodes", "1", "--no-progress"]) == 2
    assert "use --seed" in capsys.readouterr().err
    assert main(["eval", "--policy", "meta", "--set", f"meta.weights={tmp_path}", "--episodes", "1",
                 "--no-progress"]) == 2
    assert "is not a file" in capsys.readouterr().err
