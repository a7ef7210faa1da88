//! The Waymo Open Dataset at the edge: `Objects` files (detections, ground truth, tracking
//! results) and segment TFRecords (each frame's context, timestamp, vehicle pose and laser
//! labels), read into plain values and checked, and tracking results written back.

pub mod input;
pub mod proto;
pub mod sensors;
pub mod tfrecord;

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use prost::Message;

use super::error::{Error, Result};

/// `Label.Type` without TYPE_UNKNOWN, which no input may carry.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ObjectType {
    Vehicle = 1,
    Pedestrian = 2,
    Sign = 3,
    Cyclist = 4,
}

impl ObjectType {
    pub const ALL: [ObjectType; 4] =
        [ObjectType::Vehicle, ObjectType::Pedestrian, ObjectType::Sign, ObjectType::Cyclist];

    pub fn from_proto(v: i32) -> Option<ObjectType> {
        ObjectType::ALL.into_iter().find(|t| *t as i32 == v)
    }

    /// The enum's name in the proto (`TYPE_VEHICLE`), as the official breakdown names use it.
    pub fn proto_name(self) -> &'static str {
        match self {
            ObjectType::Vehicle => "TYPE_VEHICLE",
            ObjectType::Pedestrian => "TYPE_PEDESTRIAN",
            ObjectType::Sign => "TYPE_SIGN",
            ObjectType::Cyclist => "TYPE_CYCLIST",
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            ObjectType::Vehicle => "vehicle",
            ObjectType::Pedestrian => "pedestrian",
            ObjectType::Sign => "sign",
            ObjectType::Cyclist => "cyclist",
        }
    }

    /// 0..4 in proto order.
    pub fn index(self) -> usize {
        self as usize - 1
    }
}

/// A box in the vehicle frame of its frame: centre, length along the heading, width, height.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WaymoBox {
    pub center: [f64; 3],
    pub length: f64,
    pub width: f64,
    pub height: f64,
    pub heading: f64,
}

/// One `Object` of a file, or one laser label of a frame.
#[derive(Clone, Debug, PartialEq)]
pub struct WaymoObject {
    pub context: String,
    pub timestamp: i64,
    pub bx: WaymoBox,
    pub kind: ObjectType,
    /// Empty for detections, which need none.
    pub id: String,
    pub score: f32,
    pub overlap_with_nlz: bool,
    /// `Label.DifficultyLevel`: 0 (unset), 1 or 2.
    pub detection_difficulty: u8,
    pub tracking_difficulty: u8,
    /// `metadata.speed_x/speed_y` when the record has them (m/s, in the box's frame).
    pub speed: Option<[f64; 2]>,
}

/// What an `Objects` file holds, which decides what each record must have.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    Detections,
    Results,
    GroundTruth,
}

impl Role {
    fn needs_id(self) -> bool {
        self != Role::Detections
    }
}

/// Where a record is, for messages: context, timestamp and index in the file.
fn place(context: &str, ts: i64, index: usize) -> String {
    format!("object {index} (context {}, timestamp {ts})", shown(context))
}

/// A name from a file as a message shows it: control characters escaped (the message stays
/// one line) and cut after 80 characters (a context name has about 40).
pub fn shown(s: &str) -> String {
    let mut out: String = s.chars().take(80).flat_map(|c| c.escape_debug()).collect();
    if s.chars().nth(80).is_some() {
        out.push_str(&format!("… ({} bytes)", s.len()));
    }
    out
}

fn finite(path: &Path, at: &dyn Fn() -> String, field: &str, v: Option<f64>, non_negative: bool) -> Result<f64> {
    let v = v.unwrap_or(0.0);
    if !v.is_finite() {
        return Err(Error::field(path, at(), field, format!("{v} is not a finite number")));
    }
    if non_negative && v < 0.0 {
        return Err(Error::field(path, at(), field, format!("{v} is negative")));
    }
    Ok(v)
}

fn difficulty(path: &Path, at: &dyn Fn() -> String, field: &str, v: Option<i32>) -> Result<u8> {
    match v.unwrap_or(0) {
        v @ 0..=2 => Ok(v as u8),
        v => {
            Err(Error::field(path, at(), field, format!("{v} is not a difficulty level (0, 1 = LEVEL_1, 2 = LEVEL_2)")))
        }
    }
}

