//! The worked examples of the evaluation specification (§10), built by hand.

use cbmot::data::nuscenes::{GroundTruth, GtBox, GtSample};
use cbmot::detections::Class;
use cbmot::eval::nuscenes::{
    evaluate, EvalBox, EvalConfig, EvalResult, Predictions, ThresholdScores, THRESHOLD_METRICS,
};

fn gt_box(inst: &str, class: Class, x: f64, y: f64) -> GtBox {
    GtBox {
        instance: inst.into(),
        class,
        translation: [x, y, 0.0],
        size: [2.0, 4.0, 1.5],
        rotation: [1.0, 0.0, 0.0, 0.0],
        num_pts: 10,
    }
}

fn pred(id: u32, class: Class, x: f64, y: f64, score: f64) -> EvalBox {
    EvalBox {
        class,
        id,
        translation: [x, y, 0.0],
        size: [2.0, 4.0, 1.5],
        rotation: [1.0, 0.0, 0.0, 0.0],
        velocity: [0.0, 0.0],
        score,
        num_pts: -1,
        source: Some(0),
    }
}

/// One scene of `frames` frames at 0.5 s, ego at the origin.
fn scene(gt: Vec<Vec<GtBox>>, preds: Vec<Vec<EvalBox>>, ids: &[&str]) -> EvalResult {
    scene_with(gt, preds, ids, &EvalConfig::default())
}

fn scene_with(gt: Vec<Vec<GtBox>>, preds: Vec<Vec<EvalBox>>, ids: &[&str], cfg: &EvalConfig) -> EvalResult {
    let samples = gt
        .into_iter()
        .enumerate()
        .map(|(k, boxes)| GtSample {
            token: format!("s{k}"),
            scene: "scene-a".into(),
            timestamp_us: 1_000_000 + 500_000 * k as i64,
            ego: [0.0, 0.0, 0.0],
            boxes,
            bike_racks: Vec::new(),
        })
        .collect();
    let gt = GroundTruth { samples };
    let p = Predictions { samples: preds, ids: ids.iter().map(|s| s.to_string()).collect() };
    evaluate(&gt, &p, serde_json::json!({}), cfg)
}

fn car(r: &EvalResult) -> &cbmot::eval::nuscenes::ClassResult {
    r.classes.iter().find(|c| c.class == Class::Car).unwrap()
}

fn s(r: &EvalResult, m: &str) -> f64 {
    car(r).summary.get(m).unwrap()
}

fn arr<'a>(r: &'a EvalResult, m: &str) -> &'a [f64; 40] {
    &car(r).arrays[THRESHOLD_METRICS.iter().position(|x| *x == m).unwrap()]
}

#[test]
fn w7_one_class_end_to_end() {
    let (p_s, r_s) = ([0.9, 0.7, 0.8, 0.8], [0.2, 0.4, 0.3, 0.3]);
    let gt =
        (0..4).map(|k| vec![gt_box("A", Class::Car, k as f64, 0.0), gt_box("B", Class::Car, k as f64, 10.0)]).collect();
    let preds = (0..4)
        .map(|k| {
            let mut v = vec![
                pred(0, Class::Car, k as f64 + 0.1, 0.0, p_s[k]),
                pred(1, Class::Car, k as f64 + 0.2, 10.0, r_s[k]),
            ];
            if k == 1 || k == 2 {
                v.push(pred(2, Class::Car, k as f64, 30.0, 0.5));
            }
            v
        })
        .collect();
    let r = scene(gt, preds, &["p", "r", "f"]);
    let conf = &car(&r).confidence;
    let mut distinct: Vec<f64> = Vec::new();
    for &t in conf {
        if !distinct.contains(&t) {
            distinct.push(t);
        }
    }
    assert_eq!(distinct.len(), 7);
    // Track means: 0.3 and 0.8 up to rounding (numpy's summation order).
    assert!(conf[..17].iter().all(|&t| t == conf[0] && (t - 0.3).abs() < 1e-12));
    assert!(conf[22..].iter().all(|&t| t == conf[39] && (t - 0.8).abs() < 1e-12));
    assert!((conf[17] - 0.369231).abs() < 1e-6 && (conf[21] - 0.738462).abs() < 1e-6);
    let motar = arr(&r, "motar");
    assert!(
        motar[..17].iter().all(|&v| v == 0.75)
            && motar[17..19].iter().all(|&v| v == 0.5)
            && motar[19..].iter().all(|&v| v == 1.0)
    );
    assert!((s(&r, "amota") - 0.86875).abs() < 1e-12);
    assert!((s(&r, "amotp") - 0.12125).abs() < 1e-9);
    assert_eq!(
        (s(&r, "mota"), s(&r, "recall"), s(&r, "tp"), s(&r, "fp"), s(&r, "fn"), s(&r, "ids")),
        (0.75, 1.0, 8.0, 2.0, 0.0, 0.0)
    );
    assert_eq!(
        (s(&r, "faf"), s(&r, "mt"), s(&r, "ml"), s(&r, "frag"), s(&r, "tid"), s(&r, "lgd"), s(&r, "gt")),
        (50.0, 2.0, 0.0, 0.0, 0.0, 0.0, 8.0)
    );
    // Only car has GT: the overall values are the car values, and the other classes are NaN.
    assert_eq!(r.overall.amota, s(&r, "amota"));
    assert!(r.classes.iter().filter(|c| c.class != Class::Car).all(|c| c.summary.values().iter().all(|v| v.is_nan())));
}

