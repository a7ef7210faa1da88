//! What `cbmot hota` runs: TrackEval's HOTA and Identity on a HOTA input file (docs/spec/hota.md
//! §7), per class and combined, with its table and its JSON. The classes of one IoU threshold
//! (KITTI's rows) are combined together; without IoU thresholds, all of them.

use std::fmt::Write as _;

use crate::data::hota_input::HotaInput;
use crate::eval::hota::{json_number, ClassHota, ClassSequences, HotaTable, KEYS};

/// The result of one input file: the similarity named in it, the identity threshold, and one
/// table per IoU threshold (one table when the file has none).
#[derive(Clone, Debug)]
pub struct HotaFileResult {
    pub similarity: Option<String>,
    pub identity_threshold: f64,
    pub tables: Vec<(Option<f64>, HotaTable)>,
}

/// Evaluates every class of `input`, its sequences in parallel.
pub fn evaluate_hota_file(input: HotaInput) -> HotaFileResult {
    let mut groups: Vec<(Option<f64>, Vec<ClassSequences>)> = Vec::new();
    for c in input.classes {
        let row = (c.class, c.threshold.unwrap_or(f64::NAN), c.sequences);
        match groups.iter_mut().find(|g| g.0 == c.iou_threshold) {
            Some(g) => g.1.push(row),
            None => groups.push((c.iou_threshold, vec![row])),
        }
    }
    let tables = groups
        .into_iter()
        .map(|(iou, rows)| (iou, HotaTable::of_classes(rows, input.identity_threshold, true)))
        .collect();
    HotaFileResult { similarity: input.similarity, identity_threshold: input.identity_threshold, tables }
}

/// The result as JSON: each class's [`KEYS`], per-α curves and identity counts (TrackEval's
/// fields), then the combinations; `iou_threshold` where the file gives one.
pub fn hota_file_json(r: &HotaFileResult) -> serde_json::Value {
    let with_iou = |mut v: serde_json::Value, iou: Option<f64>| {
        if let (Some(iou), Some(o)) = (iou, v.as_object_mut()) {
            o.insert("iou_threshold".into(), serde_json::json!(iou));
        }
        v
    };
    let mut classes = Vec::new();
    let mut combined = Vec::new();
    for (iou, t) in &r.tables {
        for (name, c) in &t.classes {
            let row = serde_json::json!({
                "class": name,
                "threshold": json_number(c.threshold),
                "metrics": metrics(c),
                "curves": serde_json::to_value(&c.hota).expect("HOTA fields serialize"),
                "identity": serde_json::to_value(&c.identity).expect("identity fields serialize"),
            });
            classes.push(with_iou(row, *iou));
        }
        let row = serde_json::json!({
            "class_averaged": metrics(&t.class_averaged),
            "detection_averaged": metrics(&t.detection_averaged),
        });
        combined.push(with_iou(row, *iou));
    }
    serde_json::json!({
        "similarity": r.similarity,
        "identity_threshold": r.identity_threshold,
        "classes": classes,
        "combined": combined,
    })
}

/// The [`KEYS`] of a class or a combination (its threshold is said beside it, where it has one).
fn metrics(c: &ClassHota) -> serde_json::Value {
    let mut v = c.to_json(false);
    if let Some(o) = v.as_object_mut() {
        o.remove("threshold");
    }
    v
}

/// A name from the file as the table shows it: control characters escaped (an ESC would drive
/// the terminal, a newline forge a row), at most `max` characters.
fn printable(name: &str, max: usize) -> String {
    let escaped: String =
        name.chars().flat_map(|c| if c.is_control() { c.escape_default().collect() } else { vec![c] }).collect();
    match escaped.char_indices().nth(max) {
        None => escaped,
        Some((at, _)) => format!("{}…", &escaped[..at]),
    }
}

/// The readable table: every key per class, its threshold, and the two combinations.
pub fn hota_file_table(r: &HotaFileResult) -> String {
    let fmt = |v: f64| if v.is_nan() { "-".to_string() } else { format!("{v:.3}") };
    let mut s = format!(
        "HOTA and identity (TrackEval's; similarity {}; identity threshold {})\n",
        r.similarity.as_deref().map_or("not named in the file".to_string(), |s| printable(s, 200)),
        r.identity_threshold
    );
    let iou = r.tables.iter().any(|t| t.0.is_some());
    let _ = write!(s, "{:<14}", "class");
    if iou {
        let _ = write!(s, "{:>6}", "IOU");
    }
    for k in KEYS {
        let _ = write!(s, "{:>7}", k.to_uppercase());
    }
    let _ = writeln!(s, "{:>11}", "THRESHOLD");
    for (th, t) in &r.tables {
        let rows = t.classes.iter().map(|(n, c)| (printable(n, 40), c, fmt(c.threshold)));
        let combined = [("class avg", &t.class_averaged), ("det avg", &t.detection_averaged)];
        for (name, c, threshold) in rows.chain(combined.map(|(n, c)| (n.to_string(), c, String::new()))) {
            let _ = write!(s, "{name:<14}");
            if iou {
                let _ = write!(s, "{:>6}", th.map_or("-".to_string(), |v| format!("{v}")));
            }
            for k in KEYS {
                let _ = write!(s, "{:>7}", fmt(c.value(k)));
            }
            let _ = write!(s, "{threshold:>11}");
            // The combinations' THRESHOLD cell is empty: no trailing spaces.
            s.truncate(s.trim_end().len());
            s.push('\n');
        }
    }
    s
}
