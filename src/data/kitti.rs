//! KITTI tracking files: AB3DMOT-style detections (15 comma-separated columns), label_02 ground
//! truth (17 space-separated columns), the sequence map; the camera-to-tracker coordinate
//! change; frames in sequence and frame order at 10 Hz.
//!
//! KITTI boxes are in rectified camera coordinates (x right, y down, z forward), located at the
//! centre of their bottom face, size h w l, yaw `ry` about the camera's y axis. The tracker works
//! in a z-up frame with the bird's-eye view in x-y, so boxes are converted on reading:
//! X = z_cam (forward), Y = −x_cam (left), Z = −y_cam + h/2 (up, box centre), yaw = −ry − π/2
//! (ry = 0 is a length along +x_cam, that is −Y), size [w, l, h] as nuScenes stores it.

use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use super::error::{Error, Result};
use super::results::ScoreTransform;
use crate::detections::{BoxGeom, Class, Detection, Frame};
use crate::geometry::{quat_yaw, yaw_quat};

/// KITTI's evaluated classes as the tracker's classes.
pub fn class_of(name: &str) -> Option<Class> {
    match name {
        "Car" => Some(Class::Car),
        "Pedestrian" => Some(Class::Pedestrian),
        "Cyclist" => Some(Class::Bicycle),
        _ => None,
    }
}

pub fn class_name(c: Class) -> &'static str {
    match c {
        Class::Car => "Car",
        Class::Pedestrian => "Pedestrian",
        Class::Bicycle => "Cyclist",
        _ => "DontCare",
    }
}

/// A KITTI 3D box in camera coordinates, as the files hold it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CamBox {
    pub h: f64,
    pub w: f64,
    pub l: f64,
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub ry: f64,
}

impl CamBox {
    /// The box in the tracker's z-up frame.
    pub fn geom(&self) -> BoxGeom {
        BoxGeom {
            translation: [self.z, -self.x, -self.y + self.h / 2.0],
            size: [self.w, self.l, self.h],
            rotation: yaw_quat(wrap(-self.ry - PI / 2.0)),
            velocity: [0.0, 0.0],
        }
    }

    /// Back from the tracker's frame.
    pub fn from_geom(g: &BoxGeom) -> CamBox {
        let [w, l, h] = g.size;
        let yaw = quat_yaw(g.rotation);
        CamBox {
            h,
            w,
            l,
            x: -g.translation[1],
            y: -(g.translation[2] - h / 2.0),
            z: g.translation[0],
            ry: wrap(-yaw - PI / 2.0),
        }
    }
}

/// An angle in [−π, π).
pub fn wrap(a: f64) -> f64 {
    let mut a = a % (2.0 * PI);
    if a >= PI {
        a -= 2.0 * PI;
    }
    if a < -PI {
        a += 2.0 * PI;
    }
    a
}

/// One row of a detection file.
#[derive(Clone, Debug, PartialEq)]
pub struct KittiDet {
    pub frame: u32,
    /// The file's line, for errors found after parsing.
    pub line: usize,
    pub class: Class,
    pub bbox2d: [f64; 4],
    /// As in the file (PointRCNN writes logits).
    pub score: f64,
    pub cam: CamBox,
    pub alpha: f64,
}

/// One row of a label_02 file, or of a tracking result file (which adds a score column).
#[derive(Clone, Debug, PartialEq)]
pub struct KittiLabel {
    pub frame: u32,
    /// The file's line, for errors found after parsing.
    pub line: usize,
    /// −1 for DontCare.
    pub track_id: i64,
    /// Car, Van, Truck, Pedestrian, Person, Cyclist, Tram, Misc, DontCare (as in the file).
    pub kind: String,
    pub truncated: i64,
    pub occluded: i64,
    pub alpha: f64,
    pub bbox2d: [f64; 4],
    pub cam: CamBox,
    /// The 18th column of a result row.
    pub score: Option<f64>,
}

/// The largest frame number accepted: KITTI names frames with six digits (000000–999999). A
/// larger one is an error, before anything is allocated per frame.
pub const MAX_FRAME: u32 = 999_999;

/// The largest magnitude accepted for a coordinate, size, angle or pixel position: a finite but
/// absurd value (1e308) would overflow the geometry downstream.
pub const MAX_ABS: f64 = 1e6;

/// A finite number from column text, or an error naming file, line and field.
pub(crate) fn number(path: &Path, line: usize, s: &str, field: &str) -> Result<f64> {
    s.parse::<f64>()
        .ok()
        .filter(|v| v.is_finite())
        .ok_or_else(|| Error::field(path, format!("line {line}"), field, format!("not a finite number: {s:?}")))
}

