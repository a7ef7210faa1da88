//! `cbmot sweep`: the paper's ablation study in one command — a grid over the tracker's
//! hyperparameters, every point tracked and evaluated in memory, CSV/JSON/contour plots out,
//! and an optional line search around the best value.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::{Args, ValueEnum};

use super::args::{FusionArgs, InputArgs};
use crate::data::atomic::write_atomic;
use crate::detections::Class;
use crate::eval::nuscenes::{DistanceMode, EvalConfig, Interpolation, SUMMARY_METRICS};
use crate::plot::contour::{render_contours, Contour, Panel};
use crate::sweep::{best, line_search_values, Grid, Objective, Point, Stage, Study};
use crate::tracker::config::{Lifecycle, Matcher, Metric, Motion, Preset, TrackerConfig, UpdateFn};

#[derive(Args, Debug)]
pub struct SweepArgs {
    #[command(flatten)]
    pub input: InputArgs,
    #[command(flatten)]
    pub fusion: FusionArgs,
    /// Configuration the unswept hyperparameters come from.
    #[arg(long, value_enum, default_value_t = Preset::Cbmot)]
    pub preset: Preset,
    #[arg(long, value_enum)]
    pub matcher: Option<Matcher>,
    #[arg(long, value_enum)]
    pub lifecycle: Option<Lifecycle>,
    /// Score decays σ: a list `0,0.1,0.2` or a range `0:0.5:0.05` (start:stop:step, stop included).
    /// Default: the paper's 0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.4, 0.5.
    #[arg(long, value_name = "LIST")]
    pub score_decay: Option<String>,
    /// Max ages (numbers or `unlimited`, list or range). Default: the paper's 1, 2, 3, 4, 5, 15.
    #[arg(long, value_name = "LIST")]
    pub max_age: Option<String>,
    /// Update functions (list, or `all`). Default: all five.
    #[arg(long, value_name = "LIST")]
    pub update: Option<String>,
    /// Min hits (list or range). Default: the preset's.
    #[arg(long, value_name = "LIST")]
    pub min_hits: Option<String>,
    /// Detection thresholds (list or range). Default: the preset's.
    #[arg(long, value_name = "LIST")]
    pub det_th: Option<String>,
    /// Active thresholds (list or range). Default: the preset's.
    #[arg(long, value_name = "LIST")]
    pub active_th: Option<String>,
    /// Deletion thresholds (list or range). Default: the preset's.
    #[arg(long, value_name = "LIST")]
    pub dlt_th: Option<String>,
    /// Motion models (list, or `all`). Default: the preset's.
    #[arg(long, value_name = "LIST")]
    pub motion: Option<String>,
    /// Association metrics (list). Default: the preset's.
    #[arg(long, value_name = "LIST")]
    pub metric: Option<String>,
    /// The metric the best point maximises.
    #[arg(long, value_enum, default_value_t = Objective::Amota)]
    pub objective: Objective,
    /// After the grid, refine this hyperparameter around the best point (the paper's line search).
    #[arg(long, value_enum, value_name = "PARAM")]
    pub line_search: Option<LineParam>,
    /// Intervals of the line search between the best value's grid neighbours.
    #[arg(long, default_value_t = 10)]
    pub line_steps: usize,
    /// Output folder: sweep.csv, sweep.json, summary.md, amota.png, mota.png.
    #[arg(long, value_name = "DIR", default_value = "sweep-out")]
    pub out: PathBuf,
    /// Worker threads (default: one per core).
    #[arg(long, short)]
    pub jobs: Option<usize>,
    /// Use the corrected interpolation weights (not devkit numbers).
    #[arg(long)]
    pub fixed_interpolation: bool,
    #[arg(long, value_enum, default_value_t = DistanceMode::Devkit)]
    pub distance: DistanceMode,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
}

/// Hyperparameters a line search can refine (the continuous ones).
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum LineParam {
    ScoreDecay,
    DetTh,
    ActiveTh,
    DltTh,
}

