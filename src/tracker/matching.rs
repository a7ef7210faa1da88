//! Matching: association costs, gates, and the greedy and Hungarian assignments.

use super::config::{Matcher, Metric, TrackerConfig};
use super::motion::Kalman;
use crate::assignment::linear_sum_assignment;
use crate::detections::{BoxGeom, Class};
use crate::geometry::{bev_iou, iou_giou_3d};

/// A detection as association sees it.
pub struct DetView {
    pub class: Class,
    /// Gating position in f32: f32(ct) + f32(off) for the point tracker (spec §5.4), f32(ct) for KF.
    pub gate_pos: [f32; 2],
    /// Measured BEV position (f64), for the Mahalanobis distance.
    pub meas: [f64; 2],
    /// Box moved to where it is compared (back-projected for the point tracker).
    pub geom: BoxGeom,
}

/// A tracklet as association sees it.
pub struct TrackView<'a> {
    pub class: Class,
    pub gate_pos: [f32; 2],
    /// Box at the predicted position.
    pub geom: BoxGeom,
    pub kf: Option<&'a Kalman>,
}

/// Result of association for one frame.
pub struct Association {
    /// Per detection: the matched tracklet index and the pair's cost.
    pub det_match: Vec<Option<(usize, f64)>>,
    /// Per detection / per tracklet: how many valid pairs it took part in.
    pub det_candidates: Vec<u32>,
    pub track_candidates: Vec<u32>,
    pub candidate_pairs: u32,
}

/// Centre distance in f32 with plain operations, each rounded to f32 (spec §5.5, §14.1, §14.3).
#[inline]
pub fn center_distance_f32(t: [f32; 2], d: [f32; 2]) -> f32 {
    let dx = t[0] - d[0];
    let dy = t[1] - d[1];
    (dx * dx + dy * dy).sqrt()
}

/// Cost of a pair when it is valid, else None. Classes must already be equal.
fn pair_cost(metric: Metric, threshold: f64, d: &DetView, t: &TrackView) -> Option<f64> {
    match metric {
        Metric::Center => {
            let dist = center_distance_f32(t.gate_pos, d.gate_pos);
            // Valid iff `dist > f32(gate)` is false (so NaN never gates in, as in the reference).
            #[allow(clippy::neg_cmp_op_on_partial_ord)]
            let valid = !(dist > threshold as f32);
            valid.then_some(dist as f64)
        }
        Metric::BevIou => {
            let iou = bev_iou(&d.geom, &t.geom);
            (iou >= threshold).then_some(1.0 - iou)
        }
        Metric::Iou3d => {
            let (iou, _) = iou_giou_3d(&d.geom, &t.geom);
            (iou >= threshold).then_some(1.0 - iou)
        }
        Metric::Giou => {
            let (_, giou) = iou_giou_3d(&d.geom, &t.geom);
            (giou >= threshold).then_some(1.0 - giou)
        }
        Metric::Mahalanobis => {
            let m = t.kf.map(|k| k.mahalanobis(d.meas)).unwrap_or(f64::INFINITY);
            (m <= threshold).then_some(m)
        }
    }
}

/// Valid pairs per detection, in ascending tracklet index.
fn candidates(cfg: &TrackerConfig, dets: &[DetView], tracks: &[TrackView]) -> Vec<Vec<(usize, f64)>> {
    let th = cfg.thresholds();
    // Bucket tracklets by class: pairs of different classes are never valid.
    let mut by_class: [Vec<usize>; 10] = Default::default();
    for (j, t) in tracks.iter().enumerate() {
        by_class[t.class.index()].push(j);
    }
    if cfg.metric == Metric::Center {
        return center_candidates(&th, dets, tracks, &by_class);
    }
    dets.iter()
        .map(|d| {
            // Gates are keyed by the detection's class (quirk Q6).
            let thr = th.get(d.class);
            by_class[d.class.index()]
                .iter()
                .filter_map(|&j| pair_cost(cfg.metric, thr, d, &tracks[j]).map(|c| (j, c)))
                .collect()
        })
        .collect()
}

/// Centre-distance candidates through a window on x: each class's tracklets sorted by gating x,
/// and only those within the gate plus 1 m on x are tested (the f32 distance of any other pair
/// exceeds the gate, so the result is the full scan's, in the same ascending tracklet order).
fn center_candidates(
    th: &super::config::ClassTable,
    dets: &[DetView],
    tracks: &[TrackView],
    by_class: &[Vec<usize>; 10],
) -> Vec<Vec<(usize, f64)>> {
    let sorted: Vec<Vec<(f32, usize)>> = by_class
        .iter()
        .map(|js| {
            let mut v: Vec<(f32, usize)> = js.iter().map(|&j| (tracks[j].gate_pos[0], j)).collect();
            // NaN positions sort last and never gate in (they are tested like the rest).
            v.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            v
        })
        .collect();
    dets.iter()
        .map(|d| {
            let thr = th.get(d.class);
            let list = &sorted[d.class.index()];
            let x = d.gate_pos[0] as f64;
            let (lo, hi) = (x - thr - 1.0, x + thr + 1.0);
            let mut out: Vec<(usize, f64)> = if x.is_finite() {
                let a = list.partition_point(|e| (e.0 as f64) < lo);
                let b = list.partition_point(|e| (e.0 as f64) <= hi);
                // NaN track positions are at the end, outside any window: test them too.
                let nan = list.partition_point(|e| !e.0.is_nan());
                list[a..b.max(a)]
                    .iter()
                    .chain(&list[nan..])
                    .filter_map(|&(_, j)| pair_cost(Metric::Center, thr, d, &tracks[j]).map(|c| (j, c)))
                    .collect()
            } else {
                list.iter()
                    .filter_map(|&(_, j)| pair_cost(Metric::Center, thr, d, &tracks[j]).map(|c| (j, c)))
                    .collect()
            };
            out.sort_unstable_by_key(|p| p.0);
            out
        })
        .collect()
}