/// A number within ±[`MAX_ABS`].
fn bounded(path: &Path, line: usize, s: &str, field: &str) -> Result<f64> {
    let v = number(path, line, s, field)?;
    if v.abs() > MAX_ABS {
        return Err(Error::field(path, format!("line {line}"), field, format!("{s} is outside ±{MAX_ABS:e}")));
    }
    Ok(v)
}

fn nums(path: &Path, line: usize, cols: &[&str], names: &[&str]) -> Result<Vec<f64>> {
    cols.iter().zip(names).map(|(c, n)| bounded(path, line, c, n)).collect()
}

/// The non-empty lines of a KITTI text file split into columns (at commas, trimmed, or at
/// white space), with their 1-based line numbers. A line whose column count `ok` refuses is an
/// error naming the file and line; `want` says what was expected.
pub(crate) fn columns<'t>(
    path: &'t Path,
    text: &'t str,
    comma: bool,
    ok: impl Fn(usize) -> bool + 't,
    want: &'t str,
) -> impl Iterator<Item = Result<(usize, Vec<&'t str>)>> + 't {
    text.lines().enumerate().filter(|(_, line)| !line.trim().is_empty()).map(move |(k, line)| {
        let c: Vec<&str> =
            if comma { line.split(',').map(str::trim).collect() } else { line.split_whitespace().collect() };
        if !ok(c.len()) {
            let msg = format!("expected {want}, found {}", c.len());
            return Err(Error::field(path, format!("line {}", k + 1), "columns", msg));
        }
        Ok((k + 1, c))
    })
}

/// How integer columns are read.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Integers {
    /// Integer text only.
    Strict,
    /// As the evaluation script reads them, `int(float(s))`: any finite number, truncated
    /// towards zero.
    Script,
}

fn int(path: &Path, line: usize, s: &str, name: &str, rule: Integers) -> Result<i64> {
    let bad = || Error::field(path, format!("line {line}"), name, format!("not an integer: {s:?}"));
    match rule {
        Integers::Strict => s.parse::<i64>().map_err(|_| bad()),
        Integers::Script => {
            let v = number(path, line, s, name)?;
            // Beyond ±2^63 the truncation would saturate: no such integer is meant.
            if v.abs() >= 9.2e18 {
                return Err(bad());
            }
            Ok(v.trunc() as i64)
        }
    }
}

/// A frame number in 0..=[`MAX_FRAME`].
fn frame_number(path: &Path, line: usize, s: &str, rule: Integers) -> Result<u32> {
    let at = || format!("line {line}");
    let f = match rule {
        Integers::Strict => s
            .parse::<i64>()
            .map(|v| v as f64)
            .map_err(|_| Error::field(path, at(), "frame", format!("not an integer: {s:?}")))?,
        Integers::Script => number(path, line, s, "frame")?,
    };
    if f < 0.0 {
        return Err(Error::field(path, at(), "frame", "negative"));
    }
    if f.trunc() > MAX_FRAME as f64 {
        let msg = format!("{s} is past the last KITTI frame number {MAX_FRAME} (frames have six digits)");
        return Err(Error::field(path, at(), "frame", msg));
    }
    Ok(f.trunc() as u32)
}

/// Sizes h, w, l must not be negative (DontCare regions write −1).
fn check_size(path: &Path, line: usize, cam: &CamBox) -> Result<()> {
    if cam.h < 0.0 || cam.w < 0.0 || cam.l < 0.0 {
        let msg = format!("negative size (h w l = {} {} {})", cam.h, cam.w, cam.l);
        return Err(Error::field(path, format!("line {line}"), "h w l", msg));
    }
    Ok(())
}

const DET_FIELDS: [&str; 15] =
    ["frame", "type", "x1", "y1", "x2", "y2", "score", "h", "w", "l", "x", "y", "z", "rotation_y", "alpha"];

/// Reads `detections/pointrcnn_<Class>/<seq>.txt`.
pub fn read_detections(path: &Path) -> Result<Vec<KittiDet>> {
    parse_detections(path, &super::read::read_text(path)?)
}

/// Parses the text of a detection file; `path` names it in errors.
pub fn parse_detections(path: &Path, text: &str) -> Result<Vec<KittiDet>> {
    let mut out = Vec::new();
    for row in columns(path, text, true, |n| n == 15, "15") {
        let (ln, c) = row?;
        let frame = frame_number(path, ln, c[0], Integers::Strict)?;
        let class = match int(path, ln, c[1], "type", Integers::Strict)? {
            1 => Class::Pedestrian,
            2 => Class::Car,
            3 => Class::Bicycle,
            t => return Err(Error::field(path, format!("line {ln}"), "type", format!("{t} is not 1, 2 or 3"))),
        };
        let v = nums(path, ln, &c[2..], &DET_FIELDS[2..])?;
        let cam = CamBox { h: v[5], w: v[6], l: v[7], x: v[8], y: v[9], z: v[10], ry: v[11] };
        check_size(path, ln, &cam)?;
        out.push(KittiDet { frame, line: ln, class, bbox2d: [v[0], v[1], v[2], v[3]], score: v[4], cam, alpha: v[12] });
    }
    Ok(out)
}

