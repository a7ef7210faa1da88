//! A CLEAR-MOT accumulator with py-motmetrics' (1.4.0) matching rules, shared by the nuScenes
//! and KITTI evaluations: keep previous pairings, then an assignment that maximises the number of
//! matches and then minimises the total distance, then misses and false positives.

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

use crate::assignment::linear_sum_assignment;

/// What happened to a GT object or a hypothesis in a frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum EventKind {
    Match,
    Switch,
    Miss,
    Fp,
}

/// One event: `o` / `h` are indices into the frame's GT and hypothesis lists.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Event {
    pub kind: EventKind,
    pub o: Option<usize>,
    pub h: Option<usize>,
    pub d: f64,
    /// For a switch: the hypothesis id the object was paired with before.
    pub prev_hid: Option<u32>,
}

/// Accumulator state of one sequence (scene): the last hypothesis each object was paired with,
/// plus scratch space reused from frame to frame (the evaluation runs millions of frames).
///
#[derive(Default, Debug, Clone)]
pub struct Accumulator {
    /// By object id: the last hypothesis id it was paired with.
    last: HashMap<u32, u32, BuildHasherDefault<IdHasher>>,
    scratch: Scratch,
    /// Whether the last frame needed the assignment solver (its ties depend on every column).
    pub used_solver: bool,
}

/// A multiplicative hash for integer ids (FxHash's constant): the std SipHash showed up in
/// profiles of the evaluation, and ids are not attacker-controlled keys.
#[derive(Default, Clone, Copy)]
pub struct IdHasher(u64);

impl Hasher for IdHasher {
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u64(u64::from(b));
        }
    }
    fn write_u32(&mut self, n: u32) {
        self.write_u64(u64::from(n));
    }
    fn write_u64(&mut self, n: u64) {
        self.0 = (self.0.rotate_left(5) ^ n).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }
    fn finish(&self) -> u64 {
        self.0
    }
}

#[derive(Default, Debug, Clone)]
struct Scratch {
    used_o: Vec<bool>,
    used_h: Vec<bool>,
    row_start: Vec<usize>,
    by_id: Vec<(u32, usize)>,
    rest: Vec<(usize, usize, f64)>,
    comp: Components,
    pairs: Vec<(usize, usize, f64)>,
    costs: Vec<f64>,
    valid: Vec<f64>,
}

fn reset<T: Clone>(v: &mut Vec<T>, n: usize, x: T) {
    v.clear();
    v.resize(n, x);
}

impl Accumulator {
    pub fn new() -> Self {
        Self::default()
    }

    /// Forgets the pairings (a new sequence), keeping the scratch space.
    pub fn clear(&mut self) {
        self.last.clear();
    }

    /// The hypothesis `o` was last paired with.
    pub fn last_pairing(&self, o: u32) -> Option<u32> {
        self.last.get(&o).copied()
    }

    /// Records that `o` was paired with `h` (replaying a frame whose events are known).
    pub fn set_pairing(&mut self, o: u32, h: u32) {
        self.last.insert(o, h);
    }

    /// One frame. `dist` is row-major `oids.len() × hids.len()`; NaN marks pairs that cannot match.
    /// Events come in motmetrics' order: kept pairings, assigned pairs, misses, false positives.
    pub fn update(&mut self, oids: &[u32], hids: &[u32], dist: &[f64], events: &mut Vec<Event>) {
        let m = hids.len();
        let edges: Vec<(usize, usize, f64)> = (0..oids.len())
            .flat_map(|i| (0..m).map(move |j| (i, j)))
            .filter_map(|(i, j)| dist.get(i * m + j).filter(|d| d.is_finite()).map(|&d| (i, j, d)))
            .collect();
        self.update_sparse(oids, hids, &edges, events);
    }

