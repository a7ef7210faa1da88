//! The input layer: what a run reads, as plain values ([`Inputs`]), resolved into an input
//! specification and read (nuScenes, KITTI, Waymo), with the scores and velocities checked for
//! the tracker that will run on them. The CLI's input flags parse into [`Inputs`].

use std::path::{Path, PathBuf};

use super::error::{bail, Context, Error, Result};

use crate::data::defaults::{check_scores, check_velocities, ScoreReading};
use crate::data::frames::MissingFrames;
use crate::data::input::{FrameSource, Input, InputSpec};
use crate::data::results::{DetectionOptions, ScoreTransform};
use crate::notes::say_once;
use crate::score_map::ScoreMap;
use crate::tracker::config::TrackerConfig;

/// The bundled demo dataset (a `cbmot synth` output).
pub fn demo_dir() -> PathBuf {
    let built = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/demo");
    if built.is_dir() {
        built
    } else {
        PathBuf::from("data/demo")
    }
}

/// The input of a run, as the input flags give it (`--dataroot`, `--kitti`, `--waymo-frames`,
/// …; their help texts are in `cli::args`), before defaults are resolved.
#[derive(Debug, Clone, Default)]
pub struct Inputs {
    /// nuScenes dataroot (frame order, ground truth, ego poses). Default: the bundled demo.
    pub dataroot: Option<PathBuf>,
    /// nuScenes version folder, e.g. v1.0-trainval. Default: from <dataroot>/synth_info.json.
    pub version: Option<String>,
    /// Split: val, mini_val, ... or a key of <dataroot>/<version>/splits.json.
    pub split: Option<String>,
    /// Frame order as a frames file {"frames": [{"token", "timestamp", "first"}]} instead of a dataroot.
    pub frames: Option<PathBuf>,
    /// Detection results (nuScenes format). Default: <dataroot>/detections.json.
    pub detections: Option<PathBuf>,
    /// How to read detection scores: `none`, `sigmoid` for detectors that write logits, or
    /// `sigmoid:T` with a temperature T > 0 (s = 1 / (1 + e^(−x/T))). Default: as the file has
    /// them, unless they leave [0, 1] and the tracker's score update needs probabilities: then
    /// `sigmoid`, said in one line.
    pub score_transform: Option<ScoreTransform>,
    /// Map raw scores with a quantile map fitted by `cbmot score-map` (instead of
    /// --score-transform): each score becomes its level among the fitting split's scores.
    pub score_map: Option<PathBuf>,
    /// Skip (and count) boxes whose class is not one of the ten nuScenes detection classes.
    pub skip_unknown_classes: bool,
    /// Treat a frame with no entry in the detections file as an empty frame instead of an error.
    pub missing_frames_empty: bool,
    /// A KITTI tracking root (detections/<detector>_<Class>/, label_02/, the seqmap) instead of
    /// nuScenes input. KITTI detections have no velocities: the default motion model is then
    /// kf-3d. PointRCNN scores are logits: read through a sigmoid when the score update needs it.
    pub kitti: Option<PathBuf>,
    /// KITTI sequences: val (the 11-sequence seqmap), train, all, or a list like 0001,0006.
    pub kitti_split: String,
    /// KITTI detector folder prefix (detections/<detector>_Car/ …).
    pub kitti_detector: String,
    /// Waymo Open Dataset segments (a segment-*.tfrecord file or a folder of them): each frame's
    /// context, timestamp and vehicle pose, instead of nuScenes input. The detections are an
    /// `Objects` file (--detections DETS.bin) in each frame's vehicle frame.
    pub waymo_frames: Option<PathBuf>,
    /// With --waymo-frames: track signs too (CenterPoint's Waymo tracker, and by default cbmot,
    /// track vehicles, pedestrians and cyclists only).
    pub waymo_signs: bool,
    /// Waymo ground truth: an `Objects` file (e.g. the validation set's gt.bin), or segment
    /// TFRecords with laser labels. Default with --waymo-frames: the segments' own labels.
    /// Without --waymo-frames (with --results TRACKS.bin): the frames are those the two files
    /// name, each in its own vehicle frame (there are no poses).
    pub waymo_gt: Option<PathBuf>,
}

/// `synth_info.json` of a generated dataroot (`split`, or `eval_set` as the golden datasets name it).
#[derive(serde::Deserialize)]
struct SynthInfo {
    version: String,
    split: Option<String>,
    eval_set: Option<String>,
}

