//! The tracker, and the fusion step after it when fusing: what a command steps frame by frame.

use super::{CameraBox, FusedBox, Fuser, FusionConfig, FusionTrace};
use crate::detections::Frame;
use crate::tracker::config::TrackerConfig;
use crate::tracker::trace::FrameTrace;
use crate::tracker::{FrameInput, OutputBox, Tracker};

/// The tracker over a frame list, and the fusion step with the frames' camera tracklets.
pub struct Pipeline<'a> {
    tracker: Tracker,
    frames: &'a [Frame],
    /// Boxed: the fusion state is large and one pipeline exists per run.
    fusion: Option<(Box<Fuser>, &'a [Vec<CameraBox>])>,
}

/// One frame of a [`Pipeline`].
pub struct Step {
    /// The LIDAR tracker's written boxes.
    pub lidar: Vec<OutputBox>,
    /// With fusion: the fused boxes, which are then what the pipeline writes.
    pub fused: Option<Vec<FusedBox>>,
}

impl Step {
    /// The boxes the pipeline writes.
    pub fn written(&self) -> Vec<OutputBox> {
        match &self.fused {
            Some(f) => f.iter().map(FusedBox::output).collect(),
            None => self.lidar.clone(),
        }
    }

    pub fn into_written(self) -> Vec<OutputBox> {
        match self.fused {
            Some(f) => f.iter().map(FusedBox::output).collect(),
            None => self.lidar,
        }
    }
}

impl<'a> Pipeline<'a> {
    /// `fusion`: the fusion settings and `cams[i]`, frame i's camera tracklets.
    pub fn new(
        cfg: &TrackerConfig,
        fusion: Option<(&FusionConfig, &'a [Vec<CameraBox>])>,
        frames: &'a [Frame],
    ) -> Self {
        let fusion = fusion.map(|(f, cams)| (Box::new(Fuser::new(f.clone())), cams));
        Pipeline { tracker: Tracker::new(cfg.clone()), frames, fusion }
    }

    pub fn tracker(&self) -> &Tracker {
        &self.tracker
    }

    /// Frame `i`, with the tracker's trace and (when fusing) the fusion trace if asked.
    pub fn step(&mut self, i: usize, trace: Option<&mut FrameTrace>, ftrace: Option<&mut FusionTrace>) -> Step {
        let f = &self.frames[i];
        let lidar = self.tracker.step(FrameInput::from_frame(i, f), trace);
        let Some((fuser, cams)) = &mut self.fusion else { return Step { lidar, fused: None } };
        if f.first || i == 0 {
            let end = self.frames[i + 1..].iter().position(|g| g.first).map_or(self.frames.len(), |k| i + 1 + k);
            fuser.start_scene(&self.frames[i..end]);
        }
        let t1 = self.tracker.tracklets();
        let attrs: Vec<&str> = t1
            .iter()
            .map(|t| {
                self.frames
                    .get(t.src.frame as usize)
                    .and_then(|g| g.detections.get(t.src.index as usize))
                    .map_or("", |d| d.attribute.as_str())
            })
            .collect();
        let fused = fuser.step(t1, &attrs, &cams[i], self.tracker.config().min_hits, ftrace);
        Step { lidar, fused: Some(fused) }
    }

    /// The camera tracklets of frame `i` (none without fusion).
    pub fn cams(&self, i: usize) -> &[CameraBox] {
        self.fusion.as_ref().map_or(&[], |(_, cams)| &cams[i])
    }
}

/// The written boxes of every frame: tracked, and fused when `fusion` is given.
pub fn run(
    cfg: &TrackerConfig,
    fusion: Option<(&FusionConfig, &[Vec<CameraBox>])>,
    frames: &[Frame],
) -> Vec<Vec<OutputBox>> {
    match fusion {
        None => crate::tracker::run(cfg, frames, None),
        Some(_) => {
            let mut p = Pipeline::new(cfg, fusion, frames);
            (0..frames.len()).map(|i| p.step(i, None, None).into_written()).collect()
        }
    }
}

/// Per frame, each written common ID with the LIDAR tracklet behind it (none for a camera-only
/// box): what a fused ID in an evaluation's failure event points at.
pub type Sources = Vec<Vec<(u32, Option<u32>)>>;

/// [`run`], and with fusion the [`Sources`] of the written boxes.
pub fn run_with_sources(
    cfg: &TrackerConfig,
    fusion: Option<(&FusionConfig, &[Vec<CameraBox>])>,
    frames: &[Frame],
) -> (Vec<Vec<OutputBox>>, Option<Sources>) {
    if fusion.is_none() {
        return (run(cfg, None, frames), None);
    }
    let mut p = Pipeline::new(cfg, fusion, frames);
    let mut sources = Vec::with_capacity(frames.len());
    let out = (0..frames.len())
        .map(|i| {
            let fused = p.step(i, None, None).fused.unwrap_or_default();
            sources.push(fused.iter().map(|b| (b.id, b.origin.lidar_track())).collect());
            fused.iter().map(FusedBox::output).collect()
        })
        .collect();
    (out, Some(sources))
}