/// The label_02 columns (and the first 17 of a tracking result row).
pub(crate) const LABEL_FIELDS: [&str; 17] = [
    "frame",
    "track_id",
    "type",
    "truncated",
    "occluded",
    "alpha",
    "x1",
    "y1",
    "x2",
    "y2",
    "h",
    "w",
    "l",
    "x",
    "y",
    "z",
    "rotation_y",
];

/// Reads `label_02/<seq>.txt` (integer columns as integers).
pub fn read_labels(path: &Path) -> Result<Vec<KittiLabel>> {
    read_label_rows(path, Integers::Strict, false)
}

/// Reads a label_02 file, or with `results` a tracking result file (17 or 18 columns).
pub fn read_label_rows(path: &Path, integers: Integers, results: bool) -> Result<Vec<KittiLabel>> {
    parse_label_rows(path, &super::read::read_text(path)?, integers, results)
}

/// The one label_02 parser: 17 space-separated columns, or 18 with a score (`results`). A track
/// ID twice in one frame, a negative size (but for DontCare) and a frame number past
/// [`MAX_FRAME`] are errors. `path` names the file in errors.
pub fn parse_label_rows(path: &Path, text: &str, integers: Integers, results: bool) -> Result<Vec<KittiLabel>> {
    let mut out = Vec::new();
    let mut seen: std::collections::HashMap<(u32, i64), usize> = std::collections::HashMap::new();
    let want = if results { "17 or 18" } else { "17" };
    for row in columns(path, text, false, |n| n == 17 || (results && n == 18), want) {
        let (ln, c) = row?;
        let at = || format!("line {ln}");
        let frame = frame_number(path, ln, c[0], integers)?;
        let track_id = int(path, ln, c[1], "track_id", integers)?;
        if track_id < -1 {
            return Err(Error::field(path, at(), "track_id", format!("{track_id} is negative")));
        }
        let truncated = int(path, ln, c[3], "truncated", integers)?;
        let occluded = int(path, ln, c[4], "occluded", integers)?;
        let v = nums(path, ln, &c[5..17], &LABEL_FIELDS[5..])?;
        let cam = CamBox { h: v[5], w: v[6], l: v[7], x: v[8], y: v[9], z: v[10], ry: v[11] };
        if !c[2].eq_ignore_ascii_case("dontcare") {
            check_size(path, ln, &cam)?;
        }
        let score = if c.len() == 18 { Some(number(path, ln, c[17], "score")?) } else { None };
        if track_id != -1 {
            if let Some(first) = seen.insert((frame, track_id), ln) {
                return Err(Error::field(
                    path,
                    at(),
                    "track_id",
                    format!("track {track_id} appears twice in frame {frame} (first on line {first})"),
                ));
            }
        }
        out.push(KittiLabel {
            line: ln,
            frame,
            track_id,
            kind: c[2].to_string(),
            truncated,
            occluded,
            alpha: v[0],
            bbox2d: [v[1], v[2], v[3], v[4]],
            cam,
            score,
        });
    }
    Ok(out)
}

/// Reads a sequence map (`<seq> empty <first> <last>` per line): the sequences and their frame
/// counts, `last − first + 1` as the KITTI devkit counts them.
pub fn read_seqmap(path: &Path) -> Result<Vec<(String, u32)>> {
    parse_seqmap(path, &super::read::read_text(path)?)
}

/// A sequence name becomes a file name (`<seq>.txt` in four folders, and in the results folder):
/// no path separators, no `..`.
fn is_sequence_name(s: &str) -> bool {
    !s.is_empty() && s.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-')
}

