//! The Waymo tracking metric against the official library: every case of
//! tests/golden/waymo/*.json holds inputs and the metrics the official op
//! (`py_metrics_ops.tracking_metrics`, waymo-open-dataset 1.6.7) computed for them
//! (scripts/waymo_goldens.py). Every breakdown value must agree to 1e-5 and every score
//! cutoff exactly. The `.bin` and `.tfrecord` files were written by the official protos.

use std::path::{Path, PathBuf};

use cbmot::data::waymo::{read_frames, read_objects, ObjectType, Role, WaymoBox, WaymoObject};
use cbmot::eval::waymo::{breakdown_names, evaluate, event_cutoff, failure_events, group, Config, WaymoEventKind};
use serde_json::Value;

fn golden_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden/waymo")
}

fn wbox(v: &Value) -> WaymoBox {
    let b: Vec<f64> = v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    WaymoBox { center: [b[0], b[1], b[2]], length: b[3], width: b[4], height: b[5], heading: b[6] }
}

fn kind(v: &Value) -> ObjectType {
    ObjectType::from_proto(v.as_i64().unwrap() as i32).unwrap()
}

/// Rows as the golden holds them: predictions `[context, ts, box, type, score, id, nlz]`,
/// ground truth `[context, ts, box, type, id, difficulty]`. The op fills the detection
/// difficulty only (waymo-eval §6): the tracking difficulty stays unset.
fn objects(case: &Value) -> (Vec<WaymoObject>, Vec<WaymoObject>) {
    let base = |r: &[Value]| WaymoObject {
        context: r[0].as_str().unwrap().to_string(),
        timestamp: r[1].as_i64().unwrap(),
        bx: wbox(&r[2]),
        kind: kind(&r[3]),
        id: String::new(),
        score: 1.0,
        overlap_with_nlz: false,
        detection_difficulty: 0,
        tracking_difficulty: 0,
        speed: None,
    };
    let preds = case["predictions"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| {
            let r = r.as_array().unwrap();
            WaymoObject {
                score: r[4].as_f64().unwrap() as f32,
                id: r[5].as_str().unwrap().to_string(),
                overlap_with_nlz: r[6].as_bool().unwrap(),
                ..base(r)
            }
        })
        .collect();
    let gts = case["ground_truths"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| {
            let r = r.as_array().unwrap();
            WaymoObject {
                id: r[4].as_str().unwrap().to_string(),
                detection_difficulty: r[5].as_i64().unwrap() as u8,
                ..base(r)
            }
        })
        .collect();
    (preds, gts)
}

fn cases() -> Vec<(String, Value)> {
    let mut v: Vec<(String, Value)> = std::fs::read_dir(golden_dir())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "json") && p.file_stem().unwrap() != "frames")
        .map(|p| {
            (
                p.file_stem().unwrap().to_string_lossy().into_owned(),
                serde_json::from_slice(&std::fs::read(&p).unwrap()).unwrap(),
            )
        })
        .collect();
    v.sort_by(|a, b| a.0.cmp(&b.0));
    v
}

/// Differences from the golden's metrics, as lines.
fn differences(name: &str, preds: &[WaymoObject], gts: &[WaymoObject], golden: &Value) -> Vec<String> {
    let e = evaluate(&group(preds, gts), &Config::default());
    let want = golden["metrics"].as_array().unwrap();
    assert_eq!(want.len(), 32, "{name}");
    let mut bad = Vec::new();
    for (got, want) in e.breakdowns.iter().zip(want) {
        assert_eq!(got.name, want["name"].as_str().unwrap(), "{name}: breakdown order");
        let values =
            [("mota", got.mota), ("motp", got.motp), ("miss", got.miss), ("mismatch", got.mismatch), ("fp", got.fp)];
        for (field, v) in values {
            let w = want[field].as_f64().unwrap();
            if (v as f64 - w).abs() > 1e-5 {
                bad.push(format!("{name} {} {field}: cbmot {v}, official {w}", got.name));
            }
        }
        let w = want["score_cutoff"].as_f64().unwrap() as f32;
        if got.score_cutoff != w {
            bad.push(format!("{name} {} score_cutoff: cbmot {}, official {w}", got.name, got.score_cutoff));
        }
    }
    bad
}

