//! `cbmot track`: detections in, nuScenes tracking results out.

use std::collections::HashSet;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::Result;
use clap::Args;

use super::args::{FusionArgs, InputArgs, TrackerArgs};
use crate::data::output::TrackingWriter;
use crate::data::results::Meta;
use crate::fusion::{FusionRule, Pipeline};
use crate::tracker::{OutputBox, Preset};

#[derive(Args, Debug)]
// Negative numbers are values, so that a value out of range gets its range in the message.
#[command(allow_negative_numbers = true)]
pub struct TrackArgs {
    #[command(flatten)]
    pub input: InputArgs,
    #[command(flatten)]
    pub tracker: TrackerArgs,
    #[command(flatten)]
    pub fusion: FusionArgs,
    /// Output tracking results (nuScenes submission format). Default: tracks.json. (With
    /// --kitti the results are a folder of <seq>.txt files: --kitti-out. With --waymo-frames a
    /// Waymo `Objects` file, default tracks.bin.)
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Write every frame's trace (each tracklet's decision: matched detection and cost, scores
    /// before and after, birth, death and why) as JSON lines, one per frame: what the Python
    /// package's `Tracker.frame_trace()` returns after each step.
    #[arg(long, value_name = "FILE")]
    pub trace: Option<PathBuf>,
    /// Print the effective tracker configuration as JSON and exit.
    #[arg(long)]
    pub print_config: bool,
    /// Evaluate right after tracking (needs ground truth: a dataroot with annotations, or --kitti
    /// labels), without re-reading the tracks.
    #[arg(long)]
    pub eval: bool,
    #[command(flatten)]
    pub eval_opts: super::eval::EvalOptions,
    #[command(flatten)]
    pub kitti_eval: super::eval::KittiEvalArgs,
    /// With --kitti: the folder for the per-sequence KITTI result files (<seq>.txt).
    #[arg(long, value_name = "DIR", default_value = "kitti-out")]
    pub kitti_out: PathBuf,
    /// Load and validate the input, then stop (checks a file; the baseline of the benchmark).
    #[arg(long)]
    pub parse_only: bool,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
}

pub fn run(a: TrackArgs) -> Result<()> {
    run_with(a, None)
}

