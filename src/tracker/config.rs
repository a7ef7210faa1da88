//! Tracker configuration: the paper's hyperparameters, presets, and per-class gates.

use serde::{Deserialize, Serialize};

use crate::detections::Class;

/// A setting with a fixed set of named values: its names are how flags, files and recordings
/// spell it (the same as its serde names).
pub trait Choice: Copy + PartialEq + 'static {
    const ALL: &'static [Self];
    const NAMES: &'static [&'static str];

    fn name(self) -> &'static str {
        Self::NAMES[Self::ALL.iter().position(|&x| x == self).expect("every value is in ALL")]
    }

    fn from_name(s: &str) -> Option<Self> {
        Self::NAMES.iter().position(|n| n.eq_ignore_ascii_case(s)).map(|i| Self::ALL[i])
    }
}

/// Implements [`Choice`] from `Variant = "name"` pairs.
#[macro_export]
macro_rules! choices {
    ($t:ty { $($v:ident = $n:literal),* $(,)? }) => {
        impl $crate::tracker::config::Choice for $t {
            const ALL: &'static [Self] = &[$(<$t>::$v),*];
            const NAMES: &'static [&'static str] = &[$($n),*];
        }
    };
}

/// Data association algorithm.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Matcher {
    /// Detections in file order each take the nearest free tracklet (the reference).
    Greedy,
    /// Optimal one-to-one assignment: most valid pairs, then least total cost.
    Hungarian,
    /// AB3DMOT's greedy (after mahalanobis_3d_multi_object_tracking): all valid pairs of a class
    /// in order of affinity, best first, each taken if both ends are free. Affinities in f32,
    /// as AB3DMOT stores them.
    GlobalGreedy,
    /// AB3DMOT's Hungarian: the optimal assignment on every pair of the class (invalid ones
    /// included), pairs beyond the threshold dropped afterwards. Affinities in f32.
    HungarianFull,
}

/// Association cost.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Metric {
    /// BEV centre distance with per-class gates in metres (the reference).
    Center,
    /// Bird's-eye-view IoU of the rotated footprints.
    BevIou,
    /// 3D IoU (BEV intersection times vertical overlap).
    #[serde(rename = "iou-3d")]
    Iou3d,
    /// 3D generalised IoU (AB3DMOT's choice); may be negative.
    Giou,
    /// Mahalanobis distance of the position under the Kalman innovation covariance.
    Mahalanobis,
    /// 3D distance of the box centres in metres (AB3DMOT's `dist_3d`); gates as `center`.
    #[serde(rename = "center-3d")]
    Center3d,
}

/// Motion model / filter.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Motion {
    /// CenterPoint's point tracker: velocity back-projection (the reference default).
    Point,
    /// The reference's hidden 6-D Kalman filter (position, velocity, acceleration; F uses τ²).
    KfCa,
    /// Textbook constant-velocity Kalman filter on (x, y, vx, vy).
    KfCv,
    /// AB3DMOT's filter on the whole 3D box (x, y, z, θ, l, w, h, vx, vy, vz): constant
    /// velocity per frame step, orientation correction; the filtered box is written.
    #[serde(rename = "kf-3d")]
    Kf3d,
}

/// Score update function f(ĉ, s) of the paper (Table I).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum UpdateFn {
    Overwrite,
    Addition,
    Max,
    Multiplication,
    ParallelAddition,
}

/// Which object-death rules run. The reference runs both.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Lifecycle {
    /// Only max-age kills a tracklet.
    Count,
    /// Only the score (c ≤ dlt-th) kills a tracklet.
    Confidence,
    /// Both tests (the reference).
    Both,
}

/// Which tracklets are written, and what a frame without detections does.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum OutputRule {
    #[default]
    /// The CBMOT reference's: written while the active counter is at least min-hits (births
    /// and coasting frames above the thresholds count); a frame without any detection ends
    /// every tracklet.
    Active,
    /// AB3DMOT's: written once the tracklet has min-hits matches (its birth included), and
    /// every live tracklet during the first min-hits frames of a sequence; coasting tracklets
    /// are written until they die; frames without detections only coast.
    Hits,
}

