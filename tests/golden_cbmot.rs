//! Golden comparison against the reference implementation's outputs (tests/golden/cbmot,
//! copied from shared/golden/cbmot; rules in its README).

use std::path::{Path, PathBuf};

use cbmot::data::frames::MissingFrames;
use cbmot::data::input::{FrameSource, InputSpec};
use cbmot::data::output::write_tracking_to;
use cbmot::data::results::{DetectionOptions, Meta};
use cbmot::fusion::FusionConfig;
use cbmot::tracker::config::{Motion, Preset, TrackerConfig, UpdateFn};
use serde_json::Value;

fn golden() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden/cbmot")
}

/// The frames of a golden input set (dets.json in the order of frames_meta.json).
fn load_frames(dir: &Path) -> Vec<cbmot::detections::Frame> {
    let spec = InputSpec {
        detections: dir.join("dets.json"),
        frames: FrameSource::File(dir.join("frames_meta.json")),
        options: DetectionOptions::default(),
        missing: MissingFrames::Error,
    };
    spec.load().unwrap().frames
}

struct Case {
    input: &'static str,
    sigma: f64,
    update: UpdateFn,
    max_age: u32,
    min_hits: u32,
    det_th: f64,
    active_th: f64,
    dlt_th: f64,
    motion: Motion,
}

fn run_case(name: &str, c: Case) {
    let dir = golden().join(format!("data_{}", c.input));
    let frames = load_frames(&dir);
    let mut cfg = TrackerConfig::preset(Preset::CountBased);
    cfg.score_decay = c.sigma;
    cfg.update = c.update;
    cfg.max_age = Some(c.max_age);
    cfg.min_hits = c.min_hits;
    cfg.det_th = c.det_th;
    cfg.active_th = c.active_th;
    cfg.dlt_th = c.dlt_th;
    cfg.motion = c.motion;
    let outputs = cbmot::tracker::run(&cfg, &frames, None);
    // Go through the real writer and parse back: the comparison is on what a user gets.
    let mut buf = Vec::new();
    write_tracking_to(&mut buf, &frames, &outputs, Meta::lidar(false), false).unwrap();
    let ours: Value = serde_json::from_slice(&buf).unwrap();
    let expected: Value =
        serde_json::from_slice(&std::fs::read(golden().join(format!("expected/{name}.json"))).unwrap()).unwrap();
    compare(&ours, &expected, c.motion != Motion::Point);
}

/// A fusion case (reference profile): the confidence-based preset, fusion with the README's
/// σ₁ = 0.2, σ₂ = 0.4, θ_f = 0 and velocity gate 0.4 / 1.9 / 0.8.
fn run_fusion_case(name: &str, input: &str, star: bool) {
    let dir = golden().join(format!("data_{input}"));
    let frames = load_frames(&dir);
    let cams = cbmot::data::camera::read_camera(&dir.join("cam_tracks.json"), &frames).unwrap();
    assert!(cams.warnings.is_empty(), "{:?}", cams.warnings);
    let cfg = TrackerConfig::preset(Preset::Cbmot);
    let fcfg = FusionConfig { star, reference_compat: true, ..FusionConfig::default() };
    let outputs = cbmot::fusion::run(&cfg, Some((&fcfg, &cams.frames)), &frames);
    let mut buf = Vec::new();
    write_tracking_to(&mut buf, &frames, &outputs, Meta::lidar(true), true).unwrap();
    let ours: Value = serde_json::from_slice(&buf).unwrap();
    let expected: Value =
        serde_json::from_slice(&std::fs::read(golden().join(format!("expected/{name}.json"))).unwrap()).unwrap();
    compare(&ours, &expected, false);
}

#[test]
fn fusion_mult_star() {
    run_fusion_case("fusion_mult_star", "small", true);
}

#[test]
fn fusion_mult_nostar() {
    run_fusion_case("fusion_mult_nostar", "small", false);
}

#[test]
fn edge_fusion_mult_star() {
    run_fusion_case("edge_fusion_mult_star", "edge", true);
}

#[test]
fn edge_fusion_mult_nostar() {
    run_fusion_case("edge_fusion_mult_nostar", "edge", false);
}

