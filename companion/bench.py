"""``python -m companion.bench``: how fast the companion decides, how much memory it needs, and how long a
report frame takes from the pty to the next setpoint.

Two parts:

* **offline** (always): every policy of the registry flies a few canyon episodes in the world model
  (``policies.rollout.run_episode``), asked as the companion asks them: the time of each ``act()`` call
  gives the decision time per slot, and a policy's ``background()`` (which the companion runs once the
  slot's setpoint is out) is timed apart ("bg").
* **loop** (default on; ``--no-loop`` skips it): ``python -m sitl mission canyon`` flies the real closed loop (SITL and
  companion as two processes, MAVSDK, pty) for each policy in ``--loop-policies``; the companion's flight
  record gives the decision time in the loop, the frame-on-pty -> setpoint-sent latency, and its summary
  the companion's peak resident memory.
  One flight per policy hears the scenario's own fading sequence; ``--link-seeds 1,2,3`` flies one
  flight per LoRa-link seed instead, the same world with independent fading, which is what it takes
  to compare two policies' slots in the loop.

Targets (issue 4): decision p99 <= 5 ms for every policy but online-training steps, frame-to-setpoint
<= 20 ms.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from companion.record import read_record, slot_values

REPO = Path(__file__).resolve().parents[1]


def _pct(values: list[float], q: float) -> float | None:
    return float(np.percentile(values, q)) if values else None


class _AsTheCompanionAsks:
    """A policy asked as the companion asks it: ``act()`` timed, then (where the policy has one)
    ``background()``, which the companion runs once the slot's setpoint is out, timed apart."""

    def __init__(self, policy):
        self.policy = policy
        self.act_s: list[float] = []
        self.background_s: list[float] = []
        self._pending = False

    def reset(self, ctx, seed=None):
        self._settle()
        self.policy.reset(ctx, seed=seed)

    def act(self, history):
        self._settle()
        t0 = time.perf_counter()
        cmd = self.policy.act(history)
        self.act_s.append(time.perf_counter() - t0)
        self._pending = callable(getattr(self.policy, "background", None))
        return cmd

    def _settle(self):
        if self._pending:
            self._pending = False
            t0 = time.perf_counter()
            self.policy.background()
            self.background_s.append(time.perf_counter() - t0)

    def estimate(self):
        return self.policy.estimate()

    def __getattr__(self, name):
        return getattr(self.policy, name)


def offline(policies: list[str], episodes: int, max_slots: int, scenario: str) -> list[dict]:
    import policies as registry
    from policies.rollout import run_episode
    from policies.tasks import make_task

    task = make_task(scenario)
    rows = []
    for name in policies:
        try:
            pol = _AsTheCompanionAsks(registry.make(name))
        except Exception as exc:  # noqa: BLE001 - an unavailable policy is a row, not a failure
            rows.append({"policy": name, "error": str(exc)})
            continue
        for ep in range(episodes):
            run_episode(pol, task, seed=100 + ep, max_slots=max_slots)
        pol._settle()
        ms = [t * 1e3 for t in pol.act_s]
        bg = [t * 1e3 for t in pol.background_s]
        rows.append({"policy": name, "decisions": len(ms), "decision_ms_median": _pct(ms, 50),
                     "decision_ms_p99": _pct(ms, 99), "background_ms_median": _pct(bg, 50),
                     "background_ms_p99": _pct(bg, 99)})
    return rows


def loop(policy: str, speed: float, scenario: str, timeout_s: float, of_loss_s: float,
         link_seed: int | None = None) -> dict:
    with tempfile.TemporaryDirectory(prefix="companion-bench-") as tmp:
        mission = Path(tmp) / "bench.toml"
        seed_line = "" if link_seed is None else f"link_seed = {int(link_seed)}\n"
        mission.write_text(f'name = "bench"\nscenario = "{scenario}"\npolicy = "{policy}"\nspeed = {speed}\n'
                           f"{seed_line}[vehicle_params]\nCOM_OF_LOSS_T = {of_loss_s}\n")
        t0 = time.monotonic()
        out = subprocess.run([sys.executable, "-m", "sitl", "mission", str(mission), "--report", tmp, "--no-figures"], cwd=REPO,
                             capture_output=True, text=True, timeout=timeout_s)
        wall = time.monotonic() - t0
        lines = [ln for ln in out.stdout.splitlines() if ln.startswith("{")]
        mission = json.loads(lines[-1]) if lines else {}
        flight = Path(tmp) / "flight"
        if not (flight / "flight.jsonl").exists():
            return {"policy": policy, "error": f"no flight record (exit {out.returncode}): {out.stderr[-400:]}"}
        _, slots = read_record(flight)
        summary = json.loads((flight / "summary.json").read_text()) if (flight / "summary.json").exists() else {}
        dec, lat, act, cpu = (slot_values(slots, k) for k in ("decision_ms", "frame_to_setpoint_ms", "act_ms",
                                                               "act_cpu_ms"))
        return {"policy": policy, "link_seed": link_seed, "slots": len(slots), "wall_s": wall,
                "found": summary.get("found"),
                "loop_decision_ms_median": _pct(dec, 50), "loop_decision_ms_p99": _pct(dec, 99),
                "loop_first_decision_ms": dec[0] if dec else None,
                "loop_decision_ms_max_after_first": max(dec[1:]) if len(dec) > 1 else None,
                "loop_act_ms_p99": _pct(act, 99), "loop_act_cpu_ms_p99": _pct(cpu, 99),
                "frame_to_setpoint_ms_median": _pct(lat, 50), "frame_to_setpoint_ms_p99": _pct(lat, 99),
                "max_rss_mb": summary.get("max_rss_mb"), "reason": mission.get("companion_reason")}


