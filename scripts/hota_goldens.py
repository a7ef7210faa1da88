#!/usr/bin/env python3
"""Regenerates tests/golden/hota/trackeval_cases.json: sequences of per-frame ids and similarity
matrices, and what TrackEval's HOTA and Identity metrics give for them (eval_sequence per
sequence; combine_sequences, combine_classes_class_averaged with and without
ignore_empty_classes, and combine_classes_det_averaged over groups of them).

The oracle is the `trackeval` package (1.3.0 on PyPI, the metrics of JonathonLuiten/TrackEval),
run in a throwaway venv, never in CI:

    python3 -m venv /tmp/tev && /tmp/tev/bin/pip install numpy==1.23.5 scipy==1.10.1 \\
        && /tmp/tev/bin/pip install --no-deps trackeval==1.3.0
    /tmp/tev/bin/python scripts/hota_goldens.py tests/golden/hota/trackeval_cases.json

The cases are ours: the edge cases issue 27 names (empty frames, a GT id that reappears, a
tracker id on two GT tracks, all-zero similarities), ties, empty sides, and seeded random
sequences.
"""

import json
import sys

import numpy as np
import trackeval
from trackeval.metrics import HOTA, Identity


def data_of(case):
    """TrackEval's per-sequence data dict for a case."""
    gt_ids = [np.array(f["gt_ids"], dtype=int) for f in case["frames"]]
    tr_ids = [np.array(f["tracker_ids"], dtype=int) for f in case["frames"]]
    sims = [np.array(f["similarity"], dtype=float).reshape(len(g), len(t)) for f, g, t in zip(case["frames"], gt_ids, tr_ids)]
    return {
        "num_gt_ids": case["num_gt_ids"],
        "num_tracker_ids": case["num_tracker_ids"],
        "num_gt_dets": sum(len(g) for g in gt_ids),
        "num_tracker_dets": sum(len(t) for t in tr_ids),
        "gt_ids": gt_ids,
        "tracker_ids": tr_ids,
        "similarity_scores": sims,
    }


def plain(res):
    """A result dict with lists and floats only."""
    out = {}
    for k, v in res.items():
        if isinstance(v, np.ndarray):
            out[k] = [float(x) for x in v]
        else:
            out[k] = float(v)
    return out


def case(name, frames):
    gt = [i for f in frames for i in f[0]]
    tr = [i for f in frames for i in f[1]]
    return {
        "name": name,
        "num_gt_ids": max(gt) + 1 if gt else 0,
        "num_tracker_ids": max(tr) + 1 if tr else 0,
        "frames": [{"gt_ids": list(g), "tracker_ids": list(t), "similarity": [float(x) for x in np.ravel(s)]} for g, t, s in frames],
    }


def hand_cases():
    c = []
    c.append(case("one track, one id", [([0], [0], [0.9])] * 5))
    c.append(case("empty frames in the middle", [([0], [0], [0.7]), ([], [], []), ([0], [], []), ([], [0], []), ([0], [0], [0.6])]))
    c.append(case("a GT id that reappears after a gap", [([0, 1], [0, 1], [0.9, 0.1, 0.2, 0.8]), ([1], [1], [0.85]), ([0, 1], [2, 1], [0.75, 0.0, 0.0, 0.8])]))
    c.append(case("a tracker id on two GT tracks", [([0], [0], [0.9]), ([0], [0], [0.8]), ([1], [0], [0.9]), ([1], [0], [0.95])]))
    c.append(case("all-zero similarities", [([0, 1], [0, 1], [0.0, 0.0, 0.0, 0.0]), ([0], [0], [0.0])]))
    c.append(case("no tracker boxes", [([0], [], []), ([0, 1], [], [])]))
    c.append(case("no GT boxes", [([], [0], []), ([], [0, 1], [])]))
    c.append(case("ties between equal pairs", [([0, 1], [0, 1], [0.5, 0.5, 0.5, 0.5])] * 3 + [([0, 1], [1, 0], [0.5, 0.5, 0.5, 0.5])]))
    c.append(case("similarity at the thresholds", [([0, 1, 2], [0, 1, 2], [0.05, 0, 0, 0, 0.5, 0, 0, 0, 0.95])] * 2))
    c.append(case("more tracker ids than GT", [([0], [0, 1, 2], [0.6, 0.7, 0.2]), ([0], [1, 2], [0.65, 0.3])]))
    return c


