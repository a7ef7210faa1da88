//! The sensor data under the tracker: each frame's LIDAR point files and camera images, with
//! where each sensor was (sensor → global), read from a nuScenes dataroot's tables. The files
//! themselves are read one frame at a time ([`read_points`], [`read_image`]), a frame or two
//! ahead of the one recorded.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use serde::Deserialize;

use super::error::{Error, Result};

/// Sensor → global, as nuScenes chains it: calibrated_sensor (sensor → ego), then ego_pose.
pub type Rigid = Isometry3<f64>;

/// A rigid transform from a nuScenes translation and [w, x, y, z] rotation.
pub fn rigid(translation: [f64; 3], rotation: [f64; 4]) -> Rigid {
    let [w, x, y, z] = rotation;
    Isometry3::from_parts(
        Translation3::new(translation[0], translation[1], translation[2]),
        UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z)),
    )
}

/// Why a pose's translation and [w, x, y, z] rotation are not a rigid transform, if not: the
/// field and the reason.
fn pose_defect(translation: [f64; 3], rotation: [f64; 4]) -> Option<(&'static str, String)> {
    if let Some(x) = translation.iter().find(|x| !x.is_finite()) {
        return Some(("translation", format!("not a finite number: {x}")));
    }
    // A box's bound (issue 28, class 2: a 1e308 sensor offset put every point beyond the
    // viewer's reach, and overflowed the arithmetic after it).
    let max = super::results::MAX_ABS;
    if let Some(x) = translation.iter().find(|x| x.abs() > max) {
        return Some(("translation", format!("{x:e} is outside ±{max:e}")));
    }
    if !rotation.iter().all(|v| v.is_finite()) {
        return Some(("rotation", "holds a number that is not finite".into()));
    }
    let n = rotation.iter().map(|v| v * v).sum::<f64>().sqrt();
    ((n - 1.0).abs() > 1e-3).then(|| ("rotation", format!("is not a unit quaternion (norm {n})")))
}

/// Why a camera's 3×3 intrinsic matrix cannot project, if not (issue 28, class 2: an all-zero
/// matrix was recorded, and the viewer drew nothing): finite, focal lengths > 0, last row
/// [0, 0, 1].
fn intrinsic_defect(k: &[[f64; 3]]) -> Option<String> {
    if k.len() != 3 {
        return Some(format!("a camera needs a 3×3 matrix, found {} rows", k.len()));
    }
    if !k.iter().flatten().all(|v| v.is_finite()) {
        return Some("holds a number that is not finite".into());
    }
    if !(k[0][0] > 0.0 && k[1][1] > 0.0) {
        return Some(format!("focal lengths fx = {} and fy = {} must be > 0", k[0][0], k[1][1]));
    }
    (k[2] != [0.0, 0.0, 1.0]).then(|| format!("last row is {:?}, a pinhole's is [0, 0, 1]", k[2]))
}

/// One LIDAR sweep: its file and where the sensor was.
#[derive(Clone, Debug, PartialEq)]
pub struct Sweep {
    pub file: PathBuf,
    pub to_global: Rigid,
    /// Floats per point in the file (nuScenes 5: x, y, z, intensity, ring; KITTI 4).
    pub stride: usize,
}

/// One camera image: its file, the camera's pose and intrinsics.
#[derive(Clone, Debug, PartialEq)]
pub struct Shot {
    pub channel: String,
    pub file: PathBuf,
    /// Camera (x right, y down, z forward) → global.
    pub to_global: Rigid,
    /// 3×3 row-major.
    pub intrinsic: [[f64; 3]; 3],
    pub width: u32,
    pub height: u32,
}

/// What the sensors saw in one frame: the key-frame sweep first, then the earlier ones; or a
/// Waymo frame's record, which holds its range images and camera images, with its pose.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FrameSensors {
    pub sweeps: Vec<Sweep>,
    pub shots: Vec<Shot>,
    pub waymo: Option<(super::waymo::sensors::RecordAt, Rigid)>,
}

