"""bayes's options: how they arrive (flat or nested under grid=), what a bad one says, and the
exponent prior's weight before any report."""

from __future__ import annotations

import numpy as np
import pytest

from policies.bayes import BayesPolicy
from policies.bayes_params import BayesParams
from policies.registry import make
from policies.tasks import make_task


def test_grid_options_arrive_flat_or_nested_and_unknown_ones_are_refused():
    flat = make("bayes", temper=0.4, look_threshold=0.3)
    nested = make("bayes", grid={"temper": 0.4}, look_threshold=0.3)
    assert flat.params == nested.params
    assert nested.params.grid.temper == 0.4 and nested.params.look_threshold == 0.3
    with pytest.raises(TypeError, match="nope"):
        make("bayes", grid={"nope": 1})
    with pytest.raises(TypeError, match="unknown option"):
        make("bayes", nope=1)


@pytest.mark.parametrize("bad, key", [({"exponent_prior": (1.0, 2.0)}, "exponent_prior"),
                                      ({"exponent_prior": (1.0, 0.0, 1.0)}, "exponent_prior"),
                                      ({"exponents": (2.0, 2.5)}, "exponent_prior"),
                                      ({"temper": 0.0}, "temper"), ({"temper": 1.5}, "temper"),
                                      ({"temper_flat": -0.25}, "temper_flat"),
                                      ({"temper_flat": "0.25"}, "temper_flat"),
                                      ({"temper_flat_loss_exponent": -1.0}, "temper_flat_loss_exponent"),
                                      ({"temper_flat_max": 0.0}, "temper_flat_max"),
                                      ({"temper_flat_max": "0.5"}, "temper_flat_max"),
                                      ({"temper_refined": 0.0}, "temper_refined"),
                                      ({"temper_refined": 1.2}, "temper_refined"),
                                      ({"terrain_subcells_max": 0}, "terrain_subcells_max"),
                                      ({"predict_samples": -1}, "predict_samples"),
                                      ({"predict_samples": 2.5}, "predict_samples"),
                                      ({"terrain_subcells_max": 2.5}, "terrain_subcells_max"),
                                      ({"terrain_subcell_m": 0.0}, "terrain_subcell_m"),
                                      ({"terrain_steep_m": -5.0}, "terrain_steep_m"),
                                      ({"terrain_steep_m": "20"}, "terrain_steep_m"),
                                      ({"terrain_steep_subcell_m": -1.0}, "terrain_steep_subcell_m"),
                                      ({"terrain_steep_subcells_max": 0}, "terrain_steep_subcells_max"),
                                      ({"low_ground_prior": 1.0}, "low_ground_prior"),
                                      ({"low_ground_prior": -0.1}, "low_ground_prior"),
                                      ({"low_ground_scale_m": 0.0}, "low_ground_scale_m"),
                                      ({"terrain_samples": 1}, "terrain_samples"),
                                      ({"terrain_samples_refined": 2.5}, "terrain_samples_refined")])
def test_a_bad_grid_option_names_its_key(bad, key):
    with pytest.raises(ValueError, match=key):
        BayesParams(**bad)


@pytest.mark.parametrize("bad, key", [({"info_progress": -0.01}, "info_progress"),
                                      ({"info_progress_flat": float("nan")}, "info_progress_flat"),
                                      ({"info_progress_flat": "0.01"}, "info_progress_flat"),
                                      ({"looked_revert_mass": 1.5}, "looked_revert_mass"),
                                      ({"looked_revert_mass": -0.1}, "looked_revert_mass"),
                                      ({"looked_temper_factor": 0.0}, "looked_temper_factor"),
                                      ({"looked_temper_factor": 1.5}, "looked_temper_factor"),
                                      ({"info_measure": "entropy"}, "info_measure"),
                                      ({"info_points": 0}, "info_points"),
                                      ({"refine_replay_max": -1}, "refine_replay_max")])
def test_a_bad_planner_option_names_its_key(bad, key):
    with pytest.raises(ValueError, match=key):
        make("bayes", **bad)


