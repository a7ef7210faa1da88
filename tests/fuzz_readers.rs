//! A fuzz target per reader: arbitrary bytes, and valid files with random bytes replaced,
//! inserted or cut, through every reader of user data. Each must return (a value or an error),
//! never panic, hang or allocate without bound. Bounded: 256 cases per reader (about a second
//! each in the release profile), so that they run inside `cargo test --release` in CI.

mod common;

use std::path::Path;

use proptest::prelude::*;

/// Arbitrary bytes, or `valid` with a few bytes replaced, inserted or removed, or cut short.
fn input(valid: &'static [u8]) -> impl Strategy<Value = Vec<u8>> {
    let edit = (any::<u16>(), 0u8..3, any::<u8>());
    prop_oneof![
        proptest::collection::vec(any::<u8>(), 0..512),
        (proptest::collection::vec(edit, 1..8), any::<u16>()).prop_map(move |(edits, cut)| {
            let mut v = valid.to_vec();
            for (at, kind, b) in edits {
                if v.is_empty() {
                    v.push(b);
                    continue;
                }
                let k = at as usize % v.len();
                match kind {
                    0 => v[k] = b,
                    1 => v.insert(k, b),
                    _ => {
                        v.remove(k);
                    }
                }
            }
            if cut % 4 == 0 && !v.is_empty() {
                v.truncate(cut as usize % v.len());
            }
            v
        }),
    ]
}

fn config() -> ProptestConfig {
    ProptestConfig { cases: 256, ..ProptestConfig::default() }
}

/// Writes `bytes` to a file and returns its path (inside `dir`).
fn file(dir: &Path, name: &str, bytes: &[u8]) -> std::path::PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

