"""``python -m sitl.wire.bench``: frame decoder throughput (frames/s), as benchmark rows."""

from __future__ import annotations

import time

from sitl.wire import codec
from sitl.wire.codec import FrameDecoder, Report


def bench_rows(min_time_s: float = 1.0) -> list[dict]:
    rep = Report(node_id=7, seq=1, missed_beacon=False, gps_fix_valid=True, rssi_dbm=-97, snr_q=-13,
                 lat_e7=315883330, lon_e7=500269440, alt_mm=300000, gps_time_ms=43_200_000, mac=bytes(4))
    frame = codec.encode_report(rep)
    blob = frame * 2000
    n = 0
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < min_time_s:
        dec = FrameDecoder()
        for i in range(0, len(blob), 512):
            n += len(dec.feed(blob[i : i + 512]))
    rate = n / (time.perf_counter() - t0)
    return [{"section": "wire", "what": "frame decoder frames/s (512-byte chunks)", "value": rate,
             "unit": "frames/s", "target": 50_000, "note": f"{len(frame)}-byte REPORT frames"}]


if __name__ == "__main__":
    for r in bench_rows():
        print(f"{r['what']}: {r['value']:,.0f} {r['unit']} (target {r['target']:,})")
