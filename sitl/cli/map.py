"""``python -m sitl map``: a picture of a scenario's radio geometry."""

from __future__ import annotations

import logging
import sys
from pathlib import Path

log = logging.getLogger(__name__)


def add_parser(sub) -> None:
    p = sub.add_parser(
        "map",
        help="render a scenario: terrain, LoS region and mean received power at flight altitude",
        description="Write a PNG of a scenario: hill-shaded terrain, the region with line of sight to the "
        "person at flight altitude, the mean received power there, the person and the search start.",
    )
    p.add_argument("scenario", help="built-in name (see `python -m sitl scenarios`) or a TOML file")
    p.add_argument("--out", required=True,
                   help="output image path; its extension picks the format (png, pdf, svg, ...), none: .png added")
    p.add_argument("--seed", type=int, default=None, help="override the scenario's seed")
    p.set_defaults(func=run)


def out_path(out: str) -> Path:
    """The file ``--out`` names: ``.png`` added when it has no extension; ValueError for a format matplotlib lacks."""
    from matplotlib.backend_bases import FigureCanvasBase

    path = Path(out)
    if not path.suffix:
        path = path.with_name(path.name + ".png")
    formats = FigureCanvasBase.get_supported_filetypes()
    if path.suffix[1:].lower() not in formats:
        raise ValueError(f"unknown image format {path.suffix!r} (known: {', '.join(sorted(formats))})")
    return path


def run(args) -> int:
    from sitl.world.render import render_scenario_map
    from sitl.world.scenario import ScenarioError, load_scenario

    try:
        out = out_path(args.out)
    except ValueError as exc:
        print(f"error: --out {args.out}: {exc}", file=sys.stderr)
        return 2
    try:
        sc = load_scenario(args.scenario)
    except ScenarioError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if args.seed is not None:
        try:
            sc = sc.with_seed(args.seed)
        except ScenarioError as exc:
            print(f"error: --seed: {exc}", file=sys.stderr)
            return 2
    try:
        written = render_scenario_map(sc, out)
    except OSError as exc:
        print(f"error: cannot write {out}: {exc}", file=sys.stderr)
        return 1
    except ValueError as exc:  # the format was refused after all
        print(f"error: --out {args.out}: {exc}", file=sys.stderr)
        return 2
    print(written)
    return 0
