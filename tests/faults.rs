//! Outputs under faults, one test per class (docs/inputs.md#faults): an output path that is an
//! input, a symlink, a device, a FIFO or a directory; a full disk (the fault-injection hook
//! `CBMOT_FAULT_FULL_AFTER`); SIGINT and SIGTERM mid-write and two writers of one path (the hook
//! `CBMOT_FAULT_STALL_MS` holds each writer after it created its temporary file). After every
//! error the output folder is listed: nothing but what was there before.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn cbmot() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_cbmot"));
    c.current_dir(common::root());
    c
}

fn listing(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> =
        std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    v.sort();
    v
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn fails(o: &Output) -> String {
    assert!(!o.status.success(), "expected a failure: {}", stderr(o));
    stderr(o)
}

/// The demo's frames and detections copied into `dir` (inputs that a test may try to overwrite).
fn demo_inputs(dir: &Path) -> (PathBuf, PathBuf) {
    let demo = common::root().join("data/demo");
    let (f, d) = (dir.join("frames.json"), dir.join("detections.json"));
    std::fs::copy(demo.join("frames.json"), &f).unwrap();
    std::fs::copy(demo.join("detections.json"), &d).unwrap();
    (f, d)
}

fn track(frames: &Path, dets: &Path, out: &Path) -> Command {
    let mut c = cbmot();
    c.args(["track", "-q", "--frames"]).arg(frames).arg("--detections").arg(dets).arg("--out").arg(out);
    c
}

#[test]
fn an_output_that_is_an_input_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let (f, d) = demo_inputs(dir.path());
    let before = std::fs::read(&d).unwrap();
    let e = fails(&track(&f, &d, &d).output().unwrap());
    assert!(e.contains("is an input of this command"), "{e}");
    // Through a symlink and through a hard link: the same file by device and inode.
    let link = dir.path().join("link.json");
    std::os::unix::fs::symlink(&d, &link).unwrap();
    let e = fails(&track(&f, &d, &link).output().unwrap());
    assert!(e.contains("is an input of this command"), "{e}");
    let hard = dir.path().join("hard.json");
    std::fs::hard_link(&f, &hard).unwrap();
    let e = fails(&track(&f, &d, &hard).output().unwrap());
    assert!(e.contains("is an input of this command"), "{e}");
    assert_eq!(std::fs::read(&d).unwrap(), before);
    assert_eq!(listing(dir.path()), ["detections.json", "frames.json", "hard.json", "link.json"]);
    // eval --events naming the results it reads.
    let tracks = dir.path().join("tracks.json");
    assert!(track(&f, &d, &tracks).status().unwrap().success());
    let before = std::fs::read(&tracks).unwrap();
    let o = cbmot().args(["eval", "--results"]).arg(&tracks).arg("--events").arg(&tracks).output().unwrap();
    let e = fails(&o);
    assert!(e.contains("--events ") && e.contains("is an input of this command"), "{e}");
    // Refused before the evaluation, which would print its table first.
    assert!(o.stdout.is_empty(), "{}", String::from_utf8_lossy(&o.stdout));
    assert_eq!(std::fs::read(&tracks).unwrap(), before);
    // A score map read by track is an input too (issue 28: it was destroyed).
    let map = dir.path().join("sm.json");
    assert!(cbmot().args(["score-map", "--out"]).arg(&map).status().unwrap().success());
    let before = std::fs::read(&map).unwrap();
    let o = cbmot().args(["track", "--score-map"]).arg(&map).arg("--out").arg(&map).output().unwrap();
    let e = fails(&o);
    assert!(e.contains("is an input of this command"), "{e}");
    assert_eq!(std::fs::read(&map).unwrap(), before);
}

