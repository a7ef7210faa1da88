//! nuScenes tracking evaluation, identical to the official devkit 1.2.0 (`tracking_nips_2019`).
//! The algorithm and its numerics follow the evaluation spec (docs/spec/nuscenes-eval.md) section
//! by section (§ numbers below).

use std::collections::HashMap;

use rayon::prelude::*;
use serde::Serialize;

use super::clear::{Accumulator, Event, EventKind, TrackStats};
use super::numeric::{devkit_distance, hypot_distance, np_interp, np_mean, np_nanmean, recall_grid, slerp};
use crate::data::nuscenes::GroundTruth;
use crate::detections::Class;

/// §1: class ranges (m), in `Class::TRACKING` order.
pub const CLASS_RANGE: [f64; 7] = [40.0, 50.0, 50.0, 40.0, 40.0, 50.0, 50.0];
pub const DIST_TH_TP: f64 = 2.0;
pub const NUM_THRESHOLDS: usize = 40;
pub const MAX_BOXES_PER_SAMPLE: usize = 500;

/// Weights of the interpolation of track holes (§4.3).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Interpolation {
    /// The devkit 1.2.0 weights, mirrored in time (the official numbers).
    #[default]
    Devkit,
    /// The corrected linear weights.
    Linear,
}

/// Centre distance arithmetic (§9.1).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum DistanceMode {
    /// The devkit's scikit-learn/OpenBLAS arithmetic, bit for bit.
    #[default]
    Devkit,
    /// The geometric distance.
    Hypot,
}

/// Which scores of the unthresholded pass set the recall thresholds (§5.3).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum ThresholdScores {
    /// The devkit's: every prediction of the frame whose ID is among the frame's matched IDs, so
    /// an ID written on two boxes counts twice when one of them is matched.
    #[default]
    Devkit,
    /// Each matched prediction once (the same as the devkit's when IDs are unique in a frame).
    MatchedBoxes,
}

crate::choices!(Interpolation { Devkit = "devkit", Linear = "linear" });
crate::choices!(ThresholdScores { Devkit = "devkit", MatchedBoxes = "matched-boxes" });
crate::choices!(DistanceMode { Devkit = "devkit", Hypot = "hypot" });
crate::choices!(HotaSimilarity { Center = "center", Iou3d = "iou3d" });

/// The similarity of a GT and a predicted box that HOTA takes (`--hota-similarity`, hota.md §6.1).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum HotaSimilarity {
    /// `max(0, 1 − d / 2 m)` of the centre distance on the ground plane (Argoverse 2's).
    #[default]
    Center,
    /// The 3D IoU of the boxes (footprints rotated by their yaw, vertical extents).
    Iou3d,
}

impl HotaSimilarity {
    /// How outputs state it.
    pub fn text(self) -> &'static str {
        match self {
            HotaSimilarity::Center => "center distance on the ground plane: max(0, 1 - d / 2 m)",
            HotaSimilarity::Iou3d => "3D IoU of the boxes (rotated footprints times vertical overlap)",
        }
    }

    /// As the table's title states it.
    pub fn short(self) -> &'static str {
        match self {
            HotaSimilarity::Center => "max(0, 1 - d / 2 m) of the centre distance",
            HotaSimilarity::Iou3d => "3D IoU",
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct EvalConfig {
    pub interpolation: Interpolation,
    pub distance: DistanceMode,
    pub threshold_scores: ThresholdScores,
    /// Use the thread pool inside one evaluation (off when many evaluations run in parallel).
    #[serde(skip)]
    pub parallel: bool,
    /// Also HOTA and the identity metrics at each class's best-MOTA threshold (docs/eval.md).
    #[serde(skip)]
    pub hota: bool,
    /// Keep what HOTA is computed from (`--hota-input`).
    #[serde(skip)]
    pub hota_input: bool,
    #[serde(skip)]
    pub hota_similarity: HotaSimilarity,
}

impl Default for EvalConfig {
    fn default() -> Self {
        EvalConfig {
            interpolation: Interpolation::Devkit,
            distance: DistanceMode::Devkit,
            threshold_scores: ThresholdScores::Devkit,
            parallel: true,
            hota: true,
            hota_input: false,
            hota_similarity: HotaSimilarity::Center,
        }
    }
}

/// A box taking part in the evaluation (GT or prediction).
#[derive(Clone, Debug, PartialEq)]
pub struct EvalBox {
    pub class: Class,
    /// Interned id: GT instance token or prediction tracking_id.
    pub id: u32,
    pub translation: [f64; 3],
    pub size: [f64; 3],
    pub rotation: [f64; 4],
    pub velocity: [f64; 2],
    pub score: f64,
    pub num_pts: i64,
    /// Index of the box in its sample's input list; None for interpolated boxes.
    pub source: Option<u32>,
}

/// Predictions by sample, in frame order of the GT.
#[derive(Clone, Debug, Default)]
pub struct Predictions {
    /// Per GT sample (same order as `GroundTruth::samples`).
    pub samples: Vec<Vec<EvalBox>>,
    /// Display names of the interned ids.
    pub ids: Vec<String>,
}

/// Interns ids (exact JSON values: the string "7" and the number 7 differ).
#[derive(Default)]
pub struct Interner {
    map: HashMap<String, u32>,
    pub names: Vec<String>,
}

impl Interner {
    pub fn id(&mut self, key: &str, display: &str) -> u32 {
        if let Some(&k) = self.map.get(key) {
            return k;
        }
        let k = self.names.len() as u32;
        self.map.insert(key.to_string(), k);
        self.names.push(display.to_string());
        k
    }
}

/// §3.3 bike-rack test, as the devkit's `points_in_box` (box corners and dot products).
fn in_bike_rack(p: [f64; 3], (t, s, q): &([f64; 3], [f64; 3], [f64; 4])) -> bool {
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    let [w, x, y, z] = q.map(|v| v / n);
    let r = [
        [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - z * w), 2.0 * (x * z + y * w)],
        [2.0 * (x * y + z * w), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - x * w)],
        [2.0 * (x * z - y * w), 2.0 * (y * z + x * w), 1.0 - 2.0 * (x * x + y * y)],
    ];
    let (bw, bl, bh) = (s[0], s[1], s[2]);
    let corner = |cx: f64, cy: f64, cz: f64| -> [f64; 3] {
        let c = [bl / 2.0 * cx, bw / 2.0 * cy, bh / 2.0 * cz];
        std::array::from_fn(|i| r[i][0] * c[0] + r[i][1] * c[1] + r[i][2] * c[2] + t[i])
    };
    // Devkit corner order: 0 = (+,+,+), 1 = (+,−,+), 3 = (+,+,−), 4 = (−,+,+).
    let p1 = corner(1.0, 1.0, 1.0);
    let px = corner(-1.0, 1.0, 1.0);
    let py = corner(1.0, -1.0, 1.0);
    let pz = corner(1.0, 1.0, -1.0);
    let sub = |a: [f64; 3], b: [f64; 3]| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let v = sub(p, p1);
    [sub(px, p1), sub(py, p1), sub(pz, p1)].iter().all(|&e| {
        let ev = dot(e, v);
        0.0 <= ev && ev <= dot(e, e)
    })
}

