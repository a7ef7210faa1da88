//! KITTI 3D MOT evaluation as AB3DMOT's extension of the KITTI tracking devkit computes it
//! (`scripts/KITTI/evaluate.py`): CLEAR MOT (MOTA, MOTP, IDS, FRAG, FP, FN, MT, PT, ML) at a 3D
//! IoU threshold per class, and sAMOTA / AMOTA / AMOTP over 40 recall points.
//!
//! The rules, all as in that script, kept even where they look odd, so numbers agree with
//! published AB3DMOT-style tables:
//! - a class loads its neighbour (Car: Van; Pedestrian: Person_sitting) and the DontCare regions;
//!   the match test is a substring test on the lower-cased type;
//! - per frame, GT and tracker boxes are matched by Munkres on cost 1 − IoU3D, pairs above
//!   1 − threshold gated out; nothing is carried over from the previous frame;
//! - an unmatched tracker box is ignored (neither FP nor TP) when it is of the neighbour class,
//!   its 2D box is at most 25 px high, or more than half of its 2D box lies in a DontCare region;
//!   GT of the neighbour class, truncated (> 0) or occluded (> 2) is ignored;
//! - a score threshold removes whole tracks whose *average* score is below it; the averaged score
//!   replaces the boxes' scores and is averaged again at every pass (which drifts by a few ulps);
//! - "valid", the flag that a tracker box was ever matched, is never reset between the passes of
//!   one class, so a box matched at a low threshold is no longer ignored at a higher one;
//! - the recall points come from the sorted TP scores of the unthresholded pass (`getThresholds`),
//!   missing points count as zero in the 40-point averages, sMOTA clips to [0, 1].
//!
//! The one difference: Munkres is replaced by the crate's exact assignment solver, so exact ties
//! between alternative optimal assignments may break differently (none in the golden runs).

use std::collections::HashMap;
use std::path::Path;

use serde::Serialize;

use super::hota::{first_of_each, ClassHota, SequenceBuilder};
use crate::assignment::linear_sum_assignment;
use crate::data::error::Result;
use crate::data::kitti::{parse_label_rows, read_label_rows, CamBox, Integers, KittiLabel, KittiRoot};
use crate::tracker::config::Choice;

/// An evaluated class.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum EvalClass {
    Car,
    Pedestrian,
    Cyclist,
}

crate::choices!(EvalClass { Car = "car", Pedestrian = "pedestrian", Cyclist = "cyclist" });

impl EvalClass {
    /// The script's order.
    pub const ALL: [EvalClass; 3] = [EvalClass::Car, EvalClass::Pedestrian, EvalClass::Cyclist];

    /// Whether a row of this lower-cased type is loaded for the class (substring test, as the script).
    fn loads(self, kind: &str) -> bool {
        let kinds: &[&str] = match self {
            EvalClass::Car => &["car", "van", "dontcare"],
            EvalClass::Pedestrian => &["pedestrian", "person_sitting", "dontcare"],
            EvalClass::Cyclist => &["cyclist", "dontcare"],
        };
        kinds.iter().any(|k| kind.contains(k))
    }

    fn neighbour(self, kind: &str) -> bool {
        matches!((self, kind), (EvalClass::Car, "van") | (EvalClass::Pedestrian, "person_sitting"))
    }
}

/// One row of a label_02 or KITTI tracking result file.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    pub frame: usize,
    pub track_id: i64,
    /// Lower-cased type.
    pub kind: String,
    pub truncation: i64,
    pub occlusion: i64,
    pub bbox: [f64; 4],
    pub cam: CamBox,
    /// −1 when the row has no score column.
    pub score: f64,
}

impl From<KittiLabel> for Row {
    fn from(l: KittiLabel) -> Row {
        Row {
            frame: l.frame as usize,
            track_id: l.track_id,
            kind: l.kind.to_lowercase(),
            truncation: l.truncated,
            occlusion: l.occluded,
            bbox: l.bbox2d,
            cam: l.cam,
            score: l.score.unwrap_or(-1.0),
        }
    }
}

/// Parses the text of a label or result file (18 columns with a score for `results`) as the
/// script reads it: integers as `int(float(s))`. `name` names the file in errors.
pub fn parse_rows(name: &Path, text: &str, results: bool) -> Result<Vec<Row>> {
    Ok(parse_label_rows(name, text, Integers::Script, results)?.into_iter().map(Row::from).collect())
}

/// Reads a label or result file.
pub fn read_rows(path: &Path, results: bool) -> Result<Vec<Row>> {
    Ok(read_label_rows(path, Integers::Script, results)?.into_iter().map(Row::from).collect())
}

