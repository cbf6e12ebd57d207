"""The flight record: JSON lines per slot (flushed per line), a summary, KML, GPX and a PNG.

Layout of ``DIR``::

    flight.jsonl   line 1 {"type": "header", ...}; then {"type": "slot", ...} per slot and
                   {"type": "event", ...} / {"type": "telemetry", ...} lines, each flushed;
                   {"type": "end", ...} (the result) last
    summary.json   outcome, counters, estimate (or, with no find, the unconfirmed best guess)
    track.kml      trajectory for Google Earth, the estimate and its 95 % circle on the ground
    track.gpx      the trajectory and the estimate as a waypoint, GPX 1.1 (altitudes above sea level)
    flight.png     received power vs slot, and the trajectory on the local map (the geofence, the
                   estimate, its 95 % circle and a zoom around it); the title says the outcome

NaN is written as null so that every line is strict JSON.

The header is written before the mission's startup (``begin``: config, policy, seed), so that a
mission that fails before its search (a refused arm, a policy that cannot reset) still leaves a
record that says what was flown and why it ended. What only the search's start knows (the
search context, ``t0_s``, home) is added to that same first line when the search begins
(``header``): ``begin`` reserves room for it, blanks after the JSON, and the line is rewritten in
place, so that no other line moves (a reader following the file by offset is not disturbed).
"""

from __future__ import annotations

import json
import logging
import math
import os
from datetime import UTC, datetime
from pathlib import Path
from typing import Any
from xml.sax.saxutils import escape

import numpy as np

log = logging.getLogger(__name__)

HEADER_RESERVE_BYTES = 4096
"""room ``FlightRecord.begin`` leaves in line 1 for the search's fields (the search context, the
clock and home numbers: about 0.5 kB in a canyon mission; the config, with its long strings, is
in the part written first)"""


