"""The learned policies: tiny real training runs through ``python -m policies train``,
the shipped weights, weights-file errors, determinism, and flying from SlotObservations."""

from __future__ import annotations

import math
import re
import shlex
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch

import policies
from policies.api import Move, SearchContext, SlotObservation
from policies.env import LoRaSAREnv
from policies.learned import DEFAULT_WEIGHTS, LearnedPolicy, WeightsError
from policies.learned.net import NetConfig, PolicyNet, load_weights, save_weights
from policies.rollout import run_episode
from policies.tasks import make_task
from policies.train import TrainConfig, evaluate_net

ROOT = Path(__file__).resolve().parents[2]
#: the tiny setting: plain, start 600 m west of the person (fixed bearing), 60-slot budget
TINY = ["--scenarios", "plain", "--start-bearing-deg", "180", "--curriculum-start-frac", "0.1",
        "--max-distance-frac", "0.1", "--max-slots", "60", "--n-envs", "64", "--chunk-len", "32",
        "--minibatches", "2", "--seed", "3", "--no-progress"]


def _train(algo: str, out: Path, steps: int) -> None:
    cmd = [sys.executable, "-m", "policies", "train", algo, "--steps", str(steps), "--out", str(out), *TINY,
           "--radio-variants", "0" if algo == "rl" else "2", "--lr", "2e-3"]
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert out.is_file()


def _tiny_cfg(algo: str) -> TrainConfig:
    return TrainConfig(algo=algo, scenarios=("plain",), start_bearing_deg=180.0, curriculum_start_frac=0.1,
                       max_distance_frac=0.1, max_slots=60, n_envs=64, chunk_len=32, minibatches=2, seed=3,
                       progress=False, radio_variants=0 if algo == "rl" else 2)


@pytest.mark.slow
@pytest.mark.timeout(400)
@pytest.mark.parametrize("algo", ["rl", "meta"])
def test_tiny_training_improves_mean_return(algo, tmp_path):
    out = tmp_path / f"{algo}.pt"
    # the default learner (clipped surrogate, 4 epochs, no imitation) over ~800 tiny searches
    _train(algo, out, steps=49_152)
    trained, blob = load_weights(out, kind=algo)
    assert blob["progress"]["steps"] >= 49_152
    torch.manual_seed(3)
    untrained = PolicyNet(trained.cfg)
    cfg = _tiny_cfg(algo)
    before = evaluate_net(untrained, cfg, episodes=64, seed=99)
    after = evaluate_net(trained, cfg, episodes=64, seed=99)
    assert after["return"] > before["return"] + 2.0, (before, after)


@pytest.mark.timeout(400)
def test_resume_continues_the_step_count(tmp_path):
    out = tmp_path / "rl.pt"
    _train("rl", out, steps=2048)
    first = load_weights(out, "rl")[1]["progress"]["steps"]
    cmd = [sys.executable, "-m", "policies", "train", "rl", "--steps", str(2 * first), "--out", str(out),
           "--resume", str(out), *TINY]
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert load_weights(out, "rl")[1]["progress"]["steps"] == 2 * first


@pytest.mark.timeout(300)
def test_init_from_starts_from_the_given_network_and_checks_its_shape(tmp_path):
    out = tmp_path / "tuned.pt"
    # learning rate 0: the run must end exactly where it started, i.e. at the shipped network
    cmd = [sys.executable, "-m", "policies", "train", "rl", "--steps", "2048", "--out", str(out), *TINY,
           "--lr", "0", "--init-from", str(DEFAULT_WEIGHTS["rl"]), "--shadow-seed", "5"]
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    tuned, blob = load_weights(out, "rl")
    shipped, _ = load_weights(DEFAULT_WEIGHTS["rl"], "rl")
    for (k, a), b in zip(tuned.state_dict().items(), shipped.state_dict().values(), strict=True):
        assert torch.equal(a, b), k
    assert blob["meta"]["train_config"]["shadow_seed"] == 5
    small = tmp_path / "small.pt"
    save_weights(small, PolicyNet(NetConfig(lstm_hidden=8, fc_hidden=8)), "rl")
    cmd[cmd.index(str(DEFAULT_WEIGHTS["rl"]))] = str(small)
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2 and "net_config" in proc.stderr, proc.stderr[-2000:]


@pytest.mark.parametrize("name", ["rl", "meta"])
def test_shipped_weights_fly_one_episode(name):
    assert DEFAULT_WEIGHTS[name].is_file(), f"shipped weights {DEFAULT_WEIGHTS[name]} missing"
    pol = policies.make(name)
    task = make_task("canyon", max_slots=80)
    res = run_episode(pol, task, seed=5, start_mode="bearing")
    assert res.pos_en_m.shape[0] == (res.slots if res.found else 80) + 1
    steps = np.hypot(*np.diff(res.pos_en_m, axis=0).T)
    assert np.all((np.isclose(steps, 0.0)) | np.isclose(steps, task.step_m, atol=1e-6))