/// A label's box, type, ID, difficulties and speed, checked. `prefix` names the label's field.
fn label(path: &Path, at: &dyn Fn() -> String, prefix: &str, l: Option<&proto::Label>, role: Role) -> Result<Label> {
    let f = |name: &str| format!("{prefix}{name}");
    let Some(l) = l else { return Err(Error::field(path, at(), prefix.trim_end_matches('.'), "missing")) };
    let Some(b) = &l.r#box else { return Err(Error::field(path, at(), &f("box"), "missing")) };
    let bx = WaymoBox {
        center: [
            finite(path, at, &f("box.center_x"), b.center_x, false)?,
            finite(path, at, &f("box.center_y"), b.center_y, false)?,
            finite(path, at, &f("box.center_z"), b.center_z, false)?,
        ],
        length: finite(path, at, &f("box.length"), b.length, true)?,
        width: finite(path, at, &f("box.width"), b.width, true)?,
        height: finite(path, at, &f("box.height"), b.height, true)?,
        heading: finite(path, at, &f("box.heading"), b.heading, false)?,
    };
    let t = l.r#type.unwrap_or(0);
    let Some(kind) = ObjectType::from_proto(t) else {
        return Err(Error::field(
            path,
            at(),
            &f("type"),
            format!("{t} is not a known type (1 vehicle, 2 pedestrian, 3 sign, 4 cyclist)"),
        ));
    };
    let id = l.id.clone().unwrap_or_default();
    if role.needs_id() && id.is_empty() {
        return Err(Error::field(path, at(), &f("id"), "missing: every tracked box and label needs an ID"));
    }
    let speed = match &l.metadata {
        Some(m) if m.speed_x.is_some() || m.speed_y.is_some() => Some([
            finite(path, at, &f("metadata.speed_x"), m.speed_x, false)?,
            finite(path, at, &f("metadata.speed_y"), m.speed_y, false)?,
        ]),
        _ => None,
    };
    Ok(Label {
        bx,
        kind,
        id,
        detection_difficulty: difficulty(path, at, &f("detection_difficulty_level"), l.detection_difficulty_level)?,
        tracking_difficulty: difficulty(path, at, &f("tracking_difficulty_level"), l.tracking_difficulty_level)?,
        speed,
    })
}

/// Detections are the tracker's input: a box beyond 10 000 km or a speed beyond 10 km/s is a
/// broken record, not an object (the metric would score such a box 0, the tracker would follow
/// it). Ground truth and results keep the library's acceptance.
fn plausible(path: &Path, at: &dyn Fn() -> String, l: &Label) -> Result<()> {
    const MAX_M: f64 = 1e7;
    const MAX_SPEED: f64 = 1e4;
    let b = &l.bx;
    let values = [
        ("object.box.center_x", b.center[0], MAX_M),
        ("object.box.center_y", b.center[1], MAX_M),
        ("object.box.center_z", b.center[2], MAX_M),
        ("object.box.length", b.length, MAX_M),
        ("object.box.width", b.width, MAX_M),
        ("object.box.height", b.height, MAX_M),
    ];
    let speeds = l.speed.map_or([("", 0.0, 0.0); 2], |[x, y]| {
        [("object.metadata.speed_x", x, MAX_SPEED), ("object.metadata.speed_y", y, MAX_SPEED)]
    });
    for (field, v, max) in values.into_iter().chain(speeds) {
        if v.abs() > max {
            return Err(Error::field(path, at(), field, format!("{v:e} is out of range (|value| > {max:e})")));
        }
    }
    Ok(())
}

struct Label {
    bx: WaymoBox,
    kind: ObjectType,
    id: String,
    detection_difficulty: u8,
    tracking_difficulty: u8,
    speed: Option<[f64; 2]>,
}

/// Reads a protobuf varint at `*at`.
pub(crate) fn varint(b: &[u8], at: &mut usize) -> Option<u64> {
    let mut v = 0u64;
    for shift in (0..64).step_by(7) {
        let byte = *b.get(*at)?;
        *at += 1;
        v |= ((byte & 0x7f) as u64) << shift;
        if byte & 0x80 == 0 {
            return Some(v);
        }
    }
    None
}