def jsonable(value: Any) -> Any:
    """Make a value strict-JSON: NaN/inf -> None, tuples -> lists, numpy scalars -> Python."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    if hasattr(value, "item") and callable(value.item):
        try:
            return jsonable(value.item())
        except (TypeError, ValueError):
            pass
    if hasattr(value, "tolist"):
        return jsonable(value.tolist())
    if isinstance(value, str | int | bool) or value is None:
        return value
    return str(value)


class FlightRecord:
    """Writes the record as the mission goes; every line is flushed and fsync'ed before returning."""

    def __init__(self, folder: str | os.PathLike[str]) -> None:
        self.folder = Path(folder)
        self.path = self.folder / "flight.jsonl"
        # a flight record is evidence: an earlier flight's is never overwritten (an empty file, what
        # a mission that failed before its first line leaves, holds nothing to keep)
        if self.path.is_dir() or (self.path.exists() and self.path.stat().st_size > 0):
            raise FileExistsError(f"key 'record': {self.folder} already holds a flight record "
                                  f"({self.path}), which is not overwritten: choose a new folder "
                                  "(or put '{utc}' in its name)")
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OSError(f"cannot create the record folder {self.folder}: {exc}") from exc
        try:
            self._fh = self.path.open("w", encoding="utf-8")
        except OSError as exc:
            raise OSError(f"key 'record': cannot write the flight record {self.path}: {exc}") from exc
        self.slots: list[dict[str, Any]] = []
        self.closed = False
        self._header: dict[str, Any] | None = None
        """the header begun as line 1 with room reserved after it (``begin``), if any"""
        self._header_bytes = 0
        self.header_fields: dict[str, Any] = {}
        """every header field written so far (``begin`` and ``header``): what the picture knows of the flight"""
        self.t0_utc: str | None = None
        """the UTC at the search start ``t0_s`` (slot 0's boundary), set with the first slot: the GPX time base"""

    def _write(self, obj: dict[str, Any]) -> None:
        self._write_raw(json.dumps(jsonable(obj), allow_nan=False) + "\n")

    def _write_raw(self, line: str) -> None:
        if self.closed:
            return
        self._fh.write(line)
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def begin(self, reserve_bytes: int = HEADER_RESERVE_BYTES, **fields: Any) -> None:
        """Write line 1, the header, with ``fields`` and room for what ``header`` adds later.
        Call it before any other line."""
        self._header = {"type": "header", "created_utc": datetime.now(UTC).isoformat(), "search_started": False,
                        **fields}
        self.header_fields.update(self._header)
        text = json.dumps(jsonable(self._header), allow_nan=False)
        self._header_bytes = len(text) + reserve_bytes + 1
        self._write_raw(text.ljust(self._header_bytes - 1) + "\n")

    def header(self, **fields: Any) -> None:
        """The header's search fields: into line 1 when ``begin`` wrote it (rewritten in place,
        the same length), else a header line of its own (a record without ``begin``, or fields
        too long for the room reserved: readers take the last header line)."""
        self.header_fields.update(fields)
        if self._header is None or self.closed:
            self._write({"type": "header", "created_utc": datetime.now(UTC).isoformat(), **fields})
            return
        merged = {**self._header, "search_started": True, **fields}
        text = json.dumps(jsonable(merged), allow_nan=False)
        if len(text) + 1 > self._header_bytes:
            log.warning("flight record header: %d bytes do not fit the %d reserved; written as a later line",
                        len(text), self._header_bytes)
            self._header = None
            self._write(merged)
            return
        self._header = merged
        self._fh.flush()
        # the same byte count at offset 0 (json.dumps writes ASCII only): no other line moves
        os.pwrite(self._fh.fileno(), (text.ljust(self._header_bytes - 1) + "\n").encode("ascii"), 0)
        os.fsync(self._fh.fileno())

    def slot(self, entry: dict[str, Any]) -> None:
        if self.t0_utc is None:
            self._stamp_search_start(entry)
        self.slots.append(entry)
        self._write({"type": "slot", **entry})

    def _stamp_search_start(self, entry: dict[str, Any]) -> None:
        """The UTC of the search start ``t0_s``, from the first slot as it is written, into the
        header line as ``t0_utc`` (and ``t0_utc_source``): the autopilot's UNIX time at ``t0_s``
        where the slot carries it (``unix_minus_boot_s``: SYSTEM_TIME, GPS-set on PX4); else this
        computer's clock now, less the vehicle time since ``t0_s`` (its ``t_boot_s``, the vehicle
        clock when recorded; else its ``t_s``, its boundary's time from ``t0_s``)."""
        t0_s = (self._header or {}).get("t0_s")
        offset = entry.get("unix_minus_boot_s")
        if isinstance(t0_s, int | float) and isinstance(offset, int | float) and math.isfinite(offset + t0_s):
            self.t0_utc = datetime.fromtimestamp(float(offset) + float(t0_s), UTC).isoformat()
            if self._header is not None and not self.closed:
                self.header(t0_utc=self.t0_utc, t0_utc_source="autopilot (SYSTEM_TIME)")
            return
        now = datetime.now(UTC).timestamp()
        since = None
        t_boot = entry.get("t_boot_s")
        if isinstance(t0_s, int | float) and isinstance(t_boot, int | float) and math.isfinite(t_boot - t0_s):
            since = float(t_boot) - float(t0_s)
        elif isinstance(entry.get("t_s"), int | float) and math.isfinite(entry["t_s"]):
            since = float(entry["t_s"])
        if since is None or since < 0:
            since = 0.0
        self.t0_utc = datetime.fromtimestamp(now - since, UTC).isoformat()
        if self._header is not None and not self.closed:
            self.header(t0_utc=self.t0_utc, t0_utc_source="companion clock")

    def event(self, t_s: float | None, text: str, **fields: Any) -> None:
        self._write({"type": "event", "t_s": t_s, "text": text, **fields})

    def telemetry(self, **fields: Any) -> None:
        self._write({"type": "telemetry", **fields})

    def finish(self, summary: dict[str, Any]) -> None:
        """Write summary.json, KML, GPX and PNG; close the lines file. Safe to call twice."""
        if self.closed:
            return
        self._write({"type": "end", **summary})
        self._fh.close()
        self.closed = True
        (self.folder / "summary.json").write_text(json.dumps(jsonable(summary), indent=2, allow_nan=False))
        track = [(s.get("lat_deg"), s.get("lon_deg"), s.get("alt_amsl_m"), s.get("t_s")) for s in self.slots]
        track = [t for t in track if t[0] is not None and t[1] is not None
                 and math.isfinite(t[0]) and math.isfinite(t[1])]
        estimate = summary.get("estimate") or {}
        guess = summary.get("unconfirmed_estimate") or {}
        write_kml(self.folder / "track.kml", track, estimate, guess)
        # the track's t_s counts from the search start: its UTC is the base (the process start,
        # start_utc, is earlier by the whole startup), start_utc only for a record without one
        write_gpx(self.folder / "track.gpx", track, self.t0_utc or summary.get("start_utc"), estimate, guess)
        try:
            write_png(self.folder / "flight.png", self.slots, summary, self.header_fields)
        except Exception:  # noqa: BLE001 - a picture must never cost the record
            log.exception("flight.png could not be drawn; the rest of the record is complete")


