//! One test per class of bad input: each must give a clear error naming file, record and
//! field, never a panic.

mod common;

use std::path::Path;

use cbmot::data::frames::MissingFrames;
use cbmot::data::input::{FrameSource, InputSpec};
use cbmot::data::results::{DetectionOptions, ScoreTransform};

const FRAMES: &str = r#"{"frames": [
  {"token": "t0", "timestamp": 100.0, "first": true},
  {"token": "t1", "timestamp": 100.5, "first": false}
]}"#;

fn boxj(token: &str, name: &str, score: &str) -> String {
    format!(
        r#"{{"sample_token": "{token}", "translation": [1.0, 2.0, 0.5], "size": [1.9, 4.5, 1.6], "rotation": [1, 0, 0, 0], "velocity": [1.0, 0.0], "detection_name": "{name}", "detection_score": {score}, "attribute_name": ""}}"#
    )
}

fn dets(t0: &[String], t1: &[String]) -> String {
    format!(r#"{{"meta": {{}}, "results": {{"t0": [{}], "t1": [{}]}}}}"#, t0.join(", "), t1.join(", "))
}

struct Run {
    dir: tempfile::TempDir,
    options: DetectionOptions,
    missing: MissingFrames,
}

impl Run {
    fn new() -> Self {
        Run { dir: tempfile::tempdir().unwrap(), options: DetectionOptions::default(), missing: MissingFrames::Error }
    }
    fn load(&self, frames: &str, dets: &str) -> Result<cbmot::data::input::Input, String> {
        let f = common::write(self.dir.path(), "frames.json", frames);
        let d = common::write(self.dir.path(), "dets.json", dets);
        InputSpec { detections: d, frames: FrameSource::File(f), options: self.options, missing: self.missing }
            .load()
            .map_err(|e| e.to_string())
    }
    fn err(&self, frames: &str, dets: &str) -> String {
        match self.load(frames, dets) {
            Ok(_) => panic!("expected an error"),
            Err(e) => e,
        }
    }
}

fn good() -> String {
    dets(&[boxj("t0", "car", "0.9")], &[boxj("t1", "car", "0.8")])
}

#[test]
fn valid_input_loads() {
    let inp = Run::new().load(FRAMES, &good()).unwrap();
    assert_eq!(inp.frames.len(), 2);
}

#[test]
fn malformed_json_gives_line_and_column() {
    let bad = good().replacen("[1.0, 2.0, 0.5]", "[1.0, 2.0,, 0.5]", 1);
    let e = Run::new().err(FRAMES, &bad);
    // file:line:column, then what and where.
    assert!(regex_like_position(&e), "{e}");
    assert!(e.contains("malformed JSON"), "{e}");
    assert!(e.contains("sample t0, record 0, field `translation`"), "{e}");
}

#[test]
fn nan_token_is_rejected() {
    let e = Run::new().err(FRAMES, &dets(&[boxj("t0", "car", "NaN")], &[]));
    assert!(e.contains("dets.json:1:") && e.contains("malformed JSON"), "{e}");
    assert!(e.contains("sample t0, record 0, field `detection_score`"), "{e}");
}

#[test]
fn infinite_number_is_rejected() {
    let bad = dets(&[boxj("t0", "car", "0.5").replace("[1.0, 0.0]", "[1e999, 0.0]")], &[]);
    let e = Run::new().err(FRAMES, &bad);
    assert!(e.contains("field `velocity`"), "{e}");
}

#[test]
fn score_outside_unit_interval_and_sigmoid() {
    let logits = dets(&[boxj("t0", "car", "3.5")], &[boxj("t1", "car", "-1.0")]);
    let e = Run::new().err(FRAMES, &logits);
    assert!(e.contains("dets.json: sample t0, record 0, field `detection_score`"), "{e}");
    assert!(e.contains("--score-transform sigmoid"), "{e}");
    let mut r = Run::new();
    r.options.score_transform = ScoreTransform::Sigmoid { temperature: 1.0 };
    let inp = r.load(FRAMES, &logits).unwrap();
    let s = inp.frames[0].detections[0].score;
    assert!((s - 1.0 / (1.0 + (-3.5f64).exp())).abs() < 1e-15);
}

#[test]
fn unknown_class_errors_or_is_counted_and_skipped() {
    let d = dets(&[boxj("t0", "car", "0.9"), boxj("t0", "unicorn", "0.9")], &[boxj("t1", "unicorn", "0.4")]);
    let e = Run::new().err(FRAMES, &d);
    assert!(e.contains("sample t0, record 1, field `detection_name`: unknown class \"unicorn\""), "{e}");
    assert!(e.contains("--skip-unknown-classes"), "{e}");
    let mut r = Run::new();
    r.options.skip_unknown_classes = true;
    let inp = r.load(FRAMES, &d).unwrap();
    assert_eq!(inp.skipped_classes, vec![("unicorn".to_string(), 2)]);
    // A frame of only unknown boxes is not an empty frame (it does not wipe the tracklets).
    assert!(inp.frames[1].detections.is_empty());
    assert!(!inp.frames[1].is_empty_input());
}

#[test]
fn results_token_missing_from_frames() {
    let d = r#"{"results": {"t0": [], "t1": [], "zz": []}}"#;
    let e = Run::new().err(FRAMES, d);
    assert!(e.contains("dets.json") && e.contains("sample token zz has results but is not in the frame list"), "{e}");
}

#[test]
fn frame_missing_from_results_is_an_error_unless_asked() {
    let d = r#"{"results": {"t0": []}}"#;
    let e = Run::new().err(FRAMES, d);
    assert!(e.contains("frame 1 (sample token t1) has no entry") && e.contains("--missing-frames-empty"), "{e}");
    let mut r = Run::new();
    r.missing = MissingFrames::Empty;
    let inp = r.load(FRAMES, d).unwrap();
    assert!(inp.frames[1].is_empty_input());
}

#[test]
fn duplicate_tokens() {
    let d = r#"{"results": {"t0": [], "t0": []}}"#;
    let e = Run::new().err(FRAMES, d);
    assert!(e.contains("duplicate sample token t0"), "{e}");
    let frames = FRAMES.replace("\"t1\"", "\"t0\"");
    let e = Run::new().err(&frames, r#"{"results": {"t0": []}}"#);
    assert!(e.contains("frames.json: frame 1 (token t0), field `token`: duplicate frame token"), "{e}");
}

/// Issue 28, class 2: a key twice in one object is an error in every JSON input, whichever
/// value a reader would have kept (a box field took the last, a score map the first).
#[test]
fn a_key_given_twice_is_an_error_in_every_json_input() {
    let r = Run::new();
    let twice =
        boxj("t0", "car", "0.9").replacen(r#""detection_score""#, r#""detection_score": 0.1, "detection_score""#, 1);
    let e = r.err(FRAMES, &dets(&[twice], &[boxj("t1", "car", "0.8")]));
    assert!(e.contains("dets.json:1:") && e.contains(r#"the key "detection_score" is given twice"#), "{e}");
    // A key the reader ignores, and the top level.
    let unread =
        boxj("t0", "car", "0.9").replacen(r#""attribute_name""#, r#""extra": 1, "extra": 2, "attribute_name""#, 1);
    let e = r.err(FRAMES, &dets(&[unread], &[boxj("t1", "car", "0.8")]));
    assert!(e.contains(r#"the key "extra" is given twice"#), "{e}");
    let e = r.err(FRAMES, &good().replacen(r#"{"meta": {}, "#, r#"{"meta": {}, "meta": {}, "#, 1));
    assert!(e.contains(r#"the key "meta" is given twice"#), "{e}");
    let frames = FRAMES.replacen(r#""first": true"#, r#""first": true, "first": false"#, 1);
    let e = r.err(&frames, &good());
    assert!(e.contains("frames.json:2:") && e.contains(r#"the key "first" is given twice"#), "{e}");
}

#[test]
fn timestamps_going_backwards_inside_a_scene() {
    let frames = FRAMES.replace("100.5", "99.0");
    let e = Run::new().err(&frames, &good());
    assert!(e.contains("frames.json: frame 1 (token t1), field `timestamp`: goes backwards"), "{e}");
}

/// A frame field of the wrong type names the frame and the field, not only a column (issue 28,
/// class 9).
#[test]
fn a_frame_field_of_the_wrong_type_names_the_frame() {
    let frames = FRAMES.replace("100.5", "\"x\"");
    let e = Run::new().err(&frames, &good());
    assert!(
        e.contains("frames.json: frame 1 (token t1), field `timestamp`: expected a number (seconds), got \"x\""),
        "{e}"
    );
    let frames = FRAMES.replacen("true", "1", 1);
    let e = Run::new().err(&frames, &good());
    assert!(e.contains("frames.json: frame 0 (token t0), field `first`: expected true or false, got 1"), "{e}");
}

#[test]
fn wrong_list_length_and_missing_fields() {
    let d = dets(&[boxj("t0", "car", "0.9").replace("[1, 0, 0, 0]", "[1, 0, 0]")], &[]);
    let e = Run::new().err(FRAMES, &d);
    assert!(e.contains("sample t0, record 0, field `rotation`: expected 4 numbers, found 3"), "{e}");
    let d = dets(&[boxj("t0", "car", "0.9").replace(r#""velocity": [1.0, 0.0], "#, "")], &[]);
    let e = Run::new().err(FRAMES, &d);
    assert!(e.contains("field `velocity`: missing"), "{e}");
}

#[test]
fn sample_token_must_match_its_key() {
    let d = dets(&[boxj("t1", "car", "0.9")], &[]);
    let e = Run::new().err(FRAMES, &d);
    assert!(e.contains("sample t0, record 0, field `sample_token`: is t1"), "{e}");
}

#[test]
fn first_frame_must_start_a_scene_and_files_must_exist() {
    let frames = FRAMES.replace("\"first\": true", "\"first\": false");
    let e = Run::new().err(&frames, &good());
    assert!(e.contains("field `first`"), "{e}");
    let spec = InputSpec {
        detections: Path::new("/nonexistent/dets.json").into(),
        frames: FrameSource::File(Path::new("/nonexistent/frames.json").into()),
        options: DetectionOptions::default(),
        missing: MissingFrames::Error,
    };
    let e = spec.load().unwrap_err().to_string();
    assert!(e.contains("/nonexistent/frames.json") && e.contains("No such file"), "{e}");
}

/// "…/dets.json:<line>:<column>: " with numeric line and column.
fn regex_like_position(e: &str) -> bool {
    let Some(k) = e.find("dets.json:") else { return false };
    let rest = &e[k + "dets.json:".len()..];
    let mut parts = rest.splitn(3, ':');
    let line = parts.next().unwrap_or("");
    let col = parts.next().unwrap_or("");
    !line.is_empty()
        && line.chars().all(|c| c.is_ascii_digit())
        && !col.is_empty()
        && col.chars().all(|c| c.is_ascii_digit())
}

// ---- Classes of issue 17: bounds, the promised checks, the messages. ----

fn kitti_root(dir: &Path, det_rows: &str, label_rows: &str) -> cbmot::data::kitti::KittiRoot {
    for class in ["Car", "Pedestrian", "Cyclist"] {
        let d = dir.join("detections").join(format!("pointrcnn_{class}"));
        std::fs::create_dir_all(&d).unwrap();
        std::fs::write(d.join("0000.txt"), if class == "Car" { det_rows } else { "" }).unwrap();
    }
    std::fs::create_dir_all(dir.join("label_02")).unwrap();
    std::fs::write(dir.join("label_02/0000.txt"), label_rows).unwrap();
    std::fs::write(dir.join("evaluate_tracking.seqmap.val"), "0000 empty 000000 000002\n").unwrap();
    cbmot::data::kitti::KittiRoot::new(dir, "pointrcnn")
}

const DET: &str = "0,2,700,170,850,280,11.7,1.56,1.61,3.83,3.02,1.68,13.19,-1.57,-1.80\n";
const LABEL: &str = "0 1 Car 0 0 -1.8 700 170 850 280 1.56 1.61 3.83 3.02 1.68 13.19 -1.57\n";

fn kitti_err(det: &str, label: &str) -> String {
    let dir = tempfile::tempdir().unwrap();
    let root = kitti_root(dir.path(), det, label);
    let t0 = std::time::Instant::now();
    let e = root.frames(&["0000".into()], ScoreTransform::Sigmoid { temperature: 1.0 }).unwrap_err().to_string();
    assert!(t0.elapsed().as_secs_f64() < 2.0, "slow: {e}");
    e
}

#[test]
fn kitti_frame_numbers_are_bounded_before_allocation() {
    let far = DET.replacen("0,", "1000000000,", 1);
    let e = kitti_err(&far, LABEL);
    assert!(
        e.contains("0000.txt: line 1, field `frame`: 1000000000 is past the last KITTI frame number 999999"),
        "{e}"
    );
    let far = LABEL.replacen("0 ", "1000000000 ", 1);
    let e = kitti_err(DET, &far);
    assert!(e.contains("label_02/0000.txt: line 1, field `frame`"), "{e}");
    // The evaluator's script integers: 1e300 is a number, and far past the last frame.
    let rows = "1e300 1 Car 0 0 -1.8 700 170 850 280 1.56 1.61 3.83 3.02 1.68 13.19 -1.57 0.9\n";
    let e = cbmot::eval::kitti::parse_rows(Path::new("r.txt"), rows, true).unwrap_err().to_string();
    assert!(e.contains("r.txt: line 1, field `frame`: 1e300 is past the last KITTI frame number"), "{e}");
    // Issue 28, class 6: a sequence of the seqmap ends at its last frame there; one stray row
    // past it would make every frame up to it (a million here) tracked and recorded.
    let stray = format!("{DET}{}", DET.replacen("0,", "999999,", 1));
    let e = kitti_err(&stray, LABEL);
    assert!(
        e.contains("pointrcnn_Car/0000.txt: line 2, field `frame`: 999999 is past the sequence's last frame 2 (")
            && e.contains("evaluate_tracking.seqmap.val gives sequence 0000 3 frames)"),
        "{e}"
    );
    let e = kitti_err(DET, &format!("{LABEL}{}", LABEL.replacen("0 ", "3 ", 1)));
    assert!(e.contains("label_02/0000.txt: line 2, field `frame`: 3 is past the sequence's last frame 2"), "{e}");
    // Without a seqmap entry the last frame is fine and read sparsely enough: one million empty
    // frames (replay prints the recording's size before it starts).
    let dir = tempfile::tempdir().unwrap();
    let root = kitti_root(dir.path(), &stray, LABEL);
    std::fs::remove_file(dir.path().join("evaluate_tracking.seqmap.val")).unwrap();
    let f = root.frames(&["0000".into()], ScoreTransform::Sigmoid { temperature: 1.0 }).unwrap();
    assert_eq!(f.len(), 1_000_000);
}

#[test]
fn kitti_labels_refuse_duplicate_ids_negative_sizes_and_absurd_values() {
    let e = kitti_err(DET, &format!("{LABEL}{LABEL}"));
    assert!(e.contains("line 2, field `track_id`: track 1 appears twice in frame 0 (first on line 1)"), "{e}");
    let e = kitti_err(DET, &LABEL.replace(" 1.56 1.61 3.83 ", " 1.56 -1.61 3.83 "));
    assert!(e.contains("line 1, field `h w l`: negative size"), "{e}");
    let e = kitti_err(&DET.replace(",1.56,1.61,", ",1.56,-1.61,"), LABEL);
    assert!(e.contains("pointrcnn_Car/0000.txt: line 1, field `h w l`: negative size"), "{e}");
    let e = kitti_err(&DET.replace(",13.19,", ",1e308,"), LABEL);
    assert!(e.contains("field `z`: 1e308 is outside ±1e6"), "{e}");
    // DontCare regions write −1 sizes and −1000 positions: accepted.
    let dc = "0 -1 DontCare -1 -1 -10 100 150 220 230 -1000 -1000 -1000 -10 -10 -10 -10\n";
    let dir = tempfile::tempdir().unwrap();
    kitti_root(dir.path(), DET, &format!("{LABEL}{dc}"))
        .frames(&["0000".into()], ScoreTransform::Sigmoid { temperature: 1.0 })
        .unwrap();
    // One reader for both sides: the evaluator reads the labels with the same checks.
    let e = cbmot::eval::kitti::parse_rows(Path::new("l.txt"), &format!("{LABEL}{LABEL}"), false).unwrap_err();
    assert!(e.to_string().contains("appears twice"), "{e}");
}

#[test]
fn kitti_input_source_loads_its_frame_order_without_panicking() {
    let dir = tempfile::tempdir().unwrap();
    let root = kitti_root(dir.path(), &DET.replacen("0,", "2,", 1), LABEL);
    let order = FrameSource::Kitti { root, split: "0000".into() }.load().unwrap();
    assert_eq!(order.len(), 3);
    assert_eq!(order[2].token, "0000:000002");
}

#[test]
fn absurd_finite_values_are_refused() {
    let d = dets(&[boxj("t0", "car", "0.9").replace("[1.0, 2.0, 0.5]", "[1e308, 2.0, 0.5]")], &[]);
    let e = Run::new().err(FRAMES, &d);
    assert!(e.contains("sample t0, record 0, field `translation`: 1e308 is outside ±1e6"), "{e}");
    let d = dets(&[boxj("t0", "car", "0.9").replace("[1.9, 4.5, 1.6]", "[1.9, -4.5, 1.6]")], &[]);
    let e = Run::new().err(FRAMES, &d);
    assert!(e.contains("field `size`: negative size"), "{e}");
}

#[test]
fn a_byte_order_mark_is_skipped_and_non_json_refused_at_the_start() {
    let r = Run::new();
    let inp = r.load(&format!("\u{feff}{FRAMES}"), &format!("\u{feff}{}", good())).unwrap();
    assert_eq!(inp.frames.len(), 2);
    let e = Run::new().err(FRAMES, "PK\u{3}\u{4} a zip file");
    assert!(e.contains("dets.json: not a JSON file: expected `{` or `[` at its start"), "{e}");
}

#[test]
fn infinity_in_tracking_results_is_named_as_infinity() {
    use cbmot::eval::input::{read_tracking_results, Coverage};
    let demo = common::root().join("data/demo");
    let gt = cbmot::data::nuscenes::load_gt(&demo, "v1.0-synth", "synth_val").unwrap();
    let dir = tempfile::tempdir().unwrap();
    let tok = gt.samples[0].token.clone();
    let rest: Vec<String> = gt.samples[1..].iter().map(|s| format!("\"{}\": []", s.token)).collect();
    let results =
        |b: &str| format!(r#"{{"meta": {{"use_lidar": true}}, "results": {{"{tok}": [{b}], {}}}}}"#, rest.join(", "));
    let b = format!(
        r#"{{"sample_token": "{tok}", "translation": [Infinity, 0, 0], "size": [1, 1, 1], "rotation": [1, 0, 0, 0], "velocity": [0, 0], "tracking_id": "1", "tracking_name": "car", "tracking_score": 0.5}}"#
    );
    let p = common::write(dir.path(), "r.json", &results(&b));
    let e = read_tracking_results(&p, &gt, "synth_val", Coverage::default()).err().unwrap().to_string();
    assert!(e.contains("field `translation`: Infinity is not allowed"), "{e}");
    let b = b.replace("[Infinity, 0, 0]", "[0, 0, 0]").replace("0.5}", "-Infinity}");
    let p = common::write(dir.path(), "r.json", &results(&b));
    let e = read_tracking_results(&p, &gt, "synth_val", Coverage::default()).err().unwrap().to_string();
    assert!(e.contains("field `tracking_score`: -Infinity is not allowed"), "{e}");
    let b = b.replace("-Infinity}", "NaN}");
    let p = common::write(dir.path(), "r.json", &results(&b));
    let e = read_tracking_results(&p, &gt, "synth_val", Coverage::default()).err().unwrap().to_string();
    assert!(e.contains("field `tracking_score`: NaN is not allowed"), "{e}");
}

/// A copy of the demo dataroot's tables, edited by `edit(table name, records)`.
fn dataroot_with(edit: impl Fn(&str, &mut Vec<serde_json::Value>)) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let src = common::root().join("data/demo/v1.0-synth");
    let dst = dir.path().join("v1.0-synth");
    std::fs::create_dir_all(&dst).unwrap();
    for e in std::fs::read_dir(&src).unwrap() {
        let e = e.unwrap();
        let name = e.file_name().to_string_lossy().into_owned();
        let text = std::fs::read_to_string(e.path()).unwrap();
        let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
        if let Some(list) = v.as_array_mut() {
            edit(name.trim_end_matches(".json"), list);
        } else if name == "splits.json" {
            let mut names = vec![v["synth_val"].clone()];
            edit("splits", &mut names);
            v["synth_val"] = names.remove(0);
        }
        std::fs::write(dst.join(&name), serde_json::to_string(&v).unwrap()).unwrap();
    }
    dir
}

fn split_err(edit: impl Fn(&str, &mut Vec<serde_json::Value>)) -> String {
    let dir = dataroot_with(edit);
    cbmot::data::nuscenes::split_samples(dir.path(), "v1.0-synth", "synth_val").unwrap_err().to_string()
}

#[test]
fn dataroot_structure_errors_name_the_real_fault() {
    // A sample pointing to a scene that is not in scene.json: that sample is named.
    let e = split_err(|t, l| {
        if t == "sample" {
            l[5]["scene_token"] = "nowhere".into();
        }
    });
    assert!(
        e.contains("sample.json: sample ") && e.contains("field `scene_token`: scene nowhere is not in scene.json"),
        "{e}"
    );
    // A split listing a scene that does not exist, next to real ones.
    let e = split_err(|t, l| {
        if t == "splits" {
            l[0].as_array_mut().unwrap().push("scene-nowhere".into());
        }
    });
    assert!(e.contains("1 of the 4 scenes of split \"synth_val\" are not in this database: scene-nowhere"), "{e}");
    // A cycle through the last sample's `next`.
    let e = split_err(|t, l| {
        if t == "sample" {
            let first = l[0]["token"].clone();
            let last = l.iter().rposition(|s| s["scene_token"] == l[0]["scene_token"]).unwrap();
            l[last]["next"] = first;
        }
    });
    assert!(e.contains("field `next`") && e.contains("is the last sample of scene"), "{e}");
}

fn gt_err(edit: impl Fn(&str, &mut Vec<serde_json::Value>)) -> String {
    let dir = dataroot_with(edit);
    cbmot::data::nuscenes::load_gt(dir.path(), "v1.0-synth", "synth_val").unwrap_err().to_string()
}

/// The sensor data of the demo's first frames, from its tables as `edit` leaves them (the
/// sample files linked in).
fn sensors_err(edit: impl Fn(&str, &mut Vec<serde_json::Value>)) -> String {
    let dir = dataroot_with(edit);
    std::os::unix::fs::symlink(common::root().join("data/demo/samples"), dir.path().join("samples")).unwrap();
    let order = cbmot::data::nuscenes::split_samples(dir.path(), "v1.0-synth", "synth_val").unwrap();
    let tokens: Vec<&str> = order.frames.iter().take(3).map(|f| f.token.as_str()).collect();
    let cameras = match cbmot::data::sensors::nuscenes_cameras(dir.path(), "v1.0-synth") {
        Ok(c) => c,
        Err(e) => return e.to_string(),
    };
    let opt = cbmot::data::sensors::SensorOptions { sweeps: 0, cameras };
    match cbmot::data::sensors::nuscenes(dir.path(), "v1.0-synth", &tokens, &opt) {
        Ok(_) => panic!("accepted"),
        Err(e) => e.to_string(),
    }
}

/// Issue 28, class 2: every table record is there once, by token (and a scene by name, a
/// sensor by channel, a category by name); an instance has one box per sample; a sample has
/// one key frame per sensor. One rule for every table, each case named by table, record and
/// field.
#[test]
fn a_record_given_twice_is_an_error_in_every_table() {
    for table in [
        "scene",
        "sample",
        "sample_data",
        "calibrated_sensor",
        "sensor",
        "ego_pose",
        "sample_annotation",
        "instance",
        "category",
    ] {
        let e = gt_err(|t, l| {
            if t == table {
                let r = l[0].clone();
                l.push(r);
            }
        });
        let want = format!("v1.0-synth/{table}.json: record ");
        assert!(e.contains(&want) && e.contains("field `token`") && e.contains("is record 1's too"), "{table}: {e}");
    }
    // A scene's name, a sensor's channel: a second record of one name under a new token.
    for (table, field) in [("scene", "name"), ("sensor", "channel"), ("category", "name")] {
        let e = gt_err(|t, l| {
            if t == table {
                let mut r = l[0].clone();
                r["token"] = "another".into();
                l.push(r);
            }
        });
        assert!(
            e.contains(&format!("{table}.json: record ")) && e.contains(&format!("field `{field}`")),
            "{table}: {e}"
        );
    }
    // The same object annotated twice in one sample, under a new token: counted twice before.
    let e = gt_err(|t, l| {
        if t == "sample_annotation" {
            let mut r = l[0].clone();
            r["token"] = "another".into();
            l.push(r);
        }
    });
    assert!(e.contains("field `instance_token`") && e.contains("is annotated twice in sample"), "{e}");
    // A second key-frame LIDAR_TOP record of one sample: which ego pose?
    let e = gt_err(|t, l| {
        if t == "sample_data" {
            let mut r = l
                .iter()
                .find(|r| r["is_key_frame"] == true && r["filename"].as_str().unwrap().contains("LIDAR_TOP"))
                .unwrap()
                .clone();
            r["token"] = "another".into();
            l.push(r);
        }
    });
    assert!(e.contains("sample_data another, field `sample_token`") && e.contains("second key-frame LIDAR_TOP"), "{e}");
    let e = sensors_err(|t, l| {
        if t == "sample_data" {
            let mut r = l
                .iter()
                .find(|r| r["is_key_frame"] == true && r["filename"].as_str().unwrap().contains("CAM_"))
                .unwrap()
                .clone();
            r["token"] = "another".into();
            l.push(r);
        }
    });
    assert!(e.contains("sample_data another, field `is_key_frame`") && e.contains("a second key-frame CAM_"), "{e}");
    // A split that lists a scene twice.
    let e = split_err(|t, l| {
        if t == "splits" {
            let first = l[0][0].clone();
            l[0].as_array_mut().unwrap().push(first);
        }
    });
    assert!(e.contains("splits.json: split \"synth_val\": scene ") && e.contains("is listed twice"), "{e}");
}

/// Issue 28, class 2: values the tables' types allow but no recording has: a negative count of
/// points, an annotation of a sample that is not there, a negative timestamp, a sensor offset
/// beyond the boxes' bound, a camera matrix that cannot project.
#[test]
fn table_values_no_recording_has_are_refused() {
    let e = gt_err(|t, l| {
        if t == "sample_annotation" {
            l[3]["num_lidar_pts"] = (-5).into();
        }
    });
    assert!(
        e.contains("sample_annotation.json: record 4 (token ") && e.contains("field `num_lidar_pts`: -5 is negative"),
        "{e}"
    );
    let e = gt_err(|t, l| {
        if t == "sample_annotation" {
            l[1]["sample_token"] = "nope".into();
        }
    });
    assert!(
        e.contains("record 2 (token ") && e.contains("field `sample_token`: \"nope\" is no sample of sample.json"),
        "{e}"
    );
    let e = split_err(|t, l| {
        if t == "sample" {
            l[0]["timestamp"] = (-1).into();
        }
    });
    assert!(e.contains("field `timestamp`: -1 is negative"), "{e}");
    let e = sensors_err(|t, l| {
        if t == "calibrated_sensor" {
            for r in l.iter_mut() {
                r["translation"] = serde_json::json!([1e308, 0, 0]);
            }
        }
    });
    assert!(
        e.contains("calibrated_sensor.json: calibrated_sensor ")
            && e.contains("field `translation`: 1e308 is outside ±1e6"),
        "{e}"
    );
    for (k, want) in [
        (serde_json::json!([[0, 0, 0], [0, 0, 0], [0, 0, 0]]), "focal lengths fx = 0 and fy = 0 must be > 0"),
        (serde_json::json!([[1000, 0, 800], [0, 1000, 450], [0, 1, 1]]), "last row is [0.0, 1.0, 1.0]"),
    ] {
        let e = sensors_err(|t, l| {
            if t == "calibrated_sensor" {
                for r in l.iter_mut().filter(|r| r["camera_intrinsic"].as_array().is_some_and(|a| !a.is_empty())) {
                    r["camera_intrinsic"] = k.clone();
                }
            }
        });
        assert!(e.contains("field `camera_intrinsic`: ") && e.contains(want), "{e}");
    }
}

/// Issue 28 (D24): a token that names no record is said as that, at the record that names it
/// (a missing calibrated sensor read as "no key-frame LIDAR_TOP sample_data", a missing
/// instance or category as "instance X has no category").
#[test]
fn a_dangling_token_names_its_record_and_field() {
    let e = gt_err(|t, l| {
        if t == "sample_annotation" {
            l[0]["instance_token"] = "nope".into();
        }
    });
    assert!(
        e.contains("record 1 (token ") && e.contains("field `instance_token`: \"nope\" is no record of instance.json"),
        "{e}"
    );
    let e = gt_err(|t, l| {
        if t == "instance" {
            for r in l.iter_mut() {
                r["category_token"] = "nope".into();
            }
        }
    });
    assert!(
        e.contains("instance.json: instance ")
            && e.contains("field `category_token`: \"nope\" is no record of category.json"),
        "{e}"
    );
    let e = gt_err(|t, l| {
        if t == "sample_data" {
            l[0]["calibrated_sensor_token"] = "nope".into();
        }
    });
    assert!(
        e.contains("sample_data.json: sample_data ")
            && e.contains("field `calibrated_sensor_token`: \"nope\" is no record of calibrated_sensor.json"),
        "{e}"
    );
}

/// Issue 28 (second probe): a dangling sensor or ego pose token names its record; a frame or
/// sample timestamp that is negative or past the year 5000 is refused, in exponent form.
#[test]
fn dangling_sensor_and_pose_tokens_and_absurd_timestamps_are_refused() {
    let e = gt_err(|t, l| {
        if t == "calibrated_sensor" {
            l[0]["sensor_token"] = "nope".into();
        }
    });
    assert!(
        e.contains("calibrated_sensor.json: calibrated_sensor ")
            && e.contains("field `sensor_token`: \"nope\" is no record of sensor.json"),
        "{e}"
    );
    let e = gt_err(|t, l| {
        if t == "sample_data" {
            for r in l.iter_mut() {
                r["ego_pose_token"] = "nope".into();
            }
        }
    });
    assert!(
        e.contains("sample_data.json: sample_data ")
            && e.contains("field `ego_pose_token`: \"nope\" is no record of ego_pose.json"),
        "{e}"
    );
    let e = split_err(|t, l| {
        if t == "sample" {
            l[0]["timestamp"] = serde_json::json!(9_000_000_000_000_000_000i64);
        }
    });
    assert!(e.contains("field `timestamp`: 9000000000000000000 µs is past the year 5000"), "{e}");
    let dir = tempfile::tempdir().unwrap();
    for (t, want) in [("-1", "-1 s is outside [0, 1e11]"), ("1e300", "1e300 s is outside [0, 1e11]")] {
        let frames = format!(r#"{{"frames": [{{"token": "t0", "timestamp": {t}, "first": true}}]}}"#);
        let p = common::write(dir.path(), "f.json", &frames);
        let e = cbmot::data::frames::read_frames_file(&p).err().map(|e| e.to_string()).unwrap_or_default();
        assert!(e.contains("frame 0 (token t0), field `timestamp`: ") && e.contains(want), "{e}");
    }
}