/// The `objects` records (field 1) of an `Objects` message, as byte ranges, so that they can
/// be decoded in parallel; other fields are skipped by their wire type.
fn object_records(b: &[u8]) -> std::result::Result<Vec<&[u8]>, String> {
    let mut out = Vec::new();
    let mut at = 0;
    while at < b.len() {
        let start = at;
        let key = varint(b, &mut at).ok_or_else(|| format!("a field key cut off at byte {start}"))?;
        let len = match key & 7 {
            0 => {
                varint(b, &mut at).ok_or_else(|| format!("a varint cut off at byte {start}"))?;
                0
            }
            1 => 8,
            5 => 4,
            2 => varint(b, &mut at).ok_or_else(|| format!("a length cut off at byte {start}"))? as usize,
            w => return Err(format!("wire type {w} at byte {start}")),
        };
        let end = at
            .checked_add(len)
            .filter(|&e| e <= b.len())
            .ok_or_else(|| format!("the field at byte {start} claims {len} bytes, {} are left", b.len() - at))?;
        if key == (1 << 3 | 2) {
            out.push(&b[at..end]);
        }
        at = end;
    }
    Ok(out)
}

/// Reads and checks an `Objects` file. Records keep their file order; they are decoded and
/// checked in parallel, and the first bad one (in file order) is reported.
pub fn read_objects(path: &Path, role: Role) -> Result<Vec<WaymoObject>> {
    use rayon::prelude::*;
    let bytes = super::read::read_input(path, super::read::Kind::Binary)?;
    let not_objects = |e: String| {
        Error::file(path, format!("not a Waymo `Objects` protobuf file ({e}); expected e.g. detection_pred.bin"))
    };
    let records = object_records(&bytes).map_err(not_objects)?;
    if records.is_empty() && !bytes.is_empty() {
        return Err(Error::file(path, "holds no `Objects.objects` records: not a Waymo Objects file?"));
    }
    let checked: Vec<Result<WaymoObject>> = records
        .par_iter()
        .enumerate()
        .map(|(i, r)| {
            let o: proto::Object = proto::decode(r).map_err(|e| not_objects(format!("record {i}: {e}")))?;
            object(path, i, o, role)
        })
        .collect();
    let out = checked.into_iter().collect::<Result<Vec<_>>>()?;
    check_unique_ids(path, &out, role)?;
    Ok(out)
}

/// One decoded record, checked.
fn object(path: &Path, i: usize, o: proto::Object, role: Role) -> Result<WaymoObject> {
    let context = o.context_name.clone().unwrap_or_default();
    let ts = o.frame_timestamp_micros.unwrap_or(0);
    let at = || place(&context, ts, i);
    if context.is_empty() {
        return Err(Error::field(path, format!("object {i}"), "context_name", "missing"));
    }
    if o.frame_timestamp_micros.is_none() {
        return Err(Error::field(path, at(), "frame_timestamp_micros", "missing"));
    }
    let score = o.score();
    if !score.is_finite() {
        return Err(Error::field(path, at(), "score", format!("{score} is not a finite number")));
    }
    let l = label(path, &at, "object.", o.object.as_ref(), role)?;
    if role == Role::Detections {
        plausible(path, &at, &l)?;
    }
    Ok(WaymoObject {
        context,
        timestamp: ts,
        bx: l.bx,
        kind: l.kind,
        id: l.id,
        score,
        overlap_with_nlz: o.overlap_with_nlz.unwrap_or(false),
        detection_difficulty: l.detection_difficulty,
        tracking_difficulty: l.tracking_difficulty,
        speed: l.speed,
    })
}

/// Ground truth may not repeat an ID within a frame (the official metric aborts on it).
/// Repeated result IDs are allowed: the metric ignores all but the first, and says so.
fn check_unique_ids(path: &Path, objects: &[WaymoObject], role: Role) -> Result<()> {
    if role != Role::GroundTruth {
        return Ok(());
    }
    let mut seen: HashMap<(&str, i64, &str), usize> = HashMap::with_capacity(objects.len());
    for (i, o) in objects.iter().enumerate() {
        if let Some(first) = seen.insert((&o.context, o.timestamp, &o.id), i) {
            return Err(Error::field(
                path,
                place(&o.context, o.timestamp, i),
                "object.id",
                format!("{:?} is also the ID of object {first} of the same frame", shown(&o.id)),
            ));
        }
    }
    Ok(())
}

