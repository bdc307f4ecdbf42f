#!/usr/bin/env bash
# Where a simulated control period's time goes: samples scenario 1 (headless, --fast) with Linux
# `perf` (Debian's linux-perf package, installed here if missing) and prints the self time by
# part of the physics step (docs/physics-speed.md), then the 25 hottest functions.
# usage: scripts/physics-profile.sh [standard|accurate|fast] [perf.data]
# Needs a built capwalk (CAPWALK, default target/release/capwalk: cargo build --release).
set -euo pipefail
cd "$(dirname "$0")/.."
preset=${1:-standard}
data=${2:-$(mktemp -d)/perf.data}
. scripts/capwalk-bin.sh
if ! command -v perf >/dev/null; then
  sudo=""; [ "$(id -u)" -ne 0 ] && sudo=sudo
  $sudo apt-get update -qq && $sudo apt-get install -y -qq linux-perf >/dev/null
fi
log=$(mktemp)
if ! perf record -q -F 2000 -o "$data" -- "$bin" run --input script \
  --scenario assets/scenarios/paper-1.toml --fast --headless --no-save --physics "$preset" \
  >"$log" 2>&1; then
  # e.g. kernel.perf_event_paranoid forbids sampling: say what perf or capwalk said
  echo "physics-profile: perf record failed:" >&2
  tail -5 "$log" >&2
  exit 1
fi
perf report -i "$data" --no-children --sort sym --stdio 2>/dev/null | python3 -c '
import re, sys
parts = [  # (part, patterns on the symbol), first match wins
    ("mass matrix (assembly, LU factorisation)", r"update_mass_matrix|add_sparse|sparse_coriolis|quadform|LU<T,R,C>::new|try_inverse|rearrange|gemm"),
    ("constraint jacobians (M^-1 J solves)", r"solve_mut|solve_upper|solve_lower|fill_jacobians|unit_dof_jacobian|unit_joint|lock_jacobians|velocity_constraints|ConstraintBuilder"),
    ("constraint solver (PGS iterations)", r"::solve$|solve_pass|GenericRhs|dvel|run_worker|solve_generic"),
    ("multibody kinematics and integration", r"forward_kinematics|body_to_parent|update_acceleration|update_velocities|integrate|update_rigid_bodies|update_body_jacobians"),
    ("collision detection", r"parry|narrow_phase|broad_phase|NarrowPhase|BroadPhase|contact_manifold|detect_collisions"),
    ("capwalk (controller, estimation, sensors, servo model)", r"capwalk"),
    ("memory (allocation, copies)", r"malloc|free|memmove|memcpy|memset|from_iter|realloc"),
]
shares, top, total = {}, [], 0.0
for line in sys.stdin:
    m = re.match(r"\s+([\d.]+)%\s+\[\.\]\s+(.*)", line)
    if not m:
        continue
    pct, sym = float(m.group(1)), m.group(2).strip()
    total += pct
    top.append((pct, sym))
    part = next((p for p, rx in parts if re.search(rx, sym)), "other")
    shares[part] = shares.get(part, 0.0) + pct
print(f"self time by part ({total:.0f} % of the samples are user-space functions):")
for part, pct in sorted(shares.items(), key=lambda kv: -kv[1]):
    print(f"  {pct:5.1f} %  {part}")
print("hottest functions:")
for pct, sym in top[:25]:
    print(f"  {pct:5.1f} %  {sym[:110]}")
'
echo "(samples in $data: perf report -i $data)"