def test_missing_and_mismatched_weights_are_clear_errors(tmp_path):
    missing = tmp_path / "nope.pt"
    with pytest.raises(WeightsError, match="nope.pt"):
        policies.make("rl", weights=missing)
    small = PolicyNet(NetConfig(fc_hidden=16))
    bad = tmp_path / "bad.pt"
    save_weights(bad, small, "rl")
    blob = torch.load(bad, weights_only=False)
    blob["net_config"]["fc_hidden"] = 64
    torch.save(blob, bad)
    with pytest.raises(WeightsError, match=r"bad\.pt: tensor '\w+' has shape"):
        policies.make("rl", weights=bad)
    good = tmp_path / "good.pt"
    save_weights(good, PolicyNet(), "rl")
    with pytest.raises(WeightsError, match=r"good\.pt.*'rl'.*expected 'meta'"):
        policies.make("meta", weights=good)
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a torch file")
    with pytest.raises(WeightsError, match="junk.pt"):
        policies.make("rl", weights=junk)


@pytest.mark.parametrize("name", ["rl", "meta"])
def test_deterministic_under_a_seed(name):
    task = make_task("plain", max_slots=40)
    runs = [run_episode(policies.make(name), task, seed=11, start_mode="bearing", policy_seed=s) for s in (1, 1, 2)]
    np.testing.assert_array_equal(runs[0].pos_en_m, runs[1].pos_en_m)
    assert not np.array_equal(runs[0].pos_en_m, runs[2].pos_en_m)


def _history(n: int) -> list[SlotObservation]:
    rng = np.random.default_rng(0)
    hist, pos, last = [], np.array([100.0, -50.0]), int(Move.H)
    for k in range(n):
        lost = k % 7 == 3
        rssi = -100.0 + rng.normal()
        hist.append(SlotObservation(slot=k, t_s=2.0 * k, pos_enu_m=(pos[0], pos[1], 300.0), received=not lost,
                                    rssi_dbm=math.nan if lost else rssi, snr_db=math.nan if lost else 5.0,
                                    prx_dbm=math.nan if lost else rssi - 0.1, last_move=last))
        last = int(rng.integers(0, 4))
        pos = pos + 40.0 * np.array([[1, 0], [-1, 0], [0, 1], [0, -1]])[last]
    return hist


def test_act_from_slot_observations_is_fast_and_adapts():
    pol = policies.make("meta", seed=4)
    pol.reset(SearchContext(start_enu_m=(100.0, -50.0), radio={"floor_dbm": -129.5, "tx_power_dbm": 14.0}), seed=4)
    hist = _history(120)
    times = []
    cmds = []
    for k in range(1, len(hist) + 1):
        t0 = time.perf_counter()
        cmds.append(pol.act(hist[:k]))
        times.append(time.perf_counter() - t0)
    assert all(c.move in range(5) for c in cmds)
    assert all(math.isclose(math.hypot(*c.vel_en_m_s), 20.0) or c.move == Move.H for c in cmds)
    # the budget is 5 ms p99 on an idle core; on shared CI cores the tail is the scheduler's,
    # so the median carries the check
    assert np.median(times[5:]) < 0.005
    assert cmds[-1].info["updates"] == (len(hist) - 1) // pol.adapt_every
    assert not torch.equal(pol.phi["out_w"], pol.phi0["out_w"])


def test_rl_online_training_with_xi_changes_the_head_deterministically():
    ctx = SearchContext(start_enu_m=(100.0, -50.0), radio={"floor_dbm": -129.5})
    hist = _history(60)
    heads = []
    for _ in range(2):
        pol = policies.make("rl", online_xi=1.0)
        pol.reset(ctx, seed=9)
        for k in range(1, len(hist) + 1):
            pol.act(hist[:k])
        heads.append(pol.phi["out_w"].clone())
        assert pol.n_updates > 0
    torch.testing.assert_close(heads[0], heads[1])
    assert not torch.equal(heads[0], policies.make("rl").phi0["out_w"])


def test_policy_window_matches_the_environment_encoding():
    """The rows the policy builds from SlotObservations are the env's observation rows."""
    pol = LearnedPolicy("rl")
    w = pol.net.cfg.window
    env = LoRaSAREnv("plain", history_len=w, start_mode="bearing")
    obs, info = env.reset(seed=2)
    pol.reset(env.task.context(), seed=0)
    pol.ctx = SearchContext(start_enu_m=tuple(env.start_en_m))
    hist, last = [], int(Move.H)
    rng = np.random.default_rng(1)
    for k in range(w + 5):
        p = info["pos_en_m"]
        hist.append(SlotObservation(slot=k, t_s=2.0 * k, pos_enu_m=(p[0], p[1], 300.0), received=info["received"],
                                    rssi_dbm=info["rssi_dbm"], snr_db=info["snr_db"], prx_dbm=info["prx_dbm"],
                                    last_move=last))
        pol.act(hist)
        np.testing.assert_allclose(pol.window[0], obs, atol=1e-6)
        last = int(rng.integers(0, 5))
        obs, _, term, trunc, info = env.step(last)
        if term or trunc:
            break


