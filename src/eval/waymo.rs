//! The Waymo Open Dataset tracking metric (MOTA, MOTP, miss, mismatch, false positives per
//! breakdown), with the official library's rules: docs/spec/waymo-eval.md, cited by section (§4.2).

use std::collections::{BTreeMap, HashMap, HashSet};

use rayon::prelude::*;
use serde::Serialize;

use super::hota::{ClassHota, Sequence, SequenceBuilder};
use crate::data::waymo::{ObjectType, WaymoBox, WaymoObject};

/// The two difficulty levels every breakdown is evaluated at (§2.1).
pub const LEVELS: [u8; 2] = [1, 2];

/// The evaluation's fixed configuration (§2.2).
#[derive(Clone, Debug)]
pub struct Config {
    /// By `ObjectType::index`.
    pub iou_thresholds: [f32; 4],
    pub score_cutoffs: Vec<f32>,
}

impl Default for Config {
    fn default() -> Self {
        let mut score_cutoffs: Vec<f32> = (0..100).map(|i| (i as f64 * 0.01) as f32).collect();
        score_cutoffs.push(1.0);
        Config { iou_thresholds: [0.7, 0.5, 0.5, 0.5], score_cutoffs }
    }
}

/// A breakdown generator (§2.1).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Generator {
    ObjectType,
    Range,
}

impl Generator {
    pub const ALL: [Generator; 2] = [Generator::ObjectType, Generator::Range];

    pub fn shards(self) -> usize {
        match self {
            Generator::ObjectType => 4,
            Generator::Range => 12,
        }
    }

    fn shard_of(self, kind: ObjectType, b: &WaymoBox) -> usize {
        match self {
            Generator::ObjectType => kind.index(),
            Generator::Range => 3 * kind.index() + range_bin(b),
        }
    }

    /// The type of a shard's boxes.
    fn shard_type(self, shard: usize) -> ObjectType {
        match self {
            Generator::ObjectType => ObjectType::ALL[shard],
            Generator::Range => ObjectType::ALL[shard / 3],
        }
    }

    fn shard_name(self, shard: usize) -> String {
        let t = self.shard_type(shard).proto_name();
        match self {
            Generator::ObjectType => format!("OBJECT_TYPE_{t}"),
            Generator::Range => {
                let r = ["[0, 30)", "[30, 50)", "[50, +inf)"][shard % 3];
                format!("RANGE_{t}_{r}")
            }
        }
    }
}

/// 0, 1, 2 for a centre below 30 m, in [30, 50) m, beyond (§2.1).
fn range_bin(b: &WaymoBox) -> usize {
    let [x, y, z] = b.center;
    let r = (x * x + y * y + z * z).sqrt();
    if r < 30.0 {
        0
    } else if r < 50.0 {
        1
    } else {
        2
    }
}

/// The official breakdown names, in the library's order (§2.1).
pub fn breakdown_names() -> Vec<String> {
    let mut names = Vec::new();
    for g in Generator::ALL {
        for s in 0..g.shards() {
            for l in LEVELS {
                names.push(format!("{}_LEVEL_{l}", g.shard_name(s)));
            }
        }
    }
    names
}

/// 3D IoU as the library computes it, then stored as a float (§3.1).
pub fn iou_3d(a: &WaymoBox, b: &WaymoBox) -> f32 {
    const MIN_DIM: f64 = 1e-2;
    const MAX_DIM: f64 = 1e6;
    let dims = [a.length, a.width, a.height, b.length, b.width, b.height];
    if dims.iter().any(|&d| d >= MAX_DIM) || dims.iter().any(|&d| d <= MIN_DIM) {
        return 0.0;
    }
    // Footprints whose circumscribed circles are apart cannot overlap: IoU 0 without clipping.
    let reach = (a.length.hypot(a.width) + b.length.hypot(b.width)) * 0.5;
    let (dx, dy) = (a.center[0] - b.center[0], a.center[1] - b.center[1]);
    if dx * dx + dy * dy > reach * reach {
        return 0.0;
    }
    let lo = (a.center[2] - a.height * 0.5).max(b.center[2] - b.height * 0.5);
    let hi = (a.center[2] + a.height * 0.5).min(b.center[2] + b.height * 0.5);
    if lo > hi {
        return 0.0;
    }
    let inter_area =
        crate::geometry::polygon_area(&crate::geometry::convex_intersection(&footprint(a), &footprint(b))).abs();
    let inter = inter_area * (hi - lo);
    let union = a.length * a.width * a.height + b.length * b.width * b.height - inter;
    if union <= 1e-6 {
        return 0.0;
    }
    (inter / union).clamp(0.0, 1.0) as f32
}

/// Counter-clockwise corners of a box's footprint; the length lies along the heading.
fn footprint(b: &WaymoBox) -> [[f64; 2]; 4] {
    let (s, c) = b.heading.sin_cos();
    let (hl, hw) = (b.length / 2.0, b.width / 2.0);
    let [x, y, _] = b.center;
    [[hl, hw], [-hl, hw], [-hl, -hw], [hl, -hw]].map(|[u, v]| [x + c * u - s * v, y + s * u + c * v])
}

/// `round(iou × 10⁶)` with the product in float (§3.2).
fn weight(iou: f32) -> i64 {
    (iou * 1_000_000f32).round() as i64
}

/// One box as the evaluation sees it. IDs are numbered per context and side.
#[derive(Clone, Debug)]
pub struct EvalBox {
    pub bx: WaymoBox,
    pub kind: ObjectType,
    pub score: f32,
    pub id: u32,
    pub nlz: bool,
    pub tracking_difficulty: u8,
}

/// One frame of a context (§1.1).
#[derive(Clone, Debug, Default)]
pub struct FrameInput {
    pub timestamp: i64,
    pub preds: Vec<EvalBox>,
    pub gts: Vec<EvalBox>,
}

/// One context: its frames in time order and the ID strings behind the numbers.
#[derive(Clone, Debug, Default)]
pub struct ContextInput {
    pub name: String,
    pub frames: Vec<FrameInput>,
    pub pred_ids: Vec<String>,
    pub gt_ids: Vec<String>,
}

/// Groups both files by context and frame (§1.1), numbering IDs.
pub fn group(preds: &[WaymoObject], gts: &[WaymoObject]) -> Vec<ContextInput> {
    let mut by: BTreeMap<&str, BTreeMap<i64, FrameInput>> = BTreeMap::new();
    let mut ids: HashMap<&str, [HashMap<&str, u32>; 2]> = HashMap::new();
    for (side, list) in [preds, gts].into_iter().enumerate() {
        for o in list {
            let table = &mut ids.entry(o.context.as_str()).or_default()[side];
            let n = table.len() as u32;
            let id = *table.entry(o.id.as_str()).or_insert(n);
            let b = EvalBox {
                bx: o.bx,
                kind: o.kind,
                score: o.score,
                id,
                nlz: o.overlap_with_nlz,
                tracking_difficulty: o.tracking_difficulty,
            };
            let f = by.entry(&o.context).or_default().entry(o.timestamp).or_default();
            f.timestamp = o.timestamp;
            if side == 0 {
                f.preds.push(b);
            } else {
                f.gts.push(b);
            }
        }
    }
    by.into_iter()
        .map(|(name, frames)| {
            let names = |side: usize| {
                let mut v = vec![String::new(); ids[name][side].len()];
                for (s, &k) in &ids[name][side] {
                    v[k as usize] = s.to_string();
                }
                v
            };
            ContextInput {
                name: name.to_string(),
                frames: frames.into_values().collect(),
                pred_ids: names(0),
                gt_ids: names(1),
            }
        })
        .collect()
}

