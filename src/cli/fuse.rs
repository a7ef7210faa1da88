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
use crate::detections::DetRef;
use crate::eval::nuscenes::EvalResult;
use crate::fusion::{CameraBox, FusionConfig, FusionRule};
use crate::sweep::Study;
use crate::tracker::Choice;
use crate::tracker::{OutputBox, Preset};

#[derive(Args, Debug)]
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

/// A row of the ablation: its name and how its boxes are made.
enum Row {
    Lidar,
    Camera,
    Fusion(FusionConfig),
}

/// The camera tracklets as tracking results on their own (IDs as given).
fn camera_only(cams: &[Vec<CameraBox>]) -> Vec<Vec<OutputBox>> {
    cams.iter()
        .map(|c| {
            c.iter()
                .filter(|b| b.out_class.is_tracking())
                .map(|b| OutputBox {
                    id: b.id as u32,
                    class: b.out_class,
                    score: b.score,
                    geom: b.geom,
                    src: DetRef { frame: u32::MAX, index: u32::MAX },
                })
                .collect()
        })
        .collect()
}

fn ablation(a: &FuseArgs) -> Result<()> {
    let t0 = Instant::now();
    let t = &a.track;
    let cfg = t.tracker.config(Preset::Cbmot)?;
    // The rows' fusion settings start from the flags (velocity gate, θ_f, profile).
    let base = t.fusion.config(Some(FusionRule::Confidence))?.expect("a default rule");
    let Some(root) = t.input.dataroot() else { bail!("--ablation needs ground truth: give --dataroot") };
    let (version, split) = t.input.version_split(&root)?;
    let (input, gt) = rayon::join(|| t.input.load(), || crate::data::nuscenes::load_gt(&root, &version, &split));
    let (frames, gt) = (input?.frames, gt?);
    let cams = t.fusion.load(&t.input, &frames)?;
    let study = Study::new(&frames, &gt, t.eval_opts.config());
    let (s1, s2) = (base.decay_lidar, base.decay_camera);
    let f = |rule, decay_lidar, decay_camera, star| {
        Row::Fusion(FusionConfig { rule, decay_lidar, decay_camera, star, ..base.clone() })
    };
    let rows: Vec<(String, Row)> = vec![
        ("no fusion: LIDAR only".into(), Row::Lidar),
        ("no fusion: camera only".into(), Row::Camera),
        ("affirmative".into(), f(FusionRule::Affirmative, 0.0, 0.0, false)),
        ("consensus = unanimous (two modalities)".into(), f(FusionRule::Consensus, 0.0, 0.0, false)),
        (format!("confidence, decay LIDAR (σ₁ {s1})"), f(FusionRule::Confidence, s1, 0.0, false)),
        (format!("confidence, decay camera (σ₂ {s2})"), f(FusionRule::Confidence, 0.0, s2, false)),
        (format!("confidence, decay both (σ₁ {s1}, σ₂ {s2})"), f(FusionRule::Confidence, s1, s2, false)),
        (format!("confidence, decay unmatched only ★ (σ₁ {s1}, σ₂ {s2})"), f(FusionRule::Confidence, s1, s2, true)),
    ];
    let results: Vec<(f64, EvalResult)> = rows
        .par_iter()
        .map(|(_, row)| {
            let t = Instant::now();
            let outputs = match row {
                Row::Lidar => crate::tracker::run(&cfg, &frames, None),
                Row::Camera => camera_only(&cams),
                Row::Fusion(fc) => crate::fusion::run(&cfg, Some((fc, &cams)), &frames),
            };
            let r = study.score(&outputs)?;
            Ok((t.elapsed().as_secs_f64(), r))
        })
        .collect::<Result<Vec<_>, crate::data::Error>>()?;
    let mut md = String::new();
    let _ =
        writeln!(md, "| method | AMOTA | AMOTP | MOTA | recall | FP | FN | IDS |\n|---|---|---|---|---|---|---|---|");
    let m = |r: &EvalResult, name: &str| r.overall.get(name).expect("a summary metric");
    for ((name, _), (_, r)) in rows.iter().zip(&results) {
        let _ = writeln!(
            md,
            "| {name} | {:.4} | {:.4} | {:.4} | {:.4} | {} | {} | {} |",
            m(r, "amota"),
            m(r, "amotp"),
            m(r, "mota"),
            m(r, "recall"),
            m(r, "fp"),
            m(r, "fn"),
            m(r, "ids")
        );
    }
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
    print!("{md}");
    if let Some(p) = &a.ablation_out {
        write_atomic(p, |w| w.write_all(md.as_bytes())).with_context(|| format!("writing {}", p.display()))?;
        eprintln!("wrote {}", p.display());
    }
    Ok(())
}
