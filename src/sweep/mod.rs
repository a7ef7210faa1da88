//! Hyperparameter sweeps: the paper's ablation grids (§V: AMOTA/MOTA over score decay × max age
//! for every update function, then a line search over the score decay). Every point is a full
//! tracking run evaluated in memory with the devkit-identical evaluator; detections and ground
//! truth are read and the GT side of the evaluation prepared once for the whole sweep.

use std::collections::HashMap;

pub mod kitti;
pub mod report;
pub mod waymo;

use rayon::prelude::*;
use serde::Serialize;

use crate::data::nuscenes::GroundTruth;
use crate::detections::{Class, Frame};
use crate::eval::nuscenes::{evaluate_prepared, prepare_gt, EvalConfig, EvalResult, PreparedGt, Summary};
use crate::fusion::{CameraBox, FusionConfig};
use crate::tracker::config::{Choice, TrackerConfig, UpdateFn};
use crate::tracker::params::{param, Kind, Param, Value};
use crate::tracker::OutputBox;

/// The paper's score-decay values (its contour figures).
pub const PAPER_SCORE_DECAY: [f64; 9] = [0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.4, 0.5];
/// The paper's max-age values.
pub const PAPER_MAX_AGE: [u32; 6] = [1, 2, 3, 4, 5, 15];

/// How the grid's axes nest, outermost first: score decay varies fastest, then max age, then
/// the update function (the paper's contour panels).
const NESTING: [&str; 12] = [
    "matcher",
    "lifecycle",
    "output-rule",
    "metric",
    "motion",
    "min-hits",
    "det-th",
    "active-th",
    "dlt-th",
    "update",
    "max-age",
    "score-decay",
];

/// The values one hyperparameter takes in a sweep.
#[derive(Clone, Debug, PartialEq)]
pub struct Axis {
    pub param: &'static Param,
    pub values: Vec<Value>,
}

/// The values of every hyperparameter; an axis with one value is held fixed. One axis per
/// entry of the parameter table, in [`NESTING`] order.
#[derive(Clone, Debug, PartialEq)]
pub struct Grid {
    pub axes: Vec<Axis>,
}

/// The most points a grid may have (the paper's has 270; each point is a whole tracking run
/// and evaluation).
pub const MAX_POINTS: usize = 100_000;

impl Grid {
    /// The paper's grid (9 decays × 6 max ages × 5 update functions = 270 points); the other
    /// hyperparameters fixed at `base`.
    pub fn paper(base: &TrackerConfig) -> Grid {
        let mut g = Grid::fixed(base);
        g.set("update", (0..UpdateFn::ALL.len()).map(Value::Choice).collect());
        g.set("max-age", PAPER_MAX_AGE.iter().map(|&a| Value::Age(Some(a))).collect());
        g.set("score-decay", PAPER_SCORE_DECAY.iter().map(|&x| Value::Real(x)).collect());
        g
    }

    /// One point: `base` itself.
    pub fn fixed(base: &TrackerConfig) -> Grid {
        let axes = NESTING
            .iter()
            .map(|n| {
                let param = param(n).expect("NESTING names parameters");
                Axis { param, values: vec![(param.get)(base)] }
            })
            .collect();
        Grid { axes }
    }

    /// Replaces the values of the axis of parameter `name`.
    pub fn set(&mut self, name: &str, values: Vec<Value>) {
        self.axis_mut(name).values = values;
    }

    /// The values of parameter `name`.
    pub fn values(&self, name: &str) -> &[Value] {
        &self.axes.iter().find(|a| a.param.name == name).expect("every parameter has an axis").values
    }

    fn axis_mut(&mut self, name: &str) -> &mut Axis {
        self.axes.iter_mut().find(|a| a.param.name == name).expect("every parameter has an axis")
    }

