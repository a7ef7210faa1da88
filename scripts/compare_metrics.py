"""Compare two nuScenes metrics_summary.json files: counts exactly, other values within 1e-6,
NaN in the same places. Usage: python scripts/compare_metrics.py OURS.json DEVKIT.json"""
import json
import math
import sys

COUNTS = {"tp", "fp", "fn", "ids", "frag", "mt", "ml"}
METRICS = ["amota", "amotp", "recall", "motar", "gt", "mota", "motp", "mt", "ml", "faf",
           "tp", "fp", "fn", "ids", "frag", "tid", "lgd"]


def same(a, b, count):
    if a is None or b is None:
        return a is None and b is None
    if math.isnan(b):
        return math.isnan(a)
    return a == b if count else abs(a - b) <= 1e-6


def main():
    ours, theirs = (json.load(open(p)) for p in sys.argv[1:3])
    bad, n = [], 0
    for m in METRICS:
        n += 1
        if not same(ours[m], theirs[m], m in COUNTS):
            bad.append(f"overall {m}: cbmot {ours[m]} devkit {theirs[m]}")
        for c, v in theirs["label_metrics"][m].items():
            n += 1
            if not same(ours["label_metrics"][m][c], v, m in COUNTS or m == "gt"):
                bad.append(f"{c} {m}: cbmot {ours['label_metrics'][m][c]} devkit {v}")
    if bad:
        sys.exit("metrics differ from the devkit:\n  " + "\n  ".join(bad))
    print(f"cbmot == devkit on {n} values (AMOTA {ours['amota']:.6f}, MOTA {ours['mota']:.6f}, IDS {ours['ids']:.0f})")


if __name__ == "__main__":
    main()
