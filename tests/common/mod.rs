//! Helpers shared by the integration tests.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

pub fn golden(rel: &str) -> PathBuf {
    root().join("tests/golden").join(rel)
}

/// The licensed real data (../shared/data), when CBMOT_SHARED_DATA points at it.
pub fn shared_data() -> Option<PathBuf> {
    match std::env::var_os("CBMOT_SHARED_DATA") {
        Some(p) => {
            let p = PathBuf::from(p);
            assert!(p.is_dir(), "CBMOT_SHARED_DATA={} is not a folder", p.display());
            Some(p)
        }
        None => {
            eprintln!("skipped: CBMOT_SHARED_DATA is not set (licensed real data)");
            None
        }
    }
}

pub fn write(dir: &Path, name: &str, content: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, content).unwrap();
    p
}