def read_record(folder: str | os.PathLike[str]) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """Return (header, slot entries) of a record; a truncated last line is ignored."""
    path = Path(folder) / "flight.jsonl"
    if not path.exists():
        raise FileNotFoundError(f"{path}: no flight record here")
    header: dict[str, Any] = {}
    slots: list[dict[str, Any]] = []
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:  # a folder, no permission, not text
        raise ValueError(f"{path}: cannot read the flight record: {exc}") from exc
    for n, line in enumerate(text.splitlines(), 1):
        try:
            obj = json.loads(line)
        except json.JSONDecodeError:
            log.warning("%s:%d: truncated line ignored", path, n)
            continue
        if obj.get("type") == "header":
            header = obj
        elif obj.get("type") == "slot":
            slots.append(obj)
    return header, slots


def slot_values(slots: list[dict[str, Any]], key: str) -> list[float]:
    """The slots' ``key`` (a per-slot figure such as ``decision_ms``), where a slot has one."""
    return [s[key] for s in slots if s.get(key) is not None]


def _finite(v: Any) -> bool:
    return isinstance(v, int | float) and math.isfinite(v)


def _latlon(e: dict[str, Any]) -> tuple[float, float] | None:
    """An estimate's (lat, lon), None without a finite one (NaN with an unknown home: no point)."""
    lat, lon = e.get("lat_deg"), e.get("lon_deg")
    if (isinstance(lat, int | float) and isinstance(lon, int | float)
            and math.isfinite(lat) and math.isfinite(lon)):
        return float(lat), float(lon)
    return None


def _circle(lat: float, lon: float, radius_m: float, n: int = 72) -> str:
    """KML coordinates of a ring ``radius_m`` around (lat, lon) on the ground, in the tangent plane
    the companion's lat/lon come from (``sitl.world.geodesy``)."""
    from sitl.world.geodesy import enu_to_geodetic

    a = np.linspace(0.0, 2.0 * np.pi, n + 1)
    a[-1] = 0.0  # (the ring closes on its first vertex exactly)
    lats, lons, _ = enu_to_geodetic(np.stack([radius_m * np.sin(a), radius_m * np.cos(a), np.zeros_like(a)], 1),
                                    lat, lon)
    return " ".join(f"{lo:.7f},{la:.7f},0" for la, lo in zip(lats, lons, strict=True))


def _kml_point(name: str, e: dict[str, Any]) -> str:
    where = _latlon(e)
    if where is None:
        return ""
    lat, lon = where
    r95 = e.get("radius95_m")
    radius = "no 95% radius (the policy gives no estimate)" if r95 is None else f"95% radius {r95:.0f} m"
    ring = ""
    if isinstance(r95, int | float) and math.isfinite(r95) and r95 > 0:
        ring = (f"<Placemark><name>{escape(name)}: 95% radius {r95:.0f} m</name><styleUrl>#r95</styleUrl>"
                "<Polygon><altitudeMode>clampToGround</altitudeMode><outerBoundaryIs><LinearRing>"
                f"<coordinates>{_circle(lat, lon, float(r95))}</coordinates>"
                "</LinearRing></outerBoundaryIs></Polygon></Placemark>")
    return (f"<Placemark><name>{escape(name)}</name><description>{radius}</description>"
            f"<Point><coordinates>{lon:.7f},{lat:.7f},0</coordinates></Point></Placemark>{ring}")


