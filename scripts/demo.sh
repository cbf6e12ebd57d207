#!/usr/bin/env bash
# `make demo`: the closed loop, as in the field, on the canyon scenario.
# Each mission is two processes: `python -m sitl run` (vehicle, terrain, radio, gateways on a
# pty) and `python -m companion` (pyserial reads the pty, the policy decides, MAVSDK flies).
#   1. the oracle (it is handed the truth: the physical limit) shows the whole chain working;
#   2. bayes, our best policy that sees only what a real drone sees, flies the same search.
# Every number printed is measured from the flight; nothing is assumed.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=.venv/bin/python
SPEED=${DEMO_SPEED:-8}
POLICY=${DEMO_POLICY:-bayes}
OUT=out/demo
mkdir -p "$OUT"
echo "==> the world: canyon scenario map -> $OUT/canyon-map.png"
$PY -m sitl map canyon --out "$OUT/canyon-map.png" >/dev/null

summary() {  # the mission command's last line is its JSON result
  $PY scripts/mission_summary.py "$1"
}

run_mission() {
  local policy=$1
  echo "==> closed-loop mission: policy $policy, speed x$SPEED (simulated seconds per wall second)"
  local line rc=0
  line=$($PY -m sitl mission scripts/demo/canyon.toml --policy "$policy" --speed "$SPEED" \
           --report "$OUT/$policy" | tail -n 1) || rc=$?
  if [[ $rc -ge 2 || -z $line ]]; then
    echo "error: the $policy mission could not be flown (exit $rc); see $OUT/$policy" >&2
    exit 1
  fi
  summary "$line"
}

run_mission oracle
run_mission "$POLICY"
echo "==> flight records, KML/GPX and figures under $OUT/"
