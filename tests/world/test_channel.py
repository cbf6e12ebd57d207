import numpy as np
import pytest

from sitl.world.channel import Channel, RadioParams
from sitl.world.scenario import load_scenario
from sitl.world.shadowing import exponential_field
from sitl.world.terrain import Terrain


def _flat_channel(**radio):
    t = Terrain(np.zeros((201, 201)), 50.0, (-5000.0, -5000.0))
    return Channel(t, (0.0, 0.0), RadioParams(**radio), altitude_m=300.0, seed=3)


def test_path_loss_grows_with_distance_in_los():
    ch = _flat_channel()
    d = np.array([100.0, 500.0, 1000.0, 2000.0, 4000.0])
    pts = np.column_stack([d, np.zeros_like(d), np.full_like(d, 300.0)])
    mean, los = ch.mean_and_los(pts)
    assert los.all()
    assert np.all(np.diff(mean) < 0)
    # log-distance slope: 10 n dB per decade of slant distance
    slant = np.hypot(d, 299.0)
    slope = (mean[-1] - mean[2]) / np.log10(slant[-1] / slant[2])
    assert slope == pytest.approx(-10 * 2.2, rel=0.02)


def test_shadowing_sigma_and_decorrelation():
    dc = 80.0
    f = exponential_field((-4000, 4000, -4000, 4000), dc, np.random.default_rng(42))
    v = f.values
    assert v.std() == pytest.approx(1.0, abs=0.05)
    lag = int(round(dc / f.cell_m))
    rho = np.mean(v[:, :-lag] * v[:, lag:]) / v.var()
    assert rho == pytest.approx(np.exp(-1), abs=0.05)
    # the same place gives the same shadowing within a mission (bilinear lookup is deterministic)
    e = np.array([12.3, 500.0])
    n = np.array([-40.0, 77.0])
    one_by_one = np.array([f.at(e[i:i + 1], n[i:i + 1])[0] for i in range(2)])
    assert np.array_equal(f.at(e, n), one_by_one) and np.array_equal(f.at(e, n), f.at(e.copy(), n.copy()))


def test_shadowing_spread_falls_with_elevation():
    ch = _flat_channel(sigma_los_db=5.0, sigma_floor_los_db=1.5, sigma_elevation_deg=20.0)
    # over many fields at one place: the floor straight overhead, near sigma_0 at grazing angles
    overhead = np.array([[0.0, 0.0, 300.0]])
    far = np.array([[4500.0, 0.0, 300.0]])
    vals = {"overhead": [], "far": []}
    for seed in range(300):
        ch.shadow = exponential_field(ch.terrain.extent_m, 80.0, np.random.default_rng(seed))
        vals["overhead"].append(ch.shadowing_db(overhead)[0])
        vals["far"].append(ch.shadowing_db(far)[0])
    elev_far = np.degrees(np.arctan2(299.0, 4500.0))
    expect_far = 1.5 + 3.5 * np.exp(-elev_far / 20.0)
    assert np.std(vals["overhead"]) == pytest.approx(1.5 + 3.5 * np.exp(-90 / 20), rel=0.2)
    assert np.std(vals["far"]) == pytest.approx(expect_far, rel=0.2)
    assert expect_far > 2.5 * np.std(vals["overhead"])
    # NLoS spreads more than LoS at the same elevation
    assert ch.shadowing_sigma_db(10.0, False) > ch.shadowing_sigma_db(10.0, True)
    # and with a flat profile the channel's shadowing is the field scaled by sigma
    flat = _flat_channel(sigma_los_db=5.0, sigma_floor_los_db=5.0)
    pts = np.column_stack([np.linspace(-4000, 4000, 3000), np.linspace(-3000, 3500, 3000), np.full(3000, 300.0)])
    assert flat.shadowing_db(pts).std() == pytest.approx(5.0, rel=0.15)


def test_packets_lost_below_the_demodulation_floor():
    ch = _flat_channel(tx_power_dbm=-40.0)  # far too weak at 4 km
    far = np.tile([[4000.0, 0.0, 300.0]], (2000, 1))
    pkt = ch.sample(far, np.random.default_rng(0))
    snr_true = pkt.prx_true_dbm - ch.radio.noise_dbm
    assert np.array_equal(pkt.received, snr_true >= ch.radio.demod_floor_db)
    assert np.isnan(pkt.rssi_dbm[~pkt.received]).all()
    near = np.tile([[50.0, 0.0, 300.0]], (200, 1))
    assert ch.sample(near, np.random.default_rng(0)).received.all()


