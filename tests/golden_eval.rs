//! The evaluator against the official devkit's outputs (tests/golden/nuscenes-eval, copied from
//! shared/golden/nuscenes-eval): counts exact, reals within 1e-6, NaN where the devkit has NaN.

mod common;

use std::path::Path;

use cbmot::data::nuscenes::load_gt;
use cbmot::eval::input::{python_json_to_strict, read_tracking_results, Coverage};
use cbmot::eval::nuscenes::{evaluate, EvalConfig, EvalResult, Interpolation};
use cbmot::eval::report::{details_json, summary_json};
use serde_json::Value;

fn read_py_json(bytes: &[u8]) -> Value {
    let strict = python_json_to_strict(bytes);
    serde_json::from_slice(strict.as_deref().unwrap_or(bytes)).unwrap()
}

fn run(dataset: &str, results: &Path, cfg: EvalConfig) -> EvalResult {
    let root = common::golden(&format!("nuscenes-eval/{dataset}"));
    let info: Value = serde_json::from_slice(&std::fs::read(root.join("synth_info.json")).unwrap()).unwrap();
    let (version, split) = (info["version"].as_str().unwrap(), info["eval_set"].as_str().unwrap());
    let gt = load_gt(&root, version, split).unwrap();
    let input = read_tracking_results(results, &gt, split, Coverage::default()).unwrap();
    let r = evaluate(&gt, &input.predictions, input.meta.clone(), &cfg);
    // The single-threaded evaluation (the sweep's) replays unchanged frames from pass to pass:
    // it must give the same bits.
    let one = evaluate(&gt, &input.predictions, input.meta, &EvalConfig { parallel: false, ..cfg });
    for (a, b) in r.classes.iter().zip(&one.classes) {
        let bits = |c: &cbmot::eval::nuscenes::ClassResult| {
            c.arrays
                .iter()
                .flatten()
                .chain(&c.summary.values())
                .chain(&c.confidence)
                .map(|v| v.to_bits())
                .collect::<Vec<_>>()
        };
        assert_eq!(bits(a), bits(b), "{dataset} {:?}: replaying evaluation differs", a.class);
        assert_eq!(a.best, b.best);
    }
    r
}

const COUNTS: [&str; 8] = ["gt", "tp", "fp", "fn", "ids", "frag", "mt", "ml"];

fn close(what: &str, ours: &Value, theirs: &Value, count: bool) {
    let num = |v: &Value| {
        if v.is_null() {
            f64::NAN
        } else {
            v.as_f64().unwrap_or_else(|| panic!("{what}: not a number: {v}"))
        }
    };
    let (a, b) = (num(ours), num(theirs));
    if b.is_nan() {
        assert!(a.is_nan(), "{what}: ours {a}, devkit NaN");
    } else if count {
        assert_eq!(a, b, "{what}: ours {a}, devkit {b}");
    } else {
        assert!((a - b).abs() <= 1e-6, "{what}: ours {a}, devkit {b}, diff {}", (a - b).abs());
    }
}

fn compare(r: &EvalResult, devkit: &Path) {
    let ours = read_py_json(summary_json(r, None).as_bytes());
    let theirs = read_py_json(&std::fs::read(devkit.join("metrics_summary.json")).unwrap());
    assert_eq!(ours["cfg"], theirs["cfg"], "cfg");
    assert_eq!(ours["meta"], theirs["meta"], "meta");
    for (m, classes) in theirs["label_metrics"].as_object().unwrap() {
        for (c, v) in classes.as_object().unwrap() {
            close(&format!("label_metrics.{m}.{c}"), &ours["label_metrics"][m][c], v, COUNTS.contains(&m.as_str()));
        }
    }
    for m in [
        "amota", "amotp", "recall", "motar", "gt", "mota", "motp", "mt", "ml", "faf", "tp", "fp", "fn", "ids", "frag",
        "tid", "lgd",
    ] {
        close(m, &ours[m], &theirs[m], COUNTS.contains(&m) && m != "gt");
    }
    let ours = read_py_json(details_json(r).as_bytes());
    let theirs = read_py_json(&std::fs::read(devkit.join("metrics_details.json")).unwrap());
    for (c, metrics) in theirs.as_object().unwrap() {
        for (m, arr) in metrics.as_object().unwrap() {
            let o = ours[c][m].as_array().unwrap_or_else(|| panic!("{c}.{m} missing"));
            let t = arr.as_array().unwrap();
            assert_eq!(o.len(), 40);
            for i in 0..40 {
                close(&format!("details.{c}.{m}[{i}]"), &o[i], &t[i], COUNTS.contains(&m.as_str()));
            }
        }
    }
}

fn dataset_case(name: &str) {
    let root = common::golden(&format!("nuscenes-eval/{name}"));
    let r = run(name, &root.join("results.json"), EvalConfig::default());
    compare(&r, &root.join("devkit"));
}

fn edge_case(name: &str, expected_from: &str) {
    let root = common::golden("nuscenes-eval/mini/edge");
    let r = run("mini", &root.join(name).join("results.json"), EvalConfig::default());
    compare(&r, &root.join(expected_from).join("devkit"));
}

#[test]
fn mini() {
    dataset_case("mini");
}
#[test]
fn minimal() {
    dataset_case("minimal");
}
#[test]
fn gaps_s5() {
    dataset_case("gaps_s5");
}
#[test]
fn noisy_s4() {
    dataset_case("noisy_s4");
}
#[test]
fn crowd_s6() {
    dataset_case("crowd_s6");
}
#[test]
fn custom_s9() {
    dataset_case("custom_s9");
}
#[test]
fn edge_noped_fewcar() {
    edge_case("noped_fewcar", "noped_fewcar");
}
#[test]
fn edge_const_score() {
    edge_case("const_score", "const_score");
}
#[test]
fn edge_perfect_dups() {
    edge_case("perfect_dups", "perfect_dups");
}
#[test]
fn edge_reused_ids() {
    edge_case("reused_ids", "reused_ids");
}
#[test]
fn edge_single_box() {
    edge_case("single_box", "single_box");
}
#[test]
fn edge_empty_evaluates_like_single_box() {
    // The devkit crashes on a file with no box; cbmot gives the worst values, which depend only on the GT.
    edge_case("empty", "single_box");
}

/// Regression values of the corrected interpolation from the evaluation specification §4.3
/// (an independent implementation; not devkit output).
#[test]
fn fixed_interpolation_regression_values() {
    let cfg = EvalConfig { interpolation: Interpolation::Linear, ..Default::default() };
    for (name, amota, ids) in [
        ("mini", 0.838725, 9.0),
        ("gaps_s5", 0.640537, 3.0),
        ("noisy_s4", 0.242335, 26.0),
        ("crowd_s6", 0.703942, 35.0),
        ("custom_s9", 0.733819, 10.0),
    ] {
        let root = common::golden(&format!("nuscenes-eval/{name}"));
        let r = run(name, &root.join("results.json"), cfg);
        assert!((r.overall.amota - amota).abs() < 5e-7, "{name}: AMOTA {}", r.overall.amota);
        assert_eq!(r.overall.ids, ids, "{name}: IDS");
        if name == "mini" {
            assert!((r.overall.amotp - 0.646572).abs() < 5e-7);
            assert!((r.overall.mota - 0.843388).abs() < 5e-7);
            assert_eq!((r.overall.tp, r.overall.fp, r.overall.fn_), (1114.0, 78.0, 109.0));
        }
    }
}
