#!/usr/bin/env bash
# Installs the system packages the build needs (Debian/Ubuntu): libudev-dev and pkg-config for
# gilrs (gamepads); with `test`, also Chromium and its WebDriver, in which a test loads the web
# viewer. Does nothing when they are already there.
set -euo pipefail
packages=(libudev-dev pkg-config)
if [[ "${1:-}" == "test" ]]; then packages+=(chromium chromium-driver); fi
missing=()
for pkg in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" || missing+=("$pkg")
done
if ((${#missing[@]})); then
  echo "capwalk: installing system packages: ${missing[*]}" >&2
  sudo=""
  if [[ $(id -u) -ne 0 ]]; then sudo="sudo"; fi
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq "${missing[@]}" >/dev/null
fi
