#!/usr/bin/env bash
# Prints docs/simulator.md's "ideal vs realistic simulator" table (markdown): scenarios 1, 2 and the 8 cm
# steps on the realistic simulator (default), the ideal one (--sim-model ideal) and, with
# `--gains`, the realistic one on other leg P gains. Needs a built capwalk (CAPWALK, default
# target/release/capwalk or, failing that, target/debug/capwalk) and python3.
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/capwalk-bin.sh
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
row() { # label, config-or-empty, extra flags...
  local label=$1 config=$2; shift 2
  for s in paper-1 paper-2 forward-8; do
    local args=(run --input script --scenario "assets/scenarios/$s.toml" --fast --no-save --json "$@")
    [ -n "$config" ] && args=(--config "$config" "${args[@]}")
    "$bin" "${args[@]}" 2>/dev/null > "$tmp/$s.json" || true
  done
  python3 - "$label" "$tmp" <<'PY'
import json, sys
label, tmp = sys.argv[1], sys.argv[2]
cells = []
for s in ["paper-1", "paper-2", "forward-8"]:
    try:
        r = json.load(open(f"{tmp}/{s}.json"))["run"]
    except Exception:
        cells.append("error"); continue
    fell = "**fell**, " if r["fall"] else ""
    land = max((l["error_m"] for l in r.get("landings", [])), default=0.0)
    cells.append(f'{fell}{r["cp_error_rms_m"]*1e3:.1f} / {r["cp_error_max_m"]*1e3:.1f} mm, '
                 f'{r["zmp_in_robot_region_share"]*100:.1f} %, {r["support_unloaded_ticks"]} at 0, {r["support_lifted_ticks"]} tipped, '
                 f'land {land*1e3:.1f} mm')
print(f"| {label} | " + " | ".join(cells) + " |")
PY
}
echo "| simulator | scenario 1 | scenario 2 | 8 cm steps |"
echo "|---|---|---|---|"
row "realistic (default)" ""
row "ideal (\`--sim-model ideal\`)" "" --sim-model ideal
if [ "${1:-}" = "--gains" ]; then
  for p in 32 64 128; do
    printf 'base = "default"\n[servo]\nlegs = { p = %d, i = 0, d = 0 }\n' "$p" > "$tmp/p$p.toml"
    row "realistic, legs P $p" "$tmp/p$p.toml"
  done
fi
