"""A tracker of your own, debugged in cbmot's views: a greedy nearest-neighbour tracker in plain
Python (centre distance on the ground plane, one gate for every class, a track ends after
`max_age` misses), recorded with its decisions by `cbmot.Recorder`.

    python python/examples/nearest_tracker.py --out nearest.rrd            # the bundled demo
    python python/examples/nearest_tracker.py --dataroot D --version V --split S --out x.rrd
    python python/examples/nearest_tracker.py --results-out nearest.json --decisions-out nearest.jsonl

The recording shows its boxes, its match lines with their costs (the distances), its births
and deaths, and the evaluation's failures of its output, in cbmot's views.
"""

import argparse
import json

import numpy as np

import cbmot

TRACKING = {"bicycle", "bus", "car", "motorcycle", "pedestrian", "trailer", "truck"}


class Track:
    def __init__(self, tid, d, k):
        self.id, self.misses = tid, 0
        self.take(d, k)

    def take(self, d, k):
        self.box = {key: d[key][k] for key in ("translation", "size", "rotation", "velocity")}
        self.name, self.score = d["name"][k], float(d["score"][k])


def nearest_tracker(frames, gate=2.0, max_age=3, min_score=0.3):
    """Yields each frame with its written tracks (the arrays `Recorder.log` takes, with
    `state`, `detection_index` and `cost`) and the IDs it ended there."""
    tracks, next_id = [], 0
    for f in frames:
        if f["first"]:
            tracks = []
        d = f["detections"]
        keep = [k for k, (s, n) in enumerate(zip(d["score"], d["name"])) if s >= min_score and n in TRACKING]
        # Every (track, detection) pair of one class inside the gate, nearest first.
        pairs = sorted(
            (float(np.linalg.norm(t.box["translation"][:2] - d["translation"][k][:2])), i, k)
            for i, t in enumerate(tracks)
            for k in keep
            if t.name == d["name"][k]
        )
        state, det, cost = {}, {}, {}
        taken = set()
        for dist, i, k in pairs:
            if dist > gate or i in state or k in taken:
                continue
            tracks[i].take(d, k)
            state[i], det[i], cost[i] = "matched", k, dist
            taken.add(k)
        ended = []
        for i, t in enumerate(tracks):
            if i not in state:
                t.misses += 1
                state[i] = "coasting"
            else:
                t.misses = 0
        alive = []
        for i, t in enumerate(tracks):
            if t.misses > max_age:
                ended.append(t.id)
            else:
                alive.append((t, state[i], det.get(i, -1), cost.get(i, np.nan)))
        for k in keep:
            if k not in taken:
                next_id += 1
                alive.append((Track(next_id, d, k), "born", k, np.nan))
        tracks = [t for t, *_ in alive]
        out = {
            "tracking_id": np.array([t.id for t in tracks], dtype=np.int64),
            "translation": np.array([t.box["translation"] for t in tracks]).reshape(-1, 3),
            "size": np.array([t.box["size"] for t in tracks]).reshape(-1, 3),
            "rotation": np.array([t.box["rotation"] for t in tracks]).reshape(-1, 4),
            "velocity": np.array([t.box["velocity"] for t in tracks]).reshape(-1, 2),
            # A coasting track's score fades, so that the evaluation ranks it below fresh ones.
            "tracking_score": np.array([t.score * 0.5**t.misses for t in tracks]),
            "tracking_name": [t.name for t in tracks],
            "state": [s for _, s, _, _ in alive],
            "detection_index": np.array([k for _, _, k, _ in alive], dtype=np.int64),
            "cost": np.array([c for _, _, _, c in alive]),
        }
        yield f, out, {"tracking_id": ended, "reason": ["max-age"] * len(ended)}


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--dataroot")
    p.add_argument("--version")
    p.add_argument("--split")
    p.add_argument("--out", default="nearest.rrd")
    p.add_argument("--label", default="nearest")
    p.add_argument("--results-out", help="also write the results file (for cbmot failures/eval --results)")
    p.add_argument("--decisions-out", help="also write the decisions file (for cbmot replay --decisions)")
    a = p.parse_args()
    inputs = {k: v for k, v in (("dataroot", a.dataroot), ("version", a.version), ("split", a.split)) if v}
    with cbmot.Recorder(a.out, label=a.label, **inputs) as rec:
        for f, tracks, ended in nearest_tracker(cbmot.read_frames(**inputs)):
            rec.log(f, tracks, deaths=ended)
    if a.results_out:
        with open(a.results_out, "w") as fh:
            json.dump(rec.results, fh)
    if a.decisions_out:
        with open(a.decisions_out, "w") as fh:
            fh.write(rec.decisions)


if __name__ == "__main__":
    main()
