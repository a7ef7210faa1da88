//! MOTChallenge-style CLEAR MOT and identity metrics from the shared accumulator, with
//! py-motmetrics' (1.4.0) definitions: the cross-check of the accumulator against a peer's test
//! suite (the TUD sequences), and the summary used by the KITTI evaluation.

use std::collections::HashMap;
use std::path::Path;

use super::clear::{Accumulator, Event, EventKind, TrackStats};
use crate::assignment::linear_sum_assignment;
use crate::data::error::{Error, Result};

/// One box of a MOTChallenge file: frame, id, (left, top, width, height).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotBox {
    pub frame: i64,
    pub id: i64,
    pub bbox: [f64; 4],
}

/// Reads a MOTChallenge CSV (`frame, id, left, top, width, height, conf, x, y, z`).
pub fn read_mot(path: &Path) -> Result<Vec<MotBox>> {
    let text = crate::data::read::read_text(path)?;
    let mut out = Vec::new();
    for (k, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() {
            continue;
        }
        let loc = || format!("line {}", k + 1);
        let f: Vec<&str> = line.split(',').map(str::trim).collect();
        if f.len() < 6 {
            return Err(Error::field(path, loc(), "columns", format!("expected 10 columns, found {}", f.len())));
        }
        let int = |i: usize, name: &str| -> Result<i64> {
            let v: f64 =
                f[i].parse().map_err(|_| Error::field(path, loc(), name, format!("not a number: {:?}", f[i])))?;
            if v.fract() != 0.0 || !v.is_finite() {
                return Err(Error::field(path, loc(), name, format!("not an integer: {:?}", f[i])));
            }
            Ok(v as i64)
        };
        let num = |i: usize, name: &str| -> Result<f64> {
            f[i].parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| Error::field(path, loc(), name, format!("not a finite number: {:?}", f[i])))
        };
        out.push(MotBox {
            frame: int(0, "frame")?,
            id: int(1, "id")?,
            bbox: [num(2, "bb_left")?, num(3, "bb_top")?, num(4, "bb_width")?, num(5, "bb_height")?],
        });
    }
    Ok(out)
}

/// 2D IoU of (left, top, width, height) boxes, as motmetrics' `boxiou` (0 without overlap).
pub fn box_iou(a: [f64; 4], b: [f64; 4]) -> f64 {
    let iw = ((a[0] + a[2]).min(b[0] + b[2]) - a[0].max(b[0])).max(0.0);
    let ih = ((a[1] + a[3]).min(b[1] + b[3]) - a[1].max(b[1])).max(0.0);
    let i = iw * ih;
    if i == 0.0 {
        return 0.0;
    }
    let u = a[2] * a[3] + b[2] * b[3] - i;
    i / u
}

/// Event counts of one or more sequences, the raw material of the metrics.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MotCounts {
    pub frames: usize,
    pub gt_boxes: usize,
    pub pred_boxes: usize,
    /// Matched pairs, ID switches included.
    pub matches: usize,
    pub switches: usize,
    pub fp: usize,
    pub fn_: usize,
    pub frag: usize,
    pub gt_ids: usize,
    pub mt: usize,
    pub pt: usize,
    pub ml: usize,
    pub dist_sum: f64,
    /// Identity metrics: true positive, false positive and false negative detections of the
    /// global ID assignment.
    pub idtp: f64,
    pub idfp: f64,
    pub idfn: f64,
}

impl MotCounts {
    pub fn add(&mut self, o: &MotCounts) {
        self.frames += o.frames;
        self.gt_boxes += o.gt_boxes;
        self.pred_boxes += o.pred_boxes;
        self.matches += o.matches;
        self.switches += o.switches;
        self.fp += o.fp;
        self.fn_ += o.fn_;
        self.frag += o.frag;
        self.gt_ids += o.gt_ids;
        self.mt += o.mt;
        self.pt += o.pt;
        self.ml += o.ml;
        self.dist_sum += o.dist_sum;
        self.idtp += o.idtp;
        self.idfp += o.idfp;
        self.idfn += o.idfn;
    }
    pub fn mota(&self) -> f64 {
        1.0 - (self.fn_ + self.fp + self.switches) as f64 / self.gt_boxes as f64
    }
    /// Mean distance of the matched pairs (for IoU distances: 1 − mean IoU).
    pub fn motp(&self) -> f64 {
        self.dist_sum / self.matches as f64
    }
    pub fn recall(&self) -> f64 {
        self.matches as f64 / self.gt_boxes as f64
    }
    pub fn precision(&self) -> f64 {
        self.matches as f64 / self.pred_boxes as f64
    }
    pub fn idf1(&self) -> f64 {
        2.0 * self.idtp / (self.gt_boxes + self.pred_boxes) as f64
    }
    pub fn idp(&self) -> f64 {
        self.idtp / (self.idtp + self.idfp)
    }
    pub fn idr(&self) -> f64 {
        self.idtp / (self.idtp + self.idfn)
    }
}