#[test]
fn symlinks_are_followed_devices_and_fifos_written_directories_refused() {
    let dir = tempfile::tempdir().unwrap();
    let (f, d) = demo_inputs(dir.path());
    let outs = dir.path().join("outs");
    std::fs::create_dir(&outs).unwrap();
    let real = outs.join("real.json");
    std::fs::write(&real, "old").unwrap();
    let link = outs.join("link.json");
    std::os::unix::fs::symlink("real.json", &link).unwrap();
    assert!(track(&f, &d, &link).status().unwrap().success());
    assert!(std::fs::symlink_metadata(&link).unwrap().file_type().is_symlink());
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&real).unwrap()).unwrap();
    assert_eq!(v["results"].as_object().unwrap().len(), 120);
    // A dangling link: its target is created.
    let dangling = outs.join("dangling.json");
    std::os::unix::fs::symlink("new.json", &dangling).unwrap();
    assert!(track(&f, &d, &dangling).status().unwrap().success());
    assert!(outs.join("new.json").is_file());
    assert_eq!(listing(&outs), ["dangling.json", "link.json", "new.json", "real.json"]);

    // --out /dev/stdout: the results on stdout.
    let o = track(&f, &d, Path::new("/dev/stdout")).stdout(Stdio::piped()).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["results"].as_object().unwrap().len(), 120);
    // /dev/null stays a device.
    assert!(track(&f, &d, Path::new("/dev/null")).status().unwrap().success());
    use std::os::unix::fs::FileTypeExt;
    assert!(std::fs::metadata("/dev/null").unwrap().file_type().is_char_device());

    // A FIFO is written, not replaced.
    let fifo = outs.join("pipe");
    assert!(Command::new("mkfifo").arg(&fifo).status().unwrap().success());
    let reader = {
        let fifo = fifo.clone();
        std::thread::spawn(move || std::fs::read(fifo).unwrap())
    };
    assert!(track(&f, &d, &fifo).status().unwrap().success());
    let got = reader.join().unwrap();
    assert!(serde_json::from_slice::<serde_json::Value>(&got).is_ok());
    assert!(std::fs::symlink_metadata(&fifo).unwrap().file_type().is_fifo());

    // A directory: refused before tracking, nothing left inside.
    let e = fails(&track(&f, &d, &outs).output().unwrap());
    assert!(e.contains("is a directory"), "{e}");
    assert_eq!(listing(&outs), ["dangling.json", "link.json", "new.json", "pipe", "real.json"]);
}

/// Issue 28, class 5: a named pipe nobody is on the other end of is waited for, and said so
/// first (it looked like a hang); once a program opens it the command goes on.
#[test]
fn a_named_pipe_with_nobody_on_the_other_end_is_said_and_waited_for() {
    use std::io::BufRead;
    let dir = tempfile::tempdir().unwrap();
    let (f, d) = demo_inputs(dir.path());
    let waits_for = |mut c: Command, note: &str, other_end: &dyn Fn()| {
        let mut child = c.stderr(Stdio::piped()).spawn().unwrap();
        let mut lines = std::io::BufReader::new(child.stderr.take().unwrap()).lines();
        let first = lines.next().unwrap().unwrap();
        assert!(first.ends_with(note), "{first}");
        other_end();
        let rest: Vec<String> = lines.map_while(|l| l.ok()).collect();
        assert!(child.wait().unwrap().success(), "{rest:?}");
    };
    let out_pipe = dir.path().join("out-pipe");
    assert!(Command::new("mkfifo").arg(&out_pipe).status().unwrap().success());
    let got = std::sync::Mutex::new(Vec::new());
    waits_for(
        track(&f, &d, &out_pipe),
        "out-pipe: a named pipe no program reads yet: waiting for one to open it (Ctrl-C stops)",
        &|| *got.lock().unwrap() = std::fs::read(&out_pipe).unwrap(),
    );
    let v: serde_json::Value = serde_json::from_slice(&got.lock().unwrap()).unwrap();
    assert_eq!(v["results"].as_object().unwrap().len(), 120);
    let in_pipe = dir.path().join("in-pipe");
    assert!(Command::new("mkfifo").arg(&in_pipe).status().unwrap().success());
    let out = dir.path().join("tracks.json");
    waits_for(
        track(&f, &in_pipe, &out),
        "in-pipe: a named pipe: waiting for a program to write into it (Ctrl-C stops)",
        &|| std::fs::write(&in_pipe, std::fs::read(&d).unwrap()).unwrap(),
    );
    assert!(out.is_file());
}

