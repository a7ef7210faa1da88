//! HOTA (Luiten et al., IJCV 2021) and the identity metrics (IDF1, IDR, IDP; Ristani et al.
//! 2016), computed as TrackEval computes them: `HOTA.eval_sequence` and `Identity.eval_sequence`
//! of `trackeval/metrics/hota.py` and `identity.py`, and their combinations over sequences and
//! classes. The rules, with TrackEval's order of operations where it decides a digit, are in
//! docs/spec/hota.md; section numbers below cite it. Pure: the evaluators build the sequences
//! (ids and similarity matrices per frame) from their own matching of boxes.

use std::collections::{HashMap, HashSet};
use std::hash::Hash;

use rayon::prelude::*;
use serde::Serialize;

use crate::assignment::linear_sum_assignment;

/// The number of localisation thresholds α (§1.1).
pub const N_ALPHAS: usize = 19;

/// numpy's `finfo(float).eps`, which TrackEval adds to its comparisons (§1.2).
const EPS: f64 = f64::EPSILON;

/// The thresholds α, as `np.arange(0.05, 0.99, 0.05)` computes them: 0.05 + k · 0.05 (§1.1).
pub fn alphas() -> [f64; N_ALPHAS] {
    std::array::from_fn(|k| 0.05 + k as f64 * 0.05)
}

/// One frame of a sequence: the ids present (0-based, contiguous over the sequence, each once
/// in a frame) and the pairs of non-zero similarity, `(gt index, tracker index, similarity)`
/// into those lists, each pair once, in row-major order; every other pair's similarity is 0.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Frame {
    pub gt_ids: Vec<usize>,
    pub tracker_ids: Vec<usize>,
    pub pairs: Vec<(usize, usize, f64)>,
}

impl Frame {
    /// A frame from its dense similarity matrix, row-major `gt × tracker` (TrackEval's input).
    pub fn dense(gt_ids: Vec<usize>, tracker_ids: Vec<usize>, similarity: &[f64]) -> Frame {
        let nt = tracker_ids.len();
        let pairs = similarity
            .iter()
            .enumerate()
            .filter(|(_, &s)| s != 0.0)
            .map(|(k, &s)| (k / nt.max(1), k % nt.max(1), s))
            .collect();
        Frame { gt_ids, tracker_ids, pairs }
    }
}

/// One sequence of one class: its frames and how many distinct ids each side has.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Sequence {
    pub num_gt_ids: usize,
    pub num_tracker_ids: usize,
    pub frames: Vec<Frame>,
}

impl Sequence {
    fn num_gt_dets(&self) -> usize {
        self.frames.iter().map(|f| f.gt_ids.len()).sum()
    }
    fn num_tracker_dets(&self) -> usize {
        self.frames.iter().map(|f| f.tracker_ids.len()).sum()
    }
}

/// Builds a [`Sequence`] frame by frame from the evaluator's own ids (any key: tokens,
/// strings), numbering them from 0 in order of first sight. TrackEval numbers its integer ids
/// in sorted order; the numbering changes only the order of its sums, not which pairs match.
#[derive(Debug)]
pub struct SequenceBuilder<K> {
    gt: HashMap<K, usize>,
    tracker: HashMap<K, usize>,
    frames: Vec<Frame>,
}

impl<K: Hash + Eq + Copy> Default for SequenceBuilder<K> {
    fn default() -> Self {
        SequenceBuilder { gt: HashMap::new(), tracker: HashMap::new(), frames: Vec::new() }
    }
}

impl<K: Hash + Eq + Copy> SequenceBuilder<K> {
    /// One frame: its GT and tracker ids (each once; see [`first_of_each`]) and the pairs of
    /// non-zero similarity as [`Frame::pairs`], indices into those two lists.
    pub fn push(&mut self, gt: &[K], tracker: &[K], pairs: Vec<(usize, usize, f64)>) {
        fn number<K: Hash + Eq + Copy>(m: &mut HashMap<K, usize>, id: K) -> usize {
            let n = m.len();
            *m.entry(id).or_insert(n)
        }
        let gt_ids = gt.iter().map(|&k| number(&mut self.gt, k)).collect();
        let tracker_ids = tracker.iter().map(|&k| number(&mut self.tracker, k)).collect();
        self.frames.push(Frame { gt_ids, tracker_ids, pairs });
    }