/// §3.2–3.3: range, points and bike-rack filters of one sample's boxes.
fn filter_boxes(boxes: &[EvalBox], ego: [f64; 3], racks: &[([f64; 3], [f64; 3], [f64; 4])]) -> Vec<EvalBox> {
    boxes
        .iter()
        .filter(|b| {
            let (dx, dy) = (b.translation[0] - ego[0], b.translation[1] - ego[1]);
            let ego_dist = (dx * dx + dy * dy).sqrt();
            ego_dist < CLASS_RANGE[b.class.index()]
        })
        .filter(|b| b.num_pts != 0)
        .filter(|b| {
            !matches!(b.class, Class::Bicycle | Class::Motorcycle)
                || !racks.iter().any(|r| in_bike_rack(b.translation, r))
        })
        .cloned()
        .collect()
}

/// §4.2: fills the holes of every track (grouped by id, all classes together).
fn interpolate(frames: &mut [Vec<EvalBox>], ts: &[i64], mode: Interpolation) {
    // Per id, in order of first appearance: (timestamp, frame, index) of its boxes.
    let mut order: Vec<u32> = Vec::new();
    let mut tracks: HashMap<u32, Vec<(i64, usize, usize)>> = HashMap::new();
    for (f, boxes) in frames.iter().enumerate() {
        for (k, b) in boxes.iter().enumerate() {
            let e = tracks.entry(b.id).or_insert_with(|| {
                order.push(b.id);
                Vec::new()
            });
            e.push((ts[f], f, k));
        }
    }
    let mut added: Vec<Vec<EvalBox>> = vec![Vec::new(); frames.len()];
    for (f, &t) in ts.iter().enumerate() {
        for id in &order {
            let tr = &tracks[id];
            let (first, last) = (tr[0].0, tr[tr.len() - 1].0);
            if !(first <= t && t <= last) || tr.iter().any(|e| e.0 == t) {
                continue;
            }
            let jr = tr.partition_point(|e| e.0 <= t);
            let (l, r) = (tr[jr - 1], tr[jr]);
            let (lb, rb) = (&frames[l.1][l.2], &frames[r.1][r.2]);
            let w = match mode {
                Interpolation::Devkit => (r.0 - t) as f64 / (r.0 - l.0) as f64,
                Interpolation::Linear => (t - l.0) as f64 / (r.0 - l.0) as f64,
            };
            let mix = |a: f64, b: f64| (1.0 - w) * a + w * b;
            added[f].push(EvalBox {
                class: rb.class,
                id: rb.id,
                translation: std::array::from_fn(|k| mix(lb.translation[k], rb.translation[k])),
                size: std::array::from_fn(|k| mix(lb.size[k], rb.size[k])),
                rotation: slerp(lb.rotation, rb.rotation, w),
                velocity: std::array::from_fn(|k| mix(lb.velocity[k], rb.velocity[k])),
                score: mix(lb.score, rb.score),
                num_pts: -1,
                source: None,
            });
        }
    }
    for (f, a) in added.into_iter().enumerate() {
        frames[f].extend(a);
    }
}

/// §3–4 for the ground truth, done once per evaluation (or once per sweep): every scene's GT
/// boxes filtered and interpolated.
#[derive(Clone, Debug)]
pub struct PreparedGt {
    pub scenes: Vec<SceneGt>,
    /// Display names of the interned GT ids.
    pub names: Vec<String>,
}

/// One scene of the prepared ground truth.
#[derive(Clone, Debug)]
pub struct SceneGt {
    pub name: String,
    /// Indices into `GroundTruth::samples`.
    pub samples: Vec<usize>,
    pub gt: Vec<Vec<EvalBox>>,
}

pub fn prepare_gt(gt: &GroundTruth, cfg: &EvalConfig) -> PreparedGt {
    let (gtb, names) = gt_boxes(gt);
    let mut scenes: Vec<SceneGt> = Vec::new();
    for (i, s) in gt.samples.iter().enumerate() {
        if scenes.last().is_none_or(|sc| sc.name != s.scene) {
            scenes.push(SceneGt { name: s.scene.clone(), samples: Vec::new(), gt: Vec::new() });
        }
        let sc = scenes.last_mut().expect("pushed above");
        sc.samples.push(i);
        sc.gt.push(filter_boxes(&gtb[i], s.ego, &s.bike_racks));
    }
    scenes.par_iter_mut().for_each(|sc| {
        let ts: Vec<i64> = sc.samples.iter().map(|&i| gt.samples[i].timestamp_us).collect();
        interpolate(&mut sc.gt, &ts, cfg.interpolation);
    });
    PreparedGt { scenes, names }
}

/// §3–4 for the predictions, per scene and frame of the prepared GT: filtered, scores averaged
/// per track, interpolated.
fn prepare_pred(gt: &GroundTruth, pg: &PreparedGt, preds: &Predictions, cfg: &EvalConfig) -> Vec<Vec<Vec<EvalBox>>> {
    let one = |sc: &SceneGt| {
        let mut pred: Vec<Vec<EvalBox>> = sc
            .samples
            .iter()
            .map(|&i| {
                let s = &gt.samples[i];
                filter_boxes(&preds.samples[i], s.ego, &s.bike_racks)
            })
            .collect();
        // §4.1: track-average score, over the filtered boxes, in frame and list order.
        let mut scores: HashMap<u32, Vec<f64>> = HashMap::new();
        for b in pred.iter().flatten() {
            scores.entry(b.id).or_default().push(b.score);
        }
        let mean: HashMap<u32, f64> = scores.into_iter().map(|(k, v)| (k, np_mean(&v))).collect();
        for b in pred.iter_mut().flatten() {
            b.score = mean[&b.id];
        }
        let ts: Vec<i64> = sc.samples.iter().map(|&i| gt.samples[i].timestamp_us).collect();
        interpolate(&mut pred, &ts, cfg.interpolation);
        pred
    };
    if cfg.parallel {
        pg.scenes.par_iter().map(one).collect()
    } else {
        pg.scenes.iter().map(one).collect()
    }
}

/// A GT box in a pass: (id, xy).
type GtItem = (u32, [f64; 2]);
/// A prediction in a pass: (id, xy, score).
type PredItem = (u32, [f64; 2], f64);
/// A pair that may be matchable: (gt index, prediction index, the two devkit distance variants).
type Candidate = (u32, u32, f64, f64);
/// Sees each processed frame's events: (scene, frame in scene, events, GT, thresholded predictions).
type EventSink<'a> = dyn FnMut(usize, usize, &[Event], &[GtItem], &[PredItem]) + 'a;

