//! The HOTA input file (docs/spec/hota.md §7): per class, each sequence's frames as GT and
//! tracker ids and their similarities. `cbmot eval --hota-input` writes it from an evaluation;
//! `cbmot hota` reads it, from cbmot or from anyone who computed their own similarities, and
//! refuses what TrackEval would silently misread (an id past the sequence's count, an id twice
//! in a frame, a similarity outside [0, 1], a pair twice).

use std::collections::HashSet;

use rustc_hash::FxHashSet;
use std::path::Path;

use serde::Deserialize;

use super::error::{Error, Result};
use super::read::{parse_json, read_input, Kind};
use crate::eval::hota::{Frame, Sequence, IDENTITY_THRESHOLD};

/// The most cells of one group the assignments solve densely: GT boxes × tracker boxes of
/// a frame linked by non-zero similarities (HOTA's matching, hota.md §2.4a), or GT ids ×
/// tracker ids of a sequence linked by similarities at the identity threshold (hota.md §5.2).
/// A group's cost and similarity matrices take 16 bytes a cell, so this bounds each at 64 MB.
pub const MAX_GROUP_CELLS: u64 = 4_000_000;

/// The most classes (rows) of one file: a dataset has tens (KITTI's three IoU thresholds
/// included); the bound keeps a small file of many classes from a table of gigabytes.
pub const MAX_CLASSES: usize = 1000;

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
#[serde(deny_unknown_fields, rename = "HOTA input object")]
struct FileDoc {
    #[serde(default)]
    similarity: Option<String>,
    #[serde(default)]
    identity_threshold: Option<f64>,
    classes: Vec<Object<ClassDoc>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields, rename = "class object")]
struct ClassDoc {
    class: String,
    #[serde(default)]
    threshold: Option<f64>,
    #[serde(default)]
    iou_threshold: Option<f64>,
    sequences: Vec<Object<SequenceDoc>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields, rename = "sequence object")]
struct SequenceDoc {
    #[serde(default)]
    name: Option<String>,
    #[serde(default)]
    num_gt_ids: Option<u64>,
    #[serde(default)]
    num_tracker_ids: Option<u64>,
    frames: Vec<Object<FrameDoc>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields, rename = "frame object")]
struct FrameDoc {
    gt_ids: Vec<u64>,
    tracker_ids: Vec<u64>,
    /// The non-zero similarities: `[gt index, tracker index, similarity]` into the two lists.
    #[serde(default)]
    pairs: Option<Vec<Pair>>,
    /// Or the whole matrix, row-major GT × tracker, as TrackEval holds it.
    #[serde(default)]
    similarity: Option<Vec<f64>>,
}

/// A record that must be a JSON object: serde's derive also takes a struct as an array of its
/// fields in order, where swapped `gt_ids` and `tracker_ids` would pass unseen.
struct Object<T>(T);

impl<'de, T: Deserialize<'de>> Deserialize<'de> for Object<T> {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        T::deserialize(MapOnly(d)).map(Object)
    }
}

/// A deserializer that reads a struct only from a map.
struct MapOnly<D>(D);

impl<'de, D: serde::Deserializer<'de>> serde::Deserializer<'de> for MapOnly<D> {
    type Error = D::Error;

    fn deserialize_any<V: serde::de::Visitor<'de>>(self, v: V) -> std::result::Result<V::Value, D::Error> {
        self.0.deserialize_any(v)
    }

    fn deserialize_struct<V: serde::de::Visitor<'de>>(
        self,
        name: &'static str,
        _fields: &'static [&'static str],
        v: V,
    ) -> std::result::Result<V::Value, D::Error> {
        self.0.deserialize_map(Named(v, name))
    }

    serde::forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string bytes byte_buf option
        unit unit_struct newtype_struct seq tuple tuple_struct map enum identifier ignored_any
    }
}

/// A struct's visitor that takes a map only and says the struct's serde name ("frame object"),
/// not its Rust name, in a message.
struct Named<V>(V, &'static str);

impl<'de, V: serde::de::Visitor<'de>> serde::de::Visitor<'de> for Named<V> {
    type Value = V::Value;

    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        write!(f, "a {}", self.1)
    }

    fn visit_map<A: serde::de::MapAccess<'de>>(self, map: A) -> std::result::Result<V::Value, A::Error> {
        self.0.visit_map(map)
    }
}

/// `[gt index, tracker index, similarity]`, exactly three values.
struct Pair(u64, u64, f64);