#[test]
fn a_full_disk_leaves_the_old_output_and_no_temporary_file() {
    let dir = tempfile::tempdir().unwrap();
    let (f, d) = demo_inputs(dir.path());
    let out = dir.path().join("out");
    std::fs::create_dir(&out).unwrap();
    let tracks = out.join("tracks.json");
    std::fs::write(&tracks, "old").unwrap();
    let o = track(&f, &d, &tracks).env("CBMOT_FAULT_FULL_AFTER", "5000").output().unwrap();
    let e = fails(&o);
    // The message names the path given and the cause, not the hidden temporary file.
    assert!(e.contains(&format!("{}: No space left on device", tracks.display())), "{e}");
    assert_eq!(std::fs::read_to_string(&tracks).unwrap(), "old");
    assert_eq!(listing(&out), ["tracks.json"]);

    // eval --eval-out: both files or neither.
    let good = dir.path().join("good.json");
    assert!(track(&f, &d, &good).status().unwrap().success());
    let metrics = dir.path().join("metrics");
    let eval = |budget: Option<&str>| {
        let mut c = cbmot();
        c.args(["eval", "--results"]).arg(&good).arg("--eval-out").arg(&metrics);
        if let Some(b) = budget {
            c.env("CBMOT_FAULT_FULL_AFTER", b);
        }
        c.output().unwrap()
    };
    // The summary (a few kB) fits, the details do not: nothing is written.
    let e = fails(&eval(Some("20000")));
    assert!(e.contains("metrics_details.json: No space left on device"), "{e}");
    // The folder the failed command created goes too (issue 28, class 10).
    assert!(!metrics.exists(), "{:?}", listing(&metrics));
    assert!(eval(None).status.success());
    let before = std::fs::read(metrics.join("metrics_summary.json")).unwrap();
    std::fs::write(metrics.join("metrics_summary.json"), "old summary").unwrap();
    fails(&eval(Some("20000")));
    assert_eq!(std::fs::read_to_string(metrics.join("metrics_summary.json")).unwrap(), "old summary");
    assert_eq!(listing(&metrics), ["metrics_details.json", "metrics_summary.json"]);
    assert!(!before.is_empty());

    // sweep --out: five files or none.
    let sw = dir.path().join("sweep");
    let sweep_on_a_full_disk = || {
        let o = cbmot()
            .args(["sweep", "-q", "--preset", "count-based", "--score-decay", "0.05,0.3", "--max-age", "2,40"])
            .arg("--out")
            .arg(&sw)
            .env("CBMOT_FAULT_FULL_AFTER", "3000")
            .output()
            .unwrap();
        fails(&o)
    };
    let e = sweep_on_a_full_disk();
    assert!(e.contains("No space left on device"), "{e}");
    assert!(!sw.exists(), "{:?}", listing(&sw));
    // A folder that existed before stays, empty.
    std::fs::create_dir(&sw).unwrap();
    sweep_on_a_full_disk();
    assert_eq!(listing(&sw), Vec::<String>::new());
}

/// Starts `c` with each temporary file held for a while, waits until one exists in `dir`,
/// sends `signal`, and returns the finished process's output.
fn signalled(mut c: Command, dir: &Path, signal: &str) -> Output {
    let child = c.env("CBMOT_FAULT_STALL_MS", "20000").stderr(Stdio::piped()).spawn().unwrap();
    let t0 = Instant::now();
    while !(dir.is_dir() && listing(dir).iter().any(|n| n.contains(".tmp-"))) {
        assert!(t0.elapsed() < Duration::from_secs(60), "no temporary file appeared in {}", dir.display());
        std::thread::sleep(Duration::from_millis(20));
    }
    let kill = Command::new("kill").args(["-s", signal, &child.id().to_string()]).status().unwrap();
    assert!(kill.success());
    let o = child.wait_with_output().unwrap();
    assert!(t0.elapsed() < Duration::from_secs(15), "the signal did not stop the writer");
    o
}

