"""Evaluate tracking results with the official nuscenes-devkit (1.2.0) on a dataroot.

Usage: python scripts/devkit_eval.py DATAROOT VERSION SPLIT RESULTS OUTDIR

Used by CI to show that a `cbmot synth` dataroot loads in the official devkit and that the
devkit evaluates tracking results on it. Prints the overall metrics and exits non-zero if the
devkit fails.
"""
import json
import sys

from nuscenes.eval.common.config import config_factory
from nuscenes.eval.tracking.evaluate import TrackingEval
from nuscenes.nuscenes import NuScenes


def main():
    dataroot, version, split, results, outdir = sys.argv[1:6]
    nusc = NuScenes(version=version, dataroot=dataroot, verbose=False)
    print(f"devkit loaded {dataroot}: {len(nusc.scene)} scenes, {len(nusc.sample)} samples, "
          f"{len(nusc.sample_annotation)} annotations")
    cfg = config_factory("tracking_nips_2019")
    ev = TrackingEval(config=cfg, result_path=results, eval_set=split, output_dir=outdir,
                      nusc_version=version, nusc_dataroot=dataroot, verbose=False)
    metrics = ev.main(render_curves=False)
    keys = ["amota", "amotp", "mota", "recall", "tp", "fp", "fn", "ids", "frag"]
    print("devkit: " + ", ".join(f"{k}={metrics[k]:.6g}" for k in keys))
    for k in ["amota", "mota", "tp"]:
        if not (metrics[k] == metrics[k]):
            sys.exit(f"devkit returned NaN for {k}")
    with open(f"{outdir}/metrics_summary.json") as f:
        json.load(f)


if __name__ == "__main__":
    main()
