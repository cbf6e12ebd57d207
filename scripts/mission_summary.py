"""Print one line a person reads from the JSON result line of `python -m sitl mission`."""

import json
import sys


def main() -> int:
    r = json.loads(sys.argv[1])
    found = "FOUND" if r.get("found") else "NOT FOUND"
    err = r.get("estimate_error_m")
    err_txt = "-" if err is None else f"{err:.0f} m"
    r95 = r.get("estimate_radius95_m")
    hover = r.get("hover_distance_m")
    where = ""
    if not r.get("found") and hover is not None:
        where = f" (hovering {hover:.0f} m from the person, outside the found radius)"
    inside = ""
    if err is not None and r95 is not None:
        inside = f", 95 % radius {r95:.0f} m ({'the person inside it' if err <= r95 else 'the person OUTSIDE it'})"
    slots = r.get("slots") if r.get("found") else r.get("flown_slots")
    print(f"    {r.get('policy')}: {found}{where}; slots {slots} (oracle {r.get('oracle_slots')}); "
          f"estimate error {err_txt}{inside}; ended: {r.get('companion_reason')}; report {r.get('report')}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
