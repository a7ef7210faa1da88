//! `cbmot score-map`: fits a quantile score map on a split's raw detection scores.

use std::path::PathBuf;

use anyhow::{bail, Result};
use clap::Args;

use super::args::InputArgs;
use crate::score_map::ScoreMap;

// The map is fitted on raw scores: the two flags that change them are refused, so not listed.
#[derive(Args, Debug)]
// Negative numbers are values, so that a value out of range gets its range in the message.
#[command(allow_negative_numbers = true)]
#[command(mut_arg("score_transform", |a| a.hide(true)), mut_arg("score_map", |a| a.hide(true)))]
pub struct ScoreMapArgs {
    #[command(flatten)]
    pub input: InputArgs,
    /// The map file to write (JSON), for `--score-map` of the other commands.
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
}

pub fn run(a: ScoreMapArgs) -> Result<()> {
    if a.input.score_map.is_some() || a.input.score_transform.is_some() {
        bail!("score-map fits on the raw scores: drop --score-map and --score-transform");
    }
    let out = vec![("--out".to_string(), a.out.clone())];
    super::eval::outputs_clear(&out)?;
    let frames = a.input.load_raw()?.frames;
    // Once more with the inputs known: the map may not replace one of them.
    super::eval::outputs_clear(&out)?;
    let fitted_on = match &a.input.kitti {
        Some(_) => format!("kitti {}", a.input.kitti_split),
        None => a.input.spec()?.detections.display().to_string(),
    };
    let map = ScoreMap::fit(&frames, &a.input.detector()?, &fitted_on);
    if map.classes.is_empty() {
        bail!("no detections to fit a score map on");
    }
    let text = serde_json::to_string_pretty(&map)? + "\n";
    crate::data::atomic::write_atomic(&a.out, |w| w.write_all(text.as_bytes()))?;
    for c in &map.classes {
        let q = &c.quantiles;
        eprintln!(
            "{}: {} detections, median {:.4}, 10 % {:.4}, 90 % {:.4}",
            c.class.name(),
            c.detections,
            q[q.len() / 2],
            q[q.len() / 10],
            q[q.len() * 9 / 10]
        );
    }
    eprintln!("wrote {}", a.out.display());
    Ok(())
}
