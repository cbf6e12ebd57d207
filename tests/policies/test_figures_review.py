"""The figures of ``policies eval --out`` (``policies.figures``) and of the scripts that draw
policies (search phases, posterior snapshots, the paper protocol's learning curves): what the
curves hold (no carried-forward readings, no padding after a search ends), one colour per
policy everywhere, titles and file names that name the run, and the map's scale marks.

The figures are inspected as drawn: ``Figure.savefig`` is wrapped to keep each figure."""

from __future__ import annotations

import json
import math
import warnings

import matplotlib

matplotlib.use("Agg")
import matplotlib.figure  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.colors import to_rgba  # noqa: E402
from matplotlib.patches import Circle  # noqa: E402
from scripts_testlib import load_script

from policies.evaluation import PolicyRun  # noqa: E402
from policies.figures import (  # noqa: E402
    FIGURE_NAMES,
    POLICY_COLOURS,
    distance_series,
    policy_colour,
    received_power_series,
    write_figures,
)
from policies.rollout import EpisodeResult  # noqa: E402
from policies.tasks import make_task  # noqa: E402

NAN = float("nan")


_script = load_script


@pytest.fixture
def drawn(monkeypatch):
    """The figures saved during the test, in order."""
    figs = []
    original = matplotlib.figure.Figure.savefig

    def keep(self, *args, **kwargs):
        figs.append((self, kwargs))
        return original(self, *args, **kwargs)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", keep)
    return figs


def _episode(prx, person, found: bool, max_slots: int = 600) -> EpisodeResult:
    prx = np.asarray(prx, dtype=float)
    n = prx.size
    pos = np.linspace(np.asarray(person) + (-900.0, -600.0), np.asarray(person) + (0.0, 20.0), n)
    dist = np.hypot(*(pos - np.asarray(person)).T)
    return EpisodeResult(found=found, slots=n - 1 if found else max_slots + 1, pos_en_m=pos, prx_dbm=prx,
                         distance_m=dist, estimate_error_m=NAN, estimate_radius95_m=NAN)


def test_received_power_is_a_gap_where_no_running_episode_heard_and_ends_with_the_last_episode():
    a = _episode([-100, NAN, -90, -80], (0, 0), True)              # found: ends at slot 3
    b = _episode([-110, NAN, NAN, -70, -60, NAN, -50], (0, 0), True)  # ends at slot 6
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # an all-lost slot is a gap, not a RuntimeWarning
        y = received_power_series([a, b])
    assert y.shape == (7,)  # the longest episode's end, not the battery's
    assert math.isnan(y[1])  # lost in both
    assert y[2] == -90  # only a heard it: b's lost beacon is not carried forward
    assert y[3] == -75
    assert y[4] == -60  # a has ended: its last reading is not held
    assert math.isnan(y[5])  # b's only running episode lost it
    assert y[6] == -50


def test_distance_median_is_over_the_running_episodes_and_ends_with_the_longest():
    a = _episode(np.zeros(4), (0, 0), True)
    b = _episode(np.zeros(9), (0, 0), False)
    d = distance_series([a, b])
    assert d.shape == (9,)
    assert d[3] == pytest.approx(np.median([a.distance_m[3], b.distance_m[3]]))
    assert d[4:] == pytest.approx(b.distance_m[4:])  # a found the person: it is not drawn on


def test_policy_colours_are_fixed_distinct_and_stable_for_unknown_names():
    known = ["oracle", "greedy", "rl", "meta", "bayes"]
    assert all(policy_colour(p) == POLICY_COLOURS[p] for p in known)
    assert len({to_rgba(policy_colour(p)) for p in known}) == len(known)
    assert policy_colour("bayes-variant") == policy_colour("bayes-variant")
    assert policy_colour("bayes-variant") not in {POLICY_COLOURS[p] for p in known}


def _runs(task):
    person = task.person_en_m
    return {
        "oracle": PolicyRun("oracle", "canyon", [_episode([-120, -100, -80, -60], person, True),
                                                  _episode([-121, -101, -79, -61], person, True)]),
        "greedy": PolicyRun("greedy", "canyon", [_episode([-130, NAN, NAN, -125, NAN, -128, NAN, -126], person, False),
                                                  _episode([-131, NAN, -127, NAN, NAN, -129, NAN, -120, -119],
                                                           person, False)]),
    }


