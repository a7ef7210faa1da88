//! A sweep's outputs: the CSV (one row per point, one column per hyperparameter and metric),
//! the JSON points, the markdown summary and the contour slices of the paper's figures.

use std::fmt::Write as _;

use super::{column, Grid, Objective, Point, Stage};
use crate::detections::Class;
use crate::plot::contour::Panel;
use crate::tracker::config::{Choice, TrackerConfig, UpdateFn};
use crate::tracker::params::{Value, PARAMS};

fn csv_num(v: f64) -> String {
    if v.is_nan() {
        String::new()
    } else {
        format!("{v}")
    }
}

const CSV_METRICS: [&str; 10] = ["amota", "amotp", "recall", "mota", "motp", "gt", "fp", "fn", "ids", "frag"];

fn stage_name(s: Stage) -> &'static str {
    match s {
        Stage::Grid => "grid",
        Stage::LineSearch => "line-search",
    }
}

/// `sweep.csv`: the stage, every hyperparameter as its flag spells it, the overall metrics,
/// the per-class AMOTA, the time and whether the evaluation was reused.
pub fn csv(points: &[Point]) -> String {
    let mut s = String::from("stage");
    for p in &PARAMS {
        let _ = write!(s, ",{}", column(p));
    }
    for m in CSV_METRICS {
        let _ = write!(s, ",{m}");
    }
    for c in Class::TRACKING {
        let _ = write!(s, ",amota_{}", c.name());
    }
    for m in super::HOTA_COLUMNS {
        let _ = write!(s, ",{m}");
    }
    s.push_str(",seconds,reused\n");
    for pt in points {
        s.push_str(stage_name(pt.stage));
        for p in &PARAMS {
            let _ = write!(s, ",{}", p.show((p.get)(&pt.config)));
        }
        for m in CSV_METRICS {
            let _ = write!(s, ",{}", csv_num(pt.metric(m)));
        }
        for v in pt.class_amota {
            let _ = write!(s, ",{}", csv_num(v));
        }
        for v in pt.hota {
            let _ = write!(s, ",{}", csv_num(v));
        }
        let _ = writeln!(s, ",{:.3},{}", pt.seconds, pt.reused);
    }
    s
}

fn num_json(v: f64) -> serde_json::Value {
    if v.is_nan() {
        serde_json::Value::Null
    } else {
        serde_json::json!(v)
    }
}

/// One point of `sweep.json`.
pub fn point_json(p: &Point) -> serde_json::Value {
    let mut metrics: serde_json::Map<String, serde_json::Value> =
        p.overall.iter().map(|(m, v)| (m.to_string(), num_json(v))).collect();
    for (m, v) in super::HOTA_COLUMNS.iter().zip(p.hota) {
        metrics.insert(m.to_string(), num_json(v));
    }
    let classes: serde_json::Map<String, serde_json::Value> =
        Class::TRACKING.iter().zip(p.class_amota).map(|(c, v)| (c.name().to_string(), num_json(v))).collect();
    serde_json::json!({
        "stage": p.stage, "config": p.config, "metrics": metrics, "class_amota": classes, "seconds": p.seconds,
        "reused": p.reused,
    })
}

/// The axes and panels of a contour figure of `metric` over score decay × max age, one panel
/// per update function, through the best point (the other hyperparameters at its values).
/// None when the grid has fewer than two values on an axis or an unlimited max age.
pub struct ContourSlice {
    pub xs: Vec<f64>,
    pub ys: Vec<f64>,
    pub panels: Vec<Panel>,
}

fn sorted(mut v: Vec<f64>) -> Vec<f64> {
    v.sort_by(f64::total_cmp);
    v.dedup();
    v
}

