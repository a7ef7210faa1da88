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

mod properties {
    use super::*;
    use proptest::prelude::*;

    /// A random sequence: up to 12 frames, 6 GT and 7 tracker ids, similarities of 0 (half of
    /// them), of one decimal (ties) or any value in (0, 1].
    fn sequences() -> impl Strategy<Value = Sequence> {
        let frame = (
            proptest::sample::subsequence((0..6).collect::<Vec<usize>>(), 0..=6),
            proptest::sample::subsequence((0..7).collect::<Vec<usize>>(), 0..=7),
            proptest::collection::vec((0u8..3, 0.0f64..1.0), 42),
        );
        proptest::collection::vec(frame, 1..12).prop_map(|frames| {
            let frames: Vec<Frame> = frames
                .into_iter()
                .map(|(g, t, v)| {
                    let sim: Vec<f64> = (0..g.len() * t.len())
                        .map(|k| match v[k].0 {
                            0 => 0.0,
                            1 => (v[k].1 * 10.0).ceil() / 10.0,
                            _ => v[k].1.max(1e-3),
                        })
                        .collect();
                    Frame::dense(g, t, &sim)
                })
                .collect();
            Sequence { num_gt_ids: 6, num_tracker_ids: 7, frames }
        })
    }

    /// TrackEval's identity assignment as it builds it: the (g + t)² matrices and one
    /// assignment of their sum (identity.py), for the counts.
    fn trackeval_identity_counts(s: &Sequence) -> (f64, f64) {
        let (g, t) = (s.num_gt_ids, s.num_tracker_ids);
        let (mut gc, mut tc, mut pot) = (vec![0.0; g], vec![0.0; t], vec![0.0; g * t]);
        for f in &s.frames {
            for &(i, j, sim) in &f.pairs {
                if sim >= 0.5 {
                    pot[f.gt_ids[i] * t + f.tracker_ids[j]] += 1.0;
                }
            }
            f.gt_ids.iter().for_each(|&i| gc[i] += 1.0);
            f.tracker_ids.iter().for_each(|&j| tc[j] += 1.0);
        }
        let n = g + t;
        let (mut fn_m, mut fp_m) = (vec![0.0; n * n], vec![0.0; n * n]);
        for r in 0..n {
            for c in 0..n {
                if r >= g && c < t {
                    fp_m[r * n + c] = 1e10;
                }
                if r < g && c >= t {
                    fn_m[r * n + c] = 1e10;
                }
            }
        }
        for i in 0..g {
            for c in 0..t {
                fn_m[i * n + c] = gc[i] - pot[i * t + c];
            }
            fn_m[i * n + t + i] = gc[i];
        }
        for j in 0..t {
            for r in 0..g {
                fp_m[r * n + j] = tc[j] - pot[r * t + j];
            }
            fp_m[(j + g) * n + j] = tc[j];
        }
        let cost: Vec<f64> = fn_m.iter().zip(&fp_m).map(|(a, b)| a + b).collect();
        let pairs = cbmot::assignment::linear_sum_assignment(&cost, n, n);
        (pairs.iter().map(|&(r, c)| fn_m[r * n + c]).sum(), pairs.iter().map(|&(r, c)| fp_m[r * n + c]).sum())
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

        /// HOTA's identities per α, its bounds, and the identity counts of cbmot's grouped
        /// computation against TrackEval's one assignment of the (g + t)² matrices.
        #[test]
        fn hota_holds_its_identities_and_identity_equals_trackevals_assignment(s in sequences()) {
            let h = hota::hota_sequence(&s);
            let gt_dets: usize = s.frames.iter().map(|f| f.gt_ids.len()).sum();
            let tr_dets: usize = s.frames.iter().map(|f| f.tracker_ids.len()).sum();
            for a in 0..hota::N_ALPHAS {
                for v in [h.hota[a], h.deta[a], h.assa[a], h.detre[a], h.detpr[a], h.assre[a], h.asspr[a], h.loca[a]] {
                    prop_assert!((0.0..=1.0 + 1e-12).contains(&v), "{v} at α {a}");
                }
                if gt_dets > 0 && tr_dets > 0 {
                    prop_assert!((h.hota[a] * h.hota[a] - h.deta[a] * h.assa[a]).abs() < 1e-12);
                    prop_assert_eq!(h.hota_tp[a] + h.hota_fn[a], gt_dets as f64);
                    prop_assert_eq!(h.hota_tp[a] + h.hota_fp[a], tr_dets as f64);
                }
                // A higher α never matches more.
                if a > 0 {
                    prop_assert!(h.hota_tp[a] <= h.hota_tp[a - 1]);
                }
            }
            let id = hota::identity_sequence(&s, hota::IDENTITY_THRESHOLD);
            if gt_dets > 0 && tr_dets > 0 {
                prop_assert_eq!((id.idfn, id.idfp), trackeval_identity_counts(&s));
            }
            prop_assert!(id.idtp <= gt_dets.min(tr_dets) as f64);
        }
    }
}
