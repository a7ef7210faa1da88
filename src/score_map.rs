//! Score maps: detector scores onto [0, 1] for the paper's score update functions, keeping the
//! detector's ranking. The quantile map sends a raw score to the fraction of the fitting
//! split's detections of its class scoring at most as high (the empirical CDF, interpolated
//! between stored quantiles): uniform on the fitting split, so confident detections stay apart
//! where the sigmoid squeezes them against 1.

use serde::{Deserialize, Serialize};

use crate::detections::{Class, Frame};

/// Quantile levels stored per class: 0, 1/(N−1), …, 1.
pub const LEVELS: usize = 1001;
/// The `format` field of a score map file.
pub const FORMAT: &str = "cbmot-score-map";

/// A fitted quantile map, as its JSON file holds it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScoreMap {
    /// Always [`FORMAT`].
    pub format: String,
    /// The detector whose scores it was fitted on (`--kitti-detector`, or the detection file).
    pub detector: String,
    /// What it was fitted on, for people (e.g. `kitti train`).
    pub fitted_on: String,
    /// Per class: the raw-score quantiles at the [`LEVELS`] levels, non-decreasing, and the
    /// number of detections they come from.
    pub classes: Vec<ClassQuantiles>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClassQuantiles {
    pub class: Class,
    pub detections: usize,
    pub quantiles: Vec<f64>,
}

impl ScoreMap {
    /// Fits the map on the raw scores of `frames`: every class with detections.
    pub fn fit(frames: &[Frame], detector: &str, fitted_on: &str) -> ScoreMap {
        let mut by_class: Vec<(Class, Vec<f64>)> = Vec::new();
        for d in frames.iter().flat_map(|f| &f.detections) {
            match by_class.iter_mut().find(|(c, _)| *c == d.class) {
                Some((_, v)) => v.push(d.score),
                None => by_class.push((d.class, vec![d.score])),
            }
        }
        by_class.sort_by_key(|(c, _)| *c);
        let classes = by_class
            .into_iter()
            .map(|(class, mut v)| {
                v.sort_by(f64::total_cmp);
                ClassQuantiles { class, detections: v.len(), quantiles: quantiles(&v) }
            })
            .collect();
        ScoreMap { format: FORMAT.into(), detector: detector.into(), fitted_on: fitted_on.into(), classes }
    }

    /// Reads and checks a map file; `detector` is the detector of the run it is used on.
    pub fn read(path: &std::path::Path, detector: &str) -> Result<ScoreMap, String> {
        let at = |m: String| format!("--score-map {}: {m}", path.display());
        // Through the bounded reader, which also notes it as an input no output may replace.
        let bytes = crate::data::read::read_input(path, crate::data::read::Kind::Json)
            .map_err(|e| format!("--score-map {e}"))?;
        // The reader of every JSON input: a value of the wrong type is named by its field.
        let map: ScoreMap = crate::data::read::parse_json(path, &bytes).map_err(|e| {
            let e = e.to_string();
            let e = e.strip_prefix(&format!("{}:", path.display())).unwrap_or(&e).trim_start().to_string();
            at(format!("not a score map (`cbmot score-map` writes one): {e}"))
        })?;
        if map.format != FORMAT {
            return Err(at(format!("format is {:?}, expected {FORMAT:?}", map.format)));
        }
        if map.detector != detector {
            return Err(at(format!(
                "fitted for detector {:?}, but the detections are {detector:?}: fit a map on this detector",
                map.detector
            )));
        }
        for (i, c) in map.classes.iter().enumerate() {
            let q = &c.quantiles;
            let name = c.class.name();
            if map.classes[..i].iter().any(|o| o.class == c.class) {
                return Err(at(format!("class {name} is given twice (each class once: which quantiles would count?)")));
            }
            if q.len() != LEVELS {
                return Err(at(format!("class {name}: {} quantiles, expected {LEVELS}", q.len())));
            }
            if q.iter().any(|v| !v.is_finite()) || q.windows(2).any(|w| w[1] < w[0]) {
                return Err(at(format!("class {name}: quantiles must be finite and non-decreasing")));
            }
        }
        Ok(map)
    }

    /// Maps every detection's score; a class the map does not know is an error.
    pub fn apply(&self, frames: &mut [Frame]) -> Result<(), String> {
        for d in frames.iter_mut().flat_map(|f| f.detections.iter_mut()) {
            let q = self
                .classes
                .iter()
                .find(|c| c.class == d.class)
                .ok_or_else(|| format!("--score-map: no quantiles for class {}", d.class.name()))?;
            d.score = cdf(&q.quantiles, d.score);
        }
        Ok(())
    }
}