fn sort_key(b: &Value) -> (String, f64, f64) {
    let t = b["translation"].as_array().unwrap();
    (b["tracking_id"].as_str().unwrap().to_string(), t[0].as_f64().unwrap(), t[1].as_f64().unwrap())
}

fn nums(v: &Value) -> Vec<f64> {
    v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect()
}

fn compare(ours: &Value, exp: &Value, kf: bool) {
    assert_eq!(ours["meta"], exp["meta"], "meta");
    let (o, e) = (ours["results"].as_object().unwrap(), exp["results"].as_object().unwrap());
    assert_eq!(o.len(), e.len(), "number of sample tokens");
    let mut total = 0;
    for (tok, eb) in e {
        let ob = o.get(tok).unwrap_or_else(|| panic!("missing token {tok}"));
        let mut eb: Vec<&Value> = eb.as_array().unwrap().iter().collect();
        let mut ob: Vec<&Value> = ob.as_array().unwrap().iter().collect();
        assert_eq!(ob.len(), eb.len(), "box count at {tok}");
        let by = |a: &&Value, b: &&Value| {
            let (ka, kb) = (sort_key(a), sort_key(b));
            ka.0.cmp(&kb.0).then(ka.1.total_cmp(&kb.1)).then(ka.2.total_cmp(&kb.2))
        };
        eb.sort_by(by);
        ob.sort_by(by);
        for (x, y) in ob.iter().zip(&eb) {
            let ctx = format!("token {tok}, id {}", y["tracking_id"]);
            for k in ["sample_token", "tracking_id", "tracking_name"] {
                assert_eq!(x[k], y[k], "{k} at {ctx}");
            }
            assert_eq!(x["tracking_score"].as_f64(), y["tracking_score"].as_f64(), "tracking_score at {ctx}");
            for k in ["size", "rotation"] {
                assert_eq!(nums(&x[k]), nums(&y[k]), "{k} at {ctx}");
            }
            for k in ["translation", "velocity"] {
                let (a, b) = (nums(&x[k]), nums(&y[k]));
                if kf {
                    assert_eq!(a.len(), b.len());
                    for (p, q) in a.iter().zip(&b) {
                        assert!((p - q).abs() <= 1e-9, "{k} at {ctx}: {a:?} vs {b:?}");
                    }
                } else {
                    assert_eq!(a, b, "{k} at {ctx}");
                }
            }
            total += 1;
        }
    }
    assert!(total > 0);
}

const POINT: Motion = Motion::Point;
const KF: Motion = Motion::KfCa;
use UpdateFn::*;

macro_rules! case {
    ($name:ident, $input:literal, $sigma:expr, $upd:expr, $a:expr, $h:expr, $det:expr, $act:expr, $dlt:expr, $motion:expr) => {
        #[test]
        fn $name() {
            run_case(
                stringify!($name),
                Case {
                    input: $input,
                    sigma: $sigma,
                    update: $upd,
                    max_age: $a,
                    min_hits: $h,
                    det_th: $det,
                    active_th: $act,
                    dlt_th: $dlt,
                    motion: $motion,
                },
            );
        }
    };
}