/// The counts of one breakdown at one cutoff (§4.4, §4.5), summed over frames and contexts.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Measurement {
    pub misses: i64,
    pub false_positives: i64,
    pub mismatches: i64,
    pub matches: i64,
    pub objects: i64,
    pub matching_cost: f64,
}

impl Measurement {
    fn add(&mut self, o: &Measurement) {
        self.misses += o.misses;
        self.false_positives += o.false_positives;
        self.mismatches += o.mismatches;
        self.matches += o.matches;
        self.objects += o.objects;
        self.matching_cost += o.matching_cost;
    }
}

/// One frame's boxes of one type, with their IoUs, computed once for every shard and cutoff.
struct TypeFrame {
    /// Indices into the frame's predictions and ground truth.
    preds: Vec<usize>,
    gts: Vec<usize>,
    /// The pairs whose IoU is not 0, by prediction (compressed rows): row `p` is
    /// `pairs[row_start[p]..row_start[p + 1]]`, (ground-truth position, IoU) by position. A
    /// frame of N boxes a side holds about N pairs, not N².
    row_start: Vec<u32>,
    pairs: Vec<(u32, f32)>,
    /// The boxes' IDs, no-label-zone flags and tracking difficulties, by position: what the
    /// matching reads of a box, kept together for the cache.
    pred_ids: Vec<u32>,
    pred_nlz: Vec<bool>,
    gt_ids: Vec<u32>,
    gt_difficulty: Vec<u8>,
}

impl TypeFrame {
    /// The IoU of a pair (0 when their footprints cannot touch).
    fn iou(&self, p: usize, g: usize) -> f32 {
        let row = &self.pairs[self.row_start[p] as usize..self.row_start[p + 1] as usize];
        row.binary_search_by_key(&(g as u32), |e| e.0).map_or(0.0, |k| row[k].1)
    }

    fn row(&self, p: usize) -> &[(u32, f32)] {
        &self.pairs[self.row_start[p] as usize..self.row_start[p + 1] as usize]
    }
}

/// A box's reach in the ground plane: half its footprint's diagonal.
fn reach(b: &WaymoBox) -> f64 {
    0.5 * (b.length * b.length + b.width * b.width).sqrt()
}

fn type_frames(f: &FrameInput) -> [TypeFrame; 4] {
    ObjectType::ALL.map(|t| {
        let preds: Vec<usize> = (0..f.preds.len()).filter(|&i| f.preds[i].kind == t).collect();
        let gts: Vec<usize> = (0..f.gts.len()).filter(|&i| f.gts[i].kind == t).collect();
        // Ground truth sorted by x: a prediction's candidates lie within the largest reaches.
        let mut by_x: Vec<(f64, u32)> =
            gts.iter().enumerate().map(|(k, &i)| (f.gts[i].bx.center[0], k as u32)).collect();
        by_x.sort_by(|a, b| a.0.total_cmp(&b.0));
        let max_gt_reach = gts.iter().map(|&i| reach(&f.gts[i].bx)).fold(0.0f64, f64::max);
        let mut row_start = Vec::with_capacity(preds.len() + 1);
        let mut pairs = Vec::new();
        let mut row: Vec<(u32, f32)> = Vec::new();
        row_start.push(0u32);
        for &p in &preds {
            let pb = &f.preds[p].bx;
            // The margin keeps every pair the exact test of `iou_3d` could pass.
            let r = (reach(pb) + max_gt_reach) * (1.0 + 1e-9) + 1e-9;
            let lo = by_x.partition_point(|e| e.0 < pb.center[0] - r);
            row.clear();
            for &(x, k) in &by_x[lo..] {
                if x > pb.center[0] + r {
                    break;
                }
                let v = iou_3d(pb, &f.gts[gts[k as usize]].bx);
                if v > 0.0 {
                    row.push((k, v));
                }
            }
            row.sort_unstable_by_key(|e| e.0);
            pairs.extend_from_slice(&row);
            row_start.push(u32::try_from(pairs.len()).expect("fewer than 2^32 overlapping pairs in a frame"));
        }
        TypeFrame {
            pred_ids: preds.iter().map(|&i| f.preds[i].id).collect(),
            pred_nlz: preds.iter().map(|&i| f.preds[i].nlz).collect(),
            gt_ids: gts.iter().map(|&i| f.gts[i].id).collect(),
            gt_difficulty: gts.iter().map(|&i| f.gts[i].tracking_difficulty).collect(),
            preds,
            gts,
            row_start,
            pairs,
        }
    })
}

/// The per-frame data of one shard: its boxes as positions in the type's lists.
struct ShardFrame {
    /// (position in `TypeFrame::preds`, score) of the shard's predictions, file order.
    preds: Vec<(usize, f32)>,
    gts: Vec<usize>,
}

const NONE: u32 = u32::MAX;

/// The mapping state of one shard at one cutoff within one context (§4). IDs are numbered per
/// context, so the mapping and the per-frame sets are arrays indexed by ID; a set's entries
/// belong to the current frame when their stamp is the frame's.
struct Mot {
    /// M: ground-truth ID → prediction ID, and its inverse.
    gt_pd: Vec<u32>,
    pd_gt: Vec<u32>,
    stamp: u32,
    /// Per prediction ID: (stamp, position in `TypeFrame::preds`) while in the frame's pool.
    pd_slot: Vec<(u32, usize)>,
    /// Per ground-truth ID: stamp while in the frame's pool (§4.3's `gt_map`).
    gt_slot: Vec<u32>,
    /// Per ground-truth ID: stamp when matched in this frame.
    gt_new: Vec<u32>,
    /// Per level (`LEVELS`).
    m: [Measurement; 2],
    /// Prediction boxes dropped for a repeated ID (§1.2).
    duplicates: usize,
    /// Scratch, reused across frames.
    new: Vec<(u32, u32)>,
    rows: Vec<usize>,
    cols: Vec<usize>,
    /// Per ground-truth position: (stamp, column) while in the frame's pool.
    col_of: Vec<(u32, u32)>,
    /// The frame's matchable pairs: (row, column, IoU).
    edges: Vec<(u32, u32, f32)>,
    pd_matched: Vec<bool>,
    gt_matched: Vec<bool>,
    /// Each match of `new` as (ground truth, prediction) positions in the type's lists, IoU.
    new_at: Vec<(usize, usize, f32)>,
    /// The frame's events, when asked for (`failure_events`).
    record: Option<Vec<RawEvent>>,
    /// The HOTA sequence of the frames, when asked for ([`hota`]).
    hota: Option<SequenceBuilder<u32>>,
    /// Scratch: the frame's subset of predictions (§4.1), kept for `hota`.
    subset: Vec<usize>,
    /// What the last evaluated frame added to the counts (replayed by [`Mot::replay`]).
    delta: FrameDelta,
}

/// The maximum-weight assignment (§4.3) of matchable pairs `(row, column, IoU)`, solved per
/// connected group: each pair weighs `round(IoU × 10⁶)`, pairs not listed weigh 0.
fn matched_groups(edges: &[(u32, u32, f32)], rows: usize, cols: usize) -> Vec<(usize, usize)> {
    let mut linked = crate::assignment::Groups::new(rows, cols, edges.iter().map(|e| (e.0 as usize, e.1 as usize)));
    let mut groups: HashMap<usize, Vec<(u32, u32, f32)>> = HashMap::new();
    for &e in edges {
        groups.entry(linked.of_row(e.0 as usize)).or_default().push(e);
    }
    let mut out = Vec::with_capacity(groups.len());
    for (_, g) in groups {
        if g.len() == 1 {
            out.push((g[0].0 as usize, g[0].1 as usize));
            continue;
        }
        let mut rs: Vec<u32> = g.iter().map(|e| e.0).collect();
        let mut cs: Vec<u32> = g.iter().map(|e| e.1).collect();
        rs.sort_unstable();
        rs.dedup();
        cs.sort_unstable();
        cs.dedup();
        let mut w = vec![0.0f64; rs.len() * cs.len()];
        for &(r, c, x) in &g {
            let (i, j) = (rs.binary_search(&r).expect("a row"), cs.binary_search(&c).expect("a column"));
            w[i * cs.len() + j] = -(weight(x) as f64);
        }
        for (i, j) in crate::assignment::linear_sum_assignment(&w, rs.len(), cs.len()) {
            if w[i * cs.len() + j] != 0.0 {
                out.push((rs[i] as usize, cs[j] as usize));
            }
        }
    }
    out.sort_unstable();
    out
}