/// Parses the text of a sequence map; `path` names it in errors.
pub fn parse_seqmap(path: &Path, text: &str) -> Result<Vec<(String, u32)>> {
    let mut out = Vec::new();
    for (k, line) in text.lines().enumerate() {
        let c: Vec<&str> = line.split_whitespace().collect();
        if c.is_empty() {
            continue;
        }
        if c.len() != 4 {
            return Err(Error::field(
                path,
                format!("line {}", k + 1),
                "columns",
                "expected `<seq> empty <first> <last>`",
            ));
        }
        if !is_sequence_name(c[0]) {
            let msg = format!("{:?} is not a sequence name (letters, digits, `_`, `-`)", c[0]);
            return Err(Error::field(path, format!("line {}", k + 1), "seq", msg));
        }
        let first = frame_number(path, k + 1, c[2], Integers::Strict)?;
        let last = frame_number(path, k + 1, c[3], Integers::Strict)?;
        // Twice, it would be tracked and written twice (issue 28: found as an output clash).
        if out.iter().any(|(s, _)| s == c[0]) {
            let msg = format!("sequence {} is listed twice", c[0]);
            return Err(Error::field(path, format!("line {}", k + 1), "seq", msg));
        }
        out.push((c[0].to_string(), (last as i64 - first as i64 + 1).max(0) as u32));
    }
    // Empty, the val split would be evaluated on nothing and pass (issue 28, class 2).
    if out.is_empty() {
        return Err(Error::file(path, "lists no sequence (each line: `<seq> empty <first> <last>`)"));
    }
    Ok(out)
}

/// A sequence's calibration (`calib/<seq>.txt`): the four camera projection matrices P0–P3
/// (3×4, row-major, rectified camera 0 coordinates to pixels), the rectifying rotation R0_rect
/// (3×3), and the LiDAR→camera and IMU→LiDAR extrinsics (3×4).
#[derive(Clone, Debug, PartialEq)]
pub struct Calib {
    pub p: [[f64; 12]; 4],
    pub r0_rect: [f64; 9],
    pub tr_velo_to_cam: [f64; 12],
    pub tr_imu_to_velo: [f64; 12],
}

/// Reads a calibration file. Keys are `P0:` … (the tracking devkit's `R_rect` / `Tr_velo_cam` /
/// `Tr_imu_velo` spellings are accepted too); every matrix must be present and complete.
pub fn read_calib(path: &Path) -> Result<Calib> {
    parse_calib(path, &super::read::read_text(path)?)
}

/// Parses the text of a calibration file; `path` names it in errors.
pub fn parse_calib(path: &Path, text: &str) -> Result<Calib> {
    let mut vals: Vec<(String, Vec<f64>)> = Vec::new();
    for (k, line) in text.lines().enumerate() {
        let mut it = line.split_whitespace();
        let Some(key) = it.next() else { continue };
        let key = key.trim_end_matches(':').to_string();
        let v = it.map(|c| number(path, k + 1, c, &key)).collect::<Result<Vec<f64>>>()?;
        vals.push((key, v));
    }
    let get = |names: &[&str], n: usize| -> Result<Vec<f64>> {
        let (key, v) = vals
            .iter()
            .find(|(k, _)| names.contains(&k.as_str()))
            .ok_or_else(|| Error::field(path, "file", names[0], "missing"))?;
        if v.len() != n {
            return Err(Error::field(path, "file", key, format!("expected {n} values, found {}", v.len())));
        }
        Ok(v.clone())
    };
    let arr12 = |v: Vec<f64>| -> [f64; 12] { v.try_into().expect("length checked") };
    Ok(Calib {
        p: [arr12(get(&["P0"], 12)?), arr12(get(&["P1"], 12)?), arr12(get(&["P2"], 12)?), arr12(get(&["P3"], 12)?)],
        r0_rect: get(&["R0_rect", "R_rect"], 9)?.try_into().expect("length checked"),
        tr_velo_to_cam: arr12(get(&["Tr_velo_to_cam", "Tr_velo_cam"], 12)?),
        tr_imu_to_velo: arr12(get(&["Tr_imu_to_velo", "Tr_imu_velo"], 12)?),
    })
}

impl Calib {
    /// Pixel position in the image of camera `cam` (2: the left colour camera the labels'
    /// 2D boxes refer to) of a point in rectified camera coordinates; None behind the camera.
    pub fn project(&self, cam: usize, x: [f64; 3]) -> Option<[f64; 2]> {
        let p = &self.p[cam];
        let row = |r: usize| p[4 * r] * x[0] + p[4 * r + 1] * x[1] + p[4 * r + 2] * x[2] + p[4 * r + 3];
        let w = row(2);
        (w > 1e-6).then(|| [row(0) / w, row(1) / w])
    }

    /// The 2D box (x1, y1, x2, y2) of a 3D box in the image of camera `cam`: the bounds of its
    /// projected corners, clipped to a `width × height` image (KITTI's labels are clipped so);
    /// None when a corner is behind the camera.
    pub fn box_2d(&self, cam: usize, b: &CamBox, width: f64, height: f64) -> Option<[f64; 4]> {
        let (s, c) = b.ry.sin_cos();
        let mut bb = [f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY];
        for (dx, dz) in [(1.0, 1.0), (1.0, -1.0), (-1.0, -1.0), (-1.0, 1.0)] {
            let (u, v) = (dx * b.l / 2.0, dz * b.w / 2.0);
            let (x, z) = (b.x + c * u + s * v, b.z - s * u + c * v);
            for y in [b.y, b.y - b.h] {
                let q = self.project(cam, [x, y, z])?;
                bb = [bb[0].min(q[0]), bb[1].min(q[1]), bb[2].max(q[0]), bb[3].max(q[1])];
            }
        }
        Some([
            bb[0].clamp(0.0, width - 1.0),
            bb[1].clamp(0.0, height - 1.0),
            bb[2].clamp(0.0, width - 1.0),
            bb[3].clamp(0.0, height - 1.0),
        ])
    }
}

