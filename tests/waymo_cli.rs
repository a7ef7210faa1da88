//! Waymo end to end through the binary: `synth --format waymo`, `track --waymo-frames`,
//! `eval --waymo-gt`, and a clear one-line error with nothing written for each bad input.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use cbmot::data::waymo::{proto, read_frames, read_objects, Role};
use prost::Message;

fn cbmot(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_cbmot")).current_dir(dir).args(args).output().expect("cbmot runs")
}

fn ok(dir: &Path, args: &[&str]) -> (String, String) {
    let o = cbmot(dir, args);
    let (out, err) = (String::from_utf8_lossy(&o.stdout).into_owned(), String::from_utf8_lossy(&o.stderr).into_owned());
    assert!(o.status.success(), "cbmot {args:?} failed:\n{err}");
    (out, err)
}

fn fails(dir: &Path, args: &[&str]) -> String {
    let o = cbmot(dir, args);
    assert!(!o.status.success(), "cbmot {args:?} should fail");
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(!err.contains("panicked"), "{err}");
    err
}

/// `synth --format waymo` into `dir`: scenes, frames per scene, objects per scene, seed.
fn synth_case(dir: &Path, [scenes, frames, objects, seed]: [&str; 4]) {
    let args = ["synth", "--format", "waymo", "--out", "."];
    let sizes = ["--scenes", scenes, "--frames", frames, "--objects", objects, "--seed", seed];
    ok(dir, &args.iter().chain(&sizes).copied().collect::<Vec<_>>());
}

fn synth(dir: &Path) {
    synth_case(dir, ["2", "30", "30", "3"]);
}

#[test]
fn synth_track_and_eval_agree_and_write_official_names() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    synth(p);
    let frames = read_frames(&p.join("segments")).unwrap();
    assert_eq!(frames.len(), 60);
    // 10 Hz, and the labels are the ground truth file's.
    assert!((frames[1].timestamp - frames[0].timestamp - 100_000).abs() <= 600);
    let gt = read_objects(&p.join("gt.bin"), Role::GroundTruth).unwrap();
    assert_eq!(gt.len(), frames.iter().map(|f| f.labels.len()).sum::<usize>());
    assert!(gt.iter().any(|o| o.tracking_difficulty == 2) && gt.iter().any(|o| o.tracking_difficulty == 1));
    let (tracked_table, _) = ok(
        p,
        &[
            "track",
            "--waymo-frames",
            "segments",
            "--detections",
            "detections.bin",
            "--out",
            "t.bin",
            "--eval",
            "--json",
        ],
    );
    let (file_table, _) = ok(p, &["eval", "--waymo-gt", "gt.bin", "--results", "t.bin", "--json", "--eval-out", "m"]);
    // The in-memory evaluation is the file's (the ground truth from the segments' labels).
    assert_eq!(tracked_table, file_table);
    let m: serde_json::Value =
        serde_json::from_slice(&std::fs::read(p.join("m/waymo_tracking_metrics.json")).unwrap()).unwrap();
    let veh = &m["OBJECT_TYPE_TYPE_VEHICLE_LEVEL_2"];
    for k in ["mota", "motp", "miss", "mismatch", "fp", "score_cutoff"] {
        assert!(veh[k].is_number(), "{k}: {veh}");
    }
    assert!(veh["mota"].as_f64().unwrap() > 0.3, "{veh}");
    assert!(m["RANGE_TYPE_PEDESTRIAN_[30, 50)_LEVEL_1"].is_object());
    assert!(m["ALL_NS_LEVEL_2"]["mota"].is_number());
    // 32 breakdowns, the two leaderboard means, HOTA and how it was computed.
    assert_eq!(m.as_object().unwrap().len(), 36);
    assert!(
        m["hota"]["vehicle"]["hota"].as_f64().is_some_and(|h| h > 0.0) && m["hota_cfg"].is_object(),
        "{}",
        m["hota"]
    );
    // Results are in the vehicle frame, with IDs, of the tracked types only.
    let res = read_objects(&p.join("t.bin"), Role::Results).unwrap();
    assert!(!res.is_empty() && res.iter().all(|o| o.kind != cbmot::data::waymo::ObjectType::Sign));
    let near = res.iter().filter(|o| o.bx.center[0].hypot(o.bx.center[1]) < 80.0).count();
    assert_eq!(near, res.len(), "boxes far from the vehicle: not in the vehicle frame?");
}

