# The two set-up commands of the README's quick start. Both install what they need first.
.PHONY: demo test bench

# The main demo: the paper's scenario 1 walked by the simulated robot under the CP controller, in
# real time, shown in a Rerun viewer if one is installed and there is a display (headless
# otherwise), recorded to recordings/paper-1.rrd (open it later with `rerun recordings/paper-1.rrd`).
# Release build: the debug one runs the simulator at about real time only, with overruns.
demo:
	./scripts/system-deps.sh
	cargo run --release -- run --input script --scenario assets/scenarios/paper-1.toml --save recordings/paper-1.rrd

# Every test.
test:
	./scripts/system-deps.sh test
	cargo test --workspace --all-targets

# The speed figures of docs/benchmarks.md.
bench:
	./scripts/system-deps.sh
	cargo run --release -- bench
