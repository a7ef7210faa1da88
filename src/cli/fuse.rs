//! `cbmot fuse`: tracking with the late-fusion ensemble (`track` with `--fusion confidence` by
//! default), and `--ablation`: the paper's Table III (fusion variants against voting baselines).

use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::Args;
use rayon::prelude::*;

use super::track::TrackArgs;
use crate::data::atomic::write_atomic;
use crate::eval::nuscenes::EvalResult;
use crate::fusion::ablation::{markdown, run_row, table_iii_rows};
use crate::fusion::FusionRule;
use crate::sweep::Study;
use crate::tracker::Choice;
use crate::tracker::Preset;

#[derive(Args, Debug)]
// Negative numbers are values, so that a value out of range gets its range in the message.
#[command(allow_negative_numbers = true)]
pub struct FuseArgs {
    #[command(flatten)]
    pub track: TrackArgs,
    /// Instead of tracking: evaluate LIDAR-only, camera-only, the voting baselines and the
    /// confidence-based variants (the paper's Table III) and print the table.
    #[arg(long)]
    pub ablation: bool,
    /// With --ablation: also write the table (Markdown) to FILE.
    #[arg(long, value_name = "FILE", requires = "ablation")]
    pub ablation_out: Option<PathBuf>,
}

pub fn run(a: FuseArgs) -> Result<()> {
    if a.ablation {
        return ablation(&a);
    }
    super::track::run_with(a.track, Some(FusionRule::Confidence))
}

fn ablation(a: &FuseArgs) -> Result<()> {
    let t0 = Instant::now();
    let t = &a.track;
    let cfg = t.tracker.config_for(Preset::Cbmot, &t.input)?;
    super::eval::refuse_with_ablation(t.eval, &t.eval_opts, &t.kitti_eval)?;
    // The rows' fusion settings start from the flags (velocity gate, θ_f, profile).
    let base = t.fusion.config(Some(FusionRule::Confidence))?.expect("a default rule");
    let Some(root) = t.input.dataroot() else { bail!("--ablation needs ground truth: give --dataroot") };
    let (version, split) = t.input.version_split(&root)?;
    let (input, gt) =
        rayon::join(|| t.input.load(Some(&cfg)), || crate::data::nuscenes::load_gt(&root, &version, &split));
    let (frames, gt) = (input?.frames, gt?);
    let cams = t.fusion.load(&t.input, &frames)?;
    // Before the rows are run (issue 28, class 1: an input there was found after the table).
    let out: Vec<(String, std::path::PathBuf)> =
        a.ablation_out.iter().map(|p| ("--ablation-out".into(), p.clone())).collect();
    super::eval::outputs_clear(&out)?;
    let study = Study::new(&frames, &gt, t.eval_opts.config());
    let rows = table_iii_rows(&base);
    let results: Vec<EvalResult> = rows
        .par_iter()
        .map(|(_, row)| study.score(&run_row(row, &cfg, &frames, &cams)))
        .collect::<Result<Vec<_>, crate::data::Error>>()?;
    let mut md = markdown(&rows, &results);
    let _ = writeln!(
        md,
        "\nTracker: {} (update {}, score decay {}, max age {}); fusion gate v_min {} / v_max {} / w {}, θ_f {}, {} profile. {} frames, {:.1} s.",
        t.tracker.preset.unwrap_or(Preset::Cbmot).name(),
        cfg.update.name(),
        cfg.score_decay,
        cfg.max_age.map_or("unlimited".into(), |a| a.to_string()),
        base.v_min,
        base.v_max,
        base.v_weight,
        base.dlt_th,
        if base.reference_compat { "reference" } else { "paper" },
        frames.len(),
        t0.elapsed().as_secs_f64()
    );
    super::out::out!("{md}")?;
    if let Some(p) = &a.ablation_out {
        write_atomic(p, |w| w.write_all(md.as_bytes())).with_context(|| format!("writing {}", p.display()))?;
        eprintln!("wrote {}", p.display());
    }
    Ok(())
}
