//! The session layer between the readers and the commands: an input as plain values
//! ([`input::Inputs`]), read, cropped to scenes and frames ([`Crop`]) and evaluated for its
//! failure events, with the GT alignment, the sensor data and the fused-ID provenance the
//! recordings need. The CLI parses its flags into these types; a caller without a command line
//! (the Python package) can build them itself.

pub mod error;
pub mod hota;
pub mod input;
pub mod run;

use std::collections::HashSet;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use error::{bail, Context, Result};

use crate::data::given::GivenTracks;
use crate::data::input::{FrameSource, InputSpec};
use crate::data::nuscenes::{load_gt, GroundTruth};
use crate::detections::{scene_ranges, Frame};
use crate::eval::nuscenes::{evaluate, event_thresholds, failure_events_at, EvalConfig, SampleEvents};
use crate::fusion::{CameraBox, FusionConfig};
use crate::notes::say_once;
use crate::record::frames::{self, Recorded, Run};
use crate::record::{Ego, Recording, View};
use crate::tracker::config::{Choice, TrackerConfig};
use input::Inputs;
use rerun::{RecordingStream, RecordingStreamError};

/// What a session keeps of its input: the scenes (none: every scene), a range of frames to
/// record in each (counted from the scene's start; the tracker still runs from there), whether
/// to go without ground truth, and the sensor data to record.
#[derive(Clone, Debug, Default)]
pub struct Crop {
    pub scenes: Vec<String>,
    pub range: Option<(usize, usize)>,
    pub no_gt: bool,
    pub sensors: Sensing,
}

/// Which sensor data to record (the CLI's `--no-sensors`, `--lidar-sweeps`, `--cameras`,
/// `--lidar-voxel`, `--lidar-color`).
#[derive(Clone, Debug, Default)]
pub struct Sensing {
    pub no_sensors: bool,
    /// Earlier nuScenes sweeps to add to each key frame's, at most 20.
    pub lidar_sweeps: u8,
    /// Cameras to record; none: every camera.
    pub cameras: Vec<String>,
    pub style: crate::record::sensors::PointStyle,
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
    /// Scene index of each frame (the first half of `scene_of`).
    pub scene_of_index: Vec<u32>,
    /// The KITTI root, when the input is KITTI (tracker frame = the sensor's).
    pub kitti: Option<crate::data::kitti::KittiRoot>,
    /// Tokens of the input's frames in scenes left out (`--scene`, `--failure`).
    pub elsewhere: HashSet<String>,
    /// Waymo input: the frames' poses and keys, and the ground truth as evaluated.
    pub waymo: Option<WaymoFrames>,
    /// The frames' sensor files (nuScenes input with them, unless --no-sensors).
    pub sensors: Option<crate::data::sensors::Sensors>,
    pub point_style: crate::record::sensors::PointStyle,
}

/// The sensor files of a nuScenes session's frames; none, with one line saying so, when the
/// dataroot has no sensor files; a count of the files it lacks.
fn sensors_of(
    dataroot: &Path,
    version: &str,
    tokens: &[&str],
    a: &Sensing,
) -> Result<Option<crate::data::sensors::Sensors>> {
    // Metadata-only dataroots (no samples/) are common: the sensor tables are not even read.
    if !dataroot.join("samples").is_dir() {
        return Ok(announced(crate::data::sensors::Sensors::default(), dataroot));
    }
    use crate::data::sensors as ds;
    // A fault in the sensor tables costs the points and images, not the run; a --cameras the
    // dataroot does not have is the user's to fix.
    let without = |e: crate::data::Error| {
        say_once(&format!("warning: no sensor data: {e}"));
        Ok(None)
    };
    let all = match ds::nuscenes_cameras(dataroot, version) {
        Ok(all) => all,
        Err(e) => return without(e),
    };
    let cameras = ds::chosen_cameras(&dataroot.join(version).join("sensor.json"), &all, &a.cameras)?;
    match ds::nuscenes(dataroot, version, tokens, &ds::SensorOptions { sweeps: a.lidar_sweeps as usize, cameras }) {
        Ok(s) => Ok(announced(s, dataroot)),
        Err(e) => without(e),
    }
}

/// Sensor data found under `root`, or none with one line saying so; a count of the files the
/// frames lack.
fn announced(s: crate::data::sensors::Sensors, dataroot: &Path) -> Option<crate::data::sensors::Sensors> {
    if !s.bad_calib.is_empty() {
        say_once(&format!(
            "warning: the calibration of {} is not a rigid transform: no sensor data for it",
            s.bad_calib.join(", ")
        ));
    }
    if s.is_empty() {
        say_once(&format!(
            "no sensor files in {} (samples/, or velodyne/ and image_02/ on KITTI): no LIDAR points or camera images",
            dataroot.display()
        ));
        return None;
    }
    if s.missing > 0 {
        say_once(&format!(
            "warning: {} sensor files of these frames are not in {}: those frames have no points or images",
            s.missing,
            dataroot.display()
        ));
    }
    Some(s)
}

/// What a Waymo session has besides its frames, per session frame.
#[derive(Clone)]
pub struct WaymoFrames {
    /// Each frame's pose (vehicle → world); the identity without segments.
    pub poses: Vec<crate::data::waymo::input::Pose>,
    pub keys: Vec<(String, i64)>,
    /// The poses are the segments' (else each frame stays in its own vehicle frame).
    pub posed: bool,
    /// The ground truth of the session's contexts, in the vehicle frame, as the metric reads it.
    pub gt: Vec<crate::data::waymo::WaymoObject>,
    /// The files read.
    pub inputs: Vec<PathBuf>,
    /// Where each frame's record is (its sensor data), none without segments.
    pub records: Vec<Option<crate::data::waymo::sensors::RecordAt>>,
}

/// The sensor data of a Waymo session's recorded frames, read from their records when they
/// are recorded. What the recording shows (range images, which cameras) is what the first
/// three recorded records of each context have, together (a frame may lack a camera).
fn waymo_sensors(w: &WaymoFrames, recorded: &[bool], a: &Sensing) -> Result<Option<crate::data::sensors::Sensors>> {
    use crate::data::waymo::sensors as ws;
    let at: Vec<&ws::RecordAt> =
        w.records.iter().zip(recorded).filter_map(|(r, &k)| r.as_ref().filter(|_| k)).collect();
    let Some(first) = at.first() else { return Ok(None) };
    // Records are read again by their offset: a pipe cannot be.
    if let Some(p) = at.iter().map(|r| &r.file).find(|p| !std::fs::metadata(p).is_ok_and(|m| m.is_file())) {
        say_once(&format!(
            "no sensor data: {} is not a regular file (a frame's record is read again when it is recorded)",
            p.display()
        ));
        return Ok(None);
    }
    let (mut lidar, mut all) = (false, Vec::<String>::new());
    let mut contexts: Vec<&str> = w.keys.iter().zip(recorded).filter(|(_, &k)| k).map(|(k, _)| k.0.as_str()).collect();
    contexts.dedup();
    for ctx in contexts {
        let read: Vec<_> = w
            .keys
            .iter()
            .zip(&w.records)
            .zip(recorded)
            .filter(|((k, _), &r)| r && k.0 == ctx)
            .filter_map(|((_, r), _)| r.as_ref())
            .take(3)
            .map(|r| r.read())
            .collect();
        for f in read.iter().filter_map(|r| r.as_ref().ok()) {
            let (l, cams) = ws::contents(f);
            lidar |= l;
            for c in cams {
                if !all.contains(&c) {
                    all.push(c);
                }
            }
        }
        // None of them reads: said once here (the frames' own faults are said as they are recorded).
        if let (false, Some(Err(e))) = (read.iter().any(|r| r.is_ok()), read.first()) {
            say_once(&format!("warning: no sensor data for context {}: {e}", crate::data::waymo::shown(ctx)));
        }
    }
    all.sort_by_key(|c| ws::CAMERAS.iter().position(|k| k == c));
    if a.lidar_sweeps > 0 {
        say_once("--lidar-sweeps: a Waymo frame has one range image per LIDAR, so there are no earlier sweeps to add");
    }
    if !lidar && all.is_empty() {
        say_once(&format!(
            "no sensor data in the segments (the recorded frames of {} have no range images or camera images): no LIDAR points or camera images",
            first.file.display()
        ));
        return Ok(None);
    }
    let channels = crate::data::sensors::chosen_cameras(&first.file, &all, &a.cameras)?;
    let records = w
        .records
        .iter()
        .zip(&w.poses)
        .zip(recorded)
        .map(|((r, p), &k)| Some((r.clone().filter(|_| k)?, p.rigid())))
        .collect();
    Ok(Some(crate::data::sensors::waymo(records, lidar, channels)))
}