/// Where the evaluated tracking results come from.
pub enum Results<'a> {
    /// A folder of `<seq>.txt` files.
    Dir(&'a Path),
    /// Rendered in memory by [`crate::data::kitti::render_results`] (`track --kitti --eval`); a
    /// sequence without an entry had no boxes.
    Texts(&'a [(String, String)]),
}

/// The evaluation input of the sequences: labels, tracker rows, and frame counts (the seqmap's
/// for its sequences, otherwise the labels' last frame + 1).
pub fn eval_inputs(root: &KittiRoot, seqs: &[String], results: Results) -> Result<Vec<SequenceInput>> {
    let counts = root.seqmap_counts()?;
    let mut out = Vec::with_capacity(seqs.len());
    for seq in seqs {
        let gt = read_rows(&root.label_file(seq), false)?;
        let tracker = match results {
            Results::Dir(d) => {
                let p = crate::data::kitti::results_file(d, seq, "evaluated sequence")?;
                read_rows(&p, true)?
            }
            Results::Texts(t) => match t.iter().find(|(s, _)| s == seq) {
                Some((_, text)) => parse_rows(Path::new(&format!("<{seq}.txt in memory>")), text, true)?,
                None => Vec::new(),
            },
        };
        let n_frames = match counts.iter().find(|(s, _)| s == seq) {
            Some(&(_, n)) => n as usize,
            None => gt.iter().map(|r| r.frame + 1).max().unwrap_or(0),
        };
        out.push(SequenceInput { name: seq.clone(), n_frames, gt, tracker });
    }
    Ok(out)
}

/// One evaluated sequence: its GT rows, its tracker rows, and its frame count (the seqmap's
/// `last − first + 1`, the count FAR and MODP divide by).
#[derive(Clone, Debug)]
pub struct SequenceInput {
    pub name: String,
    pub n_frames: usize,
    pub gt: Vec<Row>,
    pub tracker: Vec<Row>,
}

/// Bottom-face corners in the camera's x-z plane, in the script's order (corners 3, 2, 1, 0 of
/// `box2corners3d_camcoord`, counter-clockwise for its clipping test).
fn bottom(b: &CamBox) -> [[f64; 2]; 4] {
    let (s, c) = b.ry.sin_cos();
    let xs = [b.l / 2.0, b.l / 2.0, -b.l / 2.0, -b.l / 2.0];
    let zs = [b.w / 2.0, -b.w / 2.0, -b.w / 2.0, b.w / 2.0];
    let p = |i: usize| [c * xs[i] + s * zs[i] + b.x, -s * xs[i] + c * zs[i] + b.z];
    [p(3), p(2), p(1), p(0)]
}

/// Sutherland–Hodgman as the script writes it (strict inside test, its intersection formula).
fn clip(subject: &[[f64; 2]], clip: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let mut out = subject.to_vec();
    let mut cp1 = clip[clip.len() - 1];
    for &cp2 in clip {
        let inside = |p: [f64; 2]| (cp2[0] - cp1[0]) * (p[1] - cp1[1]) > (cp2[1] - cp1[1]) * (p[0] - cp1[0]);
        let input = std::mem::take(&mut out);
        let Some(&last) = input.last() else { return out };
        let mut s = last;
        for &e in &input {
            let cross = |s: [f64; 2], e: [f64; 2]| {
                let dc = [cp1[0] - cp2[0], cp1[1] - cp2[1]];
                let dp = [s[0] - e[0], s[1] - e[1]];
                let n1 = cp1[0] * cp2[1] - cp1[1] * cp2[0];
                let n2 = s[0] * e[1] - s[1] * e[0];
                let n3 = 1.0 / (dc[0] * dp[1] - dc[1] * dp[0]);
                [(n1 * dp[0] - n2 * dc[0]) * n3, (n1 * dp[1] - n2 * dc[1]) * n3]
            };
            if inside(e) {
                if !inside(s) {
                    out.push(cross(s, e));
                }
                out.push(e);
            } else if inside(s) {
                out.push(cross(s, e));
            }
            s = e;
        }
        cp1 = cp2;
        if out.is_empty() {
            return out;
        }
    }
    out
}

/// The area of the convex hull of the clipped points, as the script takes it (qhull's volume):
/// the strict clipping test can return a polygon that is not simple (for instance for two
/// identical turned boxes), whose own shoelace area would differ.
fn area(p: &[[f64; 2]]) -> f64 {
    crate::geometry::polygon_area(&crate::geometry::convex_hull(p)).abs()
}

/// 3D IoU of two KITTI boxes as AB3DMOT's `iou(a, b, 'iou_3d')`: BEV intersection × vertical
/// overlap, over the two volumes from their dimensions.
pub fn iou_3d(a: &CamBox, b: &CamBox) -> f64 {
    let inter_bev = area(&clip(&bottom(a), &bottom(b)));
    // y points down: a box spans [y − h, y].
    let height = (a.y.min(b.y) - (a.y - a.h).max(b.y - b.h)).max(0.0);
    let inter = inter_bev * height;
    let union = a.w * a.l * a.h + b.w * b.l * b.h - inter;
    inter / union
}

/// 2D overlap of a tracker box with a DontCare region, over the tracker box's area.
fn overlap_a(a: &[f64; 4], b: &[f64; 4]) -> f64 {
    let w = a[2].min(b[2]) - a[0].max(b[0]);
    let h = a[3].min(b[3]) - a[1].max(b[1]);
    if w <= 0.0 || h <= 0.0 {
        return 0.0;
    }
    w * h / ((a[2] - a[0]) * (a[3] - a[1]))
}

const MAX_COST: f64 = 1e9;
const MAX_TRUNCATION: i64 = 0;
const MAX_OCCLUSION: i64 = 2;
const MIN_HEIGHT: f64 = 25.0;
/// The script's `num_sample_pts − 1`.
const RECALL_POINTS: f64 = 40.0;

struct GtObj {
    /// Index of the GT trajectory within the sequence.
    traj: usize,
    /// Occluded, truncated or of the neighbour class: ignored when evaluated.
    ignorable: bool,
}

struct TrkObj {
    track_id: i64,
    /// Ground-plane position in the tracker frame (x forward, y left), for failure markers.
    xy: [f64; 2],
    /// Index of the track within the sequence.
    track: usize,
    /// Neighbour class, at most 25 px high, or mostly inside a DontCare region: ignored unless valid.
    ignorable: bool,
}

struct FrameData {
    gt: Vec<GtObj>,
    /// GT positions in the tracker frame, as `gt`.
    gt_xy: Vec<[f64; 2]>,
    /// Indices into the class's tracker objects.
    trk: Vec<usize>,
    /// IoU3D, `gt.len() × trk.len()`, row-major.
    iou: Vec<f64>,
}

struct SeqData {
    name: String,
    frames: Vec<FrameData>,
    n_traj: usize,
    /// The label track id of each GT trajectory.
    gt_ids: Vec<i64>,
    /// Per track, its objects in frame order.
    tracks: Vec<Vec<usize>>,
}

/// One class's data, prepared once for every threshold.
pub struct ClassData {
    pub class: EvalClass,
    seqs: Vec<SeqData>,
    trk: Vec<TrkObj>,
    init_scores: Vec<f64>,
    n_frames: usize,
    pub n_gt_trajectories: usize,
    pub n_tr_trajectories: usize,
    /// Tracker rows after the last GT frame of their sequence (the script never looks at them).
    pub tracker_rows_past_gt: usize,
}

impl ClassData {
    /// Loads a class from the sequences: the script's `_loadData` for both sides.
    pub fn prepare(class: EvalClass, seqs: &[SequenceInput]) -> ClassData {
        let mut out = ClassData {
            class,
            seqs: Vec::new(),
            trk: Vec::new(),
            init_scores: Vec::new(),
            n_frames: 0,
            n_gt_trajectories: 0,
            n_tr_trajectories: 0,
            tracker_rows_past_gt: 0,
        };
        for s in seqs {
            out.n_frames += s.n_frames;
            let keep = |r: &&Row| class.loads(&r.kind) && !(r.track_id == -1 && r.kind != "dontcare");
            fn frames_of(rows: &[Row], n_frames: usize, keep: impl Fn(&&Row) -> bool) -> Vec<Vec<&Row>> {
                let mut len = n_frames;
                let mut f: Vec<Vec<&Row>> = vec![Vec::new(); len];
                for r in rows.iter().filter(|r| keep(r)) {
                    // The script grows a short frame list by max(500, missing) empty frames.
                    while r.frame >= len {
                        len += 500.max(r.frame - len);
                    }
                    f.resize(len, Vec::new());
                    f[r.frame].push(r);
                }
                f
            }
            let gt = frames_of(&s.gt, s.n_frames, keep);
            let trk = frames_of(&s.tracker, s.n_frames, keep);
            let mut gt_traj: HashMap<i64, usize> = HashMap::new();
            let mut tr_ids: HashMap<i64, usize> = HashMap::new();
            let mut tracks: Vec<Vec<usize>> = Vec::new();
            // Every tracker row is an object, those past the GT's frames too: they count in their
            // track's average score although no frame looks at them.
            let mut trk_frames: Vec<Vec<(usize, &Row)>> = Vec::with_capacity(trk.len());
            for t_rows in &trk {
                let mut v = Vec::with_capacity(t_rows.len());
                for r in t_rows {
                    let n = tr_ids.len();
                    let track = *tr_ids.entry(r.track_id).or_insert(n);
                    if track == tracks.len() {
                        tracks.push(Vec::new());
                    }
                    let idx = out.trk.len();
                    let g = r.cam.geom();
                    let xy = [g.translation[0], g.translation[1]];
                    out.trk.push(TrkObj { track_id: r.track_id, xy, track, ignorable: false });
                    out.init_scores.push(r.score);
                    tracks[track].push(idx);
                    v.push((idx, *r));
                }
                trk_frames.push(v);
            }
            let mut frames = Vec::with_capacity(gt.len());
            for (fi, g_rows) in gt.iter().enumerate() {
                let dc: Vec<&Row> = g_rows.iter().copied().filter(|r| r.kind == "dontcare").collect();
                let mut fd = FrameData { gt: Vec::new(), gt_xy: Vec::new(), trk: Vec::new(), iou: Vec::new() };
                let mut g_cam = Vec::new();
                for r in g_rows.iter().filter(|r| r.kind != "dontcare") {
                    let n = gt_traj.len();
                    let traj = *gt_traj.entry(r.track_id).or_insert(n);
                    let ignorable =
                        r.occlusion > MAX_OCCLUSION || r.truncation > MAX_TRUNCATION || class.neighbour(&r.kind);
                    fd.gt.push(GtObj { traj, ignorable });
                    let g = r.cam.geom();
                    fd.gt_xy.push([g.translation[0], g.translation[1]]);
                    g_cam.push(r.cam);
                }
                let t_rows: &[(usize, &Row)] = trk_frames.get(fi).map_or(&[], |v| v.as_slice());
                for &(idx, r) in t_rows {
                    let small = (r.bbox[1] - r.bbox[3]).abs() <= MIN_HEIGHT;
                    let in_dc = dc.iter().any(|d| overlap_a(&r.bbox, &d.bbox) > 0.5);
                    out.trk[idx].ignorable = class.neighbour(&r.kind) || small || in_dc;
                    fd.trk.push(idx);
                }
                for gc in &g_cam {
                    for (_, r) in t_rows {
                        fd.iou.push(iou_3d(gc, &r.cam));
                    }
                }
                frames.push(fd);
            }
            out.tracker_rows_past_gt += trk.iter().skip(gt.len()).map(Vec::len).sum::<usize>();
            // Trajectory counts: distinct IDs of rows that are not DontCare (for GT, the
            // trajectories indexed above; tracker IDs also include DontCare-typed rows).
            let mut ids: Vec<i64> =
                s.tracker.iter().filter(keep).filter(|r| r.kind != "dontcare").map(|r| r.track_id).collect();
            ids.sort_unstable();
            ids.dedup();
            out.n_gt_trajectories += gt_traj.len();
            out.n_tr_trajectories += ids.len();
            let mut gt_ids = vec![0i64; gt_traj.len()];
            for (&id, &k) in &gt_traj {
                gt_ids[k] = id;
            }
            out.seqs.push(SeqData { name: s.name.clone(), frames, n_traj: gt_traj.len(), gt_ids, tracks });
        }
        out
    }
}

/// The kind of a KITTI failure event.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum KittiEventKind {
    Fp,
    Fn,
    IdSwitch,
}

