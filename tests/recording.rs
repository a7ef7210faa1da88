//! Reads a recording back (in-memory sink) and checks it against the tracker's trace and output.

use std::collections::HashMap;

use cbmot::data::frames::MissingFrames;
use cbmot::data::input::{FrameSource, InputSpec};
use cbmot::data::results::DetectionOptions;
use cbmot::eval::nuscenes::FailureKind;
use cbmot::record::blueprint::{Eye, Focus};
use cbmot::record::{blueprint, FrameView, Recording, RunRecorder};
use cbmot::synth::{write_dataroot, SynthConfig};
use cbmot::tracker::config::{Choice, Preset, TrackerConfig};
use cbmot::tracker::trace::{DeathReason, FrameTrace, StepKind};
use cbmot::tracker::{FrameInput, OutputBox, Tracker};
use rerun::components::{LineStrip3D, Scalar, Text};
use rerun::log::{Chunk, LogMsg};
use rerun::StoreKind;

/// Rows of every non-static chunk of the recording store: entity → (frame, chunk).
fn chunks(storage: &rerun::sink::MemorySinkStorage) -> Vec<Chunk> {
    let mut out = Vec::new();
    for msg in storage.take() {
        let LogMsg::ArrowMsg(store_id, arrow_msg) = msg else { continue };
        if store_id.kind() != StoreKind::Recording {
            continue;
        }
        out.push(Chunk::from_arrow_msg(&arrow_msg).unwrap());
    }
    out
}

/// A synthetic dataroot in `dir` and its frames.
fn synth_frames(dir: &std::path::Path, cfg: SynthConfig) -> Vec<cbmot::detections::Frame> {
    write_dataroot(dir, &cfg).unwrap();
    InputSpec {
        detections: dir.join("detections.json"),
        frames: FrameSource::File(dir.join("frames.json")),
        options: DetectionOptions::default(),
        missing: MissingFrames::Error,
    }
    .load()
    .unwrap()
    .frames
}

fn frames_of(c: &Chunk) -> Vec<i64> {
    c.timelines().get(&"frame".into()).map(|tc| tc.times_raw().to_vec()).unwrap_or_default()
}

#[test]
fn recording_agrees_with_trace_and_output() {
    let dir = tempfile::tempdir().unwrap();
    let frames =
        synth_frames(dir.path(), SynthConfig { seed: 5, scenes: 2, frames: 14, objects: 20, ..Default::default() });

    let cfg = TrackerConfig::preset(Preset::Cbmot);
    let mut run = RunRecorder::new("cbmot", 10_000);
    let (recording, storage) =
        Recording::memory("test", &blueprint::replay(&run.paths, Eye::EGO_50M, &Focus::default())).unwrap();
    run.begin(recording.stream()).unwrap();
    let mut tracker = Tracker::new(cfg);
    let mut traces: Vec<FrameTrace> = Vec::new();
    let mut outputs: Vec<Vec<OutputBox>> = Vec::new();
    let mut scene = 0u32;
    for (i, f) in frames.iter().enumerate() {
        if f.first && i > 0 {
            scene += 1;
        }
        let mut tr = FrameTrace::default();
        let out = tracker.step(FrameInput::from_frame(i, f), Some(&mut tr));
        recording.set_time(i as i64, f.timestamp);
        let name = format!("scene-{scene}");
        run.frame(
            recording.stream(),
            &FrameView {
                frame_index: i as i64,
                timestamp: f.timestamp,
                scene_index: scene,
                scene: &name,
                frame: f,
                trace: &tr,
                out: &out,
                ego: None,
                gt: None,
                events: None,
                fusion: None,
                lidar: None,
            },
        )
        .unwrap();
        traces.push(tr);
        outputs.push(out);
    }
    run.finish(recording.stream()).unwrap();
    recording.properties("# cbmot test\nconfig here").unwrap();
    recording.stream().flush_blocking().unwrap();
    let all = chunks(&storage);
    drop(recording);

    // 1. Score series: a tracklet matched several times, in the second scene.
    let (sf, tid) = traces
        .iter()
        .enumerate()
        .filter(|(i, _)| frames[*i].scene == "scene-1" || *i >= 14)
        .flat_map(|(i, t)| t.alive().filter(|s| s.hits >= 4).map(move |s| (i, s.id)))
        .next()
        .expect("a tracklet matched four times");
    let _ = sf;
    let path = format!("cbmot/scores/scene-1/T{tid}");
    let mut series: Vec<(i64, f64)> = Vec::new();
    for c in all.iter().filter(|c| c.entity_path().to_string().trim_start_matches('/') == path && !c.is_static()) {
        let comp = rerun::Scalars::descriptor_scalars().component;
        for (f, v) in frames_of(c).iter().zip(c.iter_component::<Scalar>(comp)) {
            if let Some(x) = v.first() {
                series.push((*f, x.0 .0));
            }
        }
    }
    series.sort_by_key(|p| p.0);
    let expected: Vec<(i64, f64)> = traces
        .iter()
        .enumerate()
        .filter(|(i, _)| *i >= 14)
        .filter_map(|(i, t)| t.alive().find(|s| s.id == tid).map(|s| (i as i64, s.c_new)))
        .collect();
    assert!(expected.len() >= 4);
    assert_eq!(series, expected, "score series of T{tid}");
    // …and where it is written, the series equals the written tracking_score.
    for (f, v) in &series {
        if let Some(b) = outputs[*f as usize].iter().find(|b| b.id == tid) {
            assert_eq!(b.score, *v);
        }
    }

    // 2. Match lines: one strip per match of the trace, starting at the detection's centre.
    let mut strips: HashMap<i64, Vec<Vec<[f32; 3]>>> = HashMap::new();
    for c in all.iter().filter(|c| c.entity_path().to_string().trim_start_matches('/') == "cbmot/world/matches") {
        let comp = rerun::LineStrips3D::descriptor_strips().component;
        for (f, v) in frames_of(c).iter().zip(c.iter_component::<LineStrip3D>(comp)) {
            strips.insert(*f, v.iter().map(|s| s.0.iter().map(|p| [p.x(), p.y(), p.z()]).collect()).collect());
        }
    }
    let mut n_matches = 0;
    for (i, t) in traces.iter().enumerate() {
        let got = strips.get(&(i as i64)).map_or(0, |v| v.len());
        assert_eq!(got, t.matches as usize, "frame {i}: match lines vs trace matches");
        n_matches += got;
        // The first strip starts at its detection (relative to the scene origin).
        if let Some(first) = t.tracklets.iter().find_map(|s| match s.kind {
            StepKind::Matched { det, .. } => Some(det as usize),
            _ => None,
        }) {
            let d = frames[i].detections[first].geom.translation;
            let origin = if i < 14 {
                frames[0].detections[0].geom.translation
            } else {
                frames[14].detections[0].geom.translation
            };
            let p = strips[&(i as i64)][0][0];
            assert!((p[0] as f64 - (d[0] - origin[0])).abs() < 1e-3 && (p[1] as f64 - (d[1] - origin[1])).abs() < 1e-3);
        }
    }
    assert!(n_matches > 50);

    // 3. Deaths appear in the event log at the frame they happen.
    let log = texts(&all, "cbmot/events");
    let mut n_deaths = 0;
    for (i, t) in traces.iter().enumerate() {
        for d in t.deaths() {
            let want = format!("T{} died", d.id);
            assert!(
                log.iter().any(|(f, s)| *f == i as i64 && s.starts_with(&want)),
                "frame {i}: {want} missing from the log"
            );
            n_deaths += 1;
        }
    }
    assert!(n_deaths > 0);

    // 4. The properties document is there.
    assert!(all.iter().any(|c| c.entity_path().to_string().contains("__properties")));
}

/// Text rows of one entity, with their frames.
fn texts(all: &[Chunk], path: &str) -> Vec<(i64, String)> {
    let mut log = Vec::new();
    for c in all.iter().filter(|c| c.entity_path().to_string().trim_start_matches('/') == path) {
        let comp = rerun::TextLog::descriptor_text().component;
        for (f, v) in frames_of(c).iter().zip(c.iter_component::<Text>(comp)) {
            if let Some(t) = v.first() {
                log.push((*f, t.to_string()));
            }
        }
    }
    log
}

#[test]
fn the_fusion_step_is_recorded() {
    use cbmot::fusion::{FusionConfig, FusionTrace, Pipeline};
    use cbmot::record::FusionView;
    let dir = tempfile::tempdir().unwrap();
    let frames =
        synth_frames(dir.path(), SynthConfig { seed: 9, scenes: 1, frames: 16, objects: 15, ..Default::default() });
    let cams = cbmot::data::camera::read_camera(&dir.path().join("camera_tracks.json"), &frames).unwrap().frames;
    let cfg = TrackerConfig::preset(Preset::Cbmot);
    let fcfg = FusionConfig { star: true, ..Default::default() };
    let mut ft = Pipeline::new(&cfg, Some((&fcfg, &cams)), &frames);
    let mut run = RunRecorder::new("cbmot", 10_000);
    let (recording, storage) =
        Recording::memory("test", &blueprint::replay(&run.paths, Eye::EGO_50M, &Focus::default())).unwrap();
    run.begin(recording.stream()).unwrap();
    let (mut n_pairs, mut births, mut decisions) = (Vec::new(), Vec::new(), Vec::new());
    for (i, f) in frames.iter().enumerate() {
        let (mut tr, mut ftr) = (FrameTrace::default(), FusionTrace::default());
        let step = ft.step(i, Some(&mut tr), Some(&mut ftr));
        let (out, fused) = (step.lidar, step.fused.expect("fusing"));
        recording.set_time(i as i64, f.timestamp);
        run.frame(
            recording.stream(),
            &FrameView {
                frame_index: i as i64,
                timestamp: f.timestamp,
                scene_index: 0,
                scene: "s",
                frame: f,
                trace: &tr,
                out: &out,
                ego: None,
                gt: None,
                events: None,
                fusion: Some(FusionView { cams: &cams[i], trace: &ftr, fused: &fused }),
                lidar: None,
            },
        )
        .unwrap();
        n_pairs.push(ftr.pairs.len());
        births.extend(ftr.births.iter().map(|&b| (i as i64, b)));
        decisions.extend(ftr.merges.iter().map(|m| (i as i64, m.to_string())));
        decisions.extend(ftr.renumbered.iter().map(|r| (i as i64, r.to_string())));
    }
    run.finish(recording.stream()).unwrap();
    recording.stream().flush_blocking().unwrap();
    let all = chunks(&storage);
    drop(recording);
    // Cross-modal pair lines: one strip per accepted pair, every frame.
    let mut strips: HashMap<i64, usize> = HashMap::new();
    for c in all.iter().filter(|c| c.entity_path().to_string().trim_start_matches('/') == "cbmot/world/fusion/pairs") {
        let comp = rerun::LineStrips3D::descriptor_strips().component;
        for (f, v) in frames_of(c).iter().zip(c.iter_component::<LineStrip3D>(comp)) {
            *strips.entry(*f).or_default() += v.len();
        }
    }
    assert!(n_pairs.iter().sum::<usize>() > 10, "{n_pairs:?}");
    for (i, &n) in n_pairs.iter().enumerate() {
        assert_eq!(strips.get(&(i as i64)).copied().unwrap_or(0), n, "frame {i}");
    }
    // Fusion births in the log at their frames; fused-score series exist.
    let log = texts(&all, "cbmot/events");
    assert!(!births.is_empty());
    for (f, b) in &births {
        let want = format!("F{b} born");
        assert!(log.iter().any(|(g, t)| g == f && t.starts_with(&want)), "{want} at {f} missing");
    }
    // Every ID decision (merge, renumbering, an ID taken back among them: this synthetic scene, seed
    // 9, has one; another seed may need choosing if the generator changes) is a row of the log at
    // its frame.
    assert!(decisions.iter().any(|(_, d)| d.contains("takes back")), "{decisions:?}");
    for d in &decisions {
        assert!(log.contains(d), "{d:?} missing");
    }
    assert!(all.iter().any(|c| c.entity_path().to_string().contains("cbmot/scores/s/F")));
    for e in ["fusion/camera", "fusion/lidar", "fusion/fused"] {
        let p = format!("cbmot/world/{e}");
        assert!(all.iter().any(|c| c.entity_path().to_string().trim_start_matches('/') == p), "{p}");
    }
}

#[test]
fn a_recording_dropped_before_finish_leaves_no_file() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x.rrd");
    let p = cbmot::record::layout::Paths::new("r");
    let rec = Recording::create(&out, "t", &blueprint::replay(&p, Eye::EGO_50M, &Focus::default())).unwrap();
    rec.set_time(0, 1.0);
    rec.stream().log("r/events", &rerun::TextLog::new("hello")).unwrap();
    drop(rec);
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0, "no .rrd and no .partial");
    let rec = Recording::create(&out, "t", &blueprint::replay(&p, Eye::EGO_50M, &Focus::default())).unwrap();
    rec.stream().log("r/events", &rerun::TextLog::new("hello")).unwrap();
    assert_eq!(rec.finish().unwrap().as_deref(), Some(out.as_path()));
    assert!(out.metadata().unwrap().len() > 100);
    assert!(!dir.path().join("x.rrd.partial").exists());
}

