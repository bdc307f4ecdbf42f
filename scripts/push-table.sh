#!/usr/bin/env bash
# Prints the push table of docs/simulator.md (markdown): the largest impulse on the torso the robot survives
# while stepping in place, 0.1 s into step 4's single support (right foot supporting), per
# direction, with the CP controller and with `--stabilizer none`; bisected to 0.1 N·s in
# [0, 4] N·s. Extra arguments go to `capwalk run` (e.g. `--sim-model ideal`). Needs a built
# capwalk (CAPWALK, default target/release/capwalk or, failing that, target/debug/capwalk).
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/capwalk-bin.sh
. scripts/push-bisect.sh
survives() { # x y stabilizer extra...
  local x=$1 y=$2 stab=$3; shift 3
  local f="$tmp/push-$x-$y-$stab.toml"
  push_scenario "$f" 0 8 20 4 0.1 "$x" "$y"
  "$bin" run --input script --scenario "$f" --fast --no-save --stabilizer "$stab" "$@" > /dev/null 2>&1
}
echo "| direction | CP control | \`--stabilizer none\` |"
echo "|---|---|---|"
for d in "0 1 sideways towards the swing foot (+y)" "0 -1 sideways over the support foot (−y)" \
         "1 0 forwards (+x)" "-1 0 backwards (−x)"; do
  read -r dx dy label <<< "$d"
  echo "| $label | $(largest 40 "$dx" "$dy" survives cp "$@") | $(largest 40 "$dx" "$dy" survives none "$@") |"
done
