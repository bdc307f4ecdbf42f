#!/usr/bin/env bash
# Whether two capwalk binaries walk the same: each runs the given scenarios on the simulator
# (`run --input script --fast --no-save --json`) and the summaries are compared, timings left out.
# Usage: scripts/compare-runs.sh OLD_BINARY NEW_BINARY [SCENARIO.toml ...]
# (default: the paper's two scenarios, forward-8 and reversal-mid-step).
set -euo pipefail
old=$(realpath "${1:?old binary}"); new=$(realpath "${2:?new binary}"); shift 2
scenarios=()
for s in "$@"; do scenarios+=("$(realpath "$s")"); done
cd "$(dirname "$0")/.."
[ ${#scenarios[@]} -gt 0 ] || scenarios=(assets/scenarios/{paper-1,paper-2,forward-8,reversal-mid-step}.toml)
dir=$(mktemp -d)
summary() {
  "$1" run --input script --scenario "$2" --fast --no-save --json 2>/dev/null |
    python3 -c 'import json,sys; r=json.load(sys.stdin)["run"]; [r.pop(k,None) for k in ("real_time_factor","logging_us")]; print(json.dumps(r,sort_keys=True,indent=0))' || true
}
for s in "${scenarios[@]}"; do
  summary "$old" "$s" > "$dir/old.json"
  summary "$new" "$s" > "$dir/new.json"
  for side in old new; do
    [ -s "$dir/$side.json" ] || { echo "$(basename "$s" .toml): the $side binary gave no summary" >&2; exit 1; }
  done
  if cmp -s "$dir/old.json" "$dir/new.json"; then
    echo "$(basename "$s" .toml): the same"
  else
    echo "$(basename "$s" .toml): differs"
    diff "$dir/old.json" "$dir/new.json" | grep '^[<>]' || true
  fi
done
rm -rf "$dir"
