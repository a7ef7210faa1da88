//! What `cbmot track` and `cbmot eval` run, as calls with plain arguments: the tracker
//! configuration an input gets, tracking into the nuScenes submission format or KITTI's result
//! files, and the two evaluations. The CLI and the Python package call these, so that both give
//! the same bytes.

use std::path::Path;

use super::error::{bail, Context, Result};
use super::input::Inputs;
use crate::data::nuscenes::{load_gt, GroundTruth};
use crate::data::results::Meta;
use crate::detections::Frame;
use crate::eval::input::{validate_tracking_results, Coverage, EvalInput};
use crate::eval::nuscenes::{EvalConfig, EvalResult};
use crate::notes::say_once;
use crate::tracker::config::{Preset, TrackerConfig};
use crate::tracker::params::{Param, Value};
use crate::tracker::OutputBox;

/// The dataset an input is from: each has its own defaults for the tracker.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dataset {
    NuScenes,
    Kitti,
    Waymo,
}

impl Dataset {
    pub const NAMES: &'static [&'static str] = &["nuscenes", "kitti", "waymo"];

    pub fn of(inputs: &Inputs) -> Dataset {
        if inputs.kitti.is_some() {
            Dataset::Kitti
        } else if inputs.waymo_frames.is_some() {
            Dataset::Waymo
        } else {
            Dataset::NuScenes
        }
    }

    pub fn from_name(name: &str) -> Option<Dataset> {
        match name {
            "nuscenes" => Some(Dataset::NuScenes),
            "kitti" => Some(Dataset::Kitti),
            "waymo" => Some(Dataset::Waymo),
            _ => None,
        }
    }
}

