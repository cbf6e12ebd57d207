#!/usr/bin/env bash
# `make demo`: the closed loop, as in the field, on the canyon scenario.
# Two processes: `python -m sitl run` (vehicle, terrain, radio, gateways on a pty) and
# `python -m companion` (pyserial reads the pty, the policy decides, MAVSDK flies).
set -euo pipefail
cd "$(dirname "$0")/.."
PY=.venv/bin/python
SPEED=${DEMO_SPEED:-8}
POLICY=${DEMO_POLICY:-bayes}
OUT=out/demo
mkdir -p "$OUT"
echo "==> the world: canyon scenario map -> $OUT/canyon-map.png"
$PY -m sitl map canyon --out "$OUT/canyon-map.png" >/dev/null
echo "==> closed-loop mission: policy $POLICY, speed x$SPEED (simulated seconds per wall second)"
$PY -m sitl mission canyon --policy "$POLICY" --speed "$SPEED" --report "$OUT/mission"
