#!/usr/bin/env python3
"""What TrackEval's HOTA and Identity give for a whole evaluation's input, as `cbmot eval
--hota-input FILE` writes it: per class, each sequence's frames (GT and tracker ids, the
non-zero similarities). Each sequence goes through `HOTA.eval_sequence` and
`Identity.eval_sequence` on its dense similarity matrices, and the class through
`combine_sequences`; the α-averaged fields and IDF1/IDR/IDP are written per class.

The oracle runs in the throwaway venv of scripts/hota_goldens.py, never in CI. The goldens
tests/hota_trackeval.rs compares with (regenerate them when the tracker's output changes):

    cbmot track --out /tmp/h/tracks.json && cbmot eval --results /tmp/h/tracks.json --hota-input /tmp/h/demo.json
    /tmp/tev/bin/python scripts/hota_whole_eval.py /tmp/h/demo.json tests/golden/hota/demo_eval.json
    cbmot eval --results /tmp/h/tracks.json --hota-similarity iou3d --hota-input /tmp/h/demo_iou.json
    /tmp/tev/bin/python scripts/hota_whole_eval.py /tmp/h/demo_iou.json tests/golden/hota/demo_eval_iou3d.json

    cbmot track --kitti ../shared/data/kitti --kitti-out /tmp/h/kout
    cbmot eval --kitti ../shared/data/kitti --results /tmp/h/kout --hota-input /tmp/h/kitti.json
    /tmp/tev/bin/python scripts/hota_whole_eval.py /tmp/h/kitti.json tests/golden/hota/kitti_eval.json

    for c in duplicates_nlz sparse_frames; do
        cbmot eval --waymo-gt tests/golden/waymo/$c-gt.bin --results tests/golden/waymo/$c-pred.bin --hota-input /tmp/h/w_$c.json
        /tmp/tev/bin/python scripts/hota_whole_eval.py /tmp/h/w_$c.json tests/golden/hota/waymo_$c.json
    done

The time TrackEval takes (the metric only, inputs already in memory) is printed on stderr, for
docs/benchmarks.md.
"""

import json
import sys
import time

import numpy as np
from trackeval.metrics import HOTA, Identity

KEYS = ["HOTA", "DetA", "AssA", "LocA", "DetRe", "DetPr", "AssRe", "AssPr"]


def data_of(seq):
    """TrackEval's per-sequence data dict, the similarity matrices made dense."""
    gt_ids, tr_ids, sims = [], [], []
    for f in seq["frames"]:
        g = np.array(f["gt_ids"], dtype=int)
        t = np.array(f["tracker_ids"], dtype=int)
        s = np.zeros((len(g), len(t)))
        for i, j, v in f["pairs"]:
            s[i, j] = v
        gt_ids.append(g)
        tr_ids.append(t)
        sims.append(s)
    return {
        "num_gt_ids": seq["num_gt_ids"],
        "num_tracker_ids": seq["num_tracker_ids"],
        "num_gt_dets": sum(len(g) for g in gt_ids),
        "num_tracker_dets": sum(len(t) for t in tr_ids),
        "gt_ids": gt_ids,
        "tracker_ids": tr_ids,
        "similarity_scores": sims,
    }


def main(src, out):
    with open(src) as f:
        inp = json.load(f)
    hota, ident = HOTA(), Identity({"THRESHOLD": inp["identity_threshold"], "PRINT_CONFIG": False})
    data = [[data_of(s) for s in c["sequences"]] for c in inp["classes"]]
    t0 = time.perf_counter()
    classes = []
    for c, seqs in zip(inp["classes"], data):
        h = hota.combine_sequences({str(k): hota.eval_sequence(d) for k, d in enumerate(seqs)})
        i = ident.combine_sequences({str(k): ident.eval_sequence(d) for k, d in enumerate(seqs)})
        metrics = {k.lower(): float(np.mean(h[k])) for k in KEYS}
        metrics.update({k.lower(): float(i[k]) for k in ["IDF1", "IDR", "IDP"]})
        row = {"class": c["class"], "threshold": c["threshold"], "metrics": metrics}
        if "iou_threshold" in c:
            row["iou_threshold"] = c["iou_threshold"]
        classes.append(row)
    seconds = time.perf_counter() - t0
    print(f"TrackEval: {seconds:.3f} s for {len(classes)} classes", file=sys.stderr)
    with open(out, "w") as f:
        json.dump({"similarity": inp["similarity"], "classes": classes}, f, indent=1)
        f.write("\n")


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
