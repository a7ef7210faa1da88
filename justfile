# cbmot tasks. `just` is optional: every recipe is one plain command you can run yourself.

# Replay the bundled demo into cbmot-demo.rrd (open it with `rerun cbmot-demo.rrd`).
demo:
    cargo run --release -- replay

# The whole test suite (the README's test command).
test:
    cargo test --release

# Benchmarks: synth, track, eval, replay and sweep on the 150-scene synthetic set, baselines measured in the same run.
bench:
    python3 scripts/bench.py all

# The sweep benchmark alone: the paper's 270-point grid on the 150-scene set vs one track + eval.
bench-sweep:
    python3 scripts/bench.py sweep --runs 1

# The paper's Table III (fusion variants and voting baselines) on the 150-scene set.
table3:
    test -f bench-out/synth150/synth_info.json || cargo run --release -- synth --out bench-out/synth150 --scenes 150 --frames 40 --objects 500 --false-positives 10 --sensors none
    cargo run --release -- fuse --ablation --dataroot bench-out/synth150 --ablation-out bench-out/table3.md

# The KITTI val-split table (count-based vs confidence-based per update function) into docs/kitti-table.md.
kitti-table:
    cargo build --release
    python3 scripts/kitti_table.py

# The paper's Table II in form (PointTracker / Kalman filter, with and without score refinement) on a synthetic Waymo set, into docs/waymo.md.
waymo-table:
    cargo build --release
    python3 scripts/waymo_table.py

# Formatting and lints, as CI runs them.
lint:
    cargo fmt --check
    cargo clippy --all-targets -- -D warnings

# Everything CI runs, from this checkout.
ci:
    bash .ci/run
