//! The tracking-results writer (nuScenes submission format), atomic.

use std::path::Path;

use super::atomic::write_atomic;
use super::error::Result;
use super::results::{write_results, Meta, TrackingOut};
use crate::detections::Frame;
use crate::tracker::OutputBox;

/// Writes one entry per frame, in frame order, boxes in list order.
pub fn write_tracking(path: &Path, frames: &[Frame], outputs: &[Vec<OutputBox>], meta: Meta) -> Result<()> {
    write_atomic(path, |w| write_tracking_to(w, frames, outputs, meta))
}

pub fn write_tracking_to(
    w: &mut dyn std::io::Write,
    frames: &[Frame],
    outputs: &[Vec<OutputBox>],
    meta: Meta,
) -> std::io::Result<()> {
    use std::fmt::Write as _;
    let mut id = String::with_capacity(12);
    w.write_all(b"{\"results\": {")?;
    for (k, (f, out)) in frames.iter().zip(outputs).enumerate() {
        if k > 0 {
            w.write_all(b", ")?;
        }
        serde_json::to_writer(&mut *w, &f.token)?;
        w.write_all(b": [")?;
        for (n, b) in out.iter().enumerate() {
            if n > 0 {
                w.write_all(b", ")?;
            }
            id.clear();
            let _ = write!(id, "{}", b.id);
            serde_json::to_writer(&mut *w, &TrackingOut::new(&f.token, &b.geom, &id, b.class, b.score))?;
        }
        w.write_all(b"]")?;
    }
    w.write_all(b"}, \"meta\": ")?;
    serde_json::to_writer(&mut *w, &meta)?;
    w.write_all(b"}\n")
}

/// Writes detections back as a detection results file (extras carried through).
pub fn write_detections(path: &Path, frames: &[Frame], meta: &serde_json::Value) -> Result<()> {
    use super::results::DetectionOut;
    write_atomic(path, |w| {
        write_results(
            w,
            frames
                .iter()
                .map(|f| (f.token.as_str(), f.detections.iter().map(|d| DetectionOut { token: &f.token, det: d }))),
            meta,
        )
    })
}
