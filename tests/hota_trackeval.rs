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

/// The golden of a whole evaluation: TrackEval's HOTA and Identity on the input `cbmot eval
/// --hota-input` wrote (scripts/hota_whole_eval.py), per class (and IoU threshold on KITTI).
fn whole_eval_golden(name: &str) -> Vec<Value> {
    let p = common::golden(&format!("hota/{name}"));
    let v: Value = serde_json::from_slice(&std::fs::read(&p).unwrap()).unwrap();
    v["classes"].as_array().unwrap().clone()
}

fn cbmot_bin() -> std::process::Command {
    std::process::Command::new(env!("CARGO_BIN_EXE_cbmot"))
}

fn run_ok(cmd: &mut std::process::Command) -> std::process::Output {
    let o = cmd.output().unwrap();
    assert!(o.status.success(), "{cmd:?}: {}", String::from_utf8_lossy(&o.stderr));
    o
}

/// Our value against TrackEval's for every key and class of a whole-evaluation golden.
fn compare_whole(goldens: &[Value], ours: impl Fn(&Value, &str) -> f64) {
    let mut wrong = Vec::new();
    for g in goldens {
        for (k, w) in g["metrics"].as_object().unwrap() {
            let (o, w) = (ours(g, k), w.as_f64().unwrap());
            if (o - w).abs() > 1e-9 {
                wrong.push(format!("{} {}: {k} {o} against TrackEval's {w}", g["class"], g["iou_threshold"]));
            }
        }
    }
    assert!(wrong.is_empty(), "{} differences:\n{}", wrong.len(), wrong.join("\n"));
}

/// The demo's evaluation with cbmot's defaults, with each similarity: every class's HOTA keys
/// in metrics_summary.json equal TrackEval's on the same ids and similarity matrices, and the
/// 3D IoU changes the HOTA keys only.
#[test]
fn the_demo_evaluation_is_trackevals_on_its_own_input() {
    let dir = tempfile::tempdir().unwrap();
    let tracks = dir.path().join("tracks.json");
    run_ok(cbmot_bin().args(["track", "--out"]).arg(&tracks));
    let mut summaries = Vec::new();
    for (flags, golden, similarity) in [
        (&[][..], "demo_eval.json", "center distance"),
        (&["--hota-similarity", "iou3d"][..], "demo_eval_iou3d.json", "3D IoU"),
    ] {
        let out = dir.path().join(golden);
        run_ok(cbmot_bin().args(["eval", "--results"]).arg(&tracks).arg("--eval-out").arg(&out).args(flags));
        // The devkit's file writes Python's NaN for classes without GT.
        let text = std::fs::read_to_string(out.join("metrics_summary.json")).unwrap().replace("NaN", "null");
        let summary: Value = serde_json::from_str(&text).unwrap();
        assert!(summary["hota_cfg"]["similarity"].as_str().unwrap().starts_with(similarity), "{golden}");
        let goldens = whole_eval_golden(golden);
        assert!(goldens.len() >= 5, "every class with a best-MOTA threshold");
        for g in &goldens {
            let th = summary["hota_cfg"]["thresholds"][g["class"].as_str().unwrap()].as_f64().unwrap();
            assert!((th - g["threshold"].as_f64().unwrap()).abs() < 1e-12, "{}: threshold {th}", g["class"]);
        }
        compare_whole(&goldens, |g, k| summary["label_metrics"][k][g["class"].as_str().unwrap()].as_f64().unwrap());
        summaries.push(summary);
    }
    let (a, b) = (&summaries[0], &summaries[1]);
    for k in ["amota", "mota", "ids", "fp"] {
        assert_eq!(a[k], b[k], "{k}: the devkit's keys do not depend on HOTA's similarity");
    }
    assert!(a["hota"].as_f64().unwrap() > b["hota"].as_f64().unwrap(), "3D IoU is the stricter similarity here");
    let o = cbmot_bin().args(["eval", "--kitti", "k", "--hota-similarity", "iou3d"]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("--hota-similarity applies to the nuScenes evaluation"), "{err}");
}

