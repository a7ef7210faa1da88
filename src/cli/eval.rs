//! `cbmot eval`: nuScenes tracking metrics, identical to the official devkit.

use std::path::PathBuf;

use anyhow::{bail, Result};
use clap::Args;

use super::args::{choice, demo_dir, flags_given};
use crate::data::nuscenes::GroundTruth;
use crate::eval::nuscenes::{
    evaluate, failure_events, DistanceMode, EvalConfig, EvalResult, HotaSimilarity, Interpolation, Predictions,
    ThresholdScores,
};
use crate::eval::report::{double_count_note, json_value, table, write_outputs};
use crate::session::run::{evaluate_kitti, kitti_json, nuscenes_eval_input};
use crate::tracker::config::Choice;

#[derive(Args, Debug, Clone)]
// Negative numbers are values, so that a value out of range gets its range in the message.
#[command(allow_negative_numbers = true)]
pub struct EvalArgs {
    /// nuScenes dataroot with the ground truth. Default: the bundled demo.
    #[arg(long, value_name = "DIR")]
    pub dataroot: Option<PathBuf>,
    /// Version folder. Default: from <dataroot>/synth_info.json.
    #[arg(long)]
    pub version: Option<String>,
    /// Split. Default: from <dataroot>/synth_info.json.
    #[arg(long)]
    pub split: Option<String>,
    /// Tracking results: the nuScenes submission file (default tracks.json), or with --kitti the
    /// folder of per-sequence KITTI result files (default kitti-out), or with --waymo-gt a Waymo
    /// `Objects` file (required there).
    #[arg(long, value_name = "PATH")]
    pub results: Option<PathBuf>,
    #[command(flatten)]
    pub opts: EvalOptions,
    /// Evaluate KITTI tracking results against the label_02 files of this KITTI root (AB3DMOT's
    /// 3D MOT evaluation) instead of nuScenes results.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["dataroot", "version", "split"])]
    pub kitti: Option<PathBuf>,
    /// KITTI sequences: val (the seqmap), train, all, or a list like 0001,0006.
    #[arg(long, default_value = "val", value_name = "SPLIT")]
    pub kitti_split: String,
    #[command(flatten)]
    pub kitti_eval: KittiEvalArgs,
    /// Evaluate Waymo tracking results (--results, an `Objects` .bin) with the official Waymo
    /// tracking metric against this ground truth: an `Objects` file, or segment TFRecords (a
    /// file or folder) whose laser labels are the ground truth.
    #[arg(long, value_name = "PATH", conflicts_with_all = ["dataroot", "version", "split", "kitti"])]
    pub waymo_gt: Option<PathBuf>,
}

pub use crate::session::input::{read_waymo_gt, waymo_gt_of};

/// Evaluates Waymo results, prints (table or JSON), says what the inputs left out, and adds
/// `waymo_tracking_metrics.json` (into `--eval-out`) and the events (`--events`) to `set`, for
/// the caller to land with its own outputs.
pub fn waymo_report(
    gt: &[crate::data::waymo::WaymoObject],
    preds: &[crate::data::waymo::WaymoObject],
    opts: &EvalOptions,
    set: &mut crate::data::atomic::OutputSet,
) -> Result<crate::eval::waymo::WaymoEval> {
    let e = crate::session::run::evaluate_waymo(gt, preds, !opts.metric.no_hota, opts.hota_input.is_some());
    if opts.json {
        super::out::outln!("{}", serde_json::to_string_pretty(&e.to_json(false))?)?;
    } else {
        super::out::out!("{}", crate::eval::waymo::table(&e))?;
    }
    let types = e.hota.iter().map(|(t, h)| (t.name().to_string(), serde_json::json!({}), h));
    opts.write_hota_input(crate::eval::waymo::HOTA_SIMILARITY, types, set)?;
    if let Some(p) = &opts.events {
        let contexts = crate::eval::waymo::group(preds, gt);
        let ev = crate::eval::waymo::failure_events(&contexts, &crate::eval::waymo::Config::default(), &e);
        set.write(p, |w| serde_json::to_writer(w, &ev).map_err(std::io::Error::other))?;
        set.say(format!("failure events: {} (each type at its LEVEL_2 cutoff) → {}", ev.len(), p.display()));
    }
    if let Some(dir) = &opts.eval_out {
        let p = dir.join(crate::eval::report::WAYMO_FILE);
        set.create_dir(dir)?;
        set.write(&p, |w| serde_json::to_writer_pretty(w, &e.to_json(true)).map_err(std::io::Error::other))?;
        set.say(format!("metrics → {}", p.display()));
    }
    Ok(e)
}

