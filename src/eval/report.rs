//! Evaluation outputs: the devkit's `metrics_summary.json` and `metrics_details.json` (with
//! Python's bare `NaN` token, which serde_json cannot write), and a terminal table.

use std::fmt::Write as _;
use std::path::Path;

use super::numeric::np_nanmean;
use super::nuscenes::{
    ClassHota, DistanceMode, EvalResult, Interpolation, ThresholdScores, SUMMARY_METRICS, THRESHOLD_METRICS,
};
use crate::data::atomic::OutputSet;
use crate::data::Result;

/// The devkit's `cfg` block for `tracking_nips_2019`.
pub const CFG_JSON: &str = r#"{"tracking_names": ["bicycle", "bus", "car", "motorcycle", "pedestrian", "trailer", "truck"], "pretty_tracking_names": {"bicycle": "Bicycle", "bus": "Bus", "car": "Car", "motorcycle": "Motorcycle", "pedestrian": "Pedestrian", "trailer": "Trailer", "truck": "Truck"}, "tracking_colors": {"bicycle": "C9", "bus": "C2", "car": "C0", "motorcycle": "C6", "pedestrian": "C5", "trailer": "C3", "truck": "C1"}, "class_range": {"car": 50, "truck": 50, "bus": 50, "trailer": 50, "pedestrian": 40, "motorcycle": 40, "bicycle": 40}, "dist_fcn": "center_distance", "dist_th_tp": 2.0, "min_recall": 0.1, "max_boxes_per_sample": 500, "metric_worst": {"amota": 0.0, "amotp": 2.0, "recall": 0.0, "motar": 0.0, "mota": 0.0, "motp": 2.0, "mt": 0.0, "ml": -1.0, "faf": 500, "gt": -1, "tp": 0.0, "fp": -1.0, "fn": -1.0, "ids": -1.0, "frag": -1.0, "tid": 20, "lgd": 20}, "num_thresholds": 40}"#;

/// A float as Python's json writes it: `NaN` for NaN, else the shortest round-trip form with a
/// decimal point or exponent.
pub fn py_float(v: f64) -> String {
    if v.is_nan() {
        "NaN".into()
    } else if v.is_infinite() {
        if v > 0.0 {
            "Infinity".into()
        } else {
            "-Infinity".into()
        }
    } else {
        // serde_json writes the shortest round-trip form ("1.0", "0.1", "1e-5").
        serde_json::to_string(&v).expect("finite float")
    }
}

/// Non-default switches in force, for the `cbmot_eval` key (spec §8.3).
fn switches(r: &EvalResult) -> Option<String> {
    let mut parts = Vec::new();
    if r.config.interpolation == Interpolation::Linear {
        parts.push("\"interp\": \"linear\"".to_string());
    }
    if r.config.distance == DistanceMode::Hypot {
        parts.push("\"distance\": \"hypot\"".to_string());
    }
    if r.config.threshold_scores == ThresholdScores::MatchedBoxes {
        parts.push("\"threshold_scores\": \"matched-boxes\"".to_string());
    }
    (!parts.is_empty()).then(|| format!("{{{}}}", parts.join(", ")))
}

/// The HOTA keys of `metrics_summary.json`, after the devkit's (docs/eval.md, "HOTA and identity").
pub use super::hota::KEYS as HOTA_METRICS;

/// A class's value of a [`HOTA_METRICS`] key (NaN without a best-MOTA threshold).
pub fn hota_value(c: Option<&ClassHota>, m: &str) -> f64 {
    c.map_or(f64::NAN, |c| c.value(m))
}

/// The mean over the classes that have it (the devkit's rule for its own means).
pub fn hota_mean(r: &EvalResult, m: &str) -> f64 {
    let vals: Vec<f64> = r.classes.iter().map(|c| hota_value(c.hota.as_ref(), m)).collect();
    np_nanmean(&vals)
}

/// How the HOTA keys were computed, for the `hota_cfg` key.
fn hota_cfg(r: &EvalResult) -> String {
    let th: Vec<String> = r
        .classes
        .iter()
        .map(|c| format!("\"{}\": {}", c.class.name(), py_float(c.hota.as_ref().map_or(f64::NAN, |h| h.threshold))))
        .collect();
    format!(
        "\"hota_cfg\": {{\"reference\": \"TrackEval HOTA and Identity (docs/spec/hota.md)\", \"similarity\": \"{}\", \"alphas\": \"0.05 to 0.95 by 0.05, averaged\", \"identity_threshold\": 0.5, \"boxes\": \"the devkit's pass at each class's best-MOTA threshold\", \"thresholds\": {{{}}}, \"means\": \"over the classes with a best-MOTA threshold\"}}",
        r.config.hota_similarity.text(),
        th.join(", ")
    )
}