/// Parses `a,b,c` or `start:stop:step` (stop included, up to round-off).
fn numbers<T: FromStr + Copy>(flag: &str, s: &str, from_f64: impl Fn(f64) -> Option<T>) -> Result<Vec<T>> {
    let bad = |what: &str| anyhow::anyhow!("--{flag} {s:?}: {what}");
    let v: Vec<T> = if s.contains(':') {
        let p: Vec<&str> = s.split(':').collect();
        let [a, b, st] = p[..] else { return Err(bad("a range is start:stop:step")) };
        let (a, b, st): (f64, f64, f64) = (
            a.trim().parse().map_err(|_| bad("bad start"))?,
            b.trim().parse().map_err(|_| bad("bad stop"))?,
            st.trim().parse().map_err(|_| bad("bad step"))?,
        );
        if st.is_nan() || st <= 0.0 || !a.is_finite() || !b.is_finite() || b < a {
            return Err(bad("needs start ≤ stop and a positive step"));
        }
        let n = ((b - a) / st + 1e-9).floor() as usize;
        if n > 10_000 {
            return Err(bad("more than 10000 values"));
        }
        (0..=n)
            .map(|i| {
                let x = ((a + st * i as f64) * 1e9).round() / 1e9;
                from_f64(x).ok_or_else(|| bad(&format!("{x} is not a valid value")))
            })
            .collect::<Result<_>>()?
    } else {
        s.split(',')
            .map(|t| t.trim().parse::<T>().map_err(|_| bad(&format!("{:?} is not a valid value", t.trim()))))
            .collect::<Result<_>>()?
    };
    if v.is_empty() {
        return Err(bad("no values"));
    }
    Ok(v)
}

fn floats(flag: &str, s: &str) -> Result<Vec<f64>> {
    numbers(flag, s, Some)
}

fn enums<T: ValueEnum + Clone>(flag: &str, s: &str) -> Result<Vec<T>> {
    if s.trim() == "all" {
        return Ok(T::value_variants().to_vec());
    }
    s.split(',')
        .map(|t| {
            T::from_str(t.trim(), true).map_err(|_| {
                let names: Vec<String> = T::value_variants()
                    .iter()
                    .filter_map(|v| v.to_possible_value())
                    .map(|p| p.get_name().into())
                    .collect();
                anyhow::anyhow!("--{flag}: unknown value {:?} (one of: {}, all)", t.trim(), names.join(", "))
            })
        })
        .collect()
}

fn max_ages(s: &str) -> Result<Vec<Option<u32>>> {
    if s.contains(':') {
        let v = numbers("max-age", s, |x| (x.fract() == 0.0 && (1.0..1e9).contains(&x)).then_some(x as u32))?;
        return Ok(v.into_iter().map(Some).collect());
    }
    s.split(',')
        .map(|t| match t.trim() {
            "unlimited" | "inf" | "none" => Ok(None),
            v => v.parse::<u32>().map(Some).map_err(|_| anyhow::anyhow!("--max-age: {v:?} is not a number of frames")),
        })
        .collect()
}

/// A value as its flag spells it.
pub fn flag_name<T: ValueEnum>(v: &T) -> String {
    v.to_possible_value().map(|p| p.get_name().to_string()).unwrap_or_default()
}

impl SweepArgs {
    fn base(&self) -> TrackerConfig {
        let mut c = TrackerConfig::preset(self.preset);
        if let Some(m) = self.matcher {
            c.matcher = m;
        }
        if let Some(l) = self.lifecycle {
            c.lifecycle = l;
        }
        c
    }