/// One counted failure of a KITTI evaluation pass.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct KittiEvent {
    pub kind: KittiEventKind,
    pub sequence: String,
    /// The KITTI frame number.
    pub frame: usize,
    /// The label track id (misses, ID switches).
    pub gt_id: Option<i64>,
    /// The tracker id (false positives; the new one of an ID switch).
    pub tracker_id: Option<i64>,
    /// An ID switch's previous tracker id.
    pub previous_id: Option<i64>,
    /// The box's score as the pass sees it (its track's average).
    pub score: Option<f64>,
    /// The tracker frame position (x forward, y left) of the box, or of the GT object.
    pub xy: Option<[f64; 2]>,
}

/// The script's statistics after one pass.
#[derive(Clone, Debug, Default, Serialize, PartialEq)]
pub struct KittiMetrics {
    pub mota: f64,
    pub motp: f64,
    pub moda: f64,
    pub modp: f64,
    pub motal: f64,
    pub smota: f64,
    pub precision: f64,
    pub recall: f64,
    pub f1: f64,
    pub far: f64,
    /// True positives, ignored ones included (the script's `tp`).
    pub tp: i64,
    pub fp: i64,
    /// False negatives, ignored ones excluded.
    pub fn_: i64,
    pub itp: i64,
    pub ifn: i64,
    pub id_switches: i64,
    pub fragments: i64,
    pub mt: f64,
    pub pt: f64,
    pub ml: f64,
    /// GT objects not ignored.
    pub n_gt: i64,
    pub n_igt: i64,
    pub n_tr: i64,
    pub n_itr: i64,
    pub total_cost: f64,
}

