"""The paper's figures as PNGs: received power vs slot, distance vs slot, trajectories on the map.

One line per policy, in the policy's own colour (:data:`POLICY_COLOURS`, the same in every
figure of the project that draws policies). The per-slot curves are medians over the
episodes *still running* at that slot; nothing is carried forward:

* received power: over the running episodes whose beacon was received at that slot; a slot
  where none was received is a gap (NaN), and each policy's curve ends at the slot its
  longest episode ended (a found search is not drawn on to the battery's end);
* horizontal distance: over the running episodes, ending at the policy's longest episode
  (log axis, the found radius dotted);
* trajectories: episode 0 only, over the terrain's shaded height map, with each policy's
  start and end (found or not), the person and the found radius to scale.

Every title names the run (scenario, episodes, seed, beacon loss when there is one,
dynamics when not ideal). The files are ``SCENARIO[_lossPCT][_DYNAMICS]_NAME.png`` with
``NAME`` one of :data:`FIGURE_NAMES`: the loss suffix when the loss was set on the command
line (``canyon_loss50_received_power.png``), the dynamics suffix when not ideal, so runs
that differ in those do not overwrite each other; runs that differ only in seed or episodes
do (``policies eval`` says so when it replaces a file).
"""

from __future__ import annotations

import warnings
import zlib
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # (kept light: the eval CLI reads FIGURE_NAMES for its --help)
    from policies.evaluation import PolicyRun
    from policies.tasks import Task

POLICY_COLOURS: dict[str, str] = {
    "oracle": "tab:blue",
    "greedy": "tab:orange",
    "rl": "tab:purple",
    "meta": "tab:green",
    "bayes": "tab:red",
    "rl+init": "tab:brown",
}
"""One fixed colour per policy, in every figure that draws policies."""

FALLBACK_COLOURS: tuple[str, ...] = ("tab:pink", "tab:olive", "tab:cyan", "tab:gray", "navy", "darkgoldenrod")
"""Colours for names not in :data:`POLICY_COLOURS`, picked by a stable hash of the name (the
same name gets the same colour in every figure and every process)."""

FIGURE_NAMES: dict[str, str] = {
    "received_power": "received power (dBm) per slot: median over the episodes still running whose "
                      "beacon was received at that slot (a gap where none was); each curve ends when "
                      "the policy's last episode ended",
    "distance": "horizontal distance to the person per slot (log axis, the found radius dotted): median "
                "over the episodes still running; o/x where the last one ended found/not found",
    "trajectories": "episode 0's flight paths over the shaded height map: start (^), end (o found, "
                    "x not found), the person (star) and the found radius to scale",
}
"""The figures ``write_figures`` draws, by file-name part, with what each shows."""


def policy_colour(name: str) -> str:
    """The colour of policy ``name`` in every figure."""
    if name in POLICY_COLOURS:
        return POLICY_COLOURS[name]
    return FALLBACK_COLOURS[zlib.crc32(name.encode()) % len(FALLBACK_COLOURS)]


def per_slot_median(series: Sequence[np.ndarray]) -> np.ndarray:
    """Median at each slot over the series that have a finite value there (a series that has
    ended, or holds NaN, adds nothing); NaN where none has; as long as the longest series."""
    if not series:
        return np.zeros(0)
    length = max(len(s) for s in series)
    arr = np.full((len(series), length), np.nan)
    for i, s in enumerate(series):
        s = np.asarray(s, dtype=float)
        arr[i, : len(s)] = s
    with warnings.catch_warnings():  # a slot with no value anywhere is a gap, not a warning
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.nanmedian(arr, axis=0)


def received_power_series(episodes: Sequence) -> np.ndarray:
    """Per slot, the median received power (dBm) over the episodes still running and whose
    beacon was received at that slot; NaN where none was; ends with the longest episode."""
    return per_slot_median([e.prx_dbm for e in episodes])


def distance_series(episodes: Sequence) -> np.ndarray:
    """Per slot, the median horizontal distance (m) over the episodes still running; ends with
    the longest episode."""
    return per_slot_median([e.distance_m for e in episodes])


def run_title(task: Task, episodes: int, seed: int | None = None, dynamics: str = "ideal") -> str:
    """``canyon, 20 episodes, seed 0, beacon loss 50%, multicopter dynamics``."""
    parts = [str(task.scenario.name), f"{episodes} episode{'s' if episodes != 1 else ''}"]
    if seed is not None:
        parts.append(f"seed {seed}")
    if task.loss_probability > 0:
        parts.append(f"beacon loss {task.loss_probability:.0%}")
    if dynamics != "ideal":
        parts.append(f"{dynamics} dynamics")
    return ", ".join(parts)