/// On the real KITTI data with cbmot's defaults: every row's HOTA equals TrackEval's on the same
/// input, and the boxes HOTA counts are those the CLEAR pass at the best-MOTA threshold counts
/// (GT: its GT objects; tracker: its TP and FP).
#[test]
fn the_kitti_evaluation_is_trackevals_on_its_own_input_and_counts_the_clear_boxes() {
    let Some(shared) = common::shared_data() else { return };
    let kitti = shared.join("kitti");
    let dir = tempfile::tempdir().unwrap();
    let kout = dir.path().join("kout");
    run_ok(cbmot_bin().args(["track", "--kitti"]).arg(&kitti).arg("--kitti-out").arg(&kout));
    let out = dir.path().join("eval");
    run_ok(cbmot_bin().args(["eval", "--kitti"]).arg(&kitti).arg("--results").arg(&kout).arg("--eval-out").arg(&out));
    let m: Value = serde_json::from_slice(&std::fs::read(out.join("kitti_metrics.json")).unwrap()).unwrap();
    assert_eq!(m["hota_cfg"]["similarity"], "3D IoU, as the CLEAR matching's");
    let results = m["results"].as_array().unwrap();
    let row = |g: &Value| {
        results
            .iter()
            .find(|r| r["class"] == g["class"] && r["iou_threshold"] == g["iou_threshold"])
            .unwrap_or_else(|| panic!("no row {} {}", g["class"], g["iou_threshold"]))
    };
    let goldens = whole_eval_golden("kitti_eval.json");
    assert_eq!(goldens.len(), 9, "3 classes × 3 IoU thresholds");
    compare_whole(&goldens, |g, k| row(g)["hota"][k].as_f64().unwrap());
    // `failures` prints the mean over the classes at its IoU threshold (0.25 by default).
    let o = run_ok(cbmot_bin().args(["failures", "--top", "1", "--kitti"]).arg(&kitti));
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    let at_25: Vec<&Value> = goldens.iter().filter(|g| g["iou_threshold"] == 0.25).collect();
    let mean = |k: &str| at_25.iter().map(|g| g["metrics"][k].as_f64().unwrap()).sum::<f64>() / at_25.len() as f64;
    let line = format!("DetA {:.3}, AssA {:.3}, HOTA {:.3}", mean("deta"), mean("assa"), mean("hota"));
    assert!(err.contains(&line), "{line} in\n{err}");
    for r in results {
        let (b, c) = (&r["best"], &r["hota"]["curves"]);
        let at = |f: &str, a: usize| c[f][a].as_f64().unwrap();
        let n = |f: &str| b[f].as_i64().unwrap() as f64;
        for a in [0, 9, 18] {
            assert_eq!(at("hota_tp", a) + at("hota_fn", a), n("n_gt"), "{} {}: GT", r["class"], r["iou_threshold"]);
            assert_eq!(at("hota_tp", a) + at("hota_fp", a), n("tp") - n("itp") + n("fp"), "{}: tracker", r["class"]);
        }
    }
}

