//! nuScenes results files (detection results, tracking results, camera tracklets): parsing with
//! positions in every error, validation into typed records, and writers.

use std::collections::HashMap;
use std::fmt;
use std::io::Write;
use std::path::Path;

use serde::de::{self, DeserializeSeed, Deserializer, MapAccess, SeqAccess, Visitor};
use serde::Serialize;
use serde_json::Value;

use super::error::{record, Error, Result};
use crate::detections::{BoxGeom, Class, Detection};

/// A number as Python's json writes them, after the evaluation reader's rewrite
/// of Python's bare tokens: a JSON number, `null` for NaN, or the string
/// `"Infinity"` / `"-Infinity"`, so that an infinity is reported as one (not as NaN).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PyNum(pub f64);

impl<'de> serde::Deserialize<'de> for PyNum {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = PyNum;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a number")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> std::result::Result<PyNum, E> {
                Ok(PyNum(v))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> std::result::Result<PyNum, E> {
                Ok(PyNum(v as f64))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> std::result::Result<PyNum, E> {
                Ok(PyNum(v as f64))
            }
            fn visit_unit<E: de::Error>(self) -> std::result::Result<PyNum, E> {
                Ok(PyNum(f64::NAN))
            }
            fn visit_none<E: de::Error>(self) -> std::result::Result<PyNum, E> {
                Ok(PyNum(f64::NAN))
            }
            fn visit_str<E: de::Error>(self, v: &str) -> std::result::Result<PyNum, E> {
                match v {
                    "Infinity" => Ok(PyNum(f64::INFINITY)),
                    "-Infinity" => Ok(PyNum(f64::NEG_INFINITY)),
                    _ => Err(de::Error::invalid_type(de::Unexpected::Str(v), &self)),
                }
            }
        }
        d.deserialize_any(V)
    }
}

/// Up to 4 numbers stored inline; `len` counts every element so wrong lengths can be reported.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct NumList {
    pub vals: [f64; 4],
    pub len: usize,
}

impl<'de> serde::Deserialize<'de> for NumList {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = NumList;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a list of numbers")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut s: A) -> std::result::Result<NumList, A::Error> {
                let mut out = NumList::default();
                // null stands for NaN (Python's json writes NaN, which the eval reader maps to null).
                while let Some(PyNum(v)) = s.next_element::<PyNum>()? {
                    if out.len < 4 {
                        out.vals[out.len] = v;
                    }
                    out.len += 1;
                }
                Ok(out)
            }
        }
        d.deserialize_seq(V)
    }
}

/// A box record as written in the file, before validation.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RawRecord {
    pub sample_token: Option<String>,
    pub translation: Option<NumList>,
    pub size: Option<NumList>,
    pub rotation: Option<NumList>,
    pub velocity: Option<NumList>,
    pub detection_name: Option<String>,
    pub detection_score: Option<f64>,
    pub attribute_name: Option<String>,
    pub tracking_name: Option<String>,
    pub tracking_score: Option<f64>,
    pub tracking_id: Option<Value>,
    pub extra: Vec<(String, Value)>,
}

/// Drops serde_json's " at line L column C" so that an outer error carries the one position.
fn strip_pos(e: impl fmt::Display) -> String {
    let s = e.to_string();
    match s.rfind(" at line ") {
        Some(k) => s[..k].to_string(),
        None => s,
    }
}

fn field<'de, A: MapAccess<'de>, T: serde::Deserialize<'de>>(m: &mut A, key: &str) -> std::result::Result<T, A::Error> {
    m.next_value::<T>().map_err(|e| de::Error::custom(format!("field `{key}`: {}", strip_pos(e))))
}

