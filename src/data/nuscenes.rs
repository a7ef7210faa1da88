//! A nuScenes dataroot: the minimal tables (spec nuscenes-eval §2.1), splits, frame order,
//! ground truth and ego poses.

use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;
use serde::Deserialize;

use super::error::{Error, Result};
use super::frames::FrameMeta;
use crate::detections::Class;

const SPLITS_JSON: &str = include_str!("../../data/nuscenes_splits.json");

/// Predefined split names (devkit 1.2.0) and the version suffix each requires.
pub const PREDEFINED_SPLITS: [(&str, &str); 7] = [
    ("train", "trainval"),
    ("val", "trainval"),
    ("test", "test"),
    ("mini_train", "mini"),
    ("mini_val", "mini"),
    ("train_detect", "trainval"),
    ("train_track", "trainval"),
];

/// The scene names of a predefined split (vendored from the devkit).
pub fn predefined_split(name: &str) -> Option<Vec<String>> {
    let all: HashMap<String, Vec<String>> = serde_json::from_str(SPLITS_JSON).expect("vendored splits are valid JSON");
    all.get(name).cloned()
}

/// The scene names of `split` for `version`: predefined, or from `<dataroot>/<version>/splits.json`.
pub fn split_scenes(dataroot: &Path, version: &str, split: &str) -> Result<Vec<String>> {
    if let Some(&(_, suffix)) = PREDEFINED_SPLITS.iter().find(|(n, _)| *n == split) {
        if !version.ends_with(suffix) {
            return Err(Error::file(
                &dataroot.join(version),
                format!("split {split:?} needs a version ending in {suffix:?}, got {version:?}"),
            ));
        }
        return Ok(predefined_split(split).expect("predefined split is vendored"));
    }
    let path = dataroot.join(version).join("splits.json");
    if !path.exists() {
        return Err(Error::file(
            &path,
            format!("{split:?} is not a predefined split, and there is no custom split file"),
        ));
    }
    let bytes = super::read::read_input(&path, super::read::Kind::Json)?;
    let mut custom: HashMap<String, Vec<String>> = super::read::parse_json(&path, &bytes)?;
    let scenes = custom.remove(split).ok_or_else(|| {
        let mut names: Vec<_> = custom.keys().cloned().collect();
        names.sort();
        Error::file(&path, format!("no split named {split:?} (it has: {})", names.join(", ")))
    })?;
    // A scene listed twice would be one scene to the evaluation but twice the user's count.
    let mut seen: HashMap<&str, usize> = HashMap::new();
    for (i, s) in scenes.iter().enumerate() {
        if let Some(first) = seen.insert(s.as_str(), i) {
            let msg = format!("split {split:?}: scene {s:?} is listed twice (items {} and {})", first + 1, i + 1);
            return Err(Error::file(&path, msg));
        }
    }
    Ok(scenes)
}

#[derive(Deserialize)]
struct SceneRec {
    token: String,
    name: String,
    first_sample_token: String,
}

#[derive(Deserialize)]
struct SampleRec {
    token: String,
    timestamp: i64,
    scene_token: String,
    #[serde(default)]
    next: String,
}

#[derive(Deserialize)]
struct SampleDataRec {
    token: String,
    sample_token: String,
    ego_pose_token: String,
    calibrated_sensor_token: String,
    is_key_frame: bool,
}

#[derive(Deserialize)]
struct CalibRec {
    token: String,
    sensor_token: String,
}

#[derive(Deserialize)]
struct SensorRec {
    token: String,
    channel: String,
}

#[derive(Deserialize)]
struct EgoPoseRec {
    token: String,
    translation: [f64; 3],
    // Not used by the evaluation (the devkit's minimal test tables have none), but checked
    // when there, as the sensors' reader checks it (issue 28, class 2: a zero or 3-number
    // rotation was accepted by `track --eval`).
    #[serde(default)]
    rotation: Option<[f64; 4]>,
}

#[derive(Deserialize)]
struct AnnRec<'a> {
    // Borrowed from the file's bytes: the annotation table is the largest one.
    #[serde(borrow)]
    token: std::borrow::Cow<'a, str>,
    #[serde(borrow)]
    sample_token: std::borrow::Cow<'a, str>,
    #[serde(borrow)]
    instance_token: std::borrow::Cow<'a, str>,
    translation: [f64; 3],
    size: [f64; 3],
    rotation: [f64; 4],
    num_lidar_pts: i64,
    num_radar_pts: i64,
}