    fn grid(&self, base: &TrackerConfig) -> Result<Grid> {
        let mut g = Grid::paper(base);
        if let Some(s) = &self.score_decay {
            g.score_decay = floats("score-decay", s)?;
        }
        if let Some(s) = &self.max_age {
            g.max_age = max_ages(s)?;
        }
        if let Some(s) = &self.update {
            g.update = enums::<UpdateFn>("update", s)?;
        }
        if let Some(s) = &self.min_hits {
            g.min_hits = numbers("min-hits", s, |x| (x.fract() == 0.0 && (0.0..1e9).contains(&x)).then_some(x as u32))?;
        }
        if let Some(s) = &self.det_th {
            g.det_th = floats("det-th", s)?;
        }
        if let Some(s) = &self.active_th {
            g.active_th = floats("active-th", s)?;
        }
        if let Some(s) = &self.dlt_th {
            g.dlt_th = floats("dlt-th", s)?;
        }
        if let Some(s) = &self.motion {
            g.motion = enums::<Motion>("motion", s)?;
        }
        if let Some(s) = &self.metric {
            g.metric = enums::<Metric>("metric", s)?;
        }
        Ok(g)
    }
}

/// The `cbmot track` flags that give exactly this configuration.
pub fn tracker_flags(c: &TrackerConfig) -> String {
    let age = c.max_age.map_or("unlimited".to_string(), |a| a.to_string());
    format!(
        "--matcher {} --metric {} --motion {} --update {} --score-decay {} --max-age {age} --min-hits {} --det-th {} \
         --active-th {} --dlt-th {} --lifecycle {}",
        flag_name(&c.matcher),
        flag_name(&c.metric),
        flag_name(&c.motion),
        flag_name(&c.update),
        c.score_decay,
        c.min_hits,
        c.det_th,
        c.active_th,
        c.dlt_th,
        flag_name(&c.lifecycle)
    )
}

/// The fusion flags that give exactly this fusion configuration.
pub fn fusion_flags(f: &crate::fusion::FusionConfig) -> String {
    format!(
        " --fusion {} --decay-lidar {} --decay-camera {}{} --fusion-dlt-th {} --fusion-v-min {} --fusion-v-max {} \
         --fusion-v-weight {}{}",
        flag_name(&f.rule),
        f.decay_lidar,
        f.decay_camera,
        if f.star { " --star" } else { "" },
        f.dlt_th,
        f.v_min,
        f.v_max,
        f.v_weight,
        if f.reference_compat { " --reference-compat" } else { "" }
    )
}

/// Shell quoting for a path in a printed command.
fn q(p: &Path) -> String {
    let s = p.display().to_string();
    if s.chars().all(|c| c.is_ascii_alphanumeric() || "/._-+=".contains(c)) {
        s
    } else {
        format!("'{}'", s.replace('\'', "'\\''"))
    }
}

/// The input flags as given, for a reproducing command.
pub fn input_flags(i: &InputArgs) -> String {
    let mut s = String::new();
    if let Some(d) = &i.dataroot {
        let _ = write!(s, " --dataroot {}", q(d));
    }
    if let Some(v) = &i.version {
        let _ = write!(s, " --version {v}");
    }
    if let Some(v) = &i.split {
        let _ = write!(s, " --split {v}");
    }
    if let Some(f) = &i.frames {
        let _ = write!(s, " --frames {}", q(f));
    }
    if let Some(d) = &i.detections {
        let _ = write!(s, " --detections {}", q(d));
    }
    if i.score_transform != Default::default() {
        let _ = write!(s, " --score-transform {}", flag_name(&i.score_transform));
    }
    if i.skip_unknown_classes {
        s.push_str(" --skip-unknown-classes");
    }
    if i.missing_frames_empty {
        s.push_str(" --missing-frames-empty");
    }
    s
}

fn csv_num(v: f64) -> String {
    if v.is_nan() {
        String::new()
    } else {
        format!("{v}")
    }
}

const CSV_METRICS: [&str; 10] = ["amota", "amotp", "recall", "mota", "motp", "gt", "fp", "fn", "ids", "frag"];