/// A `cbmot replay` / `cbmot compare` command recorded in memory: the recording's chunks and the
/// blueprint's chunks.
fn record_cli(args: &[&str]) -> (Vec<Chunk>, Vec<Chunk>) {
    use clap::Parser;
    let cli = cbmot::cli::Cli::try_parse_from(["cbmot"].iter().chain(args)).unwrap();
    let mut storage = None;
    let open = |name: &str, bp: &blueprint::Blueprint| -> anyhow::Result<Recording> {
        let (r, s) = Recording::memory(name, bp)?;
        storage = Some(s);
        Ok(r)
    };
    let (rec, _) = match cli.command {
        cbmot::cli::Command::Replay(a) => cbmot::cli::replay::record(&a, open).unwrap(),
        cbmot::cli::Command::Compare(a) => cbmot::cli::compare::record(&a, open).unwrap(),
        _ => panic!("replay or compare"),
    };
    rec.stream().flush_blocking().unwrap();
    let msgs = storage.unwrap().take();
    drop(rec);
    let (mut data, mut bp) = (Vec::new(), Vec::new());
    for msg in msgs {
        let LogMsg::ArrowMsg(store_id, arrow_msg) = msg else { continue };
        let c = Chunk::from_arrow_msg(&arrow_msg).unwrap();
        match store_id.kind() {
            StoreKind::Recording => data.push(c),
            StoreKind::Blueprint => bp.push(c),
        }
    }
    (data, bp)
}

fn path_of(c: &Chunk) -> String {
    c.entity_path().to_string().trim_start_matches('/').to_string()
}

/// Component values of `field` (texts or scalars) per frame, for one entity.
fn field_texts(all: &[Chunk], path: &str, field: &'static str) -> HashMap<i64, Vec<String>> {
    let mut out = HashMap::new();
    for c in all.iter().filter(|c| path_of(c) == path) {
        for (f, v) in frames_of(c).iter().zip(c.iter_component::<Text>(field.into())) {
            out.insert(*f, v.iter().map(|t| t.to_string()).collect());
        }
    }
    out
}

fn field_scalars(all: &[Chunk], path: &str, field: &'static str) -> HashMap<i64, Vec<f64>> {
    let mut out: HashMap<i64, Vec<f64>> = HashMap::new();
    for c in all.iter().filter(|c| path_of(c) == path) {
        for (f, v) in frames_of(c).iter().zip(c.iter_component::<Scalar>(field.into())) {
            out.entry(*f).or_default().extend(v.iter().map(|x| x.0 .0));
        }
    }
    out
}

/// The blueprint's views: path `view/<id>` → (class, name), and the property entities below.
fn views(bp: &[Chunk]) -> (HashMap<String, (String, String)>, Vec<String>) {
    let mut views = HashMap::new();
    let mut props = Vec::new();
    for c in bp {
        let p = path_of(c);
        if !p.starts_with("view/") {
            continue;
        }
        if p.matches('/').count() == 1 {
            let class = c
                .iter_component::<rerun::external::re_sdk_types::blueprint::components::ViewClass>(
                    rerun::external::re_sdk_types::blueprint::archetypes::ViewBlueprint::descriptor_class_identifier()
                        .component,
                )
                .next()
                .and_then(|v| v.first().map(|x| x.0.to_string()))
                .unwrap_or_default();
            let name = c
                .iter_component::<rerun::components::Name>(
                    rerun::external::re_sdk_types::blueprint::archetypes::ViewBlueprint::descriptor_display_name()
                        .component,
                )
                .next()
                .and_then(|v| v.first().map(|x| x.to_string()))
                .unwrap_or_default();
            views.insert(p, (class, name));
        } else {
            props.push(p);
        }
    }
    (views, props)
}

#[test]
fn the_demo_replay_opens_framed_with_readable_scores_and_state_on_click() {
    let (all, bp) = record_cli(&["replay", "--scene", "synth-0001"]);
    let (views, props) = views(&bp);
    // Every 3D view has an eye; the windowed score views a time window and a score axis.
    let n3d = views.values().filter(|(c, _)| c == "3D").count();
    assert_eq!(n3d, 1);
    for (path, (class, name)) in &views {
        let has = |a: &str| props.contains(&format!("{path}/{a}"));
        if class == "3D" {
            assert!(has("EyeControls3D"), "{name}: no eye");
        }
        if class == "TimeSeries" && name.contains("window") {
            assert!(has("VisibleTimeRanges") && has("ScalarAxis") && has("PlotLegend"), "{name}");
        }
        if name.contains("whole timeline") {
            assert!(!has("VisibleTimeRanges"), "{name} must show the whole timeline");
        }
    }
    assert!(views.values().any(|(_, n)| n.contains("whole timeline")));
    assert!(views.values().any(|(c, n)| c == "TimeSeries" && n.contains("window")));

    // Tracklet boxes carry their fields, one per instance: id, c equal to the written label.
    let ids = field_texts(&all, "cbmot/world/tracklets", "cbmot.Tracklet:id");
    let cs = field_scalars(&all, "cbmot/world/tracklets", "cbmot.Tracklet:c");
    let labels = field_texts(&all, "cbmot/world/tracklets", rerun::Boxes3D::descriptor_labels().component.as_str());
    let mut n = 0;
    for (f, l) in &labels {
        assert_eq!(ids[f].len(), l.len(), "frame {f}: one id per box");
        assert_eq!(cs[f].len(), l.len(), "frame {f}: one c per box");
        for ((id, c), label) in ids[f].iter().zip(&cs[f]).zip(l) {
            assert_eq!(label, &format!("{id} c={c:.2}"), "frame {f}");
            n += 1;
        }
    }
    assert!(n > 100, "{n} boxes");
    assert!(!field_texts(&all, "cbmot/world/tracklets", "cbmot.Tracklet:state").is_empty(), "state");
    for field in [
        "cbmot.Tracklet:c_hat",
        "cbmot.Tracklet:s",
        "cbmot.Tracklet:age",
        "cbmot.Tracklet:hits",
        "cbmot.Tracklet:misses",
        "cbmot.Tracklet:active_counter",
        "cbmot.Tracklet:active",
        "cbmot.Tracklet:matched_detection",
        "cbmot.Tracklet:cost",
    ] {
        assert!(!field_scalars(&all, "cbmot/world/tracklets", field).is_empty(), "{field}");
    }
    for (path, field) in [
        ("cbmot/world/detections", "taken_by"),
        ("cbmot/world/inactive", "id"),
        ("cbmot/world/births", "birth"),
        ("cbmot/world/deaths", "death"),
        ("cbmot/world/matches", "tracklet"),
        ("cbmot/world/eval/ids", "gt_id"),
        ("cbmot/world/eval/fp", "tracker_ids"),
    ] {
        // Field components are named `<archetype>:<field>` (e.g. cbmot.Detection:taken_by).
        let has = |c: &Chunk| c.component_descriptors().any(|d| d.component.as_str().ends_with(&format!(":{field}")));
        assert!(all.iter().any(|c| path_of(c) == path && has(c)), "{path}: {field}");
    }
}

#[test]
fn every_written_score_is_in_a_series_and_the_failure_log_is_the_evaluations() {
    use cbmot::cli::session::{CropArgs, Session};
    let (all, _) = record_cli(&["replay", "--scene", "synth-0000", "--max-series", "5"]);
    // The same session, tracked and evaluated independently of the recorder.
    let cli = <cbmot::cli::Cli as clap::Parser>::try_parse_from(["cbmot", "replay", "--scene", "synth-0000"]).unwrap();
    let cbmot::cli::Command::Replay(a) = cli.command else { panic!() };
    let crop: CropArgs = a.crop.clone();
    let cfg = TrackerConfig::preset(Preset::Cbmot);
    let session = Session::load(&a.input, &crop.plain(), &cfg).unwrap();
    let outputs = cbmot::tracker::run(&cfg, &session.frames, None);
    let ev = session.evaluate(&cfg, None, &CUT).unwrap().unwrap();

    // Every written box's score: in its tracklet's series at that frame, or in its class's
    // batched series (--max-series 5 forces most tracklets there).
    let mut own: HashMap<(u32, i64), f64> = HashMap::new();
    let mut batched: HashMap<(String, i64), Vec<f64>> = HashMap::new();
    // The viewer wants the same number of scalars in every row of a series (else it flags the
    // view with a warning and leaves points out): the row widths of each batched series.
    let mut widths: HashMap<String, std::collections::BTreeSet<usize>> = HashMap::new();
    for c in &all {
        let p = path_of(c);
        let comp = rerun::Scalars::descriptor_scalars().component;
        if let Some(rest) = p.strip_prefix("cbmot/scores/synth-0000/") {
            if let Some(class) = rest.strip_prefix("short/") {
                for (f, v) in frames_of(c).iter().zip(c.iter_component::<Scalar>(comp)) {
                    widths.entry(class.to_string()).or_default().insert(v.len());
                    batched.entry((class.to_string(), *f)).or_default().extend(v.iter().map(|x| x.0 .0));
                }
            } else if let Some(id) = rest.strip_prefix('T').and_then(|r| r.parse::<u32>().ok()) {
                for (f, v) in frames_of(c).iter().zip(c.iter_component::<Scalar>(comp)) {
                    if let Some(x) = v.first() {
                        own.insert((id, *f), x.0 .0);
                    }
                }
            }
        }
    }
    let (mut n_own, mut n_batched) = (0, 0);
    for (i, out) in outputs.iter().enumerate() {
        for b in out {
            if own.get(&(b.id, i as i64)) == Some(&b.score) {
                n_own += 1;
            } else if batched.get(&(b.class.name().to_string(), i as i64)).is_some_and(|v| v.contains(&b.score)) {
                n_batched += 1;
            } else {
                panic!("frame {i}: T{} c={} is in no series", b.id, b.score);
            }
        }
    }
    assert!(n_own > 0 && n_batched > 0, "{n_own} in own series, {n_batched} batched");
    for (class, w) in &widths {
        assert_eq!(w.len(), 1, "short/{class}: rows of {w:?} scalars");
    }
    // NaN pads the rows; nothing else is batched that was not written.
    let written: usize = batched.values().map(|v| v.iter().filter(|x| !x.is_nan()).count()).sum();
    assert_eq!(written, n_batched, "batched scores besides the written boxes");

    // The failure log: one row per ID switch, false positive and miss of the evaluation, at
    // the frame it happens.
    let log = texts(&all, "cbmot/failures");
    let mut want: Vec<(i64, String)> = Vec::new();
    for (i, k) in session.gt_of.iter().enumerate() {
        for e in &ev.events[k.unwrap()].events {
            if cbmot::record::run::LISTED_FAILURES.contains(&e.kind) {
                let th = ev.thresholds.iter().find(|t| t.0 == e.class).map(|t| t.1);
                want.push((
                    i as i64,
                    cbmot::record::run::failure_text(e, th, "T", cbmot::record::layout::ClassNames::NuScenes),
                ));
            }
        }
    }
    let mut got = log.clone();
    got.sort();
    want.sort();
    assert!(want.len() > 10, "{} failure events", want.len());
    assert_eq!(got, want);
}

/// The query expressions of the focus scores view.
fn focus_contents(bp: &[Chunk]) -> Vec<String> {
    let (views, _) = views(bp);
    let focus_view = views.iter().find(|(_, (c, n))| c == "TimeSeries" && n.contains("focus")).expect("focus view").0;
    bp.iter()
        .filter(|c| path_of(c) == format!("{focus_view}/ViewContents"))
        .flat_map(|c| {
            c.iter_component::<rerun::external::re_sdk_types::blueprint::components::QueryExpression>(
                rerun::external::re_sdk_types::blueprint::archetypes::ViewContents::descriptor_query().component,
            )
            .flat_map(|v| v.iter().map(|q| q.0.to_string()).collect::<Vec<_>>())
            .collect::<Vec<_>>()
        })
        .collect()
}

#[test]
fn a_focus_puts_the_tracklets_first() {
    let (all, bp) = record_cli(&["replay", "--scene", "synth-0002", "--focus", "T3,T5"]);
    // The focus scores view: the two tracklets' series alone.
    assert_eq!(focus_contents(&bp), vec!["+ /cbmot/scores/synth-0002/T3/**", "+ /cbmot/scores/synth-0002/T5/**"]);
    let (views, _) = views(&bp);
    assert!(views.values().any(|(c, n)| c == "TextLog" && n.contains("focus events")));
    // Both have a series, trails are drawn, and the focus events name only them.
    for id in [3, 5] {
        let p = format!("cbmot/scores/synth-0002/T{id}");
        assert!(all.iter().any(|c| path_of(c) == p && !c.is_static()), "{p}");
    }
    assert!(all.iter().any(|c| path_of(c) == "cbmot/world/focus/trails"));
    let ev = texts(&all, "cbmot/focus/events");
    assert!(!ev.is_empty());
    for (_, t) in &ev {
        assert!(t.contains("T3") || t.contains("T5"), "{t}");
    }
}

#[test]
fn compare_logs_the_differing_writes_and_both_views_share_an_eye() {
    // synth-0001 frames 0..20: 8 boxes the two runs link differently.
    let (all, bp) = record_cli(&["compare", "--scene", "synth-0001", "--frame-range", "0..20"]);
    let (views, props) = views(&bp);
    let eyes: Vec<Vec<f32>> = bp
        .iter()
        .filter(|c| props.contains(&path_of(c)) && path_of(c).ends_with("/EyeControls3D"))
        .flat_map(|c| {
            c.iter_component::<rerun::components::Position3D>(
                rerun::external::re_sdk_types::blueprint::archetypes::EyeControls3D::descriptor_position().component,
            )
            .flat_map(|v| v.iter().map(|p| vec![p.x(), p.y(), p.z()]).collect::<Vec<_>>())
            .collect::<Vec<_>>()
        })
        .collect();
    assert_eq!(views.values().filter(|(c, _)| c == "3D").count(), 2);
    assert_eq!(eyes.len(), 2);
    assert_eq!(eyes[0], eyes[1]);
    // The log names the differing writes; its rows per frame equal the count series.
    let log = texts(&all, "diff/log");
    assert!(!log.is_empty());
    let mut per_frame: HashMap<i64, usize> = HashMap::new();
    for (f, _) in &log {
        *per_frame.entry(*f).or_default() += 1;
    }
    let mut counts: HashMap<i64, f64> = HashMap::new();
    for p in ["diff/only_count-based", "diff/only_cbmot", "diff/linked_differently"] {
        for (f, v) in field_scalars(&all, p, rerun::Scalars::descriptor_scalars().component.as_str()) {
            *counts.entry(f).or_default() += v.iter().sum::<f64>();
        }
    }
    for (f, n) in counts {
        assert_eq!(per_frame.get(&f).copied().unwrap_or(0) as f64, n, "frame {f}");
    }
}