    /// Refuses a value twice on one axis (issue 28, class 2: `--score-decay 0.1,1e-1` ran and
    /// reported the point twice) and a grid past [`MAX_POINTS`] (class 6: a million points
    /// aborted allocating 84 GB), before anything is allocated per point.
    fn check(&self) -> Result<(), String> {
        for a in &self.axes {
            if let Some((i, v)) = a.values.iter().enumerate().find(|(i, v)| a.values[..*i].contains(v)) {
                let shown = a.param.show(*v);
                return Err(format!("--{} {shown}: given twice (value {} of the axis)", a.param.name, i + 1));
            }
        }
        let n = self.len();
        if n > MAX_POINTS {
            let sizes: Vec<String> = self
                .axes
                .iter()
                .filter(|a| a.values.len() > 1)
                .map(|a| format!("{} {}", a.param.name, a.values.len()))
                .collect();
            return Err(format!(
                "the grid has {n} points ({}), more than the {MAX_POINTS} a sweep runs (each point tracks and evaluates the whole split): use fewer values, or --line-search",
                sizes.join(" × ")
            ));
        }
        Ok(())
    }

    /// The number of points (saturating: a grid past [`MAX_POINTS`] is refused anyway).
    pub fn len(&self) -> usize {
        self.axes.iter().fold(1usize, |n, a| n.saturating_mul(a.values.len()))
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Every point of the grid (the innermost axis varying fastest); invalid combinations are
    /// an error naming the point.
    pub fn configs(&self, base: &TrackerConfig) -> Result<Vec<TrackerConfig>, String> {
        self.check()?;
        let n = self.len();
        let mut out = Vec::with_capacity(n);
        for k in 0..n {
            let mut c = base.clone();
            let mut rest = k;
            for a in self.axes.iter().rev() {
                (a.param.set)(&mut c, a.values[rest % a.values.len()]);
                rest /= a.values.len();
            }
            c.validate().map_err(|e| format!("sweep point {k}: {e}"))?;
            out.push(c);
        }
        Ok(out)
    }
}

impl Serialize for Grid {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let mut m = s.serialize_map(Some(self.axes.len()))?;
        for a in &self.axes {
            let v: Vec<serde_json::Value> = a.values.iter().map(|&v| value_json(a.param, v)).collect();
            m.serialize_entry(&column(a.param), &v)?;
        }
        m.end()
    }
}

/// Every configuration evaluated by `eval`, in parallel, `tick` after each (the KITTI and
/// Waymo sweeps).
pub fn each_point<P: Send>(
    configs: &[TrackerConfig],
    tick: &(dyn Fn() + Sync),
    eval: impl Fn(&TrackerConfig) -> P + Sync,
) -> Vec<P> {
    configs
        .par_iter()
        .map(|c| {
            let p = eval(c);
            tick();
            p
        })
        .collect()
}

/// A parameter's column in CSV and JSON outputs (`score_decay`).
pub fn column(p: &Param) -> String {
    p.name.replace('-', "_")
}

/// A value in JSON outputs: numbers as numbers, `unlimited` as null, names as strings.
pub fn value_json(p: &Param, v: Value) -> serde_json::Value {
    match v {
        Value::Real(x) => serde_json::json!(x),
        Value::Count(n) => serde_json::json!(n),
        Value::Age(a) => serde_json::json!(a),
        Value::Choice(_) => serde_json::json!(p.show(v)),
    }
}

/// Which part of the study a point belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Stage {
    Grid,
    LineSearch,
}

/// One evaluated point.
#[derive(Clone, Debug, Serialize)]
pub struct Point {
    pub stage: Stage,
    pub config: TrackerConfig,
    /// Overall metrics (NaN where undefined).
    #[serde(skip)]
    pub overall: Summary,
    /// Per-class AMOTA in `Class::TRACKING` order.
    #[serde(skip)]
    pub class_amota: [f64; 7],
    /// HOTA's DetA, AssA and HOTA, means over the classes (NaN unless the sweep computes
    /// them: with `--objective hota`, `assa` or `deta`).
    #[serde(skip)]
    pub hota: [f64; 3],
    /// Wall time of this point's tracking and evaluation.
    pub seconds: f64,
    /// The output was bit-identical to an earlier point's, whose evaluation was reused.
    pub reused: bool,
}

/// The HOTA columns of a point, in [`Point::hota`]'s order.
pub const HOTA_COLUMNS: [&str; 3] = ["deta", "assa", "hota"];

