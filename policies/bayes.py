"""``bayes``: our policy, a grid Bayesian localiser with a look-search planner.

The localiser (:mod:`policies.bayes_grid`) keeps the posterior over the person's cell
jointly with the path-loss exponent, with P0 and the correlated shadowing integrated out
by a Kalman filter per cell, and, given a height map (``SearchContext.terrain``), each
cell's own LoS / NLoS verdict and knife-edge loss for every report, from sample points in the
cell weighed by the low-ground prior at their ground (``los_low_ground``). The reports are
tempered: weighed over relief by ``temper`` or, on the whole-area grid, by ``temper_adaptive``
while that one has predicted the reports better (the refined grids by ``temper_refined``), and
over flat ground by ``temper_flat`` while every beacon is heard, rising towards ``temper_flat_max``
as beacons are lost (``temper_flat_loss_exponent``). The planner, every slot:

1. If the previous slot was a look (hover + declared found) and the search goes on, and
   looks are judged (``SearchContext.look_feedback``: the environment's found rule, a
   camera under the drone or a rescuer confirming), that look failed: the cells within the
   found radius of it are down-weighted (x ``miss_factor``). This is the only feedback used
   besides the reports. Without it (the companion today) the place is only not looked at again.
2. ``P_look`` is the posterior mass within the found radius: of a look from the point where
   one from here would be judged, and around every cell's centre, each cell counted by its
   share of the disc (``look_disc``; :mod:`policies.bayes_cells`).
3. If the look from here has ``P_look`` at least ``look_threshold`` and within
   ``look_ratio`` of the best cell's, it hovers and declares found (a look).
4. While the 95 % radius is above ``near_field_m`` it flies legs chosen for what they will
   tell (``far_mode="info"``). On flat ground the first of them is flown straight for
   ``first_leg_fraction`` of the geofence radius (a bearing comes only from a straight leg's
   slope there), and the second at right angles to it for ``second_leg_fraction`` (a
   straight leg cannot tell the person from their mirror image across its line). After that,
   every few slots a dozen candidate legs towards targets drawn
   from the posterior are scored by the spread of the report predicted at their middle and
   end across the posterior's hypotheses (the map's LoS verdicts included), plus a little
   for the expected distance to the person they close; the best is flown. (``"thompson"``,
   the previous rule: towards one posterior draw, redrawn every ``resample_slots`` slots.)
   Over relief, while the whole-area grid decides here, its posterior is the one as of the
   slot before (``far_from_slot_before``): the slot's report, thousands of terrain rays, is
   absorbed after the command (``background()``), and so is the refined grid of step 6 built.
5. Otherwise it flies at full speed towards the cell with the best ``P_look`` per slot of
   travel (the search-theory rule: probability over cost), kept while it stays within
   ``hysteresis`` of the best so the path does not zig-zag; a target within a step is landed
   on exactly and the next slot is a look there.
   A place already looked at is never a target again.
6. When the 95 % radius shrinks well inside the grid, a finer grid is built around the
   posterior: over relief the search's reports are replayed on its own cells
   (``refine_replay``; a refined grid decides this on its posterior before the slot's report,
   so ``background()`` builds it), over flat ground the coarser grid's state is interpolated.
   A refined grid dropped for being sure where looks found nobody makes the ones after it
   weigh the reports less (``looked_temper_factor``). Looks happen only on a grid
   whose cells a look covers (``look_cell_factor``), and never twice at the same place; a
   grid too coarse for that is refined as soon as a finer one would not be. The whole-area grid
   keeps absorbing every report underneath: when it holds less than ``revert_mass``
   inside the refined grid, or (looks judged) the refined grid holds more than
   ``looked_revert_mass`` where looks found nobody, the refined grid was a wrong lock and
   is dropped.

The far-field headings of step 4 live in :mod:`policies.bayes_far`, the grids in
:mod:`policies.bayes_grid` (their cell layout and look discs in :mod:`policies.bayes_cells`, their
cells' LoS sample points in :mod:`policies.bayes_samples`, the posterior over those points in
:mod:`policies.bayes_points`, the lost beacons in :mod:`policies.bayes_losses`, what the planner
is told a place not yet flown would report in :mod:`policies.bayes_predict`), their
refinement in :mod:`policies.bayes_refine`, the knobs in :mod:`policies.bayes_planner_params`.

``estimate()`` is the posterior mean and the radius around it holding 95 % of the mass;
while a look is declared it is the look point. No ground truth is used.
"""