    pub fn finish(self) -> Sequence {
        Sequence { num_gt_ids: self.gt.len(), num_tracker_ids: self.tracker.len(), frames: self.frames }
    }
}

/// The positions of the first box of each id: TrackEval takes an id once per frame, and the
/// evaluators keep its first box.
pub fn first_of_each<K: Hash + Eq + Copy>(ids: impl IntoIterator<Item = K>) -> Vec<usize> {
    let mut seen = HashSet::new();
    ids.into_iter().enumerate().filter(|(_, k)| seen.insert(*k)).map(|(i, _)| i).collect()
}

/// The keys of the HOTA table in every evaluator's output (`metrics_summary.json`'s
/// `label_metrics`, `kitti_metrics.json`, the Waymo metrics): TrackEval's HOTA fields averaged
/// over the 19 α, then the identity metrics.
pub const KEYS: [&str; 11] = ["hota", "deta", "assa", "loca", "detre", "detpr", "assre", "asspr", "idf1", "idr", "idp"];

/// HOTA and the identity metrics of one class: its sequences combined (§3, §5.4), taken from the
/// evaluator's boxes at `threshold`, the class's best-MOTA score threshold.
#[derive(Clone, Debug, PartialEq)]
pub struct ClassHota {
    pub threshold: f64,
    pub hota: Hota,
    pub identity: Identity,
    /// The named sequences these were computed from, when kept (`--hota-input`).
    pub input: Vec<(String, Sequence)>,
}

impl ClassHota {
    /// Every sequence evaluated (in parallel when asked: they are independent) and combined;
    /// the sequences are kept with `keep`.
    pub fn of_sequences(seqs: Vec<(String, Sequence)>, threshold: f64, parallel: bool, keep: bool) -> ClassHota {
        Self::of_sequences_at(seqs, threshold, IDENTITY_THRESHOLD, parallel, keep)
    }

    /// [`Self::of_sequences`] with the identity metrics at `identity_threshold` (§5.1).
    pub fn of_sequences_at(
        seqs: Vec<(String, Sequence)>,
        threshold: f64,
        identity_threshold: f64,
        parallel: bool,
        keep: bool,
    ) -> ClassHota {
        let one = |s: &(String, Sequence)| (hota_sequence(&s.1), identity_sequence(&s.1, identity_threshold));
        // In chunks, each combined in order as it comes: the results held at once stay bounded
        // however many sequences a class has (a HOTA input of 700 000 empty sequences held 2.8 GB).
        let (mut hota, mut identity) = (SequenceSum::default(), IdentitySum::default());
        for chunk in seqs.chunks(1024) {
            let per: Vec<_> =
                if parallel { chunk.par_iter().map(one).collect() } else { chunk.iter().map(one).collect() };
            for (h, i) in &per {
                hota.push(h);
                identity.push(i);
            }
        }
        let input = if keep { seqs } else { Vec::new() };
        ClassHota { threshold, hota: hota.finish(), identity: identity.finish(), input }
    }

    /// The kept input as JSON: each sequence's name, id counts and frames (`--hota-input`).
    pub fn input_json(&self) -> serde_json::Value {
        let seqs: Vec<serde_json::Value> = self
            .input
            .iter()
            .map(|(name, s)| {
                serde_json::json!({
                    "name": name,
                    "num_gt_ids": s.num_gt_ids,
                    "num_tracker_ids": s.num_tracker_ids,
                    "frames": s.frames,
                })
            })
            .collect();
        serde_json::Value::Array(seqs)
    }

