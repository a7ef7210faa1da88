//! Typed errors of the input/output edge. Every message names the file, and where it applies
//! the sample token or record index and the field.

use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("{path}: {err}")]
    Io { path: PathBuf, err: std::io::Error },
    #[error("{path}:{line}:{column}: malformed JSON: {msg}")]
    Json { path: PathBuf, line: usize, column: usize, msg: String },
    #[error("{path}: {location}, field `{field}`: {msg}")]
    Field { path: PathBuf, location: String, field: String, msg: String },
    #[error("{path}: {msg}")]
    File { path: PathBuf, msg: String },
}

pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    pub fn io(path: &Path, source: std::io::Error) -> Self {
        Error::Io { path: path.to_owned(), err: source }
    }

    pub fn json(path: &Path, e: serde_json::Error) -> Self {
        // serde_json's message already ends with "at line L column C"; keep the text before it.
        let msg = e.to_string();
        let msg = match msg.rfind(" at line ") {
            Some(k) => msg[..k].to_string(),
            None => msg,
        };
        // A typed record's own duplicate check: said as the scan of every object says it.
        let msg = match msg.strip_prefix("duplicate field `").and_then(|m| m.strip_suffix('`')) {
            Some(key) => key_twice(key),
            None => msg,
        };
        Error::Json { path: path.to_owned(), line: e.line(), column: e.column(), msg }
    }

    pub fn field(path: &Path, location: impl Into<String>, field: &str, msg: impl Into<String>) -> Self {
        Error::Field { path: path.to_owned(), location: location.into(), field: field.to_string(), msg: msg.into() }
    }

    pub fn file(path: &Path, msg: impl Into<String>) -> Self {
        Error::File { path: path.to_owned(), msg: msg.into() }
    }
}

/// The message of a JSON object that names a key twice (issue 28, class 2).
pub fn key_twice(key: &str) -> String {
    format!("the key {key:?} is given twice in one object (each key once: which value would count?)")
}

/// Location text for a record of a results file.
pub fn record(token: &str, index: usize) -> String {
    format!("sample {token}, record {index}")
}