/// An input as read, before the crop: frames and ground truth, with the nuScenes or KITTI
/// input's specification, or a Waymo input's own data.
struct Loaded {
    spec: Option<InputSpec>,
    frames: Vec<Frame>,
    gt: Option<GroundTruth>,
    waymo: Option<WaymoFrames>,
}

/// Reads the input's frames and, for nuScenes input unless `no_gt`, its ground truth. The
/// detections and the annotations are the two big files (0.5 and 0.75 GB on the 150-scene
/// benchmark set): parsed side by side. `cfg`: the tracker to run on the detections (their
/// scores and velocities are checked for it), or none under the `results` file.
fn read(input: &Inputs, no_gt: bool, cfg: Option<&TrackerConfig>, results: Option<&Path>) -> Result<Loaded> {
    if input.is_waymo() {
        return read_waymo(input, no_gt, cfg, results);
    }
    let spec = input.spec()?;
    let gt_tables = match &spec.frames {
        FrameSource::NuScenes { dataroot, version, split } if !no_gt => Some((dataroot, version, split)),
        _ => None,
    };
    let frames = || match cfg {
        Some(c) => input.load(Some(c)),
        None => input.load_under_results(),
    };
    let (loaded, gt) = rayon::join(frames, || gt_tables.map(|(d, v, s)| load_gt(d, v, s)));
    let gt = gt.transpose().context("loading ground truth (pass --no-gt to go without)")?;
    Ok(Loaded { spec: Some(spec), frames: loaded?.frames, gt, waymo: None })
}

/// [`read`] on Waymo input: segments (with the detections, or under `results` without), or
/// without segments the frames the ground truth and the results name, each in its own
/// vehicle frame. The ground truth: `--waymo-gt`, else the segments' laser labels.
fn read_waymo(input: &Inputs, no_gt: bool, cfg: Option<&TrackerConfig>, results: Option<&Path>) -> Result<Loaded> {
    use crate::data::waymo::{input as wi, read_objects, Role};
    let mut inputs = Vec::new();
    let (run, gt, posed) = match &input.waymo_frames {
        Some(f) => {
            let mut run = input.read_waymo_frames(cfg.is_some())?;
            if let Some(c) = cfg {
                input.check_waymo_scores(&mut run, c);
            }
            inputs.extend(crate::data::waymo::segment_files(f)?);
            let gt = match no_gt {
                true => None,
                false => Some(
                    input::waymo_gt_of(input.waymo_gt.as_deref(), &mut run)
                        .context("loading ground truth (pass --no-gt to go without)")?,
                ),
            };
            (run, gt, true)
        }
        None => {
            let gt_path = input.waymo_gt.as_deref().expect("Waymo input");
            if cfg.is_some() && results.is_some() {
                bail!(
                    "--waymo-gt without --waymo-frames: cbmot's tracker runs in the world frame, which needs the \
                     segments' poses; give --waymo-frames SEGMENTS, or another tracker's results on both sides"
                );
            }
            let Some(r) = results else {
                bail!(
                    "--waymo-gt without --waymo-frames shows another tracker's results: give --results TRACKS.bin, \
                     or the tracker's input (--waymo-frames SEGMENTS --detections DETS.bin)"
                )
            };
            let (g, res) = rayon::join(|| input::read_waymo_gt(gt_path), || read_objects(r, Role::Results));
            let (g, res) = (g?, res?);
            let keys: HashSet<(&str, i64)> = g.iter().map(|o| (o.context.as_str(), o.timestamp)).collect();
            if !g.is_empty()
                && !res.is_empty()
                && !res.iter().any(|o| keys.contains(&(o.context.as_str(), o.timestamp)))
            {
                bail!(
                    "{}: none of its frames is a frame of the ground truth {} (field frame_timestamp_micros; results \
                     of other segments, or timestamps of another run?)",
                    r.display(),
                    gt_path.display()
                );
            }
            let contexts: HashSet<&str> = g.iter().map(|o| o.context.as_str()).collect();
            let foreign = res.iter().filter(|o| !contexts.contains(o.context.as_str())).count();
            if foreign > 0 {
                say_once(&format!(
                    "{}: {foreign} objects are in contexts the ground truth does not have: they all count as false positives",
                    r.display()
                ));
            }
            let frames = wi::frames_of_objects([g.as_slice(), res.as_slice()]);
            let dets = input.detections.as_deref().map(|d| read_objects(d, Role::Detections)).transpose()?;
            let dets_path = input.detections.as_deref().unwrap_or(gt_path);
            let run = wi::assemble(gt_path, frames, dets_path, dets.unwrap_or_default(), false)?;
            say_once(
                "no segments (--waymo-frames): each frame is shown in its own vehicle frame, without the ego's motion",
            );
            (run, (!no_gt).then_some(g), false)
        }
    };
    inputs.extend(input.detections.iter().cloned());
    if let Some(g) = &input.waymo_gt {
        // Ground truth from segments: their files.
        inputs.extend(if g.is_dir() { crate::data::waymo::segment_files(g)? } else { vec![g.clone()] });
    }
    let gt_samples = match gt.as_ref() {
        None => None,
        Some(g) => {
            let (samples, outside) = wi::ground_truth(&run, g);
            let gt_path = input.waymo_gt.as_deref().unwrap_or(Path::new("the segments"));
            if outside > 0 && outside == g.len() {
                bail!(
                    "{}: none of its {outside} objects is in a frame of the segments (fields context_name, \
                     frame_timestamp_micros: the ground truth of other segments, or timestamps of another run?)",
                    gt_path.display()
                );
            }
            if outside > 0 {
                say_once(&format!(
                    "{}: {outside} objects are in frames the segments do not have (other segments?): left out",
                    gt_path.display()
                ));
            }
            Some(samples)
        }
    };
    let keys: HashSet<(&str, i64)> = run.keys.iter().map(|(c, t)| (c.as_str(), *t)).collect();
    let gt: Vec<_> =
        gt.unwrap_or_default().into_iter().filter(|o| keys.contains(&(o.context.as_str(), o.timestamp))).collect();
    let waymo = WaymoFrames { poses: run.poses, keys: run.keys, posed, gt, inputs, records: run.records };
    Ok(Loaded { spec: None, frames: run.frames, gt: gt_samples, waymo: Some(waymo) })
}

/// The cutoffs of an evaluation's failure events: a score threshold per class when
/// `thresholds` are given, else `threshold` for every class, else each class's best-MOTA
/// threshold; and on KITTI the 3D IoU a box needs to match a label.
#[derive(Clone, Copy, Debug)]
pub struct Cutoffs<'a> {
    pub threshold: Option<f64>,
    pub thresholds: Option<&'a [(crate::detections::Class, f64)]>,
    pub iou: f64,
}

impl Session {
    /// The session of `crop`, its scores and velocities checked for `cfg` (the tracker to run).
    pub fn load(input: &Inputs, crop: &Crop, cfg: &TrackerConfig) -> Result<Session> {
        Session::crop(read(input, crop.no_gt, Some(cfg), None)?, crop)
    }

    /// The session of `crop` under another tracker's `results` (`--results`): no tracker runs.
    pub fn load_under_results(input: &Inputs, crop: &Crop, results: &Path) -> Result<Session> {
        Session::crop(read(input, crop.no_gt, None, Some(results))?, crop)
    }

    /// Another tracker's results (a nuScenes results file, a KITTI results folder) for the
    /// session's frames; what the reader noticed is said on stderr.
    pub fn read_results(&self, path: &Path) -> Result<GivenTracks> {
        let given = match (&self.kitti, &self.waymo) {
            (Some(_), _) => GivenTracks::read_kitti(path, &self.frames)?,
            (None, Some(w)) => GivenTracks::read_waymo(path, &self.frames, &w.poses, &w.keys, &self.elsewhere)?,
            (None, None) => GivenTracks::read_nuscenes(path, &self.frames)?,
        };
        for n in &given.notes {
            say_once(&format!("note: {n}"));
        }
        Ok(given)
    }

