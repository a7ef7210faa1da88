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
    /// A GT track covered by more than one tracker id: its association, whole (HOTA's AssA
    /// falls with it). Listed with `--kind assoc` only; its events are the id changes.
    Assoc,
}

impl CaseKind {
    /// Its name in keys, JSON and `--kind`: ids, fp, fn.
    pub fn name(self) -> &'static str {
        match self {
            CaseKind::Ids => "ids",
            CaseKind::Fp => "fp",
            CaseKind::Fn => "fn",
            CaseKind::Assoc => "assoc",
        }
    }
}

/// One failure case.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Case {
    pub kind: CaseKind,
    pub scene: String,
    /// Key frame within the scene (counted from 0) where the case starts.
    pub frame: usize,
    /// Frames it spans, from `frame` (a run of misses, a false track, a repeated swap).
    pub frames: usize,
    /// The failure events it holds (one per frame of a miss run or a false track, one per
    /// switch of a repeated swap).
    pub events: usize,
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
    /// What lies nearest the case's box at its first frame on the evaluation's other side
    /// (filled by the caller, which has the boxes): a localisation error is near with a low
    /// IoU, a label gap or a ghost far from anything.
    pub nearest: Option<Nearest>,
    /// An ID switch's kind, where the written boxes tell it (filled by the caller).
    pub switch: Option<SwitchKind>,
    /// An association case's accuracy: Σ n_t² / N² over the tracker ids t that covered the GT
    /// track in n_t of its N matched frames (1: one id throughout; 1/k: k ids in equal shares).
    pub assoc_accuracy: Option<f64>,
}

/// What became of an ID switch's previous track in the switch's frame, and where the new one
/// came from: the kinds of switch that call for different fixes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum SwitchKind {
    /// The previous track is written on another GT object now: two tracks exchanged objects
    /// (association between neighbours).
    Swap,
    /// The previous track is still written, on no GT object; a second track took the object
    /// (a duplicate won the match).
    Takeover,
    /// The previous track is not written, and the new one is first written in this frame: the
    /// object lost its track and got a new one (a missed association, a gate too tight).
    #[serde(rename = "re-birth")]
    Rebirth,
    /// The previous track is not written, and the new one was written before: an existing
    /// track took over the object (a duplicate taking turns, a track re-activated).
    Handover,
}

impl SwitchKind {
    pub fn name(self) -> &'static str {
        match self {
            SwitchKind::Swap => "swap",
            SwitchKind::Takeover => "takeover",
            SwitchKind::Rebirth => "re-birth",
            SwitchKind::Handover => "handover",
        }
    }

    /// What it says, for the recording's case line.
    pub fn meaning(self) -> &'static str {
        match self {
            SwitchKind::Swap => "the previous track is on another object now",
            SwitchKind::Takeover => "the previous track is still written, on no object: another took this one",
            SwitchKind::Rebirth => "the previous track is not written now, and the new one starts here",
            SwitchKind::Handover => "the previous track is not written now, and an older track took the object",
        }
    }

    /// The kind from the switch's frame: is the previous track written, is it on another GT
    /// object, and is the new track first written in this frame.
    pub fn of(previous_written: bool, previous_on_other_object: bool, new_first_written_now: bool) -> SwitchKind {
        match (previous_written, previous_on_other_object, new_first_written_now) {
            (true, true, _) => SwitchKind::Swap,
            (true, false, _) => SwitchKind::Takeover,
            (false, _, true) => SwitchKind::Rebirth,
            (false, _, false) => SwitchKind::Handover,
        }
    }
}

/// The other side of a case's box at its first frame, of its class: for a false positive the
/// nearest GT object, for a miss the nearest written box (at any score), for a switch the GT
/// object and the box that took it. BEV centre distance in metres, 3D IoU (none for a box the
/// nuScenes evaluation interpolated over a frame the tracker skipped: only its centre is known).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Nearest {
    pub distance: f64,
    pub iou: Option<f64>,
    /// The GT object (a false positive's) or the written ID (a miss's, a switch's new one).
    pub id: String,
}