#[test]
fn sigint_and_sigterm_remove_the_temporary_file() {
    let dir = tempfile::tempdir().unwrap();
    let (f, d) = demo_inputs(dir.path());
    let out = dir.path().join("out");
    std::fs::create_dir(&out).unwrap();
    let tracks = out.join("tracks.json");
    std::fs::write(&tracks, "old").unwrap();
    for signal in ["INT", "TERM"] {
        let o = signalled(track(&f, &d, &tracks), &out, signal);
        assert_eq!(o.status.code(), Some(130), "{signal}: {}", stderr(&o));
        assert!(stderr(&o).contains("interrupted"), "{}", stderr(&o));
        assert_eq!(std::fs::read_to_string(&tracks).unwrap(), "old");
        assert_eq!(listing(&out), ["tracks.json"], "after SIG{signal}");
    }
    // A replay: its recording's temporary file goes too.
    let rrd = out.join("r.rrd");
    let mut c = cbmot();
    c.args(["replay", "--out"]).arg(&rrd);
    let o = signalled(c, &out, "TERM");
    assert_eq!(o.status.code(), Some(130), "{}", stderr(&o));
    assert_eq!(listing(&out), ["tracks.json"]);
    // Issue 28, class 10: the folders made for the outputs go too (they stayed).
    let made = out.join("new/deeper");
    let mut c = cbmot();
    c.args(["eval", "--results"]).arg(tracks_of_demo(dir.path())).arg("--eval-out").arg(&made);
    let o = signalled(c, &made, "INT");
    assert_eq!(o.status.code(), Some(130), "{}", stderr(&o));
    assert_eq!(listing(&out), ["tracks.json"]);
}

/// The demo's tracks, written once into `dir`.
fn tracks_of_demo(dir: &Path) -> PathBuf {
    let t = dir.join("demo-tracks.json");
    assert!(cbmot().args(["track", "--quiet", "--out"]).arg(&t).status().unwrap().success());
    t
}

/// Issue 28, class 10: a SIGKILL runs no clean-up, so the killed replay's temporary file
/// stays; the next run that writes into that folder removes it and says so.
#[test]
fn the_temporary_file_of_a_killed_replay_is_reclaimed_by_the_next_write_there() {
    let dir = tempfile::tempdir().unwrap();
    let (f, d) = demo_inputs(dir.path());
    let out = dir.path().join("out");
    std::fs::create_dir(&out).unwrap();
    let mut c = cbmot();
    c.args(["replay", "--out"]).arg(out.join("r.rrd"));
    let o = signalled(c, &out, "KILL");
    assert_eq!(o.status.code(), None, "killed by the signal");
    let left: Vec<String> = listing(&out).into_iter().filter(|n| n.contains(".tmp-")).collect();
    assert_eq!(left.len(), 1, "{:?}", listing(&out));
    let tracks = out.join("tracks.json");
    let o = track(&f, &d, &tracks).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("removed 1 temporary file(s) that a killed cbmot left in"), "{}", stderr(&o));
    assert_eq!(listing(&out), ["tracks.json"]);
}