    /// The results' tracker's decisions on the session's frames (`replay --decisions`).
    pub fn read_decisions(&self, given: &mut GivenTracks, path: &Path) -> Result<()> {
        for n in given.read_decisions(path, &self.frames)? {
            say_once(&format!("note: {n}"));
        }
        Ok(())
    }

    /// The session of `crop` from an input already read ([`read`]).
    fn crop(loaded: Loaded, crop: &Crop) -> Result<Session> {
        let Loaded { spec, mut frames, gt: mut nuscenes_gt, mut waymo } = loaded;
        // Scene selection: keep whole scenes (tracking needs them from the start).
        let ranges = scene_ranges(&frames);
        let names: Vec<String> = ranges.iter().map(|r| frames[r.start].scene.clone()).collect();
        let mut elsewhere = HashSet::new();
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
            let (kept, left): (Vec<Frame>, Vec<Frame>) =
                frames.into_iter().partition(|_| *it.next().expect("same length"));
            frames = kept;
            elsewhere.extend(left.into_iter().map(|f| f.token));
            if let Some(w) = &mut waymo {
                let (mut a, mut b, mut c) = (keep.iter(), keep.iter(), keep.iter());
                w.poses.retain(|_| *a.next().expect("same length"));
                w.keys.retain(|_| *b.next().expect("same length"));
                w.records.retain(|_| *c.next().expect("same length"));
                w.gt.retain(|o| want.contains(o.context.as_str()));
            }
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
        let mut inputs = spec.iter().map(|s| s.detections.clone()).collect::<Vec<_>>();
        let (mut gt, mut gt_of) = (None, vec![None; frames.len()]);
        let mut calib = Vec::new();
        let mut kitti = None;
        let mut sensors = None;
        match spec.as_ref().map(|s| &s.frames) {
            None => {
                inputs.extend(waymo.iter().flat_map(|w| w.inputs.iter().cloned()));
                if let Some(w) = waymo.as_ref().filter(|_| !crop.sensors.no_sensors) {
                    sensors = waymo_sensors(w, &recorded, &crop.sensors)?;
                }
            }
            Some(FrameSource::File(p)) => inputs.push(p.clone()),
            Some(FrameSource::Kitti { root: k, .. }) => {
                // The files read, each with its hash: per recorded sequence its detections of
                // the three classes, labels (GT boxes and the failure events) and calibration.
                // (The reader reads the labels too, for the sequence's length.)
                inputs.clear();
                for s in &scene_names {
                    inputs.extend(["Car", "Pedestrian", "Cyclist"].map(|c| k.detection_file(c, s)));
                    inputs.extend([k.label_file(s), k.calib_file(s)].into_iter().filter(|p| p.is_file()));
                    let p = k.calib_file(s);
                    calib.push(if p.is_file() { Some(crate::data::kitti::read_calib(&p)?) } else { None });
                }
                kitti = Some(k.clone());
                if let Some(c) = crop.sensors.cameras.iter().find(|c| *c != "image_02") {
                    bail!("--cameras {c}: a KITTI root has one camera, image_02");
                }
                if crop.sensors.lidar_sweeps > 0 {
                    say_once(
                        "--lidar-sweeps: KITTI has one velodyne file per frame, so there are no earlier sweeps to add",
                    );
                }
                if !crop.sensors.no_sensors {
                    let keys: Vec<Option<(String, u32, usize)>> = frames
                        .iter()
                        .zip(&scene_of)
                        .zip(&recorded)
                        .map(|((f, s), &r)| {
                            r.then(|| (f.scene.clone(), crate::data::kitti::frame_of_token(&f.token), s.0 as usize))
                        })
                        .collect();
                    sensors = announced(crate::data::sensors::kitti(k.root(), &keys, &calib), k.root());
                }
                if !crop.no_gt {
                    let g = crate::data::kitti::ground_truth(k, &frames)?;
                    gt_of = (0..frames.len()).map(Some).collect();
                    gt = Some(g);
                }
            }
            Some(FrameSource::NuScenes { dataroot, version, .. }) => {
                let t = dataroot.join(version);
                inputs.extend(["scene", "sample", "sample_annotation"].map(|n| t.join(format!("{n}.json"))));
                if !crop.sensors.no_sensors {
                    // The recorded frames' only (the others are tracked, not drawn): "" names none.
                    let tokens: Vec<&str> =
                        frames.iter().zip(&recorded).map(|(f, &r)| if r { f.token.as_str() } else { "" }).collect();
                    sensors = sensors_of(dataroot, version, &tokens, &crop.sensors)?;
                }
            }
        }
        // nuScenes and Waymo ground truth (KITTI's is read above): the kept scenes' samples.
        if let Some(mut g) = nuscenes_gt.take().filter(|_| kitti.is_none()) {
            let keep: HashSet<&str> = scene_names.iter().map(|s| s.as_str()).collect();
            g.samples.retain(|s| keep.contains(s.scene.as_str()));
            let pos: std::collections::HashMap<&str, usize> =
                g.samples.iter().enumerate().map(|(i, s)| (s.token.as_str(), i)).collect();
            gt_of = frames.iter().map(|f| pos.get(f.token.as_str()).copied()).collect();
            gt = Some(g);
        }
        Ok(Session {
            frames,
            scene_of_index: scene_of.iter().map(|x| x.0).collect(),
            kitti,
            scene_of: scene_of.into_iter().collect(),
            scene_names,
            recorded,
            gt,
            gt_of,
            inputs,
            calib,
            elsewhere,
            waymo,
            sensors,
            point_style: crop.sensors.style,
        })
    }

    /// Tracks (and fuses, with `fusion`) without a trace and evaluates: the metrics and failure
    /// events of a configuration, at `thresholds` per class when given, else at `threshold` for
    /// every class, else at each class's best-MOTA threshold.
    pub fn evaluate(
        &self,
        cfg: &TrackerConfig,
        fusion: Option<(&FusionConfig, &[Vec<CameraBox>])>,
        cut: &Cutoffs,
    ) -> Result<Option<Evaluation>> {
        if self.gt.is_none() {
            return Ok(None);
        }
        let (outputs, sources) = crate::fusion::run_with_sources(cfg, fusion, &self.frames);
        let written = Written { outputs, sources, use_camera: fusion.is_some(), given: None };
        self.evaluate_written(written, cut)
    }

    /// The evaluation of what a run writes: `given` results ([`Session::evaluate_given`]),
    /// else the tracker `cfg` with `fusion` ([`Session::evaluate`]).
    pub fn evaluate_run(
        &self,
        given: Option<&GivenTracks>,
        cfg: &TrackerConfig,
        fusion: Option<(&FusionConfig, &[Vec<CameraBox>])>,
        cut: &Cutoffs,
    ) -> Result<Option<Evaluation>> {
        match given {
            Some(g) => self.evaluate_given(g, cut),
            None => self.evaluate(cfg, fusion, cut),
        }
    }

    /// Adds a results file's files to the inputs; a detections file that does not exist was
    /// not read (results can be replayed without one) and leaves the table.
    pub fn add_results_inputs(&mut self, g: &GivenTracks) {
        self.inputs.retain(|p| p.is_file());
        self.inputs.extend(g.files.iter().cloned());
    }

    /// [`Session::evaluate`] of another tracker's results: a KITTI folder is evaluated from its
    /// files, as `cbmot eval --kitti --results` does; nuScenes boxes as the file has them.
    pub fn evaluate_given(&self, given: &GivenTracks, cut: &Cutoffs) -> Result<Option<Evaluation>> {
        let written = Written { outputs: given.outputs.clone(), sources: None, use_camera: false, given: Some(given) };
        self.evaluate_written(written, cut)
    }

