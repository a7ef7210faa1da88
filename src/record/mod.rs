//! Rerun recordings: the tracker's step trace and the evaluation's failure events as entities
//! in 3D and as time series. The layout is in [`layout`] (and docs/recording.md); files are
//! written atomically through [`crate::data::atomic`] (a unique hidden temporary file beside the
//! target, renamed once the stream is closed and its footer written).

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
    /// The output file (None in memory); the stream writes to its temporary path.
    file: Option<crate::data::atomic::AtomicFile>,
}

fn file_error(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::File { path: path.to_owned(), msg: e.to_string() }
}

impl Recording {
    /// A recording written to `target` (atomically), with an embedded blueprint.
    pub fn create(target: &Path, name: &str, blueprint: rerun::blueprint::Blueprint) -> Result<Self> {
        let file = crate::data::atomic::AtomicFile::create(target).map_err(|e| Error::File {
            path: target.to_owned(),
            msg: e.to_string().trim_start_matches(&format!("{}: ", target.display())).to_string(),
        })?;
        let partial = file.temp_path().to_owned();
        let rec = RecordingStreamBuilder::new(APP_ID)
            .recording_name(name)
            // Ignore RERUN=off: the user asked for a file, an empty one would be a silent loss.
            .enabled(true)
            .with_blueprint(blueprint)
            .save(&partial)?;
        rec.set_log_time_enabled(false);
        Ok(Recording { rec: Some(rec), file: Some(file) })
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
        Ok((Recording { rec: Some(rec), file: None }, storage))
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
        let flushed = rec.flush_blocking();
        drop(rec);
        let Some(file) = self.file.take() else {
            return flushed.map(|_| None).map_err(|e| Error::File { path: PathBuf::new(), msg: e.to_string() });
        };
        let target = file.path().to_owned();
        if let Err(e) = flushed {
            // The file sink reports a failed write as its thread ending; say why if we can.
            let why = crate::data::atomic::probe_space(&target)
                .map_or(e.to_string(), |io| format!("{io} (the recording stream stopped: {e})"));
            return Err(file_error(&target, format!("writing the recording failed: {why}")));
        }
        if !file.is_direct() {
            let len = std::fs::metadata(file.temp_path()).map(|m| m.len()).unwrap_or(0);
            if len == 0 {
                return Err(file_error(&target, "the recording stream wrote nothing"));
            }
        }
        file.commit()
            .map_err(|e| file_error(&target, e.to_string().trim_start_matches(&format!("{}: ", target.display()))))?;
        Ok(Some(target))
    }
}

impl Drop for Recording {
    fn drop(&mut self) {
        if let Some(rec) = self.rec.take() {
            drop(rec);
            // Dropping the uncommitted file removes its temporary file.
            self.file.take();
        }
    }
}
