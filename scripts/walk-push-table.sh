#!/usr/bin/env bash
# Prints the walking push table (markdown): walking 4 cm forward (T_ss = T_ds = 0.4 s), the largest
# impulse on the torso survived at four phases of step 6 (0.05, 0.2 and 0.35 s into its single
# support, and 0.1 s into the double support after it), per direction, bisected to 0.1 N·s in
# [0, 2.5] N·s. Extra arguments go to `capwalk run` (e.g. `--step-adjustment off`). Needs a built
# capwalk (CAPWALK, default target/release/capwalk or, failing that, target/debug/capwalk).
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/capwalk-bin.sh
. scripts/push-bisect.sh
survives() { # x y phase extra...
  local x=$1 y=$2 phase=$3; shift 3
  local f="$tmp/push-$x-$y-$phase.toml"
  push_scenario "$f" 4 12 25 6 "$phase" "$x" "$y"
  "$bin" run --input script --scenario "$f" --fast --no-save "$@" > /dev/null 2>&1
}
echo "| direction | early SS (0.05 s) | mid SS (0.2 s) | late SS (0.35 s) | DS (0.1 s) |"
echo "|---|---|---|---|---|"
for d in "0 1 +y (left)" "0 -1 −y (right)" "1 0 +x (forwards)" "-1 0 −x (backwards)"; do
  read -r dx dy label <<< "$d"
  row="| $label"
  for phase in 0.05 0.2 0.35 0.5; do
    row="$row | $(largest 25 "$dx" "$dy" survives "$phase" "$@")"
  done
  echo "$row |"
done
