//! The whole input of a run: frame order from a frames file or a nuScenes dataroot, plus the
//! detections of each frame.

use std::path::PathBuf;

use super::error::Result;
use super::frames::{assemble, read_frames_file, FrameMeta, MissingFrames};
use super::kitti::KittiRoot;
use super::results::{read_detections, DetectionOptions, ScoreTransform};
use crate::detections::Frame;

/// Where the frame order comes from.
#[derive(Clone, Debug, PartialEq)]
pub enum FrameSource {
    /// `{"frames": [{"token", "timestamp", "first"}]}`, the reference's form.
    File(PathBuf),
    /// A nuScenes dataroot, version and split.
    NuScenes { dataroot: PathBuf, version: String, split: String },
    /// A KITTI tracking root (its detections, labels, seqmap) and a split: `val`, `train`,
    /// `all` or a comma-separated list of sequences. Detections come from the root.
    Kitti { root: KittiRoot, split: String },
}

impl FrameSource {
    pub fn load(&self) -> Result<Vec<FrameMeta>> {
        match self {
            FrameSource::File(p) => read_frames_file(p),
            FrameSource::NuScenes { dataroot, version, split } => {
                Ok(super::nuscenes::split_samples(dataroot, version, split)?.frames)
            }
            // The order of a KITTI root is that of its frames, which are read with their detections.
            FrameSource::Kitti { root, split } => Ok(root
                .frames(&root.sequences(split)?, ScoreTransform::None)?
                .into_iter()
                .map(|f| FrameMeta { token: f.token, timestamp: f.timestamp, first: f.first, scene: Some(f.scene) })
                .collect()),
        }
    }

    /// The KITTI root and split, for a KITTI input.
    pub fn kitti(&self) -> Option<(&KittiRoot, &str)> {
        match self {
            FrameSource::Kitti { root, split } => Some((root, split)),
            _ => None,
        }
    }
}

/// Everything needed to build the frames of a run.
#[derive(Clone, Debug)]
pub struct InputSpec {
    pub detections: PathBuf,
    pub frames: FrameSource,
    pub options: DetectionOptions,
    pub missing: MissingFrames,
}

/// Loaded input: frames in processing order, plus what was skipped.
#[derive(Debug)]
pub struct Input {
    pub frames: Vec<Frame>,
    pub skipped_classes: Vec<(String, usize)>,
    /// The score transform chosen for the input after reading it, when none was given
    /// ([`super::defaults::check_scores`]): a command that reproduces the run must name it.
    pub scores_read_as: Option<ScoreTransform>,
}

impl InputSpec {
    pub fn load(&self) -> Result<Input> {
        if let FrameSource::Kitti { root, split } = &self.frames {
            let frames = root.frames(&root.sequences(split)?, self.options.score_transform)?;
            return Ok(Input { frames, skipped_classes: Vec::new(), scores_read_as: None });
        }
        let order = self.frames.load()?;
        let set = read_detections(&self.detections, self.options)?;
        let skipped_classes = set.skipped_classes.clone();
        let frames = assemble(&self.detections, order, set, self.missing)?;
        Ok(Input { frames, skipped_classes, scores_read_as: None })
    }
}