const FRAMES: &[u8] = br#"{"frames": [{"token": "t0", "timestamp": 100.0, "first": true}, {"token": "t1", "timestamp": 100.5, "first": false}]}"#;
const DETS: &[u8] = br#"{"meta": {"use_lidar": true}, "results": {"t0": [{"sample_token": "t0", "translation": [1.0, 2.0, 0.5], "size": [1.9, 4.5, 1.6], "rotation": [1, 0, 0, 0], "velocity": [1.0, 0.0], "detection_name": "car", "detection_score": 0.9, "attribute_name": ""}], "t1": []}}"#;
const TRACKS: &[u8] = br#"{"meta": {}, "results": {"t0": [{"sample_token": "t0", "translation": [1.0, 2.0, 0.5], "size": [1.9, 4.5, 1.6], "rotation": [1, 0, 0, 0], "velocity": [NaN, 0.0], "tracking_id": "3", "tracking_name": "car", "tracking_score": Infinity}]}}"#;
const HOTA_INPUT: &[u8] = br#"{"similarity": "3D IoU", "identity_threshold": 0.5, "classes": [{"class": "car", "threshold": 0.4, "iou_threshold": 0.25, "sequences": [{"name": "a", "num_gt_ids": 2, "num_tracker_ids": 3, "frames": [{"gt_ids": [0, 1], "tracker_ids": [2, 0], "pairs": [[0, 1, 0.8], [1, 0, 0.5]]}, {"gt_ids": [1], "tracker_ids": [1], "similarity": [0.7]}, {"gt_ids": [], "tracker_ids": [1], "pairs": []}]}]}]}"#;
const KITTI_DET: &[u8] = b"0,2,700,170,850,280,11.7,1.56,1.61,3.83,3.02,1.68,13.19,-1.57,-1.80\n1,2,701,171,851,281,1.7,1.56,1.61,3.83,3.02,1.68,13.29,-1.57,-1.80\n";
const KITTI_LABEL: &[u8] = b"0 1 Car 0 0 -1.8 700 170 850 280 1.56 1.61 3.83 3.02 1.68 13.19 -1.57 0.5\n0 -1 DontCare -1 -1 -10 100 150 220 230 -1000 -1000 -1000 -10 -10 -10 -10\n";
const SEQMAP: &[u8] = b"0000 empty 000000 000059\n0003 empty 000000 000044\n";
const CALIB: &[u8] = b"P0: 700 0 600 0 0 700 180 0 0 0 1 0\nP1: 700 0 600 0 0 700 180 0 0 0 1 0\nP2: 700 0 600 0 0 700 180 0 0 0 1 0\nP3: 700 0 600 0 0 700 180 0 0 0 1 0\nR_rect 1 0 0 0 1 0 0 0 1\nTr_velo_cam 1 0 0 0 0 1 0 0 0 0 1 0\nTr_imu_velo 1 0 0 0 0 1 0 0 0 0 1 0\n";
/// Two points of 5 float32 (x, y, z, intensity, ring), as a nuScenes `.pcd.bin` holds them.
const POINTS: &[u8] = &[
    0, 0, 128, 63, 0, 0, 0, 64, 0, 0, 0, 63, 0, 0, 32, 65, 0, 0, 0, 0, 0, 0, 64, 64, 0, 0, 128, 64, 0, 0, 0, 0, 0, 0,
    200, 66, 0, 0, 128, 63,
];
/// A JPEG's start: SOI, an APP0 (JFIF) segment, then a baseline frame header (SOF0) of
/// 1600 × 900, 3 components.
const JPEG_HEAD: &[u8] = b"\xff\xd8\xff\xe0\x00\x10JFIF\x00\x01\x01\x00\x00\x01\x00\x01\x00\x00\xff\xc0\x00\x11\x08\x03\x84\x06\x40\x03\x01\x22\x00\x02\x11\x01\x03\x11\x01";
/// A PNG's signature and the start of its header.
const PNG_HEAD: &[u8] = b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR\0\0\x04\xda\0\0\x01\x77\x08\x02";
/// The one-frame segment of tests/golden/waymo_sensors (official protos): one TFRecord record.
const WAYMO_FRAME: &[u8] = include_bytes!("golden/waymo_sensors/segment.tfrecord");
/// A `MatrixFloat` of shape [2, 2, 4]: four pixels of range, intensity, elongation, NLZ.
const RANGE_MATRIX: &[u8] = &[
    0x0a, 64, 0, 0, 0x20, 0x41, 0, 0, 0, 0x3f, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0x80, 0xbf, 0, 0, 0, 0x3f, 0, 0, 0, 0, 0,
    0, 0, 0, 0, 0, 0xa0, 0x40, 0, 0, 0, 0x3f, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0x48, 0x42, 0, 0, 0, 0x3f, 0, 0, 0, 0, 0,
    0, 0, 0, 0x12, 6, 0x08, 2, 0x08, 2, 0x08, 4,
];
const MOT: &[u8] = b"1,1,10,20,30,40,1,-1,-1,-1\n2,1,11,21,30,40,1,-1,-1,-1\n";
/// Two frames of another tracker's decisions (`replay --decisions`) about the boxes of [`given`].
const DECISIONS: &[u8] = br#"{"token": "t0", "tracks": [{"tracking_id": "3", "state": "born", "detection": 0}]}
{"token": "t1", "tracks": [{"tracking_id": 3, "state": "matched", "detection": 1, "cost": 0.4, "score_before": 0.9}, {"tracking_id": "4", "state": "coasting"}], "deaths": [{"tracking_id": "9", "reason": "max-age"}]}
"#;

