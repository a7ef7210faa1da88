//! The binary as a user runs it.

mod common;

use std::process::Command;

fn cbmot() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_cbmot"));
    c.current_dir(common::root());
    c
}

#[test]
fn track_on_the_demo_writes_a_valid_submission() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("tracks.json");
    let o = cbmot().args(["track", "--quiet", "--out"]).arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary = String::from_utf8_lossy(&o.stderr);
    assert!(summary.contains("120 frames") && summary.contains("IDs written"), "{summary}");
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    assert_eq!(v["results"].as_object().unwrap().len(), 120);
    assert_eq!(v["meta"]["use_lidar"], true);
    assert_eq!(v["meta"]["use_camera"], false);
    let b = &v["results"].as_object().unwrap().values().find(|l| !l.as_array().unwrap().is_empty()).unwrap()[0];
    let keys: Vec<&str> = b.as_object().unwrap().keys().map(|k| k.as_str()).collect();
    let mut expected = vec![
        "sample_token",
        "translation",
        "size",
        "rotation",
        "velocity",
        "tracking_id",
        "tracking_name",
        "tracking_score",
    ];
    expected.sort();
    let mut keys_sorted = keys.clone();
    keys_sorted.sort();
    assert_eq!(keys_sorted, expected);
    assert!(b["tracking_id"].is_string());
    // No temporary file is left beside the output.
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
}

#[test]
fn print_config_shows_preset_with_overrides() {
    let o =
        cbmot().args(["track", "--preset", "count-based", "--score-decay", "0.1", "--print-config"]).output().unwrap();
    assert!(o.status.success());
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["max_age"], 3);
    assert_eq!(v["score_decay"], 0.1);
    assert_eq!(v["update"], "overwrite");
    let o = cbmot().args(["track", "--max-age", "unlimited", "--print-config"]).output().unwrap();
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["max_age"], serde_json::Value::Null);
    assert_eq!(v["update"], "multiplication");
}

#[test]
fn bad_input_fails_with_a_message_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let frames =
        common::write(dir.path(), "frames.json", r#"{"frames": [{"token": "a", "timestamp": 1.0, "first": true}]}"#);
    let dets = common::write(dir.path(), "dets.json", r#"{"results": {"a": [{"translation": [1, 2]}]}}"#);
    let out = dir.path().join("tracks.json");
    let o = cbmot()
        .args(["track", "--quiet", "--frames"])
        .arg(&frames)
        .arg("--detections")
        .arg(&dets)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("dets.json: sample a, record 0"), "{e}");
    assert!(!out.exists());
    let o = cbmot().args(["track", "--score-decay", "nan", "--print-config"]).output().unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("--score-decay"));
}

/// `--out` with `--kitti` was silently ignored (the results went to ./kitti-out): now it is an
/// error that names the flag that does it, before anything is read or written.
#[test]
fn track_kitti_with_out_is_refused_and_names_kitti_out() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("tracks.json");
    let o = cbmot()
        .current_dir(dir.path())
        .args(["track", "--quiet", "--kitti", "no-such-root", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("--kitti-out DIR"), "{e}");
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0, "nothing written");
}

/// score-map fits on raw scores: its help does not offer the flags it refuses.
#[test]
fn score_map_help_lists_no_flag_it_refuses() {
    let o = cbmot().args(["score-map", "--help"]).output().unwrap();
    let help = String::from_utf8_lossy(&o.stdout);
    assert!(help.contains("--kitti") && help.contains("--out"), "{help}");
    assert!(!help.contains("--score-transform <") && !help.contains("--score-map <"), "{help}");
    let o = cbmot().args(["score-map", "--score-transform", "sigmoid", "--out", "x.json"]).output().unwrap();
    assert!(String::from_utf8_lossy(&o.stderr).contains("fits on the raw scores"));
}

#[test]
fn synth_writes_a_dataroot_that_track_reads() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("ds");
    let o =
        cbmot().args(["synth", "--scenes", "2", "--frames", "6", "--seed", "3", "--out"]).arg(&root).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in [
        "detections.json",
        "camera_tracks.json",
        "frames.json",
        "synth_info.json",
        "maps/synthetic.png",
        "v1.0-synth/sample.json",
        "v1.0-synth/splits.json",
    ] {
        assert!(root.join(f).is_file(), "{f}");
    }
    let o = cbmot()
        .args(["track", "--quiet", "--dataroot"])
        .arg(&root)
        .arg("--out")
        .arg(dir.path().join("t.json"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("12 frames"));
}

#[test]
fn track_eval_writes_devkit_files_events_and_plots() {
    let dir = tempfile::tempdir().unwrap();
    let o = cbmot()
        .args(["track", "-q", "--eval", "--json", "--out"])
        .arg(dir.path().join("t.json"))
        .arg("--eval-out")
        .arg(dir.path().join("m"))
        .arg("--plots")
        .arg(dir.path().join("p"))
        .arg("--events")
        .arg(dir.path().join("ev.json"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let amota = v["overall"]["amota"].as_f64().unwrap();
    assert!(amota > 0.5 && amota < 1.0, "{amota}");
    let summary = std::fs::read_to_string(dir.path().join("m/metrics_summary.json")).unwrap();
    assert!(summary.contains("\"label_metrics\"") && summary.contains("NaN"), "trailer has no GT in the demo: NaN");
    let car = std::fs::read(dir.path().join("p/car.png")).unwrap();
    assert_eq!(&car[..8], b"\x89PNG\r\n\x1a\n");
    let ev: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.path().join("ev.json")).unwrap()).unwrap();
    let n_fp = ev
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|s| s["events"].as_array().unwrap())
        .filter(|e| e["kind"] == "fp")
        .count();
    assert_eq!(n_fp as f64, v["overall"]["fp"].as_f64().unwrap(), "events agree with the table");
}

#[test]
fn eval_plots_land_together_or_not_at_all() {
    let dir = tempfile::tempdir().unwrap();
    let plots = dir.path().join("p");
    // car.png cannot be written (a folder has its name); bicycle.png and bus.png come before it.
    std::fs::create_dir_all(plots.join("car.png")).unwrap();
    let o = cbmot()
        .args(["track", "-q", "--eval", "--out"])
        .arg(dir.path().join("t.json"))
        .arg("--plots")
        .arg(&plots)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("car.png"), "{err}");
    let left: Vec<_> = std::fs::read_dir(&plots).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(left, vec![std::ffi::OsString::from("car.png")], "no other plot, no temporary file");
}