    /// The value of one of [`KEYS`] (NaN for another name).
    pub fn value(&self, key: &str) -> f64 {
        let h = &self.hota;
        match key {
            "hota" => Hota::mean(&h.hota),
            "deta" => Hota::mean(&h.deta),
            "assa" => Hota::mean(&h.assa),
            "loca" => Hota::mean(&h.loca),
            "detre" => Hota::mean(&h.detre),
            "detpr" => Hota::mean(&h.detpr),
            "assre" => Hota::mean(&h.assre),
            "asspr" => Hota::mean(&h.asspr),
            "idf1" => self.identity.idf1,
            "idr" => self.identity.idr,
            "idp" => self.identity.idp,
            _ => f64::NAN,
        }
    }

    /// The [`KEYS`] with their values, the threshold, and the per-α curves when asked for.
    pub fn to_json(&self, curves: bool) -> serde_json::Value {
        let mut m = serde_json::Map::new();
        for k in KEYS {
            m.insert(k.into(), json_number(self.value(k)));
        }
        m.insert("threshold".into(), json_number(self.threshold));
        if curves {
            m.insert("curves".into(), serde_json::to_value(&self.hota).expect("HOTA fields serialize"));
        }
        serde_json::Value::Object(m)
    }
}

/// A class to evaluate: its name, its score threshold (NaN when unknown) and named sequences.
pub type ClassSequences = (String, f64, Vec<(String, Sequence)>);

/// A whole input's table (`cbmot hota`): each class, then the classes combined as TrackEval's
/// evaluator combines them, class-averaged and detection-averaged (§4; its
/// `cls_comb_cls_av` and `cls_comb_det_av`).
#[derive(Clone, Debug, PartialEq)]
pub struct HotaTable {
    pub classes: Vec<(String, ClassHota)>,
    pub class_averaged: ClassHota,
    pub detection_averaged: ClassHota,
}

impl HotaTable {
    /// Every class, its sequences in parallel when asked.
    pub fn of_classes(classes: Vec<ClassSequences>, identity_threshold: f64, parallel: bool) -> HotaTable {
        let classes: Vec<(String, ClassHota)> = classes
            .into_iter()
            .map(|(name, th, seqs)| (name, ClassHota::of_sequences_at(seqs, th, identity_threshold, parallel, false)))
            .collect();
        let hotas: Vec<Hota> = classes.iter().map(|c| c.1.hota.clone()).collect();
        let idents: Vec<Identity> = classes.iter().map(|c| c.1.identity.clone()).collect();
        let combined = |hota, identity| ClassHota { threshold: f64::NAN, hota, identity, input: Vec::new() };
        HotaTable {
            class_averaged: combined(
                combine_classes_class_averaged(&hotas, false),
                identity_class_averaged(&idents, false),
            ),
            detection_averaged: combined(combine_classes_det_averaged(&hotas), identity_combine(&idents)),
            classes,
        }
    }
}

/// A number as JSON: null when not finite.
pub fn json_number(x: f64) -> serde_json::Value {
    serde_json::Number::from_f64(x).map_or(serde_json::Value::Null, serde_json::Value::Number)
}

/// The HOTA family per α (TrackEval's field names in lower case), and the α = 0.05 values.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Hota {
    pub hota: [f64; N_ALPHAS],
    pub deta: [f64; N_ALPHAS],
    pub assa: [f64; N_ALPHAS],
    pub detre: [f64; N_ALPHAS],
    pub detpr: [f64; N_ALPHAS],
    pub assre: [f64; N_ALPHAS],
    pub asspr: [f64; N_ALPHAS],
    pub loca: [f64; N_ALPHAS],
    pub owta: [f64; N_ALPHAS],
    pub hota_tp: [f64; N_ALPHAS],
    pub hota_fn: [f64; N_ALPHAS],
    pub hota_fp: [f64; N_ALPHAS],
    #[serde(rename = "hota(0)")]
    pub hota0: f64,
    #[serde(rename = "loca(0)")]
    pub loca0: f64,
    #[serde(rename = "hotaloca(0)")]
    pub hotaloca0: f64,
}

const ZERO: [f64; N_ALPHAS] = [0.0; N_ALPHAS];

