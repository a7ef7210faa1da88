//! Filled contour panels on a rectilinear grid (the paper's score-decay × max-age figures):
//! bilinear interpolation between the grid points, quantised into equal bands of one colour
//! scale shared by all panels, the evaluated points dotted and the best one marked.

use std::path::Path;

use plotters::prelude::*;
use plotters::style::colors::colormaps::{ColorMap, ViridisRGB};

use super::render;

/// One panel: values `z[iy][ix]` at (`xs[ix]`, `ys[iy]`); NaN where a point is missing.
pub struct Panel {
    pub title: String,
    pub z: Vec<Vec<f64>>,
    /// Grid indices (ix, iy) of the point to mark.
    pub best: Option<(usize, usize)>,
}

pub struct Contour<'a> {
    pub title: &'a str,
    pub x_label: &'a str,
    pub y_label: &'a str,
    pub xs: &'a [f64],
    pub ys: &'a [f64],
    pub panels: Vec<Panel>,
    /// Number of colour bands.
    pub bands: usize,
}

/// Bilinear value at (x, y) on the rectilinear grid; NaN if a corner is NaN.
fn bilinear(xs: &[f64], ys: &[f64], z: &[Vec<f64>], x: f64, y: f64) -> f64 {
    let cell = |v: &[f64], t: f64| {
        let k = v.partition_point(|&a| a <= t).clamp(1, v.len() - 1) - 1;
        let w = ((t - v[k]) / (v[k + 1] - v[k])).clamp(0.0, 1.0);
        (k, w)
    };
    let ((i, u), (j, w)) = (cell(xs, x), cell(ys, y));
    let (a, b, c, d) = (z[j][i], z[j][i + 1], z[j + 1][i], z[j + 1][i + 1]);
    (1.0 - w) * ((1.0 - u) * a + u * b) + w * ((1.0 - u) * c + u * d)
}

/// The band of `v` among `bands` equal bands over [lo, hi].
fn band(v: f64, lo: f64, hi: f64, bands: usize) -> usize {
    if hi <= lo {
        return 0;
    }
    (((v - lo) / (hi - lo) * bands as f64).floor() as usize).min(bands - 1)
}

fn band_color(k: usize, bands: usize) -> RGBColor {
    ViridisRGB.get_color_normalized(k as f64 + 0.5, 0.0, bands as f64)
}

