//! Reads a recording back (in-memory sink) and checks it against the tracker's trace and output.

use std::collections::HashMap;

use cbmot::data::frames::MissingFrames;
use cbmot::data::input::{FrameSource, InputSpec};
use cbmot::data::results::DetectionOptions;
use cbmot::record::{blueprint, FrameView, Recording, RunRecorder};
use cbmot::synth::{write_dataroot, SynthConfig};
use cbmot::tracker::config::{Preset, TrackerConfig};
use cbmot::tracker::trace::{FrameTrace, StepKind};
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
    let (recording, storage) = Recording::memory("test", blueprint::replay(&run.paths, &[])).unwrap();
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
    let (recording, storage) = Recording::memory("test", blueprint::replay(&run.paths, &[])).unwrap();
    run.begin(recording.stream()).unwrap();
    let (mut n_pairs, mut births) = (Vec::new(), Vec::new());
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
            },
        )
        .unwrap();
        n_pairs.push(ftr.pairs.len());
        births.extend(ftr.births.iter().map(|&b| (i as i64, b)));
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
    let rec = Recording::create(&out, "t", blueprint::replay(&p, &[])).unwrap();
    rec.set_time(0, 1.0);
    rec.stream().log("r/events", &rerun::TextLog::new("hello")).unwrap();
    drop(rec);
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0, "no .rrd and no .partial");
    let rec = Recording::create(&out, "t", blueprint::replay(&p, &[])).unwrap();
    rec.stream().log("r/events", &rerun::TextLog::new("hello")).unwrap();
    assert_eq!(rec.finish().unwrap().as_deref(), Some(out.as_path()));
    assert!(out.metadata().unwrap().len() > 100);
    assert!(!dir.path().join("x.rrd.partial").exists());
}