#[test]
fn a_scene_crop_reads_the_camera_file_without_warning_about_the_other_scenes() {
    let dir = tempfile::tempdir().unwrap();
    let replay = |camera: Option<&std::path::Path>| {
        let mut c = cbmot();
        c.args(["replay", "--fusion", "confidence", "--scene", "synth-0000", "--frame-range", "0..2", "--out"]);
        c.arg(dir.path().join("r.rrd"));
        if let Some(p) = camera {
            c.arg("--camera").arg(p);
        }
        let o = c.output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    let err = replay(None);
    assert!(!err.contains("warning"), "{err}");
    // A token of no frame of the input is still reported.
    let demo = common::root().join("data/demo/camera_tracks.json");
    let mut v: serde_json::Value = serde_json::from_slice(&std::fs::read(demo).unwrap()).unwrap();
    v["results"]["not-a-token"] = serde_json::json!([]);
    let cam = common::write(dir.path(), "cam.json", &v.to_string());
    let err = replay(Some(&cam));
    assert!(err.contains("1 sample token is not in the frame order"), "{err}");
}

#[test]
fn replay_ignores_rerun_off_and_writes_a_complete_file() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo.rrd");
    let o = cbmot()
        .env("RERUN", "off")
        .args(["replay", "--scene", "synth-0001", "--frame-range", "5..15", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(stderr.contains("RERUN=off is ignored") && stderr.contains("recorded 10 frames of 1 scene"), "{stderr}");
    let bytes = std::fs::read(&out).unwrap();
    assert!(bytes.len() > 10_000, "{} bytes", bytes.len());
    assert_eq!(&bytes[..4], b"RRF2", "an RRD file");
    assert!(!dir.path().join("demo.rrd.partial").exists());
    let o = cbmot()
        .args(["compare", "--scene", "synth-0000", "--frame-range", "0..8", "--b", "cbmot --score-decay 0.1", "--out"])
        .arg(dir.path().join("c.rrd"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("count-based vs cbmot_score-decay_0.1"));
}

#[test]
fn spawn_without_a_viewer_is_a_clear_error_before_anything_is_read_or_written() {
    // With a viewer already listening on Rerun's port, --spawn streams to it: not this test's case.
    if std::net::TcpStream::connect("127.0.0.1:9876").is_ok() {
        eprintln!("skipped: something listens on port 9876");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("bug.rrd");
    // A dataroot that does not exist: had the input been read first, its error would show.
    for cmd in ["replay", "compare"] {
        let o = cbmot()
            .env("PATH", dir.path())
            .args([cmd, "--spawn", "--dataroot", "no/such/root", "--out"])
            .arg(&out)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{cmd}: {err}");
        assert!(err.contains("--spawn needs the Rerun viewer: no `rerun` on the PATH"), "{cmd}: {err}");
        assert!(!err.contains("panick") && !err.contains("no/such/root"), "{cmd}: {err}");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0, "{cmd}: a file was left");
    }
    let o = cbmot().args(["replay", "--connect", "not-a-url"]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("--connect not-a-url: "), "{err}");
    // Nothing listens at the address (issue 28, class 5: this ran for over 400 s): not waited
    // for. Without --out it is an error naming the address, with --out the file is written.
    let dead = "rerun+http://127.0.0.1:1/proxy";
    let o = cbmot().args(["replay", "--frame-range", "0..2", "--connect", dead]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("no viewer listens at 127.0.0.1:1"), "{err}");
    let o = cbmot().args(["replay", "--frame-range", "0..2", "--connect", dead, "--out"]).arg(&out).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success() && err.contains("the recording goes to --out only"), "{err}");
    assert!(out.is_file());
}

#[test]
fn failures_of_a_fused_run_say_what_wrote_each_common_id() {
    let run = |args: &[&str]| {
        let o = cbmot().arg("failures").args(args).output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8_lossy(&o.stdout).into_owned()
    };
    let text = run(&["--fusion", "confidence", "--star", "--kind", "ids", "--top", "5"]);
    let rows: Vec<&str> = text.lines().filter(|l| l.contains("ID switch")).collect();
    assert_eq!(rows.len(), 5, "{text}");
    for r in &rows {
        let w = r.split("written by ").nth(1).unwrap_or_else(|| panic!("{r}"));
        assert_eq!(w.split(" → ").count(), 2, "{r}");
        assert!(w.split(" → ").all(|x| x == "camera" || x.starts_with('T')), "{r}");
    }
    let json: serde_json::Value =
        serde_json::from_str(&run(&["--fusion", "confidence", "--star", "--top", "20", "--json"])).unwrap();
    for c in json.as_array().unwrap() {
        assert_eq!(c["lidar_tracklets"].as_array().unwrap().len(), c["tracker_ids"].as_array().unwrap().len(), "{c}");
    }
    // Without fusion the IDs are the tracklets'.
    assert!(!run(&["--top", "5"]).contains("written by"));
}

/// Issue 28, classes 2 and 6: a value given twice to any list flag is an error naming the flag
/// and the value (20 000 repeats end at once); a label is 1 to 100 characters; synth's sizes and
/// noise scales are bounded. Nothing is written.
#[test]
fn repeated_list_values_long_labels_and_unbounded_synth_sizes_are_refused() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("x.rrd");
    let refused = |args: &[&str], want: &str| {
        let o = cbmot().args(args).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr).into_owned();
        assert!(!o.status.success() && err.contains(want), "{:?}: {err}", &args[..2]);
        assert!(!err.contains("panicked"), "{err}");
    };
    let o = out.to_str().unwrap();
    refused(
        &["replay", "--scene", "synth-0001", "--scene", "synth-0001", "--out", o],
        "--scene synth-0001: given twice",
    );
    refused(&["replay", "--focus", "T1,T2,T1", "--out", o], "--focus T1: given twice");
    refused(&["replay", "--cameras", "CAM_FRONT,CAM_FRONT", "--out", o], "--cameras CAM_FRONT: given twice");
    refused(&["eval", "--iou-thresholds", "0.5,0.5"], "--iou-thresholds 0.5: given twice");
    // Numbers by value, a sweep axis too (it is one argument, expanded by the grid).
    refused(&["eval", "--iou-thresholds", "0.5,0.50"], "--iou-thresholds 0.50: given twice");
    let sw = d.path().join("sw");
    let sw = sw.to_str().unwrap();
    refused(
        &["sweep", "--score-decay", "0.1,1e-1", "--out", sw],
        "--score-decay 0.1: given twice (value 2 of the axis)",
    );
    refused(&["sweep", "--max-age", "3,unlimited,inf", "--out", sw], "--max-age unlimited: given twice");
    // Class 6: a grid of 5 × 10⁴ × 10⁴ points is refused before anything per point is allocated.
    refused(
        &["sweep", "--score-decay", "0:0.9999:0.0001", "--max-age", "1:10000:1", "--update", "all", "--out", sw],
        "the grid has 500000000 points (update 5 × max-age 10000 × score-decay 10000), more than the 100000",
    );
    assert!(!std::path::Path::new(sw).exists());
    // (One argument may hold 128 kB.)
    let many = vec!["T1"; 20_000].join(",");
    let t = std::time::Instant::now();
    refused(&["replay", "--focus", &many, "--out", o], "--focus T1: given twice");
    eprintln!("20 000 repeats refused in {:.2} s", t.elapsed().as_secs_f64());
    refused(&["replay", "--label", &"x".repeat(100_000), "--out", o], "a label is 1 to 100 characters, got 100000");
    refused(&["replay", "--label", "", "--out", o], "a label is 1 to 100 characters, got an empty one");
    assert!(!out.exists());
    let s = d.path().join("s");
    let s = s.to_str().unwrap();
    refused(&["synth", "--out", s, "--false-positives", "1e9"], "--false-positives 1000000000: a number in [0, 1000]");
    refused(&["synth", "--out", s, "--lidar-noise", "1e308"], "--lidar-noise");
    refused(&["synth", "--out", s, "--frames", "1000000"], "'--frames <FRAMES>': 1000000 is not in 1..=10000");
    refused(&["synth", "--out", s, "--scenes", "-1"], "'--scenes <SCENES>': -1 is not in 1..=100000");
    refused(&["synth", "--out", s, "--seed", "-1"], "-1 is not in 0..=18446744073709551615");
    // Class 3: the version becomes a folder of the dataroot, so it is one path component.
    for v in ["..", ".", "../v1.0-x", "a/b", ""] {
        refused(&["synth", "--out", s, "--version", v], &format!("version must be a folder name, got {v:?}"));
    }
    // Class 9: a negative value is a value, out of its flag's range (not an unknown argument).
    refused(
        &["track", "--fusion", "confidence", "--decay-lidar", "-1", "--out", o],
        "--decay-lidar -1: a number in [0, 1]",
    );
    refused(
        &["track", "--fusion", "confidence", "--fusion-v-min", "-0.5", "--out", o],
        "--fusion-v-min -0.5: a number in [0, 100]",
    );
    refused(&["synth", "--out", s, "--miss-rate", "-1"], "--miss-rate -1: a number in [0, 1]");
    // Each size within its bound, their product not (it aborted allocating); a predefined
    // split name, which the dataroot's own `track` then refused.
    refused(
        &["synth", "--out", s, "--scenes", "1", "--frames", "10000", "--objects", "100000"],
        "is 1000040000 boxes, more than the 15000000 a dataroot may have",
    );
    refused(&["synth", "--out", s, "--split", "val"], "--split val: that is a predefined nuScenes split");
    refused(&["synth", "--out", s, "--split", "a\nb"], "a split name is one or more printable characters");
    // An empty seqmap evaluated nothing and passed; the input bound's variable is checked.
    let k = d.path().join("k");
    std::fs::create_dir_all(&k).unwrap();
    std::fs::write(k.join("evaluate_tracking.seqmap.val"), "").unwrap();
    refused(&["eval", "--kitti", k.to_str().unwrap()], "evaluate_tracking.seqmap.val: lists no sequence");
    let o2 = cbmot().env("CBMOT_MAX_INPUT_BYTES", "abc").args(["track", "--out", o]).output().unwrap();
    let e = String::from_utf8_lossy(&o2.stderr);
    assert!(!o2.status.success() && e.contains("CBMOT_MAX_INPUT_BYTES: \"abc\" is not a whole number of bytes"), "{e}");
    // Class 9: a value that starts with `-` but is no number clap knows (`-inf`, `-.5`, `-NaN`)
    // reaches the flag's own check, in a compare side too, not clap's "unexpected argument".
    refused(&["synth", "--out", s, "--miss-rate", "-.5"], "--miss-rate -0.5: a number in [0, 1]");
    refused(
        &["track", "--score-decay", "-inf"],
        "invalid value '-inf' for '--score-decay <SIGMA>': must be a finite number",
    );
    refused(&["failures", "--threshold", "-NaN"], "--threshold NaN: a score threshold is a finite number");
    refused(
        &["compare", "--a", "cbmot --score-decay -inf", "--out", o],
        "invalid value '-inf' for '--score-decay <SIGMA>'",
    );
    // The tracker's real-valued flags state their range in --help.
    let help = String::from_utf8(cbmot().args(["track", "--help"]).output().unwrap().stdout).unwrap();
    assert!(help.contains("each frame (in [0, 1])"), "{help}");
    assert!(
        help.contains("start inactive (any finite number: on the scores' own scale, raw logits included)"),
        "{help}"
    );
    // Whole numbers with their range, not "invalid digit" or "too large to fit".
    refused(&["sweep", "--jobs", "1e3"], "'--jobs <JOBS>': \"1e3\" is not a whole number in 1..=1024");
    refused(&["replay", "--lidar-sweeps", "1e9", "--out", o], "\"1e9\" is not a whole number in 0..=20");
    refused(
        &["sweep", "--line-search", "score-decay", "--line-steps", "99999999999999999999"],
        "99999999999999999999 is not in 1..=10000",
    );
    // Whole-number flags: one message with the value and the range.
    refused(&["replay", "--max-series", "-1", "--out", o], "'--max-series <N>': -1 is not in 0..=5000");
    refused(&["replay", "--max-series", "1e9", "--out", o], "\"1e9\" is not a whole number in 0..=5000");
    refused(&["failures", "--top", "-1"], "'--top <N>': -1 is not in 0..=1000000");
    refused(&["compare", "--a", "", "--out", o], "\"\": an empty side; give a preset");
    refused(&["compare", "--b", "  ", "--out", o], "\"  \": an empty side");
    // Class 7: the series of a recording's runs and focus together at most 5000.
    refused(
        &["compare", "--max-series", "2501", "--out", o],
        "--max-series 2501 for each of 2 runs: 5002 score series",
    );
    refused(
        &["replay", "--max-series", "4999", "--focus", "T1,T2", "--out", o],
        "--max-series 4999 and a focus of 2 tracklets: 5001 score series, more than the 5000",
    );
    refused(&["failures", "--top", "99999999999999999999999"], "99999999999999999999999 is not in 0..=1000000");
    refused(
        &["replay", "--frame-range", "-1..3", "--out", o],
        "expected A..B or A..=B with whole numbers, got \"-1..3\"",
    );
    assert!(!d.path().join("s").exists());
}