fn csv(points: &[Point]) -> String {
    let mut s = String::from(
        "stage,update,score_decay,max_age,min_hits,det_th,active_th,dlt_th,motion,metric,matcher,lifecycle",
    );
    for m in CSV_METRICS {
        let _ = write!(s, ",{m}");
    }
    for c in Class::TRACKING {
        let _ = write!(s, ",amota_{}", c.name());
    }
    s.push_str(",seconds,reused\n");
    for p in points {
        let c = &p.config;
        let _ = write!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{}",
            if p.stage == Stage::Grid { "grid" } else { "line-search" },
            flag_name(&c.update),
            c.score_decay,
            c.max_age.map_or("unlimited".into(), |a| a.to_string()),
            c.min_hits,
            c.det_th,
            c.active_th,
            c.dlt_th,
            flag_name(&c.motion),
            flag_name(&c.metric),
            flag_name(&c.matcher),
            flag_name(&c.lifecycle)
        );
        for m in CSV_METRICS {
            let _ = write!(s, ",{}", csv_num(p.metric(m)));
        }
        for v in p.class_amota {
            let _ = write!(s, ",{}", csv_num(v));
        }
        let _ = writeln!(s, ",{:.3},{}", p.seconds, p.reused);
    }
    s
}

fn num_json(v: f64) -> serde_json::Value {
    if v.is_nan() {
        serde_json::Value::Null
    } else {
        serde_json::json!(v)
    }
}

fn point_json(p: &Point) -> serde_json::Value {
    let metrics: serde_json::Map<String, serde_json::Value> =
        SUMMARY_METRICS.iter().zip(p.overall).map(|(m, v)| (m.to_string(), num_json(v))).collect();
    let classes: serde_json::Map<String, serde_json::Value> =
        Class::TRACKING.iter().zip(p.class_amota).map(|(c, v)| (c.name().to_string(), num_json(v))).collect();
    serde_json::json!({
        "stage": p.stage, "config": p.config, "metrics": metrics, "class_amota": classes, "seconds": p.seconds,
        "reused": p.reused,
    })
}

/// Contour panels of `metric` over score decay × max age, one per update function, through the
/// best point (the other hyperparameters at its values).
fn contour(path: &Path, points: &[Point], grid: &Grid, best_i: usize, metric: &str, title: &str) -> Result<bool> {
    let mut xs = grid.score_decay.clone();
    xs.sort_by(f64::total_cmp);
    xs.dedup();
    let Some(mut ys): Option<Vec<f64>> = grid.max_age.iter().map(|a| a.map(f64::from)).collect() else {
        return Ok(false); // `unlimited` has no place on the axis
    };
    ys.sort_by(f64::total_cmp);
    ys.dedup();
    if xs.len() < 2 || ys.len() < 2 {
        return Ok(false);
    }
    let b = &points[best_i].config;
    let same_rest = |c: &TrackerConfig| {
        TrackerConfig { update: b.update, score_decay: b.score_decay, max_age: b.max_age, ..c.clone() } == *b
    };
    let mut panels = Vec::new();
    for &u in &grid.update {
        let mut z = vec![vec![f64::NAN; xs.len()]; ys.len()];
        let mut best: Option<(usize, usize, f64)> = None;
        for p in points.iter().filter(|p| p.stage == Stage::Grid && p.config.update == u && same_rest(&p.config)) {
            let ix = xs.iter().position(|&x| x == p.config.score_decay).expect("grid value");
            let iy = ys.iter().position(|&y| Some(y) == p.config.max_age.map(f64::from)).expect("grid value");
            let v = p.metric(metric);
            z[iy][ix] = v;
            if !v.is_nan() && best.is_none_or(|(_, _, bv)| v > bv) {
                best = Some((ix, iy, v));
            }
        }
        let title = match best {
            Some((ix, iy, v)) => format!("{}: best {v:.3} at σ {} / A {}", flag_name(&u), xs[ix], ys[iy]),
            None => flag_name(&u),
        };
        panels.push(Panel { title, z, best: best.map(|(ix, iy, _)| (ix, iy)) });
    }
    render_contours(
        path,
        &Contour { title, x_label: "score decay σ", y_label: "max age A", xs: &xs, ys: &ys, panels, bands: 12 },
    )
    .map_err(anyhow::Error::msg)?;
    Ok(true)
}