impl Case {
    /// The case's key, stable across runs that list the same case and different for any other:
    /// `kind/scene/frame/GT/ids`, e.g. `ids/0013/45/0013:7/T12-T30` (`-` for no GT or no id;
    /// `prefix` names the ids: `T` tracklets, `F` fused). `--failure KEY` takes it, so a run
    /// whose flags changed the case is refused instead of cropping another case at the same rank.
    pub fn key(&self, prefix: &str) -> String {
        let kind = self.kind.name();
        let ids: Vec<String> = self.tracker_ids.iter().map(|i| format!("{prefix}{i}")).collect();
        let ids = if ids.is_empty() { "-".to_string() } else { ids.join("-") };
        format!("{kind}/{}/{}/{}/{ids}", self.scene, self.frame, self.gt_id.as_deref().unwrap_or("-"))
    }
}

/// Which case `--failure` names: its rank in the list, or its key.
#[derive(Clone, Debug, PartialEq)]
pub enum CaseRef {
    Rank(usize),
    Key(String),
}

impl std::str::FromStr for CaseRef {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        if let Ok(n) = s.parse::<usize>() {
            return if n == 0 {
                Err("counts from 1 (the first case of `cbmot failures`)".into())
            } else {
                Ok(CaseRef::Rank(n))
            };
        }
        if s.split('/').count() == 5 {
            return Ok(CaseRef::Key(s.to_string()));
        }
        Err(format!("expected a rank (1, 2, …) or a case key like ids/0013/45/0013:7/T12-T30, got {s:?}"))
    }
}

impl CaseRef {
    /// A file-name part for it: the rank, or the key with its separators as `_`.
    pub fn file_stem(&self) -> String {
        match self {
            CaseRef::Rank(n) => n.to_string(),
            CaseRef::Key(k) => k.chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' { c } else { '_' }).collect(),
        }
    }

    /// The case it names in `list` (ids written with `prefix`), or why none.
    pub fn find<'a>(&self, list: &'a [Case], prefix: &str) -> Result<(usize, &'a Case), String> {
        match self {
            CaseRef::Rank(n) => list
                .get(n - 1)
                .map(|c| (*n, c))
                .ok_or_else(|| format!("--failure {n}: the list has {} case(s) (see `cbmot failures`)", list.len())),
            CaseRef::Key(k) => {
                list.iter().enumerate().find(|(_, c)| &c.key(prefix) == k).map(|(i, c)| (i + 1, c)).ok_or_else(|| {
                    format!(
                        "--failure {k}: no such case in this run's list: the input, the tracker flags or --threshold \
                     differ from those of the list it came from (see `cbmot failures` with the same flags)"
                    )
                })
            }
        }
    }
}

/// Where each evaluation sample is: its scene and its key-frame index within the scene.
pub struct SamplePlace<'a> {
    pub scene: &'a str,
    pub frame: usize,
}

fn tracker_id(s: &str) -> Option<u32> {
    s.parse().ok()
}

/// Switches between the same two ids on one GT object at most this many frames apart are one
/// case: two tracklets taking turns on an object is one problem, not one row per turn. So are
/// a written track's false positives this close (a false track that is matched now and then).
pub const SWAP_GAP: usize = 10;

