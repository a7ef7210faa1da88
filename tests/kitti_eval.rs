//! The KITTI 3D MOT evaluation against AB3DMOT's own evaluator (scripts/KITTI/evaluate.py, run by
//! scripts/kitti_golden.sh): every count exactly, the ratios to 1e-9 (the script's areas come
//! from qhull and its corners from a BLAS product), on every recall point, every class and the
//! three IoU thresholds. The synthetic case runs everywhere; the val-split runs of two trackers
//! run on the licensed data.

mod common;

use cbmot::data::kitti::KittiRoot;
use cbmot::eval::kitti::{eval_inputs, Results};
use cbmot::eval::kitti::{evaluate, EvalClass, KittiEval};
use cbmot::tracker::Choice;
use serde_json::Value;

const THRESHOLDS: [f64; 3] = [0.25, 0.5, 0.7];

/// Reference name → cbmot's field name.
const KEYS: [(&str, &str); 25] = [
    ("MOTA", "mota"),
    ("MOTP", "motp"),
    ("MODA", "moda"),
    ("MODP", "modp"),
    ("MOTAL", "motal"),
    ("sMOTA", "smota"),
    ("precision", "precision"),
    ("recall", "recall"),
    ("F1", "f1"),
    ("FAR", "far"),
    ("tp", "tp"),
    ("fp", "fp"),
    ("fn", "fn_"),
    ("itp", "itp"),
    ("ifn", "ifn"),
    ("id_switches", "id_switches"),
    ("fragments", "fragments"),
    ("MT", "mt"),
    ("PT", "pt"),
    ("ML", "ml"),
    ("n_gt", "n_gt"),
    ("n_igt", "n_igt"),
    ("n_tr", "n_tr"),
    ("n_itr", "n_itr"),
    ("total_cost", "total_cost"),
];

fn close(a: f64, b: f64) -> bool {
    a == b || (a - b).abs() <= 1e-9
}

/// Compares the fields the reference has (a curve point holds a subset).
fn compare_metrics(at: &str, reference: &Value, ours: &Value, failures: &mut Vec<String>) {
    for (rk, ok) in KEYS {
        let Some(r) = reference.get(rk) else { continue };
        let o = &ours[ok];
        let same = match (r.as_i64(), r.is_f64()) {
            // Integers are counts (MT/PT/ML are integer 0 only when there are no trajectories).
            (Some(ri), false) => o.as_i64() == Some(ri) || o.as_f64() == Some(ri as f64),
            _ => close(r.as_f64().unwrap(), o.as_f64().unwrap_or(f64::NAN)),
        };
        if !same {
            failures.push(format!("{at} {rk}: reference {r}, cbmot {o}"));
        }
    }
}

fn compare(case: &str, ours: &KittiEval, failures: &mut Vec<String>) {
    let dir = common::golden(&format!("kitti-eval/{case}"));
    for t in THRESHOLDS {
        let text = std::fs::read_to_string(dir.join(format!("reference_{t}.json"))).unwrap();
        let reference: Value = serde_json::from_str(&text).unwrap();
        let classes = reference.as_object().unwrap();
        let evaluated = ours.results.iter().filter(|r| r.iou_threshold == t).count();
        assert_eq!(evaluated, classes.len(), "{case}@{t}: classes evaluated");
        for (name, r) in classes {
            let o = ours
                .results
                .iter()
                .find(|x| x.class.name() == name && x.iou_threshold == t)
                .unwrap_or_else(|| panic!("{case}: no {name}@{t}"));
            let ov = serde_json::to_value(o).unwrap();
            let at = format!("{case} {name}@{t}");
            for (rk, ok) in [("sAMOTA", "samota"), ("AMOTA", "amota"), ("AMOTP", "amotp")] {
                if !close(r[rk].as_f64().unwrap(), ov[ok].as_f64().unwrap()) {
                    failures.push(format!("{at} {rk}: reference {}, cbmot {}", r[rk], ov[ok]));
                }
            }
            for k in ["n_gt_trajectories", "n_tr_trajectories", "best_threshold"] {
                if r[k].as_f64() != ov[k].as_f64() {
                    failures.push(format!("{at} {k}: reference {}, cbmot {}", r[k], ov[k]));
                }
            }
            compare_metrics(&format!("{at} unthresholded"), &r["first"], &ov["unthresholded"], failures);
            compare_metrics(&format!("{at} best"), &r["best"], &ov["best"], failures);
            let (rc, oc) = (r["curve"].as_array().unwrap(), ov["curve"].as_array().unwrap());
            if rc.len() != oc.len() {
                failures.push(format!("{at}: {} recall points, cbmot {}", rc.len(), oc.len()));
                continue;
            }
            for (i, (p, q)) in rc.iter().zip(oc).enumerate() {
                if p["threshold"].as_f64() != q["threshold"].as_f64()
                    || p["recall_point"].as_f64() != q["recall"].as_f64()
                {
                    failures.push(format!("{at} point {i}: threshold/recall {p} vs {q}"));
                }
                compare_metrics(&format!("{at} point {i}"), p, &q["metrics"], failures);
            }
        }
    }
}

fn assert_none(failures: Vec<String>) {
    assert!(failures.is_empty(), "{} differences:\n{}", failures.len(), failures[..failures.len().min(20)].join("\n"));
}

