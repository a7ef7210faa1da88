//! What `replay` and `compare` share: input and ground truth, scene and frame crops, the
//! evaluation pass for failure events, recording properties, Ctrl-C.

use std::collections::HashSet;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use anyhow::{bail, Context, Result};
use clap::Args;

use super::args::InputArgs;
use crate::data::input::FrameSource;
use crate::data::nuscenes::{load_gt, GroundTruth};
use crate::detections::{scene_ranges, Frame};
use crate::eval::nuscenes::{evaluate, failure_events, EvalConfig, EvalResult, SampleEvents};
use crate::fusion::{CameraBox, FusionConfig};
use crate::tracker::config::TrackerConfig;

#[derive(Args, Debug, Clone)]
pub struct CropArgs {
    /// Record only this scene (repeatable). Default: every scene of the input.
    #[arg(long = "scene", value_name = "NAME")]
    pub scenes: Vec<String>,
    /// Record only key frames A..B (half-open, or A..=B) of each scene, counted from 0 at the
    /// scene start. The tracker still runs from the scene start.
    #[arg(long = "frame-range", value_name = "A..B", value_parser = parse_range)]
    pub range: Option<(usize, usize)>,
    /// At most this many per-tracklet score series (tracklets matched at least once) per run.
    #[arg(long, default_value_t = 2000)]
    pub max_series: usize,
    /// Do not load ground truth even when the dataroot has it (no GT boxes, no failure events).
    #[arg(long)]
    pub no_gt: bool,
    /// Open the recording in the Rerun viewer when it is written (needs `rerun` on the PATH).
    #[arg(long)]
    pub spawn: bool,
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

/// The loaded input of a recording session.
pub struct Session {
    pub frames: Vec<Frame>,
    /// Scene index of each frame and the frame's index within its scene.
    pub scene_of: Vec<(u32, usize)>,
    pub scene_names: Vec<String>,
    /// Frames to record.
    pub recorded: Vec<bool>,
    pub gt: Option<GroundTruth>,
    /// Per frame: its GT sample, if any.
    pub gt_of: Vec<Option<usize>>,
    pub inputs: Vec<PathBuf>,
    /// Per scene: its KITTI calibration, when the input is KITTI and the file exists.
    pub calib: Vec<Option<crate::data::kitti::Calib>>,
}

impl Session {
    pub fn load(input: &InputArgs, crop: &CropArgs) -> Result<Session> {
        let spec = input.spec()?;
        let mut frames = input.load()?.frames;
        // Scene selection: keep whole scenes (tracking needs them from the start).
        let ranges = scene_ranges(&frames);
        let names: Vec<String> = ranges.iter().map(|r| frames[r.start].scene.clone()).collect();
        if !crop.scenes.is_empty() {
            let known: HashSet<&str> = names.iter().map(|s| s.as_str()).collect();
            for s in &crop.scenes {
                if !known.contains(s.as_str()) {
                    let mut k: Vec<&str> = known.iter().copied().collect();
                    k.sort();
                    bail!("--scene {s}: no such scene in the input (scenes: {})", k.join(", "));
                }
            }
            let want: HashSet<&str> = crop.scenes.iter().map(|s| s.as_str()).collect();
            let keep: Vec<bool> = ranges
                .iter()
                .zip(&names)
                .flat_map(|(r, n)| std::iter::repeat_n(want.contains(n.as_str()), r.len()))
                .collect();
            let mut it = keep.iter();
            frames.retain(|_| *it.next().expect("same length"));
        }
        let ranges = scene_ranges(&frames);
        let scene_names: Vec<String> = ranges.iter().map(|r| frames[r.start].scene.clone()).collect();
        // Per frame: its scene and its index in that scene.
        let scene_of: Vec<(u32, usize)> =
            ranges.iter().enumerate().flat_map(|(k, r)| (0..r.len()).map(move |i| (k as u32, i))).collect();
        let recorded =
            scene_of.iter().map(|&(_, k)| crop.range.is_none_or(|(a, b)| k >= a && k < b)).collect::<Vec<_>>();
        if !recorded.iter().any(|&r| r) {
            bail!("the frame range records no frame");
        }
        let mut inputs = vec![spec.detections.clone()];
        let (mut gt, mut gt_of) = (None, vec![None; frames.len()]);
        let mut calib = Vec::new();
        match &spec.frames {
            FrameSource::File(p) => inputs.push(p.clone()),
            FrameSource::Kitti { root: k, .. } => {
                // The labels, shown as GT boxes; the failure events then use the nuScenes
                // matching rules (centre distance), a debugging aid, not KITTI's metrics.
                inputs.push(k.path().join("label_02"));
                for s in &scene_names {
                    let p = k.calib_file(s);
                    calib.push(if p.is_file() { Some(crate::data::kitti::read_calib(&p)?) } else { None });
                }
                if !crop.no_gt {
                    let g = crate::data::kitti::ground_truth(k, &frames)?;
                    gt_of = (0..frames.len()).map(Some).collect();
                    gt = Some(g);
                }
            }
            FrameSource::NuScenes { dataroot, version, split } => {
                let t = dataroot.join(version);
                inputs.extend(["scene", "sample", "sample_annotation"].map(|n| t.join(format!("{n}.json"))));
                if !crop.no_gt {
                    let mut g = load_gt(dataroot, version, split)
                        .context("loading ground truth (pass --no-gt to go without)")?;
                    let keep: HashSet<&str> = scene_names.iter().map(|s| s.as_str()).collect();
                    g.samples.retain(|s| keep.contains(s.scene.as_str()));
                    let pos: std::collections::HashMap<&str, usize> =
                        g.samples.iter().enumerate().map(|(i, s)| (s.token.as_str(), i)).collect();
                    gt_of = frames.iter().map(|f| pos.get(f.token.as_str()).copied()).collect();
                    gt = Some(g);
                }
            }
        }
        Ok(Session {
            frames,
            scene_of: scene_of.into_iter().collect(),
            scene_names,
            recorded,
            gt,
            gt_of,
            inputs,
            calib,
        })
    }

