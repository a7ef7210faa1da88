//! The session layer's errors, typed so that a caller can tell the user's options from the
//! input's faults (the Python package raises `ValueError` for the first, `FileNotFoundError` or
//! `ValueError` for the second). Messages are the CLI's.

/// What went wrong.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file, record or field of the input (the readers' own errors).
    #[error(transparent)]
    Data(#[from] crate::data::Error),
    /// Options that do not go together, or a value out of range: the caller's to change.
    #[error("{0}")]
    Usage(String),
    /// A fault of the input found past the readers (a score map that does not fit it, a
    /// tracker configuration it cannot run).
    #[error("{0}")]
    Input(String),
    /// Writing the recording, or its interruption (Ctrl-C).
    #[error(transparent)]
    Recording(#[from] crate::record::frames::LoopError),
    /// `inner` with what was being done (`loading ground truth: …`).
    #[error("{context}: {inner}")]
    Context { context: String, inner: Box<Error> },
}

impl From<rerun::RecordingStreamError> for Error {
    fn from(e: rerun::RecordingStreamError) -> Error {
        Error::Recording(e.into())
    }
}

impl Error {
    /// The error without its context: what a caller maps to an exception type.
    pub fn root(&self) -> &Error {
        match self {
            Error::Context { inner, .. } => inner.root(),
            e => e,
        }
    }
}

pub type Result<T, E = Error> = std::result::Result<T, E>;

/// `anyhow::Context`'s two methods, for the session layer's errors.
pub trait Context<T> {
    fn context(self, context: impl std::fmt::Display) -> Result<T>;
    fn with_context<C: std::fmt::Display>(self, f: impl FnOnce() -> C) -> Result<T>;
}

impl<T, E: Into<Error>> Context<T> for std::result::Result<T, E> {
    fn context(self, context: impl std::fmt::Display) -> Result<T> {
        self.map_err(|e| Error::Context { context: context.to_string(), inner: Box::new(e.into()) })
    }
    fn with_context<C: std::fmt::Display>(self, f: impl FnOnce() -> C) -> Result<T> {
        self.map_err(|e| Error::Context { context: f().to_string(), inner: Box::new(e.into()) })
    }
}

impl<T> Context<T> for Option<T> {
    fn context(self, context: impl std::fmt::Display) -> Result<T> {
        self.ok_or_else(|| Error::Input(context.to_string()))
    }
    fn with_context<C: std::fmt::Display>(self, f: impl FnOnce() -> C) -> Result<T> {
        self.ok_or_else(|| Error::Input(f().to_string()))
    }
}

/// Returns an [`Error::Usage`] with a formatted message.
macro_rules! bail {
    ($($t:tt)*) => {
        return Err($crate::session::error::Error::Usage(format!($($t)*)))
    };
}
pub(crate) use bail;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_context_reads_as_anyhows_and_keeps_its_root() {
        let e: Result<()> = Err(Error::Usage("--scene x: no such scene".into()));
        let e = e.context("loading").unwrap_err();
        assert_eq!(e.to_string(), "loading: --scene x: no such scene");
        assert!(matches!(e.root(), Error::Usage(_)));
        let e = anyhow::Error::from(e);
        assert_eq!(format!("{e:#}"), "loading: --scene x: no such scene");
    }
}