/// Named starting points, from the paper.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Preset {
    /// The CenterPoint baseline: max-age 3, no decay, overwrite.
    CountBased,
    /// The paper's confidence-based tracker: score decay 0.2, multiplication, max-age 40.
    Cbmot,
    /// AB3DMOT's KITTI setting for PointRCNN, per class: car Hungarian on 3D GIoU (−0.2),
    /// min-hits 3, max-age 2; pedestrian greedy on 3D GIoU (−0.4), min-hits 1, max-age 4;
    /// cyclist Hungarian on the 3D centre distance (2 m), min-hits 3, max-age 4. Its box
    /// Kalman filter, its output rule, any score kept, max-age the only death.
    Ab3dmot,
}

crate::choices!(Matcher {
    Greedy = "greedy",
    Hungarian = "hungarian",
    GlobalGreedy = "global-greedy",
    HungarianFull = "hungarian-full",
});
crate::choices!(Metric {
    Center = "center",
    BevIou = "bev-iou",
    Iou3d = "iou-3d",
    Giou = "giou",
    Mahalanobis = "mahalanobis",
    Center3d = "center-3d",
});
crate::choices!(OutputRule { Active = "active", Hits = "hits" });
crate::choices!(Motion { Point = "point", KfCa = "kf-ca", KfCv = "kf-cv", Kf3d = "kf-3d" });
crate::choices!(UpdateFn {
    Overwrite = "overwrite",
    Addition = "addition",
    Max = "max",
    Multiplication = "multiplication",
    ParallelAddition = "parallel-addition",
});
crate::choices!(Lifecycle { Count = "count", Confidence = "confidence", Both = "both" });
crate::choices!(Preset { CountBased = "count-based", Cbmot = "cbmot", Ab3dmot = "ab3dmot" });

/// Every knob of the tracker. Serde so it can be printed, stored in a recording and swept.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrackerConfig {
    pub matcher: Matcher,
    pub metric: Metric,
    pub motion: Motion,
    pub update: UpdateFn,
    /// σ: subtracted from the tracklet score every frame.
    pub score_decay: f64,
    /// A: a tracklet dies on its A-th consecutive miss. `None` = unlimited.
    pub max_age: Option<u32>,
    /// H: matches needed before a tracklet is output.
    pub min_hits: u32,
    /// θ_det: a birth with M > 0 is active only if its score is above this.
    pub det_th: f64,
    /// θ_act: a coasting tracklet stays active only while its score is above this.
    pub active_th: f64,
    /// θ_dlt: a coasting tracklet dies when its score is at or below this.
    pub dlt_th: f64,
    pub lifecycle: Lifecycle,
    /// Per-class association thresholds for the chosen metric (None = the documented defaults).
    #[serde(default)]
    pub thresholds: Option<ClassTable>,
    #[serde(default)]
    pub output_rule: OutputRule,
    /// Values that differ per class (AB3DMOT's table); a flag for one of them sets it for
    /// every class (the `set_*` methods drop the per-class values).
    #[serde(default)]
    pub per_class: Vec<ClassValues>,
}

/// One class's own association and lifecycle values; `None` takes the global one.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClassValues {
    pub class: Class,
    pub matcher: Option<Matcher>,
    pub metric: Option<Metric>,
    pub threshold: Option<f64>,
    pub min_hits: Option<u32>,
    pub max_age: Option<Option<u32>>,
}

/// The values in force for one class.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClassParams {
    pub matcher: Matcher,
    pub metric: Metric,
    pub threshold: f64,
    pub min_hits: u32,
    pub max_age: Option<u32>,
}

/// One value per internal class, in `Class::ALL` order.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ClassTable(pub [f64; 10]);

impl ClassTable {
    pub fn get(&self, c: Class) -> f64 {
        self.0[c.index()]
    }
}

/// The CBMOT authors' centre-distance gates in metres (spec §3), keyed by detection class.
pub const CENTER_GATES: ClassTable = ClassTable([
    2.5, // bicycle
    5.5, // bus
    3.0, // car
    4.0, // motorcycle
    1.0, // pedestrian
    2.0, // trailer
    4.0, // truck
    1.0, // construction_vehicle
    1.0, // barrier
    1.0, // traffic_cone
]);

/// Minimum IoU (BEV or 3D) for a valid pair. Small and lenient for small, fast objects;
/// the nuScenes key frames are 0.5 s apart, so boxes overlap less than at KITTI's 10 Hz.
pub const IOU_THRESHOLDS: ClassTable = ClassTable([0.01, 0.1, 0.1, 0.01, 0.01, 0.1, 0.1, 0.1, 0.1, 0.01]);

