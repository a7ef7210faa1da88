//! `cbmot compare`: two tracker configurations on the same frames, side by side in one recording.

use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::{Args, Parser};

use super::args::{FusionArgs, InputArgs, TrackerArgs};
use super::session::{command_line, finish_recording, interrupt_flag, CropArgs, Session};
use crate::detections::{Class, DetRef};
use crate::eval::report::table;
use crate::fusion::{FusionConfig, FusionTrace, Pipeline};
use crate::record::{blueprint, layout::sanitize, FrameView, FusionView, Recording, RunRecorder};
use crate::tracker::config::{Preset, TrackerConfig};
use crate::tracker::trace::FrameTrace;
use crate::tracker::Choice;
use crate::tracker::OutputBox;

#[derive(Args, Debug)]
pub struct CompareArgs {
    #[command(flatten)]
    pub input: InputArgs,
    /// Side A: a preset, then flag overrides, e.g. "count-based" or "cbmot --score-decay 0.1".
    #[arg(long, default_value = "count-based")]
    pub a: String,
    /// Side B, the same way.
    #[arg(long, default_value = "cbmot")]
    pub b: String,
    /// Subtree names of the two sides. Default: derived from --a / --b.
    #[arg(long)]
    pub a_label: Option<String>,
    #[arg(long)]
    pub b_label: Option<String>,
    #[command(flatten)]
    pub crop: CropArgs,
    /// Output recording. Default: cbmot-compare.rrd.
    #[arg(long, default_value = "cbmot-compare.rrd")]
    pub out: PathBuf,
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
}

/// A side with its tracker and fusion flags, e.g. "cbmot --score-decay 0.1" or
/// "cbmot --fusion confidence --star", and its label ("cbmot_score-decay_0.1").
pub fn parse_side(spec: &str) -> Result<Side> {
    let mut words: Vec<&str> = spec.split_whitespace().collect();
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
    let side = SideSpec::try_parse_from(&words).map_err(|e| anyhow::anyhow!("{spec:?}: {e}"))?;
    let cfg = side.tracker.config(preset).with_context(|| format!("{spec:?}"))?;
    let fusion = side.fusion.config(None).with_context(|| format!("{spec:?}"))?;
    let mut label = preset.name().to_string();
    for w in &words {
        label.push('_');
        label.push_str(w.trim_start_matches('-'));
    }
    Ok(Side { cfg, fusion, fusion_args: side.fusion, label: sanitize(&label) })
}

/// A written box's identity across runs: the detection it came from and its class.
fn identity(b: &OutputBox) -> (DetRef, Class) {
    (b.src, b.class)
}

