# The two set-up commands of the README's quick start. Both install what they need first.
.PHONY: demo test bench

# The main demo: the paper's scenario 1 through the whole walking method (headless).
demo:
	./scripts/system-deps.sh
	cargo run -- plan --scenario assets/scenarios/paper-1.toml

# Every test.
test:
	./scripts/system-deps.sh
	cargo test --all-targets

# The speed figures of the README.
bench:
	./scripts/system-deps.sh
	cargo run --release -- bench
