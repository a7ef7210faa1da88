//! Camera tracklets for the late fusion: a tracking-results file aligned with the frame order.

use std::collections::HashSet;
use std::path::Path;

use super::error::{record, Error, Result};
use super::results::read_tracking;
use crate::detections::{Class, Frame};
use crate::fusion::CameraBox;

/// Camera tracklets per frame (same order as `frames`), and warnings about tokens.
pub struct CameraInput {
    pub frames: Vec<Vec<CameraBox>>,
    pub warnings: Vec<String>,
}

/// Reads a camera tracklet file (nuScenes tracking-results layout, integer `tracking_id` ≥ 1).
/// A frame missing from the file has no camera tracklets; tokens not in the frame order are
/// ignored; both are reported as warnings.
pub fn read_camera(path: &Path, frames: &[Frame]) -> Result<CameraInput> {
    read_camera_of(path, frames, &HashSet::new())
}

/// [`read_camera`] for a crop of the input: `elsewhere` holds the tokens of the input's frames
/// left out of `frames` (other scenes), whose entries are ignored without a warning.
pub fn read_camera_of(path: &Path, frames: &[Frame], elsewhere: &HashSet<String>) -> Result<CameraInput> {
    let set = read_tracking(path)?;
    let mut out = Vec::with_capacity(frames.len());
    let mut missing = 0usize;
    let mut used = HashSet::new();
    for f in frames {
        let Some(&k) = set.index.get(&f.token) else {
            missing += 1;
            out.push(Vec::new());
            continue;
        };
        used.insert(k);
        let (token, boxes) = &set.samples[k];
        let mut v: Vec<CameraBox> = Vec::with_capacity(boxes.len());
        for (i, b) in boxes.iter().enumerate() {
            let id = parse_id(&b.id).map_err(|m| Error::field(path, record(token, i), "tracking_id", m))?;
            // One tracklet, one box per frame: the fusion binds a camera ID to one LIDAR
            // tracklet (issue 28, class 2: a second box of an ID was fused as well).
            if let Some(first) = v.iter().position(|c| c.id == id) {
                let msg = format!("ID {id} is given twice in this sample (records {first} and {i})");
                return Err(Error::field(path, record(token, i), "tracking_id", msg));
            }
            let out_class = match &b.detection_name {
                None => b.class,
                Some(n) => Class::from_name(n).ok_or_else(|| {
                    Error::field(path, record(token, i), "detection_name", format!("unknown class {n:?}"))
                })?,
            };
            v.push(CameraBox { id, class: b.class, out_class, score: b.score, geom: b.geom });
        }
        out.push(v);
    }
    let mut warnings = Vec::new();
    if missing > 0 {
        let (frames, have) = if missing == 1 { ("frame", "has") } else { ("frames", "have") };
        warnings.push(format!("{}: {missing} {frames} {have} no entry (no camera tracklets there)", path.display()));
    }
    let extra = (0..set.samples.len()).filter(|k| !used.contains(k) && !elsewhere.contains(&set.samples[*k].0)).count();
    if extra > 0 {
        let (tokens, are) = if extra == 1 { ("token", "is") } else { ("tokens", "are") };
        warnings.push(format!("{}: {extra} sample {tokens} {are} not in the frame order (ignored)", path.display()));
    }
    Ok(CameraInput { frames: out, warnings })
}

/// Camera IDs are integers ≥ 1 (the reference treats −1 as an ID it already knows).
fn parse_id(s: &str) -> std::result::Result<u64, String> {
    match s.parse::<i64>() {
        Ok(v) if v >= 1 => Ok(v as u64),
        Ok(v) => Err(format!("camera tracklet IDs must be integers ≥ 1, got {v}")),
        Err(_) => Err(format!("camera tracklet IDs must be integers ≥ 1, got {s:?}")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Issue 28, class 2: one camera ID, two boxes in one frame (fused twice before).
    #[test]
    fn an_id_twice_in_a_frame_is_an_error() {
        let b = |id: &str| {
            format!(
                r#"{{"sample_token": "t", "translation": [1, 2, 0], "size": [4, 2, 1.5], "rotation": [1, 0, 0, 0],
                "velocity": [0, 0], "tracking_id": "{id}", "tracking_name": "car", "tracking_score": 0.5}}"#
            )
        };
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("cam.json");
        let frame = Frame {
            token: "t".into(),
            timestamp: 0.0,
            first: true,
            scene: "s".into(),
            detections: Vec::new(),
            skipped_unknown: 0,
        };
        let file = |boxes: &[String]| format!(r#"{{"results": {{"t": [{}]}}}}"#, boxes.join(", "));
        std::fs::write(&p, file(&[b("1"), b("2")])).unwrap();
        assert_eq!(read_camera(&p, std::slice::from_ref(&frame)).unwrap().frames[0].len(), 2);
        std::fs::write(&p, file(&[b("1"), b("2"), b("1")])).unwrap();
        let e = read_camera(&p, &[frame]).err().unwrap().to_string();
        assert!(
            e.ends_with(
                "sample t, record 2, field `tracking_id`: ID 1 is given twice in this sample (records 0 and 2)"
            ),
            "{e}"
        );
    }

    #[test]
    fn ids() {
        assert_eq!(parse_id("7"), Ok(7));
        assert!(parse_id("-1").unwrap_err().contains("≥ 1"));
        assert!(parse_id("0").is_err());
        assert!(parse_id("a7").is_err());
    }
}
