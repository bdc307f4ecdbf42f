#!/usr/bin/env bash
# Checks the patched rapier3d (patches/rapier3d) against the release it patches:
#  1. writes the diff of its sources against rapier3d 0.36.1 from crates.io to patches/rapier3d.diff
#     (git shows whether it changed);
#  2. runs rapier's own multibody, joint and gyroscopic tests of that release, and the patch's own
#     tests (sparse_assembly_tests in multibody.rs), on the patched sources (release build, its own target directory; the tests' dev-dependencies come from
#     crates.io, so this step needs the network once).
# usage: patches/check-rapier.sh [--diff-only]
set -euo pipefail
cd "$(dirname "$0")"
registry() { ls -d "${CARGO_HOME:-$HOME/.cargo}"/registry/src/*/rapier3d-0.36.1 2>/dev/null | head -1; }
reg=$(registry)
if [ -z "$reg" ]; then
  # Cargo.lock names rapier3d only as the patch: fetch the release through a throwaway manifest.
  fetch=$(mktemp -d)
  printf '[package]\nname = "fetch"\nversion = "0.0.0"\nedition = "2021"\n[lib]\npath = "lib.rs"\n[dependencies]\nrapier3d = "=0.36.1"\n' >"$fetch/Cargo.toml"
  touch "$fetch/lib.rs"
  (cd "$fetch" && cargo fetch -q)
  rm -rf "$fetch"
  reg=$(registry)
  [ -n "$reg" ] || { echo "check-rapier: rapier3d 0.36.1 could not be fetched" >&2; exit 1; }
fi
tmp=$(mktemp -d); ln -s "$reg" "$tmp/a"; ln -s "$PWD/rapier3d" "$tmp/b"
(cd "$tmp" && diff -ru a/src b/src) >rapier3d.diff || true
rm -rf "$tmp"
sed -i -E "s/^((---|\\+\\+\\+) [^\t]*)\t.*/\\1/" rapier3d.diff
echo "patches/rapier3d.diff: $(grep -c '^[-+][^-+]' rapier3d.diff) changed lines"
[ "${1:-}" = --diff-only ] && exit 0
work=${TMPDIR:-/tmp}/capwalk-rapier-check
rm -rf "$work" && mkdir -p "$work"
cp -r rapier3d/src "$reg/tests" "$reg/examples" "$reg/Cargo.toml" "$work/"
# the snapshot tests' bincode is not needed by the tests run here
sed -i '/^\[dev-dependencies.bincode\]/,/^$/d' "$work/Cargo.toml"
tests=(multibody_armature multibody_coupling multibody_coupling_topology multibody_dof_inertia
  multibody_spring joint_stability issue_968_multibody_weld_settle
  issue_954_multibody_parallel_contact gyroscopic issue_499_angular_limits
  issue_856_motor_position_rotating_base)
args=(); for t in "${tests[@]}"; do args+=(--test "$t"); done
(cd "$work" && CARGO_TARGET_DIR="$work/target" cargo test -q --release "${args[@]}")
# the patch's own tests: the sparse assembly and the kept inverse against the dense original
(cd "$work" && CARGO_TARGET_DIR="$work/target" cargo test -q --release --lib sparse_assembly_tests)
