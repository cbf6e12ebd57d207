"""``python -m sitl.bench``: every speed and search figure of the project, measured side by side.

One run on this machine measures, in order: the world model (channel packets/s, kinematics
steps/s), the gymnasium environment (drone-slots/s, single and batched), the policies'
decision time per slot (median, p99), the training time of the shipped weights (read from
their model cards), the companion in a real closed-loop mission (frame-to-setpoint latency,
decision time, resident memory, CPU per slot) together with the SITL's achieved
simulated/wall time ratio with MAVSDK in the loop, the firmware under simavr (simulated/wall
time per board), and the paper's search table over seeded episodes (its canyon and plains,
and the valley no policy was tuned on) next to the paper's own numbers. It prints two tables
and writes one JSON file (``--out``).

Shared machines are noisy: throughputs are per second of this process's CPU time (what one
free core gives); latencies (decision times, frame-to-setpoint) are wall time and include the
machine's load, which the JSON records. Compare figures within one run, not across runs. ``--quick`` is a
smoke run (short timings, 20 episodes, no second speed factor); ``--only`` picks sections.
"""

from __future__ import annotations

import argparse
import itertools
import json
import logging
import os
import platform
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from sitl.bench_search import POLICIES, available_policies, bench_search, format_search_table

REPO = Path(__file__).resolve().parents[1]
#: the vehicle README's documented largest reliable speed factor (sitl/vehicle/README.md)
DOCUMENTED_MAX_SPEED = 16


def row(section: str, what: str, value, unit: str, target=None, note: str = "", higher_is_better: bool = True):
    return {"section": section, "what": what, "value": value, "unit": unit, "target": target, "note": note,
            "higher_is_better": higher_is_better}


def _rate(fn, n_items: int, min_time_s: float = 1.0) -> float:
    """Items per second of this process's CPU time (not wall time: the machine is shared, and a
    CPU-time rate is what one free core would give)."""
    fn()  # warm-up
    reps = 0
    t0 = time.process_time()
    while True:
        fn()
        reps += 1
        dt = time.process_time() - t0
        if dt >= min_time_s:
            return reps * n_items / dt


# -- world -----------------------------------------------------------------------------------
def bench_world(min_time_s: float = 1.0, **_) -> list[dict]:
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
        rows.append(row("world", f"channel packets/s, batch 4096, {name}", rate, "packets/s", 1e6,
                        f"map build {build_s:.2f} s"))
    rows.extend(_bench_ray_fan(min_time_s))
    p = MulticopterParams()
    for n in (1, 4096):
        s = MulticopterState.at(np.zeros((n, 3)), p, alt_m=300.0)
        sp = np.tile([20.0, 0.0], (n, 1))
        state = {"s": s}

        def go(state=state, sp=sp):
            state["s"] = step(state["s"], sp, 0.05, p)

        rows.append(row("world", f"kinematics vehicle-steps/s, batch {n}", _rate(go, n, min_time_s), "steps/s",
                        note="dt 50 ms"))
    return rows