pub fn summary_json(r: &EvalResult, extra: Option<&str>) -> String {
    let mut s = String::from("{\n  \"label_metrics\": {\n");
    let with_hota = r.config.hota;
    let keys: Vec<&str> =
        SUMMARY_METRICS.iter().copied().chain(HOTA_METRICS.iter().copied().filter(|_| with_hota)).collect();
    for (k, m) in keys.iter().enumerate() {
        let _ = writeln!(s, "    \"{m}\": {{");
        for (ci, c) in r.classes.iter().enumerate() {
            let sep = if ci + 1 < r.classes.len() { "," } else { "" };
            let v = match SUMMARY_METRICS.iter().position(|x| x == m) {
                Some(i) => c.summary.values()[i],
                None => hota_value(c.hota.as_ref(), m),
            };
            let _ = writeln!(s, "      \"{}\": {}{sep}", c.class.name(), py_float(v));
        }
        let _ = writeln!(s, "    }}{}", if k + 1 < keys.len() { "," } else { "" });
    }
    let _ = writeln!(s, "  }},\n  \"eval_time\": {},", py_float(r.seconds));
    let _ = writeln!(s, "  \"cfg\": {CFG_JSON},");
    for (k, m) in SUMMARY_METRICS.iter().enumerate() {
        let _ = writeln!(s, "  \"{m}\": {},", py_float(r.overall.values()[k]));
    }
    if with_hota {
        for m in HOTA_METRICS {
            let _ = writeln!(s, "  \"{m}\": {},", py_float(hota_mean(r, m)));
        }
        let _ = writeln!(s, "  {},", hota_cfg(r));
    }
    if let Some(sw) = switches(r) {
        let _ = writeln!(s, "  \"cbmot_eval\": {sw},");
    }
    if let Some(e) = extra {
        let _ = writeln!(s, "  {e},");
    }
    let _ = writeln!(s, "  \"meta\": {}\n}}", serde_json::to_string(&r.meta).expect("meta is JSON"));
    s
}

fn arr(v: &[f64; 40]) -> String {
    let items: Vec<String> = v.iter().map(|&x| py_float(x)).collect();
    format!("[{}]", items.join(", "))
}

/// A class's HOTA fields per α, for `metrics_details.json`.
fn hota_curves(c: &ClassHota) -> String {
    let list = |v: &[f64]| v.iter().map(|&x| py_float(x)).collect::<Vec<_>>().join(", ");
    let h = &c.hota;
    let fields: [(&str, &[f64]); 13] = [
        ("alpha", &super::hota::alphas()),
        ("hota", &h.hota),
        ("deta", &h.deta),
        ("assa", &h.assa),
        ("loca", &h.loca),
        ("detre", &h.detre),
        ("detpr", &h.detpr),
        ("assre", &h.assre),
        ("asspr", &h.asspr),
        ("owta", &h.owta),
        ("hota_tp", &h.hota_tp),
        ("hota_fn", &h.hota_fn),
        ("hota_fp", &h.hota_fp),
    ];
    let body: Vec<String> = fields.iter().map(|(k, v)| format!("\"{k}\": [{}]", list(v))).collect();
    format!("{{\"threshold\": {}, {}}}", py_float(c.threshold), body.join(", "))
}

pub fn details_json(r: &EvalResult) -> String {
    let mut s = String::from("{\n");
    for (ci, c) in r.classes.iter().enumerate() {
        let _ = write!(
            s,
            "  \"{}\": {{\n    \"confidence\": {},\n    \"recall_hypo\": {}",
            c.class.name(),
            arr(&c.confidence),
            arr(&c.recall_hypo)
        );
        for (k, m) in THRESHOLD_METRICS.iter().enumerate() {
            let _ = write!(s, ",\n    \"{m}\": {}", arr(&c.arrays[k]));
        }
        if let Some(h) = &c.hota {
            let _ = write!(s, ",\n    \"hota_curves\": {}", hota_curves(h));
        }
        let _ = write!(s, "\n  }}{}\n", if ci + 1 < r.classes.len() { "," } else { "" });
    }
    s.push_str("}\n");
    s
}

/// The files `--eval-out` holds: the nuScenes devkit's pair, KITTI's, Waymo's.
pub const NUSCENES_FILES: [&str; 2] = ["metrics_summary.json", "metrics_details.json"];
pub const KITTI_FILE: &str = "kitti_metrics.json";
pub const WAYMO_FILE: &str = "waymo_tracking_metrics.json";

/// Writes `metrics_summary.json` and `metrics_details.json` into `dir`, in `set`: they land
/// with the command's other outputs, or none of them do.
pub fn write_outputs(dir: &Path, r: &EvalResult, set: &mut OutputSet) -> Result<()> {
    set.create_dir(dir)?;
    let summary = summary_json(r, None);
    set.write(&dir.join(NUSCENES_FILES[0]), |w| w.write_all(summary.as_bytes()))?;
    let details = details_json(r);
    set.write(&dir.join(NUSCENES_FILES[1]), |w| w.write_all(details.as_bytes()))?;
    Ok(())
}