/// One frame's contribution to the counts.
#[derive(Clone, Copy, Debug, Default)]
struct FrameDelta {
    misses: [i64; 2],
    objects: [i64; 2],
    false_positives: i64,
    matches: i64,
    cost: f64,
    mismatches: i64,
    duplicates: usize,
}

/// What a frame did in the previous cutoff's pass: the mapping entries it read (its
/// signature), its matches and its counts. When its subset and signature are unchanged in the
/// next pass, its outcome is the same (§4 reads nothing else of the state), so it is replayed.
#[derive(Clone, Debug, Default)]
struct FrameMemo {
    valid: bool,
    sig: Vec<u32>,
    new: Vec<(u32, u32)>,
    delta: FrameDelta,
}

/// One event of one frame, by positions in the frame's type lists (`TypeFrame`).
#[derive(Clone, Copy, Debug)]
struct RawEvent {
    kind: WaymoEventKind,
    gt: Option<usize>,
    pred: Option<usize>,
    /// A switch's previous prediction ID; an eviction's previous ground-truth ID.
    previous: Option<u32>,
    iou: Option<f32>,
}

impl Mot {
    fn new(n_pd: usize, n_gt: usize) -> Mot {
        Mot {
            gt_pd: vec![NONE; n_gt],
            pd_gt: vec![NONE; n_pd],
            stamp: 0,
            pd_slot: vec![(0, 0); n_pd],
            gt_slot: vec![0; n_gt],
            gt_new: vec![0; n_gt],
            m: [Measurement::default(); 2],
            duplicates: 0,
            new: Vec::new(),
            rows: Vec::new(),
            cols: Vec::new(),
            col_of: Vec::new(),
            edges: Vec::new(),
            pd_matched: Vec::new(),
            gt_matched: Vec::new(),
            new_at: Vec::new(),
            record: None,
            hota: None,
            subset: Vec::new(),
            delta: FrameDelta::default(),
        }
    }
}

/// What one frame's evaluation needs besides the state.
struct FrameView<'a> {
    frame: &'a FrameInput,
    tf: &'a TypeFrame,
    shard: &'a ShardFrame,
    cutoff: f32,
    threshold: f32,
}

impl Mot {
    /// One frame (§4.1–§4.6).
    fn eval(&mut self, v: &FrameView) {
        let FrameView { frame, tf, shard, cutoff, threshold } = *v;
        self.stamp += 1;
        let st = self.stamp;
        let iou = |p: usize, g: usize| tf.iou(p, g);
        let pd_id = |p: usize| tf.pred_ids[p] as usize;
        let gt_id = |g: usize| tf.gt_ids[g] as usize;
        // §4.1: the subsets; a repeated prediction ID keeps its first box.
        let duplicates_before = self.duplicates;
        self.rows.clear();
        for &(p, score) in &shard.preds {
            if score >= cutoff {
                let slot = &mut self.pd_slot[pd_id(p)];
                if slot.0 == st {
                    self.duplicates += 1;
                } else {
                    *slot = (st, p);
                    self.rows.push(p);
                }
            }
        }
        for &g in &shard.gts {
            self.gt_slot[gt_id(g)] = st;
        }
        if self.hota.is_some() {
            self.subset.clone_from(&self.rows);
        }
        let raw_gts = shard.gts.len() as i64;
        // §4.2: matches kept from the previous frame (a kept pair's ground truth is in the frame).
        self.new.clear();
        self.new_at.clear();
        let mut cost = 0.0f64;
        for &g in &shard.gts {
            let gid = gt_id(g);
            let p = self.gt_pd[gid];
            if p == NONE || self.pd_slot[p as usize].0 != st {
                continue;
            }
            let pi = self.pd_slot[p as usize].1;
            let x = iou(pi, g);
            if x >= threshold {
                self.new.push((gid as u32, p));
                self.new_at.push((g, pi, x));
                cost += 1.0 - x as f64;
                self.pd_slot[p as usize].0 = 0;
                self.gt_slot[gid] = 0;
            }
        }
        // §4.3: the rest, by a maximum-weight assignment.
        let pd_slot = &self.pd_slot;
        self.rows.retain(|&p| pd_slot[pd_id(p)].0 == st);
        self.cols.clear();
        self.cols.extend(shard.gts.iter().copied().filter(|&g| self.gt_slot[gt_id(g)] == st));
        let (rows, cols) = (&self.rows, &self.cols);
        let (pd_matched, gt_matched) = (&mut self.pd_matched, &mut self.gt_matched);
        pd_matched.clear();
        pd_matched.resize(rows.len(), false);
        gt_matched.clear();
        gt_matched.resize(cols.len(), false);
        if !rows.is_empty() && !cols.is_empty() {
            // The matchable pairs, then a maximum-weight assignment within each connected
            // group of them: pairs that cannot match weigh 0, so the groups do not interact,
            // and a group of one pair is taken as it is.
            self.col_of.resize(tf.gts.len(), (0, 0));
            for (c, &g) in cols.iter().enumerate() {
                self.col_of[g] = (st, c as u32);
            }
            self.edges.clear();
            for (r, &p) in rows.iter().enumerate() {
                for &(g, x) in tf.row(p) {
                    let (at, c) = self.col_of[g as usize];
                    if at == st && x >= threshold {
                        self.edges.push((r as u32, c, x));
                    }
                }
            }
            for (r, c) in matched_groups(&self.edges, rows.len(), cols.len()) {
                let x = iou(rows[r], cols[c]);
                pd_matched[r] = true;
                gt_matched[c] = true;
                self.new.push((gt_id(cols[c]) as u32, pd_id(rows[r]) as u32));
                self.new_at.push((cols[c], rows[r], x));
                cost += 1.0 - x as f64;
            }
        }
        // §4.4: counts.
        let mut d = FrameDelta {
            false_positives: rows.iter().zip(pd_matched.iter()).filter(|(&p, &m)| !m && !tf.pred_nlz[p]).count() as i64,
            matches: self.new.len() as i64,
            cost,
            duplicates: self.duplicates - duplicates_before,
            ..FrameDelta::default()
        };
        for (k, &level) in LEVELS.iter().enumerate() {
            let (mut misses, mut above) = (0i64, 0i64);
            for (&g, &m) in cols.iter().zip(gt_matched.iter()) {
                if !m {
                    if tf.gt_difficulty[g] <= level {
                        misses += 1;
                    } else {
                        above += 1;
                    }
                }
            }
            d.misses[k] = misses;
            d.objects[k] = raw_gts - above;
        }
        // §4.5: mismatches, against the mapping before this frame.
        for &(g, _) in &self.new {
            self.gt_new[g as usize] = st;
        }
        for &(g, p) in &self.new {
            let old = self.gt_pd[g as usize];
            if old != NONE && old != p {
                d.mismatches += 1;
            }
            let g2 = self.pd_gt[p as usize];
            // g2 absent from the frame: neither in the pool of §4.3 nor matched in §4.2.
            if g2 != NONE && self.gt_slot[g2 as usize] != st && self.gt_new[g2 as usize] != st {
                d.mismatches += 1;
            }
        }
        self.add(&d);
        self.delta = d;
        if self.record.is_some() {
            self.record_events(frame, tf);
        }
        if self.hota.is_some() {
            self.hota_frame(tf, shard);
        }
        self.update_mapping();
    }