/// Waymo: on the official library's golden cases with repeated ids, no-label-zone predictions
/// and sparse frames, every type's HOTA equals TrackEval's on the same input, and HOTA counts
/// the boxes the LEVEL_2 matching counts at the type's cutoff (objects; matches and FPs).
#[test]
fn the_waymo_evaluation_is_trackevals_on_its_own_input_and_counts_the_matchings_boxes() {
    for case in ["duplicates_nlz", "sparse_frames"] {
        let g = common::golden(&format!("waymo/{case}"));
        let o = run_ok(
            cbmot_bin()
                .args(["eval", "--json", "--waymo-gt"])
                .arg(g.with_file_name(format!("{case}-gt.bin")))
                .arg("--results")
                .arg(g.with_file_name(format!("{case}-pred.bin"))),
        );
        let v: Value = serde_json::from_slice(&o.stdout).unwrap();
        let goldens = whole_eval_golden(&format!("waymo_{case}.json"));
        assert_eq!(goldens.len(), 4, "{case}: every type has boxes");
        compare_whole(&goldens, |g, k| v["hota"][g["class"].as_str().unwrap()][k].as_f64().unwrap());
        let dir = tempfile::tempdir().unwrap();
        run_ok(
            cbmot_bin()
                .args(["eval", "--waymo-gt"])
                .arg(g.with_file_name(format!("{case}-gt.bin")))
                .arg("--results")
                .arg(g.with_file_name(format!("{case}-pred.bin")))
                .arg("--eval-out")
                .arg(dir.path()),
        );
        let m: Value =
            serde_json::from_slice(&std::fs::read(dir.path().join("waymo_tracking_metrics.json")).unwrap()).unwrap();
        for (t, proto) in
            [("vehicle", "VEHICLE"), ("pedestrian", "PEDESTRIAN"), ("sign", "SIGN"), ("cyclist", "CYCLIST")]
        {
            let b = &m[format!("OBJECT_TYPE_TYPE_{proto}_LEVEL_2")];
            let c = &m["hota"][t]["curves"];
            let at = |f: &str| c[f][0].as_f64().unwrap();
            let n = |f: &str| b[f].as_i64().unwrap() as f64;
            assert_eq!(at("hota_tp") + at("hota_fn"), n("objects"), "{case} {t}: GT");
            assert_eq!(at("hota_tp") + at("hota_fp"), n("matches") + n("false_positives"), "{case} {t}: predictions");
        }
    }
}

/// `cbmot hota --input FILE --out OUT`: the written result.
fn hota_command(input: &std::path::Path, dir: &std::path::Path) -> Value {
    let out = dir.join("hota-result.json");
    run_ok(cbmot_bin().args(["hota", "--input"]).arg(input).arg("--out").arg(&out));
    serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap()
}

/// Every key of every class and of both class combinations (per IoU threshold on KITTI) of
/// `cbmot hota`'s result against TrackEval's on the same file (scripts/hota_whole_eval.py).
fn hota_command_equals(ours: &Value, golden: &str) {
    let p = common::golden(&format!("hota/{golden}"));
    let want: Value = serde_json::from_slice(&std::fs::read(&p).unwrap()).unwrap();
    let same_row = |a: &Value, b: &Value, key: &str| a["iou_threshold"] == b["iou_threshold"] && a[key] == b[key];
    let mut wrong = Vec::new();
    let mut check = |at: String, o: &Value, w: &Value| {
        for (k, w) in w.as_object().unwrap() {
            let o = o[k].as_f64().unwrap_or(f64::NAN);
            // A missing value (NaN) is a difference too.
            if (o - w.as_f64().unwrap()).abs().is_nan() || (o - w.as_f64().unwrap()).abs() > 1e-9 {
                wrong.push(format!("{golden} {at}: {k} {o} against TrackEval's {w}"));
            }
        }
    };
    let (oc, wc) = (ours["classes"].as_array().unwrap(), want["classes"].as_array().unwrap());
    assert_eq!(oc.len(), wc.len(), "{golden}: classes");
    for w in wc {
        let o = oc.iter().find(|o| same_row(o, w, "class")).unwrap_or_else(|| panic!("{golden}: no row {w}"));
        assert_eq!(o["threshold"], w["threshold"], "{golden}: the class's threshold is carried");
        check(format!("{} {}", w["class"], w["iou_threshold"]), &o["metrics"], &w["metrics"]);
    }
    let (oc, wc) = (ours["combined"].as_array().unwrap(), want["combined"].as_array().unwrap());
    assert_eq!(oc.len(), wc.len(), "{golden}: one combination per IoU threshold");
    for w in wc {
        let o = oc.iter().find(|o| o["iou_threshold"] == w["iou_threshold"]).unwrap();
        for kind in ["class_averaged", "detection_averaged"] {
            check(format!("{kind} {}", w["iou_threshold"]), &o[kind], &w[kind]);
        }
    }
    assert!(wrong.is_empty(), "{} differences:\n{}", wrong.len(), wrong.join("\n"));
}