def test_over_flat_ground_a_step_closed_is_worth_info_progress_flat_and_over_relief_info_progress():
    """The far field's legs weigh what they tell against the distance they close: on a plain
    (where the bearing comes only from the slope along legs) a step closed is worth
    ``info_progress_flat``, in the canyon ``info_progress``; None takes ``info_progress`` on
    both, and the weight decides which leg is flown."""
    weights = {}
    for scenario in ("plain", "canyon"):
        for flat in (0.01, None):
            pol = BayesPolicy(seed=0, info_progress=0.02, info_progress_flat=flat)
            pol.reset(make_task(scenario).context(simulation=True))
            weights[scenario, flat] = pol.progress_weight
    assert weights == {("plain", 0.01): 0.01, ("plain", None): 0.02,
                       ("canyon", 0.01): 0.02, ("canyon", None): 0.02}
    # the weight moves the choice: after the same straight leg of reports, from the same
    # posterior and the same candidate draws, a large weight flies the leg that closes the
    # most expected distance, no weight a leg chosen for what it tells
    task = make_task("plain")
    person = np.array([-3000.0, -5000.0])
    leg = np.array([[4000.0, -2000.0 + 40.0 * k] for k in range(60)])
    # (over four policy streams: which leg wins depends on the candidates drawn)
    closing = {0.0: [], 10.0: []}
    for seed in (3, 4, 5, 6):
        for w in (0.0, 10.0):
            pol = BayesPolicy(seed=seed, info_progress_flat=w)
            pol.reset(task.context(simulation=True))
            prx = pol.p0_nominal - 22.0 * np.log10(np.hypot(np.hypot(*(leg - person).T), 300.0))
            pol.grid.absorb(leg[:, 0], leg[:, 1], prx, np.ones(len(leg), dtype=bool))
            post = pol._post = pol.grid.position_posterior()
            here = leg[-1]
            heading = pol._info_heading(post, here)
            g = pol.grid
            mean = np.array([(post * g.e).sum(), (post * g.n).sum()])
            closing[w].append(float(heading @ (mean - here) / np.hypot(*(mean - here))))
    assert min(closing[10.0]) > 0.75, closing  # within about 40 degrees of the posterior's mean
    assert np.mean(closing[10.0]) > np.mean(closing[0.0]) + 0.5, closing


@pytest.mark.parametrize("prior", [None, (1.0, 2.0, 1.0), (3.0, 1.0, 1.0)])
def test_before_any_report_the_exponent_posterior_is_the_prior(prior):
    """The grid tempers its scores; the prior enters them untempered-back, so that before the
    first report p(exponent | cell) is exactly the prior's weights at every cell."""
    task = make_task("plain")
    pol = BayesPolicy(seed=0, exponent_prior=prior)
    pol.reset(task.context(simulation=True))
    w = pol.grid._radio_weights()  # (S, K, C)
    k = len(pol.params.grid.exponents)
    want = np.full(k, 1.0 / k) if prior is None else np.asarray(prior) / np.sum(prior)
    np.testing.assert_allclose(w.sum(axis=0), np.broadcast_to(want[:, None], w.shape[1:]), rtol=1e-9)
    _, n_mean, _ = pol.grid.radio_posterior(pol.grid.position_posterior())
    assert n_mean == pytest.approx(float(np.dot(want, pol.params.grid.exponents)))


# -- the field model over the flown ground (field_cell_m) --------------------------------------
def _plain_grid(**opts):
    pol = BayesPolicy(seed=0, **opts)
    pol.reset(make_task("plain").context(simulation=True))
    return pol._make_grid((0.0, 0.0), 400.0, 40.0)