fn bar(len: u64, quiet: bool, what: &str) -> indicatif::ProgressBar {
    use std::io::IsTerminal;
    if quiet || !std::io::stderr().is_terminal() {
        return indicatif::ProgressBar::hidden();
    }
    let b = indicatif::ProgressBar::new(len);
    b.set_style(
        indicatif::ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} points ({elapsed}, eta {eta})")
            .expect("valid template")
            .progress_chars("=> "),
    );
    b.set_message(what.to_string());
    b
}

pub fn run(a: SweepArgs) -> Result<()> {
    let t0 = Instant::now();
    if let Some(j) = a.jobs {
        rayon::ThreadPoolBuilder::new().num_threads(j.max(1)).build_global().context("--jobs")?;
    }
    let base = a.base();
    let grid = a.grid(&base)?;
    let configs = grid.configs(&base).map_err(anyhow::Error::msg)?;
    if configs.is_empty() {
        bail!("the grid is empty");
    }
    if a.input.kitti.is_some() {
        bail!(
            "sweep evaluates with the nuScenes metrics and does not take --kitti yet; run KITTI points with \
             `cbmot track --kitti ... --eval` (scripts/kitti_table.py runs a set of them)"
        );
    }
    let Some(root) = a.input.dataroot() else { bail!("sweep needs ground truth: give --dataroot") };
    let spec = a.input.spec()?;
    let (version, split) = a.input.version_split(&root)?;
    let (input, gt) = rayon::join(|| spec.load(), || crate::data::nuscenes::load_gt(&root, &version, &split));
    let (input, gt) = (input?, gt?);
    for (name, n) in &input.skipped_classes {
        eprintln!("skipped {n} boxes of unknown class {name:?}");
    }
    let frames = input.frames;
    let eval = EvalConfig {
        interpolation: if a.fixed_interpolation { Interpolation::Linear } else { Interpolation::Devkit },
        distance: a.distance,
        parallel: false,
    };
    let t_load = t0.elapsed().as_secs_f64();
    let fcfg = a.fusion.config(None)?;
    let cams = a.fusion.cameras(&fcfg, &a.input, &frames)?;
    let mut study = Study::new(&frames, &gt, eval);
    if let Some(f) = &fcfg {
        study = study.with_fusion(f.clone(), &cams);
    }
    eprintln!(
        "sweep: {} points on {} frames, {} GT samples (inputs {t_load:.1} s)",
        configs.len(),
        frames.len(),
        gt.samples.len()
    );
    let pb = bar(configs.len() as u64, a.quiet, "grid");
    let t_grid = Instant::now();
    let mut points = study.run(&configs, Stage::Grid, &|| pb.inc(1))?;
    pb.finish_and_clear();
    let grid_s = t_grid.elapsed().as_secs_f64();
    let reused = points.iter().filter(|p| p.reused).count();
    eprintln!(
        "grid: {} points in {grid_s:.1} s ({:.2} s per point; {reused} wrote the same boxes as an earlier point, evaluation reused)",
        points.len(),
        grid_s / points.len() as f64
    );
    let grid_best = best(&points, a.objective).expect("non-empty");
    let mut line_s = 0.0;
    if let Some(param) = a.line_search {
        let b = points[grid_best].config.clone();
        let (values, current, lo, hi) = match param {
            LineParam::ScoreDecay => (&grid.score_decay, b.score_decay, 0.0, 1.0),
            LineParam::DetTh => (&grid.det_th, b.det_th, f64::NEG_INFINITY, f64::INFINITY),
            LineParam::ActiveTh => (&grid.active_th, b.active_th, f64::NEG_INFINITY, f64::INFINITY),
            LineParam::DltTh => (&grid.dlt_th, b.dlt_th, f64::NEG_INFINITY, f64::INFINITY),
        };
        let vals = line_search_values(values, current, a.line_steps, lo, hi);
        let line: Vec<TrackerConfig> = vals
            .iter()
            .map(|&v| {
                let mut c = b.clone();
                match param {
                    LineParam::ScoreDecay => c.score_decay = v,
                    LineParam::DetTh => c.det_th = v,
                    LineParam::ActiveTh => c.active_th = v,
                    LineParam::DltTh => c.dlt_th = v,
                }
                c
            })
            .collect();
        let t = Instant::now();
        let pb = bar(line.len() as u64, a.quiet, "line search");
        points.extend(study.run(&line, Stage::LineSearch, &|| pb.inc(1))?);
        pb.finish_and_clear();
        line_s = t.elapsed().as_secs_f64();
        eprintln!("line search over {}: {} points in {line_s:.1} s", flag_name(&param), line.len());
    }
    let best_i = best(&points, a.objective).expect("non-empty");
    let bp = &points[best_i];
    let command = format!(
        "cbmot track{} {}{}{} --eval",
        input_flags(&a.input),
        tracker_flags(&bp.config),
        fcfg.as_ref().map(fusion_flags).unwrap_or_default(),
        a.fusion.camera.as_ref().map(|p| format!(" --camera {}", q(p))).unwrap_or_default()
    );

    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let csv_path = a.out.join("sweep.csv");
    write_atomic(&csv_path, |w| w.write_all(csv(&points).as_bytes()))?;
    let mut plots = Vec::new();
    for (m, title) in [("amota", "AMOTA"), ("mota", "MOTA")] {
        let p = a.out.join(format!("{m}.png"));
        let t = format!("{title} over score decay × max age ({} grid points, shared scale)", configs.len());
        if contour(&p, &points, &grid, grid_best, m, &t)? {
            plots.push(p);
        }
    }
    let summary = summary_md(&a, &points, best_i, grid_best, &command, &plots);
    write_atomic(&a.out.join("summary.md"), |w| w.write_all(summary.as_bytes()))?;
    let doc = serde_json::json!({
        "grid": grid,
        "base": base,
        "fusion": fcfg,
        "objective": a.objective,
        "eval": {"interpolation": eval.interpolation, "distance": eval.distance},
        "frames": frames.len(),
        "gt_samples": gt.samples.len(),
        "points": points.iter().map(point_json).collect::<Vec<_>>(),
        "best": {"index": best_i, "grid_index": grid_best, "command": command},
        "seconds": {"inputs": t_load, "grid": grid_s, "line_search": line_s, "total": t0.elapsed().as_secs_f64()},
    });
    write_atomic(&a.out.join("sweep.json"), |w| serde_json::to_writer_pretty(w, &doc).map_err(std::io::Error::other))?;
    print!("{summary}");
    eprintln!(
        "wrote {}/{{sweep.csv, sweep.json, summary.md{}}} in {:.1} s",
        a.out.display(),
        plots.iter().map(|p| format!(", {}", p.file_name().unwrap_or_default().to_string_lossy())).collect::<String>(),
        t0.elapsed().as_secs_f64()
    );
    Ok(())
}

