#!/usr/bin/env python3
"""Runs AB3DMOT's KITTI 3D MOT evaluator (scripts/KITTI/evaluate.py of an AB3DMOT checkout) the way
its evaluate() does, and writes every number at full precision as JSON: the golden values of
tests/kitti_eval.rs. Called by scripts/kitti_golden.sh from a scratch folder laid out as that
script expects (scripts/KITTI/label, scripts/KITTI/evaluate_tracking.seqmap.val,
results/KITTI/SHA/data_0). usage: kitti_reference_dump.py SHA IOU_THRESHOLD OUT.json
"""
import json, sys

sys.path.insert(0, 'scripts/KITTI')
import evaluate as ev  # AB3DMOT's script, from the scratch folder
import mailpy

FULL = ['MOTA', 'MOTP', 'MODA', 'MODP', 'MOTAL', 'sMOTA', 'precision', 'recall', 'F1', 'FAR', 'tp', 'fp', 'fn', 'itp',
        'ifn', 'id_switches', 'fragments', 'MT', 'PT', 'ML', 'n_gt', 'n_igt', 'n_tr', 'n_itr', 'total_cost']
CURVE = ['MOTA', 'MOTP', 'sMOTA', 'recall', 'tp', 'fp', 'fn', 'itp', 'ifn', 'id_switches', 'fragments', 'MT', 'ML', 'n_itr']


def snap(e, keys):
    return {k: getattr(e, k) for k in keys}


def main():
    sha, thres, out = sys.argv[1], float(sys.argv[2]), sys.argv[3]
    mail = mailpy.Mail("")
    res = {}
    for c in ("cyclist", "pedestrian", "car"):
        e = ev.trackingEvaluation(t_sha=sha, mail=mail, cls=c, eval_3diou=True, eval_2diou=False, num_hypo=1,
                                  thres=thres)
        if not e.loadTracker():
            continue
        e.loadGroundtruth()
        e.compute3rdPartyMetrics()
        first = snap(e, FULL)
        thresholds, recalls = e.getThresholds(e.scores, e.num_gt)
        curve = []
        best_mota, best_threshold = 0, -10000
        s_smota = s_mota = s_motp = 0
        for t, r in zip(thresholds, recalls):
            e.reset()
            e.compute3rdPartyMetrics(t, r)
            curve.append(dict(threshold=t, recall_point=r, **snap(e, CURVE)))
            s_smota += e.sMOTA
            s_mota += e.MOTA
            s_motp += e.MOTP
            if e.MOTA > best_mota:
                best_threshold, best_mota = t, e.MOTA
        e.reset()
        e.compute3rdPartyMetrics(best_threshold)
        res[c] = dict(sAMOTA=s_smota / 40.0, AMOTA=s_mota / 40.0, AMOTP=s_motp / 40.0,
                      n_gt_trajectories=e.n_gt_trajectories, n_tr_trajectories=e.n_tr_trajectories,
                      best_threshold=best_threshold, first=first, best=snap(e, FULL), curve=curve)
    with open(out, 'w') as f:
        json.dump(res, f, indent=0)


if __name__ == '__main__':
    main()