#[test]
fn synthetic_case_matches_the_reference_evaluator() {
    let case = common::kitti_synth_case();
    let dir = case.path().to_path_buf();
    let root = KittiRoot::new(dir.clone(), "");
    let seqs = root.sequences("val").unwrap();
    assert_eq!(seqs, ["0000", "0003"]);
    let results = dir.join("results");
    let inputs = eval_inputs(&root, &seqs, Results::Dir(&results)).unwrap();
    let ours = evaluate(&inputs, &EvalClass::ALL, &THRESHOLDS, false);
    // The case exercises the ignore rules: ignored TPs, FNs and tracker boxes, ID switches.
    let car = ours.results.iter().find(|r| r.class == EvalClass::Car && r.iou_threshold == 0.25).unwrap();
    let u = &car.unthresholded;
    assert!(u.itp > 0 && u.ifn > 0 && u.n_itr > 0 && u.id_switches > 0 && u.fragments > 0, "{u:?}");
    let mut failures = Vec::new();
    compare("synth", &ours, &mut failures);
    assert_none(failures);
}

/// The tracker runs of the val-split goldens; scripts/kitti_golden.sh runs the same flags.
const KITTI_RUNS: [(&str, &[&str]); 2] = [
    ("val-ab3dmot", &["--preset", "ab3dmot"]),
    (
        "val-confidence",
        &[
            "--preset",
            "ab3dmot",
            "--score-transform",
            "sigmoid",
            "--lifecycle",
            "both",
            "--score-decay",
            "0.1",
            "--update",
            "multiplication",
            "--max-age",
            "40",
        ],
    ),
];

fn cbmot(args: &[&str]) -> std::process::Output {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_cbmot")).args(args).output().unwrap();
    assert!(out.status.success(), "cbmot {args:?}: {}", String::from_utf8_lossy(&out.stderr));
    out
}

#[test]
fn val_split_runs_match_the_reference_evaluator() {
    let Some(data) = common::shared_data() else { return };
    let kitti = data.join("kitti");
    let root = KittiRoot::new(kitti.clone(), "pointrcnn");
    let seqs = root.sequences("val").unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let mut failures = Vec::new();
    for (case, flags) in KITTI_RUNS {
        let out = tmp.path().join(case);
        let evald = tmp.path().join(format!("{case}-eval"));
        let (o, e) = (out.to_str().unwrap(), evald.to_str().unwrap());
        let mut args = vec!["track", "-q", "--kitti", kitti.to_str().unwrap()];
        args.extend_from_slice(flags);
        args.extend_from_slice(&["--kitti-out", o, "--eval", "--json", "--eval-out", e]);
        cbmot(&args);
        let ours =
            evaluate(&eval_inputs(&root, &seqs, Results::Dir(&out)).unwrap(), &EvalClass::ALL, &THRESHOLDS, true);
        // `track --eval` evaluates in memory what it writes: the same numbers as the files.
        let in_memory: Value =
            serde_json::from_slice(&std::fs::read(evald.join("kitti_metrics.json")).unwrap()).unwrap();
        assert_eq!(
            in_memory,
            cbmot::session::run::kitti_json(&ours, true),
            "{case}: track --eval vs the written files"
        );
        let before = failures.len();
        compare(case, &ours, &mut failures);
        if failures.len() > before && failures[before].contains("n_tr") {
            failures.push(format!(
                "{case}: the tracker's KITTI output changed; if that is intended, regenerate the goldens \
                 with scripts/kitti_golden.sh"
            ));
        }
    }
    assert_none(failures);
}

#[test]
fn eval_kitti_names_a_missing_results_file() {
    let case = common::kitti_synth_case();
    let dir = case.path();
    let tmp = tempfile::tempdir().unwrap();
    std::fs::copy(dir.join("results/0000.txt"), tmp.path().join("0000.txt")).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_cbmot"))
        .args(["eval", "--kitti", dir.to_str().unwrap(), "--results", tmp.path().to_str().unwrap()])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("0003.txt") && err.contains("no results for sequence 0003"), "{err}");
}

/// Rows without a 2D box (-1 -1 -1 -1, as a tracker that keeps only 3D boxes writes them) are
/// under 25 px high, so the evaluation never counts them as false positives: said, with the
/// count, and the numbers are the reference's rule (fewer false positives than with the boxes).
#[test]
fn eval_kitti_warns_of_rows_without_a_2d_box() {
    let case = common::kitti_synth_case();
    let dir = case.path();
    let tmp = tempfile::tempdir().unwrap();
    let mut blanked = 0;
    for seq in ["0000", "0003"] {
        let text = std::fs::read_to_string(dir.join(format!("results/{seq}.txt"))).unwrap();
        let rows: Vec<String> = text
            .lines()
            .map(|l| {
                let mut c: Vec<&str> = l.split_whitespace().collect();
                c[6..10].copy_from_slice(&["-1", "-1", "-1", "-1"]);
                blanked += 1;
                c.join(" ")
            })
            .collect();
        std::fs::write(tmp.path().join(format!("{seq}.txt")), rows.join("\n") + "\n").unwrap();
    }
    let eval = |results: &std::path::Path| {
        let out = cbmot(&["eval", "--kitti", dir.to_str().unwrap(), "--results", results.to_str().unwrap(), "--json"]);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let v: Value = serde_json::from_slice(&out.stdout).unwrap();
        let fp: i64 = v["results"].as_array().unwrap().iter().map(|r| r["best"]["fp"].as_i64().unwrap()).sum();
        (fp, String::from_utf8_lossy(&out.stderr).to_string())
    };
    let (fp, err) = eval(tmp.path());
    assert!(err.contains(&format!("warning: {blanked} tracker rows have no 2D box (-1 -1 -1 -1)")), "{err}");
    let (fp_boxes, err_boxes) = eval(&dir.join("results"));
    assert!(!err_boxes.contains("no 2D box"), "{err_boxes}");
    assert!(fp == 0 && fp_boxes > 0, "{fp} false positives without 2D boxes, {fp_boxes} with");
}
