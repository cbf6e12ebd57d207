"""bayes's options: how they arrive (flat or nested under grid=), what a bad one says, and the
exponent prior's weight before any report."""

from __future__ import annotations

import numpy as np
import pytest

from policies.bayes import BayesPolicy
from policies.bayes_grid import BayesParams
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
                                      ({"exponents": (2.0, 2.5)}, "exponent_prior")])
def test_a_bad_grid_option_names_its_key(bad, key):
    with pytest.raises(ValueError, match=key):
        BayesParams(**bad)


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