/// Which sensor data to record.
#[derive(Clone, Debug, Default)]
pub struct SensorOptions {
    /// Earlier LIDAR sweeps to add to each key frame's (the devkit renderer's `nsweeps` − 1).
    pub sweeps: usize,
    /// The camera channels to record ([`chosen_cameras`]).
    pub cameras: Vec<String>,
}

/// The sensor data of a session's frames, and what the dataroot lacked.
#[derive(Clone, Debug, Default)]
pub struct Sensors {
    pub frames: Vec<FrameSensors>,
    /// Camera channels recorded: the dataroot's, or `--cameras`' in its order.
    pub channels: Vec<String>,
    /// Files the tables name that are not there (counted, not an error).
    pub missing: usize,
    /// KITTI sequences whose calibration is not rigid (no sensor data for them).
    pub bad_calib: Vec<String>,
    /// Waymo records with range images.
    pub range_images: bool,
}

impl FrameSensors {
    /// No sensor data for the frame.
    pub fn is_empty(&self) -> bool {
        self.sweeps.is_empty() && self.shots.is_empty() && self.waymo.is_none()
    }
}

impl Sensors {
    pub fn is_empty(&self) -> bool {
        self.frames.iter().all(FrameSensors::is_empty)
    }

    /// Whether any frame has LIDAR points.
    pub fn has_lidar(&self) -> bool {
        self.range_images || self.frames.iter().any(|f| !f.sweeps.is_empty())
    }
}

/// The LIDAR points of a frame's key-frame sweep (a Waymo frame's: every laser's first
/// return), in the global frame; none when the frame has none or they cannot be read.
pub fn key_points(f: &FrameSensors) -> Option<Vec<[f64; 4]>> {
    match &f.waymo {
        Some((at, to_global)) => super::waymo::sensors::read(at, to_global, &[]).ok()?.points,
        None => sweep_points(f.sweeps.first()?).ok(),
    }
}

/// The sensor data of Waymo frames: each recorded frame's record and pose (vehicle → world),
/// none for the others; whether they have `range_images`, and `channels` the cameras to record.
pub fn waymo(
    records: Vec<Option<(super::waymo::sensors::RecordAt, Rigid)>>,
    range_images: bool,
    channels: Vec<String>,
) -> Sensors {
    let frames = records.into_iter().map(|waymo| FrameSensors { waymo, ..FrameSensors::default() }).collect();
    Sensors { frames, channels, range_images, ..Sensors::default() }
}

/// A sample_data record's file, which must lie under the dataroot (issue 28, class 3: a
/// filename `../../etc/passwd` or `/etc/hostname` was read): a relative path of plain names.
fn in_root(sd_path: &Path, dataroot: &Path, d: &SampleDataRec) -> Result<std::path::PathBuf> {
    let f = Path::new(&d.filename);
    let plain = f.components().all(|c| matches!(c, std::path::Component::Normal(_)));
    if d.filename.is_empty() || !plain {
        let msg = format!(
            "{:?} is not a path inside the dataroot (a relative path of folder and file names, no `..`, not absolute)",
            d.filename
        );
        return Err(Error::field(sd_path, format!("sample_data {}", d.token), "filename", msg));
    }
    Ok(dataroot.join(f))
}

#[derive(Deserialize)]
struct SampleDataRec {
    token: String,
    sample_token: String,
    ego_pose_token: String,
    calibrated_sensor_token: String,
    filename: String,
    is_key_frame: bool,
    #[serde(default)]
    prev: String,
    #[serde(default)]
    width: u32,
    #[serde(default)]
    height: u32,
}

#[derive(Deserialize)]
struct CalibRec {
    token: String,
    sensor_token: String,
    translation: [f64; 3],
    rotation: [f64; 4],
    #[serde(default)]
    camera_intrinsic: Vec<[f64; 3]>,
}

#[derive(Deserialize)]
struct SensorRec {
    token: String,
    channel: String,
    modality: String,
}

#[derive(Deserialize)]
struct EgoPoseRec {
    token: String,
    translation: [f64; 3],
    rotation: [f64; 4],
}