/// `eval::kitti::IOU_THRESHOLDS` as the flag's default text (a test ties the two).
const IOU_THRESHOLDS: &str = "0.25,0.5,0.7";
const KITTI_CLASSES: &str = "car,pedestrian,cyclist";

/// The KITTI evaluation's own flags (`eval --kitti`, `track --kitti --eval`).
#[derive(Args, Debug, Clone)]
pub struct KittiEvalArgs {
    /// 3D IoU thresholds of the KITTI evaluation, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = IOU_THRESHOLDS, value_name = "T,..")]
    pub iou_thresholds: Vec<f64>,
    #[command(flatten)]
    pub classes: KittiClasses,
}

/// `--kitti-classes` (`eval --kitti`, `track --kitti --eval`, `sweep --kitti`).
#[derive(Args, Debug, Clone)]
pub struct KittiClasses {
    /// KITTI classes to evaluate, comma-separated.
    #[arg(long, value_parser = choice::<crate::eval::kitti::EvalClass>(), value_delimiter = ',', default_value = KITTI_CLASSES)]
    pub kitti_classes: Vec<crate::eval::kitti::EvalClass>,
}

impl KittiClasses {
    /// Whether the flag was given (on the command line, or away from its default).
    pub fn given(&self) -> bool {
        let default: Vec<_> = KITTI_CLASSES.split(',').filter_map(crate::eval::kitti::EvalClass::from_name).collect();
        self.kitti_classes != default || super::args::on_command_line("--kitti-classes")
    }
}

impl KittiEvalArgs {
    /// The flags given (away from their defaults), by name.
    fn given(&self) -> Vec<&'static str> {
        let changed = self.iou_thresholds != crate::eval::kitti::IOU_THRESHOLDS
            || super::args::on_command_line("--iou-thresholds");
        flags_given(&[("--iou-thresholds", changed), ("--kitti-classes", self.classes.given())])
    }

    /// Evaluates, prints (table or JSON), and adds `kitti_metrics.json` (into `--eval-out`) and
    /// the HOTA input to `set`, for the caller to land with its own outputs.
    pub fn report(
        &self,
        root: &crate::data::kitti::KittiRoot,
        seqs: &[String],
        results: crate::eval::kitti::Results,
        opts: &EvalOptions,
        set: &mut crate::data::atomic::OutputSet,
    ) -> Result<crate::eval::kitti::KittiEval> {
        let hota = !opts.metric.no_hota;
        let e = evaluate_kitti(root, seqs, results, &self.classes.kitti_classes, &self.iou_thresholds, hota)?;
        if opts.json {
            super::out::outln!("{}", serde_json::to_string_pretty(&kitti_json(&e, false))?)?;
        } else {
            super::out::out!("{}", crate::eval::kitti::table(&e))?;
        }
        let classes = e.results.iter().filter_map(|r| {
            Some((r.class.name().to_string(), serde_json::json!({"iou_threshold": r.iou_threshold}), r.hota.as_ref()?))
        });
        opts.write_hota_input(crate::eval::kitti::HOTA_SIMILARITY, classes, set)?;
        if let Some(dir) = &opts.eval_out {
            let p = dir.join(crate::eval::report::KITTI_FILE);
            set.create_dir(dir)?;
            set.write(&p, |w| serde_json::to_writer_pretty(w, &kitti_json(&e, true)).map_err(std::io::Error::other))?;
            set.say(format!("wrote {}", p.display()));
        }
        Ok(e)
    }
}