/// Each bad input: one line naming the file, the record and the field; the output not written.
#[test]
fn bad_waymo_inputs_are_one_line_errors_and_write_nothing() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    synth(p);
    let seg: PathBuf = std::fs::read_dir(p.join("segments")).unwrap().next().unwrap().unwrap().path();
    let seg_bytes = std::fs::read(&seg).unwrap();
    let dets = std::fs::read(p.join("detections.bin")).unwrap();
    let track = |frames: &str, dets: &str| {
        let err = fails(p, &["track", "--waymo-frames", frames, "--detections", dets, "--out", "out.bin"]);
        assert!(!p.join("out.bin").exists(), "an output was written: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{err}");
        err
    };
    // Truncated (inside a record: a file cut between two records is a valid shorter file, which
    // protobuf cannot tell apart) and non-protobuf detections.
    std::fs::write(p.join("cut.bin"), &dets[..dets.len() / 2 + 7]).unwrap();
    let e = track("segments", "cut.bin");
    assert!(e.contains("cut.bin") && e.contains("not a Waymo `Objects` protobuf file"), "{e}");
    std::fs::write(p.join("text.bin"), b"{\"results\": []}").unwrap();
    assert!(track("segments", "text.bin").contains("not a Waymo `Objects` protobuf file"));
    // A flipped byte in a record, a cut-off record.
    let mut bad = seg_bytes.clone();
    bad[40] ^= 0x55;
    std::fs::write(p.join("crc.tfrecord"), &bad).unwrap();
    let e = track("crc.tfrecord", "detections.bin");
    assert!(e.contains("crc.tfrecord: record at byte offset 0") && e.contains("CRC"), "{e}");
    std::fs::write(p.join("cut.tfrecord"), &seg_bytes[..seg_bytes.len() - 10]).unwrap();
    let e = track("cut.tfrecord", "detections.bin");
    assert!(e.contains("cut.tfrecord: record at byte offset") && e.contains("cut off"), "{e}");
    // A frame without pose; a pose that is not rigid.
    let mut f =
        proto::Frame::decode(&seg_bytes[12..12 + u64::from_le_bytes(seg_bytes[..8].try_into().unwrap()) as usize])
            .unwrap();
    let write_one = |name: &str, f: &proto::Frame| {
        let mut out = Vec::new();
        cbmot::data::waymo::tfrecord::write_record(&mut out, &f.encode_to_vec()).unwrap();
        std::fs::write(p.join(name), out).unwrap();
    };
    let pose = f.pose.take();
    write_one("nopose.tfrecord", &f);
    let e = track("nopose.tfrecord", "detections.bin");
    assert!(
        e.contains("nopose.tfrecord: record at byte offset 0 (context ") && e.contains("field `pose`: missing"),
        "{e}"
    );
    let mut scaled = pose.unwrap();
    scaled.transform[0] *= 1.5;
    f.pose = Some(scaled);
    write_one("scaled.tfrecord", &f);
    let e = track("scaled.tfrecord", "detections.bin");
    assert!(e.contains("`pose.transform`: not a rigid transform"), "{e}");
    // Detections whose context has no frames (one segment of two given).
    let e = track(seg.to_str().unwrap(), "detections.bin");
    assert!(
        e.contains("detections.bin: object ") && e.contains("field `context_name`: no frame of this context"),
        "{e}"
    );
    // NaN box values and an unknown type.
    let mut objs = proto::Objects::decode(dets.as_slice()).unwrap();
    let k = objs.objects.len() / 2;
    objs.objects[k].object.as_mut().unwrap().r#box.as_mut().unwrap().height = Some(f64::INFINITY);
    std::fs::write(p.join("inf.bin"), objs.encode_to_vec()).unwrap();
    let e = track("segments", "inf.bin");
    assert!(
        e.contains(&format!("object {k} (context ")) && e.contains("`object.box.height`: inf is not a finite number"),
        "{e}"
    );
    objs.objects[k].object.as_mut().unwrap().r#box.as_mut().unwrap().height = Some(1.0);
    objs.objects[k].object.as_mut().unwrap().r#type = Some(9);
    std::fs::write(p.join("type.bin"), objs.encode_to_vec()).unwrap();
    assert!(track("segments", "type.bin").contains("`object.type`: 9 is not a known type"));
    // eval: results without IDs, ground truth with a repeated ID in a frame.
    let e = fails(p, &["eval", "--waymo-gt", "gt.bin", "--results", "detections.bin", "--eval-out", "m"]);
    assert!(e.contains("detections.bin: object 0") && e.contains("`object.id`: missing"), "{e}");
    assert!(!p.join("m").exists());
}