def test_reported_values_are_quantised_like_the_chip():
    ch = _flat_channel()
    pts = np.column_stack([np.linspace(100, 3000, 500), np.zeros(500), np.full(500, 300.0)])
    pkt = ch.sample(pts, np.random.default_rng(1))
    ok = pkt.received
    assert np.all(pkt.snr_db[ok] * 4 == np.rint(pkt.snr_db[ok] * 4))
    assert np.all(pkt.rssi_dbm[ok & (pkt.snr_db >= 0)] == np.rint(pkt.rssi_dbm[ok & (pkt.snr_db >= 0)]))


def test_fading_is_rician_in_los_and_rayleigh_in_nlos_for_a_static_receiver():
    ch = _flat_channel(rician_k_db=6.0, nakagami_m_nlos=1.0, fading_samples_per_packet=1.0)
    rng = np.random.default_rng(5)
    los = ch.fading_db(np.ones(200_000, dtype=bool), rng)
    nlos = ch.fading_db(np.zeros(200_000, dtype=bool), rng)
    lin_l, lin_n = 10 ** (los / 10), 10 ** (nlos / 10)
    assert lin_l.mean() == pytest.approx(1.0, abs=0.01) and lin_n.mean() == pytest.approx(1.0, abs=0.01)
    # Rayleigh power is exponential: P(|h|^2 < 0.1) = 1 - e^-0.1; Rician with K = 4 is far less deep
    assert np.mean(lin_n < 0.1) == pytest.approx(1 - np.exp(-0.1), abs=0.01)
    assert np.mean(lin_l < 0.1) < 0.02


def test_averaging_over_the_packet_shrinks_the_fades():
    rng = np.random.default_rng(6)
    nlos = np.zeros(100_000, dtype=bool)
    static = _flat_channel(fading_samples_per_packet=1.0).fading_db(nlos, rng)
    moving = _flat_channel(fading_samples_per_packet=6.0).fading_db(nlos, rng)
    assert static.std() == pytest.approx(5.57, abs=0.1)  # Rayleigh in dB: pi/sqrt(6) * 10/ln 10
    assert moving.std() < 0.45 * static.std()
    assert (10 ** (moving / 10)).mean() == pytest.approx(1.0, abs=0.01)


def test_canyon_channel_mean_power_peaks_over_the_person():
    sc = load_scenario("canyon")
    ch = sc.build_channel()
    pe, pn = sc.person_en_m
    over = ch.mean_power_dbm([[pe, pn, 300.0]])[0]
    start = ch.mean_power_dbm([[0.0, 0.0, 300.0]])[0]
    assert over > start + 30.0
    assert ch.los([[pe, pn, 300.0]])[0] and not ch.los([[0.0, 0.0, 300.0]])[0]
    # the exact (off-map) path agrees with the map at the flight altitude
    pts = np.array([[300.0, 200.0, 300.0], [-900.0, 1500.0, 300.0]])
    exact, _ = ch._exact(pts)
    assert np.allclose(ch.mean_power_dbm(pts), exact, atol=3.0)


@pytest.mark.parametrize(
    "knob, value",
    [("bw_hz", 0.0), ("freq_mhz", -433.0), ("decorrelation_m", 0.0), ("map_cell_m", -20.0),
     ("nakagami_m_nlos", 0.0), ("sigma_los_db", -5.0), ("sigma_floor_los_db", -0.1), ("sf", 13), ("cr", 5),
     ("fading_samples_per_packet", 0.0), ("tx_power_dbm", float("nan"))],
)
def test_radio_params_refuse_values_outside_their_physical_range(knob, value):
    with pytest.raises(ValueError, match=f"RadioParams.{knob} "):
        RadioParams(**{knob: value})


def test_radio_params_keep_other_spreading_factors_for_the_world_model():
    """Only the scenario and the link hold the radio to the firmware's SF9; the model itself covers SF6..12."""
    assert RadioParams(sf=12).demod_floor_db == -20.0
    assert RadioParams(sigma_los_db=0.0, nakagami_m_nlos=0.5).sigma_los_db == 0.0


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_a_position_that_is_not_finite_is_refused_naming_it(bad):
    ch = _flat_channel()
    pos = np.array([[100.0, 0.0, 300.0], [200.0, bad, 300.0]])
    with pytest.raises(ValueError, match=r"drone position must be finite .*\[200\.0, (nan|inf), 300\.0\]"):
        ch.sample(pos, np.random.default_rng(0))