/// Options shared by `cbmot eval` and `cbmot track --eval`.
#[derive(Args, Debug, Clone, Default)]
pub struct EvalOptions {
    /// Write metrics_summary.json and metrics_details.json (the devkit's files) into DIR; with
    /// --kitti, kitti_metrics.json (every class, threshold and recall point).
    #[arg(long = "eval-out", value_name = "DIR")]
    pub eval_out: Option<PathBuf>,
    /// Write PNG curves of MOTA, MOTAR and recall against the score threshold, one per class, into DIR.
    #[arg(long, value_name = "DIR")]
    pub plots: Option<PathBuf>,
    /// Print the metrics as JSON on stdout instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Write per-frame failure events (TP pairs, FP, FN, ID switches, fragmentations) as JSON.
    #[arg(long, value_name = "FILE")]
    pub events: Option<PathBuf>,
    /// Score threshold of the failure events (default: each class's best-MOTA threshold).
    #[arg(long, value_name = "SCORE", value_parser = parse_finite)]
    pub events_threshold: Option<f64>,
    /// Write what HOTA is computed from, to check it with TrackEval: per class, the threshold
    /// and each sequence's frames (GT and tracker ids, the non-zero similarities) as JSON.
    #[arg(long, value_name = "FILE")]
    pub hota_input: Option<PathBuf>,
    #[command(flatten)]
    pub metric: MetricArgs,
    /// Missing samples count as empty and extra samples are ignored (with warnings), instead of errors.
    #[arg(long)]
    pub lenient: bool,
}

/// How the nuScenes metrics are computed: the one definition of these flags for `eval`,
/// `track --eval`, `fuse --ablation` and `sweep`.
#[derive(Args, Debug, Clone, Default)]
pub struct MetricArgs {
    /// Use the corrected interpolation weights (the devkit's are mirrored in time); not devkit numbers.
    #[arg(long)]
    pub fixed_interpolation: bool,
    /// Distance arithmetic: `devkit` (bit-exact emulation, default) or `hypot`.
    #[arg(long, value_parser = choice::<DistanceMode>(), default_value = "devkit")]
    pub distance: DistanceMode,
    /// Scores that set the recall thresholds: `devkit` (every prediction whose ID is matched in its
    /// sample, so an ID on two boxes counts twice; default) or `matched-boxes` (each matched
    /// prediction once; the same numbers when IDs are unique in a sample).
    #[arg(long, value_parser = choice::<ThresholdScores>(), default_value = "devkit")]
    pub threshold_scores: ThresholdScores,
    /// Leave out HOTA and the identity metrics (metrics_summary.json then has the devkit's keys
    /// only). They are computed by default, at each class's best-MOTA threshold.
    #[arg(long)]
    pub no_hota: bool,
    /// The similarity HOTA takes on nuScenes: `center` (max(0, 1 − d / 2 m) of the centre
    /// distance on the ground plane, as Argoverse 2's; default) or `iou3d` (the boxes' 3D IoU).
    /// KITTI and Waymo always take the 3D IoU.
    #[arg(long, value_parser = choice::<HotaSimilarity>(), default_value = "center")]
    pub hota_similarity: HotaSimilarity,
}

impl MetricArgs {
    pub fn config(&self) -> EvalConfig {
        EvalConfig {
            interpolation: if self.fixed_interpolation { Interpolation::Linear } else { Interpolation::Devkit },
            distance: self.distance,
            threshold_scores: self.threshold_scores,
            parallel: true,
            hota: !self.no_hota,
            hota_input: false,
            hota_similarity: self.hota_similarity,
        }
    }

    /// The flags away from the devkit's defaults: each name with its value (none for a switch).
    fn set(&self) -> Vec<(&'static str, Option<&'static str>)> {
        let mut v = Vec::new();
        if self.fixed_interpolation {
            v.push(("--fixed-interpolation", None));
        }
        if self.distance != DistanceMode::default() {
            v.push(("--distance", Some(self.distance.name())));
        }
        if self.threshold_scores != ThresholdScores::default() {
            v.push(("--threshold-scores", Some(self.threshold_scores.name())));
        }
        if self.no_hota {
            v.push(("--no-hota", None));
        }
        if self.hota_similarity != HotaSimilarity::default() {
            v.push(("--hota-similarity", Some(self.hota_similarity.name())));
        }
        v
    }

