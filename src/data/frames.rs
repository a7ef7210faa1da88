//! Frame order: a frames file (the reference's `frames_meta.json`) or a nuScenes dataroot, and
//! the assembly of frames with their detections.

use std::collections::HashSet;
use std::path::Path;

use serde::Deserialize;

use super::error::{Error, Result};
use super::results::DetectionSet;
use crate::detections::{Detection, Frame};

/// A frame of the order, before detections are attached.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrameMeta {
    pub token: String,
    /// Seconds.
    pub timestamp: f64,
    pub first: bool,
    /// Scene name when known (not part of the reference's file).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scene: Option<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FramesFile {
    frames: Vec<FrameMeta>,
}

/// Reads a frames file `{"frames": [{"token", "timestamp", "first"}]}` and checks it.
pub fn read_frames_file(path: &Path) -> Result<Vec<FrameMeta>> {
    let bytes = super::read::read_input(path, super::read::Kind::Json)?;
    let f: FramesFile = serde_json::from_slice(&bytes)
        .map_err(|e| frame_field_error(path, &bytes).unwrap_or_else(|| Error::json(path, e)))?;
    super::read::unique_keys(path, &bytes)?;
    let mut frames = f.frames;
    let mut k = 0;
    for f in frames.iter_mut() {
        if f.first {
            k += 1;
        }
        if f.scene.is_none() {
            f.scene = Some(format!("scene-{}", k.max(1) - 1));
        }
    }
    check_order(path, &frames)?;
    Ok(frames)
}

/// Whether a JSON value has a field's type.
type IsType = fn(&serde_json::Value) -> bool;

/// For a frames file serde refused: the first frame whose `token`, `timestamp` or `first` has
/// the wrong type, named by index, token and field (serde's own message gives only a column).
/// None when the fault is elsewhere (the JSON itself, the top level).
fn frame_field_error(path: &Path, bytes: &[u8]) -> Option<Error> {
    let v: serde_json::Value = serde_json::from_slice(bytes).ok()?;
    let frames = v.get("frames")?.as_array()?;
    for (i, f) in frames.iter().enumerate() {
        let token = f.get("token").and_then(|t| t.as_str()).unwrap_or("?");
        let loc = format!("frame {i} (token {token})");
        let wants: [(&str, &str, IsType); 3] = [
            ("token", "a string", |x| x.is_string()),
            ("timestamp", "a number (seconds)", |x| x.is_number()),
            ("first", "true or false", |x| x.is_boolean()),
        ];
        for (field, what, ok) in wants {
            match f.get(field) {
                None => return Some(Error::field(path, loc, field, "missing")),
                Some(x) if !ok(x) => return Some(Error::field(path, loc, field, format!("expected {what}, got {x}"))),
                _ => {}
            }
        }
    }
    None
}

/// The latest timestamp a frame may have, in seconds (the year ~5100).
pub const MAX_TIMESTAMP_S: f64 = 1e11;

/// The checks every frame order must pass (spec §2, §13).
pub fn check_order(path: &Path, frames: &[FrameMeta]) -> Result<()> {
    let mut seen = HashSet::with_capacity(frames.len());
    for (i, f) in frames.iter().enumerate() {
        let loc = || format!("frame {i} (token {})", f.token);
        if i == 0 && !f.first {
            return Err(Error::field(path, loc(), "first", "the first frame must start a scene (first: true)"));
        }
        if !f.timestamp.is_finite() {
            return Err(Error::field(path, loc(), "timestamp", "not a finite number"));
        }
        // Seconds since 1970 (or since a log's start): none is negative or past the year 5000
        // (issue 28, class 2: 1e300 was tracked, and changed the tracking; -1 was accepted).
        if !(0.0..=MAX_TIMESTAMP_S).contains(&f.timestamp) {
            let t = crate::tracker::params::number_text(f.timestamp);
            return Err(Error::field(
                path,
                loc(),
                "timestamp",
                format!("{t} s is outside [0, {MAX_TIMESTAMP_S:e}] (seconds since 1970)"),
            ));
        }
        if !seen.insert(f.token.as_str()) {
            return Err(Error::field(path, loc(), "token", "duplicate frame token"));
        }
        if i > 0 && !f.first && f.timestamp < frames[i - 1].timestamp {
            return Err(Error::field(
                path,
                loc(),
                "timestamp",
                format!(
                    "goes backwards inside a scene ({} after {})",
                    f.timestamp,
                    crate::tracker::params::number_text(frames[i - 1].timestamp)
                ),
            ));
        }
    }
    Ok(())
}

/// What to do with a frame that has no entry in the results file.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum MissingFrames {
    /// It is an error (the default: a missing frame is usually a wrong file or split).
    #[default]
    Error,
    /// Treat it as a frame with no detections (which wipes the tracklets, spec §5.1).
    Empty,
}

/// Attaches detections to the frame order. Every results token must be a frame, and every frame
/// must have results unless `missing` says otherwise.
pub fn assemble(
    dets_path: &Path,
    order: Vec<FrameMeta>,
    mut dets: DetectionSet,
    missing: MissingFrames,
) -> Result<Vec<Frame>> {
    let frame_tokens: HashSet<&str> = order.iter().map(|f| f.token.as_str()).collect();
    if let Some((tok, _, _)) = dets.samples.iter().find(|(t, _, _)| !frame_tokens.contains(t.as_str())) {
        return Err(Error::file(
            dets_path,
            format!("sample token {tok} has results but is not in the frame list (wrong split or frames file?)"),
        ));
    }
    let mut frames = Vec::with_capacity(order.len());
    for (i, m) in order.into_iter().enumerate() {
        let (detections, skipped): (Vec<Detection>, usize) = match dets.index.get(&m.token) {
            Some(&k) => {
                let (_, d, s) = &mut dets.samples[k];
                (std::mem::take(d), *s)
            }
            None if missing == MissingFrames::Empty => (Vec::new(), 0),
            None => {
                return Err(Error::file(
                    dets_path,
                    format!(
                        "frame {i} (sample token {}) has no entry in the results; pass --missing-frames-empty to treat such frames as empty",
                        m.token
                    ),
                ))
            }
        };
        frames.push(Frame {
            token: m.token,
            timestamp: m.timestamp,
            first: m.first,
            scene: m.scene.unwrap_or_default(),
            detections,
            skipped_unknown: skipped,
        });
    }
    Ok(frames)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fm(token: &str, ts: f64, first: bool) -> FrameMeta {
        FrameMeta { token: token.into(), timestamp: ts, first, scene: None }
    }

    #[test]
    fn order_checks() {
        let p = Path::new("frames.json");
        assert!(check_order(p, &[fm("a", 0.0, true), fm("b", 0.5, false)]).is_ok());
        let e = check_order(p, &[fm("a", 0.0, false)]).unwrap_err().to_string();
        assert!(e.contains("field `first`"), "{e}");
        let e = check_order(p, &[fm("a", 0.0, true), fm("a", 0.5, false)]).unwrap_err().to_string();
        assert!(e.contains("duplicate frame token"), "{e}");
        let e = check_order(p, &[fm("a", 1.0, true), fm("b", 0.5, false)]).unwrap_err().to_string();
        assert!(e.contains("goes backwards"), "{e}");
        // A new scene may start earlier in time.
        assert!(check_order(p, &[fm("a", 1.0, true), fm("b", 0.5, true)]).is_ok());
    }
}