/// The size of KITTI's image 2 in pixels (±2 px between sequences).
pub const IMAGE_2: (f64, f64) = (1242.0, 375.0);

/// A KITTI tracking root (`detections/`, `label_02/`, `calib/`, the seqmap).
#[derive(Clone, Debug, PartialEq)]
pub struct KittiRoot {
    root: PathBuf,
    /// Detector folder prefix: `pointrcnn` reads `detections/pointrcnn_<Class>/`.
    detector: String,
}

/// The token of a KITTI frame: `<seq>:<frame, 6 digits>`.
pub fn token(seq: &str, frame: u32) -> String {
    format!("{seq}:{frame:06}")
}

/// A results folder's file of sequence `seq` (`<dir>/<seq>.txt`), or an error naming it;
/// `which` says which sequences the folder must hold.
pub fn results_file(dir: &Path, seq: &str, which: &str) -> Result<PathBuf> {
    if !dir.is_dir() {
        let what = if dir.exists() { "not a folder" } else { "does not exist" };
        return Err(Error::file(dir, format!("{what}: KITTI results are a folder of <seq>.txt files")));
    }
    let p = result_file(dir, seq);
    if !p.is_file() {
        let why = match std::fs::symlink_metadata(&p) {
            Err(_) => format!("no results for sequence {seq} (one <seq>.txt per {which})"),
            Ok(m) if m.is_dir() => format!("the results of sequence {seq} are a folder, not a file"),
            Ok(m) if m.file_type().is_symlink() && !p.exists() => {
                format!("the results of sequence {seq} are a broken link")
            }
            Ok(_) => format!("the results of sequence {seq} are not a regular file"),
        };
        return Err(Error::field(&p, "file", "sequence", why));
    }
    Ok(p)
}

/// The frame number of a token made by [`token`] (0 for another token).
pub fn frame_of_token(token: &str) -> u32 {
    token.rsplit(':').next().and_then(|s| s.parse().ok()).unwrap_or(0)
}

impl KittiRoot {
    /// The root folder (label_02/, calib/, detections/, and velodyne/, image_02/ when there).
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// The root at `root`, reading detections of `detector` (`pointrcnn`; empty when only the
    /// labels are read).
    /// Its files are inputs of the command from here on, read now or later (labels, calibration,
    /// every detector's detections, the seqmap): no output replaces one (issue 28, class 1).
    pub fn new(root: impl Into<PathBuf>, detector: &str) -> Self {
        let root = KittiRoot { root: root.into(), detector: detector.to_string() };
        root.note_inputs();
        root
    }

    fn note_inputs(&self) {
        use super::atomic::note_inputs_in;
        note_inputs_in(&self.root);
        note_inputs_in(&self.root.join("label_02"));
        note_inputs_in(&self.root.join("calib"));
        let detectors = std::fs::read_dir(self.root.join("detections")).into_iter().flatten().flatten();
        for d in detectors {
            note_inputs_in(&d.path());
        }
    }

    pub fn path(&self) -> &Path {
        &self.root
    }

    pub fn detector(&self) -> &str {
        &self.detector
    }

    pub fn seqmap_file(&self) -> PathBuf {
        self.root.join("evaluate_tracking.seqmap.val")
    }

    /// The frame counts of the seqmap's sequences, empty without a seqmap.
    pub fn seqmap_counts(&self) -> Result<Vec<(String, u32)>> {
        let p = self.seqmap_file();
        if p.is_file() {
            read_seqmap(&p)
        } else {
            Ok(Vec::new())
        }
    }

