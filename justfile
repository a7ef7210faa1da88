# cbmot tasks. `just` is optional: every recipe is one plain command you can run yourself.

# Replay the bundled demo into cbmot-demo.rrd (open it with `rerun cbmot-demo.rrd`).
demo:
    cargo run --release -- replay

# The whole test suite (the README's test command).
test:
    cargo test

# Benchmarks: synth and track on the 150-scene synthetic set, baselines measured in the same run.
bench:
    python3 scripts/bench.py all

# Formatting and lints, as CI runs them.
lint:
    cargo fmt --check
    cargo clippy --all-targets -- -D warnings

# Everything CI runs, from this checkout.
ci:
    bash .ci/run