impl Inputs {
    /// The dataroot in use, if frames come from one.
    pub fn dataroot(&self) -> Option<PathBuf> {
        if self.kitti.is_some() || self.is_waymo() {
            return None;
        }
        if self.frames.is_some() {
            return self.dataroot.clone();
        }
        Some(self.dataroot.clone().unwrap_or_else(demo_dir))
    }

    /// Resolves defaults (demo dataset, synth_info.json) into an input specification.
    pub fn spec(&self) -> Result<InputSpec> {
        let options = DetectionOptions {
            score_transform: self.score_transform.unwrap_or_default(),
            skip_unknown_classes: self.skip_unknown_classes,
        };
        let missing = if self.missing_frames_empty { MissingFrames::Empty } else { MissingFrames::Error };
        if self.is_waymo() {
            // Waymo input is read by the commands that take it; any other would take it for nuScenes.
            if self.waymo_frames.is_none() {
                bail!(
                    "--waymo-gt without --waymo-frames: the ground truth alone goes with another tracker's results \
                     (replay, compare and failures --results TRACKS.bin); to track, give --waymo-frames SEGMENTS --detections DETS.bin"
                );
            }
            bail!("--waymo-frames: this command does not read Waymo input (track, replay, compare, failures, sweep and eval do)");
        }
        if let Some(k) = &self.kitti {
            if !crate::data::read::is_one_component(&self.kitti_detector) {
                bail!(
                    "--kitti-detector {:?}: a detector is one folder-name prefix under detections/ (no `/`, `.` or `..`)",
                    self.kitti_detector
                );
            }
            let root = crate::data::kitti::KittiRoot::new(k, &self.kitti_detector);
            let frames = FrameSource::Kitti { root, split: self.kitti_split.clone() };
            return Ok(InputSpec { detections: k.join("detections"), frames, options, missing });
        }
        if let Some(f) = &self.frames {
            let Some(d) = &self.detections else { bail!("--frames needs --detections FILE") };
            return Ok(InputSpec { detections: d.clone(), frames: FrameSource::File(f.clone()), options, missing });
        }
        let root = self.dataroot().expect("dataroot when no frames file");
        let (version, split) = self.version_split(&root)?;
        let detections = self.detections.clone().unwrap_or_else(|| root.join("detections.json"));
        Ok(InputSpec { detections, frames: FrameSource::NuScenes { dataroot: root, version, split }, options, missing })
    }

    /// The detector the scores come from: `--kitti-detector`, or the detection file's name.
    pub fn detector(&self) -> Result<String> {
        if self.kitti.is_some() {
            return Ok(self.kitti_detector.clone());
        }
        let spec = self.spec()?;
        Ok(spec.detections.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default())
    }

    /// How the scores are to be read.
    pub fn score_reading(&self) -> ScoreReading {
        match (&self.score_map, self.score_transform) {
            (Some(_), _) => ScoreReading::Mapped,
            (None, Some(t)) => ScoreReading::Given(t),
            (None, None) => ScoreReading::Auto,
        }
    }

    /// Reads the input, with `--score-map` applied. With `cfg` (the tracker that will run on
    /// it), scores and velocities are checked against what it does with them
    /// ([`crate::data::defaults`]): logits read as such by default, warnings said once.
    pub fn load(&self, cfg: Option<&TrackerConfig>) -> Result<Input> {
        let mut input = self.load_raw()?;
        let found = check_scores(&mut input.frames, self.score_reading(), cfg);
        for n in &found.notes {
            say_once(n);
        }
        input.scores_read_as = found.applied;
        if let Some(w) = cfg.and_then(|c| check_velocities(&input.frames, c)) {
            // KITTI's default is kf-3d: a point tracker there was asked for.
            say_once(&w);
        }
        Ok(input)
    }

    /// The input under another tracker's results (`--results`): its frames, with the
    /// detections when there are any to show (a nuScenes dataroot need not have a detections
    /// file then: the frames come from its samples, empty). Scores are shown as read.
    pub fn load_under_results(&self) -> Result<Input> {
        let spec = self.spec()?;
        if self.detections.is_some() || spec.frames.kitti().is_some() || spec.detections.is_file() {
            return self.load_raw();
        }
        say_once(&format!(
            "no detections file {}: the recording shows the results and the ground truth only (--detections FILE adds them)",
            spec.detections.display()
        ));
        let order = spec.frames.load()?;
        let none = crate::data::results::DetectionSet::default();
        let frames = crate::data::frames::assemble(&spec.detections, order, none, MissingFrames::Empty)?;
        Ok(Input { frames, skipped_classes: Vec::new(), scores_read_as: None })
    }

