"""Print one line a person reads from the JSON result line of `python -m sitl mission`."""

import json
import sys


def main() -> int:
    r = json.loads(sys.argv[1])
    found = "FOUND" if r.get("found") else "NOT FOUND"
    err = r.get("estimate_error_m")
    err_txt = "-" if err is None else f"{err:.0f} m"
    print(f"    {r.get('policy')}: {found}; slots {r.get('slots')} (oracle {r.get('oracle_slots')}); "
          f"estimate error {err_txt}; ended: {r.get('companion_reason')}; report {r.get('report')}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
