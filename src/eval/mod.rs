//! Evaluation: a CLEAR-MOT accumulator shared by the benchmarks, and the nuScenes tracking
//! metrics identical to the official devkit, with per-frame failure events.

pub mod clear;
pub mod failures;
pub mod hota;
pub mod input;
pub mod kitti;
pub mod mot;
pub mod numeric;
pub mod nuscenes;
pub mod report;
pub mod waymo;
