#!/usr/bin/env python3
"""Writes a small synthetic KITTI tracking case (labels, a seqmap, tracker results) that exercises
every rule of the KITTI 3D MOT evaluation: neighbour classes (Van, Person_sitting), DontCare
regions, truncation and occlusion, boxes under 25 px, ID switches, fragmentations, false
positives, and tracks whose average score falls between recall thresholds.

usage: scripts/kitti_synth_case.py OUT_DIR   (writes OUT_DIR/label_02/, OUT_DIR/results/,
OUT_DIR/evaluate_tracking.seqmap.val). tests/kitti_eval.rs and scripts/kitti_golden.sh run it
into a temporary folder; tests/golden/kitti-eval/synth/ holds only the reference numbers.
"""
import math, os, random, sys

out = sys.argv[1]
rng = random.Random(20261215)
seqs = {"0000": 60, "0003": 45}
kinds = ["Car", "Car", "Car", "Van", "Pedestrian", "Pedestrian", "Person_sitting", "Cyclist", "Truck"]
dims = {"Car": (1.5, 1.6, 4.0), "Van": (2.0, 1.9, 5.0), "Truck": (3.0, 2.5, 8.0), "Pedestrian": (1.75, 0.6, 0.8),
        "Person_sitting": (1.2, 0.6, 0.8), "Cyclist": (1.7, 0.6, 1.8)}

def fmt(v):
    return "%.6f" % v

os.makedirs(os.path.join(out, "label_02"), exist_ok=True)
os.makedirs(os.path.join(out, "results"), exist_ok=True)
with open(os.path.join(out, "evaluate_tracking.seqmap.val"), "w") as f:
    for s, n in seqs.items():
        f.write("%s empty 000000 %06d\n" % (s, n - 1))

for s, n in seqs.items():
    objs = []
    for k in range(14):
        kind = kinds[k % len(kinds)]
        h, w, l = dims[kind]
        start = rng.randrange(0, n - 10)
        objs.append(dict(id=k, kind=kind, h=h, w=w, l=l, x=rng.uniform(-12, 12), z=rng.uniform(6, 45),
                         vx=rng.uniform(-0.15, 0.15), vz=rng.uniform(-0.4, 0.4), ry=rng.uniform(-math.pi, math.pi),
                         start=start, end=min(n, start + rng.randrange(8, 40))))
    labels, results = [], []
    next_tid = 100
    tid_of = {}
    for fr in range(n):
        # Two DontCare regions per frame.
        for d in range(2):
            x1 = 100 + 400 * d + 5 * math.sin(fr / 5.0)
            labels.append("%d -1 DontCare -1 -1 -10 %.2f 150.00 %.2f 230.00 -1000 -1000 -1000 -10 -10 -10 -10" %
                          (fr, x1, x1 + 120))
        for o in objs:
            if not (o["start"] <= fr < o["end"]):
                continue
            t = fr - o["start"]
            x, z = o["x"] + o["vx"] * t, o["z"] + o["vz"] * t
            y = 1.7
            # 2D box: a pinhole-ish projection, so far objects are small (some under 25 px).
            u = 620 + 720 * x / z
            ph = 720 * o["h"] / z
            pw = 720 * o["l"] / z
            box = (u - pw / 2, 200 - ph / 2, u + pw / 2, 200 + ph / 2)
            trunc = 1 if rng.random() < 0.08 else 0
            occ = rng.choice([0, 0, 0, 1, 2, 3]) if rng.random() < 0.3 else 0
            labels.append("%d %d %s %d %d %s %.2f %.2f %.2f %.2f %s %s %s %s %s %s %s" % (
                fr, o["id"], o["kind"], trunc, occ, fmt(-1.0), box[0], box[1], box[2], box[3],
                fmt(o["h"]), fmt(o["w"]), fmt(o["l"]), fmt(x), fmt(y), fmt(z), fmt(o["ry"])))
            # Tracker: misses, ID switches mid-track, noisy boxes, per-track score level.
            if rng.random() < 0.12:
                continue
            key = o["id"]
            if key not in tid_of or (t > 0 and rng.random() < 0.04):
                tid_of[key] = next_tid
                next_tid += 1
            tid = tid_of[key]
            level = 0.3 + 0.7 * ((tid * 37) % 11) / 10.0
            noise = lambda s: rng.gauss(0, s)
            kind = o["kind"] if o["kind"] != "Truck" else "Car"
            results.append("%d %d %s -1 -1 -10 %.4f %.4f %.4f %.4f %s %s %s %s %s %s %s %s" % (
                fr, tid, kind, box[0], box[1], box[2], box[3], fmt(o["h"] + noise(0.05)), fmt(o["w"] + noise(0.05)),
                fmt(o["l"] + noise(0.1)), fmt(x + noise(0.25)), fmt(y + noise(0.05)), fmt(z + noise(0.3)),
                fmt(o["ry"] + noise(0.05)), fmt(min(1.0, max(0.0, level + noise(0.05))))))
        # False positives, some inside the DontCare regions.
        for k in range(rng.randrange(0, 3)):
            kind = rng.choice(["Car", "Pedestrian", "Cyclist"])
            h, w, l = dims[kind]
            z = rng.uniform(6, 40)
            u = rng.choice([160, 560, rng.uniform(0, 1200)])
            ph = max(30, 720 * h / z)
            results.append("%d %d %s -1 -1 -10 %.4f %.4f %.4f %.4f %s %s %s %s %s %s %s %s" % (
                fr, next_tid, kind, u - 20, 200 - ph / 2, u + 20, 200 + ph / 2, fmt(h), fmt(w), fmt(l),
                fmt(rng.uniform(-12, 12)), fmt(1.7), fmt(z), fmt(rng.uniform(-3, 3)), fmt(rng.uniform(0.05, 0.6))))
            next_tid += 1
    with open(os.path.join(out, "label_02", s + ".txt"), "w") as f:
        f.write("\n".join(labels) + "\n")
    with open(os.path.join(out, "results", s + ".txt"), "w") as f:
        f.write("\n".join(results) + "\n")
