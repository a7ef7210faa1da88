//! The scenario generator: a seeded nuScenes-format dataroot (the tables the devkit loads, a
//! custom split) with LIDAR-like detections and camera-like tracklets.
//!
//! Every scene draws from its own RNG stream (seed, scene index), so scenes can be generated in
//! parallel and a dataset is reproduced byte for byte from its options.

mod scene;
pub mod sensors;
pub mod waymo;
mod write;

use serde::{Deserialize, Serialize};

pub use scene::{generate_scene, SynthScene};
pub use write::{write_dataroot, Summary};

/// Generator options.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SynthConfig {
    pub seed: u64,
    pub scenes: usize,
    pub frames: usize,
    /// Objects per scene (not all are in range at once).
    pub objects: usize,
    /// Scale of the LIDAR detection position noise (1 = about 0.1 m near, 0.5 m at 50 m).
    pub lidar_noise: f64,
    /// Scale of the camera tracklet noise (depth noise grows with range).
    pub camera_noise: f64,
    /// Probability that a visible object is missed in a frame (occlusion gaps come on top).
    pub miss_rate: f64,
    /// Mean number of false-positive detections per frame.
    pub false_positives: f64,
    /// nuScenes version folder name and custom split name.
    pub version: String,
    pub split: String,
    /// Time between frames in microseconds: nuScenes' key frames 0.5 s, Waymo's 0.1 s.
    /// (Not written when it is nuScenes', so the nuScenes datasets stay byte for byte.)
    #[serde(default = "nuscenes_interval", skip_serializing_if = "is_nuscenes_interval")]
    pub interval_us: i64,
    /// LIDAR points and camera images for the frames (nuScenes format).
    #[serde(default)]
    pub sensors: SensorLevel,
    /// Sensor files for the first this many scenes only (the tables name them for all): a
    /// large dataroot whose crop has realistic sensor data, for the benchmark.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensor_scenes: Option<usize>,
}

/// How much sensor data a generated dataroot has.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum SensorLevel {
    /// No point files or images (the tables name the LIDAR files all the same).
    None,
    /// Sparse: the bundled demo's (16 beams, 300 columns, 192 × 108 images).
    #[default]
    Demo,
    /// A realistic density: about 35 000 points per frame (32 beams, 1 350 columns) and
    /// 1600 × 900 images of about a camera photo's size.
    Dense,
}

impl SensorLevel {
    pub fn spec(self) -> Option<sensors::SensorSpec> {
        match self {
            SensorLevel::None => None,
            SensorLevel::Demo => Some(sensors::SensorSpec::DEMO),
            SensorLevel::Dense => Some(sensors::SensorSpec {
                beams: 32,
                columns: 1350,
                ground_every: 1,
                image: (1600, 900),
                fov: 70.0,
                texture: true,
            }),
        }
    }
}

pub const NUSCENES_INTERVAL_US: i64 = 500_000;
pub const WAYMO_INTERVAL_US: i64 = 100_000;

fn nuscenes_interval() -> i64 {
    NUSCENES_INTERVAL_US
}

fn is_nuscenes_interval(v: &i64) -> bool {
    *v == NUSCENES_INTERVAL_US
}

impl Default for SynthConfig {
    fn default() -> Self {
        SynthConfig {
            seed: 0,
            scenes: 3,
            frames: 40,
            objects: 40,
            lidar_noise: 1.0,
            camera_noise: 1.0,
            miss_rate: 0.08,
            false_positives: 4.0,
            version: "v1.0-synth".into(),
            split: "synth_val".into(),
            interval_us: NUSCENES_INTERVAL_US,
            sensors: SensorLevel::Demo,
            sensor_scenes: None,
        }
    }
}