/// Ids numbered 0, 1, … in order of first appearance.
fn dense_ids(ids: impl Iterator<Item = i64>) -> HashMap<i64, u32> {
    let mut m: HashMap<i64, u32> = HashMap::new();
    for id in ids {
        let n = m.len() as u32;
        m.entry(id).or_insert(n);
    }
    m
}

/// The list indices of each frame's boxes.
fn by_frame(frames: impl Iterator<Item = i64>) -> HashMap<i64, Vec<usize>> {
    let mut m: HashMap<i64, Vec<usize>> = HashMap::new();
    for (k, f) in frames.enumerate() {
        m.entry(f).or_default().push(k);
    }
    m
}

/// One sequence run through the accumulator frame by frame. `dist(o, h)` is the distance of a
/// GT and a predicted box, or None when they cannot match. Frames are taken in increasing order
/// over the union of the frames of both lists; boxes in list order within a frame.
pub fn evaluate_sequence<G, P>(
    gt: &[(i64, i64, G)],
    pred: &[(i64, i64, P)],
    dist: impl Fn(&G, &P) -> Option<f64>,
) -> MotCounts {
    let mut frames: Vec<i64> = gt.iter().map(|x| x.0).chain(pred.iter().map(|x| x.0)).collect();
    frames.sort_unstable();
    frames.dedup();
    let by_frame_g = by_frame(gt.iter().map(|x| x.0));
    let by_frame_p = by_frame(pred.iter().map(|x| x.0));
    // Dense ids (the accumulator and the statistics index by them).
    let gid = dense_ids(gt.iter().map(|x| x.1));
    let hid = dense_ids(pred.iter().map(|x| x.1));
    let mut acc = Accumulator::new();
    let mut stats = vec![TrackStats::default(); gid.len()];
    // Per (gt id, pred id): frames where the pair was matchable (identity metrics).
    let mut co: HashMap<(u32, u32), usize> = HashMap::new();
    let mut c = MotCounts { gt_boxes: gt.len(), pred_boxes: pred.len(), frames: frames.len(), ..Default::default() };
    let empty = Vec::new();
    let mut events: Vec<Event> = Vec::new();
    for (fi, f) in frames.iter().enumerate() {
        let gs = by_frame_g.get(f).unwrap_or(&empty);
        let ps = by_frame_p.get(f).unwrap_or(&empty);
        let oids: Vec<u32> = gs.iter().map(|&k| gid[&gt[k].1]).collect();
        let hids: Vec<u32> = ps.iter().map(|&k| hid[&pred[k].1]).collect();
        let mut edges = Vec::new();
        for (i, &gk) in gs.iter().enumerate() {
            for (j, &pk) in ps.iter().enumerate() {
                if let Some(d) = dist(&gt[gk].2, &pred[pk].2) {
                    edges.push((i, j, d));
                    *co.entry((oids[i], hids[j])).or_default() += 1;
                }
            }
        }
        events.clear();
        acc.update_sparse(&oids, &hids, &edges, &mut events);
        for e in &events {
            match e.kind {
                EventKind::Match => {
                    c.matches += 1;
                    c.dist_sum += e.d;
                }
                EventKind::Switch => {
                    c.matches += 1;
                    c.switches += 1;
                    c.dist_sum += e.d;
                }
                EventKind::Miss => c.fn_ += 1,
                EventKind::Fp => c.fp += 1,
            }
            if let Some(o) = e.o {
                stats[oids[o] as usize].record(fi as u32, e.kind != EventKind::Miss);
            }
        }
    }
    c.gt_ids = gid.len();
    track_ratios(&mut c, &stats);
    let ocount = id_counts(gt.iter().map(|x| gid[&x.1]), gid.len());
    let hcount = id_counts(pred.iter().map(|x| hid[&x.1]), hid.len());
    identity_metrics(&mut c, &ocount, &hcount, &co);
    c
}

/// MT / PT / ML and fragmentations from each GT trajectory's tracked ratio.
fn track_ratios(c: &mut MotCounts, stats: &[TrackStats]) {
    for s in stats {
        let ratio = s.tracked as f64 / s.events as f64;
        if ratio >= 0.8 {
            c.mt += 1;
        } else if ratio < 0.2 {
            c.ml += 1;
        } else {
            c.pt += 1;
        }
        c.frag += s.frag as usize;
    }
}

