//! `cbmot replay`: replay detections through the tracker and record every step to Rerun.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Result;
use clap::Args;

use super::args::{FusionArgs, InputArgs, TrackerArgs};
use super::session::{command_line, finish_recording, interrupt_flag, prepare, CropArgs};
use crate::fusion::Pipeline;
use crate::record::blueprint::{self, Focus};
use crate::record::frames::Run;
use crate::record::run::FocusSet;
use crate::record::{Recording, RunRecorder};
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
    /// Save the recording to this file. Default: cbmot-demo.rrd for the bundled demo,
    /// cbmot-replay.rrd otherwise (none when streamed with --spawn / --connect only).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Name of the run's subtree in the recording. Default: the preset and the tracker flags
    /// given (`cbmot_score-decay_0.1`).
    #[arg(long)]
    pub label: Option<String>,
}

pub fn run(a: ReplayArgs) -> Result<()> {
    let t0 = Instant::now();
    let is_demo = a.input.dataroot.is_none() && a.input.frames.is_none() && a.input.kitti.is_none();
    // A crop is named after its case: it does not replace the whole replay's file.
    let default_out = match (&a.crop.failure, is_demo) {
        (Some(f), _) => format!("cbmot-failure-{}.rrd", f.file_stem()),
        (None, true) => "cbmot-demo.rrd".to_string(),
        (None, false) => "cbmot-replay.rrd".to_string(),
    };
    let sinks = a.crop.sinks(a.out.as_deref(), &default_out)?;
    let (recording, summary) = record(&a, |name, bp| Ok(Recording::open(&sinks, name, bp)?))?;
    finish_recording(recording, &summary, t0)
}

/// Records the replay into the recording `open` makes (from its name and blueprint); returns
/// it, not yet finished, and a one-line summary. Every input error comes before `open`.
pub fn record(
    a: &ReplayArgs,
    open: impl FnOnce(&str, &blueprint::Blueprint) -> Result<Recording>,
) -> Result<(Recording, String)> {
    let t0 = Instant::now();
    let cfg = a.tracker.config_for(Preset::Cbmot, &a.input)?;
    let fcfg = a.fusion.config(None)?;
    let label = a.label.clone().unwrap_or_else(|| a.tracker.label(Preset::Cbmot));
    let mut prep = prepare(&a.input, &a.crop, &cfg, &a.fusion)?;
    if let Some(c) = &prep.case {
        eprintln!("failure case {c}");
    }
    let cams = match prep.cams.take() {
        Some(c) => c,
        None => a.fusion.cameras_of(&fcfg, &a.input, &prep.session.frames, &prep.session.elsewhere)?,
    };
    let session = &prep.session;
    let t_load = t0.elapsed().as_secs_f64();
    let fusion = fcfg.as_ref().map(|f| (f, cams.as_slice()));
    let eval = session.evaluate(&cfg, fusion, a.crop.threshold, prep.thresholds.as_deref(), a.crop.iou_threshold)?;
    let t_eval = t0.elapsed().as_secs_f64();
    let stop = interrupt_flag();

    let mut recorder = RunRecorder::new(&label, a.crop.max_series);
    recorder.focus =
        FocusSet { ids: prep.focus.iter().copied().collect(), fused: prep.fused_focus.iter().copied().collect() };
    recorder.failure_ids = session.failure_ids(eval.as_ref());
    recorder.thresholds = eval.as_ref().map(|e| e.thresholds.clone()).unwrap_or_default();
    let focus = focus_views(&recorder, session, &prep.focus, &prep.fused_focus);
    let name = format!("cbmot replay: {} ({})", session.scene_names.join(", "), label);
    let eye = prep.case_at.map_or(session.eye(), |p| crate::record::Eye::near(p, session.kitti.is_some()));
    let bp = blueprint::replay(&recorder.paths, eye, &focus);
    let recording = open(&name, &bp)?;
    let mut runs =
        [Run::new(Pipeline::new(&cfg, fusion, &session.frames), recorder, session.frame_events(eval.as_ref()))];
    let (n_rec, inputs) = session.record_frames(&recording, &mut runs, &stop, |_, _| Ok(()))?;
    let [run] = runs;
    let run = run.recorder;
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
        inputs
    );
    if let Some(c) = &prep.case {
        md.push_str(&format!("\n## failure case\n\n{c}\n"));
    }
    if !prep.focus.is_empty() || !prep.fused_focus.is_empty() {
        let t = prep.focus.iter().map(|i| format!("T{i}"));
        let ids: Vec<String> = t.chain(prep.fused_focus.iter().map(|i| format!("F{i}"))).collect();
        md.push_str(&format!("\nfocus: {}\n", ids.join(", ")));
    }
    md.push_str(&format!(
        "\n## recording\n\nscore series: {} tracklets with their own (matched after birth, in focus or in a failure), {} in the per-class series\n\nscene origins (subtracted from global coordinates): {}\n",
        run.series_written,
        run.series_skipped,
        if session.kitti.is_some() {
            "none: each frame is in its own sensor frame (KITTI's rectified camera 0 turned to x forward, y left, \
             z up; the data has no ego poses, so the frame moves with the car)"
                .to_string()
        } else if run.origins.is_empty() {
            "none: every frame is centred on its ego position (global orientation kept)".to_string()
        } else {
            run.origins.iter().map(|(s, o)| format!("{s} ({:.3}, {:.3})", o[0], o[1])).collect::<Vec<_>>().join("; ")
        }
    ));
    if let Some(e) = &eval {
        md.push_str(&format!(
            "\n## evaluation ({} metrics; failure events at {})\n\n```\n{}```\n",
            e.name,
            threshold_text(a.crop.threshold, &prep),
            e.table
        ));
    }
    recording.properties(&md)?;
    let summary = format!(
        "recorded {n_rec} frames of {} scene(s), {} score series",
        session.scene_names.len(),
        run.series_written
    );
    Ok((recording, summary))
}

fn threshold_text(threshold: Option<f64>, prep: &super::session::Prepared) -> String {
    match (threshold, &prep.thresholds) {
        (Some(t), _) => format!("threshold {t}"),
        (None, Some(_)) => "the thresholds of the --failure list".into(),
        (None, None) => "each class's best-MOTA threshold".into(),
    }
}

/// The focus views: the focused tracklets' series in every recorded scene, their event log.
pub fn focus_views(r: &RunRecorder, session: &super::session::Session, ids: &[u32], fused: &[u32]) -> Focus {
    if ids.is_empty() && fused.is_empty() {
        return Focus::default();
    }
    let series = session
        .scene_names
        .iter()
        .flat_map(|s| {
            let t = ids.iter().map(move |&id| r.paths.score(s, id));
            t.chain(fused.iter().map(move |&id| r.paths.fused_score(s, id)))
        })
        .collect();
    Focus { series, events: Some(r.paths.focus_events()) }
}