/// A point of the recall curve.
#[derive(Clone, Debug, Serialize)]
pub struct CurvePoint {
    pub threshold: f64,
    pub recall: f64,
    pub metrics: KittiMetrics,
}

/// AB3DMOT's best-MOTA threshold when no score threshold gives MOTA above 0: every box counts.
pub const NO_THRESHOLD: f64 = -10000.0;

/// A score threshold as people read it: the number with `digits` decimals, or what
/// [`NO_THRESHOLD`] means.
pub fn threshold_text(t: f64, digits: usize) -> String {
    if t <= NO_THRESHOLD {
        "none (every box: no threshold has MOTA above 0)".into()
    } else {
        format!("{t:.digits$}")
    }
}

/// One class at one IoU threshold.
#[derive(Clone, Debug, Serialize)]
pub struct ClassEval {
    pub class: EvalClass,
    pub iou_threshold: f64,
    pub samota: f64,
    pub amota: f64,
    pub amotp: f64,
    /// The best-MOTA threshold ([`NO_THRESHOLD`] when no point has MOTA above 0) and the pass at it.
    pub best_threshold: f64,
    pub best: KittiMetrics,
    /// The pass without a score threshold.
    pub unthresholded: KittiMetrics,
    pub curve: Vec<CurvePoint>,
    pub n_gt_trajectories: usize,
    pub n_tr_trajectories: usize,
    /// HOTA and the identity metrics on the boxes of the pass at the best-MOTA threshold
    /// ([`ClassData::hota_frame`]; none when not asked for). In `kitti_metrics.json` under `hota`.
    #[serde(skip)]
    pub hota: Option<ClassHota>,
}

/// What a pass collects besides its counts.
#[derive(Default)]
struct Sinks<'a> {
    events: Option<&'a mut Vec<KittiEvent>>,
    hota: Option<&'a mut Vec<super::hota::Sequence>>,
}

/// State that outlives a pass, as the script's tracker objects do.
struct Carry {
    scores: Vec<f64>,
    valid: Vec<bool>,
}

impl ClassData {
    /// `compute3rdPartyMetrics(threshold, recall_thres)`; returns the metrics and the TP scores.
    fn pass(&self, carry: &mut Carry, min_overlap: f64, threshold: f64, recall_thres: f64) -> (KittiMetrics, Vec<f64>) {
        self.pass_with(carry, min_overlap, threshold, recall_thres, Sinks::default())
    }

    /// [`Self::pass`], also collecting each counted failure (false positives, misses, ID
    /// switches) into `events` when given: one event per unit of the counts; and the HOTA
    /// sequences of the boxes the counts take, one per sequence, into `hota`.
    fn pass_with(
        &self,
        carry: &mut Carry,
        min_overlap: f64,
        threshold: f64,
        recall_thres: f64,
        sinks: Sinks,
    ) -> (KittiMetrics, Vec<f64>) {
        let Sinks { mut events, mut hota } = sinks;
        let mut m = KittiMetrics::default();
        let mut tp_scores = Vec::new();
        let mut modp_t_sum = 0.0;
        let gate = 1.0 - min_overlap;
        let mut n_ignored_traj = 0usize;
        let (mut mt, mut pt, mut ml) = (0i64, 0i64, 0i64);
        for seq in &self.seqs {
            let deleted = average_track_scores(seq, carry, threshold);
            let mut hota_seq = hota.is_some().then(SequenceBuilder::<i64>::default);
            let mut traj: Vec<Vec<i64>> = vec![Vec::new(); seq.n_traj];
            // The frame of each trajectory entry (for the ID switch events).
            let mut traj_frames: Vec<Vec<usize>> = vec![Vec::new(); seq.n_traj];
            let mut ign: Vec<Vec<bool>> = vec![Vec::new(); seq.n_traj];
            let mut cost = Vec::new();
            let mut cols = Vec::new();
            for (fi, fd) in seq.frames.iter().enumerate() {
                cols.clear();
                cols.extend((0..fd.trk.len()).filter(|&j| !deleted[self.trk[fd.trk[j]].track]));
                let (ng, nt) = (fd.gt.len(), cols.len());
                m.n_gt += ng as i64;
                m.n_tr += nt as i64;
                cost.clear();
                for (i, g) in fd.gt.iter().enumerate() {
                    for &j in &cols {
                        let c = 1.0 - fd.iou[i * fd.trk.len() + j];
                        cost.push(if c <= gate { c } else { MAX_COST });
                    }
                    traj[g.traj].push(-1);
                    traj_frames[g.traj].push(fi);
                    ign[g.traj].push(false);
                }
                let assoc = linear_sum_assignment(&cost, ng, nt);
                let mut tmptp = 0i64;
                let mut tmpc = 0.0;
                let mut tmpcs = vec![0.0; ng];
                let mut g_tracker = vec![-1i64; ng];
                for &(r, c) in &assoc {
                    let cc = cost[r * nt + c];
                    let o = fd.trk[cols[c]];
                    if cc < MAX_COST {
                        let tid = self.trk[o].track_id;
                        g_tracker[r] = tid;
                        carry.valid[o] = true;
                        m.total_cost += 1.0 - cc;
                        tmpc += 1.0 - cc;
                        tmpcs[r] = 1.0 - cc;
                        *traj[fd.gt[r].traj].last_mut().expect("pushed") = tid;
                        m.tp += 1;
                        tmptp += 1;
                        tp_scores.push(carry.scores[o]);
                    } else {
                        m.fn_ += 1;
                    }
                }
                let (n_ignored_trk, ignored_ids) = self.ignored_trackers(fd, &cols, carry);
                let (mut ignored_fn, mut ignored_tp, mut ignored_pairs) = (0i64, 0i64, 0i64);
                for (gi, g) in fd.gt.iter().enumerate() {
                    if !g.ignorable {
                        continue;
                    }
                    *ign[g.traj].last_mut().expect("pushed") = true;
                    if g_tracker[gi] < 0 {
                        ignored_fn += 1;
                    } else {
                        ignored_tp += 1;
                        if ignored_ids.get(&g_tracker[gi]) == Some(&true) {
                            ignored_pairs += 1;
                        }
                        tmpc -= tmpcs[gi];
                    }
                }
                tmptp -= ignored_tp;
                m.itp += ignored_tp;
                m.n_gt -= ignored_fn + ignored_tp;
                m.n_igt += ignored_fn + ignored_tp;
                m.n_itr += n_ignored_trk;
                m.fn_ += ng as i64 - assoc.len() as i64 - ignored_fn;
                m.ifn += ignored_fn;
                m.fp += nt as i64 - tmptp - n_ignored_trk - ignored_tp + ignored_pairs;
                if let Some(out) = events.as_deref_mut() {
                    self.frame_events(seq, fi, fd, &cols, &cost, &assoc, &g_tracker, carry, out);
                }
                if let Some(b) = hota_seq.as_mut() {
                    self.hota_frame(fd, &cols, &cost, &assoc, carry, b);
                }
                modp_t_sum += if tmptp != 0 { tmpc / tmptp as f64 } else { 1.0 };
            }
            if let (Some(out), Some(b)) = (hota.as_deref_mut(), hota_seq) {
                out.push(b.finish());
            }
            let t = trajectory_counts(seq, &traj, &ign, &traj_frames, &mut m, events.as_deref_mut());
            (mt, pt, ml, n_ignored_traj) = (mt + t.0, pt + t.1, ml + t.2, n_ignored_traj + t.3);
        }
        self.finish_metrics(&mut m, (mt, pt, ml, n_ignored_traj), modp_t_sum, recall_thres);
        (m, tp_scores)
    }