/// The Waymo run tracks its contexts in parallel: the boxes are the sequential run's.
#[test]
fn contexts_tracked_in_parallel_give_the_sequential_boxes() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    synth_case(p, ["3", "25", "25", "8"]);
    let frames = read_frames(&p.join("segments")).unwrap();
    let dets = read_objects(&p.join("detections.bin"), Role::Detections).unwrap();
    let run = cbmot::data::waymo::input::assemble(&p.join("segments"), frames, &p.join("detections.bin"), dets, false)
        .unwrap();
    for preset in [cbmot::tracker::Preset::Cbmot, cbmot::tracker::Preset::CountBased] {
        let cfg = cbmot::tracker::config::TrackerConfig::preset(preset);
        let seq = cbmot::tracker::run(&cfg, &run.frames, None);
        assert_eq!(cbmot::tracker::run_scenes(&cfg, &run.frames), seq);
        assert!(seq.iter().map(|f| f.len()).sum::<usize>() > 100);
    }
}

/// `sweep --waymo-frames`: the best point's printed command reproduces its value; `failures`
/// lists the evaluation's own events; `eval --events` writes them.
#[test]
fn sweep_failures_and_events_on_waymo() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    synth(p);
    // A sweep over the Waymo input: the best point's objective and its `track` command.
    let sweep = |extra: &[&str]| -> (f64, Vec<String>) {
        let mut args = vec![
            "sweep",
            "-q",
            "--waymo-frames",
            "segments",
            "--detections",
            "detections.bin",
            "--score-decay",
            "0,0.2",
        ];
        args.extend(extra);
        let (out, _) = ok(p, &args);
        let mut lines = out.lines();
        let best: f64 = lines.next().unwrap().split_whitespace().nth(5).unwrap().parse().unwrap();
        (best, lines.next().unwrap().split_whitespace().skip(1).map(String::from).collect())
    };
    let (best, command) = sweep(&["--max-age", "3,6", "--update", "multiplication", "--out", "sw"]);
    assert_eq!(command[0], "track", "{command:?}");
    let mut args: Vec<&str> = command.iter().map(String::as_str).collect();
    args.extend(["--json", "--out", "best.bin"]);
    let (json, _) = ok(p, &args);
    let m: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert!((m["ALL_NS_LEVEL_2"]["mota"].as_f64().unwrap() - best).abs() < 5e-5, "{best} vs {}", m["ALL_NS_LEVEL_2"]);
    let csv = std::fs::read_to_string(p.join("sw/sweep.csv")).unwrap();
    assert_eq!(csv.lines().count(), 5);
    assert!(csv.starts_with("update,") && csv.lines().next().unwrap().contains("pedestrian_ids_l2"));
    // --objective assa:vehicle: each point's objective is its vehicle AssA column, and the best
    // point's command gives that AssA.
    let (best, command) = sweep(&["--update", "multiplication", "--objective", "assa:vehicle", "--out", "swa"]);
    let mut args: Vec<&str> = command.iter().map(String::as_str).collect();
    args.extend(["--json", "--out", "best-assa.bin"]);
    let m: serde_json::Value = serde_json::from_str(&ok(p, &args).0).unwrap();
    assert!((m["hota"]["vehicle"]["assa"].as_f64().unwrap() - best).abs() < 5e-5, "{best} vs {}", m["hota"]);
    let csv = std::fs::read_to_string(p.join("swa/sweep.csv")).unwrap();
    let head: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let (obj, assa) =
        (head.iter().position(|h| *h == "objective").unwrap(), head.iter().position(|h| *h == "vehicle_assa").unwrap());
    for row in csv.lines().skip(1) {
        let c: Vec<&str> = row.split(',').collect();
        assert_eq!(c[obj], c[assa], "{row}");
    }
    // failures: every event of the evaluation, grouped.
    let o = cbmot(p, &["failures", "--waymo-gt", "gt.bin", "--results", "best.bin", "--top", "5"]);
    assert!(o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    let nums = |line: &str| -> Vec<i64> {
        line.split(|c: char| !c.is_ascii_digit()).filter(|s| !s.is_empty()).map(|s| s.parse().unwrap()).collect()
    };
    let listed = err.lines().find(|l| l.contains("failure events at each type's LEVEL_2 best score cutoff")).unwrap();
    let eval = err.lines().find(|l| l.contains("the Waymo evaluation's LEVEL_2 counts")).unwrap();
    let (a, b) = (nums(listed), nums(eval));
    // (ids, fp, fn) of the cases = (mismatches, fp, misses) of the evaluation.
    assert_eq!(&a[a.len() - 3..], &b[1..4], "{err}");
    // Five cases, each with the replay command that crops it.
    let out = String::from_utf8_lossy(&o.stdout);
    let commands: Vec<&str> = out.lines().filter_map(|l| l.trim().strip_prefix("cbmot replay ")).collect();
    assert_eq!((out.lines().count(), commands.len()), (10, 5), "{out}");
    assert!(commands.iter().all(|c| c.starts_with("--waymo-gt gt.bin --results best.bin --failure ")), "{out}");
    ok(p, &["eval", "--waymo-gt", "gt.bin", "--results", "best.bin", "--events", "ev.json"]);
    let ev: serde_json::Value = serde_json::from_slice(&std::fs::read(p.join("ev.json")).unwrap()).unwrap();
    let ev = ev.as_array().unwrap();
    assert!(ev.iter().any(|e| e["kind"] == "miss") && ev.iter().any(|e| e["kind"] == "match"));
    assert!(ev.iter().all(|e| e["context"].is_string() && e["cutoff"].is_number()));
}

