# Sourced by the table scripts: sets `bin` to the capwalk to run (CAPWALK, else the release build
# in CARGO_TARGET_DIR or target/, else the debug one).
target=${CARGO_TARGET_DIR:-target}
bin=${CAPWALK:-}
if [ -z "$bin" ]; then
  if [ -x "$target/release/capwalk" ]; then bin=$target/release/capwalk; else bin=$target/debug/capwalk; fi
fi
if [ ! -x "$bin" ]; then
  echo "no capwalk at $bin: build it (cargo build --release) or set CAPWALK" >&2
  exit 1
fi