    /// The sequences of a split: `val` (the seqmap), `train` (the other training sequences),
    /// `all`, or a comma-separated list of sequence names.
    pub fn sequences(&self, split: &str) -> Result<Vec<String>> {
        let seqmap = self.seqmap_file();
        let all: Vec<String> = (0..21).map(|i| format!("{i:04}")).collect();
        Ok(match split {
            "val" => read_seqmap(&seqmap)?.into_iter().map(|s| s.0).collect(),
            "train" => {
                let val: Vec<String> = read_seqmap(&seqmap)?.into_iter().map(|s| s.0).collect();
                all.into_iter().filter(|s| !val.contains(s)).collect()
            }
            "all" => all,
            list => {
                let seqs: Vec<String> = list.split(',').map(|s| s.trim().to_string()).collect();
                if let Some(bad) = seqs.iter().find(|s| !is_sequence_name(s)) {
                    let msg = format!("split {list:?}: {bad:?} is not a sequence name (letters, digits, `_`, `-`)");
                    return Err(Error::file(&self.root, msg));
                }
                // Each sequence once: twice would track and write it twice, with repeated IDs.
                if let Some((i, s)) = seqs.iter().enumerate().find(|(i, s)| seqs[..*i].contains(s)) {
                    let msg = format!("split {list:?}: sequence {s} is given twice (item {})", i + 1);
                    return Err(Error::file(&self.root, msg));
                }
                seqs
            }
        })
    }

    /// A frame past a sequence's last frame in the seqmap is an error: every frame up to the
    /// last one is tracked and recorded, so one stray row at frame 999 999 would make a
    /// million empty frames (issue 28, class 6). Sequences the seqmap lacks have no bound.
    fn within_seqmap(
        &self,
        path: &Path,
        seq: &str,
        count: Option<u32>,
        rows: impl Iterator<Item = (u32, usize)>,
    ) -> Result<()> {
        let Some(n) = count else { return Ok(()) };
        for (frame, line) in rows {
            if frame >= n {
                let msg = format!(
                    "{frame} is past the sequence's last frame {} ({} gives sequence {seq} {n} frames)",
                    n.saturating_sub(1),
                    self.seqmap_file().display()
                );
                return Err(Error::field(path, format!("line {line}"), "frame", msg));
            }
        }
        Ok(())
    }

    pub fn detection_file(&self, class: &str, seq: &str) -> PathBuf {
        self.root.join("detections").join(format!("{}_{class}", self.detector)).join(format!("{seq}.txt"))
    }

    pub fn calib_file(&self, seq: &str) -> PathBuf {
        self.root.join("calib").join(format!("{seq}.txt"))
    }

    pub fn label_file(&self, seq: &str) -> PathBuf {
        self.root.join("label_02").join(format!("{seq}.txt"))
    }

    /// Frames of the sequences, in sequence and frame order, 10 Hz; every frame from 0 to the
    /// last frame of the labels (or of the detections, without labels). Detections of the three
    /// classes, in file order Car, Pedestrian, Cyclist. Detections keep their row as `extra`.
    pub fn frames(&self, seqs: &[String], transform: ScoreTransform) -> Result<Vec<Frame>> {
        let mut out = Vec::new();
        let counts = self.seqmap_counts()?;
        for seq in seqs {
            let count = counts.iter().find(|(s, _)| s == seq).map(|(_, n)| *n);
            let mut dets: Vec<KittiDet> = Vec::new();
            for class in ["Car", "Pedestrian", "Cyclist"] {
                let p = self.detection_file(class, seq);
                let d = read_detections(&p)?;
                self.within_seqmap(&p, seq, count, d.iter().map(|d| (d.frame, d.line)))?;
                dets.extend(d);
            }
            let lp = self.label_file(seq);
            let last_label = if lp.is_file() {
                let l = read_labels(&lp)?;
                self.within_seqmap(&lp, seq, count, l.iter().map(|l| (l.frame, l.line)))?;
                l.iter().map(|l| l.frame).max()
            } else {
                None
            };
            let last_det = dets.iter().map(|d| d.frame).max();
            let n = last_label.max(last_det).map_or(0, |m| m + 1);
            let mut frames: Vec<Frame> = (0..n)
                .map(|f| Frame {
                    token: token(seq, f),
                    timestamp: f as f64 * 0.1,
                    first: f == 0,
                    scene: seq.clone(),
                    detections: Vec::new(),
                    skipped_unknown: 0,
                })
                .collect();
            for d in dets {
                let score = transform.apply(d.score);
                frames[d.frame as usize].detections.push(Detection {
                    geom: d.cam.geom(),
                    class: d.class,
                    score,
                    attribute: String::new(),
                    extra: vec![
                        ("alpha".into(), serde_json::json!(d.alpha)),
                        ("bbox".into(), serde_json::json!(d.bbox2d)),
                    ],
                });
            }
            out.extend(frames);
        }
        Ok(out)
    }
}

/// Tracking results in the KITTI tracking format, the text of one `<seq>.txt` per sequence:
/// `frame id type truncated occluded alpha x1 y1 x2 y2 h w l x y z ry score`, as AB3DMOT writes
/// them (truncation and occlusion −1; the 2D box and alpha of the detection the box came from).
pub fn render_results(frames: &[Frame], outputs: &[Vec<crate::tracker::OutputBox>]) -> Vec<(String, String)> {
    render_results_with(frames, outputs, &|_, _| None)
}