/// A frame with more detections than a frame may have is refused before tracking, with the
/// frame and the bound (issue 28, class 6: 100 000 packed detections took 85 s and 21 GB).
#[test]
fn a_frame_with_too_many_detections_is_refused_before_tracking() {
    let d = tempfile::tempdir().unwrap();
    let frames = d.path().join("frames.json");
    std::fs::write(&frames, r#"{"frames": [{"token": "t0", "timestamp": 0.0, "first": true}]}"#).unwrap();
    let rec = r#"{"sample_token": "t0", "translation": [1, 2, 0], "size": [2, 4, 1.5], "rotation": [1, 0, 0, 0], "velocity": [0, 0], "detection_name": "car", "detection_score": 0.5, "attribute_name": ""}"#;
    let boxes = vec![rec; cbmot::detections::MAX_DETECTIONS_PER_FRAME + 1].join(",");
    let dets = d.path().join("dets.json");
    std::fs::write(&dets, format!(r#"{{"results": {{"t0": [{boxes}]}}, "meta": {{}}}}"#)).unwrap();
    let out = d.path().join("tracks.json");
    let o = cbmot()
        .args(["track", "--frames", frames.to_str().unwrap(), "--detections", dets.to_str().unwrap()])
        .args(["--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{err}");
    assert!(err.contains("frame t0 has 10001 detections, more than the 10000 a frame may have"), "{err}");
    assert!(!out.exists());
}

/// No output replaces a dataroot table, read or not by the command, and two outputs of one
/// `track` never share a path: refused before any work, nothing changed (issue 28, class 1).
#[test]
fn outputs_never_replace_a_dataroot_table_or_each_other() {
    let d = tempfile::tempdir().unwrap();
    let root = d.path().join("demo");
    let demo = cbmot::session::input::demo_dir();
    std::fs::create_dir_all(root.join("v1.0-synth")).unwrap();
    for f in ["synth_info.json", "detections.json"] {
        std::fs::copy(demo.join(f), root.join(f)).unwrap();
    }
    let tables: Vec<std::path::PathBuf> =
        std::fs::read_dir(demo.join("v1.0-synth")).unwrap().map(|e| e.unwrap().path()).collect();
    for t in &tables {
        std::fs::copy(t, root.join("v1.0-synth").join(t.file_name().unwrap())).unwrap();
    }
    let snapshot = |dir: &std::path::Path| {
        let mut v: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| {
                let p = e.unwrap().path();
                (p.file_name().unwrap().to_string_lossy().into_owned(), std::fs::read(&p).unwrap_or_default())
            })
            .collect();
        v.sort();
        v
    };
    let before = snapshot(&root.join("v1.0-synth"));
    let r = root.to_str().unwrap();
    let refused = |args: &[&str], want: &str| {
        let o = cbmot().args(["track", "--quiet", "--dataroot", r]).args(args).current_dir(&root).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr).into_owned();
        assert!(!o.status.success() && err.contains(want), "{args:?}: {err}");
    };
    // ego_pose, instance and category are not read by `track`: still inputs of the dataroot.
    for t in ["ego_pose", "instance", "category", "sample_data", "scene"] {
        refused(&["--out", &format!("v1.0-synth/{t}.json")], "is an input of this command");
    }
    refused(&["--out", "x.json", "--eval", "--events", "x.json"], "--events x.json: the same file as --out");
    refused(&["--out", "y.json", "--trace", "./y.json"], "--trace ./y.json: the same file as --out");
    // The files inside --eval-out and --plots are outputs too (class 1: the events replaced
    // the summary).
    refused(
        &["--out", "o/metrics_details.json", "--eval", "--eval-out", "o"],
        "--eval-out o/metrics_details.json: the same file as --out",
    );
    refused(
        &["--eval", "--eval-out", "o", "--events", "o/metrics_summary.json"],
        "--events o/metrics_summary.json: the same file as --eval-out",
    );
    refused(
        &["--eval", "--plots", "p", "--hota-input", "p/car.png"],
        "--hota-input p/car.png: the same file as --plots",
    );
    assert_eq!(snapshot(&root.join("v1.0-synth")), before);
    assert!(!root.join("x.json").exists() && !root.join("y.json").exists());
}

/// A recording to a full device says the path and the cause once (issue 28, class 9: a
/// 441-character chain that never named the path).
#[test]
fn a_recording_to_a_full_device_names_the_path() {
    if !std::path::Path::new("/dev/full").exists() {
        return;
    }
    let o = cbmot().args(["replay", "--out", "/dev/full", "--frame-range", "0..2"]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    let last = err.lines().last().unwrap_or_default();
    assert_eq!(last, "error: /dev/full: No space left on device (os error 28)", "{err}");
}

/// Names that become path components do not leave their root: `--kitti-detector ../../x`, a
/// `--version` or a `synth_info.json` version with `/` or `..` (issue 28, class 3).
#[test]
fn names_that_become_path_components_stay_in_their_root() {
    let err = |args: &[&str]| {
        let o = cbmot().args(args).output().unwrap();
        assert!(!o.status.success());
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    let e = err(&["track", "--kitti", "no/such/kitti", "--kitti-detector", "../../x"]);
    assert!(e.contains("--kitti-detector \"../../x\": a detector is one folder-name prefix"), "{e}");
    let e = err(&["track", "--version", "../v1.0-synth", "--split", "synth_val"]);
    assert!(e.contains("--version: version \"../v1.0-synth\" is not one folder name of the dataroot"), "{e}");
    let d = tempfile::tempdir().unwrap();
    std::fs::write(d.path().join("synth_info.json"), r#"{"version": "../other/v1.0-synth", "split": "synth_val"}"#)
        .unwrap();
    let e = err(&["eval", "--dataroot", d.path().to_str().unwrap()]);
    assert!(e.contains("synth_info.json: version \"../other/v1.0-synth\" is not one folder name"), "{e}");
}

/// HOTA and the identity metrics in metrics_summary.json (issue 27): per class in
/// `label_metrics` and their means at the top level, with the threshold each class is at; the
/// same in `--json`; `--no-hota` leaves the devkit's keys only, and is refused where it would
/// be ignored (KITTI has no HOTA yet).
#[test]
fn eval_writes_hota_beside_the_devkits_metrics_and_no_hota_leaves_them_out() {
    let dir = tempfile::tempdir().unwrap();
    let tracks = dir.path().join("t.json");
    assert!(cbmot().args(["track", "--quiet", "--out"]).arg(&tracks).status().unwrap().success());
    let eval = |out: &str, extra: &[&str]| -> (serde_json::Value, serde_json::Value) {
        let o = cbmot()
            .args(["eval", "--json", "--results"])
            .arg(&tracks)
            .arg("--eval-out")
            .arg(dir.path().join(out))
            .args(extra)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let text = std::fs::read_to_string(dir.path().join(out).join("metrics_summary.json")).unwrap();
        (serde_json::from_str(&text.replace("NaN", "null")).unwrap(), serde_json::from_slice(&o.stdout).unwrap())
    };
    let (m, json) = eval("m", &[]);
    let keys = ["hota", "deta", "assa", "loca", "detre", "detpr", "assre", "asspr", "idf1", "idr", "idp"];
    for k in keys {
        let car = m["label_metrics"][k]["car"].as_f64().unwrap();
        assert!(car > 0.0 && car <= 1.0, "{k}: {car}");
        assert!(m["label_metrics"][k]["trailer"].is_null(), "{k}: trailer has no GT in the demo");
        // The mean over the six classes that have one.
        let vals: Vec<f64> = m["label_metrics"][k].as_object().unwrap().values().filter_map(|v| v.as_f64()).collect();
        assert_eq!(vals.len(), 6);
        let mean = vals.iter().sum::<f64>() / 6.0;
        assert!((m[k].as_f64().unwrap() - mean).abs() < 1e-12, "{k}");
        assert_eq!(json["overall"][k], m[k], "{k}");
        assert_eq!(json["classes"]["car"][k], m["label_metrics"][k]["car"], "{k}");
    }
    // HOTA² = DetA · AssA holds per α, not for the α-averages: checked on the curves.
    let details: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("m/metrics_details.json")).unwrap().replace("NaN", "null"),
    )
    .unwrap();
    let c = &details["car"]["hota_curves"];
    for a in 0..19 {
        let (h, d, s) =
            (c["hota"][a].as_f64().unwrap(), c["deta"][a].as_f64().unwrap(), c["assa"][a].as_f64().unwrap());
        assert!((h * h - d * s).abs() < 1e-12, "α {a}");
    }
    assert_eq!(m["hota_cfg"]["thresholds"]["car"], json["classes"]["car"]["best_threshold"]);
    let (plain, plain_json) = eval("p", &["--no-hota"]);
    for k in keys {
        assert!(
            plain.get(k).is_none() && plain["label_metrics"].get(k).is_none() && plain_json["overall"].get(k).is_none()
        );
    }
    assert_eq!(plain["amota"], m["amota"]);
    // KITTI: HOTA in the table and in every row of kitti_metrics.json, none with --no-hota, and
    // --hota-input needs HOTA.
    let case = common::kitti_synth_case();
    let kitti = |extra: &[&str]| {
        let mut c = cbmot();
        c.args(["eval", "--kitti"]).arg(case.path()).arg("--results").arg(case.path().join("results"));
        c.args(extra).output().unwrap()
    };
    let (with, without) = (kitti(&["--json"]), kitti(&["--json", "--no-hota"]));
    let rows = |o: &std::process::Output| -> Vec<serde_json::Value> {
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        serde_json::from_slice::<serde_json::Value>(&o.stdout).unwrap()["results"].as_array().unwrap().clone()
    };
    assert!(rows(&with).iter().all(|r| r["hota"]["hota"].as_f64().is_some_and(|h| h > 0.0 && h <= 1.0)));
    assert!(rows(&without).iter().all(|r| r.get("hota").is_none()));
    let table = String::from_utf8_lossy(&kitti(&[]).stdout).to_string();
    assert!(table.contains("HOTA and identity (TrackEval's; similarity 3D IoU"), "{table}");
    let o = kitti(&["--no-hota", "--hota-input", case.path().join("h.json").to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("--hota-input writes what HOTA is computed from"), "{err}");
}

/// `failures` prints the run's DetA, AssA and HOTA beside its counts (the evaluation's means),
/// and `compare` says per class which run wins on DetA and on AssA (issue 27).
#[test]
fn failures_print_deta_and_assa_and_compare_names_the_winners() {
    let dir = tempfile::tempdir().unwrap();
    let o = cbmot().args(["failures", "--top", "1"]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    let tracks = dir.path().join("t.json");
    assert!(cbmot().args(["track", "--quiet", "--out"]).arg(&tracks).status().unwrap().success());
    let e = cbmot().args(["eval", "--json", "--results"]).arg(&tracks).output().unwrap();
    let v: serde_json::Value = serde_json::from_slice(&e.stdout).unwrap();
    let f = |k: &str| format!("{:.3}", v["overall"][k].as_f64().unwrap());
    let want = format!("mean over classes): DetA {}, AssA {}, HOTA {}", f("deta"), f("assa"), f("hota"));
    assert!(err.contains(&want), "{want}\n{err}");

    let o = cbmot()
        .args(["compare", "--a", "cbmot", "--b", "count-based", "--out"])
        .arg(dir.path().join("c.rrd"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(err.contains("A is cbmot, B is count-based"), "{err}");
    let rows: Vec<Vec<&str>> = err
        .lines()
        .skip_while(|l| !l.starts_with("class "))
        .skip(1)
        .take_while(|l| !l.starts_with("recorded"))
        .map(|l| l.split_whitespace().collect())
        .collect();
    assert_eq!(rows.last().unwrap()[0], "mean");
    assert!(rows.len() >= 4, "{rows:?}");
    for r in &rows {
        let pick = |a: &str, b: &str| match (a.parse::<f64>().unwrap(), b.parse::<f64>().unwrap()) {
            (x, y) if a == b || x == y => "=",
            (x, y) if x > y => "cbmot",
            _ => "count-based",
        };
        assert_eq!((r[3], r[6]), (pick(r[1], r[2]), pick(r[4], r[5])), "{r:?}");
    }
}

/// `failures --kind assoc` (issue 27): GT tracks on several ids, worst association first, each
/// with a key `replay --failure` crops; the default list leaves them out.
#[test]
fn failures_list_association_cases_on_request_and_replay_crops_them() {
    let dir = tempfile::tempdir().unwrap();
    let o = cbmot().args(["failures", "--kind", "assoc", "--top", "50", "--json"]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let list: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let cases = list.as_array().unwrap();
    assert!(cases.len() >= 5, "{cases:?}");
    let acc: Vec<f64> = cases.iter().map(|c| c["assoc_accuracy"].as_f64().unwrap()).collect();
    assert!(acc.windows(2).all(|w| w[0] <= w[1]) && acc.iter().all(|&a| a > 0.0 && a < 1.0), "{acc:?}");
    assert!(cases.iter().all(|c| c["kind"] == "assoc" && c["tracker_ids"].as_array().unwrap().len() >= 2));
    let all = cbmot().args(["failures", "--top", "1000", "--json"]).output().unwrap();
    let all: serde_json::Value = serde_json::from_slice(&all.stdout).unwrap();
    assert!(all.as_array().unwrap().iter().all(|c| c["kind"] != "assoc"));
    // Ranks after the whole list's other cases.
    assert!(cases[0]["rank"].as_u64().unwrap() as usize > all.as_array().unwrap().len());
    let key = cases[0]["key"].as_str().unwrap();
    let o = cbmot().args(["replay", "--failure", key, "--out"]).arg(dir.path().join("a.rrd")).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains(&format!("failure case {} {key}: Assoc", cases[0]["rank"])));
}

/// Issue 28, class 6: a recording that will be very large is announced with its size and time
/// before the work. Here one stray detection at frame 299 999 of a sequence outside the seqmap
/// (which has no bound) makes 300 000 frames; the test stops the replay once the note is out.
#[test]
fn a_very_large_recording_is_announced_before_it_starts() {
    use std::io::BufRead;
    let d = tempfile::tempdir().unwrap();
    let row = "0,2,700,170,850,280,11.7,1.56,1.61,3.83,3.02,1.68,13.19,-1.57,-1.80\n";
    for class in ["Car", "Pedestrian", "Cyclist"] {
        let dir = d.path().join("detections").join(format!("pointrcnn_{class}"));
        std::fs::create_dir_all(&dir).unwrap();
        let rows = if class == "Car" { format!("{row}{}", row.replacen("0,", "299999,", 1)) } else { String::new() };
        std::fs::write(dir.join("0005.txt"), rows).unwrap();
    }
    std::fs::write(d.path().join("evaluate_tracking.seqmap.val"), "0001 empty 000000 000010\n").unwrap();
    std::fs::create_dir_all(d.path().join("label_02")).unwrap();
    std::fs::write(d.path().join("label_02/0005.txt"), "").unwrap();
    let out = d.path().join("r.rrd");
    let mut child = cbmot()
        .args(["replay", "--kitti"])
        .arg(d.path())
        .args(["--kitti-split", "0005", "--out"])
        .arg(&out)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let lines = std::io::BufReader::new(child.stderr.take().unwrap()).lines();
    let note = lines.map_while(|l| l.ok()).find(|l| l.contains("this recording holds"));
    let _ = child.kill();
    let _ = child.wait();
    let note = note.expect("no size note");
    assert!(note.starts_with("note: this recording holds 300000 frames and 4 boxes: about 180 MB and 105 s"), "{note}");
    assert!(note.contains("--frame-range"), "{note}");
    // A crop is small: no note.
    let o = cbmot()
        .args(["replay", "--kitti"])
        .arg(d.path())
        .args(["--kitti-split", "0005", "--frame-range", "0..10", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success() && !err.contains("this recording holds"), "{err}");
}

fn demo() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("data/demo")
}

/// `cbmot track` of the demo's detections with the frames file `frames`, into `out`.
fn track_demo_detections(frames: &std::path::Path, out: &std::path::Path, extra: &[&str]) -> std::process::Output {
    let mut c = cbmot();
    c.arg("track").args(extra).arg("--frames").arg(frames);
    c.arg("--detections").arg(demo().join("detections.json")).arg("--out").arg(out);
    c.output().unwrap()
}

/// Issue 28, class 4: `track --eval` reads the ground truth before it tracks, so a missing or
/// broken one leaves no tracks behind.
#[test]
fn track_eval_reads_the_ground_truth_before_writing_the_tracks() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("t.json");
    let o = track_demo_detections(&demo().join("frames.json"), &out, &["--eval"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("--eval needs ground truth: give --dataroot"), "{err}");
    assert!(!out.exists() && !err.contains("tracklets born"), "{err}");
    // A broken instance table of a dataroot: the same.
    let root = d.path().join("s");
    assert!(cbmot().args(["synth", "--scenes", "1", "--out"]).arg(&root).status().unwrap().success());
    std::fs::write(root.join("v1.0-synth/instance.json"), "[{").unwrap();
    let o = cbmot().args(["track", "--eval", "--dataroot"]).arg(&root).arg("--out").arg(&out).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("instance.json"), "{err}");
    assert!(!out.exists() && !err.contains("tracklets born"), "{err}");
    // KITTI without the sequence's label file: no results folder.
    let k = d.path().join("k");
    for class in ["Car", "Pedestrian", "Cyclist"] {
        let dir = k.join("detections").join(format!("pointrcnn_{class}"));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("0005.txt"), "0,2,700,170,850,280,11.7,1.56,1.61,3.83,3.02,1.68,13.19,-1.57,-1.80\n")
            .unwrap();
    }
    let kout = d.path().join("kout");
    let o = cbmot()
        .args(["track", "--eval", "--kitti"])
        .arg(&k)
        .args(["--kitti-split", "0005", "--kitti-out"])
        .arg(&kout)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("label_02/0005.txt: No such file"), "{err}");
    assert!(!kout.exists(), "{err}");
}

/// Issue 28, class 2: a jump to the latest timestamp a frame may have (1e11 s) inside a scene,
/// with a Kalman filter, writes finite boxes (a jump to 1e300 wrote `null`s: an infinite time
/// step through the prediction; 1e300 is now refused as a timestamp).
#[test]
fn a_huge_time_step_with_a_kalman_filter_writes_finite_boxes() {
    let d = tempfile::tempdir().unwrap();
    let mut frames: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(demo().join("frames.json")).unwrap()).unwrap();
    for (i, f) in frames["frames"].as_array_mut().unwrap().iter_mut().enumerate() {
        f["timestamp"] = serde_json::json!(if i >= 5 { 1e11 } else { i as f64 });
    }
    let fp = d.path().join("frames.json");
    std::fs::write(&fp, frames.to_string()).unwrap();
    let out = d.path().join("t.json");
    let o = track_demo_detections(&fp, &out, &["-q", "--motion", "kf-3d"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(!text.contains("null"), "a null in the tracks");
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let boxes: Vec<&serde_json::Value> =
        v["results"].as_object().unwrap().values().flat_map(|b| b.as_array().unwrap()).collect();
    assert!(boxes.len() > 1000);
    for b in boxes {
        for k in ["translation", "size", "velocity"] {
            assert!(b[k].as_array().unwrap().iter().all(|x| x.as_f64().is_some_and(f64::is_finite)), "{b}");
        }
    }
}

/// Issue 28, class 2: ground-truth boxes and ego poses get the checks detections get, with
/// the table, record and field named.
#[test]
fn ground_truth_boxes_and_ego_poses_are_checked_like_detections() {
    let d = tempfile::tempdir().unwrap();
    let root = d.path().join("s");
    assert!(cbmot().args(["synth", "--scenes", "1", "--out"]).arg(&root).status().unwrap().success());
    let table = |name: &str| root.join(format!("v1.0-synth/{name}.json"));
    let patch = |name: &str, record: usize, field: &str, v: serde_json::Value| {
        let mut t: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(table(name)).unwrap()).unwrap();
        t[record][field] = v;
        std::fs::write(table(name), t.to_string()).unwrap();
    };
    let eval_err = || {
        let o =
            cbmot().args(["eval", "--dataroot"]).arg(&root).arg("--results").arg("nonexistent.json").output().unwrap();
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    let original = std::fs::read_to_string(table("sample_annotation")).unwrap();
    patch("sample_annotation", 0, "translation", serde_json::json!([1e308, 0.0, 0.0]));
    let e = eval_err();
    assert!(
        e.contains("sample_annotation.json: record 1 (token ")
            && e.contains("field `translation`: 1e308 is outside ±1e6"),
        "{e}"
    );
    std::fs::write(table("sample_annotation"), &original).unwrap();
    patch("sample_annotation", 1, "size", serde_json::json!([-1.0, 2.0, 3.0]));
    assert!(eval_err().contains("record 2 (token "), "{}", eval_err());
    assert!(eval_err().contains("field `size`: negative size [-1.0, 2.0, 3.0]"));
    std::fs::write(table("sample_annotation"), &original).unwrap();
    patch("ego_pose", 0, "translation", serde_json::json!([0.0, -2e6, 0.0]));
    let e = eval_err();
    assert!(
        e.contains("ego_pose.json: record 1 (token ") && e.contains("field `translation`: -2e6 is outside ±1e6"),
        "{e}"
    );
    // The rotation too, which the evaluation does not use (it was not read at all).
    patch("ego_pose", 0, "translation", serde_json::json!([0.0, 0.0, 0.0]));
    patch("ego_pose", 0, "rotation", serde_json::json!([0.0, 0.0, 0.0, 0.0]));
    let e = eval_err();
    assert!(e.contains("ego_pose.json: record 1 (token ") && e.contains("field `rotation`"), "{e}");
}

/// Issue 28, class 3: a sample_data filename that leaves the dataroot (`../../etc/passwd`,
/// `/etc/hostname`) is not read: the sensor data are refused, naming the table, the record
/// and the field, and the recording goes on without them.
#[test]
fn a_sensor_filename_outside_the_dataroot_is_not_read() {
    let demo = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("data/demo");
    for bad in ["../../../../../../etc/passwd", "/etc/hostname"] {
        let d = tempfile::tempdir().unwrap();
        for e in std::fs::read_dir(&demo).unwrap().map(|e| e.unwrap()) {
            if e.file_name() != "v1.0-synth" {
                std::os::unix::fs::symlink(e.path(), d.path().join(e.file_name())).unwrap();
            }
        }
        let tables = d.path().join("v1.0-synth");
        std::fs::create_dir(&tables).unwrap();
        for e in std::fs::read_dir(demo.join("v1.0-synth")).unwrap().map(|e| e.unwrap()) {
            std::fs::copy(e.path(), tables.join(e.file_name())).unwrap();
        }
        let sd = tables.join("sample_data.json");
        let mut rows: Vec<serde_json::Value> = serde_json::from_slice(&std::fs::read(&sd).unwrap()).unwrap();
        let lidar = rows.iter_mut().find(|r| r["filename"].as_str().unwrap().contains("LIDAR_TOP")).unwrap();
        lidar["filename"] = bad.into();
        let token = lidar["token"].as_str().unwrap().to_string();
        std::fs::write(&sd, serde_json::to_vec(&rows).unwrap()).unwrap();
        let o = cbmot()
            .args(["replay", "--dataroot"])
            .arg(d.path())
            .arg("--out")
            .arg(d.path().join("r.rrd"))
            .output()
            .unwrap();
        let e = String::from_utf8_lossy(&o.stderr);
        let want = format!(
            "sample_data.json: sample_data {token}, field `filename`: {bad:?} is not a path inside the dataroot"
        );
        assert!(o.status.success() && e.contains(&want), "{e}");
    }
}

/// Issue 28, class 5: a listener that accepts and never answers, and a server that is no
/// viewer (plain HTTP), are found at the start within seconds; the recording still goes to
/// `--out`, and without it the error names the address.
#[test]
fn a_connect_address_that_is_no_viewer_is_found_at_the_start() {
    use std::io::{Read, Write};
    let dir = tempfile::tempdir().unwrap();
    let silent = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let http = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let (s_port, h_port) = (silent.local_addr().unwrap().port(), http.local_addr().unwrap().port());
    // The silent one accepts and holds every connection; the HTTP one answers as an HTTP/1 server.
    std::thread::spawn(move || {
        let held: Vec<_> = silent.incoming().take(4).collect();
        std::thread::sleep(std::time::Duration::from_secs(60));
        drop(held);
    });
    std::thread::spawn(move || {
        for c in http.incoming().take(4) {
            let mut c = c.unwrap();
            let mut buf = [0u8; 64];
            let _ = c.read(&mut buf);
            let _ = c.write_all(b"HTTP/1.1 400 Bad Request\r\ncontent-length: 0\r\n\r\n");
        }
    });
    for (port, want) in [
        (s_port, "accepted the connection but did not answer in 3 s"),
        (h_port, "speaks HTTP/1, not gRPC: not a Rerun viewer"),
    ] {
        let url = format!("rerun+http://127.0.0.1:{port}/proxy");
        let out = dir.path().join(format!("{port}.rrd"));
        let start = std::time::Instant::now();
        let o = cbmot()
            .args(["replay", "--frame-range", "0..2", "--no-sensors", "--connect", &url, "--out"])
            .arg(&out)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.success() && err.contains(want) && err.contains("the recording goes to --out only"), "{err}");
        assert!(out.is_file(), "{err}");
        // Not a timing assertion on speed: a bound on a wait that was 30–45 s.
        assert!(start.elapsed() < std::time::Duration::from_secs(25), "{:?}", start.elapsed());
        let o = cbmot().args(["replay", "--frame-range", "0..2", "--no-sensors", "--connect", &url]).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && err.contains(&format!("--connect {url}: ")) && err.contains(want), "{err}");
    }
}

/// Issue 28: a flag that has no effect on this input is an error, not silently ignored:
/// KITTI's flags on nuScenes input, sensor flags with --no-sensors, failure-event flags with
/// --no-gt, a `failures --class` the evaluation has no cases of.
#[test]
fn flags_without_effect_on_this_input_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let refused = |args: &[&str], want: &str| {
        let o = cbmot().args(args).current_dir(dir.path()).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && err.contains(want), "{args:?}: {err}");
    };
    let demo = demo();
    let d = demo.to_str().unwrap();
    for (flag, v) in [("--kitti-out", "ko"), ("--kitti-detector", "x"), ("--kitti-split", "val")] {
        refused(
            &["track", "--dataroot", d, flag, v, "--out", "t.json"],
            &format!("{flag}: applies to KITTI input only"),
        );
    }
    refused(
        &["replay", "--dataroot", d, "--iou-threshold", "0.5", "--out", "r.rrd"],
        "--iou-threshold: applies to KITTI input only",
    );
    refused(&["failures", "--dataroot", d, "--iou-threshold", "0.5"], "--iou-threshold: applies to KITTI input only");
    for (flag, v) in
        [("--cameras", "CAM_FRONT"), ("--lidar-voxel", "0.2"), ("--lidar-sweeps", "2"), ("--lidar-color", "intensity")]
    {
        refused(
            &["replay", "--dataroot", d, "--no-sensors", flag, v, "--out", "r.rrd"],
            "'--no-sensors' cannot be used with",
        );
    }
    refused(
        &["replay", "--dataroot", d, "--no-gt", "--threshold", "0.5", "--out", "r.rrd"],
        "'--no-gt' cannot be used with",
    );
    refused(
        &["replay", "--dataroot", d, "--no-gt", "--failure", "1", "--out", "r.rrd"],
        "'--no-gt' cannot be used with",
    );
    refused(
        &["failures", "--dataroot", d, "--class", "barrier"],
        "--class barrier: not one of the nuScenes tracking classes",
    );
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
}

/// Issue 28: a Waymo synth into a folder that holds other segments is refused before any is
/// written (the old ones were read with the new ones by `track --waymo-frames DIR/segments`).
#[test]
fn a_waymo_synth_refuses_a_folder_with_other_segments() {
    let dir = tempfile::tempdir().unwrap();
    let synth = |scenes: &str| {
        cbmot()
            .args([
                "synth",
                "--format",
                "waymo",
                "--sensors",
                "none",
                "--frames",
                "4",
                "--objects",
                "3",
                "--scenes",
                scenes,
                "--out",
            ])
            .arg(dir.path().join("wy"))
            .output()
            .unwrap()
    };
    assert!(synth("2").status.success());
    let seg = dir.path().join("wy/segments");
    let before: Vec<_> = std::fs::read_dir(&seg).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert!(synth("2").status.success(), "the same synth again replaces its own segments");
    let o = synth("1");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("holds segments this synth does not write (segment-synth"), "{err}");
    let after: Vec<_> = std::fs::read_dir(&seg).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(before.len(), 2);
    assert_eq!(after.len(), 2);
}

