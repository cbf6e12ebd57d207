#!/usr/bin/env bash
# Install the Debian packages the firmware build and simavr need, only when missing.
# Idempotent: a second run checks dpkg and returns in well under a second.
set -euo pipefail
missing=()
for pkg in "$@"; do
  dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" || missing+=("$pkg")
done
if ((${#missing[@]} == 0)); then
  exit 0
fi
echo "==> installing Debian packages: ${missing[*]}"
if [[ $(id -u) -eq 0 ]]; then
  SUDO=()
elif command -v sudo >/dev/null; then
  SUDO=(sudo)
else
  echo "error: need root or sudo to install: ${missing[*]}" >&2
  echo "       install them yourself (apt-get install ${missing[*]}) and run make again" >&2
  exit 1
fi
export DEBIAN_FRONTEND=noninteractive
# Another apt (unattended-upgrades on a freshly booted machine, a second make) may hold the
# package locks: wait for it, up to about five minutes, rather than fail the whole setup.
apt_wait() {
  local log tries=0 rc=0
  log=$(mktemp)
  until "${SUDO[@]}" apt-get -o DPkg::Lock::Timeout=60 "$@" 2>"$log"; do
    if ! grep -qi "lock" "$log" || ((++tries >= 10)); then
      rc=1
      break
    fi
    echo "==> apt is busy (another package manager holds its lock); waiting 30 s, try $tries of 9" >&2
    sleep 30
  done
  cat "$log" >&2
  rm -f "$log"
  return $rc
}
apt_wait update -qq
apt_wait install -y -qq --no-install-recommends "${missing[@]}"
echo "==> Debian packages ready"
