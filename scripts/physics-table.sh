#!/usr/bin/env bash
# The physics presets' speed and accuracy (docs/physics-speed.md): for each preset, scenarios 1, 2
# and the 8 cm steps headless — the real-time factor of the closed loop, the CP error RMS, the
# measured ZMP in the robot's region (share of single support) and the support-foot tipping ticks.
# usage: scripts/physics-table.sh [PRESET...]   (default: standard accurate fast)
# Needs a built capwalk (CAPWALK, default target/release/capwalk) and python3.
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/capwalk-bin.sh
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cat >"$tmp/cell.py" <<'PY'
import json, sys
lines = [l for l in sys.stdin if l.startswith("{")]
if not lines:
    print("error")
    sys.exit()
r = json.loads(lines[-1])["run"]
fell = "**fell**, " if r["fall"] else ""
print(f'{fell}{r["real_time_factor"]:.1f}×, {r["cp_error_rms_m"] * 1e3:.2f} mm, '
      f'{r["zmp_in_robot_region_share"] * 100:.1f} %, {r["support_unloaded_ticks"]} tip')
PY
presets=("$@")
[ ${#presets[@]} -eq 0 ] && presets=(standard accurate fast)
echo "| preset | scenario 1 | scenario 2 | 8 cm steps |"
echo "|---|---|---|---|"
for p in "${presets[@]}"; do
  cells=()
  for s in paper-1 paper-2 forward-8; do
    cells+=("$("$bin" run --input script --scenario "assets/scenarios/$s.toml" --fast --headless \
      --no-save --json --physics "$p" 2>/dev/null | python3 "$tmp/cell.py" || true)")
  done
  echo "| \`$p\` | ${cells[0]} | ${cells[1]} | ${cells[2]} |"
done
