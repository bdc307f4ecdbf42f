#!/usr/bin/env bash
# The physics settings' speed and accuracy (docs/physics-speed.md): for each row, scenarios 1, 2
# and the 8 cm steps headless — the real-time factor of the closed loop, the CP error RMS, the
# measured ZMP in the robot's region (share of single support) and the support-foot tipping ticks.
# usage: scripts/physics-table.sh [ROW...]   a ROW is the `capwalk run` flags of one line, e.g.
#   "--physics fast" or "--physics-step 5 --solver-iterations 4"; default: the three presets.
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
rows=("$@")
[ ${#rows[@]} -eq 0 ] && rows=("--physics standard" "--physics accurate" "--physics fast")
echo "| settings | scenario 1 | scenario 2 | 8 cm steps |"
echo "|---|---|---|---|"
for row in "${rows[@]}"; do
  read -r -a flags <<<"$row"
  cells=()
  for s in paper-1 paper-2 forward-8; do
    cells+=("$("$bin" run --input script --scenario "assets/scenarios/$s.toml" --fast --headless \
      --no-save --json "${flags[@]}" 2>/dev/null | python3 "$tmp/cell.py" || true)")
  done
  echo "| \`$row\` | ${cells[0]} | ${cells[1]} | ${cells[2]} |"
done