    /// Reads the input as the flags say, with `--score-map` applied and nothing decided.
    pub fn load_raw(&self) -> Result<Input> {
        let map = match &self.score_map {
            Some(p) => {
                if self.score_transform.is_some() {
                    bail!("--score-map maps the raw scores: it cannot be combined with --score-transform");
                }
                Some(ScoreMap::read(p, &self.detector()?).map_err(Error::Input)?)
            }
            None => None,
        };
        let mut input = self.spec()?.load()?;
        crate::detections::check_frame_sizes(&input.frames).map_err(Error::Input)?;
        if let Some(m) = map {
            m.apply(&mut input.frames).map_err(Error::Input)?;
        }
        Ok(input)
    }

    /// Whether the input is Waymo's (segments, or ground truth for results).
    pub fn is_waymo(&self) -> bool {
        self.waymo_frames.is_some() || self.waymo_gt.is_some()
    }

    /// The Waymo input (`--waymo-frames`, `--detections`) as the tracker's frames, with the
    /// poses to write results back; sign detections skipped are counted in one line.
    pub fn read_waymo(&self) -> Result<crate::data::waymo::input::WaymoRun> {
        self.read_waymo_frames(true)
    }

    /// [`Inputs::read_waymo`]; without `needs_detections` (another tracker's results are
    /// shown) the frames may come without detections.
    pub fn read_waymo_frames(&self, needs_detections: bool) -> Result<crate::data::waymo::input::WaymoRun> {
        use crate::data::waymo::{input, read_frames, read_objects, Role};
        let frames_path = self.waymo_frames.clone().expect("a Waymo input");
        if self.detections.is_none() && needs_detections {
            bail!("--waymo-frames needs the detections: --detections DETS.bin (a Waymo `Objects` file)")
        }
        if self.score_map.is_some() {
            bail!("--score-map is fitted on nuScenes or KITTI detections; with Waymo input use --score-transform");
        }
        let dets = |p: &Option<PathBuf>| p.as_ref().map_or(Ok(Vec::new()), |p| read_objects(p, Role::Detections));
        let (frames, d) = rayon::join(|| read_frames(&frames_path), || dets(&self.detections));
        let dets_path = self.detections.clone().unwrap_or_else(|| frames_path.clone());
        let run = input::assemble(&frames_path, frames?, &dets_path, d?, self.waymo_signs)?;
        crate::detections::check_frame_sizes(&run.frames).map_err(Error::Input)?;
        if run.skipped > 0 {
            say_once(&format!("skipped {} sign detections (--waymo-signs tracks them)", run.skipped));
        }
        Ok(run)
    }

    /// The Waymo input for the tracker `cfg` ([`Inputs::load`]'s Waymo twin): read, the
    /// motion model chosen by the detections' speeds unless `motion_given`, scores checked.
    pub fn load_waymo(
        &self,
        cfg: &mut TrackerConfig,
        motion_given: bool,
    ) -> Result<crate::data::waymo::input::WaymoRun> {
        let mut run = self.read_waymo()?;
        waymo_motion(&run, cfg, motion_given)?;
        self.check_waymo_scores(&mut run, cfg);
        Ok(run)
    }

    /// The score and velocity checks of [`Inputs::load`], on a Waymo run.
    pub fn check_waymo_scores(&self, run: &mut crate::data::waymo::input::WaymoRun, cfg: &TrackerConfig) {
        let found = check_scores(&mut run.frames, self.score_reading(), Some(cfg));
        for n in &found.notes {
            say_once(n);
        }
        if let Some(w) = check_velocities(&run.frames, cfg) {
            say_once(&w);
        }
    }

    /// Version and split, from the flags or the dataroot's synth_info.json.
    pub fn version_split(&self, root: &Path) -> Result<(String, String)> {
        let (version, split) = self.version_split_unchecked(root)?;
        if !crate::data::read::is_one_component(&version) {
            let from = if self.version.is_some() {
                "--version".to_string()
            } else {
                format!("{}", root.join("synth_info.json").display())
            };
            bail!("{from}: version {version:?} is not one folder name of the dataroot (no `/`, `.` or `..`)");
        }
        Ok((version, split))
    }