    /// One frame of the type's HOTA sequence (hota.md §6.3): the ground truth of the subset,
    /// and its predictions except those the counts leave out (unassigned and flagged
    /// `overlap_with_nlz`); the similarity is the float IoU.
    fn hota_frame(&mut self, tf: &TypeFrame, shard: &ShardFrame) {
        let matched: HashSet<usize> = self.new_at.iter().map(|m| m.1).collect();
        let preds: Vec<usize> =
            self.subset.iter().copied().filter(|p| matched.contains(p) || !tf.pred_nlz[*p]).collect();
        let mut pairs = Vec::new();
        for (i, &g) in shard.gts.iter().enumerate() {
            for (j, &p) in preds.iter().enumerate() {
                let x = tf.iou(p, g);
                if x > 0.0 {
                    pairs.push((i, j, x as f64));
                }
            }
        }
        let gt_ids: Vec<u32> = shard.gts.iter().map(|&g| tf.gt_ids[g]).collect();
        let pd_ids: Vec<u32> = preds.iter().map(|&p| tf.pred_ids[p]).collect();
        self.hota.as_mut().expect("asked for").push(&gt_ids, &pd_ids, pairs);
    }

    /// Adds a frame's counts (the duplicates are counted where they are found).
    fn add(&mut self, d: &FrameDelta) {
        for (k, m) in self.m.iter_mut().enumerate() {
            m.misses += d.misses[k];
            m.objects += d.objects[k];
            m.false_positives += d.false_positives;
            m.matches += d.matches;
            m.matching_cost += d.cost;
            m.mismatches += d.mismatches;
        }
    }

    /// §4.6: the frame's matches (`new`, with `gt_new` stamped) written into the mapping.
    fn update_mapping(&mut self) {
        let st = self.stamp;
        for i in 0..self.new.len() {
            let (g, p) = self.new[i];
            let old = self.gt_pd[g as usize];
            if old != NONE && old != p && self.pd_gt[old as usize] == g {
                self.pd_gt[old as usize] = NONE;
            }
            let g2 = self.pd_gt[p as usize];
            if g2 != NONE && g2 != g && self.gt_new[g2 as usize] != st {
                self.gt_pd[g2 as usize] = NONE;
            }
            self.gt_pd[g as usize] = p;
            self.pd_gt[p as usize] = g;
        }
    }

    /// The mapping entries a frame reads: each ground truth's prediction and each prediction's
    /// (above the cutoff) ground truth.
    fn signature(&self, tf: &TypeFrame, shard: &ShardFrame, cutoff: f32, out: &mut Vec<u32>) {
        out.clear();
        out.extend(shard.gts.iter().map(|&g| self.gt_pd[tf.gt_ids[g] as usize]));
        out.extend(shard.preds.iter().filter(|p| p.1 >= cutoff).map(|&(p, _)| self.pd_gt[tf.pred_ids[p] as usize]));
    }

    /// A frame as it was evaluated in the previous pass ([`FrameMemo`]).
    fn replay(&mut self, memo: &FrameMemo) {
        self.stamp += 1;
        let st = self.stamp;
        self.new.clear();
        self.new.extend_from_slice(&memo.new);
        for &(g, _) in &memo.new {
            self.gt_new[g as usize] = st;
        }
        self.add(&memo.delta);
        self.duplicates += memo.delta.duplicates;
        self.update_mapping();
    }
}

impl Mot {
    /// The frame's matches, switches (§4.5's two kinds), false positives and LEVEL_2 misses,
    /// before the mapping is updated (a switch names the previous prediction).
    fn record_events(&mut self, frame: &FrameInput, tf: &TypeFrame) {
        let st = self.stamp;
        let mut ev = Vec::new();
        for (&(g, p), &(gi, pi, x)) in self.new.iter().zip(&self.new_at) {
            let old = self.gt_pd[g as usize];
            let switched = old != NONE && old != p;
            ev.push(RawEvent {
                kind: if switched { WaymoEventKind::IdSwitch } else { WaymoEventKind::Match },
                gt: Some(gi),
                pred: Some(pi),
                previous: switched.then_some(old),
                iou: Some(x),
            });
            let g2 = self.pd_gt[p as usize];
            if g2 != NONE && self.gt_slot[g2 as usize] != st && self.gt_new[g2 as usize] != st {
                ev.push(RawEvent {
                    kind: WaymoEventKind::Eviction,
                    gt: Some(gi),
                    pred: Some(pi),
                    previous: Some(g2),
                    iou: Some(x),
                });
            }
        }
        for (&p, &m) in self.rows.iter().zip(&self.pd_matched) {
            if !m && !frame.preds[tf.preds[p]].nlz {
                ev.push(RawEvent {
                    kind: WaymoEventKind::FalsePositive,
                    gt: None,
                    pred: Some(p),
                    previous: None,
                    iou: None,
                });
            }
        }
        for (&g, &m) in self.cols.iter().zip(&self.gt_matched) {
            if !m {
                ev.push(RawEvent { kind: WaymoEventKind::Miss, gt: Some(g), pred: None, previous: None, iou: None });
            }
        }
        self.record.as_mut().expect("recording").extend(ev);
    }
}

/// What an event of the Waymo matching is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum WaymoEventKind {
    Match,
    /// A match whose object was mapped to another prediction before (§4.5, first rule).
    IdSwitch,
    /// A prediction matched to a new object while the object it was mapped to is absent from
    /// the frame (§4.5, second rule).
    Eviction,
    FalsePositive,
    /// A LEVEL_2 miss.
    Miss,
}

/// A box of an event: ID and centre (vehicle frame).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EventBox {
    pub id: String,
    pub center: [f64; 3],
}

/// One event of the Waymo matching, at its type's chosen cutoff.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct WaymoEvent {
    pub context: String,
    pub timestamp: i64,
    /// Frame index within the context.
    pub frame: usize,
    pub kind: WaymoEventKind,
    #[serde(serialize_with = "type_name")]
    pub object_type: ObjectType,
    pub gt: Option<EventBox>,
    pub pred: Option<EventBox>,
    /// A switch's previous prediction ID, an eviction's previous ground-truth ID.
    pub previous: Option<String>,
    pub iou: Option<f32>,
    pub score: Option<f32>,
    /// The score cutoff of the pass: the type's LEVEL_2 best (unfloored when MOTA ≤ 0).
    pub cutoff: f32,
}

fn type_name<S: serde::Serializer>(t: &ObjectType, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(t.name())
}

/// The cutoff a type's events are taken at: its LEVEL_2 best (§5.2), or the cutoff of the
/// highest MOTA when the library floors it.
pub fn event_cutoff(e: &WaymoEval, t: ObjectType) -> f32 {
    let b = type_level(&e.breakdowns, t, 2);
    if b.mota > 0.0 {
        b.score_cutoff
    } else {
        b.unfloored_cutoff
    }
}

/// Every frame's events of the `OBJECT_TYPE` matching at LEVEL_2, each type at
/// [`event_cutoff`]: the passes that produced the evaluation's counts, replayed with their
/// events kept (so the switches, false positives and misses are the evaluation's own).
pub fn failure_events(contexts: &[ContextInput], cfg: &Config, e: &WaymoEval) -> Vec<WaymoEvent> {
    failure_events_at(contexts, cfg, ObjectType::ALL.map(|t| event_cutoff(e, t)))
}