/// A preset with these hyperparameters set, and the dataset's defaults for what was not set:
/// on KITTI the point tracker becomes kf-3d unless `motion` is given (its detections carry no
/// velocities; said once); on Waymo the centre gates are CenterPoint's Waymo gates.
pub fn tracker_config(
    preset: Preset,
    overrides: &[(&'static Param, Value)],
    dataset: Dataset,
) -> Result<TrackerConfig> {
    let mut c = TrackerConfig::preset(preset);
    for (p, v) in overrides {
        (p.set)(&mut c, *v);
    }
    // Every parameter's range, then the combinations (`validate` checks both).
    c.validate().map_err(super::error::Error::Usage)?;
    let motion_given = overrides.iter().any(|(p, _)| p.name == "motion");
    if dataset == Dataset::Kitti && !motion_given && crate::data::defaults::kitti_motion(&mut c) {
        c.validate().map_err(super::error::Error::Usage)?;
        say_once(crate::data::defaults::KITTI_MOTION_NOTE);
    }
    if dataset == Dataset::Waymo {
        crate::data::defaults::waymo_thresholds(&mut c);
    }
    Ok(c)
}

/// A nuScenes or KITTI input, read as `cbmot track` reads it for `cfg` (scores read through a
/// sigmoid when they are logits and the score update needs probabilities, said once).
pub fn read_frames(inputs: &Inputs, cfg: &TrackerConfig) -> Result<Vec<Frame>> {
    if inputs.waymo_frames.is_some() {
        bail!("Waymo input is read by `cbmot track --waymo-frames`; this call reads nuScenes and KITTI input");
    }
    let input = inputs.load(Some(cfg))?;
    for (name, n) in &input.skipped_classes {
        say_once(&format!("skipped {n} boxes of unknown class {name:?}"));
    }
    Ok(input.frames)
}

/// Every frame's written boxes: the tracker (no fusion) over `frames`.
pub fn track(cfg: &TrackerConfig, frames: &[Frame]) -> Vec<Vec<OutputBox>> {
    crate::tracker::run(cfg, frames, None)
}

/// The tracking results in the nuScenes submission format, byte for byte what
/// `cbmot track --out FILE` writes for them.
pub fn results_json(frames: &[Frame], outputs: &[Vec<OutputBox>]) -> Vec<u8> {
    let mut bytes = Vec::new();
    crate::data::output::write_tracking_to(&mut bytes, frames, outputs, Meta::lidar(false), false)
        .expect("writing into memory cannot fail");
    bytes
}

/// The nuScenes tracking results file `results` (or its bytes, named by `results`), checked
/// against the ground truth of the dataroot's split, evaluated as the devkit does.
pub struct NuScenesEval {
    pub result: EvalResult,
    pub gt: GroundTruth,
    pub input: EvalInput,
}

/// Reads the ground truth and the results, checks them against each other and evaluates.
/// `bytes`: the results' content, when it is not to be read from `results`.
#[allow(clippy::too_many_arguments)]
pub fn evaluate_nuscenes(
    root: &Path,
    version: &str,
    split: &str,
    results: &Path,
    bytes: Option<&[u8]>,
    lenient: bool,
    cfg: &EvalConfig,
) -> Result<NuScenesEval> {
    let (gt, input) = nuscenes_eval_input(root, version, split, results, bytes, lenient)?;
    let result = crate::eval::nuscenes::evaluate(&gt, &input.predictions, input.meta.clone(), cfg);
    Ok(NuScenesEval { result, gt, input })
}

/// The ground truth and the checked results of [`evaluate_nuscenes`], read at the same time
/// (the two large files are independent).
pub fn nuscenes_eval_input(
    root: &Path,
    version: &str,
    split: &str,
    results: &Path,
    bytes: Option<&[u8]>,
    lenient: bool,
) -> Result<(GroundTruth, EvalInput)> {
    let parse = || match bytes {
        Some(b) => {
            let strict = crate::eval::input::python_json_to_strict(b);
            crate::data::results::parse_results(results, strict.as_deref().unwrap_or(b))
        }
        None => crate::eval::input::parse_tracking_file(results),
    };
    let (gt, raw) = rayon::join(|| load_gt(root, version, split), parse);
    let gt = gt?;
    let raw = raw.context("reading the tracking results (produce them with `cbmot track --out FILE`)")?;
    let input = validate_tracking_results(results, raw, &gt, split, Coverage { lenient })?;
    Ok((gt, input))
}

/// The nuScenes devkit's `metrics_summary.json`, as `cbmot eval --eval-out` writes it.
pub fn summary_json(r: &EvalResult) -> String {
    crate::eval::report::summary_json(r, None)
}

/// KITTI tracking results (a folder of `<seq>.txt`, or rendered texts) evaluated against the
/// labels of the root's sequences, as `cbmot eval --kitti` does.
pub fn evaluate_kitti(
    root: &crate::data::kitti::KittiRoot,
    seqs: &[String],
    results: crate::eval::kitti::Results,
    classes: &[crate::eval::kitti::EvalClass],
    iou_thresholds: &[f64],
    hota: bool,
) -> Result<crate::eval::kitti::KittiEval> {
    for &t in iou_thresholds {
        if !(t > 0.0 && t <= 1.0) {
            bail!("--iou-thresholds: {t} is not in (0, 1]");
        }
    }
    let inputs = crate::eval::kitti::eval_inputs(root, seqs, results)?;
    // A row without a 2D box is under 25 px high: the evaluation ignores it unless it matches.
    let no_2d = inputs.iter().flat_map(|s| &s.tracker).filter(|r| r.bbox == [-1.0; 4]).count();
    if no_2d > 0 {
        say_once(&format!(
            "warning: {no_2d} tracker rows have no 2D box (-1 -1 -1 -1): the evaluation ignores a row under 25 px high unless it matches a GT object, so these are never false positives"
        ));
    }
    let e = crate::eval::kitti::evaluate(&inputs, classes, iou_thresholds, hota);
    if e.tracker_rows_past_gt > 0 {
        say_once(&format!(
            "warning: {} tracker rows lie past the last frame of their sequence and are not evaluated",
            e.tracker_rows_past_gt
        ));
    }
    Ok(e)
}

/// Where a box of [`kitti_results`] has no detection behind it (`src.index`).
pub const NO_DETECTION: u32 = u32::MAX;

/// A loop's written boxes as KITTI result texts (one `<seq>.txt` per sequence), as `cbmot track
/// --kitti-out` writes them. `tokens[i]` is logged frame `i` (`<seq>:<frame>` of `root`); a box's
/// `src` names the logged frame and detection it came from, whose 2D box and alpha the row
/// takes, as the CLI's rows do. A box with none ([`NO_DETECTION`]) gets its 3D box projected into
/// image 2 with the sequence's calibration: a row without a 2D box would be ignored by the
/// evaluation (under 25 px high), never counted as a false positive.
pub fn kitti_results(
    root: &crate::data::kitti::KittiRoot,
    tokens: &[String],
    outputs: &[Vec<OutputBox>],
) -> Result<Vec<(String, String)>> {
    use crate::data::kitti::{read_calib, CamBox, IMAGE_2};
    let mut seqs: Vec<String> = Vec::new();
    for t in tokens {
        let seq = t.split(':').next().unwrap_or_default();
        if !seqs.iter().any(|s| s == seq) {
            seqs.push(seq.to_string());
        }
    }
    let inputs = Inputs {
        kitti: Some(root.root().to_path_buf()),
        kitti_split: seqs.join(","),
        kitti_detector: root.detector().to_string(),
        ..Default::default()
    };
    let all = read_frames(&inputs, &tracker_config(Preset::Cbmot, &[], Dataset::Kitti)?)?;
    let by_token: std::collections::HashMap<&str, &Frame> = all.iter().map(|f| (f.token.as_str(), f)).collect();
    let mut frames = Vec::with_capacity(tokens.len());
    for (i, t) in tokens.iter().enumerate() {
        match by_token.get(t.as_str()) {
            Some(f) => frames.push((*f).clone()),
            None => bail!("frames[{i}]: {t} is not a frame of {}", root.root().display()),
        }
    }
    for (i, out) in outputs.iter().enumerate() {
        for (k, b) in out.iter().enumerate().filter(|(_, b)| b.src.index != NO_DETECTION) {
            let (f, d) = (b.src.frame as usize, b.src.index as usize);
            if f > i || d >= frames[f].detections.len() {
                bail!(
                    "outputs[{i}]: detection_frame[{k}] {f}, detection_index[{k}] {d}: no such detection in the frames logged so far"
                );
            }
        }
    }
    let mut calibs = std::collections::HashMap::new();
    for s in &seqs {
        calibs.insert(s.clone(), read_calib(&root.calib_file(s))?);
    }
    let project =
        |f: &Frame, b: &OutputBox| calibs.get(&f.scene)?.box_2d(2, &CamBox::from_geom(&b.geom), IMAGE_2.0, IMAGE_2.1);
    Ok(crate::data::kitti::render_results_with(&frames, outputs, &project))
}

/// The KITTI metrics as JSON (non-finite values as null), as `cbmot eval --kitti --json`
/// prints them; with the recall curves when `curves` (as `kitti_metrics.json` has them).
pub fn kitti_json(e: &crate::eval::kitti::KittiEval, curves: bool) -> serde_json::Value {
    let mut v = serde_json::to_value(e).unwrap_or_default();
    if let Some(rs) = v.get_mut("results").and_then(|r| r.as_array_mut()) {
        for (r, c) in rs.iter_mut().zip(&e.results) {
            let Some(o) = r.as_object_mut() else { continue };
            if !curves {
                o.remove("curve");
            }
            if let Some(h) = &c.hota {
                o.insert("hota".into(), h.to_json(curves));
            }
        }
    }
    if e.results.iter().any(|r| r.hota.is_some()) {
        if let Some(o) = v.as_object_mut() {
            o.insert(
                "hota_cfg".into(),
                serde_json::json!({
                    "reference": "TrackEval HOTA and Identity (docs/spec/hota.md)",
                    "similarity": crate::eval::kitti::HOTA_SIMILARITY,
                    "alphas": "0.05 to 0.95 by 0.05, averaged",
                    "identity_threshold": crate::eval::hota::IDENTITY_THRESHOLD,
                    "boxes": "the pass at each row's best-MOTA threshold: GT not ignored, tracker boxes neither ignored nor matched to ignored GT",
                }),
            );
        }
    }
    v
}

/// `cbmot track --waymo-frames`: the Waymo `Objects` results of the tracker over the segments
/// and detections of `inputs`, as the CLI writes them. `motion_given`: whether the caller set
/// the motion model (otherwise the detections' velocities choose it, said once).
pub fn track_waymo(inputs: &Inputs, mut cfg: TrackerConfig, motion_given: bool) -> Result<Vec<u8>> {
    let run = inputs.load_waymo(&mut cfg, motion_given)?;
    let outputs = crate::tracker::run_scenes(&cfg, &run.frames);
    let results = crate::data::waymo::input::results(&run, &outputs);
    Ok(crate::data::waymo::encode_objects(&results))
}

/// The official Waymo tracking metric of `preds` against `gt`, as `cbmot eval --waymo-gt`
/// computes it; contexts on one side only are said once (their boxes all count as false
/// positives or misses), as are boxes that repeat an ID in a frame.
/// With `hota`, also HOTA and the identity metrics per type, their input kept with `keep`.
pub fn evaluate_waymo(
    gt: &[crate::data::waymo::WaymoObject],
    preds: &[crate::data::waymo::WaymoObject],
    hota: bool,
    keep: bool,
) -> crate::eval::waymo::WaymoEval {
    use std::collections::BTreeSet;
    let gt_contexts: BTreeSet<&str> = gt.iter().map(|o| o.context.as_str()).collect();
    let pd_contexts: BTreeSet<&str> = preds.iter().map(|o| o.context.as_str()).collect();
    let only_results: Vec<&&str> = pd_contexts.difference(&gt_contexts).collect();
    if let Some(c) = only_results.first() {
        say_once(&format!(
            "warning: {} context(s) of the results have no ground truth (e.g. {c}): their boxes all count as false positives",
            only_results.len()
        ));
    }
    let unmatched = gt_contexts.difference(&pd_contexts).count();
    if unmatched > 0 {
        say_once(&format!(
            "warning: {unmatched} ground-truth context(s) have no results: their objects all count as misses"
        ));
    }
    let contexts = crate::eval::waymo::group(preds, gt);
    let cfg = crate::eval::waymo::Config::default();
    let mut e = crate::eval::waymo::evaluate(&contexts, &cfg);
    if hota {
        e.hota = crate::eval::waymo::hota(&contexts, &cfg, &e, keep);
    }
    if e.duplicate_predictions > 0 {
        say_once(&format!(
            "warning: {} result boxes repeat a tracking ID within their frame: as the official metric does, only the first box of an ID in a frame is evaluated (waymo-eval §1.2)",
            e.duplicate_predictions
        ));
    }
    e
}
