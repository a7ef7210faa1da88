//! What `replay` and `compare` share on the command line: the crop and sensor flags (parsed into
//! the session layer's [`Crop`]), the `--failure` crop's preparation, Ctrl-C, the summary.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use anyhow::{bail, Result};
use clap::Args;

use crate::data::given::GivenTracks;
use crate::fusion::CameraBox;
use crate::record::frames;
use crate::session::input::Inputs;
pub use crate::session::{read, Crop, Evaluation, Loaded, Sensing, Session};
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
    #[arg(long, value_name = "N|KEY")]
    pub failure: Option<crate::eval::failures::CaseRef>,
    /// Score threshold of the failure events, on the written scores' scale (any threshold the
    /// evaluation prints). Default: each class's best-MOTA threshold.
    #[arg(long, allow_negative_numbers = true)]
    pub threshold: Option<f64>,
    /// KITTI input: the 3D IoU a box needs to match a label in the failure events' evaluation.
    #[arg(long, default_value_t = 0.25)]
    pub iou_threshold: f64,
    /// Stream the recording live to a Rerun viewer started for it (needs `rerun` on the PATH;
    /// with --out, the file is written as well).
    #[arg(long)]
    pub spawn: bool,
    /// Stream the recording live to a running viewer (default rerun+http://127.0.0.1:9876/proxy);
    /// with --out, the file is written as well.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = rerun::DEFAULT_CONNECT_URL)]
    pub connect: Option<String>,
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
    /// renderer does (its nsweeps − 1; the sweeps/ folder).
    #[arg(long, default_value_t = 0, value_name = "N", value_parser = clap::value_parser!(u8).range(0..=20))]
    pub lidar_sweeps: u8,
    /// Record these cameras only (e.g. CAM_FRONT,CAM_BACK). Default: every camera.
    #[arg(long, value_name = "LIST", value_delimiter = ',')]
    pub cameras: Vec<String>,
    /// Keep one LIDAR point per cube of this side in metres (e.g. 0.2): the points are most of
    /// a recording's size. Per-box point counts use every point.
    #[arg(long, value_name = "METRES", value_parser = positive_metres)]
    pub lidar_voxel: Option<f64>,
    /// Colour the points by height above the ground or by intensity.
    #[arg(long, value_enum, default_value = "height")]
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
        let sinks = crate::record::Sinks { out, spawn: self.spawn, connect: self.connect.clone() };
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

impl Prepared {
    /// Where the 3D view opens: near the case's box for a failure crop, else the input's eye.
    pub fn eye(&self) -> crate::record::Eye {
        match self.case_at {
            Some((p, class)) => crate::record::Eye::near(p, self.session.along_x(), class),
            None => self.session.eye(),
        }
    }
}

