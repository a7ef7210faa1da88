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

#[test]
fn timestamps_going_backwards_inside_a_scene() {
    let frames = FRAMES.replace("100.5", "99.0");
    let e = Run::new().err(&frames, &good());
    assert!(e.contains("frames.json: frame 1 (token t1), field `timestamp`: goes backwards"), "{e}");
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