impl<'de> serde::Deserialize<'de> for RawRecord {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = RawRecord;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a box object")
            }
            fn visit_map<A: MapAccess<'de>>(self, mut m: A) -> std::result::Result<RawRecord, A::Error> {
                let mut r = RawRecord::default();
                while let Some(k) = m.next_key::<std::borrow::Cow<'de, str>>()? {
                    match k.as_ref() {
                        "sample_token" => r.sample_token = Some(field(&mut m, &k)?),
                        "translation" => r.translation = Some(field(&mut m, &k)?),
                        "size" => r.size = Some(field(&mut m, &k)?),
                        "rotation" => r.rotation = Some(field(&mut m, &k)?),
                        "velocity" => r.velocity = Some(field(&mut m, &k)?),
                        "detection_name" => r.detection_name = Some(field(&mut m, &k)?),
                        "detection_score" => r.detection_score = Some(field::<_, PyNum>(&mut m, &k)?.0),
                        "attribute_name" => r.attribute_name = Some(field(&mut m, &k)?),
                        "tracking_name" => r.tracking_name = Some(field(&mut m, &k)?),
                        "tracking_score" => r.tracking_score = Some(field::<_, PyNum>(&mut m, &k)?.0),
                        "tracking_id" => r.tracking_id = Some(field(&mut m, &k)?),
                        _ => {
                            let v: Value = field(&mut m, &k)?;
                            r.extra.push((k.into_owned(), v));
                        }
                    }
                }
                Ok(r)
            }
        }
        d.deserialize_map(V)
    }
}

/// The records of one sample, in file order.
struct BoxList<'a>(&'a str);

impl<'de> DeserializeSeed<'de> for BoxList<'_> {
    type Value = Vec<RawRecord>;
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> std::result::Result<Self::Value, D::Error> {
        struct V<'a>(&'a str);
        impl<'de> Visitor<'de> for V<'_> {
            type Value = Vec<RawRecord>;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                write!(f, "a list of boxes for sample {}", self.0)
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut s: A) -> std::result::Result<Self::Value, A::Error> {
                let mut out = Vec::with_capacity(s.size_hint().unwrap_or(64));
                loop {
                    match s.next_element::<RawRecord>() {
                        Ok(Some(r)) => out.push(r),
                        Ok(None) => return Ok(out),
                        Err(e) => {
                            return Err(de::Error::custom(format!("{}, {}", record(self.0, out.len()), strip_pos(e))))
                        }
                    }
                }
            }
        }
        d.deserialize_seq(V(self.0))
    }
}

/// `{token: [box, ...]}` in file order, rejecting duplicate tokens.
struct ResultsMap;

impl<'de> DeserializeSeed<'de> for ResultsMap {
    type Value = Vec<(String, Vec<RawRecord>)>;
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> std::result::Result<Self::Value, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Vec<(String, Vec<RawRecord>)>;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("an object mapping sample tokens to box lists")
            }
            fn visit_map<A: MapAccess<'de>>(self, mut m: A) -> std::result::Result<Self::Value, A::Error> {
                let mut out: Vec<(String, Vec<RawRecord>)> = Vec::new();
                let mut seen = std::collections::HashSet::new();
                while let Some(tok) = m.next_key::<String>()? {
                    if !seen.insert(tok.clone()) {
                        return Err(de::Error::custom(format!("duplicate sample token {tok} in `results`")));
                    }
                    let list = m.next_value_seed(BoxList(&tok))?;
                    out.push((tok, list));
                }
                Ok(out)
            }
        }
        d.deserialize_map(V)
    }
}

/// A whole results file, unvalidated.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RawResults {
    pub meta: Option<Value>,
    pub results: Vec<(String, Vec<RawRecord>)>,
}

impl<'de> serde::Deserialize<'de> for RawResults {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = RawResults;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str(r#"a results object {"meta": ..., "results": {...}}"#)
            }
            fn visit_map<A: MapAccess<'de>>(self, mut m: A) -> std::result::Result<RawResults, A::Error> {
                let mut r = RawResults::default();
                let mut have_results = false;
                while let Some(k) = m.next_key::<String>()? {
                    match k.as_str() {
                        "results" => {
                            r.results = m.next_value_seed(ResultsMap)?;
                            have_results = true;
                        }
                        "meta" => r.meta = Some(m.next_value()?),
                        _ => {
                            m.next_value::<de::IgnoredAny>()?;
                        }
                    }
                }
                if !have_results {
                    return Err(de::Error::custom("missing top-level field `results`"));
                }
                Ok(r)
            }
        }
        d.deserialize_map(V)
    }
}

/// Reads a file into memory with a clear error.
pub fn read_file(path: &Path) -> Result<Vec<u8>> {
    super::read::read_input(path, super::read::Kind::Json)
}