pub fn contour_slice(points: &[Point], grid: &Grid, best_i: usize, metric: &str) -> Option<ContourSlice> {
    let real = |v: &Value| if let Value::Real(x) = v { Some(*x) } else { None };
    let xs = sorted(grid.values("score-decay").iter().filter_map(real).collect());
    // `unlimited` has no place on the axis.
    let ages: Option<Vec<f64>> =
        grid.values("max-age").iter().map(|v| if let Value::Age(a) = v { a.map(f64::from) } else { None }).collect();
    let ys = sorted(ages?);
    if xs.len() < 2 || ys.len() < 2 {
        return None;
    }
    let b = &points[best_i].config;
    let same_rest = |c: &TrackerConfig| {
        TrackerConfig { update: b.update, score_decay: b.score_decay, max_age: b.max_age, ..c.clone() } == *b
    };
    let updates =
        grid.values("update").iter().map(|v| if let Value::Choice(i) = v { UpdateFn::ALL[*i] } else { unreachable!() });
    let mut panels = Vec::new();
    for u in updates {
        let mut z = vec![vec![f64::NAN; xs.len()]; ys.len()];
        let mut best: Option<(usize, usize, f64)> = None;
        for p in points.iter().filter(|p| p.stage == Stage::Grid && p.config.update == u && same_rest(&p.config)) {
            let ix = xs.iter().position(|&x| x == p.config.score_decay).expect("grid value");
            let iy = ys.iter().position(|&y| Some(y) == p.config.max_age.map(f64::from)).expect("grid value");
            let v = p.metric(metric);
            z[iy][ix] = v;
            if !v.is_nan() && best.is_none_or(|(_, _, bv)| v > bv) {
                best = Some((ix, iy, v));
            }
        }
        let title = match best {
            Some((ix, iy, v)) => format!("{}: best {v:.3} at σ {} / A {}", u.name(), xs[ix], ys[iy]),
            None => u.name().to_string(),
        };
        panels.push(Panel { title, z, best: best.map(|(ix, iy, _)| (ix, iy)) });
    }
    Some(ContourSlice { xs, ys, panels })
}

/// The objective's value, NaN counting as worst.
fn key(p: &Point, objective: Objective) -> f64 {
    let v = p.metric(objective.name());
    if v.is_nan() {
        f64::NEG_INFINITY
    } else {
        v
    }
}

/// The best point of each update function, in order of first appearance (the paper's
/// comparison of the functions).
pub fn best_per_update(points: &[Point], objective: Objective) -> Vec<(UpdateFn, usize)> {
    let mut by_update: Vec<(UpdateFn, usize)> = Vec::new();
    for (i, p) in points.iter().enumerate() {
        match by_update.iter_mut().find(|(u, _)| *u == p.config.update) {
            Some(e) => {
                if key(p, objective) > key(&points[e.1], objective) {
                    e.1 = i;
                }
            }
            None => by_update.push((p.config.update, i)),
        }
    }
    by_update
}