/// Issue 28, class 5: a viewer that answers at the start and then drops the stream costs the
/// `--out` file nothing (its error discarded the file before): the file lands, and the
/// warning names the viewer. Without --out the error names the address, not an empty path.
#[test]
fn a_viewer_that_drops_the_stream_does_not_cost_the_file() {
    use std::io::{Read, Write};
    let dir = tempfile::tempdir().unwrap();
    let fake = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = fake.local_addr().unwrap().port();
    std::thread::spawn(move || {
        for c in fake.incoming() {
            let mut c = c.unwrap();
            let mut buf = [0u8; 64];
            let _ = c.read(&mut buf);
            // An HTTP/2 SETTINGS frame, then the connection closes.
            let _ = c.write_all(&[0, 0, 0, 4, 0, 0, 0, 0, 0]);
        }
    });
    let url = format!("rerun+http://127.0.0.1:{port}/proxy");
    let out = dir.path().join("r.rrd");
    let o = cbmot()
        .args(["replay", "--frame-range", "0..2", "--no-sensors", "--connect", &url, "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains(&format!("warning: --connect {url}: the viewer ")) && err.contains("the whole recording is in"),
        "{err}"
    );
    assert!(out.is_file());
    let o = cbmot().args(["replay", "--frame-range", "0..2", "--no-sensors", "--connect", &url]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains(&format!("error: --connect {url}: the viewer ")), "{err}");
}

/// Issue 28, class 9: a message clap writes about a 100 kB token is bounded, and still says
/// why the value was refused; a huge number is said in exponent form, not in 309 digits.
#[test]
fn clap_messages_about_huge_tokens_and_numbers_are_short() {
    let long = "x".repeat(100_000);
    let o = cbmot().args(["replay", "--recording-id", &long]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.len() < 1000
            && err.contains("(99902 more characters)")
            && err.contains("a label is 1 to 100 characters, got 100000"),
        "{err}"
    );
    let o = cbmot().args(["track", "--score-decay", "1e308", "--print-config"]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("must be in [0, 1], got 1e308") && err.len() < 300, "{err}");
}

/// Issue 28, class 6: a synth of more than 1 GB says its size before the work; the estimate
/// is within a factor of two of what a small synth writes (each sensor level, both formats).
#[test]
fn a_large_synth_says_its_size_first_and_the_estimate_holds() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("afile"), b"").unwrap();
    let o = cbmot()
        .args(["synth", "--scenes", "100", "--frames", "100", "--sensors", "dense", "--out"])
        .arg(dir.path().join("afile/x"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("note: this synth writes about 14.1 GB (13.8 GB of it sensor files)"),
        "{err}"
    );
    let size = |p: &std::path::Path| -> u64 {
        fn walk(p: &std::path::Path) -> u64 {
            std::fs::read_dir(p)
                .unwrap()
                .map(|e| {
                    let e = e.unwrap();
                    let m = e.metadata().unwrap();
                    if m.is_dir() {
                        walk(&e.path())
                    } else {
                        m.len()
                    }
                })
                .sum()
        }
        walk(p)
    };
    for (format, sensors) in
        [("nuscenes", "dense"), ("nuscenes", "demo"), ("nuscenes", "none"), ("waymo", "dense"), ("waymo", "demo")]
    {
        let out = dir.path().join(format!("{format}-{sensors}"));
        let o = cbmot()
            .args(["synth", "--format", format, "--sensors", sensors, "--scenes", "2", "--frames", "6", "--out"])
            .arg(&out)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let cfg = cbmot::synth::SynthConfig {
            scenes: 2,
            frames: 6,
            sensors: match sensors {
                "dense" => cbmot::synth::SensorLevel::Dense,
                "demo" => cbmot::synth::SensorLevel::Demo,
                _ => cbmot::synth::SensorLevel::None,
            },
            ..Default::default()
        };
        let (est, _) = cfg.estimated_bytes(format == "waymo");
        let real = size(&out) as f64;
        assert!(est / real < 2.0 && real / est < 2.0, "{format} {sensors}: estimated {est}, wrote {real}");
    }
}

