//! Sweeps on Waymo: every point tracked and evaluated in memory with the official Waymo
//! tracking metric (docs/spec/waymo-eval.md), at LEVEL_2. The frames and labels are read once.

use crate::data::waymo::input::{results, WaymoRun};
use crate::data::waymo::{ObjectType, WaymoObject};
use crate::eval::waymo::{evaluate, group, type_level, BreakdownMetrics, Config, WaymoEval};
use crate::tracker::config::TrackerConfig;
use crate::tracker::params::PARAMS;

/// The types a Waymo sweep reports (the leaderboard's: no sign).
pub const TYPES: [ObjectType; 3] = [ObjectType::Vehicle, ObjectType::Pedestrian, ObjectType::Cyclist];

/// What a Waymo sweep maximises: LEVEL_2 MOTA, or HOTA's HOTA, AssA or DetA (3D IoU), of one
/// type or the mean over the three (`mota`, `mota:vehicle`, `assa:cyclist`, …).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WaymoObjective {
    /// `mota`, `hota`, `assa` or `deta`.
    pub metric: &'static str,
    pub kind: Option<ObjectType>,
}

impl WaymoObjective {
    pub fn parse(s: &str) -> Result<WaymoObjective, String> {
        let (m, t) = match s.split_once(':') {
            Some((m, t)) => (m, Some(t)),
            None => (s, None),
        };
        let Some(metric) = ["mota", "hota", "assa", "deta"].into_iter().find(|k| *k == m) else {
            return Err(format!(
                "--objective {s:?}: on Waymo one of mota (LEVEL_2), hota, assa, deta, optionally :vehicle, :pedestrian or :cyclist"
            ));
        };
        let kind = match t {
            None => None,
            Some(t) => Some(
                TYPES
                    .into_iter()
                    .find(|k| k.name() == t)
                    .ok_or_else(|| format!("--objective {s:?}: {t:?} is not one of vehicle, pedestrian, cyclist"))?,
            ),
        };
        Ok(WaymoObjective { metric, kind })
    }

    /// Whether the objective is one of HOTA's (every point then computes it).
    pub fn needs_hota(&self) -> bool {
        self.metric != "mota"
    }

    pub fn value(&self, p: &WaymoPoint) -> f64 {
        match (self.metric, self.kind) {
            ("mota", k) => p.metrics(k).mota as f64,
            (m, None) => p.eval.hota_mean(m),
            (m, Some(t)) => p.eval.hota.iter().find(|h| h.0 == t).map_or(0.0, |h| h.1.value(m)),
        }
    }
}

/// One evaluated point.
#[derive(Clone, Debug)]
pub struct WaymoPoint {
    pub config: TrackerConfig,
    pub eval: WaymoEval,
}

impl WaymoPoint {
    /// LEVEL_2 metrics of a type, or the leaderboard's mean.
    pub fn metrics(&self, kind: Option<ObjectType>) -> &BreakdownMetrics {
        match kind {
            Some(t) => type_level(&self.eval.breakdowns, t, 2),
            None => self.eval.leaderboard.iter().find(|m| m.name == "ALL_NS_LEVEL_2").expect("the LEVEL_2 mean"),
        }
    }
}

/// The inputs shared by every point.
pub struct WaymoStudy<'a> {
    pub run: &'a WaymoRun,
    pub gt: &'a [WaymoObject],
    /// Compute HOTA at every point (a HOTA objective).
    pub hota: bool,
}

impl WaymoStudy<'_> {
    /// Tracks and evaluates one configuration, as `track --waymo-frames --eval` does.
    pub fn evaluate(&self, cfg: &TrackerConfig) -> WaymoPoint {
        let outputs = crate::tracker::run(cfg, &self.run.frames, None);
        let res = results(self.run, &outputs);
        let contexts = group(&res, self.gt);
        let cfg_eval = Config::default();
        let mut eval = evaluate(&contexts, &cfg_eval);
        if self.hota {
            eval.hota = crate::eval::waymo::hota(&contexts, &cfg_eval, &eval, false);
        }
        WaymoPoint { config: cfg.clone(), eval }
    }

    /// Every configuration, in parallel; `tick` after each.
    pub fn run(&self, configs: &[TrackerConfig], tick: &(dyn Fn() + Sync)) -> Vec<WaymoPoint> {
        super::each_point(configs, tick, |c| self.evaluate(c))
    }
}

/// `sweep.csv` of a Waymo sweep: every hyperparameter, the objective's value, then LEVEL_2
/// MOTA, IDS, FP and FN of the leaderboard's mean and of each type, and their HOTA, DetA and
/// AssA (empty unless the objective is HOTA's).
pub fn csv(points: &[WaymoPoint], objective: &[f64]) -> String {
    let mut head: Vec<String> = PARAMS.iter().map(super::column).collect();
    head.push("objective".into());
    for name in std::iter::once("all_ns").chain(TYPES.iter().map(|t| t.name())) {
        for m in ["mota", "ids", "fp", "fn"] {
            head.push(format!("{name}_{m}_l2"));
        }
        for m in ["hota", "deta", "assa"] {
            head.push(format!("{name}_{m}"));
        }
    }
    let mut text = head.join(",") + "\n";
    for (p, v) in points.iter().zip(objective) {
        let mut row: Vec<String> = PARAMS.iter().map(|q| q.show((q.get)(&p.config))).collect();
        row.push(format!("{v:.6}"));
        for kind in std::iter::once(None).chain(TYPES.iter().map(|&t| Some(t))) {
            let m = p.metrics(kind);
            row.extend([
                format!("{:.6}", m.mota),
                m.mismatches.to_string(),
                m.false_positives.to_string(),
                m.misses.to_string(),
            ]);
            for k in ["hota", "deta", "assa"] {
                let v = match kind {
                    _ if p.eval.hota.is_empty() => None,
                    None => Some(p.eval.hota_mean(k)),
                    Some(t) => p.eval.hota.iter().find(|h| h.0 == t).map(|h| h.1.value(k)),
                };
                row.push(v.map_or(String::new(), |v| format!("{v:.6}")));
            }
        }
        text += &(row.join(",") + "\n");
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn objectives_name_a_tracked_type() {
        assert_eq!(WaymoObjective::parse("mota").unwrap().kind, None);
        assert_eq!(WaymoObjective::parse("mota:cyclist").unwrap().kind, Some(ObjectType::Cyclist));
        assert!(WaymoObjective::parse("mota:sign").unwrap_err().contains("not one of"));
        assert!(WaymoObjective::parse("amota").unwrap_err().contains("on Waymo"));
    }
}
