//! HOTA and the identity metrics against TrackEval (the `trackeval` package, run by
//! scripts/hota_goldens.py): every field of every case, sequence combination and class
//! combination, to 1e-9 (docs/spec/hota.md).

use cbmot::eval::hota::{self, Frame, Hota, Identity, Sequence};
use serde_json::Value;

mod common;

fn golden() -> Value {
    let p = common::golden("hota/trackeval_cases.json");
    serde_json::from_slice(&std::fs::read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))).unwrap()
}

fn sequence(c: &Value) -> Sequence {
    let ids =
        |v: &Value| -> Vec<usize> { v.as_array().unwrap().iter().map(|x| x.as_u64().unwrap() as usize).collect() };
    Sequence {
        num_gt_ids: c["num_gt_ids"].as_u64().unwrap() as usize,
        num_tracker_ids: c["num_tracker_ids"].as_u64().unwrap() as usize,
        frames: c["frames"]
            .as_array()
            .unwrap()
            .iter()
            .map(|f| {
                let sim: Vec<f64> = f["similarity"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
                Frame::dense(ids(&f["gt_ids"]), ids(&f["tracker_ids"]), &sim)
            })
            .collect(),
    }
}

/// Every field of TrackEval's result `want` (its names, any case) against ours.
fn compare(at: &str, ours: Value, want: &Value, wrong: &mut Vec<String>) {
    let ours = ours.as_object().unwrap();
    for (k, w) in want.as_object().unwrap() {
        let Some(o) = ours.get(&k.to_lowercase()) else {
            wrong.push(format!("{at}: no field {k}"));
            continue;
        };
        let (o, w): (Vec<f64>, Vec<f64>) = match (o, w) {
            (Value::Array(a), Value::Array(b)) => {
                (a.iter().map(|x| x.as_f64().unwrap()).collect(), b.iter().map(|x| x.as_f64().unwrap()).collect())
            }
            _ => (vec![o.as_f64().unwrap()], vec![w.as_f64().unwrap()]),
        };
        if o.len() != w.len() || o.iter().zip(&w).any(|(a, b)| (a - b).abs() > 1e-9) {
            wrong.push(format!("{at}: {k}: ours {o:?}, TrackEval {w:?}"));
        }
    }
}

#[test]
fn hota_and_identity_equal_trackeval_on_every_case() {
    let g = golden();
    let alphas: Vec<f64> = g["alphas"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    assert_eq!(alphas, hota::alphas().to_vec(), "the α thresholds");
    let cases = g["cases"].as_array().unwrap();
    assert!(cases.len() >= 50);
    let mut wrong = Vec::new();
    let (mut hotas, mut idents): (Vec<Hota>, Vec<Identity>) = (Vec::new(), Vec::new());
    for c in cases {
        let s = sequence(c);
        let name = c["name"].as_str().unwrap();
        let h = hota::hota_sequence(&s);
        let i = hota::identity_sequence(&s, hota::IDENTITY_THRESHOLD);
        compare(name, serde_json::to_value(&h).unwrap(), &c["hota"], &mut wrong);
        compare(name, serde_json::to_value(&i).unwrap(), &c["identity"], &mut wrong);
        hotas.push(h);
        idents.push(i);
    }
    let (mut class_h, mut class_i) = (Vec::new(), Vec::new());
    for (k, group) in g["sequences_combined"].as_array().unwrap().iter().enumerate() {
        let members: Vec<usize> =
            group["members"].as_array().unwrap().iter().map(|x| x.as_u64().unwrap() as usize).collect();
        let h = hota::combine_sequences(&members.iter().map(|&m| hotas[m].clone()).collect::<Vec<_>>());
        let i = hota::identity_combine(&members.iter().map(|&m| idents[m].clone()).collect::<Vec<_>>());
        compare(&format!("group {k}"), serde_json::to_value(&h).unwrap(), &group["hota"], &mut wrong);
        compare(&format!("group {k}"), serde_json::to_value(&i).unwrap(), &group["identity"], &mut wrong);
        class_h.push(h);
        class_i.push(i);
    }
    let cc = &g["classes_combined"];
    let v = |x: Result<Value, serde_json::Error>| x.unwrap();
    let checks: [(&str, Value); 6] = [
        ("hota_class_averaged", v(serde_json::to_value(hota::combine_classes_class_averaged(&class_h, false)))),
        (
            "hota_class_averaged_ignore_empty",
            v(serde_json::to_value(hota::combine_classes_class_averaged(&class_h, true))),
        ),
        ("hota_det_averaged", v(serde_json::to_value(hota::combine_classes_det_averaged(&class_h)))),
        ("identity_class_averaged", v(serde_json::to_value(hota::identity_class_averaged(&class_i, false)))),
        (
            "identity_class_averaged_ignore_empty",
            v(serde_json::to_value(hota::identity_class_averaged(&class_i, true))),
        ),
        ("identity_det_averaged", v(serde_json::to_value(hota::identity_combine(&class_i)))),
    ];
    for (name, ours) in checks {
        compare(name, ours, &cc[name], &mut wrong);
    }
    assert!(wrong.is_empty(), "{} differences:\n{}", wrong.len(), wrong.join("\n"));
}