/// The `Object` record of a box.
pub fn to_proto(o: &WaymoObject) -> proto::Object {
    let b = &o.bx;
    proto::Object {
        object: Some(proto::Label {
            r#box: Some(proto::LabelBox {
                center_x: Some(b.center[0]),
                center_y: Some(b.center[1]),
                center_z: Some(b.center[2]),
                width: Some(b.width),
                length: Some(b.length),
                height: Some(b.height),
                heading: Some(b.heading),
            }),
            metadata: o.speed.map(|[x, y]| proto::Metadata { speed_x: Some(x), speed_y: Some(y) }),
            r#type: Some(o.kind as i32),
            id: (!o.id.is_empty()).then(|| o.id.clone()),
            detection_difficulty_level: (o.detection_difficulty > 0).then_some(o.detection_difficulty as i32),
            tracking_difficulty_level: (o.tracking_difficulty > 0).then_some(o.tracking_difficulty as i32),
            num_lidar_points_in_box: None,
        }),
        score: Some(o.score),
        overlap_with_nlz: o.overlap_with_nlz.then_some(true),
        context_name: Some(o.context.clone()),
        frame_timestamp_micros: Some(o.timestamp),
    }
}

/// The bytes of an `Objects` message: each record as field 1, encoded in parallel.
pub fn encode_objects(objects: &[WaymoObject]) -> Vec<u8> {
    use rayon::prelude::*;
    let chunks: Vec<Vec<u8>> = objects
        .par_chunks(4096)
        .map(|c| {
            let mut buf = Vec::with_capacity(c.len() * 160);
            for o in c {
                let m = to_proto(o);
                prost::encoding::encode_key(1, prost::encoding::WireType::LengthDelimited, &mut buf);
                m.encode_length_delimited(&mut buf).expect("a Vec grows");
            }
            buf
        })
        .collect();
    chunks.concat()
}

/// Writes an `Objects` file atomically.
pub fn write_objects(path: &Path, objects: &[WaymoObject]) -> Result<()> {
    let bytes = encode_objects(objects);
    super::atomic::write_atomic(path, |w| w.write_all(&bytes))
}

/// One frame of a segment: where the vehicle was and what was labelled.
#[derive(Clone, Debug, PartialEq)]
pub struct WaymoFrame {
    pub context: String,
    pub timestamp: i64,
    /// Vehicle frame → world frame, 4×4 row-major.
    pub pose: [f64; 16],
    /// `laser_labels`, as ground truth (score 1).
    pub labels: Vec<WaymoObject>,
    /// Where the frame's record is (its sensor data is read from there when it is recorded);
    /// none for a frame made up from objects.
    pub record: Option<sensors::RecordAt>,
}

/// How far a pose may be from a rigid transform: rotation orthonormal and of determinant 1,
/// last row (0, 0, 0, 1). Waymo's poses are doubles, rigid to about 1e-12.
const RIGID_TOLERANCE: f64 = 1e-6;

/// Why a 4×4 row-major matrix is not a rigid transform, if it is not.
pub fn rigid_defect(m: &[f64; 16]) -> Option<String> {
    if let Some(v) = m.iter().find(|v| !v.is_finite()) {
        return Some(format!("holds {v}, not a finite number"));
    }
    let r = |i: usize, j: usize| m[i * 4 + j];
    for i in 0..3 {
        for j in 0..3 {
            let dot: f64 = (0..3).map(|k| r(k, i) * r(k, j)).sum();
            let want = if i == j { 1.0 } else { 0.0 };
            if (dot - want).abs() > RIGID_TOLERANCE {
                return Some(format!("its rotation is not orthonormal (column {i} · column {j} = {dot})"));
            }
        }
    }
    let det = r(0, 0) * (r(1, 1) * r(2, 2) - r(1, 2) * r(2, 1)) - r(0, 1) * (r(1, 0) * r(2, 2) - r(1, 2) * r(2, 0))
        + r(0, 2) * (r(1, 0) * r(2, 1) - r(1, 1) * r(2, 0));
    if (det - 1.0).abs() > RIGID_TOLERANCE {
        return Some(format!("its rotation has determinant {det}, not 1 (a reflection)"));
    }
    if [m[12], m[13], m[14], m[15] - 1.0].iter().any(|v| v.abs() > RIGID_TOLERANCE) {
        return Some(format!("its last row is {:?}, not (0, 0, 0, 1)", &m[12..]));
    }
    None
}

