"""``python -m sitl.bench``: speed of the world model, printed as a table and written as JSON.

Figures are measured side by side in one run on this machine (shared machines are noisy:
compare ratios within a run, not numbers across runs). Further sections (environment,
policies, companion, SITL, firmware) are appended by their own bench modules when present.
"""

from __future__ import annotations

import argparse
import importlib
import json
import platform
import time
from pathlib import Path

import numpy as np


def _rate(fn, n_items: int, min_time_s: float = 1.0) -> float:
    fn()  # warm-up
    reps = 0
    t0 = time.perf_counter()
    while True:
        fn()
        reps += 1
        dt = time.perf_counter() - t0
        if dt >= min_time_s:
            return reps * n_items / dt


def bench_world(min_time_s: float = 1.0) -> list[dict]:
    from sitl.world.kinematics import MulticopterParams, MulticopterState, step
    from sitl.world.scenario import load_scenario

    rows = []
    rng = np.random.default_rng(0)
    for name in ("canyon", "plain", "valley"):
        sc = load_scenario(name)
        t0 = time.perf_counter()
        ch = sc.build_channel()
        build_s = time.perf_counter() - t0
        r = sc.area_radius_m
        pts = np.column_stack([rng.uniform(-r, r, 4096), rng.uniform(-r, r, 4096), np.full(4096, sc.altitude_m)])
        rate = _rate(lambda ch=ch, pts=pts: ch.sample(pts, rng), 4096, min_time_s)
        rows.append({"section": "world", "what": f"channel packets/s, batch 4096, {name} (terrain LoS incl.)",
                     "value": rate, "unit": "packets/s", "target": 1e6, "note": f"map build {build_s:.2f} s"})
    p = MulticopterParams()
    for n in (1, 4096):
        s = MulticopterState.at(np.zeros((n, 3)), p, alt_m=300.0)
        sp = np.tile([20.0, 0.0], (n, 1))
        state = {"s": s}

        def go(state=state, sp=sp):
            state["s"] = step(state["s"], sp, 0.05, p)

        rows.append({"section": "world", "what": f"kinematics vehicle-steps/s, batch {n}",
                     "value": _rate(go, n, min_time_s), "unit": "steps/s", "target": None, "note": "dt 50 ms"})
    return rows


SECTIONS = ["sitl.bench:bench_world", "policies.bench:bench_rows", "companion.bench:bench_rows",
            "firmware_bench:bench_rows"]


def print_table(rows: list[dict]) -> None:
    w = max(len(r["what"]) for r in rows)
    print(f"{'section':<10} {'what':<{w}} {'value':>14} {'unit':<12} {'target':>10}  note")
    for r in rows:
        tgt = "" if r.get("target") is None else f"{r['target']:.3g}"
        ok = ""
        if r.get("target") is not None:
            ok = " OK" if r["value"] >= r["target"] else " BELOW"
        print(f"{r['section']:<10} {r['what']:<{w}} {r['value']:>14,.1f} {r['unit']:<12} {tgt:>10}{ok}  "
              f"{r.get('note', '')}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m sitl.bench", description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out/bench.json", help="JSON results file")
    ap.add_argument("--quick", action="store_true", help="shorter measurements (for smoke tests)")
    ap.add_argument("--only", default="", help="comma-separated section modules to run (default all)")
    args = ap.parse_args(argv)
    rows: list[dict] = []
    for spec in SECTIONS:
        mod_name, fn_name = spec.split(":")
        if args.only and not any(mod_name.startswith(o) for o in args.only.split(",")):
            continue
        try:
            mod = importlib.import_module(mod_name)
        except ModuleNotFoundError as exc:
            if exc.name and mod_name.startswith(exc.name):
                print(f"(section {mod_name} not built yet: skipped)")
                continue
            raise
        rows.extend(getattr(mod, fn_name)(min_time_s=0.2 if args.quick else 1.0))
    print_table(rows)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    meta = {"machine": platform.node(), "cpu": platform.processor() or platform.machine(),
            "python": platform.python_version(), "date": time.strftime("%Y-%m-%d %H:%M:%S")}
    out.write_text(json.dumps({"meta": meta, "rows": rows}, indent=2))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