    /// Tracks (and fuses, with `fusion`) without a trace and evaluates: the metrics and failure
    /// events of a configuration.
    pub fn evaluate(
        &self,
        cfg: &TrackerConfig,
        fusion: Option<(&FusionConfig, &[Vec<CameraBox>])>,
    ) -> Result<Option<(EvalResult, Vec<SampleEvents>)>> {
        let Some(gt) = &self.gt else { return Ok(None) };
        let outputs = crate::fusion::run(cfg, fusion, &self.frames);
        let preds = crate::eval::input::from_tracker(gt, &self.frames, &outputs)?;
        let meta = serde_json::json!({"use_camera": fusion.is_some(), "use_lidar": true});
        let r = evaluate(gt, &preds, meta, &EvalConfig::default());
        let ev = failure_events(gt, &preds, &r, None);
        Ok(Some((r, ev)))
    }

    /// Input files with sizes and content hashes (BLAKE3), for the recording properties.
    pub fn input_table(&self) -> String {
        let mut s = String::from("| file | bytes | blake3 |\n|---|---|---|\n");
        for p in &self.inputs {
            match hash_file(p) {
                Ok((n, h)) => s.push_str(&format!("| `{}` | {n} | `{h}` |\n", p.display())),
                Err(e) => s.push_str(&format!("| `{}` | ? | {e} |\n", p.display())),
            }
        }
        s
    }
}

fn hash_file(p: &Path) -> std::io::Result<(u64, String)> {
    let mut f = std::fs::File::open(p)?;
    let mut h = blake3::Hasher::new();
    let mut buf = vec![0u8; 1 << 20];
    let mut n = 0u64;
    loop {
        let k = f.read(&mut buf)?;
        if k == 0 {
            break;
        }
        n += k as u64;
        h.update(&buf[..k]);
    }
    Ok((n, h.finalize().to_hex().to_string()))
}

/// Set by Ctrl-C: the frame loop stops and the recording is discarded (none is better than a
/// truncated one that looks complete).
pub fn interrupt_flag() -> Arc<AtomicBool> {
    let flag = Arc::new(AtomicBool::new(false));
    let f = flag.clone();
    // A second handler cannot be installed (tests call this more than once): keep the first.
    let _ = ctrlc::set_handler(move || f.store(true, Ordering::SeqCst));
    flag
}

/// The command line as typed, for the recording properties.
pub fn command_line() -> String {
    std::env::args().map(|a| if a.contains(' ') { format!("'{a}'") } else { a }).collect::<Vec<_>>().join(" ")
}

/// Opens a written recording in the viewer, if one is installed.
pub fn spawn_viewer(path: &Path) {
    match std::process::Command::new("rerun").arg(path).spawn() {
        Ok(_) => eprintln!("opened the Rerun viewer"),
        Err(_) => eprintln!("--spawn: no `rerun` viewer on the PATH (pip install rerun-sdk==0.36.3)"),
    }
}

/// Closes a recording, moves it into place, reports it and opens the viewer if asked.
pub fn finish_recording(
    recording: crate::record::Recording,
    summary: &str,
    t0: std::time::Instant,
    spawn: bool,
) -> Result<()> {
    let written = recording.finish()?.expect("file recording");
    let size = std::fs::metadata(&written).map(|m| m.len()).unwrap_or(0);
    eprintln!("{summary}; {} in {:.2} s → {}", human_bytes(size), t0.elapsed().as_secs_f64(), written.display());
    // Not after a recording streamed to stdout or a pipe: the line would land in the stream.
    if std::fs::metadata(&written).is_ok_and(|m| m.is_file()) {
        println!("open it with: rerun {}", written.display());
    }
    if spawn {
        spawn_viewer(&written);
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