/// Decodes and checks one `Frame` record of a segment.
fn frame_of_record(path: &Path, offset: u64, bytes: &[u8]) -> Result<WaymoFrame> {
    let rec = || format!("record at byte offset {offset}");
    let f: proto::Frame =
        proto::decode(bytes).map_err(|e| Error::file(path, format!("{}: not a Waymo `Frame` ({e})", rec())))?;
    let context = f.context.and_then(|c| c.name).unwrap_or_default();
    if context.is_empty() {
        return Err(Error::field(path, rec(), "context.name", "missing"));
    }
    let Some(ts) = f.timestamp_micros else {
        return Err(Error::field(
            path,
            format!("{} (context {})", rec(), shown(&context)),
            "timestamp_micros",
            "missing",
        ));
    };
    let at = || format!("{} (context {}, timestamp {ts})", rec(), shown(&context));
    let Some(pose) = f.pose else { return Err(Error::field(path, at(), "pose", "missing")) };
    let Ok(pose) = <[f64; 16]>::try_from(pose.transform.as_slice()) else {
        return Err(Error::field(
            path,
            at(),
            "pose.transform",
            format!("has {} values, expected 16 (a 4×4 matrix)", pose.transform.len()),
        ));
    };
    if let Some(t) = [pose[3], pose[7], pose[11]].into_iter().find(|t| t.abs() > 1e8) {
        return Err(Error::field(
            path,
            at(),
            "pose.transform",
            format!("translation {t:e} is out of range (|t| > 1e8 m)"),
        ));
    }
    if let Some(why) = rigid_defect(&pose) {
        return Err(Error::field(path, at(), "pose.transform", format!("not a rigid transform: {why}")));
    }
    let mut labels = Vec::with_capacity(f.laser_labels.len());
    let mut ids: HashMap<String, usize> = HashMap::with_capacity(f.laser_labels.len());
    for (i, l) in f.laser_labels.iter().enumerate() {
        let field = format!("laser_labels[{i}].");
        let l = label(path, &at, &field, Some(l), Role::GroundTruth)?;
        // Ground truth may not repeat an ID within a frame (the official metric aborts on it).
        if let Some(first) = ids.insert(l.id.clone(), i) {
            return Err(Error::field(
                path,
                at(),
                &format!("{field}id"),
                format!("{:?} is also the ID of laser_labels[{first}]", shown(&l.id)),
            ));
        }
        labels.push(WaymoObject {
            context: context.clone(),
            timestamp: ts,
            bx: l.bx,
            kind: l.kind,
            id: l.id,
            score: 1.0,
            overlap_with_nlz: false,
            detection_difficulty: l.detection_difficulty,
            tracking_difficulty: l.tracking_difficulty,
            speed: l.speed,
        });
    }
    Ok(WaymoFrame {
        context,
        timestamp: ts,
        pose,
        labels,
        record: Some(sensors::RecordAt { file: path.to_owned(), offset }),
    })
}

/// The TFRecord files of a path: the file itself, or a folder's `*.tfrecord` files by name.
pub fn segment_files(path: &Path) -> Result<Vec<PathBuf>> {
    let meta = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
    if !meta.is_dir() {
        return Ok(vec![path.to_owned()]);
    }
    let mut files: Vec<PathBuf> = std::fs::read_dir(path)
        .map_err(|e| Error::io(path, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "tfrecord"))
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(Error::file(path, "holds no *.tfrecord files (Waymo segments, segment-*.tfrecord)"));
    }
    Ok(files)
}

/// A frame and the byte offset of its record.
type Located = (u64, WaymoFrame);

