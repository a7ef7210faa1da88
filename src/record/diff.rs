//! Where two runs' outputs differ (`compare`): the difference itself, a pure function of the two
//! runs' written boxes, and its recording — count series, 3D markers and a text log naming the
//! differing writes.

use std::collections::HashMap;

use rerun::{Points3D, RecordingStream, Scalars, SeriesLines, TextLogLevel};

use super::layout::palette;
use super::run::{color, Result};
use super::view::View;
use crate::detections::{Class, DetRef};
use crate::tracker::OutputBox;

/// A written box's identity across runs: the detection it came from and its class.
fn identity(b: &OutputBox) -> (DetRef, Class) {
    (b.src, b.class)
}

/// How far apart (BEV centres, metres) two runs' boxes of a class may be and still be one
/// write, when a side is a results file (its boxes have no detection to be identified by).
pub const PAIR_GATE: f64 = 1.0;

/// Gives the boxes of `a` and `b` that are one write by position a shared identity: pairs of the
/// same class within [`PAIR_GATE`], nearest first, one to one; the others identities of their
/// own. For a side that is a results file, where no box names the detection it came from.
pub fn pair_by_position(frame: u32, a: &mut [OutputBox], b: &mut [OutputBox]) {
    let xy = |b: &OutputBox| [b.geom.translation[0], b.geom.translation[1]];
    let d = |x: &OutputBox, y: &OutputBox| crate::eval::numeric::hypot_distance(xy(x), xy(y));
    let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
    for (i, x) in a.iter().enumerate() {
        for (j, y) in b.iter().enumerate() {
            if x.class == y.class && d(x, y) <= PAIR_GATE {
                pairs.push((d(x, y), i, j));
            }
        }
    }
    pairs.sort_by(|p, q| p.0.total_cmp(&q.0).then((p.1, p.2).cmp(&(q.1, q.2))));
    // Unpaired boxes get identities from ranges no pair reaches (a frame has far fewer boxes).
    const A_ALONE: u32 = 1 << 30;
    const B_ALONE: u32 = 1 << 31;
    for (i, x) in a.iter_mut().enumerate() {
        x.src = DetRef { frame, index: A_ALONE + i as u32 };
    }
    for (j, y) in b.iter_mut().enumerate() {
        y.src = DetRef { frame, index: B_ALONE + j as u32 };
    }
    let (mut used_a, mut used_b) = (vec![false; a.len()], vec![false; b.len()]);
    let mut k = 0u32;
    for (_, i, j) in pairs {
        if !used_a[i] && !used_b[j] {
            (used_a[i], used_b[j]) = (true, true);
            a[i].src = DetRef { frame, index: k };
            b[j].src = DetRef { frame, index: k };
            k += 1;
        }
    }
}

/// Copies of both sides with the identities [`pair_by_position`] gives them.
fn paired_sides(frame: u32, sides: (&[OutputBox], &[OutputBox])) -> (Vec<OutputBox>, Vec<OutputBox>) {
    let (mut a, mut b) = (sides.0.to_vec(), sides.1.to_vec());
    pair_by_position(frame, &mut a, &mut b);
    (a, b)
}

/// How one frame's written boxes differ; indices into the two runs' box lists.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct FrameDiff {
    /// Boxes only run A writes (no box of B comes from the same detection and class).
    pub only_a: Vec<usize>,
    pub only_b: Vec<usize>,
    /// Boxes both write, but as continuations of different tracks: the two tracks' previous
    /// written boxes came from different detections (an ID switch, a fragment, a new track).
    pub linked_differently: Vec<(usize, usize)>,
}

/// The difference of two runs frame by frame; keeps, per run, each track's previous written
/// detection in the current scene.
#[derive(Default)]
pub struct Differ {
    prev_a: HashMap<u32, DetRef>,
    prev_b: HashMap<u32, DetRef>,
}