impl Default for Hota {
    fn default() -> Self {
        Hota {
            hota: ZERO,
            deta: ZERO,
            assa: ZERO,
            detre: ZERO,
            detpr: ZERO,
            assre: ZERO,
            asspr: ZERO,
            loca: ZERO,
            owta: ZERO,
            hota_tp: ZERO,
            hota_fn: ZERO,
            hota_fp: ZERO,
            hota0: 0.0,
            loca0: 0.0,
            hotaloca0: 0.0,
        }
    }
}

impl Hota {
    /// The α-average of a field, as the summary prints it (`np.mean` over the 19 values, with
    /// numpy's pairwise summation: an in-order sum differed in the last digit).
    pub fn mean(a: &[f64; N_ALPHAS]) -> f64 {
        crate::eval::numeric::np_mean(a)
    }

    /// The fields that follow from the counts and AssA (§2.5).
    fn final_fields(mut self) -> Self {
        for a in 0..N_ALPHAS {
            let (tp, fn_, fp) = (self.hota_tp[a], self.hota_fn[a], self.hota_fp[a]);
            self.detre[a] = tp / (tp + fn_).max(1.0);
            self.detpr[a] = tp / (tp + fp).max(1.0);
            self.deta[a] = tp / (tp + fn_ + fp).max(1.0);
            self.hota[a] = (self.deta[a] * self.assa[a]).sqrt();
            self.owta[a] = (self.detre[a] * self.assa[a]).sqrt();
        }
        self.hota0 = self.hota[0];
        self.loca0 = self.loca[0];
        self.hotaloca0 = self.hota0 * self.loca0;
        self
    }

    /// Whether the class has any detection at any α (`ignore_empty_classes`, §4.1).
    fn is_empty(&self) -> bool {
        !(0..N_ALPHAS).any(|a| self.hota_tp[a] + self.hota_fn[a] + self.hota_fp[a] > EPS)
    }
}

/// HOTA of one sequence (§2).
pub fn hota_sequence(s: &Sequence) -> Hota {
    let (n_gt, n_tr) = (s.num_gt_dets(), s.num_tracker_dets());
    // §2.1: an empty side returns the counts alone (no final fields).
    if n_tr == 0 || n_gt == 0 {
        let mut r = Hota { loca: [1.0; N_ALPHAS], loca0: 1.0, ..Hota::default() };
        if n_tr == 0 {
            r.hota_fn = [n_gt as f64; N_ALPHAS];
        } else {
            r.hota_fp = [n_tr as f64; N_ALPHAS];
        }
        return r;
    }
    let t_ids = s.num_tracker_ids;
    let (gt_count, tr_count, potential) = global_counts(s);
    // §2.3: the global alignment score of an id pair; 0 for a pair that never has a non-zero
    // similarity (TrackEval's dense matrix holds that 0 too).
    let align = |g: usize, t: usize| {
        let p = potential.get(&(g * t_ids + t)).copied().unwrap_or(0.0);
        p / (gt_count[g] + tr_count[t] - p)
    };
    let alphas = alphas();
    let mut r = Hota::default();
    // Per id pair that matched at some α, the matches per α (row-major order, as TrackEval sums).
    let mut matches: std::collections::BTreeMap<usize, [f64; N_ALPHAS]> = std::collections::BTreeMap::new();
    for f in &s.frames {
        let (ng, nt) = (f.gt_ids.len(), f.tracker_ids.len());
        if ng == 0 || nt == 0 {
            for a in 0..N_ALPHAS {
                r.hota_fp[a] += nt as f64;
                r.hota_fn[a] += ng as f64;
            }
            continue;
        }
        // §2.4: the assignment that maximises alignment × similarity; only its pairs of
        // non-zero similarity can match, in increasing row order as scipy returns them.
        let assigned = assign(f, &|i, j, sim| align(f.gt_ids[i], f.tracker_ids[j]) * sim);
        for (a, alpha) in alphas.iter().enumerate() {
            let kept = assigned.iter().filter(|p| p.2 >= alpha - EPS);
            let (mut n, mut loc) = (0usize, 0.0);
            for &(i, j, sim) in kept {
                n += 1;
                loc += sim;
                matches.entry(f.gt_ids[i] * t_ids + f.tracker_ids[j]).or_insert(ZERO)[a] += 1.0;
            }
            r.hota_tp[a] += n as f64;
            r.hota_fn[a] += (ng - n) as f64;
            r.hota_fp[a] += (nt - n) as f64;
            if n > 0 {
                r.loca[a] += loc;
            }
        }
    }
    // §2.5: association per α, over the matched pairs of ids.
    for a in 0..N_ALPHAS {
        let tp = r.hota_tp[a].max(1.0);
        let (mut ass_a, mut ass_re, mut ass_pr) = (0.0, 0.0, 0.0);
        for (&k, m) in &matches {
            let (g, t, c) = (k / t_ids, k % t_ids, m[a]);
            ass_a += c * (c / (gt_count[g] + tr_count[t] - c).max(1.0));
            ass_re += c * (c / gt_count[g].max(1.0));
            ass_pr += c * (c / tr_count[t].max(1.0));
        }
        r.assa[a] = ass_a / tp;
        r.assre[a] = ass_re / tp;
        r.asspr[a] = ass_pr / tp;
        r.loca[a] = r.loca[a].max(1e-10) / r.hota_tp[a].max(1e-10);
    }
    r.final_fields()
}