def figure_paths(out_dir: Path, scenario: str, loss: float | None = None, dynamics: str = "ideal") -> list[Path]:
    """Where :func:`write_figures` writes, in :data:`FIGURE_NAMES` order."""
    stem = str(scenario)
    if loss is not None:
        stem += f"_loss{loss * 100:g}"
    if dynamics != "ideal":
        stem += f"_{dynamics}"
    return [Path(out_dir) / f"{stem}_{n}.png" for n in FIGURE_NAMES]


def _count_label(n: int, which: str) -> str:
    """``(1 episode)`` or ``median of N episodes (WHICH)``: never a median of one."""
    return "(1 episode)" if n == 1 else f"median of {n} episodes ({which})"


def _land_cmap():
    import matplotlib
    from matplotlib.colors import LinearSegmentedColormap

    base = matplotlib.colormaps["gist_earth"]
    # gist_earth below ~0.4 is black, blue and teal (water): keep its greens, tans and light browns
    return LinearSegmentedColormap.from_list("land", base(np.linspace(0.42, 0.92, 256)))


def write_figures(out_dir: Path, task: Task, runs: dict[str, PolicyRun], *, seed: int | None = None,
                  loss: float | None = None, dynamics: str = "ideal") -> list[Path]:
    """Draw the three figures of ``runs`` (flown on ``task``'s scenario) into ``out_dir``;
    ``seed``, ``loss`` (as set on the command line, None: the scenario's) and ``dynamics`` name
    the run in the titles and the file names (see :func:`figure_paths`)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LightSource, Normalize
    from matplotlib.lines import Line2D
    from matplotlib.patches import Circle
    from matplotlib.ticker import MaxNLocator
    from mpl_toolkits.axes_grid1 import make_axes_locatable

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    counts = sorted({len(r.episodes) for r in runs.values()})
    n_ep = counts[-1] if counts else 0
    title = run_title(task, n_ep, seed, dynamics)

    def count(which: str) -> str:
        # (runs of different lengths are not one evaluation's: no single count to name)
        return _count_label(n_ep, which) if len(counts) <= 1 else f"median over episodes ({which})"

    paths = figure_paths(out_dir, task.scenario.name, loss, dynamics)

    def found_text(run: PolicyRun) -> str:
        return f"{sum(e.found for e in run.episodes)}/{len(run.episodes)} found"

    # received power
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    for pol, run in runs.items():
        y = received_power_series(run.episodes)
        ax.plot(np.arange(len(y)), y, "-", marker=".", ms=2.5, lw=1.1, color=policy_colour(pol),
                zorder=3 - len(y) / 1e5,  # (a shorter curve on top of a longer one)
                label=f"{pol} ({found_text(run)}, last ended at slot {len(y) - 1})")
    ax.set(xlabel="slot", ylabel=f"received power (dBm)\n{count('running, beacon received')}",
           title=f"{title}\nreceived power; gaps: " + ("the beacon was lost" if n_ep == 1 else
                                                      "no running episode heard the beacon"))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.savefig(paths[0], dpi=110, bbox_inches="tight")
    plt.close(fig)

    # horizontal distance
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    for pol, run in runs.items():
        y = distance_series(run.episodes)
        c = policy_colour(pol)
        ax.plot(np.arange(len(y)), y, "-", lw=1.2, color=c, zorder=3 - len(y) / 1e5,
                label=f"{pol} ({found_text(run)})")
        last = max(run.episodes, key=lambda e: len(e.distance_m))
        ax.plot(len(y) - 1, y[-1], "o" if last.found else "x", color=c, ms=7, mfc="none" if last.found else c)
    ax.axhline(task.found_radius_m, color="k", lw=0.8, ls=":", label=f"found radius {task.found_radius_m:g} m")
    ax.set(xlabel="slot", ylabel=f"horizontal distance to the person (m)\n{count('still running')}",
           title=f"{title}\ndistance; o / x: the last episode ended found / not found")
    ax.set_yscale("log")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.savefig(paths[1], dpi=110, bbox_inches="tight")
    plt.close(fig)

    # trajectories of episode 0 on the shaded height map
    terrain = task.channel.terrain
    e0, e1, n0, n1 = terrain.extent_m
    h = np.asarray(terrain.heights_m, dtype=float)
    lo, hi = float(h.min()), float(h.max())
    hi = max(hi, lo + 50.0)  # (a plain's few metres of relief are not drawn as hills and snow)
    cmap, norm = _land_cmap(), Normalize(lo, hi)
    rgb = LightSource(azdeg=315, altdeg=45).shade(h, cmap=cmap, norm=norm, blend_mode="soft", vert_exag=2.0,
                                                  dx=terrain.cell_m, dy=terrain.cell_m)
    person = np.asarray(task.person_en_m, dtype=float)

    def draw_map(ax, zoom: bool) -> list:
        ax.imshow(rgb, origin="lower", extent=(e0, e1, n0, n1), interpolation="bilinear")
        pts = [person - task.found_radius_m, person + task.found_radius_m]
        for pol, run in runs.items():
            ep = run.episodes[0]
            p = np.asarray(ep.pos_en_m, dtype=float)
            c = policy_colour(pol)
            what = f"found in {ep.slots} slots" if ep.found else f"not found in {len(p) - 1} slots"
            ax.plot(p[:, 0], p[:, 1], "-", color=c, lw=1.3, label=f"{pol}: {what}")
            ax.plot(*p[0], "^", color=c, ms=9, mec="white", mew=0.8)
            if ep.found:
                ax.plot(*p[-1], "o", color=c, ms=7 if zoom else 8, mec="white", mew=0.8)
            else:
                ax.plot(*p[-1], "x", color=c, ms=10, mew=2.5)
            pts.extend(p.tolist())
        ax.add_patch(Circle(tuple(person), task.found_radius_m, fill=False, color="k", lw=1.2, ls="--", zorder=4))
        ax.plot(*person, "*", color="gold", mec="k", ms=9 if zoom else 14, ls="none", zorder=5)
        ax.set_aspect("equal")
        return pts

    fig, ax = plt.subplots(figsize=(7, 7))
    pts = np.array(draw_map(ax, zoom=False))
    pad = 300.0
    xlim = (pts[:, 0].min() - pad, pts[:, 0].max() + pad)
    ylim = (pts[:, 1].min() - pad, pts[:, 1].max() + pad)
    ax.set(xlim=xlim, ylim=ylim, xlabel="east (m)", ylabel="north (m)")
    ax.set_title(f"{title}\ntrajectories of episode 0 of seed {seed if seed is not None else '?'}", fontsize=10)
    # an inset around the person, where the found radius is to scale and visible, in the
    # corner the paths cross least
    half = 5.0 * task.found_radius_m
    span = np.array([xlim[1] - xlim[0], ylim[1] - ylim[0]])
    rel = (pts - np.array([xlim[0], ylim[0]])) / span
    prel = (person - np.array([xlim[0], ylim[0]])) / span
    ends = np.array([np.asarray(r.episodes[0].pos_en_m, dtype=float)[i] for r in runs.values() for i in (0, -1)])
    ends = (ends - np.array([xlim[0], ylim[0]])) / span

    def crowding(corner: tuple[float, float]) -> float:
        lo_ = np.array(corner) - 0.02
        inside = np.all((rel >= lo_) & (rel <= lo_ + 0.4), axis=1)
        marks = np.vstack([prel, ends])
        covered = np.all((marks >= lo_) & (marks <= lo_ + 0.4), axis=1)
        return float(inside.sum()) + 1e6 * float(covered.sum())

    corner = min([(0.62, 0.62), (0.02, 0.62), (0.62, 0.02), (0.02, 0.02)], key=crowding)
    ins = ax.inset_axes([corner[0], corner[1], 0.36, 0.36])
    draw_map(ins, zoom=True)
    ins.set(xlim=(person[0] - half, person[0] + half), ylim=(person[1] - half, person[1] + half))
    ins.tick_params(labelsize=6, length=2)
    ins.xaxis.set_major_locator(MaxNLocator(3))
    ins.yaxis.set_major_locator(MaxNLocator(3))
    ins.text(0.03, 0.97, f"around the person, {2 * half:g} m across", transform=ins.transAxes, fontsize=6.5,
             va="top", bbox=dict(facecolor="white", alpha=0.75, lw=0, pad=1.5))
    ax.indicate_inset_zoom(ins, edgecolor="k", alpha=0.6)
    keys = [Line2D([], [], ls="none", marker="^", color="0.3", mec="white", label="start"),
            Line2D([], [], ls="none", marker="o", color="0.3", mec="white", label="end, found"),
            Line2D([], [], ls="none", marker="x", color="0.3", mew=2, label="end, not found"),
            Line2D([], [], ls="none", marker="*", color="gold", mec="k", ms=12, label="person"),
            Line2D([], [], ls="--", color="k", lw=1.0, label=f"found radius {task.found_radius_m:g} m (to scale)")]
    handles, _ = ax.get_legend_handles_labels()
    ax.legend(handles=handles + keys, fontsize=8, loc="upper center", bbox_to_anchor=(0.5, 0.0), ncol=2,
              borderaxespad=4.0, framealpha=0.9)  # (a pad in font sizes: below the x label at any aspect)
    cax = make_axes_locatable(ax).append_axes("right", size="4%", pad=0.08)
    fig.colorbar(plt.cm.ScalarMappable(norm=norm, cmap=cmap), cax=cax, label="ground height (m)")
    fig.savefig(paths[2], dpi=110, bbox_inches="tight")
    plt.close(fig)
    return paths