/// Parses a results file (no validation yet).
pub fn parse_results(path: &Path, bytes: &[u8]) -> Result<RawResults> {
    super::read::parse_json(path, bytes)
}

/// How detection scores are read (`--score-transform`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum ScoreTransform {
    /// Scores are used as the file has them (probabilities in [0, 1] for nuScenes results).
    #[default]
    None,
    /// Scores are logits: s = 1 / (1 + e^(−x/T)), temperature T > 0 (`sigmoid` is T = 1;
    /// a larger T keeps confident logits apart).
    Sigmoid { temperature: f64 },
}

impl ScoreTransform {
    /// The score of a raw value.
    pub fn apply(self, raw: f64) -> f64 {
        match self {
            ScoreTransform::None => raw,
            // T = 1 without the division, so `sigmoid` gives the same bits as before temperatures.
            ScoreTransform::Sigmoid { temperature } => {
                if temperature == 1.0 {
                    1.0 / (1.0 + (-raw).exp())
                } else {
                    1.0 / (1.0 + (-raw / temperature).exp())
                }
            }
        }
    }

    /// The flag value that gives this transform.
    pub fn flag(self) -> String {
        match self {
            ScoreTransform::None => "none".into(),
            ScoreTransform::Sigmoid { temperature } => {
                if temperature == 1.0 {
                    "sigmoid".into()
                } else {
                    format!("sigmoid:{}", crate::tracker::params::number_text(temperature))
                }
            }
        }
    }
}

impl std::str::FromStr for ScoreTransform {
    type Err = String;
    /// `none`, `sigmoid` or `sigmoid:T` with a finite temperature T > 0.
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "none" => Ok(ScoreTransform::None),
            "sigmoid" => Ok(ScoreTransform::Sigmoid { temperature: 1.0 }),
            _ => {
                let t = s
                    .strip_prefix("sigmoid:")
                    .ok_or_else(|| format!("expected none, sigmoid or sigmoid:T (a temperature T > 0), got {s:?}"))?;
                match t.parse::<f64>() {
                    Ok(v) if v.is_finite() && v > 0.0 => Ok(ScoreTransform::Sigmoid { temperature: v }),
                    _ => Err(format!("sigmoid:T needs a finite temperature T > 0, got {t:?}")),
                }
            }
        }
    }
}

/// Options for reading detections.
#[derive(Clone, Copy, Debug, Default)]
pub struct DetectionOptions {
    pub score_transform: ScoreTransform,
    /// Count and skip boxes whose class is not one of the ten, instead of failing.
    pub skip_unknown_classes: bool,
}

/// Validated detections of a file, by sample token.
#[derive(Debug, Default)]
pub struct DetectionSet {
    pub meta: Option<Value>,
    /// In file order.
    pub samples: Vec<(String, Vec<Detection>, usize)>,
    pub index: HashMap<String, usize>,
    /// Boxes skipped for an unknown class, by class name.
    pub skipped_classes: Vec<(String, usize)>,
}

/// The largest magnitude accepted for a coordinate, size, velocity or quaternion component: a
/// finite but absurd value (1e308) would overflow the geometry downstream (areas, distances,
/// the Kalman filter) into infinities and NaNs.
pub const MAX_ABS: f64 = 1e6;

fn take_vec(path: &Path, loc: &dyn Fn() -> String, name: &str, v: &Option<NumList>, n: usize) -> Result<[f64; 4]> {
    let v = v.as_ref().ok_or_else(|| Error::field(path, loc(), name, "missing"))?;
    if v.len != n {
        return Err(Error::field(path, loc(), name, format!("expected {n} numbers, found {}", v.len)));
    }
    Ok(v.vals)
}

/// The box geometry of a record, validated.
pub fn geom_of(path: &Path, loc: &dyn Fn() -> String, r: &RawRecord) -> Result<BoxGeom> {
    let t = take_vec(path, loc, "translation", &r.translation, 3)?;
    let s = take_vec(path, loc, "size", &r.size, 3)?;
    let q = take_vec(path, loc, "rotation", &r.rotation, 4)?;
    let v = take_vec(path, loc, "velocity", &r.velocity, 2)?;
    let g = BoxGeom { translation: [t[0], t[1], t[2]], size: [s[0], s[1], s[2]], rotation: q, velocity: [v[0], v[1]] };
    check_geom(&g).map_err(|(field, msg)| Error::field(path, loc(), field, msg))?;
    Ok(g)
}