/// A compare crop sees the frames before its window: a box at the window's first frame that
/// continues different tracks in the two runs is linked differently there too (the crop
/// 25..31 of synth-0000 once reported none, as if both runs started at #25).
#[test]
fn a_compare_crop_logs_the_differing_writes_the_whole_run_logs_in_its_window() {
    let rows = |range: &[&str]| {
        let (all, _) = record_cli(&[&["compare", "--scene", "synth-0000"], range].concat());
        let mut r: Vec<(i64, String)> =
            texts(&all, "diff/log").into_iter().filter(|(f, _)| (25..31).contains(f)).collect();
        r.sort();
        r
    };
    let whole = rows(&[]);
    assert!(whole.iter().any(|(f, t)| *f == 25 && t.contains("linked differently")), "{whole:?}");
    assert_eq!(rows(&["--frame-range", "25..31"]), whole);
}

#[test]
fn bad_focus_failure_and_threshold_are_errors_before_any_file() {
    use clap::Parser;
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x.rrd");
    for (args, msg) in [
        (vec!["--scene", "synth-0000", "--focus", "T9999"], "no tracklet T9999"),
        (vec!["--failure", "100000"], "the list has"),
        (vec!["--threshold", "inf"], "a finite number"),
        (vec!["--focus", "x17"], "expected tracklet ids"),
        (vec!["--scene", "synth-0000", "--focus", "F5"], "they need --fusion"),
        (vec!["--fusion", "confidence", "--scene", "synth-0000", "--focus", "F9999"], "no common ID F9999"),
    ] {
        let mut full = vec!["cbmot", "replay", "--out", out.to_str().unwrap()];
        full.extend(args);
        let cli = cbmot::cli::Cli::try_parse_from(&full).unwrap();
        let cbmot::cli::Command::Replay(a) = cli.command else { panic!() };
        let err = cbmot::cli::replay::run(a).unwrap_err().to_string();
        assert!(err.contains(msg), "{full:?}: {err}");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0, "{full:?} wrote a file");
    }
}

/// `cbmot failures`' list holds every counted event once: its counts are the evaluation's.
fn failure_counts_equal_the_evaluations(args: &[&str]) {
    use clap::Parser;
    let mut full = vec!["cbmot", "replay"];
    full.extend(args);
    let cli = cbmot::cli::Cli::try_parse_from(&full).unwrap();
    let cbmot::cli::Command::Replay(a) = cli.command else { panic!() };
    let cfg = a.tracker.config_for(Preset::Cbmot, &a.input).unwrap();
    let session = cbmot::cli::session::Session::load(&a.input, &a.crop.plain(), &cfg).unwrap();
    let ev = session.evaluate(&cfg, None, &CUT).unwrap().unwrap();
    let cases = session.cases(&ev);
    let counts = cbmot::eval::failures::event_counts(&cases);
    assert!(counts.0 > 0 && counts.1 > 0 && counts.2 > 0, "{counts:?}");
    assert_eq!(Some(counts), ev.counts, "{}", ev.name);
    // Ranked: ID switches, then false positives by falling score, then runs of misses by length.
    let kinds: Vec<_> = cases.iter().map(|c| c.kind).collect();
    let mut sorted = kinds.clone();
    sorted.sort();
    assert_eq!(kinds, sorted);
    let fp: Vec<f64> =
        cases.iter().filter(|c| c.kind == cbmot::eval::failures::CaseKind::Fp).map(|c| c.score.unwrap()).collect();
    assert!(fp.windows(2).all(|w| w[0] >= w[1]));
    nearest_agrees_with_the_evaluations_pairs(ev.name, &cases);
}

/// Each row's nearest box, measured from the session's boxes apart from the evaluation: a
/// switch's pair is one the evaluation matched (nuScenes: its own centre distance, within 2 m;
/// KITTI: 3D IoU at least the 0.25 it matched with), and most false positives and misses have
/// a box of their class in the frame to be measured against.
fn nearest_agrees_with_the_evaluations_pairs(name: &str, cases: &[cbmot::eval::failures::Case]) {
    use cbmot::eval::failures::CaseKind;
    for c in cases.iter().filter(|c| c.kind == CaseKind::Ids) {
        let n = c.nearest.as_ref().unwrap_or_else(|| panic!("{}: no pair measured", c.key("T")));
        assert_eq!(n.id, format!("T{}", c.tracker_ids.last().unwrap()));
        match name {
            "nuScenes" => {
                let d = c.distance.unwrap();
                assert!(
                    (n.distance - d).abs() < 1e-6 && d <= 2.0,
                    "{}: {} vs the evaluation's {d}",
                    c.key("T"),
                    n.distance
                );
            }
            _ => assert!(n.iou.unwrap() >= 0.25 - 1e-6, "{}: IoU {:?}", c.key("T"), n.iou),
        }
    }
    for kind in [CaseKind::Fp, CaseKind::Fn] {
        let of: Vec<_> = cases.iter().filter(|c| c.kind == kind).collect();
        let measured = of
            .iter()
            .filter(|c| {
                c.nearest
                    .as_ref()
                    .is_some_and(|n| n.distance.is_finite() && n.iou.is_some_and(|v| (0.0..=1.0).contains(&v)))
            })
            .count();
        assert!(measured * 2 > of.len(), "{kind:?}: {measured} of {} measured", of.len());
    }
}

#[test]
fn failure_counts_equal_the_nuscenes_evaluations_on_the_demo() {
    failure_counts_equal_the_evaluations(&[]);
}

/// The KITTI root of the shared data, when CBMOT_SHARED_DATA points there.
fn shared_kitti() -> Option<String> {
    let root = std::env::var_os("CBMOT_SHARED_DATA")?;
    Some(std::path::Path::new(&root).join("kitti").to_str()?.to_string())
}

#[test]
fn failure_counts_equal_the_kitti_evaluations_on_the_val_split() {
    let Some(kitti) = shared_kitti() else { return };
    failure_counts_equal_the_evaluations(&["--kitti", &kitti, "--score-transform", "sigmoid"]);
}

