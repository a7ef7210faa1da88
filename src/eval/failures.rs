//! The evaluation's failure cases, ranked for a person: ID switches first, then false positives
//! by score (a confident wrong box is the one to look at), then runs of misses by length. Every
//! failure event is in exactly one case (a run of misses holds one event per frame), so the
//! counts of a list are the evaluation's counts at its thresholds.

use std::collections::HashMap;

use serde::Serialize;

use super::nuscenes::{EvalResult, FailureKind, FrameEvent, THRESHOLD_METRICS};
use crate::detections::Class;

/// The kind of a failure case.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum CaseKind {
    /// An ID switch: a GT object tracked by another tracker id than before.
    Ids,
    /// A false positive: a written box that matches no GT object.
    Fp,
    /// A run of misses: a GT object not tracked in consecutive frames.
    Fn,
}

/// One failure case.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Case {
    pub kind: CaseKind,
    pub scene: String,
    /// Key frame within the scene (counted from 0) where the case starts.
    pub frame: usize,
    /// Frames it lasts (runs of misses; 1 otherwise).
    pub frames: usize,
    pub class: Class,
    /// The GT object (ID switches, misses).
    pub gt_id: Option<String>,
    /// Tracker ids involved: the previous and the new one of a switch, the false positive's.
    pub tracker_ids: Vec<u32>,
    /// The tracker box's score (ID switches, false positives).
    pub score: Option<f64>,
    /// The centre distance of the pair (ID switches).
    pub distance: Option<f64>,
    /// The score threshold of the evaluation pass that produced it.
    pub threshold: f64,
}

/// Where each evaluation sample is: its scene and its key-frame index within the scene.
pub struct SamplePlace<'a> {
    pub scene: &'a str,
    pub frame: usize,
}

fn tracker_id(s: &str) -> Option<u32> {
    s.parse().ok()
}

/// The ranked cases of per-sample failure events (`events[k]`: the events of sample `k`, in
/// frame order within each scene) at per-class `thresholds`.
pub fn cases(places: &[SamplePlace], events: &[&[FrameEvent]], thresholds: &[(Class, f64)]) -> Vec<Case> {
    let th = |c: Class| thresholds.iter().find(|x| x.0 == c).map_or(f64::NAN, |x| x.1);
    let mut ids = Vec::new();
    let mut fps = Vec::new();
    // Open runs of misses per (scene, GT object): index into `runs`, and the last frame.
    let mut open: HashMap<(&str, &str), (usize, usize)> = HashMap::new();
    let mut runs: Vec<Case> = Vec::new();
    for (place, evs) in places.iter().zip(events) {
        for e in evs.iter() {
            let base = |kind| Case {
                kind,
                scene: place.scene.to_string(),
                frame: place.frame,
                frames: 1,
                class: e.class,
                gt_id: e.gt.as_ref().map(|g| g.0.clone()),
                tracker_ids: Vec::new(),
                score: e.score,
                distance: e.distance,
                threshold: th(e.class),
            };
            match e.kind {
                FailureKind::IdSwitch => {
                    let mut c = base(CaseKind::Ids);
                    c.tracker_ids.extend(e.previous_pred.as_deref().and_then(tracker_id));
                    c.tracker_ids.extend(e.pred.as_ref().and_then(|p| tracker_id(&p.0)));
                    ids.push(c);
                }
                FailureKind::Fp => {
                    let mut c = base(CaseKind::Fp);
                    c.tracker_ids.extend(e.pred.as_ref().and_then(|p| tracker_id(&p.0)));
                    c.distance = None;
                    fps.push(c);
                }
                FailureKind::Fn => {
                    let Some((gid, _)) = &e.gt else { continue };
                    let key = (place.scene, gid.as_str());
                    match open.get_mut(&key) {
                        Some((k, last)) if *last + 1 == place.frame && runs[*k].class == e.class => {
                            runs[*k].frames += 1;
                            *last = place.frame;
                        }
                        _ => {
                            let mut c = base(CaseKind::Fn);
                            c.score = None;
                            c.distance = None;
                            open.insert(key, (runs.len(), place.frame));
                            runs.push(c);
                        }
                    }
                }
                FailureKind::Tp | FailureKind::Fragmentation => {}
            }
        }
    }
    // Stable sorts: equal keys keep frame order.
    fps.sort_by(|a, b| b.score.unwrap_or(f64::NEG_INFINITY).total_cmp(&a.score.unwrap_or(f64::NEG_INFINITY)));
    runs.sort_by_key(|r| std::cmp::Reverse(r.frames));
    ids.into_iter().chain(fps).chain(runs).collect()
}