/// Issue 28 (D07, D08, D13): an output file or folder where none can be made (under /proc, or
/// under a regular file) is refused before the work, naming what is in the way; `--focus T1,t1`
/// names one tracklet twice.
#[test]
fn outputs_where_nothing_can_be_made_and_focus_repeats_are_refused_first() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("afile"), b"").unwrap();
    let refused = |args: &[&str], want: &str| {
        let o = cbmot().args(args).current_dir(dir.path()).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && err.contains(want), "{args:?}: {err}");
        // Refused before the tracking: its summary line never came.
        assert!(!err.contains("tracklets born") && !err.contains("grid:"), "{args:?}: {err}");
    };
    refused(
        &["track", "--out", "t.json", "--trace", "afile/x"],
        "--trace afile/x: afile is a file, so no file can be made in it",
    );
    refused(
        &["track", "--out", "afile/sub/t.json"],
        "--out afile/sub/t.json: afile is a file, so no file can be made in it",
    );
    if std::path::Path::new("/proc/self").exists() {
        refused(
            &["track", "--out", "t.json", "--trace", "/proc/x.jsonl"],
            "--trace /proc/x.jsonl: no folder can be made in /proc",
        );
        refused(
            &["sweep", "--score-decay", "0.1", "--out", "/proc/sw"],
            "--out /proc/sw: no folder can be made in /proc",
        );
    }
    refused(&["replay", "--focus", "T1,t1", "--out", "r.rrd"], "--focus t1: given twice");
    refused(&["replay", "--focus", "T1,1", "--out", "r.rrd"], "--focus 1: given twice");
    let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(left, ["afile"]);
}

