"""The paper's figures as PNGs: received power vs slot, distance vs slot, trajectories on the map.

One line per policy. The per-slot curves are the median over episodes (a finished
search holds its last value); the trajectory plot shows episode 0 over the terrain's
height map.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from policies.evaluation import PolicyRun
from policies.tasks import Task


def _padded(series: list[np.ndarray], length: int) -> np.ndarray:
    out = np.full((len(series), length), np.nan)
    for i, s in enumerate(series):
        s = np.asarray(s, dtype=float)[:length]
        out[i, : len(s)] = s
        if len(s) < length and len(s):
            out[i, len(s):] = s[-1]
    return out


def _hold_lost(prx: np.ndarray) -> np.ndarray:
    """Received power with lost slots holding the previous reading (for a readable curve)."""
    out = prx.copy()
    for i in range(1, len(out)):
        if not np.isfinite(out[i]):
            out[i] = out[i - 1]
    return out


def write_figures(out_dir: Path, task: Task, runs: dict[str, PolicyRun]) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    name = task.scenario.name
    length = max(len(e.prx_dbm) for r in runs.values() for e in r.episodes)
    paths = []

    fig, ax = plt.subplots(figsize=(7, 4))
    for pol, run in runs.items():
        arr = _padded([_hold_lost(e.prx_dbm) for e in run.episodes], length)
        with np.errstate(all="ignore"):
            ax.plot(np.nanmedian(arr, axis=0), label=pol)
    ax.set(xlabel="slot", ylabel="received power (dBm), median over episodes", title=f"{name}: received power")
    ax.grid(alpha=0.3)
    ax.legend()
    paths.append(out_dir / f"{name}_received_power.png")
    fig.savefig(paths[-1], dpi=110, bbox_inches="tight")
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(7, 4))
    for pol, run in runs.items():
        arr = _padded([e.distance_m for e in run.episodes], length)
        ax.plot(np.nanmedian(arr, axis=0), label=pol)
    ax.axhline(task.found_radius_m, color="k", lw=0.8, ls=":")
    ax.set(xlabel="slot", ylabel="horizontal distance to the person (m), median", title=f"{name}: distance")
    ax.set_yscale("log")
    ax.grid(alpha=0.3)
    ax.legend()
    paths.append(out_dir / f"{name}_distance.png")
    fig.savefig(paths[-1], dpi=110, bbox_inches="tight")
    plt.close(fig)

    terrain = task.channel.terrain
    e0, e1, n0, n1 = terrain.extent_m
    fig, ax = plt.subplots(figsize=(6.5, 6))
    im = ax.imshow(terrain.heights_m, origin="lower", extent=(e0, e1, n0, n1), cmap="terrain")
    fig.colorbar(im, ax=ax, label="ground height (m)")
    pts = [task.person_en_m]
    for pol, run in runs.items():
        p = run.episodes[0].pos_en_m
        ax.plot(p[:, 0], p[:, 1], label=pol, lw=1.2)
        pts.extend(p.tolist())
    ax.plot(*task.person_en_m, "r*", ms=12, label="person")
    pts = np.array(pts)
    pad = 300.0
    ax.set(xlim=(pts[:, 0].min() - pad, pts[:, 0].max() + pad), ylim=(pts[:, 1].min() - pad, pts[:, 1].max() + pad),
           xlabel="east (m)", ylabel="north (m)", title=f"{name}: trajectories (episode 0)")
    ax.legend(fontsize=8)
    paths.append(out_dir / f"{name}_trajectories.png")
    fig.savefig(paths[-1], dpi=110, bbox_inches="tight")
    plt.close(fig)
    return paths