/// Associates detections with tracklets.
pub fn associate(cfg: &TrackerConfig, dets: &[DetView], tracks: &[TrackView]) -> Association {
    let cands = candidates(cfg, dets, tracks);
    let mut track_candidates = vec![0u32; tracks.len()];
    let mut pairs = 0u32;
    for list in &cands {
        pairs += list.len() as u32;
        for &(j, _) in list {
            track_candidates[j] += 1;
        }
    }
    let det_candidates = cands.iter().map(|l| l.len() as u32).collect();
    let det_match = match cfg.matcher {
        Matcher::Greedy => greedy(&cands, tracks.len()),
        Matcher::Hungarian => hungarian(&cands, tracks.len()),
    };
    Association { det_match, det_candidates, track_candidates, candidate_pairs: pairs }
}

/// The reference's greedy assignment (spec §5.6): detections in file order each take the free
/// valid tracklet of least cost; ties go to the lowest tracklet index.
pub fn greedy(cands: &[Vec<(usize, f64)>], n_tracks: usize) -> Vec<Option<(usize, f64)>> {
    let mut taken = vec![false; n_tracks];
    cands
        .iter()
        .map(|list| {
            let mut best: Option<(usize, f64)> = None;
            for &(j, c) in list {
                if !taken[j] && best.is_none_or(|(_, bc)| c < bc) {
                    best = Some((j, c));
                }
            }
            if let Some((j, _)) = best {
                taken[j] = true;
            }
            best
        })
        .collect()
}

/// Optimal assignment: maximise the number of valid pairs, then minimise their summed cost.
///
/// Invalid pairs get a finite sentinel larger than the sum of all valid costs, so one more valid
/// pair always lowers the total; pairs through the sentinel are dropped afterwards. Costs are
/// non-negative for every metric. Ties break as scipy's `linear_sum_assignment` does (lowest
/// indices first, in its augmenting-path order).
pub fn hungarian(cands: &[Vec<(usize, f64)>], n_tracks: usize) -> Vec<Option<(usize, f64)>> {
    let n = cands.len();
    let mut out = vec![None; n];
    if n == 0 || n_tracks == 0 {
        return out;
    }
    // Only rows and columns with a valid pair take part; it keeps the matrix small.
    let rows: Vec<usize> = (0..n).filter(|&i| !cands[i].is_empty()).collect();
    let mut col_of = vec![usize::MAX; n_tracks];
    let mut cols = Vec::new();
    for &i in &rows {
        for &(j, _) in &cands[i] {
            if col_of[j] == usize::MAX {
                col_of[j] = 0;
                cols.push(j);
            }
        }
    }
    cols.sort_unstable();
    for (k, &j) in cols.iter().enumerate() {
        col_of[j] = k;
    }
    let sum: f64 = rows.iter().flat_map(|&i| cands[i].iter().map(|&(_, c)| c)).sum();
    let sentinel = sum + 1.0;
    let (r, c) = (rows.len(), cols.len());
    let mut m = vec![sentinel; r * c];
    let mut valid = vec![false; r * c];
    for (ri, &i) in rows.iter().enumerate() {
        for &(j, cost) in &cands[i] {
            m[ri * c + col_of[j]] = cost;
            valid[ri * c + col_of[j]] = true;
        }
    }
    for (ri, ci) in linear_sum_assignment(&m, r, c) {
        if valid[ri * c + ci] {
            out[rows[ri]] = Some((cols[ci], m[ri * c + ci]));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn greedy_serves_detections_in_order_and_breaks_ties_low() {
        // det 0 is equidistant from tracks 0 and 1: takes 0. det 1 then takes 1.
        let cands = vec![vec![(0, 1.0), (1, 1.0)], vec![(0, 0.1), (1, 2.0)]];
        assert_eq!(greedy(&cands, 2), vec![Some((0, 1.0)), Some((1, 2.0))]);
    }

    #[test]
    fn hungarian_maximises_matches_before_cost() {
        // Greedy would give det 0 → track 0 (cost 0.1) and leave det 1 unmatched.
        let cands = vec![vec![(0, 0.1), (1, 0.9)], vec![(0, 0.2)]];
        assert_eq!(greedy(&cands, 2), vec![Some((0, 0.1)), None]);
        assert_eq!(hungarian(&cands, 2), vec![Some((1, 0.9)), Some((0, 0.2))]);
    }

    #[test]
    fn hungarian_never_matches_invalid_pairs() {
        let cands = vec![vec![(1, 0.5)], vec![], vec![(1, 0.4)]];
        let a = hungarian(&cands, 3);
        assert_eq!(a, vec![None, None, Some((1, 0.4))]);
    }

    #[test]
    fn f32_gate_boundary() {
        // A pair a hair over 1 m in f64 but exactly 1 m in f32 is inside the 1 m gate.
        let d = center_distance_f32([1000.0f32, 500.0], [1001.0000001f64 as f32, 500.0]);
        assert!(d <= 1.0f32);
    }
}