    /// One frame given only its matchable pairs `(object, hypothesis, distance)`, sorted by
    /// object then hypothesis. Same result as [`Accumulator::update`] on the dense matrix.
    pub fn update_sparse(
        &mut self,
        oids: &[u32],
        hids: &[u32],
        edges: &[(usize, usize, f64)],
        events: &mut Vec<Event>,
    ) {
        let (n, m) = (oids.len(), hids.len());
        self.used_solver = false;
        let mut sc = std::mem::take(&mut self.scratch);
        reset(&mut sc.used_o, n, false);
        reset(&mut sc.used_h, m, false);
        if n > 0 && m > 0 {
            // Row ranges into `edges`.
            reset(&mut sc.row_start, n + 1, 0);
            for &(i, _, _) in edges {
                sc.row_start[i + 1] += 1;
            }
            for i in 0..n {
                sc.row_start[i + 1] += sc.row_start[i];
            }
            // 1. Re-establish previous pairings: the first unused hypothesis with the same id.
            sc.by_id.clear();
            for i in 0..n {
                let Some(hprev) = self.last_pairing(oids[i]) else { continue };
                if sc.by_id.is_empty() {
                    // (id, position), sorted: the positions of one id in list order.
                    sc.by_id.extend(hids.iter().enumerate().map(|(j, &id)| (id, j)));
                    sc.by_id.sort_unstable();
                }
                let k0 = sc.by_id.partition_point(|e| e.0 < hprev);
                let found = sc.by_id[k0..].iter().take_while(|e| e.0 == hprev).map(|e| e.1).find(|&j| !sc.used_h[j]);
                let Some(j) = found else { continue };
                let row = &edges[sc.row_start[i]..sc.row_start[i + 1]];
                if let Some(d) = row.iter().find(|e| e.1 == j).map(|e| e.2) {
                    sc.used_o[i] = true;
                    sc.used_h[j] = true;
                    events.push(Event { kind: EventKind::Match, o: Some(i), h: Some(j), d, prev_hid: None });
                }
            }
            // 2. Assignment on the rest.
            sc.rest.clear();
            sc.rest.extend(edges.iter().copied().filter(|e| !sc.used_o[e.0] && !sc.used_h[e.1]));
            // The assignment maximises the number of matches, then minimises their summed
            // distance. When that optimum is unique, any exact method finds what the devkit's
            // solver finds: per connected component of the matchable pairs, a single pair, or a
            // star (one object or one hypothesis) whose nearest partner is clearly nearest
            // (margin far above the solver's round-off), is its component's unique optimum.
            // Otherwise run the solver on motmetrics' full matrix, whose finite stand-in for
            // missing edges decides ties as the devkit's run does.
            sc.pairs.clear();
            if !sc.rest.is_empty() && !unique_optimum(n, m, &sc.rest, &mut sc.comp, &mut sc.pairs) {
                sc.pairs.clear();
                self.used_solver = true;
                let mx = sc.rest.iter().map(|e| e.2.abs()).fold(0.0f64, f64::max);
                let big = 2.0 * (n.min(m) as f64) * (mx + 1.0) + 1.0;
                reset(&mut sc.costs, n * m, big);
                reset(&mut sc.valid, n * m, f64::NAN);
                for &(i, j, d) in &sc.rest {
                    sc.costs[i * m + j] = d;
                    sc.valid[i * m + j] = d;
                }
                let valid = &sc.valid;
                sc.pairs.extend(
                    linear_sum_assignment(&sc.costs, n, m)
                        .into_iter()
                        .filter(|&(i, j)| valid[i * m + j].is_finite())
                        .map(|(i, j)| (i, j, valid[i * m + j])),
                );
            }
            for &(i, j, d) in &sc.pairs {
                let (o, h) = (oids[i], hids[j]);
                let prev = self.last_pairing(o);
                let kind = if prev.is_some_and(|p| p != h) { EventKind::Switch } else { EventKind::Match };
                sc.used_o[i] = true;
                sc.used_h[j] = true;
                events.push(Event {
                    kind,
                    o: Some(i),
                    h: Some(j),
                    d,
                    prev_hid: if kind == EventKind::Switch { prev } else { None },
                });
                self.last.insert(o, h);
            }
        }
        for (i, u) in sc.used_o.iter().enumerate() {
            if !u {
                events.push(Event { kind: EventKind::Miss, o: Some(i), h: None, d: f64::NAN, prev_hid: None });
            }
        }
        for (j, u) in sc.used_h.iter().enumerate() {
            if !u {
                events.push(Event { kind: EventKind::Fp, o: None, h: Some(j), d: f64::NAN, prev_hid: None });
            }
        }
        self.scratch = sc;
    }
}