impl Differ {
    /// The difference of one frame; `first`: the frame starts a scene.
    pub fn frame(&mut self, first: bool, a: &[OutputBox], b: &[OutputBox]) -> FrameDiff {
        if first {
            self.prev_a.clear();
            self.prev_b.clear();
        }
        let ia: HashMap<_, usize> = a.iter().enumerate().map(|(i, x)| (identity(x), i)).collect();
        let ib: HashMap<_, usize> = b.iter().enumerate().map(|(i, x)| (identity(x), i)).collect();
        let d = FrameDiff {
            only_a: (0..a.len()).filter(|&i| !ib.contains_key(&identity(&a[i]))).collect(),
            only_b: (0..b.len()).filter(|&j| !ia.contains_key(&identity(&b[j]))).collect(),
            linked_differently: (0..a.len())
                .filter_map(|i| ib.get(&identity(&a[i])).map(|&j| (i, j)))
                .filter(|&(i, j)| self.prev_a.get(&a[i].id) != self.prev_b.get(&b[j].id))
                .collect(),
        };
        for x in a {
            self.prev_a.insert(x.id, x.src);
        }
        for x in b {
            self.prev_b.insert(x.id, x.src);
        }
        d
    }
}

/// The text rows of one frame's difference: frame, class and the ids on each side; boxes
/// paired `by_position` (see [`pair_by_position`]) rather than by their detection.
pub fn diff_rows(
    d: &FrameDiff,
    a: &[OutputBox],
    b: &[OutputBox],
    labels: (&str, &str),
    by_position: bool,
) -> Vec<String> {
    let (la, lb) = labels;
    let none = if by_position { "none within 1 m" } else { "none from this detection" };
    let same = if by_position { "same place" } else { "same detection" };
    let mut rows = Vec::new();
    for &i in &d.only_a {
        let x = &a[i];
        rows.push(format!("{}: only {la} writes T{} (c={:.3}); {lb}: {none}", x.class, x.id, x.score));
    }
    for &j in &d.only_b {
        let y = &b[j];
        rows.push(format!("{}: only {lb} writes T{} (c={:.3}); {la}: {none}", y.class, y.id, y.score));
    }
    for &(i, j) in &d.linked_differently {
        let (x, y) = (&a[i], &b[j]);
        rows.push(format!(
            "{}: linked differently: {la} T{} vs {lb} T{} ({same}, different tracks)",
            x.class, x.id, y.id
        ));
    }
    rows
}

/// Records the difference: `/diff/only_<run>`, `/diff/linked_differently`, `/diff/log` and the
/// markers `/<run>/world/differs`.
pub struct DiffRecorder {
    pub labels: (String, String),
    pub differ: Differ,
    /// Totals: boxes only A writes, only B writes, linked differently.
    pub totals: (usize, usize, usize),
    /// A side is a results file: boxes are one write by position ([`pair_by_position`]).
    pub by_position: bool,
    rows: Vec<(i64, f64, String)>,
}

impl DiffRecorder {
    pub fn new(a: &str, b: &str) -> Self {
        DiffRecorder {
            labels: (a.into(), b.into()),
            differ: Differ::default(),
            totals: (0, 0, 0),
            by_position: false,
            rows: Vec::new(),
        }
    }

    pub fn begin(&self, rec: &RecordingStream) -> Result<()> {
        let (a, b) = (&self.labels.0, &self.labels.1);
        for (l, c) in [(a, palette::ONLY_A), (b, palette::ONLY_B)] {
            rec.log_static(
                format!("diff/only_{l}"),
                &SeriesLines::new().with_names([format!("boxes only {l} writes")]).with_colors([c]),
            )?;
        }
        rec.log_static(
            "diff/linked_differently",
            &SeriesLines::new()
                .with_names(["boxes both write, continuing different tracks"])
                .with_colors([palette::LINKED]),
        )
    }

