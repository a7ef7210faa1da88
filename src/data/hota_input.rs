//! The HOTA input file (docs/spec/hota.md §7): per class, each sequence's frames as GT and
//! tracker ids and their similarities. `cbmot eval --hota-input` writes it from an evaluation;
//! `cbmot hota` reads it, from cbmot or from anyone who computed their own similarities, and
//! refuses what TrackEval would silently misread (an id past the sequence's count, an id twice
//! in a frame, a similarity outside [0, 1], a pair twice).

use std::collections::HashSet;
use std::path::Path;

use serde::Deserialize;

use super::error::{Error, Result};
use super::read::{parse_json, read_input, Kind};
use crate::eval::hota::{Frame, Sequence, IDENTITY_THRESHOLD};

/// The most id pairs of one sequence, GT ids × tracker ids: HOTA's and Identity's counts are
/// dense over them (TrackEval's are too), 16 bytes a pair, so this bounds them at 0.8 GB.
pub const MAX_ID_PAIRS: u64 = 50_000_000;

/// A whole input: the similarity's name, the identity threshold and the classes.
#[derive(Clone, Debug, PartialEq)]
pub struct HotaInput {
    pub similarity: Option<String>,
    pub identity_threshold: f64,
    pub classes: Vec<InputClass>,
}

