//! `cbmot compare`: two tracker configurations on the same frames, side by side in one recording.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::{Args, Parser};

use super::args::{FusionArgs, InputArgs, TrackerArgs};
use super::replay::focus_views;
use super::session::{command_line, finish_recording, interrupt_flag, prepare_reading, CropArgs, Evaluation};
use crate::fusion::FusionConfig;
use crate::record::diff::DiffRecorder;
use crate::record::frames::{Run, Source};
use crate::record::run::FocusSet;
use crate::record::{blueprint, layout::sanitize, Recording, RunRecorder};
use crate::tracker::config::{Preset, TrackerConfig};
use crate::tracker::Choice;

#[derive(Args, Debug)]
// Negative numbers are values, so that a value out of range gets its range in the message.
#[command(allow_negative_numbers = true)]
pub struct CompareArgs {
    #[command(flatten)]
    pub input: InputArgs,
    /// Side A: a preset, then flag overrides, e.g. "count-based" or "cbmot --score-decay 0.1".
    #[arg(long, default_value = "count-based")]
    pub a: String,
    /// Side B, the same way.
    #[arg(long, default_value = "cbmot")]
    pub b: String,
    /// Side A is another tracker's results instead of a cbmot configuration: a nuScenes
    /// tracking results JSON, with --kitti a folder of `<seq>.txt` files, or on Waymo input an
    /// `Objects` file (as `replay --results`).
    #[arg(long, value_name = "FILE|DIR", conflicts_with = "a")]
    pub a_results: Option<PathBuf>,
    /// Side B is another tracker's results, the same way.
    #[arg(long, value_name = "FILE|DIR", conflicts_with = "b")]
    pub b_results: Option<PathBuf>,
    /// Subtree names of the two sides (1 to 100 characters). Default: derived from --a / --b.
    #[arg(long, value_parser = super::args::label)]
    pub a_label: Option<String>,
    #[arg(long, value_parser = super::args::label)]
    pub b_label: Option<String>,
    #[command(flatten)]
    pub crop: CropArgs,
    /// Save the recording to this file. Default: cbmot-compare.rrd (none when streamed with
    /// --spawn / --connect only).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

#[derive(Parser, Debug)]
#[command(no_binary_name = true)]
struct SideSpec {
    #[command(flatten)]
    tracker: TrackerArgs,
    #[command(flatten)]
    fusion: FusionArgs,
}

/// One side of a comparison.
pub struct Side {
    pub cfg: TrackerConfig,
    pub fusion: Option<FusionConfig>,
    fusion_args: FusionArgs,
    pub label: String,
    /// Another tracker's results, replayed instead of the tracker.
    pub results: Option<PathBuf>,
}

/// A side: another tracker's `results`, else the tracker `spec` says.
fn side(spec: &str, results: Option<&std::path::Path>, input: &InputArgs) -> Result<Side> {
    let Some(p) = results else { return parse_side(spec, input) };
    Ok(Side {
        cfg: TrackerConfig::preset(Preset::Cbmot),
        fusion: None,
        fusion_args: FusionArgs::default(),
        label: super::args::results_label(p),
        results: Some(p.to_owned()),
    })
}

impl Side {
    /// What the recording's properties say the side is.
    fn describe(&self) -> Result<String> {
        Ok(match &self.results {
            Some(p) => format!(
                "another tracker's results, `{}` (its written boxes, IDs and scores; no matches, decays or deaths)",
                p.display()
            ),
            None => format!(
                "```json\n{}\n```",
                serde_json::to_string_pretty(&serde_json::json!({"tracker": self.cfg, "fusion": self.fusion}))?
            ),
        })
    }
}

/// Flags of the input, not of a side: how the detections are read is one for both sides.
const INPUT_FLAGS: [&str; 4] = ["--score-transform", "--score-map", "--skip-unknown-classes", "--missing-frames-empty"];

/// A side with its tracker and fusion flags, e.g. "cbmot --score-decay 0.1" or
/// "cbmot --fusion confidence --star", and its label ("cbmot_score-decay_0.1").
pub fn parse_side(spec: &str, input: &InputArgs) -> Result<Side> {
    let mut words: Vec<&str> = spec.split_whitespace().collect();
    if words.is_empty() {
        // Issue 28, class 2: an empty side silently meant `cbmot`.
        bail!("{spec:?}: an empty side; give a preset (count-based, cbmot or ab3dmot), then flags");
    }
    let mut preset = Preset::Cbmot;
    if let Some(first) = words.first().filter(|w| !w.starts_with('-')) {
        preset = match *first {
            "count-based" => Preset::CountBased,
            "cbmot" => Preset::Cbmot,
            "ab3dmot" => Preset::Ab3dmot,
            other => bail!("{spec:?}: unknown preset {other:?} (count-based, cbmot or ab3dmot)"),
        };
        words.remove(0);
    }
    if let Some(w) = words.iter().find(|w| INPUT_FLAGS.contains(&w.split('=').next().unwrap_or(w))) {
        bail!(
            "{spec:?}: {w} says how the input is read, and both sides track the same input: give it outside \
             --a/--b (cbmot compare {w} … --a … --b …)"
        );
    }
    let words = words.iter().map(|w| w.to_string()).collect();
    let words = super::args::join_hyphen_numbers(&<SideSpec as clap::CommandFactory>::command(), words);
    let side = SideSpec::try_parse_from(&words).map_err(|e| anyhow::anyhow!("{spec:?}: {e}"))?;
    let mut cfg = side.tracker.config_for(preset, input).with_context(|| format!("{spec:?}"))?;
    super::args::waymo_motion_of_file(input, &mut cfg, side.tracker.gives("motion"))?;
    let fusion = side.fusion.config(None).with_context(|| format!("{spec:?}"))?;
    let mut label = preset.name().to_string();
    for w in &words {
        label.push('_');
        label.push_str(w.trim_start_matches('-'));
    }
    Ok(Side { cfg, fusion, fusion_args: side.fusion, label: sanitize(&label), results: None })
}

pub fn run(a: CompareArgs) -> Result<()> {
    let t0 = Instant::now();
    let sinks = a.crop.sinks(a.out.as_deref(), "cbmot-compare.rrd")?;
    let (recording, summary) = record(&a, |name, bp| Ok(Recording::open(&sinks, name, bp)?))?;
    finish_recording(recording, &summary, t0)
}

/// Records the comparison into the recording `open` makes (from its name and blueprint);
/// returns it, not yet finished, and a one-line summary. Every input error comes before `open`.
pub fn record(
    a: &CompareArgs,
    open: impl FnOnce(&str, &blueprint::Blueprint) -> Result<Recording>,
) -> Result<(Recording, String)> {
    let side_a = side(&a.a, a.a_results.as_deref(), &a.input)?;
    let side_b = side(&a.b, a.b_results.as_deref(), &a.input)?;
    let (cfg_a, mut la, fa) = (side_a.cfg.clone(), side_a.label.clone(), side_a.fusion.clone());
    let (cfg_b, mut lb, fb) = (side_b.cfg.clone(), side_b.label.clone(), side_b.fusion.clone());
    if let Some(l) = &a.a_label {
        la = sanitize(l);
    }
    if let Some(l) = &a.b_label {
        lb = sanitize(l);
    }
    if la == lb {
        la.push_str("_a");
        lb.push_str("_b");
    }
    // --failure: a case of side B's list (`cbmot failures` with B's configuration).
    // The input is read once for both sides: its scores as logits when either tracker's score
    // update needs probabilities (side B alone decided it, and a cbmot side A ran on raw logits).
    let trackers: Vec<&TrackerConfig> = [(&side_a, &cfg_a), (&side_b, &cfg_b)]
        .into_iter()
        .filter(|(s, _)| s.results.is_none())
        .map(|(_, c)| c)
        .collect();
    let reader =
        trackers.iter().copied().find(|c| crate::data::defaults::needs_probabilities(c)).or(trackers.first().copied());
    let mut prep = prepare_reading(&a.input, &a.crop, &cfg_b, &side_b.fusion_args, side_b.results.as_deref(), reader)?;
    if let Some(c) = &prep.case {
        eprintln!("failure case (of side B) {c}");
    }
    // The LIDAR points only: two rows of cameras would leave the 3D views too little room
    // (the images are replay's), so they are neither read nor recorded.
    if let Some(s) = &mut prep.session.sensors {
        s.frames.iter_mut().for_each(|f| f.shots.clear());
        s.channels.clear();
    }
    // Side B's camera tracklets when preparing read them (with B's flags), read once.
    let read_b = prep.cams.take();
    let given_a = side_a.results.as_deref().map(|p| prep.session.read_results(p)).transpose()?;
    let given_b = match (prep.given.take(), &side_b.results) {
        (Some(g), _) => Some(g),
        (None, Some(p)) => Some(prep.session.read_results(p)?),
        (None, None) => None,
    };
    // The results files are inputs too (the detections file may not exist under them).
    for g in given_a.iter().chain(&given_b) {
        prep.session.add_results_inputs(g);
    }
    let session = &prep.session;
    super::session::check_recording(session, &a.crop, 2, prep.focus.len() + prep.fused_focus.len())?;
    // Camera tracklets of each fusing side (a side's own --camera, else the dataroot's).
    let cams = |s: &Side| s.fusion_args.cameras_of(&s.fusion, &a.input, &session.frames, &session.elsewhere);
    let cams_a = cams(&side_a)?;
    let cams_b = match read_b {
        Some(c) => c,
        None => cams(&side_b)?,
    };
    let fus_a = fa.as_ref().map(|f| (f, cams_a.as_slice()));
    let fus_b = fb.as_ref().map(|f| (f, cams_b.as_slice()));
    let (th, thr, iou) = (a.crop.threshold, prep.thresholds.as_deref(), a.crop.iou_threshold);
    let cut = crate::session::Cutoffs { threshold: th, thresholds: thr, iou };
    let eval_a = session.evaluate_run(given_a.as_ref(), &cfg_a, fus_a, &cut)?;
    let eval_b = session.evaluate_run(given_b.as_ref(), &cfg_b, fus_b, &cut)?;
    let stop = interrupt_flag();
    let recorder = |label: &str, ev: Option<&Evaluation>, tracker: Option<&TrackerConfig>| {
        let mut r = RunRecorder::new(label, a.crop.max_series);
        r.stepping(tracker);
        r.class_names = session.class_names();
        r.focus =
            FocusSet { ids: prep.focus.iter().copied().collect(), fused: prep.fused_focus.iter().copied().collect() };
        r.failure_ids = session.failure_ids(ev);
        r.thresholds = ev.map(|e| e.thresholds.clone()).unwrap_or_default();
        r
    };
    let (ra, rb) = (
        recorder(&la, eval_a.as_ref(), given_a.is_none().then_some(&cfg_a)),
        recorder(&lb, eval_b.as_ref(), given_b.is_none().then_some(&cfg_b)),
    );
    let name = format!("cbmot compare: {la} vs {lb} ({})", session.scene_names.join(", "));
    let views = |r: &RunRecorder, g: Option<&_>| focus_views(r, session, &prep.focus, &prep.fused_focus, g);
    let (foc_a, foc_b) = (views(&ra, given_a.as_ref()), views(&rb, given_b.as_ref()));
    let eye = prep.eye();
    let mut bp = blueprint::compare(&ra.paths, &rb.paths, eye, (&foc_a, &foc_b));
    bp.time_selection = prep.case_span;
    if let Some(s) = &session.sensors {
        bp = bp.with_sensors(s.has_lidar(), &s.channels);
    }
    let recording = open(&name, &bp)?;
    let mut diff = DiffRecorder::new(&la, &lb);
    // A results file's boxes name no detection: the two sides' boxes are paired by position.
    diff.by_position = given_a.is_some() || given_b.is_some();
    diff.begin(recording.stream())?;
    let (out_a, out_b) =
        (given_a.as_ref().map(|g| g.outputs.as_slice()), given_b.as_ref().map(|g| g.outputs.as_slice()));
    let frames = &session.frames;
    let mut runs = [
        Run::new(Source::of(out_a, &cfg_a, fus_a, frames), ra, session.frame_events(eval_a.as_ref())),
        Run::new(Source::of(out_b, &cfg_b, fus_b, frames), rb, session.frame_events(eval_b.as_ref())),
    ];
    // A fusing side writes its fused boxes; the LIDAR tracker's boxes are recorded beside.
    let (n_rec, inputs, sensed) = session.record_frames(&recording, &mut runs, &stop, |rec, f| {
        let (wa, wb) = (f.steps[0].written(), f.steps[1].written());
        if !f.recorded {
            diff.unrecorded(f.frame_index as u32, f.first, (&wa, &wb));
            return Ok(());
        }
        let (pa, pb) = (&f.recorders[0], &f.recorders[1]);
        diff.frame(
            rec,
            (f.frame_index, f.timestamp),
            f.first,
            (&wa, &wb),
            (pa.paths.world_item("differs"), pb.paths.world_item("differs")),
            (pa.view(), pb.view()),
        )
    })?;
    diff.finish(recording.stream())?;
    let (only_a, only_b, linked) = diff.totals;
    let mut md = format!(
        "# cbmot {} compare\n\ncommand: `{}`\n\nA = `{la}` ({}), B = `{lb}` ({}); scenes: {}; frames recorded: {n_rec}\n\nboxes written by one run only: {la} {only_a}, {lb} {only_b}; boxes both write but as continuations of different tracks: {linked}\n\n## configuration A\n\n{}\n\n## configuration B\n\n{}\n\n## inputs\n\n{}\n",
        env!("CARGO_PKG_VERSION"),
        command_line(),
        side_a.results.as_ref().map_or(a.a.clone(), |p| p.display().to_string()),
        side_b.results.as_ref().map_or(a.b.clone(), |p| p.display().to_string()),
        session.scene_names.join(", "),
        side_a.describe()?,
        side_b.describe()?,
        inputs
    );
    if let Some(c) = &prep.case {
        md.push_str(&format!("\n## failure case (of {lb})\n\n{c}\n"));
    }
    for (l, ev) in [(&la, &eval_a), (&lb, &eval_b)] {
        if let Some(e) = ev {
            md.push_str(&format!("\n## evaluation of {l}\n\n```\n{}```\n", e.table));
        }
    }
    if let (Some(a), Some(b)) = (&eval_a, &eval_b) {
        let wins = crate::session::hota_wins(&a.hota, &b.hota, &la, &lb, session.class_names());
        if !wins.is_empty() {
            md.push_str(&format!("\n## DetA and AssA per class: which run wins\n\n```\n{wins}```\n"));
            eprint!("{wins}");
        }
    }
    recording.properties(&md)?;
    let summary = format!(
        "recorded {n_rec} frames: {la} vs {lb}; boxes only {la} writes: {only_a}, only {lb}: {only_b}, linked differently: {linked}{}",
        super::session::sensor_summary(&sensed)
    );
    Ok((recording, summary))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_input_flag_in_a_side_is_refused_with_where_it_goes() {
        let input = InputArgs::default();
        for spec in ["ab3dmot --score-transform sigmoid", "cbmot --score-map=m.json"] {
            let e = parse_side(spec, &input).err().expect("refused").to_string();
            assert!(e.contains("both sides track the same input") && e.contains("outside"), "{e}");
        }
        assert_eq!(parse_side("cbmot --score-decay 0.1", &input).unwrap().label, "cbmot_score-decay_0.1");
    }
}
