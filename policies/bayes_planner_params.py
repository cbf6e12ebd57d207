"""bayes's planner knobs (:class:`PlannerParams`: looks, far-field legs, refinement), each
with what it does and, where it was measured, the round of ``docs/RESULTS.md`` that chose
it; the localiser's it holds as ``grid`` (:class:`policies.bayes_params.BayesParams`).
Checked when built: a bad value names its key."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from policies.bayes_params import BayesParams, is_real


@dataclass(frozen=True)
class PlannerParams:
    look_threshold: float = 0.25
    """posterior mass within the found radius that justifies a look here"""
    look_ratio: float = 0.7
    """... provided it is at least this fraction of the best cell's"""
    look_disc: bool = True
    """P_look as the mass within the found radius (each cell's share in the disc), around
    each cell's centre and around the point a look here is judged at; False: a box of
    whole cells about as large as the disc, around the cell under that point (with 41 m cells
    1.9 x the disc). Paired, 200 canyon searches with the SITL's kinematics: -1.7 +- 0.6 slots
    (-0.4 +- 0.5 on searches 200-399); even with the ideal move, with 30 % lost, on ten other
    geometries and on the plain (docs/RESULTS.md, twenty-fifth round)"""
    look_spacing: float = 0.8
    """a place within this many found radii of a look made is not looked at again, nor a target"""
    miss_factor: float = 1e-3
    """posterior weight left near a failed look"""
    hysteresis: float = 0.6
    """keep the current target while its score is at least this fraction of the best"""
    near_field_m: float = 800.0
    """below this 95 % radius the planner targets cells and looks; above it, it flies headings"""
    far_mode: str = "info"
    """far field: "info" (of a few legs towards posterior draws, the one whose reports are
    expected to tell the hypotheses apart best, see ``_info_heading``), "thompson" (towards
    a posterior draw) or "mean" (towards the posterior mean, Thompson draws when it sits
    under the drone)"""
    info_candidates: int = 12
    """info: candidate legs (each towards a posterior draw; plus the leg flown now)"""
    info_leg_slots: int = 0
    """info: length of a candidate leg, slots (reports are predicted at its middle and end);
    0: an eighth of the posterior's 95 % radius, within ``info_leg_range``"""
    info_leg_range: tuple[int, int] = (8, 30)
    """info: shortest and longest automatic leg, slots"""
    info_measure: str = "gaussian"
    """info: how a leg's predicted reports are scored. "gaussian": at its middle and end
    each, 0.5 log(1 + Var_h[mu] / E_h[var]), summed; "pairwise": the hypotheses' mixture
    information over ``info_points`` points along the leg jointly, from the Bhattacharyya
    distances between every pair of hypotheses (a lower bound that saturates at the
    hypotheses' entropy, so a leg that splits many of them beats one that splits two far apart)"""
    info_points: int = 2
    """info, "pairwise": points along a leg where the reports are predicted (evenly, the last at its end)"""
    info_hypotheses: int = 160
    """info: posterior hypotheses (cell, exponent) the predicted reports are spread over"""
    info_replan_slots: int = 6
    """info: slots between two choices of leg. 2, paired against 6 (Δ mean slots, 200 searches
    each): the canyon -1.3 +- 0.8 and -1.9 +- 0.9 on two seed sets (median 43 -> 42, 43 -> 41),
    -3.4 +- 1.0 with 30 % lost; the plain -3.1 +- 4.1 (98.5 -> 98 % found); but the held-out
    hills +19.7 +- 11.5, 98.5 -> 92.5 % found (15 finds lost, 3 gained). 1 and 3 gave the canyon
    -0.8 +- 0.8 each. A new choice only once the posterior has moved (0.3-1 nats of KL from
    the one the leg was chosen on) moved the canyon by noise; 2 with a 0.05-nat margin for the
    leg flown now gave it -1.1 +- 0.7, the hills not flown (docs/RESULTS.md, forty-third round)"""
    info_progress: float = 0.05
    """info: value (nats) of one step of expected distance to the person closed by a leg.
    0.05 against 0.02 in the canyon (paired, 200 searches each, Δ mean slots): -3.4 +- 1.2 and
    -4.0 +- 1.5 on two seed sets of the evaluation's geometry, -3.0 +- 1.5 and -2.0 +- 1.1 on
    ten other geometries (40 each), -0.8 +- 1.2 with 30 % of the beacons lost, -0.1 +- 1.5 with
    the SITL's kinematics (docs/RESULTS.md, twenty-fourth round). Measured again at the
    forty-second round's defaults (canyon, 200; the forty-third round): 0.1 +0.3 +- 0.6, 0.02
    +3.0 +- 0.8"""
    info_progress_flat: float | None = 0.005
    """info: the same over flat ground (the test of ``first_leg_fraction``); None:
    ``info_progress`` there too. On a plain the bearing comes only from the power's slope
    along legs, so the legs across the posterior are worth more against those straight at
    it. Paired against 0.02 on six plain sets of 200 from 6 km (three without losses, three
    with 30 % lost): 1-4 points more found in each (60 gained, 29 lost) and 2-16 slots off
    the mean (about 9 in all, 3.5 standard errors); 0.01 was as fast and found fewer, 0.05 and
    0.1 were slower and found fewer, and 0 wandered (65.5 % found): the weight must stay
    above 0. In the canyon 0.01 was no better (median 61 -> 63), so over relief it stays
    ``info_progress`` (docs/RESULTS.md, fourteenth round)"""
    first_leg_fraction: float = 0.27
    """flat ground (a height map whose relief over the search area is under
    ``grid.terrain_flat_m``): the first far-field leg is flown straight, this fraction of the
    geofence radius long (0: off). On a line-of-sight plain the bearing comes only from the
    power's slope along a leg, and what a straight leg tells grows with its length cubed
    (``scripts/bearing_information.py``), so legs re-chosen every few slots tell far less. Over
    relief the walls' LoS edges tell more than any slope, and there the rule is off; so it is
    without a map, where the ground's shape is unknown. The leg ends early at the geofence."""
    second_leg_fraction: float = 0.1
    """flat ground: after the first leg, a second straight leg at right angles to it, this
    fraction of the geofence radius long (0: off; 38 slots on the plain), to the side holding
    more of the posterior. A straight leg leaves the person's mirror image across its line
    as likely as the person, and tells little when it happens to point at or away from the
    person; a short leg across it breaks the mirror and gives the slope a second direction.
    Paired on three plain sets of 200 from 6 km: 78 -> 90.5 %, 81 -> 88.5 % and 84.5 -> 88 %
    found (75 gained, 28 lost; docs/RESULTS.md, twelfth round). It also ends at the geofence."""
    resample_slots: int = 20
    """far field: slots between two draws of the Thompson target"""
    look_brake_fraction: float = 0.5
    """a look is declared only from (nearly) standing still: after a command faster than this
    fraction of the cruise speed the slot is spent braking (a hover, no look) and the look
    comes next, where the vehicle has actually stopped (a multicopter overshoots by tens of
    metres braking from 20 m/s, and a look is judged where it hovers). Not where the context
    states the ideal move (``SearchContext.vehicle`` ``accel_m_s2`` = inf, the evaluation's
    slot move), which stops at once: there the braking slot was a hover judged like a look,
    and after a failed one a second hover at the same place (canyon, 200 searches, seeds 0 and
    6000: -2.1 +- 0.5 and -2.5 +- 0.5 slots of mean without it)"""
    plan_stops: bool = True
    """near the person, with the vehicle's response known (``SearchContext.vehicle``): judge a
    look where the vehicle will stop, not where it is, and approach a target at the speed that
    stops it there; without the vehicle facts (the ideal move) nothing changes, except that
    where the ideal move is stated (``accel_m_s2`` = inf) a look needs no braking slot
    (``look_brake_fraction``); False: brake as for an unknown vehicle. With the SITL's
    kinematics (200 searches each) the plain went from 93.5 % found, median 353, to 96 %, 341.5
    (mean -19.1 +- 2.8 slots); the canyon -1.5 +- 1.0 (docs/RESULTS.md, eighteenth round)"""
    revert_mass: float = 0.3
    """go back to the whole-area grid when it holds less than this inside the refined one"""
    looked_revert_mass: float = 0.5
    """with looks judged (``SearchContext.look_feedback``), also go back when a refined grid
    holds more than this where looks were made (0: off). A failed look dents only the part of
    a cell it covered, and a place looked at is not a target again; a refined grid sure of
    such a place (one cell holding all its mass, 120-160 m from the person, while the
    whole-area grid held 76 % within 30 m of them) kept the drone circling it until the
    battery ran out. On the canyon's 200 searches from seed 0 with 4 x 4 LoS samples this
    took the misses from 4 (2 with a harder ``miss_factor``) to none; on the plain it changed
    no search; with the default 2 x 2 it changed a few canyon searches by a slot or two
    (docs/RESULTS.md, fifteenth round)"""
    refine_replay: bool = True
    """over relief, a refined grid scores the history's reports on its own cells (a replay of
    every report the grid in use has absorbed, its terrain rays traced from the fine cells)
    instead of interpolating the coarser grid's state (``LikelihoodGrid.inherit``; False, and
    always over flat ground, where the field model is interpolated). A canyon floor is narrower
    than a whole-area cell, so the interpolated state smeared the floor's evidence onto the
    walls: a search whose posterior mean was 170 m from the person before its first refinement
    was 590 m off after it and flew away for ten slots. Paired on the canyon's 200 searches,
    seeds 0 and 6000: -3.0 +- 0.9 and -4.1 +- 0.9 slots of mean (docs/RESULTS.md, twentieth round)"""
    refine_replay_max: int = 120
    """``refine_replay`` only while the grid in use has absorbed at most this many reports
    (the interpolated state after that): a replay costs about a millisecond a report, and a
    long valley search that refines again and again made ``background()`` take up to 0.4 s"""
    looked_temper_factor: float = 0.5
    """each time a refined grid is dropped for being sure of places looks found nobody at
    (``looked_revert_mass``), the refined grids after it weigh the reports by this factor more
    lightly (their tempering against the whole-area grid's): such a grid is built again from
    the same evidence the next slot, and was dropped again, slot after slot, until the battery
    ran out (canyon, the paper's fixed start, search 58: 601 slots; with 0.5, 108). 1: off.
    On the canyon's 200 searches from seed 0 it changed a few by a slot (-0.1 +- 0.1); from the
    fixed start it found that search (docs/RESULTS.md, twentieth round)"""
    refine_ratio: float = 0.3
    """refine when the 95 % radius is below this fraction of the grid's half-span"""
    look_cell_factor: float = math.sqrt(2.0)
    """looks are made only from a grid whose cell is at most this x the found radius: at
    sqrt(2) a look at a cell's centre covers the whole cell (1: cells no wider than the found
    radius, the rule before the seventeenth round)"""
    refine_to_look: bool = True
    """refine a grid too coarse to look from (``look_cell_factor``) as soon as the refined
    one would be fine enough, however little finer (otherwise only below 0.7 x its cell). A
    first refinement made while the 95 % radius was 400-600 m gave cells of 50-75 m; the drone
    then reached the best cell, could not look, was sent to a posterior draw and came back,
    for 30 slots of a closed-loop canyon flight (docs/RESULTS.md, seventeenth round)"""
    far_from_slot_before: bool = True
    """over relief, while the whole-area grid decides and the search is in the far field,
    decide from its posterior as of the slot before and absorb the slot's report after the
    command (the companion runs that in ``background()``, once the setpoint is out): a heading
    chosen a report late, against the whole-area grid's update (thousands of terrain rays) off
    the companion's critical path. Refinement is decided on the same posterior, so it too can be
    prepared in ``background()``. The near field, and any slot where the posterior of the slot
    before says near field or look, absorbs the report first as ever (False: always first).
    Over flat ground most rays are proved clear and the update is cheap, so the rule is off
    there: on the plain from 6 km it cost +10.3 +- 4.5 slots of mean (seeds 0-199;
    docs/RESULTS.md, seventeenth round)"""
    grid: BayesParams = field(default_factory=BayesParams)

    def __post_init__(self):
        if not (is_real(self.info_progress) and self.info_progress >= 0.0):
            raise ValueError(f"bayes: info_progress: a value >= 0 (nats a step) expected, got {self.info_progress!r}")
        if not (is_real(self.look_cell_factor) and self.look_cell_factor > 0.0):
            raise ValueError(f"bayes: look_cell_factor: a factor > 0 of the found radius expected, got "
                             f"{self.look_cell_factor!r}")
        x = self.looked_revert_mass
        if not (is_real(x) and 0.0 <= x <= 1.0):
            raise ValueError(f"bayes: looked_revert_mass: a posterior mass in [0, 1] expected (0: off), got {x!r}")
        if self.info_measure not in ("gaussian", "pairwise"):
            raise ValueError(f"bayes: info_measure must be 'gaussian' or 'pairwise', got {self.info_measure!r}")
        if not (isinstance(self.info_points, int) and self.info_points >= 1):
            raise ValueError(f"bayes: info_points: a whole number >= 1 expected, got {self.info_points!r}")
        if not (is_real(self.looked_temper_factor) and 0.0 < self.looked_temper_factor <= 1.0):
            raise ValueError(f"bayes: looked_temper_factor: a factor in (0, 1] expected (1: off), got "
                             f"{self.looked_temper_factor!r}")
        if not (isinstance(self.refine_replay_max, int) and self.refine_replay_max >= 0):
            raise ValueError(f"bayes: refine_replay_max: a whole number of reports >= 0 expected, got "
                             f"{self.refine_replay_max!r}")
        x = self.info_progress_flat
        if x is not None and not (is_real(x) and x >= 0.0):
            raise ValueError("bayes: info_progress_flat: a value >= 0 (nats a step) expected (or None: "
                             f"info_progress there too), got {x!r}")