pub fn run(a: CompareArgs) -> Result<()> {
    let t0 = Instant::now();
    let side_a = parse_side(&a.a)?;
    let side_b = parse_side(&a.b)?;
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
    let session = Session::load(&a.input, &a.crop)?;
    // Camera tracklets of each fusing side (a side's own --camera, else the dataroot's).
    let cams = |s: &Side| s.fusion_args.cameras(&s.fusion, &a.input, &session.frames);
    let (cams_a, cams_b) = (cams(&side_a)?, cams(&side_b)?);
    let eval_a = session.evaluate(&cfg_a, fa.as_ref().map(|f| (f, cams_a.as_slice())))?;
    let eval_b = session.evaluate(&cfg_b, fb.as_ref().map(|f| (f, cams_b.as_slice())))?;
    let stop = interrupt_flag();
    let mut ra = RunRecorder::new(&la, a.crop.max_series);
    let mut rb = RunRecorder::new(&lb, a.crop.max_series);
    let name = format!("cbmot compare: {la} vs {lb} ({})", session.scene_names.join(", "));
    let recording = Recording::create(&a.out, &name, blueprint::compare(&ra.paths, &rb.paths, &session.scene_names))?;
    let rec = recording.stream();
    ra.begin(rec)?;
    rb.begin(rec)?;
    for (l, color) in [(&la, rerun::Rgba32::from_rgb(255, 120, 60)), (&lb, rerun::Rgba32::from_rgb(60, 160, 255))] {
        rec.log_static(
            format!("diff/only_{l}"),
            &rerun::SeriesLines::new().with_names([format!("boxes only {l} writes")]).with_colors([color]),
        )?;
    }
    rec.log_static(
        "diff/linked_differently",
        &rerun::SeriesLines::new()
            .with_names(["boxes both write, continuing different tracks"])
            .with_colors([rerun::Rgba32::from_rgb(230, 60, 200)]),
    )?;
    // Per run: track id → the detection its previous written box came from (this scene).
    let (mut prev_a, mut prev_b): (HashMap<u32, DetRef>, HashMap<u32, DetRef>) = (HashMap::new(), HashMap::new());
    let mut linked = 0usize;
    let mut pa = Pipeline::new(&cfg_a, fa.as_ref().map(|f| (f, cams_a.as_slice())), &session.frames);
    let mut pb = Pipeline::new(&cfg_b, fb.as_ref().map(|f| (f, cams_b.as_slice())), &session.frames);
    let (mut tra, mut trb) = (FrameTrace::default(), FrameTrace::default());
    let (mut fra, mut frb) = (FusionTrace::default(), FusionTrace::default());
    let mut n_rec = 0usize;
    let mut only = (0usize, 0usize);
    for (i, f) in session.frames.iter().enumerate() {
        if stop.load(Ordering::SeqCst) {
            drop(recording);
            bail!("interrupted: no recording written");
        }
        // A fusing side writes its fused boxes; the LIDAR tracker's boxes are recorded beside.
        let sa = pa.step(i, Some(&mut tra), Some(&mut fra));
        let sb = pb.step(i, Some(&mut trb), Some(&mut frb));
        let (oa, ob) = (sa.written(), sb.written());
        if !session.recorded[i] {
            continue;
        }
        let (scene_index, _) = session.scene_of[i];
        let scene = &session.scene_names[scene_index as usize];
        let gt = session.gt_of[i].and_then(|k| session.gt.as_ref().map(|g| &g.samples[k]));
        recording.set_time(n_rec as i64, f.timestamp);
        for (r, tr, st, ev, fr, p) in
            [(&mut ra, &tra, &sa, &eval_a, &fra, &pa), (&mut rb, &trb, &sb, &eval_b, &frb, &pb)]
        {
            let events = ev.as_ref().and_then(|(_, e)| session.gt_of[i].map(|k| e[k].events.as_slice()));
            let fusion = st.fused.as_ref().map(|fu| FusionView { cams: p.cams(i), trace: fr, fused: fu });
            r.frame(
                rec,
                &FrameView {
                    frame_index: n_rec as i64,
                    timestamp: f.timestamp,
                    scene_index,
                    scene,
                    frame: f,
                    trace: tr,
                    out: &st.lidar,
                    ego: gt.map(|g| g.ego),
                    gt,
                    events,
                    fusion,
                },
            )?;
        }
        if f.first {
            prev_a.clear();
            prev_b.clear();
        }
        // Where the outputs differ: boxes one run writes and the other does not, and boxes both
        // write but as continuations of different tracks (one run links it to an earlier
        // detection the other does not: an ID switch, a fragment, a new track).
        let ia: HashMap<_, &OutputBox> = oa.iter().map(|b| (identity(b), b)).collect();
        let ib: HashMap<_, &OutputBox> = ob.iter().map(|b| (identity(b), b)).collect();
        let only_a: Vec<&OutputBox> = oa.iter().filter(|b| !ib.contains_key(&identity(b))).collect();
        let only_b: Vec<&OutputBox> = ob.iter().filter(|b| !ia.contains_key(&identity(b))).collect();
        let relinked: Vec<(&OutputBox, &OutputBox)> = oa
            .iter()
            .filter_map(|x| ib.get(&identity(x)).map(|y| (x, *y)))
            .filter(|(x, y)| prev_a.get(&x.id) != prev_b.get(&y.id))
            .collect();
        for b in &oa {
            prev_a.insert(b.id, b.src);
        }
        for b in &ob {
            prev_b.insert(b.id, b.src);
        }
        only.0 += only_a.len();
        only.1 += only_b.len();
        linked += relinked.len();
        rec.log("diff/linked_differently", &rerun::Scalars::single(relinked.len() as f64))?;
        let re_a: Vec<&OutputBox> = relinked.iter().map(|p| p.0).collect();
        let re_b: Vec<&OutputBox> = relinked.iter().map(|p| p.1).collect();
        for (r, l, list, re) in [(&ra, &la, &only_a, &re_a), (&rb, &lb, &only_b, &re_b)] {
            let o = r.origin();
            let at = |b: &&OutputBox| {
                [
                    (b.geom.translation[0] - o[0]) as f32,
                    (b.geom.translation[1] - o[1]) as f32,
                    (b.geom.translation[2] + 1.5) as f32,
                ]
            };
            rec.log(
                r.paths.world_item("differs"),
                &rerun::Points3D::new(list.iter().map(at).chain(re.iter().map(at)))
                    .with_labels(
                        list.iter()
                            .map(|b| format!("only {l}: {} c={:.2}", b.id, b.score))
                            .chain(re.iter().map(|b| format!("{} linked differently", b.id))),
                    )
                    .with_colors(
                        list.iter()
                            .map(|_| rerun::Color::from_rgb(255, 120, 60))
                            .chain(re.iter().map(|_| rerun::Color::from_rgb(230, 60, 200))),
                    )
                    .with_radii([0.3]),
            )?;
            rec.log(format!("diff/only_{l}"), &rerun::Scalars::single(list.len() as f64))?;
        }
        n_rec += 1;
    }
    ra.finish(rec)?;
    rb.finish(rec)?;
    let mut md = format!(
        "# cbmot {} compare\n\ncommand: `{}`\n\nA = `{la}` ({}), B = `{lb}` ({}); scenes: {}; frames recorded: {n_rec}\n\nboxes written by one run only: {la} {}, {lb} {}; boxes both write but as continuations of different tracks: {}\n\n## configuration A\n\n```json\n{}\n```\n\n## configuration B\n\n```json\n{}\n```\n\n## inputs\n\n{}\n",
        env!("CARGO_PKG_VERSION"),
        command_line(),
        a.a,
        a.b,
        session.scene_names.join(", "),
        only.0,
        only.1,
        linked,
        serde_json::to_string_pretty(&serde_json::json!({"tracker": cfg_a, "fusion": fa}))?,
        serde_json::to_string_pretty(&serde_json::json!({"tracker": cfg_b, "fusion": fb}))?,
        session.input_table()
    );
    for (l, ev) in [(&la, &eval_a), (&lb, &eval_b)] {
        if let Some((r, _)) = ev {
            md.push_str(&format!("\n## evaluation of {l}\n\n```\n{}```\n", table(r)));
        }
    }
    recording.properties(&md)?;
    let summary = format!(
        "recorded {n_rec} frames: {la} vs {lb}; boxes only {la} writes: {}, only {lb}: {}, linked differently: {linked}",
        only.0, only.1
    );
    finish_recording(recording, &summary, t0, a.crop.spawn)?;
    Ok(())
}