/// The per-frame, per-class lists a matching pass works on, flattened (one allocation per list
/// instead of four per frame: a sweep builds these for every point).
struct ClassFrames {
    /// Frame `f`'s GT, predictions and candidate pairs are `gt[gt_off[f]..gt_off[f + 1]]` and
    /// so on; scene `s` is frames `scene_start[s]..scene_start[s + 1]`.
    scene_start: Vec<usize>,
    gt: Vec<GtItem>,
    gt_off: Vec<usize>,
    pred: Vec<PredItem>,
    /// Per prediction: linked (a candidate pair, or an id shared within the frame).
    linked: Vec<bool>,
    pred_off: Vec<usize>,
    /// Pairs that can be within the gate: (gt, pred, distance if (n = 1) xor (m = 1), distance otherwise).
    cand: Vec<Candidate>,
    cand_off: Vec<usize>,
    gt_box_count: usize,
    gt_track_ids: usize,
    /// One more than the largest GT id (per-track statistics are indexed by id).
    gt_id_end: usize,
}

/// One frame of [`ClassFrames`].
#[derive(Clone, Copy)]
struct FrameRef<'a> {
    g: &'a [GtItem],
    p: &'a [PredItem],
    cand: &'a [Candidate],
    linked: &'a [bool],
}

impl ClassFrames {
    fn frames(&self) -> usize {
        self.gt_off.len() - 1
    }

    fn frame(&self, f: usize) -> FrameRef<'_> {
        FrameRef {
            g: &self.gt[self.gt_off[f]..self.gt_off[f + 1]],
            p: &self.pred[self.pred_off[f]..self.pred_off[f + 1]],
            cand: &self.cand[self.cand_off[f]..self.cand_off[f + 1]],
            linked: &self.linked[self.pred_off[f]..self.pred_off[f + 1]],
        }
    }
}

/// Pairs closer than the gate plus a margin far above the devkit's round-off (~1e-4 m), with
/// both distance variants: every pair the devkit could match is here.
fn candidates(g: &[GtItem], p: &[PredItem], dmode: DistanceMode, out: &mut Vec<Candidate>) {
    const MARGIN: f64 = DIST_TH_TP + 0.01;
    for (i, a) in g.iter().enumerate() {
        for (j, b) in p.iter().enumerate() {
            if (a.1[0] - b.1[0]).abs() >= MARGIN || (a.1[1] - b.1[1]).abs() >= MARGIN {
                continue;
            }
            let (gemv, gemm) = match dmode {
                // Any n ≥ 2 with m = 1 selects the gemv path; n = m = 1 the dot path.
                DistanceMode::Devkit => (devkit_distance(a.1, b.1, 2, 1), devkit_distance(a.1, b.1, 1, 1)),
                DistanceMode::Hypot => {
                    let d = hypot_distance(a.1, b.1);
                    (d, d)
                }
            };
            out.push((i as u32, j as u32, gemv, gemm));
        }
    }
}

fn class_frames(pg: &PreparedGt, pred: &[Vec<Vec<EvalBox>>], class: Class, dmode: DistanceMode) -> ClassFrames {
    let mut gt_ids = std::collections::HashSet::new();
    let mut cf = ClassFrames {
        scene_start: vec![0],
        gt: Vec::new(),
        gt_off: vec![0],
        pred: Vec::new(),
        linked: Vec::new(),
        pred_off: vec![0],
        cand: Vec::new(),
        cand_off: vec![0],
        gt_box_count: 0,
        gt_track_ids: 0,
        gt_id_end: 0,
    };
    let mut ids: Vec<u32> = Vec::new();
    for (sc, sp) in pg.scenes.iter().zip(pred) {
        for (g, p) in sc.gt.iter().zip(sp) {
            let (g0, p0) = (cf.gt.len(), cf.pred.len());
            cf.gt.extend(g.iter().filter(|b| b.class == class).map(|b| (b.id, [b.translation[0], b.translation[1]])));
            cf.pred.extend(
                p.iter().filter(|b| b.class == class).map(|b| (b.id, [b.translation[0], b.translation[1]], b.score)),
            );
            let (gs, ps) = (&cf.gt[g0..], &cf.pred[p0..]);
            gt_ids.extend(gs.iter().map(|x| x.0));
            let c0 = cf.cand.len();
            candidates(gs, ps, dmode, &mut cf.cand);
            cf.linked.resize(cf.pred.len(), false);
            for x in &cf.cand[c0..] {
                cf.linked[p0 + x.1 as usize] = true;
            }
            ids.clear();
            ids.extend(ps.iter().map(|x| x.0));
            ids.sort_unstable();
            if ids.windows(2).any(|w| w[0] == w[1]) {
                cf.linked[p0..].fill(true);
            }
            cf.gt_off.push(cf.gt.len());
            cf.pred_off.push(cf.pred.len());
            cf.cand_off.push(cf.cand.len());
        }
        cf.scene_start.push(cf.gt_off.len() - 1);
    }
    cf.gt_box_count = cf.gt.len();
    cf.gt_track_ids = gt_ids.len();
    cf.gt_id_end = gt_ids.iter().max().map_or(0, |&m| m as usize + 1);
    cf
}

/// Counts of one matching pass.
#[derive(Clone, Debug, Default)]
struct PassResult {
    tp: usize,
    ids: usize,
    fn_: usize,
    fp: usize,
    frames: usize,
    dist_sum: f64,
    /// Indexed by GT id; ids without events have `events == 0`.
    tracks: Vec<TrackStats>,
    /// Scores of predictions whose id was MATCHed in their frame (threshold pass only).
    match_scores: Vec<f64>,
    /// Scores of the MATCHed predictions themselves (threshold pass only).
    matched_box_scores: Vec<f64>,
}

/// Kinds of failure event (and true positives), as the evaluation counts them.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum FailureKind {
    Tp,
    Fp,
    Fn,
    IdSwitch,
    Fragmentation,
}

/// A failure event of one frame, for the recorder and `--events`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FrameEvent {
    pub kind: FailureKind,
    pub class: Class,
    /// GT instance (display name) and its position, for matches, switches and misses.
    pub gt: Option<(String, [f64; 2])>,
    /// Prediction id and position, for matches, switches and false positives.
    pub pred: Option<(String, [f64; 2])>,
    pub distance: Option<f64>,
    /// For a switch: the prediction id the object was paired with before.
    pub previous_pred: Option<String>,
    /// The prediction's tracking score (matches, switches, false positives).
    pub score: Option<f64>,
}

/// Buffers reused from frame to frame by a matching pass.
#[derive(Default)]
struct PassBuffers {
    events: Vec<Event>,
    edges: Vec<(usize, usize, f64)>,
    pred: Vec<PredItem>,
    keep: Vec<usize>,
    oids: Vec<u32>,
    hids: Vec<u32>,
    matched_h: Vec<u32>,
}

const NONE: u32 = u32::MAX;