/// The frames and written boxes [`DECISIONS`] is about: T3 in both frames, T4 in the second.
fn given() -> (Vec<cbmot::detections::Frame>, cbmot::data::given::GivenTracks) {
    use cbmot::detections::{BoxGeom, Class, DetRef, Detection, Frame};
    let geom = BoxGeom {
        translation: [1.0, 2.0, 0.5],
        size: [1.9, 4.5, 1.6],
        rotation: [1.0, 0.0, 0.0, 0.0],
        velocity: [0.0; 2],
    };
    let det = Detection { geom, class: Class::Car, score: 0.8, attribute: String::new(), extra: vec![] };
    let frame = |token: &str, first: bool| Frame {
        token: token.into(),
        timestamp: 0.0,
        first,
        scene: "s".into(),
        detections: vec![det.clone(), det.clone()],
        skipped_unknown: 0,
    };
    let out = |id: u32| cbmot::tracker::OutputBox {
        id,
        class: Class::Car,
        score: 0.8,
        geom,
        src: DetRef { frame: 0, index: 0 },
    };
    let given = cbmot::data::given::GivenTracks {
        path: "r.json".into(),
        files: vec![],
        outputs: vec![vec![out(3)], vec![out(3), out(4)]],
        names: None,
        kitti: false,
        waymo: None,
        notes: vec![],
        decisions: None,
    };
    (vec![frame("t0", true), frame("t1", false)], given)
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn frames_file(bytes in input(FRAMES)) {
        let dir = tempfile::tempdir().unwrap();
        let _ = cbmot::data::frames::read_frames_file(&file(dir.path(), "f.json", &bytes));
    }

    #[test]
    fn detection_results_with_their_frames(bytes in input(DETS)) {
        use cbmot::data::input::{FrameSource, InputSpec};
        let dir = tempfile::tempdir().unwrap();
        let spec = InputSpec {
            detections: file(dir.path(), "d.json", &bytes),
            frames: FrameSource::File(file(dir.path(), "f.json", FRAMES)),
            options: Default::default(),
            missing: cbmot::data::frames::MissingFrames::Empty,
        };
        let _ = spec.load();
    }

    #[test]
    fn tracking_results_as_the_evaluation_reads_them(bytes in input(TRACKS)) {
        let dir = tempfile::tempdir().unwrap();
        let _ = cbmot::eval::input::parse_tracking_file(&file(dir.path(), "t.json", &bytes));
    }

    /// Read, and what passes evaluated: the metric must take whatever the reader lets through.
    #[test]
    fn hota_input_files_read_and_evaluated(bytes in input(HOTA_INPUT)) {
        let dir = tempfile::tempdir().unwrap();
        if let Ok(h) = cbmot::data::hota_input::read(&file(dir.path(), "h.json", &bytes)) {
            // Per class, its GT and tracker boxes: what every α's TP + FN and TP + FP must be.
            let boxes: std::collections::HashMap<(String, Option<u64>), (f64, f64)> = h.classes.iter().map(|c| {
                let n = |side: fn(&cbmot::eval::hota::Frame) -> usize| {
                    c.sequences.iter().flat_map(|s| s.1.frames.iter()).map(side).sum::<usize>() as f64
                };
                ((c.class.clone(), c.iou_threshold.map(f64::to_bits)), (n(|f| f.gt_ids.len()), n(|f| f.tracker_ids.len())))
            }).collect();
            let r = cbmot::session::hota::evaluate_hota_file(h);
            let _ = cbmot::session::hota::hota_file_table(&r);
            for (iou, t) in &r.tables {
                for (name, c) in &t.classes {
                let (gt, tr) = boxes[&(name.clone(), iou.map(f64::to_bits))];
                for a in 0..cbmot::eval::hota::N_ALPHAS {
                    prop_assert_eq!(c.hota.hota_tp[a] + c.hota.hota_fn[a], gt, "{} at α {}", name, a);
                    prop_assert_eq!(c.hota.hota_tp[a] + c.hota.hota_fp[a], tr, "{} at α {}", name, a);
                }
                for k in cbmot::eval::hota::KEYS {
                    let v = c.value(k);
                    prop_assert!(v.is_nan() || (0.0..=1.0 + 1e-12).contains(&v), "{} {}: {}", name, k, v);
                }
                }
            }
        }
    }

    #[test]
    fn kitti_detections(bytes in input(KITTI_DET)) {
        let _ = cbmot::data::kitti::parse_detections(Path::new("d.txt"), &String::from_utf8_lossy(&bytes));
    }

    #[test]
    fn kitti_labels_and_results_both_integer_rules(bytes in input(KITTI_LABEL)) {
        use cbmot::data::kitti::{parse_label_rows, Integers};
        let text = String::from_utf8_lossy(&bytes);
        for rule in [Integers::Strict, Integers::Script] {
            for results in [false, true] {
                let _ = parse_label_rows(Path::new("l.txt"), &text, rule, results);
            }
        }
        // And the evaluation on what parsed: no frame count can make it allocate without bound.
        if let Ok(rows) = cbmot::eval::kitti::parse_rows(Path::new("l.txt"), &text, true) {
            let seq = cbmot::eval::kitti::SequenceInput {
                name: "0000".into(),
                n_frames: rows.iter().map(|r| r.frame + 1).max().unwrap_or(0),
                gt: rows.clone(),
                tracker: rows,
            };
            let _ = cbmot::eval::kitti::evaluate(&[seq], &cbmot::eval::kitti::EvalClass::ALL, &[0.5], true);
        }
    }

    #[test]
    fn kitti_seqmap_and_calibration(map in input(SEQMAP), calib in input(CALIB)) {
        let _ = cbmot::data::kitti::parse_seqmap(Path::new("s"), &String::from_utf8_lossy(&map));
        let _ = cbmot::data::kitti::parse_calib(Path::new("c.txt"), &String::from_utf8_lossy(&calib));
    }

    /// Another tracker's decisions, read against the frames and results they are about: a
    /// value whose every box decision names a detection of its frame, or an error naming the file.
    #[test]
    fn decisions_files(bytes in input(DECISIONS)) {
        let dir = tempfile::tempdir().unwrap();
        let (frames, mut given) = given();
        let p = file(dir.path(), "d.jsonl", &bytes);
        match given.read_decisions(&p, &frames) {
            Ok(_) => {
                let d = given.decisions.as_ref().unwrap();
                for (f, fd) in frames.iter().zip(d) {
                    for b in fd.boxes.iter().flatten() {
                        if let cbmot::tracker::replayed::Decided::Matched { det, .. } | cbmot::tracker::replayed::Decided::Born { det } = b.decided {
                            prop_assert!((det as usize) < f.detections.len());
                        }
                    }
                }
            }
            Err(e) => prop_assert!(e.to_string().contains("d.jsonl"), "{}", e),
        }
    }

    #[test]
    fn motchallenge_files(bytes in input(MOT)) {
        let dir = tempfile::tempdir().unwrap();
        let p = file(dir.path(), "gt.txt", &bytes);
        let _ = cbmot::eval::mot::evaluate_mot_files(&p, &p);
    }

    #[test]
    fn lidar_point_files_and_the_points_in_a_box(bytes in input(POINTS)) {
        let dir = tempfile::tempdir().unwrap();
        let p = file(dir.path(), "p.bin", &bytes);
        let g = cbmot::detections::BoxGeom {
            translation: [1.0, 2.0, 0.5],
            size: [2.0, 4.0, 1.5],
            rotation: [1.0, 0.0, 0.0, 0.0],
            velocity: [0.0; 2],
        };
        for stride in [4, 5] {
            if let Ok(pts) = cbmot::data::sensors::read_points(&p, stride) {
                prop_assert_eq!(pts.len() * stride * 4, bytes.len());
                let global: Vec<[f64; 4]> = pts.iter().map(|q| q.map(|v| v as f64)).collect();
                prop_assert!(cbmot::data::sensors::points_in_box(&global, &g) as usize <= global.len());
            }
        }
    }

    #[test]
    fn camera_images(bytes in input(PNG_HEAD)) {
        let dir = tempfile::tempdir().unwrap();
        match cbmot::data::sensors::read_image(&file(dir.path(), "i.png", &bytes)) {
            Ok((data, kind)) => prop_assert!(data == bytes && kind.starts_with("image/")),
            Err(e) => prop_assert!(e.to_string().contains("i.png")),
        }
        // The size is read from the header when the tables do not give it.
        let _ = cbmot::data::sensors::image_size(&bytes);
    }

    #[test]
    fn camera_images_jpeg(bytes in input(JPEG_HEAD)) {
        let dir = tempfile::tempdir().unwrap();
        if let Ok((data, kind)) = cbmot::data::sensors::read_image(&file(dir.path(), "i.jpg", &bytes)) {
            prop_assert!(data == bytes && kind == "image/jpeg");
        }
        let _ = cbmot::data::sensors::image_size(&bytes);
    }

    /// The calibration of a KITTI sequence as the sensor data uses it: a matrix that is not a
    /// rotation (values that overflow to NaN made the conversion run forever) is refused.
    #[test]
    fn kitti_calibration_as_sensor_poses(calib in input(CALIB)) {
        if let Ok(c) = cbmot::data::kitti::parse_calib(Path::new("c.txt"), &String::from_utf8_lossy(&calib)) {
            for t in [cbmot::data::sensors::kitti_velo_to_tracker(&c), cbmot::data::sensors::kitti_camera_to_tracker(&c)].into_iter().flatten() {
                prop_assert!(t.translation.vector.iter().all(|v| v.is_finite()));
            }
        }
    }

    /// A Waymo frame record's sensor fields (the official-protos golden frame, fuzzed), through
    /// the range-image decoding and the cameras.
    #[test]
    fn waymo_sensor_records(bytes in input(&WAYMO_FRAME[12..WAYMO_FRAME.len() - 4])) {
        use prost::Message;
        if let Ok(mut f) = cbmot::data::waymo::sensors::SensorFrame::decode(bytes.as_slice()) {
            let _ = cbmot::data::waymo::sensors::points(&f);
            let (shots, _) = cbmot::data::waymo::sensors::shots(&mut f, &["FRONT".into(), "SIDE_LEFT".into()], Path::new("s"));
            prop_assert!(shots.iter().all(|(s, _)| s.width > 0 && s.intrinsic[0][0] > 0.0));
        }
    }

    /// A range image's inflated `MatrixFloat`, fuzzed (the zlib layer hides most edits of the
    /// record from the matrix parser).
    #[test]
    fn waymo_range_image_matrices(bytes in input(RANGE_MATRIX)) {
        use cbmot::data::waymo::sensors as ws;
        use std::io::Write;
        let mut z = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::fast());
        z.write_all(&bytes).unwrap();
        let identity = cbmot::data::waymo::proto::Transform { transform: cbmot::data::waymo::input::IDENTITY.to_vec() };
        let f = ws::SensorFrame {
            context: Some(ws::SensorContext {
                camera_calibrations: vec![],
                laser_calibrations: vec![ws::LaserCalibration {
                    name: Some(1),
                    beam_inclinations: vec![],
                    beam_inclination_min: Some(-0.3),
                    beam_inclination_max: Some(0.05),
                    extrinsic: Some(identity.clone()),
                }],
            }),
            pose: Some(identity),
            images: vec![],
            lasers: vec![ws::Laser {
                name: Some(1),
                ri_return1: Some(ws::RangeImage {
                    range_image_compressed: Some(z.finish().unwrap()),
                    range_image_pose_compressed: None,
                }),
                ri_return2: None,
            }],
        };
        if let Ok(Some(p)) = ws::points(&f) {
            prop_assert!(p.iter().all(|q| q.iter().all(|v| v.is_finite())));
        }
    }

    #[test]
    fn the_bounded_reader(bytes in proptest::collection::vec(any::<u8>(), 0..9000)) {
        use cbmot::data::read::{read_bounded, Kind};
        let dir = tempfile::tempdir().unwrap();
        let p = file(dir.path(), "x", &bytes);
        for kind in [Kind::Json, Kind::Text] {
            match read_bounded(&p, kind, 4096) {
                Ok(v) => prop_assert!(v.len() <= 4096 && v.len() + 3 >= bytes.len()),
                Err(e) => prop_assert!(e.to_string().starts_with(&p.display().to_string())),
            }
        }
    }
}

