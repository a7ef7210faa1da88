//! PNG plots: the evaluation's per-class curves (MOTA, MOTAR and recall against the score
//! threshold). Text is drawn with the bundled DejaVu Sans, so no system font is needed.

pub mod contour;

use std::path::{Path, PathBuf};
use std::sync::Once;

use plotters::prelude::*;
use plotters::style::FontStyle;

use crate::eval::nuscenes::{EvalResult, THRESHOLD_METRICS};

static FONT: &[u8] = include_bytes!("fonts/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

fn register_font() {
    REGISTER.call_once(|| {
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// The drawing area of one figure.
type Area<'a> = DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>;

/// Renders to `path` atomically (temporary file, then rename).
fn render(path: &Path, size: (u32, u32), draw: impl FnOnce(&Area) -> Result<(), String>) -> Result<(), String> {
    let file = crate::data::atomic::AtomicFile::create(path).map_err(|e| e.to_string())?;
    draw_png(file.temp_path(), path, size, draw)?;
    file.commit().map_err(|e| e.to_string())
}

/// Draws a PNG into `temp` (the temporary file of `shown`, the name errors give).
fn draw_png(
    temp: &Path,
    shown: &Path,
    size: (u32, u32),
    draw: impl FnOnce(&Area) -> Result<(), String>,
) -> Result<(), String> {
    register_font();
    let root = BitMapBackend::new(temp, size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    draw(&root)?;
    // The caller names the file; plotters' error wraps the I/O error three deep, so a full disk
    // is said as the file system says it (issue 28: the path twice, then a Debug chain).
    root.present().map_err(|e| match crate::data::atomic::probe_space(shown) {
        Some(io) => io.to_string(),
        None => format!("writing the PNG failed: {e}"),
    })
}

/// The file of a class's curves in the plots folder.
pub fn curve_file(dir: &Path, class: crate::detections::Class) -> PathBuf {
    dir.join(format!("{}.png", class.name()))
}

/// One PNG per class with GT: MOTA, MOTAR and recall over the score threshold, the best-MOTA
/// threshold marked, added to `set` (they land with the command's other outputs, or none of
/// them do). Returns the files written.
pub fn eval_curves(
    dir: &Path,
    r: &EvalResult,
    set: &mut crate::data::atomic::OutputSet,
) -> Result<Vec<PathBuf>, String> {
    set.create_dir(dir).map_err(|e| e.to_string())?;
    let idx = |m: &str| THRESHOLD_METRICS.iter().position(|x| *x == m).expect("metric");
    let mut written = Vec::new();
    for c in &r.classes {
        let pts = |m: &str| -> Vec<(f64, f64)> {
            (0..40)
                .filter(|&i| !c.confidence[i].is_nan() && !c.arrays[idx(m)][i].is_nan())
                .map(|i| (c.confidence[i], c.arrays[idx(m)][i]))
                .collect()
        };
        let (mota, motar, recall) = (pts("mota"), pts("motar"), pts("recall"));
        if mota.is_empty() {
            continue;
        }
        let (mut lo, mut hi) =
            mota.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p.0), b.max(p.0)));
        if hi - lo < 1e-6 {
            lo -= 0.05;
            hi += 0.05;
        }
        let path = curve_file(dir, c.class);
        let amota = c.summary.amota;
        let draw = |root: &Area| {
            let mut chart = ChartBuilder::on(root)
                .caption(format!("{}: AMOTA {:.3}", c.class.name(), amota), ("sans-serif", 26))
                .margin(16)
                .x_label_area_size(48)
                .y_label_area_size(56)
                .build_cartesian_2d(lo..hi, 0.0f64..1.02)
                .map_err(|e| e.to_string())?;
            chart
                .configure_mesh()
                .x_desc("score threshold")
                .y_desc("value")
                .label_style(("sans-serif", 16))
                .axis_desc_style(("sans-serif", 18))
                .draw()
                .map_err(|e| e.to_string())?;
            for (data, name, color) in [(&mota, "MOTA", BLUE), (&motar, "MOTAR", RED), (&recall, "recall", GREEN)] {
                chart
                    .draw_series(LineSeries::new(data.iter().copied(), color.stroke_width(2)))
                    .map_err(|e| e.to_string())?
                    .label(name)
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
                chart
                    .draw_series(data.iter().map(|&p| Circle::new(p, 3, color.filled())))
                    .map_err(|e| e.to_string())?;
            }
            if let Some(b) = c.best {
                let t = c.confidence[b];
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        vec![(t, 0.0), (t, 1.02)],
                        BLACK.mix(0.5).stroke_width(1),
                    )))
                    .map_err(|e| e.to_string())?
                    .label(format!("best MOTA at {t:.3}"))
                    .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.mix(0.5)));
            }
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::LowerLeft)
                .label_font(("sans-serif", 16))
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK.mix(0.3))
                .draw()
                .map_err(|e| e.to_string())
        };
        set.write_path(&path, |temp| draw_png(temp, &path, (900, 600), draw).map(|()| true))
            .map_err(|e| e.to_string())?;
        written.push(path);
    }
    Ok(written)
}