/// HOTA and the identity metrics per class, with the threshold each is at, and their means.
fn hota_table(r: &EvalResult) -> String {
    let cols = ["hota", "deta", "assa", "loca", "idf1", "idr", "idp"];
    let fmt = |v: f64| if v.is_nan() { "-".to_string() } else { format!("{v:.3}") };
    let mut s = format!(
        "\nHOTA and identity (TrackEval's; similarity {}; at each class's best-MOTA threshold)\n",
        r.config.hota_similarity.short()
    );
    let _ = write!(s, "{:<12}", "class");
    for c in cols {
        let _ = write!(s, "{:>8}", c.to_uppercase());
    }
    let _ = writeln!(s, "{:>11}", "THRESHOLD");
    for c in &r.classes {
        let _ = write!(s, "{:<12}", c.class.name());
        for m in cols {
            let _ = write!(s, "{:>8}", fmt(hota_value(c.hota.as_ref(), m)));
        }
        let _ = writeln!(s, "{:>11}", fmt(c.hota.as_ref().map_or(f64::NAN, |h| h.threshold)));
    }
    let _ = write!(s, "{:<12}", "mean");
    for m in cols {
        let _ = write!(s, "{:>8}", fmt(hota_mean(r, m)));
    }
    s.push('\n');
    s
}

/// The readable table: per class and overall.
pub fn table(r: &EvalResult) -> String {
    let cols = ["amota", "amotp", "mota", "motar", "recall", "fp", "fn", "ids", "frag", "mt", "ml"];
    let fmt = |m: &str, v: f64| -> String {
        if v.is_nan() {
            "-".into()
        } else if matches!(m, "fp" | "fn" | "ids" | "frag" | "mt" | "ml") {
            format!("{v:.0}")
        } else {
            format!("{v:.3}")
        }
    };
    let mut s = format!("{:<12}", "class");
    for c in cols {
        let _ = write!(s, "{:>8}", c.to_uppercase());
    }
    s.push('\n');
    let rows = r.classes.iter().map(|c| (c.class.name(), c.summary)).chain(std::iter::once(("overall", r.overall)));
    for (name, vals) in rows {
        let _ = write!(s, "{name:<12}");
        for c in cols {
            let _ = write!(s, "{:>8}", fmt(c, vals.get(c).expect("a summary metric")));
        }
        s.push('\n');
    }
    if r.classes.iter().any(|c| c.hota.is_some()) {
        s.push_str(&hota_table(r));
    }
    if let Some(sw) = switches(r) {
        let _ = writeln!(s, "note: non-default evaluation {sw}; these are not devkit numbers");
    }
    if let Some(n) = double_count_note(r) {
        let _ = writeln!(s, "{n}");
    }
    s
}

/// A note when the devkit's threshold step counted boxes that were not matched (§5.3): an ID
/// written on two boxes of a sample raises the recall the thresholds reach, and so AMOTA.
pub fn double_count_note(r: &EvalResult) -> Option<String> {
    let n: usize = r.classes.iter().map(|c| c.double_counted).sum();
    if n == 0 {
        return None;
    }
    let how = match r.config.threshold_scores {
        ThresholdScores::Devkit => {
            "the devkit counts them as matches when it sets the recall thresholds, which raises AMOTA; \
             --threshold-scores matched-boxes counts each matched box once"
        }
        ThresholdScores::MatchedBoxes => "counted once here (--threshold-scores matched-boxes)",
    };
    let over: Vec<&str> = r.classes.iter().filter(|c| c.devkit_asserts).map(|c| c.class.name()).collect();
    let stops = if over.is_empty() {
        String::new()
    } else {
        format!(
            "; for {} they make more scores than GT boxes, where the devkit's assert stops it (cbmot evaluates)",
            over.join(", ")
        )
    };
    Some(format!(
        "note: {n} predictions share their tracking_id with a matched prediction of their sample and class: {how}{stops} \
         (docs/spec/nuscenes-eval.md §5.3)"
    ))
}

/// The metrics as one JSON object (`cbmot eval --json`): overall and per class, NaN as null.
pub fn json_value(r: &EvalResult) -> serde_json::Value {
    let num = |v: f64| if v.is_nan() { serde_json::Value::Null } else { serde_json::json!(v) };
    let hota = if r.config.hota { &HOTA_METRICS[..] } else { &[] };
    let mut overall = serde_json::Map::new();
    for (k, m) in SUMMARY_METRICS.iter().enumerate() {
        overall.insert(m.to_string(), num(r.overall.values()[k]));
    }
    for m in hota {
        overall.insert(m.to_string(), num(hota_mean(r, m)));
    }
    let mut classes = serde_json::Map::new();
    for c in &r.classes {
        let mut o = serde_json::Map::new();
        for (k, m) in SUMMARY_METRICS.iter().enumerate() {
            o.insert(m.to_string(), num(c.summary.values()[k]));
        }
        for m in hota {
            o.insert(m.to_string(), num(hota_value(c.hota.as_ref(), m)));
        }
        o.insert("best_threshold".into(), c.best.map_or(serde_json::Value::Null, |b| num(c.confidence[b])));
        classes.insert(c.class.name().to_string(), serde_json::Value::Object(o));
    }
    serde_json::json!({"overall": overall, "classes": classes, "config": r.config})
}
