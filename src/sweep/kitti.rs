//! Sweeps on KITTI: every point tracked and evaluated in memory with the KITTI 3D MOT rules
//! (AB3DMOT's evaluator), per class at 3D IoU 0.25 and 0.5. The labels are read once.

use crate::data::kitti::{render_results, KittiRoot};
use crate::detections::Frame;
use crate::eval::kitti::{eval_inputs, Results};
use crate::eval::kitti::{evaluate, parse_rows, ClassEval, EvalClass, SequenceInput};
use crate::tracker::config::{Choice, TrackerConfig};
use crate::tracker::params::PARAMS;

/// The IoU thresholds a KITTI sweep evaluates: the objective's (0.25) and the stricter 0.5.
pub const IOUS: [f64; 2] = [0.25, 0.5];

/// What a KITTI sweep maximises: a metric at IoU 0.25, of one class or the mean of the
/// evaluated classes (`samota`, `samota:car`, `mota:pedestrian`, …).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KittiObjective {
    pub metric: KittiMetric,
    pub class: Option<EvalClass>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum KittiMetric {
    Samota,
    Amota,
    Mota,
    /// HOTA's (3D IoU) HOTA, AssA and DetA at the best-MOTA threshold.
    Hota,
    Assa,
    Deta,
}

impl KittiObjective {
    /// Parses `METRIC[:CLASS]`; the class must be one of `evaluated`.
    pub fn parse(s: &str, evaluated: &[EvalClass]) -> Result<KittiObjective, String> {
        let (m, c) = match s.split_once(':') {
            Some((m, c)) => (m, Some(c)),
            None => (s, None),
        };
        let metric = match m {
            "samota" => KittiMetric::Samota,
            "amota" => KittiMetric::Amota,
            "mota" => KittiMetric::Mota,
            "hota" => KittiMetric::Hota,
            "assa" => KittiMetric::Assa,
            "deta" => KittiMetric::Deta,
            _ => {
                return Err(format!(
                    "--objective {s:?}: on KITTI one of samota, amota, mota, hota, assa, deta, optionally :CLASS"
                ))
            }
        };
        let class = match c {
            None => None,
            Some(c) => {
                let class = EvalClass::from_name(c).ok_or_else(|| {
                    format!("--objective {s:?}: {c:?} is not a KITTI class (car, pedestrian, cyclist)")
                })?;
                if !evaluated.contains(&class) {
                    let names: Vec<&str> = evaluated.iter().map(|c| c.name()).collect();
                    return Err(format!(
                        "--objective {s:?}: class {c} is not evaluated (--kitti-classes {})",
                        names.join(",")
                    ));
                }
                Some(class)
            }
        };
        Ok(KittiObjective { metric, class })
    }

    /// Whether the objective is one of HOTA's (every point then computes it).
    pub fn needs_hota(&self) -> bool {
        matches!(self.metric, KittiMetric::Hota | KittiMetric::Assa | KittiMetric::Deta)
    }

    /// The objective's value of a point (classes without tracker boxes count 0).
    pub fn value(&self, p: &KittiPoint, evaluated: &[EvalClass]) -> f64 {
        let hota = |r: &ClassEval, k: &str| r.hota.as_ref().map_or(0.0, |h| h.value(k));
        let one = |c: EvalClass| {
            p.result(c, IOUS[0]).map_or(0.0, |r| match self.metric {
                KittiMetric::Samota => r.samota,
                KittiMetric::Amota => r.amota,
                KittiMetric::Mota => r.best.mota,
                KittiMetric::Hota => hota(r, "hota"),
                KittiMetric::Assa => hota(r, "assa"),
                KittiMetric::Deta => hota(r, "deta"),
            })
        };
        match self.class {
            Some(c) => one(c),
            None => evaluated.iter().map(|&c| one(c)).sum::<f64>() / evaluated.len() as f64,
        }
    }
}

/// One evaluated point.
#[derive(Clone, Debug)]
pub struct KittiPoint {
    pub config: TrackerConfig,
    /// Per class and IoU threshold, without the recall curves.
    pub results: Vec<ClassEval>,
}

impl KittiPoint {
    pub fn result(&self, c: EvalClass, iou: f64) -> Option<&ClassEval> {
        self.results.iter().find(|r| r.class == c && r.iou_threshold == iou)
    }
}

/// The inputs shared by every point: frames, the sequences' labels and frame counts.
pub struct KittiStudy<'a> {
    pub frames: &'a [Frame],
    pub classes: Vec<EvalClass>,
    gt: Vec<SequenceInput>,
    /// Compute HOTA at every point (a HOTA objective).
    pub hota: bool,
}