/// The kind of a switch, on cases whose story the recordings tell apart from this code (docs/
/// debugging.md): on KITTI val the default tracker's 0008 car is taken by a new tracklet at #3
/// while T17 is no longer written (a re-birth); AB3DMOT's two pedestrians in 0014 exchange
/// tracks at #26, each previous track now on the other object (a swap).
#[test]
fn a_switch_is_named_by_what_became_of_its_previous_track() {
    use cbmot::eval::failures::SwitchKind;
    let Some(kitti) = shared_kitti() else { return };
    let kind = |extra: &[&str], key: &str| {
        let cli = <cbmot::cli::Cli as clap::Parser>::try_parse_from(
            [&["cbmot", "replay", "--kitti", &kitti], extra].concat(),
        )
        .unwrap();
        let cbmot::cli::Command::Replay(a) = cli.command else { panic!() };
        let (session, ev) = evaluated_session(&a);
        session.cases(&ev).into_iter().find(|c| c.key("T") == key).unwrap_or_else(|| panic!("{key}")).switch
    };
    assert_eq!(kind(&[], "ids/0008/3/0008:5/T17-T20"), Some(SwitchKind::Rebirth));
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ab3dmot");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_cbmot"))
        .args(["track", "-q", "--kitti", &kitti, "--preset", "ab3dmot", "--kitti-out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let results = out.to_str().unwrap();
    for key in ["ids/0014/26/0014:2/T6-T7", "ids/0014/26/0014:1/T7-T6"] {
        assert_eq!(kind(&["--results", results], key), Some(SwitchKind::Swap), "{key}");
    }
}

/// A crop draws the association gate around each focused prediction: a ring of the class's
/// radius centred on the tracklet's predicted position, and every match of a focused tracklet
/// costs (metres, the centre metric) no more than that radius.
#[test]
fn a_crop_draws_each_focused_gate_around_its_prediction() {
    let (all, _) = record_cli(&["replay", "--failure", "ids/synth-0000/10/26802afab0a743f2010bceb7a84669b0/T16-T33"]);
    let car = TrackerConfig::preset(Preset::Cbmot)
        .distance_gates()
        .into_iter()
        .find(|g| g.0 == cbmot::detections::Class::Car)
        .unwrap()
        .1;
    let label = rerun::LineStrips3D::descriptor_labels().component.as_str();
    let labels = field_texts(&all, "cbmot/world/focus/gates", label);
    let predicted = positions_at(&all, "cbmot/world/predicted");
    let predicted_ids =
        field_texts(&all, "cbmot/world/predicted", rerun::Points3D::descriptor_labels().component.as_str());
    let mut strips: HashMap<i64, Vec<Vec<[f32; 3]>>> = HashMap::new();
    for c in all.iter().filter(|c| path_of(c) == "cbmot/world/focus/gates") {
        let comp = rerun::LineStrips3D::descriptor_strips().component;
        for (f, v) in frames_of(c).iter().zip(c.iter_component::<LineStrip3D>(comp)) {
            strips.insert(*f, v.iter().map(|s| s.0.iter().map(|p| [p.x(), p.y(), p.z()]).collect()).collect());
        }
    }
    let mut rings = 0;
    for (f, ls) in &labels {
        for (l, strip) in ls.iter().zip(&strips[f]) {
            let (id, r) = l.split_once(" gate ").unwrap();
            let r: f64 = r.trim_end_matches(" m").parse().unwrap();
            assert!((r - car).abs() < 0.05, "{l}: the car gate is {car}");
            let k = predicted_ids[f].iter().position(|p| p == &format!("{id} predicted")).unwrap();
            let c = predicted[f][k];
            for p in strip {
                let d = ((p[0] - c[0]) as f64).hypot((p[1] - c[1]) as f64);
                assert!((d - car).abs() < 1e-3, "frame {f} {l}: a ring point {d} m from the prediction");
                assert_eq!(p[2], c[2], "frame {f} {l}: the ring at the prediction's height");
            }
            rings += 1;
        }
    }
    assert!(rings > 10, "{rings} rings");
    let matches = field_texts(&all, "cbmot/world/matches", rerun::LineStrips3D::descriptor_labels().component.as_str());
    let mut checked = 0;
    for l in matches.values().flatten() {
        let (id, cost) = l.split_once(' ').unwrap();
        if id == "T16" || id == "T33" {
            assert!(cost.parse::<f64>().unwrap() <= car + 1e-9, "{l}");
            checked += 1;
        }
    }
    assert!(checked > 5, "{checked} focused matches");
}

/// Every component value of `field` on `path`, static or not.
fn all_texts(all: &[Chunk], path: &str, field: &'static str) -> Vec<String> {
    let chunks = all.iter().filter(|c| path_of(c) == path);
    chunks
        .flat_map(|c| {
            c.iter_component::<Text>(field.into())
                .flat_map(|v| v.iter().map(|t| t.to_string()).collect::<Vec<_>>())
                .collect::<Vec<_>>()
        })
        .collect()
}

/// The colours `field` holds on `path`, as the legend writes them (`#rrggbb`).
fn colours(all: &[Chunk], path: &str, field: &'static str) -> std::collections::HashSet<String> {
    let chunks = all.iter().filter(|c| path_of(c) == path);
    chunks
        .flat_map(|c| {
            c.iter_component::<rerun::components::Color>(field.into())
                .flat_map(|v| {
                    v.iter()
                        .map(|x| {
                            let [r, g, b, _] = x.0.to_array();
                            format!("#{r:02x}{g:02x}{b:02x}")
                        })
                        .collect::<Vec<_>>()
                })
                .collect::<Vec<_>>()
        })
        .collect()
}

/// The "colours" tab says what the 3D view draws in which colour: the colours of the GT boxes and
/// of the failure markers as recorded are the ones its lines name; a results replay's legend
/// names no tracker decision, a tracker's does.
#[test]
fn the_colour_legend_names_the_colours_the_recording_draws() {
    let (all, bp) = record_cli(&["replay", "--scene", "synth-0000"]);
    let legend = all_texts(&all, "cbmot/legend", rerun::TextDocument::descriptor_text().component.as_str()).join("\n");
    let line = |what: &str| {
        legend.lines().find(|l| l.contains(what)).unwrap_or_else(|| panic!("{what}: {legend}")).to_string()
    };
    let gt = colours(&all, "cbmot/world/gt", rerun::Boxes3D::descriptor_colors().component.as_str());
    assert_eq!(gt.len(), 1, "{gt:?}");
    assert!(line("ground truth").contains(gt.iter().next().unwrap()));
    for (kind, what) in [("ids", "ID switch"), ("fp", "false positive"), ("fn", "miss")] {
        let field: &'static str = rerun::Points3D::descriptor_colors().component.as_str();
        let c = colours(&all, &format!("cbmot/world/eval/{kind}"), field);
        assert_eq!(c.len(), 1, "{kind}: {c:?}");
        let spheres = line("**spheres**");
        let at = spheres.find(what).unwrap();
        assert!(spheres[at..].starts_with(&format!("{what} `{}`", c.iter().next().unwrap())), "{kind}: {spheres}");
    }
    assert!(legend.contains("matches"));
    let (views, _) = views(&bp);
    assert!(views.values().any(|(c, n)| c == "TextDocument" && n == "colours"));
    let dir = tempfile::tempdir().unwrap();
    let file = foreign_results(dir.path(), Preset::CountBased, false);
    let (all, _) =
        record_cli(&["replay", "--results", file.to_str().unwrap(), "--scene", "synth-0000", "--label", "cbmot"]);
    let legend = all_texts(&all, "cbmot/legend", rerun::TextDocument::descriptor_text().component.as_str()).join("\n");
    assert!(
        legend.contains("the results file's boxes") && !legend.contains("matches") && !legend.contains("death"),
        "{legend}"
    );
}

/// `--failure N` reads the input once and crops the recorded session from the whole one: the
/// same session as loading the input again for the crop it chose.
fn failure_crop_equals_a_fresh_load(args: &[&str], scenes: &[&str]) {
    use clap::Parser;
    let parse = |extra: &[&str]| {
        let mut full = vec!["cbmot", "replay"];
        full.extend(args);
        full.extend(extra);
        let cbmot::cli::Command::Replay(a) = cbmot::cli::Cli::try_parse_from(&full).unwrap().command else { panic!() };
        a
    };
    // The list ranked over the user's --scene selection (all scenes when none).
    let a = parse(&[scenes, &["--failure", "3"]].concat());
    let cfg = a.tracker.config_for(Preset::Cbmot, &a.input).unwrap();
    let p = cbmot::cli::session::prepare(&a.input, &a.crop, &cfg, &a.fusion, None).unwrap();
    let s = &p.session;
    assert_eq!(s.scene_names.len(), 1);
    let rec: Vec<usize> = s.scene_of.iter().zip(&s.recorded).filter(|(_, &r)| r).map(|(x, _)| x.1).collect();
    let range = format!("{}..{}", rec[0], rec[rec.len() - 1] + 1);
    let b = parse(&["--scene", &s.scene_names[0], "--frame-range", &range]);
    let fresh = cbmot::cli::session::Session::load(&b.input, &b.crop.plain(), &cfg).unwrap();
    let tokens = |s: &cbmot::cli::session::Session| s.frames.iter().map(|f| f.token.clone()).collect::<Vec<_>>();
    assert_eq!(tokens(s), tokens(&fresh));
    assert_eq!(
        s.frames.iter().map(|f| f.detections.len()).sum::<usize>(),
        fresh.frames.iter().map(|f| f.detections.len()).sum::<usize>()
    );
    assert_eq!(
        (&s.scene_of, &s.recorded, &s.gt_of, &s.inputs),
        (&fresh.scene_of, &fresh.recorded, &fresh.gt_of, &fresh.inputs)
    );
    assert!(s.gt.as_ref().is_some_and(|g| !g.samples.is_empty()));
    assert!(s.gt == fresh.gt, "the same ground truth");
    // With fusion, the camera tracklets cropped from the ranked list's are a fresh read's.
    let fcfg = a.fusion.config(None).unwrap();
    let cams = b.fusion.cameras_of(&fcfg, &b.input, &fresh.frames, &fresh.elsewhere).unwrap();
    match fcfg {
        Some(_) => assert!(p.cams.as_ref() == Some(&cams) && cams.iter().any(|c| !c.is_empty())),
        None => assert!(p.cams.is_none()),
    }
}

#[test]
fn a_failure_crop_equals_a_fresh_load_on_the_demo() {
    failure_crop_equals_a_fresh_load(&[], &[]);
    failure_crop_equals_a_fresh_load(&["--fusion", "confidence", "--star"], &[]);
    failure_crop_equals_a_fresh_load(&["--fusion", "confidence"], &["--scene", "synth-0001", "--scene", "synth-0002"]);
}

#[test]
fn a_failure_crop_equals_a_fresh_load_on_kitti() {
    let Some(kitti) = shared_kitti() else { return };
    failure_crop_equals_a_fresh_load(&["--kitti", &kitti, "--score-transform", "sigmoid"], &[]);
}

/// With fusion the failure list's IDs are common IDs: `--failure N` focuses on the LIDAR
/// tracklets behind them (found here from the fusion trace), not on the tracklets that happen
/// to have the same numbers.
#[test]
fn a_fused_failure_focuses_on_the_lidar_tracklets_behind_its_ids() {
    use clap::Parser;
    let args = ["cbmot", "replay", "--fusion", "confidence", "--star", "--failure", "2"];
    let cbmot::cli::Command::Replay(a) = cbmot::cli::Cli::try_parse_from(args).unwrap().command else { panic!() };
    let cfg = a.tracker.config_for(Preset::Cbmot, &a.input).unwrap();
    let p = cbmot::cli::session::prepare(&a.input, &a.crop, &cfg, &a.fusion, None).unwrap();
    let case = p.case.unwrap();
    // The case's two common IDs: "fused ids F94 (LIDAR tracklet T135), F137 (…)".
    let list = case.split("fused ids ").nth(1).unwrap();
    let ids: Vec<u32> =
        list.split(", F").map(|s| s.trim_start_matches('F').split(' ').next().unwrap().parse().unwrap()).collect();
    let frame: usize = case.split(" frame ").nth(1).unwrap().split(' ').next().unwrap().parse().unwrap();
    // The fused output of the recorded scene: which LIDAR tracklet wrote each common ID when.
    let s = &p.session;
    let fcfg = a.fusion.config(None).unwrap().unwrap();
    let cams = a.fusion.cameras_of(&Some(fcfg.clone()), &a.input, &s.frames, &s.elsewhere).unwrap();
    let mut pipe = cbmot::fusion::Pipeline::new(&cfg, Some((&fcfg, &cams)), &s.frames);
    let mut writer: Vec<HashMap<u32, Option<u32>>> = Vec::new();
    for i in 0..s.frames.len() {
        let fused = pipe.step(i, None, None).fused.unwrap();
        writer.push(
            fused
                .iter()
                .map(|b| match b.origin {
                    cbmot::fusion::Origin::Fused { track, .. } | cbmot::fusion::Origin::Lidar { track } => {
                        (b.id, Some(track))
                    }
                    cbmot::fusion::Origin::Camera { .. } => (b.id, None),
                })
                .collect(),
        );
    }
    let at = s.scene_of.iter().position(|x| x.1 == frame).unwrap();
    let new = writer[at][&ids[1]];
    let old = (0..at).rev().find_map(|k| writer[k].get(&ids[0]).copied()).unwrap();
    let want: Vec<u32> = [old, new].into_iter().flatten().collect();
    assert!(!want.is_empty() && want.iter().all(|t| p.focus.contains(t)), "{case}: focus {:?}, want {want:?}", p.focus);
    assert!(ids.iter().any(|id| !want.contains(id)), "the test needs a case whose numbers differ");
}

/// The focus events of a fused failure crop: the ID switch itself, and the fusion's ID decisions
/// about the focused LIDAR tracklet (by the tracklets behind the common IDs).
#[test]
fn a_fused_failure_crop_logs_the_switch_and_the_id_decisions_in_the_focus_events() {
    let (all, bp) = record_cli(&["replay", "--fusion", "confidence", "--star", "--failure", "1"]);
    // In focus: the LIDAR tracklet and both common IDs, each with its series.
    let want = ["T82", "F48", "F62"].map(|s| format!("+ /cbmot/scores/synth-0000/{s}/**"));
    assert_eq!(focus_contents(&bp), want);
    for s in ["T82", "F48", "F62"] {
        let p = format!("cbmot/scores/synth-0000/{s}");
        assert!(all.iter().any(|c| path_of(c) == p && !c.is_static()), "{p}");
    }
    let ev = texts(&all, "cbmot/focus/events");
    let switch = ev.iter().find(|(_, t)| t.starts_with("ID switch")).expect("the switch in the focus events");
    assert!(switch.1.contains("was F62, now F48"), "{switch:?}");
    // On the `frame` timeline at the frame `cbmot failures` names (the scene's key frame 16).
    let (_, frame) = failure_case(&["--fusion", "confidence", "--star", "--failure", "1"]);
    assert_eq!((switch.0, frame), (16, 16));
    // L82 wrote F62 and writes F48 later: the decision that moved it is in the focus events too.
    let decisions: Vec<&String> =
        ev.iter().map(|(_, t)| t).filter(|t| t.contains("L82") && t.contains("F48")).collect();
    assert!(!decisions.is_empty(), "{ev:#?}");
    // Every focus event names T82 or L82, or is a failure of the fused IDs it carried.
    for (_, t) in &ev {
        assert!(t.contains("T82") || t.contains("L82") || t.contains("F62") || t.contains("F48"), "{t}");
    }
    // A crop that starts at the switch: F62's last write (by L82) lies before the recorded frames.
    let (all, _) =
        record_cli(&["replay", "--fusion", "confidence", "--star", "--failure", "1", "--frame-range", "16..20"]);
    let ev = texts(&all, "cbmot/focus/events");
    assert!(ev.iter().any(|(f, t)| *f == 16 && t.contains("was F62, now F48")), "{ev:#?}");
}

/// `--failure N`'s case line and its frame within the scene.
fn failure_case(args: &[&str]) -> (String, i64) {
    use clap::Parser;
    let mut full = vec!["cbmot", "replay"];
    full.extend(args);
    let cbmot::cli::Command::Replay(a) = cbmot::cli::Cli::try_parse_from(&full).unwrap().command else { panic!() };
    let cfg = a.tracker.config_for(Preset::Cbmot, &a.input).unwrap();
    let case = cbmot::cli::session::prepare(&a.input, &a.crop, &cfg, &a.fusion, None).unwrap().case.unwrap();
    let frame = case.split(" frame ").nth(1).unwrap().split(' ').next().unwrap().parse().unwrap();
    (case, frame)
}

/// The `frame` timeline counts the key frames of the input's selected scenes from the first
/// one's start: a one-scene crop shows each frame at its index in the scene, the number
/// `cbmot failures`, `--frame-range` and the KITTI files use.
#[test]
fn a_crop_is_on_the_timeline_at_its_frames_in_the_scene() {
    let (all, _) = record_cli(&["replay", "--scene", "synth-0001", "--frame-range", "5..9"]);
    let mut frames: Vec<i64> =
        all.iter().filter(|c| path_of(c) == "cbmot/stats/detections").flat_map(frames_of).collect();
    frames.sort_unstable();
    frames.dedup();
    assert_eq!(frames, vec![5, 6, 7, 8]);
    // A failure crop: the switch's failure row at the listed frame.
    let (case, frame) = failure_case(&["--failure", "1"]);
    let (all, bp) = record_cli(&["replay", "--failure", "1"]);
    let rows = texts(&all, "cbmot/failures");
    assert!(rows.iter().any(|(f, t)| *f == frame && t.starts_with("ID switch")), "{case}: {rows:?}");
    // The time panel marks the case's frames from the one before (the blueprint cannot place
    // the cursor there).
    let comp =
        rerun::external::re_sdk_types::blueprint::archetypes::TimePanelBlueprint::descriptor_time_selection().component;
    let marked: Vec<(i64, i64)> = bp
        .iter()
        .filter(|c| path_of(c) == "time_panel")
        .flat_map(|c| {
            c.iter_component::<rerun::external::re_sdk_types::blueprint::components::AbsoluteTimeRange>(comp)
                .flat_map(|v| v.iter().map(|r| (r.0.min.0, r.0.max.0)).collect::<Vec<_>>())
                .collect::<Vec<_>>()
        })
        .collect();
    assert_eq!(marked, vec![(frame - 1, frame)], "{case}");
}

/// `--focus F48` with fusion: the fused boxes of F48 keep their colour and label, every other
/// written box is dimmed and unlabelled.
#[test]
fn a_focused_common_id_is_the_one_fused_box_in_colour() {
    let (all, _) = record_cli(&[
        "replay",
        "--fusion",
        "confidence",
        "--star",
        "--scene",
        "synth-0000",
        "--frame-range",
        "10..20",
        "--focus",
        "F48",
    ]);
    let path = "cbmot/world/fusion/fused";
    let ids = field_texts(&all, path, "cbmot.FusedBox:id");
    let mut colors: HashMap<i64, Vec<u32>> = HashMap::new();
    for c in all.iter().filter(|c| path_of(c) == path) {
        let comp = rerun::Boxes3D::descriptor_colors().component;
        for (f, v) in frames_of(c).iter().zip(c.iter_component::<rerun::components::Color>(comp)) {
            colors.insert(*f, v.iter().map(|x| x.0 .0).collect());
        }
    }
    let dimmed = cbmot::record::layout::palette::DIMMED.0;
    let mut seen = 0;
    for (f, ids) in &ids {
        let cs = &colors[f];
        assert_eq!(cs.len(), ids.len(), "frame {f}");
        for (id, &c) in ids.iter().zip(cs) {
            assert_eq!(c == dimmed, id != "F48", "frame {f}: {id}");
            seen += usize::from(id == "F48");
        }
    }
    assert!(seen > 0, "F48 is written in the crop");
    // Only the focused box is labelled (a crowd of labels hid it).
    let labels = field_texts(&all, path, rerun::Boxes3D::descriptor_labels().component.as_str());
    for (f, ids) in &ids {
        for (id, l) in ids.iter().zip(&labels[f]) {
            assert_eq!(l.is_empty(), id != "F48", "frame {f}: {id} labelled {l:?}");
        }
    }
}

/// `--focus F48` reads the camera file to check the ID, and hands those camera tracklets to the
/// recording: the same as a fresh read.
#[test]
fn a_fused_focus_check_hands_its_camera_tracklets_on() {
    use clap::Parser;
    let args = ["cbmot", "replay", "--fusion", "confidence", "--scene", "synth-0000", "--focus", "F48"];
    let cbmot::cli::Command::Replay(a) = cbmot::cli::Cli::try_parse_from(args).unwrap().command else { panic!() };
    let cfg = a.tracker.config_for(Preset::Cbmot, &a.input).unwrap();
    let p = cbmot::cli::session::prepare(&a.input, &a.crop, &cfg, &a.fusion, None).unwrap();
    let fcfg = a.fusion.config(None).unwrap();
    let fresh = a.fusion.cameras_of(&fcfg, &a.input, &p.session.frames, &p.session.elsewhere).unwrap();
    assert!(p.cams.as_ref() == Some(&fresh) && fresh.iter().any(|c| !c.is_empty()));
    assert_eq!(p.fused_focus, vec![48]);
}

/// The boxes of a 3D entity per frame: (centre, half size, rotation as x, y, z, w).
type Box3 = ([f32; 3], [f32; 3], [f32; 4]);
fn boxes_at(all: &[Chunk], path: &str) -> HashMap<i64, Vec<Box3>> {
    let mut out: HashMap<i64, Vec<Box3>> = HashMap::new();
    for c in all.iter().filter(|c| path_of(c) == path) {
        let centers =
            c.iter_component::<rerun::components::Translation3D>(rerun::Boxes3D::descriptor_centers().component);
        let halves =
            c.iter_component::<rerun::components::HalfSize3D>(rerun::Boxes3D::descriptor_half_sizes().component);
        let quats =
            c.iter_component::<rerun::components::RotationQuat>(rerun::Boxes3D::descriptor_quaternions().component);
        for (((f, cs), hs), qs) in frames_of(c).iter().zip(centers).zip(halves).zip(quats) {
            let v = out.entry(*f).or_default();
            for ((c, h), q) in cs.iter().zip(hs.iter()).zip(qs.iter()) {
                let q = q.0 .0;
                v.push(([c.x(), c.y(), c.z()], [h.x(), h.y(), h.z()], [q[0], q[1], q[2], q[3]]));
            }
        }
    }
    out
}

fn positions_at(all: &[Chunk], path: &str) -> HashMap<i64, Vec<[f32; 3]>> {
    let mut out: HashMap<i64, Vec<[f32; 3]>> = HashMap::new();
    for c in all.iter().filter(|c| path_of(c) == path) {
        let comp = rerun::Points3D::descriptor_positions().component;
        for (f, v) in frames_of(c).iter().zip(c.iter_component::<rerun::components::Position3D>(comp)) {
            out.entry(*f).or_default().extend(v.iter().map(|p| [p.x(), p.y(), p.z()]));
        }
    }
    out
}

/// Distance from a point to an oriented box (0 inside it).
fn distance_to_box(p: [f32; 3], (c, h, q): Box3) -> f64 {
    let d = [(p[0] - c[0]) as f64, (p[1] - c[1]) as f64, (p[2] - c[2]) as f64];
    // Into the box's axes: rotate by the conjugate of q (x, y, z, w).
    let (x, y, z, w) = (-q[0] as f64, -q[1] as f64, -q[2] as f64, q[3] as f64);
    let u = [x, y, z];
    let dot = u[0] * d[0] + u[1] * d[1] + u[2] * d[2];
    let cross = [u[1] * d[2] - u[2] * d[1], u[2] * d[0] - u[0] * d[2], u[0] * d[1] - u[1] * d[0]];
    let uu = x * x + y * y + z * z;
    let r: Vec<f64> = (0..3).map(|i| 2.0 * dot * u[i] + (w * w - uu) * d[i] + 2.0 * w * cross[i]).collect();
    let out: Vec<f64> = (0..3).map(|i| (r[i].abs() - h[i] as f64).max(0.0)).collect();
    (out[0] * out[0] + out[1] * out[1] + out[2] * out[2]).sqrt()
}

/// Every failure marker of a whole replay lies within 0.5 m of the box it is about — the GT box
/// of a miss or an ID switch, the written box of a false positive — found in the same frame of
/// the recording by its ID; and every event of the evaluation has its marker.
fn markers_lie_on_their_boxes(args: &[&str]) {
    use clap::Parser;
    let mut full = vec!["replay"];
    full.extend(args);
    let (all, _) = record_cli(&full);
    let cli = cbmot::cli::Cli::try_parse_from(["cbmot"].iter().chain(&full)).unwrap();
    let cbmot::cli::Command::Replay(a) = cli.command else { panic!() };
    let (session, ev) = evaluated_session(&a);
    let (n_ids, n_fp, n_fn) = ev.counts.unwrap();

    let gt_ids = field_texts(&all, "cbmot/world/gt", "cbmot.GroundTruth:instance");
    let gt_boxes = boxes_at(&all, "cbmot/world/gt");
    let tr_ids = field_texts(&all, "cbmot/world/tracklets", "cbmot.Tracklet:id");
    let tr_boxes = boxes_at(&all, "cbmot/world/tracklets");
    for (kind, expected) in [("fp", n_fp), ("fn", n_fn), ("ids", n_ids)] {
        let path = format!("cbmot/world/eval/{kind}");
        let gts = field_texts(&all, &path, "cbmot.Failure:gt_id");
        let trk = field_texts(&all, &path, "cbmot.Failure:tracker_ids");
        let (mut n, mut worst, mut interpolated) = (0usize, 0.0f64, 0usize);
        for (f, ps) in positions_at(&all, &path) {
            for (k, &p) in ps.iter().enumerate() {
                let (ids, boxes, id) = if kind == "fp" {
                    (&tr_ids, &tr_boxes, trk[&f][k].clone())
                } else {
                    (&gt_ids, &gt_boxes, gts[&f][k].clone())
                };
                let j = ids.get(&f).and_then(|v| v.iter().position(|x| *x == id));
                let d = match j {
                    Some(j) => distance_to_box(p, boxes[&f][j]),
                    // A box the nuScenes evaluation interpolated in a gap of the track (spec
                    // §4.2; the tracker wrote none in this frame): at the evaluation's own box,
                    // taken from its events (the recording centres each frame on the ego).
                    None if kind == "fp" => {
                        let evs = session.frame_events(Some(&ev))[f as usize].unwrap();
                        let num = id.trim_start_matches('T');
                        let e = evs.iter().find(|e| e.kind == FailureKind::Fp && e.pred.as_ref().unwrap().0 == num);
                        let xy = e.unwrap_or_else(|| panic!("fp {id} at {f}: not an event")).pred.as_ref().unwrap().1;
                        let ego = session.gt.as_ref().unwrap().samples[session.gt_of[f as usize].unwrap()].ego;
                        interpolated += 1;
                        (((xy[0] - ego[0]) as f32 - p[0]).hypot((xy[1] - ego[1]) as f32 - p[1])) as f64
                    }
                    None => panic!("{kind} marker at frame {f}: no box {id} in the frame"),
                };
                assert!(d <= 0.5, "{kind} marker of {id} at frame {f} lies {d:.2} m from its box ({p:?})");
                worst = worst.max(d);
                n += 1;
            }
        }
        assert!(n > 0, "no {kind} markers");
        assert_eq!(n, expected, "{kind}: one marker per event of the {} evaluation", ev.name);
        eprintln!("{kind}: {n} markers ({interpolated} on interpolated boxes), the farthest {worst:.2} m from its box");
    }
}

/// The session of a replay and its evaluation: of the tracker's output, or with --results of
/// the results file's tracks, computed apart from the recorder.
fn evaluated_session(
    a: &cbmot::cli::replay::ReplayArgs,
) -> (cbmot::cli::session::Session, cbmot::cli::session::Evaluation) {
    use cbmot::cli::session::Session;
    match &a.results {
        Some(p) => {
            let session = Session::load_under_results(&a.input, &a.crop.plain(), p).unwrap();
            let given = session.read_results(p).unwrap();
            let ev = session.evaluate_given(&given, &CUT).unwrap().unwrap();
            (session, ev)
        }
        None => {
            let cfg = a.tracker.config_for(Preset::Cbmot, &a.input).unwrap();
            let session = Session::load(&a.input, &a.crop.plain(), &cfg).unwrap();
            let ev = session.evaluate(&cfg, None, &CUT).unwrap().unwrap();
            (session, ev)
        }
    }
}

#[test]
fn failure_markers_lie_on_their_boxes_on_the_demo() {
    markers_lie_on_their_boxes(&[]);
}

#[test]
fn failure_markers_lie_on_their_boxes_on_kitti() {
    let Some(kitti) = shared_kitti() else { return };
    // The defaults a new user gets (kf-3d, logits read through a sigmoid).
    markers_lie_on_their_boxes(&["--kitti", &kitti]);
}

/// `--failure KEY` crops the case the list printed with that key, and the same key under a
/// changed tracker flag is an error instead of another case at the same rank.
#[test]
fn a_failure_key_names_its_case_and_a_changed_flag_is_an_error() {
    use clap::Parser;
    let (case, _) = failure_case(&["--failure", "2"]);
    let key = case.split(' ').nth(1).unwrap().trim_end_matches(':').to_string();
    assert!(key.starts_with("ids/synth-"), "{case}");
    let (by_key, _) = failure_case(&["--failure", &key]);
    assert_eq!(by_key, case);
    let full = ["cbmot", "replay", "--score-decay", "0.05", "--failure", &key];
    let cbmot::cli::Command::Replay(a) = cbmot::cli::Cli::try_parse_from(full).unwrap().command else { panic!() };
    let cfg = a.tracker.config_for(Preset::Cbmot, &a.input).unwrap();
    let err = cbmot::cli::session::prepare(&a.input, &a.crop, &cfg, &a.fusion, None).err().unwrap().to_string();
    assert!(err.contains("no such case in this run's list"), "{err}");
}

/// Another tracker's results on the demo, written as a user's tracker would: the count-based
/// tracker's output in a nuScenes results file, under IDs of its own (`trk-<n>`, or the plain
/// numbers with `numbered`).
fn foreign_results(dir: &std::path::Path, preset: Preset, numbered: bool) -> std::path::PathBuf {
    let cli = <cbmot::cli::Cli as clap::Parser>::try_parse_from(["cbmot", "replay"]).unwrap();
    let cbmot::cli::Command::Replay(a) = cli.command else { panic!() };
    let frames = a.input.load_raw().unwrap().frames;
    let outputs = cbmot::tracker::run(&TrackerConfig::preset(preset), &frames, None);
    let mut results = serde_json::Map::new();
    for (f, out) in frames.iter().zip(&outputs) {
        let boxes: Vec<serde_json::Value> = out
            .iter()
            .map(|b| {
                let id = if numbered { b.id.to_string() } else { format!("trk-{}", b.id) };
                serde_json::json!({
                    "sample_token": f.token, "translation": b.geom.translation, "size": b.geom.size,
                    "rotation": b.geom.rotation, "velocity": b.geom.velocity, "tracking_id": id,
                    "tracking_name": b.class.name(), "tracking_score": b.score,
                })
            })
            .collect();
        results.insert(f.token.clone(), serde_json::Value::Array(boxes));
    }
    let meta = serde_json::json!({"use_camera": false, "use_lidar": true, "use_radar": false, "use_map": false, "use_external": false});
    let p = dir.join(format!("{}-tracks.json", preset.name()));
    std::fs::write(&p, serde_json::to_vec(&serde_json::json!({"meta": meta, "results": results})).unwrap()).unwrap();
    p
}

/// What a results file holds beyond the input is said, not dropped silently: samples of no frame
/// of the input, an ID written twice in one sample; a sample over the evaluation's 500 boxes is
/// refused as `cbmot eval` refuses it.
#[test]
fn a_results_files_extra_samples_and_repeated_ids_are_said_and_an_oversized_sample_refused() {
    let dir = tempfile::tempdir().unwrap();
    let file = foreign_results(dir.path(), Preset::Cbmot, true);
    let mut v: serde_json::Value = serde_json::from_slice(&std::fs::read(&file).unwrap()).unwrap();
    let results = v["results"].as_object_mut().unwrap();
    let (token, boxes) =
        results.iter().find(|(_, b)| !b.as_array().unwrap().is_empty()).map(|(t, b)| (t.clone(), b.clone())).unwrap();
    let first = boxes[0].clone();
    results.get_mut(&token).unwrap().as_array_mut().unwrap().push(first.clone());
    let mut stranger = first.clone();
    stranger["sample_token"] = "not_a_token".into();
    results.insert("not_a_token".into(), serde_json::json!([stranger]));
    std::fs::write(&file, serde_json::to_vec(&v).unwrap()).unwrap();
    let cli = <cbmot::cli::Cli as clap::Parser>::try_parse_from(["cbmot", "replay"]).unwrap();
    let cbmot::cli::Command::Replay(a) = cli.command else { panic!() };
    let session = cbmot::cli::session::Session::load_under_results(&a.input, &a.crop.plain(), &file).unwrap();
    let given = session.read_results(&file).unwrap();
    let notes = given.notes.join("\n");
    assert!(notes.contains("1 of its 121 samples are no frame of the input"), "{notes}");
    assert!(notes.contains("1 boxes repeat a tracking_id already written in their sample"), "{notes}");
    let many: Vec<serde_json::Value> = (0..501).map(|_| first.clone()).collect();
    v["results"][&token] = serde_json::Value::Array(many);
    std::fs::write(&file, serde_json::to_vec(&v).unwrap()).unwrap();
    let e = session.read_results(&file).unwrap_err().to_string();
    assert!(e.contains(&format!("sample {token} has 501 boxes, more than the 500 allowed")), "{e}");
}

/// A results box of a detection-only class (a barrier) is refused as `cbmot eval` refuses it,
/// naming the sample, record and field: the evaluation has no class range for it, and indexed
/// past its table (a panic of `replay --results` and `failures --results`, found by the
/// Python package's Recorder test).
#[test]
fn a_results_box_of_a_class_the_evaluation_does_not_track_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let file = foreign_results(dir.path(), Preset::Cbmot, true);
    let mut v: serde_json::Value = serde_json::from_slice(&std::fs::read(&file).unwrap()).unwrap();
    let token = {
        let results = v["results"].as_object_mut().unwrap();
        let (token, boxes) = results.iter_mut().find(|(_, b)| b.as_array().unwrap().len() > 1).unwrap();
        boxes[1]["tracking_name"] = "barrier".into();
        token.clone()
    };
    std::fs::write(&file, serde_json::to_vec(&v).unwrap()).unwrap();
    let cli = <cbmot::cli::Cli as clap::Parser>::try_parse_from(["cbmot", "replay"]).unwrap();
    let cbmot::cli::Command::Replay(a) = cli.command else { panic!() };
    let session = cbmot::cli::session::Session::load_under_results(&a.input, &a.crop.plain(), &file).unwrap();
    let e = session.read_results(&file).unwrap_err().to_string();
    let want = format!("sample {token}, record 1, field `tracking_name`: \"barrier\" is not a tracking class");
    assert!(e.contains(&want), "{e}");
    let rrd = dir.path().join("x.rrd");
    let replay = vec!["replay", "--out", rrd.to_str().unwrap(), "--frame-range", "0..2"];
    for args in [replay, vec!["failures"]] {
        let cmd = args[0];
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_cbmot"))
            .args(&args)
            .args(["--results", file.to_str().unwrap()])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{cmd}: {err}");
        assert!(err.contains(&want) && !err.contains("panicked"), "{cmd}: {err}");
    }
}