/// The frame's assignment (§2.4) as `(gt index, tracker index, similarity)` of its pairs of
/// non-zero similarity, by increasing gt index (§2.4a). A pair of similarity 0 never matches, so each
/// connected group of non-zero pairs is assigned on its own (the optimum is the whole
/// matrix's; with exact ties between groups' alternatives scipy's choice could differ, which
/// the goldens' ties do not show).
fn assign(f: &Frame, score: &dyn Fn(usize, usize, f64) -> f64) -> Vec<(usize, usize, f64)> {
    let (ng, nt) = (f.gt_ids.len(), f.tracker_ids.len());
    let mut linked = crate::assignment::Groups::new(ng, nt, f.pairs.iter().map(|p| (p.0, p.1)));
    let mut groups: std::collections::BTreeMap<usize, Vec<usize>> = std::collections::BTreeMap::new();
    for (k, &(i, _, _)) in f.pairs.iter().enumerate() {
        groups.entry(linked.of_row(i)).or_default().push(k);
    }
    let mut out = Vec::new();
    for pairs in groups.values() {
        if let [k] = pairs[..] {
            out.push(f.pairs[k]);
            continue;
        }
        let mut rows: Vec<usize> = pairs.iter().map(|&k| f.pairs[k].0).collect();
        let mut cols: Vec<usize> = pairs.iter().map(|&k| f.pairs[k].1).collect();
        rows.sort_unstable();
        rows.dedup();
        cols.sort_unstable();
        cols.dedup();
        let (nr, nc) = (rows.len(), cols.len());
        let mut cost = vec![0.0; nr * nc];
        let mut sim = vec![0.0; nr * nc];
        for &k in pairs {
            let (i, j, s) = f.pairs[k];
            let (r, c) = (rows.binary_search(&i).expect("row"), cols.binary_search(&j).expect("col"));
            cost[r * nc + c] = -score(i, j, s);
            sim[r * nc + c] = s;
        }
        for (r, c) in linear_sum_assignment(&cost, nr, nc) {
            if sim[r * nc + c] != 0.0 {
                out.push((rows[r], cols[c], sim[r * nc + c]));
            }
        }
    }
    out.sort_unstable_by_key(|p| p.0);
    out
}

