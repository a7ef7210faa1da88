//! `cbmot synth`: generate a synthetic nuScenes-format dataset.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Result;
use clap::Args;

use crate::synth::{write_dataroot, SynthConfig};

#[derive(Args, Debug)]
pub struct SynthArgs {
    /// Output folder (a nuScenes dataroot plus detections.json, camera_tracks.json, frames.json).
    #[arg(long, default_value = "synth")]
    pub out: PathBuf,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    #[arg(long, default_value_t = 3)]
    pub scenes: usize,
    /// Key frames per scene (2 Hz).
    #[arg(long, default_value_t = 40)]
    pub frames: usize,
    /// Objects per scene.
    #[arg(long, default_value_t = 40)]
    pub objects: usize,
    /// Scale of the LIDAR position noise.
    #[arg(long, default_value_t = 1.0)]
    pub lidar_noise: f64,
    /// Scale of the camera noise.
    #[arg(long, default_value_t = 1.0)]
    pub camera_noise: f64,
    /// Probability of a missed detection per visible object and frame.
    #[arg(long, default_value_t = 0.08)]
    pub miss_rate: f64,
    /// Mean false positives per frame.
    #[arg(long, default_value_t = 4.0)]
    pub false_positives: f64,
    /// Version folder name.
    #[arg(long, default_value = "v1.0-synth")]
    pub version: String,
    /// Custom split name (written to <version>/splits.json).
    #[arg(long, default_value = "synth_val")]
    pub split: String,
}

pub fn run(a: SynthArgs) -> Result<()> {
    let cfg = SynthConfig {
        seed: a.seed,
        scenes: a.scenes,
        frames: a.frames,
        objects: a.objects,
        lidar_noise: a.lidar_noise,
        camera_noise: a.camera_noise,
        miss_rate: a.miss_rate,
        false_positives: a.false_positives,
        version: a.version,
        split: a.split,
    };
    cfg.validate().map_err(anyhow::Error::msg)?;
    let t0 = Instant::now();
    let s = write_dataroot(&a.out, &cfg)?;
    eprintln!(
        "{} scenes, {} frames, {} annotations, {} detections ({:.0} per frame), {} camera boxes in {:.2} s → {}",
        s.scenes,
        s.frames,
        s.annotations,
        s.detections,
        s.detections as f64 / s.frames.max(1) as f64,
        s.camera_boxes,
        t0.elapsed().as_secs_f64(),
        a.out.display()
    );
    Ok(())
}
