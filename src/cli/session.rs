//! What `replay` and `compare` share on the command line: the crop and sensor flags (parsed into
//! the session layer's [`Crop`]), the `--failure` crop's preparation, Ctrl-C, the summary.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use anyhow::{bail, Result};
use clap::Args;

use crate::record::frames;
use crate::session::input::Inputs;
pub use crate::session::{Crop, Evaluation, Prepared, Sensing, Session};
use crate::tracker::config::TrackerConfig;

#[derive(Args, Debug, Clone)]
pub struct CropArgs {
    /// Record only this scene (repeatable). Default: every scene of the input.
    #[arg(long = "scene", value_name = "NAME")]
    pub scenes: Vec<String>,
    /// Record only key frames A..B (half-open, or A..=B) of each scene, counted from 0 at the
    /// scene start. The tracker still runs from the scene start.
    #[arg(long = "frame-range", value_name = "A..B", value_parser = parse_range, allow_hyphen_values = true)]
    pub range: Option<(usize, usize)>,
    /// At most this many per-tracklet score series (tracklets matched at least once) per run,
    /// 0 to 5000; the series of the runs and of --focus together at most 5000 (the viewer
    /// cannot read a recording with about 8500).
    #[arg(long, default_value_t = 2000, value_name = "N", value_parser = super::args::count::<0, 5000>, allow_hyphen_values = true)]
    pub max_series: usize,
    /// Do not load ground truth even when the dataroot has it (no GT boxes, no failure events).
    #[arg(long)]
    pub no_gt: bool,
    /// Focus on these tracklets (e.g. T17,T23; ids restart in every scene): their score series
    /// alone in the main score view, their boxes highlighted and the others dimmed, their trails
    /// drawn, their events in a view of their own. With --fusion also common IDs (F48): their
    /// fused boxes, fused-score series and fusion events.
    #[arg(long, value_name = "IDS", value_delimiter = ',')]
    pub focus: Vec<String>,
    /// Crop a case of `cbmot failures` (same input, tracker flags and --threshold), by its rank
    /// N or by the key the list prints (ids/0013/45/0013:7/T12-T30; checked: a run whose flags
    /// changed the case is an error): its scene, a window of frames around it (unless
    /// --frame-range is given), its tracklets in focus (with --fusion its common IDs and the
    /// LIDAR tracklets behind them).
    #[arg(long, value_name = "N|KEY", conflicts_with = "no_gt")]
    pub failure: Option<crate::eval::failures::CaseRef>,
    /// Score threshold of the failure events, on the written scores' scale (any threshold the
    /// evaluation prints). Default: each class's best-MOTA threshold.
    #[arg(long, allow_negative_numbers = true, conflicts_with = "no_gt")]
    pub threshold: Option<f64>,
    /// KITTI input: the 3D IoU a box needs to match a label in the failure events' evaluation.
    #[arg(long, default_value_t = 0.25, conflicts_with = "no_gt")]
    pub iou_threshold: f64,
    /// Stream the recording live to a Rerun viewer started for it (needs `rerun` on the PATH;
    /// with --out, the file is written as well).
    #[arg(long)]
    pub spawn: bool,
    /// Stream the recording live to a running viewer (default rerun+http://127.0.0.1:9876/proxy);
    /// with --out, the file is written as well.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = rerun::DEFAULT_CONNECT_URL)]
    pub connect: Option<String>,
    /// The recording's ID (default: a new one). Data logged elsewhere under the same
    /// application ID ("cbmot") and recording ID opens as one recording in the viewer: the
    /// Python package's recipe for a user's own `rr.log` calls beside cbmot's entities.
    #[arg(long, value_name = "ID", value_parser = super::args::label)]
    pub recording_id: Option<String>,
    #[command(flatten)]
    pub sensors: SensorArgs,
}

/// The sensor data recorded under the tracker (LIDAR points, camera images).
#[derive(Args, Debug, Clone, Default)]
pub struct SensorArgs {
    /// Leave the LIDAR points and camera images out (they are recorded whenever the dataroot
    /// has the files).
    #[arg(long)]
    pub no_sensors: bool,
    /// Add this many earlier LIDAR sweeps to each key frame's, as the nuScenes devkit's
    /// renderer does (its nsweeps − 1; the sweeps/ folder); 0..=20.
    #[arg(long, default_value_t = 0, value_name = "N", allow_hyphen_values = true, value_parser = super::args::whole8::<0, 20>, conflicts_with = "no_sensors")]
    pub lidar_sweeps: u8,
    /// Record these cameras only (e.g. CAM_FRONT,CAM_BACK). Default: every camera.
    #[arg(long, value_name = "LIST", value_delimiter = ',', conflicts_with = "no_sensors")]
    pub cameras: Vec<String>,
    /// Keep one LIDAR point per cube of this side in metres (e.g. 0.2): the points are most of
    /// a recording's size. Per-box point counts use every point.
    #[arg(long, value_name = "METRES", value_parser = positive_metres, conflicts_with = "no_sensors")]
    pub lidar_voxel: Option<f64>,
    /// Colour the points by height above the ground or by intensity.
    #[arg(long, value_enum, default_value = "height", conflicts_with = "no_sensors")]
    pub lidar_color: crate::record::sensors::PointColor,
}