/// §2.2: per id, the frames it is in; per id pair (`g · num_tracker_ids + t`), the
/// similarity-weighted potential matches, kept for the pairs that have any: memory follows the
/// pairs the frames hold, not GT ids × tracker ids.
fn global_counts(s: &Sequence) -> (Vec<f64>, Vec<f64>, rustc_hash::FxHashMap<usize, f64>) {
    let (g_ids, t_ids) = (s.num_gt_ids, s.num_tracker_ids);
    let mut gt_count = vec![0.0; g_ids];
    let mut tr_count = vec![0.0; t_ids];
    let mut potential = rustc_hash::FxHashMap::default();
    for f in &s.frames {
        let (ng, nt) = (f.gt_ids.len(), f.tracker_ids.len());
        let (mut row, mut col) = (vec![0.0; ng], vec![0.0; nt]);
        for &(i, j, sim) in &f.pairs {
            row[i] += sim;
            col[j] += sim;
        }
        for &(i, j, sim) in &f.pairs {
            let denom = col[j] + row[i] - sim;
            if denom > EPS {
                *potential.entry(f.gt_ids[i] * t_ids + f.tracker_ids[j]).or_insert(0.0) += sim / denom;
            }
        }
        for &g in &f.gt_ids {
            gt_count[g] += 1.0;
        }
        for &t in &f.tracker_ids {
            tr_count[t] += 1.0;
        }
    }
    (gt_count, tr_count, potential)
}

/// HOTA over the sequences of a class (`combine_sequences`, §3): counts summed, association
/// weighted by each sequence's TP, LocA by its TP too.
pub fn combine_sequences(all: &[Hota]) -> Hota {
    let mut sum = SequenceSum::default();
    all.iter().for_each(|h| sum.push(h));
    sum.finish()
}

/// [`combine_sequences`] one sequence at a time, in order: the same sums in the same order,
/// so that a class of many sequences need not keep every sequence's result.
#[derive(Default)]
struct SequenceSum {
    r: Hota,
    assa_w: [f64; N_ALPHAS],
    loca_w: [f64; N_ALPHAS],
}

impl SequenceSum {
    fn push(&mut self, h: &Hota) {
        let r = &mut self.r;
        for a in 0..N_ALPHAS {
            r.hota_tp[a] += h.hota_tp[a];
            r.hota_fn[a] += h.hota_fn[a];
            r.hota_fp[a] += h.hota_fp[a];
            r.assre[a] += h.assre[a] * h.hota_tp[a];
            r.asspr[a] += h.asspr[a] * h.hota_tp[a];
            self.assa_w[a] += h.assa[a] * h.hota_tp[a];
            self.loca_w[a] += h.loca[a] * h.hota_tp[a];
        }
    }

    fn finish(self) -> Hota {
        let mut r = self.r;
        for a in 0..N_ALPHAS {
            let tp = r.hota_tp[a].max(1.0);
            r.assre[a] /= tp;
            r.asspr[a] /= tp;
            r.assa[a] = self.assa_w[a] / tp;
            r.loca[a] = self.loca_w[a].max(1e-10) / r.hota_tp[a].max(1e-10);
        }
        r.final_fields()
    }
}

/// Classes combined by detection (`combine_classes_det_averaged`, §4.2): as sequences are.
pub fn combine_classes_det_averaged(all: &[Hota]) -> Hota {
    combine_sequences(all)
}

/// Classes combined by averaging (`combine_classes_class_averaged`, §4.1): the counts summed,
/// every other field the mean of the classes' (over the non-empty ones with `ignore_empty`).
pub fn combine_classes_class_averaged(all: &[Hota], ignore_empty: bool) -> Hota {
    let used: Vec<&Hota> = all.iter().filter(|h| !ignore_empty || !h.is_empty()).collect();
    let n = used.len() as f64;
    // The scalar fields by `np.mean` of a list (pairwise); the per-α rows below by `np.mean(axis=0)`,
    // which adds the classes' rows in order.
    let mean = |f: fn(&Hota) -> f64| crate::eval::numeric::np_mean(&used.iter().map(|h| f(h)).collect::<Vec<_>>());
    let mut r = Hota::default();
    for a in 0..N_ALPHAS {
        r.hota_tp[a] = used.iter().map(|h| h.hota_tp[a]).sum();
        r.hota_fn[a] = used.iter().map(|h| h.hota_fn[a]).sum();
        r.hota_fp[a] = used.iter().map(|h| h.hota_fp[a]).sum();
        let m = |f: fn(&Hota) -> &[f64; N_ALPHAS]| used.iter().map(|h| f(h)[a]).sum::<f64>() / n;
        r.hota[a] = m(|h| &h.hota);
        r.deta[a] = m(|h| &h.deta);
        r.assa[a] = m(|h| &h.assa);
        r.detre[a] = m(|h| &h.detre);
        r.detpr[a] = m(|h| &h.detpr);
        r.assre[a] = m(|h| &h.assre);
        r.asspr[a] = m(|h| &h.asspr);
        r.loca[a] = m(|h| &h.loca);
        r.owta[a] = m(|h| &h.owta);
    }
    r.hota0 = mean(|h| h.hota0);
    r.loca0 = mean(|h| h.loca0);
    r.hotaloca0 = mean(|h| h.hotaloca0);
    r
}