/// The checks a box's numbers get wherever they come from (a file's record, or arrays given to
/// the Python package's `Tracker.step`): finite, within ±[`MAX_ABS`], sizes ≥ 0, a non-zero
/// quaternion. The error names the field.
pub fn check_geom(g: &BoxGeom) -> std::result::Result<(), (&'static str, String)> {
    let fields: [(&'static str, &[f64]); 4] =
        [("translation", &g.translation), ("size", &g.size), ("rotation", &g.rotation), ("velocity", &g.velocity)];
    for (name, vals) in fields {
        if let Some(x) = vals.iter().find(|x| !x.is_finite()) {
            return Err((name, format!("not a finite number: {x}")));
        }
        if let Some(x) = vals.iter().find(|x| x.abs() > MAX_ABS) {
            return Err((name, format!("{x:e} is outside ±{MAX_ABS:e}")));
        }
        if name == "size" && vals.iter().any(|&x| x < 0.0) {
            return Err((name, format!("negative size {vals:?}")));
        }
        if name == "rotation" && vals.iter().map(|x| x * x).sum::<f64>() == 0.0 {
            return Err((name, "zero quaternion".into()));
        }
    }
    Ok(())
}

/// A score field, transformed and checked to be in [0, 1].
pub fn score_of(path: &Path, loc: &dyn Fn() -> String, name: &str, v: Option<f64>, tr: ScoreTransform) -> Result<f64> {
    let raw = v.ok_or_else(|| Error::field(path, loc(), name, "missing"))?;
    let hint = match name {
        // A detector's logits can be read through a sigmoid; a tracker's scores are its own.
        "tracking_score" => "tracking results' scores are probabilities: the tracker must write them in [0, 1]",
        _ => "if the detector writes logits, pass --score-transform sigmoid",
    };
    check_score(raw, tr, hint).map_err(|msg| Error::field(path, loc(), name, msg))
}

/// A score, transformed and checked to be finite and then in [0, 1]; `hint` says what to do
/// about one outside.
pub fn check_score(raw: f64, tr: ScoreTransform, hint: &str) -> std::result::Result<f64, String> {
    if !raw.is_finite() {
        return Err(format!("not a finite number: {raw}"));
    }
    let s = tr.apply(raw);
    if !(0.0..=1.0).contains(&s) {
        return Err(format!("score {raw} is outside [0, 1] ({hint})"));
    }
    Ok(s)
}

fn check_token(path: &Path, loc: &dyn Fn() -> String, token: &str, r: &RawRecord) -> Result<()> {
    match &r.sample_token {
        Some(t) if t != token => {
            Err(Error::field(path, loc(), "sample_token", format!("is {t}, but the box is listed under {token}")))
        }
        _ => Ok(()),
    }
}

/// Validates a detection results file into detections.
pub fn validate_detections(path: &Path, raw: RawResults, opts: DetectionOptions) -> Result<DetectionSet> {
    let mut set = DetectionSet { meta: raw.meta, ..Default::default() };
    let mut skipped: HashMap<String, usize> = HashMap::new();
    for (token, records) in raw.results {
        let mut dets = Vec::with_capacity(records.len());
        let mut n_skipped = 0;
        for (i, r) in records.into_iter().enumerate() {
            let loc = || record(&token, i);
            check_token(path, &loc, &token, &r)?;
            let name =
                r.detection_name.as_deref().ok_or_else(|| Error::field(path, loc(), "detection_name", "missing"))?;
            let geom = geom_of(path, &loc, &r)?;
            let score = score_of(path, &loc, "detection_score", r.detection_score, opts.score_transform)?;
            let Some(class) = Class::from_name(name) else {
                if opts.skip_unknown_classes {
                    *skipped.entry(name.to_string()).or_default() += 1;
                    n_skipped += 1;
                    continue;
                }
                return Err(Error::field(
                    path,
                    loc(),
                    "detection_name",
                    format!(
                        "unknown class {name:?} (known: {}; pass --skip-unknown-classes to skip such boxes)",
                        Class::known()
                    ),
                ));
            };
            let mut extra = r.extra;
            // Tracking fields on a detection are carried through like any other extra field.
            if let Some(v) = r.tracking_name {
                extra.push(("tracking_name".into(), Value::String(v)));
            }
            if let Some(v) = r.tracking_score {
                extra.push(("tracking_score".into(), serde_json::json!(v)));
            }
            if let Some(v) = r.tracking_id {
                extra.push(("tracking_id".into(), v));
            }
            dets.push(Detection { geom, class, score, attribute: r.attribute_name.unwrap_or_default(), extra });
        }
        set.index.insert(token.clone(), set.samples.len());
        set.samples.push((token, dets, n_skipped));
    }
    let mut sk: Vec<(String, usize)> = skipped.into_iter().collect();
    sk.sort();
    set.skipped_classes = sk;
    Ok(set)
}

/// Reads and validates a detection results file.
pub fn read_detections(path: &Path, opts: DetectionOptions) -> Result<DetectionSet> {
    let bytes = read_file(path)?;
    let raw = parse_results(path, &bytes)?;
    drop(bytes);
    validate_detections(path, raw, opts)
}

/// A box of a tracking results file (tracking output, camera tracklets, evaluation input).
#[derive(Clone, Debug, PartialEq)]
pub struct TrackingBox {
    pub geom: BoxGeom,
    /// The class the tracker assigned (`tracking_name`).
    pub class: Class,
    pub score: f64,
    /// Written as a string in nuScenes; camera tracklet files may use integers.
    pub id: String,
    pub detection_name: Option<String>,
    pub attribute: String,
}

/// Validated tracking results, by sample token in file order.
#[derive(Debug, Default)]
pub struct TrackingSet {
    pub meta: Option<Value>,
    pub samples: Vec<(String, Vec<TrackingBox>)>,
    pub index: HashMap<String, usize>,
}

/// Validates tracking results. `tracking_name` may be any of the ten classes.
pub fn validate_tracking(path: &Path, raw: RawResults) -> Result<TrackingSet> {
    let mut set = TrackingSet { meta: raw.meta, ..Default::default() };
    for (token, records) in raw.results {
        let mut boxes = Vec::with_capacity(records.len());
        for (i, r) in records.into_iter().enumerate() {
            let loc = || record(&token, i);
            check_token(path, &loc, &token, &r)?;
            let name =
                r.tracking_name.as_deref().ok_or_else(|| Error::field(path, loc(), "tracking_name", "missing"))?;
            let class = Class::from_name(name).ok_or_else(|| {
                Error::field(
                    path,
                    loc(),
                    "tracking_name",
                    format!("unknown class {name:?} (known: {})", Class::known()),
                )
            })?;
            let geom = geom_of(path, &loc, &r)?;
            let score = score_of(path, &loc, "tracking_score", r.tracking_score, ScoreTransform::None)?;
            let id = match r.tracking_id {
                Some(Value::String(s)) => s,
                Some(Value::Number(n)) => n.to_string(),
                Some(other) => {
                    return Err(Error::field(
                        path,
                        loc(),
                        "tracking_id",
                        format!("expected a string or an integer, found {other}"),
                    ))
                }
                None => return Err(Error::field(path, loc(), "tracking_id", "missing")),
            };
            boxes.push(TrackingBox {
                geom,
                class,
                score,
                id,
                detection_name: r.detection_name,
                attribute: r.attribute_name.unwrap_or_default(),
            });
        }
        set.index.insert(token.clone(), set.samples.len());
        set.samples.push((token, boxes));
    }
    Ok(set)
}

pub fn read_tracking(path: &Path) -> Result<TrackingSet> {
    let bytes = read_file(path)?;
    let raw = parse_results(path, &bytes)?;
    drop(bytes);
    validate_tracking(path, raw)
}

/// The `meta` block of a submission.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Meta {
    pub use_camera: bool,
    pub use_lidar: bool,
    pub use_radar: bool,
    pub use_map: bool,
    pub use_external: bool,
}

impl Meta {
    pub fn lidar(use_camera: bool) -> Self {
        Meta { use_camera, use_lidar: true, use_radar: false, use_map: false, use_external: false }
    }
}

/// One box of the tracking output, keys in the submission order (spec §13).
#[derive(Serialize)]
pub struct TrackingOut<'a> {
    pub sample_token: &'a str,
    pub translation: [f64; 3],
    pub size: [f64; 3],
    pub rotation: [f64; 4],
    pub velocity: [f64; 2],
    pub tracking_id: &'a str,
    pub tracking_name: &'a str,
    pub tracking_score: f64,
}