fn positive_metres(s: &str) -> std::result::Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && (0.001..=100.0).contains(&v) => Ok(v),
        _ => Err(format!("{s:?}: a size in metres in [0.001, 100]")),
    }
}

impl SensorArgs {
    pub fn style(&self) -> crate::record::sensors::PointStyle {
        crate::record::sensors::PointStyle { color: self.lidar_color, voxel: self.lidar_voxel }
    }

    /// The session layer's [`Sensing`].
    pub fn plain(&self) -> Sensing {
        Sensing {
            no_sensors: self.no_sensors,
            lidar_sweeps: self.lidar_sweeps,
            cameras: self.cameras.clone(),
            style: self.style(),
        }
    }
}

impl CropArgs {
    /// The session layer's [`Crop`].
    pub fn plain(&self) -> Crop {
        Crop { scenes: self.scenes.clone(), range: self.range, no_gt: self.no_gt, sensors: self.sensors.plain() }
    }

    /// The sinks of a recording: --out, else the default file unless it is streamed live;
    /// checked (viewer, URL) before any input is read.
    pub fn sinks(&self, out: Option<&Path>, default_out: &str) -> Result<crate::record::Sinks> {
        let live = self.spawn || self.connect.is_some();
        let given = out.is_some();
        let out = out.map(Path::to_owned).or_else(|| (!live).then(|| PathBuf::from(default_out)));
        // Not a surprise for a file the user named; a default one may hold an earlier run.
        if let Some(p) = out.as_ref().filter(|p| !given && p.is_file()) {
            eprintln!("note: {} exists and will be replaced (--out FILE writes elsewhere)", p.display());
        }
        if let Some(p) = &out {
            // Where nothing can be made (under a regular file, under /proc): said as for every
            // output, before the work (issue 28: "regfile: File exists (os error 17)").
            crate::data::atomic::check_output(p).map_err(|e| anyhow::anyhow!("--out {e}"))?;
        }
        let mut sinks = crate::record::Sinks {
            out,
            spawn: self.spawn,
            connect: self.connect.clone(),
            recording_id: self.recording_id.clone(),
        };
        sinks.check()?;
        Ok(sinks)
    }

    /// Checks the flags that need no input: a clear error before anything is read or written.
    pub fn check(&self) -> Result<()> {
        if let Some(t) = self.threshold {
            // On the scores' own scale: raw logits (AB3DMOT) have thresholds outside [0, 1].
            if !t.is_finite() {
                bail!("--threshold {t}: a score threshold is a finite number (the evaluation prints its own)");
            }
        }
        if !(self.iou_threshold > 0.0 && self.iou_threshold <= 1.0) {
            bail!("--iou-threshold {}: a 3D IoU threshold is in (0, 1]", self.iou_threshold);
        }
        self.focus_ids()?;
        Ok(())
    }

    /// The --focus ids as numbers: tracklets ("T17" or "17") and fused common IDs ("F5").
    pub fn focus_ids(&self) -> Result<(Vec<u32>, Vec<u32>)> {
        let (mut tracklets, mut fused) = (Vec::new(), Vec::new());
        for s in &self.focus {
            let t = s.trim();
            let (list, digits) = match t.strip_prefix(['F', 'f']) {
                Some(d) => (&mut fused, d),
                None => (&mut tracklets, t.trim_start_matches(['T', 't'])),
            };
            let id = digits.parse::<u32>().map_err(|_| {
                anyhow::anyhow!(
                    "--focus {t:?}: expected tracklet ids like T17,T23 (or with --fusion common IDs like F5)"
                )
            })?;
            // T1, t1 and 1 name one tracklet: a list flag takes each value once (issue 28).
            if list.contains(&id) {
                anyhow::bail!("--focus {t}: given twice (T{id}, t{id} and {id} name one tracklet; F{id} a common ID)");
            }
            list.push(id);
        }
        Ok((tracklets, fused))
    }
}

fn parse_range(s: &str) -> std::result::Result<(usize, usize), String> {
    let bad = || format!("expected A..B or A..=B with whole numbers, got {s:?}");
    let (a, b, incl) = if let Some((a, b)) = s.split_once("..=") {
        (a, b, true)
    } else if let Some((a, b)) = s.split_once("..") {
        (a, b, false)
    } else {
        return Err(bad());
    };
    let a: usize = if a.is_empty() { 0 } else { a.parse().map_err(|_| bad())? };
    let b: usize = if b.is_empty() { usize::MAX } else { b.parse::<usize>().map_err(|_| bad())? + usize::from(incl) };
    if b <= a {
        return Err(format!("empty frame range {s:?}"));
    }
    Ok((a, b))
}