/// Renders the panels side by side with a shared colour bar. Needs ≥ 2 values on each axis.
pub fn render_contours(path: &Path, c: &Contour) -> Result<(), String> {
    if c.xs.len() < 2 || c.ys.len() < 2 || c.panels.is_empty() {
        return Err("a contour plot needs at least two values on each axis".into());
    }
    let vals = c.panels.iter().flat_map(|p| p.z.iter().flatten()).copied().filter(|v| !v.is_nan());
    let (lo, hi) = vals.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    if !lo.is_finite() {
        return Err("no finite value to plot".into());
    }
    let (lo, hi) = if hi - lo < 1e-9 { (lo - 0.005, hi + 0.005) } else { (lo, hi) };
    let bands = c.bands.max(2);
    let n = c.panels.len();
    let (pw, ph) = (380u32, 400u32);
    let bar_w = 120u32;
    let size = (pw * n as u32 + bar_w, ph + 50);
    let (x0, x1) = (c.xs[0], c.xs[c.xs.len() - 1]);
    let (y0, y1) = (c.ys[0], c.ys[c.ys.len() - 1]);
    render(path, size, |root| {
        let e = |e: DrawingAreaErrorKind<_>| e.to_string();
        let (title, body) = root.split_vertically(50);
        title.draw(&Text::new(c.title.to_string(), (16, 12), ("sans-serif", 24).into_font())).map_err(e)?;
        let (panels, bar) = body.split_horizontally(pw * n as u32);
        for (area, p) in panels.split_evenly((1, n)).iter().zip(&c.panels) {
            let mut chart = ChartBuilder::on(area)
                .caption(&p.title, ("sans-serif", 18))
                .margin(10)
                .x_label_area_size(40)
                .y_label_area_size(44)
                .build_cartesian_2d(x0..x1, y0..y1)
                .map_err(e)?;
            // Fine cells, each filled with the band of its centre's interpolated value.
            let (nx, ny) = (160usize, 120usize);
            let cells = (0..ny).flat_map(|j| {
                (0..nx).filter_map(move |i| {
                    let xa = x0 + (x1 - x0) * i as f64 / nx as f64;
                    let xb = x0 + (x1 - x0) * (i + 1) as f64 / nx as f64;
                    let ya = y0 + (y1 - y0) * j as f64 / ny as f64;
                    let yb = y0 + (y1 - y0) * (j + 1) as f64 / ny as f64;
                    let v = bilinear(c.xs, c.ys, &p.z, (xa + xb) / 2.0, (ya + yb) / 2.0);
                    (!v.is_nan()).then(|| {
                        Rectangle::new([(xa, ya), (xb, yb)], band_color(band(v, lo, hi, bands), bands).filled())
                    })
                })
            });
            chart.draw_series(cells).map_err(e)?;
            chart
                .configure_mesh()
                .disable_mesh()
                .x_desc(c.x_label)
                .y_desc(c.y_label)
                .y_label_formatter(&|v| format!("{v:.0}"))
                .label_style(("sans-serif", 14))
                .axis_desc_style(("sans-serif", 15))
                .draw()
                .map_err(e)?;
            let pts = c.ys.iter().enumerate().flat_map(|(iy, &y)| {
                c.xs.iter().enumerate().filter(move |&(ix, _)| !p.z[iy][ix].is_nan()).map(move |(_, &x)| (x, y))
            });
            chart.draw_series(pts.map(|q| Circle::new(q, 2, BLACK.mix(0.6).filled()))).map_err(e)?;
            if let Some((ix, iy)) = p.best {
                let q = (c.xs[ix], c.ys[iy]);
                chart.draw_series([Circle::new(q, 8, WHITE.stroke_width(3))]).map_err(e)?;
                chart.draw_series([Cross::new(q, 6, RED.stroke_width(3))]).map_err(e)?;
            }
        }
        // The shared colour bar: one block per band, boundaries labelled.
        let (bx, by0, by1) = (16i32, 40i32, ph as i32 - 40);
        let h = (by1 - by0) as f64 / bands as f64;
        for k in 0..bands {
            let top = by1 - ((k + 1) as f64 * h).round() as i32;
            let bottom = by1 - (k as f64 * h).round() as i32;
            bar.draw(&Rectangle::new([(bx, top), (bx + 24, bottom)], band_color(k, bands).filled())).map_err(e)?;
        }
        for k in 0..=bands {
            let y = by1 - (k as f64 * h).round() as i32;
            let v = lo + (hi - lo) * k as f64 / bands as f64;
            bar.draw(&Text::new(format!("{v:.3}"), (bx + 30, y - 7), ("sans-serif", 13).into_font())).map_err(e)?;
        }
        bar.draw(&Text::new("red ×: best", (bx - 8, by1 + 16), ("sans-serif", 13).into_font())).map_err(e)?;
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bilinear_reproduces_grid_values_and_interpolates() {
        let (xs, ys) = ([0.0, 1.0, 3.0], [0.0, 2.0]);
        let z = vec![vec![0.0, 1.0, 3.0], vec![2.0, 3.0, 5.0]];
        assert_eq!(bilinear(&xs, &ys, &z, 1.0, 0.0), 1.0);
        assert_eq!(bilinear(&xs, &ys, &z, 3.0, 2.0), 5.0);
        assert_eq!(bilinear(&xs, &ys, &z, 2.0, 1.0), 3.0);
        assert_eq!(bilinear(&xs, &ys, &z, 0.5, 0.0), 0.5);
    }

    #[test]
    fn bands_cover_the_range() {
        assert_eq!(band(0.0, 0.0, 1.0, 10), 0);
        assert_eq!(band(1.0, 0.0, 1.0, 10), 9);
        assert_eq!(band(0.55, 0.0, 1.0, 10), 5);
    }
}