/// `replay --results` and `failures --results` evaluate the file as `cbmot eval --results`
/// does (the evaluation CI checks against the official devkit): the same table, and failure
/// cases whose counts are that evaluation's.
#[test]
fn a_results_file_is_evaluated_as_cbmot_eval_evaluates_it() {
    use cbmot::cli::session::Session;
    let dir = tempfile::tempdir().unwrap();
    let file = foreign_results(dir.path(), Preset::CountBased, false);
    let cli =
        <cbmot::cli::Cli as clap::Parser>::try_parse_from(["cbmot", "replay", "--results", file.to_str().unwrap()])
            .unwrap();
    let cbmot::cli::Command::Replay(a) = cli.command else { panic!() };
    let session = Session::load_under_results(&a.input, &a.crop.plain(), &file).unwrap();
    let given = session.read_results(&file).unwrap();
    // Its IDs are not numbers: numbered in order of first sight, the file's names kept.
    let names = given.names.as_ref().expect("numbered IDs");
    assert!(names.iter().all(|n| n.starts_with("trk-")) && names.len() > 10);
    let ev = session.evaluate_given(&given, &CUT).unwrap().unwrap();
    let root = cbmot::cli::args::demo_dir();
    let (version, split) = a.input.version_split(&root).unwrap();
    let gt = cbmot::data::nuscenes::load_gt(&root, &version, &split).unwrap();
    let input =
        cbmot::eval::input::read_tracking_results(&file, &gt, &split, cbmot::eval::input::Coverage { lenient: false })
            .unwrap();
    let result = cbmot::eval::nuscenes::evaluate(&gt, &input.predictions, input.meta, &Default::default());
    assert_eq!(ev.table, cbmot::eval::report::table(&result));
    let counts = cbmot::eval::failures::event_counts(&session.cases(&ev));
    assert!(counts.0 > 0 && counts.1 > 0 && counts.2 > 0, "{counts:?}");
    assert_eq!(Some(counts), ev.counts);
}

