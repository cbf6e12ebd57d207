"""`scripts/channel_genie.py`: the world's own channel as a filter beside bayes."""

from __future__ import annotations

import numpy as np
import pytest
from scripts_testlib import load_script

from policies.evaluation import episode_task
from policies.tasks import make_task

cg = load_script("channel_genie")


@pytest.fixture(scope="module")
def canyon():
    return episode_task(make_task("canyon"), 0, 0)


def test_the_genie_predicts_the_worlds_mean_power_from_the_persons_own_point(canyon):
    person = np.array([canyon.person_en_m])
    genie = cg.ChannelGenie(canyon, person, np.ones(1))
    path = [(canyon.person_en_m[0] + dx, canyon.person_en_m[1] + dy) for dx, dy in
            ((0.0, 0.0), (150.0, 0.0), (0.0, -400.0), (-900.0, -600.0))]
    for east, north in path:
        mean, sigma, fade_var, los = genie.model((east, north))
        world, nu = canyon.channel._exact(np.array([[east, north, canyon.altitude_m]]))
        fade_mean = genie.fad_los[0] if los[0] else genie.fad_nlos[0]
        assert mean[0] - fade_mean == pytest.approx(world[0], abs=1e-6)
        assert los[0] == (nu[0] <= 0.0)
        elev = np.degrees(np.arctan2(canyon.altitude_m - genie.tx[0, 2], np.hypot(east - person[0, 0], north - person[0, 1])))
        assert sigma[0] == pytest.approx(canyon.channel.shadowing_sigma_db(elev, los[0]))
        assert fade_var[0] > 0.0
    # the NLoS fading (Rayleigh, averaged over the packet) spreads wider than the LoS one
    assert genie.fad_nlos[1] > genie.fad_los[1] > 0.0 and genie.fad_nlos[0] < genie.fad_los[0] < 0.0


def test_the_worlds_own_reports_put_the_genies_mass_on_the_person(canyon):
    pts, prior = cg.hypotheses(canyon, 20.0, 5.0, whole_area=False)
    assert len(pts) > 100
    heights = canyon.channel.terrain.height_at(pts[:, 0], pts[:, 1])
    assert np.all(heights < canyon.channel.terrain.heights_m.min() + 5.0)
    genie = cg.ChannelGenie(canyon, pts, prior)
    # a straight leg towards the person from 600 m, the world's beacons (their true signal power)
    start = np.array(canyon.person_en_m) + np.array([0.0, -600.0])
    pos = np.array([start + np.array([0.0, 40.0 * k]) for k in range(12)])
    pkt = canyon.channel.sample(np.column_stack([pos, np.full(len(pos), canyon.altitude_m)]),
                                np.random.default_rng(0))
    heard = np.asarray(pkt.received, bool)
    assert heard.all()
    w = genie.posterior(pos, pkt.prx_true_dbm, heard)
    assert w.sum() == pytest.approx(1.0)
    m100, m200, r95, err = cg.stats(w, genie.e, genie.n, canyon.person_en_m)
    prior_m200 = cg.stats(prior / prior.sum(), genie.e, genie.n, canyon.person_en_m)[1]
    assert prior_m200 < 0.1 and m200 > 0.6 and err < 100.0
    # the same reports with the reference power unknown say less
    vague = cg.ChannelGenie(canyon, pts, prior, p0_sd_db=10.0).posterior(pos, pkt.prx_true_dbm, heard)
    assert cg.stats(vague, genie.e, genie.n, canyon.person_en_m)[1] < m200
    # lost beacons are scored as censored: lost all along the leg is unlike a person under its end
    lost = genie.posterior(pos, pkt.prx_true_dbm, np.zeros(len(pos), bool))
    assert cg.stats(lost, genie.e, genie.n, canyon.person_en_m)[1] < 0.05


def test_the_table_has_a_row_per_checkpoint_and_bad_arguments_are_named(capsys):
    assert cg.main(["--episodes", "0", "--checkpoints", "1,3"]) == 0
    rows = [line for line in capsys.readouterr().out.splitlines() if line.startswith("| 0 |")]
    assert [row.split("|")[3].strip() for row in rows] == ["1", "3"]
    for bad in (["--checkpoints", "0"], ["--episodes", "x"]):
        with pytest.raises(SystemExit) as exc:
            cg.main(bad)
        assert exc.value.code == 2
    assert "--checkpoints" in capsys.readouterr().err


def test_with_person_adds_the_persons_own_point_weighed_as_one_low_ground_point(canyon, capsys):
    pts, prior = cg.hypotheses(canyon, 60.0, 5.0, whole_area=False)
    both, w = cg.with_person(pts, prior, canyon)
    assert len(both) == len(pts) + 1 and w[-1] == 1.0
    np.testing.assert_array_equal(both[-1], np.asarray(canyon.person_en_m, float)[:2])
    np.testing.assert_array_equal(both[:-1], pts)
    # the table with it: the same search, and the genie's mass near the person no less
    tables = []
    for extra in ([], ["--with-person"]):
        assert cg.main(["--episodes", "0", "--checkpoints", "20", "--spacing-m", "60", *extra]) == 0
        tables.append([r for r in capsys.readouterr().out.splitlines() if r.startswith("| 0 |")])
    without, with_p = ([float(c) for c in t[0].split("|")[1:-1]] for t in tables)
    assert without[:4] == with_p[:4] and without[8:] == with_p[8:]  # (bayes's columns, the same flight)
    assert with_p[4] >= without[4] - 0.01  # m100
