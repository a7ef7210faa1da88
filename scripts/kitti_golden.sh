#!/bin/bash
# Regenerates the golden values of tests/kitti_eval.rs with AB3DMOT's own KITTI evaluator.
#
# usage: scripts/kitti_golden.sh AB3DMOT_CHECKOUT
#   needs python3 with numpy, scipy, munkres and matplotlib (numba is replaced by a no-op
#   decorator, so the script runs as plain Python), and for the real-data cases
#   CBMOT_SHARED_DATA=../shared/data and a release build of cbmot.
# Nothing of the checkout is copied into this repository: the scratch folder is in /tmp.
set -euo pipefail
ab=$(cd "$1" && pwd)
repo=$(cd "$(dirname "$0")/.." && pwd)
py=${PYTHON:-python3}
work=$(mktemp -d /tmp/cbmot-kitti-golden.XXXXXX)
mkdir -p "$work/scripts/KITTI" "$work/AB3DMOT_libs" "$work/results/KITTI"
for f in AB3DMOT_libs/__init__.py AB3DMOT_libs/box.py AB3DMOT_libs/dist_metrics.py AB3DMOT_libs/kitti_oxts.py \
         scripts/KITTI/evaluate.py; do
  cp "$ab/$f" "$work/$f"
done
printf 'def jit(*a, **k):\n    return a[0] if a and callable(a[0]) else (lambda f: f)\n' > "$work/numba.py"
printf 'class Mail:\n    def __init__(self, s): pass\n    def msg(self, m): print(m)\n' > "$work/mailpy.py"
printf 'import os\ndef fileparts(p):\n    d, f = os.path.split(p); n, e = os.path.splitext(f); return d, n, e\n' > "$work/xinshuo_io.py"
cp "$repo/scripts/kitti_reference_dump.py" "$work/"

# case NAME LABEL_DIR SEQMAP RESULTS_DIR: reference values into tests/golden/kitti-eval/NAME/.
case_() {
  local name=$1 out="$repo/tests/golden/kitti-eval/$1"
  ln -sfn "$2" "$work/scripts/KITTI/label"
  cp "$3" "$work/scripts/KITTI/evaluate_tracking.seqmap.val"
  mkdir -p "$work/results/KITTI/$name" "$out"
  ln -sfn "$4" "$work/results/KITTI/$name/data_0"
  for t in 0.25 0.5 0.7; do
    (cd "$work" && PYTHONPATH="$work" "$py" kitti_reference_dump.py "$name" "$t" "$out/reference_$t.json" > /dev/null)
    echo "wrote $out/reference_$t.json"
  done
}

# The synthetic case is written into the scratch folder (tests/kitti_eval.rs writes it the same
# way at test time: no KITTI-format label file is committed).
synth="$work/synth-case"
"$py" "$repo/scripts/kitti_synth_case.py" "$synth"
case_ synth "$synth/label_02" "$synth/evaluate_tracking.seqmap.val" "$synth/results"

if [ -n "${CBMOT_SHARED_DATA:-}" ]; then
  kitti="$CBMOT_SHARED_DATA/kitti"
  cbmot="$repo/target/release/cbmot"
  # The runs tests/kitti_eval.rs tracks again (keep the flags in step with KITTI_RUNS there).
  "$cbmot" track -q --kitti "$kitti" --preset ab3dmot --kitti-out "$work/trk/ab3dmot"
  "$cbmot" track -q --kitti "$kitti" --preset ab3dmot --score-transform sigmoid --lifecycle both --score-decay 0.1 \
    --update multiplication --max-age 40 --kitti-out "$work/trk/confidence"
  for r in ab3dmot confidence; do
    case_ "val-$r" "$kitti/label_02" "$kitti/evaluate_tracking.seqmap.val" "$work/trk/$r"
  done
fi
rm -rf "$work"