/// Scratch space of [`unique_optimum`].
#[derive(Default, Debug, Clone)]
struct Components {
    parent: Vec<usize>,
    /// Per root: (edges, distinct objects, distinct hypotheses) — counted on the fly.
    edges: Vec<u32>,
    objs: Vec<u32>,
    hyps: Vec<u32>,
    deg_o: Vec<u32>,
    deg_h: Vec<u32>,
    /// Per root: the best edge so far and the runner-up distance.
    best: Vec<(usize, f64, f64)>,
}

fn find(parent: &mut [usize], mut x: usize) -> usize {
    while parent[x] != x {
        parent[x] = parent[parent[x]];
        x = parent[x];
    }
    x
}

/// Distances closer than this are treated as a possible tie (the solver's sums of duals and
/// metre-scale distances carry round-off of order 1e-14).
const TIE_MARGIN: f64 = 1e-9;

/// Writes the assignment of `edges` (sorted by object) into `pairs`, sorted by object, when
/// every connected component is a single pair or a star with a clear nearest pair; returns
/// false (and leaves `pairs` unspecified) when some component needs the solver.
fn unique_optimum(
    n: usize,
    m: usize,
    edges: &[(usize, usize, f64)],
    c: &mut Components,
    pairs: &mut Vec<(usize, usize, f64)>,
) -> bool {
    let nodes = n + m;
    c.parent.clear();
    c.parent.extend(0..nodes);
    reset(&mut c.deg_o, n, 0);
    reset(&mut c.deg_h, m, 0);
    for &(i, j, _) in edges {
        c.deg_o[i] += 1;
        c.deg_h[j] += 1;
        let (a, b) = (find(&mut c.parent, i), find(&mut c.parent, n + j));
        if a != b {
            c.parent[a] = b;
        }
    }
    reset(&mut c.edges, nodes, 0);
    reset(&mut c.objs, nodes, 0);
    reset(&mut c.hyps, nodes, 0);
    reset(&mut c.best, nodes, (usize::MAX, f64::INFINITY, f64::INFINITY));
    for (k, &(i, _, d)) in edges.iter().enumerate() {
        let r = find(&mut c.parent, i);
        c.edges[r] += 1;
        let b = &mut c.best[r];
        if d < b.1 {
            *b = (k, d, b.1);
        } else if d < b.2 {
            b.2 = d;
        }
    }
    for i in 0..n {
        if c.deg_o[i] > 0 {
            let r = find(&mut c.parent, i);
            c.objs[r] += 1;
        }
    }
    for j in 0..m {
        if c.deg_h[j] > 0 {
            let r = find(&mut c.parent, n + j);
            c.hyps[r] += 1;
        }
    }
    for r in 0..nodes {
        if c.edges[r] == 0 {
            continue;
        }
        let star = c.objs[r] == 1 || c.hyps[r] == 1;
        let (k, d1, d2) = c.best[r];
        if !star || (c.edges[r] > 1 && d2 - d1 <= TIE_MARGIN) {
            return false;
        }
        pairs.push(edges[k]);
    }
    pairs.sort_unstable_by_key(|p| p.0);
    true
}

/// Per-GT-track statistics for MT, ML, FRAG, TID and LGD (devkit definitions).
#[derive(Clone, Copy, Debug, Default)]
pub struct TrackStats {
    pub events: u32,
    pub tracked: u32,
    pub first_frame: u32,
    pub first_tracked: Option<u32>,
    pub last_frame: u32,
    pub frag: u32,
    miss_since_tracked: bool,
    cur_gap: u32,
    pub longest_gap: u32,
}

