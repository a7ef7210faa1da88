//! The step trace on hand-made frames, and the tracker's invariants as property tests.

use std::collections::HashSet;

use cbmot::detections::{BoxGeom, Class, Detection, Frame};
use cbmot::tracker::config::{Choice, Matcher, Metric, Motion, Preset, TrackerConfig, UpdateFn};
use cbmot::tracker::trace::{BirthReason, DeathReason, FrameTrace, StepKind};
use cbmot::tracker::{FrameInput, Tracker};
use proptest::prelude::*;

fn det(x: f64, y: f64, class: Class, score: f64) -> Detection {
    Detection {
        geom: BoxGeom {
            translation: [x, y, 1.0],
            size: [1.9, 4.5, 1.6],
            rotation: [1.0, 0.0, 0.0, 0.0],
            velocity: [0.0, 0.0],
        },
        class,
        score,
        attribute: String::new(),
        extra: Vec::new(),
    }
}

fn frame(k: usize, first: bool, dets: Vec<Detection>) -> Frame {
    Frame {
        token: format!("t{k}"),
        timestamp: k as f64 * 0.5,
        first,
        scene: "s".into(),
        detections: dets,
        skipped_unknown: 0,
    }
}

fn step(t: &mut Tracker, k: usize, f: &Frame) -> (FrameTrace, Vec<cbmot::tracker::OutputBox>) {
    let mut tr = FrameTrace::default();
    let out = t.step(FrameInput::from_frame(k, f), Some(&mut tr));
    (tr, out)
}

#[test]
fn trace_tells_births_matches_coasting_and_deaths() {
    let mut cfg = TrackerConfig::preset(Preset::Cbmot);
    cfg.max_age = Some(3);
    let mut t = Tracker::new(cfg);
    let frames = [
        frame(0, true, vec![det(0.0, 0.0, Class::Car, 0.9), det(50.0, 0.0, Class::Car, 0.3)]),
        frame(1, false, vec![det(0.5, 0.0, Class::Car, 0.8)]),
        frame(2, false, vec![det(1.0, 0.0, Class::Car, 0.8), det(1.2, 0.0, Class::Car, 0.7)]),
        frame(3, false, vec![]),
        frame(4, true, vec![det(9.0, 9.0, Class::Pedestrian, 0.6)]),
    ];
    let (tr, out) = step(&mut t, 0, &frames[0]);
    assert_eq!(tr.births().count(), 2);
    assert!(tr.births().all(|s| matches!(s.kind, StepKind::Born { reason: BirthReason::NoTracklets, .. })));
    assert_eq!(out.iter().map(|b| b.id).collect::<Vec<_>>(), vec![1, 2]);

    let (tr, _) = step(&mut t, 1, &frames[1]);
    let m = tr.tracklets.iter().find(|s| s.id == 1).unwrap();
    match m.kind {
        StepKind::Matched { det, cost } => {
            assert_eq!(det, 0);
            assert!((cost - 0.5).abs() < 1e-6);
        }
        other => panic!("{other:?}"),
    }
    // ĉ = 0.9 − 0.2 = 0.7 (clamped path), c = 1 − (1 − 0.8)(1 − 0.7).
    assert_eq!(m.c_prev, Some(0.9));
    assert_eq!(m.c_hat, Some(0.9 - 0.2));
    assert_eq!(m.c_new, 1.0 - (1.0 - 0.8) * (1.0 - (0.9 - 0.2)));
    assert_eq!(m.s, Some(0.8));
    assert_eq!((m.active_before, m.active_after), (Some(1), 2));
    // The far-away tracklet coasts: 0.3 − 0.2, inactive (active-th 1), no candidate near it.
    let c = tr.tracklets.iter().find(|s| s.id == 2).unwrap();
    assert_eq!(c.kind, StepKind::Coasting { candidates: Some(0) });
    assert_eq!(c.c_new, 0.3 - 0.2);
    assert!(!c.output);
    assert_eq!(tr.matches, 1);
    assert_eq!(tr.candidate_pairs, 1);

    let (tr, _) = step(&mut t, 2, &frames[2]);
    // Tracklet 1 takes the first detection; the second is born though it was in the gate.
    let b = tr.births().next().unwrap();
    assert_eq!(b.id, 3);
    assert_eq!(b.kind, StepKind::Born { det: 1, reason: BirthReason::CandidatesTaken });
    // Tracklet 2: 0.1 − 0.2 ≤ dlt-th 0 → death by score.
    let d = tr.deaths().next().unwrap();
    assert_eq!((d.id, d.kind), (2, StepKind::Died { reason: DeathReason::Score, candidates: Some(0) }));

    let (tr, out) = step(&mut t, 3, &frames[3]);
    assert!(tr.wiped && out.is_empty());
    assert!(tr.deaths().all(|s| matches!(s.kind, StepKind::Died { reason: DeathReason::EmptyFrame, .. })));
    assert_eq!(tr.deaths().count(), 2);

    let (tr, out) = step(&mut t, 4, &frames[4]);
    assert!(tr.scene_reset_ids.is_empty(), "the wipe left nothing to reset");
    assert_eq!((tr.scene, out[0].id), (1, 1), "IDs restart in a new scene");
}