    /// The evaluation of written boxes; none without ground truth.
    fn evaluate_written(&self, w: Written, cut: &Cutoffs) -> Result<Option<Evaluation>> {
        let Some(gt) = &self.gt else { return Ok(None) };
        if let Some(root) = &self.kitti {
            let dir = w.given.filter(|g| g.kitti).map(|g| g.path.as_path());
            return self.evaluate_kitti(root, w.outputs, dir, cut.threshold, cut.thresholds, cut.iou).map(Some);
        }
        if let Some(wf) = &self.waymo {
            return Ok(Some(self.evaluate_waymo(wf, w, cut.threshold, cut.thresholds)));
        }
        let (outputs, sources) = (w.outputs, w.sources);
        let preds = crate::eval::input::from_tracker(gt, &self.frames, &outputs)?;
        let meta = serde_json::json!({"use_camera": w.use_camera, "use_lidar": true});
        let result = evaluate(gt, &preds, meta, &EvalConfig::default());
        let thresholds = match cut.thresholds {
            Some(t) => t.to_vec(),
            None => event_thresholds(&result, cut.threshold),
        };
        let events = failure_events_at(gt, &preds, &result, &thresholds);
        let counts = crate::eval::failures::evaluation_counts(&result, &thresholds);
        let table = crate::eval::report::table(&result);
        Ok(Some(Evaluation {
            table,
            events,
            thresholds,
            counts,
            name: "nuScenes",
            sources,
            written: outputs,
            match_iou: Vec::new(),
            hota: hota_parts(&result),
        }))
    }

    /// The official Waymo evaluation of what a run wrote (another tracker's objects as read,
    /// or the tracker's boxes back in each frame's vehicle frame) and its events: each type's
    /// at `thresholds` when given, else at `threshold`, else at its LEVEL_2 best cutoff
    /// (waymo-eval §5.2), with the recording's IDs.
    fn evaluate_waymo(
        &self,
        wf: &WaymoFrames,
        w: Written,
        threshold: Option<f64>,
        thresholds: Option<&[(crate::detections::Class, f64)]>,
    ) -> Evaluation {
        use crate::data::waymo::{input::tracker_class, ObjectType};
        use crate::eval::waymo::{self as we, Config};
        let kept: HashSet<&str> = self.scene_names.iter().map(|s| s.as_str()).collect();
        let preds = match w.given.and_then(|g| g.waymo.as_ref()) {
            Some(all) => all.iter().filter(|o| kept.contains(o.context.as_str())).cloned().collect(),
            None => crate::data::waymo::input::results_of(&wf.poses, &wf.keys, &w.outputs),
        };
        let contexts = we::group(&preds, &wf.gt);
        let cfg = Config::default();
        let mut e = we::evaluate(&contexts, &cfg);
        let class = |t: ObjectType| tracker_class(t, true).expect("every type has a class");
        let given =
            |t: ObjectType| thresholds.and_then(|v| v.iter().find(|x| x.0 == class(t))).map(|x| x.1).or(threshold);
        let cutoffs = ObjectType::ALL.map(|t| given(t).map_or_else(|| we::event_cutoff(&e, t), |c| c as f32));
        // Signs are listed only when the run has them (tracked with --waymo-signs, or in the
        // results): otherwise every sign is a miss nobody asked about.
        let sign = crate::detections::Class::TrafficCone;
        let signs = preds.iter().any(|o| o.kind == ObjectType::Sign)
            || self.frames.iter().any(|f| f.detections.iter().any(|d| d.class == sign));
        // A type without ground truth in these contexts is not counted by the metric (no
        // denominator): its boxes are not listed either, so the cases add up to its counts.
        let counted = |t: ObjectType| we::type_level(&e.breakdowns, t, 2).num_objects_gt > 0;
        let listed: Vec<ObjectType> =
            ObjectType::ALL.into_iter().filter(|&t| (t != ObjectType::Sign || signs) && counted(t)).collect();
        let mut events = we::failure_events_at(&contexts, &cfg, cutoffs);
        events.retain(|e| listed.contains(&e.object_type));
        // The recording's ID of a prediction: a results file's number for it, else the tracker's own.
        let by_name = w.given.map(|g| g.numbers());
        let numbers = |id: &str| match &by_name {
            Some(f) => f(id),
            None => id.parse().ok(),
        };
        let index: std::collections::HashMap<(&str, i64), usize> =
            wf.keys.iter().enumerate().map(|(i, (c, t))| ((c.as_str(), *t), i)).collect();
        // The events are per GT sample, as nuScenes' are (every Waymo frame has one).
        let samples = self.gt.as_ref().map_or(&[][..], |g| g.samples.as_slice());
        let mut per: Vec<SampleEvents> =
            samples.iter().map(|s| SampleEvents { token: s.token.clone(), events: Vec::new() }).collect();
        for ev in &events {
            let Some(&i) = index.get(&(ev.context.as_str(), ev.timestamp)) else { continue };
            let Some(k) = self.gt_of[i] else { continue };
            let pose = &wf.poses[i];
            let place = |c: [f64; 3]| {
                let p = pose.to_world(c);
                [p[0], p[1]]
            };
            per[k].events.push(we::frame_event(ev, numbers, place));
        }
        // HOTA at the evaluation's own cutoffs, of the listed types.
        e.hota = we::hota(&contexts, &cfg, &e, false);
        e.hota.retain(|(t, _)| listed.contains(t));
        let hota_classes: Vec<_> = e.hota.iter().map(|(t, h)| (class(*t), h)).collect();
        let hota = hota_parts_of(&hota_classes);
        let l2 = |f: fn(&we::BreakdownMetrics) -> i64| -> usize {
            listed.iter().map(|&t| f(we::type_level(&e.breakdowns, t, 2)) as usize).sum()
        };
        // The evaluation's own counts are those of its cutoffs: not of cutoffs given.
        let counts = (threshold.is_none() && thresholds.is_none())
            .then(|| (l2(|b| b.mismatches), l2(|b| b.false_positives), l2(|b| b.misses)));
        Evaluation {
            table: we::table(&e),
            events: per,
            thresholds: listed.iter().map(|&t| (class(t), cutoffs[t.index()] as f64)).collect(),
            counts,
            name: "Waymo",
            sources: None,
            written: w.outputs,
            match_iou: ObjectType::ALL.iter().map(|&t| (class(t), cfg.iou_thresholds[t.index()] as f64)).collect(),
            hota,
        }
    }

    /// The KITTI evaluation of the tracker's output (AB3DMOT's script, 3D IoU ≥ `iou`) and its
    /// failure events per frame, for Car, Pedestrian and Cyclist (recorded as bicycle).
    fn evaluate_kitti(
        &self,
        root: &crate::data::kitti::KittiRoot,
        outputs: Vec<Vec<crate::tracker::OutputBox>>,
        dir: Option<&Path>,
        threshold: Option<f64>,
        thresholds: Option<&[(crate::detections::Class, f64)]>,
        iou: f64,
    ) -> Result<Evaluation> {
        use crate::eval::kitti::{ClassData, EvalClass, KittiEventKind, Results};
        use crate::eval::nuscenes::{FailureKind, FrameEvent};
        let texts = match dir {
            Some(_) => Vec::new(),
            None => crate::data::kitti::render_results(&self.frames, &outputs),
        };
        let results = dir.map_or(Results::Texts(&texts), Results::Dir);
        let inputs = crate::eval::kitti::eval_inputs(root, &self.scene_names, results)?;
        let index: std::collections::HashMap<(&str, u32), usize> = self
            .frames
            .iter()
            .enumerate()
            .map(|(i, f)| ((f.scene.as_str(), crate::data::kitti::frame_of_token(&f.token)), i))
            .collect();
        let mut events: Vec<SampleEvents> =
            self.frames.iter().map(|f| SampleEvents { token: f.token.clone(), events: Vec::new() }).collect();
        let (mut used, mut counts, mut table) = (Vec::new(), (0usize, 0usize, 0usize), String::new());
        let mut hotas = Vec::new();
        for class in EvalClass::ALL {
            let Some(c) = crate::data::kitti::class_of(match class {
                EvalClass::Car => "Car",
                EvalClass::Pedestrian => "Pedestrian",
                EvalClass::Cyclist => "Cyclist",
            }) else {
                continue;
            };
            let data = ClassData::prepare(class, &inputs);
            if !data.has_tracks() {
                continue;
            }
            let given = thresholds.and_then(|t| t.iter().find(|x| x.0 == c)).map(|x| x.1).or(threshold);
            let (e, t, evs, m) = data.failure_events(iou, given);
            table.push_str(&format!(
                "{:<11} sAMOTA {:.4}  AMOTA {:.4}  best-MOTA threshold {}: MOTA {:.4}",
                class.name(),
                e.samota,
                e.amota,
                crate::eval::kitti::threshold_text(e.best_threshold, 4),
                e.best.mota
            ));
            if let Some(h) = &e.hota {
                table.push_str(&format!(
                    "  HOTA {:.3} (DetA {:.3}, AssA {:.3}; 3D IoU)",
                    h.value("hota"),
                    h.value("deta"),
                    h.value("assa")
                ));
            }
            table.push('\n');
            // At the best-MOTA threshold the evaluation's own pass (`best`) is the reference; at a
            // given threshold the evaluation has no pass of its own, and the events' pass is it.
            let m = if given.is_none() { &e.best } else { &m };
            counts.0 += m.id_switches as usize;
            counts.1 += m.fp as usize;
            counts.2 += m.fn_ as usize;
            if let Some(h) = e.hota {
                hotas.push((c, h));
            }
            used.push((c, t));
            for k in evs {
                let Some(&i) = index.get(&(k.sequence.as_str(), k.frame as u32)) else { continue };
                let xy = k.xy.unwrap_or([0.0, 0.0]);
                let gt = k.gt_id.map(|g| (format!("{}:{g}", k.sequence), xy));
                let pred = k.tracker_id.map(|t| (t.to_string(), xy));
                let kind = match k.kind {
                    KittiEventKind::Fp => FailureKind::Fp,
                    KittiEventKind::Fn => FailureKind::Fn,
                    KittiEventKind::IdSwitch => FailureKind::IdSwitch,
                };
                events[i].events.push(FrameEvent {
                    kind,
                    class: c,
                    gt,
                    pred,
                    distance: None,
                    previous_pred: k.previous_id.map(|p| p.to_string()),
                    score: k.score,
                });
            }
        }
        let match_iou = used.iter().map(|&(c, _)| (c, iou)).collect();
        let hota_classes: Vec<_> = hotas.iter().map(|(c, h)| (*c, h)).collect();
        let hota = hota_parts_of(&hota_classes);
        Ok(Evaluation {
            table,
            events,
            thresholds: used,
            counts: Some(counts),
            name: "KITTI",
            sources: None,
            written: outputs,
            match_iou,
            hota,
        })
    }