/// The identity metrics (TrackEval's `Identity`): IDTP, IDFN, IDFP as counts, and the ratios.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Identity {
    pub idf1: f64,
    pub idr: f64,
    pub idp: f64,
    pub idtp: f64,
    pub idfn: f64,
    pub idfp: f64,
}

/// TrackEval's default similarity threshold of a match for the identity metrics (§5.1).
pub const IDENTITY_THRESHOLD: f64 = 0.5;

impl Identity {
    /// §5.3.
    fn final_fields(mut self) -> Self {
        self.idr = self.idtp / (self.idtp + self.idfn).max(1.0);
        self.idp = self.idtp / (self.idtp + self.idfp).max(1.0);
        self.idf1 = self.idtp / (self.idtp + 0.5 * self.idfp + 0.5 * self.idfn).max(1.0);
        self
    }

    fn is_empty(&self) -> bool {
        self.idtp + self.idfn + self.idfp <= EPS
    }
}

/// The identity metrics of one sequence (§5.2): the one-to-one assignment of GT ids to tracker
/// ids (or to nothing) that minimises IDFN + IDFP.
pub fn identity_sequence(s: &Sequence, threshold: f64) -> Identity {
    let (n_gt, n_tr) = (s.num_gt_dets(), s.num_tracker_dets());
    if n_tr == 0 {
        return Identity { idfn: n_gt as f64, ..Identity::default() };
    }
    if n_gt == 0 {
        return Identity { idfp: n_tr as f64, ..Identity::default() };
    }
    let (g, t) = (s.num_gt_ids, s.num_tracker_ids);
    let mut gt_count = vec![0.0; g];
    let mut tr_count = vec![0.0; t];
    // Per id pair (row-major), the frames it matches in; only pairs that do.
    let mut potential: std::collections::BTreeMap<(usize, usize), f64> = std::collections::BTreeMap::new();
    for f in &s.frames {
        for &(i, j, sim) in &f.pairs {
            if sim >= threshold {
                *potential.entry((f.gt_ids[i], f.tracker_ids[j])).or_insert(0.0) += 1.0;
            }
        }
        for &gi in &f.gt_ids {
            gt_count[gi] += 1.0;
        }
        for &tj in &f.tracker_ids {
            tr_count[tj] += 1.0;
        }
    }
    // §5.2: TrackEval solves (g + t)² matrices in which pairing g with t costs
    // gc + tc − 2·potential and leaving either unpaired gc or tc; so IDFN = Σgc − P and
    // IDFP = Σtc − P, with P the largest total potential of a one-to-one pairing, which every
    // optimal assignment shares (ties change which pairs, not the sums). P is found per
    // connected group of pairs with potential > 0.
    let best = max_total_potential(&potential, g, t);
    let idfn = gt_count.iter().sum::<f64>() - best;
    let idfp = tr_count.iter().sum::<f64>() - best;
    let idtp = gt_count.iter().sum::<f64>() - idfn;
    Identity { idtp, idfn, idfp, ..Identity::default() }.final_fields()
}

/// The largest Σ potential of a one-to-one pairing of GT ids (rows) with tracker ids (columns),
/// over each connected group of non-zero entries (whole numbers: exact in f64).
fn max_total_potential(potential: &std::collections::BTreeMap<(usize, usize), f64>, g: usize, t: usize) -> f64 {
    let pairs: Vec<(usize, usize, f64)> = potential.iter().map(|(&(i, j), &p)| (i, j, p)).collect();
    let f = Frame { gt_ids: (0..g).collect(), tracker_ids: (0..t).collect(), pairs };
    assign(&f, &|_, _, p| p).iter().map(|p| p.2).sum::<f64>()
}

