//! The tracking-results writer (nuScenes submission format), atomic.

use std::path::Path;

use super::atomic::{write_atomic, AtomicFile};
use super::error::Result;
use super::results::{write_results, Meta, TrackingOut};
use crate::detections::Frame;
use crate::tracker::OutputBox;

/// Writes one entry per frame, in frame order, boxes in list order.
pub fn write_tracking(path: &Path, frames: &[Frame], outputs: &[Vec<OutputBox>], meta: Meta) -> Result<()> {
    let mut w = TrackingWriter::create(path, meta)?;
    for (f, out) in frames.iter().zip(outputs) {
        w.frame(&f.token, out)?;
    }
    w.finish()
}

pub fn write_tracking_to(
    w: &mut dyn std::io::Write,
    frames: &[Frame],
    outputs: &[Vec<OutputBox>],
    meta: Meta,
    float_ids: bool,
) -> std::io::Result<()> {
    let mut s = TrackingStream::new(meta);
    s.float_ids = float_ids;
    for (f, out) in frames.iter().zip(outputs) {
        s.frame(w, &f.token, out)?;
    }
    s.finish(w)
}

/// The submission format written frame by frame.
struct TrackingStream {
    meta: Meta,
    frames: usize,
    id: String,
    /// IDs as "3.0", as the reference's fusion writes them (spec §12 D4).
    float_ids: bool,
}

impl TrackingStream {
    fn new(meta: Meta) -> Self {
        TrackingStream { meta, frames: 0, id: String::with_capacity(12), float_ids: false }
    }

    fn frame(&mut self, w: &mut dyn std::io::Write, token: &str, out: &[OutputBox]) -> std::io::Result<()> {
        use std::fmt::Write as _;
        w.write_all(if self.frames == 0 { b"{\"results\": {" } else { b", " })?;
        self.frames += 1;
        serde_json::to_writer(&mut *w, token)?;
        w.write_all(b": [")?;
        for (n, b) in out.iter().enumerate() {
            if n > 0 {
                w.write_all(b", ")?;
            }
            self.id.clear();
            let _ = write!(self.id, "{}", b.id);
            if self.float_ids {
                self.id.push_str(".0");
            }
            serde_json::to_writer(&mut *w, &TrackingOut::new(token, &b.geom, &self.id, b.class, b.score))?;
        }
        w.write_all(b"]")
    }

    fn finish(self, w: &mut dyn std::io::Write) -> std::io::Result<()> {
        w.write_all(if self.frames == 0 { b"{\"results\": {}, \"meta\": " } else { b"}, \"meta\": " })?;
        serde_json::to_writer(&mut *w, &self.meta)?;
        w.write_all(b"}\n")
    }
}

/// A tracking-results file written frame by frame; it appears only on [`TrackingWriter::finish`].
pub struct TrackingWriter {
    file: AtomicFile,
    stream: TrackingStream,
}

impl TrackingWriter {
    pub fn create(path: &Path, meta: Meta) -> Result<Self> {
        Ok(TrackingWriter { file: AtomicFile::create(path)?, stream: TrackingStream::new(meta) })
    }

    /// Writes IDs as "3.0" (the reference's fusion output) instead of "3".
    pub fn float_ids(mut self, on: bool) -> Self {
        self.stream.float_ids = on;
        self
    }

    pub fn frame(&mut self, token: &str, out: &[OutputBox]) -> Result<()> {
        let r = self.stream.frame(self.file.writer(), token, out);
        r.map_err(|e| self.file.error(e))
    }

    pub fn finish(self) -> Result<()> {
        self.into_file()?.commit()
    }

    /// Ends the stream; the file is complete but not yet in place (it lands with a set).
    pub fn into_file(mut self) -> Result<AtomicFile> {
        let r = self.stream.finish(self.file.writer());
        r.map_err(|e| self.file.error(e))?;
        Ok(self.file)
    }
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