impl<'a> TrackingOut<'a> {
    pub fn new(token: &'a str, g: &BoxGeom, id: &'a str, class: Class, score: f64) -> Self {
        TrackingOut {
            sample_token: token,
            translation: g.translation,
            size: g.size,
            rotation: g.rotation,
            velocity: g.velocity,
            tracking_id: id,
            tracking_name: class.name(),
            tracking_score: score,
        }
    }
}

/// Streams a results file: `{"results": {token: [items...]}, "meta": meta}`.
pub fn write_results<W: Write + ?Sized, T: Serialize, M: Serialize>(
    w: &mut W,
    samples: impl IntoIterator<Item = (impl AsRef<str>, impl IntoIterator<Item = T>)>,
    meta: &M,
) -> std::io::Result<()> {
    w.write_all(b"{\"results\": {")?;
    for (k, (token, items)) in samples.into_iter().enumerate() {
        if k > 0 {
            w.write_all(b", ")?;
        }
        serde_json::to_writer(&mut *w, token.as_ref())?;
        w.write_all(b": [")?;
        for (n, item) in items.into_iter().enumerate() {
            if n > 0 {
                w.write_all(b", ")?;
            }
            serde_json::to_writer(&mut *w, &item)?;
        }
        w.write_all(b"]")?;
    }
    w.write_all(b"}, \"meta\": ")?;
    serde_json::to_writer(&mut *w, meta)?;
    w.write_all(b"}\n")
}