#[test]
fn the_failure_markers_of_a_results_file_lie_on_their_boxes() {
    let dir = tempfile::tempdir().unwrap();
    let file = foreign_results(dir.path(), Preset::CountBased, false);
    markers_lie_on_their_boxes(&["--results", file.to_str().unwrap(), "--label", "cbmot"]);
}

/// A results replay records the file's boxes as written tracklets with their scores, and says
/// what it cannot show; the events log names IDs as they appear.
#[test]
fn a_results_replay_records_the_files_boxes_and_says_what_is_absent() {
    let dir = tempfile::tempdir().unwrap();
    let file = foreign_results(dir.path(), Preset::CountBased, false);
    let f = file.to_str().unwrap();
    let (all, _) = record_cli(&["replay", "--results", f, "--scene", "synth-0000", "--label", "cbmot"]);
    let cli =
        <cbmot::cli::Cli as clap::Parser>::try_parse_from(["cbmot", "replay", "--results", f, "--scene", "synth-0000"])
            .unwrap();
    let cbmot::cli::Command::Replay(a) = cli.command else { panic!() };
    let session = cbmot::cli::session::Session::load_under_results(&a.input, &a.crop.plain(), &file).unwrap();
    let given = session.read_results(&file).unwrap();
    let scores = field_scalars(&all, "cbmot/world/tracklets", "cbmot.Tracklet:c");
    let states = field_texts(&all, "cbmot/world/tracklets", "cbmot.Tracklet:state");
    let ids = field_texts(&all, "cbmot/world/tracklets", "cbmot.Tracklet:id");
    let mut n = 0;
    for (i, out) in given.outputs.iter().enumerate() {
        let want: Vec<(String, f64)> = out.iter().map(|b| (format!("T{}", b.id), b.score)).collect();
        let f = i as i64;
        let got: Vec<(String, f64)> =
            ids.get(&f).map_or(Vec::new(), |v| v.iter().cloned().zip(scores[&f].iter().copied()).collect());
        assert_eq!(got, want, "frame {i}");
        assert!(states.get(&f).is_none_or(|v| v.iter().all(|s| s == "written (results file)")));
        n += want.len();
    }
    assert!(n > 100, "{n} boxes");
    // No decision of the other tracker is made up.
    for p in ["cbmot/world/matches", "cbmot/world/births", "cbmot/world/deaths", "cbmot/world/predicted"] {
        assert!(positions_at(&all, p).values().all(|v| v.is_empty()), "{p} has entries");
    }
    let events = texts(&all, "cbmot/events");
    assert!(events.iter().any(|(_, t)| t.starts_with("T0 first written: ")), "{:?}", &events[..3.min(events.len())]);
}

/// Tracker and fusion flags would change nothing in a results file: refused, by name.
#[test]
fn tracker_flags_with_results_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let file = foreign_results(dir.path(), Preset::CountBased, false);
    let cli = <cbmot::cli::Cli as clap::Parser>::try_parse_from([
        "cbmot",
        "replay",
        "--results",
        file.to_str().unwrap(),
        "--score-decay",
        "0.1",
    ])
    .unwrap();
    let cbmot::cli::Command::Replay(a) = cli.command else { panic!() };
    let open = |_: &str, _: &blueprint::Blueprint| -> anyhow::Result<Recording> { panic!("opened") };
    let err = cbmot::cli::replay::record(&a, open).err().unwrap().to_string();
    assert!(err.contains("--score-decay") && err.contains("--results"), "{err}");
}

/// cbmot's own output written to a file and replayed beside cbmot's run of the same
/// configuration: the comparison finds no box that differs.
#[test]
fn a_trackers_written_file_compared_with_the_tracker_differs_nowhere() {
    use clap::Parser;
    let dir = tempfile::tempdir().unwrap();
    let file = foreign_results(dir.path(), Preset::Cbmot, true);
    let f = file.to_str().unwrap();
    let open =
        |name: &str, bp: &blueprint::Blueprint| -> anyhow::Result<Recording> { Ok(Recording::memory(name, bp)?.0) };
    let summary = |args: &[&str]| {
        let cli = cbmot::cli::Cli::try_parse_from(["cbmot", "compare"].iter().chain(args)).unwrap();
        let cbmot::cli::Command::Compare(a) = cli.command else { panic!() };
        cbmot::cli::compare::record(&a, open).unwrap().1
    };
    let same = summary(&["--a-results", f, "--b", "cbmot", "--scene", "synth-0001"]);
    assert!(same.contains("only results_cbmot-tracks writes: 0, only cbmot: 0, linked differently: 0;"), "{same}");
    // Against another configuration it does differ (the comparison can see a difference).
    let other = summary(&["--a-results", f, "--b", "count-based", "--scene", "synth-0001"]);
    assert!(!other.contains("writes: 0, only count-based: 0, linked differently: 0"), "{other}");
}

/// compare reads the input once for both sides, its logits as probabilities when either side's
/// score update needs them: swapping the sides swaps the comparison's counts (side B alone
/// once decided, and cbmot as side A ran on raw logits: 7 boxes against 9).
#[test]
fn a_kitti_comparison_reads_the_scores_for_either_side_alike() {
    use clap::Parser;
    let Some(kitti) = shared_kitti() else { return };
    let open =
        |name: &str, bp: &blueprint::Blueprint| -> anyhow::Result<Recording> { Ok(Recording::memory(name, bp)?.0) };
    let counts = |a: &str, b: &str| {
        let args = ["cbmot", "compare", "--kitti", &kitti, "--kitti-split", "0001", "--a", a, "--b", b];
        let cli = cbmot::cli::Cli::try_parse_from(args).unwrap();
        let cbmot::cli::Command::Compare(c) = cli.command else { panic!() };
        let summary = cbmot::cli::compare::record(&c, open).unwrap().1;
        let n: Vec<usize> =
            summary.split(": ").skip(1).filter_map(|p| p.split(',').next()?.trim().parse().ok()).collect();
        assert_eq!(n.len(), 3, "{summary}");
        (n[0], n[1], n[2])
    };
    let (only_cbmot, only_ab3dmot, linked) = counts("cbmot", "ab3dmot");
    assert_eq!(counts("ab3dmot", "cbmot"), (only_ab3dmot, only_cbmot, linked));
}

/// A KITTI recording's properties are KITTI's: the evaluation named KITTI, the sensor frame
/// (not "global orientation kept"), the inputs hashed (no "Is a directory" row) and a run
/// label from the flags; `failures --threshold` takes the evaluation's raw-score thresholds.
#[test]
fn a_kitti_recordings_properties_are_true_for_kitti_and_thresholds_take_its_scale() {
    let Some(kitti) = shared_kitti() else { return };
    let args = [
        "replay",
        "--kitti",
        &kitti,
        "--kitti-split",
        "0001",
        "--preset",
        "ab3dmot",
        "--score-decay",
        "0.1",
        "--frame-range",
        "0..3",
    ];
    let (all, _) = record_cli(&args);
    let field: &'static str = rerun::TextDocument::descriptor_text().component.as_str();
    let md = all.iter().filter(|c| path_of(c).contains("__properties")).flat_map(|c| {
        c.iter_component::<Text>(field.into())
            .flat_map(|v| v.iter().map(|t| t.to_string()).collect::<Vec<_>>())
            .collect::<Vec<_>>()
    });
    let md = md.collect::<Vec<_>>().join("\n");
    assert!(md.contains("(KITTI metrics"), "{md}");
    for wrong in ["nuScenes metrics", "os error", "global orientation kept"] {
        assert!(!md.contains(wrong), "{wrong}: {md}");
    }
    assert!(md.contains("sensor frame") && md.contains("ab3dmot_score-decay_0.1"), "{md}");
    let hashed =
        md.lines().filter(|l| l.starts_with("| `") && l.split('`').nth(3).is_some_and(|h| h.len() == 64)).count();
    assert!(hashed >= 2, "{hashed} hashed inputs: {md}");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_cbmot"))
        .args([
            "failures",
            "--kitti",
            &kitti,
            "--kitti-split",
            "0001",
            "--preset",
            "ab3dmot",
            "--threshold",
            "1.5",
            "--top",
            "1",
        ])
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success() && e.contains("failure events at threshold 1.5"), "{e}");
}

/// KITTI: another tracker's results folder (AB3DMOT's rows; here the ab3dmot preset's output)
/// replayed against the labels: every failure marker on its box.
#[test]
fn the_failure_markers_of_a_kitti_results_folder_lie_on_their_boxes() {
    let Some(kitti) = shared_kitti() else { return };
    let cli = <cbmot::cli::Cli as clap::Parser>::try_parse_from(["cbmot", "replay", "--kitti", &kitti]).unwrap();
    let cbmot::cli::Command::Replay(a) = cli.command else { panic!() };
    let frames = a.input.load_raw().unwrap().frames;
    let outputs = cbmot::tracker::run(&TrackerConfig::preset(Preset::Ab3dmot), &frames, None);
    let dir = tempfile::tempdir().unwrap();
    cbmot::data::kitti::write_results(dir.path(), &cbmot::data::kitti::render_results(&frames, &outputs)).unwrap();
    let d = dir.path().to_str().unwrap();
    // The val split: AB3DMOT switches pedestrians, not cars.
    markers_lie_on_their_boxes(&["--kitti", &kitti, "--results", d, "--label", "cbmot"]);
}

/// A seeded Waymo case (`cbmot synth --format waymo`, 2 contexts × 30 frames) in a temporary
/// folder: its segments, detections and ground truth paths.
fn waymo_case() -> (tempfile::TempDir, [String; 3]) {
    let d = tempfile::tempdir().unwrap();
    let args = ["synth", "--format", "waymo", "--out", ".", "--scenes", "2", "--frames", "30", "--objects", "30"];
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_cbmot")).current_dir(d.path()).args(args).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let p = |n: &str| d.path().join(n).to_str().unwrap().to_string();
    let paths = [p("segments"), p("detections.bin"), p("gt.bin")];
    (d, paths)
}

/// The yaw of a Rerun quaternion [x, y, z, w].
fn rerun_yaw(q: [f32; 4]) -> f64 {
    let [x, y, z, w] = q.map(|v| v as f64);
    (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z))
}