impl<'de> Deserialize<'de> for Pair {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = Pair;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a pair [gt index, tracker index, similarity]")
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut s: A) -> std::result::Result<Pair, A::Error> {
                use serde::de::Error;
                let i = s.next_element()?.ok_or_else(|| A::Error::invalid_length(0, &self))?;
                let j = s.next_element()?.ok_or_else(|| A::Error::invalid_length(1, &self))?;
                let v = s.next_element()?.ok_or_else(|| A::Error::invalid_length(2, &self))?;
                if s.next_element::<serde::de::IgnoredAny>()?.is_some() {
                    return Err(A::Error::invalid_length(4, &self));
                }
                Ok(Pair(i, j, v))
            }
        }
        d.deserialize_seq(V)
    }
}

/// Reads and checks a HOTA input file.
pub fn read(path: &Path) -> Result<HotaInput> {
    parse(path, &read_input(path, Kind::Json)?)
}

/// Checks a HOTA input given as bytes (the Python package's dict); `path` names it in errors.
pub fn parse(path: &Path, bytes: &[u8]) -> Result<HotaInput> {
    of_doc(path, parse_json::<Object<FileDoc>>(path, bytes)?.0)
}

/// A name as the messages say it: its first 60 characters, so that a long one leaves room
/// for the field and the reason.
fn short(name: &str) -> String {
    match name.char_indices().nth(60) {
        None => name.to_string(),
        Some((at, _)) => format!("{}… ({} more characters)", &name[..at], name[at..].chars().count()),
    }
}

/// A name quoted: [`short`] in quotes.
fn quoted(name: &str) -> String {
    format!("\"{}\"", short(name))
}

fn of_doc(path: &Path, doc: FileDoc) -> Result<HotaInput> {
    let identity_threshold = doc.identity_threshold.unwrap_or(IDENTITY_THRESHOLD);
    // At 0, TrackEval counts every pair present, similarity 0 included (hota.md §5.1).
    if !(identity_threshold > 0.0 && identity_threshold <= 1.0) {
        return Err(Error::field(
            path,
            "the file",
            "identity_threshold",
            format!("{identity_threshold} is not in (0, 1]"),
        ));
    }
    if doc.classes.is_empty() {
        return Err(Error::field(path, "the file", "classes", "no class to evaluate"));
    }
    if doc.classes.len() > MAX_CLASSES {
        let msg = format!("{} classes, more than the {MAX_CLASSES} a file may have", doc.classes.len());
        return Err(Error::field(path, "the file", "classes", msg));
    }
    let mut names = HashSet::new();
    let mut classes = Vec::with_capacity(doc.classes.len());
    for (c, Object(class)) in doc.classes.into_iter().enumerate() {
        let at = format!("classes[{c}]");
        let class = ClassDoc { iou_threshold: class.iou_threshold.map(|v| v + 0.0), ..class };
        // KITTI's rows repeat a class at each IoU threshold (-0.0 is 0.0 by the addition above).
        if !names.insert((class.class.clone(), class.iou_threshold.map(f64::to_bits))) {
            let msg = format!("{} is given twice (each class once, or once per `iou_threshold`)", quoted(&class.class));
            return Err(Error::field(path, at, "class", msg));
        }
        classes.push(class_of(path, &at, class, identity_threshold)?);
    }
    Ok(HotaInput { similarity: doc.similarity, identity_threshold, classes })
}

fn class_of(path: &Path, at: &str, c: ClassDoc, identity_threshold: f64) -> Result<InputClass> {
    let at = format!("{at} ({})", short(&c.class));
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
    for (k, Object(s)) in c.sequences.into_iter().enumerate() {
        let name = s.name.clone().unwrap_or_else(|| format!("sequence {k}"));
        let at = format!("{at}, sequences[{k}]");
        if !names.insert(name.clone()) {
            let unnamed = if s.name.is_none() { " (the name a sequence without one gets)" } else { "" };
            let msg = format!("{}{unnamed} is given twice in the class", quoted(&name));
            return Err(Error::field(path, at, "name", msg));
        }
        sequences.push((name, sequence_of(path, &at, s, identity_threshold)?));
    }
    Ok(InputClass { class: c.class, threshold: c.threshold, iou_threshold: c.iou_threshold, sequences })
}

