#!/usr/bin/env python3
"""Where one run's AMOTA differs from another's, by recall level.

Usage: python3 scripts/amota_levels.py A/metrics_details.json B/metrics_details.json

AMOTA is, per class, the mean MOTAR over the recall levels from 0.1 up; a level the run's scores
do not reach counts 0. For each class this splits A − B into what each run gains from levels only
it reaches and what A leads by at the levels both reach, and prints the same split of the
overall AMOTA (the mean over classes). The metrics_details.json files are what `cbmot eval`
(and `--eval-out`) and the devkit write.
"""
import json
import math
import sys

LOWEST = 0.1 - 1e-9


def levels(cls):
    """MOTAR per recall level from 0.1 up (NaN for a level not reached)."""
    return [m for r, m in zip(cls["recall_hypo"], cls["motar"]) if r >= LOWEST]


def split(a, b):
    """(AMOTA A, AMOTA B, A's gain from levels only A reaches, B's from levels only B reaches,
    A − B at levels both reach), all divided by the number of levels."""
    la, lb = levels(a), levels(b)
    n = len(la)
    only_a = sum(x for x, y in zip(la, lb) if not math.isnan(x) and math.isnan(y)) / n
    only_b = sum(y for x, y in zip(la, lb) if math.isnan(x) and not math.isnan(y)) / n
    common = sum(x - y for x, y in zip(la, lb) if not (math.isnan(x) or math.isnan(y))) / n
    amota = lambda ls: sum(0.0 if math.isnan(x) else x for x in ls) / n
    return amota(la), amota(lb), only_a, only_b, common


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    a, b = (json.load(open(p)) for p in sys.argv[1:3])
    rows = {c: split(a[c], b[c]) for c in a if c in b}
    print(f"{'class':12} {'AMOTA A':>8} {'AMOTA B':>8} {'A-B':>8} {'only A':>8} {'only B':>8} {'common':>8}")
    for c, (x, y, oa, ob, common) in rows.items():
        print(f"{c:12} {x:8.4f} {y:8.4f} {x - y:+8.4f} {oa:8.4f} {ob:8.4f} {common:+8.4f}")
    k = len(rows)
    tot = [sum(r[i] for r in rows.values()) / k for i in range(5)]
    print(f"{'overall':12} {tot[0]:8.4f} {tot[1]:8.4f} {tot[0] - tot[1]:+8.4f} {tot[2]:8.4f} {tot[3]:8.4f} {tot[4]:+8.4f}")
    print("only A / only B: MOTAR of the levels only that run reaches; common: A's lead where both do")


if __name__ == "__main__":
    main()