    /// The flags that differ from the devkit's defaults, as command-line text (a leading space
    /// each), so that a printed command evaluates the same way.
    pub fn flags(&self) -> String {
        self.set().iter().map(|(n, v)| v.map_or(format!(" {n}"), |v| format!(" {n} {v}"))).collect()
    }

    /// The flags given (on the command line, or away from their defaults), by name.
    fn given(&self) -> Vec<&'static str> {
        let mut v: Vec<&'static str> = self.set().into_iter().map(|(n, _)| n).collect();
        for flag in ["--fixed-interpolation", "--distance", "--threshold-scores", "--no-hota", "--hota-similarity"] {
            if !v.contains(&flag) && super::args::on_command_line(flag) {
                v.push(flag);
            }
        }
        v
    }

    /// Refuses these flags where the KITTI evaluation would ignore them.
    pub fn refuse_with_kitti(&self) -> Result<()> {
        refuse(&self.given(), NUSCENES_ONLY)
    }

    /// Refuses these flags where the Waymo evaluation would ignore them.
    pub fn refuse_with_waymo(&self) -> Result<()> {
        refuse(&self.given(), WAYMO_NOT_NUSCENES)
    }
}

/// Why the nuScenes evaluation's flags are refused with `--kitti` (see [`refuse`]).
const NUSCENES_ONLY: &str = "{apply} to the nuScenes evaluation, not to KITTI's (--kitti)";
/// Why they are refused with Waymo input.
const WAYMO_NOT_NUSCENES: &str = "{apply} to the nuScenes evaluation, not to Waymo's";

/// An error naming the flags that would be ignored, and why (`{apply}` takes the verb's number).
fn refuse(flags: &[&str], why: &str) -> Result<()> {
    if flags.is_empty() {
        return Ok(());
    }
    let why = why.replace("{apply}", if flags.len() == 1 { "applies" } else { "apply" });
    bail!("{} {why}", flags.join(", "))
}

/// Where evaluation flags are given.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EvalRun {
    /// `cbmot eval`: the results are read from a file.
    File,
    /// `track --eval`: the tracker's output, in memory.
    AfterTracking,
    /// `track` without `--eval`: nothing is evaluated.
    None,
}

/// Which evaluation a command runs (and which defaults its tracker takes): the session layer's.
pub use crate::session::run::Dataset;

/// Refuses evaluation flags that would be ignored: any of them without an evaluation, the
/// nuScenes evaluation's own with KITTI or Waymo, the KITTI evaluation's without KITTI,
/// `--lenient` where no results file is read, `--events-threshold` without `--events`.
/// Refuses two outputs on one file, before any work: the later would replace the earlier.
/// A file inside another output file is refused too (`--eval-out o --plots o/metrics_summary.json`
/// made one output a file and the other a folder there).
pub fn distinct_files(files: &[(String, PathBuf)]) -> Result<()> {
    let leads: Vec<Option<PathBuf>> = files.iter().map(|(_, p)| crate::data::atomic::leads_to(p)).collect();
    for (i, (flag, p)) in files.iter().enumerate() {
        let Some(a) = &leads[i] else { continue };
        for (j, (other, q)) in files[..i].iter().enumerate() {
            let Some(b) = &leads[j] else { continue };
            if a == b {
                bail!("{flag} {}: the same file as {other} (each output needs its own path)", p.display());
            }
            if a.starts_with(b) || b.starts_with(a) {
                let (inner, outer) = if a.starts_with(b) { (p, q) } else { (q, p) };
                bail!(
                    "{flag} {}: {} would be inside {}, a file of this command (each output needs its own path)",
                    p.display(),
                    inner.display(),
                    outer.display()
                );
            }
        }
    }
    Ok(())
}

/// Refuses, once the inputs are known and before the work, an output that is one of them or a
/// folder (issue 28, class 1: found only when the output was written, after the work).
pub fn outputs_clear(files: &[(String, PathBuf)]) -> Result<()> {
    for (flag, p) in files {
        crate::data::atomic::check_output(p).map_err(|e| anyhow::anyhow!("{flag} {e}"))?;
    }
    Ok(())
}

