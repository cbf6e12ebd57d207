"""Record the gateway byte stream with simulated timestamps (JSON lines) and replay it to a pty.

File format, one JSON object per line:
``{"kind": "header", "format": "lorasar-serial", "version": 1, ...meta}`` first, then one
``{"kind": "bytes", "t_s": <sim time>, "hex": "<data>"}`` per chunk, optionally with a
``"truth"`` object (what the channel did that slot) that replay ignores.
"""

from __future__ import annotations

import json
import logging
import os
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

log = logging.getLogger(__name__)

FORMAT = "lorasar-serial"
FORMAT_VERSION = 1


class RecordError(ValueError):
    """A stream record is unreadable; the message names the file and line."""


@dataclass(frozen=True)
class RecordedChunk:
    t_s: float
    data: bytes
    truth: dict | None = None


class StreamRecorder:
    """Append-only writer; each chunk is flushed so a killed run still leaves a usable file."""

    def __init__(self, path: str | os.PathLike, **meta: Any) -> None:
        self.path = Path(path)
        self._fh: IO[str] | None = self.path.open("w", encoding="utf-8")
        self.chunks = 0
        self._write({"kind": "header", "format": FORMAT, "version": FORMAT_VERSION, **meta})

    def _write(self, obj: dict) -> None:
        if self._fh is None:
            raise RecordError(f"{self.path}: recorder is closed")
        self._fh.write(json.dumps(obj, separators=(",", ":")) + "\n")
        self._fh.flush()

    def write(self, t_s: float, data: bytes, truth: dict | None = None) -> None:
        obj: dict[str, Any] = {"kind": "bytes", "t_s": round(float(t_s), 6), "hex": bytes(data).hex()}
        if truth is not None:
            obj["truth"] = truth
        self._write(obj)
        self.chunks += 1

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None

    def __enter__(self) -> StreamRecorder:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def read_header(path: str | os.PathLike) -> dict:
    with Path(path).open(encoding="utf-8") as fh:
        first = fh.readline()
    try:
        header = json.loads(first)
    except json.JSONDecodeError as exc:
        raise RecordError(f"{path}:1: not JSON: {exc.msg}") from exc
    if header.get("kind") != "header" or header.get("format") != FORMAT:
        raise RecordError(f"{path}:1: not a {FORMAT} record header")
    if header.get("version") != FORMAT_VERSION:
        raise RecordError(f"{path}:1: record version {header.get('version')}, this reader knows {FORMAT_VERSION}")
    return header


def iter_record(path: str | os.PathLike) -> Iterator[RecordedChunk]:
    """The chunks of a record, in file order; raises RecordError naming the bad line."""
    read_header(path)
    with Path(path).open(encoding="utf-8") as fh:
        for lineno, line in enumerate(fh, start=1):
            if lineno == 1 or not line.strip():
                continue
            try:
                obj = json.loads(line)
                if obj.get("kind") != "bytes":
                    continue
                yield RecordedChunk(float(obj["t_s"]), bytes.fromhex(obj["hex"]), obj.get("truth"))
            except (json.JSONDecodeError, KeyError, ValueError, TypeError) as exc:
                raise RecordError(f"{path}:{lineno}: bad record line: {exc}") from exc


def read_record(path: str | os.PathLike) -> list[RecordedChunk]:
    return list(iter_record(path))


def replay(
    chunks: Iterable[RecordedChunk],
    write: Callable[[bytes], object],
    speed: float = 1.0,
    clock: Callable[[], float] = time.monotonic,
    sleep: Callable[[float], None] = time.sleep,
    should_stop: Callable[[], bool] = lambda: False,
) -> int:
    """Write each chunk when its time comes (``speed`` x faster than recorded; ``inf`` = at once).

    ``write`` is e.g. ``PtyPort.write``. Returns the number of chunks written.
    """
    if not speed > 0:
        raise ValueError(f"replay speed must be > 0, got {speed}")
    t0_wall = clock()
    t0_sim: float | None = None
    n = 0
    for chunk in chunks:
        if should_stop():
            break
        if t0_sim is None:
            t0_sim = chunk.t_s
        due = t0_wall + (chunk.t_s - t0_sim) / speed
        delay = due - clock()
        if delay > 0:
            sleep(delay)
        write(chunk.data)
        n += 1
    log.info("replayed %d chunks", n)
    return n


def replay_file(path: str | os.PathLike, write: Callable[[bytes], object], speed: float = 1.0, **kw) -> int:
    return replay(iter_record(path), write, speed=speed, **kw)


def chunks_from_run_record(path: str | os.PathLike) -> list[RecordedChunk]:
    """The serial chunks inside a ``python -m sitl run --record`` file (its per-slot ``"lora"`` fields)."""
    chunks: list[RecordedChunk] = []
    with Path(path).open(encoding="utf-8") as fh:
        for lineno, line in enumerate(fh, start=1):
            if not line.strip():
                continue
            try:
                obj = json.loads(line)
                lora = obj.get("lora") if isinstance(obj, dict) else None
                if not lora:
                    continue
                for ev in lora.get("events", []):
                    chunks.append(RecordedChunk(float(ev["t_s"]), bytes.fromhex(ev["hex"]),
                                                {"slot": obj.get("slot"), "seq": lora.get("seq")}))
            except (json.JSONDecodeError, KeyError, ValueError, TypeError, AttributeError) as exc:
                raise RecordError(f"{path}:{lineno}: bad run-record line: {exc}") from exc
    chunks.sort(key=lambda c: c.t_s)
    return chunks