/// One class: its name, the score threshold its boxes were taken at (when the file says it),
/// KITTI's IoU threshold of the row, and the named sequences.
#[derive(Clone, Debug, PartialEq)]
pub struct InputClass {
    pub class: String,
    pub threshold: Option<f64>,
    pub iou_threshold: Option<f64>,
    pub sequences: Vec<(String, Sequence)>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileDoc {
    #[serde(default)]
    similarity: Option<String>,
    #[serde(default)]
    identity_threshold: Option<f64>,
    classes: Vec<ClassDoc>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ClassDoc {
    class: String,
    #[serde(default)]
    threshold: Option<f64>,
    #[serde(default)]
    iou_threshold: Option<f64>,
    sequences: Vec<SequenceDoc>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SequenceDoc {
    #[serde(default)]
    name: Option<String>,
    #[serde(default)]
    num_gt_ids: Option<u64>,
    #[serde(default)]
    num_tracker_ids: Option<u64>,
    frames: Vec<FrameDoc>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FrameDoc {
    gt_ids: Vec<u64>,
    tracker_ids: Vec<u64>,
    /// The non-zero similarities: `[gt index, tracker index, similarity]` into the two lists.
    #[serde(default)]
    pairs: Option<Vec<(u64, u64, f64)>>,
    /// Or the whole matrix, row-major GT × tracker, as TrackEval holds it.
    #[serde(default)]
    similarity: Option<Vec<f64>>,
}

/// Reads and checks a HOTA input file.
pub fn read(path: &Path) -> Result<HotaInput> {
    parse(path, &read_input(path, Kind::Json)?)
}

/// Checks a HOTA input given as bytes (the Python package's dict); `path` names it in errors.
pub fn parse(path: &Path, bytes: &[u8]) -> Result<HotaInput> {
    of_doc(path, parse_json(path, bytes)?)
}

fn of_doc(path: &Path, doc: FileDoc) -> Result<HotaInput> {
    let identity_threshold = doc.identity_threshold.unwrap_or(IDENTITY_THRESHOLD);
    if !(0.0..=1.0).contains(&identity_threshold) {
        return Err(Error::field(
            path,
            "the file",
            "identity_threshold",
            format!("{identity_threshold} is not in [0, 1]"),
        ));
    }
    if doc.classes.is_empty() {
        return Err(Error::field(path, "the file", "classes", "no class to evaluate"));
    }
    let mut names = HashSet::new();
    let mut classes = Vec::with_capacity(doc.classes.len());
    for (c, class) in doc.classes.into_iter().enumerate() {
        let at = format!("classes[{c}]");
        // KITTI's rows repeat a class at each IoU threshold.
        if !names.insert((class.class.clone(), class.iou_threshold.map(f64::to_bits))) {
            let msg = format!("{:?} is given twice (each class once, or once per `iou_threshold`)", class.class);
            return Err(Error::field(path, at, "class", msg));
        }
        classes.push(class_of(path, &at, class)?);
    }
    Ok(HotaInput { similarity: doc.similarity, identity_threshold, classes })
}

fn class_of(path: &Path, at: &str, c: ClassDoc) -> Result<InputClass> {
    let at = format!("{at} ({})", c.class);
    for (field, v) in [("threshold", c.threshold), ("iou_threshold", c.iou_threshold)] {
        if v.is_some_and(|v| !v.is_finite()) {
            return Err(Error::field(path, &at, field, "is not a finite number"));
        }
    }
    if c.sequences.is_empty() {
        return Err(Error::field(path, at, "sequences", "no sequence (a class is evaluated on at least one)"));
    }
    let mut names = HashSet::new();
    let mut sequences = Vec::with_capacity(c.sequences.len());
    for (k, s) in c.sequences.into_iter().enumerate() {
        let name = s.name.clone().unwrap_or_else(|| format!("sequence {k}"));
        let at = format!("{at}, sequences[{k}]");
        if !names.insert(name.clone()) {
            return Err(Error::field(path, at, "name", format!("{name:?} is given twice in the class")));
        }
        sequences.push((name, sequence_of(path, &at, s)?));
    }
    Ok(InputClass { class: c.class, threshold: c.threshold, iou_threshold: c.iou_threshold, sequences })
}

/// One sequence: ids below the counts (the counts are the ids' largest + 1 when not given),
/// and within [`MAX_ID_PAIRS`].
fn sequence_of(path: &Path, at: &str, s: SequenceDoc) -> Result<Sequence> {
    let used = |side: fn(&FrameDoc) -> &Vec<u64>| -> u64 {
        s.frames.iter().flat_map(|f| side(f).iter()).max().map_or(0, |m| m.saturating_add(1))
    };
    let (used_gt, used_tr) = (used(|f| &f.gt_ids), used(|f| &f.tracker_ids));
    let mut counts = [0usize; 2];
    for (k, (field, given, used)) in
        [("num_gt_ids", s.num_gt_ids, used_gt), ("num_tracker_ids", s.num_tracker_ids, used_tr)].into_iter().enumerate()
    {
        let n = given.unwrap_or(used);
        if n < used {
            let ids = if k == 0 { "gt_ids" } else { "tracker_ids" };
            return Err(Error::field(
                path,
                at,
                field,
                format!("{n}, but {ids} holds id {} (ids are 0 .. count − 1)", used - 1),
            ));
        }
        counts[k] = usize::try_from(n).unwrap_or(usize::MAX);
    }
    let pairs = (counts[0] as u64).saturating_mul(counts[1] as u64);
    if pairs > MAX_ID_PAIRS {
        return Err(Error::field(
            path,
            at,
            "num_gt_ids",
            format!(
                "{} GT ids × {} tracker ids = {pairs} id pairs, over the {MAX_ID_PAIRS} HOTA's dense counts are \
                 bounded to (one sequence per scene and class keeps them small)",
                counts[0], counts[1]
            ),
        ));
    }
    let frames = s.frames.into_iter().enumerate().map(|(k, f)| frame_of(path, &format!("{at}, frames[{k}]"), f));
    Ok(Sequence { num_gt_ids: counts[0], num_tracker_ids: counts[1], frames: frames.collect::<Result<_>>()? })
}

/// One frame: each id once, the similarities in [0, 1], each pair once; the pairs in
/// row-major order as [`Frame`] holds them, zeros left out.
fn frame_of(path: &Path, at: &str, f: FrameDoc) -> Result<Frame> {
    for (field, ids) in [("gt_ids", &f.gt_ids), ("tracker_ids", &f.tracker_ids)] {
        let mut seen = HashSet::with_capacity(ids.len());
        if let Some(id) = ids.iter().find(|&&id| !seen.insert(id)) {
            return Err(Error::field(
                path,
                at,
                field,
                format!("id {id} is given twice (an id is present once in a frame)"),
            ));
        }
    }
    let (ng, nt) = (f.gt_ids.len(), f.tracker_ids.len());
    let in_range = |field: &str, v: f64| -> Result<()> {
        if (0.0..=1.0).contains(&v) {
            Ok(())
        } else {
            Err(Error::field(path, at, field, format!("similarity {v} is not in [0, 1]")))
        }
    };
    let mut pairs = match (f.pairs, f.similarity) {
        (Some(_), Some(_)) => {
            return Err(Error::field(path, at, "similarity", "given with `pairs`: give one of them"));
        }
        (None, None) => return Err(Error::field(path, at, "pairs", "missing (or `similarity`, the whole matrix)")),
        (None, Some(m)) => {
            if m.len() as u64 != ng as u64 * nt as u64 {
                return Err(Error::field(
                    path,
                    at,
                    "similarity",
                    format!("{} values for {ng} GT × {nt} tracker ids (row-major, {} values)", m.len(), ng * nt),
                ));
            }
            for (k, &v) in m.iter().enumerate() {
                in_range(&format!("similarity[{k}]"), v)?;
            }
            return Ok(Frame::dense(to_usize(f.gt_ids), to_usize(f.tracker_ids), &m));
        }
        (Some(p), None) => p,
    };
    let mut seen = HashSet::with_capacity(pairs.len());
    for (k, &(i, j, v)) in pairs.iter().enumerate() {
        let field = format!("pairs[{k}]");
        if i >= ng as u64 || j >= nt as u64 {
            let msg =
                format!("[{i}, {j}] is not a pair of the frame's {ng} GT and {nt} tracker ids (indices into them)");
            return Err(Error::field(path, at, &field, msg));
        }
        in_range(&field, v)?;
        if !seen.insert((i, j)) {
            return Err(Error::field(path, at, &field, format!("[{i}, {j}] is given twice")));
        }
    }
    pairs.retain(|p| p.2 != 0.0);
    pairs.sort_by_key(|p| (p.0, p.1));
    let pairs = pairs.into_iter().map(|(i, j, v)| (i as usize, j as usize, v)).collect();
    Ok(Frame { gt_ids: to_usize(f.gt_ids), tracker_ids: to_usize(f.tracker_ids), pairs })
}

/// Ids checked against the sequence's counts, which fit a usize.
fn to_usize(ids: Vec<u64>) -> Vec<usize> {
    ids.into_iter().map(|i| i as usize).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parsed(text: &str) -> Result<HotaInput> {
        let p = Path::new("h.json");
        of_doc(p, parse_json(p, text.as_bytes())?)
    }

    fn one_frame(frame: &str) -> String {
        format!(r#"{{"classes": [{{"class": "car", "sequences": [{{"frames": [{frame}]}}]}}]}}"#)
    }

    #[test]
    fn pairs_and_dense_matrices_give_one_frame() {
        let a = parsed(&one_frame(r#"{"gt_ids": [1, 0], "tracker_ids": [0], "pairs": [[1, 0, 0.5], [0, 0, 0.25]]}"#));
        let b = parsed(&one_frame(r#"{"gt_ids": [1, 0], "tracker_ids": [0], "similarity": [0.25, 0.5]}"#));
        let (a, b) = (a.unwrap(), b.unwrap());
        assert_eq!(a, b);
        let s = &a.classes[0].sequences[0];
        assert_eq!(s.0, "sequence 0");
        assert_eq!((s.1.num_gt_ids, s.1.num_tracker_ids), (2, 1), "counts from the largest ids");
        assert_eq!(s.1.frames[0].pairs, vec![(0, 0, 0.25), (1, 0, 0.5)], "row-major");
        assert_eq!(a.identity_threshold, IDENTITY_THRESHOLD);
    }

    #[test]
    fn what_trackeval_would_misread_is_refused_at_its_field() {
        let err = |t: &str| parsed(t).unwrap_err().to_string();
        let cases = [
            (one_frame(r#"{"gt_ids": [0, 0], "tracker_ids": [], "pairs": []}"#), "field `gt_ids`: id 0 is given twice"),
            (one_frame(r#"{"gt_ids": [0], "tracker_ids": [0], "pairs": [[0, 1, 0.5]]}"#), "field `pairs[0]`: [0, 1] is not a pair"),
            (one_frame(r#"{"gt_ids": [0], "tracker_ids": [0], "pairs": [[0, 0, 1.5]]}"#), "similarity 1.5 is not in [0, 1]"),
            (
                one_frame(r#"{"gt_ids": [0], "tracker_ids": [0], "pairs": [[0, 0, 0.5], [0, 0, 0.5]]}"#),
                "field `pairs[1]`: [0, 0] is given twice",
            ),
            (one_frame(r#"{"gt_ids": [0], "tracker_ids": [0, 1], "similarity": [0.5]}"#), "1 values for 1 GT × 2 tracker ids"),
            (one_frame(r#"{"gt_ids": [0], "tracker_ids": [0]}"#), "field `pairs`: missing"),
            (
                one_frame(r#"{"gt_ids": [0], "tracker_ids": [0], "pairs": [], "similarity": [0]}"#),
                "give one of them",
            ),
            (
                r#"{"classes": [{"class": "car", "sequences": [{"num_gt_ids": 1, "frames": [{"gt_ids": [3], "tracker_ids": [], "pairs": []}]}]}]}"#.into(),
                "classes[0] (car), sequences[0], field `num_gt_ids`: 1, but gt_ids holds id 3",
            ),
            (
                r#"{"classes": [{"class": "car", "sequences": [{"num_gt_ids": 100000, "num_tracker_ids": 100000, "frames": []}]}]}"#.into(),
                "10000000000 id pairs",
            ),
            (r#"{"classes": []}"#.into(), "no class"),
            (r#"{"classes": [{"class": "car", "sequences": []}]}"#.into(), "no sequence"),
            (
                r#"{"classes": [{"class": "car", "sequences": [{"frames": []}]}, {"class": "car", "sequences": [{"frames": []}]}]}"#.into(),
                "classes[1], field `class`: \"car\" is given twice",
            ),
            (
                r#"{"classes": [{"class": "car", "sequences": [{"name": "a", "frames": []}, {"name": "a", "frames": []}]}]}"#.into(),
                "sequences[1], field `name`: \"a\" is given twice",
            ),
            (r#"{"identity_threshold": 2, "classes": []}"#.into(), "field `identity_threshold`: 2 is not in [0, 1]"),
            (one_frame(r#"{"gt_ids": [0], "tracker_ids": [0], "pair": []}"#), "unknown field `pair`"),
            (one_frame(r#"{"gt_ids": [-1], "tracker_ids": [], "pairs": []}"#), "gt_ids[0]"),
        ];
        for (text, want) in cases {
            let e = err(&text);
            assert!(e.starts_with("h.json") && e.contains(want), "{text}\n  → {e}\n  want {want:?}");
        }
    }
}