/// One sequence: ids below the counts when given, then numbered 0, 1, … in their own order
/// (as TrackEval's preprocessing numbers them; an id never present changes no result), so
/// that what is held follows the boxes in the file, not a count it states.
fn sequence_of(path: &Path, at: &str, s: SequenceDoc, identity_threshold: f64) -> Result<Sequence> {
    let frames: Vec<FrameDoc> = s.frames.into_iter().map(|f| f.0).collect();
    let mut maps = Vec::with_capacity(2);
    for (field, given, side) in [
        ("num_gt_ids", s.num_gt_ids, (|f: &FrameDoc| &f.gt_ids) as fn(&FrameDoc) -> &Vec<u64>),
        ("num_tracker_ids", s.num_tracker_ids, |f: &FrameDoc| &f.tracker_ids),
    ] {
        let mut ids: Vec<u64> = frames.iter().flat_map(|f| side(f).iter().copied()).collect();
        ids.sort_unstable();
        ids.dedup();
        if let (Some(n), Some(&max)) = (given, ids.last()) {
            if max >= n {
                let list = if field == "num_gt_ids" { "gt_ids" } else { "tracker_ids" };
                let k = frames.iter().position(|f| side(f).contains(&max)).unwrap_or(0);
                let msg = format!("{n}, but the {list} of frames[{k}] hold id {max} (ids are 0 .. count − 1)");
                return Err(Error::field(path, at, field, msg));
            }
        }
        maps.push(ids);
    }
    let renumber = |ids: &mut [usize], map: &[u64]| {
        // The ids of a file cbmot wrote are 0 .. n − 1 already.
        if map.last().is_some_and(|&m| m != map.len() as u64 - 1) {
            ids.iter_mut().for_each(|i| *i = map.binary_search(&(*i as u64)).expect("an id of the sequence"));
        }
    };
    let mut out = Vec::with_capacity(frames.len());
    for (k, f) in frames.into_iter().enumerate() {
        let at = format!("{at}, frames[{k}]");
        let (mut frame, form) = frame_of(path, &at, f)?;
        renumber(&mut frame.gt_ids, &maps[0]);
        renumber(&mut frame.tracker_ids, &maps[1]);
        let (nr, nc) =
            largest_group(frame.gt_ids.len(), frame.tracker_ids.len(), frame.pairs.iter().map(|p| (p.0, p.1)));
        if (nr * nc) as u64 > MAX_GROUP_CELLS {
            let msg = format!(
                "{nr} GT × {nc} tracker boxes linked by non-zero similarities, {} cells for HOTA's matching to solve \
                 at once, more than its {MAX_GROUP_CELLS}",
                nr * nc
            );
            return Err(Error::field(path, at, form, msg));
        }
        out.push(frame);
    }
    let seq = Sequence { num_gt_ids: maps[0].len(), num_tracker_ids: maps[1].len(), frames: out };
    let linked = seq.frames.iter().flat_map(|f| {
        f.pairs.iter().filter(|p| p.2 >= identity_threshold).map(|p| (f.gt_ids[p.0], f.tracker_ids[p.1]))
    });
    let (nr, nc) = largest_group(seq.num_gt_ids, seq.num_tracker_ids, linked);
    if (nr * nc) as u64 > MAX_GROUP_CELLS {
        let msg = format!(
            "{nr} GT ids × {nc} tracker ids linked by similarities at the identity threshold, {} cells for the \
             identity assignment to solve at once, more than its {MAX_GROUP_CELLS}",
            nr * nc
        );
        return Err(Error::field(path, at, "frames", msg));
    }
    Ok(seq)
}

/// The rows × columns of the largest connected group of `edges` (row, column), by cells.
/// These are the groups the assignments solve (`assignment::Groups`, as `eval::hota` forms them).
fn largest_group(rows: usize, cols: usize, edges: impl Iterator<Item = (usize, usize)>) -> (usize, usize) {
    let sizes = crate::assignment::Groups::new(rows, cols, edges).sizes();
    sizes.into_iter().max_by_key(|&(r, c)| r * c).unwrap_or((0, 0))
}

/// One frame: each id once, the similarities in [0, 1], each pair once; the pairs in
/// row-major order as [`Frame`] holds them, zeros left out. Also the field they came in.
fn frame_of(path: &Path, at: &str, f: FrameDoc) -> Result<(Frame, &'static str)> {
    for (field, ids) in [("gt_ids", &f.gt_ids), ("tracker_ids", &f.tracker_ids)] {
        let mut seen = FxHashSet::with_capacity_and_hasher(ids.len(), Default::default());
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
            return Ok((Frame::dense(to_usize(f.gt_ids), to_usize(f.tracker_ids), &m), "similarity"));
        }
        (Some(p), None) => p,
    };
    let mut seen = FxHashSet::with_capacity_and_hasher(pairs.len(), Default::default());
    for (k, &Pair(i, j, v)) in pairs.iter().enumerate() {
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
    let pairs = pairs.into_iter().map(|Pair(i, j, v)| (i as usize, j as usize, v)).collect();
    Ok((Frame { gt_ids: to_usize(f.gt_ids), tracker_ids: to_usize(f.tracker_ids), pairs }, "pairs"))
}