/// The nuScenes tables of a dataroot: each table in turn replaced by fuzzed bytes of itself.
#[test]
fn nuscenes_tables() {
    use proptest::test_runner::TestRunner;
    let src = common::root().join("data/demo/v1.0-synth");
    let dir = tempfile::tempdir().unwrap();
    let dst = dir.path().join("v1.0-synth");
    std::fs::create_dir_all(&dst).unwrap();
    for e in std::fs::read_dir(&src).unwrap() {
        let e = e.unwrap();
        std::fs::copy(e.path(), dst.join(e.file_name())).unwrap();
    }
    // Small valid tables to mutate: the first records of each.
    let tokens: Vec<String> = {
        let v: serde_json::Value = serde_json::from_slice(&std::fs::read(dst.join("sample.json")).unwrap()).unwrap();
        v.as_array().unwrap().iter().take(3).map(|s| s["token"].as_str().unwrap().to_string()).collect()
    };
    let tokens: Vec<&str> = tokens.iter().map(|t| t.as_str()).collect();
    for table in ["scene", "sample", "splits", "sensor", "calibrated_sensor", "ego_pose", "sample_data"] {
        let path = dst.join(format!("{table}.json"));
        let original = std::fs::read(&path).unwrap();
        let v: serde_json::Value = serde_json::from_slice(&original).unwrap();
        let small = match v.as_array() {
            Some(a) => serde_json::to_vec(&a[..a.len().min(3)]).unwrap(),
            None => original.clone(),
        };
        let small: &'static [u8] = Box::leak(small.into_boxed_slice());
        let mut runner = TestRunner::new(ProptestConfig { cases: 128, ..ProptestConfig::default() });
        runner
            .run(&input(small), |bytes| {
                std::fs::write(&path, &bytes).unwrap();
                let _ = cbmot::data::nuscenes::split_samples(dir.path(), "v1.0-synth", "synth_val");
                let cameras = cbmot::data::sensors::nuscenes_cameras(dir.path(), "v1.0-synth").unwrap_or_default();
                let opt = cbmot::data::sensors::SensorOptions { sweeps: 3, cameras };
                let _ = cbmot::data::sensors::nuscenes(dir.path(), "v1.0-synth", &tokens, &opt);
                Ok(())
            })
            .unwrap();
        std::fs::write(&path, &original).unwrap();
    }
}

