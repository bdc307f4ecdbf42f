# The two set-up commands of the README's quick start. Both install what they need first.
.PHONY: demo test bench

# The main demo: the paper's scenario 1 walked by the simulated robot under the CP controller,
# headless, recorded to recordings/paper-1.rrd (open it with `rerun recordings/paper-1.rrd`).
demo:
	./scripts/system-deps.sh
	cargo run -- run --backend sim --scenario assets/scenarios/paper-1.toml --headless --save recordings/paper-1.rrd

# Every test.
test:
	./scripts/system-deps.sh
	cargo test --all-targets

# The speed figures of the README.
bench:
	./scripts/system-deps.sh
	cargo run --release -- bench