impl Point {
    pub fn metric(&self, name: &str) -> f64 {
        match HOTA_COLUMNS.iter().position(|m| *m == name) {
            Some(k) => self.hota[k],
            None => self.overall.get(name).expect("a summary metric"),
        }
    }
}

/// The metric a sweep maximises.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Objective {
    Amota,
    Mota,
    Hota,
    Assa,
    Deta,
}

crate::choices!(Objective { Amota = "amota", Mota = "mota", Hota = "hota", Assa = "assa", Deta = "deta" });

impl Objective {
    /// Whether the objective is one of HOTA's, which each point's evaluation must then compute.
    pub fn needs_hota(self) -> bool {
        matches!(self, Objective::Hota | Objective::Assa | Objective::Deta)
    }
}

/// The inputs shared by every point of a sweep.
pub struct Study<'a> {
    pub frames: &'a [Frame],
    pub gt: &'a GroundTruth,
    prepared: PreparedGt,
    eval: EvalConfig,
    /// Late fusion applied at every point, with the camera tracklets per frame.
    fusion: Option<(FusionConfig, &'a [Vec<CameraBox>])>,
}

impl<'a> Study<'a> {
    pub fn new(frames: &'a [Frame], gt: &'a GroundTruth, eval: EvalConfig) -> Study<'a> {
        // Points run in parallel with each other; inside one point everything is sequential.
        // A sweep's objectives are the devkit's metrics: HOTA is not computed per point.
        let eval = EvalConfig { parallel: false, hota: false, ..eval };
        Study { frames, gt, prepared: prepare_gt(gt, &eval), eval, fusion: None }
    }

    /// Every point's evaluation also computes HOTA (for a HOTA objective).
    pub fn with_hota(mut self, on: bool) -> Self {
        self.eval.hota = on;
        self
    }

    /// Every point fuses the LIDAR tracklets with `cams` by `cfg`.
    pub fn with_fusion(mut self, cfg: FusionConfig, cams: &'a [Vec<CameraBox>]) -> Self {
        self.fusion = Some((cfg, cams));
        self
    }

    /// Evaluates written boxes (one list per frame), as `cbmot eval` would from their file.
    pub fn score(&self, outputs: &[Vec<OutputBox>]) -> Result<EvalResult, crate::data::Error> {
        let preds = crate::eval::input::from_tracker(self.gt, self.frames, outputs)?;
        let meta = serde_json::json!({"use_camera": self.fusion.is_some(), "use_lidar": true});
        Ok(evaluate_prepared(self.gt, &self.prepared, &preds, meta, &self.eval))
    }

    /// Tracks (and fuses) and evaluates one configuration: the numbers `cbmot track` +
    /// `cbmot eval` give.
    pub fn evaluate(&self, cfg: &TrackerConfig) -> Result<EvalResult, crate::data::Error> {
        self.score(&self.track(cfg))
    }

    fn track(&self, cfg: &TrackerConfig) -> Vec<Vec<OutputBox>> {
        crate::fusion::run(cfg, self.fusion.as_ref().map(|(f, c)| (f, *c)), self.frames)
    }

    /// Evaluates every configuration in parallel; `done` is called after each point.
    ///
    /// Different settings often write identical boxes (e.g. with σ = 0.5 every tracklet dies on
    /// its second miss, so max ages 2 to 15 agree): the evaluation of a bit-identical output is
    /// reused, and `Point::reused` says so.
    pub fn run(
        &self,
        configs: &[TrackerConfig],
        stage: Stage,
        done: &(dyn Fn() + Sync),
    ) -> Result<Vec<Point>, crate::data::Error> {
        let seen: std::sync::Mutex<HashMap<[u8; 32], Metrics>> = Default::default();
        configs
            .par_iter()
            .map(|c| {
                let t0 = std::time::Instant::now();
                let outputs = self.track(c);
                let t_track = t0.elapsed().as_secs_f64();
                let key = output_hash(&outputs);
                if std::env::var_os("CBMOT_TIMING").is_some() {
                    eprintln!("timing: point track {t_track:.2} s, hash {:.3} s", t0.elapsed().as_secs_f64() - t_track);
                }
                let hit = seen.lock().expect("not poisoned").get(&key).copied();
                let ((overall, class_amota, hota), reused) = match hit {
                    Some(m) => (m, true),
                    None => {
                        let r = self.score(&outputs)?;
                        let mut class_amota = [f64::NAN; 7];
                        for cr in &r.classes {
                            let k = Class::TRACKING.iter().position(|&t| t == cr.class).expect("tracking class");
                            class_amota[k] = cr.summary.amota;
                        }
                        let hota = match self.eval.hota {
                            true => HOTA_COLUMNS.map(|m| crate::eval::report::hota_mean(&r, m)),
                            false => [f64::NAN; 3],
                        };
                        let m = (r.overall, class_amota, hota);
                        seen.lock().expect("not poisoned").insert(key, m);
                        (m, false)
                    }
                };
                done();
                Ok(Point {
                    stage,
                    config: c.clone(),
                    overall,
                    class_amota,
                    hota,
                    seconds: t0.elapsed().as_secs_f64(),
                    reused,
                })
            })
            .collect()
    }
}