#[test]
fn two_writers_of_one_path_do_not_corrupt_each_other() {
    let dir = tempfile::tempdir().unwrap();
    let (f, d) = demo_inputs(dir.path());
    let out = dir.path().join("out");
    std::fs::create_dir(&out).unwrap();
    let tracks = out.join("tracks.json");
    let spawn = || track(&f, &d, &tracks).env("CBMOT_FAULT_STALL_MS", "1500").stderr(Stdio::piped()).spawn().unwrap();
    let (a, b) = (spawn(), spawn());
    let (a, b) = (a.wait_with_output().unwrap(), b.wait_with_output().unwrap());
    assert!(a.status.success() && b.status.success(), "{} / {}", stderr(&a), stderr(&b));
    let single = dir.path().join("single.json");
    assert!(track(&f, &d, &single).status().unwrap().success());
    assert_eq!(std::fs::read(&tracks).unwrap(), std::fs::read(&single).unwrap());
    assert_eq!(listing(&out), ["tracks.json"]);
    // Two replays of one recording: each writes its own temporary file, the survivor is whole.
    let rrd = out.join("r.rrd");
    let spawn = || {
        let mut c = cbmot();
        c.args(["replay", "--out"]).arg(&rrd).env("CBMOT_FAULT_STALL_MS", "1500").stderr(Stdio::piped());
        c.spawn().unwrap()
    };
    let (a, b) = (spawn(), spawn());
    let (a, b) = (a.wait_with_output().unwrap(), b.wait_with_output().unwrap());
    assert!(a.status.success() && b.status.success(), "{} / {}", stderr(&a), stderr(&b));
    assert_eq!(listing(&out), ["r.rrd", "tracks.json"]);
    let single = dir.path().join("single.rrd");
    let o = cbmot().args(["replay", "--out"]).arg(&single).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    // About the length of a recording written alone (not two streams in one file; the bytes
    // differ by the random recording id and its compression).
    let (n, one) = (std::fs::metadata(&rrd).unwrap().len() as f64, std::fs::metadata(&single).unwrap().len() as f64);
    assert!((n / one - 1.0).abs() < 0.05, "{n} bytes against {one} for a single recording");
}

#[test]
fn flags_out_of_range_are_refused_with_their_name() {
    let e = fails(&cbmot().args(["track", "--score-decay", "-1", "--out", "/dev/null"]).output().unwrap());
    assert!(!e.contains("unexpected argument") && e.contains("score"), "{e}");
    let e = fails(&cbmot().args(["eval", "--events-threshold", "NaN"]).output().unwrap());
    assert!(e.contains("--events-threshold") && e.contains("finite"), "{e}");
    for (flag, v) in [("--jobs", "0"), ("--line-steps", "0"), ("--line-steps", "100000000")] {
        let e = fails(&cbmot().args(["sweep", flag, v]).output().unwrap());
        assert!(e.contains(flag), "{flag} {v}: {e}");
    }
}