/// `track`, with fusion on by default when `default_rule` is given (`cbmot fuse`).
pub fn run_with(a: TrackArgs, default_rule: Option<FusionRule>) -> Result<()> {
    let cfg = a.tracker.config_for(Preset::Cbmot, &a.input)?;
    let fcfg = a.fusion.config(default_rule)?;
    let run = if a.eval { super::eval::EvalRun::AfterTracking } else { super::eval::EvalRun::None };
    super::eval::refuse_ignored(run, super::eval::Dataset::of(&a.input), &a.eval_opts, &a.kitti_eval)?;
    if a.print_config {
        // The tracker configuration; with fusion on, both under "tracker" and "fusion".
        let v = match &fcfg {
            None => serde_json::to_value(&cfg)?,
            Some(f) => serde_json::json!({"tracker": cfg, "fusion": f}),
        };
        super::out::outln!("{}", serde_json::to_string_pretty(&v)?)?;
        return Ok(());
    }
    let t0 = Instant::now();
    if a.trace.is_some() && (a.input.waymo_frames.is_some() || fcfg.is_some()) {
        anyhow::bail!("--trace: the trace is written for the LIDAR tracker on nuScenes or KITTI input (not with --waymo-frames or --fusion)");
    }
    let outputs = distinct_outputs(&a)?;
    if a.input.kitti.is_some() {
        return kitti(&a, &cfg, fcfg.is_some(), &outputs, t0);
    }
    if a.input.waymo_frames.is_some() {
        return waymo(&a, cfg, fcfg.is_some(), &outputs, t0);
    }
    // Ground truth before the work, read beside the detections (as `eval` reads its two
    // inputs): a missing or broken one is found before the tracks are written (issue 28,
    // class 4: the tracks were written, then --eval said it had none).
    let gt_root = match (a.eval, a.input.dataroot()) {
        (false, _) => None,
        (true, Some(root)) => Some(root),
        (true, None) => anyhow::bail!("--eval needs ground truth: give --dataroot (a frames file has none)"),
    };
    let read_gt = || -> Result<Option<crate::data::nuscenes::GroundTruth>> {
        let Some(root) = &gt_root else { return Ok(None) };
        let (version, split) = a.input.version_split(root)?;
        Ok(Some(crate::data::nuscenes::load_gt(root, &version, &split)?))
    };
    let (gt, input) = rayon::join(read_gt, || a.input.load(Some(&cfg)));
    let gt = gt?;
    let input = input?;
    for (name, n) in &input.skipped_classes {
        eprintln!("skipped {n} boxes of unknown class {name:?}");
    }
    let frames = input.frames;
    if a.parse_only {
        let n_det: usize = frames.iter().map(|f| f.detections.len()).sum();
        eprintln!("{} frames, {} detections: valid, {:.2} s", frames.len(), n_det, t0.elapsed().as_secs_f64());
        return Ok(());
    }
    let cams = a.fusion.cameras(&fcfg, &a.input, &frames)?;
    super::eval::outputs_clear(&outputs)?;
    let t_loaded = t0.elapsed().as_secs_f64();
    let bar = super::progress(frames.len() as u64, a.quiet, "tracking");
    let mut pipeline = Pipeline::new(&cfg, fcfg.as_ref().map(|f| (f, cams.as_slice())), &frames);
    let float_ids = fcfg.as_ref().is_some_and(|f| f.reference_compat);
    let out = a.out.clone().unwrap_or_else(|| PathBuf::from("tracks.json"));
    let writer = TrackingWriter::create(&out, Meta::lidar(fcfg.is_some()))?.float_ids(float_ids);
    let mut traces = a.trace.as_ref().map(|_| Vec::new());
    let (t, tracks) = track_to_file(&mut pipeline, &frames, writer, a.eval, traces.as_mut(), &bar)?;
    // The tracks, the trace and the evaluation's files land together, or none of them.
    let mut set = crate::data::atomic::OutputSet::new();
    set.add(tracks)?;
    if let (Some(p), Some(lines)) = (&a.trace, &traces) {
        set.write(p, |w| w.write_all(lines))?;
    }
    bar.finish_and_clear();
    if std::env::var_os("CBMOT_TIMING").is_some() {
        let end = t0.elapsed().as_secs_f64();
        let t_tracked = t.seconds + t_loaded;
        eprintln!(
            "timing: load {t_loaded:.2} s, track {:.2} s, write (after tracking) {:.2} s",
            t_tracked - t_loaded,
            end - t_tracked
        );
    }
    let n_det: usize = frames.iter().map(|f| f.detections.len()).sum();
    eprintln!(
        "{} frames, {} detections, {} tracklets born, {} IDs written, {} boxes, {:.2} s",
        frames.len(),
        n_det,
        pipeline.tracker().births(),
        t.written_ids,
        t.boxes,
        t0.elapsed().as_secs_f64(),
    );
    set.say(format!("wrote the tracks → {}", out.display()));
    if let Some(gt) = gt {
        let preds = crate::eval::input::from_tracker(&gt, &frames, &t.kept)?;
        let meta = serde_json::to_value(Meta::lidar(fcfg.is_some()))?;
        a.eval_opts.report(&gt, &preds, meta, &mut set)?;
    }
    set.commit()?;
    Ok(())
}

/// Every file `track` writes, with its flag; two on one path are refused before any work
/// (issue 28: `--out x --eval --events x` replaced the tracks with the events, and
/// `--kitti-out o --trace o/0001.txt` the trace with a sequence's results).
fn distinct_outputs(a: &TrackArgs) -> Result<Vec<(String, PathBuf)>> {
    let default_out = if a.input.waymo_frames.is_some() { "tracks.bin" } else { "tracks.json" };
    let out = a.out.clone().unwrap_or_else(|| PathBuf::from(default_out));
    let mut files: Vec<(String, PathBuf)> = Vec::new();
    if let (Some(o), Some(_)) = (&a.out, &a.input.kitti) {
        // Not silently ignored: the KITTI results are a folder.
        anyhow::bail!(
            "--out {}: KITTI results are one <seq>.txt per sequence in a folder: name it with --kitti-out DIR",
            o.display()
        );
    }
    let spec = match &a.input.kitti {
        Some(_) => {
            crate::data::atomic::check_output_dir("--kitti-out", &a.kitti_out)?;
            Some(a.input.spec()?)
        }
        None => None,
    };
    match spec.as_ref().and_then(|s| s.frames.kitti()) {
        Some((root, split)) => {
            let seqs = root.sequences(split)?;
            let dir = &a.kitti_out;
            files.extend(seqs.iter().map(|s| ("--kitti-out".to_string(), crate::data::kitti::result_file(dir, s))));
        }
        None => files.push(("--out".into(), out)),
    }
    if a.eval {
        files.extend(a.eval_opts.output_files(super::eval::Dataset::of(&a.input)));
    }
    files.extend(a.trace.iter().map(|p| ("--trace".to_string(), p.clone())));
    super::eval::distinct_files(&files)?;
    // Now for what is known before reading (a KITTI root's files, a folder at an output's
    // path), and again once the inputs are read.
    super::eval::outputs_clear(&files)?;
    Ok(files)
}