/// `cbmot hota` on the input each evaluation wrote (the demo with both similarities, two Waymo
/// cases, and KITTI val with the real data) gives TrackEval's classes and combinations.
#[test]
fn the_hota_command_is_trackevals_on_each_evaluations_input() {
    let dir = tempfile::tempdir().unwrap();
    let tracks = dir.path().join("tracks.json");
    run_ok(cbmot_bin().args(["track", "--out"]).arg(&tracks));
    let mut runs: Vec<(Vec<std::ffi::OsString>, &str)> = vec![
        (vec!["--results".into(), tracks.clone().into()], "demo_eval.json"),
        (vec!["--results".into(), tracks.into(), "--hota-similarity".into(), "iou3d".into()], "demo_eval_iou3d.json"),
    ];
    let waymo = |case: &str| {
        let g = common::golden(&format!("waymo/{case}"));
        let gt = g.with_file_name(format!("{case}-gt.bin"));
        vec!["--waymo-gt".into(), gt.into(), "--results".into(), g.with_file_name(format!("{case}-pred.bin")).into()]
    };
    runs.push((waymo("duplicates_nlz"), "waymo_duplicates_nlz.json"));
    runs.push((waymo("sparse_frames"), "waymo_sparse_frames.json"));
    if let Some(shared) = common::shared_data() {
        let kout = dir.path().join("kout");
        let kitti = shared.join("kitti");
        run_ok(cbmot_bin().args(["track", "--kitti"]).arg(&kitti).arg("--kitti-out").arg(&kout));
        runs.push((vec!["--kitti".into(), kitti.into(), "--results".into(), kout.into()], "kitti_eval.json"));
    }
    for (args, golden) in runs {
        let input = dir.path().join(format!("input-{golden}"));
        run_ok(cbmot_bin().arg("eval").args(&args).arg("--hota-input").arg(&input).arg("--json"));
        hota_command_equals(&hota_command(&input, dir.path()), golden);
    }
}

/// The hand-written and random cases as one file, each of the five golden combinations a
/// class (its frames alternately as non-zero `pairs` and as the whole `similarity` matrix):
/// every class's per-α curves and scalars, and both class combinations, equal TrackEval's.
#[test]
fn the_hota_command_is_trackevals_on_every_case_in_both_frame_forms() {
    let g = golden();
    let cases = g["cases"].as_array().unwrap();
    let groups = g["sequences_combined"].as_array().unwrap();
    let mut k = 0;
    let classes: Vec<Value> = groups
        .iter()
        .enumerate()
        .map(|(n, group)| {
            let seqs: Vec<Value> = group["members"]
                .as_array()
                .unwrap()
                .iter()
                .map(|m| {
                    let c = &cases[m.as_u64().unwrap() as usize];
                    let frames: Vec<Value> = c["frames"]
                        .as_array()
                        .unwrap()
                        .iter()
                        .map(|f| {
                            k += 1;
                            if k % 2 == 0 {
                                return f.clone();
                            }
                            let nt = f["tracker_ids"].as_array().unwrap().len();
                            let pairs: Vec<Value> = f["similarity"]
                                .as_array()
                                .unwrap()
                                .iter()
                                .enumerate()
                                .filter(|(_, v)| v.as_f64().unwrap() != 0.0)
                                .map(|(i, v)| serde_json::json!([i / nt, i % nt, v]))
                                .collect();
                            serde_json::json!({"gt_ids": f["gt_ids"], "tracker_ids": f["tracker_ids"], "pairs": pairs})
                        })
                        .collect();
                    serde_json::json!({"name": c["name"], "num_gt_ids": c["num_gt_ids"],
                        "num_tracker_ids": c["num_tracker_ids"], "frames": frames})
                })
                .collect();
            serde_json::json!({"class": format!("group {n}"), "sequences": seqs})
        })
        .collect();
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("cases.json");
    std::fs::write(&input, serde_json::to_vec(&serde_json::json!({"classes": classes})).unwrap()).unwrap();
    let ours = hota_command(&input, dir.path());
    let mut wrong = Vec::new();
    for (n, group) in groups.iter().enumerate() {
        let row = &ours["classes"][n];
        assert_eq!(row["class"], format!("group {n}"));
        assert_eq!(row["threshold"], Value::Null, "no threshold in the file");
        compare(&format!("group {n}"), row["curves"].clone(), &group["hota"], &mut wrong);
        compare(&format!("group {n}"), row["identity"].clone(), &group["identity"], &mut wrong);
    }
    // The combinations as means over α of TrackEval's curves (TrackEval's identity is scalar).
    let cc = &g["classes_combined"];
    let alpha_mean = |v: &Value| {
        let a = v.as_array().unwrap();
        a.iter().map(|x| x.as_f64().unwrap()).sum::<f64>() / a.len() as f64
    };
    for (ours_key, hota_key, ident_key) in [
        ("class_averaged", "hota_class_averaged", "identity_class_averaged"),
        ("detection_averaged", "hota_det_averaged", "identity_det_averaged"),
    ] {
        let want: serde_json::Map<String, Value> = ["HOTA", "DetA", "AssA", "LocA", "DetRe", "DetPr", "AssRe", "AssPr"]
            .iter()
            .map(|k| (k.to_string(), serde_json::json!(alpha_mean(&cc[hota_key][k]))))
            .chain(["IDF1", "IDR", "IDP"].iter().map(|k| (k.to_string(), cc[ident_key][k].clone())))
            .collect();
        compare(ours_key, ours["combined"][0][ours_key].clone(), &Value::Object(want), &mut wrong);
    }
    assert!(wrong.is_empty(), "{} differences:\n{}", wrong.len(), wrong.join("\n"));
}