use super::nuscenes::{read_table as table, record, Record};
record!(SampleDataRec);
record!(CalibRec);
record!(SensorRec, channel);
record!(EgoPoseRec);

/// The camera channels of a dataroot's sensor table, in its order.
pub fn nuscenes_cameras(dataroot: &Path, version: &str) -> Result<Vec<String>> {
    let sensors: Vec<SensorRec> = table(dataroot, version, "sensor")?;
    Ok(sensors.into_iter().filter(|s| s.modality == "camera").map(|s| s.channel).collect())
}

/// The cameras `--cameras` asks for (each once, in its order; none asked: every camera the
/// dataroot has), or an error naming one the dataroot does not have.
pub fn chosen_cameras(source: &Path, all: &[String], wanted: &[String]) -> Result<Vec<String>> {
    if wanted.is_empty() {
        return Ok(all.to_vec());
    }
    if let Some(c) = wanted.iter().find(|c| !all.contains(c)) {
        return Err(Error::file(source, format!("--cameras {c}: no such camera (its cameras: {})", all.join(", "))));
    }
    let mut v: Vec<String> = Vec::new();
    for c in wanted {
        if !v.contains(c) {
            v.push(c.clone());
        }
    }
    Ok(v)
}

/// The sensor data of the samples `tokens` (in session order) from a dataroot's tables:
/// LIDAR_TOP's key-frame sweep and `opt.sweeps` earlier ones (by `prev`), and the key-frame
/// image of each camera of `opt.cameras`. A file the tables name but the dataroot lacks is left out and
/// counted. A dataroot without sensor files gives empty frames.
pub fn nuscenes(dataroot: &Path, version: &str, tokens: &[&str], opt: &SensorOptions) -> Result<Sensors> {
    let sd_path = dataroot.join(version).join("sample_data.json");
    let sensors: Vec<SensorRec> = table(dataroot, version, "sensor")?;
    let calibs: Vec<CalibRec> = table(dataroot, version, "calibrated_sensor")?;
    let poses: Vec<EgoPoseRec> = table(dataroot, version, "ego_pose")?;
    let data: Vec<SampleDataRec> = table(dataroot, version, "sample_data")?;
    let sensor: HashMap<&str, &SensorRec> = sensors.iter().map(|s| (s.token.as_str(), s)).collect();
    let calib: HashMap<&str, &CalibRec> = calibs.iter().map(|c| (c.token.as_str(), c)).collect();
    let pose: HashMap<&str, &EgoPoseRec> = poses.iter().map(|p| (p.token.as_str(), p)).collect();
    let by_token: HashMap<&str, &SampleDataRec> = data.iter().map(|d| (d.token.as_str(), d)).collect();
    let channels = &opt.cameras;
    let want: HashMap<&str, usize> = tokens.iter().enumerate().map(|(i, t)| (*t, i)).collect();
    let mut frames = vec![FrameSensors::default(); tokens.len()];
    let mut missing = 0usize;
    // Where a sample_data record's sensor was, and its channel.
    let place = |d: &SampleDataRec| -> Result<(Rigid, &SensorRec, &CalibRec)> {
        let at = || format!("sample_data {}", d.token);
        let c = calib.get(d.calibrated_sensor_token.as_str()).ok_or_else(|| {
            Error::field(&sd_path, at(), "calibrated_sensor_token", "names no calibrated_sensor record")
        })?;
        let s = sensor.get(c.sensor_token.as_str()).ok_or_else(|| {
            Error::field(&sd_path, at(), "calibrated_sensor_token", "its sensor is not in sensor.json")
        })?;
        let p = pose
            .get(d.ego_pose_token.as_str())
            .ok_or_else(|| Error::field(&sd_path, at(), "ego_pose_token", "names no ego_pose record"))?;
        let table = |t: &str| dataroot.join(version).join(format!("{t}.json"));
        if let Some((field, why)) = pose_defect(p.translation, p.rotation) {
            return Err(Error::field(&table("ego_pose"), format!("ego_pose {}", p.token), field, why));
        }
        if let Some((field, why)) = pose_defect(c.translation, c.rotation) {
            return Err(Error::field(
                &table("calibrated_sensor"),
                format!("calibrated_sensor {}", c.token),
                field,
                why,
            ));
        }
        Ok((rigid(p.translation, p.rotation) * rigid(c.translation, c.rotation), s, c))
    };
    // The channel of a record, when it is one of those recorded (other sensors' rows are not
    // looked at: a radar row's fault does not stop the points and images).
    let wanted = |d: &SampleDataRec| -> Option<&SensorRec> {
        let s = sensor.get(calib.get(d.calibrated_sensor_token.as_str())?.sensor_token.as_str())?;
        let lidar = s.modality == "lidar" && s.channel == "LIDAR_TOP";
        (lidar || (s.modality == "camera" && channels.contains(&s.channel))).then_some(*s)
    };
    let mut key_of: HashMap<(usize, &str), &str> = HashMap::new();
    for d in data.iter().filter(|d| d.is_key_frame && want.contains_key(d.sample_token.as_str())) {
        let i = want[d.sample_token.as_str()];
        let Some(s) = wanted(d) else { continue };
        // One key frame per sensor and sample: a second would be drawn over the first.
        if let Some(first) = key_of.insert((i, s.channel.as_str()), d.token.as_str()) {
            let msg = format!(
                "sample {} has a second key-frame {} record (the first is {first}): which would count?",
                d.sample_token, s.channel
            );
            return Err(Error::field(&sd_path, format!("sample_data {}", d.token), "is_key_frame", msg));
        }
        let (to_global, s, c) = place(d)?;
        let file = in_root(&sd_path, dataroot, d)?;
        if s.modality == "lidar" {
            // Without the key frame's file the frame has no points: earlier sweeps alone would
            // be counted as its own.
            if !file.is_file() {
                missing += 1;
                continue;
            }
            let mut sweeps = vec![Sweep { file, to_global, stride: 5 }];
            let mut seen = std::collections::HashSet::from([d.token.as_str()]);
            let mut prev = d.prev.as_str();
            while sweeps.len() <= opt.sweeps {
                let Some(p) = by_token.get(prev).filter(|p| seen.insert(p.token.as_str())) else { break };
                let (to_global, _, _) = place(p)?;
                sweeps.push(Sweep { file: in_root(&sd_path, dataroot, p)?, to_global, stride: 5 });
                prev = p.prev.as_str();
            }
            let before = sweeps.len();
            sweeps.retain(|s| s.file.is_file());
            missing += before - sweeps.len();
            frames[i].sweeps = sweeps;
        } else {
            if !file.is_file() {
                missing += 1;
                continue;
            }
            let k = &c.camera_intrinsic;
            if let Some(why) = intrinsic_defect(k) {
                return Err(Error::field(
                    &dataroot.join(version).join("calibrated_sensor.json"),
                    format!("calibrated_sensor {}", c.token),
                    "camera_intrinsic",
                    why,
                ));
            }
            frames[i].shots.push(Shot {
                channel: s.channel.clone(),
                file,
                to_global,
                intrinsic: [k[0], k[1], k[2]],
                width: d.width,
                height: d.height,
            });
        }
    }
    for f in &mut frames {
        f.shots.sort_by_key(|s| channels.iter().position(|c| *c == s.channel));
    }
    let channels =
        channels.iter().filter(|c| frames.iter().any(|f| f.shots.iter().any(|s| &s.channel == *c))).cloned().collect();
    Ok(Sensors { frames, channels, missing, ..Sensors::default() })
}