fn summary_md(
    a: &SweepArgs,
    points: &[Point],
    best_i: usize,
    grid_best: usize,
    command: &str,
    plots: &[PathBuf],
) -> String {
    let bp = &points[best_i];
    let c = &bp.config;
    let mut s = String::new();
    let _ = writeln!(s, "# Sweep: best {} {:.4}\n", a.objective.name(), bp.metric(a.objective.name()));
    let _ = writeln!(
        s,
        "{} points ({} grid{}), objective {}.\n",
        points.len(),
        points.iter().filter(|p| p.stage == Stage::Grid).count(),
        if best_i != grid_best { ", the best found by the line search" } else { "" },
        a.objective.name()
    );
    let _ = writeln!(
        s,
        "Best: update {}, score decay {}, max age {}, min hits {}, det-th {}, active-th {}, dlt-th {}, motion {}, metric {}.\n",
        flag_name(&c.update),
        c.score_decay,
        c.max_age.map_or("unlimited".into(), |a| a.to_string()),
        c.min_hits,
        c.det_th,
        c.active_th,
        c.dlt_th,
        flag_name(&c.motion),
        flag_name(&c.metric)
    );
    let _ = writeln!(s, "| AMOTA | AMOTP | MOTA | recall | FP | FN | IDS |\n|---|---|---|---|---|---|---|");
    let _ = writeln!(
        s,
        "| {:.4} | {:.4} | {:.4} | {:.4} | {} | {} | {} |\n",
        bp.metric("amota"),
        bp.metric("amotp"),
        bp.metric("mota"),
        bp.metric("recall"),
        bp.metric("fp"),
        bp.metric("fn"),
        bp.metric("ids")
    );
    // The best point of each update function: the paper's comparison of the functions.
    let mut by_update: Vec<(UpdateFn, usize)> = Vec::new();
    for (i, p) in points.iter().enumerate() {
        let key = |k: usize| {
            let v = points[k].metric(a.objective.name());
            if v.is_nan() {
                f64::NEG_INFINITY
            } else {
                v
            }
        };
        match by_update.iter_mut().find(|(u, _)| *u == p.config.update) {
            Some(e) => {
                if key(i) > key(e.1) {
                    e.1 = i;
                }
            }
            None => by_update.push((p.config.update, i)),
        }
    }
    if by_update.len() > 1 {
        let _ = writeln!(s, "| update | best AMOTA | MOTA | at score decay | max age |\n|---|---|---|---|---|");
        for (u, i) in &by_update {
            let p = &points[*i];
            let _ = writeln!(
                s,
                "| {} | {:.4} | {:.4} | {} | {} |",
                flag_name(u),
                p.metric("amota"),
                p.metric("mota"),
                p.config.score_decay,
                p.config.max_age.map_or("unlimited".into(), |a| a.to_string())
            );
        }
        s.push('\n');
    }
    let _ = writeln!(s, "Reproduce:\n\n```sh\n{command}\n```");
    if !plots.is_empty() {
        let names: Vec<String> =
            plots.iter().map(|p| p.file_name().unwrap_or_default().to_string_lossy().into_owned()).collect();
        let _ = writeln!(s, "\nPlots: {}", names.join(", "));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lists_and_ranges() {
        assert_eq!(floats("x", "0,0.1, 0.2").unwrap(), vec![0.0, 0.1, 0.2]);
        assert_eq!(floats("x", "0:0.5:0.1").unwrap(), vec![0.0, 0.1, 0.2, 0.3, 0.4, 0.5]);
        assert!(floats("x", "0:1").is_err());
        assert!(floats("x", "1:0:0.1").is_err());
        assert!(floats("x", "a,b").unwrap_err().to_string().contains("\"a\""));
        assert_eq!(max_ages("1,3,unlimited").unwrap(), vec![Some(1), Some(3), None]);
        assert_eq!(max_ages("1:5:2").unwrap(), vec![Some(1), Some(3), Some(5)]);
        assert_eq!(
            enums::<UpdateFn>("update", "max,multiplication").unwrap(),
            vec![UpdateFn::Max, UpdateFn::Multiplication]
        );
        assert_eq!(enums::<UpdateFn>("update", "all").unwrap().len(), 5);
        assert!(enums::<UpdateFn>("update", "mul").unwrap_err().to_string().contains("parallel-addition"));
    }

    #[test]
    fn tracker_flags_round_trip_through_the_parser() {
        use clap::Parser;
        let mut c = TrackerConfig::preset(Preset::CountBased);
        c.score_decay = 0.15;
        c.max_age = None;
        c.det_th = 0.3;
        let line = format!("cbmot track {}", tracker_flags(&c));
        let cli = crate::cli::Cli::try_parse_from(line.split_whitespace()).unwrap();
        let crate::cli::Command::Track(t) = cli.command else { panic!("track") };
        assert_eq!(t.tracker.config(Preset::Cbmot).unwrap(), c);
    }
}
