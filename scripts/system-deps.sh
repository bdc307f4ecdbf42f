#!/usr/bin/env bash
# Installs the system packages the build needs (Debian/Ubuntu): libudev-dev and pkg-config for
# gilrs (gamepads). Does nothing when they are already there.
set -euo pipefail
missing=()
for pkg in libudev-dev pkg-config; do
  dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" || missing+=("$pkg")
done
if ((${#missing[@]})); then
  echo "capwalk: installing system packages: ${missing[*]}" >&2
  sudo=""
  if [[ $(id -u) -ne 0 ]]; then sudo="sudo"; fi
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq "${missing[@]}" >/dev/null
fi
