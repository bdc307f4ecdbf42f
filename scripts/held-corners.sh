#!/usr/bin/env bash
# Holds each corner of the shipped [limits] and prints how it walks (docs/stress.md "Script-like
# drives"): forward steps ±9 cm, the legs' widths 6 or 10.4 cm each, turns 0 or 20° per step,
# single supports 0.15, 0.5 or 1.0 s (both legs), double supports 0.1 or 1.0 s: 96 commands, each
# given 0.1 s into step 2's single support from stepping in place and held to step 20. One line
# per corner (markdown table), then the totals. Extra arguments go to `capwalk run` (e.g.
# `--reference exact`); CONFIG=FILE runs it with another configuration. Needs a
# built capwalk (CAPWALK, default target/release/capwalk or, failing that, target/debug/capwalk)
# and python3.
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/capwalk-bin.sh
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
echo "| double support | forward | single support | widths (left / right) | turn | fell | CP RMS / max | ZMP in region | IK clamps |"
echo "|---|---|---|---|---|---|---|---|---|"
for ds in 0.1 1.0; do
  for f in 9 -9; do
    for t in 0.15 0.5 1.0; do
      for s in "6 6" "6 10.4" "10.4 6" "10.4 10.4"; do
        read -r sl sr <<< "$s"
        for th in 0 20; do
          file="$tmp/corner.toml"
          cat > "$file" <<EOT
name = "corner"
units = "paper"
first_swing = "left"
region = "paper"
initial = [0.4, 0.4, 0.2, 0.2, 0, 0, 7.4, 7.4, 0, 0]
stop_after_step = 20
[[command]]
step = 2
into_single_support = 0.1
c = [$t, $t, $ds, $ds, $f, $f, $sl, $sr, $th, $th]
EOT
          args=(run --input script --scenario "$file" --fast --no-save --json "$@")
          [ -n "${CONFIG:-}" ] && args=(--config "$CONFIG" "${args[@]}")
          "$bin" "${args[@]}" 2>/dev/null > "$tmp/out.json" || true
          python3 - "$tmp/out.json" "$ds" "$f" "$t" "$sl / $sr" "$th" >> "$tmp/rows" <<'PY'
import json, sys
path, ds, f, t, s, th = sys.argv[1:]
try:
    r = json.load(open(path))["run"]
except (ValueError, KeyError):
    print(f"| {ds} s | {f} cm | {t} s | {s} cm | {th}° | error | | | |")
    sys.exit()
fell = f"at {r['fall'][0]:.2f} s" if r["fall"] else "no"
print(f"| {ds} s | {f} cm | {t} s | {s} cm | {th}° | {fell} | "
      f"{r['cp_error_rms_m'] * 1e3:.1f} / {r['cp_error_max_m'] * 1e3:.1f} mm | "
      f"{r['zmp_in_robot_region_share'] * 100:.1f} % | {r['ik_clamps']} |")
PY
          tail -n 1 "$tmp/rows"
        done
      done
    done
  done
done
python3 - "$tmp/rows" <<'PY'
import sys
rows = [l.split("|")[1:-1] for l in open(sys.argv[1])]
fell = [r for r in rows if r[5].strip() != "no"]
cp_max = sorted(float(r[6].split("/")[1].split()[0]) for r in rows if r[6].strip())
clamps = [int(r[8]) for r in rows if r[8].strip()]
print()
print(f"{len(rows)} corners: {len(fell)} fell or failed; CP max median {cp_max[len(cp_max) // 2]:.1f} mm, "
      f"over 40 mm in {sum(c > 40 for c in cp_max)}; IK clamps {sum(clamps)} in "
      f"{sum(c > 0 for c in clamps)} runs")
PY
