//! synth → load → validate → write → reload, and the bundled demo's reproducibility.

mod common;

use std::path::Path;

use cbmot::data::frames::MissingFrames;
use cbmot::data::input::{FrameSource, InputSpec};
use cbmot::data::output::write_detections;
use cbmot::data::results::DetectionOptions;
use cbmot::synth::{write_dataroot, SynthConfig};

fn spec(root: &Path, dets: &Path) -> InputSpec {
    InputSpec {
        detections: dets.to_owned(),
        frames: FrameSource::NuScenes {
            dataroot: root.to_owned(),
            version: "v1.0-synth".into(),
            split: "synth_val".into(),
        },
        options: DetectionOptions::default(),
        missing: MissingFrames::Error,
    }
}

#[test]
fn synth_load_write_reload_is_identical() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = SynthConfig { seed: 7, scenes: 2, frames: 12, objects: 25, ..Default::default() };
    let summary = write_dataroot(dir.path(), &cfg).unwrap();
    assert_eq!(summary.frames, 24);
    let first = spec(dir.path(), &dir.path().join("detections.json")).load().unwrap();
    assert_eq!(first.frames.len(), 24);
    assert_eq!(first.frames.iter().filter(|f| f.first).count(), 2);
    let n: usize = first.frames.iter().map(|f| f.detections.len()).sum();
    assert_eq!(n, summary.detections);

    let out = dir.path().join("rewritten.json");
    write_detections(&out, &first.frames, &serde_json::json!({"use_lidar": true})).unwrap();
    let second = spec(dir.path(), &out).load().unwrap();
    assert_eq!(first.frames, second.frames);

    // The frames file written beside it gives the same order and timestamps.
    let via_file = InputSpec {
        frames: FrameSource::File(dir.path().join("frames.json")),
        ..spec(dir.path(), &dir.path().join("detections.json"))
    }
    .load()
    .unwrap();
    for (a, b) in via_file.frames.iter().zip(&first.frames) {
        assert_eq!((&a.token, a.timestamp, a.first), (&b.token, b.timestamp, b.first));
    }

    // Ground truth and ego poses load from the generated tables.
    let gt = cbmot::data::nuscenes::load_gt(dir.path(), "v1.0-synth", "synth_val").unwrap();
    assert_eq!(gt.samples.len(), 24);
    assert!(gt.samples.iter().all(|s| !s.bike_racks.is_empty()), "every scene has a bike rack");
    assert!(gt.samples.iter().map(|s| s.boxes.len()).sum::<usize>() > 100);
}

#[test]
fn synth_is_deterministic_and_seeded() {
    let (a, b, c) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let cfg = SynthConfig { scenes: 2, frames: 5, ..Default::default() };
    write_dataroot(a.path(), &cfg).unwrap();
    write_dataroot(b.path(), &cfg).unwrap();
    write_dataroot(c.path(), &SynthConfig { seed: 1, ..cfg }).unwrap();
    let read = |d: &Path| std::fs::read(d.join("detections.json")).unwrap();
    assert_eq!(read(a.path()), read(b.path()));
    assert_ne!(read(a.path()), read(c.path()));
}

fn files(dir: &Path) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            out.extend(files(&p));
        } else {
            out.push(p);
        }
    }
    out.sort();
    out
}

#[test]
fn bundled_demo_is_regenerated_byte_for_byte() {
    let demo = common::root().join("data/demo");
    let dir = tempfile::tempdir().unwrap();
    // `cbmot synth --out data/demo` with every option at its default.
    write_dataroot(dir.path(), &SynthConfig::default()).unwrap();
    let (ours, theirs) = (files(dir.path()), files(&demo));
    let rel = |v: &[std::path::PathBuf], base: &Path| {
        v.iter().map(|p| p.strip_prefix(base).unwrap().to_owned()).collect::<Vec<_>>()
    };
    assert_eq!(rel(&ours, dir.path()), rel(&theirs, &demo));
    for (a, b) in ours.iter().zip(&theirs) {
        assert!(
            std::fs::read(a).unwrap() == std::fs::read(b).unwrap(),
            "{} differs; regenerate with `cargo run --release -- synth --out data/demo`",
            b.display()
        );
    }
    let total: u64 = theirs.iter().map(|p| p.metadata().unwrap().len()).sum();
    // A few MB: the sensor files (sparse points, small images) are half of it.
    assert!(total < 8_000_000, "demo is {total} bytes");
}

#[test]
fn gt_loader_needs_only_the_minimal_tables() {
    // Counts computed from the tables with an independent script (category → class mapping).
    let gt = cbmot::data::nuscenes::load_gt(&common::golden("nuscenes-eval/minimal"), "v1.0-mini", "mini_val").unwrap();
    assert_eq!(gt.samples.len(), 80);
    assert_eq!(gt.samples.iter().map(|s| s.boxes.len()).sum::<usize>(), 2029);
    assert_eq!(gt.samples.iter().map(|s| s.bike_racks.len()).sum::<usize>(), 80);
    assert_eq!(gt.samples[0].token, "3e2fda60b623868c71dabcc35c0259a1");
    assert_eq!(gt.samples[0].timestamp_us, 1532999999999788);
    assert_eq!(gt.samples[0].ego, [1784.9884729052446, 1102.9105724750195, 0.0]);
    assert_eq!(gt.samples[0].scene, "scene-0103");
}

#[test]
fn custom_split_from_splits_json() {
    let root = common::golden("nuscenes-eval/custom_s9");
    let gt = cbmot::data::nuscenes::load_gt(&root, "v0-synthetic", "my_split").unwrap();
    assert_eq!(gt.samples.len(), 90);
    assert_eq!(gt.samples.iter().map(|s| s.boxes.len()).sum::<usize>(), 2464);
    let order = cbmot::data::nuscenes::split_samples(&root, "v0-synthetic", "my_split").unwrap();
    assert_eq!(order.frames.iter().filter(|f| f.first).count(), 3);
    // µs → s per frame as the reference converts.
    assert_eq!(order.frames[0].timestamp, std::hint::black_box(1533000000001057i64) as f64 * 1e-6);
    let e = cbmot::data::nuscenes::split_samples(&root, "v0-synthetic", "nope").unwrap_err().to_string();
    assert!(e.contains("no split named \"nope\"") && e.contains("my_split"), "{e}");
}

/// `--sensor-scenes N`: the first N scenes' sensor files only, the tables unchanged; and the
/// sensor data draws no random stream, so detections and annotations do not depend on it.
#[test]
fn sensor_files_for_the_first_scenes_only_and_nothing_else_changes() {
    use cbmot::synth::SensorLevel;
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let cfg = SynthConfig { scenes: 2, frames: 4, ..Default::default() };
    write_dataroot(a.path(), &SynthConfig { sensor_scenes: Some(1), ..cfg.clone() }).unwrap();
    write_dataroot(b.path(), &SynthConfig { sensors: SensorLevel::None, ..cfg }).unwrap();
    assert_eq!(std::fs::read_dir(a.path().join("samples/LIDAR_TOP")).unwrap().count(), 4, "scene 0's 4 frames");
    assert_eq!(std::fs::read_dir(a.path().join("samples/CAM_FRONT")).unwrap().count(), 4);
    assert!(!b.path().join("samples").exists());
    for f in ["detections.json", "camera_tracks.json", "v1.0-synth/sample_annotation.json"] {
        assert!(std::fs::read(a.path().join(f)).unwrap() == std::fs::read(b.path().join(f)).unwrap(), "{f}");
    }
}
