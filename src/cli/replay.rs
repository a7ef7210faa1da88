//! `cbmot replay`: replay detections through the tracker and record every step to Rerun.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Result;
use clap::Args;

use super::args::{refuse_tracker_flags, results_label, FusionArgs, InputArgs, TrackerArgs};
use super::session::{command_line, finish_recording, interrupt_flag, prepare, CropArgs};
use crate::data::given::GivenTracks;
use crate::record::blueprint::{self, Focus};
use crate::record::frames::{Run, Source};
use crate::record::run::FocusSet;
use crate::record::{Recording, RunRecorder};
use crate::tracker::Preset;

#[derive(Args, Debug)]
// Negative numbers are values, so that a value out of range gets its range in the message.
#[command(allow_negative_numbers = true)]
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
    /// cbmot-results.rrd with --results, cbmot-failure-<N|key>.rrd with --failure,
    /// cbmot-replay.rrd otherwise (none when streamed with --spawn / --connect only).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Name of the run's subtree in the recording. Default: the preset and the tracker flags
    /// given (`cbmot_score-decay_0.1`), or `results_<name>` with --results. 1 to 100 characters.
    #[arg(long, value_parser = super::args::label)]
    pub label: Option<String>,
    /// Replay another tracker's results instead of running cbmot's: a nuScenes tracking
    /// results JSON for the dataroot's frames, with --kitti a folder of `<seq>.txt` files
    /// (AB3DMOT's rows with a score column), or on Waymo input (--waymo-frames, or --waymo-gt
    /// alone) an `Objects` file (TRACKS.bin). Recorded against GT with the failure markers,
    /// failure log and score series; what only that tracker knew (matches, predictions, score
    /// decays, deaths) is absent unless --decisions gives it. Tracker and fusion flags are
    /// refused with it.
    #[arg(long, value_name = "FILE|DIR")]
    pub results: Option<PathBuf>,
    /// With --results: what that tracker decided, one JSON line per frame (`{"token": …,
    /// "tracks": [{"tracking_id": "12", "state": "matched", "detection": 3, "cost": 0.42}],
    /// "deaths": [{"tracking_id": "9"}]}`; docs/replay.md). Its matches, births and deaths are
    /// drawn and logged as cbmot's own are.
    #[arg(long, value_name = "FILE", requires = "results")]
    pub decisions: Option<PathBuf>,
}

pub fn run(a: ReplayArgs) -> Result<()> {
    let t0 = Instant::now();
    let is_demo = a.input.dataroot.is_none() && a.input.frames.is_none() && a.input.kitti.is_none();
    // A crop is named after its case: it does not replace the whole replay's file.
    let default_out = match (&a.crop.failure, is_demo) {
        (Some(f), _) => format!("cbmot-failure-{}.rrd", f.file_stem()),
        (None, _) if a.results.is_some() => "cbmot-results.rrd".to_string(),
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
    let results = a.results.as_deref();
    if results.is_some() {
        refuse_tracker_flags(&a.tracker, &a.fusion)?;
    }
    let cfg = match results {
        Some(_) => a.tracker.config(Preset::Cbmot)?,
        None => {
            let mut c = a.tracker.config_for(Preset::Cbmot, &a.input)?;
            super::args::waymo_motion_of_file(&a.input, &mut c, a.tracker.gives("motion"))?;
            c
        }
    };
    let fcfg = a.fusion.config(None)?;
    let label = a.label.clone().unwrap_or_else(|| match results {
        Some(p) => results_label(p),
        None => a.tracker.label(Preset::Cbmot),
    });
    let mut prep = prepare(&a.input, &a.crop, &cfg, &a.fusion, results)?;
    if let Some(c) = &prep.case {
        eprintln!("failure case {c}");
    }
    let cams = match prep.cams.take() {
        Some(c) => c,
        None => a.fusion.cameras_of(&fcfg, &a.input, &prep.session.frames, &prep.session.elsewhere)?,
    };
    if let (Some(g), Some(d)) = (prep.given.as_mut(), &a.decisions) {
        prep.session.read_decisions(g, d)?;
    }
    if let Some(g) = &prep.given {
        prep.session.add_results_inputs(g);
    }
    let session = &prep.session;
    super::session::check_recording(session, &a.crop, 1, prep.focus.len() + prep.fused_focus.len())?;
    let t_load = t0.elapsed().as_secs_f64();
    let fusion = fcfg.as_ref().map(|f| (f, cams.as_slice()));
    let (threshold, thresholds, iou) = (a.crop.threshold, prep.thresholds.as_deref(), a.crop.iou_threshold);
    let eval = session.evaluate_run(
        prep.given.as_ref(),
        &cfg,
        fusion,
        &crate::session::Cutoffs { threshold, thresholds, iou },
    )?;
    let t_eval = t0.elapsed().as_secs_f64();
    let stop = interrupt_flag();

    let mut recorder = RunRecorder::new(&label, a.crop.max_series);
    recorder.focus =
        FocusSet { ids: prep.focus.iter().copied().collect(), fused: prep.fused_focus.iter().copied().collect() };
    recorder.failure_ids = session.failure_ids(eval.as_ref());
    recorder.thresholds = eval.as_ref().map(|e| e.thresholds.clone()).unwrap_or_default();
    recorder.stepping(prep.given.is_none().then_some(&cfg));
    recorder.decided = a.decisions.is_some();
    recorder.class_names = session.class_names();
    let focus = focus_views(&recorder, session, &prep.focus, &prep.fused_focus, prep.given.as_ref());
    let name = format!("cbmot replay: {} ({})", session.scene_names.join(", "), label);
    let eye = prep.eye();
    let mut bp = blueprint::replay(&recorder.paths, eye, &focus);
    bp.time_selection = prep.case_span;
    if let Some(s) = &session.sensors {
        bp = bp.with_sensors(s.has_lidar(), &s.channels);
    }
    let recording = open(&name, &bp)?;
    let source = Source::of(prep.given.as_ref().map(|g| g.outputs.as_slice()), &cfg, fusion, &session.frames)
        .with_decisions(prep.given.as_ref().and_then(|g| g.decisions.as_deref()));
    let mut runs = [Run::new(source, recorder, session.frame_events(eval.as_ref()))];
    let (n_rec, inputs, sensed) = session.record_frames(&recording, &mut runs, &stop, |_, _| Ok(()))?;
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
        "# cbmot {} replay\n\ncommand: `{}`\n\nrun `{}`, scenes: {}\n\nframes recorded: {n_rec} of {}\n\n{}\n\n## inputs\n\n{}\n",
        env!("CARGO_PKG_VERSION"),
        command_line(),
        label,
        session.scene_names.join(", "),
        session.frames.len(),
        match &prep.given {
            Some(g) => results_text(g, session),
            None => format!(
                "## configuration\n\n```json\n{}\n```",
                serde_json::to_string_pretty(&serde_json::json!({"tracker": cfg, "fusion": fcfg}))?
            ),
        },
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
        } else if let Some(w) = &session.waymo {
            match w.posed {
                true => "none: every frame is in the ego's vehicle frame (x forward, y left, z up), from the \
                         segments' poses; the tracker ran in the world frame"
                    .to_string(),
                false => "none: every frame is in its own vehicle frame (x forward, y left, z up); without the \
                          segments (--waymo-frames) there are no poses, so the frame moves with the car"
                    .to_string(),
            }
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
        "recorded {n_rec} frames of {} scene(s), {} score series{}",
        session.scene_names.len(),
        run.series_written,
        super::session::sensor_summary(&sensed)
    );
    Ok((recording, summary))
}

