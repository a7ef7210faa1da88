//! Another tracker's written boxes as a step trace, frame by frame: what the recorder can show of
//! a tracker it did not run. Each written box is a [`StepKind::Written`] step whose score is the
//! written one; age counts the frames since the ID was first written in the scene, hits the
//! frames it was written. Matches, predictions, decays and deaths are the other tracker's and
//! are absent.

use std::collections::HashMap;

use super::trace::{FrameTrace, StepKind, TrackletStep};
use super::OutputBox;
use crate::detections::Frame;
use crate::geometry::quat_yaw;

/// Steps through the written boxes of `outputs[i]` for frame `frames[i]`.
pub struct Replayed<'a> {
    frames: &'a [Frame],
    outputs: &'a [Vec<OutputBox>],
    scene: u32,
    /// Per ID of the scene: the frame it was first written and how often it was.
    seen: HashMap<u32, (usize, u32)>,
}

impl<'a> Replayed<'a> {
    pub fn new(frames: &'a [Frame], outputs: &'a [Vec<OutputBox>]) -> Self {
        Replayed { frames, outputs, scene: 0, seen: HashMap::new() }
    }

    /// Frame `i`'s written boxes, and its trace if asked.
    pub fn step(&mut self, i: usize, trace: Option<&mut FrameTrace>) -> Vec<OutputBox> {
        let f = &self.frames[i];
        if i > 0 && f.first {
            self.scene += 1;
            self.seen.clear();
        }
        let out = self.outputs[i].clone();
        for b in &out {
            self.seen.entry(b.id).or_insert((i, 0)).1 += 1;
        }
        if let Some(t) = trace {
            let tau = if i == 0 || f.first { 0.0 } else { f.timestamp - self.frames[i - 1].timestamp };
            *t = FrameTrace {
                frame: i as u32,
                scene: self.scene,
                tau,
                detections: f.detections.len() as u32,
                tracklets: out.iter().map(|b| self.written_step(i, b)).collect(),
                ..FrameTrace::default()
            };
        }
        out
    }

    fn written_step(&self, i: usize, b: &OutputBox) -> TrackletStep {
        let (first, hits) = self.seen[&b.id];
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
            age: (i - first) as u32,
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
}
