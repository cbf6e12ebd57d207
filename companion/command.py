"""The judgement of the policy's command each slot: a move, or a look (the policy declaring
"found") that the simulated camera or the estimate's 95% radius confirms (the found: the
Supervisor flies to the estimate and holds) or not (hover this slot, the search goes on). It asks
the Supervisor for the slot's directive, writes the judgement to the slot's record entry and keeps
the confirmed estimate (``Mission.estimate``, reported at the mission's end).

A mixin of :class:`companion.mission.Mission` (it uses the mission's config, policy and worker,
vehicle state, supervisor and events), as :mod:`companion.startup` and :mod:`companion.ending`
are; kept apart so that each file reads in one sitting.
"""

from __future__ import annotations

import math
from typing import Any

from companion.policy_loader import en_to_latlon
from companion.safety import Directive
from policies.api import Estimate


class CommandMixin:
    def _on_command(self, k: int, cmd: Any, pos_en: tuple[float, float], entry: dict[str, Any]) -> Directive:
        """The supervisor's directive for the policy's command on slot k, the look (the policy's
        "found") judged by the camera or by the estimate's radius; records what it saw in entry."""
        cfg = self.cfg
        # the history the command was computed on: shorter than this slot's when it
        # is the late decision of an earlier slot carried over (replay asks at it)
        entry["history_len"] = self.worker.history_len
        if self.worker.history_len is not None and self.worker.history_len < len(self.history):
            entry["carried_over"] = True
            self._event(f"slot {k} flies the late decision made on {self.worker.history_len} "
                        f"slots of history", slot=k)
        est = self.policy.estimate() if hasattr(self.policy, "estimate") else None
        est_en = (est.east_m, est.north_m) if est is not None else None
        est_finite = est is None or all(math.isfinite(v) for v in (est.east_m, est.north_m, est.radius95_m))
        if est is not None and est_finite:
            self.last_estimate = est  # the best guess, should no find come
        ground_speed = self._ground_speed_m_s()  # measured now: a found is held only once still
        entry["ground_speed_m_s"] = ground_speed
        entry.update(move=cmd.move, policy_vel_en_m_s=list(cmd.vel_en_m_s), info=cmd.info,
                     found=bool(cmd.found))
        if est is not None:
            entry["estimate"] = {"east_m": est.east_m, "north_m": est.north_m,
                                 "radius95_m": est.radius95_m}
        if not cmd.found and not all(math.isfinite(v) for v in cmd.vel_en_m_s):
            # a NaN would go through the fence clip as NaN and on to the vehicle as its setpoint
            self.policy_error = f"policy {cfg.policy} gave a velocity that is not finite on slot {k}: {cmd.vel_en_m_s}"
            return self.sup.fail(self.policy_error)
        if cfg.look_confirm == "simulated-camera":
            # the simulator's found rule as a sensor, judged where the drone will hover for the
            # found: the policy's point when it lies within the footprint around the drone, else
            # the drone's own position, brought inside the fence as the Supervisor will
            inside = est is not None and math.dist(est_en, pos_en) <= cfg.found_radius_m  # (False for NaN)
            hold_en = self.sup.found_target(pos_en, est_en if inside else pos_en)
            seen = math.dist(hold_en, cfg.truth_en_m) <= cfg.found_radius_m
            accepted = bool(cmd.found) and seen
            if cmd.found:
                entry["look_seen"] = seen
            if accepted:  # the person within the found radius of the point held
                est = Estimate(*hold_en, cfg.found_radius_m)
                est_en = (est.east_m, est.north_m)
        else:
            # an estimate that is not finite is no found: it would end the search on a NaN position
            accepted = bool(cmd.found) and est_finite and (est is None or est.radius95_m <= cfg.found_max_radius95_m)
        entry["found_accepted"] = accepted
        if cmd.found and not accepted:
            if cfg.look_confirm == "simulated-camera":
                d = self.sup.on_look_unseen()
            else:
                d = self.sup.on_look(est.radius95_m, cfg.found_max_radius95_m,
                                     None if est_finite else f"an estimate that is not finite ({est})")
        else:
            if accepted:
                self._set_estimate(est, pos_en)
            d = self.sup.on_policy(pos_en, cmd.vel_en_m_s, accepted, est_en, ground_speed_m_s=ground_speed)
        return d

    def _set_estimate(self, est: Any, pos_en: tuple[float, float]) -> None:
        self.estimate = self._estimate_dict(est, pos_en)

    def _estimate_dict(self, est: Any, pos_en: tuple[float, float]) -> dict[str, Any]:
        st = self.vehicle.state
        east, north = (est.east_m, est.north_m) if est is not None else pos_en
        # a policy that gives no estimate (greedy, rl, meta) found the person where it hovers, with
        # no radius to report (not the found radius it aimed for, which is no 95 % radius)
        radius = est.radius95_m if est is not None else None
        lat, lon = (en_to_latlon(east, north, st.home_lat_deg, st.home_lon_deg)
                    if math.isfinite(st.home_lat_deg) else (math.nan, math.nan))
        return {"east_m": east, "north_m": north, "radius95_m": radius, "lat_deg": lat, "lon_deg": lon}
