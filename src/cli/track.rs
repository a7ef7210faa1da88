//! `cbmot track`: detections in, nuScenes tracking results out.

use std::collections::HashSet;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::Result;
use clap::Args;

use super::args::{InputArgs, TrackerArgs};
use crate::data::output::write_tracking;
use crate::data::results::Meta;
use crate::tracker::{FrameInput, Preset, Tracker};

#[derive(Args, Debug)]
pub struct TrackArgs {
    #[command(flatten)]
    pub input: InputArgs,
    #[command(flatten)]
    pub tracker: TrackerArgs,
    /// Output tracking results (nuScenes submission format).
    #[arg(long, default_value = "tracks.json")]
    pub out: PathBuf,
    /// Print the effective tracker configuration as JSON and exit.
    #[arg(long)]
    pub print_config: bool,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
}

pub fn run(a: TrackArgs) -> Result<()> {
    let cfg = a.tracker.config(Preset::Cbmot)?;
    if a.print_config {
        println!("{}", serde_json::to_string_pretty(&cfg)?);
        return Ok(());
    }
    let t0 = Instant::now();
    let input = a.input.spec()?.load()?;
    for (name, n) in &input.skipped_classes {
        eprintln!("skipped {n} boxes of unknown class {name:?}");
    }
    let frames = input.frames;
    let bar = super::progress(frames.len() as u64, a.quiet, "tracking");
    let mut tracker = Tracker::new(cfg);
    let mut outputs = Vec::with_capacity(frames.len());
    // Distinct written IDs, counted per scene (IDs restart in every scene).
    let (mut written_ids, mut scene_ids) = (0usize, HashSet::new());
    for (i, f) in frames.iter().enumerate() {
        if f.first {
            written_ids += scene_ids.len();
            scene_ids.clear();
        }
        let out = tracker.step(FrameInput::from_frame(i, f), None);
        scene_ids.extend(out.iter().map(|b| b.id));
        outputs.push(out);
        if i % 64 == 0 {
            bar.set_position(i as u64);
        }
    }
    written_ids += scene_ids.len();
    bar.finish_and_clear();
    write_tracking(&a.out, &frames, &outputs, Meta::lidar(false))?;
    let n_det: usize = frames.iter().map(|f| f.detections.len()).sum();
    let n_box: usize = outputs.iter().map(|o| o.len()).sum();
    eprintln!(
        "{} frames, {} detections, {} tracklets born, {} IDs written, {} boxes, {:.2} s → {}",
        frames.len(),
        n_det,
        tracker.births(),
        written_ids,
        n_box,
        t0.elapsed().as_secs_f64(),
        a.out.display()
    );
    Ok(())
}