/// What each frame decided in an earlier pass of a class, to replay it in a later pass (higher
/// threshold) when nothing it depends on changed. A frame's events depend on its GT, its kept
/// predictions and the pairings its objects enter it with. Predictions without a candidate pair
/// (and an id of their own) only ever become false positives and take no part in the
/// assignment — unless the solver runs, whose ties depend on every column, or the count crosses
/// 1, which switches the devkit's distance arithmetic. So with the same linked predictions kept
/// (scores only rise with the threshold: the same count is the same set), the same entering
/// pairings, and either the same kept count or no solver and no crossing of 1, the earlier
/// matches are this pass's matches, and replaying them is exact: the same counts, the same
/// distances added in the same order, the same pairings recorded; the rest are false positives.
struct FrameCache {
    /// Per frame, in pass order: predictions kept by the cached pass (NONE: nothing cached).
    kept: Vec<u32>,
    /// Per frame: linked predictions kept by the cached pass, and whether it ran the solver.
    linked: Vec<u32>,
    solver: Vec<bool>,
    /// Per frame: matches and ID switches.
    counts: Vec<[u32; 2]>,
    /// Per object (indexed as the class's GT items, frame `f`'s from `gt_off[f]`): the pairing it entered with, the hypothesis it was paired with in
    /// the frame (NONE: missed), and the distances of the matches in event order.
    enter: Vec<u32>,
    paired: Vec<u32>,
    dist: Vec<f64>,
    /// Frames replayed (statistics for the benchmark notes).
    replayed: usize,
}

impl FrameCache {
    fn new(cf: &ClassFrames) -> Self {
        let (frames, n) = (cf.frames(), cf.gt.len());
        FrameCache {
            kept: vec![NONE; frames],
            linked: vec![NONE; frames],
            solver: vec![false; frames],
            counts: vec![[0; 2]; frames],
            enter: vec![NONE; n],
            paired: vec![NONE; n],
            dist: vec![0.0; n],
            replayed: 0,
        }
    }
}

/// One frame of a pass (§5.2) with predictions of score ≥ `tau` (all when None). The frame's
/// index in the pass is `r.frames` (frames without GT and predictions are skipped).
fn pass_frame(
    r: &mut PassResult,
    acc: &mut Accumulator,
    b: &mut PassBuffers,
    FrameRef { g, p: p_all, cand, linked }: FrameRef,
    tau: Option<f64>,
    on_events: Option<(&mut EventSink, usize, usize)>,
    mut cache: Option<(&mut FrameCache, usize, usize)>,
) {
    let frame_idx = r.frames as u32;
    // Branch-free compaction: scores above and below the threshold alternate unpredictably.
    let t = tau.unwrap_or(f64::NEG_INFINITY);
    b.pred.clear();
    b.pred.resize(p_all.len(), (0, [0.0; 2], 0.0));
    b.keep.clear();
    b.keep.resize(p_all.len(), 0);
    let mut cnt = 0usize;
    let mut cnt_linked = 0u32;
    for ((x, k), &l) in p_all.iter().zip(b.keep.iter_mut()).zip(linked) {
        b.pred[cnt] = *x;
        let kept = x.2 >= t;
        *k = if kept { cnt } else { usize::MAX };
        cnt += usize::from(kept);
        cnt_linked += u32::from(kept & l);
    }
    b.pred.truncate(cnt);
    if g.is_empty() && b.pred.is_empty() {
        return;
    }
    let (n, m) = (g.len(), b.pred.len());
    if let Some((c, f, off)) = cache.as_mut() {
        let (f, off) = (*f, *off);
        let cached = c.kept[f];
        let mut same = cached != NONE
            && c.linked[f] == cnt_linked
            && (cached == cnt as u32 || (!c.solver[f] && (cached == 1) == (cnt == 1)));
        for (k, x) in g.iter().enumerate() {
            let e = acc.last_pairing(x.0).unwrap_or(NONE);
            same &= c.enter[off + k] == e;
            c.enter[off + k] = e;
        }
        if same {
            let [tp, ids] = c.counts[f];
            let matched = (tp + ids) as usize;
            r.tp += tp as usize;
            r.ids += ids as usize;
            r.fn_ += n - matched;
            r.fp += cnt - matched;
            c.kept[f] = cnt as u32;
            for &d in &c.dist[off..off + matched] {
                r.dist_sum += d;
            }
            for (k, x) in g.iter().enumerate() {
                let h = c.paired[off + k];
                r.tracks[x.0 as usize].record(frame_idx, h != NONE);
                if h != NONE {
                    acc.set_pairing(x.0, h);
                }
            }
            r.frames += 1;
            c.replayed += 1;
            return;
        }
        c.kept[f] = cnt as u32;
        c.linked[f] = cnt_linked;
    }
    b.edges.clear();
    for &(i, jall, gemv, gemm) in cand {
        let j = b.keep[jall as usize];
        if j == usize::MAX {
            continue;
        }
        // The devkit's arithmetic depends on the matrix shape of this pass (§9.1).
        let d = if (n == 1) != (m == 1) { gemv } else { gemm };
        if d < DIST_TH_TP {
            b.edges.push((i as usize, j, d));
        }
    }
    if b.edges.is_empty() && on_events.is_none() {
        // Nothing can match: misses and false positives only, pairings untouched (what the
        // accumulator would do, without building its events).
        r.fn_ += n;
        r.fp += m;
        for x in g {
            r.tracks[x.0 as usize].record(frame_idx, false);
        }
        if let Some((c, f, off)) = cache {
            c.counts[f] = [0, 0];
            c.solver[f] = false;
            c.paired[off..off + n].fill(NONE);
        }
        r.frames += 1;
        return;
    }
    b.oids.clear();
    b.oids.extend(g.iter().map(|x| x.0));
    b.hids.clear();
    b.hids.extend(b.pred.iter().map(|x| x.0));
    b.events.clear();
    acc.update_sparse(&b.oids, &b.hids, &b.edges, &mut b.events);
    b.matched_h.clear();
    for e in &b.events {
        match e.kind {
            EventKind::Match => {
                r.tp += 1;
                r.dist_sum += e.d;
                let h = e.h.expect("match has a hypothesis");
                b.matched_h.push(b.hids[h]);
                if tau.is_none() {
                    r.matched_box_scores.push(b.pred[h].2);
                }
            }
            EventKind::Switch => {
                r.ids += 1;
                r.dist_sum += e.d;
            }
            EventKind::Miss => r.fn_ += 1,
            EventKind::Fp => r.fp += 1,
        }
        if let Some(o) = e.o {
            r.tracks[b.oids[o] as usize].record(frame_idx, e.kind != EventKind::Miss);
        }
    }
    if tau.is_none() {
        let matched = &b.matched_h;
        r.match_scores.extend(b.pred.iter().filter(|x| matched.contains(&x.0)).map(|x| x.2));
    }
    if let Some((c, f, off)) = cache {
        let mut counts = [0u32; 2];
        let mut k = 0;
        c.paired[off..off + n].fill(NONE);
        for e in &b.events {
            if matches!(e.kind, EventKind::Match | EventKind::Switch) {
                counts[usize::from(e.kind == EventKind::Switch)] += 1;
                c.dist[off + k] = e.d;
                k += 1;
                c.paired[off + e.o.expect("pair")] = b.hids[e.h.expect("pair")];
            }
        }
        c.counts[f] = counts;
        c.solver[f] = acc.used_solver;
    }
    if let Some((cb, si, fi)) = on_events {
        cb(si, fi, &b.events, g, &b.pred);
    }
    r.frames += 1;
}

