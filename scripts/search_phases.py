"""Where a search spends its slots: the time to close each stretch of the distance to the
person, per policy, next to the oracle's, over the same seeded searches as
``python -m policies eval``.

A search is cut at the first slot the drone comes within half its start distance, then
within each of ``--within`` metres (those under half the start distance), then at the slot
it finds the person. The table gives, per policy and phase, the mean slots spent in it
(means add up to the mean search; a mark never reached counts as the whole battery, so a
failed search spends its remaining slots in the phase it was stuck in), the oracle's mean,
and the excess: where the slots above the oracle's go.

    python scripts/search_phases.py                                   # bayes, canyon, 40 searches
    python scripts/search_phases.py --policy bayes,rl --scenario plain --episodes 24 --out out/phases

Prints a markdown table (or ``--json``: one object per policy and scenario) and, with
``--out``, a PNG of stacked bars per policy (in the policy colours of ``policies.figures``),
each row labelled with how many of its searches found the person; the slots of searches that
never reached a phase's mark (the rest of their battery) are hatched and pale, not drawn as
if the phase took that long.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from policies.evaluation import evaluate_scenario
from policies.registry import PolicyUnavailable
from policies.rollout import EpisodeResult


def phase_marks(ep: EpisodeResult, within_m: list[float], budget: int) -> tuple[list[str], list[int]]:
    """Names and first slots of the marks of one search (``budget + 1`` where never reached)."""
    d = np.asarray(ep.distance_m, dtype=float)
    d0 = float(d[0])
    names, cuts = [], []
    for name, r in [("to half the start distance", 0.5 * d0)] + [(f"to within {w:g} m", w) for w in within_m
                                                                   if w < 0.5 * d0]:
        hit = np.nonzero(d <= r)[0]
        names.append(name)
        cuts.append(int(hit[0]) if hit.size else budget + 1)
    names.append("to found (the look)")
    cuts.append(int(ep.slots) if ep.found else budget + 1)
    cuts = list(np.maximum.accumulate(np.minimum(cuts, budget + 1)))
    return names, [int(c) for c in cuts]


def phases(episodes: list[EpisodeResult], within_m: list[float], budget: int) -> tuple[list[str], np.ndarray]:
    """Phase names and an (episodes, phases) array of slots spent in each."""
    names, rows = None, []
    for ep in episodes:
        nm, cuts = phase_marks(ep, within_m, budget)
        if names is None:
            names = nm
        elif nm != names:  # the start distance differs: marks under half of it differ too
            raise ValueError("search_phases: searches of one scenario must share the start distance")
        rows.append(np.diff([0] + cuts))
    return names or [], np.array(rows, dtype=float)


def censored(episodes: list[EpisodeResult], within_m: list[float], budget: int) -> np.ndarray:
    """An (episodes, phases) bool array: the phase's mark was never reached, so the slots the
    search spent in it are the rest of its battery (censored), not the time the phase takes.
    The last phase is censored exactly where the search did not find the person."""
    return np.array([[c > budget for c in phase_marks(ep, within_m, budget)[1]] for ep in episodes], dtype=bool)


def summarise(policy: str, scenario: str, names: list[str], spent: np.ndarray, oracle: np.ndarray,
              cens: np.ndarray | None = None, oracle_cens: np.ndarray | None = None) -> dict:
    """The row of one policy; ``cens`` / ``oracle_cens`` (see :func:`censored`) add how many
    searches found the person and, per phase, the mean slots of searches stuck in it."""
    total = spent.sum(axis=1)
    cens = np.zeros(spent.shape, dtype=bool) if cens is None else np.asarray(cens, dtype=bool)
    oracle_cens = np.zeros(oracle.shape, dtype=bool) if oracle_cens is None else np.asarray(oracle_cens, dtype=bool)
    return {"policy": policy, "scenario": scenario, "episodes": int(spent.shape[0]),
            "found": int((~cens[:, -1]).sum()) if cens.size else 0,
            "oracle_found": int((~oracle_cens[:, -1]).sum()) if oracle_cens.size else 0,
            "slots_mean": float(total.mean()), "slots_median": float(np.median(total)),
            "oracle_slots_mean": float(oracle.sum(axis=1).mean()),
            "phases": [{"phase": n, "slots_mean": float(spent[:, j].mean()),
                        "slots_median": float(np.median(spent[:, j])), "oracle_slots_mean": float(oracle[:, j].mean()),
                        "excess_slots_mean": float(spent[:, j].mean() - oracle[:, j].mean()),
                        "censored_slots_mean": float(np.where(cens[:, j], spent[:, j], 0.0).mean()),
                        "oracle_censored_slots_mean": float(np.where(oracle_cens[:, j], oracle[:, j], 0.0).mean())}
                       for j, n in enumerate(names)]}


def format_rows(rows: list[dict]) -> str:
    out = []
    for r in rows:
        excess = r["slots_mean"] - r["oracle_slots_mean"]
        found = f" ({r['found']}/{r['episodes']} found)" if "found" in r else ""
        out.append(f"\n{r['policy']} in {r['scenario']}, {r['episodes']} searches{found}: mean {r['slots_mean']:.1f} slots "
                   f"(median {r['slots_median']:.0f}), oracle {r['oracle_slots_mean']:.1f}\n")
        out.append("| phase | slots (mean) | slots (median) | oracle (mean) | excess | share of the excess |")
        out.append("|---|---:|---:|---:|---:|---:|")
        for p in r["phases"]:
            share = p["excess_slots_mean"] / excess if excess > 0 else float("nan")
            out.append(f"| {p['phase']} | {p['slots_mean']:.1f} | {p['slots_median']:.0f} | "
                       f"{p['oracle_slots_mean']:.1f} | {p['excess_slots_mean']:+.1f} | {share:.0%} |")
    return "\n".join(out)


def plot(rows: list[dict], path: Path, seed: int | None = None) -> None:
    """Stacked bars of the mean slots per phase, a row per policy (the oracle once per scenario,
    above them), in the phase's colour; the part of a phase's mean that comes from searches
    that never reached its mark (the rest of their battery: censored) is hatched and pale.
    Row labels say how many searches found the person and carry the policy's colour."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    from policies.figures import policy_colour

    bars, seen = [], set()  # (label, policy, [(done, censored) per phase])
    for r in rows:
        if r["scenario"] not in seen:
            seen.add(r["scenario"])
            bars.append((f"oracle ({r['scenario']}), {r.get('oracle_found', r['episodes'])}/{r['episodes']} found",
                         "oracle", [(p["oracle_slots_mean"] - p.get("oracle_censored_slots_mean", 0.0),
                                     p.get("oracle_censored_slots_mean", 0.0)) for p in r["phases"]]))
        found = f", {r['found']}/{r['episodes']} found" if "found" in r else ""
        bars.append((f"{r['policy']} ({r['scenario']}){found}", r["policy"],
                     [(p["slots_mean"] - p.get("censored_slots_mean", 0.0), p.get("censored_slots_mean", 0.0))
                      for p in r["phases"]]))
    names = [p["phase"] for p in rows[0]["phases"]]
    fig, ax = plt.subplots(figsize=(9.5, 0.6 * len(bars) + 2.6))
    colors = plt.cm.viridis(np.linspace(0.1, 0.9, max(len(names), 2)))
    any_cens = False
    for i, (_, pol, segs) in enumerate(bars):
        left = 0.0
        for j, (done, cens) in enumerate(segs):
            ax.barh(i, done, left=left, color=colors[j % len(colors)], label=names[j] if i == 0 else None)
            left += done
            if cens > 0:
                any_cens = True
                ax.barh(i, cens, left=left, color=colors[j % len(colors)], alpha=0.35, hatch="///",
                        edgecolor="0.35", lw=0)
                left += cens
        ax.barh(i, left, fill=False, edgecolor=policy_colour(pol), lw=1.6)  # the row's outline: the policy
    ax.set_yticks(range(len(bars)), [b[0] for b in bars])
    for tick, (_, pol, _) in zip(ax.get_yticklabels(), bars, strict=True):
        tick.set_color(policy_colour(pol))
    ax.invert_yaxis()
    ax.set_xlabel("mean slots spent (a slot is 2 s)")
    n = sorted({r["episodes"] for r in rows})
    run = f"{n[0]} searches" if len(n) == 1 else "searches"
    ax.set_title(f"Where the search spends its slots ({run} per scenario{'' if seed is None else f', seed {seed}'})")
    handles, _ = ax.get_legend_handles_labels()
    if any_cens:
        handles.append(Patch(facecolor="0.85", hatch="///", edgecolor="0.35",
                             label="censored: the mark never reached (a search not found\n"
                                   "spends the rest of its battery in the phase it is stuck in)"))
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=2, fontsize=8)
    ax.grid(axis="x", alpha=0.3)
    ax.set_axisbelow(True)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python scripts/search_phases.py", description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog="The searches are `python -m policies eval`'s: episode i has seed S + i "
                                        "and a random start bearing at the scenario's start distance.")
    ap.add_argument("--policy", default="bayes", help="comma-separated policies (greedy, rl, meta, bayes); default bayes")
    ap.add_argument("--scenario", default="canyon", help="comma-separated scenario names or TOML paths; default canyon")
    ap.add_argument("--episodes", type=int, default=40, help="seeded searches per scenario (default 40)")
    ap.add_argument("--seed", type=int, default=0, help="base seed (default 0)")
    ap.add_argument("--within", default="400,200,100",
                    help="distances (m) that cut the approach into phases, besides half the start distance "
                         "and the find (default 400,200,100)")
    ap.add_argument("--json", action="store_true", help="one JSON object per policy and scenario")
    ap.add_argument("--out", type=Path, help="write search_phases.png into this folder")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    args = ap.parse_args(argv)
    try:
        within = sorted({float(x) for x in args.within.split(",") if x.strip()}, reverse=True)
    except ValueError:
        ap.error(f"--within: expected comma-separated metres, got {args.within!r}")
    if any(w <= 0 for w in within):
        ap.error("--within: distances must be > 0 m")
    if args.episodes < 1:
        ap.error("--episodes must be >= 1")
    policies = [p.strip() for p in args.policy.split(",") if p.strip()]
    if "oracle" in policies:
        ap.error("--policy: the oracle is always flown as the reference; list the others")
    rows = []
    for sc in [s.strip() for s in args.scenario.split(",") if s.strip()]:
        bar = None
        if not args.no_progress:
            from tqdm import tqdm

            bar = tqdm(total=args.episodes * (len(policies) + 1), unit="search", desc=sc, file=sys.stderr)
        try:
            base, runs, oracle = evaluate_scenario(policies, sc, args.episodes, seed=args.seed,
                                                   progress=bar.update if bar else None)
        except (KeyError, ValueError, PolicyUnavailable) as e:
            print(f"search_phases: {e}", file=sys.stderr)
            return 2
        finally:
            if bar is not None:
                bar.close()
        names, ospent = phases(oracle.episodes, within, base.max_slots)
        ocens = censored(oracle.episodes, within, base.max_slots)
        for p in policies:
            _, spent = phases(runs[p].episodes, within, base.max_slots)
            rows.append(summarise(p, sc, names, spent, ospent, censored(runs[p].episodes, within, base.max_slots),
                                  ocens))
    if args.json:
        for r in rows:
            print(json.dumps(r))
    else:
        print(format_rows(rows))
    if args.out:
        plot(rows, args.out / "search_phases.png", seed=args.seed)
        print(f"\nwrote {args.out / 'search_phases.png'}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
