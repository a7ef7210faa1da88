//! The evaluation's input rules: sample coverage, box limits, classes, Python NaN tokens.

mod common;

use cbmot::data::nuscenes::load_gt;
use cbmot::eval::input::{read_tracking_results, Coverage};
use serde_json::{json, Value};

fn results_for(tokens: &[String], f: impl Fn(usize) -> Vec<Value>) -> Value {
    let mut m = serde_json::Map::new();
    for (k, t) in tokens.iter().enumerate() {
        m.insert(t.clone(), Value::Array(f(k)));
    }
    json!({"meta": {"use_lidar": true}, "results": m})
}

fn pbox(token: &str, name: &str) -> Value {
    json!({"sample_token": token, "translation": [1.0, 2.0, 0.0], "size": [2.0, 4.0, 1.5], "rotation": [1.0, 0.0, 0.0, 0.0],
           "velocity": [0.0, 0.0], "tracking_id": "1", "tracking_name": name, "tracking_score": 0.5})
}

#[test]
fn predefined_split_needs_exact_coverage() {
    let root = common::golden("nuscenes-eval/minimal");
    let gt = load_gt(&root, "v1.0-mini", "mini_val").unwrap();
    let tokens: Vec<String> = gt.samples.iter().map(|s| s.token.clone()).collect();
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("r.json");

    std::fs::write(&p, results_for(&tokens[1..], |_| vec![]).to_string()).unwrap();
    let e = read_tracking_results(&p, &gt, "mini_val", Coverage::default()).err().unwrap().to_string();
    assert!(e.contains("1 of the 80 samples of split \"mini_val\" have no entry") && e.contains(&tokens[0]), "{e}");
    let ok = read_tracking_results(&p, &gt, "mini_val", Coverage { lenient: true }).unwrap();
    assert_eq!(ok.warnings.len(), 2, "{:?}", ok.warnings); // missing sample, no box at all

    let mut extra = tokens.clone();
    extra.push("not-a-sample".into());
    std::fs::write(&p, results_for(&extra, |_| vec![]).to_string()).unwrap();
    let e = read_tracking_results(&p, &gt, "mini_val", Coverage::default()).err().unwrap().to_string();
    assert!(e.contains("1 sample token is not in split") && e.contains("not-a-sample"), "{e}");

    std::fs::write(
        &p,
        results_for(&tokens, |k| if k == 3 { vec![pbox(&tokens[3], "barrier")] } else { vec![] }).to_string(),
    )
    .unwrap();
    let e = read_tracking_results(&p, &gt, "mini_val", Coverage::default()).err().unwrap().to_string();
    assert!(e.contains(&format!("sample {}, record 0, field `tracking_name`", tokens[3])), "{e}");

    std::fs::write(
        &p,
        results_for(&tokens, |k| if k == 0 { vec![pbox(&tokens[0], "car"); 501] } else { vec![] }).to_string(),
    )
    .unwrap();
    let e = read_tracking_results(&p, &gt, "mini_val", Coverage::default()).err().unwrap().to_string();
    assert!(e.contains("has 501 boxes, more than the 500 allowed"), "{e}");
}

#[test]
fn custom_split_ignores_extra_samples_and_python_nan_is_read() {
    let root = common::golden("nuscenes-eval/custom_s9");
    let gt = load_gt(&root, "v0-synthetic", "my_split").unwrap();
    let mut tokens: Vec<String> = gt.samples.iter().map(|s| s.token.clone()).collect();
    tokens.push("extra".into());
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("r.json");
    let text = results_for(&tokens, |k| if k == 0 { vec![pbox(&tokens[0], "car")] } else { vec![] })
        .to_string()
        .replace("\"velocity\":[0.0,0.0]", "\"velocity\":[NaN,NaN]");
    assert!(text.contains("NaN"));
    std::fs::write(&p, text).unwrap();
    let r = read_tracking_results(&p, &gt, "my_split", Coverage::default()).unwrap();
    assert!(r.predictions.samples[0][0].velocity[0].is_nan());
    assert_eq!(r.predictions.samples.len(), 90);
}
