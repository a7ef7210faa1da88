//! Helpers shared by the integration tests.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

pub fn golden(rel: &str) -> PathBuf {
    root().join("tests/golden").join(rel)
}

/// The synthetic KITTI-format case (labels, seqmap, tracker results), written into a temporary
/// folder by the seeded `scripts/kitti_synth_case.py`; its reference numbers are the goldens in
/// tests/golden/kitti-eval/synth/. Written at test time so that no KITTI-format label file is
/// committed.
pub fn kitti_synth_case() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let script = root().join("scripts/kitti_synth_case.py");
    let out = std::process::Command::new("python3").arg(&script).arg(dir.path()).output();
    let out = out.unwrap_or_else(|e| panic!("python3 {}: {e}", script.display()));
    assert!(out.status.success(), "{}: {}", script.display(), String::from_utf8_lossy(&out.stderr));
    dir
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
