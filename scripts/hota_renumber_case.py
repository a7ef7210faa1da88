#!/usr/bin/env python3
"""Writes tests/golden/hota/renumbered_input.json: a seeded HOTA input (docs/spec/hota.md §7)
whose ids are sparse and unsorted (so that `cbmot hota` renumbers them), without counts or
with counts past the largest id, frames in both forms (`pairs` and the whole `similarity`),
empty frames, and nine classes (so that the class means take numpy's pairwise sum). Its golden,
TrackEval's result on the raw ids, comes from scripts/hota_whole_eval.py:

    python3 scripts/hota_renumber_case.py tests/golden/hota/renumbered_input.json
    /tmp/tev/bin/python scripts/hota_whole_eval.py tests/golden/hota/renumbered_input.json \\
        tests/golden/hota/renumbered_eval.json
"""

import json
import random
import sys


def frame(rng, gt_pool, tr_pool, dense):
    g = rng.sample(gt_pool, rng.randint(0, min(5, len(gt_pool))))
    t = rng.sample(tr_pool, rng.randint(0, min(6, len(tr_pool))))
    sim = [[0.0 if rng.random() < 0.5 else round(rng.random(), rng.choice([1, 6])) for _ in t] for _ in g]
    if dense:
        return {"gt_ids": g, "tracker_ids": t, "similarity": [v for row in sim for v in row]}
    pairs = [[i, j, v] for i, row in enumerate(sim) for j, v in enumerate(row) if v > 0]
    return {"gt_ids": g, "tracker_ids": t, "pairs": pairs}


def main(out):
    rng = random.Random(27)
    classes = []
    for c in range(9):
        seqs = []
        for s in range(rng.randint(1, 3)):
            gt_pool = rng.sample(range(300), rng.randint(1, 8))
            tr_pool = rng.sample(range(500), rng.randint(1, 10))
            seq = {"name": f"seq-{s}", "frames": [frame(rng, gt_pool, tr_pool, k % 2 == 1) for k in range(rng.randint(1, 12))]}
            if s == 1:  # counts given, past the largest id: ids never present
                seq["num_gt_ids"], seq["num_tracker_ids"] = 300, 500
            seqs.append(seq)
        classes.append({"class": f"class-{c}", "sequences": seqs})
    with open(out, "w") as f:
        json.dump({"similarity": "seeded, not a geometry", "identity_threshold": 0.5, "classes": classes}, f, indent=None)
        f.write("\n")


if __name__ == "__main__":
    main(sys.argv[1])