/// The recording properties' account of a replayed results file: what it shows and what it
/// cannot, and the file's own IDs when they were numbered.
fn results_text(g: &GivenTracks, session: &super::session::Session) -> String {
    let mut s = format!(
        "## results\n\n`{}`: another tracker's output, replayed. Shown: its written boxes, IDs and scores \
         (the score series are the written scores), against the ground truth with the evaluation's failures. \
         Absent, as only that tracker knew them: matches, predictions, score decays, births and deaths \
         (the event log says when an ID is first written, and written again after a gap).\n",
        g.path.display()
    );
    if g.names.is_some() {
        let mut ids: Vec<u32> = g
            .outputs
            .iter()
            .zip(&session.recorded)
            .filter(|(_, &r)| r)
            .flat_map(|(o, _)| o.iter().map(|b| b.id))
            .collect();
        ids.sort_unstable();
        ids.dedup();
        s.push_str("\nThe file's IDs are not whole numbers: T<n> is the n-th ID first written. In the recorded frames:\n\n| ID | the file's ID |\n|---|---|\n");
        for id in ids.iter().take(MAX_ID_ROWS) {
            s.push_str(&format!("| T{id} | `{}` |\n", g.name(*id)));
        }
        if ids.len() > MAX_ID_ROWS {
            s.push_str(&format!("| … | {} more |\n", ids.len() - MAX_ID_ROWS));
        }
    }
    s
}

/// Rows of the ID table in a recording's properties (a long table is not read).
const MAX_ID_ROWS: usize = 500;

fn threshold_text(threshold: Option<f64>, prep: &super::session::Prepared) -> String {
    match (threshold, &prep.thresholds) {
        (Some(t), _) => format!("threshold {t}"),
        (None, Some(_)) => "the thresholds of the --failure list".into(),
        (None, None) => "each class's best-MOTA threshold".into(),
    }
}

/// The focus views: the focused tracklets' series in every recorded scene, their event log.
pub fn focus_views(
    r: &RunRecorder,
    session: &super::session::Session,
    ids: &[u32],
    fused: &[u32],
    given: Option<&GivenTracks>,
) -> Focus {
    // The score axes span the recorded scores (a results file's raw scores leave [0, 1]).
    let span = session.score_span(given);
    let focus_span = session.focus_span(given, ids);
    if ids.is_empty() && fused.is_empty() {
        return Focus { span, focus_span, ..Focus::default() };
    }
    let series = session
        .scene_names
        .iter()
        .flat_map(|s| {
            let t = ids.iter().map(move |&id| r.paths.score(s, id));
            t.chain(fused.iter().map(move |&id| r.paths.fused_score(s, id)))
        })
        .collect();
    Focus { series, events: Some(r.paths.focus_events()), span, focus_span }
}