#[test]
fn max_age_and_scene_reset_are_reported() {
    let mut t = Tracker::new(TrackerConfig::preset(Preset::CountBased));
    let anchor = || det(100.0, 100.0, Class::Barrier, 0.9);
    let frames: Vec<Frame> = (0..5)
        .map(|k| {
            let mut d = vec![anchor()];
            if k == 0 {
                d.push(det(0.0, 0.0, Class::Car, 0.9));
            }
            frame(k, k == 0, d)
        })
        .collect();
    let mut reasons = Vec::new();
    for (k, f) in frames.iter().enumerate() {
        let (tr, _) = step(&mut t, k, f);
        reasons.extend(tr.deaths().map(|s| (k, s.id, s.kind)));
    }
    // Missed at frames 1 and 2 (age 2, 3), deleted on the third miss (max-age 3).
    assert_eq!(reasons, vec![(3, 2, StepKind::Died { reason: DeathReason::MaxAge, candidates: Some(0) })]);
    let (tr, _) = step(&mut t, 5, &frame(5, true, vec![anchor()]));
    assert_eq!(tr.scene_reset_ids, vec![1]);
}

fn arb_frames() -> impl Strategy<Value = Vec<Frame>> {
    let d = (0.0f64..12.0, 0.0f64..12.0, 0usize..3, 0.01f64..1.0)
        .prop_map(|(x, y, c, s)| det(x, y, [Class::Car, Class::Pedestrian, Class::Barrier][c], s));
    prop::collection::vec((prop::collection::vec(d, 0..8), prop::bool::weighted(0.1)), 1..25)
        .prop_map(|fs| fs.into_iter().enumerate().map(|(k, (dets, first))| frame(k, first || k == 0, dets)).collect())
}

fn arb_config() -> impl Strategy<Value = TrackerConfig> {
    (
        0usize..5,
        0.0f64..0.5,
        prop::option::of(1u32..6),
        1u32..4,
        0.0f64..0.5,
        0.3f64..1.0,
        0.0f64..0.4,
        prop::bool::ANY,
        0usize..3,
        0usize..3,
    )
        .prop_map(|(u, sigma, age, h, det_th, act, dlt, hung, motion, metric)| {
            let mut c = TrackerConfig::preset(Preset::Cbmot);
            c.update = UpdateFn::ALL[u];
            c.score_decay = sigma;
            c.max_age = age;
            c.min_hits = h;
            c.det_th = det_th;
            c.active_th = act;
            c.dlt_th = dlt;
            c.matcher = if hung { Matcher::Hungarian } else { Matcher::Greedy };
            c.motion = [Motion::Point, Motion::KfCa, Motion::KfCv][motion];
            c.metric = [Metric::Center, Metric::BevIou, Metric::Giou][metric];
            c
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn tracker_invariants(frames in arb_frames(), cfg in arb_config()) {
        let mut t = Tracker::new(cfg.clone());
        for (k, f) in frames.iter().enumerate() {
            let mut tr = FrameTrace::default();
            let out = t.step(FrameInput::from_frame(k, f), Some(&mut tr));
            // IDs are unique within a frame of a scene.
            let ids: HashSet<u32> = t.tracklets().iter().map(|x| x.id).collect();
            prop_assert_eq!(ids.len(), t.tracklets().len());
            // No coasting tracklet is kept at or below the deletion threshold.
            for x in t.tracklets() {
                if x.age > 1 {
                    prop_assert!(x.c > cfg.dlt_th, "tracklet {} kept with c = {}", x.id, x.c);
                }
                prop_assert!(cfg.max_age.is_none_or(|a| x.age <= a));
            }
            // The trace agrees with the written output, in order.
            let traced: Vec<(u32, f64)> = tr.alive().filter(|s| s.output).map(|s| (s.id, s.c_new)).collect();
            let written: Vec<(u32, f64)> = out.iter().map(|b| (b.id, b.score)).collect();
            prop_assert_eq!(traced, written);
            // Every tracklet of the new list appears in the trace exactly once.
            prop_assert_eq!(tr.alive().count(), t.tracklets().len());
            prop_assert!(tr.matches as usize <= f.detections.len());
            prop_assert_eq!(tr.births().count() + tr.matches as usize, f.detections.len());
        }
    }
}
