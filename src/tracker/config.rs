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

/// Named starting points, from the paper.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Preset {
    /// The CenterPoint baseline: max-age 3, no decay, overwrite.
    CountBased,
    /// The paper's confidence-based tracker: score decay 0.2, multiplication, max-age 40.
    Cbmot,
    /// AB3DMOT's KITTI setting: the 3D box Kalman filter, Hungarian matching on 3D GIoU
    /// (car −0.2, pedestrian −0.4, cyclist −0.5), min-hits 3, max-age 2, coasting boxes written.
    Ab3dmot,
}

crate::choices!(Matcher { Greedy = "greedy", Hungarian = "hungarian" });
crate::choices!(Metric { Center = "center", BevIou = "bev-iou", Iou3d = "iou-3d", Giou = "giou", Mahalanobis = "mahalanobis" });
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
        };
        match p {
            Preset::CountBased => TrackerConfig { max_age: Some(3), ..base },
            Preset::Cbmot => TrackerConfig { score_decay: 0.2, update: UpdateFn::Multiplication, ..base },
            Preset::Ab3dmot => {
                let mut g = GIOU_THRESHOLDS;
                g.0[Class::Car.index()] = -0.2;
                g.0[Class::Pedestrian.index()] = -0.4;
                TrackerConfig {
                    matcher: Matcher::Hungarian,
                    metric: Metric::Giou,
                    motion: Motion::Kf3d,
                    max_age: Some(2),
                    min_hits: 3,
                    // Coasting tracklets stay active (and written) until max-age, as AB3DMOT's
                    // output rule writes them while time_since_update < max_age.
                    active_th: 0.0,
                    thresholds: Some(g),
                    ..base
                }
            }
        }
    }

    /// The association thresholds in force for the chosen metric.
    pub fn thresholds(&self) -> ClassTable {
        self.thresholds.unwrap_or(match self.metric {
            Metric::Center => CENTER_GATES,
            Metric::BevIou | Metric::Iou3d => IOU_THRESHOLDS,
            Metric::Giou => GIOU_THRESHOLDS,
            Metric::Mahalanobis => MAHALANOBIS_THRESHOLDS,
        })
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
        assert_eq!((a.matcher, a.metric, a.motion), (Matcher::Hungarian, Metric::Giou, Motion::Kf3d));
        assert_eq!((a.max_age, a.min_hits, a.score_decay, a.update), (Some(2), 3, 0.0, UpdateFn::Overwrite));
        let t = a.thresholds();
        assert_eq!((t.get(Class::Car), t.get(Class::Pedestrian), t.get(Class::Bicycle)), (-0.2, -0.4, -0.5));
        a.validate().unwrap();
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
        names_are_serde_names::<crate::data::results::ScoreTransform>();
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
