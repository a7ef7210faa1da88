//! `cbmot sweep`: the paper's ablation study in one command — a grid over the tracker's
//! hyperparameters, every point tracked and evaluated in memory, CSV/JSON/contour plots out,
//! and an optional line search around the best value.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::{Arg, ArgMatches, Args};

use super::args::{choice, FusionArgs, InputArgs};
use super::eval::{KittiClasses, MetricArgs};
use crate::data::atomic::OutputSet;
use crate::eval::nuscenes::EvalConfig;
use crate::plot::contour::{render_contours, Contour};
use crate::sweep::{best, line_search, report, Grid, Objective, Point, Stage, Study};
use crate::tracker::config::{Choice, Preset, TrackerConfig};
use crate::tracker::params::{self, param, Kind, Param, Value, PARAMS};

#[derive(Args, Debug)]
// Negative numbers are values, so that a value out of range gets its range in the message.
#[command(allow_negative_numbers = true)]
pub struct SweepArgs {
    #[command(flatten)]
    pub input: InputArgs,
    #[command(flatten)]
    pub fusion: FusionArgs,
    /// Configuration the unswept hyperparameters come from.
    #[arg(long, value_parser = choice::<Preset>(), default_value = "cbmot")]
    pub preset: Preset,
    #[command(flatten)]
    pub axes: AxisArgs,
    /// The metric the best point maximises: amota or mota (nuScenes, default amota), or HOTA's
    /// hota, assa or deta (means over the classes; then every point's evaluation computes HOTA
    /// and sweep.csv fills the deta, assa and hota columns); on KITTI
    /// samota, amota or mota at IoU 0.25, of one class (`samota:car`) or the mean of the
    /// evaluated classes (default `samota`); on Waymo LEVEL_2 `mota` of one type
    /// (`mota:vehicle`) or the leaderboard's mean (default).
    #[arg(long, value_name = "METRIC[:CLASS]")]
    pub objective: Option<String>,
    #[command(flatten)]
    pub kitti_classes: KittiClasses,
    /// After the grid, refine this hyperparameter around the best point (the paper's line search):
    /// score-decay, det-th, active-th or dlt-th.
    #[arg(long, value_name = "PARAM", value_parser = line_param)]
    pub line_search: Option<&'static Param>,
    /// Intervals of the line search between the best value's grid neighbours, 1..=10000.
    #[arg(long, default_value_t = 10, requires = "line_search", allow_hyphen_values = true, value_parser = super::args::whole32::<1, 10_000>)]
    pub line_steps: u32,
    /// Output folder: sweep.csv, sweep.json, summary.md, amota.png, mota.png.
    #[arg(long, value_name = "DIR", default_value = "sweep-out")]
    pub out: PathBuf,
    /// Worker threads, 1..=1024 (default: one per core).
    #[arg(long, short, allow_hyphen_values = true, value_parser = super::args::whole32::<1, 1024>)]
    pub jobs: Option<u32>,
    #[command(flatten)]
    pub metric: MetricArgs,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
}

/// `--line-search`: a real-valued hyperparameter.
fn line_param(s: &str) -> std::result::Result<&'static Param, String> {
    let names: Vec<&str> = PARAMS.iter().filter(|p| matches!(p.kind, Kind::Real { .. })).map(|p| p.name).collect();
    param(s)
        .filter(|p| matches!(p.kind, Kind::Real { .. }))
        .ok_or_else(|| format!("not a real-valued hyperparameter (one of: {})", names.join(", ")))
}

/// One list flag per tracker hyperparameter (the parameter table): the values of its axis.
#[derive(Debug, Clone, Default)]
pub struct AxisArgs {
    pub lists: Vec<(&'static Param, Vec<Value>)>,
}

fn axis_help(p: &Param) -> String {
    let forms = match p.kind {
        Kind::Choice(_) => "a list, or `all`",
        _ => "a list `a,b,c` or a range `start:stop:step` (stop included)",
    };
    let default = match p.name {
        "score-decay" => "the paper's 0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.4, 0.5",
        "max-age" => "the paper's 1, 2, 3, 4, 5, 15",
        "update" => "all five",
        _ => "the preset's",
    };
    format!("{}: {forms}. Default: {default}", p.help)
}

impl clap::Args for AxisArgs {
    fn augment_args(cmd: clap::Command) -> clap::Command {
        cmd.args(PARAMS.iter().map(|p| {
            Arg::new(p.name)
                .long(p.name)
                .help(axis_help(p))
                .value_name("LIST")
                // A list or a range may start with a negative number.
                .allow_hyphen_values(true)
                .value_parser(move |s: &str| p.parse_list(s).map(Axis))
        }))
    }

