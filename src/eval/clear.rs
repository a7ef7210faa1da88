//! A CLEAR-MOT accumulator with py-motmetrics' (1.4.0) matching rules, shared by the nuScenes
//! and KITTI evaluations: keep previous pairings, then an assignment that maximises the number of
//! matches and then minimises the total distance, then misses and false positives.

use std::collections::HashMap;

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

/// Accumulator state of one sequence (scene): the last hypothesis each object was paired with.
#[derive(Default, Debug, Clone)]
pub struct Accumulator {
    last: HashMap<u32, u32>,
}

impl Accumulator {
    pub fn new() -> Self {
        Self::default()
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
        let mut used_o = vec![false; n];
        let mut used_h = vec![false; m];
        if n > 0 && m > 0 {
            // Row ranges into `edges`.
            let mut row_start = vec![0usize; n + 1];
            for &(i, _, _) in edges {
                row_start[i + 1] += 1;
            }
            for i in 0..n {
                row_start[i + 1] += row_start[i];
            }
            let edge =
                |i: usize, j: usize| edges[row_start[i]..row_start[i + 1]].iter().find(|e| e.1 == j).map(|e| e.2);
            // 1. Re-establish previous pairings: the first unused hypothesis with the same id.
            let mut by_id: Option<HashMap<u32, Vec<usize>>> = None;
            for i in 0..n {
                let Some(&hprev) = self.last.get(&oids[i]) else { continue };
                let idx = by_id.get_or_insert_with(|| {
                    let mut h: HashMap<u32, Vec<usize>> = HashMap::new();
                    for (j, &id) in hids.iter().enumerate() {
                        h.entry(id).or_default().push(j);
                    }
                    h
                });
                let Some(j) = idx.get(&hprev).and_then(|js| js.iter().copied().find(|&j| !used_h[j])) else { continue };
                if let Some(d) = edge(i, j) {
                    used_o[i] = true;
                    used_h[j] = true;
                    events.push(Event { kind: EventKind::Match, o: Some(i), h: Some(j), d, prev_hid: None });
                }
            }
            // 2. Assignment on the rest.
            let rest: Vec<(usize, usize, f64)> =
                edges.iter().copied().filter(|e| !used_o[e.0] && !used_h[e.1]).collect();
            let mut deg_o = vec![0u32; n];
            let mut deg_h = vec![0u32; m];
            for &(i, j, _) in &rest {
                deg_o[i] += 1;
                deg_h[j] += 1;
            }
            // When every object and hypothesis has at most one matchable partner, the optimum
            // is exactly those pairs (they are disjoint, and each is its row's only option), so
            // the solver is not needed; otherwise run it on motmetrics' full matrix, whose
            // finite stand-in for missing edges decides ties as the devkit's run does.
            let pairs: Vec<(usize, usize, f64)> = if rest.is_empty() {
                Vec::new()
            } else if deg_o.iter().all(|&k| k <= 1) && deg_h.iter().all(|&k| k <= 1) {
                rest
            } else {
                let mx = rest.iter().map(|e| e.2.abs()).fold(0.0f64, f64::max);
                let big = 2.0 * (n.min(m) as f64) * (mx + 1.0) + 1.0;
                let mut costs = vec![big; n * m];
                let mut valid = vec![f64::NAN; n * m];
                for &(i, j, d) in &rest {
                    costs[i * m + j] = d;
                    valid[i * m + j] = d;
                }
                linear_sum_assignment(&costs, n, m)
                    .into_iter()
                    .filter(|&(i, j)| valid[i * m + j].is_finite())
                    .map(|(i, j)| (i, j, valid[i * m + j]))
                    .collect()
            };
            for (i, j, d) in pairs {
                let (o, h) = (oids[i], hids[j]);
                let prev = self.last.get(&o).copied();
                let kind = if prev.is_some_and(|p| p != h) { EventKind::Switch } else { EventKind::Match };
                used_o[i] = true;
                used_h[j] = true;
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
        for (i, u) in used_o.iter().enumerate() {
            if !u {
                events.push(Event { kind: EventKind::Miss, o: Some(i), h: None, d: f64::NAN, prev_hid: None });
            }
        }
        for (j, u) in used_h.iter().enumerate() {
            if !u {
                events.push(Event { kind: EventKind::Fp, o: None, h: Some(j), d: f64::NAN, prev_hid: None });
            }
        }
    }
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