/// Camera axes (x right, y down, z forward: KITTI's rectified camera, Rerun's pinhole) → the
/// vehicle's (x forward, y left, z up: the tracker's frame on KITTI, Waymo's camera frame).
/// See [`super::kitti::CamBox::geom`].
pub fn camera_axes_to_vehicle() -> nalgebra::Matrix3<f64> {
    nalgebra::Matrix3::new(0.0, 0.0, 1.0, -1.0, 0.0, 0.0, 0.0, -1.0, 0.0)
}

/// A rigid transform from a rotation matrix and a translation; none when the matrix is not a
/// rotation to the calibration's rounding (nalgebra's conversion does not end on NaNs).
pub fn rigid_of(r: nalgebra::Matrix3<f64>, t: Vector3<f64>) -> Option<Rigid> {
    let finite = r.iter().chain(t.iter()).all(|v| v.is_finite());
    if !finite || (r.transpose() * r - nalgebra::Matrix3::identity()).abs().max() > 1e-3 || r.determinant() < 0.0 {
        return None;
    }
    let q = UnitQuaternion::from_matrix_eps(&r, 1e-12, 100, UnitQuaternion::identity());
    Some(Isometry3::from_parts(Translation3::from(t), q))
}

/// Velodyne → tracker frame: `Tr_velo_cam`, then `R_rect`, then the turn to x forward; none
/// when the calibration's matrices are not rigid.
pub fn kitti_velo_to_tracker(c: &super::kitti::Calib) -> Option<Rigid> {
    let t = &c.tr_velo_to_cam;
    let r_tr = nalgebra::Matrix3::new(t[0], t[1], t[2], t[4], t[5], t[6], t[8], t[9], t[10]);
    let r_rect = nalgebra::Matrix3::from_row_slice(&c.r0_rect);
    let m = camera_axes_to_vehicle() * r_rect;
    rigid_of(m * r_tr, m * Vector3::new(t[3], t[7], t[11]))
}

