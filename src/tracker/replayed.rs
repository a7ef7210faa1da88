//! Another tracker's written boxes as a step trace, frame by frame: what the recorder can show of
//! a tracker it did not run. Each written box is a [`StepKind::Written`] step whose score is the
//! written one; age counts the frames since the ID was first written in the scene, hits the
//! frames it was written. Matches, predictions, decays and deaths are the other tracker's and
//! are absent, unless that tracker stated them ([`Decisions`], a decisions file): then a box is
//! matched (to a detection of the frame, at its cost), born or coasting, and an ID it ended dies
//! where its last box was.

use std::collections::HashMap;

use super::trace::{BirthReason, DeathReason, FrameTrace, StepKind, TrackletStep};
use super::OutputBox;
use crate::detections::Frame;
use crate::geometry::quat_yaw;

/// What another tracker did with one box it wrote.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Decided {
    /// Updated with detection `det` of the frame (its index in the frame's detections), at `cost`
    /// when stated (NaN otherwise).
    Matched { det: u32, cost: f64 },
    /// Started from detection `det`.
    Born { det: u32 },
    /// Kept without a detection.
    Coasting,
}

/// Another tracker's decision about a box, and its score before the frame when stated.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BoxDecision {
    pub decided: Decided,
    pub score_before: Option<f64>,
}

/// Another tracker's decisions in one frame.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FrameDecisions {
    /// Per written box of the frame, in the outputs' order: its decision, if stated.
    pub boxes: Vec<Option<BoxDecision>>,
    /// The IDs it ended in this frame (each written earlier in the scene, not in this frame).
    pub deaths: Vec<(u32, DeathReason)>,
}

/// Per frame of the input, what another tracker said it decided.
pub type Decisions = [FrameDecisions];

/// Steps through the written boxes of `outputs[i]` for frame `frames[i]`.
pub struct Replayed<'a> {
    frames: &'a [Frame],
    outputs: &'a [Vec<OutputBox>],
    decisions: Option<&'a Decisions>,
    scene: u32,
    /// Per ID of the scene: the frame it was first written and how often it was.
    seen: HashMap<u32, (usize, u32)>,
    /// Per ID of the scene: its last written box (where it dies).
    last: HashMap<u32, OutputBox>,
}

impl<'a> Replayed<'a> {
    pub fn new(frames: &'a [Frame], outputs: &'a [Vec<OutputBox>]) -> Self {
        Replayed { frames, outputs, decisions: None, scene: 0, seen: HashMap::new(), last: HashMap::new() }
    }

    /// With the other tracker's decisions, one entry per frame.
    pub fn with_decisions(self, decisions: Option<&'a Decisions>) -> Self {
        Replayed { decisions, ..self }
    }

    /// Frame `i`'s written boxes, and its trace if asked.
    pub fn step(&mut self, i: usize, trace: Option<&mut FrameTrace>) -> Vec<OutputBox> {
        let f = &self.frames[i];
        if i > 0 && f.first {
            self.scene += 1;
            self.seen.clear();
            self.last.clear();
        }
        let out = self.outputs[i].clone();
        for b in &out {
            self.seen.entry(b.id).or_insert((i, 0)).1 += 1;
        }
        let stated = self.decisions.and_then(|d| d.get(i));
        if let Some(t) = trace {
            let tau = if i == 0 || f.first { 0.0 } else { f.timestamp - self.frames[i - 1].timestamp };
            let decided = |k: usize| stated.and_then(|d| d.boxes.get(k).copied().flatten());
            let mut tracklets: Vec<TrackletStep> =
                out.iter().enumerate().map(|(k, b)| self.decided_step(i, b, decided(k))).collect();
            tracklets.extend(stated.into_iter().flat_map(|d| &d.deaths).filter_map(|&(id, r)| self.death(i, id, r)));
            *t = FrameTrace {
                frame: i as u32,
                scene: self.scene,
                tau,
                detections: f.detections.len() as u32,
                matches: tracklets.iter().filter(|s| matches!(s.kind, StepKind::Matched { .. })).count() as u32,
                tracklets,
                ..FrameTrace::default()
            };
        }
        for b in &out {
            self.last.insert(b.id, b.clone());
        }
        if let Some(d) = stated {
            for (id, _) in &d.deaths {
                self.last.remove(id);
                self.seen.remove(id);
            }
        }
        out
    }

