//! `cbmot sweep` against separate `cbmot track` + `cbmot eval` runs of the same settings.

mod common;

use std::process::Command;

fn cbmot() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_cbmot"));
    c.current_dir(common::root());
    c
}

fn run(c: &mut Command) -> std::process::Output {
    let o = c.output().unwrap();
    assert!(o.status.success(), "{:?}: {}", c, String::from_utf8_lossy(&o.stderr));
    o
}

#[test]
fn a_sweep_point_has_exactly_the_metrics_of_track_then_eval() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sw");
    run(cbmot()
        .args(["sweep", "-q", "--update", "multiplication,max", "--score-decay", "0.05,0.3", "--max-age", "2,40"])
        .args(["--preset", "count-based", "--out"])
        .arg(&out));
    let doc: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("sweep.json")).unwrap()).unwrap();
    let points = doc["points"].as_array().unwrap();
    assert_eq!(points.len(), 8);
    let csv = std::fs::read_to_string(out.join("sweep.csv")).unwrap();
    assert_eq!(csv.lines().count(), 9, "{csv}");
    assert!(out.join("amota.png").is_file() && out.join("mota.png").is_file());
    // Three of the points, each tracked to a file and evaluated from it.
    for p in [&points[0], &points[3], &points[6]] {
        let c = &p["config"];
        let tracks = dir.path().join("t.json");
        run(cbmot()
            .args(["track", "-q", "--preset", "count-based"])
            .args(["--update", c["update"].as_str().unwrap()])
            .args(["--score-decay", &c["score_decay"].to_string()])
            .args(["--max-age", &c["max_age"].to_string()])
            .arg("--out")
            .arg(&tracks));
        let o = run(cbmot().args(["eval", "--json", "--results"]).arg(&tracks));
        let e: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        for m in ["amota", "amotp", "mota", "motp", "recall", "fp", "fn", "ids", "frag", "tp", "mt", "ml"] {
            let (a, b) = (&p["metrics"][m], &e["overall"][m]);
            assert!(a.is_number(), "{m}: {a}");
            assert_eq!(a.as_f64(), b.as_f64(), "{m} at {c}: sweep {a} vs eval {b}");
        }
        for (class, v) in p["class_amota"].as_object().unwrap() {
            assert_eq!(v.as_f64(), e["classes"][class]["amota"].as_f64(), "{class} AMOTA at {c}");
        }
    }
}

#[test]
fn the_best_point_and_its_command_are_reported() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sw");
    let o = run(cbmot()
        .args(["sweep", "-q", "--update", "multiplication", "--score-decay", "0.1,0.3", "--max-age", "3"])
        .args(["--line-search", "score-decay", "--line-steps", "4", "--out"])
        .arg(&out));
    let doc: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("sweep.json")).unwrap()).unwrap();
    let points = doc["points"].as_array().unwrap();
    // Grid 0.1, 0.3; the line search spans 0.1..0.3 in 4 steps around the better one.
    let stages: Vec<&str> = points.iter().map(|p| p["stage"].as_str().unwrap()).collect();
    assert_eq!(stages.iter().filter(|s| **s == "grid").count(), 2);
    assert!(stages.iter().filter(|s| **s == "line-search").count() >= 2, "{stages:?}");
    let best = doc["best"]["index"].as_u64().unwrap() as usize;
    let amota = |p: &serde_json::Value| p["metrics"]["amota"].as_f64().unwrap_or(f64::NEG_INFINITY);
    assert!(points.iter().all(|p| amota(p) <= amota(&points[best])));
    let cmd = doc["best"]["command"].as_str().unwrap();
    assert!(cmd.starts_with("cbmot track ") && cmd.contains("--update multiplication"), "{cmd}");
    let summary = String::from_utf8_lossy(&o.stdout);
    assert!(summary.contains(cmd), "{summary}");
    // No contour plot with a single max age.
    assert!(!out.join("amota.png").exists());
}