/// What a recording session records: the input cropped to a scene, frames and focus, and the
/// failure-event thresholds (of `--failure`'s list, which the crop must keep).
pub struct Prepared {
    pub session: Session,
    pub focus: Vec<u32>,
    pub thresholds: Option<Vec<(crate::detections::Class, f64)>>,
    /// The case `--failure` crops, as a line.
    pub case: Option<String>,
    /// Where its box is at its first frame, in the recording's frame (ego-centred on
    /// nuScenes, the sensor's on KITTI), and its class: the 3D view opens there.
    pub case_at: Option<([f64; 2], crate::detections::Class)>,
    /// Its frames on the recording's `frame` timeline, from the one before it to its last.
    pub case_span: Option<(i64, i64)>,
    /// With fusion: the common IDs in focus (`--focus F5`, and a fused case's IDs).
    pub fused_focus: Vec<u32>,
    /// With fusion and `--failure` or `--focus F…`: the camera tracklets of the session's frames
    /// (cropped from those the list was ranked with), so that the camera file is read once.
    pub cams: Option<Vec<Vec<CameraBox>>>,
    /// Under `--results`: the results of the session's frames.
    pub given: Option<GivenTracks>,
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
    let (mut focus, mut fused_focus) = crop.focus_ids()?;
    let fcfg = fusion.config(None)?;
    if fcfg.is_some() && input.is_waymo() {
        bail!("--fusion needs camera tracklets, which the Waymo input does not have");
    }
    if let (Some(id), None) = (fused_focus.first(), &fcfg) {
        bail!("--focus F{id}: common IDs (F…) are the fused output's; they need --fusion");
    }
    let user_fused = fused_focus.clone();
    let mut crop = crop.clone();
    let mut thresholds = None;
    let mut case = None;
    let mut case_at = None;
    let mut case_span = None;
    let mut read_once = None;
    let mut case_focus = Vec::new();
    let mut crop_cams: Option<Vec<Vec<CameraBox>>> = None;
    let mut given = None;
    if let Some(which) = crop.failure.clone() {
        // The whole input ranks the cases; only the crop records (and reads) sensor data.
        let mut whole = CropArgs { scenes: crop.scenes.clone(), range: None, ..crop.clone() };
        whole.sensors.no_sensors = true;
        // Read once: the crop below is taken from the whole session's frames and ground truth.
        let loaded = read(input, crop.no_gt, reader, results)?;
        let spec = loaded.spec.clone();
        let full = Session::crop(loaded, &whole.plain())?;
        let cams = fusion.cameras_of(&fcfg, input, &full.frames, &full.elsewhere)?;
        let full_given = results.map(|p| full.read_results(p)).transpose()?;
        let fusion = fcfg.as_ref().map(|f| (f, cams.as_slice()));
        let ev = full
            .evaluate_run(full_given.as_ref(), cfg, fusion, crop.threshold, None, crop.iou_threshold)?
            .ok_or_else(|| match crop.no_gt {
                true => anyhow::anyhow!("--failure needs ground truth: drop --no-gt"),
                false => {
                    anyhow::anyhow!(
                        "--failure needs ground truth (a dataroot with annotations, --kitti labels, or Waymo's)"
                    )
                }
            })?;
        let list = full.cases(&ev);
        let prefix = crate::record::run::id_prefix(ev.sources.is_some());
        let (n, c) = which.find(&list, prefix).map_err(anyhow::Error::msg)?;
        let key = c.key(prefix);
        case_at = full.case_position(&ev, c).map(|p| (p, c.class));
        // The crop holds the case's scene from its start: a frame's index is its frame in the
        // scene. From the last frame before the case (a one-frame mark is not drawn) to its end.
        case_span = Some((c.frame.saturating_sub(1) as i64, (c.frame + c.frames.max(1) - 1) as i64));
        crop.scenes = vec![c.scene.clone()];
        if crop.range.is_none() {
            crop.range = Some(crate::eval::failures::window(c, 10, 10));
        }
        let tracklets = full.case_tracklets(&ev, c);
        let ids = match ev.sources {
            None => format!("tracker ids {:?}", c.tracker_ids),
            Some(_) => {
                let each: Vec<String> = tracklets
                    .iter()
                    .map(|(id, t)| match t {
                        Some(t) => format!("F{id} (LIDAR tracklet T{t})"),
                        None => format!("F{id} (a camera-only box)"),
                    })
                    .collect();
                format!("fused ids {}", each.join(", "))
            }
        };
        let class = full.class_names().of(c.class);
        case = Some(format!(
            "{} {key}: {:?} in {} frame {} (class {}, GT {}, {ids})",
            n,
            c.kind,
            c.scene,
            c.frame,
            class,
            c.gt_id.as_deref().unwrap_or("none"),
        ));
        if let (Some(text), Some(n)) = (case.as_mut(), &c.nearest) {
            let what = match c.kind {
                crate::eval::failures::CaseKind::Ids => "the pair",
                crate::eval::failures::CaseKind::Fp => "nearest GT object",
                crate::eval::failures::CaseKind::Fn => "nearest written box",
            };
            let iou = n.iou.map_or("none (the evaluation's interpolated box)".into(), |v| format!("{v:.2}"));
            text.push_str(&format!("; {what} {}: {:.2} m, 3D IoU {iou}", n.id, n.distance));
        }
        if let (Some(text), Some(k)) = (case.as_mut(), c.switch) {
            text.push_str(&format!("; a {} ({})", k.name(), k.meaning()));
        }
        if ev.sources.is_some() {
            fused_focus.extend(tracklets.iter().map(|(id, _)| *id));
        }
        case_focus = tracklets.into_iter().filter_map(|(_, t)| t).collect();
        thresholds = Some(ev.thresholds);
        if fcfg.is_some() {
            // The crop keeps the case's scene: its frames' camera tracklets, in order.
            let keep = full.frames.iter().map(|f| f.scene == c.scene);
            crop_cams = Some(cams.into_iter().zip(keep).filter_map(|(v, k)| k.then_some(v)).collect());
        }
        // The crop keeps the case's scene: its frames' results.
        given = full_given.map(|g| g.keep(full.frames.iter().map(|f| f.scene == c.scene)));
        read_once = Some((Loaded { spec, frames: full.frames, gt: full.gt, waymo: full.waymo }, full.elsewhere));
    }
    let session = match read_once {
        Some((loaded, elsewhere)) => {
            let mut s = Session::crop(loaded, &crop.plain())?;
            s.elsewhere.extend(elsewhere);
            s
        }
        None => Session::crop(read(input, crop.no_gt, reader, results)?, &crop.plain())?,
    };
    if let (None, Some(p)) = (&given, results) {
        given = Some(session.read_results(p)?);
    }
    if !focus.is_empty() || !case_focus.is_empty() {
        let ids = session.ids_per_scene(cfg, given.as_ref());
        let recorded = |id: &u32| ids.iter().any(|s| s.contains(id));
        if let Some(id) = focus.iter().find(|id| !recorded(id)) {
            bail!(
                "--focus T{id}: no tracklet T{id} in the recorded frames of {} (tracklet ids restart in every scene)",
                session.scene_names.join(", ")
            );
        }
        // The case's tracklets that the recorded window shows (a switch's previous one may lie before it).
        focus.extend(case_focus.into_iter().filter(recorded));
    }
    if let (false, Some(f)) = (user_fused.is_empty(), &fcfg) {
        // Read once: the recording takes these camera tracklets too.
        let cams = match crop_cams.take() {
            Some(c) => c,
            None => fusion.cameras_of(&fcfg, input, &session.frames, &session.elsewhere)?,
        };
        let written = session.fused_ids_recorded(cfg, f, &cams);
        crop_cams = Some(cams);
        if let Some(id) = user_fused.iter().find(|id| !written.contains(id)) {
            bail!(
                "--focus F{id}: no common ID F{id} written in the recorded frames of {} (common IDs restart in every scene)",
                session.scene_names.join(", ")
            );
        }
    }
    focus.sort_unstable();
    focus.dedup();
    fused_focus.sort_unstable();
    fused_focus.dedup();
    if let Some(c) = &crop_cams {
        debug_assert_eq!(c.len(), session.frames.len());
    }
    Ok(Prepared { session, focus, thresholds, case, case_at, case_span, fused_focus, cams: crop_cams, given })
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
                println!("open it with: rerun {}", written.display());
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
