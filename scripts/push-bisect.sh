# Sourced by the push tables (after scripts/capwalk-bin.sh): `tmp`, a scratch directory removed on
# exit, and `largest HI DX DY SURVIVES ARGS...`, which prints the largest impulse along (DX, DY),
# N·s to 0.1, in [0, HI/10] for which `SURVIVES X Y ARGS...` (a function of the table's) succeeds.
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
largest() {
  local hi=$1 dx=$2 dy=$3 survives=$4; shift 4
  local lo=0 # tenths of N·s
  while [ $((hi - lo)) -gt 1 ]; do
    local mid=$(((lo + hi) / 2))
    local v; v=$(awk "BEGIN{printf \"%.1f\", $mid/10}")
    if "$survives" "$(awk "BEGIN{print $dx*$v}")" "$(awk "BEGIN{print $dy*$v}")" "$@"; then
      lo=$mid
    else
      hi=$mid
    fi
  done
  awk "BEGIN{printf \"%.1f\", $lo/10}"
}