/// Issue 28, class 5: a server that answers the probe's SETTINGS and then takes nothing (no
/// flow-control window) held the replay for ever; it is given up after 10 s, said, and the
/// file lands. A port 0 or an address without its scheme is refused with the form to use.
#[test]
fn a_viewer_that_takes_nothing_is_given_up_and_the_file_lands() {
    use std::io::{Read, Write};
    let dir = tempfile::tempdir().unwrap();
    let fake = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = fake.local_addr().unwrap().port();
    std::thread::spawn(move || {
        for c in fake.incoming() {
            let mut c = c.unwrap();
            std::thread::spawn(move || {
                let mut buf = [0u8; 4096];
                let _ = c.read(&mut buf);
                let _ = c.write_all(&[0, 0, 0, 4, 0, 0, 0, 0, 0]);
                while matches!(c.read(&mut buf), Ok(n) if n > 0) {}
            });
        }
    });
    let url = format!("rerun+http://127.0.0.1:{port}/proxy");
    let out = dir.path().join("r.rrd");
    let o = cbmot().args(["replay", "--no-sensors", "--connect", &url, "--out"]).arg(&out).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        o.status.success()
            && err.contains("the viewer took nothing for 10 s, and was given up; the whole recording is in"),
        "{err}"
    );
    assert!(out.is_file());
    for (url, want) in [
        ("rerun+http://127.0.0.1:0/proxy", "port 0 is no port a viewer listens on"),
        ("127.0.0.1:9876", "(a viewer's address is rerun+http://HOST:PORT/proxy)"),
    ] {
        let o = cbmot().args(["replay", "--connect", url]).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && err.contains(want), "{err}");
    }
}