    /// One frame of the class's HOTA sequence: the boxes the pass counts. GT objects not
    /// ignored; tracker boxes neither ignored (unmatched and ignorable) nor matched to an ignored
    /// GT object, as TrackEval's KITTI preprocessing removes them; a track id once (its first
    /// box). The similarity is the 3D IoU (hota.md §6.2).
    fn hota_frame(
        &self,
        fd: &FrameData,
        cols: &[usize],
        cost: &[f64],
        assoc: &[(usize, usize)],
        carry: &Carry,
        b: &mut SequenceBuilder<i64>,
    ) {
        let nt = cols.len();
        let mut gt_of = vec![None; nt];
        for &(r, c) in assoc {
            if cost[r * nt + c] < MAX_COST {
                gt_of[c] = Some(r);
            }
        }
        let gts: Vec<usize> = (0..fd.gt.len()).filter(|&i| !fd.gt[i].ignorable).collect();
        let counted: Vec<usize> = (0..nt)
            .filter(|&c| {
                let o = fd.trk[cols[c]];
                let ignored = self.trk[o].ignorable && !carry.valid[o];
                !ignored && gt_of[c].is_none_or(|r| !fd.gt[r].ignorable)
            })
            .collect();
        let trks: Vec<usize> = first_of_each(counted.iter().map(|&c| self.trk[fd.trk[cols[c]]].track_id))
            .into_iter()
            .map(|k| counted[k])
            .collect();
        let mut pairs = Vec::new();
        for (a, &i) in gts.iter().enumerate() {
            for (k, &c) in trks.iter().enumerate() {
                let s = fd.iou[i * fd.trk.len() + cols[c]];
                if s > 0.0 {
                    pairs.push((a, k, s));
                }
            }
        }
        let gt_ids: Vec<i64> = gts.iter().map(|&i| fd.gt[i].traj as i64).collect();
        let tr_ids: Vec<i64> = trks.iter().map(|&c| self.trk[fd.trk[cols[c]]].track_id).collect();
        b.push(&gt_ids, &tr_ids, pairs);
    }

    /// Unmatched tracker boxes of the neighbour class, too small or in DontCare: how many, and
    /// per track ID of the frame whether its box is one.
    fn ignored_trackers(&self, fd: &FrameData, cols: &[usize], carry: &Carry) -> (i64, HashMap<i64, bool>) {
        let mut n_ignored_trk = 0i64;
        let mut ignored_ids: HashMap<i64, bool> = HashMap::new();
        for &j in cols {
            let o = fd.trk[j];
            let t = &self.trk[o];
            let ignored = t.ignorable && !carry.valid[o];
            ignored_ids.insert(t.track_id, ignored);
            if ignored {
                n_ignored_trk += 1;
            }
        }
        (n_ignored_trk, ignored_ids)
    }

    /// The ratios of the counts: MT/PT/ML over the trajectories not ignored, recall, precision,
    /// F1, FAR, MOTA, MODA, sMOTA, MOTAL, MOTP, MODP.
    fn finish_metrics(&self, m: &mut KittiMetrics, traj: (i64, i64, i64, usize), modp_t_sum: f64, recall_thres: f64) {
        let (mt, pt, ml, n_ignored_traj) = traj;
        let denom = self.n_gt_trajectories as f64 - n_ignored_traj as f64;
        if denom != 0.0 {
            m.mt = mt as f64 / denom;
            m.pt = pt as f64 / denom;
            m.ml = ml as f64 / denom;
        }
        let (tp, fp, fn_) = (m.tp as f64, m.fp as f64, m.fn_ as f64);
        if m.fp + m.tp != 0 && m.tp + m.fn_ != 0 {
            m.recall = tp / (tp + fn_);
            m.precision = tp / (fp + tp);
        }
        if m.recall + m.precision != 0.0 {
            m.f1 = 2.0 * (m.precision * m.recall) / (m.precision + m.recall);
        }
        let frames = self.n_frames as f64;
        m.far = if self.n_frames == 0 { f64::NAN } else { fp / frames };
        let n_gt = m.n_gt as f64;
        let ids = m.id_switches as f64;
        if m.n_gt == 0 {
            m.mota = f64::NEG_INFINITY;
            m.moda = f64::NEG_INFINITY;
            m.smota = f64::NEG_INFINITY;
            m.motal = f64::NEG_INFINITY;
        } else {
            m.mota = 1.0 - (fn_ + fp + ids) / n_gt;
            m.moda = 1.0 - (fn_ + fp) / n_gt;
            m.smota = (1.0 - (fn_ + fp + ids - (1.0 - recall_thres) * n_gt) / (recall_thres * n_gt)).clamp(0.0, 1.0);
            m.motal = if m.id_switches == 0 { m.mota } else { 1.0 - (fn_ + fp + ids.log10()) / n_gt };
        }
        m.motp = if m.tp == 0 { 0.0 } else { m.total_cost / tp };
        m.modp = if self.n_frames == 0 { f64::NAN } else { modp_t_sum / frames };
    }