def test_eval_figures_show_what_was_measured_name_the_run_and_keep_the_policy_colours(tmp_path, drawn):
    task = make_task("canyon", loss_probability=0.5)
    runs = _runs(task)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)  # slots 1 and 4: lost in every greedy episode
        paths = write_figures(tmp_path, task, runs, seed=3, loss=0.5)
    assert [p.name for p in paths] == [f"canyon_loss50_{n}.png" for n in FIGURE_NAMES]
    assert all(p.read_bytes()[:4] == b"\x89PNG" for p in paths)
    (power, _), (dist, _), (traj, _) = drawn
    for fig in (power, dist, traj):
        title = fig.axes[0].get_title()
        assert "canyon" in title and "2 episodes" in title and "seed 3" in title and "beacon loss 50%" in title
    # received power: the measured medians, a gap where every running episode lost it, an end
    lines = {ln.get_label().split(" ")[0]: ln for ln in power.axes[0].get_lines()}
    for pol, run in runs.items():
        ln = lines[pol]
        assert to_rgba(ln.get_color()) == to_rgba(policy_colour(pol))
        y = np.asarray(ln.get_ydata(), dtype=float)
        assert np.allclose(y, received_power_series(run.episodes), equal_nan=True)
        assert ln.get_xdata()[-1] == max(len(e.prx_dbm) for e in run.episodes) - 1
    assert len(lines["oracle"].get_xdata()) == 4  # found at slot 3: not drawn on to the battery's end
    assert math.isnan(lines["greedy"].get_ydata()[4])
    assert "median of 2 episodes" in power.axes[0].get_ylabel()
    # distance: ends where the longest episode ended, log axis, the found radius
    ax = dist.axes[0]
    assert ax.get_yscale() == "log"
    curves = [ln for ln in ax.get_lines() if len(ln.get_xdata()) > 2]
    assert [len(ln.get_xdata()) for ln in curves] == [4, 9]
    assert [to_rgba(ln.get_color()) for ln in curves] == [to_rgba(policy_colour(p)) for p in runs]
    assert any(np.allclose(ln.get_ydata(), task.found_radius_m) for ln in ax.get_lines())
    # the map: land colours (the lowest ground is not blue), the found radius to scale, a colour
    # bar no taller than the map, the start and end of each path, the policies' slots
    ax = traj.axes[0]
    rgb = np.asarray(ax.images[0].get_array())
    h = np.asarray(task.channel.terrain.heights_m)
    low = rgb[np.unravel_index(np.argmin(h), h.shape)][:3]
    assert low[2] < max(low[0], low[1])
    circles = [p for p in ax.patches if isinstance(p, Circle)]
    assert circles and circles[0].get_radius() == task.found_radius_m
    cbar = [a for a in traj.axes if a.get_ylabel() == "ground height (m)"]
    assert len(cbar) == 1
    assert cbar[0].get_window_extent().height <= ax.get_window_extent().height + 1.0
    markers = {ln.get_marker() for ln in ax.get_lines()}
    assert {"^", "o", "x", "*"} <= markers
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "oracle: found in 3 slots" in labels and "greedy: not found in 7 slots" in labels
    assert "trajectories of episode 0 of seed 3" in ax.get_title()


def test_one_episode_is_not_called_a_median(tmp_path, drawn):
    task = make_task("canyon")
    runs = {k: PolicyRun(k, "canyon", v.episodes[:1]) for k, v in _runs(task).items()}
    paths = write_figures(tmp_path, task, runs, seed=0)
    assert [p.name for p in paths] == [f"canyon_{n}.png" for n in FIGURE_NAMES]  # no loss set: no suffix
    for fig, _ in drawn[:2]:
        label = fig.axes[0].get_ylabel()
        assert "(1 episode)" in label and "median" not in label
    assert "beacon loss" not in drawn[0][0].axes[0].get_title()