/// Minimum GIoU for a valid pair (AB3DMOT uses -0.5 on KITTI for every class).
pub const GIOU_THRESHOLDS: ClassTable = ClassTable([-0.5; 10]);

/// Maximum Mahalanobis distance: the 99.9 % quantile of χ² with 2 degrees of freedom is 13.8,
/// so sqrt(13.8) ≈ 3.72 standard deviations.
pub const MAHALANOBIS_THRESHOLDS: ClassTable = ClassTable([3.72; 10]);

/// The documented association thresholds of a metric.
pub fn default_thresholds(metric: Metric) -> ClassTable {
    match metric {
        Metric::Center | Metric::Center3d => CENTER_GATES,
        Metric::BevIou | Metric::Iou3d => IOU_THRESHOLDS,
        Metric::Giou => GIOU_THRESHOLDS,
        Metric::Mahalanobis => MAHALANOBIS_THRESHOLDS,
    }
}

impl TrackerConfig {
    pub fn preset(p: Preset) -> Self {
        let base = TrackerConfig {
            matcher: Matcher::Greedy,
            metric: Metric::Center,
            motion: Motion::Point,
            update: UpdateFn::Overwrite,
            score_decay: 0.0,
            max_age: Some(40),
            min_hits: 1,
            det_th: 0.0,
            active_th: 1.0,
            dlt_th: 0.0,
            lifecycle: Lifecycle::Both,
            thresholds: None,
            output_rule: OutputRule::Active,
            per_class: Vec::new(),
        };
        match p {
            Preset::CountBased => TrackerConfig { max_age: Some(3), ..base },
            Preset::Cbmot => TrackerConfig { score_decay: 0.2, update: UpdateFn::Multiplication, ..base },
            Preset::Ab3dmot => {
                let mut g = GIOU_THRESHOLDS;
                g.0[Class::Car.index()] = -0.2;
                g.0[Class::Pedestrian.index()] = -0.4;
                // AB3DMOT_libs/model.py, get_param, KITTI / pointrcnn.
                let class = |class, matcher, metric, threshold, min_hits, max_age| ClassValues {
                    class,
                    matcher: Some(matcher),
                    metric: Some(metric),
                    threshold: Some(threshold),
                    min_hits: Some(min_hits),
                    max_age: Some(Some(max_age)),
                };
                TrackerConfig {
                    matcher: Matcher::HungarianFull,
                    metric: Metric::Giou,
                    motion: Motion::Kf3d,
                    max_age: Some(2),
                    min_hits: 3,
                    // AB3DMOT keeps every score (its score threshold is −10000): only max-age kills.
                    lifecycle: Lifecycle::Count,
                    output_rule: OutputRule::Hits,
                    thresholds: Some(g),
                    per_class: vec![
                        class(Class::Car, Matcher::HungarianFull, Metric::Giou, -0.2, 3, 2),
                        class(Class::Pedestrian, Matcher::GlobalGreedy, Metric::Giou, -0.4, 1, 4),
                        class(Class::Bicycle, Matcher::HungarianFull, Metric::Center3d, 2.0, 3, 4),
                    ],
                    ..base
                }
            }
        }
    }

    /// The values in force for a class: its own, else the global ones.
    pub fn class_params(&self, c: Class) -> ClassParams {
        let own = self.per_class.iter().find(|v| v.class == c);
        let metric = own.and_then(|v| v.metric).unwrap_or(self.metric);
        ClassParams {
            matcher: own.and_then(|v| v.matcher).unwrap_or(self.matcher),
            metric,
            threshold: own.and_then(|v| v.threshold).unwrap_or_else(|| self.thresholds_for(metric).get(c)),
            min_hits: own.and_then(|v| v.min_hits).unwrap_or(self.min_hits),
            max_age: own.and_then(|v| v.max_age).unwrap_or(self.max_age),
        }
    }

    /// The gate radius in metres of each class whose metric is a centre distance (BEV or 3D):
    /// what the recorder draws around a prediction. Overlap and Mahalanobis gates have none.
    pub fn distance_gates(&self) -> Vec<(Class, f64)> {
        Class::ALL
            .iter()
            .map(|&c| (c, self.class_params(c)))
            .filter(|(_, p)| matches!(p.metric, Metric::Center | Metric::Center3d))
            .map(|(c, p)| (c, p.threshold))
            .collect()
    }

