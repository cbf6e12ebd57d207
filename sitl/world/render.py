"""Pictures of the world (matplotlib, headless). Kept apart from the physics modules."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def hillshade(heights_m: np.ndarray, cell_m: float, azimuth_deg: float = 315.0, altitude_deg: float = 45.0):
    gy, gx = np.gradient(heights_m, cell_m)
    slope = np.pi / 2.0 - np.arctan(np.hypot(gx, gy))
    aspect = np.arctan2(-gx, gy)
    az = np.radians(azimuth_deg)
    alt = np.radians(altitude_deg)
    shade = np.sin(alt) * np.sin(slope) + np.cos(alt) * np.cos(slope) * np.cos(az - aspect)
    return np.clip(shade, 0.0, 1.0)


def draw_scenario(ax, sc, channel=None, power=True, legend=True):
    """Terrain shading, LoS contour, mean power and the key points on ``ax``; returns the image."""
    terrain = sc.build_terrain()
    ch = channel or sc.build_channel()
    e0, e1, n0, n1 = terrain.extent_m
    ax.imshow(hillshade(terrain.heights_m, terrain.cell_m), cmap="gray", origin="lower",
              extent=(e0, e1, n0, n1), vmin=0, vmax=1)
    me0, mn0 = ch.map_origin_en_m
    ny, nx = ch.mean_map_dbm.shape
    mext = (me0, me0 + (nx - 1) * ch.map_cell_m, mn0, mn0 + (ny - 1) * ch.map_cell_m)
    im = None
    if power:
        im = ax.imshow(ch.mean_map_dbm, cmap="viridis", origin="lower", extent=mext, alpha=0.55)
    if ch.los_map.any() and not ch.los_map.all():
        ax.contour(ch.los_map.astype(float), levels=[0.5], colors="orange", linewidths=1.0,
                   origin="lower", extent=mext)
    ax.plot(*sc.person_en_m, marker="*", color="red", ms=14, mec="white", ls="none", label="person")
    ax.plot(*sc.start_en_m, marker="^", color="cyan", ms=10, mec="black", ls="none", label="start")
    theta = np.linspace(0, 2 * np.pi, 200)
    ax.plot(sc.area_radius_m * np.cos(theta), sc.area_radius_m * np.sin(theta), "w--", lw=0.8,
            label="search area")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_aspect("equal")
    if legend:
        ax.legend(loc="upper right", fontsize=7, framealpha=0.7)
    return im


def render_scenario_map(sc, out_path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ch = sc.build_channel()
    fig, axes = plt.subplots(1, 2, figsize=(13, 6), gridspec_kw={"width_ratios": [1.0, 1.0]})
    ax = axes[0]
    im = draw_scenario(ax, sc, ch)
    fig.colorbar(im, ax=ax, label=f"mean received power at {sc.altitude_m:.0f} m (dBm)", shrink=0.8)
    ax.set_title(f"{sc.name}: terrain, LoS region (orange), mean power")
    # zoom on the person: the geometry that makes the problem hard
    ax2 = axes[1]
    draw_scenario(ax2, sc, ch, legend=False)
    zoom = max(600.0, 0.35 * sc.person_distance_m)
    pe, pn = sc.person_en_m
    ax2.set_xlim(pe - zoom, pe + zoom)
    ax2.set_ylim(pn - zoom, pn + zoom)
    ax2.set_title(f"around the person (+/- {zoom:.0f} m); LoS {100 * ch.los_map.mean():.1f}% of the map")
    fig.suptitle(f"{sc.description}", fontsize=9)
    fig.tight_layout()
    out = Path(out_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