#[test]
fn endless_or_binary_inputs_are_refused_fast() {
    let dir = tempfile::tempdir().unwrap();
    let (f, _) = demo_inputs(dir.path());
    let t0 = Instant::now();
    let e = fails(&track(&f, Path::new("/dev/zero"), &dir.path().join("t.json")).output().unwrap());
    assert!(e.contains("/dev/zero: not a JSON file"), "{e}");
    // A pipe past the bound.
    let mut child = track(&f, Path::new("/dev/stdin"), &dir.path().join("t.json"))
        .env("CBMOT_MAX_INPUT_BYTES", "100000")
        .stdin(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    let feeder = std::thread::spawn(move || {
        use std::io::Write;
        let _ = stdin.write_all(b"{\"results\": {");
        let _ = stdin.write_all(&vec![b' '; 1 << 20]);
    });
    let o = child.wait_with_output().unwrap();
    feeder.join().unwrap();
    let e = fails(&o);
    assert!(e.contains("holds more than the input limit of 100000 bytes"), "{e}");
    assert!(t0.elapsed() < Duration::from_secs(20));
    assert_eq!(listing(dir.path()), ["detections.json", "frames.json"]);
}

/// Stdout and stderr are error paths (issue 28, class 8): a full stdout is a one-line error
/// and exit 1, a full stderr loses the notes but not the run, and a reader that closes the pipe
/// (`| head -1`) ends the command quietly with success. Never "failed printing to stdout".
#[test]
fn a_full_or_closed_stdout_or_stderr_is_no_panic() {
    let full = || std::fs::OpenOptions::new().write(true).open("/dev/full").unwrap();
    for args in [&["failures"][..], &["eval", "--json", "--results", "nope.json"], &["track", "--print-config"]] {
        let o = cbmot().args(args).stdout(full()).output().unwrap();
        let err = stderr(&o);
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        if args[0] != "eval" {
            assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
            assert_eq!(err.trim(), "error: writing to stdout: No space left on device (os error 28)", "{args:?}");
        }
    }
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("r.rrd");
    let o = cbmot().args(["replay", "--out", out.to_str().unwrap()]).stderr(full()).output().unwrap();
    assert!(o.status.success() && out.is_file(), "exit {:?}", o.status);
    let o = cbmot().args(["replay", "--scene", "nope"]).stderr(full()).output().unwrap();
    assert_eq!(o.status.code(), Some(1));
    // A reader that stops after one line: stdout is a pipe closed early.
    let mut child =
        cbmot().args(["failures", "--top", "200"]).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
    drop(child.stdout.take());
    let o = child.wait_with_output().unwrap();
    let err = stderr(&o);
    assert!(o.status.success() && !err.contains("panicked") && !err.contains("error"), "{:?}: {err}", o.status);
}

/// Issue 28, class 4: an output folder that cannot be one (a regular file, or a folder inside
/// one) is refused before the work, naming the flag: nothing else is written.
#[test]
fn an_output_folder_that_cannot_be_made_is_refused_before_the_work() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("afile");
    std::fs::write(&file, "x").unwrap();
    let tracks = dir.path().join("t.json");
    let inside = file.join("plots");
    for (flag, path, want) in [
        ("--eval-out", &file, "is a file, expected a folder".to_string()),
        ("--plots", &file, "is a file, expected a folder".to_string()),
        ("--plots", &inside, format!("{} is a file, so no folder can be made in it", file.display())),
    ] {
        let o = cbmot().args(["track", "--eval", "--out"]).arg(&tracks).arg(flag).arg(path).output().unwrap();
        let e = fails(&o);
        assert!(e.contains(&format!("{flag} {}: {want}", path.display())), "{e}");
        assert!(!tracks.exists(), "{e}");
        let o = cbmot().args(["eval", "--results", "data/demo/missing.json"]).arg(flag).arg(path).output().unwrap();
        assert!(fails(&o).contains(&want), "{}", stderr(&o));
    }
    let o = cbmot().args(["track", "--kitti", "/nonexistent", "--kitti-out"]).arg(&file).output().unwrap();
    assert!(fails(&o).contains(&format!("--kitti-out {}: is a file, expected a folder", file.display())));
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "x");
}

/// A KITTI root of one sequence (0005: three frames, one car) in `dir`.
fn tiny_kitti(dir: &Path) -> PathBuf {
    let root = dir.join("kitti");
    let row = "0,2,700,170,850,280,11.7,1.56,1.61,3.83,3.02,1.68,13.19,-1.57,-1.80\n";
    for class in ["Car", "Pedestrian", "Cyclist"] {
        let d = root.join("detections").join(format!("pointrcnn_{class}"));
        std::fs::create_dir_all(&d).unwrap();
        std::fs::write(d.join("0005.txt"), if class == "Car" { row } else { "" }).unwrap();
    }
    std::fs::create_dir_all(root.join("label_02")).unwrap();
    let label = "2 1 Car 0 0 -1.57 700 170 850 280 1.56 1.61 3.83 3.02 1.68 13.19 -1.57\n";
    std::fs::write(root.join("label_02/0005.txt"), label).unwrap();
    root
}