#[test]
fn bad_grid_values_name_the_flag() {
    let dir = tempfile::tempdir().unwrap();
    let o = cbmot().args(["sweep", "--score-decay", "0,x", "--out"]).arg(dir.path()).output().unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("--score-decay") && err.contains("\"x\""), "{err}");
    let o = cbmot().args(["sweep", "--score-decay", "2", "--out"]).arg(dir.path()).output().unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("[0, 1]"));
}

#[test]
fn a_reused_evaluation_is_that_of_the_identical_output() {
    // σ 0.5: every tracklet dies on its second miss, so max ages 3 and 15 write the same boxes.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sw");
    run(cbmot()
        // One worker: two identical points running at the same time would both be evaluated.
        .args(["sweep", "-q", "-j", "1", "--update", "multiplication", "--score-decay", "0.5", "--max-age", "3,15"])
        .arg("--out")
        .arg(&out));
    let doc: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("sweep.json")).unwrap()).unwrap();
    let p = doc["points"].as_array().unwrap();
    assert_eq!((p[0]["reused"].as_bool(), p[1]["reused"].as_bool()), (Some(false), Some(true)));
    let tracks = dir.path().join("t.json");
    run(cbmot().args(["track", "-q", "--score-decay", "0.5", "--max-age", "15", "--out"]).arg(&tracks));
    let o = run(cbmot().args(["eval", "--json", "--results"]).arg(&tracks));
    let e: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for m in ["amota", "mota", "fp", "fn", "ids"] {
        assert_eq!(p[1]["metrics"][m].as_f64(), e["overall"][m].as_f64(), "{m}");
        assert_eq!(p[0]["metrics"][m].as_f64(), e["overall"][m].as_f64(), "{m}");
    }
}

/// `sweep --kitti` prints the best point's `cbmot track` command, and that command, run as
/// printed, gives the point's objective: the defaults the input decides (kf-3d for detections
/// without velocities, logits read through a sigmoid) are the sweep's too, or named in it.
#[test]
fn a_kitti_sweeps_printed_command_reproduces_its_best_point() {
    let Some(data) = common::shared_data() else { return };
    let kitti = data.join("kitti");
    let dir = tempfile::tempdir().unwrap();
    let o = run(cbmot()
        .args(["sweep", "-q", "--kitti"])
        .arg(&kitti)
        .args(["--kitti-split", "0001", "--update", "multiplication,max", "--max-age", "40", "--score-decay", "0.2"])
        .arg("--out")
        .arg(dir.path().join("sweep")));
    let out = String::from_utf8_lossy(&o.stdout).to_string();
    let mut lines = out.lines();
    let best: f64 = lines.next().unwrap().split("samota ").nth(1).unwrap().split(' ').next().unwrap().parse().unwrap();
    let command = lines.next().unwrap();
    assert!(command.starts_with("cbmot track ") && command.contains("--score-transform sigmoid"), "{out}");
    let mut track = cbmot();
    track.args(command.split(' ').skip(1)).args(["-q", "--json", "--kitti-out"]).arg(dir.path().join("res"));
    let v: serde_json::Value = serde_json::from_slice(&run(&mut track).stdout).unwrap();
    let at = |r: &&serde_json::Value| r["iou_threshold"].as_f64() == Some(0.25);
    let s: Vec<f64> =
        v["results"].as_array().unwrap().iter().filter(at).map(|r| r["samota"].as_f64().unwrap()).collect();
    assert_eq!(s.len(), 3, "{v}");
    let mean = s.iter().sum::<f64>() / 3.0;
    assert!((mean - best).abs() < 5e-5, "printed best {best}, its command gives {mean} ({command})");
}