    /// The ranked failure cases of an evaluation (`cbmot failures`).
    pub fn cases(&self, ev: &Evaluation) -> Vec<crate::eval::failures::Case> {
        let mut places = Vec::new();
        let mut evs: Vec<&[crate::eval::nuscenes::FrameEvent]> = Vec::new();
        for (i, k) in self.gt_of.iter().enumerate() {
            if let Some(k) = k {
                let (si, fi) = self.scene_of[i];
                places.push(crate::eval::failures::SamplePlace { scene: &self.scene_names[si as usize], frame: fi });
                evs.push(&ev.events[*k].events);
            }
        }
        // The association cases after the others: their ranks follow the list's.
        let mut list = crate::eval::failures::cases(&places, &evs, &ev.thresholds);
        list.extend(crate::eval::failures::assoc_cases(&places, &evs, &ev.thresholds));
        for c in &mut list {
            if let Some(i) = self.frame_of_case(c) {
                c.nearest = self.nearest(ev, c, i);
                c.switch = self.switch_kind(ev, c, i);
            }
        }
        list
    }

    /// The kind of a listed ID switch at its first frame (see [`crate::eval::failures::SwitchKind`]):
    /// from the written boxes and the GT, the previous track is on another object when it would
    /// match it by the evaluation's rule (nuScenes: centre within 2 m; KITTI: 3D IoU at least
    /// the evaluation's).
    fn switch_kind(
        &self,
        ev: &Evaluation,
        c: &crate::eval::failures::Case,
        i: usize,
    ) -> Option<crate::eval::failures::SwitchKind> {
        use crate::eval::failures::{CaseKind, SwitchKind};
        let (&[previous, new], CaseKind::Ids) = (c.tracker_ids.as_slice(), c.kind) else { return None };
        let sample = self.sample_at(i)?;
        let written = |k: usize, id: u32| ev.written[k].iter().find(|b| b.id == id);
        let scene = self.scene_of[i].0;
        let earlier = (0..i).rev().take_while(|&k| self.scene_of[k].0 == scene);
        let new_before = earlier.into_iter().any(|k| written(k, new).is_some());
        let on_other = written(i, previous).is_some_and(|p| {
            sample.boxes.iter().filter(|g| g.class == p.class && Some(&g.instance) != c.gt_id.as_ref()).any(|g| {
                let g = g.geom();
                match ev.match_iou.iter().find(|m| m.0 == p.class) {
                    Some(&(_, th)) => crate::geometry::iou_giou_3d(&g, &p.geom).0 >= th,
                    None => {
                        let xy = |t: [f64; 3]| [t[0], t[1]];
                        crate::eval::numeric::hypot_distance(xy(g.translation), xy(p.geom.translation))
                            < crate::eval::nuscenes::DIST_TH_TP
                    }
                }
            })
        });
        Some(SwitchKind::of(written(i, previous).is_some(), on_other, !new_before))
    }

    /// What lies nearest a listed case's box at its first frame (see
    /// [`crate::eval::failures::Nearest`]): GT and written boxes of the case's class in the
    /// frame both are in (global on nuScenes, the sensor's on KITTI).
    fn nearest(
        &self,
        ev: &Evaluation,
        c: &crate::eval::failures::Case,
        i: usize,
    ) -> Option<crate::eval::failures::Nearest> {
        use crate::detections::BoxGeom;
        use crate::eval::failures::{CaseKind, Nearest};
        let sample = self.sample_at(i)?;
        let gts: Vec<(&str, BoxGeom)> =
            sample.boxes.iter().filter(|b| b.class == c.class).map(|b| (b.instance.as_str(), b.geom())).collect();
        let written: Vec<&crate::tracker::OutputBox> =
            ev.written.get(i)?.iter().filter(|b| b.class == c.class).collect();
        let prefix = crate::record::run::id_prefix(ev.sources.is_some());
        // A tracker's box of the case: the written one, else (nuScenes interpolates a track over
        // the frames it skips) where the evaluation's event put it, without a box to overlap.
        let tracker_box = |id: u32| -> Option<(Option<BoxGeom>, [f64; 2])> {
            if let Some(b) = written.iter().find(|b| b.id == id) {
                return Some((Some(b.geom), [b.geom.translation[0], b.geom.translation[1]]));
            }
            let at = self.events_at(ev, i)?.iter().filter_map(|e| e.pred.as_ref()).find(|p| p.0 == id.to_string())?.1;
            Some((None, at))
        };
        let measure = |g: &BoxGeom, t: (Option<BoxGeom>, [f64; 2]), id: String| Nearest {
            distance: crate::eval::numeric::hypot_distance([g.translation[0], g.translation[1]], t.1),
            iou: t.0.map(|b| crate::geometry::iou_giou_3d(g, &b).0),
            id,
        };
        let closest = |all: Vec<Nearest>| all.into_iter().min_by(|a, b| a.distance.total_cmp(&b.distance));
        let gt_box = || gts.iter().find(|g| Some(g.0) == c.gt_id.as_deref());
        match c.kind {
            CaseKind::Ids | CaseKind::Assoc => {
                // A switch's new id; an association case's at its first change (the second seen).
                let id = *match c.kind {
                    CaseKind::Assoc => c.tracker_ids.get(1),
                    _ => c.tracker_ids.last(),
                }?;
                Some(measure(&gt_box()?.1, tracker_box(id)?, format!("{prefix}{id}")))
            }
            CaseKind::Fp => {
                let t = tracker_box(*c.tracker_ids.last()?)?;
                closest(gts.iter().map(|g| measure(&g.1, t, g.0.to_string())).collect())
            }
            CaseKind::Fn => {
                let g = gt_box()?;
                let at = |b: &BoxGeom| (Some(*b), [b.translation[0], b.translation[1]]);
                closest(written.iter().map(|w| measure(&g.1, at(&w.geom), format!("{prefix}{}", w.id))).collect())
            }
        }
    }