from __future__ import annotations

import dataclasses
import math
import threading
import time

import numpy as np

from policies.api import Command, Estimate, Move, SearchContext, SlotObservation
from policies.bayes_cells import box_sum, disc_kernel, disc_points, disc_share, disc_sum, square_grid
from policies.bayes_far import FarFieldPlanner
from policies.bayes_grid import LikelihoodGrid
from policies.bayes_planner_params import BayesParams, PlannerParams
from policies.bayes_refine import RefinedGrids
from policies.bayes_stops import VehicleModel
from policies.bayes_tempers import Tempering
from policies.greedy import free_space_dbm
from policies.tasks import HOVER_SPEED_FRACTION


class BayesPolicy(FarFieldPlanner, RefinedGrids, Tempering):
    name = "bayes"
    uses_terrain = True
    """reads ``SearchContext.terrain`` (the area's height map); without one it models flat ground"""

    def __init__(self, seed: int | None = 0, params: PlannerParams | None = None, **overrides):
        self.params = params or PlannerParams()
        if overrides:
            grid_keys = set(BayesParams.__dataclass_fields__)
            nested = overrides.pop("grid", None) or {}  # grid={...}: the same keys, nested
            if isinstance(nested, BayesParams):
                nested = nested.__dict__
            if not isinstance(nested, dict) or set(nested) - grid_keys:
                raise TypeError(f"bayes: grid= takes BayesParams keys, got {nested!r}")
            g = {**nested, **{k: v for k, v in overrides.items() if k in grid_keys}}
            pl = {k: v for k, v in overrides.items() if k not in grid_keys}
            unknown = set(pl) - set(PlannerParams.__dataclass_fields__)
            if unknown:
                raise TypeError(f"bayes: unknown option(s) {sorted(unknown)}")
            self.params = PlannerParams(**{**self.params.__dict__, **pl,
                                           "grid": BayesParams(**{**self.params.grid.__dict__, **g})})
        self._seed = seed
        self.ctx: SearchContext | None = None
        self._post: np.ndarray | None = None
        self._lock = threading.RLock()
        """act / background / reset, one at a time (the companion calls background from a worker)"""
        self._coarse_pending: list[tuple[np.ndarray, ...]] = []
        """reports absorbed by the refined grid and not yet by the whole-area one"""

    # -- Policy API ------------------------------------------------------------------------------
    def reset(self, ctx: SearchContext, seed: int | None = None) -> None:
        with self._lock:
            self._reset(ctx, seed)

    def _reset(self, ctx: SearchContext, seed: int | None) -> None:
        self.ctx = ctx
        gp = self.params.grid
        self.p0_nominal = free_space_dbm(ctx, 1.0)
        self.floor_dbm = float(ctx.radio.get("floor_dbm", -129.5))
        r = ctx.fence_radius_m
        cell = max(gp.min_cell_m, 2.0 * r / math.sqrt(gp.max_cells))
        self.grid = self._make_grid(ctx.fence_center_en_m, r, cell)
        self.coarse = self.grid
        """the whole search area, kept up to date under any finer grid (a slot behind until
        ``background``): the check that a refined grid has not lost the person"""
        self._place_prior: tuple[float, float, float] | None = None
        """(lowest ground m, scale m, weight) of the low-ground prior, every grid's (``low_ground_prior``)"""
        if gp.low_ground_prior > 0.0 and self.coarse.terrain is not None and not self.coarse.flat_terrain:
            self._place_prior = self.coarse.start_place_prior(gp.low_ground_prior, gp.low_ground_scale_m)
            if gp.los_low_ground:
                self.coarse.weigh_samples(*self._place_prior)
        self.coarse.prepare_report(*ctx.start_enu_m)  # the first report, from the start: all but its value now
        if self.coarse.terrain is not None and gp.predict_subcells:
            self.coarse.prepare_predictions()  # (the first leg's predictions gather from it)
        self._coarse_pending = []
        self._refine_ready: tuple[tuple, np.ndarray, LikelihoodGrid | None] | None = None
        """the posterior of the grid that decides refinement before the slot's report (the
        whole-area grid in the far field, a refined one with ``refine_replay``) and the refined
        grid (or None: no refinement due) that ``background()`` prepared from it, keyed by that
        grid, its reports and the looks made"""
        self._start_tempers()
        self.heard = 0
        """reports received so far (the rest were lost beacons)"""
        self.reverts = 0
        self.seen = 0
        self.hist_e: list[float] = []
        self.hist_n: list[float] = []
        self.hist_prx: list[float] = []
        self.hist_rec: list[bool] = []
        self.looks: list[tuple[float, float]] = []
        self.looking = False
        self._look_at: tuple[float, float] | None = None
        self._look_registered = False
        """the look declared is already counted (``_register_look``, by ``background()``)"""
        self.target: int | None = None
        self._post: np.ndarray | None = None
        self._mean_est: tuple[np.ndarray, LikelihoodGrid, Estimate] | None = None
        """(posterior, grid, its mean and 95 % radius): ``_estimate_on``'s last answer"""
        self.rng = np.random.default_rng(self._seed if seed is None else seed)
        self.far_target: np.ndarray | None = None
        self.far_age = 0
        self._last_cmd = np.zeros(2)
        self._pred_from: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        """(position, velocity, command) at the last decision, for ``_here_pred``"""
        self._pred: np.ndarray | None = None
        self._far_ready: tuple | None = None
        """the info legs ``background()`` scored for the next act (``_prepare_far``)"""
        self.vehicle = VehicleModel(ctx.vehicle if self.params.plan_stops else None, ctx.slot_s)
        """the vehicle's velocity response (``plan_stops``; the ideal move without ``ctx.vehicle``)"""
        self._first_dir: np.ndarray | None = None
        step = ctx.speed_m_s * ctx.slot_s
        self.first_leg_reports = (int(math.ceil(self.params.first_leg_fraction * r / step))
                                  if self.grid.flat_terrain else 0)
        """reports (slots) of the straight first leg: 0 unless the ground is flat"""
        self.second_leg_reports = (int(math.ceil(self.params.second_leg_fraction * r / step))
                                   if self.grid.flat_terrain else 0)
        self._second_dir: np.ndarray | None = None
        self._second_end = 0
        flat_progress = self.params.info_progress_flat
        self.progress_weight = flat_progress if self.grid.flat_terrain and flat_progress is not None \
            else self.params.info_progress
        """info: the value of a step closed (``info_progress``, ``info_progress_flat`` on flat ground)"""

    def act(self, history: list[SlotObservation]) -> Command:
        t_ask = time.perf_counter()
        with self._lock:
            waited_ms = (time.perf_counter() - t_ask) * 1e3
            cmd = self._act(history)
            cmd.info["lock_wait_ms"] = waited_ms  # (behind background(), where it was still running)
            hover = cmd.found or math.hypot(*cmd.vel_en_m_s) <= HOVER_SPEED_FRACTION * self.ctx.speed_m_s
            self._last_cmd = np.zeros(2) if hover else np.array(cmd.vel_en_m_s, dtype=float)
            self._pred_from = (np.array(history[-1].pos_enu_m[:2], dtype=float), self.vehicle.vel.copy(),
                               self._last_cmd.copy())
            self._pred = None
            return cmd

    def background(self) -> None:
        """Work no decision needs before the next slot: absorbing the slot's report into the
        whole-area grid (its thousands of terrain rays), which the last ``act`` left for later
        (under a refined grid, and in the far field with ``far_from_slot_before``), and, where
        that grid decides, preparing the refined grid the next ``act`` would build from it
        and scoring the info legs it would choose among (``_prepare_far``); after a look,
        counting it first (``_register_look``), as the next ``act`` would.
        The companion calls it once the slot's setpoint is out; when nobody has, the next
        ``act`` does the same work first, so the decisions are the same either way. Safe to
        call from another thread."""
        with self._lock:
            if self.looking:
                self._register_look()
            self._catch_up()
            self._prepare_refine()
            self._prepare_far()

    @property
    def _here_pred(self) -> np.ndarray | None:
        """Where the last command will have taken the vehicle at the next report (the vehicle
        model; None before the first decision): the origin of the info legs scored then, where
        the report is within ``PREPARED_RAYS_M`` of it, so ``background()`` can score them ahead."""
        if self._pred is None and self._pred_from is not None:
            here, vel, cmd = self._pred_from
            self._pred = here + self.vehicle.fly(vel, cmd, self.ctx.slot_s)[0]
        return self._pred

    def _register_look(self, here: tuple[float, float] | None = None) -> None:
        """Count the look the last command declared as made, at its declared point (where the
        vehicle stops: with the ideal move, where it stands), and where looks are judged as
        failed (the cells within the found radius down-weighted): done by the next ``act``,
        which is only asked if the search went on, or ahead of it by ``background()``, so the
        refinement it prepares knows the look (a search that ends there never reads it).
        ``here``: the point where no look point was declared (``act``: the report's)."""
        at = self._look_at if self._look_at is not None else here
        if self._look_registered or at is None:
            return
        self._look_registered = True
        self.looks.append(at)
        if self.ctx.look_feedback:
            for g in {id(self.grid): self.grid, id(self.coarse): self.coarse}.values():
                g.miss(at[0], at[1], self.ctx.found_radius_m, math.log(self.params.miss_factor))

    def _catch_up(self) -> None:
        """Absorb the reports the whole-area grid has not yet seen."""
        if self._coarse_pending:
            pending, self._coarse_pending = self._coarse_pending, []
            self.coarse.absorb(*(np.concatenate(x) for x in zip(*pending, strict=True)))

    def _decide_before_absorbing(self) -> bool:
        """Whether the next decision comes from the whole-area grid as it stands, the slot's
        report absorbed after the command (``far_from_slot_before``, over relief)."""
        return (self.params.far_from_slot_before and self.grid is self.coarse and self.coarse.replayed > 0
                and not self.coarse.flat_terrain)

    def _act(self, history: list[SlotObservation]) -> Command:
        if self.ctx is None:
            raise RuntimeError("bayes policy: reset() before act()")
        ctx, pp = self.ctx, self.params
        if len(history) < self.seen:
            raise ValueError("bayes policy: history shrank; reset() between searches")
        new = history[self.seen:]
        self.seen = len(history)
        here = np.array(history[-1].pos_enu_m[:2], dtype=float)
        if self.seen > len(new):  # the last command, flown since the last report
            self.vehicle.advance(self._last_cmd, len(new))
        if self.looking:  # asked again after a look: it is one made (judged: nobody is there)
            self._register_look((float(here[0]), float(here[1])))
            self.looking = False
            self._look_registered = False
        arrays = self._record(new)
        if arrays is not None and self._decide_before_absorbing():
            # the whole-area grid decides: from its posterior as of the slot before, this
            # slot's report absorbed after the command (background()) unless that posterior
            # says near field or look
            self._catch_up()
            self._coarse_pending.append(arrays)
            ready = self._prepared()
            self._post = ready[0] if ready is not None else self.coarse.position_posterior()
            refined = self._maybe_refine()
            self._set_tempers()
            if refined:  # the refined grid starts from the slot before and takes this report now
                self.grid.absorb(*arrays)
                self._post = self.grid.position_posterior()
            elif self._can_look_from(self.grid.cell_m) or \
                    self._estimate_at(None, None).radius95_m <= pp.near_field_m:
                self._catch_up()
                self._post = self.coarse.position_posterior()
        else:
            self._set_tempers()
            early = arrays is not None and self._refines_before_absorbing()
            if early:  # a refined grid refines on its posterior before this report, then takes it
                if self._prepared() is None:
                    self._prepare_refine()  # (background() was not called: its work now)
                self._maybe_refine()
            if arrays is not None:
                self._absorb(arrays)
            elif self.grid is self.coarse:
                self._catch_up()
            self._post = self._maybe_revert()
            if not early and not self._refines_before_absorbing() and self._maybe_refine():
                self._post = self.grid.position_posterior()  # (_maybe_refine reads self._post: the 95 % radius)
        post = self._post
        brake_speed = pp.look_brake_fraction * ctx.speed_m_s
        stop = here + self.vehicle.hover_end(brake_speed)  # where a look from here is judged
        info = {"cell_m": self.grid.cell_m, "reverts": self.reverts}
        fine = self._can_look_from(self.grid.cell_m)
        looked_here = any(math.dist(lk, stop) < pp.look_spacing * ctx.found_radius_m for lk in self.looks)
        # (the disc's P_look over the grid is computed where a look or the near field needs it)
        p_look = None if pp.look_disc else self._p_look(post)
        i_stop = self._cell_of(stop)
        if fine and not looked_here and i_stop is not None:
            p_here = info["p_look_here"] = self._p_look_at(post, stop) if p_look is None else float(p_look[i_stop])
            if p_here >= pp.look_threshold:
                if p_look is None:
                    p_look = self._p_look(post)
                info["p_look_best"] = float(p_look.max())
                if p_here >= pp.look_ratio * info["p_look_best"]:
                    return self._look(info, stop)
        est = self._estimate_at(None, None)
        if est.radius95_m > pp.near_field_m:
            vel = self._far_heading(post, here) * ctx.speed_m_s
            info["mode"] = "far"
            info["target_en_m"] = [float(self.far_target[0]), float(self.far_target[1])]
            return Command((float(vel[0]), float(vel[1])), None, False, info)
        if p_look is None:
            p_look = self._p_look(post)
        dist_c = np.hypot(self.grid.e - here[0], self.grid.n - here[1])
        score = p_look / (np.ceil(dist_c / (ctx.speed_m_s * ctx.slot_s)) + 1.0)
        score[self._looked(self.grid)] = 0.0  # a place already looked at is not a target again
        best = int(np.argmax(score))
        if self.target is None or score[self.target] < pp.hysteresis * score[best]:
            self.target = best
        tgt = np.array([self.grid.e[self.target], self.grid.n[self.target]])
        rel = tgt - here
        dist = float(np.hypot(*rel))
        step = ctx.speed_m_s * ctx.slot_s
        if math.dist(stop, tgt) < 0.25 * ctx.found_radius_m:
            if fine and not looked_here:
                return self._look(info, stop)
            # nothing new to learn by hovering here: draw a target from the posterior instead
            self.target = int(self.rng.choice(post.size, p=post))
            tgt = np.array([self.grid.e[self.target], self.grid.n[self.target]])
            rel = tgt - here
            dist = float(np.hypot(*rel))
            if dist < 1.0:
                return Command((0.0, 0.0), None, False, {**info, "wait": True})
        if dist < 1e-6:  # over the target but still moving (a planned stop): let it settle
            return Command((0.0, 0.0), None, False, {**info, "brake": True})
        if self.vehicle.ideal:
            speed = ctx.speed_m_s if dist >= step else dist / ctx.slot_s
        else:
            speed = self.vehicle.stopping_speed(here, tgt, rel / dist, ctx.speed_m_s, brake_speed)
        vel = rel / dist * speed
        info["target_en_m"] = [float(tgt[0]), float(tgt[1])]
        return Command((float(vel[0]), float(vel[1])), None, False, info)

    def estimate(self) -> Estimate | None:
        """While a look is declared (``Command.found``): the look point, i.e. where the
        vehicle will stop (its position with the ideal move; ``plan_stops``), with the radius
        around it holding 95 % of the posterior; otherwise the posterior mean and its 95 %
        radius. Both are of the posterior the last decision used
        (in the far field over relief, the whole-area grid's as of the slot before)."""
        if self._post is None:
            return None
        if self.looking and self._look_at is not None:
            return self._estimate_at(*self._look_at)
        return self._estimate_at(None, None)

    def _estimate_at(self, e: float | None, n: float | None) -> Estimate:
        return self._estimate_on(self._post, e, n)

    def _estimate_on(self, w: np.ndarray, e: float | None, n: float | None) -> Estimate:
        """Mean (or the point (e, n)) and 95 % radius of ``w``, a posterior over the grid in use
        (the mean's kept for the next ask about the same posterior: a slot asks two or three times)."""
        mean = e is None
        if mean and self._mean_est is not None and self._mean_est[0] is w and self._mean_est[1] is self.grid:
            return self._mean_est[2]
        if e is None:
            e = float((w * self.grid.e).sum())
            n = float((w * self.grid.n).sum())
        d = np.hypot(self.grid.e - e, self.grid.n - n)
        order = np.argsort(d)
        c = np.cumsum(w[order])
        r95 = float(d[order][min(np.searchsorted(c, 0.95), d.size - 1)]) + 0.5 * self.grid.cell_m
        est = Estimate(e, n, r95)
        if mean:
            self._mean_est = (w, self.grid, est)
        return est

    # -- internals -------------------------------------------------------------------------------
    def _make_grid(self, center, half_span, cell, temper: float | None = None,
                   refined: bool = False) -> LikelihoodGrid:
        ctx = self.ctx
        gp = self.params.grid
        if refined and gp.terrain_samples_refined is not None:
            gp = dataclasses.replace(gp, terrain_samples=gp.terrain_samples_refined)
        if refined and gp.los_point_renew_refined is not None:
            gp = dataclasses.replace(gp, los_point_renew=gp.los_point_renew_refined)
        e, n, inside, shape = square_grid(center, half_span, cell, ctx.fence_center_en_m, ctx.fence_radius_m)
        freq = float(ctx.radio.get("freq_mhz", 433.0))
        return LikelihoodGrid(e, n, inside, cell, shape, gp, self.p0_nominal, self.floor_dbm,
                              ctx.altitude_m, terrain=ctx.terrain, wavelength_m=299.792458 / freq,
                              temper=temper)

    def _look(self, info, at: np.ndarray) -> Command:
        """Look (hover, found) where the vehicle will stop (``at``), or brake first."""
        # (with the ideal move the vehicle's velocity is the last command)
        if not self.vehicle.instant and self.vehicle.faster_than(self.params.look_brake_fraction * self.ctx.speed_m_s):
            return Command((0.0, 0.0), None, False, {**info, "brake": True})
        self.looking = True
        self._look_at = (float(at[0]), float(at[1]))
        self.target = None
        return Command((0.0, 0.0), int(Move.H), True, {**info, "look": True})

    def _record(self, new: list[SlotObservation]) -> tuple[np.ndarray, ...] | None:
        """Keep the new reports in the history; (east, north, P_rx, received) arrays of them."""
        if not new:
            return None
        for o in new:
            self.hist_e.append(float(o.pos_enu_m[0]))
            self.hist_n.append(float(o.pos_enu_m[1]))
            ok = bool(o.received) and math.isfinite(o.prx_dbm)
            self.hist_rec.append(ok)
            self.hist_prx.append(self._signal_dbm(o) if ok else 0.0)
        k = len(new)
        arrays = (np.array(self.hist_e[-k:]), np.array(self.hist_n[-k:]), np.array(self.hist_prx[-k:]),
                  np.array(self.hist_rec[-k:]))
        self.heard += int(arrays[3].sum())
        return arrays

    def _signal_dbm(self, o: SlotObservation) -> float:
        """The power a heard report is scored at: its P_rx, with the whole-dB SNR the firmware
        folded into the RSSI below 0 dB SNR taken back out (``BayesParams.low_snr_signal``)."""
        if not (self.params.grid.low_snr_signal and o.snr_db < 0.0):
            return float(o.prx_dbm)
        q = int(round(o.snr_db * 4.0))  # the SNR register, quarter dB
        return float(o.prx_dbm) - (q + 2) // 4

    def _absorb(self, arrays: tuple[np.ndarray, ...]) -> None:
        """The grid in use takes the reports now; under a refined grid the whole-area grid
        takes them after the command (``background``), the slot before's first."""
        if self.coarse is self.grid:
            self._catch_up()
        self.grid.absorb(*arrays)
        if self.coarse is not self.grid:
            self._catch_up()  # the slot before's, where background() was not called
            self._coarse_pending.append(arrays)

    def _p_look(self, post: np.ndarray) -> np.ndarray:
        """``P_look`` around every cell's centre: the mass within the found radius (``look_disc``),
        or within a box of whole cells about the disc's size."""
        if self.params.look_disc:
            kernel = disc_kernel(float(self.grid.cell_m), float(self.ctx.found_radius_m))
            return disc_sum(post.reshape(self.grid.shape), kernel).ravel()
        half = int(round((1.77 * self.ctx.found_radius_m / self.grid.cell_m - 1.0) / 2.0))
        if half == 0:
            frac = min(1.0, math.pi * self.ctx.found_radius_m ** 2 / self.grid.cell_m ** 2)
            return post * frac
        return box_sum(post.reshape(self.grid.shape), half).ravel()

    def _p_look_at(self, post: np.ndarray, at: np.ndarray) -> float:
        """Posterior mass within the found radius of the point ``at`` (a look from there),
        each cell near it counted by its share of the disc (``look_disc``)."""
        g, r = self.grid, self.ctx.found_radius_m
        near = np.flatnonzero((np.abs(g.e - at[0]) < r + g.cell_m) & (np.abs(g.n - at[1]) < r + g.cell_m))
        share = disc_share(g.e[near], g.n[near], g.cell_m, at[0], at[1], r, disc_points(g.cell_m, r))
        return float((post[near] * share).sum())

    def _cell_of(self, pos: np.ndarray) -> int | None:
        g = self.grid
        side = g.shape[1]
        e0, n0 = g.e[0], g.n[0]
        ix = int(round((pos[0] - e0) / g.cell_m))
        iy = int(round((pos[1] - n0) / g.cell_m))
        if not (0 <= ix < side and 0 <= iy < g.shape[0]):
            return None
        return iy * side + ix