    /// The whole evaluation of the class at one IoU threshold, as the script's `evaluate()`,
    /// and with `hota` HOTA at its best-MOTA threshold.
    pub fn evaluate(&self, iou_threshold: f64, hota: bool) -> ClassEval {
        let mut carry = Carry { scores: self.init_scores.clone(), valid: vec![false; self.trk.len()] };
        self.evaluate_with(&mut carry, iou_threshold, hota)
    }

    fn evaluate_with(&self, carry: &mut Carry, iou_threshold: f64, with_hota: bool) -> ClassEval {
        let carry = &mut *carry;
        let (first, scores) = self.pass(carry, iou_threshold, NO_THRESHOLD, 1.0);
        let num_gt = first.tp + first.fn_;
        let (thresholds, recalls) = recall_thresholds(scores, num_gt);
        let (mut s_smota, mut s_mota, mut s_motp) = (0.0, 0.0, 0.0);
        let (mut best_mota, mut best_threshold) = (0.0, NO_THRESHOLD);
        let mut curve = Vec::with_capacity(thresholds.len());
        for (&t, &r) in thresholds.iter().zip(&recalls) {
            let (m, _) = self.pass(carry, iou_threshold, t, r);
            s_smota += m.smota;
            s_mota += m.mota;
            s_motp += m.motp;
            if m.mota > best_mota {
                best_threshold = t;
                best_mota = m.mota;
            }
            curve.push(CurvePoint { threshold: t, recall: r, metrics: m });
        }
        // The last pass, as the script's: HOTA takes its boxes (the carried flags included).
        let mut seqs = Vec::new();
        let sinks = Sinks { events: None, hota: with_hota.then_some(&mut seqs) };
        let (best, _) = self.pass_with(carry, iou_threshold, best_threshold, 1.0, sinks);
        let named = self.seqs.iter().map(|s| s.name.clone()).zip(seqs).collect();
        let hota = with_hota.then(|| ClassHota::of_sequences(named, best_threshold, false, true));
        ClassEval {
            class: self.class,
            iou_threshold,
            samota: s_smota / RECALL_POINTS,
            amota: s_mota / RECALL_POINTS,
            amotp: s_motp / RECALL_POINTS,
            best_threshold,
            best,
            unthresholded: first,
            curve,
            n_gt_trajectories: self.n_gt_trajectories,
            n_tr_trajectories: self.n_tr_trajectories,
            hota,
        }
    }

    /// The evaluation at `iou_threshold` and the failure events of one more pass at `threshold`
    /// (default: the best-MOTA threshold), after the evaluation's passes as the script runs them:
    /// at the best-MOTA threshold their counts are those of [`ClassEval::best`].
    /// Returns the evaluation (with HOTA), the threshold used, the events and the pass's metrics.
    pub fn failure_events(
        &self,
        iou_threshold: f64,
        threshold: Option<f64>,
    ) -> (ClassEval, f64, Vec<KittiEvent>, KittiMetrics) {
        let mut carry = Carry { scores: self.init_scores.clone(), valid: vec![false; self.trk.len()] };
        let e = self.evaluate_with(&mut carry, iou_threshold, true);
        let t = threshold.unwrap_or(e.best_threshold);
        let mut events = Vec::new();
        let (m, _) = self.pass_with(&mut carry, iou_threshold, t, 1.0, Sinks { events: Some(&mut events), hota: None });
        (e, t, events, m)
    }

    /// One frame's false positives and misses, attributed as the counts are: a miss is a GT
    /// object not matched and not ignored; a false positive a tracker box not matched and not
    /// ignored, or one matched to an ignored GT object while itself ignored (the script's pairs).
    #[allow(clippy::too_many_arguments)]
    fn frame_events(
        &self,
        seq: &SeqData,
        fi: usize,
        fd: &FrameData,
        cols: &[usize],
        cost: &[f64],
        assoc: &[(usize, usize)],
        g_tracker: &[i64],
        carry: &Carry,
        out: &mut Vec<KittiEvent>,
    ) {
        let nt = cols.len();
        let mut matched = vec![false; nt];
        for &(r, c) in assoc {
            if cost[r * nt + c] < MAX_COST {
                matched[c] = true;
            }
        }
        let mut ignored_ids: HashMap<i64, bool> = HashMap::new();
        for &j in cols {
            let o = fd.trk[j];
            ignored_ids.insert(self.trk[o].track_id, self.trk[o].ignorable && !carry.valid[o]);
        }
        let ev = |kind, gt: Option<usize>, o: Option<usize>| KittiEvent {
            kind,
            sequence: seq.name.clone(),
            frame: fi,
            gt_id: gt.map(|g| seq.gt_ids[fd.gt[g].traj]),
            tracker_id: o.map(|o| self.trk[o].track_id),
            previous_id: None,
            score: o.map(|o| carry.scores[o]),
            xy: o.map(|o| self.trk[o].xy).or(gt.map(|g| fd.gt_xy[g])),
        };
        for (c, &j) in cols.iter().enumerate() {
            let o = fd.trk[j];
            if !matched[c] && (!self.trk[o].ignorable || carry.valid[o]) {
                out.push(ev(KittiEventKind::Fp, None, Some(o)));
            }
        }
        for (gi, g) in fd.gt.iter().enumerate() {
            if !g.ignorable && g_tracker[gi] < 0 {
                out.push(ev(KittiEventKind::Fn, Some(gi), None));
            }
            if g.ignorable && g_tracker[gi] >= 0 && ignored_ids.get(&g_tracker[gi]) == Some(&true) {
                let o = assoc.iter().find(|&&(r, _)| r == gi).map(|&(_, c)| fd.trk[cols[c]]);
                out.push(ev(KittiEventKind::Fp, None, o));
            }
        }
    }

    /// Whether the tracker has any track of this class (the script skips a class without one).
    pub fn has_tracks(&self) -> bool {
        self.n_tr_trajectories > 0
    }
}