/// A detection as written back to a detection results file, extras included.
pub struct DetectionOut<'a> {
    pub token: &'a str,
    pub det: &'a Detection,
}

impl Serialize for DetectionOut<'_> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let d = self.det;
        let mut m = s.serialize_map(Some(8 + d.extra.len()))?;
        m.serialize_entry("sample_token", self.token)?;
        m.serialize_entry("translation", &d.geom.translation)?;
        m.serialize_entry("size", &d.geom.size)?;
        m.serialize_entry("rotation", &d.geom.rotation)?;
        m.serialize_entry("velocity", &d.geom.velocity)?;
        m.serialize_entry("detection_name", d.class.name())?;
        m.serialize_entry("detection_score", &d.score)?;
        m.serialize_entry("attribute_name", &d.attribute)?;
        for (k, v) in &d.extra {
            m.serialize_entry(k, v)?;
        }
        m.end()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p() -> &'static Path {
        Path::new("dets.json")
    }

    const BOX: &str = r#"{"sample_token": "a", "translation": [1, 2, 3], "size": [1, 2, 1.5], "rotation": [1, 0, 0, 0], "velocity": [0.5, 0], "detection_name": "car", "detection_score": 0.5, "attribute_name": "vehicle.moving", "num_pts": 7}"#;

    #[test]
    fn reads_boxes_and_keeps_extra_fields() {
        let s = format!(r#"{{"meta": {{"use_lidar": true}}, "results": {{"a": [{BOX}], "b": []}}}}"#);
        let raw = parse_results(p(), s.as_bytes()).unwrap();
        let set = validate_detections(p(), raw, DetectionOptions::default()).unwrap();
        assert_eq!(set.samples.len(), 2);
        let d = &set.samples[0].1[0];
        assert_eq!(d.class, Class::Car);
        assert_eq!(d.geom.translation, [1.0, 2.0, 3.0]);
        assert_eq!(d.extra, vec![("num_pts".to_string(), serde_json::json!(7))]);
    }

    #[test]
    fn wrong_type_names_record_and_field_with_position() {
        let bad = BOX.replace("[1, 2, 3]", "[1, \"x\", 3]");
        let s = format!(r#"{{"results": {{"a": [{BOX}, {bad}]}}}}"#);
        let e = parse_results(p(), s.as_bytes()).unwrap_err().to_string();
        assert!(e.starts_with("dets.json:1:"), "{e}");
        assert!(e.contains("sample a, record 1, field `translation`"), "{e}");
    }
}