/// `sweep --kitti --objective hota:car`: every point's objective is its car HOTA column at IoU
/// 0.25, and the best point's printed command gives that HOTA.
#[test]
fn a_kitti_hota_objective_is_the_evaluations_hota() {
    let Some(data) = common::shared_data() else { return };
    let kitti = data.join("kitti");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sweep");
    let o = run(cbmot()
        .args(["sweep", "-q", "--kitti"])
        .arg(&kitti)
        .args(["--kitti-split", "0001", "--update", "multiplication", "--max-age", "10,40", "--objective", "hota:car"])
        .arg("--out")
        .arg(&out));
    let text = String::from_utf8_lossy(&o.stdout).to_string();
    let mut lines = text.lines();
    let best: f64 =
        lines.next().unwrap().split("hota:car ").nth(1).unwrap().split(' ').next().unwrap().parse().unwrap();
    let command = lines.next().unwrap();
    let mut track = cbmot();
    track.args(command.split(' ').skip(1)).args(["-q", "--json", "--kitti-out"]).arg(dir.path().join("res"));
    let v: serde_json::Value = serde_json::from_slice(&run(&mut track).stdout).unwrap();
    let car =
        v["results"].as_array().unwrap().iter().find(|r| r["class"] == "car" && r["iou_threshold"] == 0.25).unwrap();
    assert!(
        (car["hota"]["hota"].as_f64().unwrap() - best).abs() < 5e-5,
        "printed {best}, its command gives {}",
        car["hota"]
    );
    let csv = std::fs::read_to_string(out.join("sweep.csv")).unwrap();
    let head: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let col = |n: &str| head.iter().position(|h| *h == n).unwrap_or_else(|| panic!("no column {n}"));
    let (obj, hota) = (col("objective"), col("car_hota_0.25"));
    assert!(csv.lines().count() >= 3, "{csv}");
    for row in csv.lines().skip(1) {
        let c: Vec<&str> = row.split(',').collect();
        assert_eq!(c[obj], c[hota], "{row}");
    }
}

/// `--objective assa` (issue 27): every point carries HOTA's DetA, AssA and HOTA, the values
/// `cbmot eval` gives for the same settings, sweep.csv has their columns, and the best point
/// is the one with the highest AssA. Without a HOTA objective the columns stay empty.
#[test]
fn a_hota_objective_sweeps_the_eval_values_and_picks_the_best_assa() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sw");
    run(cbmot()
        .args(["sweep", "-q", "--update", "multiplication", "--score-decay", "0.05,0.3", "--max-age", "2,40"])
        .args(["--preset", "count-based", "--objective", "assa", "--out"])
        .arg(&out));
    let doc: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("sweep.json")).unwrap()).unwrap();
    let points = doc["points"].as_array().unwrap();
    let assa: Vec<f64> = points.iter().map(|p| p["metrics"]["assa"].as_f64().unwrap()).collect();
    let best = assa.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let best_i = doc["best"]["index"].as_u64().unwrap() as usize;
    assert_eq!(assa[best_i], best, "{assa:?}");
    assert!(assa.iter().any(|&a| a != best), "the grid's AssA differ: {assa:?}");
    let p = &points[1];
    let c = &p["config"];
    let tracks = dir.path().join("t.json");
    run(cbmot()
        .args(["track", "-q", "--preset", "count-based", "--update", "multiplication"])
        .args(["--score-decay", &c["score_decay"].to_string(), "--max-age", &c["max_age"].to_string(), "--out"])
        .arg(&tracks));
    let e: serde_json::Value =
        serde_json::from_slice(&run(cbmot().args(["eval", "--json", "--results"]).arg(&tracks)).stdout).unwrap();
    for m in ["deta", "assa", "hota"] {
        assert_eq!(p["metrics"][m].as_f64(), e["overall"][m].as_f64(), "{m} at {c}");
    }
    let csv = std::fs::read_to_string(out.join("sweep.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let k = header.iter().position(|h| *h == "assa").expect("an assa column");
    let first: Vec<&str> = csv.lines().nth(1).unwrap().split(',').collect();
    assert_eq!(first[k].parse::<f64>().unwrap(), assa[0]);
    // The default objective computes no HOTA: empty cells.
    let plain = dir.path().join("plain");
    run(cbmot()
        .args(["sweep", "-q", "--update", "multiplication", "--score-decay", "0.3", "--max-age", "2"])
        .args(["--preset", "count-based", "--out"])
        .arg(&plain));
    let csv = std::fs::read_to_string(plain.join("sweep.csv")).unwrap();
    let row: Vec<&str> = csv.lines().nth(1).unwrap().split(',').collect();
    assert_eq!(row[k], "", "{csv}");
}