// name, input, σ, update, A, H, det-th, active-th, dlt-th, motion (the golden README's table;
// "none†" with σ = 0 is overwrite).
case!(count_maxage3, "small", 0.0, Overwrite, 3, 1, 0.0, 1.0, 0.0, POINT);
case!(count_default, "small", 0.0, Overwrite, 40, 1, 0.0, 1.0, 0.0, POINT);
case!(conf_mult, "small", 0.2, Multiplication, 40, 1, 0.0, 1.0, 0.0, POINT);
case!(conf_add, "small", 0.2, Addition, 40, 1, 0.0, 1.0, 0.0, POINT);
case!(conf_max, "small", 0.2, Max, 40, 1, 0.0, 1.0, 0.0, POINT);
case!(conf_paradd, "small", 0.2, ParallelAddition, 40, 1, 0.0, 1.0, 0.0, POINT);
case!(conf_same, "small", 0.2, Overwrite, 40, 1, 0.0, 1.0, 0.0, POINT);
case!(conf_mult_active05_del01, "small", 0.2, Multiplication, 40, 1, 0.0, 0.5, 0.1, POINT);
case!(conf_mult_minhits2_detth03, "small", 0.2, Multiplication, 40, 2, 0.3, 1.0, 0.0, POINT);
case!(conf_mult_maxage3_decay01, "small", 0.1, Multiplication, 3, 1, 0.0, 1.0, 0.0, POINT);
case!(kf_count_maxage3, "small", 0.0, Overwrite, 3, 1, 0.0, 1.0, 0.0, KF);
case!(kf_conf_mult, "small", 0.2, Multiplication, 40, 1, 0.0, 1.0, 0.0, KF);
case!(edge_count_maxage3, "edge", 0.0, Overwrite, 3, 1, 0.0, 1.0, 0.0, POINT);
case!(edge_count_default, "edge", 0.0, Overwrite, 40, 1, 0.0, 1.0, 0.0, POINT);
case!(edge_conf_mult, "edge", 0.2, Multiplication, 40, 1, 0.0, 1.0, 0.0, POINT);
case!(edge_conf_add, "edge", 0.2, Addition, 40, 1, 0.0, 1.0, 0.0, POINT);
case!(edge_conf_max, "edge", 0.2, Max, 40, 1, 0.0, 1.0, 0.0, POINT);
case!(edge_conf_paradd, "edge", 0.2, ParallelAddition, 40, 1, 0.0, 1.0, 0.0, POINT);
case!(edge_conf_same_del01, "edge", 0.2, Overwrite, 40, 1, 0.0, 1.0, 0.1, POINT);
case!(edge_conf_mult_minhits2_detth03_active05, "edge", 0.2, Multiplication, 40, 2, 0.3, 0.5, 0.0, POINT);
case!(edge_conf_mult_del03, "edge", 0.2, Multiplication, 40, 1, 0.0, 1.0, 0.3, POINT);
case!(edge_conf_mult_decay01_del02, "edge", 0.1, Multiplication, 40, 1, 0.0, 1.0, 0.2, POINT);
case!(edge_kf_conf_mult, "edge", 0.2, Multiplication, 40, 1, 0.0, 1.0, 0.0, KF);

/// The paper profile on the golden fusion inputs: the same boxes and scores as the reference,
/// IDs unique within every frame.
#[test]
fn fusion_paper_profile_has_unique_ids_and_the_reference_boxes() {
    for (input, star) in [("small", true), ("small", false), ("edge", true)] {
        let dir = golden().join(format!("data_{input}"));
        let frames = load_frames(&dir);
        let cams = cbmot::data::camera::read_camera(&dir.join("cam_tracks.json"), &frames).unwrap();
        let cfg = TrackerConfig::preset(Preset::Cbmot);
        let run = |reference_compat| {
            let f = FusionConfig { star, reference_compat, ..FusionConfig::default() };
            cbmot::fusion::run(&cfg, Some((&f, &cams.frames)), &frames)
        };
        let (paper, reference) = (run(false), run(true));
        let mut dup_ref = 0;
        for (p, r) in paper.iter().zip(&reference) {
            let key = |b: &cbmot::tracker::OutputBox| (b.geom.translation.map(f64::to_bits), b.score.to_bits());
            let (mut kp, mut kr): (Vec<_>, Vec<_>) = (p.iter().map(key).collect(), r.iter().map(key).collect());
            kp.sort();
            kr.sort();
            assert_eq!(kp, kr, "{input}: the profiles differ only in IDs");
            let mut ids: Vec<u32> = p.iter().map(|b| b.id).collect();
            ids.sort_unstable();
            let n = ids.len();
            ids.dedup();
            assert_eq!(ids.len(), n, "{input}: duplicate ID in a frame (paper profile)");
            let mut rid: Vec<u32> = r.iter().map(|b| b.id).collect();
            rid.sort_unstable();
            let m = rid.len();
            rid.dedup();
            dup_ref += m - rid.len();
        }
        // The reference does write duplicates on these inputs (README: D3), so the check bites.
        assert!(dup_ref > 0, "{input}: no duplicate in the reference profile");
    }
}