/// Issue 28 (second probe): outputs of replay, compare, score-map and synth where nothing can
/// be made are refused naming what is in the way; a synth that cannot fit on its file system
/// even at half its estimate is refused before it starts; a clap message cuts a 500-character
/// token.
#[test]
fn every_command_checks_where_its_outputs_go_and_synth_checks_the_space() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("regfile"), b"hi").unwrap();
    let refused = |args: &[&str], want: &str| {
        let o = cbmot().args(args).current_dir(dir.path()).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && err.contains(want), "{args:?}: {err}");
    };
    let file = "regfile is a file, so no file can be made in it";
    refused(
        &["replay", "--no-sensors", "--frame-range", "0..2", "--out", "regfile/r.rrd"],
        &format!("--out regfile/r.rrd: {file}"),
    );
    refused(
        &["compare", "--no-sensors", "--frame-range", "0..2", "--out", "regfile/r.rrd"],
        &format!("--out regfile/r.rrd: {file}"),
    );
    refused(&["score-map", "--out", "regfile/m.json"], &format!("--out regfile/m.json: {file}"));
    refused(&["synth", "--out", "regfile/x"], "--out regfile/x: regfile is a file, so no folder can be made in it");
    // 15 M frames of dense sensor data (~20 TB): no disk has the half of it.
    refused(
        &[
            "synth",
            "--out",
            "big",
            "--scenes",
            "100000",
            "--frames",
            "150",
            "--objects",
            "1",
            "--false-positives",
            "0",
            "--sensors",
            "dense",
        ],
        "GB, and the file system there has",
    );
    let long = "a".repeat(500);
    let o = cbmot().args(["track", "--motion", &long]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.len() < 400 && err.contains("(402 more characters)"), "{err}");
    let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(left, ["regfile"]);
}