#[derive(Deserialize)]
struct InstanceRec {
    token: String,
    category_token: String,
}

#[derive(Deserialize)]
struct CategoryRec {
    token: String,
    name: String,
}

/// A table's path. Every table of the version folder becomes an input of the command here,
/// whichever it reads (issue 28: `track --out D/v1.0-x/ego_pose.json` replaced a table).
fn table_path(dataroot: &Path, version: &str, name: &str) -> PathBuf {
    let dir = dataroot.join(version);
    super::atomic::note_inputs_in(&dir);
    dir.join(format!("{name}.json"))
}

pub(crate) fn read_table<T: DeserializeOwned + Record>(dataroot: &Path, version: &str, name: &str) -> Result<Vec<T>> {
    let path = table_path(dataroot, version, name);
    let bytes = super::read::read_input(&path, super::read::Kind::Json)?;
    let records: Vec<T> = super::read::parse_json(&path, &bytes)?;
    unique_records(&path, &records)?;
    Ok(records)
}

/// A table's record: its token, and the field besides it that names one record in the table
/// (a scene's name, a sensor's channel), if there is one.
pub(crate) trait Record {
    fn token(&self) -> &str;
    fn name(&self) -> Option<(&'static str, &str)> {
        None
    }
}

/// Each record once (issue 28, class 2: an annotation given twice was evaluated twice, a second
/// ego pose or scene of one token silently replaced the first). The same rule for every table.
pub(crate) fn unique_records<T: Record>(path: &Path, records: &[T]) -> Result<()> {
    // Fx, not SipHash: the annotation table has millions of records (the tokens are no
    // attacker's choice that a flooding of one hash bucket would matter for).
    let mut seen: rustc_hash::FxHashMap<(&str, &str), usize> = rustc_hash::FxHashMap::default();
    seen.reserve(records.len());
    for (i, r) in records.iter().enumerate() {
        for (field, v) in std::iter::once(("token", r.token())).chain(r.name()) {
            if let Some(first) = seen.insert((field, v), i) {
                let msg = format!("{v:?} is record {}'s too (each record once: which one would count?)", first + 1);
                return Err(Error::field(path, format!("record {}", i + 1), field, msg));
            }
        }
    }
    Ok(())
}

macro_rules! record {
    ($t:ty) => {
        impl Record for $t {
            fn token(&self) -> &str {
                &self.token
            }
        }
    };
    ($t:ty, $field:ident) => {
        impl Record for $t {
            fn token(&self) -> &str {
                &self.token
            }
            fn name(&self) -> Option<(&'static str, &str)> {
                Some((stringify!($field), &self.$field))
            }
        }
    };
}
pub(crate) use record;