/// The sizes a generated dataset may have: its own readers take it, and it stays finite.
pub const MAX_SCENES: u64 = 100_000;
pub const MAX_FRAMES: u64 = 10_000;
pub const MAX_OBJECTS: u64 = 100_000;
/// Boxes of all scenes and frames together (objects and false positives): about 15 M
/// annotations make a sample_annotation table of 4 GiB, the input bound of cbmot's readers
/// (the 150-scene benchmark set has 3.1 M). Issue 28, class 6: --frames 10000 --objects
/// 100000, each within its own bound, aborted allocating.
pub const MAX_BOXES: u64 = 15_000_000;

impl SynthConfig {
    /// About how many bytes the dataset takes, and the sensor files' share, from sizes measured
    /// on this generator (`du -sb`): per frame of sensor data 1.38 MB dense and 34 kB demo in
    /// the nuScenes format, 715 kB and 17 kB in Waymo's (1 scene of 20 frames); per box of the
    /// tables about 600 bytes (from 370 on long scenes, where objects come and go, to 870 on
    /// short ones). Within a factor of two, to say before a large write.
    pub fn estimated_bytes(&self, waymo: bool) -> (f64, f64) {
        let per_frame = match (self.sensors, waymo) {
            (SensorLevel::None, _) => 0.0,
            (SensorLevel::Demo, false) => 34e3,
            (SensorLevel::Demo, true) => 17e3,
            (SensorLevel::Dense, false) => 1.38e6,
            (SensorLevel::Dense, true) => 715e3,
        };
        let sensor_frames = self.sensor_scenes.unwrap_or(self.scenes).min(self.scenes) as f64 * self.frames as f64;
        let boxes = self.scenes as f64 * self.frames as f64 * (self.objects as f64 + self.false_positives.max(0.0));
        let sensors = sensor_frames * per_frame;
        (sensors + boxes * 600.0, sensors)
    }

    pub fn validate(&self) -> Result<(), String> {
        if self.scenes == 0 || self.frames == 0 {
            return Err("scenes and frames must be at least 1".into());
        }
        // Bounds that keep a dataset one that cbmot's own readers take, and its size finite
        // (issue 28: --false-positives 1e9 aborted, --lidar-noise 1e308 wrote boxes track refuses).
        for (n, v, max) in [
            ("scenes", self.scenes, MAX_SCENES),
            ("frames", self.frames, MAX_FRAMES),
            ("objects", self.objects, MAX_OBJECTS),
        ] {
            if v as u64 > max {
                return Err(format!("--{n} {v}: at most {max}"));
            }
        }
        for (n, v, max) in [
            ("miss-rate", self.miss_rate, 1.0),
            ("lidar-noise", self.lidar_noise, 10.0),
            ("camera-noise", self.camera_noise, 10.0),
            ("false-positives", self.false_positives, 1000.0),
        ] {
            if !(v.is_finite() && (0.0..=max).contains(&v)) {
                return Err(format!("--{n} {}: a number in [0, {max}]", crate::tracker::params::number_text(v)));
            }
        }
        let per_frame = self.objects as f64 + self.false_positives.max(0.0);
        let boxes = self.scenes as f64 * self.frames as f64 * per_frame;
        if boxes > MAX_BOXES as f64 {
            return Err(format!(
                "--scenes {} × --frames {} × (--objects {} + --false-positives {}) is {boxes:.0} boxes, more than the {MAX_BOXES} a dataroot may have (its annotation table would pass the 4 GiB input bound)",
                self.scenes, self.frames, self.objects, self.false_positives
            ));
        }
        if !crate::data::read::is_one_component(&self.version) {
            return Err(format!("version must be a folder name, got {:?}", self.version));
        }
        // Its own `track` takes a predefined nuScenes split by its scenes (issue 28, class 2:
        // `--split val` wrote a dataroot that `track` then refused).
        if self.split.is_empty() || self.split.chars().any(char::is_control) {
            return Err(format!("--split {:?}: a split name is one or more printable characters", self.split));
        }
        if crate::data::nuscenes::predefined_split(&self.split).is_some() {
            return Err(format!(
                "--split {}: that is a predefined nuScenes split, whose scenes a synthetic dataroot does not have: name it otherwise (default synth_val)",
                self.split
            ));
        }
        Ok(())
    }
}