def test_eval_help_lists_the_figure_files_and_what_they_show(capsys):
    from policies.__main__ import main

    with pytest.raises(SystemExit):
        main(["eval", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    for name in ("SCENARIO_received_power.png", "SCENARIO_distance.png", "SCENARIO_trajectories.png"):
        assert name in out
    assert "episode 0" in out and "_loss" in out


def test_a_two_policy_eval_writes_its_files_and_a_loss_run_does_not_overwrite_them(tmp_path, capsys):
    from policies.__main__ import main

    base = ["eval", "--policy", "oracle,greedy", "--scenario", "canyon", "--episodes", "1", "--seed", "4",
            "--no-progress", "--out", str(tmp_path)]
    assert main(base) == 0
    assert main([*base, "--loss", "0.5"]) == 0
    for stem in ("canyon", "canyon_loss50"):
        for n in FIGURE_NAMES:
            assert (tmp_path / f"{stem}_{n}.png").read_bytes()[:4] == b"\x89PNG"
    assert "replaced" not in capsys.readouterr().out
    assert main([*base, "--loss", "0.5"]) == 0
    assert "replaced 3 from an earlier run" in capsys.readouterr().out


def test_search_phases_hatches_the_censored_slots_and_says_how_many_were_found(tmp_path, drawn):
    sp = _script("search_phases")
    found = _episode(np.zeros(6), (0, 0), True)
    found.distance_m[:] = [1000, 700, 450, 300, 120, 40]
    lost = _episode(np.zeros(21), (0, 0), False, max_slots=20)
    lost.distance_m[:] = np.r_[np.linspace(1000, 480, 11), np.full(10, 450.0)]  # half-way at 10, never 400 m
    within = [400.0, 200.0]
    names, spent = sp.phases([found, lost], within, 20)
    cens = sp.censored([found, lost], within, 20)
    assert cens.tolist() == [[False] * 4, [False, True, True, True]]
    _, ospent = sp.phases([found, found], within, 20)
    row = sp.summarise("greedy", "canyon", names, spent, ospent, cens, sp.censored([found, found], within, 20))
    assert row["found"] == 1 and row["oracle_found"] == 2
    assert row["phases"][1]["censored_slots_mean"] == pytest.approx((21 - 10) / 2)  # half-way at slot 10
    sp.plot([row], tmp_path / "p.png", seed=0)
    ax = drawn[0][0].axes[0]
    ticks = [t.get_text() for t in ax.get_yticklabels()]
    assert ticks == ["oracle (canyon), 2/2 found", "greedy (canyon), 1/2 found"]
    assert [to_rgba(t.get_color()) for t in ax.get_yticklabels()] == [to_rgba(policy_colour(p))
                                                                        for p in ("oracle", "greedy")]
    hatched = [p for p in ax.patches if p.get_hatch()]
    assert len(hatched) == 1 and hatched[0].get_width() == pytest.approx(5.5)


def test_learning_curves_tell_the_geometries_apart_in_the_policy_colours(tmp_path, drawn):
    pp = _script("paper_protocol")
    rows = [{"algo": a, "bearing_deg": float(b), "shadow_seed": 5, "train_slots": t, "slots_median": 601.0 - t}
            for a in ("rl", "meta") for b in (30, 120) for t in (0, 100)]
    pp.plot(rows, tmp_path / "lc.png", "canyon")
    ax = drawn[0][0].axes[0]
    curves = [ln for ln in ax.get_lines() if ln.get_marker() not in (None, "", "None")]  # (not the oracle's)
    assert len(curves) == 4
    styles = {(to_rgba(ln.get_color()), ln.get_linestyle(), ln.get_marker()) for ln in curves}
    assert len(styles) == 4  # no two geometries of an arm look alike
    assert {c for c, _, _ in styles} == {to_rgba(policy_colour("rl")), to_rgba(policy_colour("meta"))}
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "bearing 30°" in labels and "bearing 120°" in labels and "rl" in labels and "meta" in labels


def test_posterior_snapshots_share_one_colour_bar_and_mark_the_estimate_to_scale(tmp_path, drawn):
    ps = _script("posterior_snapshots")
    out = tmp_path / "p.png"
    assert ps.main(["--search", "1", "--slots", "0,3", "--out", str(out)]) == 0
    fig, kwargs = drawn[0]
    assert kwargs.get("dpi", 0) >= 110
    bars = [a for a in fig.axes if "log10 posterior mass" in a.get_ylabel()]
    assert len(bars) == 1 and len(fig.axes) == 3  # two panels, one colour bar
    est: dict = {}
    ps.snapshots("canyon", 0, 1, [3], {}, est)
    panel = fig.axes[1]
    circles = [p for p in panel.patches if isinstance(p, Circle)]
    assert len(circles) == 1 and circles[0].get_radius() == pytest.approx(est[3].radius95_m)
    assert circles[0].center == pytest.approx((est[3].east_m, est[3].north_m))
    assert panel.xaxis.get_major_formatter()(2000.0, 0) == "2"  # km
    assert fig.axes[0].get_ylabel().endswith("north (km)") and fig.axes[0].get_xlabel() == "east (km)"


def test_the_colours_of_a_policy_agree_between_figures(tmp_path, drawn):
    """The same name gets the same colour in the eval figures and the scripts' figures."""
    task = make_task("canyon")
    write_figures(tmp_path, task, _runs(task), seed=0)
    sp = _script("search_phases")
    row = {"policy": "greedy", "scenario": "canyon", "episodes": 1, "found": 0, "oracle_found": 1,
           "phases": [{"phase": "x", "slots_mean": 601.0, "oracle_slots_mean": 31.0, "censored_slots_mean": 601.0,
                       "oracle_censored_slots_mean": 0.0}]}
    sp.plot([row], tmp_path / "s.png")
    eval_greedy = [ln for ln in drawn[0][0].axes[0].get_lines() if ln.get_label().startswith("greedy")][0]
    phases_greedy = [t for t in drawn[-1][0].axes[0].get_yticklabels() if t.get_text().startswith("greedy")][0]
    assert to_rgba(eval_greedy.get_color()) == to_rgba(phases_greedy.get_color()) == to_rgba("tab:orange")
    json.dumps(POLICY_COLOURS)  # plain names, for other tools