/// [`failure_events`] at given score cutoffs, one per type in proto order (a crop keeps the
/// cutoffs of the whole input's evaluation).
pub fn failure_events_at(contexts: &[ContextInput], cfg: &Config, cutoffs: [f32; 4]) -> Vec<WaymoEvent> {
    let per: Vec<Vec<WaymoEvent>> = contexts
        .par_iter()
        .map(|c| {
            let tfs: Vec<[TypeFrame; 4]> = c.frames.iter().map(type_frames).collect();
            let mut out = Vec::new();
            for t in ObjectType::ALL {
                let cutoff = cutoffs[t.index()];
                let shard_frames = shard_frames(c, &tfs, Generator::ObjectType, t.index());
                let mut mot = Mot::new(c.pred_ids.len(), c.gt_ids.len());
                for (k, ((f, tf), sf)) in c.frames.iter().zip(&tfs).zip(&shard_frames).enumerate() {
                    let tf = &tf[t.index()];
                    mot.record = Some(Vec::new());
                    let threshold = cfg.iou_thresholds[t.index()];
                    mot.eval(&FrameView { frame: f, tf, shard: sf, cutoff, threshold });
                    for r in mot.record.take().expect("recorded") {
                        let gt = r.gt.map(|g| &f.gts[tf.gts[g]]);
                        let pd = r.pred.map(|p| &f.preds[tf.preds[p]]);
                        let previous = r.previous.map(|id| match r.kind {
                            WaymoEventKind::Eviction => c.gt_ids[id as usize].clone(),
                            _ => c.pred_ids[id as usize].clone(),
                        });
                        out.push(WaymoEvent {
                            context: c.name.clone(),
                            timestamp: f.timestamp,
                            frame: k,
                            kind: r.kind,
                            object_type: t,
                            gt: gt.map(|b| EventBox { id: c.gt_ids[b.id as usize].clone(), center: b.bx.center }),
                            pred: pd.map(|b| EventBox { id: c.pred_ids[b.id as usize].clone(), center: b.bx.center }),
                            previous,
                            iou: r.iou,
                            score: pd.map(|b| b.score),
                            cutoff,
                        });
                    }
                }
            }
            out
        })
        .collect();
    per.into_iter().flatten().collect()
}

/// An event as the debugger's failure event: its prediction named by `pred_id` (the
/// recording's number of a prediction ID), its boxes' centres placed by `place` (vehicle →
/// the recording's frame). An eviction is an ID switch with the prediction only; a match a
/// true positive.
pub fn frame_event(
    e: &WaymoEvent,
    pred_id: impl Fn(&str) -> Option<u32>,
    place: impl Fn([f64; 3]) -> [f64; 2],
) -> crate::eval::nuscenes::FrameEvent {
    use crate::eval::nuscenes::{FailureKind, FrameEvent};
    let kind = match e.kind {
        WaymoEventKind::Match => FailureKind::Tp,
        WaymoEventKind::IdSwitch | WaymoEventKind::Eviction => FailureKind::IdSwitch,
        WaymoEventKind::FalsePositive => FailureKind::Fp,
        WaymoEventKind::Miss => FailureKind::Fn,
    };
    let previous_pred = match e.kind {
        WaymoEventKind::IdSwitch => e.previous.as_deref().and_then(&pred_id).map(|n| n.to_string()),
        _ => None,
    };
    let distance = match (&e.gt, &e.pred) {
        (Some(g), Some(p)) => Some((g.center[0] - p.center[0]).hypot(g.center[1] - p.center[1])),
        _ => None,
    };
    FrameEvent {
        kind,
        class: crate::data::waymo::input::tracker_class(e.object_type, true).expect("every type has a class"),
        gt: e.gt.as_ref().map(|b| (b.id.clone(), place(b.center))),
        pred: e.pred.as_ref().and_then(|b| Some((pred_id(&b.id)?.to_string(), place(b.center)))),
        distance,
        previous_pred,
        score: e.score.map(|s| s as f64),
    }
}

/// HOTA and the identity metrics per type (hota.md §6.3): the `OBJECT_TYPE` matching at
/// LEVEL_2, each type at [`event_cutoff`], one sequence per context. Types without a box on
/// either side are left out; `keep` keeps the input (`--hota-input`).
pub fn hota(contexts: &[ContextInput], cfg: &Config, e: &WaymoEval, keep: bool) -> Vec<(ObjectType, ClassHota)> {
    let per: Vec<Vec<Sequence>> = contexts
        .par_iter()
        .map(|c| {
            let tfs: Vec<[TypeFrame; 4]> = c.frames.iter().map(type_frames).collect();
            ObjectType::ALL
                .iter()
                .map(|&t| {
                    let cutoff = event_cutoff(e, t);
                    let shard_frames = shard_frames(c, &tfs, Generator::ObjectType, t.index());
                    let mut mot = Mot::new(c.pred_ids.len(), c.gt_ids.len());
                    mot.hota = Some(SequenceBuilder::default());
                    for ((f, tf), sf) in c.frames.iter().zip(&tfs).zip(&shard_frames) {
                        let view = FrameView {
                            frame: f,
                            tf: &tf[t.index()],
                            shard: sf,
                            cutoff,
                            threshold: cfg.iou_thresholds[t.index()],
                        };
                        mot.eval(&view);
                    }
                    mot.hota.take().expect("asked for").finish()
                })
                .collect()
        })
        .collect();
    let mut by_type: [Vec<(String, Sequence)>; 4] = Default::default();
    for (c, seqs) in contexts.iter().zip(per) {
        for (k, s) in seqs.into_iter().enumerate() {
            by_type[k].push((c.name.clone(), s));
        }
    }
    let mut out = Vec::new();
    for (t, seqs) in ObjectType::ALL.into_iter().zip(by_type) {
        if seqs.iter().all(|(_, s)| s.num_gt_ids + s.num_tracker_ids == 0) {
            continue;
        }
        out.push((t, ClassHota::of_sequences(seqs, event_cutoff(e, t) as f64, true, keep)));
    }
    out
}

/// The per-frame data of one shard of a context.
fn shard_frames(c: &ContextInput, tfs: &[[TypeFrame; 4]], g: Generator, s: usize) -> Vec<ShardFrame> {
    let t = g.shard_type(s);
    c.frames
        .iter()
        .zip(tfs)
        .map(|(f, tf)| {
            let tf = &tf[t.index()];
            let in_shard = |b: &EvalBox| g.shard_of(b.kind, &b.bx) == s;
            ShardFrame {
                preds: (0..tf.preds.len())
                    .filter(|&p| in_shard(&f.preds[tf.preds[p]]))
                    .map(|p| (p, f.preds[tf.preds[p]].score))
                    .collect(),
                gts: (0..tf.gts.len()).filter(|&q| in_shard(&f.gts[tf.gts[q]])).collect(),
            }
        })
        .collect()
}