def write_kml(path: Path, track: list[tuple], estimate: dict[str, Any],
              unconfirmed: dict[str, Any] | None = None) -> None:
    """The track, the person's estimate with its 95 % circle, or, after a search without a find,
    the policy's best guess named as one."""
    # the altitude above sea level (GLOBAL_POSITION_INT), absolute; where the autopilot gave none the
    # track is drawn on the ground rather than at a height above the wrong reference
    amsl = bool(track) and all(_finite(alt) for _, _, alt, _ in track)
    coords = " ".join(f"{lon:.7f},{lat:.7f},{(alt if amsl else 0.0):.1f}" for lat, lon, alt, _ in track)
    placemark = _kml_point("person estimate", estimate) or _kml_point(
        "best guess, NOT CONFIRMED (no find)", unconfirmed or {})
    path.write_text(
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        '<kml xmlns="http://www.opengis.net/kml/2.2"><Document><name>LoRa SAR flight</name>'
        '<Style id="track"><LineStyle><color>ff0000ff</color><width>3</width></LineStyle></Style>'
        '<Style id="r95"><LineStyle><color>ff00ffff</color><width>2</width></LineStyle>'
        '<PolyStyle><color>3300ffff</color></PolyStyle></Style>'
        "<Placemark><name>drone track</name><styleUrl>#track</styleUrl>"
        f"<LineString><altitudeMode>{'absolute' if amsl else 'clampToGround'}</altitudeMode>"
        f"<coordinates>{coords}</coordinates></LineString></Placemark>{placemark}"
        "</Document></kml>\n"
    )


def _gpx_wpt(name: str, e: dict[str, Any]) -> str:
    where = _latlon(e)
    if where is None:
        return ""
    r95 = e.get("radius95_m")
    desc = "no 95% radius" if r95 is None else f"95% radius {r95:.0f} m"
    return (f'<wpt lat="{where[0]:.7f}" lon="{where[1]:.7f}"><name>{escape(name)}</name>'
            f"<desc>{escape(desc)}</desc></wpt>")


def write_gpx(path: Path, track: list[tuple], start_utc: str | None, estimate: dict[str, Any] | None = None,
              unconfirmed: dict[str, Any] | None = None) -> None:
    """The track, and the person's estimate (or a search's unconfirmed best guess) as a waypoint,
    before the track as GPX 1.1 orders them."""
    t0 = None
    if start_utc:
        try:
            t0 = datetime.fromisoformat(start_utc)
        except ValueError:
            t0 = None
    pts = []
    for lat, lon, alt, t_s in track:
        when = ""
        if t0 is not None and t_s is not None:
            stamp = datetime.fromtimestamp(t0.timestamp() + float(t_s), UTC)
            when = f"<time>{stamp.strftime('%Y-%m-%dT%H:%M:%S.%fZ')}</time>"
        ele = f"<ele>{alt:.1f}</ele>" if _finite(alt) else ""  # (above sea level, or none)
        pts.append(f'<trkpt lat="{lat:.7f}" lon="{lon:.7f}">{ele}{when}</trkpt>')
    path.write_text(
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        '<gpx version="1.1" creator="lorasar companion" xmlns="http://www.topografix.com/GPX/1/1">'
        f"{_gpx_wpt('person estimate', estimate or {}) or _gpx_wpt('best guess NOT CONFIRMED', unconfirmed or {})}"
        f"<trk><name>{escape('LoRa SAR flight')}</name><trkseg>{''.join(pts)}</trkseg></trk></gpx>\n"
    )


def _finite(*values: Any) -> bool:
    return all(isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in values)


def _truth_en_m(header: dict[str, Any]) -> tuple[float, float] | None:
    """The person's true position when the record knows it (a simulation), else None."""
    for part in (header.get("context"), header.get("config")):
        if isinstance(part, dict) and part.get("simulation"):
            t = part.get("truth_en_m")
            if isinstance(t, list | tuple) and len(t) == 2 and _finite(*t):
                return float(t[0]), float(t[1])
    return None