    /// A written box's step: as the other tracker decided it when stated, else just written.
    fn decided_step(&self, i: usize, b: &OutputBox, d: Option<BoxDecision>) -> TrackletStep {
        let step = self.written_step(i, b);
        let Some(d) = d else { return step };
        let score = |det: u32| self.frames[i].detections.get(det as usize).map(|x| x.score);
        let (kind, s) = match d.decided {
            Decided::Matched { det, cost } => (StepKind::Matched { det, cost }, score(det)),
            Decided::Born { det } => (StepKind::Born { det, reason: BirthReason::Unstated }, score(det)),
            Decided::Coasting => (StepKind::Coasting { candidates: None }, None),
        };
        // Its prediction is the other tracker's: where it last wrote the ID stands in (a match
        // line runs from the detection to there, as long as the step it made).
        let predicted = match kind {
            StepKind::Matched { .. } => self.last.get(&b.id).map(|p| [p.geom.translation[0], p.geom.translation[1]]),
            _ => None,
        };
        TrackletStep { kind, s, predicted, c_prev: d.score_before, active_after: 1, ..step }
    }

    /// ID `id` ended in frame `i`, where its last box was: None when it has none in the scene.
    fn death(&self, i: usize, id: u32, reason: DeathReason) -> Option<TrackletStep> {
        let b = self.last.get(&id)?;
        let (first, hits) = *self.seen.get(&id)?;
        Some(TrackletStep {
            kind: StepKind::Died { reason, candidates: None },
            c_prev: Some(b.score),
            c_new: f64::NAN,
            age: (i - first) as u32,
            hits,
            output: false,
            ..self.written_step_of(b, 0, 0)
        })
    }

    fn written_step(&self, i: usize, b: &OutputBox) -> TrackletStep {
        let (first, hits) = self.seen[&b.id];
        self.written_step_of(b, (i - first) as u32, hits)
    }

