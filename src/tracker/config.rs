//! Tracker configuration: the paper's hyperparameters, presets, and per-class gates.

use serde::{Deserialize, Serialize};

use crate::detections::Class;

/// Data association algorithm.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Matcher {
    /// Detections in file order each take the nearest free tracklet (the reference).
    Greedy,
    /// Optimal one-to-one assignment: most valid pairs, then least total cost.
    Hungarian,
}

/// Association cost.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Metric {
    /// BEV centre distance with per-class gates in metres (the reference).
    Center,
    /// Bird's-eye-view IoU of the rotated footprints.
    BevIou,
    /// 3D IoU (BEV intersection times vertical overlap).
    #[value(name = "iou-3d")]
    #[serde(rename = "iou-3d")]
    Iou3d,
    /// 3D generalised IoU (AB3DMOT's choice); may be negative.
    Giou,
    /// Mahalanobis distance of the position under the Kalman innovation covariance.
    Mahalanobis,
}

/// Motion model / filter.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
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
    #[value(name = "kf-3d")]
    #[serde(rename = "kf-3d")]
    Kf3d,
}

/// Score update function f(ĉ, s) of the paper (Table I).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum UpdateFn {
    Overwrite,
    Addition,
    Max,
    Multiplication,
    ParallelAddition,
}

impl UpdateFn {
    pub const ALL: [UpdateFn; 5] =
        [UpdateFn::Overwrite, UpdateFn::Addition, UpdateFn::Max, UpdateFn::Multiplication, UpdateFn::ParallelAddition];
    pub fn name(self) -> &'static str {
        match self {
            UpdateFn::Overwrite => "overwrite",
            UpdateFn::Addition => "addition",
            UpdateFn::Max => "max",
            UpdateFn::Multiplication => "multiplication",
            UpdateFn::ParallelAddition => "parallel-addition",
        }
    }
}

/// Which object-death rules run. The reference runs both.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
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
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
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

impl Preset {
    pub fn name(self) -> &'static str {
        match self {
            Preset::CountBased => "count-based",
            Preset::Cbmot => "cbmot",
            Preset::Ab3dmot => "ab3dmot",
        }
    }
}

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

    /// Checks values a user can get wrong; the core assumes a valid configuration.
    pub fn validate(&self) -> Result<(), String> {
        let finite = [
            ("score-decay", self.score_decay),
            ("det-th", self.det_th),
            ("active-th", self.active_th),
            ("dlt-th", self.dlt_th),
        ];
        for (name, v) in finite {
            if !v.is_finite() {
                return Err(format!("--{name} must be a finite number, got {v}"));
            }
        }
        if !(0.0..=1.0).contains(&self.score_decay) {
            return Err(format!("--score-decay must be in [0, 1], got {}", self.score_decay));
        }
        if self.max_age == Some(0) {
            return Err("--max-age must be at least 1 (or 'unlimited')".into());
        }
        if self.metric == Metric::Mahalanobis && self.motion == Motion::Point {
            return Err(
                "--metric mahalanobis needs a Kalman filter for its covariance: use --motion kf-ca or kf-cv".into()
            );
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
        assert!(c.validate().unwrap_err().contains("--score-decay"));
        let mut c = TrackerConfig::preset(Preset::Cbmot);
        c.max_age = Some(0);
        assert!(c.validate().is_err());
        let mut c = TrackerConfig::preset(Preset::Cbmot);
        c.metric = Metric::Mahalanobis;
        assert!(c.validate().unwrap_err().contains("kf-ca"));
    }
}