    /// Per frame: its failure events.
    pub fn frame_events<'e>(&self, ev: Option<&'e Evaluation>) -> Vec<Option<&'e [crate::eval::nuscenes::FrameEvent]>> {
        self.gt_of.iter().map(|k| ev.and_then(|e| k.map(|k| e.events[k].events.as_slice()))).collect()
    }

    /// Frame `i`'s failure events.
    fn events_at<'e>(&self, ev: &'e Evaluation, i: usize) -> Option<&'e [crate::eval::nuscenes::FrameEvent]> {
        self.gt_of[i].map(|k| ev.events[k].events.as_slice())
    }

    /// Frame `i`'s ground-truth sample.
    fn sample_at(&self, i: usize) -> Option<&crate::data::nuscenes::GtSample> {
        self.gt_of[i].and_then(|k| self.gt.as_ref().map(|g| &g.samples[k]))
    }

    /// (scene index, tracker id) of the tracklets a listed failure involves.
    pub fn failure_ids(&self, ev: Option<&Evaluation>) -> HashSet<(u32, u32)> {
        use crate::eval::nuscenes::FailureKind;
        let mut out = HashSet::new();
        let Some(ev) = ev else { return out };
        for (i, evs) in self.frame_events(Some(ev)).into_iter().enumerate() {
            for e in evs.unwrap_or_default() {
                if matches!(e.kind, FailureKind::IdSwitch | FailureKind::Fp) {
                    let now = e.pred.as_ref().and_then(|p| self.tracklet_of(ev, i, &p.0, false));
                    let before = e.previous_pred.as_deref().and_then(|id| self.tracklet_of(ev, i, id, true));
                    out.extend([now, before].into_iter().flatten().map(|t| (self.scene_of[i].0, t)));
                }
            }
        }
        out
    }

    /// The tracker tracklet behind written ID `id` in frame `i`, or with `earlier` in the last
    /// frame of its scene before `i` that wrote it. Without fusion the ID is the tracklet's;
    /// with fusion it is a common ID, and a camera-only box has no tracklet.
    fn tracklet_of(&self, ev: &Evaluation, i: usize, id: &str, earlier: bool) -> Option<u32> {
        let id: u32 = id.parse().ok()?;
        let Some(sources) = &ev.sources else { return Some(id) };
        let scene = self.scene_of[i].0;
        let frames: Box<dyn Iterator<Item = usize>> = if earlier { Box::new((0..i).rev()) } else { Box::new(i..=i) };
        for k in frames.take_while(|&k| self.scene_of[k].0 == scene) {
            if let Some(&(_, t)) = sources[k].iter().find(|(c, _)| *c == id) {
                return t;
            }
        }
        None
    }

    /// The session frame a listed case starts at.
    pub fn frame_of_case(&self, c: &crate::eval::failures::Case) -> Option<usize> {
        (0..self.frames.len())
            .find(|&i| self.scene_of[i].1 == c.frame && self.scene_names[self.scene_of[i].0 as usize] == c.scene)
    }

    /// The IDs a listed case involves (the switch's previous and new one, the false positive's),
    /// each with the tracker tracklet behind it (the LIDAR tracklet when fusing).
    pub fn case_tracklets(&self, ev: &Evaluation, c: &crate::eval::failures::Case) -> Vec<(u32, Option<u32>)> {
        let Some(i) = self.frame_of_case(c) else { return Vec::new() };
        // A switch lists its previous ID, then its new one (the previous one only when it was a number).
        let switch = c.kind == crate::eval::failures::CaseKind::Ids && c.tracker_ids.len() == 2;
        let earlier = [switch, false];
        c.tracker_ids.iter().zip(earlier).map(|(&id, e)| (id, self.tracklet_of(ev, i, &id.to_string(), e))).collect()
    }

    /// The key-frame LIDAR points inside a listed case's box at its first frame: a false
    /// positive's written box, else its GT box. None without sensor data (or an unreadable file).
    pub fn case_points(&self, ev: &Evaluation, c: &crate::eval::failures::Case) -> Option<u32> {
        let i = self.frame_of_case(c)?;
        let sensed = self.sensors.as_ref()?.frames.get(i)?;
        let geom = match c.kind {
            crate::eval::failures::CaseKind::Fp => {
                let id = *c.tracker_ids.last()?;
                ev.written.get(i)?.iter().find(|b| b.id == id)?.geom
            }
            _ => self.sample_at(i)?.boxes.iter().find(|b| Some(&b.instance) == c.gt_id.as_ref())?.geom(),
        };
        let points = crate::data::sensors::key_points(sensed)?;
        Some(crate::data::sensors::points_in_box(&points, &geom))
    }

    /// Where a listed case's box is in the recording's frame at the case's first frame: its GT
    /// box, else the written box of its event (a false positive), relative to the ego on
    /// nuScenes (the recording centres every frame on it).
    pub fn case_position(&self, ev: &Evaluation, c: &crate::eval::failures::Case) -> Option<[f64; 2]> {
        let i = self.frame_of_case(c)?;
        let sample = self.sample_at(i);
        let gt = c.gt_id.as_ref().and_then(|id| sample?.boxes.iter().find(|b| &b.instance == id));
        let at = match gt {
            Some(b) => b.translation,
            None => {
                let evs = self.events_at(ev, i)?;
                let id = c.tracker_ids.last()?.to_string();
                let xy =
                    evs.iter().find(|e| e.pred.as_ref().is_some_and(|p| p.0 == id)).and_then(|e| e.pred.as_ref())?.1;
                [xy[0], xy[1], self.ego_at(i).map_or(0.0, |e| e.position[2])]
            }
        };
        let view = if self.kitti.is_some() {
            View::default()
        } else {
            self.ego_at(i).map_or(View::default(), |e| View::of_ego(&e))
        };
        let p = view.point64(at);
        Some([p[0], p[1]])
    }

    /// Where the ego is in frame `i`, as the recording centres on it: the sample's ego
    /// position (nuScenes; KITTI's sensor origin), or on Waymo the frame's pose, whose vehicle
    /// frame the recording shows.
    pub fn ego_at(&self, i: usize) -> Option<Ego> {
        if let Some(w) = &self.waymo {
            let p = &w.poses[i];
            return Some(Ego { position: p.t, rotation: Some(p.r) });
        }
        self.sample_at(i).map(|s| Ego { position: s.ego, rotation: None })
    }

    /// The common IDs the fused output writes in the recorded frames (for `--focus F5`).
    pub fn fused_ids_recorded(&self, cfg: &TrackerConfig, f: &FusionConfig, cams: &[Vec<CameraBox>]) -> HashSet<u32> {
        let (_, sources) = crate::fusion::run_with_sources(cfg, Some((f, cams)), &self.frames);
        let sources = sources.unwrap_or_default();
        sources.iter().zip(&self.recorded).filter(|(_, &r)| r).flat_map(|(s, _)| s.iter().map(|x| x.0)).collect()
    }

    /// The frame loop's view of the session.
    pub fn record_input(&self) -> frames::Input<'_> {
        frames::Input {
            frames: &self.frames,
            recorded: &self.recorded,
            scene_of: &self.scene_of_index,
            scene_names: &self.scene_names,
            gt: (0..self.frames.len()).map(|i| self.sample_at(i)).collect(),
            egos: (0..self.frames.len()).map(|i| self.ego_at(i)).collect(),
            sensors: self.sensors.as_ref(),
            point_style: self.point_style,
            cameras: self.calib.iter().map(|c| c.as_ref().map(|c| c.p[2])).collect(),
        }
    }

    /// What `runs` runs over the recorded frames will write: frames, and boxes (detections,
    /// about as many outputs per run, the GT boxes).
    pub fn recording_cost(&self, runs: usize) -> RecordingCost {
        let mut cost = RecordingCost { frames: 0, boxes: 0 };
        for (i, f) in self.frames.iter().enumerate().filter(|(i, _)| self.recorded[*i]) {
            cost.frames += 1;
            cost.boxes += f.detections.len() * (1 + runs) + self.sample_at(i).map_or(0, |s| s.boxes.len());
        }
        cost
    }

    /// The span of the scores a run on this session records: the detections' (a tracker's
    /// scores stay within them, or within [0, 1]), and `given` results' own.
    pub fn score_span(&self, given: Option<&GivenTracks>) -> crate::record::blueprint::ScoreSpan {
        let dets = self.frames.iter().flat_map(|f| f.detections.iter().map(|d| d.score));
        let written = given.into_iter().flat_map(|g| g.outputs.iter().flatten().map(|b| b.score));
        crate::record::blueprint::ScoreSpan::of(dets.chain(written))
    }

    /// The span of the scores `focus` (tracker IDs) has in the recorded frames of `given`
    /// results; none for a tracker's run (its scores are probabilities, [0, 1]).
    pub fn focus_span(
        &self,
        given: Option<&GivenTracks>,
        focus: &[u32],
    ) -> Option<crate::record::blueprint::ScoreSpan> {
        let g = given.filter(|_| !focus.is_empty())?;
        let recorded = g.outputs.iter().zip(&self.recorded).filter(|(_, &r)| r).flat_map(|(o, _)| o);
        let scores = recorded.filter(|b| focus.contains(&b.id)).map(|b| b.score);
        Some(crate::record::blueprint::ScoreSpan::of(scores))
    }

    /// How the 3D views open: on the ego (nuScenes), along the camera (KITTI), or behind the
    /// ego looking ahead (Waymo's vehicle frame).
    pub fn eye(&self) -> crate::record::Eye {
        if self.kitti.is_some() {
            crate::record::Eye::KITTI_CAMERA
        } else if self.waymo.is_some() {
            crate::record::Eye::VEHICLE
        } else {
            crate::record::Eye::EGO_50M
        }
    }

    /// How the recording names the classes: Waymo's types on Waymo input.
    pub fn class_names(&self) -> crate::record::layout::ClassNames {
        match self.waymo {
            Some(_) => crate::record::layout::ClassNames::Waymo,
            None => crate::record::layout::ClassNames::NuScenes,
        }
    }

    /// Whether the recording's frame looks along x (KITTI's sensor, Waymo's vehicle frame).
    pub fn along_x(&self) -> bool {
        self.kitti.is_some() || self.waymo.is_some()
    }

    /// Tracklet ids alive in each recorded scene (running the tracker once with a trace), or
    /// with `given` the IDs its results write there.
    pub fn ids_per_scene(&self, cfg: &TrackerConfig, given: Option<&GivenTracks>) -> Vec<HashSet<u32>> {
        let mut out = vec![HashSet::new(); self.scene_names.len()];
        if let Some(g) = given {
            for (i, o) in g.outputs.iter().enumerate().filter(|(i, _)| self.recorded[*i]) {
                out[self.scene_of[i].0 as usize].extend(o.iter().map(|b| b.id));
            }
            return out;
        }
        let mut t = crate::tracker::Tracker::new(cfg.clone());
        let mut tr = crate::tracker::trace::FrameTrace::default();
        for (i, f) in self.frames.iter().enumerate() {
            t.step(crate::tracker::FrameInput::from_frame(i, f), Some(&mut tr));
            if self.recorded[i] {
                out[self.scene_of[i].0 as usize].extend(tr.tracklets.iter().map(|s| s.id));
            }
        }
        out
    }

    /// The shared frame loop ([`frames::record`]), with the input files hashed for the recording
    /// properties beside it (1.2 GB on the 150-scene set): the loop keeps one core busy, the
    /// stream's writer part of the other. The frames recorded and the input table.
    pub fn record_frames(
        &self,
        recording: &Recording,
        runs: &mut [Run],
        stop: &AtomicBool,
        hook: impl FnMut(&RecordingStream, &Recorded) -> std::result::Result<(), RecordingStreamError>,
    ) -> Result<(usize, String, frames::SensorTally)> {
        let (n_rec, inputs) = std::thread::scope(|s| {
            let inputs = s.spawn(|| self.input_table());
            let n_rec = frames::record(recording, &self.record_input(), runs, stop, hook);
            (n_rec, inputs.join())
        });
        let inputs = inputs.map_err(|_| error::Error::Input("hashing the input files failed".into()))?;
        let (n_rec, tally) = n_rec?;
        say_unreadable(&tally);
        Ok((n_rec, inputs, tally))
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

/// The size of a recording before it is made, so that a very large one is announced with its
/// cost (issue 28, class 6: one stray KITTI row at frame 999 999 made a million frames without
/// a word).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RecordingCost {
    pub frames: usize,
    pub boxes: usize,
}