#[test]
fn w8_the_ten_percent_recall_floor() {
    for (frames, finite) in [(10usize, true), (11, false)] {
        let gt = (0..frames).map(|k| vec![gt_box("A", Class::Car, k as f64, 0.0)]).collect();
        let preds =
            (0..frames).map(|k| if k == 0 { vec![pred(0, Class::Car, 0.5, 0.0, 0.6)] } else { vec![] }).collect();
        let r = scene(gt, preds, &["p"]);
        if finite {
            assert_eq!(car(&r).confidence.iter().filter(|t| !t.is_nan()).count(), 1);
            assert!((s(&r, "amota") - 0.025).abs() < 1e-12);
            assert!((s(&r, "amotp") - 1.9625).abs() < 1e-12);
            // MOTA = 1 − 9/10, which is 0.09999999999999998 in f64.
            assert!((s(&r, "mota") - 0.1).abs() < 1e-15);
            assert_eq!(
                (s(&r, "recall"), s(&r, "tp"), s(&r, "fn"), s(&r, "fp"), s(&r, "ml"), s(&r, "lgd"), s(&r, "tid")),
                (0.1, 1.0, 9.0, 0.0, 1.0, 4.5, 0.0)
            );
            assert_eq!(s(&r, "motar"), 1.0);
        } else {
            assert_eq!(
                (s(&r, "amota"), s(&r, "amotp"), s(&r, "mota"), s(&r, "recall"), s(&r, "tp"), s(&r, "fn")),
                (0.0, 2.0, 0.0, 0.0, 0.0, 11.0)
            );
            assert!(s(&r, "fp").is_nan() && s(&r, "ids").is_nan() && s(&r, "frag").is_nan());
            assert_eq!((s(&r, "ml"), s(&r, "faf"), s(&r, "tid"), s(&r, "lgd")), (1.0, 500.0, 20.0, 20.0));
            // The overall sums ignore the NaN counts.
            assert_eq!(r.overall.fp, 0.0);
        }
    }
}

#[test]
fn w9_mota_clipped_at_zero_and_first_argmax() {
    let gt = (0..10).map(|k| vec![gt_box("A", Class::Car, k as f64, 0.0)]).collect();
    let preds = (0..10)
        .map(|k| {
            let mut v = Vec::new();
            if k < 2 {
                v.push(pred(0, Class::Car, k as f64 + 0.5, 0.0, 0.6));
            }
            if k < 3 {
                v.push(pred(1, Class::Car, k as f64, 40.0, 0.9));
            }
            v
        })
        .collect();
    let r = scene(gt, preds, &["p", "f"]);
    assert_eq!(car(&r).confidence.iter().filter(|t| !t.is_nan()).count(), 5);
    assert_eq!(car(&r).best, Some(35));
    assert_eq!(
        (s(&r, "mota"), s(&r, "motar"), s(&r, "recall"), s(&r, "tp"), s(&r, "fp"), s(&r, "fn"), s(&r, "faf")),
        (0.0, 0.0, 0.2, 2.0, 3.0, 8.0, 30.0)
    );
    assert_eq!(s(&r, "amota"), 0.0);
    assert!((s(&r, "amotp") - 1.8125).abs() < 1e-12);
}