/// [`render_results`], with `box_2d` giving the 2D box of a box whose detection has none (a
/// box with no detection behind it): the evaluation ignores a box whose 2D box is under 25 px
/// high, so a row of −1s is never counted.
pub fn render_results_with(
    frames: &[Frame],
    outputs: &[Vec<crate::tracker::OutputBox>],
    box_2d: &dyn Fn(&Frame, &crate::tracker::OutputBox) -> Option<[f64; 4]>,
) -> Vec<(String, String)> {
    use std::fmt::Write as _;
    let mut files: Vec<(String, String)> = Vec::new();
    for (f, out) in frames.iter().zip(outputs) {
        if files.last().is_none_or(|(s, _)| *s != f.scene) {
            files.push((f.scene.clone(), String::new()));
        }
        let text = &mut files.last_mut().expect("pushed").1;
        let frame_no = frame_of_token(&f.token);
        for b in out {
            let c = CamBox::from_geom(&b.geom);
            let det = frames.get(b.src.frame as usize).and_then(|g| g.detections.get(b.src.index as usize));
            let extra = |k: &str| det.and_then(|d| d.extra.iter().find(|e| e.0 == k).map(|e| e.1.clone()));
            let alpha = extra("alpha").and_then(|v| v.as_f64()).unwrap_or(-10.0);
            let bb: Vec<f64> = extra("bbox")
                .and_then(|v| serde_json::from_value(v).ok())
                .or_else(|| box_2d(f, b).map(|q| q.to_vec()))
                .unwrap_or_else(|| vec![-1.0, -1.0, -1.0, -1.0]);
            let _ = writeln!(
                text,
                "{frame_no} {} {} -1 -1 {alpha:.6} {:.4} {:.4} {:.4} {:.4} {:.6} {:.6} {:.6} {:.6} {:.6} {:.6} {:.6} {:.6}",
                b.id,
                class_name(b.class),
                bb[0],
                bb[1],
                bb[2],
                bb[3],
                c.h,
                c.w,
                c.l,
                c.x,
                c.y,
                c.z,
                c.ry,
                b.score
            );
        }
    }
    files
}

/// Writes the texts of [`render_results`] into `dir` as `<seq>.txt`, atomically as a set (all
/// or none). Returns the files written.
pub fn write_results(dir: &Path, texts: &[(String, String)]) -> Result<Vec<PathBuf>> {
    let mut set = super::atomic::OutputSet::new();
    let written = add_results(&mut set, dir, texts)?;
    set.commit()?;
    Ok(written)
}

/// The result file of a sequence in a results folder.
pub fn result_file(dir: &Path, seq: &str) -> PathBuf {
    dir.join(format!("{seq}.txt"))
}

/// Adds the result files to `set` (they land with the command's other outputs); see
/// [`write_results`].
pub fn add_results(set: &mut super::atomic::OutputSet, dir: &Path, texts: &[(String, String)]) -> Result<Vec<PathBuf>> {
    set.create_dir(dir)?;
    let mut written = Vec::new();
    for (seq, text) in texts {
        let p = result_file(dir, seq);
        set.write(&p, |w| w.write_all(text.as_bytes()))?;
        written.push(p);
    }
    Ok(written)
}