/// The Waymo fuzz targets start from valid inputs: the golden frame decodes with its range
/// images, and the matrix holds four pixels, three with a return.
#[test]
fn the_waymo_fuzz_seeds_are_valid() {
    use cbmot::data::waymo::sensors as ws;
    use prost::Message;
    let f = ws::SensorFrame::decode(&WAYMO_FRAME[12..WAYMO_FRAME.len() - 4]).unwrap();
    assert_eq!(ws::points(&f).unwrap().map(|p| p.len()), Some(468));
    let m = ws::MatrixFloat::decode(RANGE_MATRIX).unwrap();
    assert_eq!(m.shape.unwrap().dims, [2, 2, 4]);
    assert_eq!(m.data.iter().step_by(4).filter(|r| **r > 0.0).count(), 3);
}

/// The HOTA input target starts from a valid file: one class, both frame forms, an empty side.
#[test]
fn the_hota_input_seed_is_valid() {
    let dir = tempfile::tempdir().unwrap();
    let h = cbmot::data::hota_input::read(&file(dir.path(), "h.json", HOTA_INPUT)).unwrap();
    let s = &h.classes[0].sequences[0].1;
    assert_eq!((s.num_gt_ids, s.num_tracker_ids, s.frames.len()), (2, 3, 3));
    assert_eq!(s.frames[1].pairs, vec![(0, 0, 0.7)]);
}
