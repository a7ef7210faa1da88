#!/usr/bin/env python3
"""Times the Python package over a dataroot (run by `scripts/bench.py python` in a venv with
cbmot installed): reading the frames into arrays (cbmot.read_frames), a loop of Tracker.step
over them (the arrays converted into the core and the written boxes back into numpy arrays:
the binding's cost), and, separately, the user's cost of building the same arrays in pure
Python from the parsed detections file. Prints one JSON line of seconds."""
import json
import os
import sys
import time
from collections import defaultdict

import numpy as np

import cbmot


def main():
    root = sys.argv[1]
    t0 = time.perf_counter()
    frames = cbmot.read_frames(dataroot=root)
    t_read = time.perf_counter() - t0

    t = cbmot.Tracker()
    t0 = time.perf_counter()
    outputs = [t.step(**f["detections"], timestamp=f["timestamp"], first=f["first"]) for f in frames]
    t_step = time.perf_counter() - t0
    boxes = sum(len(o["tracking_id"]) for o in outputs)
    del outputs

    t = cbmot.Tracker(trace=False)
    t0 = time.perf_counter()
    for f in frames:
        t.step(**f["detections"], timestamp=f["timestamp"], first=f["first"])
    t_no_trace = time.perf_counter() - t0

    # The user's cost: the detections file parsed with json and each frame's arrays built.
    t0 = time.perf_counter()
    with open(os.path.join(root, "detections.json")) as fh:
        dets = json.load(fh)["results"]
    t_json = time.perf_counter() - t0
    t0 = time.perf_counter()
    n = 0
    for f in frames:
        col = defaultdict(list)
        for b in dets.get(f["token"], []):
            for k in ("translation", "size", "rotation", "velocity"):
                col[k].append(b[k])
            col["score"].append(b["detection_score"])
            col["name"].append(b["detection_name"])
        arrays = [np.asarray(col[k], dtype=np.float64) for k in ("translation", "size", "rotation", "velocity", "score")]
        n += len(arrays[0])
    t_build = time.perf_counter() - t0
    print(json.dumps({"frames": len(frames), "boxes": boxes, "detections": n, "read_frames": t_read,
                      "step_loop": t_step, "step_loop_no_trace": t_no_trace, "json_load": t_json, "build_arrays": t_build}))


if __name__ == "__main__":
    main()