def _bench_ray_fan(min_time_s: float) -> list[dict]:
    """The bayes grid's terrain question, once a slot: the Fresnel nu from every sample point of
    its whole-area canyon grid to the drone, by the general ``fresnel_nu`` and by the prepared
    ``FresnelFan``, side by side (CPU ms per slot and their ratio)."""
    from policies.bayes import BayesPolicy
    from policies.tasks import make_task

    pol = BayesPolicy(seed=0)
    pol.reset(make_task("canyon").context(simulation=True))
    g = pol.grid
    terrain, tx, n = g.terrain, g.tx_cells, g.p.terrain_samples
    fan = terrain.fresnel_fan(tx, g.altitude_m, g.wavelength_m, samples=n, geometric_from_m=5.0)
    # a new place every call, as in flight (the fan's hover cache never answers)
    places = itertools.cycle(np.random.default_rng(0).uniform(-3000.0, 3000.0, (64, 2)))

    def general():
        e, nn = next(places)
        terrain.fresnel_nu(tx, np.array([[e, nn, g.altitude_m]]), g.wavelength_m, max_samples=n, geometric_from_m=5.0)

    def prepared():
        fan.nu(*next(places))

    ms_general = 1e3 / _rate(general, 1, min_time_s)
    ms_fan = 1e3 / _rate(prepared, 1, min_time_s)
    what = f"{len(tx):,} paths x {n} samples (bayes canyon grid)"
    rows = [row("world", f"terrain rays per slot, fresnel_nu, {what}", ms_general, "CPU ms", higher_is_better=False),
            row("world", f"terrain rays per slot, FresnelFan, {what}", ms_fan, "CPU ms",
                note=f"{ms_general / ms_fan:.1f}x faster, same run", higher_is_better=False)]
    # the plain's grid (one point per cell, low relief): the clear paths proved from the map's maxima
    pol.reset(make_task("plain").context(simulation=True))
    g = pol.grid
    fan = g.terrain.fresnel_fan(g.tx_cells, g.altitude_m, g.wavelength_m, samples=n, geometric_from_m=5.0)
    spots = itertools.cycle(np.random.default_rng(0).uniform(-9000.0, 9000.0, (64, 2)))
    ms_exact = 1e3 / _rate(lambda: fan.nu(*next(spots)), 1, min_time_s)
    ms_pruned = 1e3 / _rate(lambda: fan.nu(*next(spots), exact_clear=False), 1, min_time_s)
    what = f"{len(g.tx_cells):,} paths x {n} samples (bayes plain grid)"
    rows += [row("world", f"terrain rays per slot, FresnelFan, {what}", ms_exact, "CPU ms", higher_is_better=False),
             row("world", f"terrain rays per slot, FresnelFan clear paths proved, {what}", ms_pruned, "CPU ms",
                 note=f"{ms_exact / ms_pruned:.1f}x faster, same run", higher_is_better=False)]
    return rows


# -- environment -----------------------------------------------------------------------------
def bench_env(min_time_s: float = 1.0, **_) -> list[dict]:
    from policies.batched import BatchedLoRaSAR
    from policies.env import LoRaSAREnv

    rows = []
    env = LoRaSAREnv("plain")
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    state = {"n": 0}

    def single():
        _, _, term, trunc, _ = env.step(int(rng.integers(0, 4)))
        if term or trunc:
            env.reset(seed=state["n"])
            state["n"] += 1

    rows.append(row("env", "LoRaSAR-v0 drone-slots/s, single env", _rate(single, 1, min_time_s), "slots/s"))
    try:
        from policies.bench import bench_batched  # the policies engineer's measurement, reused
    except ImportError:
        bench_batched = None
    steps = 5 if min_time_s < 1.0 else 20
    for n, k in ((1024, 1), (10000, 1), (10000, 16)):
        if bench_batched is not None:
            rate = bench_batched(n, k, True, steps, "canyon")
        else:
            benv = BatchedLoRaSAR(n, scenario="canyon")
            benv.reset(seed=0)
            acts = rng.integers(0, 4, size=n)
            rate = _rate(lambda b=benv, a=acts: b.step(a), n, min_time_s)
        rows.append(row("env", f"BatchedLoRaSAR drone-slots/s, {n} drones, {k} task(s)", rate, "slots/s", 1e5,
                        "canyon, discrete, one core"))
    return rows


# -- policies ----------------------------------------------------------------------------------
def bench_policies(min_time_s: float = 1.0, **_) -> list[dict]:
    from policies.registry import make
    from policies.rollout import run_episode
    from policies.tasks import make_task

    rows = []
    task = make_task("canyon")
    avail = available_policies()
    for n in POLICIES:
        if n not in avail:
            rows.append(row("policies", f"{n}: decision time per slot, p99", None, "ms", 5.0,
                            "policy not available (module or weights missing)", higher_is_better=False))
            continue
        dec = []
        for i in range(3 if min_time_s < 1.0 else 10):
            res = run_episode(make(n), task.with_shadow_seed(i), seed=i, start_mode="bearing", max_slots=200)
            dec.extend(res.decision_s.tolist())
        d_ms = np.array(dec) * 1e3
        rows.append(row("policies", f"{n}: decision time per slot, median", float(np.median(d_ms)), "ms",
                        note=f"{d_ms.size} slots, canyon", higher_is_better=False))
        rows.append(row("policies", f"{n}: decision time per slot, p99", float(np.percentile(d_ms, 99)), "ms", 5.0,
                        higher_is_better=False))
    return rows