impl RecordingCost {
    // Rates measured on the project's 2-core machine (docs/replay.md, "Size and time before
    // the recording"): 500 000 nearly empty KITTI frames made 301 MB in 175 s; the 150-scene
    // set (6000 frames, 3.9 M boxes) 523 MB in 8.0 s of recording.
    const BYTES_PER_FRAME: f64 = 600.0;
    const BYTES_PER_BOX: f64 = 132.0;
    const SECONDS_PER_FRAME: f64 = 0.35e-3;
    const SECONDS_PER_BOX: f64 = 1.6e-6;

    pub fn bytes(&self) -> f64 {
        self.frames as f64 * Self::BYTES_PER_FRAME + self.boxes as f64 * Self::BYTES_PER_BOX
    }

    pub fn seconds(&self) -> f64 {
        self.frames as f64 * Self::SECONDS_PER_FRAME + self.boxes as f64 * Self::SECONDS_PER_BOX
    }

    /// Over 1 GB or a minute: worth a word before the work starts.
    pub fn is_large(&self) -> bool {
        self.bytes() > 1e9 || self.seconds() > 60.0
    }

    /// The note printed before a large recording.
    pub fn note(&self) -> String {
        let (b, s) = (self.bytes(), self.seconds());
        let size = if b >= 1e9 { format!("{:.1} GB", b / 1e9) } else { format!("{:.0} MB", b / 1e6) };
        let time = if s >= 120.0 { format!("{:.0} min", s / 60.0) } else { format!("{s:.0} s") };
        format!(
            "note: this recording holds {} frames and {} boxes: about {size} and {time} of recording (at the rates \
             of docs/replay.md); --scene, --frame-range or --failure N record less (Ctrl-C stops it and writes \
             nothing)",
            self.frames, self.boxes
        )
    }
}

/// What an evaluation evaluates: boxes written per frame, with fusion the LIDAR tracklets
/// behind their common IDs, and for KITTI results a folder to evaluate from.
struct Written<'a> {
    outputs: Vec<Vec<crate::tracker::OutputBox>>,
    sources: Option<crate::fusion::Sources>,
    use_camera: bool,
    /// Another tracker's results: a KITTI folder is evaluated from its files, Waymo objects
    /// as read.
    given: Option<&'a GivenTracks>,
}

/// The evaluation of one configuration: its table, failure events per sample (per frame on
/// KITTI), their thresholds and the evaluation's own counts at them.
pub struct Evaluation {
    /// "nuScenes" or "KITTI".
    pub name: &'static str,
    pub table: String,
    pub events: Vec<SampleEvents>,
    pub thresholds: Vec<(crate::detections::Class, f64)>,
    /// ID switches, false positives and misses of the evaluation at `thresholds`, summed over
    /// the classes, where the evaluation computed them.
    pub counts: Option<(usize, usize, usize)>,
    /// With fusion, the events' IDs are common IDs: the LIDAR tracklets behind them per frame.
    pub sources: Option<crate::fusion::Sources>,
    /// Per session frame, the boxes evaluated (the fused ones with fusion).
    pub written: Vec<Vec<crate::tracker::OutputBox>>,
    /// KITTI and Waymo: per class, the 3D IoU a box needs to match a label (nuScenes matches
    /// by a 2 m centre distance: none).
    pub match_iou: Vec<(crate::detections::Class, f64)>,
    /// nuScenes: per class with a best-MOTA threshold, HOTA's DetA, AssA and HOTA there
    /// (α-averaged; docs/eval.md), and their means over those classes last, under `None`.
    pub hota: Vec<(Option<crate::detections::Class>, HotaParts)>,
}

/// DetA, AssA and HOTA of a class (or their means).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HotaParts {
    pub deta: f64,
    pub assa: f64,
    pub hota: f64,
}

/// Per class both runs have HOTA for, which wins on DetA and on AssA (higher is better; a tie
/// to 3 digits is `=`), as lines of a table.
pub fn hota_wins(
    a: &[(Option<crate::detections::Class>, HotaParts)],
    b: &[(Option<crate::detections::Class>, HotaParts)],
    la: &str,
    lb: &str,
    names: crate::record::layout::ClassNames,
) -> String {
    let win = |x: f64, y: f64| match (format!("{x:.3}"), format!("{y:.3}")) {
        (p, q) if p == q => "=",
        _ if x > y => la,
        _ => lb,
    };
    let mut s = String::new();
    for (c, pa) in a {
        let Some((_, pb)) = b.iter().find(|(d, _)| d == c) else { continue };
        if s.is_empty() {
            s.push_str(&format!("DetA and AssA (HOTA's, at each class's best-MOTA threshold): A is {la}, B is {lb}\n"));
            s.push_str(&format!(
                "{:<12}{:>10}{:>10}  {:<20}{:>10}{:>10}  AssA wins\n",
                "class", "DetA A", "DetA B", "DetA wins", "AssA A", "AssA B"
            ));
        }
        let name = c.map_or("mean".to_string(), |c| names.of(c).to_string());
        s.push_str(&format!(
            "{name:<12}{:>10.3}{:>10.3}  {:<20}{:>10.3}{:>10.3}  {}\n",
            pa.deta,
            pb.deta,
            win(pa.deta, pb.deta),
            pa.assa,
            pb.assa,
            win(pa.assa, pb.assa)
        ));
    }
    s
}