/// What tracking into a file produced.
struct Tracked {
    /// Distinct written IDs, counted per scene (IDs restart in every scene).
    written_ids: usize,
    boxes: usize,
    /// Every frame's written boxes when asked to keep them (for `--eval`).
    kept: Vec<Vec<OutputBox>>,
    /// Seconds until the last frame was tracked.
    seconds: f64,
}

/// Runs the pipeline over `frames` and writes each frame's boxes. Writing overlaps tracking:
/// the tracker sends each frame's boxes to a writer thread. Returns the tracks' file complete,
/// not yet in place.
fn track_to_file(
    pipeline: &mut Pipeline,
    frames: &[crate::detections::Frame],
    mut writer: TrackingWriter,
    keep: bool,
    mut traces: Option<&mut Vec<u8>>,
    bar: &indicatif::ProgressBar,
) -> Result<(Tracked, crate::data::atomic::AtomicFile)> {
    let mut trace = crate::tracker::trace::FrameTrace::default();
    let t0 = Instant::now();
    let (mut written_ids, mut scene_ids, mut boxes) = (0usize, HashSet::new(), 0usize);
    let (tx, rx) = std::sync::mpsc::sync_channel::<(usize, Vec<OutputBox>)>(1024);
    let mut kept: Vec<Vec<OutputBox>> = Vec::new();
    let (written, seconds) = std::thread::scope(|s| {
        let w = s.spawn(move || -> crate::data::Result<crate::data::atomic::AtomicFile> {
            for (i, out) in rx {
                writer.frame(&frames[i].token, &out)?;
            }
            writer.into_file()
        });
        for (i, f) in frames.iter().enumerate() {
            if f.first {
                written_ids += scene_ids.len();
                scene_ids.clear();
            }
            let out = match traces.as_deref_mut() {
                Some(lines) => {
                    let out = pipeline.step(i, Some(&mut trace), None).into_written();
                    trace_line(lines, &trace);
                    out
                }
                None => pipeline.step(i, None, None).into_written(),
            };
            scene_ids.extend(out.iter().map(|b| b.id));
            boxes += out.len();
            if keep {
                kept.push(out.clone());
            }
            if tx.send((i, out)).is_err() {
                break; // the writer failed; its error is reported below
            }
            if i % 64 == 0 {
                bar.set_position(i as u64);
            }
        }
        drop(tx);
        let seconds = t0.elapsed().as_secs_f64();
        (w.join().expect("writer thread"), seconds)
    });
    let file = written?;
    written_ids += scene_ids.len();
    Ok((Tracked { written_ids, boxes, kept, seconds }, file))
}

/// One frame's trace as a JSON line.
fn trace_line(lines: &mut Vec<u8>, trace: &crate::tracker::trace::FrameTrace) {
    serde_json::to_writer(&mut *lines, trace).expect("a trace serializes");
    lines.push(b'\n');
}