def test_numpy_flight_matches_the_torch_network():
    """The one-drone numpy path (act) computes what the torch network and adapt_phi compute."""
    from policies.learned.learners import adapt_phi
    from policies.learned.net import NumpyStepper, encode_input

    torch.manual_seed(1)
    net = PolicyNet()
    stepper = NumpyStepper(net)
    rng = np.random.default_rng(0)
    window = rng.normal(size=(1, net.cfg.window, net.cfg.n_obs)).astype(np.float32)
    window[..., 5] = 1.0
    window[..., 1] = rng.random((1, net.cfg.window)) < 0.2
    inp = encode_input(window)
    h_t, _ = net.step(torch.from_numpy(inp), net.initial_state(1))
    h_n, _ = stepper.step(inp[0].astype(np.float64), np.zeros(64), np.zeros(64))
    np.testing.assert_allclose(h_n, h_t[0].detach().numpy(), atol=1e-5)
    np.testing.assert_allclose(stepper.logits(h_n, net.out_w.detach().double().numpy(),
                                              net.out_b.detach().double().numpy()),
                               net.logits(h_t)[0].detach().numpy(), atol=1e-5)
    feats = rng.normal(size=(16, 64))
    acts = rng.integers(0, 5, 16)
    adv = rng.normal(size=16)
    wgt = (rng.random(16) < 0.8).astype(float)
    phi = adapt_phi(net, net.phi(), torch.from_numpy(feats).float()[None], torch.from_numpy(acts)[None],
                    torch.from_numpy(adv).float()[None], 0.5, weight=torch.from_numpy(wgt).float()[None])
    w, b = stepper.adapt(net.out_w.detach().double().numpy(), net.out_b.detach().double().numpy(), feats, acts, adv,
                         wgt, 0.5)
    np.testing.assert_allclose(w, phi["out_w"][0].numpy(), atol=1e-5)
    np.testing.assert_allclose(b, phi["out_b"][0].numpy(), atol=1e-5)


def test_imitation_term_pulls_the_policy_towards_the_teacher():
    """The optional warm start (``--bc-fraction``, off by default): gradient steps with the
    imitation term lower the cross-entropy between the policy and the teacher's moves."""
    from policies.train import make_collector, sample_tasks, update

    cfg = _tiny_cfg("rl")
    torch.manual_seed(0)
    net = PolicyNet(NetConfig(window=cfg.window, action_repeat=cfg.action_repeat))
    tasks = sample_tasks(cfg, np.random.default_rng(0), 0.1, {"plain": [None]})
    gen = torch.Generator().manual_seed(0)
    chunk = make_collector(net, cfg, tasks, 0, gen).collect(cfg.chunk_len, teacher_prob=0.5)

    def ce() -> float:
        with torch.no_grad():
            feat = net.unroll(chunk.rows, chunk.state0, chunk.starts)
            logits = net.logits(feat).reshape(-1, 5)
            lab = chunk.labels.reshape(-1)
            return float(torch.nn.functional.cross_entropy(logits[lab >= 0], lab[lab >= 0]))

    before = ce()
    opt = torch.optim.Adam(net.parameters(), lr=3e-3)
    for _ in range(5):
        update(net, opt, chunk, cfg, gen, bc_coef=1.0)
    assert ce() < before - 0.05, (before, ce())


def _card_commands(card: Path) -> list[list[str]]:
    """The ``python -m policies train`` commands in a model card's fenced blocks, as argv lists."""
    cmds = []
    for block in re.findall(r"```\n(.*?)```", card.read_text(), flags=re.S):
        for cmd in re.sub(r"\\\n\s*", " ", block).splitlines():
            if cmd.strip().startswith("python -m policies train"):
                cmds.append(shlex.split(cmd)[3:])
    return cmds


@pytest.mark.parametrize("name", ["rl", "meta"])
def test_the_model_cards_commands_parse_and_are_the_ones_the_shipped_weights_record(name):
    from policies.__main__ import build_parser
    from policies.cli.train import config_from_args

    card = ROOT / "policies" / "weights" / f"{name}.md"
    cmds = _card_commands(card)
    assert cmds, f"{card.name}: no training command"
    configs = [config_from_args(build_parser().parse_args(argv)) for argv in cmds]
    shipped = [c for c in configs if Path(c.out) == Path("policies/weights") / f"{name}.pt"]
    assert len(shipped) == 1, f"{card.name}: one command must write policies/weights/{name}.pt"
    _, blob = load_weights(DEFAULT_WEIGHTS[name], kind=name)
    recorded = blob["meta"]["train_config"]
    for key in ("algo", "steps", "seed", "n_envs", "chunk_len", "minibatches", "epochs", "lr", "ent_coef",
                "vf_coef", "clip", "alpha1", "radio_variants", "curriculum_start_frac", "curriculum_success",
                "max_distance_frac", "max_slots", "reward_mode"):
        assert getattr(shipped[0], key) == recorded[key], f"{card.name}: {key} differs from the weights file's"
    assert list(shipped[0].scenarios) == list(recorded["scenarios"])
    # a stage that starts from another network names a file an earlier command of the card writes
    if shipped[0].init_from:
        assert any(Path(c.out) == Path(shipped[0].init_from) for c in configs if c is not shipped[0])
