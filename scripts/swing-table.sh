#!/usr/bin/env bash
# Prints the swing-speed table of docs/stress.md (markdown): backward steps of F cm at single
# supports of T s, changed to in the middle of a slow step (assets/scenarios/fast-long-steps.toml's
# timeline), each cell "CP error max in mm, and whether it fell". Extra arguments go to
# `capwalk run` (e.g. `--config FILE` with `[feasibility] max_swing_speed = 0` for the gait
# unbounded). Needs a built capwalk (CAPWALK, default target/release/capwalk or, failing that,
# target/debug/capwalk).
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/capwalk-bin.sh
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
times="0.15 0.2 0.25 0.3"
echo "| backward step | $(for t in $times; do printf 'T_ss %s s | ' "$t"; done)"
echo "|---|$(for _ in $times; do printf -- '---|'; done)"
for f in 6 5 4 3; do
  row="| $f cm ($((2 * f)) cm of swing) |"
  for t in $times; do
    s="$tmp/swing-$f-$t.toml"
    sed "s/^c = \[0.15, 0.15, 0.4, 0.4, 6, 6,/c = [$t, $t, 0.4, 0.4, -$f, -$f,/" \
      assets/scenarios/fast-long-steps.toml > "$s"
    grep -q -- "-$f, -$f," "$s" || { echo "could not write $s" >&2; exit 1; }
    line=$("$bin" run --input script --scenario "$s" --fast --headless --no-save "$@" 2>&1 | grep -E 'ended: ' || true)
    max=$(sed -n 's/.*max \([0-9.]*\) mm;.*/\1/p' <<< "$line")
    case $line in *"ended: fell"*) cell="**fell** ($max)" ;; *) cell="$max" ;; esac
    row="$row $cell |"
  done
  echo "$row"
done