#[test]
fn every_breakdown_agrees_with_the_official_op() {
    let cases = cases();
    assert!(cases.len() >= 6, "golden cases missing from {}", golden_dir().display());
    let mut bad = Vec::new();
    let mut nonzero = 0;
    for (name, case) in &cases {
        let (preds, gts) = objects(case);
        bad.extend(differences(name, &preds, &gts, case));
        nonzero += case["metrics"].as_array().unwrap().iter().filter(|m| m["mota"].as_f64().unwrap() != 0.0).count();
    }
    // The cases say something: most breakdowns have a positive MOTA somewhere.
    assert!(nonzero > 100, "only {nonzero} non-zero MOTAs in the goldens");
    assert!(bad.is_empty(), "{} differences:\n{}", bad.len(), bad.join("\n"));
}

#[test]
fn the_breakdown_names_are_the_official_ones() {
    let (_, case) = &cases()[0];
    let want: Vec<&str> = case["metrics"].as_array().unwrap().iter().map(|m| m["name"].as_str().unwrap()).collect();
    assert_eq!(breakdown_names(), want);
}

/// The official protos wrote these `Objects` files from the golden rows: cbmot reads the same
/// rows back, and their evaluation equals the op's.
#[test]
fn objects_files_written_by_the_official_protos_read_back_as_the_rows() {
    for name in ["duplicates_nlz", "sparse_frames"] {
        let case: Value =
            serde_json::from_slice(&std::fs::read(golden_dir().join(format!("{name}.json"))).unwrap()).unwrap();
        let (preds, gts) = objects(&case);
        let p = read_objects(&golden_dir().join(format!("{name}-pred.bin")), Role::Results).unwrap();
        let g = read_objects(&golden_dir().join(format!("{name}-gt.bin")), Role::GroundTruth).unwrap();
        assert_eq!(p, preds, "{name} predictions");
        assert_eq!(g, gts, "{name} ground truth");
        let bad = differences(name, &p, &g, &case);
        assert!(bad.is_empty(), "{}", bad.join("\n"));
    }
}