/// Reads every frame of a segment file or folder, streaming record by record. Frames come
/// ordered by context name, then timestamp; a (context, timestamp) may occur once.
pub fn read_frames(path: &Path) -> Result<Vec<WaymoFrame>> {
    use rayon::prelude::*;
    // Segments are read in parallel, each record by record; the first error in file order wins.
    let per_file: Vec<(PathBuf, Result<Vec<Located>>)> = segment_files(path)?
        .into_par_iter()
        .map(|file| {
            let frames = (|| {
                let mut r = tfrecord::Reader::open(&file)?;
                let mut v = Vec::new();
                while let Some((offset, bytes)) = r.next_record()? {
                    v.push((offset, frame_of_record(&file, offset, &bytes)?));
                }
                Ok(v)
            })();
            (file, frames)
        })
        .collect();
    let mut frames = Vec::new();
    let mut seen: HashMap<(String, i64), PathBuf> = HashMap::new();
    for (file, got) in per_file {
        for (offset, f) in got? {
            if let Some(other) = seen.insert((f.context.clone(), f.timestamp), file.clone()) {
                return Err(Error::field(
                    &file,
                    format!(
                        "record at byte offset {offset} (context {}, timestamp {})",
                        shown(&f.context),
                        f.timestamp
                    ),
                    "timestamp_micros",
                    format!("a second frame of this context and timestamp (the first is in {})", other.display()),
                ));
            }
            frames.push(f);
        }
    }
    frames.sort_by(|a, b| a.context.cmp(&b.context).then(a.timestamp.cmp(&b.timestamp)));
    Ok(frames)
}

/// The `Frame` record of a frame (for `synth --format waymo`): context name, timestamp, pose
/// and laser labels.
pub fn frame_record(f: &WaymoFrame) -> Vec<u8> {
    let labels = f.labels.iter().map(|o| to_proto(o).object.expect("a label")).collect();
    proto::Frame {
        context: Some(proto::Context { name: Some(f.context.clone()) }),
        timestamp_micros: Some(f.timestamp),
        pose: Some(proto::Transform { transform: f.pose.to_vec() }),
        laser_labels: labels,
    }
    .encode_to_vec()
}

