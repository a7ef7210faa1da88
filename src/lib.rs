//! cbmot: the confidence-based 3D multi-object tracker of Benbarka, Schröder and Zell
//! ("Score refinement for confidence-based 3D multi-object tracking") as a visual debugger.
//!
//! Data flows one way: sources (`data`, `synth`) → the pure tracker core (`tracker`) → sinks
//! (writers, evaluation, recordings). The core does no I/O. `session` sits between the readers
//! and the commands: an input as plain values, read, cropped and evaluated for its failure
//! events, with typed errors; `cli` parses flags into it and prints (the Python package will
//! build the same values itself). Notes to the user go through `notes`.
//!
//! Comments cite the reference behaviour in docs/spec/ ("spec §5.4", "quirk Q4"): src/eval/ cites
//! nuscenes-eval.md, everything else tracker.md (docs/spec/README.md; tests/spec_citations.rs).

/// `eprintln!` for the whole crate (it shadows the standard one, textually, in every module
/// below): a note on a full or closed stderr is lost, not a panic ("failed printing to
/// stderr"). The exit code still tells a failure.
macro_rules! eprintln {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr(), $($t)*);
    }};
}

pub mod assignment;
pub mod cli;
pub mod data;
pub mod detections;
pub mod eval;
pub mod fusion;
pub mod geometry;
pub mod notes;
pub mod plot;
pub mod record;
pub mod score_map;
pub mod session;
pub mod stop;
pub mod sweep;
pub mod synth;
pub mod tracker;