/// Camera 2 (the left colour camera) → tracker frame: P2 = K [I | t] on the rectified axes,
/// so its centre is −K⁻¹ P2[:, 3]; the camera looks along the tracker's x. None when K is
/// singular.
pub fn kitti_camera_to_tracker(c: &super::kitti::Calib) -> Option<Rigid> {
    let p = &c.p[2];
    let k = nalgebra::Matrix3::new(p[0], p[1], p[2], p[4], p[5], p[6], p[8], p[9], p[10]);
    let t = k.try_inverse()? * Vector3::new(p[3], p[7], p[11]);
    rigid_of(camera_axes_to_vehicle(), camera_axes_to_vehicle() * -t)
}

/// A PNG's width and height, from its header.
fn png_size(path: &Path) -> Option<(u32, u32)> {
    use std::io::Read;
    let mut head = [0u8; 24];
    // A FIFO or a folder is no image (opening a FIFO would wait for a writer).
    if !path.is_file() {
        return None;
    }
    std::fs::File::open(path).ok()?.read_exact(&mut head).ok()?;
    let be = |b: &[u8]| u32::from_be_bytes([b[0], b[1], b[2], b[3]]);
    (head.starts_with(b"\x89PNG\r\n\x1a\n") && &head[12..16] == b"IHDR").then(|| (be(&head[16..20]), be(&head[20..24])))
}