    fn written_step_of(&self, b: &OutputBox, age: u32, hits: u32) -> TrackletStep {
        TrackletStep {
            id: b.id,
            class: b.class,
            kind: StepKind::Written,
            predicted: None,
            velocity: b.geom.velocity,
            center: b.geom.translation,
            size: b.geom.size,
            yaw: quat_yaw(b.geom.rotation),
            c_prev: None,
            c_hat: None,
            s: None,
            c_new: b.score,
            age,
            hits,
            active_before: None,
            active_after: 0,
            output: true,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::detections::{BoxGeom, Class, DetRef};

    fn frame(token: &str, t: f64, first: bool) -> Frame {
        Frame {
            token: token.into(),
            timestamp: t,
            first,
            scene: "s".into(),
            detections: Vec::new(),
            skipped_unknown: 0,
        }
    }

    fn written(id: u32, score: f64) -> OutputBox {
        let geom = BoxGeom {
            translation: [1.0, 2.0, 0.5],
            size: [2.0, 4.0, 1.5],
            rotation: [1.0, 0.0, 0.0, 0.0],
            velocity: [0.0; 2],
        };
        OutputBox { id, class: Class::Car, score, geom, src: DetRef { frame: 0, index: 0 } }
    }

    #[test]
    fn each_written_box_is_a_written_step_with_its_score_age_and_hits() {
        let frames = [frame("a", 0.0, true), frame("b", 0.5, false), frame("c", 1.0, false), frame("d", 9.0, true)];
        let outputs =
            vec![vec![written(7, 0.9)], vec![], vec![written(7, 0.4), written(8, 0.6)], vec![written(7, 0.3)]];
        let mut r = Replayed::new(&frames, &outputs);
        let mut t = FrameTrace::default();
        let steps: Vec<Vec<(u32, u32, u32, f64)>> = (0..4)
            .map(|i| {
                assert_eq!(r.step(i, Some(&mut t)), outputs[i]);
                assert!(t.tracklets.iter().all(|s| s.kind == StepKind::Written && s.output));
                t.tracklets.iter().map(|s| (s.id, s.age, s.hits, s.c_new)).collect()
            })
            .collect();
        assert_eq!(steps[2], vec![(7, 2, 2, 0.4), (8, 0, 1, 0.6)]);
        // A new scene: its IDs start again.
        assert_eq!((steps[3].clone(), t.scene, t.tau), (vec![(7, 0, 1, 0.3)], 1, 0.0));
    }

    #[test]
    fn stated_decisions_are_matches_births_coasts_and_deaths_at_the_last_box() {
        use crate::detections::{BoxGeom, Detection};
        let mut frames = [frame("a", 0.0, true), frame("b", 0.5, false), frame("c", 1.0, false)];
        let det = |score| Detection {
            class: Class::Car,
            score,
            geom: BoxGeom { translation: [0.0; 3], size: [1.0; 3], rotation: [1.0, 0.0, 0.0, 0.0], velocity: [0.0; 2] },
            attribute: String::new(),
            extra: vec![],
        };
        frames[0].detections = vec![det(0.9)];
        frames[1].detections = vec![det(0.2), det(0.7)];
        let mut moved = written(8, 0.6);
        moved.geom.translation = [5.0, 6.0, 0.5];
        let outputs = vec![vec![written(7, 0.9)], vec![written(7, 0.8), moved], vec![written(8, 0.5)]];
        let d = |decided, score_before| Some(BoxDecision { decided, score_before });
        let decisions = vec![
            FrameDecisions { boxes: vec![d(Decided::Born { det: 0 }, None)], deaths: vec![] },
            FrameDecisions { boxes: vec![d(Decided::Matched { det: 1, cost: 0.25 }, Some(0.9)), None], deaths: vec![] },
            FrameDecisions { boxes: vec![d(Decided::Coasting, Some(0.6))], deaths: vec![(7, DeathReason::MaxAge)] },
        ];
        let mut r = Replayed::new(&frames, &outputs).with_decisions(Some(&decisions));
        let mut t = FrameTrace::default();
        r.step(0, Some(&mut t));
        assert_eq!(t.tracklets[0].kind, StepKind::Born { det: 0, reason: BirthReason::Unstated });
        assert_eq!(t.tracklets[0].s, Some(0.9));
        r.step(1, Some(&mut t));
        let kinds: Vec<_> = t.tracklets.iter().map(|s| (s.id, s.kind, s.s, s.c_prev)).collect();
        assert_eq!(
            kinds,
            vec![
                (7, StepKind::Matched { det: 1, cost: 0.25 }, Some(0.7), Some(0.9)),
                (8, StepKind::Written, None, None)
            ]
        );
        assert_eq!(t.matches, 1);
        // The match line runs from where T7 was last written.
        assert_eq!((t.tracklets[0].predicted, t.tracklets[1].predicted), (Some([1.0, 2.0]), None));
        r.step(2, Some(&mut t));
        assert_eq!(t.tracklets[0].kind, StepKind::Coasting { candidates: None });
        // T7 ends where it was last written, with its last score, and is not written.
        let death = &t.tracklets[1];
        assert_eq!((death.id, death.kind), (7, StepKind::Died { reason: DeathReason::MaxAge, candidates: None }));
        assert_eq!(
            (death.center, death.c_prev, death.age, death.hits, death.output),
            ([1.0, 2.0, 0.5], Some(0.8), 2, 2, false)
        );
        assert!(death.c_new.is_nan());
    }
}