/// `getThresholds`: score thresholds at (about) every 1/40 of recall, from the TP scores.
pub fn recall_thresholds(mut scores: Vec<f64>, num_gt: i64) -> (Vec<f64>, Vec<f64>) {
    scores.sort_by(|a, b| b.total_cmp(a));
    let n = num_gt as f64;
    let mut current = 0.0;
    let (mut thresholds, mut recalls) = (Vec::new(), Vec::new());
    for (i, &s) in scores.iter().enumerate() {
        let l = (i + 1) as f64 / n;
        let last = i + 1 == scores.len();
        let r = if !last { (i + 2) as f64 / n } else { l };
        if (r - current) < (current - l) && !last {
            continue;
        }
        thresholds.push(s);
        recalls.push(current);
        current += 1.0 / RECALL_POINTS;
    }
    // The first point has recall 0.
    if !thresholds.is_empty() {
        thresholds.remove(0);
        recalls.remove(0);
    }
    (thresholds, recalls)
}

/// Every requested class at every IoU threshold.
#[derive(Clone, Debug, Serialize)]
pub struct KittiEval {
    pub sequences: Vec<String>,
    /// In class order, then threshold order.
    pub results: Vec<ClassEval>,
    /// Classes without any tracker box (the script skips them).
    pub skipped: Vec<EvalClass>,
    /// Tracker rows past their sequence's last GT frame, which no frame looks at.
    pub tracker_rows_past_gt: usize,
}

/// The 3D IoU thresholds evaluated by default, AB3DMOT's (`--iou-thresholds`).
pub const IOU_THRESHOLDS: [f64; 3] = [0.25, 0.5, 0.7];

/// Evaluates the classes (each prepared once) at the IoU thresholds, in parallel; with `hota`
/// also HOTA and the identity metrics of each.
pub fn evaluate(seqs: &[SequenceInput], classes: &[EvalClass], iou_thresholds: &[f64], hota: bool) -> KittiEval {
    use rayon::prelude::*;
    let data: Vec<ClassData> = classes.par_iter().map(|&c| ClassData::prepare(c, seqs)).collect();
    let skipped: Vec<EvalClass> = data.iter().filter(|d| !d.has_tracks()).map(|d| d.class).collect();
    let jobs: Vec<(&ClassData, f64)> =
        data.iter().filter(|d| d.has_tracks()).flat_map(|d| iou_thresholds.iter().map(move |&t| (d, t))).collect();
    let results = jobs.par_iter().map(|(d, t)| d.evaluate(*t, hota)).collect();
    KittiEval {
        sequences: seqs.iter().map(|s| s.name.clone()).collect(),
        results,
        skipped,
        tracker_rows_past_gt: data.iter().map(|d| d.tracker_rows_past_gt).max().unwrap_or(0),
    }
}

/// The summary table: the recall-averaged metrics and the CLEAR MOT numbers at the best-MOTA
/// threshold, one row per class and IoU threshold.
pub fn table(e: &KittiEval) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let _ = writeln!(s, "KITTI 3D MOT evaluation (AB3DMOT's devkit rules), {} sequences", e.sequences.len());
    let _ = writeln!(
        s,
        "{:<11}{:>5} {:>7} {:>7} {:>7} {:>7} {:>7} {:>5} {:>5} {:>6} {:>6} {:>6} {:>6}",
        "class", "IoU", "sAMOTA", "AMOTA", "AMOTP", "MOTA", "MOTP", "IDS", "FRAG", "FP", "FN", "MT", "ML"
    );
    for r in &e.results {
        let b = &r.best;
        let _ = writeln!(
            s,
            "{:<11}{:>5} {:>7.4} {:>7.4} {:>7.4} {:>7.4} {:>7.4} {:>5} {:>5} {:>6} {:>6} {:>6.4} {:>6.4}",
            r.class.name(),
            r.iou_threshold,
            r.samota,
            r.amota,
            r.amotp,
            b.mota,
            b.motp,
            b.id_switches,
            b.fragments,
            b.fp,
            b.fn_,
            b.mt,
            b.ml
        );
    }
    for c in &e.skipped {
        let _ = writeln!(s, "{:<11}no tracker boxes of this class: not evaluated", c.name());
    }
    if e.results.iter().any(|r| r.hota.is_some()) {
        s.push_str(&hota_table(e));
    }
    s
}

/// How HOTA is computed on KITTI, for the table's title and `kitti_metrics.json`'s `hota_cfg`.
pub const HOTA_SIMILARITY: &str = "3D IoU, as the CLEAR matching's";

/// HOTA and the identity metrics of each row, with the threshold of its boxes.
fn hota_table(e: &KittiEval) -> String {
    use std::fmt::Write as _;
    let cols = ["hota", "deta", "assa", "loca", "idf1", "idr", "idp"];
    let mut s = format!(
        "\nHOTA and identity (TrackEval's; similarity {HOTA_SIMILARITY}; on the boxes of each row's best-MOTA pass)\n"
    );
    let _ = write!(s, "{:<11}{:>5}", "class", "IoU");
    for c in cols {
        let _ = write!(s, "{:>8}", c.to_uppercase());
    }
    let _ = writeln!(s, "  THRESHOLD");
    for r in &e.results {
        let Some(h) = &r.hota else { continue };
        let _ = write!(s, "{:<11}{:>5}", r.class.name(), r.iou_threshold);
        for m in cols {
            let _ = write!(s, "{:>8.3}", h.value(m));
        }
        let _ = writeln!(s, "  {}", threshold_text(h.threshold, 3));
    }
    s
}

/// Every box of a track takes the track's average score (written back, as the script does), and
/// whole tracks below `threshold` are deleted; returns which tracks are.
fn average_track_scores(seq: &SeqData, carry: &mut Carry, threshold: f64) -> Vec<bool> {
    let mut deleted = vec![false; seq.tracks.len()];
    for (k, objs) in seq.tracks.iter().enumerate() {
        let mut sum = 0.0;
        for &o in objs {
            sum += carry.scores[o];
        }
        let avg = sum / objs.len() as f64;
        for &o in objs {
            carry.scores[o] = avg;
        }
        deleted[k] = avg < threshold;
    }
    deleted
}