/// Failure events of each kind the cases hold: ID switches, false positives, misses.
pub fn event_counts(cases: &[Case]) -> (usize, usize, usize) {
    let n = |k: CaseKind| cases.iter().filter(|c| c.kind == k).map(|c| c.frames).sum::<usize>();
    (n(CaseKind::Ids), n(CaseKind::Fp), n(CaseKind::Fn))
}

/// The evaluation's own ID-switch, false-positive and miss counts at the thresholds, summed over
/// the classes, where each class's threshold is a point of its curve (the best-MOTA one is).
pub fn evaluation_counts(result: &EvalResult, thresholds: &[(Class, f64)]) -> Option<(usize, usize, usize)> {
    let idx = |m: &str| THRESHOLD_METRICS.iter().position(|x| *x == m).expect("metric");
    let mut n = (0usize, 0usize, 0usize);
    for &(class, t) in thresholds {
        let cr = result.classes.iter().find(|c| c.class == class)?;
        let k = cr.confidence.iter().position(|&c| c == t)?;
        let get = |m: &str| cr.arrays[idx(m)][k] as usize;
        n.0 += get("ids");
        n.1 += get("fp");
        n.2 += get("fn");
    }
    Some(n)
}

/// The frame range a crop of the case shows: a few key frames before it to its end and after.
pub fn window(c: &Case, before: usize, after: usize) -> (usize, usize) {
    (c.frame.saturating_sub(before), c.frame + c.frames + after)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ev(
        kind: FailureKind,
        gt: Option<&str>,
        pred: Option<&str>,
        prev: Option<&str>,
        score: Option<f64>,
    ) -> FrameEvent {
        FrameEvent {
            kind,
            class: Class::Car,
            gt: gt.map(|g| (g.to_string(), [0.0, 0.0])),
            pred: pred.map(|p| (p.to_string(), [0.0, 0.0])),
            distance: pred.map(|_| 0.5),
            previous_pred: prev.map(str::to_string),
            score,
        }
    }

    #[test]
    fn ranked_switches_then_confident_false_positives_then_long_miss_runs() {
        use FailureKind::*;
        let places: Vec<SamplePlace> = (0..5).map(|f| SamplePlace { scene: "s", frame: f }).collect();
        let e = [
            vec![ev(Fn, Some("a"), None, None, None), ev(Fp, None, Some("4"), None, Some(0.3))],
            vec![ev(Fn, Some("a"), None, None, None), ev(Tp, Some("b"), Some("1"), None, Some(0.9))],
            vec![ev(Fn, Some("a"), None, None, None), ev(Fp, None, Some("5"), None, Some(0.8))],
            vec![ev(IdSwitch, Some("b"), Some("2"), Some("1"), Some(0.7)), ev(Fn, Some("c"), None, None, None)],
            vec![ev(Fn, Some("a"), None, None, None)],
        ];
        let refs: Vec<&[FrameEvent]> = e.iter().map(|v| v.as_slice()).collect();
        let c = cases(&places, &refs, &[(Class::Car, 0.25)]);
        let kinds: Vec<CaseKind> = c.iter().map(|c| c.kind).collect();
        assert_eq!(kinds, [CaseKind::Ids, CaseKind::Fp, CaseKind::Fp, CaseKind::Fn, CaseKind::Fn, CaseKind::Fn]);
        assert_eq!(c[0].tracker_ids, vec![1, 2]);
        assert_eq!((c[0].frame, c[0].threshold), (3, 0.25));
        assert_eq!(c[1].score, Some(0.8));
        // GT a: missed in frames 0-2 (one run of 3), then again in frame 4 (a new run).
        assert_eq!((c[3].gt_id.as_deref(), c[3].frame, c[3].frames), (Some("a"), 0, 3));
        assert_eq!(c[4].frames, 1);
        // Every event is counted once.
        assert_eq!(event_counts(&c), (1, 2, 5));
        assert_eq!(window(&c[3], 5, 5), (0, 8));
    }
}
