"""The search section of ``python -m sitl.bench``: the paper's table, next to the paper's numbers.

Each (policy, scenario) pair is one ``python -m policies eval --json`` process; the README's
results block (``scripts/readme_results.py``) reads the same rows and the same paper figures.
"""

from __future__ import annotations

import json
import logging
import subprocess
import sys
import time
from pathlib import Path

log = logging.getLogger(__name__)
REPO = Path(__file__).resolve().parents[1]
POLICIES = ("oracle", "greedy", "rl", "meta", "bayes")
SEARCH_SCENARIOS = ("canyon", "plain_08r", "plain", "valley", "hills")
"""the paper's settings (canyon, plain at 0.8 R and 0.4 R), the third terrain (the valley: untuned when it
was added, since measured while bayes changed, and its bowl is carved around the person) and the held-out
hills (drawn without the person; measured, never tuned on)"""
#: the paper's own figures (Catch Me If You Can, canyon and plain experiments), slots to find
PAPER = {
    ("canyon", "oracle"): {"slots": 31}, ("canyon", "meta"): {"slots": 50, "gap_m": 619},
    ("canyon", "rl"): {"slots": 141, "gap_m": 1930}, ("canyon", "greedy"): {"slots": None, "note": "never"},
    ("plain_08r", "oracle"): {"slots": 300}, ("plain_08r", "rl"): {"slots": 700},
    ("plain_08r", "greedy"): {"slots": 800},
}


def available_policies() -> list[str]:
    """The benchmarked policies that can be built here (a learned one needs its weights)."""
    from policies.registry import make

    names = []
    for n in POLICIES:
        try:
            make(n)
        except Exception as exc:  # noqa: BLE001 - a policy not built yet is reported, not fatal
            log.info("policy %s unavailable: %s", n, exc)
            continue
        names.append(n)
    return names


# -- search ----------------------------------------------------------------------------------
def _eval_one(policy: str, scenario: str, episodes: int) -> dict:
    cmd = [sys.executable, "-m", "policies", "eval", "--policy", policy, "--scenario", scenario, "--episodes",
           str(episodes), "--seed", "0", "--json", "--no-progress"]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=7200)
    rows = [json.loads(line) for line in proc.stdout.splitlines() if line.startswith("{")]
    mine = [r for r in rows if r.get("policy") == policy]
    if proc.returncode != 0 or not mine:
        err = (proc.stderr.strip().splitlines() or ["no output"])[-1]
        return {"policy": policy, "scenario": scenario, "episodes": 0, "unavailable": True,
                "error": f"policies eval exit {proc.returncode}: {err}"[:200], "eval_wall_s": time.perf_counter() - t0}
    return mine[0] | {"eval_wall_s": time.perf_counter() - t0}


def bench_search(quick: bool = False, episodes: int | None = None, jobs: int = 2, partial: Path | None = None,
                 **_) -> list[dict]:
    """The paper's table through ``python -m policies eval --json``, one process per (policy, scenario).

    A policy that is missing or fails on one scenario becomes an ``unavailable`` row with the error;
    the others are still measured. Rows carry the paper's numbers (``paper_slots``, ``paper_gap_m``).
    """
    from concurrent.futures import ThreadPoolExecutor

    n = episodes or (20 if quick else 200)
    avail = available_policies()
    jobs_list = [(p, sc) for sc in SEARCH_SCENARIOS for p in POLICIES if p in avail]
    done: dict[tuple[str, str], dict] = {}
    if partial is not None and partial.exists():  # resume: rows already measured with this many episodes
        for line in partial.read_text().splitlines():
            r = json.loads(line)
            if r.get("episodes") == n:
                done[(r["policy"], r["scenario"])] = r

    def one(ps: tuple[str, str]) -> dict:
        if ps in done:
            return done[ps]
        r = _eval_one(ps[0], ps[1], n)
        if partial is not None and not r.get("unavailable"):
            with partial.open("a") as fh:
                fh.write(json.dumps(r) + "\n")
        return r

    with ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
        out = list(pool.map(one, jobs_list))
    for sc in SEARCH_SCENARIOS:
        for p in POLICIES:
            if p not in avail:
                out.append({"policy": p, "scenario": sc, "episodes": 0, "unavailable": True,
                            "error": "policy not available (module or weights missing)"})
    order = {(sc, p): i for i, (sc, p) in enumerate((sc, p) for sc in SEARCH_SCENARIOS for p in POLICIES)}
    out.sort(key=lambda r: order.get((r["scenario"], r["policy"]), 999))
    for r in out:
        paper = PAPER.get((r["scenario"], r["policy"]), {})
        r["paper_slots"], r["paper_gap_m"], r["paper_note"] = paper.get("slots"), paper.get("gap_m"), \
            paper.get("note", "")
    return out


def format_search_table(rows: list[dict]) -> str:
    head = (f"{'scenario':<10} {'policy':<7} {'episodes':>8} {'success':>8} {'med':>5} {'p90':>5} {'÷oracle':>7} "
            f"{'gap_m':>6} {'err_m':>6} | {'paper slots':>11} {'paper gap_m':>11}")
    lines = [head, "-" * len(head)]
    errors = []

    def f(v, spec):
        return "-" if v is None else format(v, spec)

    for r in rows:
        if r.get("unavailable"):
            body = f"{'n/a':>8} {'':>5} {'':>5} {'':>7} {'':>6} {'':>6}"
        else:
            body = (f"{r['success_rate']:>8.1%} {r['slots_median']:>5.0f} {r['slots_p90']:>5.0f} "
                    f"{r['oracle_ratio_median']:>7.2f} {f(r['trajectory_gap_m'], '.0f'):>6} "
                    f"{f(r['estimate_error_m'], '.0f'):>6}")
        paper = r["paper_note"] or f(r["paper_slots"], "d")
        lines.append(f"{r['scenario']:<10} {r['policy']:<7} {r['episodes']:>8} {body} | {paper:>11} "
                     f"{f(r['paper_gap_m'], 'd'):>11}")
        if r.get("error"):
            errors.append(f"  {r['scenario']}/{r['policy']}: {r['error']}")
    return "\n".join(lines + (["not measured:"] + errors if errors else []))
