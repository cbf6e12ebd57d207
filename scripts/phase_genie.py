"""What a perfect phase would be worth: bayes flown with the oracle standing in for one phase of
the search, over the same seeded searches as ``python -m policies eval``.

A genie is one of:

* ``near``: bayes until it first leaves the far field (its 95 % radius under ``near_field_m``),
  then the oracle's straight flight and hover: what a perfect near field would leave;
* ``approach:D``: the oracle until the drone is within D m of the person, then bayes: what a
  perfect approach to D m would leave.

bayes takes every report either way (its posterior follows the flight the genie chose), so a
genie's search differs from bayes's only where the genie flies. The table gives each variant's
median, p90 and mean slots, its ratio to the oracle's median, and the mean change against bayes
on the same searches (with its standard error).

    python scripts/phase_genie.py                                   # canyon, 40 searches
    python scripts/phase_genie.py --episodes 200 --genie near,approach:200,approach:800
"""

from __future__ import annotations

import argparse
import json
import math
import sys

import numpy as np

from policies.api import Command, SearchContext, SlotObservation
from policies.bayes import BayesPolicy
from policies.evaluation import evaluate_scenario
from policies.oracle import OraclePolicy


class PhaseGenie(BayesPolicy):
    """bayes with the oracle's command in one phase (see the module's docstring): ``near=True``
    for the near field, or ``approach_m`` for the approach to that distance."""

    needs_truth = True

    def __init__(self, near: bool = False, approach_m: float | None = None, seed: int | None = 0, **overrides):
        if near == (approach_m is not None):
            raise ValueError("PhaseGenie: give near=True or approach_m, one of them")
        if approach_m is not None and not approach_m >= 0.0:
            raise ValueError(f"PhaseGenie: approach_m must be >= 0 m, got {approach_m!r}")
        super().__init__(seed=seed, **overrides)
        self.near, self.approach_m = near, approach_m
        self.oracle = OraclePolicy()
        self.switch_slot: int | None = None
        """the first slot bayes's own command was replaced (near) or flown (approach)"""

    def reset(self, ctx: SearchContext, seed: int | None = None) -> None:
        super().reset(ctx, seed)
        self.oracle.reset(ctx)
        self.switch_slot = None

    def act(self, history: list[SlotObservation]) -> Command:
        cmd = super().act(history)  # bayes decides every slot: its state follows the flight
        if self.switch_slot is None:
            if self.near and cmd.info.get("mode") != "far":
                self.switch_slot = history[-1].slot
            elif not self.near and self._distance_m(history) <= self.approach_m:
                self.switch_slot = history[-1].slot
        genie_flies = (self.switch_slot is not None) if self.near else (self.switch_slot is None)
        return self.oracle.act(history) if genie_flies else cmd

    def _distance_m(self, history: list[SlotObservation]) -> float:
        east, north = history[-1].pos_enu_m[:2]
        return math.hypot(self.ctx.truth_en_m[0] - east, self.ctx.truth_en_m[1] - north)


def parse_genie(text: str) -> dict:
    """``near`` or ``approach:D`` as PhaseGenie's arguments."""
    if text == "near":
        return {"near": True}
    kind, _, dist = text.partition(":")
    try:
        d = float(dist)
    except ValueError:
        d = math.nan
    if kind != "approach" or not d >= 0.0:
        raise ValueError(f"genie {text!r}: expected near or approach:METRES (metres >= 0)")
    return {"approach_m": d}


def fly(scenario: str, genies: list[str], episodes: int, seed: int, progress=None
        ) -> tuple[dict[str, np.ndarray], int]:
    """Slots of every search (``max_slots + 1`` where not found) per variant, the oracle, bayes
    and each genie, on the evaluation's own searches (``evaluate_scenario``), and the budget."""
    genie = {g: PhaseGenie(seed=0, **parse_genie(g)) for g in genies}
    base, runs, oracle = evaluate_scenario(["bayes", *genies], scenario, episodes, seed=seed, progress=progress,
                                           prebuilt=genie)
    slots = {"oracle": oracle, **runs}
    return {n: np.array([e.slots for e in r.episodes]) for n, r in slots.items()}, base.max_slots


def summarise(slots: dict[str, np.ndarray], budget: int) -> list[dict]:
    oracle, bayes = slots["oracle"], slots["bayes"]
    rows = []
    for name, s in slots.items():
        d = s - bayes
        se = float(d.std(ddof=1) / math.sqrt(d.size)) if d.size > 1 else math.nan
        rows.append({"variant": name, "episodes": int(s.size), "found": float((s <= budget).mean()),
                     "slots_median": float(np.median(s)), "slots_p90": float(np.percentile(s, 90)),
                     "slots_mean": float(s.mean()), "oracle_ratio_median": float(np.median(s) / np.median(oracle)),
                     "delta_mean_vs_bayes": float(d.mean()), "delta_se": se})
    return rows


def format_rows(scenario: str, rows: list[dict]) -> str:
    out = [f"\n{scenario}, {rows[0]['episodes']} searches\n",
           "| variant | found | median | p90 | mean | × oracle (median) | Δ mean vs bayes |",
           "|---|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        delta = "" if r["variant"] == "bayes" else f"{r['delta_mean_vs_bayes']:+.1f} ± {r['delta_se']:.1f}"
        out.append(f"| {r['variant']} | {r['found']:.1%} | {r['slots_median']:g} | {r['slots_p90']:g} | "
                   f"{r['slots_mean']:.1f} | {r['oracle_ratio_median']:.2f} | {delta} |")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python scripts/phase_genie.py", description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog="genies: near (the oracle once bayes leaves the far field), approach:D "
                                        "(the oracle until within D m of the person). The searches are "
                                        "`python -m policies eval`'s, under the ideal move.")
    ap.add_argument("--scenario", default="canyon", help="scenario name or TOML path; default canyon")
    ap.add_argument("--genie", default="near,approach:200",
                    help="comma-separated genies (default near,approach:200)")
    ap.add_argument("--episodes", type=int, default=40, help="seeded searches (default 40)")
    ap.add_argument("--seed", type=int, default=0, help="base seed (default 0)")
    ap.add_argument("--json", action="store_true", help="one JSON object per variant")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    args = ap.parse_args(argv)
    if args.episodes < 1:
        ap.error("--episodes must be >= 1")
    genies = list(dict.fromkeys(g.strip() for g in args.genie.split(",") if g.strip()))
    for g in genies:
        try:
            parse_genie(g)
        except ValueError as e:
            ap.error(f"--genie: {e}")
    bar = None
    if not args.no_progress:
        from tqdm import tqdm

        bar = tqdm(total=args.episodes * (len(genies) + 2), unit="search", desc=args.scenario, file=sys.stderr)
    try:
        slots, budget = fly(args.scenario, genies, args.episodes, args.seed, bar.update if bar else None)
    except (KeyError, ValueError) as e:
        print(f"phase_genie: {e}", file=sys.stderr)
        return 2
    finally:
        if bar is not None:
            bar.close()
    rows = summarise(slots, budget)
    if args.json:
        for r in rows:
            print(json.dumps({"scenario": args.scenario, **r}))
    else:
        print(format_rows(args.scenario, rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