/// The ranked cases of per-sample failure events (`events[k]`: the events of sample `k`, in
/// frame order within each scene) at per-class `thresholds`. Grouped for a person: a GT
/// object's consecutive misses are one case; a written track's false positives, and the
/// switches between the same two ids on one object, within [`SWAP_GAP`] frames of each other.
pub fn cases(places: &[SamplePlace], events: &[&[FrameEvent]], thresholds: &[(Class, f64)]) -> Vec<Case> {
    let th = |c: Class| thresholds.iter().find(|x| x.0 == c).map_or(f64::NAN, |x| x.1);
    let mut ids: Vec<Case> = Vec::new();
    let mut fps: Vec<Case> = Vec::new();
    // Open groups: index into their list, and the last frame.
    let mut open: HashMap<(&str, &str, Class), (usize, usize)> = HashMap::new();
    let mut open_fp: HashMap<(&str, String, Class), (usize, usize)> = HashMap::new();
    let mut open_ids: HashMap<(&str, String, [u32; 2]), (usize, usize)> = HashMap::new();
    let mut runs: Vec<Case> = Vec::new();
    for (place, evs) in places.iter().zip(events) {
        for e in evs.iter() {
            let base = |kind| Case {
                kind,
                scene: place.scene.to_string(),
                frame: place.frame,
                frames: 1,
                events: 1,
                class: e.class,
                gt_id: e.gt.as_ref().map(|g| g.0.clone()),
                tracker_ids: Vec::new(),
                score: e.score,
                distance: e.distance,
                threshold: th(e.class),
                nearest: None,
                switch: None,
                assoc_accuracy: None,
            };
            match e.kind {
                FailureKind::IdSwitch => {
                    let mut c = base(CaseKind::Ids);
                    c.tracker_ids.extend(e.previous_pred.as_deref().and_then(tracker_id));
                    c.tracker_ids.extend(e.pred.as_ref().and_then(|p| tracker_id(&p.0)));
                    let gt = e.gt.as_ref().map_or(String::new(), |g| g.0.clone());
                    let mut pair = [
                        c.tracker_ids.first().copied().unwrap_or(u32::MAX),
                        c.tracker_ids.last().copied().unwrap_or(u32::MAX),
                    ];
                    pair.sort_unstable();
                    group(&mut open_ids, &mut ids, (place.scene, gt, pair), SWAP_GAP, c, false);
                }
                FailureKind::Fp => {
                    let mut c = base(CaseKind::Fp);
                    c.tracker_ids.extend(e.pred.as_ref().and_then(|p| tracker_id(&p.0)));
                    c.distance = None;
                    let id = e.pred.as_ref().map_or(String::new(), |p| p.0.clone());
                    // The track's most confident box ranks it.
                    group(&mut open_fp, &mut fps, (place.scene, id, e.class), SWAP_GAP, c, true);
                }
                FailureKind::Fn => {
                    let Some((gid, _)) = &e.gt else { continue };
                    let mut c = base(CaseKind::Fn);
                    c.score = None;
                    c.distance = None;
                    group(&mut open, &mut runs, (place.scene, gid.as_str(), e.class), 1, c, false);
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

/// The association cases: each GT track that more than one tracker id covered (matches and ID
/// switches at the thresholds), from its first change of id to its last matched frame, worst
/// association accuracy first (ties: more ids first, then scene order).
pub fn assoc_cases(places: &[SamplePlace], events: &[&[FrameEvent]], thresholds: &[(Class, f64)]) -> Vec<Case> {
    let th = |c: Class| thresholds.iter().find(|x| x.0 == c).map_or(f64::NAN, |x| x.1);
    // Per (scene, GT, class): its matched frames with their tracker id, in order.
    type Track<'a> = ((&'a str, String, Class), Vec<(usize, u32)>);
    let mut tracks: Vec<Track> = Vec::new();
    let mut at: HashMap<(&str, String, Class), usize> = HashMap::new();
    for (place, evs) in places.iter().zip(events) {
        for e in evs.iter().filter(|e| matches!(e.kind, FailureKind::Tp | FailureKind::IdSwitch)) {
            let (Some(g), Some(id)) = (&e.gt, e.pred.as_ref().and_then(|p| tracker_id(&p.0))) else { continue };
            let key = (place.scene, g.0.clone(), e.class);
            let k = *at.entry(key.clone()).or_insert_with(|| {
                tracks.push((key, Vec::new()));
                tracks.len() - 1
            });
            tracks[k].1.push((place.frame, id));
        }
    }
    let mut out: Vec<Case> = tracks
        .into_iter()
        .filter_map(|((scene, gt, class), frames)| {
            let mut ids: Vec<u32> = Vec::new();
            let mut counts: Vec<usize> = Vec::new();
            for &(_, id) in &frames {
                match ids.iter().position(|&x| x == id) {
                    Some(k) => counts[k] += 1,
                    None => {
                        ids.push(id);
                        counts.push(1);
                    }
                }
            }
            if ids.len() < 2 {
                return None;
            }
            let changes = frames.windows(2).filter(|w| w[0].1 != w[1].1).count();
            let first_change = frames.windows(2).find(|w| w[0].1 != w[1].1).map_or(frames[0].0, |w| w[1].0);
            let n = frames.len() as f64;
            let accuracy = counts.iter().map(|&c| (c * c) as f64).sum::<f64>() / (n * n);
            let last = frames.last().map_or(first_change, |f| f.0);
            Some(Case {
                kind: CaseKind::Assoc,
                scene: scene.to_string(),
                frame: first_change,
                frames: last - first_change + 1,
                events: changes,
                class,
                gt_id: Some(gt),
                tracker_ids: ids,
                score: None,
                distance: None,
                threshold: th(class),
                nearest: None,
                switch: None,
                assoc_accuracy: Some(accuracy),
            })
        })
        .collect();
    out.sort_by(|a, b| {
        let acc = |c: &Case| c.assoc_accuracy.unwrap_or(1.0);
        acc(a).total_cmp(&acc(b)).then(b.tracker_ids.len().cmp(&a.tracker_ids.len()))
    });
    out
}

/// Adds `c` to the open group of `key` when that group's last frame is 1 to `gap` frames
/// before `c`'s (its span and event count grow; with `max_score` it keeps the higher score),
/// else opens a new group with it. `open` holds each key's group (its index in `list`) and
/// last frame.
fn group<K: Eq + std::hash::Hash>(
    open: &mut HashMap<K, (usize, usize)>,
    list: &mut Vec<Case>,
    key: K,
    gap: usize,
    c: Case,
    max_score: bool,
) {
    match open.get_mut(&key) {
        // Later frames only: a second event of one key in the same frame is a case of its own.
        Some((k, last)) if c.frame > *last && c.frame - *last <= gap => {
            let g = &mut list[*k];
            g.events += 1;
            g.frames = c.frame - g.frame + 1;
            if max_score {
                g.score = match (g.score, c.score) {
                    (Some(a), Some(b)) => Some(a.max(b)),
                    (a, b) => a.or(b),
                };
            }
            *last = c.frame;
        }
        _ => {
            open.insert(key, (list.len(), c.frame));
            list.push(c);
        }
    }
}

/// Failure events of each kind the cases hold: ID switches, false positives, misses.
pub fn event_counts(cases: &[Case]) -> (usize, usize, usize) {
    let n = |k: CaseKind| cases.iter().filter(|c| c.kind == k).map(|c| c.events).sum::<usize>();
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
    fn one_problem_is_one_case() {
        use FailureKind::*;
        let places: Vec<SamplePlace> = (0..30).map(|f| SamplePlace { scene: "s", frame: f }).collect();
        let mut e: Vec<Vec<FrameEvent>> = vec![Vec::new(); 30];
        // T1 and T2 take turns on GT a at frames 3, 5, 8 and 20 (12 frames after 8: a new episode).
        for (f, (prev, now)) in [(3, ("1", "2")), (5, ("2", "1")), (8, ("1", "2")), (20, ("2", "1"))] {
            e[f].push(ev(IdSwitch, Some("a"), Some(now), Some(prev), Some(0.7)));
        }
        // T9 is a false track in frames 0..4, then again at 6 and at 17 (11 frames later: a new episode).
        for f in [0, 1, 2, 3, 6, 17] {
            e[f].push(ev(Fp, None, Some("9"), None, Some(0.3 + f as f64 / 100.0)));
        }
        let refs: Vec<&[FrameEvent]> = e.iter().map(|v| v.as_slice()).collect();
        let c = cases(&places, &refs, &[(Class::Car, 0.25)]);
        let summary: Vec<(CaseKind, usize, usize, usize)> =
            c.iter().map(|c| (c.kind, c.frame, c.frames, c.events)).collect();
        assert_eq!(
            summary,
            // The lone false positive at frame 17 is the more confident one (0.47 against 0.36).
            [(CaseKind::Ids, 3, 6, 3), (CaseKind::Ids, 20, 1, 1), (CaseKind::Fp, 17, 1, 1), (CaseKind::Fp, 0, 7, 5)]
        );
        assert_eq!(c[0].tracker_ids, vec![1, 2]);
        assert_eq!(c[3].score, Some(0.3 + 6.0 / 100.0));
        assert_eq!(event_counts(&c), (4, 6, 0));
    }

    #[test]
    fn a_switch_is_named_by_what_its_previous_track_does() {
        use SwitchKind::*;
        // (previous written, previous on another object, new first written now)
        assert_eq!(SwitchKind::of(true, true, false), Swap);
        assert_eq!(SwitchKind::of(true, true, true), Swap);
        assert_eq!(SwitchKind::of(true, false, true), Takeover);
        assert_eq!(SwitchKind::of(false, false, true), Rebirth);
        assert_eq!(SwitchKind::of(false, false, false), Handover);
        assert_eq!(serde_json::to_value(Rebirth).unwrap(), "re-birth");
        assert_eq!(Rebirth.name(), "re-birth");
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
        // Keys name each case and find it again; a rank finds the same one.
        let keys: Vec<String> = c.iter().map(|c| c.key("T")).collect();
        assert_eq!(keys[0], "ids/s/3/b/T1-T2");
        assert_eq!(keys[3], "fn/s/0/a/-");
        assert_eq!(keys.iter().collect::<std::collections::HashSet<_>>().len(), keys.len());
        for (i, k) in keys.iter().enumerate() {
            let r: CaseRef = k.parse().unwrap();
            assert_eq!(r.find(&c, "T").unwrap().0, i + 1);
            assert_eq!(CaseRef::Rank(i + 1).find(&c, "T").unwrap().1, &c[i]);
        }
        let gone: CaseRef = "ids/s/3/b/T1-T9".parse().unwrap();
        assert!(gone.find(&c, "T").unwrap_err().contains("no such case"));
        assert!("0".parse::<CaseRef>().is_err() && "x".parse::<CaseRef>().is_err());
        assert!(CaseRef::Rank(7).find(&c, "T").unwrap_err().contains("has 6 case(s)"));
    }

    #[test]
    fn an_association_case_is_a_gt_track_on_several_ids_worst_share_first() {
        use FailureKind::*;
        // GT a: T1 ×3, then T2 ×1 (first change at frame 3); GT b: T5 throughout; GT c: T7, T8,
        // T7, T8 (three changes, equal shares).
        let frames: Vec<Vec<FrameEvent>> = vec![
            vec![
                ev(Tp, Some("a"), Some("1"), None, None),
                ev(Tp, Some("b"), Some("5"), None, None),
                ev(Tp, Some("c"), Some("7"), None, None),
            ],
            vec![
                ev(Tp, Some("a"), Some("1"), None, None),
                ev(Tp, Some("b"), Some("5"), None, None),
                ev(IdSwitch, Some("c"), Some("8"), Some("7"), None),
            ],
            vec![
                ev(Tp, Some("a"), Some("1"), None, None),
                ev(Fn, Some("b"), None, None, None),
                ev(IdSwitch, Some("c"), Some("7"), Some("8"), None),
            ],
            vec![
                ev(IdSwitch, Some("a"), Some("2"), Some("1"), None),
                ev(IdSwitch, Some("c"), Some("8"), Some("7"), None),
            ],
        ];
        let places: Vec<SamplePlace> = (0..4).map(|f| SamplePlace { scene: "s", frame: f }).collect();
        let refs: Vec<&[FrameEvent]> = frames.iter().map(|f| f.as_slice()).collect();
        let got = assoc_cases(&places, &refs, &[(Class::Car, 0.4)]);
        let summary: Vec<_> = got
            .iter()
            .map(|c| (c.gt_id.clone().unwrap(), c.frame, c.frames, c.events, c.tracker_ids.clone()))
            .collect();
        assert_eq!(summary, vec![("c".into(), 1, 3, 3, vec![7, 8]), ("a".into(), 3, 1, 1, vec![1, 2])]);
        // c: two ids, two frames each: (4 + 4) / 16; a: (9 + 1) / 16.
        assert_eq!(got.iter().map(|c| c.assoc_accuracy.unwrap()).collect::<Vec<_>>(), vec![0.5, 0.625]);
        // The events stay those of the other cases: event_counts leaves association cases out.
        let mut all = cases(&places, &refs, &[(Class::Car, 0.4)]);
        let before = event_counts(&all);
        all.extend(got);
        assert_eq!((before, event_counts(&all)), ((4, 0, 1), (4, 0, 1)));
    }
}