def _fmt(v, spec: str = ".2f") -> str:
    return "-" if v is None else format(v, spec)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m companion.bench", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--policies", default=None, help="comma list (default: every registered policy)")
    ap.add_argument("--episodes", type=int, default=3)
    ap.add_argument("--max-slots", type=int, default=150)
    ap.add_argument("--scenario", default="canyon")
    ap.add_argument("--no-loop", dest="loop", action="store_false", help="skip the closed-loop part")
    ap.add_argument("--loop-policies", default="oracle,bayes", help="policies flown in the closed loop")
    ap.add_argument("--speed", type=float, default=8.0, help="SITL speed factor for the closed loop")
    ap.add_argument("--of-loss-s", type=float, default=5.0,
                    help="the vehicle's COM_OF_LOSS_T for the closed loop (a loaded machine stalls longer than 1 s/K)")
    ap.add_argument("--link-seeds", default=None, metavar="S1,S2,...",
                    help="fly each loop policy once per LoRa-link seed (sitl mission --link-seed): the same "
                         "world, a different fading sequence each flight (default: one flight on the "
                         "scenario's own, which every flight of the scenario shares)")
    ap.add_argument("--json", action="store_true", help="print JSON rows instead of the table")
    args = ap.parse_args(argv)
    import policies as registry
    from policies.registry import LEARNED
    from sitl.world.scenario import ScenarioError, load_scenario

    try:
        load_scenario(args.scenario)
    except (ScenarioError, OSError) as exc:
        ap.error(f"--scenario: {exc}")
    names = [n.strip() for n in args.policies.split(",") if n.strip()] if args.policies else registry.available()
    known = set(registry.available()) | set(LEARNED)  # (a learned one not built yet is a row that says so)
    unknown = [n for n in names if n not in known]
    if unknown or not names:
        ap.error(f"--policies: unknown policy {', '.join(map(repr, unknown)) or '(none given)'}; "
                 f"available: {', '.join(registry.available())}")
    rows = offline(names, args.episodes, args.max_slots, args.scenario)
    try:
        link_seeds = [None] if not args.link_seeds else [int(x) for x in args.link_seeds.split(",") if x.strip()]
    except ValueError:
        ap.error(f"--link-seeds: whole numbers separated by commas expected, got {args.link_seeds!r}")
    loops = ([loop(p, args.speed, args.scenario, 600.0, args.of_loss_s, ls)
              for ls in link_seeds for p in args.loop_policies.split(",")] if args.loop else [])
    if args.json:
        for row in rows + loops:
            print(json.dumps(row))
        return 0
    print(f"decision time per slot, world model, {args.scenario} ({args.episodes} episodes x <= {args.max_slots} slots)")
    print(f"{'policy':<8} {'decisions':>9} {'median ms':>10} {'p99 ms':>8} {'bg median':>10} {'bg p99':>8}")
    for r in rows:
        if "error" in r:
            print(f"{r['policy']:<8} unavailable: {r['error'][:90]}")
            continue
        print(f"{r['policy']:<8} {r['decisions']:>9d} {_fmt(r['decision_ms_median'], '.3f'):>10} "
              f"{_fmt(r['decision_ms_p99'], '.3f'):>8} {_fmt(r['background_ms_median'], '.3f'):>10} "
              f"{_fmt(r['background_ms_p99'], '.3f'):>8}")
    if loops:
        print(f"\nclosed loop: python -m sitl mission {args.scenario} --speed {args.speed:g} (SITL + companion)")
        print(f"{'policy':<8} {'link':>4} {'slots':>5} {'found':>5} {'dec med':>8} {'dec p99':>8} {'1st dec':>8} "
              f"{'max rest':>8} {'act p99':>8} {'cpu p99':>8} {'f->sp med':>10} {'f->sp p99':>10} {'RSS MB':>7} "
              f"{'wall s':>7}")
        for r in loops:
            if "error" in r:
                print(f"{r['policy']:<8} error: {r['error'][:100]}")
                continue
            link = "-" if r.get("link_seed") is None else str(r["link_seed"])
            print(f"{r['policy']:<8} {link:>4} {r['slots']:>5d} {str(r['found']):>5} {_fmt(r['loop_decision_ms_median']):>8} "
                  f"{_fmt(r['loop_decision_ms_p99']):>8} {_fmt(r['loop_first_decision_ms']):>8} "
                  f"{_fmt(r['loop_decision_ms_max_after_first']):>8} {_fmt(r['loop_act_ms_p99']):>8} "
                  f"{_fmt(r['loop_act_cpu_ms_p99']):>8} {_fmt(r['frame_to_setpoint_ms_median']):>10} "
                  f"{_fmt(r['frame_to_setpoint_ms_p99']):>10} {_fmt(r['max_rss_mb'], '.0f'):>7} {r['wall_s']:>7.1f}"
                  f"  {(r.get('reason') or '')[:60]}")
        print("(dec = policy decision in the loop, in a worker thread, as the event loop waits for it; 1st dec = the "
              "flight's first, max rest = the slowest of the others; act = act() "
              "alone, timed in that thread, wall; cpu = its thread's CPU time, the policy's own compute; f->sp = "
              "report frame read from the pty to the velocity setpoint handed to MAVSDK)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