/// The labels of the frames' sequences as per-frame ground truth for the recorder: boxes of the
/// three evaluated classes (Car, Pedestrian, Cyclist; Van, Person, Tram, Misc and DontCare
/// regions are left out), instance `<seq>:<track_id>`, the sensor at the origin.
pub fn ground_truth(root: &KittiRoot, frames: &[Frame]) -> Result<super::nuscenes::GroundTruth> {
    use super::nuscenes::{GroundTruth, GtBox, GtSample};
    let mut samples = Vec::with_capacity(frames.len());
    let mut cache: Option<(String, Vec<KittiLabel>)> = None;
    for f in frames {
        if cache.as_ref().is_none_or(|c| c.0 != f.scene) {
            cache = Some((f.scene.clone(), read_labels(&root.label_file(&f.scene))?));
        }
        let labels = &cache.as_ref().expect("set").1;
        let frame_no = frame_of_token(&f.token);
        let boxes = labels
            .iter()
            .filter(|l| l.frame == frame_no)
            .filter_map(|l| {
                let class = class_of(&l.kind)?;
                let g = l.cam.geom();
                Some(GtBox {
                    instance: format!("{}:{}", f.scene, l.track_id),
                    class,
                    translation: g.translation,
                    size: g.size,
                    rotation: g.rotation,
                    num_pts: 1,
                })
            })
            .collect();
        samples.push(GtSample {
            token: f.token.clone(),
            scene: f.scene.clone(),
            timestamp_us: (f.timestamp * 1e6).round() as i64,
            ego: [0.0, 0.0, 0.0],
            boxes,
            bike_racks: Vec::new(),
        });
    }
    Ok(GroundTruth { samples })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_results_folders_missing_or_odd_sequence_file_is_named_with_its_cause() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let err = |p: &Path| results_file(p, "0001", "sequence").unwrap_err().to_string();
        assert!(err(&d.join("none")).contains("does not exist: KITTI results are a folder"));
        std::fs::write(d.join("a.json"), "{}").unwrap();
        assert!(err(&d.join("a.json")).contains("not a folder"));
        assert!(err(d).contains("no results for sequence 0001 (one <seq>.txt per sequence)"));
        std::fs::create_dir(d.join("0001.txt")).unwrap();
        assert!(err(d).contains("are a folder, not a file"));
        std::fs::remove_dir(d.join("0001.txt")).unwrap();
        std::fs::write(d.join("0001.txt"), "").unwrap();
        assert_eq!(results_file(d, "0001", "sequence").unwrap(), d.join("0001.txt"));
    }

    #[test]
    fn sequence_names_cannot_leave_their_folders() {
        let root = KittiRoot::new("/data/kitti", "pointrcnn");
        assert_eq!(root.sequences("0001, 0006").unwrap(), vec!["0001", "0006"]);
        for bad in ["0001,../x", "a/b", "0001,", ".."] {
            let e = root.sequences(bad).unwrap_err().to_string();
            assert!(e.starts_with("/data/kitti: split") && e.contains("is not a sequence name"), "{bad}: {e}");
        }
        let e = root.sequences("0001,0006, 0001").unwrap_err().to_string();
        assert_eq!(e, "/data/kitti: split \"0001,0006, 0001\": sequence 0001 is given twice (item 3)");
        let e = parse_seqmap(Path::new("s.seqmap"), "0001 empty 000000 000010\n../0002 empty 0 5\n").unwrap_err();
        assert_eq!(
            e.to_string(),
            "s.seqmap: line 2, field `seq`: \"../0002\" is not a sequence name (letters, digits, `_`, `-`)"
        );
    }

    #[test]
    fn camera_boxes_round_trip_through_the_tracker_frame() {
        let b = CamBox { h: 1.5, w: 1.6, l: 4.2, x: 2.9, y: 1.6, z: 6.4, ry: -1.58 };
        let g = b.geom();
        // Forward is +X, the box centre is half its height above the bottom face.
        assert_eq!(g.translation, [6.4, -2.9, -1.6 + 0.75]);
        let back = CamBox::from_geom(&g);
        for (p, q) in [(back.x, b.x), (back.y, b.y), (back.z, b.z), (back.ry, b.ry), (back.l, b.l)] {
            assert!((p - q).abs() < 1e-12, "{back:?} vs {b:?}");
        }
    }

    #[test]
    fn calibration_reads_and_projects() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("0000.txt");
        let m = "700 0 600 0 0 700 180 0 0 0 1 0";
        let text =
            format!("P0: {m}\nP1: {m}\nP2: {m}\nP3: {m}\nR_rect 1 0 0 0 1 0 0 0 1\nTr_velo_cam {m}\nTr_imu_velo {m}\n");
        std::fs::write(&p, text).unwrap();
        let c = read_calib(&p).unwrap();
        assert_eq!(c.project(2, [1.0, 0.5, 10.0]), Some([670.0, 215.0]));
        assert_eq!(c.project(2, [1.0, 0.5, -10.0]), None);
        // A box straight ahead: symmetric about the principal point horizontally.
        let b = CamBox { h: 1.5, w: 2.0, l: 4.0, x: 0.0, y: 1.5, z: 20.0, ry: 0.0 };
        let bb = c.box_2d(2, &b, 1242.0, 375.0).unwrap();
        assert!((bb[0] + bb[2] - 1200.0).abs() < 1e-9 && bb[3] > bb[1], "{bb:?}");
        std::fs::write(&p, "P0: 1 2 3\n").unwrap();
        let e = read_calib(&p).unwrap_err().to_string();
        assert!(e.contains("P0") && e.contains("expected 12"), "{e}");
    }

    #[test]
    fn heading_follows_the_length() {
        // ry = 0: length along +x_cam = −Y; ry = π/2: turned towards −z_cam = −X.
        let yaw = |ry: f64| quat_yaw(CamBox { h: 1.0, w: 1.0, l: 1.0, x: 0.0, y: 0.0, z: 0.0, ry }.geom().rotation);
        assert!((yaw(0.0) + PI / 2.0).abs() < 1e-12);
        assert!((yaw(PI / 2.0).abs() - PI).abs() < 1e-12);
    }
}