/// A Waymo recording shows each frame in its vehicle frame: every GT box where the ground-truth
/// file puts it (centre and heading in the vehicle frame, as synth wrote them), and the ego at
/// the origin. With segments the tracker ran in the world frame and the boxes came back; without
/// them (results and ground truth only) the frames are the files' own.
#[test]
fn a_waymo_recording_is_in_the_vehicle_frame() {
    use cbmot::data::waymo::{read_objects, Role};
    let (_d, [seg, dets, gt]) = waymo_case();
    let objects = read_objects(std::path::Path::new(&gt), Role::GroundTruth).unwrap();
    // (context, timestamp) of each recorded frame, in order: the frame timeline's index.
    let keys_of = |sets: &[&[cbmot::data::waymo::WaymoObject]]| {
        let mut k: Vec<(String, i64)> =
            sets.iter().flat_map(|s| s.iter().map(|o| (o.context.clone(), o.timestamp))).collect();
        k.sort();
        k.dedup();
        k
    };
    let segment_frames = cbmot::data::waymo::read_frames(std::path::Path::new(&seg)).unwrap();
    let tracks = _d.path().join("tracks.bin");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_cbmot"))
        .args(["track", "--waymo-frames", &seg, "--detections", &dets, "--out", tracks.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success());
    let written = read_objects(&tracks, Role::Results).unwrap();
    type Keys = Vec<(String, i64)>;
    let runs: [(Vec<&str>, Keys); 2] = [
        (
            vec!["replay", "--waymo-frames", &seg, "--detections", &dets, "--waymo-gt", &gt],
            segment_frames.iter().map(|f| (f.context.clone(), f.timestamp)).collect(),
        ),
        // Without segments, the frames are those the two files name.
        (
            vec!["replay", "--waymo-gt", &gt, "--results", tracks.to_str().unwrap(), "--label", "cbmot"],
            keys_of(&[&objects, &written]),
        ),
    ];
    for (args, keys) in runs {
        let (all, _) = record_cli(&args);
        let ids = field_texts(&all, "cbmot/world/gt", "cbmot.GroundTruth:instance");
        let boxes = boxes_at(&all, "cbmot/world/gt");
        let (mut n, mut worst) = (0usize, 0.0f64);
        for o in &objects {
            let f = keys.iter().position(|k| k.0 == o.context && k.1 == o.timestamp).unwrap() as i64;
            let j = ids[&f].iter().position(|i| *i == o.id).unwrap_or_else(|| panic!("{args:?}: GT {} at {f}", o.id));
            let (c, _, q) = boxes[&f][j];
            let d = (0..3).map(|k| (c[k] as f64 - o.bx.center[k]).powi(2)).sum::<f64>().sqrt();
            let dh = (rerun_yaw(q) - o.bx.heading + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
                - std::f64::consts::PI;
            assert!(d < 2e-3 && dh.abs() < 1e-4, "{args:?}: GT {} at frame {f}: {d} m, {dh} rad off", o.id);
            worst = worst.max(d);
            n += 1;
        }
        assert_eq!(n, ids.values().map(|v| v.len()).sum::<usize>(), "{args:?}: one recorded GT box per object");
        for (f, p) in positions_at(&all, "cbmot/world/ego") {
            assert_eq!(p, vec![[0.0, 0.0, 1.0]], "{args:?}: the ego at frame {f}");
        }
        eprintln!("{args:?}: {n} GT boxes, the farthest {worst:.1e} m from the file's");
    }
}

#[test]
fn failure_markers_lie_on_their_boxes_on_waymo() {
    let (d, [seg, dets, gt]) = waymo_case();
    markers_lie_on_their_boxes(&["--waymo-frames", &seg, "--detections", &dets]);
    failure_counts_equal_the_evaluations(&["--waymo-frames", &seg, "--detections", &dets]);
    failure_crop_equals_a_fresh_load(&["--waymo-frames", &seg, "--detections", &dets], &[]);
    // Another tracker's results, without segments: the frames the files name.
    let r = d.path().join("r.bin");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_cbmot"))
        .args(["track", "--waymo-frames", &seg, "--detections", &dets, "--preset", "count-based"])
        .args(["--out", r.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success());
    markers_lie_on_their_boxes(&["--waymo-gt", &gt, "--results", r.to_str().unwrap(), "--label", "cbmot"]);
}

/// The failure list of a Waymo run and `replay --failure` agree: the crop names the case the
/// list printed, and its events are the evaluation's at the list's cutoffs (a crop's own
/// evaluation of one context would choose others).
#[test]
fn a_waymo_failure_crop_is_the_listed_case_at_the_lists_cutoffs() {
    let (d, [seg, dets, _]) = waymo_case();
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_cbmot"))
        .current_dir(d.path())
        .args(["failures", "--waymo-frames", &seg, "--detections", &dets, "--json", "--top", "40"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let list: Vec<serde_json::Value> = serde_json::from_slice(&o.stdout).unwrap();
    let case = list.iter().find(|c| c["kind"] == "ids").expect("an ID switch in the list");
    assert!(case["type"].is_string() && case["timestamp"].is_i64(), "{case}");
    let key = case["key"].as_str().unwrap();
    let (all, _) = record_cli(&["replay", "--waymo-frames", &seg, "--detections", &dets, "--failure", key]);
    let field: &'static str = rerun::TextDocument::descriptor_text().component.as_str();
    let props = all
        .iter()
        .filter(|c| path_of(c).contains("__properties"))
        .flat_map(|c| {
            c.iter_component::<Text>(field.into())
                .flat_map(|v| v.iter().map(|t| t.to_string()).collect::<Vec<_>>())
                .collect::<Vec<_>>()
        })
        .collect::<Vec<_>>()
        .join("\n");
    assert!(props.contains(key), "the crop names its case");
    assert!(props.contains("vehicle frame"), "the recording says its frame");
    let th = field_scalars(&all, "cbmot/world/eval/ids", "cbmot.Failure:threshold");
    let at = th.values().flatten().copied().collect::<Vec<_>>();
    assert!(!at.is_empty());
    let cutoff = case["threshold"].as_f64().unwrap();
    let class = field_texts(&all, "cbmot/world/eval/ids", "cbmot.Failure:class");
    let same_class: Vec<f64> = th
        .iter()
        .flat_map(|(f, v)| v.iter().zip(&class[f]).filter(|(_, c)| **c == case["type"]).map(|(t, _)| *t))
        .collect();
    assert!(!same_class.is_empty(), "the case's own switch, named by its Waymo type");
    assert!(same_class.iter().all(|t| (t - cutoff).abs() < 1e-6), "{same_class:?} vs the list's {cutoff}");
    // compare on Waymo: both sides recorded against the same GT, the differing writes logged.
    let (all, _) = record_cli(&["compare", "--waymo-frames", &seg, "--detections", &dets, "--failure", key]);
    for side in ["count-based", "cbmot"] {
        assert!(!boxes_at(&all, &format!("{side}/world/gt")).is_empty(), "{side}: GT boxes");
    }
}

/// The demo's sensor data in a replay: every recorded frame's LIDAR points (as many as its key
/// frame's file holds, where the tables put the sensor), each camera's JPEG passed through
/// under a pinhole with the calibrated intrinsics, and each GT box's `lidar_points` equal to a
/// count made here from the file.
#[test]
fn the_demo_replay_records_the_sensor_data_under_the_boxes() {
    use nalgebra::{Point3, Quaternion, Translation3, UnitQuaternion};
    let demo = common_demo();
    let (all, bp) = record_cli(&["replay", "--scene", "synth-0001", "--frame-range", "3..6"]);
    let table = |n: &str| -> Vec<serde_json::Value> {
        serde_json::from_slice(&std::fs::read(demo.join(format!("v1.0-synth/{n}.json"))).unwrap()).unwrap()
    };
    let by_token = |rows: Vec<serde_json::Value>| -> HashMap<String, serde_json::Value> {
        rows.into_iter().map(|r| (r["token"].as_str().unwrap().to_string(), r)).collect()
    };
    let (calib, poses, sensors) =
        (by_token(table("calibrated_sensor")), by_token(table("ego_pose")), by_token(table("sensor")));
    let data = table("sample_data");
    let iso = |r: &serde_json::Value| {
        let t: Vec<f64> = r["translation"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
        let q: Vec<f64> = r["rotation"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
        nalgebra::Isometry3::from_parts(
            Translation3::new(t[0], t[1], t[2]),
            UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3])),
        )
    };
    let points = positions_at(&all, "sensors/lidar");
    let gt_counts = field_scalars(&all, "cbmot/world/gt", "cbmot.GroundTruth:lidar_points");
    let gt_boxes = boxes_at(&all, "cbmot/world/gt");
    assert_eq!(points.len(), 3, "one point cloud per recorded frame");
    // The scene's samples in order (the session holds this scene alone: frame i is its i-th).
    let scene = table("scene").into_iter().find(|s| s["name"] == "synth-0001").unwrap();
    let samples = by_token(table("sample"));
    let mut frames = vec![scene["first_sample_token"].as_str().unwrap().to_string()];
    while let Some(n) = samples[frames.last().unwrap()]["next"].as_str().filter(|n| !n.is_empty()) {
        frames.push(n.to_string());
    }
    let (mut checked_boxes, mut nonzero) = (0, 0);
    for (&f, pts) in &points {
        let sample = frames[f as usize].as_str();
        let rows: Vec<&serde_json::Value> = data.iter().filter(|d| d["sample_token"] == sample).collect();
        let lidar = rows
            .iter()
            .find(|d| {
                sensors[calib[d["calibrated_sensor_token"].as_str().unwrap()]["sensor_token"].as_str().unwrap()]
                    ["channel"]
                    == "LIDAR_TOP"
            })
            .unwrap();
        let bytes = std::fs::read(demo.join(lidar["filename"].as_str().unwrap())).unwrap();
        assert_eq!(pts.len(), bytes.len() / 20, "frame {f}: every point of the file");
        let pose = &poses[lidar["ego_pose_token"].as_str().unwrap()];
        let to_global = iso(pose) * iso(&calib[lidar["calibrated_sensor_token"].as_str().unwrap()]);
        let ego: Vec<f64> = pose["translation"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
        let f32s: Vec<f32> = bytes.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
        let global: Vec<[f64; 3]> = f32s
            .chunks_exact(5)
            .map(|p| {
                let g = to_global * Point3::new(p[0] as f64, p[1] as f64, p[2] as f64);
                [g.x, g.y, g.z]
            })
            .collect();
        // The recording centres each frame on the ego (global orientation and height kept).
        for (r, g) in pts.iter().zip(&global) {
            let want = [g[0] - ego[0], g[1] - ego[1], g[2]];
            assert!((0..3).all(|k| (r[k] as f64 - want[k]).abs() < 1e-3), "frame {f}: {r:?} vs {want:?}");
        }
        // Each GT box's point count, counted here in the recording's own boxes.
        for (b, &n) in gt_boxes[&f].iter().zip(&gt_counts[&f]) {
            let inside = pts.iter().filter(|p| distance_to_box(**p, *b) == 0.0).count();
            assert_eq!(inside as f64, n, "frame {f}: {n} points recorded, {inside} counted here");
            checked_boxes += 1;
            nonzero += (n > 0.0) as usize;
        }
        // Cameras: the file's bytes under a pinhole with the calibrated focal length.
        for d in rows.iter().filter(|d| d["fileformat"] == "jpg") {
            let c = &calib[d["calibrated_sensor_token"].as_str().unwrap()];
            let ch = sensors[c["sensor_token"].as_str().unwrap()]["channel"].as_str().unwrap().to_string();
            let path = format!("sensors/cameras/{ch}");
            let blob = image_at(&all, &path, f).unwrap_or_else(|| panic!("{ch} at frame {f}: no image"));
            assert!(blob == std::fs::read(demo.join(d["filename"].as_str().unwrap())).unwrap(), "{ch}: passed through");
            let fx = pinhole_fx(&all, &path).unwrap_or_else(|| panic!("{ch}: no pinhole"));
            assert!((fx as f64 - c["camera_intrinsic"][0][0].as_f64().unwrap()).abs() < 1e-3, "{ch}: fx {fx}");
        }
    }
    assert!(checked_boxes > 20 && nonzero * 2 > checked_boxes, "{nonzero} of {checked_boxes} GT boxes have points");
    // The camera views are in the blueprint.
    let (views, _) = views(&bp);
    assert!(views.values().filter(|(class, _)| class == "2D").count() == 6, "{views:?}");
}

/// A Waymo replay's sensor data: each recorded frame's points are the frame's range image
/// decoded (the decoder is checked against the official code in tests/waymo_eval.rs), in the
/// vehicle frame the recording shows, every GT box's `lidar_points` is a count made here, and
/// each camera's JPEG is the record's, under a pinhole with the calibrated focal length.
#[test]
fn a_waymo_replay_records_the_range_images_and_cameras() {
    use cbmot::data::waymo::sensors::{camera_name, points};
    let (_d, [seg, dets, gt]) = waymo_case();
    let (all, bp) = record_cli(&[
        "replay",
        "--waymo-frames",
        &seg,
        "--detections",
        &dets,
        "--waymo-gt",
        &gt,
        "--frame-range",
        "3..6",
    ]);
    let frames = cbmot::data::waymo::read_frames(std::path::Path::new(&seg)).unwrap();
    let recorded = positions_at(&all, "sensors/lidar");
    let gt_counts = field_scalars(&all, "cbmot/world/gt", "cbmot.GroundTruth:lidar_points");
    let gt_boxes = boxes_at(&all, "cbmot/world/gt");
    assert_eq!(recorded.len(), 6, "3 frames of each of the 2 contexts");
    let (mut checked, mut nonzero) = (0, 0);
    for (&f, pts) in &recorded {
        let record = frames[f as usize].record.as_ref().unwrap().read().unwrap();
        let want = points(&record).unwrap().unwrap();
        assert_eq!(pts.len(), want.len(), "frame {f}: every return");
        for (r, w) in pts.iter().zip(&want) {
            assert!((0..3).all(|k| (r[k] as f64 - w[k]).abs() < 1e-3), "frame {f}: {r:?} vs {w:?}");
        }
        for (b, &n) in gt_boxes[&f].iter().zip(&gt_counts[&f]) {
            let inside = pts.iter().filter(|p| distance_to_box(**p, *b) == 0.0).count();
            assert_eq!(inside as f64, n, "frame {f}: {n} points recorded, {inside} counted here");
            checked += 1;
            nonzero += (n > 0.0) as usize;
        }
        let calib = &record.context.as_ref().unwrap().camera_calibrations;
        for img in &record.images {
            let ch = camera_name(img.name.unwrap());
            let path = format!("sensors/cameras/{ch}");
            let blob = image_at(&all, &path, f).unwrap_or_else(|| panic!("{ch} at frame {f}: no image"));
            assert!(&blob == img.image.as_ref().unwrap(), "{ch}: passed through");
            let fx = pinhole_fx(&all, &path).unwrap_or_else(|| panic!("{ch}: no pinhole"));
            let c = calib.iter().find(|c| c.name == img.name).unwrap();
            assert!((fx as f64 - c.intrinsic[0]).abs() < 1e-3, "{ch}: fx {fx}");
        }
    }
    assert!(checked > 20 && nonzero * 3 > checked, "{nonzero} of {checked} GT boxes have points");
    let (views, _) = views(&bp);
    assert!(views.values().filter(|(class, _)| class == "2D").count() == 5, "{views:?}");
}

/// The encoded image bytes of camera entity `path` at frame `f`.
fn image_at(all: &[Chunk], path: &str, f: i64) -> Option<Vec<u8>> {
    all.iter().filter(|k| path_of(k) == format!("{path}/image")).find_map(|k| {
        let blobs = k.iter_component::<rerun::components::Blob>(rerun::EncodedImage::descriptor_blob().component);
        frames_of(k).into_iter().zip(blobs).find(|(g, _)| *g == f).map(|(_, v)| v[0].0.to_vec())
    })
}

/// The focal length (x) of camera entity `path`'s pinhole.
fn pinhole_fx(all: &[Chunk], path: &str) -> Option<f32> {
    all.iter().filter(|k| path_of(k) == path).find_map(|k| {
        k.iter_component::<rerun::components::PinholeProjection>(
            rerun::Pinhole::descriptor_image_from_camera().component,
        )
        .flat_map(|v| v.iter().map(|m| m.0.col(0)[0]).collect::<Vec<_>>())
        .next()
    })
}

/// The evaluations' default cutoffs: best-MOTA thresholds, KITTI's 0.25 IoU.
const CUT: cbmot::session::Cutoffs = cbmot::session::Cutoffs { threshold: None, thresholds: None, iou: 0.25 };

fn common_demo() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("data/demo")
}

/// A KITTI tracking root with sensor files, generated beside the shared data's labels,
/// calibration and detections (linked, not copied): for sequence 0001's first frames, a
/// velodyne file with a known number of points inside each labelled object (placed through the
/// calibration's inverse, computed here) and an image_02 PNG. One velodyne file is cut short
/// and one image is not an image: each is a warning, and the recording is still written.
#[test]
fn a_kitti_replay_records_velodyne_points_and_image_02_with_their_counts() {
    use nalgebra::{Matrix3, Matrix4, Vector4};
    let Some(kitti) = shared_kitti() else { return };
    let shared = std::path::Path::new(&kitti);
    let d = tempfile::tempdir().unwrap();
    let root = d.path().join("kitti");
    std::fs::create_dir_all(root.join("velodyne/0001")).unwrap();
    std::fs::create_dir_all(root.join("image_02/0001")).unwrap();
    for sub in ["label_02", "calib", "detections"] {
        std::os::unix::fs::symlink(shared.join(sub), root.join(sub)).unwrap();
    }
    let calib = cbmot::data::kitti::read_calib(&shared.join("calib/0001.txt")).unwrap();
    let t = &calib.tr_velo_to_cam;
    let mut tr = Matrix4::identity();
    for r in 0..3 {
        for c in 0..4 {
            tr[(r, c)] = t[4 * r + c];
        }
    }
    let mut rect = Matrix4::identity();
    rect.fixed_view_mut::<3, 3>(0, 0).copy_from(&Matrix3::from_row_slice(&calib.r0_rect));
    let rect_to_velo = (rect * tr).try_inverse().unwrap();
    let labels = std::fs::read_to_string(shared.join("label_02/0001.txt")).unwrap();
    let mut expected: HashMap<(i64, String), usize> = HashMap::new();
    for frame in 0..4u32 {
        let mut bytes: Vec<u8> = Vec::new();
        let mut push = |p: [f64; 3]| {
            let v = rect_to_velo * Vector4::new(p[0], p[1], p[2], 1.0);
            for x in [v.x as f32, v.y as f32, v.z as f32, 0.5] {
                bytes.extend_from_slice(&x.to_le_bytes());
            }
        };
        for row in labels.lines().map(|l| l.split_whitespace().collect::<Vec<_>>()) {
            if row[0].parse::<u32>().unwrap() != frame || !["Car", "Pedestrian", "Cyclist"].contains(&row[2]) {
                continue;
            }
            let f = |k: usize| row[k].parse::<f64>().unwrap();
            let (h, w, l, x, y, z) = (f(10), f(11), f(12), f(13), f(14), f(15));
            // Within a quarter of the smaller footprint side of the centre: inside at any heading.
            let r = w.min(l) / 4.0;
            let n = 3 + row[1].parse::<usize>().unwrap() % 5;
            for k in 0..n {
                let a = k as f64 * 2.4;
                push([x + r * a.cos(), y - h / 2.0 + (k as f64 / n as f64 - 0.5) * h / 2.0, z + r * a.sin()]);
            }
            expected.insert((frame as i64, format!("0001:{}", row[1])), n);
        }
        push([0.0, 1.6, 80.0]); // far ahead on the ground, in no box
        std::fs::write(root.join(format!("velodyne/0001/{frame:06}.bin")), &bytes).unwrap();
        let mut png = Vec::new();
        image::ImageEncoder::write_image(
            image::codecs::png::PngEncoder::new(&mut png),
            &vec![90u8; 1242 * 375 * 3],
            1242,
            375,
            image::ExtendedColorType::Rgb8,
        )
        .unwrap();
        std::fs::write(root.join(format!("image_02/0001/{frame:06}.png")), &png).unwrap();
    }
    // Frame 4: a cut-off point file and an image that is not one.
    std::fs::write(root.join("velodyne/0001/000004.bin"), [0u8; 18]).unwrap();
    std::fs::write(root.join("image_02/0001/000004.png"), b"not an image").unwrap();
    let r = root.to_str().unwrap();
    let (all, bp) = record_cli(&["replay", "--kitti", r, "--kitti-split", "0001", "--frame-range", "0..5"]);
    let ids = field_texts(&all, "cbmot/world/gt", "cbmot.GroundTruth:instance");
    let counts = field_scalars(&all, "cbmot/world/gt", "cbmot.GroundTruth:lidar_points");
    let (mut exact, mut total) = (0, 0);
    for ((f, id), n) in &expected {
        let k = ids[f].iter().position(|i| i == id).unwrap_or_else(|| panic!("GT {id} at frame {f}"));
        let got = counts[f][k] as usize;
        assert!(got >= *n, "{id} at frame {f}: {got} points recorded, {n} placed in it");
        exact += (got == *n) as usize;
        total += 1;
    }
    assert!(total > 5 && exact * 5 >= total * 4, "{exact} of {total} boxes hold exactly the points placed in them");
    let points = positions_at(&all, "sensors/lidar");
    for f in 0..4 {
        let n: usize = expected.iter().filter(|((g, _), _)| *g == f).map(|(_, n)| n).sum();
        assert_eq!(points[&f].len(), n + 1, "frame {f}: every point of the file");
    }
    assert!(!points.contains_key(&4), "the cut-off file is left out");
    assert!(all.iter().any(|c| path_of(c) == "sensors/cameras/image_02/image"), "image_02 recorded");
    let (views, _) = views(&bp);
    assert_eq!(views.values().filter(|(class, _)| class == "2D").count(), 1);
}

/// Another tracker's decisions (`replay --results R --decisions D`) are drawn as cbmot's own:
/// cbmot's tracker, written out as a results file and a decisions file the way a user's
/// tracker would write its own, records the same matches (tracklet and cost), births and
/// states of its written boxes as cbmot's own replay of the same run, and its deaths where it
/// last wrote them.
#[test]
fn a_results_replay_with_decisions_draws_that_trackers_matches_births_and_deaths() {
    let dir = tempfile::tempdir().unwrap();
    let cli = <cbmot::cli::Cli as clap::Parser>::try_parse_from(["cbmot", "replay"]).unwrap();
    let cbmot::cli::Command::Replay(a) = cli.command else { panic!() };
    let frames = a.input.load_raw().unwrap().frames;
    let scene = frames[0].scene.clone();
    let mut tracker = Tracker::new(TrackerConfig::preset(Preset::Cbmot));
    let (mut results, mut lines) = (serde_json::Map::new(), Vec::new());
    for (i, f) in frames.iter().enumerate().take_while(|(_, f)| f.scene == scene) {
        let mut tr = FrameTrace::default();
        let out = tracker.step(FrameInput::from_frame(i, f), Some(&mut tr));
        let boxes: Vec<serde_json::Value> = out
            .iter()
            .map(|b| {
                serde_json::json!({
                    "sample_token": f.token, "translation": b.geom.translation, "size": b.geom.size,
                    "rotation": b.geom.rotation, "velocity": b.geom.velocity, "tracking_id": b.id.to_string(),
                    "tracking_name": b.class.name(), "tracking_score": b.score,
                })
            })
            .collect();
        results.insert(f.token.clone(), serde_json::Value::Array(boxes));
        // What the tracker decided about each box it wrote, as a user's tracker states it.
        let tracks: Vec<serde_json::Value> = tr
            .tracklets
            .iter()
            .filter(|s| s.output)
            .map(|s| match s.kind {
                StepKind::Matched { det, cost } => serde_json::json!({"tracking_id": s.id.to_string(),
                    "state": "matched", "detection": det, "cost": cost, "score_before": s.c_prev}),
                StepKind::Born { det, .. } => {
                    serde_json::json!({"tracking_id": s.id.to_string(), "state": "born", "detection": det})
                }
                _ => {
                    serde_json::json!({"tracking_id": s.id.to_string(), "state": "coasting", "score_before": s.c_prev})
                }
            })
            .collect();
        let deaths: Vec<serde_json::Value> = tr
            .deaths()
            .map(|s| match s.kind {
                StepKind::Died { reason: DeathReason::Score, .. } => {
                    serde_json::json!({"tracking_id": s.id, "reason": "score"})
                }
                StepKind::Died { reason: DeathReason::MaxAge, .. } => {
                    serde_json::json!({"tracking_id": s.id, "reason": "max-age"})
                }
                _ => serde_json::json!({"tracking_id": s.id}),
            })
            .collect();
        lines.push(serde_json::json!({"token": f.token, "tracks": tracks, "deaths": deaths}).to_string());
    }
    let meta = serde_json::json!({"use_camera": false, "use_lidar": true, "use_radar": false, "use_map": false, "use_external": false});
    let r = dir.path().join("mine.json");
    std::fs::write(&r, serde_json::to_vec(&serde_json::json!({"meta": meta, "results": results})).unwrap()).unwrap();
    let d = dir.path().join("mine-decisions.jsonl");
    std::fs::write(&d, lines.join("\n")).unwrap();

    let (given, _) = record_cli(&[
        "replay",
        "--results",
        r.to_str().unwrap(),
        "--decisions",
        d.to_str().unwrap(),
        "--scene",
        &scene,
        "--label",
        "cbmot",
    ]);
    let (own, _) = record_cli(&["replay", "--scene", &scene, "--label", "cbmot"]);
    let written = field_texts(&own, "cbmot/world/tracklets", "cbmot.Tracklet:id");
    // The IDs an entity holds in frame `f` that the tracker wrote there.
    let of_written = |all: &[Chunk], path: &str, f: i64| -> Vec<String> {
        let w = written.get(&f).cloned().unwrap_or_default();
        let ids = field_texts(all, path, "cbmot.Tracklet:id").remove(&f).unwrap_or_default();
        let mut v: Vec<String> = ids.into_iter().filter(|id| w.contains(id)).collect();
        v.sort();
        v
    };
    let (mut matches, mut births, mut deaths) = (0, 0, 0);
    for f in 0..lines.len() as i64 {
        // Matches: the same tracklets at the same costs.
        let pairs = |all: &[Chunk]| {
            let ids = field_scalars(all, "cbmot/world/matches", "cbmot.Match:tracklet").remove(&f).unwrap_or_default();
            let costs = field_scalars(all, "cbmot/world/matches", "cbmot.Match:cost").remove(&f).unwrap_or_default();
            let w = written.get(&f).cloned().unwrap_or_default();
            let mut v: Vec<(u32, u64)> = ids
                .iter()
                .zip(costs)
                .filter(|(x, _)| w.contains(&format!("T{x}")))
                .map(|(x, c)| (*x as u32, c.to_bits()))
                .collect();
            v.sort();
            v
        };
        assert_eq!(pairs(&given), pairs(&own), "frame {f}: matches");
        matches += pairs(&given).len();
        let b = of_written(&given, "cbmot/world/births", f);
        assert_eq!(b, of_written(&own, "cbmot/world/births", f), "frame {f}: births");
        births += b.len();
        // Each written box's state is the tracker's.
        let states = |all: &[Chunk]| {
            let ids = field_texts(all, "cbmot/world/tracklets", "cbmot.Tracklet:id").remove(&f).unwrap_or_default();
            let st = field_texts(all, "cbmot/world/tracklets", "cbmot.Tracklet:state").remove(&f).unwrap_or_default();
            let mut v: Vec<(String, String)> = ids.into_iter().zip(st).collect();
            v.sort();
            v
        };
        assert_eq!(states(&given), states(&own), "frame {f}: states");
        // Deaths: the tracker's, of IDs it wrote, where they were last written.
        let dead = field_texts(&given, "cbmot/world/deaths", "cbmot.Tracklet:id").remove(&f).unwrap_or_default();
        let own_dead = field_texts(&own, "cbmot/world/deaths", "cbmot.Tracklet:id").remove(&f).unwrap_or_default();
        assert!(dead.iter().all(|id| own_dead.contains(id)), "frame {f}: {dead:?} not in {own_dead:?}");
        deaths += dead.len();
    }
    assert!(matches > 50 && births > 5 && deaths > 2, "{matches} matches, {births} births, {deaths} deaths");
    let log = all_texts(&given, "cbmot/events", rerun::TextLog::descriptor_text().component.as_str());
    assert!(log.iter().any(|t| t.contains("born (started by its tracker)")), "{:?}", &log[..log.len().min(5)]);
    assert!(log.iter().any(|t| t.contains("died: score at or below dlt-th (last written c=")), "{log:?}");
}