    fn version_split_unchecked(&self, root: &Path) -> Result<(String, String)> {
        match (&self.version, &self.split) {
            (Some(v), Some(s)) => Ok((v.clone(), s.clone())),
            _ => {
                let p = root.join("synth_info.json");
                if !p.exists() {
                    // A missing file, as the reader would say (Python: FileNotFoundError).
                    let why = "no --version/--split given and no synth_info.json to default them from";
                    let err = std::io::Error::new(std::io::ErrorKind::NotFound, why);
                    return Err(crate::data::Error::io(&p, err).into());
                }
                let bytes = crate::data::read::read_input(&p, crate::data::read::Kind::Json)?;
                let info: SynthInfo = serde_json::from_slice(&bytes)
                    .map_err(|e| Error::Input(format!("{}: malformed: {e}", p.display())))?;
                crate::data::read::unique_keys(&p, &bytes)?;
                let split = self.split.clone().or(info.split).or(info.eval_set);
                let split = split.with_context(|| format!("{}: no split given and none recorded", p.display()))?;
                Ok((self.version.clone().unwrap_or(info.version), split))
            }
        }
    }
}

/// Waymo detections without any speed leave the point tracker nothing to predict with: kf-3d
/// unless `--motion` was given, said in one line; a run where only some have one is warned.
pub fn waymo_motion(
    run: &crate::data::waymo::input::WaymoRun,
    cfg: &mut TrackerConfig,
    motion_given: bool,
) -> Result<()> {
    let n_det: usize = run.frames.iter().map(|f| f.detections.len()).sum();
    motion_of_speeds(run.with_speed, n_det, cfg, motion_given)
}

/// [`waymo_motion`] before the input is read (`replay`, `compare`, `failures`: their session
/// reads it after the tracker is chosen): the detections file alone decides. Nothing to do
/// without Waymo detections, or with `--motion` given.
pub fn waymo_motion_of_file(input: &Inputs, cfg: &mut TrackerConfig, motion_given: bool) -> Result<()> {
    let (Some(_), Some(d), false) = (&input.waymo_frames, &input.detections, motion_given) else { return Ok(()) };
    let dets = crate::data::waymo::read_objects(d, crate::data::waymo::Role::Detections)?;
    let tracked = dets.iter().filter(|o| crate::data::waymo::input::tracker_class(o.kind, input.waymo_signs).is_some());
    let (n, with_speed) = tracked.fold((0, 0), |(n, w), o| (n + 1, w + o.speed.is_some() as usize));
    motion_of_speeds(with_speed, n, cfg, motion_given)
}

fn motion_of_speeds(with_speed: usize, n_det: usize, cfg: &mut TrackerConfig, motion_given: bool) -> Result<()> {
    if with_speed == 0 && n_det > 0 && !motion_given && crate::data::defaults::kitti_motion(cfg) {
        cfg.validate().map_err(Error::Input)?;
        say_once(crate::data::defaults::WAYMO_MOTION_NOTE);
    } else if with_speed > 0 && with_speed < n_det {
        say_once(&format!(
            "warning: {} of {n_det} detections carry no speed: the point tracker predicts no motion for them",
            n_det - with_speed
        ));
    }
    Ok(())
}

/// Waymo ground truth: an `Objects` file, or the laser labels of segment TFRecords.
pub fn read_waymo_gt(path: &std::path::Path) -> crate::data::Result<Vec<crate::data::waymo::WaymoObject>> {
    let segments = path.is_dir() || path.extension().is_some_and(|x| x == "tfrecord");
    if !segments {
        return crate::data::waymo::read_objects(path, crate::data::waymo::Role::GroundTruth);
    }
    let labels: Vec<_> = crate::data::waymo::read_frames(path)?.into_iter().flat_map(|f| f.labels).collect();
    if labels.is_empty() {
        return Err(crate::data::Error::file(path, "its frames have no laser_labels (a test split?): no ground truth"));
    }
    Ok(labels)
}

/// The ground truth of a Waymo run: `--waymo-gt`, else the segments' own laser labels (taken
/// out of `run`).
pub fn waymo_gt_of(
    path: Option<&std::path::Path>,
    run: &mut crate::data::waymo::input::WaymoRun,
) -> Result<Vec<crate::data::waymo::WaymoObject>> {
    match path {
        Some(p) => Ok(read_waymo_gt(p)?),
        None if run.labels.is_empty() => {
            bail!("no ground truth: the segments have no laser_labels; give --waymo-gt GT.bin")
        }
        None => Ok(std::mem::take(&mut run.labels)),
    }
}