def random_case(rng, name):
    n_frames = int(rng.integers(1, 25))
    n_gt, n_tr = int(rng.integers(1, 9)), int(rng.integers(1, 11))
    frames = []
    for _ in range(n_frames):
        g = sorted(rng.choice(n_gt, size=int(rng.integers(0, n_gt + 1)), replace=False).tolist())
        t = sorted(rng.choice(n_tr, size=int(rng.integers(0, n_tr + 1)), replace=False).tolist())
        s = rng.random((len(g), len(t)))
        s[rng.random(s.shape) < 0.5] = 0.0
        if rng.random() < 0.2:
            s = np.round(s, 1)  # ties
        frames.append((g, t, s))
    # ids contiguous over the sequence, as TrackEval's datasets relabel them
    used_g = sorted({i for f in frames for i in f[0]})
    used_t = sorted({i for f in frames for i in f[1]})
    mg, mt = {v: k for k, v in enumerate(used_g)}, {v: k for k, v in enumerate(used_t)}
    frames = [([mg[i] for i in g], [mt[i] for i in t], s) for g, t, s in frames]
    return case(name, frames)


def main(out):
    rng = np.random.default_rng(27)
    cases = hand_cases() + [random_case(rng, f"random {k}") for k in range(40)]
    hota, ident = HOTA(), Identity({"PRINT_CONFIG": False})
    for c in cases:
        d = data_of(c)
        c["hota"] = plain(hota.eval_sequence(d))
        c["identity"] = plain(ident.eval_sequence(d))
    # Groups: sequences of one class, then classes of groups.
    groups = [list(range(0, 10)), list(range(10, 25)), list(range(25, 50)), [5], [6, 5]]
    combined = []
    for g in groups:
        hs = {str(k): hota.eval_sequence(data_of(cases[k])) for k in g}
        ids = {str(k): ident.eval_sequence(data_of(cases[k])) for k in g}
        combined.append({"members": g, "hota": hota.combine_sequences(hs), "identity": ident.combine_sequences(ids)})
    classes = {
        "members": list(range(len(groups))),
        "hota_class_averaged": plain(hota.combine_classes_class_averaged({str(k): c["hota"] for k, c in enumerate(combined)})),
        "hota_class_averaged_ignore_empty": plain(hota.combine_classes_class_averaged({str(k): c["hota"] for k, c in enumerate(combined)}, ignore_empty_classes=True)),
        "hota_det_averaged": plain(hota.combine_classes_det_averaged({str(k): c["hota"] for k, c in enumerate(combined)})),
        "identity_class_averaged": plain(ident.combine_classes_class_averaged({str(k): c["identity"] for k, c in enumerate(combined)})),
        "identity_class_averaged_ignore_empty": plain(ident.combine_classes_class_averaged({str(k): c["identity"] for k, c in enumerate(combined)}, ignore_empty_classes=True)),
        "identity_det_averaged": plain(ident.combine_classes_det_averaged({str(k): c["identity"] for k, c in enumerate(combined)})),
    }
    for c in combined:
        c["hota"], c["identity"] = plain(c["hota"]), plain(c["identity"])
    doc = {
        "oracle": f"trackeval {getattr(trackeval, '__version__', '1.3.0')} (HOTA, Identity), numpy {np.__version__}",
        "alphas": [float(a) for a in hota.array_labels],
        "cases": cases,
        "sequences_combined": combined,
        "classes_combined": classes,
    }
    with open(out, "w") as fh:
        json.dump(doc, fh, indent=None, separators=(",", ":"))
        fh.write("\n")


if __name__ == "__main__":
    main(sys.argv[1])
