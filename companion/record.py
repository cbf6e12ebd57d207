"""The flight record: JSON lines per slot (flushed per line), a summary, KML, GPX and a PNG.

Layout of ``DIR``::

    flight.jsonl   line 1 {"type": "header", ...}; then {"type": "slot", ...} per slot and
                   {"type": "event", ...} / {"type": "telemetry", ...} lines, each flushed;
                   {"type": "end", ...} (the result) last
    summary.json   outcome, counters, estimate (written at the end)
    track.kml      trajectory for Google Earth;  track.gpx  the same as GPX 1.1
    flight.png     received power vs slot, and the trajectory on the local map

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
        text = json.dumps(jsonable(self._header), allow_nan=False)
        self._header_bytes = len(text) + reserve_bytes + 1
        self._write_raw(text.ljust(self._header_bytes - 1) + "\n")

    def header(self, **fields: Any) -> None:
        """The header's search fields: into line 1 when ``begin`` wrote it (rewritten in place,
        the same length), else a header line of its own (a record without ``begin``, or fields
        too long for the room reserved: readers take the last header line)."""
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
        """The UTC of the search start ``t0_s``, from the first slot as it is written: now, less
        the vehicle time since ``t0_s`` (its ``t_boot_s``, the vehicle clock when recorded; else
        its ``t_s``, its boundary's time from ``t0_s``); into the header line as ``t0_utc``."""
        now = datetime.now(UTC).timestamp()
        t0_s = (self._header or {}).get("t0_s")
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
            self.header(t0_utc=self.t0_utc)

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
        track = [(s.get("lat_deg"), s.get("lon_deg"), s.get("alt_m"), s.get("t_s")) for s in self.slots]
        track = [t for t in track if t[0] is not None and t[1] is not None
                 and math.isfinite(t[0]) and math.isfinite(t[1])]
        estimate = summary.get("estimate") or {}
        write_kml(self.folder / "track.kml", track, estimate)
        # the track's t_s counts from the search start: its UTC is the base (the process start,
        # start_utc, is earlier by the whole startup), start_utc only for a record without one
        write_gpx(self.folder / "track.gpx", track, self.t0_utc or summary.get("start_utc"))
        try:
            write_png(self.folder / "flight.png", self.slots, summary)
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


def write_kml(path: Path, track: list[tuple], estimate: dict[str, Any]) -> None:
    coords = " ".join(f"{lon:.7f},{lat:.7f},{(alt or 0.0):.1f}" for lat, lon, alt, _ in track)
    placemark = ""
    lat, lon = estimate.get("lat_deg"), estimate.get("lon_deg")
    if (isinstance(lat, int | float) and isinstance(lon, int | float)
            and math.isfinite(lat) and math.isfinite(lon)):  # (NaN with an unknown home: no point)
        r95 = estimate.get("radius95_m")
        radius = "no 95% radius (the policy gives no estimate)" if r95 is None else f"95% radius {r95:.0f} m"
        placemark = (
            "<Placemark><name>person estimate</name><description>"
            f"{radius}</description>"
            f"<Point><coordinates>{estimate['lon_deg']:.7f},{estimate['lat_deg']:.7f},0</coordinates></Point>"
            "</Placemark>"
        )
    path.write_text(
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        '<kml xmlns="http://www.opengis.net/kml/2.2"><Document><name>LoRa SAR flight</name>'
        '<Style id="track"><LineStyle><color>ff0000ff</color><width>3</width></LineStyle></Style>'
        "<Placemark><name>drone track</name><styleUrl>#track</styleUrl>"
        "<LineString><altitudeMode>relativeToGround</altitudeMode>"
        f"<coordinates>{coords}</coordinates></LineString></Placemark>{placemark}"
        "</Document></kml>\n"
    )


def write_gpx(path: Path, track: list[tuple], start_utc: str | None) -> None:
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
        pts.append(f'<trkpt lat="{lat:.7f}" lon="{lon:.7f}"><ele>{(alt or 0.0):.1f}</ele>{when}</trkpt>')
    path.write_text(
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        '<gpx version="1.1" creator="lorasar companion" xmlns="http://www.topografix.com/GPX/1/1">'
        f"<trk><name>{escape('LoRa SAR flight')}</name><trkseg>{''.join(pts)}</trkseg></trk></gpx>\n"
    )


def write_png(path: Path, slots: list[dict[str, Any]], summary: dict[str, Any]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.5))
    k = [s["slot"] for s in slots]
    prx = [s.get("prx_dbm") if s.get("prx_dbm") is not None else math.nan for s in slots]
    ax1.plot(k, prx, ".-", lw=0.8, ms=3)
    ax1.set_xlabel("slot")
    ax1.set_ylabel("received power P_rx (dBm)")
    ax1.set_title("received power per slot (gaps: beacon lost)")
    ax1.grid(alpha=0.3)
    east = [s["pos_enu_m"][0] for s in slots if s.get("pos_enu_m")]
    north = [s["pos_enu_m"][1] for s in slots if s.get("pos_enu_m")]
    ax2.plot(east, north, "-", lw=1.2, label="drone")
    if east:
        ax2.plot(east[0], north[0], "go", label="search start")
    est = summary.get("estimate") or {}
    if est.get("east_m") is not None:
        ax2.plot(est["east_m"], est["north_m"], "r*", ms=12, label="estimate")
        ax2.add_patch(plt.Circle((est["east_m"], est["north_m"]), est.get("radius95_m") or 0.0,
                                 fill=False, color="r", ls="--"))
    fence = summary.get("fence") or {}
    if fence.get("radius_m"):
        c = fence.get("center_en_m", (0.0, 0.0))
        ax2.add_patch(plt.Circle(tuple(c), fence["radius_m"], fill=False, color="k", ls=":"))
    ax2.set_aspect("equal", adjustable="datalim")
    ax2.set_xlabel("east (m)")
    ax2.set_ylabel("north (m)")
    ax2.set_title("trajectory")
    ax2.legend(loc="best", fontsize=8)
    ax2.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