pub fn refuse_ignored(run: EvalRun, dataset: Dataset, opts: &EvalOptions, k: &KittiEvalArgs) -> Result<()> {
    let (outputs, nuscenes) = opts.given();
    let kitti_only = k.given();
    if run == EvalRun::None {
        let all: Vec<&str> = outputs.iter().chain(&nuscenes).chain(&kitti_only).copied().collect();
        return refuse(&all, "given without --eval");
    }
    for (flag, dir) in [("--eval-out", &opts.eval_out), ("--plots", &opts.plots)] {
        if let Some(d) = dir {
            crate::data::atomic::check_output_dir(flag, d)?;
        }
    }
    if opts.hota_input.is_some() && opts.metric.no_hota {
        bail!("--hota-input writes what HOTA is computed from, and --no-hota leaves HOTA out: give one of them");
    }
    distinct_files(&opts.output_files(dataset))?;
    match dataset {
        // Every evaluation computes HOTA: --no-hota applies to each.
        Dataset::Kitti => {
            let nuscenes: Vec<&str> = nuscenes.into_iter().filter(|f| *f != "--no-hota").collect();
            return refuse(&nuscenes, NUSCENES_ONLY);
        }
        Dataset::Waymo => {
            // --events writes the Waymo matching's events too.
            let nuscenes: Vec<&str> = nuscenes.into_iter().filter(|f| *f != "--events" && *f != "--no-hota").collect();
            refuse(&nuscenes, WAYMO_NOT_NUSCENES)?;
            return refuse(&kitti_only, "{apply} to the KITTI evaluation, not to Waymo's");
        }
        Dataset::NuScenes => {}
    }
    refuse(&kitti_only, "{apply} to the KITTI evaluation (with --kitti)")?;
    if run == EvalRun::AfterTracking && opts.lenient {
        bail!("--lenient applies to `cbmot eval` (it reads a results file; --eval evaluates the tracker's own output)");
    }
    if opts.events_threshold.is_some() && opts.events.is_none() {
        bail!("--events-threshold applies to --events (the threshold of the failure events written there)");
    }
    Ok(())
}

/// `fuse --ablation` evaluates every row with the metric flags and prints the table: the
/// evaluation's outputs, per-run options and the KITTI evaluation's flags would be ignored.
pub fn refuse_with_ablation(eval: bool, opts: &EvalOptions, k: &KittiEvalArgs) -> Result<()> {
    let (mut flags, nuscenes) = opts.given();
    let metric = opts.metric.given();
    flags.extend(nuscenes.into_iter().filter(|f| !metric.contains(f)));
    flags.extend(k.given());
    if eval {
        flags.insert(0, "--eval");
    }
    refuse(&flags, "{apply} to one evaluation, not to --ablation (--ablation-out writes the table)")
}

impl EvalOptions {
    pub fn config(&self) -> EvalConfig {
        EvalConfig { hota_input: self.hota_input.is_some(), ..self.metric.config() }
    }

    /// Writes `--hota-input` when asked: `classes` as (name, JSON fields, the class's HOTA).
    pub fn write_hota_input<'a>(
        &self,
        similarity: &str,
        classes: impl Iterator<Item = (String, serde_json::Value, &'a crate::eval::hota::ClassHota)>,
        set: &mut crate::data::atomic::OutputSet,
    ) -> Result<()> {
        let Some(p) = &self.hota_input else { return Ok(()) };
        let classes: Vec<serde_json::Value> = classes
            .map(|(name, extra, h)| {
                let mut o = serde_json::json!({"class": name, "threshold": h.threshold, "sequences": h.input_json()});
                if let (Some(o), serde_json::Value::Object(e)) = (o.as_object_mut(), extra) {
                    o.extend(e);
                }
                o
            })
            .collect();
        let v = serde_json::json!({
            "similarity": similarity,
            "identity_threshold": crate::eval::hota::IDENTITY_THRESHOLD,
            "classes": classes,
        });
        set.write(p, |w| serde_json::to_writer(w, &v).map_err(std::io::Error::other))?;
        set.say(format!("wrote the HOTA input → {}", p.display()));
        Ok(())
    }