/// `summary.md`: the best point, its metrics, the best of each update function, the command
/// that reproduces it and the plots.
pub fn summary_md(
    objective: Objective,
    points: &[Point],
    best_i: usize,
    grid_best: usize,
    command: &str,
    plots: &[String],
) -> String {
    let bp = &points[best_i];
    let mut s = String::new();
    let _ = writeln!(s, "# Sweep: best {} {:.4}\n", objective.name(), bp.metric(objective.name()));
    let _ = writeln!(
        s,
        "{} points ({} grid{}), objective {}.\n",
        points.len(),
        points.iter().filter(|p| p.stage == Stage::Grid).count(),
        if best_i != grid_best { ", the best found by the line search" } else { "" },
        objective.name()
    );
    let settings: Vec<String> = PARAMS.iter().map(|p| format!("{} {}", p.name, p.show((p.get)(&bp.config)))).collect();
    let _ = writeln!(s, "Best: {}.\n", settings.join(", "));
    let _ = writeln!(s, "| AMOTA | AMOTP | MOTA | recall | FP | FN | IDS |\n|---|---|---|---|---|---|---|");
    let _ = writeln!(
        s,
        "| {:.4} | {:.4} | {:.4} | {:.4} | {} | {} | {} |\n",
        bp.metric("amota"),
        bp.metric("amotp"),
        bp.metric("mota"),
        bp.metric("recall"),
        bp.metric("fp"),
        bp.metric("fn"),
        bp.metric("ids")
    );
    let by_update = best_per_update(points, objective);
    if by_update.len() > 1 {
        let _ = writeln!(s, "| update | best AMOTA | MOTA | at score decay | max age |\n|---|---|---|---|---|");
        for (u, i) in &by_update {
            let p = &points[*i];
            let _ = writeln!(
                s,
                "| {} | {:.4} | {:.4} | {} | {} |",
                u.name(),
                p.metric("amota"),
                p.metric("mota"),
                p.config.score_decay,
                p.config.max_age.map_or("unlimited".into(), |a| a.to_string())
            );
        }
        s.push('\n');
    }
    let _ = writeln!(s, "Reproduce:\n\n```sh\n{command}\n```");
    if !plots.is_empty() {
        let _ = writeln!(s, "\nPlots: {}", plots.join(", "));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::nuscenes::Summary;
    use crate::tracker::config::Preset;

    fn point(update: UpdateFn, score_decay: f64, max_age: u32, amota: f64) -> Point {
        let config =
            TrackerConfig { update, score_decay, max_age: Some(max_age), ..TrackerConfig::preset(Preset::Cbmot) };
        Point {
            stage: Stage::Grid,
            config,
            overall: Summary::from_values([amota; 17]),
            class_amota: [f64::NAN; 7],
            hota: [f64::NAN; 3],
            seconds: 0.5,
            reused: false,
        }
    }

    #[test]
    fn csv_has_a_column_per_parameter_and_empty_cells_for_nan() {
        let s = csv(&[point(UpdateFn::Max, 0.15, 3, f64::NAN)]);
        let mut lines = s.lines();
        let head = lines.next().unwrap();
        assert!(head.starts_with("stage,update,score_decay,max_age,min_hits,det_th,active_th,dlt_th,motion,metric,matcher,lifecycle,output_rule,amota,"), "{head}");
        let row = lines.next().unwrap();
        assert!(row.starts_with("grid,max,0.15,3,1,0,1,0,point,center,greedy,both,active,,"), "{row}");
        assert!(row.ends_with(",0.500,false"), "{row}");
    }

    #[test]
    fn contour_slices_put_each_point_in_its_cell() {
        let mut pts = Vec::new();
        for u in [UpdateFn::Max, UpdateFn::Multiplication] {
            for a in [2, 5] {
                for sd in [0.1, 0.3] {
                    pts.push(point(u, sd, a, sd + a as f64 + if u == UpdateFn::Max { 10.0 } else { 0.0 }));
                }
            }
        }
        let base = TrackerConfig::preset(Preset::Cbmot);
        let mut g = Grid::fixed(&base);
        g.set("update", vec![Value::Choice(2), Value::Choice(3)]);
        g.set("max-age", vec![Value::Age(Some(2)), Value::Age(Some(5))]);
        g.set("score-decay", vec![Value::Real(0.3), Value::Real(0.1)]);
        let c = contour_slice(&pts, &g, 3, "amota").unwrap();
        assert_eq!((c.xs.clone(), c.ys.clone()), (vec![0.1, 0.3], vec![2.0, 5.0]));
        assert_eq!(c.panels[0].z, vec![vec![12.1, 12.3], vec![15.1, 15.3]]);
        assert_eq!(c.panels[0].best, Some((1, 1)));
        assert!(c.panels[1].title.starts_with("multiplication: best 5.300"), "{}", c.panels[1].title);
        g.set("max-age", vec![Value::Age(Some(2)), Value::Age(None)]);
        assert!(contour_slice(&pts, &g, 3, "amota").is_none());
    }

    #[test]
    fn the_best_of_each_update_function() {
        let pts = vec![
            point(UpdateFn::Max, 0.1, 2, 0.4),
            point(UpdateFn::Multiplication, 0.1, 2, f64::NAN),
            point(UpdateFn::Max, 0.2, 2, 0.6),
            point(UpdateFn::Multiplication, 0.2, 2, 0.1),
        ];
        assert_eq!(best_per_update(&pts, Objective::Amota), vec![(UpdateFn::Max, 2), (UpdateFn::Multiplication, 3)]);
        let md = summary_md(Objective::Amota, &pts, 2, 2, "cbmot track", &[]);
        assert!(md.starts_with("# Sweep: best amota 0.6000"), "{md}");
        assert!(md.contains("Best: update max, score-decay 0.2, max-age 2, min-hits 1, det-th 0, active-th 1, dlt-th 0, motion point, metric center, matcher greedy, lifecycle both, output-rule active."), "{md}");
        assert!(md.contains("| multiplication | 0.1000 |"), "{md}");
    }
}