/// MT/PT/ML, ID switches and fragmentations over a sequence's GT trajectories (`traj`: the
/// tracker ID matched per entry, −1 for none; `ign`: ignored entries). Adds the ID switches and
/// fragmentations to `m` (and the switches to `events`); returns (MT, PT, ML, ignored
/// trajectories).
fn trajectory_counts(
    seq: &SeqData,
    traj: &[Vec<i64>],
    ign: &[Vec<bool>],
    traj_frames: &[Vec<usize>],
    m: &mut KittiMetrics,
    mut events: Option<&mut Vec<KittiEvent>>,
) -> (i64, i64, i64, usize) {
    let (mut mt, mut pt, mut ml, mut n_ignored_traj) = (0i64, 0i64, 0i64, 0usize);
    for (k, (g, ig)) in traj.iter().zip(ign).enumerate() {
        if ig.iter().all(|&b| b) {
            n_ignored_traj += 1;
            continue;
        }
        if g.iter().all(|&t| t == -1) {
            ml += 1;
            continue;
        }
        let mut last_id = g[0];
        let mut tracked = if g[0] >= 0 { 1 } else { 0 };
        let n = g.len();
        for f in 1..n {
            if ig[f] {
                last_id = -1;
                continue;
            }
            if last_id != g[f] && last_id != -1 && g[f] != -1 && g[f - 1] != -1 {
                m.id_switches += 1;
                if let Some(out) = events.as_deref_mut() {
                    out.push(KittiEvent {
                        kind: KittiEventKind::IdSwitch,
                        sequence: seq.name.clone(),
                        frame: traj_frames[k][f],
                        gt_id: Some(seq.gt_ids[k]),
                        tracker_id: Some(g[f]),
                        previous_id: Some(last_id),
                        score: None,
                        xy: None,
                    });
                }
            }
            if f < n - 1 && g[f - 1] != g[f] && last_id != -1 && g[f] != -1 && g[f + 1] != -1 {
                m.fragments += 1;
            }
            if g[f] != -1 {
                tracked += 1;
                last_id = g[f];
            }
        }
        let f = n - 1;
        if n > 1 && g[f - 1] != g[f] && last_id != -1 && g[f] != -1 && !ig[f] {
            m.fragments += 1;
        }
        let ignored = ig.iter().filter(|&&b| b).count();
        let ratio = tracked as f64 / (n - ignored) as f64;
        if ratio > 0.8 {
            mt += 1;
        } else if ratio < 0.2 {
            ml += 1;
        } else {
            pt += 1;
        }
    }
    (mt, pt, ml, n_ignored_traj)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cam(x: f64, z: f64, ry: f64) -> CamBox {
        CamBox { h: 1.5, w: 1.6, l: 4.0, x, y: 1.7, z, ry }
    }

    #[test]
    fn iou_of_shifted_and_turned_boxes() {
        assert!((iou_3d(&cam(0.0, 10.0, 0.0), &cam(0.0, 10.0, 0.0)) - 1.0).abs() < 1e-12);
        // Two identical turned boxes: the script's clipping returns extra points, its IoU is
        // 1.0663578444670365 (computed with AB3DMOT's dist_metrics.iou), and so is this port's.
        assert!((iou_3d(&cam(0.0, 10.0, 0.3), &cam(0.0, 10.0, 0.3)) - 1.0663578444670365).abs() < 1e-12);
        // Half the length along the length axis (x at ry = 0): intersection 1/2, union 3/2.
        assert!((iou_3d(&cam(0.0, 10.0, 0.0), &cam(2.0, 10.0, 0.0)) - 1.0 / 3.0).abs() < 1e-12);
        assert_eq!(iou_3d(&cam(0.0, 10.0, 0.0), &cam(5.0, 10.0, 0.0)), 0.0);
        // Half the height: y is the bottom, the other box sits 0.75 m higher.
        let mut up = cam(0.0, 10.0, 0.0);
        up.y -= 0.75;
        assert!((iou_3d(&cam(0.0, 10.0, 0.0), &up) - 1.0 / 3.0).abs() < 1e-12);
        // A quarter turn of a 4 × 1.6 box about its centre: the overlap is 1.6 × 1.6.
        let a = iou_3d(&cam(0.0, 10.0, 0.0), &cam(0.0, 10.0, std::f64::consts::FRAC_PI_2));
        let inter = 1.6 * 1.6;
        assert!((a - inter / (2.0 * 6.4 - inter)).abs() < 1e-9, "{a}");
    }

    #[test]
    fn the_no_threshold_sentinel_reads_as_words() {
        assert_eq!(threshold_text(NO_THRESHOLD, 3), "none (every box: no threshold has MOTA above 0)");
        assert_eq!(threshold_text(0.9375, 3), "0.938");
        assert_eq!(threshold_text(0.9375, 4), "0.9375");
    }

    #[test]
    fn thresholds_follow_recall_steps() {
        // 80 GT, 80 TP scores: one threshold per two TPs, first (recall 0) dropped.
        let scores: Vec<f64> = (0..80).map(|i| 1.0 - i as f64 / 100.0).collect();
        let (t, r) = recall_thresholds(scores, 80);
        assert_eq!(t.len(), 40);
        assert!((r[0] - 0.025).abs() < 1e-12);
        assert!(t.windows(2).all(|w| w[0] > w[1]));
        // Recall reached only half-way: 20 points.
        let (t, _) = recall_thresholds((0..40).map(|i| i as f64).collect(), 80);
        assert_eq!(t.len(), 20);
        assert!(recall_thresholds(Vec::new(), 0).0.is_empty());
    }

    #[test]
    fn loading_rules_match_the_script() {
        assert!(EvalClass::Car.loads("van") && EvalClass::Car.loads("dontcare") && !EvalClass::Car.loads("truck"));
        assert!(EvalClass::Pedestrian.loads("person_sitting") && !EvalClass::Pedestrian.loads("cyclist"));
        assert!(!EvalClass::Cyclist.loads("car"));
    }

    #[test]
    fn bad_rows_name_line_and_field() {
        let e = parse_rows(Path::new("r.txt"), "0 1 Car 0 0 0 1 2 3 4 1 1 1 0 0 0 0 x\n", true).unwrap_err();
        assert!(e.to_string().contains("line 1") && e.to_string().contains("score"), "{e}");
        let twice = "0 1 Car 0 0 0 1 2 3 4 1 1 1 0 0 0 0 0.5\n0 1 Car 0 0 0 1 2 3 4 1 1 1 0 0 0 0 0.5\n";
        let e = parse_rows(Path::new("r.txt"), twice, true).unwrap_err();
        assert!(e.to_string().contains("line 2") && e.to_string().contains("twice"), "{e}");
        let e = parse_rows(Path::new("l.txt"), "0 1 Car 0 0\n", false).unwrap_err();
        assert!(e.to_string().contains("expected 17"), "{e}");
    }
}