/// Boxes per dense id.
fn id_counts(ids: impl Iterator<Item = u32>, n: usize) -> Vec<f64> {
    let mut count = vec![0f64; n];
    for i in ids {
        count[i as usize] += 1.0;
    }
    count
}

/// Identity metrics: the one-to-one assignment of GT ids to predicted ids that minimises
/// IDFP + IDFN (motmetrics' id_global_assignment); its cost does not depend on which optimum.
/// `co` counts, per (GT id, predicted id), the frames where the pair was matchable.
fn identity_metrics(c: &mut MotCounts, ocount: &[f64], hcount: &[f64], co: &HashMap<(u32, u32), usize>) {
    let (no, nh) = (ocount.len(), hcount.len());
    let n = no + nh;
    if n == 0 {
        return;
    }
    let mut fp = vec![0f64; n * n];
    let mut fnm = vec![0f64; n * n];
    let mut valid = vec![true; n * n];
    for r in no..n {
        for cidx in 0..nh {
            valid[r * n + cidx] = false;
        }
    }
    for r in 0..no {
        for cidx in nh..n {
            valid[r * n + cidx] = false;
        }
    }
    for r in 0..no {
        for cidx in 0..nh {
            fnm[r * n + cidx] = ocount[r];
        }
        fnm[r * n + nh + r] = ocount[r];
        valid[r * n + nh + r] = true;
    }
    for cidx in 0..nh {
        for r in 0..no {
            fp[r * n + cidx] = hcount[cidx];
        }
        fp[(cidx + no) * n + cidx] = hcount[cidx];
        valid[(cidx + no) * n + cidx] = true;
    }
    for (&(o, h), &k) in co {
        let idx = o as usize * n + h as usize;
        fp[idx] -= k as f64;
        fnm[idx] -= k as f64;
    }
    // Missing edges get motmetrics' finite stand-in (2 · n · (max + 1) + 1).
    let mx = (0..n * n).filter(|&i| valid[i]).map(|i| (fp[i] + fnm[i]).abs()).fold(0.0, f64::max);
    let big = 2.0 * n as f64 * (mx + 1.0) + 1.0;
    let costs: Vec<f64> = (0..n * n).map(|i| if valid[i] { fp[i] + fnm[i] } else { big }).collect();
    for (r, cidx) in linear_sum_assignment(&costs, n, n) {
        let i = r * n + cidx;
        if valid[i] {
            c.idfp += fp[i];
            c.idfn += fnm[i];
        }
    }
    c.idtp = ocount.iter().sum::<f64>() - c.idfn;
}

/// A MOTChallenge sequence: GT and tracker files, 2D IoU distance with `1 − IoU ≤ 0.5`.
pub fn evaluate_mot_files(gt: &Path, pred: &Path) -> Result<MotCounts> {
    let g: Vec<(i64, i64, [f64; 4])> = read_mot(gt)?.into_iter().map(|b| (b.frame, b.id, b.bbox)).collect();
    let p: Vec<(i64, i64, [f64; 4])> = read_mot(pred)?.into_iter().map(|b| (b.frame, b.id, b.bbox)).collect();
    Ok(evaluate_sequence(&g, &p, |a, b| {
        let d = 1.0 - box_iou(*a, *b);
        (d <= 0.5).then_some(d)
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn iou_of_boxes() {
        assert_eq!(box_iou([0.0, 0.0, 2.0, 2.0], [1.0, 1.0, 2.0, 2.0]), 1.0 / 7.0);
        assert_eq!(box_iou([0.0, 0.0, 1.0, 1.0], [2.0, 2.0, 1.0, 1.0]), 0.0);
    }

    #[test]
    fn a_perfect_tracker() {
        let g: Vec<(i64, i64, [f64; 4])> =
            (0..5).flat_map(|f| [(f, 1, [0.0, 0.0, 10.0, 10.0]), (f, 2, [50.0, 0.0, 10.0, 10.0])]).collect();
        let p: Vec<(i64, i64, [f64; 4])> = g.iter().map(|x| (x.0, x.1 + 10, x.2)).collect();
        let c = evaluate_sequence(&g, &p, |a, b| {
            let d = 1.0 - box_iou(*a, *b);
            (d <= 0.5).then_some(d)
        });
        assert_eq!((c.matches, c.fp, c.fn_, c.switches, c.mt), (10, 0, 0, 0, 2));
        assert_eq!(c.mota(), 1.0);
        assert_eq!(c.idf1(), 1.0);
    }
}