    /// Sets the matcher of every class.
    pub fn set_matcher(&mut self, v: Matcher) {
        self.matcher = v;
        self.per_class.iter_mut().for_each(|c| c.matcher = None);
    }

    /// Sets the metric of every class; thresholds go back to the metric's defaults.
    pub fn set_metric(&mut self, v: Metric) {
        self.metric = v;
        self.thresholds = None;
        self.per_class.iter_mut().for_each(|c| (c.metric, c.threshold) = (None, None));
    }

    /// Sets min-hits for every class.
    pub fn set_min_hits(&mut self, v: u32) {
        self.min_hits = v;
        self.per_class.iter_mut().for_each(|c| c.min_hits = None);
    }

    /// Sets max-age for every class.
    pub fn set_max_age(&mut self, v: Option<u32>) {
        self.max_age = v;
        self.per_class.iter_mut().for_each(|c| c.max_age = None);
    }

    /// Whether any class has a value of its own.
    pub fn has_class_values(&self) -> bool {
        self.per_class.iter().any(|c| {
            c.matcher.is_some()
                || c.metric.is_some()
                || c.threshold.is_some()
                || c.min_hits.is_some()
                || c.max_age.is_some()
        })
    }

    /// The association thresholds in force for the chosen metric.
    pub fn thresholds(&self) -> ClassTable {
        self.thresholds_for(self.metric)
    }

    /// The global thresholds when they belong to `metric` (the set ones are the global
    /// metric's), else that metric's defaults.
    fn thresholds_for(&self, metric: Metric) -> ClassTable {
        if metric != self.metric {
            return default_thresholds(metric);
        }
        self.thresholds.unwrap_or(default_thresholds(metric))
    }

    /// Checks values a user can get wrong; the core assumes a valid configuration. Each
    /// parameter's own range comes from its definition in [`super::params::PARAMS`].
    pub fn validate(&self) -> Result<(), String> {
        super::params::check_all(self)?;
        if self.metric == Metric::Mahalanobis && self.motion == Motion::Point {
            return Err("metric mahalanobis needs a Kalman filter for its covariance: motion kf-ca or kf-cv".into());
        }
        if let Some(t) = &self.thresholds {
            if t.0.iter().any(|v| !v.is_finite()) {
                return Err("association thresholds must be finite".into());
            }
        }
        for c in &self.per_class {
            let p = self.class_params(c.class);
            if !p.threshold.is_finite() {
                return Err(format!("the {} association threshold must be finite", c.class.name()));
            }
            if p.max_age == Some(0) {
                return Err(format!("the {} max-age must be at least 1", c.class.name()));
            }
            if p.metric == Metric::Mahalanobis && self.motion == Motion::Point {
                return Err("--metric mahalanobis needs a Kalman filter: use --motion kf-ca or kf-cv".into());
            }
        }
        Ok(())
    }

    /// Whether max-age deletes.
    pub fn age_kills(&self) -> bool {
        matches!(self.lifecycle, Lifecycle::Count | Lifecycle::Both)
    }

