//! `cbmot eval`: nuScenes tracking metrics, identical to the official devkit.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;

use super::args::{choice, demo_dir};
use crate::data::nuscenes::{load_gt, GroundTruth};
use crate::eval::input::{parse_tracking_file, validate_tracking_results, Coverage};
use crate::eval::nuscenes::{
    evaluate, failure_events, DistanceMode, EvalConfig, EvalResult, Interpolation, Predictions, ThresholdScores,
};
use crate::eval::report::{double_count_note, json_value, table, write_outputs};

#[derive(Args, Debug, Clone)]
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
    /// folder of per-sequence KITTI result files (default kitti-out).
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
}

/// The KITTI evaluation's own flags (`eval --kitti`, `track --kitti --eval`).
#[derive(Args, Debug, Clone)]
pub struct KittiEvalArgs {
    /// 3D IoU thresholds of the KITTI evaluation, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "0.25,0.5,0.7", value_name = "T,..")]
    pub iou_thresholds: Vec<f64>,
    /// KITTI classes to evaluate, comma-separated.
    #[arg(long, value_parser = choice::<crate::eval::kitti::EvalClass>(), value_delimiter = ',', default_value = "car,pedestrian,cyclist")]
    pub kitti_classes: Vec<crate::eval::kitti::EvalClass>,
}

impl KittiEvalArgs {
    /// Evaluates, prints (table or JSON) and writes `kitti_metrics.json` into `--eval-out`.
    pub fn report(
        &self,
        root: &crate::data::kitti::KittiRoot,
        seqs: &[String],
        results: crate::eval::kitti::Results,
        opts: &EvalOptions,
    ) -> Result<crate::eval::kitti::KittiEval> {
        for &t in &self.iou_thresholds {
            if !(t > 0.0 && t <= 1.0) {
                anyhow::bail!("--iou-thresholds: {t} is not in (0, 1]");
            }
        }
        let inputs = crate::eval::kitti::eval_inputs(root, seqs, results)?;
        let e = crate::eval::kitti::evaluate(&inputs, &self.kitti_classes, &self.iou_thresholds);
        if e.tracker_rows_past_gt > 0 {
            eprintln!(
                "warning: {} tracker rows lie past the last frame of their sequence and are not evaluated",
                e.tracker_rows_past_gt
            );
        }
        if opts.json {
            println!("{}", serde_json::to_string_pretty(&kitti_json(&e, false))?);
        } else {
            print!("{}", crate::eval::kitti::table(&e));
        }
        if let Some(dir) = &opts.eval_out {
            let p = dir.join("kitti_metrics.json");
            crate::data::atomic::write_atomic(&p, |w| {
                serde_json::to_writer_pretty(w, &kitti_json(&e, true)).map_err(std::io::Error::other)
            })?;
            eprintln!("wrote {}", p.display());
        }
        Ok(e)
    }
}

/// The KITTI metrics as JSON (non-finite values as null); the recall curves only when asked.
fn kitti_json(e: &crate::eval::kitti::KittiEval, curves: bool) -> serde_json::Value {
    let mut v = serde_json::to_value(e).unwrap_or_default();
    if !curves {
        if let Some(rs) = v.get_mut("results").and_then(|r| r.as_array_mut()) {
            for r in rs {
                if let Some(o) = r.as_object_mut() {
                    o.remove("curve");
                }
            }
        }
    }
    v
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
    /// Missing samples count as empty and extra samples are ignored (with warnings), instead of errors.
    #[arg(long)]
    pub lenient: bool,
}

impl EvalOptions {
    pub fn config(&self) -> EvalConfig {
        EvalConfig {
            interpolation: if self.fixed_interpolation { Interpolation::Linear } else { Interpolation::Devkit },
            distance: self.distance,
            threshold_scores: self.threshold_scores,
            parallel: true,
        }
    }

    /// Evaluates, prints and writes what was asked for.
    pub fn report(&self, gt: &GroundTruth, preds: &Predictions, meta: serde_json::Value) -> Result<EvalResult> {
        let r = evaluate(gt, preds, meta, &self.config());
        if self.json {
            println!("{}", serde_json::to_string_pretty(&json_value(&r))?);
            if let Some(n) = double_count_note(&r) {
                eprintln!("{n}");
            }
        } else {
            print!("{}", table(&r));
        }
        if let Some(dir) = &self.eval_out {
            write_outputs(dir, &r)?;
            eprintln!("wrote {}/metrics_summary.json and metrics_details.json", dir.display());
        }
        if let Some(dir) = &self.plots {
            let files = crate::plot::eval_curves(dir, &r).map_err(anyhow::Error::msg)?;
            eprintln!("wrote {} plots into {}", files.len(), dir.display());
        }
        if let Some(p) = &self.events {
            let ev = failure_events(gt, preds, &r, self.events_threshold);
            crate::data::atomic::write_atomic(p, |w| serde_json::to_writer(w, &ev).map_err(std::io::Error::other))?;
            eprintln!("wrote failure events → {}", p.display());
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
    if let Some(k) = &a.kitti {
        let root = crate::data::kitti::KittiRoot::new(k, "");
        let seqs = root.sequences(&a.kitti_split)?;
        let dir = a.results.clone().unwrap_or_else(|| PathBuf::from("kitti-out"));
        a.kitti_eval.report(&root, &seqs, crate::eval::kitti::Results::Dir(&dir), &a.opts)?;
        eprintln!("evaluated {} KITTI sequences in {:.2} s", seqs.len(), t0.elapsed().as_secs_f64());
        return Ok(());
    }
    let results = a.results.clone().unwrap_or_else(|| PathBuf::from("tracks.json"));
    let root = a.dataroot.clone().unwrap_or_else(demo_dir);
    let input = super::args::InputArgs {
        dataroot: Some(root.clone()),
        version: a.version.clone(),
        split: a.split.clone(),
        ..Default::default()
    };
    let (version, split) = input.version_split(&root)?;
    // The two large files are independent: read them at the same time.
    let (gt, raw) = rayon::join(|| load_gt(&root, &version, &split), || parse_tracking_file(&results));
    let gt = gt?;
    let raw =
        raw.with_context(|| "reading the tracking results (produce them with `cbmot track --out FILE`)".to_string())?;
    let res = validate_tracking_results(&results, raw, &gt, &split, Coverage { lenient: a.opts.lenient })?;
    if std::env::var_os("CBMOT_TIMING").is_some() {
        eprintln!("timing: inputs {:.2} s", t0.elapsed().as_secs_f64());
    }
    for w in &res.warnings {
        eprintln!("warning: {w}");
    }
    a.opts.report(&gt, &res.predictions, res.meta)?;
    eprintln!("evaluated {} samples in {:.2} s", gt.samples.len(), t0.elapsed().as_secs_f64());
    Ok(())
}