    fn augment_args_for_update(cmd: clap::Command) -> clap::Command {
        Self::augment_args(cmd)
    }
}

/// A parsed axis (a newtype so that clap stores it as one value).
#[derive(Clone, Debug)]
struct Axis(Vec<Value>);

impl clap::FromArgMatches for AxisArgs {
    fn from_arg_matches(m: &ArgMatches) -> std::result::Result<Self, clap::Error> {
        let mut a = AxisArgs::default();
        a.update_from_arg_matches(m)?;
        Ok(a)
    }

    fn update_from_arg_matches(&mut self, m: &ArgMatches) -> std::result::Result<(), clap::Error> {
        for p in &PARAMS {
            if let Some(Axis(v)) = m.get_one::<Axis>(p.name) {
                self.lists.retain(|(q, _)| q.name != p.name);
                self.lists.push((p, v.clone()));
            }
        }
        Ok(())
    }
}

impl SweepArgs {
    /// The paper's grid on the preset, with every axis given on the command line.
    fn grid(&self, base: &TrackerConfig) -> Grid {
        let mut g = Grid::paper(base);
        for (p, v) in &self.axes.lists {
            g.set(p.name, v.clone());
        }
        g
    }
}

/// The fusion flags that give exactly this fusion configuration.
pub fn fusion_flags(f: &crate::fusion::FusionConfig) -> String {
    format!(
        " --fusion {} --decay-lidar {} --decay-camera {}{} --fusion-dlt-th {} --fusion-v-min {} --fusion-v-max {} \
         --fusion-v-weight {}{}",
        f.rule.name(),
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

/// The input flags as given, for a reproducing command, and the score transform chosen for
/// the input when none was given (`read_as`): the best point's command may not choose the same.
pub fn input_flags(i: &InputArgs, read_as: Option<crate::data::results::ScoreTransform>) -> String {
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
    if let Some(t) = i.score_transform.or(read_as) {
        let _ = write!(s, " --score-transform {}", t.flag());
    }
    if let Some(m) = &i.score_map {
        let _ = write!(s, " --score-map {}", q(m));
    }
    if i.skip_unknown_classes {
        s.push_str(" --skip-unknown-classes");
    }
    if i.missing_frames_empty {
        s.push_str(" --missing-frames-empty");
    }
    s
}

/// Renders the contour figure of `metric` to `path`; false when the grid has no such slice.
fn contour(path: &Path, points: &[Point], grid: &Grid, best_i: usize, metric: &str, title: &str) -> Result<bool> {
    let Some(c) = report::contour_slice(points, grid, best_i, metric) else { return Ok(false) };
    let fig = Contour {
        title,
        x_label: "score decay σ",
        y_label: "max age A",
        xs: &c.xs,
        ys: &c.ys,
        panels: c.panels,
        bands: 12,
    };
    render_contours(path, &fig).map_err(anyhow::Error::msg)?;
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
    // Refused before the grid runs, not after it.
    if a.out.exists() && !a.out.is_dir() {
        bail!("--out {}: is a file, expected a folder (sweep.csv and the rest go into it)", a.out.display());
    }
    // A folder that cannot be made there (under /proc, a read-only one), also before the grid.
    crate::data::atomic::check_output_dir("--out", &a.out)?;
    if let Some(j) = a.jobs {
        rayon::ThreadPoolBuilder::new().num_threads(j as usize).build_global().context("--jobs")?;
    }
    let mut base = TrackerConfig::preset(a.preset);
    // The default `track` gives this input (KITTI: kf-3d), so that the best point's printed
    // command, which names only the values the point changes, reproduces it.
    let motion_axis = a.axes.lists.iter().any(|(p, _)| p.name == "motion");
    if a.input.kitti.is_some() && !motion_axis && crate::data::defaults::kitti_motion(&mut base) {
        super::say_once(crate::data::defaults::KITTI_MOTION_NOTE);
    }
    // Waymo: whether the detections have speeds decides the default motion model.
    let waymo_run = match a.input.waymo_frames {
        Some(_) => {
            let run = a.input.read_waymo()?;
            super::args::waymo_motion(&run, &mut base, motion_axis)?;
            Some(run)
        }
        None => None,
    };
    let grid = a.grid(&base);
    let configs = grid.configs(&base).map_err(anyhow::Error::msg)?;
    if configs.is_empty() {
        bail!("the grid is empty");
    }
    if let Some(run) = waymo_run {
        // The grid sets every axis, the metric too, which drops the thresholds: each point gets
        // the Waymo gates that `track --waymo-frames` gives it.
        let mut configs = configs;
        configs.iter_mut().for_each(crate::data::defaults::waymo_thresholds);
        a.metric.refuse_with_waymo()?;
        if a.kitti_classes.given() {
            bail!("--kitti-classes applies to the KITTI evaluation (with --kitti)");
        }
        outputs_clear(&a)?;
        return waymo(&a, &base, &configs, run, t0);
    }
    if a.input.kitti.is_some() {
        a.metric.refuse_with_kitti()?;
        return kitti(&a, &base, &configs, t0);
    }
    if a.kitti_classes.given() {
        bail!("--kitti-classes applies to the KITTI evaluation (with --kitti)");
    }
    let objective = match &a.objective {
        None => Objective::Amota,
        Some(s) => Objective::from_name(s).with_context(|| {
            format!("--objective {s:?}: amota, mota, hota, assa or deta (samota and CLASS are KITTI's)")
        })?,
    };
    let (frames, gt, read_as) = load_inputs(&a, scores_for(&base, &configs))?;
    outputs_clear(&a)?;
    let eval = EvalConfig { parallel: false, ..a.metric.config() };
    let t_load = t0.elapsed().as_secs_f64();
    let fcfg = a.fusion.config(None)?;
    let cams = a.fusion.cameras(&fcfg, &a.input, &frames)?;
    if a.metric.no_hota && objective.needs_hota() {
        bail!("--no-hota leaves out what --objective {} maximises", objective.name());
    }
    let mut study = Study::new(&frames, &gt, eval).with_hota(objective.needs_hota());
    if let Some(f) = &fcfg {
        study = study.with_fusion(f.clone(), &cams);
    }
    eprintln!(
        "sweep: {} points on {} frames, {} GT samples (inputs {t_load:.1} s)",
        configs.len(),
        frames.len(),
        gt.samples.len()
    );
    let (points, grid_best, times) = run_points(&a, objective, &study, &grid, &configs)?;
    let best_i = best(&points, objective).expect("non-empty");
    let command = format!(
        "cbmot track{} {}{}{} --eval{}",
        input_flags(&a.input, read_as),
        params::flags(&points[best_i].config),
        fcfg.as_ref().map(fusion_flags).unwrap_or_default(),
        a.fusion.camera.as_ref().map(|p| format!(" --camera {}", q(p))).unwrap_or_default(),
        a.metric.flags()
    );
    // The five files land together or not at all, and a folder made for them goes with them.
    let mut outputs = OutputSet::new();
    outputs.create_dir(&a.out)?;
    let (summary, plots) = write_reports(&mut outputs, &a, objective, &points, &grid, (best_i, grid_best), &command)?;
    let doc = serde_json::json!({
        "grid": grid,
        "base": base,
        "fusion": fcfg,
        "objective": objective,
        "eval": {"interpolation": eval.interpolation, "distance": eval.distance, "threshold_scores": eval.threshold_scores},
        "frames": frames.len(),
        "gt_samples": gt.samples.len(),
        "points": points.iter().map(report::point_json).collect::<Vec<_>>(),
        "best": {"index": best_i, "grid_index": grid_best, "command": command},
        "seconds": {"inputs": t_load, "grid": times.0, "line_search": times.1, "total": t0.elapsed().as_secs_f64()},
    });
    outputs
        .write(&a.out.join("sweep.json"), |w| serde_json::to_writer_pretty(w, &doc).map_err(std::io::Error::other))?;
    outputs.commit()?;
    super::out::out!("{summary}")?;
    eprintln!(
        "wrote {}/{{sweep.csv, sweep.json, summary.md{}}} in {:.1} s",
        a.out.display(),
        plots.iter().map(|p| format!(", {p}")).collect::<String>(),
        t0.elapsed().as_secs_f64()
    );
    Ok(())
}

/// The report files against the inputs, once read and before the grid (issue 28, class 1: an
/// input in the output folder was found after the whole grid had run).
fn outputs_clear(a: &SweepArgs) -> Result<()> {
    let files = ["sweep.csv", "sweep.json", "summary.md"].map(|f| ("--out".to_string(), a.out.join(f)));
    super::eval::outputs_clear(&files)
}

/// The configuration the input's scores are checked for: one input serves every point, read as
/// probabilities if any point needs them.
fn scores_for<'c>(base: &'c TrackerConfig, configs: &'c [TrackerConfig]) -> &'c TrackerConfig {
    configs.iter().find(|c| crate::data::defaults::needs_probabilities(c)).unwrap_or(base)
}

/// The frames, the ground truth and the score transform chosen for them, read once for every point.
#[allow(clippy::type_complexity)]
fn load_inputs(
    a: &SweepArgs,
    cfg: &TrackerConfig,
) -> Result<(
    Vec<crate::detections::Frame>,
    crate::data::nuscenes::GroundTruth,
    Option<crate::data::results::ScoreTransform>,
)> {
    let Some(root) = a.input.dataroot() else { bail!("sweep needs ground truth: give --dataroot") };
    let (version, split) = a.input.version_split(&root)?;
    let (input, gt) =
        rayon::join(|| a.input.load(Some(cfg)), || crate::data::nuscenes::load_gt(&root, &version, &split));
    let (input, gt) = (input?, gt?);
    for (name, n) in &input.skipped_classes {
        eprintln!("skipped {n} boxes of unknown class {name:?}");
    }
    Ok((input.frames, gt, input.scores_read_as))
}

/// The grid's points, then the line search's; returns them with the grid's best point and
/// the seconds of each stage.
fn run_points(
    a: &SweepArgs,
    objective: Objective,
    study: &Study,
    grid: &Grid,
    configs: &[TrackerConfig],
) -> Result<(Vec<Point>, usize, (f64, f64))> {
    let pb = bar(configs.len() as u64, a.quiet, "grid");
    let t_grid = Instant::now();
    let mut points = study.run(configs, Stage::Grid, &|| pb.inc(1))?;
    pb.finish_and_clear();
    let grid_s = t_grid.elapsed().as_secs_f64();
    let reused = points.iter().filter(|p| p.reused).count();
    eprintln!(
        "grid: {} points in {grid_s:.1} s ({:.2} s per point; {reused} wrote the same boxes as an earlier point, evaluation reused)",
        points.len(),
        grid_s / points.len() as f64
    );
    let grid_best = best(&points, objective).expect("non-empty");
    let mut line_s = 0.0;
    if let Some(param) = a.line_search {
        let line = line_search(grid, &points[grid_best].config, param, a.line_steps as usize);
        let t = Instant::now();
        let pb = bar(line.len() as u64, a.quiet, "line search");
        points.extend(study.run(&line, Stage::LineSearch, &|| pb.inc(1))?);
        pb.finish_and_clear();
        line_s = t.elapsed().as_secs_f64();
        eprintln!("line search over {}: {} points in {line_s:.1} s", param.name, line.len());
    }
    Ok((points, grid_best, (grid_s, line_s)))
}

/// sweep.csv, the contour plots and summary.md, into the set `outputs`; returns the summary and
/// the plots' names.
fn write_reports(
    outputs: &mut OutputSet,
    a: &SweepArgs,
    objective: Objective,
    points: &[Point],
    grid: &Grid,
    (best_i, grid_best): (usize, usize),
    command: &str,
) -> Result<(String, Vec<String>)> {
    outputs.write(&a.out.join("sweep.csv"), |w| w.write_all(report::csv(points).as_bytes()))?;
    let mut plots = Vec::new();
    let n_grid = points.iter().filter(|p| p.stage == Stage::Grid).count();
    for (m, title) in [("amota", "AMOTA"), ("mota", "MOTA")] {
        let name = format!("{m}.png");
        let t = format!("{title} over score decay × max age ({n_grid} grid points, shared scale)");
        if outputs.write_path(&a.out.join(&name), |tmp| contour(tmp, points, grid, grid_best, m, &t))? {
            plots.push(name);
        }
    }
    let summary = report::summary_md(objective, points, best_i, grid_best, command, &plots);
    outputs.write(&a.out.join("summary.md"), |w| w.write_all(summary.as_bytes()))?;
    Ok((summary, plots))
}

/// ` --kitti-classes a,b` when the flag was given, so that the printed command evaluates the same classes.
fn kitti_classes_flag(c: &KittiClasses) -> String {
    if !c.given() {
        return String::new();
    }
    let names: Vec<&str> = c.kitti_classes.iter().map(|k| k.name()).collect();
    format!(" --kitti-classes {}", names.join(","))
}

/// `sweep --kitti`: every point tracked and evaluated with the KITTI 3D MOT rules.
fn kitti(a: &SweepArgs, base: &TrackerConfig, configs: &[TrackerConfig], t0: Instant) -> Result<()> {
    use crate::sweep::kitti::{KittiObjective, KittiStudy};
    if a.fusion.fusion.is_some() {
        bail!("--fusion needs camera tracklets, which the KITTI input does not have");
    }
    let classes = a.kitti_classes.kitti_classes.clone();
    let objective =
        KittiObjective::parse(a.objective.as_deref().unwrap_or("samota"), &classes).map_err(anyhow::Error::msg)?;
    let input = a.input.load(Some(scores_for(base, configs)))?;
    let (frames, read_as) = (input.frames, input.scores_read_as);
    let root = crate::data::kitti::KittiRoot::new(a.input.kitti.clone().expect("KITTI input"), &a.input.kitti_detector);
    outputs_clear(a)?;
    let seqs = root.sequences(&a.input.kitti_split)?;
    let mut study = KittiStudy::new(&frames, &root, &seqs, classes.clone())?;
    study.hota = objective.needs_hota();
    eprintln!("sweep: {} points on {} frames of {} KITTI sequences", configs.len(), frames.len(), seqs.len());
    let pb = bar(configs.len() as u64, a.quiet, "grid");
    let t_grid = Instant::now();
    let points = study.run(configs, &|| pb.inc(1))?;
    pb.finish_and_clear();
    let grid_s = t_grid.elapsed().as_secs_f64();
    let values: Vec<f64> = points.iter().map(|p| objective.value(p, &classes)).collect();
    let best_i = best_of(&values);
    let changed = changed_flags(&points[best_i].config, base);
    let command = format!(
        "cbmot track --kitti {}{} --kitti-split {} --preset {}{} --eval{}",
        q(root.path()),
        input_flags(&a.input, read_as),
        a.input.kitti_split,
        a.preset.name(),
        changed.concat(),
        kitti_classes_flag(&a.kitti_classes)
    );
    let text = crate::sweep::kitti::csv(&points, &values, &classes);
    let obj = a.objective.clone().unwrap_or_else(|| "samota".into());
    write_and_say(a, &text, &format!("{obj} {:.4} (IoU 0.25)", values[best_i]), &command, grid_s, t0)
}

/// The best point's index: the highest value, the first of ties.
fn best_of(values: &[f64]) -> usize {
    (0..values.len()).max_by(|&i, &j| values[i].total_cmp(&values[j]).then(j.cmp(&i))).expect("non-empty")
}

/// The flags of the values a point changes from `base` (a flag sets a value for every class).
fn changed_flags(point: &TrackerConfig, base: &TrackerConfig) -> Vec<String> {
    PARAMS
        .iter()
        .filter(|p| (p.get)(point) != (p.get)(base))
        .map(|p| format!(" --{} {}", p.name, p.show((p.get)(point))))
        .collect()
}

/// Writes `sweep.csv`, prints the best point and its command, and the grid's timing.
fn write_and_say(a: &SweepArgs, csv: &str, best: &str, command: &str, grid_s: f64, t0: Instant) -> Result<()> {
    let n = csv.lines().count().saturating_sub(1);
    let mut set = OutputSet::new();
    set.create_dir(&a.out)?;
    set.write(&a.out.join("sweep.csv"), |w| w.write_all(csv.as_bytes()))?;
    set.commit()?;
    super::out::outln!("best of {n} points: {best}\n{command}")?;
    eprintln!(
        "grid: {n} points in {grid_s:.1} s ({:.2} s per point); wrote {}/sweep.csv in {:.1} s",
        grid_s / n.max(1) as f64,
        a.out.display(),
        t0.elapsed().as_secs_f64()
    );
    Ok(())
}

/// `sweep --waymo-frames`: every point tracked and evaluated with the official Waymo metric.
fn waymo(
    a: &SweepArgs,
    base: &TrackerConfig,
    configs: &[TrackerConfig],
    mut run: crate::data::waymo::input::WaymoRun,
    t0: Instant,
) -> Result<()> {
    use crate::sweep::waymo::{WaymoObjective, WaymoStudy};
    if a.fusion.fusion.is_some() {
        bail!("--fusion needs camera tracklets, which the Waymo input does not have");
    }
    let objective = WaymoObjective::parse(a.objective.as_deref().unwrap_or("mota")).map_err(anyhow::Error::msg)?;
    a.input.check_waymo_scores(&mut run, scores_for(base, configs));
    let gt = super::eval::waymo_gt_of(a.input.waymo_gt.as_deref(), &mut run)?;
    let contexts = run.frames.iter().filter(|f| f.first).count();
    eprintln!("sweep: {} points on {} frames of {contexts} Waymo contexts", configs.len(), run.frames.len());
    let study = WaymoStudy { run: &run, gt: &gt, hota: objective.needs_hota() };
    let pb = bar(configs.len() as u64, a.quiet, "grid");
    let t_grid = Instant::now();
    let points = study.run(configs, &|| pb.inc(1));
    pb.finish_and_clear();
    let grid_s = t_grid.elapsed().as_secs_f64();
    let values: Vec<f64> = points.iter().map(|p| objective.value(p)).collect();
    let best_i = best_of(&values);
    let changed = changed_flags(&points[best_i].config, base);
    let mut input = format!(
        " --waymo-frames {} --detections {}",
        q(a.input.waymo_frames.as_deref().expect("Waymo input")),
        q(a.input.detections.as_deref().expect("Waymo detections"))
    );
    if a.input.waymo_signs {
        input.push_str(" --waymo-signs");
    }
    if let Some(t) = a.input.score_transform {
        input.push_str(&format!(" --score-transform {}", t.flag()));
    }
    if let Some(g) = &a.input.waymo_gt {
        input.push_str(&format!(" --waymo-gt {}", q(g)));
    }
    let command = format!("cbmot track{input} --preset {}{} --eval", a.preset.name(), changed.concat());
    let text = crate::sweep::waymo::csv(&points, &values);
    let obj = a.objective.clone().unwrap_or_else(|| "mota".into());
    write_and_say(a, &text, &format!("{obj} {:.4} (LEVEL_2)", values[best_i]), &command, grid_s, t0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tracker_flags_round_trip_through_the_parser() {
        use clap::Parser;
        let mut c = TrackerConfig::preset(Preset::CountBased);
        c.score_decay = 0.15;
        c.max_age = None;
        c.det_th = -0.3;
        c.matcher = crate::tracker::config::Matcher::Hungarian;
        let line = format!("cbmot track {}", params::flags(&c));
        let cli = crate::cli::Cli::try_parse_from(line.split_whitespace()).unwrap();
        let crate::cli::Command::Track(t) = cli.command else { panic!("track") };
        assert_eq!(t.tracker.config(Preset::Cbmot).unwrap(), c);
    }

    #[test]
    fn every_parameter_is_a_sweep_axis() {
        use clap::Parser;
        let cli = crate::cli::Cli::try_parse_from(
            "cbmot sweep --matcher greedy,hungarian --det-th -0.5:0.5:0.5 --lifecycle all".split_whitespace(),
        )
        .unwrap();
        let crate::cli::Command::Sweep(s) = cli.command else { panic!("sweep") };
        let g = s.grid(&TrackerConfig::preset(Preset::Cbmot));
        assert_eq!(g.len(), 270 * 2 * 3 * 3);
        assert_eq!(g.values("det-th"), &[Value::Real(-0.5), Value::Real(0.0), Value::Real(0.5)]);
    }
}
