//! Matching: association costs, gates, and the greedy and Hungarian assignments.

use super::config::{ClassParams, Matcher, Metric, TrackerConfig};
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
        Metric::Center3d => {
            let dist = center_distance_3d(&d.geom, &t.geom);
            (dist <= threshold).then_some(dist)
        }
    }
}

/// Distance of the box centres in 3D (AB3DMOT's `dist_3d`: the mean of the eight corners).
fn center_distance_3d(a: &BoxGeom, b: &BoxGeom) -> f64 {
    let d: Vec<f64> = (0..3).map(|k| a.translation[k] - b.translation[k]).collect();
    (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
}

/// Whether a metric is a distance (small is good) rather than an overlap.
fn is_distance(metric: Metric) -> bool {
    matches!(metric, Metric::Center | Metric::Center3d | Metric::Mahalanobis)
}

/// AB3DMOT's affinity of a pair, rounded to f32 as its affinity matrix stores it: the overlap,
/// or the negated distance.
fn affinity(metric: Metric, d: &DetView, t: &TrackView) -> f32 {
    match metric {
        Metric::Center => -center_distance_f32(t.gate_pos, d.gate_pos),
        Metric::Center3d => -(center_distance_3d(&d.geom, &t.geom) as f32),
        Metric::BevIou => bev_iou(&d.geom, &t.geom) as f32,
        Metric::Iou3d => iou_giou_3d(&d.geom, &t.geom).0 as f32,
        Metric::Giou => iou_giou_3d(&d.geom, &t.geom).1 as f32,
        Metric::Mahalanobis => -(t.kf.map(|k| k.mahalanobis(d.meas)).unwrap_or(f64::INFINITY) as f32),
    }
}

/// The threshold in affinity units, in f32: AB3DMOT negates distance thresholds, and numpy
/// compares its f32 affinities with a Python number in f32.
fn affinity_threshold(metric: Metric, threshold: f64) -> f32 {
    if is_distance(metric) {
        -(threshold as f32)
    } else {
        threshold as f32
    }
}

/// The cost cbmot reports for a pair of the given affinity (1 − overlap, or the distance).
fn cost_of_affinity(metric: Metric, a: f32) -> f64 {
    if is_distance(metric) {
        -(a as f64)
    } else {
        1.0 - a as f64
    }
}

/// Valid pairs per detection, in ascending tracklet index.
fn candidates(cfg: &TrackerConfig, dets: &[DetView], tracks: &[TrackView]) -> Vec<Vec<(usize, f64)>> {
    // Bucket tracklets by class: pairs of different classes are never valid.
    let mut by_class: [Vec<usize>; 10] = Default::default();
    for (j, t) in tracks.iter().enumerate() {
        by_class[t.class.index()].push(j);
    }
    if cfg.metric == Metric::Center && !cfg.has_class_values() {
        return center_candidates(&cfg.thresholds(), dets, tracks, &by_class);
    }
    let params: Vec<ClassParams> = crate::detections::Class::ALL.iter().map(|&c| cfg.class_params(c)).collect();
    dets.iter()
        .map(|d| {
            // Gates are keyed by the detection's class (quirk Q6).
            let p = &params[d.class.index()];
            by_class[d.class.index()]
                .iter()
                .filter_map(|&j| pair_cost(p.metric, p.threshold, d, &tracks[j]).map(|c| (j, c)))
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

/// Associates detections with tracklets, class by class (each class with its own matcher,
/// metric and threshold).
pub fn associate(cfg: &TrackerConfig, dets: &[DetView], tracks: &[TrackView]) -> Association {
    let ab3dmot = |m: Matcher| matches!(m, Matcher::GlobalGreedy | Matcher::HungarianFull);
    let classes: Vec<ClassParams> = crate::detections::Class::ALL.iter().map(|&c| cfg.class_params(c)).collect();
    let mut det_match = vec![None; dets.len()];
    let mut cands: Vec<Vec<(usize, f64)>> = vec![Vec::new(); dets.len()];
    // The reference's matchers on the valid pairs of every class at once (they never cross).
    if classes.iter().any(|p| !ab3dmot(p.matcher)) {
        let all = candidates(cfg, dets, tracks);
        let mut by_matcher = [Vec::new(), Vec::new()];
        for (i, list) in all.into_iter().enumerate() {
            match classes[dets[i].class.index()].matcher {
                Matcher::Greedy => by_matcher[0].push(i),
                Matcher::Hungarian => by_matcher[1].push(i),
                _ => continue,
            }
            cands[i] = list;
        }
        for (k, idx) in by_matcher.iter().enumerate() {
            if idx.is_empty() {
                continue;
            }
            let sub: Vec<Vec<(usize, f64)>> = idx.iter().map(|&i| cands[i].clone()).collect();
            let m = if k == 0 { greedy(&sub, tracks.len()) } else { hungarian(&sub, tracks.len()) };
            for (&i, m) in idx.iter().zip(m) {
                det_match[i] = m;
            }
        }
    }
    // AB3DMOT's matchers on each class's full affinity matrix.
    for (ci, p) in classes.iter().enumerate() {
        if !ab3dmot(p.matcher) {
            continue;
        }
        let rows: Vec<usize> = (0..dets.len()).filter(|&i| dets[i].class.index() == ci).collect();
        let cols: Vec<usize> = (0..tracks.len()).filter(|&j| tracks[j].class.index() == ci).collect();
        if rows.is_empty() {
            continue;
        }
        let aff: Vec<f32> = rows
            .iter()
            .flat_map(|&i| cols.iter().map(move |&j| (i, j)))
            .map(|(i, j)| affinity(p.metric, &dets[i], &tracks[j]))
            .collect();
        let th = affinity_threshold(p.metric, p.threshold);
        let nc = cols.len();
        // Valid iff not `aff < th`, as AB3DMOT filters its matches.
        #[allow(clippy::neg_cmp_op_on_partial_ord)] // NaN is valid, as in AB3DMOT's filter.
        let valid = |a: f32| !(a < th);
        for (r, &i) in rows.iter().enumerate() {
            cands[i] = (0..nc)
                .filter(|&c| valid(aff[r * nc + c]))
                .map(|c| (cols[c], cost_of_affinity(p.metric, aff[r * nc + c])))
                .collect();
        }
        let pairs = match p.matcher {
            Matcher::GlobalGreedy => global_greedy(&aff, rows.len(), nc),
            _ => {
                let cost: Vec<f64> = aff.iter().map(|&a| -(a as f64)).collect();
                linear_sum_assignment(&cost, rows.len(), nc)
            }
        };
        for (r, c) in pairs {
            let a = aff[r * nc + c];
            if valid(a) {
                det_match[rows[r]] = Some((cols[c], cost_of_affinity(p.metric, a)));
            }
        }
    }
    let mut track_candidates = vec![0u32; tracks.len()];
    let mut pairs = 0u32;
    for list in &cands {
        pairs += list.len() as u32;
        for &(j, _) in list {
            track_candidates[j] += 1;
        }
    }
    let det_candidates = cands.iter().map(|l| l.len() as u32).collect();
    Association { det_match, det_candidates, track_candidates, candidate_pairs: pairs }
}

/// AB3DMOT's greedy matching on a row-major `rows × cols` affinity matrix: every pair in
/// descending affinity (ties in row-major order), taken when its row and column are both
/// free. Pairs below the threshold come last in that order, so they never take a place a
/// valid pair would have had; the caller drops them.
pub fn global_greedy(aff: &[f32], rows: usize, cols: usize) -> Vec<(usize, usize)> {
    let mut order: Vec<usize> = (0..rows * cols).collect();
    order.sort_by(|&a, &b| aff[b].total_cmp(&aff[a]).then(a.cmp(&b)));
    let (mut row_used, mut col_used) = (vec![false; rows], vec![false; cols]);
    let mut out = Vec::new();
    for k in order {
        let (r, c) = (k / cols, k % cols);
        if !row_used[r] && !col_used[c] {
            row_used[r] = true;
            col_used[c] = true;
            out.push((r, c));
        }
    }
    out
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
    fn global_greedy_takes_the_best_pair_first() {
        // Row 0 prefers col 0 (0.5) but row 1 has the best pair (1, 0) = 0.9.
        let aff = [0.5f32, 0.4, 0.9, 0.1];
        assert_eq!(global_greedy(&aff, 2, 2), vec![(1, 0), (0, 1)]);
        // Detections-in-order greedy would give row 0 col 0 instead.
        let cands = vec![vec![(0, 0.5), (1, 0.6)], vec![(0, 0.1), (1, 0.9)]];
        assert_eq!(greedy(&cands, 2)[0], Some((0, 0.5)));
    }

    #[test]
    fn full_hungarian_can_drop_a_pair_the_gated_one_keeps() {
        use crate::detections::{BoxGeom, Class};
        use crate::tracker::config::Preset;
        let g = |x: f64, y: f64| BoxGeom {
            translation: [x, y, 0.0],
            size: [1.0; 3],
            rotation: [1.0, 0.0, 0.0, 0.0],
            velocity: [0.0; 2],
        };
        let det = |x, y| DetView { class: Class::Bicycle, gate_pos: [x as f32, y as f32], meas: [x, y], geom: g(x, y) };
        let trk = |x, y| TrackView { class: Class::Bicycle, gate_pos: [x as f32, y as f32], geom: g(x, y), kf: None };
        // d0-t0 0.1, d0-t1 1.9, d1-t0 1.9, d1-t1 2.76 (beyond the 2 m gate of AB3DMOT's cyclists).
        let dets = [det(0.1, 0.0), det(0.0, 1.9)];
        let tracks = [trk(0.0, 0.0), trk(2.0, 0.0)];
        let cfg = TrackerConfig::preset(Preset::Ab3dmot);
        // The full optimum 0.1 + 2.76 beats 1.9 + 1.9; its invalid pair is dropped afterwards.
        let a = associate(&cfg, &dets, &tracks);
        assert_eq!(a.det_match.iter().map(|m| m.map(|p| p.0)).collect::<Vec<_>>(), vec![Some(0), None]);
        assert_eq!((a.candidate_pairs, a.det_candidates.clone()), (3, vec![2, 1]));
        // The gated Hungarian matches both.
        let mut gated = cfg.clone();
        gated.set_matcher(Matcher::Hungarian);
        let a = associate(&gated, &dets, &tracks);
        assert_eq!(a.det_match.iter().map(|m| m.map(|p| p.0)).collect::<Vec<_>>(), vec![Some(1), Some(0)]);
    }

    #[test]
    fn f32_gate_boundary() {
        // A pair a hair over 1 m in f64 but exactly 1 m in f32 is inside the 1 m gate.
        let d = center_distance_f32([1000.0f32, 500.0], [1001.0000001f64 as f32, 500.0]);
        assert!(d <= 1.0f32);
    }
}