def _wander(n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    path = np.cumsum(rng.normal(0.0, 35.0, (n, 2)), axis=0)
    return path, -72.0 + rng.normal(0.0, 2.5, n)


def test_the_field_model_scores_like_the_direct_gaussian_marginal():
    """Built one row of the inverse Cholesky factor a report, the field model's log-likelihood
    must be the Gaussian marginal of all its reports with P0 integrated out, computed at once."""
    g = _plain_grid()
    g.start_field()
    g.center_en_m = (15.0, -25.0)
    path, prx = _wander(45)
    for (pe, pn), y in zip(path, prx, strict=True):
        g.absorb_one(pe, pn, y, True)
    f = g.field
    ll = f.loglik()
    sig = f.sig[: f.t]
    dist = np.hypot(path[:, None, 0] - path[None, :, 0], path[:, None, 1] - path[None, :, 1])
    cov = sig[:, None] * sig[None, :] * np.exp(-dist / g.p.decorrelation_m) + g.p.fading_db ** 2 * np.eye(len(prx))
    direct = []
    hyps = [(0, 0, 3), (0, 1, 150), (0, 2, 333), (0, 1, 400)]
    for s, k, c in hyps:
        d = np.sqrt((g.e[c] - path[:, 0]) ** 2 + (g.n[c] - path[:, 1]) ** 2 + g.v2[c])  # (above the node)
        r = prx + 10.0 * g.p.exponents[k] * np.log10(d) - f.m0[s, k, c]
        full = cov + f.p00[s, k, c]
        direct.append(-0.5 * r @ np.linalg.solve(full, r) - 0.5 * np.linalg.slogdet(full)[1])
    got = np.array([ll[h] for h in hyps])
    # equal up to the constant all hypotheses share (the shadowing covariance's determinant)
    np.testing.assert_allclose(got - got[0], np.array(direct) - direct[0], atol=1e-8)


def test_the_field_model_learns_little_from_flying_the_same_ground_again():
    """The shadowing is a field over the ground: a second pass over the same places, with the
    same reports, repeats it (only the fading is new). The AR(1) along the path counts it again."""
    path, prx = _wander(40, seed=1)
    spread = {}
    for field in (False, True):
        g = _plain_grid()
        if field:
            g.start_field()
            g.center_en_m = (0.0, 0.0)
        s0 = g.score.copy()
        for (pe, pn), y in zip(path, prx, strict=True):
            g.absorb_one(pe, pn, y, True)
        first = g.score - s0
        for (pe, pn), y in zip(path[::-1], prx[::-1], strict=True):
            g.absorb_one(pe, pn, y, True)
        second = g.score - s0 - first
        spread[field] = float(np.ptp(second)) / float(np.ptp(first))
    assert spread[True] < 0.35 * spread[False]
    assert spread[False] > 0.2  # the filter along the path takes the return as new evidence


def test_the_field_model_starts_only_on_fine_grids_over_flat_ground():
    task = make_task("plain")
    pol = BayesPolicy(seed=0, field_cell_m=100.0)
    pol.reset(task.context(simulation=True))
    assert pol.grid.field is None  # the whole-area grid keeps the filter along the path
    pol._estimate_on = lambda *_: type("E", (), {"east_m": 0.0, "north_m": 0.0, "radius95_m": 300.0})()
    assert pol._maybe_refine()
    assert pol.grid.cell_m <= 100.0 and pol.grid.field is not None
    canyon = BayesPolicy(seed=0, field_cell_m=1000.0)
    canyon.reset(make_task("canyon").context(simulation=True))
    canyon._estimate_on = pol._estimate_on
    canyon._maybe_refine()
    assert canyon.grid.field is None  # over relief the map's LoS edges tell more; off there


def test_a_refined_grid_is_finer_over_flat_ground_than_over_relief():
    """Over flat ground each cell costs one ray and the power is the only evidence: the refined
    grid has fine_cells_side_flat cells a side there, fine_cells_side over relief."""
    fake = type("E", (), {"east_m": 0.0, "north_m": 0.0, "radius95_m": 300.0})()
    sides = {}
    for scenario in ("plain", "canyon"):
        pol = BayesPolicy(seed=0)
        pol.reset(make_task(scenario).context(simulation=True))
        pol._estimate_on = lambda *_: fake
        assert pol._maybe_refine()
        sides[scenario] = pol.grid.shape[0]
    gp = BayesParams()
    assert sides == {"plain": gp.fine_cells_side_flat, "canyon": gp.fine_cells_side}
    assert gp.fine_cells_side_flat > gp.fine_cells_side


def test_a_grid_too_coarse_to_look_from_is_refined_as_soon_as_the_next_one_is_not():
    """A look at a cell's centre covers the whole cell when its half-diagonal is within the
    found radius (look_cell_factor = sqrt 2): a 75 m canyon cell is too coarse, a 54 m one is
    not. refine_to_look refines the first into the second although it is not 0.7 x finer."""
    ctx = make_task("canyon").context(simulation=True)

    def refined(r95_first, r95_then, **kw):
        pol = BayesPolicy(seed=0, **kw)
        pol.reset(ctx)
        for r95 in (r95_first, r95_then):
            pol._estimate_on = lambda *_, r=r95: type("E", (), {"east_m": 900.0, "north_m": 600.0, "radius95_m": r})()
            pol._maybe_refine()
        return pol

    pol = refined(600.0, 430.0)
    assert not pol._can_look_from(75.0) and pol._can_look_from(54.0) and not pol._can_look_from(80.0)
    assert pol.grid.cell_m == pytest.approx(2 * 1.5 * 430.0 / (pol.params.grid.fine_cells_side - 1))
    for kw in (dict(refine_to_look=False), dict(look_cell_factor=1.0)):
        kept = refined(600.0, 430.0, **kw)  # 54 m is not 0.7 x 75 m: the first refined grid stays
        assert kept.grid.cell_m == pytest.approx(2 * 1.5 * 600.0 / (kept.params.grid.fine_cells_side - 1))
    with pytest.raises(ValueError, match="look_cell_factor"):
        BayesPolicy(seed=0, look_cell_factor=0.0)


def test_the_low_ground_prior_puts_its_share_of_the_mass_on_the_canyon_floor():
    """Before any report the position posterior is the prior: with low_ground_prior w, the
    low-ground term holds w of the area's mass, so the cells the canyon's floor runs through (a
    few per cent of the area) hold several times their share; a refined grid's cells get the same density
    (sharper: its cells fall on the floor or off it); over flat ground nothing changes."""
    task = make_task("canyon")
    ctx = task.context(simulation=True)
    w = 0.5
    pol, uniform = BayesPolicy(seed=0, low_ground_prior=w), BayesPolicy(seed=0, low_ground_prior=0.0)
    pol.reset(ctx)
    uniform.reset(ctx)
    g = pol.coarse
    assert np.all(uniform.coarse.log_place == 0.0)
    dens = np.exp(g.log_place[g.inside])
    np.testing.assert_allclose((dens - 1.0).sum() / dens.sum(), w, rtol=1e-9)
    post = g.position_posterior()
    floor = (g.cell_heights_m(8).min(axis=1) < 20.0) & g.inside
    share = floor.sum() / g.inside.sum()
    assert share < 0.06 and post[floor].sum() > 3.0 * share, (share, post[floor].sum())  # 5.5 % -> 17.6 %
    # a refined grid around the person: cells on the floor weigh more than on the plateau,
    # by about the whole-area density's ratio between floor and plateau
    fine = pol._make_grid(task.person_en_m, 400.0, 33.3)
    fine.set_place_prior(*pol._place_prior)
    h = fine.cell_heights_m(4)
    on_floor, on_plateau = h.max(axis=1) < 5.0, h.min(axis=1) > 140.0
    assert on_floor.any() and on_plateau.any()
    lowest, scale, beta = pol._place_prior
    ratio = np.exp(fine.log_place[on_floor].mean() - fine.log_place[on_plateau].mean())
    expect = (1.0 + beta * np.exp(-(2.0 - lowest) / scale)) / (1.0 + beta * np.exp(-(150.0 - lowest) / scale))
    assert 0.9 * expect < ratio < 1.1 * expect and ratio > 5.0, (ratio, expect)  # 8.9 against 8.8
    plain = BayesPolicy(seed=0, low_ground_prior=w)
    plain.reset(make_task("plain").context(simulation=True))
    assert plain._place_prior is None and np.all(plain.coarse.log_place == 0.0)


def test_a_refined_grid_traces_its_rays_with_terrain_samples_refined():
    """The whole-area grid's rays take ``terrain_samples``, a refined grid's
    ``terrain_samples_refined`` (None: the same)."""
    from policies.evaluation import episode_task
    from policies.rollout import run_episode

    grids = {}
    for refined in (None, 12):
        pol = make("bayes", terrain_samples=30, terrain_samples_refined=refined)
        task = episode_task(make_task("canyon"), 0, 0)
        run_episode(pol, task, 0, max_slots=60)
        assert pol.coarse.p.terrain_samples == 30 and pol.grid is not pol.coarse  # refined by slot 60
        grids[refined] = pol.grid.p.terrain_samples
    assert grids == {None: 30, 12: 12}