/// A segment file written by TensorFlow's TFRecordWriter with the official `Frame` proto
/// (camera images included): contexts, timestamps, poses and labels as the protos decode them.
#[test]
fn a_tfrecord_of_official_frames_reads_as_the_protos_decode_it() {
    let want: Value = serde_json::from_slice(&std::fs::read(golden_dir().join("frames.json")).unwrap()).unwrap();
    let got = read_frames(&golden_dir().join("frames.tfrecord")).unwrap();
    let want = want["frames"].as_array().unwrap();
    assert_eq!(got.len(), want.len());
    for (g, w) in got.iter().zip(want) {
        assert_eq!(g.context, w["context"].as_str().unwrap());
        assert_eq!(g.timestamp, w["timestamp_micros"].as_i64().unwrap());
        let pose: Vec<f64> = w["pose"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
        assert_eq!(g.pose.to_vec(), pose);
        let labels = w["laser_labels"].as_array().unwrap();
        assert_eq!(g.labels.len(), labels.len());
        for (l, wl) in g.labels.iter().zip(labels) {
            assert_eq!(l.bx, wbox(&wl["box"]));
            assert_eq!(l.kind, kind(&wl["type"]));
            assert_eq!(l.id, wl["id"].as_str().unwrap());
            assert_eq!(l.detection_difficulty as i64, wl["detection_difficulty_level"].as_i64().unwrap());
            assert_eq!(l.tracking_difficulty as i64, wl["tracking_difficulty_level"].as_i64().unwrap());
            let speed = wl["speed"].as_array().map(|s| [s[0].as_f64().unwrap(), s[1].as_f64().unwrap()]);
            assert_eq!(l.speed, speed);
        }
    }
}

/// The failure events are the evaluation's own: at each type's LEVEL_2 cutoff, their counts
/// are the breakdown's false positives, misses, mismatches (switches and evictions) and matches.
#[test]
fn failure_events_add_up_to_the_evaluations_counts() {
    let mut kinds_seen = std::collections::BTreeSet::new();
    for (name, case) in cases() {
        let (preds, gts) = objects(&case);
        let contexts = group(&preds, &gts);
        let cfg = Config::default();
        let e = evaluate(&contexts, &cfg);
        let events = failure_events(&contexts, &cfg, &e);
        for t in ObjectType::ALL {
            let b = e.breakdowns.iter().find(|b| b.name == format!("OBJECT_TYPE_{}_LEVEL_2", t.proto_name())).unwrap();
            if b.objects == 0 {
                continue;
            }
            let n = |k: WaymoEventKind| events.iter().filter(|v| v.object_type == t && v.kind == k).count() as i64;
            let got = (
                n(WaymoEventKind::FalsePositive),
                n(WaymoEventKind::Miss),
                n(WaymoEventKind::IdSwitch) + n(WaymoEventKind::Eviction),
                n(WaymoEventKind::Match) + n(WaymoEventKind::IdSwitch),
            );
            assert_eq!(got, (b.false_positives, b.misses, b.mismatches, b.matches), "{name} {}", t.name());
            assert!(events.iter().filter(|v| v.object_type == t).all(|v| v.cutoff == event_cutoff(&e, t)));
        }
        kinds_seen.extend(events.iter().map(|v| format!("{:?}", v.kind)));
    }
    // The goldens hold every kind of event.
    assert_eq!(kinds_seen.len(), 5, "{kinds_seen:?}");
}

/// The official `frame_utils.convert_range_image_to_point_cloud` (first return, every laser)
/// and camera model (`world_to_image`) on a frame built with the official protos
/// (scripts/waymo_sensor_goldens.py): cbmot's decoding gives the same points, in the same
/// order, and its pinholes put world points on the same pixels.
#[test]
fn range_images_and_cameras_decode_as_the_official_code_does() {
    use cbmot::data::waymo::sensors::{points, read, shots, RecordAt};
    let dir = golden_dir().join("../waymo_sensors");
    let at = RecordAt { file: dir.join("segment.tfrecord"), offset: 0 };
    let golden: Value = serde_json::from_str(&std::fs::read_to_string(dir.join("points.json")).unwrap()).unwrap();
    let mut frame = at.read().unwrap();
    let ours = points(&frame).unwrap().expect("range images");
    let want = golden["points"].as_array().unwrap();
    assert_eq!(ours.len(), want.len(), "points per laser (official): {}", golden["per_laser"]);
    // The official code computes in float32: 75 m ranges and a world pose at 130 m agree to
    // about 1e-5 m.
    let mut worst = 0.0f64;
    for (k, (p, w)) in ours.iter().zip(want).enumerate() {
        for c in 0..4 {
            let d = (p[c] - w[c].as_f64().unwrap()).abs();
            assert!(d < 2e-4, "point {k} coordinate {c}: cbmot {p:?}, official {w}");
            worst = worst.max(d);
        }
    }
    eprintln!("{} points, largest difference {worst:.2e}", ours.len());

    let proj: Value = serde_json::from_str(&std::fs::read_to_string(dir.join("projections.json")).unwrap()).unwrap();
    let channels: Vec<String> = ["FRONT", "SIDE_LEFT"].map(String::from).to_vec();
    let (cams, faults) = shots(&mut frame, &channels, &at.file);
    assert!(faults.is_empty(), "{faults:?}");
    // Shots are camera → vehicle; the frame's pose takes them to the world, as a replay does.
    let pose = {
        let r = cbmot::data::waymo::read_frames(&at.file).unwrap();
        cbmot::data::waymo::input::Pose::of(&r[0].pose).rigid()
    };
    let sensed = read(&at, &pose, &channels).unwrap();
    assert_eq!(sensed.points.as_ref().map(Vec::len), Some(want.len()));
    assert_eq!(cams.len(), 2);
    let world: Vec<[f64; 3]> =
        proj["world_points"].as_array().unwrap().iter().map(|p| [0, 1, 2].map(|i| p[i].as_f64().unwrap())).collect();
    for (cam, (shot, _)) in proj["cameras"].as_array().unwrap().iter().zip(&sensed.shots) {
        assert_eq!(cam["camera"].as_str().unwrap(), shot.channel);
        let k = shot.intrinsic;
        for (p, uv) in world.iter().zip(cam["uv_ok"].as_array().unwrap()) {
            let c = shot.to_global.inverse() * nalgebra::Point3::new(p[0], p[1], p[2]);
            let ok = uv[2].as_f64().unwrap() == 1.0;
            assert_eq!(c.z > 0.0, ok, "{}: {p:?} in front of the camera", shot.channel);
            if ok {
                let (u, v) = (k[0][0] * c.x / c.z + k[0][2], k[1][1] * c.y / c.z + k[1][2]);
                let (wu, wv) = (uv[0].as_f64().unwrap(), uv[1].as_f64().unwrap());
                assert!(
                    (u - wu).abs() < 1e-6 * wu.abs().max(1.0) && (v - wv).abs() < 1e-6 * wv.abs().max(1.0),
                    "{}: {p:?} at ({u}, {v}), official ({wu}, {wv})",
                    shot.channel
                );
            }
        }
    }
}