/// Measurements of one context: `[breakdown shard][cutoff][level]`, shards in §2.1's order.
fn context_measurements(c: &ContextInput, cfg: &Config) -> (Vec<Vec<[Measurement; 2]>>, usize) {
    let tfs: Vec<[TypeFrame; 4]> = c.frames.iter().map(type_frames).collect();
    let mut out = Vec::new();
    let mut duplicates = 0;
    for g in Generator::ALL {
        for s in 0..g.shards() {
            let t = g.shard_type(s);
            let shard_frames = shard_frames(c, &tfs, g, s);
            let mut per_cutoff: Vec<[Measurement; 2]> = Vec::with_capacity(cfg.score_cutoffs.len());
            // Per frame, the passes at which a prediction drops out of its subset.
            let drops: Vec<Vec<usize>> = shard_frames
                .iter()
                .map(|f| {
                    let mut d: Vec<usize> =
                        f.preds.iter().map(|p| cfg.score_cutoffs.partition_point(|&c| c <= p.1)).collect();
                    d.sort_unstable();
                    d.dedup();
                    d
                })
                .collect();
            // The passes at which any subset of the shard changes.
            let n_cutoffs = cfg.score_cutoffs.len();
            let mut changes = vec![false; n_cutoffs];
            for &d in drops.iter().flatten().filter(|&&d| d < n_cutoffs) {
                changes[d] = true;
            }
            let mut memos: Vec<FrameMemo> = vec![FrameMemo::default(); shard_frames.len()];
            let mut sig = Vec::new();
            for (k, &cutoff) in cfg.score_cutoffs.iter().enumerate() {
                // No score in [previous cutoff, this cutoff): the same subsets, the same counts.
                if k > 0 && !changes[k] {
                    let same = per_cutoff[k - 1];
                    per_cutoff.push(same);
                    continue;
                }
                let mut mot = Mot::new(c.pred_ids.len(), c.gt_ids.len());
                for (i, ((f, tf), sf)) in c.frames.iter().zip(&tfs).zip(&shard_frames).enumerate() {
                    // A frame with neither ground truth nor a prediction above the cutoff in the
                    // shard changes nothing (§4 on empty subsets), so it is skipped.
                    if sf.gts.is_empty() && !sf.preds.iter().any(|p| p.1 >= cutoff) {
                        continue;
                    }
                    let tf = &tf[t.index()];
                    mot.signature(tf, sf, cutoff, &mut sig);
                    let memo = &mut memos[i];
                    let same_subset = k > 0 && drops[i].binary_search(&k).is_err();
                    if memo.valid && same_subset && memo.sig == sig {
                        mot.replay(memo);
                        continue;
                    }
                    let view = FrameView { frame: f, tf, shard: sf, cutoff, threshold: cfg.iou_thresholds[t.index()] };
                    mot.eval(&view);
                    memo.valid = true;
                    std::mem::swap(&mut memo.sig, &mut sig);
                    memo.new.clear();
                    memo.new.extend_from_slice(&mot.new);
                    memo.delta = mot.delta;
                }
                if g == Generator::ObjectType && k == 0 {
                    duplicates += mot.duplicates;
                }
                per_cutoff.push(mot.m);
            }
            out.push(per_cutoff);
        }
    }
    (out, duplicates)
}

/// One breakdown's metrics at its best cutoff (§5.2), with the counts there.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BreakdownMetrics {
    #[serde(skip)]
    pub name: String,
    pub mota: f32,
    pub motp: f32,
    pub miss: f32,
    pub mismatch: f32,
    pub fp: f32,
    pub score_cutoff: f32,
    /// The library's `num_objects_gt`: that of the last cutoff with any object (§5.2).
    pub num_objects_gt: i64,
    /// cbmot's: the highest MOTA before the floor at 0 (§5.2) and its (lowest) cutoff; the
    /// counts below are at this cutoff, so that a breakdown the library reports as all zeros
    /// still shows what went wrong.
    pub unfloored_mota: f32,
    pub unfloored_cutoff: f32,
    /// Objects at that cutoff (they differ across cutoffs by the LEVEL_2 boxes a LEVEL_1
    /// evaluation leaves out, §4.4).
    pub objects: i64,
    pub misses: i64,
    pub false_positives: i64,
    pub mismatches: i64,
    pub matches: i64,
}

/// §5.2: the first cutoff with the highest positive MOTA.
fn best_cutoff(name: String, ms: &[Measurement], cutoffs: &[f32]) -> BreakdownMetrics {
    let mut best = BreakdownMetrics {
        name,
        mota: 0.0,
        motp: 0.0,
        miss: 0.0,
        mismatch: 0.0,
        fp: 0.0,
        score_cutoff: 0.0,
        num_objects_gt: 0,
        unfloored_mota: f32::NEG_INFINITY,
        unfloored_cutoff: 0.0,
        objects: 0,
        misses: 0,
        false_positives: 0,
        mismatches: 0,
        matches: 0,
    };
    for (m, &cutoff) in ms.iter().zip(cutoffs) {
        if m.objects == 0 {
            continue;
        }
        let n = m.objects as f32;
        best.num_objects_gt = m.objects;
        let miss = m.misses as f32 / n;
        let fp = m.false_positives as f32 / n;
        let mismatch = m.mismatches as f32 / n;
        let mota = (1.0 - (miss + fp + mismatch) as f64) as f32;
        if best.unfloored_mota < mota {
            best.unfloored_mota = mota;
            best.unfloored_cutoff = cutoff;
            best.objects = m.objects;
            best.misses = m.misses;
            best.false_positives = m.false_positives;
            best.mismatches = m.mismatches;
            best.matches = m.matches;
        }
        if best.mota < mota {
            best.mota = mota;
            best.motp = if m.matches > 0 { (m.matching_cost / m.matches as f64) as f32 } else { 0.0 };
            best.miss = miss;
            best.mismatch = mismatch;
            best.fp = fp;
            best.score_cutoff = cutoff;
        }
    }
    if best.unfloored_mota == f32::NEG_INFINITY {
        best.unfloored_mota = 0.0;
    }
    best
}

/// The whole evaluation.
#[derive(Clone, Debug)]
pub struct WaymoEval {
    /// The 32 official breakdowns in the library's order (§2.1).
    pub breakdowns: Vec<BreakdownMetrics>,
    /// `ALL_NS_LEVEL_1`, `ALL_NS_LEVEL_2` (§5.3).
    pub leaderboard: Vec<BreakdownMetrics>,
    pub contexts: usize,
    pub frames: usize,
    /// Prediction boxes dropped for repeating an ID within a frame (§1.2).
    pub duplicate_predictions: usize,
    /// HOTA and the identity metrics per type, when computed ([`hota`]).
    pub hota: Vec<(ObjectType, ClassHota)>,
}

/// Evaluates grouped contexts (§5.1). Contexts run in parallel; the sums do not depend on it.
pub fn evaluate(contexts: &[ContextInput], cfg: &Config) -> WaymoEval {
    let per: Vec<(Vec<Vec<[Measurement; 2]>>, usize)> =
        contexts.par_iter().map(|c| context_measurements(c, cfg)).collect();
    let n_shards: usize = Generator::ALL.iter().map(|g| g.shards()).sum();
    let mut sum = vec![vec![[Measurement::default(); 2]; cfg.score_cutoffs.len()]; n_shards];
    for (ms, _) in &per {
        for (s, cut) in ms.iter().enumerate() {
            for (k, lv) in cut.iter().enumerate() {
                for l in 0..2 {
                    sum[s][k][l].add(&lv[l]);
                }
            }
        }
    }
    let names = breakdown_names();
    let mut breakdowns = Vec::with_capacity(names.len());
    for (s, cut) in sum.iter().enumerate() {
        for l in 0..2 {
            let ms: Vec<Measurement> = cut.iter().map(|lv| lv[l]).collect();
            breakdowns.push(best_cutoff(names[2 * s + l].clone(), &ms, &cfg.score_cutoffs));
        }
    }
    let leaderboard = LEVELS.iter().map(|&l| leaderboard_mean(&breakdowns, l)).collect();
    WaymoEval {
        breakdowns,
        leaderboard,
        contexts: contexts.len(),
        frames: contexts.iter().map(|c| c.frames.len()).sum(),
        duplicate_predictions: per.iter().map(|p| p.1).sum(),
        hota: Vec::new(),
    }
}