record!(SceneRec, name);
record!(SampleRec);
record!(SampleDataRec);
record!(CalibRec);
record!(SensorRec, channel);
record!(EgoPoseRec);
record!(AnnRec<'_>);
record!(InstanceRec);
record!(CategoryRec, name);

/// The samples of a split in processing order: the sample table order (as the reference), each
/// scene's samples checked to be contiguous, chained by `next` and in time order.
#[derive(Debug)]
pub struct SplitSamples {
    pub frames: Vec<FrameMeta>,
    /// Timestamps in µs, parallel to `frames`.
    pub timestamps_us: Vec<i64>,
    /// Every sample token of the sample table, in the split or not.
    pub all: rustc_hash::FxHashSet<String>,
}

pub fn split_samples(dataroot: &Path, version: &str, split: &str) -> Result<SplitSamples> {
    let names: HashSet<String> = split_scenes(dataroot, version, split)?.into_iter().collect();
    let scenes: Vec<SceneRec> = read_table(dataroot, version, "scene")?;
    let samples: Vec<SampleRec> = read_table(dataroot, version, "sample")?;
    let sample_path = table_path(dataroot, version, "sample");
    let in_split: HashMap<&str, &SceneRec> =
        scenes.iter().filter(|s| names.contains(&s.name)).map(|s| (s.token.as_str(), s)).collect();
    if in_split.is_empty() {
        return Err(Error::file(
            &table_path(dataroot, version, "scene"),
            format!("none of the {} scenes of split {split:?} is in this database", names.len()),
        ));
    }
    let known: HashSet<&str> = scenes.iter().map(|s| s.name.as_str()).collect();
    let mut missing: Vec<&str> = names.iter().map(|n| n.as_str()).filter(|n| !known.contains(n)).collect();
    if !missing.is_empty() {
        missing.sort_unstable();
        return Err(Error::file(
            &table_path(dataroot, version, "scene"),
            format!(
                "{} of the {} scenes of split {split:?} are not in this database: {}",
                missing.len(),
                names.len(),
                first_names(&missing)
            ),
        ));
    }
    let scene_tokens: HashSet<&str> = scenes.iter().map(|s| s.token.as_str()).collect();
    let mut frames: Vec<FrameMeta> = Vec::new();
    let mut ts = Vec::new();
    let mut done: HashSet<&str> = HashSet::new();
    let mut prev: Option<&SampleRec> = None;
    for s in &samples {
        if !scene_tokens.contains(s.scene_token.as_str()) {
            return Err(Error::field(
                &sample_path,
                format!("sample {}", s.token),
                "scene_token",
                format!("scene {} is not in scene.json", s.scene_token),
            ));
        }
        // Leaving a scene of the split: its last sample must end the chain.
        if prev.is_some_and(|p| p.scene_token != s.scene_token) {
            chain_ends(&sample_path, prev, &in_split)?;
        }
        let Some(scene) = in_split.get(s.scene_token.as_str()) else {
            prev = None;
            continue;
        };
        let first = s.token == scene.first_sample_token;
        let loc = || format!("sample {}", s.token);
        if s.timestamp < 0 {
            // µs since 1970: a negative one is no time a log was recorded at (issue 28, class 2).
            return Err(Error::field(
                &sample_path,
                loc(),
                "timestamp",
                format!("{} is negative (µs since 1970)", s.timestamp),
            ));
        }
        if s.timestamp as f64 > super::frames::MAX_TIMESTAMP_S * 1e6 {
            let msg = format!("{} µs is past the year 5000 (µs since 1970)", s.timestamp);
            return Err(Error::field(&sample_path, loc(), "timestamp", msg));
        }
        match prev {
            Some(p) if p.scene_token == s.scene_token => {
                if first || p.next != s.token {
                    return Err(Error::field(&sample_path, loc(), "next", format!(
                        "samples of scene {} are not in chain order in the sample table (previous sample {} points to {:?})",
                        scene.name, p.token, p.next
                    )));
                }
                if s.timestamp < p.timestamp {
                    return Err(Error::field(
                        &sample_path,
                        loc(),
                        "timestamp",
                        format!("goes backwards inside scene {}", scene.name),
                    ));
                }
            }
            _ => {
                if !first {
                    return Err(Error::field(
                        &sample_path,
                        loc(),
                        "scene_token",
                        format!(
                            "samples of scene {} are not contiguous, or its first sample is not {}",
                            scene.name, scene.first_sample_token
                        ),
                    ));
                }
                if !done.insert(s.scene_token.as_str()) {
                    return Err(Error::field(
                        &sample_path,
                        loc(),
                        "scene_token",
                        format!("scene {} appears twice", scene.name),
                    ));
                }
            }
        }
        frames.push(FrameMeta {
            token: s.token.clone(),
            // Per frame µs → s as the reference converts (tracker spec §14.5).
            timestamp: (s.timestamp as f64) * 1e-6,
            first,
            scene: Some(scene.name.clone()),
        });
        ts.push(s.timestamp);
        prev = Some(s);
    }
    chain_ends(&sample_path, prev, &in_split)?;
    let all = samples.into_iter().map(|s| s.token).collect();
    Ok(SplitSamples { frames, timestamps_us: ts, all })
}

/// The last sample of a scene has an empty `next` (one pointing back into the scene would be a
/// cycle, one pointing elsewhere a chain the table does not hold).
fn chain_ends(path: &Path, last: Option<&SampleRec>, scenes: &HashMap<&str, &SceneRec>) -> Result<()> {
    let Some(p) = last.filter(|p| !p.next.is_empty()) else { return Ok(()) };
    let name = scenes.get(p.scene_token.as_str()).map_or(p.scene_token.as_str(), |s| s.name.as_str());
    Err(Error::field(
        path,
        format!("sample {}", p.token),
        "next",
        format!(
            "is {:?}, but it is the last sample of scene {name} in the sample table (a scene's chain ends with an empty next; a cycle or a missing sample?)",
            p.next
        ),
    ))
}

fn first_names(v: &[&str]) -> String {
    let mut s = v.iter().take(5).copied().collect::<Vec<_>>().join(", ");
    if v.len() > 5 {
        s.push_str(", …");
    }
    s
}

/// The nuScenes category of a tracking class, or a bike rack.
pub fn category_class(name: &str) -> Option<Class> {
    Some(match name {
        "vehicle.bicycle" => Class::Bicycle,
        "vehicle.bus.bendy" | "vehicle.bus.rigid" => Class::Bus,
        "vehicle.car" => Class::Car,
        "vehicle.motorcycle" => Class::Motorcycle,
        "human.pedestrian.adult"
        | "human.pedestrian.child"
        | "human.pedestrian.construction_worker"
        | "human.pedestrian.police_officer" => Class::Pedestrian,
        "vehicle.trailer" => Class::Trailer,
        "vehicle.truck" => Class::Truck,
        _ => return None,
    })
}

/// A ground-truth box of a tracking class.
#[derive(Clone, Debug, PartialEq)]
pub struct GtBox {
    pub instance: String,
    pub class: Class,
    pub translation: [f64; 3],
    pub size: [f64; 3],
    pub rotation: [f64; 4],
    /// num_lidar_pts + num_radar_pts.
    pub num_pts: i64,
}

impl GtBox {
    /// Its box (no velocity: the annotations have none).
    pub fn geom(&self) -> crate::detections::BoxGeom {
        crate::detections::BoxGeom {
            translation: self.translation,
            size: self.size,
            rotation: self.rotation,
            velocity: [0.0; 2],
        }
    }
}

/// One sample of the ground truth.
#[derive(Clone, Debug, PartialEq)]
pub struct GtSample {
    pub token: String,
    pub scene: String,
    pub timestamp_us: i64,
    /// Ego position from the key-frame LIDAR_TOP sample_data.
    pub ego: [f64; 3],
    /// Annotations of the seven tracking classes, in annotation-table order.
    pub boxes: Vec<GtBox>,
    /// Bike-rack annotations (translation, size, rotation), for the bike-rack filter.
    pub bike_racks: Vec<([f64; 3], [f64; 3], [f64; 4])>,
}

/// Ground truth of a split, samples in frame order.
#[derive(Clone, Debug, PartialEq)]
pub struct GroundTruth {
    pub samples: Vec<GtSample>,
}

/// Loads ground truth and ego poses of a split.
pub fn load_gt(dataroot: &Path, version: &str, split: &str) -> Result<GroundTruth> {
    let order = split_samples(dataroot, version, split)?;
    let want: HashMap<&str, usize> = order.frames.iter().enumerate().map(|(i, f)| (f.token.as_str(), i)).collect();

    let sensors: Vec<SensorRec> = read_table(dataroot, version, "sensor")?;
    let lidar: HashSet<String> = sensors.iter().filter(|s| s.channel == "LIDAR_TOP").map(|s| s.token.clone()).collect();
    let calib: Vec<CalibRec> = read_table(dataroot, version, "calibrated_sensor")?;
    let known_sensor: HashSet<&str> = sensors.iter().map(|s| s.token.as_str()).collect();
    if let Some(c) = calib.iter().find(|c| !known_sensor.contains(c.sensor_token.as_str())) {
        let msg = format!("{:?} is no record of sensor.json", c.sensor_token);
        let at = format!("calibrated_sensor {}", c.token);
        return Err(Error::field(&table_path(dataroot, version, "calibrated_sensor"), at, "sensor_token", msg));
    }
    let known_calib: HashSet<&str> = calib.iter().map(|c| c.token.as_str()).collect();
    let lidar_calib: HashSet<&str> =
        calib.iter().filter(|c| lidar.contains(&c.sensor_token)).map(|c| c.token.as_str()).collect();
    let sd: Vec<SampleDataRec> = read_table(dataroot, version, "sample_data")?;
    let mut pose_of: HashMap<String, (String, String)> = HashMap::new();
    for r in sd {
        // A dangling token is said as what it is (issue 28, class 9: it read as "no key-frame
        // LIDAR_TOP sample_data").
        if want.contains_key(r.sample_token.as_str()) && !known_calib.contains(r.calibrated_sensor_token.as_str()) {
            let msg = format!("{:?} is no record of calibrated_sensor.json", r.calibrated_sensor_token);
            let at = format!("sample_data {}", r.token);
            return Err(Error::field(
                &table_path(dataroot, version, "sample_data"),
                at,
                "calibrated_sensor_token",
                msg,
            ));
        }
        if r.is_key_frame
            && want.contains_key(r.sample_token.as_str())
            && lidar_calib.contains(r.calibrated_sensor_token.as_str())
        {
            if let Some((other, _)) = pose_of.get(&r.sample_token) {
                let msg = format!(
                    "sample {} has a second key-frame LIDAR_TOP sample_data (the first is {other}): which ego pose would count?",
                    r.sample_token
                );
                return Err(Error::field(
                    &table_path(dataroot, version, "sample_data"),
                    format!("sample_data {}", r.token),
                    "sample_token",
                    msg,
                ));
            }
            pose_of.insert(r.sample_token, (r.token, r.ego_pose_token));
        }
    }
    let poses: Vec<EgoPoseRec> = read_table(dataroot, version, "ego_pose")?;
    let needed: HashSet<&str> = pose_of.values().map(|(_, p)| p.as_str()).collect();
    let pose_path = table_path(dataroot, version, "ego_pose");
    let mut pose: HashMap<String, [f64; 3]> = HashMap::new();
    for (i, p) in poses.into_iter().enumerate().filter(|(_, p)| needed.contains(p.token.as_str())) {
        let at = || format!("record {} (token {})", i + 1, p.token);
        checked(&pose_path, &at, p.translation, [0.0; 3], p.rotation.unwrap_or([1.0, 0.0, 0.0, 0.0]))?;
        pose.insert(p.token, p.translation);
    }

    let cats: Vec<CategoryRec> = read_table(dataroot, version, "category")?;
    let cat: HashMap<String, String> = cats.into_iter().map(|c| (c.token, c.name)).collect();
    let inst: Vec<InstanceRec> = read_table(dataroot, version, "instance")?;
    let inst_cat: HashMap<String, String> = inst.into_iter().map(|i| (i.token, i.category_token)).collect();

    let mut samples: Vec<GtSample> = order
        .frames
        .iter()
        .zip(&order.timestamps_us)
        .map(|(f, &ts)| {
            let sd_path = table_path(dataroot, version, "sample_data");
            let (sd, p) = pose_of.get(&f.token).ok_or_else(|| {
                let msg = format!("sample {} has no key-frame LIDAR_TOP sample_data with an ego pose", f.token);
                Error::file(&sd_path, msg)
            })?;
            // Every pose a sample needs is in `pose` once read: one missing is a dangling token.
            let ego = pose.get(p).copied().ok_or_else(|| {
                let msg = format!("{p:?} is no record of ego_pose.json");
                Error::field(&sd_path, format!("sample_data {sd}"), "ego_pose_token", msg)
            })?;
            Ok(GtSample {
                token: f.token.clone(),
                scene: f.scene.clone().unwrap_or_default(),
                timestamp_us: ts,
                ego,
                boxes: Vec::new(),
                bike_racks: Vec::new(),
            })
        })
        .collect::<Result<_>>()?;

    let ann_path = table_path(dataroot, version, "sample_annotation");
    let ann_bytes = super::read::read_input(&ann_path, super::read::Kind::Json)?;
    let anns: Vec<AnnRec> = super::read::parse_json(&ann_path, &ann_bytes)?;
    unique_records(&ann_path, &anns)?;
    // Each instance once per sample: a second box of one object in one frame is a duplicate
    // the metrics would count as a second object (issue 28, class 2).
    let mut annotated: rustc_hash::FxHashMap<(&str, &str), usize> = rustc_hash::FxHashMap::default();
    annotated.reserve(anns.len());
    for (i, a) in anns.iter().enumerate() {
        let at = || format!("record {} (token {})", i + 1, a.token);
        if !order.all.contains(a.sample_token.as_ref()) {
            let msg = format!("{:?} is no sample of sample.json", a.sample_token);
            return Err(Error::field(&ann_path, at(), "sample_token", msg));
        }
        for (field, n) in [("num_lidar_pts", a.num_lidar_pts), ("num_radar_pts", a.num_radar_pts)] {
            if n < 0 {
                return Err(Error::field(&ann_path, at(), field, format!("{n} is negative (a count of points)")));
            }
        }
        if let Some(first) = annotated.insert((a.sample_token.as_ref(), a.instance_token.as_ref()), i) {
            let msg = format!(
                "instance {} is annotated twice in sample {} (records {} and {}): one object, one box per sample",
                a.instance_token,
                a.sample_token,
                first + 1,
                i + 1
            );
            return Err(Error::field(&ann_path, at(), "instance_token", msg));
        }
    }
    drop(annotated);
    for (i, a) in anns.into_iter().enumerate() {
        let Some(&k) = want.get(a.sample_token.as_ref()) else {
            continue;
        };
        let at = || format!("record {} (token {})", i + 1, a.token);
        checked(&ann_path, &at, a.translation, a.size, a.rotation)?;
        let cat_token = inst_cat.get(a.instance_token.as_ref()).ok_or_else(|| {
            let msg = format!("{:?} is no record of instance.json", a.instance_token);
            Error::field(&ann_path, at(), "instance_token", msg)
        })?;
        let cat_name = cat.get(cat_token).ok_or_else(|| {
            let msg = format!("{cat_token:?} is no record of category.json");
            let at = format!("instance {}", a.instance_token);
            Error::field(&table_path(dataroot, version, "instance"), at, "category_token", msg)
        })?;
        if cat_name == "static_object.bicycle_rack" {
            samples[k].bike_racks.push((a.translation, a.size, a.rotation));
        } else if let Some(class) = category_class(cat_name) {
            samples[k].boxes.push(GtBox {
                instance: a.instance_token.into_owned(),
                class,
                translation: a.translation,
                size: a.size,
                rotation: a.rotation,
                num_pts: a.num_lidar_pts + a.num_radar_pts,
            });
        }
    }
    Ok(GroundTruth { samples })
}

/// The checks a detection's box gets, for a ground-truth box or an ego position (issue 28,
/// class 2: a 1e308 translation or a negative size was read as is): finite, within ±1e6,
/// sizes ≥ 0, a non-zero quaternion. The error names the table, record and field.
fn checked(path: &Path, at: &dyn Fn() -> String, t: [f64; 3], s: [f64; 3], q: [f64; 4]) -> Result<()> {
    let g = crate::detections::BoxGeom { translation: t, size: s, rotation: q, velocity: [0.0; 2] };
    super::results::check_geom(&g).map_err(|(field, msg)| Error::field(path, at(), field, msg))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vendored_split_sizes() {
        let n = |s: &str| predefined_split(s).unwrap().len();
        assert_eq!((n("train"), n("val"), n("test")), (700, 150, 150));
        assert_eq!((n("mini_train"), n("mini_val"), n("train_detect"), n("train_track")), (8, 2, 350, 350));
        assert_eq!(predefined_split("mini_val").unwrap(), vec!["scene-0103", "scene-0916"]);
        let val: HashSet<_> = predefined_split("val").unwrap().into_iter().collect();
        assert!(predefined_split("mini_val").unwrap().iter().all(|s| val.contains(s)));
        let train: HashSet<_> = predefined_split("train").unwrap().into_iter().collect();
        assert!(!predefined_split("mini_train").unwrap().iter().all(|s| train.contains(s)));
    }

    #[test]
    fn predefined_split_needs_matching_version() {
        let e = split_scenes(Path::new("/nonexistent"), "v1.0-mini", "val").unwrap_err().to_string();
        assert!(e.contains("trainval"), "{e}");
        assert!(split_scenes(Path::new("/nonexistent"), "v1.0-trainval", "val").is_ok());
    }
}