/// Overall metrics, per-class AMOTA and the HOTA columns of one evaluated output.
type Metrics = (Summary, [f64; 7], [f64; 3]);

/// A hash of everything the evaluation reads of an output (ids, classes, score and box bits).
fn output_hash(outputs: &[Vec<OutputBox>]) -> [u8; 32] {
    let mut h = blake3::Hasher::new();
    // One update per frame: many tiny updates cost more than the hashing itself.
    let mut buf: Vec<u8> = Vec::new();
    for f in outputs {
        buf.clear();
        buf.extend_from_slice(&(f.len() as u64).to_le_bytes());
        for b in f {
            buf.extend_from_slice(&b.id.to_le_bytes());
            buf.push(b.class.index() as u8);
            buf.extend_from_slice(&b.score.to_bits().to_le_bytes());
            let g = &b.geom;
            for v in g.translation.iter().chain(&g.size).chain(&g.rotation).chain(&g.velocity) {
                buf.extend_from_slice(&v.to_bits().to_le_bytes());
            }
        }
        h.update(&buf);
    }
    *h.finalize().as_bytes()
}

/// Index of the best point (NaN counts as worst; the first of equal points wins).
pub fn best(points: &[Point], objective: Objective) -> Option<usize> {
    let key = |p: &Point| {
        let v = p.metric(objective.name());
        if v.is_nan() {
            f64::NEG_INFINITY
        } else {
            v
        }
    };
    let mut b: Option<usize> = None;
    for (i, p) in points.iter().enumerate() {
        if b.is_none_or(|k| key(p) > key(&points[k])) {
            b = Some(i);
        }
    }
    b
}

/// The paper's line search: the points around the best point `best` on the axis of the real
/// parameter `p` (see [`line_search_values`]), every other hyperparameter as at `best`.
pub fn line_search(grid: &Grid, best: &TrackerConfig, p: &'static Param, steps: usize) -> Vec<TrackerConfig> {
    let Kind::Real { lo, hi } = p.kind else { return Vec::new() };
    let real = |v: Value| if let Value::Real(x) = v { x } else { unreachable!("a real parameter") };
    let values: Vec<f64> = grid.values(p.name).iter().map(|&v| real(v)).collect();
    line_search_values(&values, real((p.get)(best)), steps, lo, hi)
        .into_iter()
        .map(|x| {
            let mut c = best.clone();
            (p.set)(&mut c, Value::Real(x));
            c
        })
        .collect()
}