#[test]
fn w10_a_class_without_gt_is_nan_and_not_penalised() {
    let base = || -> (Vec<Vec<GtBox>>, Vec<Vec<EvalBox>>) {
        let gt = (0..4).map(|k| vec![gt_box("A", Class::Car, k as f64, 0.0)]).collect();
        let preds = (0..4).map(|k| vec![pred(0, Class::Car, k as f64 + 0.1, 0.0, 0.7)]).collect();
        (gt, preds)
    };
    let (g, p) = base();
    let a = scene(g, p, &["p"]);
    let (g, mut p) = base();
    for (k, f) in p.iter_mut().enumerate() {
        f.push(pred(1, Class::Trailer, k as f64, 5.0, 0.9));
    }
    let b = scene(g, p, &["p", "t"]);
    assert_eq!(a.overall.values().map(|v| v.to_bits()), b.overall.values().map(|v| v.to_bits()));
    let trailer = b.classes.iter().find(|c| c.class == Class::Trailer).unwrap();
    assert!(trailer.summary.values().iter().all(|v| v.is_nan()));
}

/// §5.3: the devkit takes the score of every prediction whose ID is matched in the frame, so a
/// second box with a matched box's ID counts as a match when the recall thresholds are set.
#[test]
fn an_id_on_two_boxes_counts_twice_in_the_devkit_thresholds() {
    // GT A and B in 4 frames; one prediction on A, and a far-away second box with A's
    // prediction's ID (id 0) or, in the control, its own ID (id 1).
    let gt = || (0..4).map(|k| vec![gt_box("A", Class::Car, k as f64, 0.0), gt_box("B", Class::Car, k as f64, 10.0)]);
    let preds = |second: u32| {
        (0..4)
            .map(|k| vec![pred(0, Class::Car, k as f64, 0.0, 0.9), pred(second, Class::Car, k as f64, 30.0, 0.9)])
            .collect::<Vec<_>>()
    };
    let once = EvalConfig { threshold_scores: ThresholdScores::MatchedBoxes, ..EvalConfig::default() };
    let finite = |r: &EvalResult| car(r).confidence.iter().filter(|t| !t.is_nan()).count();
    let devkit = scene(gt().collect(), preds(0), &["p"]);
    let counted_once = scene_with(gt().collect(), preds(0), &["p"], &once);
    // Devkit: 8 scores for 8 GT boxes, so every recall level up to 1.0 has a threshold; each
    // matched box once: 4 scores, recall 0.5 at most (levels 0.1 … 0.492, 18 of 40).
    assert_eq!(car(&devkit).double_counted, 4);
    assert!(!car(&devkit).devkit_asserts, "8 scores for 8 GT boxes: the devkit's limit, not past it");
    assert_eq!(finite(&devkit), 40);
    assert_eq!(finite(&counted_once), 18);
    assert_eq!(car(&counted_once).double_counted, 4);
    // Without B, 8 scores for 4 GT boxes: the devkit's assert would stop it; cbmot evaluates.
    let gt_a = || (0..4).map(|k| vec![gt_box("A", Class::Car, k as f64, 0.0)]).collect();
    let past = scene(gt_a(), preds(0), &["p"]);
    assert!(car(&past).devkit_asserts);
    assert_eq!(finite(&past), 40);
    assert!(cbmot::eval::report::double_count_note(&past).is_some_and(|n| n.contains("for car they make more scores")));
    // Same boxes, unique IDs: nothing is counted twice and the two modes agree.
    let unique = scene(gt().collect(), preds(1), &["p", "q"]);
    let unique_once = scene_with(gt().collect(), preds(1), &["p", "q"], &once);
    assert_eq!(car(&unique).double_counted, 0);
    assert_eq!(finite(&unique), 18);
    assert_eq!(car(&unique).confidence.map(f64::to_bits), car(&unique_once).confidence.map(f64::to_bits));
    assert_eq!(s(&unique, "amota").to_bits(), s(&unique_once, "amota").to_bits());
}