/// Writes frames as one TFRecord file, atomically.
pub fn write_frames(path: &Path, frames: &[WaymoFrame]) -> Result<()> {
    super::atomic::write_atomic(path, |w| {
        for f in frames {
            tfrecord::write_record(w, &frame_record(f))?;
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn obj(id: &str, ts: i64) -> WaymoObject {
        WaymoObject {
            context: "ctx".into(),
            timestamp: ts,
            bx: WaymoBox { center: [1.0, 2.0, 0.5], length: 4.0, width: 2.0, height: 1.5, heading: 0.3 },
            kind: ObjectType::Vehicle,
            id: id.into(),
            score: 0.75,
            overlap_with_nlz: false,
            detection_difficulty: 1,
            tracking_difficulty: 2,
            speed: Some([3.0, -1.0]),
        }
    }

    #[test]
    fn objects_round_trip() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("o.bin");
        let objs = vec![obj("a", 1), obj("b", 1), obj("a", 2)];
        write_objects(&p, &objs).unwrap();
        assert_eq!(read_objects(&p, Role::GroundTruth).unwrap(), objs);
    }

    #[test]
    fn bad_records_are_named_by_context_timestamp_and_field() {
        let d = tempfile::tempdir().unwrap();
        let mut k = 0;
        // A file read once is an input of this process: each case writes a new one.
        let mut next = || {
            k += 1;
            d.path().join(format!("o{k}.bin"))
        };
        let p = next();
        let mut bad = obj("a", 7);
        bad.bx.center[1] = f64::NAN;
        write_objects(&p, &[obj("z", 1), bad]).unwrap();
        let e = read_objects(&p, Role::Results).unwrap_err().to_string();
        assert!(e.contains("object 1 (context ctx, timestamp 7), field `object.box.center_y`: NaN"), "{e}");
        let p = next();
        write_objects(&p, &[obj("a", 1), obj("a", 1)]).unwrap();
        let e = read_objects(&p, Role::GroundTruth).unwrap_err().to_string();
        assert!(e.contains("object 1") && e.contains("also the ID of object 0"), "{e}");
        // Results may repeat an ID (the metric ignores the repeats); detections need none.
        assert_eq!(read_objects(&p, Role::Results).unwrap().len(), 2);
        let p = next();
        write_objects(&p, &[obj("", 1)]).unwrap();
        assert!(read_objects(&p, Role::Results).unwrap_err().to_string().contains("`object.id`: missing"));
        assert_eq!(read_objects(&p, Role::Detections).unwrap().len(), 1);
        let mut unknown = to_proto(&obj("a", 1));
        unknown.object.as_mut().unwrap().r#type = Some(0);
        let p = next();
        std::fs::write(&p, proto::Objects { objects: vec![unknown] }.encode_to_vec()).unwrap();
        let e = read_objects(&p, Role::Detections).unwrap_err().to_string();
        assert!(e.contains("`object.type`: 0 is not a known type"), "{e}");
        // A detection 1e300 m away is refused as the tracker's input; the metric's files keep
        // the library's acceptance (it scores such a box 0).
        let p = next();
        let mut far = obj("a", 3);
        far.bx.center[0] = 1e300;
        far.context = "c\n".repeat(100);
        write_objects(&p, &[far]).unwrap();
        let e = read_objects(&p, Role::Detections).unwrap_err().to_string();
        assert!(e.contains("`object.box.center_x`: 1e300 is out of range"), "{e}");
        assert!(e.lines().count() == 1 && e.contains("… (200 bytes)"), "{e}");
        assert_eq!(read_objects(&p, Role::Results).unwrap().len(), 1);
        let p = next();
        std::fs::write(&p, b"{\"results\": {}}").unwrap();
        let e = read_objects(&p, Role::Results).unwrap_err().to_string();
        assert!(e.contains("not a Waymo `Objects` protobuf file"), "{e}");
        let mut cut = proto::Objects { objects: vec![to_proto(&obj("a", 1))] }.encode_to_vec();
        cut.truncate(cut.len() - 5);
        let p = next();
        std::fs::write(&p, &cut).unwrap();
        let e = read_objects(&p, Role::Results).unwrap_err().to_string();
        assert!(e.contains("not a Waymo `Objects` protobuf file"), "{e}");
    }

    fn yaw_pose(yaw: f64, t: [f64; 3]) -> [f64; 16] {
        let (s, c) = yaw.sin_cos();
        [c, -s, 0.0, t[0], s, c, 0.0, t[1], 0.0, 0.0, 1.0, t[2], 0.0, 0.0, 0.0, 1.0]
    }

    #[test]
    fn frames_round_trip_and_bad_poses_are_refused() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("segment-x.tfrecord");
        let f = |ts, pose| WaymoFrame {
            context: "ctx".into(),
            timestamp: ts,
            pose,
            labels: vec![WaymoObject { score: 1.0, ..obj("a", ts) }],
            record: None,
        };
        let frames = vec![f(100, yaw_pose(0.4, [10.0, -3.0, 1.0])), f(200, yaw_pose(0.5, [11.0, -3.0, 1.0]))];
        write_frames(&p, &frames).unwrap();
        // Each frame read knows where its record is (its sensor data is read from there).
        let offsets = [0, 16 + frame_record(&frames[0]).len() as u64];
        let at = |offset| Some(sensors::RecordAt { file: p.clone(), offset });
        let want: Vec<WaymoFrame> =
            frames.iter().zip(offsets).map(|(f, o)| WaymoFrame { record: at(o), ..f.clone() }).collect();
        assert_eq!(read_frames(d.path()).unwrap(), want);
        let mut scaled = yaw_pose(0.4, [0.0; 3]);
        scaled[0] *= 2.0;
        let p = d.path().join("segment-y.tfrecord");
        write_frames(&p, &[frames[0].clone(), f(300, scaled)]).unwrap();
        let e = read_frames(&p).unwrap_err().to_string();
        let second = 16 + frame_record(&frames[0]).len();
        assert!(e.contains(&format!("record at byte offset {second} (context ctx, timestamp 300)")), "{e}");
        assert!(e.contains("`pose.transform`: not a rigid transform"), "{e}");
        let mut no_pose = proto::Frame::decode(frame_record(&frames[0]).as_slice()).unwrap();
        no_pose.pose = None;
        let p = d.path().join("segment-z.tfrecord");
        super::super::atomic::write_atomic(&p, |w| tfrecord::write_record(w, &no_pose.encode_to_vec())).unwrap();
        assert!(read_frames(&p).unwrap_err().to_string().contains("field `pose`: missing"));
    }
}