/// A bad input is refused at its file and field, with nothing written; the result may not
/// replace its input.
#[test]
fn the_hota_command_refuses_a_bad_input_at_its_field_and_keeps_its_input() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("in.json");
    let text = r#"{"classes": [{"class": "car", "sequences": [{"frames": [{"gt_ids": [0], "tracker_ids": [0], "pairs": [[0, 0, 1.5]]}]}]}]}"#;
    std::fs::write(&input, text).unwrap();
    let out = dir.path().join("out.json");
    let o = cbmot_bin().args(["hota", "--input"]).arg(&input).arg("--out").arg(&out).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{err}");
    assert!(
        err.contains(
            "in.json: classes[0] (car), sequences[0], frames[0], field `pairs[0]`: similarity 1.5 is not in [0, 1]"
        ),
        "{err}"
    );
    assert!(!out.exists());
    std::fs::write(&input, text.replace("1.5", "0.5")).unwrap();
    let o = cbmot_bin().args(["hota", "--input"]).arg(&input).arg("--out").arg(&input).output().unwrap();
    assert!(!o.status.success());
    assert_eq!(std::fs::read_to_string(&input).unwrap(), text.replace("1.5", "0.5"), "the input is kept");
    let o = run_ok(cbmot_bin().args(["hota", "--input"]).arg(&input));
    let table = String::from_utf8_lossy(&o.stdout);
    assert!(table.contains("similarity not named in the file") && table.lines().count() == 5, "{table}");
}

/// Sparse, unsorted ids (renumbered by the reader; TrackEval's run took them raw, unused ids
/// included), counts past the largest id, both frame forms, empty frames and nine classes
/// (numpy's pairwise means): `cbmot hota` gives TrackEval's result (scripts/hota_renumber_case.py).
#[test]
fn the_hota_command_is_trackevals_on_sparse_unsorted_ids() {
    let dir = tempfile::tempdir().unwrap();
    let ours = hota_command(&common::golden("hota/renumbered_input.json"), dir.path());
    assert_eq!(ours["classes"].as_array().unwrap().len(), 9);
    hota_command_equals(&ours, "renumbered_eval.json");
}
