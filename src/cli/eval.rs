//! `cbmot eval`: nuScenes tracking metrics, identical to the official devkit.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;

use super::args::demo_dir;
use crate::data::nuscenes::{load_gt, GroundTruth};
use crate::eval::input::{parse_tracking_file, validate_tracking_results, Coverage};
use crate::eval::nuscenes::{
    evaluate, failure_events, DistanceMode, EvalConfig, EvalResult, Interpolation, Predictions,
};
use crate::eval::report::{json_value, table, write_outputs};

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
    /// Tracking results (nuScenes submission format).
    #[arg(long, value_name = "FILE", default_value = "tracks.json")]
    pub results: PathBuf,
    #[command(flatten)]
    pub opts: EvalOptions,
}

/// Options shared by `cbmot eval` and `cbmot track --eval`.
#[derive(Args, Debug, Clone, Default)]
pub struct EvalOptions {
    /// Write metrics_summary.json and metrics_details.json (the devkit's files) into DIR.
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
    #[arg(long, value_name = "SCORE")]
    pub events_threshold: Option<f64>,
    /// Use the corrected interpolation weights (the devkit's are mirrored in time); not devkit numbers.
    #[arg(long)]
    pub fixed_interpolation: bool,
    /// Distance arithmetic: `devkit` (bit-exact emulation, default) or `hypot`.
    #[arg(long, value_enum, default_value_t = DistanceMode::Devkit)]
    pub distance: DistanceMode,
    /// Missing samples count as empty and extra samples are ignored (with warnings), instead of errors.
    #[arg(long)]
    pub lenient: bool,
}

impl EvalOptions {
    pub fn config(&self) -> EvalConfig {
        EvalConfig {
            interpolation: if self.fixed_interpolation { Interpolation::Linear } else { Interpolation::Devkit },
            distance: self.distance,
            parallel: true,
        }
    }

    /// Evaluates, prints and writes what was asked for.
    pub fn report(&self, gt: &GroundTruth, preds: &Predictions, meta: serde_json::Value) -> Result<EvalResult> {
        let r = evaluate(gt, preds, meta, &self.config());
        if self.json {
            println!("{}", serde_json::to_string_pretty(&json_value(&r))?);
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

pub fn run(a: EvalArgs) -> Result<()> {
    let t0 = std::time::Instant::now();
    let root = a.dataroot.clone().unwrap_or_else(demo_dir);
    let input = super::args::InputArgs {
        dataroot: Some(root.clone()),
        version: a.version.clone(),
        split: a.split.clone(),
        ..Default::default()
    };
    let (version, split) = input.version_split(&root)?;
    // The two large files are independent: read them at the same time.
    let (gt, raw) = rayon::join(|| load_gt(&root, &version, &split), || parse_tracking_file(&a.results));
    let gt = gt?;
    let raw =
        raw.with_context(|| "reading the tracking results (produce them with `cbmot track --out FILE`)".to_string())?;
    let res = validate_tracking_results(&a.results, raw, &gt, &split, Coverage { lenient: a.opts.lenient })?;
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
