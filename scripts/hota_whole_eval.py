#!/usr/bin/env python3
"""What TrackEval's HOTA and Identity give for a whole evaluation's input, as `cbmot eval
--hota-input FILE` writes it: per class, each sequence's frames (GT and tracker ids, the
non-zero similarities). Each sequence goes through `HOTA.eval_sequence` and
`Identity.eval_sequence` on its dense similarity matrices, and the class through
`combine_sequences`; the α-averaged fields and IDF1/IDR/IDP are written per class, and the
classes combined (class- and detection-averaged, per IoU threshold where the rows have one), as
`cbmot hota --input FILE` reports them. Frames may give `pairs` or the whole `similarity`
matrix (docs/spec/hota.md §7).

The oracle runs in the throwaway venv of scripts/hota_goldens.py, never in CI. The goldens
tests/hota_trackeval.rs compares `cbmot eval` and `cbmot hota` with (regenerate them when the tracker's output changes):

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
        if "similarity" in f:  # the whole matrix, row-major
            s = np.array(f["similarity"], dtype=float).reshape(len(g), len(t))
        else:
            s = np.zeros((len(g), len(t)))
            for i, j, v in f["pairs"]:
                s[i, j] = v
        gt_ids.append(g)
        tr_ids.append(t)
        sims.append(s)
    # Without the counts, the largest id + 1 (docs/spec/hota.md §7.1).
    used = lambda ids: max((int(i.max()) + 1 for i in ids if len(i)), default=0)
    return {
        "num_gt_ids": seq.get("num_gt_ids", used(gt_ids)),
        "num_tracker_ids": seq.get("num_tracker_ids", used(tr_ids)),
        "num_gt_dets": sum(len(g) for g in gt_ids),
        "num_tracker_dets": sum(len(t) for t in tr_ids),
        "gt_ids": gt_ids,
        "tracker_ids": tr_ids,
        "similarity_scores": sims,
    }


def main(src, out):
    with open(src) as f:
        inp = json.load(f)
    hota, ident = HOTA(), Identity({"THRESHOLD": inp.get("identity_threshold", 0.5), "PRINT_CONFIG": False})
    data = [[data_of(s) for s in c["sequences"]] for c in inp["classes"]]
    t0 = time.perf_counter()
    classes = []
    # The classes combined as TrackEval's evaluator does (cls_comb_cls_av, cls_comb_det_av), per
    # IoU threshold where the rows have one (KITTI), as `cbmot hota` reports them.
    groups = {}
    for c, seqs in zip(inp["classes"], data):
        h = hota.combine_sequences({str(k): hota.eval_sequence(d) for k, d in enumerate(seqs)})
        i = ident.combine_sequences({str(k): ident.eval_sequence(d) for k, d in enumerate(seqs)})
        g = groups.setdefault(c.get("iou_threshold"), {"hota": {}, "identity": {}})
        g["hota"][c["class"]], g["identity"][c["class"]] = h, i
        metrics = {k.lower(): float(np.mean(h[k])) for k in KEYS}
        metrics.update({k.lower(): float(i[k]) for k in ["IDF1", "IDR", "IDP"]})
        row = {"class": c["class"], "threshold": c.get("threshold"), "metrics": metrics}
        if "iou_threshold" in c:
            row["iou_threshold"] = c["iou_threshold"]
        classes.append(row)
    combined = []
    for iou, g in groups.items():
        row = {}
        for name, h, i in [
            ("class_averaged", hota.combine_classes_class_averaged(g["hota"]), ident.combine_classes_class_averaged(g["identity"])),
            ("detection_averaged", hota.combine_classes_det_averaged(g["hota"]), ident.combine_classes_det_averaged(g["identity"])),
        ]:
            m = {k.lower(): float(np.mean(h[k])) for k in KEYS}
            m.update({k.lower(): float(i[k]) for k in ["IDF1", "IDR", "IDP"]})
            row[name] = m
        if iou is not None:
            row["iou_threshold"] = iou
        combined.append(row)
    seconds = time.perf_counter() - t0
    print(f"TrackEval: {seconds:.3f} s for {len(classes)} classes", file=sys.stderr)
    with open(out, "w") as f:
        json.dump({"similarity": inp.get("similarity"), "classes": classes, "combined": combined}, f, indent=1)
        f.write("\n")


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