/// One pass over every scene (§5.2) with predictions of score ≥ `tau` (all when None).
fn run_pass(cf: &ClassFrames, tau: Option<f64>, on_events: Option<&mut EventSink>) -> PassResult {
    run_pass_cached(cf, tau, on_events, None)
}

/// [`run_pass`], replaying the frames whose inputs did not change since the pass that filled
/// `cache` (passes must then come in increasing threshold order).
fn run_pass_cached(
    cf: &ClassFrames,
    tau: Option<f64>,
    mut on_events: Option<&mut EventSink>,
    mut cache: Option<&mut FrameCache>,
) -> PassResult {
    let mut r = PassResult { tracks: vec![TrackStats::default(); cf.gt_id_end], ..Default::default() };
    let mut b = PassBuffers::default();
    let mut acc = Accumulator::new();
    for (si, w) in cf.scene_start.windows(2).enumerate() {
        acc.clear();
        for f in w[0]..w[1] {
            let events = on_events.as_deref_mut().map(|cb| (cb, si, f - w[0]));
            pass_frame(
                &mut r,
                &mut acc,
                &mut b,
                cf.frame(f),
                tau,
                events,
                cache.as_deref_mut().map(|c| (c, f, cf.gt_off[f])),
            );
        }
    }
    r
}

/// The 15 per-threshold metrics, in the devkit's details order.
pub const THRESHOLD_METRICS: [&str; 15] =
    ["gt", "tp", "motar", "mota", "motp", "faf", "mt", "ml", "fp", "fn", "ids", "frag", "recall", "tid", "lgd"];

/// The 17 summary metrics, in the devkit's summary order.
pub const SUMMARY_METRICS: [&str; 17] = [
    "amota", "amotp", "recall", "motar", "gt", "mota", "motp", "mt", "ml", "faf", "tp", "fp", "fn", "ids", "frag",
    "tid", "lgd",
];

fn pass_metrics(r: &PassResult, gt: usize) -> [f64; 15] {
    let gtf = gt as f64;
    let (tp, ids, fn_, fp) = (r.tp as f64, r.ids as f64, r.fn_ as f64, r.fp as f64);
    let mota = (1.0 - (fn_ + ids + fp) / gtf).max(0.0);
    let rr = tp / gtf;
    let num = (fn_ + ids + fp) - (1.0 - rr) * gtf;
    let den = rr * gtf;
    let motar = if den == 0.0 { f64::NAN } else { (1.0 - num / den).max(0.0) };
    let motp = if tp + ids == 0.0 { f64::NAN } else { r.dist_sum / (tp + ids) };
    let recall = (tp + ids) / gtf;
    let faf = fp / r.frames as f64 * 100.0;
    let (mut mt, mut ml, mut frag) = (0usize, 0usize, 0usize);
    let (mut tid, mut lgd, mut matched) = (0.0f64, 0.0f64, 0usize);
    for st in r.tracks.iter().filter(|t| t.events > 0) {
        let ratio = st.tracked as f64 / st.events as f64;
        if ratio >= 0.8 {
            mt += 1;
        }
        if ratio < 0.2 {
            ml += 1;
        }
        if let Some(ft) = st.first_tracked {
            frag += st.frag as usize;
            tid += (ft - st.first_frame) as f64 * 0.5;
            lgd += st.lgd_frames() as f64 * 0.5;
            matched += 1;
        }
    }
    let (tid, lgd) = if matched == 0 { (f64::NAN, f64::NAN) } else { (tid / matched as f64, lgd / matched as f64) };
    [gtf, tp, motar, mota, motp, faf, mt as f64, ml as f64, fp, fn_, ids, frag as f64, recall, tid, lgd]
}

/// The 17 summary metrics of one class or of all (NaN where undefined), named as the devkit
/// names them (`fn_` is its "fn").
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Summary {
    pub amota: f64,
    pub amotp: f64,
    pub recall: f64,
    pub motar: f64,
    pub gt: f64,
    pub mota: f64,
    pub motp: f64,
    pub mt: f64,
    pub ml: f64,
    pub faf: f64,
    pub tp: f64,
    pub fp: f64,
    pub fn_: f64,
    pub ids: f64,
    pub frag: f64,
    pub tid: f64,
    pub lgd: f64,
}

impl Summary {
    pub const NAN: Summary = Summary::from_values([f64::NAN; 17]);

    /// The values in [`SUMMARY_METRICS`] order.
    pub const fn values(&self) -> [f64; 17] {
        let s = self;
        [
            s.amota, s.amotp, s.recall, s.motar, s.gt, s.mota, s.motp, s.mt, s.ml, s.faf, s.tp, s.fp, s.fn_, s.ids,
            s.frag, s.tid, s.lgd,
        ]
    }

    /// From values in [`SUMMARY_METRICS`] order.
    pub const fn from_values(v: [f64; 17]) -> Summary {
        let [amota, amotp, recall, motar, gt, mota, motp, mt, ml, faf, tp, fp, fn_, ids, frag, tid, lgd] = v;
        Summary { amota, amotp, recall, motar, gt, mota, motp, mt, ml, faf, tp, fp, fn_, ids, frag, tid, lgd }
    }

    /// The metric the devkit calls `name`.
    pub fn get(&self, name: &str) -> Option<f64> {
        SUMMARY_METRICS.iter().position(|m| *m == name).map(|k| self.values()[k])
    }

    /// (name, value) in the devkit's order.
    pub fn iter(&self) -> impl Iterator<Item = (&'static str, f64)> {
        SUMMARY_METRICS.into_iter().zip(self.values())
    }
}

/// Per-class result: the 40-value arrays and the summary values.
#[derive(Clone, Debug, PartialEq)]
pub struct ClassResult {
    pub class: Class,
    pub confidence: [f64; 40],
    pub recall_hypo: [f64; 40],
    /// In `THRESHOLD_METRICS` order.
    pub arrays: [[f64; 40]; 15],
    pub summary: Summary,
    /// Index of the best-MOTA threshold.
    pub best: Option<usize>,
    /// Scores the devkit's threshold step counts beyond the matched boxes: boxes sharing a
    /// matched box's ID in its frame (§5.3). Each raises the recall the thresholds reach.
    pub double_counted: usize,
    /// The devkit's rule collects more scores than the class has GT boxes: its
    /// `assert len(scores) / gt_box_count <= 1` stops the devkit there (cbmot evaluates).
    pub devkit_asserts: bool,
    /// HOTA and the identity metrics at the best-MOTA threshold (none without one).
    pub hota: Option<ClassHota>,
}

