//! Rerun recordings: the tracker's step trace and the evaluation's failure events as entities
//! in 3D and as time series. The layout is in [`layout`] (and docs/recording.md); files are
//! written atomically: `OUT.rrd.partial`, renamed once the stream is closed and its footer written.

pub mod blueprint;
pub mod layout;
pub mod run;

use std::path::{Path, PathBuf};

use rerun::{RecordingStream, RecordingStreamBuilder};

pub use run::{FrameView, FusionView, RunRecorder};

/// The application id; blueprints bind to it.
pub const APP_ID: &str = "cbmot";

#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("{path}: {msg}")]
    File { path: PathBuf, msg: String },
    #[error("recording: {0}")]
    Stream(#[from] rerun::RecordingStreamError),
}

pub type Result<T> = std::result::Result<T, Error>;

/// An open recording. Dropped without [`Recording::finish`], it leaves no file behind.
pub struct Recording {
    rec: Option<RecordingStream>,
    target: Option<PathBuf>,
    partial: Option<PathBuf>,
}

fn partial_path(target: &Path) -> PathBuf {
    let mut s = target.as_os_str().to_owned();
    s.push(".partial");
    PathBuf::from(s)
}

impl Recording {
    /// A recording written to `target` (atomically), with an embedded blueprint.
    pub fn create(target: &Path, name: &str, blueprint: rerun::blueprint::Blueprint) -> Result<Self> {
        if let Some(dir) = target.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| Error::File { path: dir.to_owned(), msg: e.to_string() })?;
        }
        let partial = partial_path(target);
        let rec = RecordingStreamBuilder::new(APP_ID)
            .recording_name(name)
            // Ignore RERUN=off: the user asked for a file, an empty one would be a silent loss.
            .enabled(true)
            .with_blueprint(blueprint)
            .save(&partial)?;
        rec.set_log_time_enabled(false);
        Ok(Recording { rec: Some(rec), target: Some(target.to_owned()), partial: Some(partial) })
    }

    /// An in-memory recording (tests).
    pub fn memory(
        name: &str,
        blueprint: rerun::blueprint::Blueprint,
    ) -> Result<(Self, rerun::sink::MemorySinkStorage)> {
        let (rec, storage) = RecordingStreamBuilder::new(APP_ID)
            .recording_name(name)
            .enabled(true)
            .with_blueprint(blueprint)
            .memory()?;
        rec.set_log_time_enabled(false);
        Ok((Recording { rec: Some(rec), target: None, partial: None }, storage))
    }

    pub fn stream(&self) -> &RecordingStream {
        self.rec.as_ref().expect("stream open until finish")
    }

    /// Sets the `frame` and `time` timelines for what follows.
    pub fn set_time(&self, frame: i64, seconds: f64) {
        let r = self.stream();
        r.set_time_sequence("frame", frame);
        r.set_timestamp_secs_since_epoch("time", seconds);
    }

    /// The recording's bug-report metadata (`/__properties/cbmot`).
    pub fn properties(&self, markdown: &str) -> Result<()> {
        self.stream().send_property("cbmot", &rerun::TextDocument::from_markdown(markdown))?;
        Ok(())
    }

    /// Flushes, closes the stream (writing the footer) and moves the file into place.
    pub fn finish(mut self) -> Result<Option<PathBuf>> {
        let rec = self.rec.take().expect("stream open until finish");
        rec.flush_blocking()
            .map_err(|e| Error::File { path: self.partial.clone().unwrap_or_default(), msg: e.to_string() })?;
        drop(rec);
        match (self.partial.take(), self.target.take()) {
            (Some(p), Some(t)) => {
                let len = std::fs::metadata(&p).map(|m| m.len()).unwrap_or(0);
                if len == 0 {
                    return Err(Error::File { path: p, msg: "the recording stream wrote nothing".into() });
                }
                std::fs::rename(&p, &t).map_err(|e| Error::File { path: t.clone(), msg: e.to_string() })?;
                Ok(Some(t))
            }
            _ => Ok(None),
        }
    }
}

impl Drop for Recording {
    fn drop(&mut self) {
        if let Some(rec) = self.rec.take() {
            drop(rec);
            if let Some(p) = self.partial.take() {
                let _ = std::fs::remove_file(p);
            }
        }
    }
}