/// Issue 28 (second probe): a synth over an earlier dataset of another seed is refused before
/// anything lands (its sensor files stayed beside the new tables, and with `--sensors none` the
/// tables named the old ones); the same synth again replaces its own files.
#[test]
fn a_synth_over_another_dataset_is_refused_and_the_same_one_replaces_itself() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("s");
    let synth = |extra: &[&str]| {
        cbmot()
            .args(["synth", "--scenes", "1", "--frames", "3", "--objects", "5", "--out"])
            .arg(&out)
            .args(extra)
            .output()
            .unwrap()
    };
    let o = synth(&[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let tables = std::fs::read(out.join("v1.0-synth/sample.json")).unwrap();
    assert!(synth(&[]).status.success(), "the same synth again");
    let o = synth(&["--seed", "7", "--sensors", "none"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success()
            && err.contains("sensor files this synth does not write")
            && err.contains("from an earlier dataset"),
        "{err}"
    );
    assert_eq!(std::fs::read(out.join("v1.0-synth/sample.json")).unwrap(), tables, "nothing landed");
}

/// A flag given its default value explicitly is given: refused where it would have no effect,
/// as any other value is (issue 28's leftover: the refusals compared with the default, so
/// `--iou-thresholds 0.25,0.5,0.7` without `--eval` was accepted and ignored).
#[test]
fn a_flag_given_its_default_value_is_refused_where_it_has_no_effect() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("t.json");
    for (flag, value) in
        [("--iou-thresholds", "0.25,0.5,0.7"), ("--kitti-classes", "car,pedestrian,cyclist"), ("--distance", "devkit")]
    {
        let o = cbmot().args(["track", flag, value, "--out"]).arg(&out).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && err.contains(&format!("{flag} given without --eval")), "{flag}: {err}");
        assert!(!out.exists(), "{flag}: nothing written");
    }
    let o = cbmot().args(["eval", "--kitti", "k", "--distance", "devkit"]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("--distance applies to the nuScenes evaluation, not to KITTI's"), "{err}");
    // Where it has its effect, the default value given is the default.
    let o = cbmot().args(["track", "--eval", "--distance", "devkit", "--out"]).arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}