/// The sensor data of KITTI tracking frames (the usual layout under the root:
/// `velodyne/<seq>/<frame>.bin`, 4 float32 per point, and `image_02/<seq>/<frame>.png`), placed in the
/// tracker's frame with each sequence's calibration (`calibs[scene]`; a sequence without one
/// has no sensor data). `frames`: (sequence, frame, scene index) of each frame to record, none
/// for the others. Files that are not there are counted.
pub fn kitti(root: &Path, frames: &[Option<(String, u32, usize)>], calibs: &[Option<super::kitti::Calib>]) -> Sensors {
    let mut out = Sensors { frames: vec![FrameSensors::default(); frames.len()], ..Sensors::default() };
    for (i, (seq, frame, scene)) in frames.iter().enumerate().filter_map(|(i, f)| Some((i, f.as_ref()?))) {
        let Some(Some(c)) = calibs.get(*scene) else { continue };
        let (Some(velo_to), Some(cam_to)) = (kitti_velo_to_tracker(c), kitti_camera_to_tracker(c)) else {
            out.bad_calib.push(seq.clone());
            continue;
        };
        let velo = root.join("velodyne").join(seq).join(format!("{frame:06}.bin"));
        let image = root.join("image_02").join(seq).join(format!("{frame:06}.png"));
        match velo.is_file() {
            true => out.frames[i].sweeps.push(Sweep { file: velo, to_global: velo_to, stride: 4 }),
            false => out.missing += 1,
        }
        // A file that is not a PNG is named when its frame is recorded.
        let size = png_size(&image).or_else(|| image.is_file().then_some((0, 0)));
        match size {
            Some((width, height)) => {
                let p = &c.p[2];
                out.frames[i].shots.push(Shot {
                    channel: "image_02".into(),
                    file: image,
                    to_global: cam_to,
                    intrinsic: [[p[0], p[1], p[2]], [p[4], p[5], p[6]], [p[8], p[9], p[10]]],
                    width,
                    height,
                })
            }
            None => out.missing += 1,
        }
    }
    if out.frames.iter().any(|f| !f.shots.is_empty()) {
        out.channels = vec!["image_02".into()];
    }
    out
}

/// Most points a point file may hold (a 128-beam sweep has ~250 000): a file past it is not
/// a LIDAR sweep.
pub const MAX_POINTS: usize = 5_000_000;

/// The points of a LIDAR file of `stride` little-endian float32 per point, x, y, z first;
/// returns (x, y, z, intensity). A size that is not a whole number of points, or a
/// non-finite coordinate, is an error naming the file.
pub fn read_points(path: &Path, stride: usize) -> Result<Vec<[f32; 4]>> {
    let limit = (MAX_POINTS * stride * 4) as u64;
    if std::fs::metadata(path).is_ok_and(|m| m.is_file() && m.len() > limit) {
        return Err(Error::file(path, format!("more than {MAX_POINTS} points: not a LIDAR sweep")));
    }
    let bytes = super::read::read_bounded(path, super::read::Kind::Binary, limit)?;
    let size = stride * 4;
    if bytes.len() % size != 0 {
        return Err(Error::file(
            path,
            format!("{} bytes is not a whole number of points ({stride} float32 each): truncated?", bytes.len()),
        ));
    }
    let f = |c: &[u8], k: usize| f32::from_le_bytes([c[4 * k], c[4 * k + 1], c[4 * k + 2], c[4 * k + 3]]);
    let mut out = Vec::with_capacity(bytes.len() / size);
    for (n, c) in bytes.chunks_exact(size).enumerate() {
        let p = [f(c, 0), f(c, 1), f(c, 2), if stride > 3 { f(c, 3) } else { 0.0 }];
        if !p[..3].iter().all(|v| v.is_finite()) {
            return Err(Error::file(path, format!("point {n} has a coordinate that is not a finite number")));
        }
        out.push(p);
    }
    Ok(out)
}

/// An image file's bytes, with its media type: JPEG or PNG, passed through undecoded.
pub fn read_image(path: &Path) -> Result<(Vec<u8>, &'static str)> {
    let bytes = super::read::read_input(path, super::read::Kind::Binary)?;
    let kind = if bytes.starts_with(&[0xFF, 0xD8, 0xFF]) {
        "image/jpeg"
    } else if bytes.starts_with(b"\x89PNG\r\n\x1a\n") {
        "image/png"
    } else {
        return Err(Error::file(path, "not a JPEG or PNG image"));
    };
    Ok((bytes, kind))
}

/// An encoded image's width and height, from its header (the image is not decoded).
pub fn image_size(bytes: &[u8]) -> Option<(u32, u32)> {
    image::ImageReader::new(std::io::Cursor::new(bytes)).with_guessed_format().ok()?.into_dimensions().ok()
}

/// A sweep's points in the global frame (x, y, z, intensity), through its pose.
pub fn sweep_points(s: &Sweep) -> Result<Vec<[f64; 4]>> {
    let pts = read_points(&s.file, s.stride)?;
    Ok(pts
        .into_iter()
        .map(|p| {
            let g = s.to_global * nalgebra::Point3::new(p[0] as f64, p[1] as f64, p[2] as f64);
            [g.x, g.y, g.z, p[3] as f64]
        })
        .collect())
}