/// The line-search values around `best` on the grid `values`: `steps` equal intervals spanning
/// its neighbours on each side (clamped to [lo, hi]), without the values already evaluated.
pub fn line_search_values(values: &[f64], best: f64, steps: usize, lo: f64, hi: f64) -> Vec<f64> {
    let mut v: Vec<f64> = values.to_vec();
    v.sort_by(f64::total_cmp);
    v.dedup();
    let k = v.iter().position(|&x| x == best).unwrap_or(0);
    let (a, b) = match (k.checked_sub(1).map(|i| v[i]), v.get(k + 1).copied()) {
        (Some(a), Some(b)) => (a, b),
        (Some(a), None) => (a, (best + (best - a)).min(hi)),
        (None, Some(b)) => ((best - (b - best)).max(lo), b),
        // A single grid value: ±0.1 around it.
        (None, None) => ((best - 0.1).max(lo), (best + 0.1).min(hi)),
    };
    let steps = steps.max(1);
    let mut out = Vec::new();
    for i in 0..=steps {
        // Rounded to 1e-9 so 0.1 + 0.02 · 3 prints as 0.16, and grid values are recognised.
        let x = ((a + (b - a) * i as f64 / steps as f64) * 1e9).round() / 1e9;
        if !v.iter().any(|&g| (g - x).abs() < 1e-12) && !out.contains(&x) {
            out.push(x);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tracker::config::Preset;

    #[test]
    fn the_paper_grid_has_270_points_in_order() {
        let base = TrackerConfig::preset(Preset::Cbmot);
        let g = Grid::paper(&base);
        let c = g.configs(&base).unwrap();
        assert_eq!(c.len(), 270);
        assert_eq!((c[0].update, c[0].max_age, c[0].score_decay), (UpdateFn::Overwrite, Some(1), 0.0));
        assert_eq!((c[1].max_age, c[1].score_decay), (Some(1), 0.05));
        assert_eq!((c[9].max_age, c[9].score_decay), (Some(2), 0.0));
        assert_eq!(c[54].update, UpdateFn::Addition);
        assert!(c.iter().all(|x| x.min_hits == base.min_hits && x.motion == base.motion));
        assert_eq!(
            c[269],
            TrackerConfig { update: UpdateFn::ParallelAddition, max_age: Some(15), score_decay: 0.5, ..base }
        );
    }

    #[test]
    fn invalid_points_are_named() {
        let base = TrackerConfig::preset(Preset::Cbmot);
        let mut g = Grid::fixed(&base);
        g.set("metric", param("metric").unwrap().parse_list("center,mahalanobis").unwrap());
        let e = g.configs(&base).unwrap_err();
        assert!(e.contains("sweep point 1") && e.contains("kf-ca"), "{e}");
    }

    #[test]
    fn the_grid_serialises_by_column() {
        let base = TrackerConfig::preset(Preset::Cbmot);
        let j = serde_json::to_value(Grid::paper(&base)).unwrap();
        assert_eq!(j["max_age"], serde_json::json!([1, 2, 3, 4, 5, 15]));
        assert_eq!(j["update"][4], "parallel-addition");
        assert_eq!(j["score_decay"][1], 0.05);
        assert_eq!(j.as_object().unwrap().len(), crate::tracker::params::PARAMS.len());
    }

    #[test]
    fn line_search_spans_the_neighbours() {
        let v = line_search_values(&PAPER_SCORE_DECAY, 0.2, 10, 0.0, 1.0);
        // 0.15 .. 0.25 in steps of 0.01, without 0.15, 0.2, 0.25.
        assert_eq!(v, vec![0.16, 0.17, 0.18, 0.19, 0.21, 0.22, 0.23, 0.24]);
        let v = line_search_values(&PAPER_SCORE_DECAY, 0.0, 5, 0.0, 1.0);
        assert_eq!(v, vec![0.01, 0.02, 0.03, 0.04]);
        let v = line_search_values(&PAPER_SCORE_DECAY, 0.5, 4, 0.0, 1.0);
        assert_eq!(v, vec![0.45, 0.55, 0.6]);
    }

    #[test]
    fn best_skips_nan_and_keeps_the_first_of_ties() {
        let base = TrackerConfig::preset(Preset::Cbmot);
        let mk = |amota: f64| Point {
            stage: Stage::Grid,
            config: base.clone(),
            overall: Summary::from_values([amota; 17]),
            class_amota: [f64::NAN; 7],
            hota: [f64::NAN; 3],
            seconds: 0.0,
            reused: false,
        };
        let pts = vec![mk(f64::NAN), mk(0.5), mk(0.7), mk(0.7)];
        assert_eq!(best(&pts, Objective::Amota), Some(2));
        assert_eq!(best(&[], Objective::Amota), None);
    }
}