/// HOTA and the identity metrics of a class: TrackEval's (`eval::hota`) on the boxes of the
/// devkit's pass at the class's best-MOTA threshold; the similarity of a GT and a predicted box
/// is `max(0, 1 − d / 2 m)` of their centre distance d on the ground plane.
pub use super::hota::ClassHota;

/// The HOTA similarity of two centres: the Argoverse 2 tracking evaluation's, 1 at 0 m, 0 from
/// the devkit's 2 m match distance on.
pub fn hota_similarity(a: [f64; 2], b: [f64; 2]) -> f64 {
    (1.0 - (a[0] - b[0]).hypot(a[1] - b[1]) / DIST_TH_TP).max(0.0)
}

/// A box of a HOTA frame: its id, its centre and, for the 3D IoU, the box itself.
type HotaBox<'a> = (u32, [f64; 2], Option<&'a EvalBox>);

/// A frame's boxes: GT and predictions.
type HotaFrame<'a> = (Vec<HotaBox<'a>>, Vec<HotaBox<'a>>);

/// [`ClassHota`] of `class` (its frames `cf`) at `tau`: one HOTA sequence per scene.
fn class_hota(
    pg: &PreparedGt,
    pred: &[Vec<Vec<EvalBox>>],
    cf: &ClassFrames,
    class: Class,
    tau: f64,
    cfg: &EvalConfig,
) -> ClassHota {
    let n_scenes = cf.scene_start.len().saturating_sub(1);
    let mut scenes: Vec<Vec<HotaFrame>> = vec![Vec::new(); n_scenes];
    let iou = cfg.hota_similarity == HotaSimilarity::Iou3d;
    let mut cb = |si: usize, fi: usize, _ev: &[Event], g: &[GtItem], p: &[PredItem]| {
        // The pass's boxes are the class's, and its predictions those at or above `tau`, in
        // input order: the same filters over the boxes give each item's box.
        let gb = pg.scenes[si].gt[fi].iter().filter(|b| b.class == class);
        let pb = pred[si][fi].iter().filter(|b| b.class == class && b.score >= tau);
        let gt = g.iter().zip(gb).map(|(x, b)| (x.0, x.1, iou.then_some(b))).collect();
        let pd = p.iter().zip(pb).map(|(x, b)| (x.0, x.1, iou.then_some(b))).collect();
        scenes[si].push((gt, pd));
    };
    run_pass(cf, Some(tau), Some(&mut cb));
    let one = |frames: &Vec<HotaFrame>| hota_sequence_of(frames, cfg.hota_similarity);
    // Scenes are independent: in parallel unless the evaluation runs on one thread.
    let built: Vec<_> =
        if cfg.parallel { scenes.par_iter().map(one).collect() } else { scenes.iter().map(one).collect() };
    let seqs = pg.scenes.iter().map(|s| s.name.clone()).zip(built).collect();
    ClassHota::of_sequences(seqs, tau, cfg.parallel, cfg.hota_input)
}

/// The pairs of a frame whose 3D IoU is not 0, row-major.
fn iou_pairs(g: &[&HotaBox], p: &[&HotaBox]) -> Vec<(usize, usize, f64)> {
    let geom = |b: &HotaBox| {
        let e = b.2.expect("the 3D IoU keeps the boxes");
        crate::detections::BoxGeom {
            translation: e.translation,
            size: e.size,
            rotation: e.rotation,
            velocity: e.velocity,
        }
    };
    let reach = |b: &crate::detections::BoxGeom| 0.5 * b.size[0].hypot(b.size[1]);
    let (gg, pp): (Vec<_>, Vec<_>) = (g.iter().map(|b| geom(b)).collect(), p.iter().map(|b| geom(b)).collect());
    let mut out = Vec::new();
    for (i, a) in gg.iter().enumerate() {
        for (j, b) in pp.iter().enumerate() {
            let d = (a.translation[0] - b.translation[0]).hypot(a.translation[1] - b.translation[1]);
            // Footprints farther apart than their reaches cannot overlap.
            if d > (reach(a) + reach(b)) * (1.0 + 1e-9) {
                continue;
            }
            let s = crate::geometry::iou_3d(a, b);
            if s > 0.0 {
                out.push((i, j, s));
            }
        }
    }
    out
}

/// The GT–prediction pairs of a frame with a non-zero similarity (centres under 2 m apart),
/// row-major: predictions sorted by x, each GT scanning its 2 m window.
fn near_pairs(g: &[(u32, [f64; 2])], p: &[&(u32, [f64; 2])]) -> Vec<(usize, usize, f64)> {
    let mut by_x: Vec<(f64, usize)> = p.iter().enumerate().map(|(j, x)| (x.1[0], j)).collect();
    by_x.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut out = Vec::new();
    let mut row = Vec::new();
    for (i, a) in g.iter().enumerate() {
        let lo = by_x.partition_point(|x| x.0 < a.1[0] - DIST_TH_TP);
        row.clear();
        for &(x, j) in &by_x[lo..] {
            if x > a.1[0] + DIST_TH_TP {
                break;
            }
            let s = hota_similarity(a.1, p[j].1);
            if s > 0.0 {
                row.push((i, j, s));
            }
        }
        row.sort_unstable_by_key(|r| r.1);
        out.extend_from_slice(&row);
    }
    out
}

/// One scene's frames as a HOTA sequence, one box per prediction ID and frame (its first).
fn hota_sequence_of(frames: &[HotaFrame], similarity: HotaSimilarity) -> crate::eval::hota::Sequence {
    let mut b = crate::eval::hota::SequenceBuilder::default();
    for (g, p) in frames {
        let p: Vec<&HotaBox> =
            crate::eval::hota::first_of_each(p.iter().map(|x| x.0)).into_iter().map(|k| &p[k]).collect();
        let gi: Vec<u32> = g.iter().map(|x| x.0).collect();
        let ti: Vec<u32> = p.iter().map(|x| x.0).collect();
        let pairs = match similarity {
            HotaSimilarity::Center => {
                let gc: Vec<(u32, [f64; 2])> = g.iter().map(|x| (x.0, x.1)).collect();
                let pc: Vec<(u32, [f64; 2])> = p.iter().map(|x| (x.0, x.1)).collect();
                near_pairs(&gc, &pc.iter().collect::<Vec<_>>())
            }
            HotaSimilarity::Iou3d => iou_pairs(&g.iter().collect::<Vec<_>>(), &p),
        };
        b.push(&gi, &ti, pairs);
    }
    b.finish()
}

fn worst_value(metric: &str, gt_box_count: usize, gt_tracks: usize) -> f64 {
    match metric {
        "mota" | "motar" | "recall" | "tp" | "mt" => 0.0,
        "motp" => 2.0,
        "faf" => 500.0,
        "tid" | "lgd" => 20.0,
        "gt" | "fn" => gt_box_count as f64,
        "ml" => gt_tracks as f64,
        _ => f64::NAN, // fp, ids, frag
    }
}

