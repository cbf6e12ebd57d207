"""bayes's localiser knobs (:class:`BayesParams`: the radio model's grids and priors, the
tempering, the map's sampling and the grids' sizes), each with what it does and, where it
was measured, the round of ``docs/RESULTS.md`` that chose it; the planner's are in
:mod:`policies.bayes_planner_params`. Checked when built: a bad value names its key."""

from __future__ import annotations

import math
from dataclasses import dataclass


def is_real(x) -> bool:
    """A finite int or float (not a bool, not a string)."""
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


@dataclass(frozen=True)
class BayesParams:
    """Knobs of the localiser (tuned on canyon and plain only)."""

    exponents: tuple[float, ...] = (2.0, 2.25, 2.6)
    """path-loss exponent grid"""
    sigma_scales: tuple[float, ...] = (1.0,)
    """error scale grid: multipliers of the elevation profile below"""
    sigma_los_db: tuple[float, float] = (5.0, 1.5)
    """LoS error profile: (at grazing elevation, straight overhead), dB"""
    sigma_nlos_db: tuple[float, float] = (7.0, 3.0)
    """NLoS error profile"""
    sigma_elevation_deg: float = 20.0
    """the error falls from grazing to overhead as exp(-elevation / this)"""
    fading_db: float = 1.0
    """small-scale fading and RSSI rounding left in a report, added in quadrature"""
    lost_censored_update: bool = False
    """a lost beacon also updates each hypothesis's [P0, shadowing] state, as a report under the
    demodulation floor (truncated predictive, moments matched) mixed with a dropout, not only
    its score: in the world a loss means the shadowing there is low (-4 to -10 dB in the canyon
    and the valley 1-3 km out), and still low 40 m on (the round-32 audit)"""
    node_height_from_map: bool = True
    """with a height map, the drone's height above a cell is the flight altitude less the
    cell's ground and the node's 1 m antenna (its LoS samples' ground, weighed as they are), as
    the world has it, in the distance and the elevation angle; False: the flight altitude above
    every cell (the rounds before the thirty-second), which predicts a cell on a canyon's plateau
    (150 m up) 2-7 dB too weak within 300 m of the drone"""
    use_terrain: bool = True
    """use SearchContext.terrain (when there is one) for per-cell LoS and knife-edge loss"""
    terrain_los_prior: float = 0.9
    """with a height map: probability that a report is LoS where the map says LoS (and
    1 - this where it says NLoS): the map is right most of the time, not always"""
    los_point_renew: float = 0.0
    """with a height map: the person is at one point of a cell, which of its LoS sample points
    unknown. Each cell keeps a posterior over them, and a report's LoS prior is the share in
    view under it; before each report this share of it is drawn afresh from the points' prior
    weights. 0: the person stays at one point for the whole search; 1 (the rounds before the
    thirty-seventh): drawn afresh every report, the share in view under the fixed weights, which
    charges a partly hidden cell log(share) at every report that looks in view and so starves a
    cell on a slope whose lower part the drone cannot see. Approximate still: the points share
    their cell's [P0, z] filter, and a received report is scored by the class mixture and the
    chance of being heard each at the posterior's share, not by their product's mean over the
    points (exact for lost beacons with no state update; ``los_point_exact`` for heard ones).
    0 against 1 (paired, Δ mean slots): the valley with the person 700 m off its bowl
    -99.3 +- 18.1 (found 82 -> 98 %, three geometries, 90 searches); the canyon +1.9 +- 0.7
    (200); 0.3 and 0.1 cost the canyon as much (+2.4, +2.9). Flat ground has one point a cell
    and is unchanged (docs/RESULTS.md, thirty-seventh round)"""
    los_point_renew_refined: float | None = None
    """``los_point_renew`` for the refined grids (None: the same as the whole-area grid's).
    1 there (the point posterior in the whole-area grid only), paired against the default (Δ
    mean slots, the thirty-ninth round): the canyon -0.8 +- 0.5 (200 searches), the valley with
    the person 700 m off its bowl +14.1 +- 5.8 and 98.9 -> 94.4 % found (90)"""
    los_point_tempered: bool = False
    """with the point posterior (``los_point_renew`` under 1): each report's likelihood ratio
    of a cell's points is raised to the grid's tempering (``temper``), as the report's score is
    in the cells' posterior, so the points' posterior is no surer than the cells' (False: the
    reports weighed in full; with ``los_point_exact`` too, the score's log normaliser is then
    the tempered update's, not the exact marginal). Off by default: it moved nothing (paired,
    Δ mean slots, the thirty-ninth round): the canyon +0.1 +- 0.7 (200 searches), the valley
    with the person 700 m off its bowl -1.2 +- 14.0 (90)"""
    los_point_exact: bool = False
    """with the point posterior (``los_point_renew`` under 1): a received report's score takes
    the log of the mean over the cell's points of its likelihood over the cell's (the point
    update's normaliser), so a cell is charged the exact marginal over its points, not the class
    mixture and the chance of being heard each at the posterior's share (which leaves out their
    product's spread over the points, 0.2-1.5 nats a report at a partly seen cell). Off by
    default: it moved nothing measurable (paired, Δ mean slots, the thirty-eighth round): the
    canyon +0.2 +- 0.9 (200 searches), the valley with the person 700 m off its bowl
    -10.9 +- 13.5 (90)"""
    terrain_max_excess_db: float = 25.0
    """cap on the knife-edge loss the filter predicts"""
    terrain_unseen_excess_db: float = 20.0
    """NLoS loss assumed for a cell whose sample points are all in view"""
    terrain_samples: int = 48
    """ray samples per cell and report, spaced geometrically from 5 m off the cell to where
    the ray clears the map's highest ground. 24 (the rounds before the thirty-third) gave the
    wrong LoS verdict for 9 % of the valley's paths 1-2 km out (the thirty-second round's
    audit): their spacing there, 150-300 m, steps over a ridge. Paired against 24 (Δ mean
    slots): canyon -2.2 +- 1.3 and -0.2 +- 0.8 on two seed sets of 200, +0.3 +- 1.1 with 30 %
    of the beacons lost, -1.4 +- 1.2 with the SITL's kinematics; the plain search for search
    the same (flat ground: one sample a cell); the valley (untuned) -16.0 +- 4.0 on 200, median
    128 -> 110 and 133 -> 113.5 on its two sets of 100 (docs/RESULTS.md, thirty-third round).
    The search table's valley row 134 -> 108.5. The price: ``act()`` p99 4.5 -> 5.3 ms
    offline, ``background()`` median 7 -> 12 ms, and in closed loop a decision p99 of 8.4-10.5
    ms (6.3-7.7 before)"""
    terrain_samples_refined: int | None = None
    """ray samples of a refined grid (None: ``terrain_samples``): a companion short of time can
    give its near field's ``act()`` fewer (24 with 48 for the whole-area grid: the valley's
    gain halved, -10.1 +- 5.6; ``act()`` p90 back to 24's)"""
    terrain_flat_m: float = 20.0
    """terrain whose relief over the grid is below this gets one LoS sample per cell"""
    terrain_subcell_m: float = 22.0
    """LoS is sampled at points about this far apart inside a cell, up to
    ``terrain_subcells_max`` a side: a 150 m cell of the canyon's whole-area grid 2 x 2 times
    (the cap), and so every refined cell of 33 m or more. At 75 (with ``terrain_steep_subcell_m``
    37.5) a refined cell under 56 m was sampled once, at its centre, and the canyon's floor
    (40-50 m wide) is narrower than such a cell: of the 48 m cells it runs through, 32 of 61
    had no sample on it, and a cell over the person could be judged from a wall. Paired
    against 75 / 37.5 (Δ mean slots): canyon -1.1 +- 0.5 and -1.4 +- 0.6 on two seed sets of
    200 (median 44 -> 43, 45 -> 43), -1.2 +- 0.5 on ten other geometries (400), -1.2 +- 0.7
    with 30 % of the beacons lost, -0.8 +- 0.6 with the SITL's kinematics; the whole-area grid
    and flat ground unchanged (docs/RESULTS.md, twenty-seventh round). A near-field report
    costs up to 4 x the rays it did"""
    terrain_subcells_max: int = 2
    """most LoS sample points a cell side; the rays grow with its square. 4 (with
    ``terrain_subcell_m`` = 37.5: a 150 m cell 4 x 4 times, a 70 m one 2 x 2) sees the canyon's
    floor in 70 of the whole-area grid's cells, not 52, and on four paired canyon sets of 200
    (with ``looked_revert_mass``) found 100 % in each and took 8.0 +- 2.0 slots off the mean
    (README seeds: median 61 -> 56, p90 134 -> 105). It is not the default because the canyon's
    decision median rises from 6 to 34 ms (p99 11 -> 43 ms), over the companion's 20 ms
    frame-to-setpoint target (docs/RESULTS.md, fifteenth round)"""
    terrain_steep_m: float | None = 10.0
    """a cell whose ground (probed on an 8 x 8 lattice) spans more than this is steep and is
    sampled at ``terrain_steep_subcell_m`` / ``terrain_steep_subcells_max`` instead, the rest
    as above. None: every cell alike. At 10 (388 of the canyon's 1681 whole-area cells, 1.7 x
    the rays) it kept two thirds of the 4 x 4 gain on four canyon sets of 200 (the mean fell
    4.3 +- 1.8 slots; 4 x 4 everywhere: 6.3 +- 1.7); at 20 (only the canyon's walls, 97 cells)
    none of it: the plateau's rough cells matter too (docs/RESULTS.md, sixteenth round). With
    ``far_from_slot_before`` its extra rays are traced after the command; with the looks of the
    seventeenth round it takes the canyon mean down by 7-9 slots on three sets of 200 (6.6 with
    30 % lost, 2.5 from the fixed start). The seventeenth round took it back after slow
    closed-loop flights, which turned out to share one fading sequence (the LoRa link was
    seeded by the scenario); on six independent link seeds the loop agrees with offline
    (docs/RESULTS.md, eighteenth round). No plain cell is steep"""
    terrain_steep_subcell_m: float = 20.0
    """LoS sample spacing in a steep cell (``terrain_steep_m``): a whole-area cell 4 x 4 times
    (the cap), a refined one of 70 m or more too (37.5 before the twenty-seventh round)"""
    terrain_steep_subcells_max: int = 4
    """most LoS sample points a side of a steep cell"""
    t_dof: float = 4.0
    """Student-t degrees of freedom of the error"""
    los_prior_sd_db: float = 3.0
    """spread of the prior on the LoS reference power around the nominal free-space value"""
    nlos_offset_db: float = 15.0
    """prior mean of the NLoS reference power: this far below the nominal"""
    nlos_prior_sd_db: float = 10.0
    nlos_extra_exponent: float = 0.6
    """the NLoS path-loss exponent is the LoS one plus this"""
    los_fraction: float = 0.5
    """prior probability that a report came over line of sight"""
    low_snr_signal: bool = True
    """Score a report below 0 dB SNR at the signal power it measured, not at its P_rx. There the
    SX1278's packet RSSI already holds the SNR (firmware/protocol/SPEC.md §3), so the paper's
    P_rx = RSSI - 10 log10(1 + 10^(-SNR/10)) under-reads the signal by about |SNR| (12 dB near
    the SF9 floor) and reads twice its slope: the whole-dB SNR the firmware added,
    floor((q + 2) / 4) for the register's q < 0, is taken back out. Such reports are the NLoS
    ones behind relief (35 % of the canyon's far field; none on the plains, whose searches are
    unchanged to the slot). Paired, 200 searches, Δ mean slots: valley (untuned) 94.5 % ->
    100 % found, median 228.5 -> 132.5, -110.6 +- 9.3; canyon -0.2 +- 0.7, seed 1 -1.0 +- 1.0,
    30 % lost -2.3 +- 0.9, the SITL's kinematics -1.1 +- 1.1; 70 % lost (100) -2.1 +- 2.2
    (docs/RESULTS.md, thirtieth round). False: score P_rx as reported (the rounds before)."""
    temper: float = 0.5
    """likelihood tempering (the model is approximate: cells, sub-cell LoS, the sky metric)"""
    temper_refined: float | None = None
    """over relief, the refined grids' tempering (None: ``temper``, as the whole-area grid's);
    a refined grid dropped for being sure where looks found nobody still multiplies it by
    ``looked_temper_factor`` for the grids after it. The world's exact channel as a filter
    (``scripts/channel_genie.py``) takes far more from the same reports than bayes does at
    0.5, about half of it for knowing the reference power. 0.85, paired, 200 searches, Δ mean
    slots: canyon -0.9 +- 0.5 (seed 1000: -1.7 +- 0.6), with 30 % lost -2.2 +- 0.6; the valley
    off its bowl (90) +1.9 +- 3.8, 98.9 -> 97.8 % found; the held-out hills, flown once it was
    chosen, +11.1 +- 6.2, 96.5 -> 96 %, median 257.5 -> 272.5. Not kept: the rough relief
    pays for the canyon's gain (docs/RESULTS.md, fortieth round)"""
    temper_adaptive: float | None = 0.85
    """over relief, a second tempering the grids take when it has predicted the reports better
    so far: the whole-area grid keeps, for ``temper`` and for this, the prequential log score of
    its tempered posterior (each report's density under the posterior of the reports before it,
    summed), and once this one's leads by more than ``temper_adaptive_margin`` nats that grid
    (with ``temper_adaptive_refined`` every grid, the refined ones times their own factors) is
    weighed at it, and back when it falls behind. At tempering 1 that score is the log evidence
    of the reports. 0.85 on every grid, paired, Δ mean slots: canyon (200) -2.1 +- 0.75, median
    44 -> 43 (seed 1000: -2.0 +- 1.0; 30 % lost: -3.6 +- 1.1, median 49 -> 46); the valley off
    its bowl (90) +1.7 +- 15.7, 98.9 % found as before (of the nine finds every grid at 0.85
    lost, eight kept); the valley (200) -1.1 +- 4.3, 99.5 -> 100 %;
    the held-out hills (200) +7.8 +- 10.3, 96.5 % as before, median 257.5 -> 278: on every
    grid the rough relief leans against it, so by default only the whole-area grid adapts
    (``temper_adaptive_refined``). None: off (``temper`` throughout; docs/RESULTS.md,
    forty-first and forty-second rounds)"""
    temper_adaptive_refined: bool = False
    """with ``temper_adaptive``, the refined grids take the tempering chosen too; False: only
    the whole-area grid does, the refined ones keep ``temper`` (times their own factors).
    False with 0.85, paired, Δ mean slots: canyon (200) -1.6 +- 0.74, median 44 -> 43; the
    valley (200) -1.6 +- 4.4, 99.5 -> 100 % found; the valley off its bowl (90) -3.4 +- 14.9,
    98.9 % as before; the hills (200) -17.9 +- 10.2, 96.5 -> 98.5 % found, median 257.5 -> 246,
    p90 482.3 -> 441.1; the hills on a second seed set (seeds 1000-1199) +4.3 +- 10.4, 96.5 ->
    95 % found, median 252 -> 251; the canyon on seeds 1000-1199 -1.9 +- 0.9, with 30 % lost
    -0.6 +- 1.2 (median 49 -> 48). The default since the forty-second round (docs/RESULTS.md,
    forty-first and forty-second rounds). ``temper_adaptive`` 1.0 on the whole-area grid alone,
    paired against 0.85 there: the canyon (200) +0.2 +- 0.75, median 43 (the forty-third round)"""
    temper_adaptive_margin: float = 0.0
    """nats of prequential log score by which ``temper_adaptive`` must lead ``temper`` to be taken"""
    temper_flat: float | None = 0.25
    """the tempering when the whole search area is flat ground (a height map whose relief is
    under ``terrain_flat_m``) and every beacon so far was heard; None: ``temper`` there too.
    On a plain a straight leg's slope is the only evidence of the bearing, and weighing it
    less keeps the bearings one leg has not yet ruled out alive until the next leg: at 0.25,
    88 -> 93-95 % found from 6 km on three paired sets of 200 searches. Over relief 0.25
    slowed the canyon (median 61.5 -> 75), so ``temper`` stays there (docs/RESULTS.md,
    thirteenth round)"""
    temper_flat_loss_exponent: float = 2.0
    """over flat ground, with a fraction f of the beacons heard so far, the tempering is
    ``temper_flat / f ** this``, up to ``max(temper_flat_max, temper_flat)``: fewer reports a slot
    need more weight each for the search to end within the battery. 2 puts the measured
    best tempering at both measured loss rates (0.25 with none lost, 0.5 with 30 % lost,
    where 0.25 fell to 79.5 % found and 0.357 to 91 %); 0 turns the rule off"""
    temper_flat_max: float = 0.5
    """the most the flat ground's tempering rises to as beacons are lost (the plain's best
    with 30 % lost, above); ``temper`` was that cap until the fortieth round raised it over
    relief"""
    decorrelation_m: float = 80.0
    """decorrelation distance of the shadowing along the drone's path (AR(1) between reports)"""
    exponent_prior: tuple[float, ...] | None = (0.25, 0.5, 0.25)
    """prior weights of ``exponents`` (None: flat). Air-to-ground LoS measurements put the
    exponent between 2.0 and 2.5, its middle likelier than its edges. A flat prior is not
    neutral here: one power level fits a ring of cells per exponent, and the flattest
    exponent's ring is the widest, so over a uniform position prior it collects the most mass
    (docs/RESULTS.md, ninth and tenth rounds)"""
    loss_eps: float = 0.2
    """assumed probability that a beacon is dropped regardless of power (with
    ``loss_eps_alternatives``, the likeliest a priori of the rates weighed)"""
    loss_eps_alternatives: tuple[float, ...] = (0.6, 0.9)
    """other rates at which beacons may be dropped regardless of power, weighed against
    ``loss_eps`` by the reports (the rate summed out: each hypothesis's likelihood is the
    prior-weighted sum over the rates); (): ``loss_eps`` alone. A beacon lost far more often
    than ``loss_eps`` says (a body over the antenna, interference) otherwise reads as a person
    out of range: in the canyon with 90 % of the beacons lost, ``loss_eps`` alone found the
    person in 4 of 50 searches, with these rates in all 50 (median 132.5 slots); with 70 %
    lost the mean fell from 116.3 to 67.5 slots (100 searches, p90 260 -> 102.5). A search
    that loses no beacon is scored to the bit as without them; paired on 200 canyon searches
    with none or 30 % lost, +0.16 +- 0.15 and +0.41 +- 0.66 slots, and on 100 plain ones with
    30 % lost -0.8 +- 3.4 (docs/RESULTS.md, twenty-ninth round)"""
    loss_eps_alternatives_prior: float = 0.01
    """the prior share of ``loss_eps_alternatives``, split evenly among them: small, since a
    few dozen reports are enough to move it (a rate of 0.9 against 0.2 gains about 1.1 nats a
    slot where nine beacons in ten are lost), while early beacons lost out of range, which
    say where the person is not, keep their weight"""
    field_cell_m: float = 0.0
    """0: off. Otherwise, on a refined grid over flat ground with cells no coarser than this,
    received reports are scored under a Gaussian process over the flown ground (the world's
    shadowing is a field over the ground, so a return to flown ground repeats it; the AR(1)
    along the path counts it as new): one shadowing covariance for every hypothesis (its
    spread taken at the posterior's mean), P0 integrated out per hypothesis, exact and
    incremental (one new row of the inverse Cholesky factor a report)"""
    field_max_reports: int = 640
    """reports the field model holds (beyond it, reports go back to the AR(1) filter)"""
    field_weight: float = 1.0
    """the field model's log-likelihood is weighed by this before the grid's tempering (1: tempered
    like the rest; 1 / tempering: not tempered, the field model being the better-specified one)"""
    low_ground_prior: float = 0.5
    """over relief, the person's position prior: a density 1 + beta exp(-(h - lowest) /
    ``low_ground_scale_m``) over the map's ground h, beta such that the exponential term holds
    this share of the area's mass (0: uniform over the search area). Lost people are found in
    drainages, canyon floors and valley bottoms more often than their area's share. A mild
    prior: in the canyon (the plateau 150 m, three scales, above the floor) the cells the floor
    runs through, 5.5 % of the area, start with 17.6 % of the mass. Paired against the uniform
    prior on 200 canyon searches: -9.2 +- 2.2, -7.7 +- 2.3 and -7.8 +- 2.1 slots of mean on
    three seed sets (median 59 -> 54, 59.5 -> 54, 58 -> 50.5), -10.3 +- 2.5 with 30 % lost;
    on three other canyon geometries -14.8 +- 3.4 (40 searches each, ``scripts/other_worlds.py``),
    and with the person moved 300 m onto the plateau -20.1 +- 8.6 (four geometries): the prior
    did not cost where it was wrong. 0.8 was no better (+3.9 +- 2.6 against 0.5 on five geometries), a
    25 m scale worse. From the paper's fixed start +2.5 +- 2.3. Over flat ground it changes
    nothing (docs/RESULTS.md, nineteenth round)"""
    predict_subcells: bool = True
    """the planner's predicted reports (``predictive_at``) take a cell's LoS share and hidden
    loss from its LoS sample points (``predict_samples`` of them), as its reports are scored,
    not from the ray from its centre. With ``los_low_ground`` (and ``predict_rays_max``), against
    neither (paired, Δ mean slots): canyon -2.0 +- 1.0 and -2.7 +- 1.1 on two seed sets of 200,
    -1.9 +- 1.2 on ten other geometries (400), -3.8 +- 1.4 with 30 % of the beacons lost, -3.1
    +- 1.5 with the SITL's kinematics; flat ground unchanged. Each alone did not gain
    (docs/RESULTS.md, twenty-sixth round). The first decision over relief takes about 2 ms more"""
    predict_samples: int = 4
    """with ``predict_subcells``: at most this many of a cell's LoS sample points, its heaviest
    (0: all; all gave about the same searches for 2.5 x the first decision's time)"""
    predict_point_post: bool = False
    """with ``predict_subcells`` and the point posterior (``los_point_renew`` under 1): a
    predicted report weighs its cell's sample points by that hypothesis's posterior over them
    (``sub_post``, as the next report is scored), not by their prior weights. Off by default:
    paired against it (Δ mean slots, the thirty-ninth round) the canyon +1.8 +- 0.6 (200
    searches), the valley with the person 700 m off its bowl -0.1 +- 9.9 (90)"""
    predict_rays_max: int = 6000
    """with ``predict_subcells``: at most about this many rays a prediction, so a wide posterior
    (many distinct cells, the first decisions) gets fewer points a cell (at least one; 0: no
    cap). With the cap the first decision takes 5.4 ms offline at p99, against 9.3 without it
    and 3.3 from the centres (docs/RESULTS.md, twenty-sixth round); the sample order prepared
    once a grid (``prepare_predictions``, twenty-seventh round) took 1.7 ms more off its median"""
    los_low_ground: bool = True
    """over relief with ``low_ground_prior``: a cell's LoS share and hidden loss weigh its
    sample points by that prior's density at their ground (in a canyon cell the floor's
    verdict more than the rim's, where the prior puts the person), not equally"""
    low_ground_scale_m: float = 50.0
    """the height above the area's lowest ground over which the low-ground term falls by e"""
    max_cells: int = 1600
    """cells of the coarse grid over the search area"""
    fine_cells_side: int = 25
    """cells per side of a refined grid over relief"""
    fine_cells_side_flat: int = 41
    """cells per side of a refined grid when the whole-area grid is flat ground (a plain):
    there the power is the only evidence and each cell costs one ray, not four. The refined
    grid spans 1.5 95 % radii each way either way, so this makes its cells 0.6 x as wide
    (docs/RESULTS.md, eleventh round: 75-77 % -> 81.5-82.5 % found on the plain, paired)"""
    min_cell_m: float = 20.0
    """finest cell"""

    def __post_init__(self):
        if not (is_real(self.temper) and 0.0 < self.temper <= 1.0):
            raise ValueError(f"BayesParams.temper: a likelihood tempering in (0, 1] expected, got {self.temper!r}")
        if self.temper_refined is not None and not (is_real(self.temper_refined) and 0.0 < self.temper_refined <= 1.0):
            raise ValueError("BayesParams.temper_refined: a likelihood tempering in (0, 1] expected (or None: "
                             f"temper there too), got {self.temper_refined!r}")
        if self.temper_adaptive is not None and not (is_real(self.temper_adaptive) and 0.0 < self.temper_adaptive <= 1.0):
            raise ValueError("BayesParams.temper_adaptive: a likelihood tempering in (0, 1] expected (or None: "
                             f"off), got {self.temper_adaptive!r}")
        if not isinstance(self.temper_adaptive_refined, bool):
            raise ValueError("BayesParams.temper_adaptive_refined: true or false expected, got "
                             f"{self.temper_adaptive_refined!r}")
        if not (is_real(self.temper_adaptive_margin) and self.temper_adaptive_margin >= 0.0):
            raise ValueError("BayesParams.temper_adaptive_margin: nats >= 0 expected, got "
                             f"{self.temper_adaptive_margin!r}")
        if self.temper_flat is not None and not (is_real(self.temper_flat) and 0.0 < self.temper_flat <= 1.0):
            raise ValueError("BayesParams.temper_flat: a likelihood tempering in (0, 1] expected (or None: "
                             f"temper there too), got {self.temper_flat!r}")
        if not (is_real(self.temper_flat_max) and 0.0 < self.temper_flat_max <= 1.0):
            raise ValueError("BayesParams.temper_flat_max: a likelihood tempering in (0, 1] expected, got "
                             f"{self.temper_flat_max!r}")
        x = self.temper_flat_loss_exponent
        if not (is_real(x) and x >= 0.0):
            raise ValueError(f"BayesParams.temper_flat_loss_exponent: a number >= 0 expected, got {x!r}")
        for key in ("terrain_samples", "terrain_samples_refined"):
            x = getattr(self, key)
            if x is None and key == "terrain_samples_refined":
                continue
            if isinstance(x, bool) or not isinstance(x, int) or x < 2:
                raise ValueError(f"BayesParams.{key}: a whole number of ray samples >= 2 expected, got {x!r}")
        x = self.terrain_los_prior
        if not (is_real(x) and 0.5 < x < 1.0):
            raise ValueError(f"BayesParams.terrain_los_prior: a probability in (0.5, 1) expected, got {x!r}")
        x = self.los_point_renew
        if not (is_real(x) and 0.0 <= x <= 1.0):
            raise ValueError(f"BayesParams.los_point_renew: a share in [0, 1] expected, got {x!r}")
        x = self.los_point_renew_refined
        if x is not None and not (is_real(x) and 0.0 <= x <= 1.0):
            raise ValueError(f"BayesParams.los_point_renew_refined: a share in [0, 1] or null expected, got {x!r}")
        x = self.terrain_subcells_max
        if isinstance(x, bool) or not isinstance(x, int) or x < 1:
            raise ValueError(f"BayesParams.terrain_subcells_max: a whole number >= 1 expected, got {x!r}")
        x = self.predict_samples
        if isinstance(x, bool) or not isinstance(x, int) or x < 0:
            raise ValueError(f"BayesParams.predict_samples: a whole number >= 0 expected (0: all), got {x!r}")
        x = self.terrain_steep_subcells_max
        if isinstance(x, bool) or not isinstance(x, int) or x < 1:
            raise ValueError(f"BayesParams.terrain_steep_subcells_max: a whole number >= 1 expected, got {x!r}")
        for key in ("terrain_subcell_m", "terrain_steep_subcell_m"):
            x = getattr(self, key)
            if not (is_real(x) and x > 0.0):
                raise ValueError(f"BayesParams.{key}: a distance > 0 (m) expected, got {x!r}")
        x = self.terrain_steep_m
        if x is not None and not (is_real(x) and x >= 0.0):
            raise ValueError(f"BayesParams.terrain_steep_m: a height >= 0 (m) expected (or None: every cell "
                             f"sampled alike), got {x!r}")
        alt = self.loss_eps_alternatives
        if not isinstance(alt, tuple) or not all(is_real(x) and 0.0 < x < 1.0 for x in alt) or \
                self.loss_eps in alt:
            raise ValueError("BayesParams.loss_eps_alternatives: a tuple of dropout rates in (0, 1) other than "
                             f"loss_eps expected, got {alt!r}")
        x = self.loss_eps_alternatives_prior
        if not (is_real(x) and 0.0 < x < 1.0):
            raise ValueError(f"BayesParams.loss_eps_alternatives_prior: a share of the prior in (0, 1) expected, got {x!r}")
        x = self.low_ground_prior
        if not (is_real(x) and 0.0 <= x < 1.0):
            raise ValueError(f"BayesParams.low_ground_prior: a share of the prior in [0, 1) expected (0: off), got {x!r}")
        x = self.low_ground_scale_m
        if not (is_real(x) and x > 0.0):
            raise ValueError(f"BayesParams.low_ground_scale_m: a height > 0 (m) expected, got {x!r}")
        if self.exponent_prior is not None:
            w = self.exponent_prior
            if len(w) != len(self.exponents) or not all(math.isfinite(x) and x > 0 for x in w):
                raise ValueError(f"BayesParams.exponent_prior: {len(self.exponents)} positive weights expected, "
                                 f"one per exponent in {self.exponents} (with other exponents set this too, or "
                                 f"None for a flat prior), got {w!r}")