impl TrackStats {
    /// Records the object's event in frame `f` (frames of one object arrive in increasing order).
    pub fn record(&mut self, f: u32, tracked: bool) {
        if self.events == 0 {
            self.first_frame = f;
        } else {
            // Frames without an event for this object count as a gap (none occur for
            // interpolated nuScenes GT, but the rule is the devkit's).
            self.cur_gap += f - self.last_frame - 1;
        }
        self.events += 1;
        self.last_frame = f;
        if tracked {
            if self.first_tracked.is_some() && self.miss_since_tracked {
                self.frag += 1;
            }
            self.first_tracked.get_or_insert(f);
            self.miss_since_tracked = false;
            self.tracked += 1;
            self.longest_gap = self.longest_gap.max(self.cur_gap);
            self.cur_gap = 0;
        } else {
            if self.first_tracked.is_some() {
                self.miss_since_tracked = true;
            }
            self.cur_gap += 1;
        }
    }

    /// Longest run of frames without a match, leading and trailing runs included.
    pub fn lgd_frames(&self) -> u32 {
        self.longest_gap.max(self.cur_gap)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn kinds(ev: &[Event]) -> Vec<EventKind> {
        ev.iter().map(|e| e.kind).collect()
    }

    fn d2(g: &[[f64; 2]], p: &[[f64; 2]]) -> Vec<f64> {
        let mut out = Vec::new();
        for a in g {
            for b in p {
                let d = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
                out.push(if d < 2.0 { d } else { f64::NAN });
            }
        }
        out
    }

    #[test]
    fn w1_most_matches_beat_the_closest_pair() {
        let mut acc = Accumulator::new();
        let mut ev = Vec::new();
        let d = d2(&[[0.0, 0.0], [1.9, 0.6]], &[[0.1, 0.0], [-1.0, 1.62]]);
        acc.update(&[1, 2], &[10, 11], &d, &mut ev);
        let pairs: Vec<(usize, usize)> =
            ev.iter().filter(|e| e.kind == EventKind::Match).map(|e| (e.o.unwrap(), e.h.unwrap())).collect();
        assert_eq!(pairs.len(), 2);
        assert!(pairs.contains(&(0, 1)) && pairs.contains(&(1, 0)));
    }

    #[test]
    fn w2_previous_pairing_is_kept() {
        let mut acc = Accumulator::new();
        let mut ev = Vec::new();
        acc.update(&[1], &[10], &d2(&[[0.0, 0.0]], &[[0.5, 0.0]]), &mut ev);
        ev.clear();
        acc.update(&[1], &[10, 11], &d2(&[[0.0, 0.0]], &[[1.9, 0.0], [0.0, 0.0]]), &mut ev);
        assert_eq!(kinds(&ev), vec![EventKind::Match, EventKind::Fp]);
        assert_eq!(ev[0].h, Some(0));
    }

    #[test]
    fn w3_w4_switches_and_misses() {
        let mut acc = Accumulator::new();
        let mut all = Vec::new();
        for h in [10, 11, 10, 10] {
            let mut ev = Vec::new();
            acc.update(&[1], &[h], &[0.0], &mut ev);
            all.extend(kinds(&ev));
        }
        use EventKind::*;
        assert_eq!(all, vec![Match, Switch, Switch, Match]);

        let mut acc = Accumulator::new();
        let mut all = Vec::new();
        let mut st = TrackStats::default();
        for (f, h) in [(0u32, Some(10)), (1, None), (2, Some(11))] {
            let mut ev = Vec::new();
            match h {
                Some(h) => acc.update(&[1], &[h], &[0.0], &mut ev),
                None => acc.update(&[1], &[], &[], &mut ev),
            }
            st.record(f, ev[0].kind != Miss);
            all.extend(kinds(&ev));
        }
        assert_eq!(all, vec![Match, Miss, Switch]);
        assert_eq!((st.frag, st.lgd_frames(), st.first_tracked), (1, 1, Some(0)));
    }
}