/// Ids as they are until [`sequence_of`] numbers them (a u64 fits a usize on the 64-bit
/// targets cbmot builds for).
fn to_usize(ids: Vec<u64>) -> Vec<usize> {
    ids.into_iter().map(|i| i as usize).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parsed(text: &str) -> Result<HotaInput> {
        parse(Path::new("h.json"), text.as_bytes())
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

    /// Ids are numbered 0, 1, … in their order, whatever count the file states: an id never
    /// present changes no result, and a stated count of 10^18 allocates nothing.
    #[test]
    fn ids_are_numbered_in_their_order_whatever_the_counts_say() {
        let text = r#"{"classes": [{"class": "car", "sequences": [{"num_gt_ids": 1000000000000000000, "frames": [
            {"gt_ids": [900, 7], "tracker_ids": [5], "pairs": [[0, 0, 0.5]]}, {"gt_ids": [7], "tracker_ids": [2], "pairs": []}]}]}]}"#;
        let s = &parsed(text).unwrap().classes[0].sequences[0].1;
        assert_eq!((s.num_gt_ids, s.num_tracker_ids), (2, 2));
        assert_eq!((s.frames[0].gt_ids.clone(), s.frames[0].tracker_ids.clone()), (vec![1, 0], vec![1]));
        assert_eq!((s.frames[1].gt_ids.clone(), s.frames[1].tracker_ids.clone()), (vec![0], vec![0]));
        let dup = r#"{"classes": [{"class": "a", "iou_threshold": 0.0, "sequences": [{"frames": []}]}, {"class": "a", "iou_threshold": -0.0, "sequences": [{"frames": []}]}]}"#;
        assert!(parsed(dup).unwrap_err().to_string().contains("\"a\" is given twice"), "-0.0 is 0.0");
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
                "classes[0] (car), sequences[0], field `num_gt_ids`: 1, but the gt_ids of frames[0] hold id 3",
            ),
            (one_frame(r#"{"gt_ids": [0], "tracker_ids": [0], "pairs": [[0, 0, 0.5, 1]]}"#), "field `classes[0].sequences[0].frames[0].pairs[0]`: invalid length 4"),
            (r#"{"classes": [{"class": "car", "sequences": [{"frames": [[[0], [0], [[0, 0, 0.7]]]]}]}]}"#.into(), "expected a frame object"),
            (r#"[null, 0.5, []]"#.into(), "expected a HOTA input object"),
            (r#"{"identity_threshold": 0, "classes": []}"#.into(), "field `identity_threshold`: 0 is not in (0, 1]"),
            (
                format!(r#"{{"classes": [{}]}}"#, (0..1001).map(|k| format!(r#"{{"class": "c{k}", "sequences": []}}"#)).collect::<Vec<_>>().join(",")),
                "1001 classes, more than the 1000",
            ),
            (
                one_frame(&format!(
                    r#"{{"gt_ids": [{}], "tracker_ids": [{}], "pairs": [{}]}}"#,
                    (0..2001).map(|k| k.to_string()).collect::<Vec<_>>().join(","),
                    (0..2000).map(|k| k.to_string()).collect::<Vec<_>>().join(","),
                    (0..2000).map(|k| format!("[{k},{k},0.1],[{},{k},0.1]", k + 1)).collect::<Vec<_>>().join(",")
                )),
                "frames[0], field `pairs`: 2001 GT × 2000 tracker boxes linked by non-zero similarities, 4002000 cells",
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
            (r#"{"identity_threshold": 2, "classes": []}"#.into(), "field `identity_threshold`: 2 is not in (0, 1]"),
            (one_frame(r#"{"gt_ids": [0], "tracker_ids": [0], "pair": []}"#), "unknown field `pair`"),
            (one_frame(r#"{"gt_ids": [-1], "tracker_ids": [], "pairs": []}"#), "gt_ids[0]"),
        ];
        for (text, want) in cases {
            let e = err(&text);
            assert!(e.starts_with("h.json") && e.contains(want), "{text}\n  → {e}\n  want {want:?}");
        }
    }
}