    /// Every file this evaluation writes, with the flag it comes from (issue 28, class 1:
    /// `--eval-out o --events o/metrics_summary.json` replaced the summary with the events).
    pub fn output_files(&self, dataset: Dataset) -> Vec<(String, PathBuf)> {
        let mut out = Vec::new();
        if let Some(d) = &self.eval_out {
            use crate::eval::report::{KITTI_FILE, NUSCENES_FILES, WAYMO_FILE};
            let names: &[&str] = match dataset {
                Dataset::NuScenes => &NUSCENES_FILES,
                Dataset::Kitti => &[KITTI_FILE],
                Dataset::Waymo => &[WAYMO_FILE],
            };
            out.extend(names.iter().map(|n| ("--eval-out".to_string(), d.join(n))));
        }
        if let (Some(d), Dataset::NuScenes) = (&self.plots, dataset) {
            let pngs = crate::detections::Class::TRACKING.map(|c| crate::plot::curve_file(d, c));
            out.extend(pngs.into_iter().map(|p| ("--plots".to_string(), p)));
        }
        out.extend(self.events.iter().map(|p| ("--events".to_string(), p.clone())));
        out.extend(self.hota_input.iter().map(|p| ("--hota-input".to_string(), p.clone())));
        out
    }

    /// The flags given (away from their defaults): those every evaluation writes or prints
    /// (`--eval-out`, `--json`), and the nuScenes evaluation's own.
    pub fn given(&self) -> (Vec<&'static str>, Vec<&'static str>) {
        let outputs = flags_given(&[
            ("--eval-out", self.eval_out.is_some()),
            ("--json", self.json),
            ("--hota-input", self.hota_input.is_some()),
        ]);
        let mut nuscenes = flags_given(&[
            ("--plots", self.plots.is_some()),
            ("--events", self.events.is_some()),
            ("--events-threshold", self.events_threshold.is_some()),
            ("--lenient", self.lenient),
        ]);
        nuscenes.extend(self.metric.given());
        (outputs, nuscenes)
    }

    /// Evaluates, prints, and adds the files asked for to `set`, for the caller to land with its
    /// own outputs.
    pub fn report(
        &self,
        gt: &GroundTruth,
        preds: &Predictions,
        meta: serde_json::Value,
        set: &mut crate::data::atomic::OutputSet,
    ) -> Result<EvalResult> {
        let r = evaluate(gt, preds, meta, &self.config());
        if self.json {
            super::out::outln!("{}", serde_json::to_string_pretty(&json_value(&r))?)?;
            if let Some(n) = double_count_note(&r) {
                eprintln!("{n}");
            }
        } else {
            super::out::out!("{}", table(&r))?;
        }
        if let Some(dir) = &self.eval_out {
            write_outputs(dir, &r, set)?;
            set.say(format!("wrote {}/metrics_summary.json and metrics_details.json", dir.display()));
        }
        if let Some(dir) = &self.plots {
            let files = crate::plot::eval_curves(dir, &r, set).map_err(anyhow::Error::msg)?;
            set.say(format!("wrote {} plots into {}", files.len(), dir.display()));
        }
        let classes = r
            .classes
            .iter()
            .filter_map(|c| Some((c.class.name().to_string(), serde_json::json!({}), c.hota.as_ref()?)));
        self.write_hota_input(r.config.hota_similarity.text(), classes, set)?;
        if let Some(p) = &self.events {
            let ev = failure_events(gt, preds, &r, self.events_threshold);
            set.write(p, |w| serde_json::to_writer(w, &ev).map_err(std::io::Error::other))?;
            set.say(format!("wrote failure events → {}", p.display()));
        }
        Ok(r)
    }
}

/// A finite number (NaN would make every comparison false: every event an FN).
fn parse_finite(s: &str) -> std::result::Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        _ => Err(format!("expected a finite number, got {s:?}")),
    }
}