/// What the sensor data added to a recording, for its summary line; empty without any.
pub fn sensor_summary(t: &frames::SensorTally) -> String {
    if t.frames == 0 {
        return String::new();
    }
    format!(
        "; sensors in {} frames: points {}, images {}",
        t.frames,
        human_bytes(t.bytes.points),
        human_bytes(t.bytes.images)
    )
}

/// Loads the session of a recording: with `--failure N`, the N-th case of the ranked list of
/// `cfg` on the whole input (or of the `results` file's tracks) decides scene, frames and focus.
/// Checks --focus against the ids the recorded scenes hold. Every error comes before a file is
/// written.
pub fn prepare(
    input: &Inputs,
    crop: &CropArgs,
    cfg: &TrackerConfig,
    fusion: &super::args::FusionArgs,
    results: Option<&Path>,
) -> Result<Prepared> {
    prepare_reading(input, crop, cfg, fusion, results, results.is_none().then_some(cfg))
}

/// [`prepare`], with the input's scores and velocities checked for `reader`, the tracker that
/// will run on them (`compare`: the side whose score update needs probabilities, which may
/// not be the side `cfg` lists the failures of); none when only results are replayed.
pub fn prepare_reading(
    input: &Inputs,
    crop: &CropArgs,
    cfg: &TrackerConfig,
    fusion: &super::args::FusionArgs,
    results: Option<&Path>,
    reader: Option<&TrackerConfig>,
) -> Result<Prepared> {
    crop.check()?;
    let (focus, fused_focus) = crop.focus_ids()?;
    let fusion = fusion.config(None)?.map(|config| crate::session::Fusion { config, camera: fusion.camera.clone() });
    let request = crate::session::Request {
        crop: crop.plain(),
        focus,
        fused_focus,
        failure: crop.failure.clone(),
        threshold: crop.threshold,
        iou_threshold: crop.iou_threshold,
    };
    Ok(crate::session::prepare(input, &request, cfg, fusion.as_ref(), results, reader)?)
}

/// Before a recording of `runs` runs (each with `focus` tracklets in focus): refuses more
/// score series than a recording can hold, and announces a very large one with its cost.
pub fn check_recording(session: &crate::session::Session, crop: &CropArgs, runs: usize, focus: usize) -> Result<()> {
    crate::record::run::series_budget(runs, crop.max_series, focus).map_err(anyhow::Error::msg)?;
    let cost = session.recording_cost(runs);
    if cost.is_large() {
        eprintln!("{}", cost.note());
    }
    Ok(())
}

/// Set by Ctrl-C: the frame loop stops and the recording is discarded (none is better than a
/// truncated one that looks complete).
pub fn interrupt_flag() -> Arc<AtomicBool> {
    let flag = Arc::new(AtomicBool::new(false));
    let f = flag.clone();
    // A second handler cannot be installed (tests call this more than once): keep the first.
    // None in a program that handles its signals itself (Python): it is asked instead.
    if !crate::stop::embedded() {
        let _ = ctrlc::set_handler(move || f.store(true, Ordering::SeqCst));
    }
    flag
}

/// The command line as typed, for the recording properties.
pub fn command_line() -> String {
    std::env::args().map(|a| if a.contains(' ') { format!("'{a}'") } else { a }).collect::<Vec<_>>().join(" ")
}

/// Closes a recording, moves its file into place (if it has one) and reports it.
pub fn finish_recording(recording: crate::record::Recording, summary: &str, t0: std::time::Instant) -> Result<()> {
    match recording.finish()? {
        Some(written) => {
            let size = std::fs::metadata(&written).map(|m| m.len()).unwrap_or(0);
            eprintln!(
                "{summary}; {} in {:.2} s → {}",
                human_bytes(size),
                t0.elapsed().as_secs_f64(),
                written.display()
            );
            // Not after a recording streamed to stdout or a pipe: the line would land in the stream.
            if std::fs::metadata(&written).is_ok_and(|m| m.is_file()) {
                super::out::outln!("open it with: rerun {}", written.display())?;
            }
        }
        None => eprintln!("{summary}; streamed in {:.2} s", t0.elapsed().as_secs_f64()),
    }
    Ok(())
}

pub fn human_bytes(n: u64) -> String {
    if n >= 1 << 20 {
        format!("{:.1} MB", n as f64 / 1e6)
    } else {
        format!("{:.1} kB", n as f64 / 1e3)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges() {
        assert_eq!(parse_range("3..7"), Ok((3, 7)));
        assert_eq!(parse_range("3..=7"), Ok((3, 8)));
        assert_eq!(parse_range("..4"), Ok((0, 4)));
        assert!(parse_range("7..3").is_err());
        assert!(parse_range("x").is_err());
    }
}
