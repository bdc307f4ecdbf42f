# Sourced by the push tables (after scripts/capwalk-bin.sh): `tmp`, a scratch directory removed on
# exit; `push_scenario FILE F_CM STOP MAX_S STEP INTO X Y`, which writes a scenario walking F_CM
# forward (T_ss = T_ds = 0.4 s, right leg first, the paper's region) for STOP steps at most MAX_S
# s, with a push (X, Y) N·s INTO s into step STEP's single support; and `largest HI DX DY SURVIVES
# ARGS...`, which prints the largest impulse along (DX, DY), N·s to 0.1, in [0, HI/10] for which
# `SURVIVES X Y ARGS...` (a function of the table's) succeeds.
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
push_scenario() {
  local f=$1 forward=$2 stop=$3 max=$4 step=$5 into=$6 x=$7 y=$8
  cat > "$f" <<TOML
name = "push"
units = "paper"
first_swing = "right"
region = "paper"
initial = [0.4, 0.4, 0.4, 0.4, $forward, $forward, 7.4, 7.4, 0, 0]
stop_after_step = $stop
max_duration = $max

[[push]]
step = $step
into_single_support = $into
impulse = [$x, $y]
TOML
}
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