impl<'a> KittiStudy<'a> {
    pub fn new(
        frames: &'a [Frame],
        root: &KittiRoot,
        seqs: &[String],
        classes: Vec<EvalClass>,
    ) -> crate::data::Result<Self> {
        let gt = eval_inputs(root, seqs, Results::Texts(&[]))?;
        Ok(KittiStudy { frames, classes, gt, hota: false })
    }

    /// Tracks and evaluates one configuration, as `track --kitti --eval` does (the written text).
    pub fn evaluate(&self, cfg: &TrackerConfig) -> crate::data::Result<KittiPoint> {
        let outputs = crate::tracker::run(cfg, self.frames, None);
        let texts = render_results(self.frames, &outputs);
        let mut seqs = self.gt.clone();
        for s in &mut seqs {
            if let Some((_, text)) = texts.iter().find(|(n, _)| *n == s.name) {
                s.tracker = parse_rows(std::path::Path::new(&format!("<{}.txt in memory>", s.name)), text, true)?;
            }
        }
        let mut e = evaluate(&seqs, &self.classes, &IOUS, self.hota);
        for r in &mut e.results {
            r.curve.clear();
        }
        Ok(KittiPoint { config: cfg.clone(), results: e.results })
    }

    /// Every configuration, in parallel; `tick` after each.
    pub fn run(&self, configs: &[TrackerConfig], tick: &(dyn Fn() + Sync)) -> crate::data::Result<Vec<KittiPoint>> {
        super::each_point(configs, tick, |c| self.evaluate(c)).into_iter().collect()
    }
}

/// `sweep.csv` of a KITTI sweep: every hyperparameter (as in the nuScenes sweep's CSV), the
/// objective's value, then per class and IoU sAMOTA, MOTA, IDS, FP, FN, and HOTA, DetA, AssA
/// (empty unless the objective is HOTA's).
pub fn csv(points: &[KittiPoint], objective: &[f64], classes: &[EvalClass]) -> String {
    let mut head: Vec<String> = PARAMS.iter().map(super::column).collect();
    head.push("objective".into());
    head.extend(csv_header(classes));
    let mut text = head.join(",") + "\n";
    for (p, v) in points.iter().zip(objective) {
        let mut row: Vec<String> = PARAMS.iter().map(|q| q.show((q.get)(&p.config))).collect();
        row.push(format!("{v:.6}"));
        row.extend(csv_cells(p, classes));
        text += &(row.join(",") + "\n");
    }
    text
}

/// The CSV columns of a point's evaluation: per class and IoU, sAMOTA, MOTA, IDS, FP, FN.
fn csv_header(classes: &[EvalClass]) -> Vec<String> {
    let mut h = Vec::new();
    for &c in classes {
        for t in IOUS {
            for m in ["samota", "mota", "ids", "fp", "fn", "hota", "deta", "assa"] {
                h.push(format!("{}_{m}_{t}", c.name()));
            }
        }
    }
    h
}

fn csv_cells(p: &KittiPoint, classes: &[EvalClass]) -> Vec<String> {
    let mut v = Vec::new();
    for &c in classes {
        for t in IOUS {
            match p.result(c, t) {
                Some(r) => {
                    v.extend([
                        format!("{:.6}", r.samota),
                        format!("{:.6}", r.best.mota),
                        r.best.id_switches.to_string(),
                        r.best.fp.to_string(),
                        r.best.fn_.to_string(),
                    ]);
                    for k in ["hota", "deta", "assa"] {
                        v.push(r.hota.as_ref().map_or(String::new(), |h| format!("{:.6}", h.value(k))));
                    }
                }
                None => v.extend(std::iter::repeat_n(String::new(), 8)),
            }
        }
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn objectives_name_evaluated_classes() {
        let all = EvalClass::ALL;
        assert_eq!(KittiObjective::parse("samota", &all).unwrap().class, None);
        assert_eq!(KittiObjective::parse("mota:car", &all).unwrap().class, Some(EvalClass::Car));
        let e = KittiObjective::parse("samota:cyclist", &[EvalClass::Car]).unwrap_err();
        assert!(e.contains("--objective") && e.contains("not evaluated"), "{e}");
        assert!(KittiObjective::parse("amota:truck", &all).unwrap_err().contains("not a KITTI class"));
        assert_eq!(KittiObjective::parse("hota", &all).unwrap().metric, KittiMetric::Hota);
        assert_eq!(KittiObjective::parse("assa:cyclist", &all).unwrap().class, Some(EvalClass::Cyclist));
        assert!(KittiObjective::parse("idf1", &all).unwrap_err().contains("hota, assa, deta"));
    }
}