def _latlon_text(est: dict[str, Any]) -> str | None:
    lat, lon = est.get("lat_deg"), est.get("lon_deg")
    if not _finite(lat, lon):
        return None
    return f"{abs(lat):.6f}\N{DEGREE SIGN}{'N' if lat >= 0 else 'S'} {abs(lon):.6f}\N{DEGREE SIGN}{'E' if lon >= 0 else 'W'}"


def outcome_text(slots: list[dict[str, Any]], summary: dict[str, Any]) -> str:
    """``found in N slots`` (N: the first slot whose look was accepted, counted from 1) or
    ``not found: <reason>`` from what the record has."""
    if summary.get("found"):
        first = next((s["slot"] for s in slots if s.get("found_accepted", s.get("found"))
                      and isinstance(s.get("slot"), int)), None)
        n = first + 1 if first is not None else summary.get("slots")
        return f"found in {n} slots" if n is not None else "found"
    reason = summary.get("reason") or summary.get("error") or "no reason recorded"
    flown = f" ({len(slots)} slots flown)" if slots else " (no slot flown)"
    return f"not found: {reason}{flown}"


def flight_figure(slots: list[dict[str, Any]], summary: dict[str, Any], header: dict[str, Any] | None = None):
    """The figure of ``flight.png``: P_rx per slot; the track over the geofence with the estimate, its
    95 % circle and a zoom on them (the person too when the record knows the truth: a simulation)."""
    import textwrap

    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle

    header = header or {}
    fig = Figure(figsize=(12.5, 5.8))
    FigureCanvasAgg(fig)
    ax1, ax2 = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.0, 1.05]})
    title = outcome_text(slots, summary)
    policy = summary.get("policy") or header.get("policy")
    fig.suptitle("\n".join(textwrap.wrap((f"{policy}: " if policy else "") + title, 110)), fontsize=11)
    k = [s["slot"] for s in slots]
    prx = [s.get("prx_dbm") if s.get("prx_dbm") is not None else math.nan for s in slots]
    ax1.plot(k, prx, ".-", lw=0.8, ms=3)
    ax1.set_xlabel("slot")
    ax1.set_ylabel("received power P_rx (dBm)")
    ax1.set_title("received power per slot (gaps: beacon lost)", fontsize=10)
    ax1.grid(alpha=0.3)
    pts = [s["pos_enu_m"][:2] for s in slots if s.get("pos_enu_m") and _finite(*s["pos_enu_m"][:2])]
    east = [p[0] for p in pts]
    north = [p[1] for p in pts]
    truth = _truth_en_m(header)
    est = summary.get("estimate") or {}
    has_est = _finite(est.get("east_m"), est.get("north_m"))
    r95 = est.get("radius95_m") if has_est and _finite(est.get("radius95_m")) else None
    ctx = header.get("context") if isinstance(header.get("context"), dict) else {}
    found_r = ctx.get("found_radius_m") if _finite(ctx.get("found_radius_m")) else None

    def draw_map(ax, main: bool) -> None:
        ax.plot(east, north, "-", lw=1.2, color="tab:blue", label="drone" if main else None)
        if east:
            if main:
                ax.plot(east[0], north[0], "go", label="search start")
            ax.plot(east[-1], north[-1], "o", color="tab:blue", mec="k", ms=6, gid="track-end",
                    label="track's end" if main else None)
        if truth is not None:
            ax.plot(*truth, marker="P", color="k", mec="w", ms=10 if main else 7, ls="none", gid="person",
                    label="person (simulation's truth)" if main else None)
            if found_r and not main:
                ax.add_patch(Circle(truth, float(found_r), fill=False, color="k", lw=1.0, ls="-",
                                    label=f"found radius {float(found_r):.0f} m"))
        if has_est:
            ax.plot(est["east_m"], est["north_m"], "r*", ms=12 if main else 8, gid="estimate",
                    label="estimate" if main else None)
            if r95 is not None:
                ax.add_patch(Circle((est["east_m"], est["north_m"]), float(r95), fill=False, color="r", ls="--",
                                    lw=1.3, gid="estimate-r95", label=f"95 % radius {float(r95):.0f} m" if main else None))

    draw_map(ax2, True)
    fence = summary.get("fence") or {}
    lim = None
    if _finite(fence.get("radius_m")) and fence["radius_m"] > 0:
        c = tuple(fence.get("center_en_m") or (0.0, 0.0))
        rad = float(fence["radius_m"])
        ax2.add_patch(Circle(c, rad, fill=False, color="k", ls=":", gid="geofence",
                             label=f"geofence (radius {rad / 1000:.1f} km)"))
        lim = (c[0] - 1.05 * rad, c[0] + 1.05 * rad, c[1] - 1.05 * rad, c[1] + 1.05 * rad)
    if lim is not None:
        ax2.set_xlim(lim[0], lim[1])
        ax2.set_ylim(lim[2], lim[3])
        ax2.set_aspect("equal", adjustable="box")
    else:
        ax2.set_aspect("equal", adjustable="datalim")
    ax2.set_xlabel("east (m)")
    ax2.set_ylabel("north (m)")
    ax2.grid(alpha=0.3)
    note = "no estimate (the policy gives none)"
    if has_est:
        where = _latlon_text(est) or f"({est['east_m']:.0f}, {est['north_m']:.0f}) m"
        note = f"estimate {where}, " + (f"r95 {float(r95):.0f} m" if r95 is not None else "no 95 % radius")
    ax2.set_title(f"trajectory\n{note}", fontsize=10)
    if has_est:  # the zoom: at the fence's scale the 95 % circle lies under the estimate's marker
        half = max(3.0 * float(r95 or 0.0), 200.0)
        ex, ny = float(est["east_m"]), float(est["north_m"])
        ins = ax2.inset_axes(_inset_corner(ax2, east, north, (ex, ny)), gid="zoom")
        draw_map(ins, False)
        ins.set_xlim(ex - half, ex + half)
        ins.set_ylim(ny - half, ny + half)
        ins.set_aspect("equal", adjustable="box")
        step = 10 ** math.floor(math.log10(half))  # a grid instead of tick labels, which would cover the map's
        ins.set_xticks([ex + i * step for i in range(-int(half // step), int(half // step) + 1)])
        ins.set_yticks([ny + i * step for i in range(-int(half // step), int(half // step) + 1)])
        ins.tick_params(labelleft=False, labelbottom=False, length=0)
        ins.grid(alpha=0.4)
        ins.text(0.5, 0.97, f"zoom \N{PLUS-MINUS SIGN}{half:.0f} m (grid {step:.0f} m)",
                 transform=ins.transAxes, ha="center", va="top", fontsize=7,
                 bbox={"facecolor": "white", "alpha": 0.8, "lw": 0})
        if truth is not None and found_r:
            ins.legend(loc="lower right", fontsize=7, framealpha=0.8)
        ax2.indicate_inset_zoom(ins, edgecolor="0.4")
    ax2.legend(loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=3, fontsize=8, framealpha=0.9)
    fig.tight_layout()
    return fig


def _inset_corner(ax, east: list[float], north: list[float], keep: tuple[float, float]) -> list[float]:
    """The inset's bounds (axes fraction) in the corner of ``ax`` that hides the fewest track points
    and not the point ``keep`` (the estimate)."""
    x0, x1 = ax.get_xlim()
    y0, y1 = ax.get_ylim()
    w = h = 0.42
    best, where = None, [0.56, 0.56, w, h]
    for cx, cy in ((0.56, 0.56), (0.02, 0.56), (0.56, 0.02), (0.02, 0.02)):
        def inside(e: float, n: float, cx: float = cx, cy: float = cy) -> bool:
            fx, fy = (e - x0) / ((x1 - x0) or 1.0), (n - y0) / ((y1 - y0) or 1.0)
            return cx <= fx <= cx + w and cy <= fy <= cy + h
        cost = sum(inside(e, n) for e, n in zip(east, north, strict=False)) + 10_000 * inside(*keep)
        if best is None or cost < best:
            best, where = cost, [cx, cy, w, h]
    return where


def write_png(path: Path, slots: list[dict[str, Any]], summary: dict[str, Any],
              header: dict[str, Any] | None = None) -> None:
    """``flight.png`` (see ``flight_figure``)."""
    fig = flight_figure(slots, summary, header)
    fig.savefig(path, dpi=110)
