//! `cbmot hota`: TrackEval's HOTA and Identity on a file of per-frame ids and similarities, the
//! `--hota-input` format (docs/spec/hota.md §7), from cbmot's evaluation or from anyone's own
//! 3D similarities.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;

use crate::session::hota::{evaluate_hota_file, hota_file_json, hota_file_table};

#[derive(Args, Debug)]
pub struct HotaArgs {
    /// The HOTA input: per class, each sequence's frames with their GT and tracker ids and the
    /// similarities (`pairs` of non-zero ones, or the whole `similarity` matrix), as `cbmot eval
    /// --hota-input` writes it.
    #[arg(long, value_name = "FILE")]
    pub input: PathBuf,
    /// Write the result as JSON: each class's HOTA, DetA, AssA, LocA, DetRe, DetPr, AssRe, AssPr
    /// (α-averaged), IDF1, IDR, IDP and the per-α curves, and the classes combined.
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Print the JSON instead of the table.
    #[arg(long)]
    pub json: bool,
}

pub fn run(a: HotaArgs) -> Result<()> {
    let out: Vec<(String, PathBuf)> = a.out.iter().map(|p| ("--out".to_string(), p.clone())).collect();
    super::eval::outputs_clear(&out)?;
    let input = crate::data::hota_input::read(&a.input)?;
    // Once more with the input known: the result may not replace it.
    super::eval::outputs_clear(&out)?;
    let r = evaluate_hota_file(input);
    let text = serde_json::to_string_pretty(&hota_file_json(&r))? + "\n";
    if let Some(p) = &a.out {
        crate::data::atomic::write_atomic(p, |w| w.write_all(text.as_bytes()))
            .map_err(|e| anyhow::anyhow!("--out {e}"))?;
    }
    if a.json {
        super::out::out!("{text}")?;
    } else {
        super::out::out!("{}", hota_file_table(&r))?;
    }
    if let Some(p) = &a.out {
        eprintln!("wrote {}", p.display());
    }
    Ok(())
}