pub fn run(a: EvalArgs) -> Result<()> {
    let t0 = std::time::Instant::now();
    let dataset = if a.kitti.is_some() {
        Dataset::Kitti
    } else if a.waymo_gt.is_some() {
        Dataset::Waymo
    } else {
        Dataset::NuScenes
    };
    refuse_ignored(EvalRun::File, dataset, &a.opts, &a.kitti_eval)?;
    if let Some(gt) = &a.waymo_gt {
        let Some(results) = &a.results else {
            bail!("--waymo-gt evaluates a tracking results file: give it with --results TRACKS.bin")
        };
        let (gt_objects, preds) = rayon::join(
            || read_waymo_gt(gt),
            || crate::data::waymo::read_objects(results, crate::data::waymo::Role::Results),
        );
        let (gt_objects, preds) = (gt_objects?, preds?);
        if std::env::var_os("CBMOT_TIMING").is_some() {
            eprintln!("timing: inputs {:.2} s", t0.elapsed().as_secs_f64());
        }
        outputs_clear(&a.opts.output_files(dataset))?;
        let mut set = crate::data::atomic::OutputSet::new();
        let e = waymo_report(&gt_objects, &preds, &a.opts, &mut set)?;
        set.commit()?;
        eprintln!(
            "evaluated {} Waymo contexts, {} frames in {:.2} s",
            e.contexts,
            e.frames,
            t0.elapsed().as_secs_f64()
        );
        return Ok(());
    }
    if let Some(k) = &a.kitti {
        let root = crate::data::kitti::KittiRoot::new(k, "");
        let seqs = root.sequences(&a.kitti_split)?;
        let dir = a.results.clone().unwrap_or_else(|| PathBuf::from("kitti-out"));
        crate::data::atomic::note_inputs_in(&dir);
        outputs_clear(&a.opts.output_files(dataset))?;
        let mut set = crate::data::atomic::OutputSet::new();
        a.kitti_eval.report(&root, &seqs, crate::eval::kitti::Results::Dir(&dir), &a.opts, &mut set)?;
        set.commit()?;
        eprintln!("evaluated {} KITTI sequences in {:.2} s", seqs.len(), t0.elapsed().as_secs_f64());
        return Ok(());
    }
    let results = a.results.clone().unwrap_or_else(|| PathBuf::from("tracks.json"));
    let root = a.dataroot.clone().unwrap_or_else(demo_dir);
    let input = crate::session::input::Inputs {
        dataroot: Some(root.clone()),
        version: a.version.clone(),
        split: a.split.clone(),
        ..Default::default()
    };
    let (version, split) = input.version_split(&root)?;
    let (gt, res) = nuscenes_eval_input(&root, &version, &split, &results, None, a.opts.lenient)?;
    if std::env::var_os("CBMOT_TIMING").is_some() {
        eprintln!("timing: inputs {:.2} s", t0.elapsed().as_secs_f64());
    }
    for w in &res.warnings {
        eprintln!("warning: {w}");
    }
    outputs_clear(&a.opts.output_files(dataset))?;
    let mut set = crate::data::atomic::OutputSet::new();
    a.opts.report(&gt, &res.predictions, res.meta, &mut set)?;
    set.commit()?;
    eprintln!("evaluated {} samples in {:.2} s", gt.samples.len(), t0.elapsed().as_secs_f64());
    Ok(())
}

#[cfg(test)]
mod tests {
    use clap::Parser;

    use super::*;
    use crate::cli::{Cli, Command};

    fn track(line: &str) -> super::super::track::TrackArgs {
        match Cli::try_parse_from(format!("cbmot track {line}").split_whitespace()).unwrap().command {
            Command::Track(t) => t,
            _ => unreachable!(),
        }
    }

    /// Whether `track LINE` would run, and the error if not.
    fn check(line: &str) -> std::result::Result<(), String> {
        let t = track(line);
        let run = if t.eval { EvalRun::AfterTracking } else { EvalRun::None };
        refuse_ignored(run, Dataset::of(&t.input), &t.eval_opts, &t.kitti_eval).map_err(|e| e.to_string())
    }