/// The identity metrics over sequences, or classes by detection (§5.4): counts summed.
pub fn identity_combine(all: &[Identity]) -> Identity {
    let mut sum = IdentitySum::default();
    all.iter().for_each(|i| sum.push(i));
    sum.finish()
}

/// [`identity_combine`] one at a time, in order (see [`SequenceSum`]).
#[derive(Default)]
struct IdentitySum(Identity);

impl IdentitySum {
    fn push(&mut self, i: &Identity) {
        self.0.idtp += i.idtp;
        self.0.idfn += i.idfn;
        self.0.idfp += i.idfp;
    }

    fn finish(self) -> Identity {
        // `push` adds the counts only; the ratios follow from them.
        self.0.final_fields()
    }
}

/// Classes averaged (§5.4): counts summed, ratios the classes' mean.
pub fn identity_class_averaged(all: &[Identity], ignore_empty: bool) -> Identity {
    let used: Vec<&Identity> = all.iter().filter(|i| !ignore_empty || !i.is_empty()).collect();
    let sum = |f: fn(&Identity) -> f64| used.iter().map(|i| f(i)).sum::<f64>();
    // The ratios by `np.mean` (pairwise), the counts by Python's `sum` (in order).
    let mean = |f: fn(&Identity) -> f64| crate::eval::numeric::np_mean(&used.iter().map(|i| f(i)).collect::<Vec<_>>());
    Identity {
        idtp: sum(|i| i.idtp),
        idfn: sum(|i| i.idfn),
        idfp: sum(|i| i.idfp),
        idf1: mean(|i| i.idf1),
        idr: mean(|i| i.idr),
        idp: mean(|i| i.idp),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn seq(frames: Vec<(Vec<usize>, Vec<usize>, Vec<f64>)>) -> Sequence {
        let num_gt_ids = frames.iter().flat_map(|f| f.0.iter()).max().map_or(0, |m| m + 1);
        let num_tracker_ids = frames.iter().flat_map(|f| f.1.iter()).max().map_or(0, |m| m + 1);
        let frames = frames
            .into_iter()
            .map(|(gt_ids, tracker_ids, similarity)| Frame::dense(gt_ids, tracker_ids, &similarity))
            .collect();
        Sequence { num_gt_ids, num_tracker_ids, frames }
    }

    #[test]
    fn the_alphas_are_numpys_arange() {
        let a = alphas();
        assert_eq!((a[0], a[2], a[18]), (0.05, 0.15000000000000002, 0.9500000000000001));
    }

    #[test]
    fn a_perfect_track_scores_its_similarity_and_a_switch_halves_association() {
        // One GT track over 4 frames, tracked by one id at similarity 0.8: every α ≤ 0.8 is a
        // perfect match; above it nothing matches.
        let perfect = hota_sequence(&seq(vec![(vec![0], vec![0], vec![0.8]); 4]));
        assert_eq!((perfect.hota[0], perfect.deta[15], perfect.hota[16]), (1.0, 1.0, 0.0));
        assert!((perfect.loca[0] - 0.8).abs() < 1e-15);
        // The id switches halfway: AssA = (2·2/4 + 2·2/4) / 4 = 0.5 at every matched α.
        let switch = hota_sequence(&seq(vec![
            (vec![0], vec![0], vec![1.0]),
            (vec![0], vec![0], vec![1.0]),
            (vec![0], vec![1], vec![1.0]),
            (vec![0], vec![1], vec![1.0]),
        ]));
        assert_eq!((switch.deta[0], switch.assa[0]), (1.0, 0.5));
        assert_eq!(switch.hota[0], 0.5f64.sqrt());
        let id = identity_sequence(&seq(vec![(vec![0], vec![0], vec![1.0]), (vec![0], vec![1], vec![1.0])]), 0.5);
        assert_eq!((id.idtp, id.idfn, id.idfp), (1.0, 1.0, 1.0));
        assert_eq!(id.idf1, 0.5);
    }
}
