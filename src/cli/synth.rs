//! `cbmot synth`: generate a synthetic nuScenes-format dataset.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Result;
use clap::Args;

use crate::synth::{write_dataroot, SynthConfig};

#[derive(Args, Debug)]
// Negative numbers are values, so that a value out of range gets its range in the message.
#[command(allow_negative_numbers = true)]
pub struct SynthArgs {
    /// Output folder (a nuScenes dataroot plus detections.json, camera_tracks.json, frames.json).
    #[arg(long, default_value = "synth")]
    pub out: PathBuf,
    /// Seed of the generator (0 to 2^64 − 1): the same seed, the same dataset.
    #[arg(long, default_value_t = 0, value_parser = super::args::whole::<0, { u64::MAX }>, allow_hyphen_values = true)]
    pub seed: u64,
    /// Scenes (1 to 100 000).
    #[arg(long, default_value_t = 3, value_parser = super::args::count::<1, { crate::synth::MAX_SCENES }>, allow_hyphen_values = true)]
    pub scenes: usize,
    /// Key frames per scene (2 Hz; 1 to 10 000).
    #[arg(long, default_value_t = 40, value_parser = super::args::count::<1, { crate::synth::MAX_FRAMES }>, allow_hyphen_values = true)]
    pub frames: usize,
    /// Objects per scene (0 to 100 000).
    #[arg(long, default_value_t = 40, value_parser = super::args::count::<0, { crate::synth::MAX_OBJECTS }>, allow_hyphen_values = true)]
    pub objects: usize,
    /// Scale of the LIDAR position noise. Default 1.0 (about 0.1 m near, 0.5 m at 50 m); with
    /// --format waymo 0.3, so that boxes clear Waymo's IoU thresholds (0.7 for vehicles) as a
    /// good detector's do. At most 10.
    #[arg(long)]
    pub lidar_noise: Option<f64>,
    /// Scale of the camera noise, at most 10.
    #[arg(long, default_value_t = 1.0)]
    pub camera_noise: f64,
    /// Probability of a missed detection per visible object and frame.
    #[arg(long, default_value_t = 0.08)]
    pub miss_rate: f64,
    /// Mean false positives per frame, at most 1000.
    #[arg(long, default_value_t = 4.0)]
    pub false_positives: f64,
    /// Version folder name.
    #[arg(long, default_value = "v1.0-synth")]
    pub version: String,
    /// Custom split name (written to <version>/splits.json).
    #[arg(long, default_value = "synth_val")]
    pub split: String,
    /// `nuscenes` (a dataroot, 2 Hz key frames) or `waymo` (10 Hz: segments/segment-*.tfrecord
    /// with poses and laser labels, gt.bin and detections.bin as Waymo `Objects` files).
    #[arg(long, default_value = "nuscenes", value_parser = ["nuscenes", "waymo"])]
    pub format: String,
    /// LIDAR point files and camera images for every frame (nuScenes format): `demo`
    /// (sparse, the bundled demo's), `dense` (about 35 000 points per frame, 1600 × 900 images)
    /// or `none`.
    #[arg(long, value_enum, default_value = "demo")]
    pub sensors: crate::synth::SensorLevel,
    /// Write the sensor files of the first N scenes only (0 to 100 000; the tables name them for every
    /// scene): a large dataroot whose crop has realistic sensor data, as the benchmark uses.
    #[arg(long, value_name = "N", value_parser = super::args::count::<0, { crate::synth::MAX_SCENES }>, allow_hyphen_values = true)]
    pub sensor_scenes: Option<usize>,
}

/// Refuses a synth that cannot fit on the file system of `out` even at half its estimate (the
/// estimate is within a factor of two), and warns when the estimate passes the free space
/// (issue 28: a 140 GB synth began on a disk with 35 GB free).
fn free_space_for(out: &std::path::Path, bytes: f64) -> Result<()> {
    // "" is no folder (`big` has the ancestors `big` and ""): then the current one.
    let base = out.ancestors().find(|p| p.is_dir()).map_or_else(|| std::path::PathBuf::from("."), |p| p.to_path_buf());
    let Ok(fs) = rustix::fs::statvfs(&base) else { return Ok(()) };
    let free = fs.f_bavail as f64 * fs.f_frsize as f64;
    let gb = |b: f64| b / 1e9;
    if bytes / 2.0 > free {
        anyhow::bail!(
            "--out {}: this synth writes about {:.1} GB, and the file system there has {:.1} GB free",
            out.display(),
            gb(bytes),
            gb(free)
        );
    }
    if bytes > free {
        eprintln!(
            "warning: about {:.1} GB to write and {:.1} GB free under {}: it may not fit (nothing is left if it does not)",
            gb(bytes),
            gb(free),
            base.display()
        );
    }
    Ok(())
}

pub fn run(a: SynthArgs) -> Result<()> {
    let cfg = SynthConfig {
        seed: a.seed,
        scenes: a.scenes,
        frames: a.frames,
        objects: a.objects,
        lidar_noise: a.lidar_noise.unwrap_or(if a.format == "waymo" { 0.3 } else { 1.0 }),
        camera_noise: a.camera_noise,
        miss_rate: a.miss_rate,
        false_positives: a.false_positives,
        version: a.version,
        split: a.split,
        interval_us: crate::synth::NUSCENES_INTERVAL_US,
        sensors: a.sensors,
        sensor_scenes: a.sensor_scenes,
    };
    cfg.validate().map_err(anyhow::Error::msg)?;
    // Said before a large write starts (issue 28, class 6: a dense synth began ~14 GB unsaid).
    let (bytes, sensors) = cfg.estimated_bytes(a.format == "waymo");
    if bytes > 1e9 {
        let less = if sensors > bytes / 2.0 {
            "; --sensor-scenes N records sensor data in the first N scenes only, --sensors demo or none writes less"
        } else {
            ""
        };
        eprintln!(
            "note: this synth writes about {:.1} GB ({:.1} GB of it sensor files){less}",
            bytes / 1e9,
            sensors / 1e9
        );
    }
    crate::data::atomic::check_output_dir("--out", &a.out)?;
    free_space_for(&a.out, bytes)?;
    let t0 = Instant::now();
    if a.format == "waymo" {
        let s = crate::synth::waymo::write_waymo(&a.out, &cfg)?;
        eprintln!(
            "{} contexts, {} frames (10 Hz), {} labels, {} detections ({:.0} per frame) in {:.2} s → {}/ (segments/, gt.bin, detections.bin)",
            s.contexts,
            s.frames,
            s.labels,
            s.detections,
            s.detections as f64 / s.frames.max(1) as f64,
            t0.elapsed().as_secs_f64(),
            a.out.display()
        );
        return Ok(());
    }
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
