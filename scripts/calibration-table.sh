#!/usr/bin/env bash
# Prints docs/simulator.md's calibration table (markdown): scenario 1 on the realistic simulator with the
# torso COM displaced by ±2 cm (x), before and after `capwalk calibrate`. Needs a built capwalk
# (CAPWALK, default target/release/capwalk or, failing that, target/debug/capwalk) and python3.
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/capwalk-bin.sh
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cell() { # json file → cell
  python3 - "$1" <<'PY'
import json, sys
try:
    r = json.load(open(sys.argv[1]))["run"]
except Exception:
    print("error"); sys.exit()
fell = f'**fell** at {r["fall"][0]:.1f} s, ' if r["fall"] else ""
print(f'{fell}{r["cp_error_rms_m"]*1e3:.1f} / {r["cp_error_max_m"]*1e3:.1f} mm, '
      f'{r["zmp_in_robot_region_share"]*100:.1f} %, {r["support_unloaded_ticks"]} at 0, {r["support_lifted_ticks"]} tipped')
PY
}
scenario=assets/scenarios/paper-1.toml
echo "| torso COM displaced | offset found | scenario 1 before | after calibrating |"
echo "|---|---|---|---|"
for x in 0 2 -2; do
  "$bin" run --input script --scenario $scenario --fast --no-save --json \
    --torso-com-offset "$x,0,0" 2>/dev/null > "$tmp/before.json" || true
  "$bin" calibrate --torso-com-offset "$x,0,0" --output "$tmp/cal.toml" --force --json \
    > "$tmp/cal.json"
  found=$(python3 -c "import json; o=json.load(open('$tmp/cal.json'))['offset_m']; print(f'({o[0]*1e3:.1f}, {o[1]*1e3:.1f}) mm')")
  "$bin" --config "$tmp/cal.toml" run --input script --scenario $scenario --fast --no-save --json \
    --torso-com-offset "$x,0,0" 2>/dev/null > "$tmp/after.json" || true
  echo "| $x cm forward | $found | $(cell "$tmp/before.json") | $(cell "$tmp/after.json") |"
done