    /// Whether the score deletes.
    pub fn score_kills(&self) -> bool {
        matches!(self.lifecycle, Lifecycle::Confidence | Lifecycle::Both)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_are_the_papers() {
        let c = TrackerConfig::preset(Preset::CountBased);
        assert_eq!((c.max_age, c.score_decay, c.update), (Some(3), 0.0, UpdateFn::Overwrite));
        let b = TrackerConfig::preset(Preset::Cbmot);
        assert_eq!((b.max_age, b.score_decay, b.update), (Some(40), 0.2, UpdateFn::Multiplication));
        assert_eq!((b.min_hits, b.det_th, b.active_th, b.dlt_th), (1, 0.0, 1.0, 0.0));
        let a = TrackerConfig::preset(Preset::Ab3dmot);
        assert_eq!((a.motion, a.score_decay, a.update), (Motion::Kf3d, 0.0, UpdateFn::Overwrite));
        assert_eq!((a.lifecycle, a.output_rule), (Lifecycle::Count, OutputRule::Hits));
        // AB3DMOT_libs/model.py, get_param for KITTI / pointrcnn.
        let p = |c| a.class_params(c);
        let want = |matcher, metric, threshold, min_hits, max_age| ClassParams {
            matcher,
            metric,
            threshold,
            min_hits,
            max_age: Some(max_age),
        };
        assert_eq!(p(Class::Car), want(Matcher::HungarianFull, Metric::Giou, -0.2, 3, 2));
        assert_eq!(p(Class::Pedestrian), want(Matcher::GlobalGreedy, Metric::Giou, -0.4, 1, 4));
        assert_eq!(p(Class::Bicycle), want(Matcher::HungarianFull, Metric::Center3d, 2.0, 3, 4));
        a.validate().unwrap();
        let s = serde_json::to_string(&a).unwrap();
        assert_eq!(serde_json::from_str::<TrackerConfig>(&s).unwrap(), a);
    }

    #[test]
    fn a_flag_sets_a_per_class_value_for_every_class() {
        let mut a = TrackerConfig::preset(Preset::Ab3dmot);
        a.set_max_age(Some(40));
        assert!([Class::Car, Class::Pedestrian, Class::Bicycle].iter().all(|&c| a.class_params(c).max_age == Some(40)));
        assert_eq!(a.class_params(Class::Pedestrian).min_hits, 1);
        a.set_metric(Metric::Center);
        assert_eq!(a.class_params(Class::Car).threshold, CENTER_GATES.get(Class::Car));
        assert_eq!(a.class_params(Class::Pedestrian).matcher, Matcher::GlobalGreedy);
        a.set_matcher(Matcher::Greedy);
        a.set_min_hits(2);
        assert!(!a.has_class_values());
    }

    fn names_are_serde_names<T: Choice + Serialize + std::fmt::Debug>() {
        assert_eq!(T::ALL.len(), T::NAMES.len());
        for (v, n) in T::ALL.iter().zip(T::NAMES) {
            assert_eq!(serde_json::to_value(v).unwrap(), *n, "{v:?}");
            assert_eq!(T::from_name(n), Some(*v));
            assert_eq!(v.name(), *n);
        }
    }

    #[test]
    fn choice_names_are_the_file_names() {
        names_are_serde_names::<Matcher>();
        names_are_serde_names::<Metric>();
        names_are_serde_names::<Motion>();
        names_are_serde_names::<UpdateFn>();
        names_are_serde_names::<Lifecycle>();
        names_are_serde_names::<Preset>();
        names_are_serde_names::<crate::fusion::FusionRule>();
        names_are_serde_names::<crate::eval::nuscenes::DistanceMode>();
        names_are_serde_names::<crate::eval::nuscenes::Interpolation>();
        names_are_serde_names::<crate::eval::kitti::EvalClass>();
        names_are_serde_names::<crate::sweep::Objective>();
    }

    #[test]
    fn config_round_trips_through_json() {
        let c = TrackerConfig::preset(Preset::Cbmot);
        let s = serde_json::to_string(&c).unwrap();
        assert!(s.contains("\"update\":\"multiplication\""), "{s}");
        assert_eq!(serde_json::from_str::<TrackerConfig>(&s).unwrap(), c);
    }

    #[test]
    fn gates_follow_the_cbmot_table_not_centerpoints() {
        assert_eq!(CENTER_GATES.get(Class::Car), 3.0);
        assert_eq!(CENTER_GATES.get(Class::Trailer), 2.0);
        assert_eq!(CENTER_GATES.get(Class::Motorcycle), 4.0);
        assert_eq!(CENTER_GATES.get(Class::Bicycle), 2.5);
        assert_eq!(CENTER_GATES.get(Class::Bus), 5.5);
    }

    #[test]
    fn validation_rejects_bad_values() {
        let mut c = TrackerConfig::preset(Preset::Cbmot);
        c.score_decay = f64::NAN;
        assert!(c.validate().unwrap_err().contains("score-decay"));
        let mut c = TrackerConfig::preset(Preset::Cbmot);
        c.max_age = Some(0);
        assert!(c.validate().is_err());
        let mut c = TrackerConfig::preset(Preset::Cbmot);
        c.metric = Metric::Mahalanobis;
        assert!(c.validate().unwrap_err().contains("kf-ca"));
    }
}
