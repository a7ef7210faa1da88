//! `cbmot replay`: replay detections through the tracker and record every step to Rerun.

use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::time::Instant;

use anyhow::{bail, Result};
use clap::Args;

use super::args::{FusionArgs, InputArgs, TrackerArgs};
use super::session::{command_line, finish_recording, interrupt_flag, CropArgs, Session};
use crate::eval::report::table;
use crate::fusion::{FusionTrace, Pipeline};
use crate::record::{blueprint, FrameView, FusionView, Recording, RunRecorder};
use crate::tracker::trace::FrameTrace;
use crate::tracker::Choice;
use crate::tracker::Preset;
#[derive(Args, Debug)]
pub struct ReplayArgs {
    #[command(flatten)]
    pub input: InputArgs,
    #[command(flatten)]
    pub tracker: TrackerArgs,
    #[command(flatten)]
    pub fusion: FusionArgs,
    #[command(flatten)]
    pub crop: CropArgs,
    /// Output recording. Default: cbmot-demo.rrd for the bundled demo, cbmot-replay.rrd otherwise.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Name of the run's subtree in the recording. Default: the preset name.
    #[arg(long)]
    pub label: Option<String>,
}

pub fn run(a: ReplayArgs) -> Result<()> {
    let t0 = Instant::now();
    let cfg = a.tracker.config(Preset::Cbmot)?;
    let fcfg = a.fusion.config(None)?;
    let is_demo = a.input.dataroot.is_none() && a.input.frames.is_none();
    let out =
        a.out.clone().unwrap_or_else(|| PathBuf::from(if is_demo { "cbmot-demo.rrd" } else { "cbmot-replay.rrd" }));
    let label = a.label.clone().unwrap_or_else(|| a.tracker.preset.unwrap_or(Preset::Cbmot).name().to_string());
    let session = Session::load(&a.input, &a.crop)?;
    let cams = a.fusion.cameras(&fcfg, &a.input, &session.frames)?;
    let t_load = t0.elapsed().as_secs_f64();
    let eval = session.evaluate(&cfg, fcfg.as_ref().map(|f| (f, cams.as_slice())))?;
    let t_eval = t0.elapsed().as_secs_f64();
    let stop = interrupt_flag();

    let mut run = RunRecorder::new(&label, a.crop.max_series);
    let name = format!("cbmot replay: {} ({})", session.scene_names.join(", "), label);
    let recording = Recording::create(&out, &name, blueprint::replay(&run.paths, &session.scene_names))?;
    run.begin(recording.stream())?;
    let mut pipeline = Pipeline::new(&cfg, fcfg.as_ref().map(|f| (f, cams.as_slice())), &session.frames);
    let mut trace = FrameTrace::default();
    let mut ftrace = FusionTrace::default();
    let mut n_rec = 0usize;
    let mut cam_scene = None;
    for (i, f) in session.frames.iter().enumerate() {
        if stop.load(Ordering::SeqCst) {
            drop(recording);
            bail!("interrupted: no recording written");
        }
        let step = pipeline.step(i, Some(&mut trace), Some(&mut ftrace));
        if !session.recorded[i] {
            continue;
        }
        let (scene_index, _) = session.scene_of[i];
        let gt = session.gt_of[i].and_then(|k| session.gt.as_ref().map(|g| &g.samples[k]));
        let events = eval.as_ref().and_then(|(_, ev)| session.gt_of[i].map(|k| ev[k].events.as_slice()));
        recording.set_time(n_rec as i64, f.timestamp);
        if cam_scene != Some(scene_index) {
            cam_scene = Some(scene_index);
            if let Some(Some(c)) = session.calib.get(scene_index as usize) {
                // KITTI's image 2 is 1242 × 375 px (±2 px between sequences).
                run.camera(recording.stream(), &c.p[2], 1242.0, 375.0)?;
            }
        }
        run.frame(
            recording.stream(),
            &FrameView {
                frame_index: n_rec as i64,
                timestamp: f.timestamp,
                scene_index,
                scene: &session.scene_names[scene_index as usize],
                frame: f,
                trace: &trace,
                out: &step.lidar,
                ego: gt.map(|g| g.ego),
                gt,
                events,
                fusion: step.fused.as_ref().map(|fu| FusionView { cams: pipeline.cams(i), trace: &ftrace, fused: fu }),
            },
        )?;
        n_rec += 1;
    }
    run.finish(recording.stream())?;
    if std::env::var_os("CBMOT_TIMING").is_some() {
        eprintln!(
            "timing: load {t_load:.2} s, evaluate {:.2} s, record {:.2} s",
            t_eval - t_load,
            t0.elapsed().as_secs_f64() - t_eval
        );
    }
    let mut md = format!(
        "# cbmot {} replay\n\ncommand: `{}`\n\nrun `{}`, scenes: {}\n\nframes recorded: {n_rec} of {}\n\n## configuration\n\n```json\n{}\n```\n\n## inputs\n\n{}\n",
        env!("CARGO_PKG_VERSION"),
        command_line(),
        label,
        session.scene_names.join(", "),
        session.frames.len(),
        serde_json::to_string_pretty(&serde_json::json!({"tracker": cfg, "fusion": fcfg}))?,
        session.input_table()
    );
    md.push_str(&format!(
        "\n## recording\n\nscore series: {} tracklets (matched at least once), {} skipped\n\nscene origins (subtracted from global coordinates): {}\n",
        run.series_written,
        run.series_skipped,
        if run.origins.is_empty() {
            "none: every frame is centred on its ego position (global orientation kept)".to_string()
        } else {
            run.origins.iter().map(|(s, o)| format!("{s} ({:.3}, {:.3})", o[0], o[1])).collect::<Vec<_>>().join("; ")
        }
    ));
    if let Some((r, _)) = &eval {
        md.push_str(&format!(
            "\n## evaluation (nuScenes, failure events at each class's best-MOTA threshold)\n\n```\n{}```\n",
            table(r)
        ));
    }
    recording.properties(&md)?;
    let summary = format!(
        "recorded {n_rec} frames of {} scene(s), {} score series",
        session.scene_names.len(),
        run.series_written
    );
    finish_recording(recording, &summary, t0, a.crop.spawn)?;
    Ok(())
}