/// The quantiles of sorted values at the [`LEVELS`] levels (linear interpolation, numpy's default).
fn quantiles(sorted: &[f64]) -> Vec<f64> {
    let n = sorted.len();
    (0..LEVELS)
        .map(|k| {
            let pos = k as f64 / (LEVELS - 1) as f64 * (n - 1) as f64;
            let (i, f) = (pos.floor() as usize, pos.fract());
            if i + 1 < n {
                sorted[i] + (sorted[i + 1] - sorted[i]) * f
            } else {
                sorted[n - 1]
            }
        })
        .collect()
}

/// The level of `x` among the quantiles: 0 below the first, 1 above the last, linear between;
/// on a run of equal quantiles, the run's middle.
pub fn cdf(q: &[f64], x: f64) -> f64 {
    let n = q.len();
    if x < q[0] {
        return 0.0;
    }
    if x > q[n - 1] {
        return 1.0;
    }
    let lo = q.partition_point(|&v| v < x);
    let hi = q.partition_point(|&v| v <= x);
    if hi > lo {
        return (lo + hi - 1) as f64 / 2.0 / (n - 1) as f64;
    }
    let i = lo - 1;
    (i as f64 + (x - q[i]) / (q[i + 1] - q[i])) / (n - 1) as f64
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::detections::{BoxGeom, Detection};

    fn frame(scores: &[f64]) -> Frame {
        let geom =
            BoxGeom { translation: [0.0; 3], size: [1.0; 3], rotation: [1.0, 0.0, 0.0, 0.0], velocity: [0.0; 2] };
        Frame {
            token: "t".into(),
            timestamp: 0.0,
            first: true,
            scene: "s".into(),
            detections: scores
                .iter()
                .map(|&s| Detection { geom, class: Class::Car, score: s, attribute: String::new(), extra: Vec::new() })
                .collect(),
            skipped_unknown: 0,
        }
    }

    #[test]
    fn the_map_is_uniform_on_its_fitting_scores_and_keeps_their_order() {
        let raw: Vec<f64> = (0..500).map(|k| (k as f64 * 0.37).sin() * 5.0 + 8.0).collect();
        let mut frames = vec![frame(&raw)];
        let map = ScoreMap::fit(&frames, "pointrcnn", "test");
        map.apply(&mut frames).unwrap();
        let mapped: Vec<f64> = frames[0].detections.iter().map(|d| d.score).collect();
        assert!(mapped.iter().all(|s| (0.0..=1.0).contains(s)));
        for i in 0..raw.len() {
            for j in 0..raw.len() {
                if raw[i] < raw[j] {
                    assert!(mapped[i] <= mapped[j], "{} {} -> {} {}", raw[i], raw[j], mapped[i], mapped[j]);
                }
            }
        }
        // Uniform: the median raw score maps to about 0.5, a tenth of them below 0.1.
        let below = mapped.iter().filter(|&&s| s < 0.1).count();
        assert!((45..=55).contains(&below), "{below}");
        assert_eq!(cdf(&map.classes[0].quantiles, -100.0), 0.0);
        assert_eq!(cdf(&map.classes[0].quantiles, 100.0), 1.0);
    }

    #[test]
    fn a_bad_file_is_an_error_naming_it_and_the_flag() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("map.json");
        std::fs::write(&p, "{\"format\": 3}").unwrap();
        let e = ScoreMap::read(&p, "pointrcnn").unwrap_err();
        assert!(e.contains("--score-map") && e.contains("map.json") && e.contains("not a score map"), "{e}");
        let map = ScoreMap::fit(&[frame(&[1.0, 2.0, 3.0])], "pvrcnn", "test");
        std::fs::write(&p, serde_json::to_string(&map).unwrap()).unwrap();
        let e = ScoreMap::read(&p, "pointrcnn").unwrap_err();
        assert!(e.contains("fitted for detector \"pvrcnn\""), "{e}");
        assert!(ScoreMap::read(&p, "pvrcnn").is_ok());
        let mut bad = map.clone();
        bad.classes[0].quantiles[5] = -1.0;
        std::fs::write(&p, serde_json::to_string(&bad).unwrap()).unwrap();
        assert!(ScoreMap::read(&p, "pvrcnn").unwrap_err().contains("non-decreasing"));
        // Issue 28, class 2: a class given twice (which quantiles?) was read, the first won.
        let mut twice = map.clone();
        twice.classes.push(map.classes[0].clone());
        std::fs::write(&p, serde_json::to_string(&twice).unwrap()).unwrap();
        let e = ScoreMap::read(&p, "pvrcnn").unwrap_err();
        assert!(
            e.ends_with("map.json: class car is given twice (each class once: which quantiles would count?)"),
            "{e}"
        );
    }
}
