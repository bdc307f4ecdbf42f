#!/usr/bin/env bash
# Prints the README's push table (markdown): the largest impulse on the torso the robot survives
# while stepping in place, 0.1 s into step 4's single support (right foot supporting), per
# direction, with the CP controller and with `--stabilizer none`; bisected to 0.1 N·s in
# [0, 4] N·s. Extra arguments go to `capwalk run` (e.g. `--sim-model ideal`). Needs a built
# capwalk (CAPWALK, default target/release/capwalk or, failing that, target/debug/capwalk).
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/capwalk-bin.sh
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
survives() { # x y stabilizer extra...
  local x=$1 y=$2 stab=$3; shift 3
  local f="$tmp/push-$x-$y-$stab.toml"
  cat > "$f" <<TOML
name = "push"
units = "paper"
first_swing = "right"
region = "paper"
initial = [0.4, 0.4, 0.4, 0.4, 0, 0, 7.4, 7.4, 0, 0]
stop_after_step = 8
max_duration = 20

[[push]]
step = 4
into_single_support = 0.1
impulse = [$x, $y]
TOML
  "$bin" run --input script --scenario "$f" --fast --no-save --stabilizer "$stab" "$@" > /dev/null 2>&1
}
largest() { # dx dy stabilizer extra...: the largest survived impulse along (dx, dy), N·s
  local dx=$1 dy=$2 stab=$3; shift 3
  local lo=0 hi=40 # tenths of N·s
  while [ $((hi - lo)) -gt 1 ]; do
    local mid=$(((lo + hi) / 2))
    local v; v=$(awk "BEGIN{printf \"%.1f\", $mid/10}")
    if survives "$(awk "BEGIN{print $dx*$v}")" "$(awk "BEGIN{print $dy*$v}")" "$stab" "$@"; then
      lo=$mid
    else
      hi=$mid
    fi
  done
  awk "BEGIN{printf \"%.1f N·s\", $lo/10}"
}
echo "| direction | CP control | \`--stabilizer none\` |"
echo "|---|---|---|"
for d in "0 1 sideways towards the swing foot (+y)" "0 -1 sideways over the support foot (−y)" \
         "1 0 forwards (+x)" "-1 0 backwards (−x)"; do
  read -r dx dy label <<< "$d"
  echo "| $label | $(largest "$dx" "$dy" cp "$@") | $(largest "$dx" "$dy" none "$@") |"
done