    /// One frame, after both runs' frames were logged (the time is set); `views`: each run's
    /// current world → recording transform.
    pub fn frame(
        &mut self,
        rec: &RecordingStream,
        at: (i64, f64),
        first: bool,
        sides: (&[OutputBox], &[OutputBox]),
        worlds: (String, String),
        views: (View, View),
    ) -> Result<()> {
        let paired;
        let (a, b) = match self.by_position {
            false => sides,
            true => {
                paired = paired_sides(at.0 as u32, sides);
                (paired.0.as_slice(), paired.1.as_slice())
            }
        };
        let d = self.differ.frame(first, a, b);
        self.totals.0 += d.only_a.len();
        self.totals.1 += d.only_b.len();
        self.totals.2 += d.linked_differently.len();
        for r in diff_rows(&d, a, b, (&self.labels.0, &self.labels.1), self.by_position) {
            self.rows.push((at.0, at.1, r));
        }
        rec.log("diff/linked_differently", &Scalars::single(d.linked_differently.len() as f64))?;
        let re_a: Vec<usize> = d.linked_differently.iter().map(|p| p.0).collect();
        let re_b: Vec<usize> = d.linked_differently.iter().map(|p| p.1).collect();
        let (la, lb) = (self.labels.0.clone(), self.labels.1.clone());
        markers(rec, worlds.0, &la, a, &d.only_a, &re_a, views.0, palette::ONLY_A)?;
        markers(rec, worlds.1, &lb, b, &d.only_b, &re_b, views.1, palette::ONLY_B)?;
        rec.log(format!("diff/only_{la}"), &Scalars::single(d.only_a.len() as f64))?;
        rec.log(format!("diff/only_{lb}"), &Scalars::single(d.only_b.len() as f64))
    }

    /// A frame before the recorded window: not logged, but it says which track each later box
    /// continues (a crop that starts at a switch must still see it as one).
    pub fn unrecorded(&mut self, frame: u32, first: bool, sides: (&[OutputBox], &[OutputBox])) {
        if self.by_position {
            let (a, b) = paired_sides(frame, sides);
            self.differ.frame(first, &a, &b);
        } else {
            self.differ.frame(first, sides.0, sides.1);
        }
    }

    /// Sends the text log of the differing writes.
    pub fn finish(&mut self, rec: &RecordingStream) -> Result<()> {
        let rows = std::mem::take(&mut self.rows);
        if rows.is_empty() {
            return Ok(());
        }
        let n = rows.len();
        rec.send_columns(
            "diff/log",
            [
                rerun::TimeColumn::new_sequence("frame", rows.iter().map(|r| r.0)),
                rerun::TimeColumn::new_timestamp_secs_since_epoch("time", rows.iter().map(|r| r.1)),
            ],
            rerun::TextLog::update_fields()
                .with_many_text(rows.into_iter().map(|r| r.2))
                .with_many_level(std::iter::repeat_n(TextLogLevel::INFO, n))
                .columns_of_unit_batches()?,
        )
    }
}