/// §5.3: the mean over vehicle, pedestrian and cyclist of one level's `OBJECT_TYPE` values.
/// A type's `OBJECT_TYPE` breakdown at a level.
pub fn type_level(b: &[BreakdownMetrics], t: ObjectType, level: u8) -> &BreakdownMetrics {
    let name = format!("OBJECT_TYPE_{}_LEVEL_{level}", t.proto_name());
    b.iter().find(|m| m.name == name).expect("every type has a breakdown")
}

fn leaderboard_mean(b: &[BreakdownMetrics], level: u8) -> BreakdownMetrics {
    let of = |t: ObjectType| type_level(b, t, level);
    let three = [of(ObjectType::Vehicle), of(ObjectType::Pedestrian), of(ObjectType::Cyclist)];
    let mean = |f: fn(&BreakdownMetrics) -> f32| (three.iter().map(|m| f(m) as f64).sum::<f64>() / 3.0) as f32;
    let total = |f: fn(&BreakdownMetrics) -> i64| three.iter().map(|m| f(m)).sum::<i64>();
    BreakdownMetrics {
        name: format!("ALL_NS_LEVEL_{level}"),
        mota: mean(|m| m.mota),
        motp: mean(|m| m.motp),
        miss: mean(|m| m.miss),
        mismatch: mean(|m| m.mismatch),
        fp: mean(|m| m.fp),
        score_cutoff: f32::NAN,
        num_objects_gt: total(|m| m.num_objects_gt),
        unfloored_mota: mean(|m| m.unfloored_mota),
        unfloored_cutoff: f32::NAN,
        objects: total(|m| m.objects),
        misses: total(|m| m.misses),
        false_positives: total(|m| m.false_positives),
        mismatches: total(|m| m.mismatches),
        matches: total(|m| m.matches),
    }
}

impl WaymoEval {
    /// `waymo_tracking_metrics.json` (§7): keyed by breakdown name, in the library's order.
    /// With `curves`, each type's HOTA fields per α too.
    pub fn to_json(&self, curves: bool) -> serde_json::Value {
        let mut map = serde_json::Map::new();
        for m in self.breakdowns.iter().chain(&self.leaderboard) {
            let mut v = serde_json::to_value(m).expect("metrics serialize");
            if m.score_cutoff.is_nan() {
                let o = v.as_object_mut().expect("an object");
                o.remove("score_cutoff");
                o.remove("unfloored_cutoff");
            }
            map.insert(m.name.clone(), v);
        }
        if !self.hota.is_empty() {
            let mut h = serde_json::Map::new();
            for (t, c) in &self.hota {
                h.insert(t.name().to_string(), c.to_json(curves));
            }
            let mean: serde_json::Map<String, serde_json::Value> =
                super::hota::KEYS.iter().map(|k| (k.to_string(), serde_json::json!(self.hota_mean(k)))).collect();
            h.insert("mean".into(), serde_json::Value::Object(mean));
            map.insert("hota".into(), serde_json::Value::Object(h));
            map.insert(
                "hota_cfg".into(),
                serde_json::json!({
                    "reference": "TrackEval HOTA and Identity (docs/spec/hota.md)",
                    "similarity": HOTA_SIMILARITY,
                    "alphas": "0.05 to 0.95 by 0.05, averaged",
                    "identity_threshold": super::hota::IDENTITY_THRESHOLD,
                    "boxes": "the OBJECT_TYPE matching at LEVEL_2 at each type's cutoff: every ground-truth box, predictions but those unassigned in a no-label zone",
                    "mean": "over vehicle, pedestrian and cyclist, as the leaderboard's",
                }),
            );
        }
        serde_json::Value::Object(map)
    }

    /// A HOTA key's mean over vehicle, pedestrian and cyclist (those with boxes; NaN for none).
    pub fn hota_mean(&self, key: &str) -> f64 {
        let v: Vec<f64> = self.hota.iter().filter(|(t, _)| *t != ObjectType::Sign).map(|(_, c)| c.value(key)).collect();
        if v.is_empty() {
            f64::NAN
        } else {
            v.iter().sum::<f64>() / v.len() as f64
        }
    }
}

/// How HOTA is computed on Waymo, for the table's title and `hota_cfg`.
pub const HOTA_SIMILARITY: &str = "3D IoU, as the matching's (stored as a float)";

/// The printed table: every breakdown at its best cutoff, then the leaderboard's means.
pub fn table(e: &WaymoEval) -> String {
    let mut s = format!(
        "Waymo tracking metrics: {} contexts, {} frames; each breakdown at its best score cutoff\n",
        e.contexts, e.frames
    );
    s.push_str(&format!(
        "{:<40} {:>7} {:>7} {:>7} {:>8} {:>7} {:>6} {:>8} {:>7} {:>6} {:>6}\n",
        "breakdown", "MOTA", "MOTP", "miss", "mismatch", "FP", "cutoff", "objects", "misses", "IDS", "FPs"
    ));
    let row = |m: &BreakdownMetrics| {
        let cutoff = if m.score_cutoff.is_nan() { "-".to_string() } else { format!("{:.2}", m.score_cutoff) };
        let mut line = format!(
            "{:<40} {:>7.4} {:>7.4} {:>7.4} {:>8.4} {:>7.4} {:>6} {:>8} {:>7} {:>6} {:>6}",
            m.name,
            m.mota,
            m.motp,
            m.miss,
            m.mismatch,
            m.fp,
            cutoff,
            m.objects,
            m.misses,
            m.mismatches,
            m.false_positives
        );
        if m.objects == 0 {
            line.push_str("  no objects");
        } else if m.unfloored_mota <= 0.0 && !m.unfloored_cutoff.is_nan() {
            // The library reports zeros: say why, with the counts of the best cutoff.
            line.push_str(&format!(
                "  MOTA <= 0 at every cutoff: counts at {:.2} (MOTA {:.4})",
                m.unfloored_cutoff, m.unfloored_mota
            ));
        }
        line.push('\n');
        line
    };
    for m in &e.breakdowns {
        s.push_str(&row(m));
    }
    s.push_str(
        "objects, misses, IDS (mismatches) and FPs are counts at the cutoff; zeros where MOTA <= 0 are the library's\n",
    );
    s.push_str("leaderboard: mean over vehicle, pedestrian and cyclist (counts summed)\n");
    for m in &e.leaderboard {
        s.push_str(&row(m));
    }
    if !e.hota.is_empty() {
        s.push_str(&hota_table(e));
    }
    s
}

