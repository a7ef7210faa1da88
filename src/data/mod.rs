//! Readers and writers at the edge: nuScenes results and tables, frames files; typed errors
//! carrying file, token and field.

pub mod atomic;
pub mod camera;
pub mod decisions;
pub mod defaults;
pub mod error;
pub mod frames;
pub mod given;
pub mod hota_input;
pub mod input;
pub mod kitti;
pub mod nuscenes;
pub mod output;
pub mod read;
pub mod results;
pub mod sensors;
pub mod waymo;

pub use error::{Error, Result};