/// [`Evaluation::hota`] from each class's HOTA, their means last (the mean over the classes).
fn hota_parts_of(
    classes: &[(crate::detections::Class, &crate::eval::hota::ClassHota)],
) -> Vec<(Option<crate::detections::Class>, HotaParts)> {
    let parts = |v: &dyn Fn(&str) -> f64| HotaParts { deta: v("deta"), assa: v("assa"), hota: v("hota") };
    let mut out: Vec<_> = classes.iter().map(|(c, h)| (Some(*c), parts(&|m| h.value(m)))).collect();
    if !out.is_empty() {
        let mean =
            |m: &str| crate::eval::numeric::np_nanmean(&classes.iter().map(|(_, h)| h.value(m)).collect::<Vec<_>>());
        out.push((None, parts(&mean)));
    }
    out
}

/// [`Evaluation::hota`] of a nuScenes evaluation.
fn hota_parts(r: &crate::eval::nuscenes::EvalResult) -> Vec<(Option<crate::detections::Class>, HotaParts)> {
    use crate::eval::report::{hota_mean, hota_value};
    let parts = |v: &dyn Fn(&str) -> f64| HotaParts { deta: v("deta"), assa: v("assa"), hota: v("hota") };
    let mut out: Vec<_> = r
        .classes
        .iter()
        .filter(|c| c.hota.is_some())
        .map(|c| (Some(c.class), parts(&|m| hota_value(c.hota.as_ref(), m))))
        .collect();
    if !out.is_empty() {
        out.push((None, parts(&|m| hota_mean(r, m))));
    }
    out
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
/// Warns of sensor files that could not be read: the first few by name, then how many.
fn say_unreadable(t: &frames::SensorTally) {
    const SHOWN: usize = 3;
    for e in t.unreadable.iter().take(SHOWN) {
        say_once(&format!("warning: {e}: left out of its frame"));
    }
    if t.unreadable.len() > SHOWN {
        say_once(&format!("warning: {} more sensor files or records could not be read", t.unreadable.len() - SHOWN));
    }
}

/// Late fusion's inputs: its configuration and the camera tracklet file (none: the dataroot's
/// camera_tracks.json).
#[derive(Clone, Debug)]
pub struct Fusion {
    pub config: FusionConfig,
    pub camera: Option<PathBuf>,
}

/// The camera tracklet file of `fusion` (its own, or the dataroot's camera_tracks.json).
pub fn camera_path(camera: Option<&Path>, input: &Inputs) -> Result<PathBuf> {
    if let Some(p) = camera {
        return Ok(p.to_owned());
    }
    match input.dataroot() {
        Some(r) => Ok(r.join("camera_tracks.json")),
        None => bail!("fusion needs camera tracklets: give --camera FILE"),
    }
}

/// The camera tracklets of `frames` when fusion is on (none otherwise; warnings said).
/// `elsewhere` holds the tokens of the frames a crop left out (the camera file's entries for
/// them are expected, not warned about).
pub fn camera_tracks(
    fusion: Option<&Fusion>,
    input: &Inputs,
    frames: &[Frame],
    elsewhere: &HashSet<String>,
) -> Result<Vec<Vec<CameraBox>>> {
    match fusion {
        Some(f) => read_camera_tracks(f.camera.as_deref(), input, frames, elsewhere),
        None => Ok(Vec::new()),
    }
}

/// The camera tracklets of `frames` from `camera` (none: the dataroot's camera_tracks.json).
pub fn read_camera_tracks(
    camera: Option<&Path>,
    input: &Inputs,
    frames: &[Frame],
    elsewhere: &HashSet<String>,
) -> Result<Vec<Vec<CameraBox>>> {
    if input.is_waymo() {
        bail!("--fusion needs camera tracklets, which the Waymo input does not have");
    }
    let p = camera_path(camera, input)?;
    let c = crate::data::camera::read_camera_of(&p, frames, elsewhere).context("reading the camera tracklets")?;
    for w in &c.warnings {
        say_once(&format!("warning: {w}"));
    }
    Ok(c.frames)
}

/// What a recording asks of its session: the crop, the tracklets and fused common IDs in
/// focus, a failure case to crop, and the failure events' score and IoU thresholds.
#[derive(Clone, Debug, Default)]
pub struct Request {
    pub crop: Crop,
    pub focus: Vec<u32>,
    pub fused_focus: Vec<u32>,
    pub failure: Option<crate::eval::failures::CaseRef>,
    pub threshold: Option<f64>,
    pub iou_threshold: f64,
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

/// Loads the session of a recording: with `req.failure`, that case of the ranked list of `cfg`
/// on the whole input (or of the `results` file's tracks) decides scene, frames and focus.
/// Checks the focus against the ids the recorded scenes hold. The input's scores and
/// velocities are checked for `reader`, the tracker that will run on them (none when only
/// results are replayed). Every error comes before a file is written.
pub fn prepare(
    input: &Inputs,
    req: &Request,
    cfg: &TrackerConfig,
    fusion: Option<&Fusion>,
    results: Option<&Path>,
    reader: Option<&TrackerConfig>,
) -> Result<Prepared> {
    let (mut focus, mut fused_focus) = (req.focus.clone(), req.fused_focus.clone());
    let fcfg = fusion.map(|f| &f.config);
    if fcfg.is_some() && input.is_waymo() {
        bail!("--fusion needs camera tracklets, which the Waymo input does not have");
    }
    if let (Some(id), None) = (fused_focus.first(), &fcfg) {
        bail!("--focus F{id}: common IDs (F…) are the fused output's; they need --fusion");
    }
    let user_fused = fused_focus.clone();
    let mut crop = req.crop.clone();
    let mut thresholds = None;
    let mut case = None;
    let mut case_at = None;
    let mut case_span = None;
    let mut read_once = None;
    let mut case_focus = Vec::new();
    let mut crop_cams: Option<Vec<Vec<CameraBox>>> = None;
    let mut given = None;
    if let Some(which) = req.failure.clone() {
        // The whole input ranks the cases; only the crop records (and reads) sensor data.
        let mut whole = Crop { range: None, ..crop.clone() };
        whole.sensors.no_sensors = true;
        // Read once: the crop below is taken from the whole session's frames and ground truth.
        let loaded = read(input, crop.no_gt, reader, results)?;
        let spec = loaded.spec.clone();
        let full = Session::crop(loaded, &whole)?;
        let cams = camera_tracks(fusion, input, &full.frames, &full.elsewhere)?;
        let full_given = results.map(|p| full.read_results(p)).transpose()?;
        let fusion = fcfg.map(|f| (f, cams.as_slice()));
        let ev = full
            .evaluate_run(
                full_given.as_ref(),
                cfg,
                fusion,
                &Cutoffs { threshold: req.threshold, thresholds: None, iou: req.iou_threshold },
            )?
            .ok_or_else(|| {
                error::Error::Usage(match crop.no_gt {
                    true => "--failure needs ground truth: drop --no-gt".into(),
                    false => {
                        "--failure needs ground truth (a dataroot with annotations, --kitti labels, or Waymo's)".into()
                    }
                })
            })?;
        let list = full.cases(&ev);
        let prefix = crate::record::run::id_prefix(ev.sources.is_some());
        let (n, c) = which.find(&list, prefix).map_err(error::Error::Usage)?;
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
                crate::eval::failures::CaseKind::Ids | crate::eval::failures::CaseKind::Assoc => "the pair",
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
            let mut s = Session::crop(loaded, &crop)?;
            s.elsewhere.extend(elsewhere);
            s
        }
        None => Session::crop(read(input, crop.no_gt, reader, results)?, &crop)?,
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
    if let (false, Some(f)) = (user_fused.is_empty(), fcfg) {
        // Read once: the recording takes these camera tracklets too.
        let cams = match crop_cams.take() {
            Some(c) => c,
            None => camera_tracks(fusion, input, &session.frames, &session.elsewhere)?,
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