/// 1.5 m above each differing box: those only this run writes, and those linked differently.
#[allow(clippy::too_many_arguments)]
fn markers(
    rec: &RecordingStream,
    path: String,
    label: &str,
    boxes: &[OutputBox],
    only: &[usize],
    relinked: &[usize],
    o: View,
    only_color: rerun::Rgba32,
) -> Result<()> {
    let at = |&i: &usize| {
        let p = o.point64(boxes[i].geom.translation);
        [p[0] as f32, p[1] as f32, (p[2] + 1.5) as f32]
    };
    rec.log(
        path,
        &Points3D::new(only.iter().map(at).chain(relinked.iter().map(at)))
            .with_labels(
                only.iter()
                    .map(|&i| format!("only {label}: T{} c={:.2}", boxes[i].id, boxes[i].score))
                    .chain(relinked.iter().map(|&i| format!("T{} linked differently", boxes[i].id))),
            )
            .with_colors(only.iter().map(|_| color(only_color)).chain(relinked.iter().map(|_| color(palette::LINKED))))
            .with_radii([0.3]),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::detections::BoxGeom;

    fn bx(id: u32, frame: u32, det: u32) -> OutputBox {
        OutputBox {
            id,
            class: Class::Car,
            score: 0.5,
            geom: BoxGeom { translation: [0.0; 3], size: [1.0; 3], rotation: [1.0, 0.0, 0.0, 0.0], velocity: [0.0; 2] },
            src: DetRef { frame, index: det },
        }
    }

    #[test]
    fn the_same_writes_do_not_differ() {
        let mut d = Differ::default();
        let a = [bx(1, 0, 0), bx(2, 0, 1)];
        let b = [bx(7, 0, 0), bx(9, 0, 1)];
        assert_eq!(d.frame(true, &a, &b), FrameDiff::default());
        // Different ids on each side are fine as long as the tracks continue the same way.
        let a = [bx(1, 1, 1), bx(2, 1, 0)];
        let b = [bx(7, 1, 1), bx(9, 1, 0)];
        assert_eq!(d.frame(false, &a, &b), FrameDiff::default());
    }

    #[test]
    fn writes_of_one_side_only_and_tracks_linked_differently() {
        let mut d = Differ::default();
        let a = [bx(1, 0, 0), bx(2, 0, 1)];
        let b = [bx(7, 0, 0)];
        let f0 = d.frame(true, &a, &b);
        assert_eq!(f0.only_a, vec![1]);
        assert!(f0.only_b.is_empty());
        // Frame 1: A's T1 continues from detection 0, B's T7 is now on what A's T2 had.
        let a = [bx(1, 1, 0)];
        let b = [bx(7, 1, 0), bx(8, 1, 3)];
        let f1 = d.frame(false, &a, &b);
        assert!(f1.only_a.is_empty());
        assert_eq!(f1.only_b, vec![1]);
        assert!(f1.linked_differently.is_empty());
        // Frame 2: both write detection 5 of frame 2, but A's T1 came from (1, 0), B's T8 from (1, 3).
        let a = [bx(1, 2, 5)];
        let b = [bx(8, 2, 5)];
        let f2 = d.frame(false, &a, &b);
        assert_eq!(f2.linked_differently, vec![(0, 0)]);
        let rows = diff_rows(&f2, &a, &b, ("A", "B"), false);
        assert_eq!(rows, vec!["car: linked differently: A T1 vs B T8 (same detection, different tracks)".to_string()]);
        // A new scene forgets the previous links.
        let f3 = d.frame(true, &[bx(1, 3, 0)], &[bx(8, 3, 0)]);
        assert_eq!(f3, FrameDiff::default());
    }

    #[test]
    fn rows_name_class_and_ids_of_both_sides() {
        let d = FrameDiff { only_a: vec![0], only_b: vec![0], linked_differently: vec![] };
        let rows = diff_rows(&d, &[bx(3, 0, 0)], &[bx(4, 0, 1)], ("count-based", "cbmot"), false);
        assert_eq!(rows.len(), 2);
        assert!(rows[0].starts_with("car: only count-based writes T3"));
        assert!(rows[1].starts_with("car: only cbmot writes T4"));
    }

    fn at(id: u32, x: f64, class: Class) -> OutputBox {
        let mut b = bx(id, 0, 99);
        b.geom.translation = [x, 0.0, 0.0];
        b.class = class;
        b
    }

    #[test]
    fn boxes_are_paired_by_position_nearest_first_within_the_gate_and_class() {
        let mut a = [at(1, 0.0, Class::Car), at(2, 0.6, Class::Car), at(3, 5.0, Class::Car), at(4, 9.0, Class::Car)];
        let mut b = [at(7, 0.5, Class::Car), at(8, 5.9, Class::Car), at(9, 9.0, Class::Pedestrian)];
        pair_by_position(3, &mut a, &mut b);
        // T2–T7 (0.1 m) before T1–T7 (0.5 m); T3–T8 at 0.9 m; T4 and the pedestrian T9 stay apart.
        assert_eq!(a[1].src, b[0].src);
        assert_eq!(a[2].src, b[1].src);
        let all: std::collections::HashSet<DetRef> = a.iter().chain(&b).map(|x| x.src).collect();
        assert_eq!(all.len(), 5, "two pairs and three alone");
        let d = Differ::default().frame(true, &a, &b);
        assert_eq!((d.only_a, d.only_b), (vec![0, 3], vec![2]));
    }
}
