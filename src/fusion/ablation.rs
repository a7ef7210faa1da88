//! The paper's Table III: LIDAR only, camera only, the voting baselines and the confidence-based
//! variants, each evaluated on the same frames (`cbmot fuse --ablation`).

use std::fmt::Write as _;

use super::{CameraBox, FusionConfig, FusionRule};
use crate::detections::{DetRef, Frame};
use crate::eval::nuscenes::EvalResult;
use crate::tracker::config::TrackerConfig;
use crate::tracker::OutputBox;

/// How a row's boxes are made.
#[derive(Clone, Debug, PartialEq)]
pub enum Row {
    Lidar,
    Camera,
    Fusion(FusionConfig),
}

/// The table's rows in the paper's order, named; the fusion rows start from `base` (velocity
/// gate, θ_f, profile) with its decays σ₁ and σ₂.
pub fn table_iii_rows(base: &FusionConfig) -> Vec<(String, Row)> {
    let (s1, s2) = (base.decay_lidar, base.decay_camera);
    let f = |rule, decay_lidar, decay_camera, star| {
        Row::Fusion(FusionConfig { rule, decay_lidar, decay_camera, star, ..base.clone() })
    };
    vec![
        ("no fusion: LIDAR only".into(), Row::Lidar),
        ("no fusion: camera only".into(), Row::Camera),
        ("affirmative".into(), f(FusionRule::Affirmative, 0.0, 0.0, false)),
        ("consensus = unanimous (two modalities)".into(), f(FusionRule::Consensus, 0.0, 0.0, false)),
        (format!("confidence, decay LIDAR (σ₁ {s1})"), f(FusionRule::Confidence, s1, 0.0, false)),
        (format!("confidence, decay camera (σ₂ {s2})"), f(FusionRule::Confidence, 0.0, s2, false)),
        (format!("confidence, decay both (σ₁ {s1}, σ₂ {s2})"), f(FusionRule::Confidence, s1, s2, false)),
        (format!("confidence, decay unmatched only ★ (σ₁ {s1}, σ₂ {s2})"), f(FusionRule::Confidence, s1, s2, true)),
    ]
}

/// A row's written boxes per frame.
pub fn run_row(row: &Row, cfg: &TrackerConfig, frames: &[Frame], cams: &[Vec<CameraBox>]) -> Vec<Vec<OutputBox>> {
    match row {
        Row::Lidar => crate::tracker::run(cfg, frames, None),
        Row::Camera => camera_only(cams),
        Row::Fusion(fc) => super::run(cfg, Some((fc, cams)), frames),
    }
}

/// The camera tracklets as tracking results on their own (IDs as given).
pub fn camera_only(cams: &[Vec<CameraBox>]) -> Vec<Vec<OutputBox>> {
    cams.iter()
        .map(|c| {
            c.iter()
                .filter(|b| b.out_class.is_tracking())
                .map(|b| OutputBox {
                    id: b.id as u32,
                    class: b.out_class,
                    score: b.score,
                    geom: b.geom,
                    src: DetRef { frame: u32::MAX, index: u32::MAX },
                })
                .collect()
        })
        .collect()
}

/// The table in Markdown: one line per row with its overall metrics.
pub fn markdown(rows: &[(String, Row)], results: &[EvalResult]) -> String {
    let mut md = String::new();
    let _ =
        writeln!(md, "| method | AMOTA | AMOTP | MOTA | recall | FP | FN | IDS |\n|---|---|---|---|---|---|---|---|");
    for ((name, _), r) in rows.iter().zip(results) {
        let o = &r.overall;
        let _ = writeln!(
            md,
            "| {name} | {:.4} | {:.4} | {:.4} | {:.4} | {} | {} | {} |",
            o.amota, o.amotp, o.mota, o.recall, o.fp, o.fn_, o.ids
        );
    }
    md
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::nuscenes::Summary;

    #[test]
    fn the_rows_are_the_papers() {
        let base = FusionConfig { decay_lidar: 0.1, decay_camera: 0.3, ..Default::default() };
        let rows = table_iii_rows(&base);
        assert_eq!(rows.len(), 8);
        assert_eq!((rows[0].1.clone(), rows[1].1.clone()), (Row::Lidar, Row::Camera));
        let Row::Fusion(star) = &rows[7].1 else { panic!("★ is a fusion row") };
        assert!(star.star && star.rule == FusionRule::Confidence);
        assert_eq!((star.decay_lidar, star.decay_camera), (0.1, 0.3));
        assert!(rows[7].0.contains("★ (σ₁ 0.1, σ₂ 0.3)"), "{}", rows[7].0);
        let Row::Fusion(cam) = &rows[5].1 else { panic!("fusion row") };
        assert_eq!((cam.decay_lidar, cam.decay_camera, cam.star), (0.0, 0.3, false));
    }

    #[test]
    fn the_table_has_a_line_per_row() {
        let rows = vec![("LIDAR".to_string(), Row::Lidar)];
        let mut s = [0.5; 17];
        s[11] = 12.0; // fp
        let r = EvalResult {
            classes: vec![],
            overall: Summary::from_values(s),
            config: Default::default(),
            meta: serde_json::Value::Null,
            seconds: 0.0,
        };
        let md = markdown(&rows, &[r]);
        assert_eq!(md.lines().nth(2), Some("| LIDAR | 0.5000 | 0.5000 | 0.5000 | 0.5000 | 12 | 0.5 | 0.5 |"));
    }
}