/// HOTA and the identity metrics per type, with the cutoff of its boxes, and the mean.
fn hota_table(e: &WaymoEval) -> String {
    use std::fmt::Write as _;
    let cols = ["hota", "deta", "assa", "loca", "idf1", "idr", "idp"];
    let mut s = format!(
        "\nHOTA and identity (TrackEval's; similarity {HOTA_SIMILARITY}; OBJECT_TYPE at LEVEL_2, each type at its cutoff)\n"
    );
    let _ = write!(s, "{:<12}", "type");
    for c in cols {
        let _ = write!(s, "{:>8}", c.to_uppercase());
    }
    let _ = writeln!(s, "{:>8}", "CUTOFF");
    for (t, h) in &e.hota {
        let _ = write!(s, "{:<12}", t.name());
        for m in cols {
            let _ = write!(s, "{:>8.3}", h.value(m));
        }
        let _ = writeln!(s, "{:>8.2}", h.threshold);
    }
    let _ = write!(s, "{:<12}", "mean");
    for m in cols {
        let _ = write!(s, "{:>8.3}", e.hota_mean(m));
    }
    s.push_str("   (vehicle, pedestrian, cyclist)\n");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bx(x: f64, y: f64) -> WaymoBox {
        WaymoBox { center: [x, y, 0.0], length: 4.0, width: 2.0, height: 1.5, heading: 0.0 }
    }

    fn obj(ts: i64, id: &str, x: f64, score: f32, difficulty: u8) -> WaymoObject {
        WaymoObject {
            context: "c".into(),
            timestamp: ts,
            bx: bx(x, 0.0),
            kind: ObjectType::Vehicle,
            id: id.into(),
            score,
            overlap_with_nlz: false,
            detection_difficulty: 0,
            tracking_difficulty: difficulty,
            speed: None,
        }
    }

    fn vehicle_l(e: &WaymoEval, level: u8) -> BreakdownMetrics {
        let name = format!("OBJECT_TYPE_TYPE_VEHICLE_LEVEL_{level}");
        e.breakdowns.iter().find(|b| b.name == name).unwrap().clone()
    }

    #[test]
    fn names_are_the_librarys() {
        let n = breakdown_names();
        assert_eq!(n.len(), 32);
        assert_eq!(n[0], "OBJECT_TYPE_TYPE_VEHICLE_LEVEL_1");
        assert_eq!(n[7], "OBJECT_TYPE_TYPE_CYCLIST_LEVEL_2");
        assert_eq!(n[8], "RANGE_TYPE_VEHICLE_[0, 30)_LEVEL_1");
        assert_eq!(n[31], "RANGE_TYPE_CYCLIST_[50, +inf)_LEVEL_2");
        let c = Config::default();
        assert_eq!(c.score_cutoffs.len(), 101);
        assert_eq!(c.score_cutoffs[7], 0.07f32);
    }

    #[test]
    fn iou_of_known_boxes() {
        let a = bx(0.0, 0.0);
        assert_eq!(iou_3d(&a, &a), 1.0);
        // Shifted by 1 m along the length: overlap 3×2×1.5 of union 2·12 − 9.
        assert!((iou_3d(&a, &bx(1.0, 0.0)) - (9.0 / 15.0) as f32).abs() < 1e-7);
        // Turned by 90°: a 2×2 square in common.
        let turned = WaymoBox { heading: std::f64::consts::FRAC_PI_2, ..a };
        assert!((iou_3d(&a, &turned) - (6.0 / 18.0) as f32).abs() < 1e-6);
        // Stacked above: vertical extents touch, zero overlap.
        assert_eq!(iou_3d(&a, &WaymoBox { center: [0.0, 0.0, 1.5], ..a }), 0.0);
        assert_eq!(iou_3d(&a, &WaymoBox { width: 0.01, ..a }), 0.0);
    }

    /// §2.3/§4.4 on a hand-made case: a LEVEL_2 object missed is left out of LEVEL_1 but is a
    /// miss at LEVEL_2; matched, it counts at both.
    #[test]
    fn tracking_difficulty_decides_the_level() {
        let gts = vec![
            obj(1, "a", 0.0, 1.0, 1),
            obj(1, "b", 10.0, 1.0, 2),
            obj(2, "a", 0.0, 1.0, 1),
            obj(2, "b", 10.0, 1.0, 2),
        ];
        // Only "a" is tracked.
        let preds = vec![obj(1, "t1", 0.1, 0.9, 0), obj(2, "t1", 0.1, 0.9, 0)];
        let e = evaluate(&group(&preds, &gts), &Config::default());
        let (l1, l2) = (vehicle_l(&e, 1), vehicle_l(&e, 2));
        assert_eq!((l1.objects, l1.misses, l1.mota), (2, 0, 1.0));
        assert_eq!((l2.objects, l2.misses, l2.mota), (4, 2, 0.5));
        // Tracked too: "b" counts at LEVEL_1 as matched.
        let mut both = preds.clone();
        both.push(obj(1, "t2", 10.1, 0.9, 0));
        let e = evaluate(&group(&both, &gts), &Config::default());
        let l1 = vehicle_l(&e, 1);
        assert_eq!((l1.objects, l1.matches), (3, 3));
        // The library's num_objects_gt is the last cutoff's (1.0: no predictions, "b" left out).
        assert_eq!(l1.num_objects_gt, 2);
    }

    /// §4.2/§4.5: a kept match survives a better-IoU rival; a swap counts two mismatches, an
    /// eviction of an absent object one.
    #[test]
    fn kept_matches_and_mismatches() {
        let gts = vec![obj(1, "a", 0.0, 1.0, 0), obj(2, "a", 0.0, 1.0, 0)];
        // t1 holds "a" at frame 1; at frame 2 t2 overlaps "a" better but t1 still can match.
        let preds = vec![obj(1, "t1", 0.3, 0.9, 0), obj(2, "t1", 0.3, 0.9, 0), obj(2, "t2", 0.0, 0.9, 0)];
        let l = vehicle_l(&evaluate(&group(&preds, &gts), &Config::default()), 2);
        assert_eq!((l.matches, l.mismatches, l.false_positives), (2, 0, 1));
        // Swap: frame 1 t1→a, t2→b; frame 2 t1→b, t2→a.
        let gts = vec![
            obj(1, "a", 0.0, 1.0, 0),
            obj(1, "b", 20.0, 1.0, 0),
            obj(2, "a", 0.0, 1.0, 0),
            obj(2, "b", 20.0, 1.0, 0),
        ];
        let preds = vec![
            obj(1, "t1", 0.0, 0.9, 0),
            obj(1, "t2", 20.0, 0.9, 0),
            obj(2, "t1", 20.0, 0.9, 0),
            obj(2, "t2", 0.0, 0.9, 0),
        ];
        let l = vehicle_l(&evaluate(&group(&preds, &gts), &Config::default()), 2);
        assert_eq!((l.matches, l.mismatches), (4, 2));
        // Eviction: frame 1 t1→a, frame 2 "a" is gone and t1 takes "b" (new to the mapping).
        let gts = vec![obj(1, "a", 0.0, 1.0, 0), obj(2, "b", 20.0, 1.0, 0)];
        let preds = vec![obj(1, "t1", 0.0, 0.9, 0), obj(2, "t1", 20.0, 0.9, 0)];
        let l = vehicle_l(&evaluate(&group(&preds, &gts), &Config::default()), 2);
        assert_eq!((l.matches, l.mismatches), (2, 1));
    }

    /// §1.2 and §5.2: a repeated ID's second box is neither match nor false positive; the best
    /// cutoff is the lowest of equal MOTAs, and a negative MOTA everywhere reports zeros.
    #[test]
    fn duplicates_ties_and_the_floor() {
        let gts = vec![obj(1, "a", 0.0, 1.0, 0)];
        let preds = vec![obj(1, "t1", 0.0, 0.5, 0), obj(1, "t1", 30.0, 0.5, 0)];
        let e = evaluate(&group(&preds, &gts), &Config::default());
        let l = vehicle_l(&e, 2);
        assert_eq!((l.mota, l.false_positives, l.score_cutoff), (1.0, 0, 0.0));
        assert_eq!(e.duplicate_predictions, 1);
        let preds = vec![obj(1, "t1", 40.0, 0.5, 0), obj(1, "t2", 50.0, 0.5, 0)];
        let l = vehicle_l(&evaluate(&group(&preds, &gts), &Config::default()), 2);
        // At cutoffs ≤ 0.5: MOTA 1 − (1 + 2) < 0; above: 1 − 1 = 0, not > 0.
        assert_eq!((l.mota, l.score_cutoff, l.miss), (0.0, 0.0, 0.0));
    }
}