/// `track --kitti`: KITTI sequences in, KITTI tracking result files out.
fn kitti(
    a: &TrackArgs,
    cfg: &crate::tracker::config::TrackerConfig,
    fusion: bool,
    files: &[(String, PathBuf)],
    t0: Instant,
) -> Result<()> {
    if fusion {
        anyhow::bail!("--fusion needs camera tracklets, which the KITTI input does not have");
    }
    let spec = a.input.spec()?;
    if a.eval {
        // The labels before the work (issue 28, class 4: a missing one was found after the
        // results were written); the evaluation reads them again, a few ms.
        let Some((root, split)) = spec.frames.kitti() else { anyhow::bail!("--eval with KITTI needs a --kitti root") };
        for seq in root.sequences(split)? {
            crate::data::kitti::read_labels(&root.label_file(&seq))?;
        }
    }
    let frames = a.input.load(Some(cfg))?.frames;
    if a.parse_only {
        let n: usize = frames.iter().map(|f| f.detections.len()).sum();
        eprintln!("{} frames, {n} detections: valid, {:.2} s", frames.len(), t0.elapsed().as_secs_f64());
        return Ok(());
    }
    super::eval::outputs_clear(files)?;
    let mut lines = Vec::new();
    let mut on_trace = |t: &crate::tracker::trace::FrameTrace, _: &[OutputBox]| trace_line(&mut lines, t);
    let sink: Option<&mut crate::tracker::TraceSink> = if a.trace.is_some() { Some(&mut on_trace) } else { None };
    let outputs = crate::tracker::run(cfg, &frames, sink);
    // The results, the trace and the evaluation's files land together, or none of them.
    let mut set = crate::data::atomic::OutputSet::new();
    if let Some(p) = &a.trace {
        set.write(p, |w| w.write_all(&lines))?;
    }
    // Rendered once: written, and with --eval evaluated as written (same rounding).
    let texts = crate::data::kitti::render_results(&frames, &outputs);
    let written = crate::data::kitti::add_results(&mut set, &a.kitti_out, &texts)?;
    let n_det: usize = frames.iter().map(|f| f.detections.len()).sum();
    let n_box: usize = outputs.iter().map(|o| o.len()).sum();
    eprintln!(
        "{} frames of {} sequences, {n_det} detections, {n_box} boxes, {:.2} s",
        frames.len(),
        written.len(),
        t0.elapsed().as_secs_f64(),
    );
    set.say(format!("wrote the results → {}/", a.kitti_out.display()));
    if a.eval {
        let Some((root, split)) = spec.frames.kitti() else { anyhow::bail!("--eval with KITTI needs a --kitti root") };
        let seqs = root.sequences(split)?;
        let results = crate::eval::kitti::Results::Texts(&texts);
        a.kitti_eval.report(root, &seqs, results, &a.eval_opts, &mut set)?;
    }
    set.commit()?;
    Ok(())
}

/// `track --waymo-frames`: Waymo segments and detections in, Waymo tracking results out.
fn waymo(
    a: &TrackArgs,
    mut cfg: crate::tracker::config::TrackerConfig,
    fusion: bool,
    files: &[(String, PathBuf)],
    t0: Instant,
) -> Result<()> {
    use crate::data::waymo::input;
    if fusion {
        anyhow::bail!("--fusion needs camera tracklets, which the Waymo input does not have");
    }
    if a.input.waymo_gt.is_some() && !a.eval {
        anyhow::bail!("--waymo-gt given without --eval (it is the ground truth --eval evaluates against)");
    }
    let mut run = a.input.load_waymo(&mut cfg, a.tracker.gives("motion"))?;
    let n_det: usize = run.frames.iter().map(|f| f.detections.len()).sum();
    let contexts = run.frames.iter().filter(|f| f.first).count();
    if a.parse_only {
        eprintln!(
            "{} frames of {contexts} contexts, {n_det} detections: valid, {:.2} s",
            run.frames.len(),
            t0.elapsed().as_secs_f64()
        );
        return Ok(());
    }
    let t_read = t0.elapsed().as_secs_f64();
    // The ground truth is read before anything is written (an output may not replace it).
    let gt = if a.eval { Some(super::eval::waymo_gt_of(a.input.waymo_gt.as_deref(), &mut run)?) } else { None };
    super::eval::outputs_clear(files)?;
    let outputs = crate::tracker::run_scenes(&cfg, &run.frames);
    let t_tracked = t0.elapsed().as_secs_f64();
    let results = input::results(&run, &outputs);
    let out = a.out.clone().unwrap_or_else(|| PathBuf::from("tracks.bin"));
    // The tracks and the evaluation's files land together, or none of them.
    let mut set = crate::data::atomic::OutputSet::new();
    let bytes = crate::data::waymo::encode_objects(&results);
    set.write(&out, |w| w.write_all(&bytes))?;
    if let Some(gt) = &gt {
        super::eval::waymo_report(gt, &results, &a.eval_opts, &mut set)?;
    }
    set.commit()?;
    if std::env::var_os("CBMOT_TIMING").is_some() {
        let end = t0.elapsed().as_secs_f64();
        eprintln!("timing: read {t_read:.2} s, track {:.2} s, write {:.2} s", t_tracked - t_read, end - t_tracked);
    }
    eprintln!(
        "{} frames of {contexts} contexts, {n_det} detections, {} boxes, {:.2} s → {}",
        run.frames.len(),
        results.len(),
        t0.elapsed().as_secs_f64(),
        out.display()
    );
    Ok(())
}