/// §5–6 for one class.
fn evaluate_class(pg: &PreparedGt, pred: &[Vec<Vec<EvalBox>>], class: Class, cfg: &EvalConfig) -> ClassResult {
    let cf = class_frames(pg, pred, class, cfg.distance);
    let nan40 = [f64::NAN; 40];
    let mut res = ClassResult {
        class,
        confidence: nan40,
        recall_hypo: nan40,
        arrays: [nan40; 15],
        summary: Summary::NAN,
        best: None,
        double_counted: 0,
        devkit_asserts: false,
        hota: None,
    };
    if cf.gt_box_count == 0 {
        return res;
    }
    // §5.3 thresholds from the unthresholded pass.
    let mut cache = (!cfg.parallel).then(|| FrameCache::new(&cf));
    let base = run_pass_cached(&cf, None, None, cache.as_mut());
    res.double_counted = base.match_scores.len() - base.matched_box_scores.len();
    res.devkit_asserts = base.match_scores.len() > cf.gt_box_count;
    let mut scores = match cfg.threshold_scores {
        ThresholdScores::Devkit => base.match_scores.clone(),
        ThresholdScores::MatchedBoxes => base.matched_box_scores.clone(),
    };
    if !scores.is_empty() {
        scores.sort_by(|a, b| b.total_cmp(a));
        let rec: Vec<f64> = (0..scores.len()).map(|k| (k + 1) as f64 / cf.gt_box_count as f64).collect();
        let grid = recall_grid();
        let max_rec = rec[rec.len() - 1];
        let mut thr = [f64::NAN; 40];
        for (i, &x) in grid.iter().enumerate() {
            thr[i] = if x > max_rec { f64::NAN } else { np_interp(x, &rec, &scores) };
        }
        thr.reverse();
        let mut g = grid;
        g.reverse();
        res.confidence = thr;
        res.recall_hypo = g;
    }
    // §5.4: one pass per distinct finite threshold.
    let mut distinct: Vec<f64> = Vec::new();
    for &t in res.confidence.iter().filter(|t| !t.is_nan()) {
        if !distinct.contains(&t) {
            distinct.push(t);
        }
    }
    let at = |&t: &f64| pass_metrics(&run_pass(&cf, Some(t), None), cf.gt_box_count);
    let per: Vec<[f64; 15]> = match cache.as_mut() {
        None => distinct.par_iter().map(at).collect(),
        // One thread: the passes in increasing threshold order, each replaying the frames the
        // previous one decided alike (on the dense benchmark set most frames of most classes).
        Some(c) => {
            let mut order: Vec<usize> = (0..distinct.len()).collect();
            order.sort_by(|&a, &b| distinct[a].total_cmp(&distinct[b]));
            let mut per = vec![[0.0; 15]; distinct.len()];
            for k in order {
                per[k] = pass_metrics(&run_pass_cached(&cf, Some(distinct[k]), None, Some(c)), cf.gt_box_count);
            }
            if std::env::var_os("CBMOT_TIMING").is_some() {
                let frames = c.kept.len() * distinct.len();
                eprintln!("timing: {class:?} replayed {} of {frames} frame passes", c.replayed);
            }
            per
        }
    };
    if per.is_empty() {
        // §5.5: no threshold reached.
        for (k, name) in THRESHOLD_METRICS.iter().enumerate() {
            res.arrays[k] = [worst_value(name, cf.gt_box_count, cf.gt_track_ids); 40];
        }
        res.confidence = nan40;
    } else {
        for i in 0..40 {
            let t = res.confidence[i];
            if t.is_nan() {
                continue;
            }
            let k = distinct.iter().position(|&d| d == t).expect("distinct threshold");
            for (m, arr) in res.arrays.iter_mut().enumerate() {
                arr[i] = per[k][m];
            }
        }
    }
    // §6: summary at the first best-MOTA threshold; AMOTA/AMOTP over all 40.
    let idx = |name: &str| THRESHOLD_METRICS.iter().position(|m| *m == name).expect("metric");
    let mota = &res.arrays[idx("mota")];
    let mut best: Option<usize> = None;
    for i in 0..40 {
        if !mota[i].is_nan() && best.is_none_or(|b| mota[i] > mota[b]) {
            best = Some(i);
        }
    }
    res.best = best;
    if cfg.hota {
        res.hota = best.map(|b| class_hota(pg, pred, &cf, class, res.confidence[b], cfg));
    }
    let motar = &res.arrays[idx("motar")];
    let motp = &res.arrays[idx("motp")];
    let amota = if motar.iter().all(|v| v.is_nan()) {
        f64::NAN
    } else {
        np_mean(&motar.map(|v| if v.is_nan() { 0.0 } else { v }))
    };
    let amotp = if motp.iter().all(|v| v.is_nan()) {
        f64::NAN
    } else {
        np_mean(&motp.map(|v| if v.is_nan() { 2.0 } else { v }))
    };
    res.summary = Summary::from_values(SUMMARY_METRICS.map(|name| match name {
        "amota" => amota,
        "amotp" => amotp,
        m => best.map_or(f64::NAN, |b| res.arrays[idx(m)][b]),
    }));
    res
}

/// The whole evaluation's result.
#[derive(Clone, Debug)]
pub struct EvalResult {
    pub classes: Vec<ClassResult>,
    pub overall: Summary,
    pub config: EvalConfig,
    pub meta: serde_json::Value,
    pub seconds: f64,
}

/// §7: sums for counts, NaN-ignoring means for the rest.
fn overall(classes: &[ClassResult]) -> Summary {
    let mut out = [0.0; 17];
    for (k, name) in SUMMARY_METRICS.iter().enumerate() {
        let vals: Vec<f64> = classes.iter().map(|c| c.summary.values()[k]).filter(|v| !v.is_nan()).collect();
        out[k] = if matches!(*name, "mt" | "ml" | "tp" | "fp" | "fn" | "ids" | "frag") {
            // np.nansum: all-NaN gives 0.
            vals.iter().sum()
        } else {
            np_nanmean(&vals)
        };
    }
    Summary::from_values(out)
}

/// GT boxes of every sample as evaluation boxes, ids interned from instance tokens.
pub fn gt_boxes(gt: &GroundTruth) -> (Vec<Vec<EvalBox>>, Vec<String>) {
    let mut int = Interner::default();
    let boxes = gt
        .samples
        .iter()
        .map(|s| {
            s.boxes
                .iter()
                .enumerate()
                .map(|(k, b)| EvalBox {
                    class: b.class,
                    id: int.id(&b.instance, &b.instance),
                    translation: b.translation,
                    size: b.size,
                    rotation: b.rotation,
                    velocity: [0.0, 0.0],
                    score: -1.0,
                    num_pts: b.num_pts,
                    source: Some(k as u32),
                })
                .collect()
        })
        .collect();
    (boxes, int.names)
}