/// The points inside a box: nuScenes' `num_lidar_pts` rule, the box's own axes, its faces
/// included.
pub fn points_in_box(points: &[[f64; 4]], g: &crate::detections::BoxGeom) -> u32 {
    let yaw = crate::geometry::quat_yaw(g.rotation);
    let (s, c) = yaw.sin_cos();
    let (hw, hl, hh) = (g.size[0] / 2.0, g.size[1] / 2.0, g.size[2] / 2.0);
    let t = g.translation;
    let r = hl.hypot(hw);
    points
        .iter()
        .filter(|p| {
            let d = Vector3::new(p[0] - t[0], p[1] - t[1], p[2] - t[2]);
            if d.x.abs() > r || d.y.abs() > r || d.z.abs() > hh {
                return false;
            }
            let (u, v) = (c * d.x + s * d.y, -s * d.x + c * d.y);
            u.abs() <= hl && v.abs() <= hw
        })
        .count() as u32
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_point_file_must_hold_whole_points_of_finite_numbers() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("a.pcd.bin");
        let pts: Vec<u8> = [1.0f32, 2.0, 3.0, 0.5, 7.0].iter().flat_map(|v| v.to_le_bytes()).collect();
        std::fs::write(&p, &pts).unwrap();
        assert_eq!(read_points(&p, 5).unwrap(), vec![[1.0, 2.0, 3.0, 0.5]]);
        std::fs::write(&p, &pts[..18]).unwrap();
        let e = read_points(&p, 5).unwrap_err().to_string();
        assert!(e.contains("a.pcd.bin") && e.contains("not a whole number of points"), "{e}");
        let nan: Vec<u8> = [f32::NAN, 2.0, 3.0, 0.5].iter().flat_map(|v| v.to_le_bytes()).collect();
        std::fs::write(&p, &nan).unwrap();
        assert!(read_points(&p, 4).unwrap_err().to_string().contains("point 0"));
        std::fs::write(&p, b"GIF89a").unwrap();
        assert!(read_image(&p).unwrap_err().to_string().contains("not a JPEG or PNG"));
    }

    #[test]
    fn cameras_are_chosen_once_each_in_the_order_asked_and_an_unknown_one_is_named() {
        let all: Vec<String> = ["CAM_FRONT", "CAM_BACK"].map(String::from).to_vec();
        let ask = |w: &[&str]| {
            chosen_cameras(Path::new("d/v/sensor.json"), &all, &w.iter().map(|s| s.to_string()).collect::<Vec<_>>())
        };
        assert_eq!(ask(&[]).unwrap(), all);
        assert_eq!(ask(&["CAM_BACK", "CAM_FRONT", "CAM_BACK"]).unwrap(), ["CAM_BACK", "CAM_FRONT"]);
        let e = ask(&["CAM_SIDE"]).unwrap_err().to_string();
        assert!(
            e.contains("sensor.json") && e.contains("--cameras CAM_SIDE") && e.contains("CAM_FRONT, CAM_BACK"),
            "{e}"
        );
    }

    #[test]
    fn points_in_a_turned_box_are_counted_in_its_own_axes() {
        let g = crate::detections::BoxGeom {
            translation: [10.0, 0.0, 1.0],
            size: [2.0, 4.0, 2.0],
            rotation: crate::geometry::yaw_quat(std::f64::consts::FRAC_PI_2),
            velocity: [0.0; 2],
        };
        // Length 4 m now along y: (10, 1.9) is inside, (11.9, 0) is not (width 2 m along x).
        let pts = [[10.0, 1.9, 1.0, 0.0], [11.9, 0.0, 1.0, 0.0], [10.5, -1.0, 0.1, 0.0], [10.0, 0.0, 2.5, 0.0]];
        assert_eq!(points_in_box(&pts, &g), 2);
    }
}