/// Found by a hostile-input probe: an output may not replace the ground truth or another
/// output, a failed evaluation leaves no tracks file, a ground-truth context without results
/// is listed (not a panic), a label ID twice in a frame is refused.
#[test]
fn outputs_never_replace_inputs_or_each_other() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    synth(p);
    std::fs::copy(p.join("gt.bin"), p.join("g.bin")).unwrap();
    let before = std::fs::read(p.join("g.bin")).unwrap();
    let track = ["track", "--waymo-frames", "segments", "--detections", "detections.bin"];
    let with = |extra: &[&str]| -> Vec<String> { track.iter().chain(extra).map(|s| s.to_string()).collect() };
    let run = |args: Vec<String>| fails(p, &args.iter().map(|s| s.as_str()).collect::<Vec<_>>());
    let e = run(with(&["--out", "g.bin", "--eval", "--waymo-gt", "g.bin"]));
    assert!(e.contains("is an input of this command"), "{e}");
    assert_eq!(std::fs::read(p.join("g.bin")).unwrap(), before);
    let e = run(with(&["--out", "o.bin", "--eval", "--events", "o.bin"]));
    // Refused before the work, by track's check of its file outputs.
    assert!(e.contains("--events o.bin: the same file as --out"), "{e}");
    assert!(!p.join("o.bin").exists());
    std::fs::write(p.join("garbage.bin"), b"\xff\xff\xff").unwrap();
    let e = run(with(&["--out", "o.bin", "--eval", "--waymo-gt", "garbage.bin"]));
    assert!(e.contains("garbage.bin"), "{e}");
    assert!(!p.join("o.bin").exists(), "a tracks file was left after a failed evaluation");
    std::fs::write(p.join("afile"), b"x").unwrap();
    let e = run(with(&["--out", "o.bin", "--eval", "--eval-out", "afile"]));
    assert!(e.contains("--eval-out afile: is a file, expected a folder"), "{e}");
    assert!(!p.join("o.bin").exists());
    // Results of one context of two: the other context's objects are misses, listed.
    let res = read_objects(&p.join("detections.bin"), Role::Detections).unwrap();
    let first = res[0].context.clone();
    let one: Vec<_> = res
        .into_iter()
        .filter(|o| o.context == first)
        .map(|o| cbmot::data::waymo::WaymoObject { id: "7".into(), ..o })
        .collect();
    cbmot::data::waymo::write_objects(&p.join("one.bin"), &one).unwrap();
    let o = cbmot(p, &["failures", "--waymo-gt", "gt.bin", "--results", "one.bin", "--kind", "fn", "--top", "400"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(String::from_utf8_lossy(&o.stdout).lines().any(|l| !l.contains(&first)), "the context without results");
    // A segment whose frame labels one ID twice.
    let seg: PathBuf = std::fs::read_dir(p.join("segments")).unwrap().next().unwrap().unwrap().path();
    let mut frames = read_frames(&seg).unwrap();
    let dup = frames[0].labels[0].clone();
    frames[0].labels.push(dup);
    cbmot::data::waymo::write_frames(&p.join("dup.tfrecord"), &frames).unwrap();
    let e = fails(p, &["eval", "--waymo-gt", "dup.tfrecord", "--results", "one.bin"]);
    assert!(
        e.contains("dup.tfrecord: record at byte offset 0") && e.contains("is also the ID of laser_labels[0]"),
        "{e}"
    );
}

/// The two summary lines of `failures` (the cases' counts and the evaluation's) as numbers.
fn summary_counts(err: &str) -> (Vec<i64>, Vec<i64>) {
    let nums = |line: &str| -> Vec<i64> {
        line.split(|c: char| !c.is_ascii_digit()).filter(|s| !s.is_empty()).map(|s| s.parse().unwrap()).collect()
    };
    let listed = err.lines().find(|l| l.contains("failure events at")).unwrap_or_else(|| panic!("{err}"));
    let eval =
        err.lines().find(|l| l.contains("the Waymo evaluation's LEVEL_2 counts")).unwrap_or_else(|| panic!("{err}"));
    let (a, b) = (nums(listed), nums(eval));
    (a[a.len() - 3..].to_vec(), b[1..4].to_vec())
}

/// Found by a hostile-input probe of `failures`/`replay` on Waymo results: a tracker without
/// poses is refused, ground truth that matches no frame is an error, non-numeric IDs keep their
/// numbers under a --scene crop and are shown as the file has them, a type without ground
/// truth lists nothing the metric does not count.
#[test]
fn waymo_results_are_debugged_as_the_metric_counts_them() {
    use cbmot::data::waymo::{write_objects, WaymoObject};
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    synth(p);
    ok(p, &["track", "--waymo-frames", "segments", "--detections", "detections.bin", "--out", "t.bin"]);
    // cbmot's tracker needs the poses.
    let e = fails(p, &["compare", "--waymo-gt", "gt.bin", "--detections", "detections.bin", "--b-results", "t.bin"]);
    assert!(e.contains("needs the") && e.contains("poses"), "{e}");
    // Ground truth one microsecond off: no frame in common.
    let gt = read_objects(&p.join("gt.bin"), Role::GroundTruth).unwrap();
    let shifted: Vec<WaymoObject> =
        gt.iter().map(|o| WaymoObject { timestamp: o.timestamp + 1, ..o.clone() }).collect();
    write_objects(&p.join("shift.bin"), &shifted).unwrap();
    let with_segments = ["failures", "--waymo-frames", "segments", "--detections", "detections.bin", "--waymo-gt"];
    let e = fails(p, &[&with_segments[..], &["shift.bin"]].concat());
    assert!(e.contains("shift.bin") && e.contains("frame_timestamp_micros"), "{e}");
    let e = fails(p, &["failures", "--waymo-gt", "shift.bin", "--results", "t.bin"]);
    assert!(e.contains("t.bin") && e.contains("frame_timestamp_micros"), "{e}");
    // UUID-like IDs: numbered over the whole file, named in the list.
    let res = read_objects(&p.join("t.bin"), Role::Results).unwrap();
    let named: Vec<WaymoObject> =
        res.iter().map(|o| WaymoObject { id: format!("trk-{}-{}", o.id, o.context.len()), ..o.clone() }).collect();
    write_objects(&p.join("named.bin"), &named).unwrap();
    let list = |extra: &[&str]| -> Vec<serde_json::Value> {
        let args =
            [&["failures", "--waymo-gt", "gt.bin", "--results", "named.bin", "--json", "--top", "1000"][..], extra];
        serde_json::from_str(&ok(p, &args.concat()).0).unwrap()
    };
    let all = list(&[]);
    let last = &all.last().unwrap()["scene"];
    let scene = list(&["--scene", last.as_str().unwrap()]);
    // Each of the file's IDs has one number, in the whole list and in the scene's.
    let numbers = |v: &[serde_json::Value]| -> std::collections::HashMap<String, u64> {
        let pairs = v.iter().flat_map(|c| {
            let ids = c["tracker_ids"].as_array().unwrap().iter().map(|i| i.as_u64().unwrap());
            let names = c["tracker_names"].as_array().unwrap().iter().map(|n| n.as_str().unwrap().to_string());
            names.zip(ids).collect::<Vec<_>>()
        });
        pairs.collect()
    };
    let (whole, cropped) = (numbers(&all), numbers(&scene));
    assert!(!cropped.is_empty());
    for (name, n) in &cropped {
        assert!(
            whole.get(name).is_none_or(|m| m == n),
            "{name}: T{n} in the scene's list, T{:?} in the whole",
            whole.get(name)
        );
    }
    let c = all.iter().find(|c| c["kind"] == "fp").unwrap();
    assert!(c["tracker_names"][0].as_str().unwrap().starts_with("trk-"), "{c}");
    // No cyclist ground truth in the first context: its cyclist boxes count nowhere, and the cases
    // still add up to the evaluation's counts.
    let first = gt[0].context.clone();
    let no_cyclists: Vec<WaymoObject> =
        gt.into_iter().filter(|o| !(o.context == first && o.kind == cbmot::data::waymo::ObjectType::Cyclist)).collect();
    write_objects(&p.join("nocyc.bin"), &no_cyclists).unwrap();
    let o = cbmot(p, &["failures", "--waymo-gt", "nocyc.bin", "--results", "t.bin", "--scene", &first, "--top", "0"]);
    let (listed, eval) = summary_counts(&String::from_utf8_lossy(&o.stderr));
    assert_eq!(listed, eval);
}

/// Segments without sensor data record as before with one line, `--cameras` too; the cameras a
/// recording shows are those of a context's first frames together (the first may lack one);
/// a wrong camera is named with the segments' cameras.
#[test]
fn waymo_sensor_layouts_and_refusals() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    ok(p, &["synth", "--format", "waymo", "--out", "none", "--scenes", "1", "--frames", "4", "--sensors", "none"]);
    let (_, err) = ok(
        p,
        &[
            "replay",
            "--waymo-frames",
            "none/segments",
            "--detections",
            "none/detections.bin",
            "--cameras",
            "FRONT",
            "--out",
            "n.rrd",
        ],
    );
    assert!(err.contains("no sensor data in the segments") && !err.contains("sensors in"), "{err}");
    ok(p, &["synth", "--format", "waymo", "--out", "s", "--scenes", "1", "--frames", "4"]);
    // The first frame's images removed: the recording still has all five cameras.
    let seg = p.join("s/segments").read_dir().unwrap().next().unwrap().unwrap().path();
    let mut r = cbmot::data::waymo::tfrecord::Reader::open(&seg).unwrap();
    let mut records = Vec::new();
    while let Some((_, b)) = r.next_record().unwrap() {
        records.push(b);
    }
    use prost::Message;
    let mut first = cbmot::data::waymo::sensors::SensorFrame::decode(records[0].as_slice()).unwrap();
    first.images.clear();
    // Its pose is in the labels' part already (a repeated field concatenates when merged).
    first.pose = None;
    let labels = cbmot::data::waymo::proto::Frame::decode(records[0].as_slice()).unwrap();
    let mut bytes = labels.encode_to_vec();
    bytes.extend(first.encode_to_vec());
    records[0] = bytes;
    let mut out = Vec::new();
    for b in &records {
        cbmot::data::waymo::tfrecord::write_record(&mut out, b).unwrap();
    }
    std::fs::write(&seg, out).unwrap();
    let (_, err) =
        ok(p, &["replay", "--waymo-frames", "s/segments", "--detections", "s/detections.bin", "--out", "s.rrd"]);
    // Before: the first frame alone decided, and no camera was recorded ("images 0.0 kB").
    assert!(err.contains("sensors in 4 frames") && !err.contains("images 0.0 kB"), "{err}");
    let e = fails(
        p,
        &[
            "replay",
            "--waymo-frames",
            "s/segments",
            "--detections",
            "s/detections.bin",
            "--cameras",
            "REAR",
            "--out",
            "x.rrd",
        ],
    );
    assert!(
        e.contains(
            "--cameras REAR: no such camera (its cameras: FRONT, FRONT_LEFT, FRONT_RIGHT, SIDE_LEFT, SIDE_RIGHT)"
        ),
        "{e}"
    );
    assert!(!p.join("x.rrd").exists());
}