/// Issue 28, class 1: `track --kitti`'s result files are outputs like any other. One that is a
/// KITTI input (`--kitti-out` on the labels, not read without `--eval`) or another output
/// (`--trace o/0005.txt`, which the results replaced) is refused before the tracking, and
/// nothing is written.
#[test]
fn kitti_result_files_are_checked_before_the_tracking() {
    let d = tempfile::tempdir().unwrap();
    let root = tiny_kitti(d.path());
    let labels = root.join("label_02");
    let before = std::fs::read(labels.join("0005.txt")).unwrap();
    let ko = d.path().join("ko");
    let trace = ko.join("0005.txt");
    let cases: [(Vec<&std::ffi::OsStr>, String); 3] = [
        (vec!["--kitti-out".as_ref(), labels.as_os_str()], "0005.txt: is an input of this command".into()),
        (
            vec!["--kitti-out".as_ref(), ko.as_os_str(), "--trace".as_ref(), trace.as_os_str()],
            format!("--trace {}: the same file as --kitti-out", trace.display()),
        ),
        (
            vec!["--kitti-out".as_ref(), ko.as_os_str(), "--eval".as_ref(), "--hota-input".as_ref(), trace.as_os_str()],
            format!("--hota-input {}: the same file as --kitti-out", trace.display()),
        ),
    ];
    for (args, want) in cases {
        let o =
            cbmot().args(["track", "--kitti"]).arg(&root).args(["--kitti-split", "0005"]).args(&args).output().unwrap();
        let e = fails(&o);
        assert!(e.contains(&want) && !e.contains("frames of"), "{e}");
        assert_eq!(std::fs::read(labels.join("0005.txt")).unwrap(), before);
        assert_eq!(listing(d.path()), ["kitti"], "{e}");
        assert_eq!(listing(&labels), ["0005.txt"]);
    }
    // The same flags apart: all land.
    let o = cbmot()
        .args(["track", "--kitti"])
        .arg(&root)
        .args(["--kitti-split", "0005", "--kitti-out"])
        .arg(&ko)
        .arg("--trace")
        .arg(d.path().join("trace.jsonl"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(listing(&ko), ["0005.txt"]);
}

/// Issue 28, class 4: a command's outputs land together or not at all. `track --eval` with a
/// trace that fails (a full disk after 1.5 MB; the demo's tracks, 0.9 MB, are complete): the
/// old tracks stay, no evaluation file lands, and the folder made for the tracks goes again.
/// Before, the tracks landed and the trace then failed.
#[test]
fn track_outputs_land_together_or_not_at_all() {
    let d = tempfile::tempdir().unwrap();
    let old = d.path().join("t.json");
    std::fs::write(&old, "old").unwrap();
    let track = |tracks: &Path, full: Option<&str>| {
        let mut c = cbmot();
        if let Some(n) = full {
            c.env("CBMOT_FAULT_FULL_AFTER", n);
        }
        c.args(["track", "--quiet", "--eval", "--out"]).arg(tracks).arg("--trace").arg(d.path().join("trace.jsonl"));
        c.arg("--eval-out").arg(d.path().join("eo")).output().unwrap()
    };
    for tracks in [old.clone(), d.path().join("new/t.json")] {
        let e = fails(&track(&tracks, Some("1500000")));
        assert!(e.contains("trace.jsonl: No space left on device") && !e.contains("wrote"), "{e}");
        assert_eq!(std::fs::read_to_string(&old).unwrap(), "old");
        assert_eq!(listing(d.path()), ["t.json"], "{e}");
    }
    // With room for every file, all land and each is said once.
    let o = track(&d.path().join("new/t.json"), None);
    let e = stderr(&o);
    assert!(o.status.success() && e.contains("wrote the tracks →") && e.contains("metrics_summary.json"), "{e}");
    assert_eq!(listing(d.path()), ["eo", "new", "t.json", "trace.jsonl"]);
}

/// Issue 28, class 4: `synth`'s dataroot lands whole or not at all. With the disk full after
/// 200 kB (the sample_annotation table is larger), nothing of it is left: before, the tables
/// written so far stayed, with the folders. With room, every file lands.
#[test]
fn a_synth_dataroot_lands_whole_or_not_at_all() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("new/root");
    let synth = |full: Option<&str>| {
        let mut c = cbmot();
        if let Some(n) = full {
            c.env("CBMOT_FAULT_FULL_AFTER", n);
        }
        c.args(["synth", "--scenes", "2", "--sensor-scenes", "1", "--out"]).arg(&out).output().unwrap()
    };
    let e = fails(&synth(Some("200000")));
    assert!(e.contains("No space left on device"), "{e}");
    assert!(listing(d.path()).is_empty(), "{:?}", listing(d.path()));
    let o = synth(None);
    assert!(o.status.success(), "{}", stderr(&o));
    for f in ["frames.json", "detections.json", "v1.0-synth/sample_annotation.json", "samples/LIDAR_TOP"] {
        assert!(out.join(f).exists(), "{f}");
    }
}

/// Issue 28, class 1: outputs are compared by where they lead, files not yet written too
/// (`--trace sub/../x.json`, a link to the tracks' path), and a file inside another output
/// file is refused (`--plots o/metrics_summary.json`). Before, each pair wrote one over the
/// other, or failed after the first had landed.
#[test]
fn outputs_that_lead_to_one_file_or_into_another_are_refused() {
    let d = tempfile::tempdir().unwrap();
    let p = |s: &str| d.path().join(s);
    std::fs::create_dir(p("sub")).unwrap();
    std::os::unix::fs::symlink("y.json", p("L")).unwrap();
    std::os::unix::fs::symlink("o", p("Lo")).unwrap();
    for (out, trace) in [("x.json", "sub/../x.json"), ("y.json", "L")] {
        let o = cbmot().args(["track", "--quiet", "--out"]).arg(p(out)).arg("--trace").arg(p(trace)).output().unwrap();
        let e = fails(&o);
        assert!(e.contains(&format!("--trace {}: the same file as --out", p(trace).display())), "{e}");
    }
    assert_eq!(listing(d.path()), ["L", "Lo", "sub"]);
    assert!(cbmot().args(["track", "--quiet", "--out"]).arg(p("t.json")).status().unwrap().success());
    let eval =
        |args: &[&std::ffi::OsStr]| cbmot().args(["eval", "--results"]).arg(p("t.json")).args(args).output().unwrap();
    let (o, ms, lo) = (p("o"), p("o/metrics_summary.json"), p("Lo"));
    let e = fails(&eval(&["--eval-out".as_ref(), o.as_os_str(), "--plots".as_ref(), ms.as_os_str()]));
    assert!(e.contains("would be inside") && e.contains("a file of this command"), "{e}");
    let e = fails(&eval(&["--eval-out".as_ref(), lo.as_os_str(), "--events".as_ref(), ms.as_os_str()]));
    assert!(e.contains("the same file as --eval-out"), "{e}");
    assert_eq!(listing(d.path()), ["L", "Lo", "sub", "t.json"]);
}

/// Issue 28, class 1: `sweep` and `fuse --ablation` check their outputs against the inputs
/// once these are read, before the grid or the table runs (before, after it).
#[test]
fn sweep_and_the_ablation_refuse_an_input_as_output_before_the_work() {
    let d = tempfile::tempdir().unwrap();
    let (_, dets) = demo_inputs(d.path());
    let sw = d.path().join("sw");
    std::fs::create_dir(&sw).unwrap();
    let inside = sw.join("sweep.json");
    std::fs::copy(&dets, &inside).unwrap();
    let before = std::fs::read(&inside).unwrap();
    let o = cbmot()
        .args(["sweep", "--quiet", "--dataroot", "data/demo", "--score-decay", "0.1,0.2", "--detections"])
        .arg(&inside)
        .arg("--out")
        .arg(&sw)
        .output()
        .unwrap();
    let e = fails(&o);
    assert!(e.contains("is an input of this command") && !e.contains("grid:"), "{e}");
    let o = cbmot()
        .args(["fuse", "--ablation", "--dataroot", "data/demo", "--detections"])
        .arg(&dets)
        .arg("--ablation-out")
        .arg(&dets)
        .output()
        .unwrap();
    let e = fails(&o);
    assert!(e.contains("--ablation-out") && e.contains("is an input of this command") && o.stdout.is_empty(), "{e}");
    assert_eq!(std::fs::read(&inside).unwrap(), before);
    assert_eq!(std::fs::read(&dets).unwrap(), before);
}