    const OUTPUTS: [&str; 2] = ["--eval-out d", "--json"];
    const NUSCENES: [&str; 7] = [
        "--plots d",
        "--events e.json",
        "--events-threshold 0.5",
        "--lenient",
        "--fixed-interpolation",
        "--distance hypot",
        "--threshold-scores matched-boxes",
    ];
    const KITTI: [&str; 2] = ["--iou-thresholds 0.5", "--kitti-classes car"];

    #[test]
    fn an_evaluation_flag_that_would_be_ignored_is_refused() {
        assert_eq!(check(""), Ok(()));
        assert_eq!(check("--eval"), Ok(()));
        for flag in OUTPUTS.iter().chain(&NUSCENES).chain(&KITTI) {
            let name = flag.split(' ').next().unwrap();
            let e = check(flag).expect_err(flag);
            assert!(e.starts_with(name) && e.ends_with("given without --eval"), "{flag}: {e}");
            let nuscenes = check(&format!("--eval {flag}"));
            let kitti = check(&format!("--kitti k --eval {flag}"));
            if KITTI.contains(flag) {
                let e = nuscenes.expect_err(flag);
                assert_eq!(e, format!("{name} applies to the KITTI evaluation (with --kitti)"));
                assert_eq!(kitti, Ok(()), "{flag}");
            } else if name == "--lenient" {
                let e = nuscenes.expect_err(flag);
                assert!(e.starts_with("--lenient applies to `cbmot eval`"), "{e}");
            } else if name == "--events-threshold" {
                let e = nuscenes.expect_err(flag);
                assert!(e.starts_with("--events-threshold applies to --events"), "{e}");
                assert_eq!(check(&format!("--eval --events e.json {flag}")), Ok(()));
            } else if NUSCENES.contains(flag) {
                assert_eq!(nuscenes, Ok(()), "{flag}");
                let e = kitti.expect_err(flag);
                assert_eq!(e, format!("{name} applies to the nuScenes evaluation, not to KITTI's (--kitti)"));
            } else {
                assert_eq!((nuscenes, kitti), (Ok(()), Ok(())), "{flag}");
            }
        }
        // Flags given at their defaults change nothing, so they are taken.
        assert_eq!(
            check("--distance devkit --iou-thresholds 0.25,0.5,0.7 --kitti-classes car,pedestrian,cyclist"),
            Ok(())
        );
        let e = check("--kitti k --eval --plots d --lenient").unwrap_err();
        assert_eq!(e, "--plots, --lenient apply to the nuScenes evaluation, not to KITTI's (--kitti)");
        // `cbmot eval` reads a results file: --lenient is its option.
        let t = track("--lenient --events e.json --events-threshold 0.5");
        assert!(refuse_ignored(EvalRun::File, Dataset::NuScenes, &t.eval_opts, &t.kitti_eval).is_ok());
    }

    #[test]
    fn the_ablation_takes_the_metric_flags_only() {
        for flag in NUSCENES.iter().chain(&OUTPUTS).chain(&KITTI).chain(&["--eval"]) {
            let t = track(flag);
            let r = refuse_with_ablation(t.eval, &t.eval_opts, &t.kitti_eval);
            if ["--fixed-interpolation", "--distance", "--threshold-scores"].iter().any(|m| flag.starts_with(m)) {
                assert!(r.is_ok(), "{flag}");
            } else {
                let e = r.expect_err(flag).to_string();
                assert!(e.contains("not to --ablation"), "{flag}: {e}");
            }
        }
    }

    #[test]
    fn the_iou_thresholds_default_text_is_the_evaluations_default() {
        let parsed: Vec<f64> = super::IOU_THRESHOLDS.split(',').map(|t| t.parse().unwrap()).collect();
        assert_eq!(parsed, crate::eval::kitti::IOU_THRESHOLDS);
    }

    #[test]
    fn the_metric_flags_round_trip_through_the_parser() {
        for line in ["", "--fixed-interpolation", "--distance hypot --threshold-scores matched-boxes"] {
            let m = track(&format!("--eval {line}")).eval_opts.metric;
            let again = track(&format!("--eval{}", m.flags())).eval_opts.metric;
            assert_eq!(again.config(), m.config(), "{line}");
            assert_eq!(m.flags().trim(), line);
        }
    }
}