def bench_training(**_) -> list[dict]:
    """Training time of the shipped weights, read from their model cards (policies/weights/*.md)."""
    rows = []
    cards = sorted((REPO / "policies" / "weights").glob("*.md")) if (REPO / "policies" / "weights").is_dir() else []
    for card in cards:
        text = card.read_text()
        m = re.search(r"(?i)(?:training|wall)[ -]?time[^0-9]{0,40}([0-9]+(?:\.[0-9]+)?)\s*"
                      r"(seconds|s|min|minutes|h)\b", text)
        value = None
        if m:
            value = float(m.group(1)) * {"seconds": 1 / 60, "s": 1 / 60, "min": 1.0, "minutes": 1.0,
                                         "h": 60.0}[m.group(2)]
        rows.append(row("training", f"{card.stem}: training time of the shipped weights", value, "min", 15.0,
                        f"from {card.relative_to(REPO)}" if m else f"{card.name}: no training time found",
                        higher_is_better=False))
    if not cards:
        rows.append(row("training", "shipped weights: training time", None, "min", 15.0,
                        "no model cards under policies/weights/ yet", higher_is_better=False))
    return rows


# -- companion + SITL in a real closed loop ----------------------------------------------------
def _proc_sample(pid: int) -> tuple[float, float] | None:
    """(resident MiB, CPU seconds user+system) of one process, or None when it is gone."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
        stat = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    m = re.search(r"VmRSS:\s+(\d+)", status)
    if m is None:  # a zombie (exited, not yet reaped) has no resident set
        return None
    rss_kib = int(m.group(1))
    tick = os.sysconf("SC_CLK_TCK")
    return rss_kib / 1024.0, (int(stat[11]) + int(stat[12])) / tick


def fly_measured(speed: float, policy: str = "bayes", scenario: str = "canyon", timeout_s: float = 300.0) -> dict:
    """Fly ``python -m sitl mission`` and sample the companion and SITL processes while it runs."""
    from sitl.cli.missions import children_of

    report = Path(tempfile.mkdtemp(prefix=f"bench-mission-k{speed:g}-"))
    cmd = [sys.executable, "-m", "sitl", "mission", scenario, "--policy", policy, "--speed", str(speed),
           "--report", str(report), "--no-figures"]  # (the flight alone is timed)
    t0 = time.monotonic()
    with open(report / "mission.log", "w") as log_fh:
        proc = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=log_fh, text=True)
        comp_pid = sitl_pid = None
        rss, cpu = {"companion": 0.0, "sitl": 0.0}, {"companion": 0.0, "sitl": 0.0}
        flight = report / "flight" / "flight.jsonl"
        seen: list[tuple[float, float]] = []  # (wall s, vehicle clock s) when each slot line appeared
        pos = 0
        while proc.poll() is None and time.monotonic() - t0 < timeout_s:
            for c in children_of(proc.pid):
                try:
                    args = Path(f"/proc/{c}/cmdline").read_bytes().split(b"\0")
                except OSError:
                    continue
                if b"companion" in args:
                    comp_pid = c
                elif b"run" in args and b"sitl" in args:
                    sitl_pid = c
            for who, pid in (("companion", comp_pid), ("sitl", sitl_pid)):
                smp = _proc_sample(pid) if pid else None
                if smp:
                    rss[who] = max(rss[who], smp[0])
                    cpu[who] = max(cpu[who], smp[1])
            if flight.exists():
                with flight.open() as fh:
                    fh.seek(pos)
                    chunk = fh.read()
                    cut = chunk.rfind("\n") + 1
                    pos += cut
                now = time.monotonic() - t0
                for line in chunk[:cut].splitlines():
                    if '"type": "slot"' in line:
                        seen.append((now, json.loads(line)["t_boot_s"]))
            time.sleep(0.1)
        if proc.poll() is None:
            proc.terminate()
        out, _ = proc.communicate(timeout=60)
    wall_s = time.monotonic() - t0
    result = {}
    for line in reversed((out or "").splitlines()):
        try:
            result = json.loads(line)
            break
        except json.JSONDecodeError:
            continue
    slots = [json.loads(line) for line in flight.read_text().splitlines() if '"type": "slot"' in line] \
        if flight.exists() else []
    f2s = np.array([s["frame_to_setpoint_ms"] for s in slots if s.get("frame_to_setpoint_ms") is not None])
    dec = np.array([s["decision_ms"] for s in slots if s.get("decision_ms") is not None])
    act_cpu = np.array([s["act_cpu_ms"] for s in slots if s.get("act_cpu_ms") is not None])
    ratio = None
    if len(seen) >= 5:
        (w0, v0), (w1, v1) = seen[1], seen[-1]
        ratio = (v1 - v0) / (w1 - w0) if w1 > w0 else None
    comp_log = report / "companion.log"
    lost = "offboard lost" in comp_log.read_text(errors="replace") if comp_log.exists() else True
    return {"speed": speed, "wall_s": wall_s, "result": result, "slots": len(slots), "f2s_ms": f2s, "dec_ms": dec, "act_cpu_ms": act_cpu,
            "rss_mib": rss, "cpu_s": cpu, "sim_wall_ratio": ratio, "report": str(report), "offboard_held": not lost}


def bench_closed_loop(quick: bool = False, **_) -> list[dict]:
    rows = []
    runs = [fly_measured(k) for k in ((4.0,) if quick else (4.0, 8.0, 16.0))]
    m = runs[0]
    n = max(m["slots"], 1)
    note = f"canyon, bayes, K=4, {m['slots']} slots, found={m['result'].get('found')}"
    if m["f2s_ms"].size:
        rows.append(row("companion", "frame-to-setpoint latency, median", float(np.median(m["f2s_ms"])), "ms",
                        note=note, higher_is_better=False))
        rows.append(row("companion", "frame-to-setpoint latency, p99", float(np.percentile(m["f2s_ms"], 99)), "ms",
                        20.0, higher_is_better=False))
    if m["dec_ms"].size:
        rows.append(row("companion", "policy decision in the loop, p99", float(np.percentile(m["dec_ms"], 99)), "ms",
                        5.0, higher_is_better=False))
    if m["act_cpu_ms"].size:
        rows.append(row("companion", "policy act() CPU time in the loop, p99", float(np.percentile(m["act_cpu_ms"], 99)),
                        "ms", higher_is_better=False,
                        note="its thread's CPU: the decision's own compute, without the waits for a core or the GIL"))
    rows.append(row("companion", "resident memory (peak RSS)", m["rss_mib"]["companion"] or None, "MiB",
                    higher_is_better=False, note="incl. MAVSDK core and numpy"))
    rows.append(row("companion", "CPU per slot (whole process, user+sys)",
                    1e3 * m["cpu_s"]["companion"] / n if m["slots"] else None, "ms", higher_is_better=False,
                    note="incl. startup, MAVSDK threads"))
    rows.append(row("sitl", "SITL CPU per simulated second", m["cpu_s"]["sitl"] / (2.0 * n) if m["slots"] else None,
                    "s/s", higher_is_better=False))
    for r in runs:
        rows.append(row("sitl", f"achieved simulated/wall time, K={r['speed']:g}, MAVSDK in the loop",
                        r["sim_wall_ratio"], "x", 0.95 * r["speed"],
                        f"target 95 % of K; offboard held={r['offboard_held']}, found={r['result'].get('found')}, "
                        f"mission wall {r['wall_s']:.0f} s"))
    held = [r["speed"] for r in runs if r["offboard_held"] and r["slots"]]
    tried = ", ".join(f"{r['speed']:g}" for r in runs)
    rows.append(row("sitl", "largest speed factor that held offboard in this run", max(held) if held else None,
                    "x", note=f"tried K={tried}, one flight each (a hint, "
                    f"not a proof); documented: K={DOCUMENTED_MAX_SPEED} "
                    "(sitl/vehicle/README.md)"))
    return rows


# -- firmware --------------------------------------------------------------------------------
def bench_firmware(min_time_s: float = 1.0, **_) -> list[dict]:
    from sitl.link.simavr_bridge import BOARDS, HARNESS_PATH, Lorasim, SimavrError, elf_path

    rows = []
    if not HARNESS_PATH.is_file():
        return [row("firmware", "simavr simulated/wall time", None, "x", note="lorasim not built (make firmware)")]
    sim_s = 4.0 if min_time_s < 1.0 else 20.0
    for boards in [(b,) for b in BOARDS] + [BOARDS]:
        label = "+".join(boards)
        try:
            with Lorasim({b: elf_path(b) for b in boards}) as sim:
                t0 = time.perf_counter()
                target = int(sim_s * 1e6)
                while sim.now_us < target:
                    sim.run(target)
                wall = time.perf_counter() - t0
        except SimavrError as exc:
            rows.append(row("firmware", f"simavr {label}: simulated/wall time", None, "x", note=str(exc)[:80]))
            continue
        rows.append(row("firmware", f"simavr {label}: simulated/wall time", sim_s / wall, "x", 1.0,
                        f"{sim_s:.0f} s simulated at 16 MHz"))
    return rows


# -- CLI ------------------------------------------------------------------------------------
SECTIONS = {"world": bench_world, "env": bench_env, "policies": bench_policies, "training": bench_training,
            "closed_loop": bench_closed_loop, "firmware": bench_firmware}


def print_table(rows: list[dict]) -> None:
    w = max(len(r["what"]) for r in rows)
    print(f"{'section':<10} {'what':<{w}} {'value':>14} {'unit':<10} {'target':>8}     note")
    for r in rows:
        tgt = "" if r.get("target") is None else f"{r['target']:.3g}"
        ok = "    "
        if r.get("target") is not None and r["value"] is not None:
            good = r["value"] >= r["target"] if r.get("higher_is_better", True) else r["value"] <= r["target"]
            ok = " ok " if good else " !! "
        val = "-" if r["value"] is None else f"{r['value']:,.3g}" if abs(r["value"]) < 100 else f"{r['value']:,.0f}"
        print(f"{r['section']:<10} {r['what']:<{w}} {val:>14} {r['unit']:<10} {tgt:>8}{ok} {r.get('note', '')}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m sitl.bench", description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out/bench.json", help="JSON results file")
    ap.add_argument("--quick", action="store_true", help="smoke run: short timings, 20 episodes, one speed factor")
    ap.add_argument("--only", default="", help=f"comma-separated sections ({', '.join(SECTIONS)}, search)")
    ap.add_argument("--episodes", type=int, default=None, help="search episodes per scenario (default 200)")
    ap.add_argument("--search-jobs", type=int, default=2, help="policies eval processes at once")
    ap.add_argument("--search-partial", type=Path, default=None,
                    help="JSON-lines file: each finished (policy, scenario) row is appended; a rerun reuses them")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    only = {s.strip() for s in args.only.split(",") if s.strip()}
    unknown = only - set(SECTIONS) - {"search"}
    if unknown:
        ap.error(f"--only: unknown section(s) {sorted(unknown)}")
    rows: list[dict] = []
    timings = {}
    for name, fn in SECTIONS.items():
        if only and name not in only:
            continue
        t0 = time.perf_counter()
        try:
            rows.extend(fn(min_time_s=0.2 if args.quick else 1.0, quick=args.quick))
        except (ImportError, RuntimeError, OSError, subprocess.SubprocessError) as exc:
            rows.append(row(name, f"{name}: section failed", None, "", note=f"{type(exc).__name__}: {exc}"[:120]))
        timings[name] = time.perf_counter() - t0
        print(f"(section {name}: {timings[name]:.0f} s)", file=sys.stderr)
    search: list[dict] = []
    if not only or "search" in only:
        t0 = time.perf_counter()
        search = bench_search(quick=args.quick, episodes=args.episodes, jobs=args.search_jobs,
                              partial=args.search_partial)
        timings["search"] = time.perf_counter() - t0
    meta = {"machine": platform.node(), "loadavg_at_end": os.getloadavg(), "cpu": platform.processor() or platform.machine(), "cpus": os.cpu_count(),
            "python": platform.python_version(), "date": time.strftime("%Y-%m-%d %H:%M:%S %Z"),
            "quick": args.quick, "section_wall_s": timings}
    if rows:
        print_table(rows)
    if search:
        print()
        print(f"search: {search[0].get('episodes') or '?'} seeded episodes per scenario (seed 0), "
              "random start bearing at the scenario's range")
        print(format_search_table(search))
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"meta": meta, "rows": rows, "search": search}, indent=2))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