/// Evaluates predictions against ground truth.
pub fn evaluate(gt: &GroundTruth, preds: &Predictions, meta: serde_json::Value, cfg: &EvalConfig) -> EvalResult {
    let t0 = std::time::Instant::now();
    let pg = prepare_gt(gt, cfg);
    let mut r = evaluate_prepared(gt, &pg, preds, meta, cfg);
    r.seconds = t0.elapsed().as_secs_f64();
    r
}

/// Evaluates predictions against ground truth prepared by [`prepare_gt`] with the same `cfg`.
pub fn evaluate_prepared(
    gt: &GroundTruth,
    pg: &PreparedGt,
    preds: &Predictions,
    meta: serde_json::Value,
    cfg: &EvalConfig,
) -> EvalResult {
    let t0 = std::time::Instant::now();
    let pred = prepare_pred(gt, pg, preds, cfg);
    let t_prep = t0.elapsed().as_secs_f64();
    let one = |&c: &Class| evaluate_class(pg, &pred, c, cfg);
    let classes: Vec<ClassResult> = if cfg.parallel {
        Class::TRACKING.par_iter().map(one).collect()
    } else {
        Class::TRACKING.iter().map(one).collect()
    };
    if std::env::var_os("CBMOT_TIMING").is_some() {
        eprintln!("timing: eval prepare {t_prep:.2} s, classes {:.2} s", t0.elapsed().as_secs_f64() - t_prep);
    }
    let overall = overall(&classes);
    EvalResult { classes, overall, config: *cfg, meta, seconds: t0.elapsed().as_secs_f64() }
}

/// Per-frame failure events (TP pairs, FPs, FNs, ID switches, fragmentations) of every class at
/// its best-MOTA threshold, or at `threshold` for every class when given.
pub fn failure_events(
    gt: &GroundTruth,
    preds: &Predictions,
    result: &EvalResult,
    threshold: Option<f64>,
) -> Vec<SampleEvents> {
    failure_events_at(gt, preds, result, &event_thresholds(result, threshold))
}

/// The score threshold of each class's failure events: `threshold` for every class when given,
/// else the class's best-MOTA threshold (classes without one have no events).
pub fn event_thresholds(result: &EvalResult, threshold: Option<f64>) -> Vec<(Class, f64)> {
    result
        .classes
        .iter()
        .filter_map(|cr| match threshold {
            Some(t) => Some((cr.class, t)),
            None => cr.best.map(|b| (cr.class, cr.confidence[b])),
        })
        .collect()
}

/// Per-frame failure events of the classes in `thresholds`, each at its threshold.
pub fn failure_events_at(
    gt: &GroundTruth,
    preds: &Predictions,
    result: &EvalResult,
    thresholds: &[(Class, f64)],
) -> Vec<SampleEvents> {
    let pg = prepare_gt(gt, &result.config);
    let pred = prepare_pred(gt, &pg, preds, &result.config);
    let gt_names = &pg.names;
    let mut out: Vec<SampleEvents> =
        gt.samples.iter().map(|s| SampleEvents { token: s.token.clone(), events: Vec::new() }).collect();
    for &(class, tau) in thresholds {
        let cf = class_frames(&pg, &pred, class, result.config.distance);
        // Per GT object: tracked at least once, and missed since it was last tracked.
        let mut state: HashMap<u32, (bool, bool)> = HashMap::new();
        let mut cb = |si: usize, fi: usize, ev: &[Event], g: &[(u32, [f64; 2])], p: &[(u32, [f64; 2], f64)]| {
            let list = &mut out[pg.scenes[si].samples[fi]].events;
            for e in ev {
                let gtv = e.o.map(|o| (gt_names[g[o].0 as usize].clone(), g[o].1));
                let pv = e.h.map(|h| (preds.ids[p[h].0 as usize].clone(), p[h].1));
                let kind = match e.kind {
                    EventKind::Match => FailureKind::Tp,
                    EventKind::Switch => FailureKind::IdSwitch,
                    EventKind::Miss => FailureKind::Fn,
                    EventKind::Fp => FailureKind::Fp,
                };
                if let Some(o) = e.o {
                    let st = state.entry(g[o].0).or_insert((false, false));
                    if e.kind == EventKind::Miss {
                        st.1 |= st.0;
                    } else {
                        if st.0 && st.1 {
                            // Tracked again after a miss: the track was fragmented.
                            list.push(FrameEvent {
                                kind: FailureKind::Fragmentation,
                                class,
                                gt: gtv.clone(),
                                pred: pv.clone(),
                                distance: None,
                                previous_pred: None,
                                score: e.h.map(|h| p[h].2),
                            });
                        }
                        *st = (true, false);
                    }
                }
                list.push(FrameEvent {
                    kind,
                    class,
                    gt: gtv,
                    pred: pv,
                    distance: e.d.is_finite().then_some(e.d),
                    previous_pred: e.prev_hid.map(|h| preds.ids[h as usize].clone()),
                    score: e.h.map(|h| p[h].2),
                });
            }
        };
        run_pass(&cf, Some(tau), Some(&mut cb));
    }
    out
}

/// The failure events of one sample.
#[derive(Clone, Debug, Serialize)]
pub struct SampleEvents {
    pub token: String,
    pub events: Vec<FrameEvent>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn w6_interpolation_weights() {
        let mk = |x: f64| EvalBox {
            class: Class::Car,
            id: 0,
            translation: [x, 0.0, 0.0],
            size: [1.0; 3],
            rotation: [1.0, 0.0, 0.0, 0.0],
            velocity: [0.0; 2],
            score: 0.3,
            num_pts: 5,
            source: Some(0),
        };
        let ts = [0, 500_000, 1_000_000, 1_500_000];
        for (mode, expect) in [(Interpolation::Devkit, [20.0, 10.0]), (Interpolation::Linear, [10.0, 20.0])] {
            let mut frames = vec![vec![mk(0.0)], vec![], vec![], vec![mk(30.0)]];
            interpolate(&mut frames, &ts, mode);
            assert_eq!(frames[1][0].translation[0], expect[0]);
            assert_eq!(frames[2][0].translation[0], expect[1]);
            assert_eq!(frames[1][0].score, 0.3);
            assert_eq!(frames[1][0].num_pts, -1);
        }
    }

    #[test]
    fn bike_rack_is_inclusive_box_test() {
        let rack = ([10.0, 5.0, 0.5], [2.0, 4.0, 1.0], [1.0, 0.0, 0.0, 0.0]);
        assert!(in_bike_rack([10.0, 5.0, 0.5], &rack));
        assert!(in_bike_rack([12.0, 6.0, 1.0], &rack)); // on the corner
        assert!(!in_bike_rack([12.1, 5.0, 0.5], &rack));
        assert!(!in_bike_rack([10.0, 6.1, 0.5], &rack));
        // Rotated by 90°: the length now lies along y.
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let rot = ([10.0, 5.0, 0.5], [2.0, 4.0, 1.0], [h, 0.0, 0.0, h]);
        assert!(in_bike_rack([10.0, 6.9, 0.5], &rot));
        assert!(!in_bike_rack([11.5, 5.0, 0.5], &rot));
    }
}
