//! The sensor data of a segment's frames: every LIDAR's first-return range image turned into
//! points in the vehicle frame, as the official `frame_utils.convert_range_image_to_point_cloud`
//! does (docs/waymo.md "Sensor data"), and the camera JPEGs with their calibrations. A frame
//! record holds all of it (about 5 MB): it is read again, by its byte offset, when the frame
//! is recorded, and decoded then.

use std::f64::consts::PI;
use std::io::Read;
use std::path::PathBuf;

use nalgebra::{Matrix3, Matrix4, Point3, Rotation3, Vector3};
use prost::Message;

use super::proto::Transform;
use crate::data::error::{Error, Result};
use crate::data::sensors::{Rigid, Shot};

/// `waymo.open_dataset.Frame`, its sensor fields only (labels and the rest are skipped).
#[derive(Clone, PartialEq, Message)]
pub struct SensorFrame {
    #[prost(message, optional, tag = "1")]
    pub context: Option<SensorContext>,
    #[prost(message, optional, tag = "3")]
    pub pose: Option<Transform>,
    #[prost(message, repeated, tag = "4")]
    pub images: Vec<CameraImage>,
    #[prost(message, repeated, tag = "5")]
    pub lasers: Vec<Laser>,
}

/// `Context`: the calibrations.
#[derive(Clone, PartialEq, Message)]
pub struct SensorContext {
    #[prost(message, repeated, tag = "2")]
    pub camera_calibrations: Vec<CameraCalibration>,
    #[prost(message, repeated, tag = "3")]
    pub laser_calibrations: Vec<LaserCalibration>,
}

/// `LaserCalibration`. `name` is `LaserName.Name` (1 TOP … 5 REAR).
#[derive(Clone, PartialEq, Message)]
pub struct LaserCalibration {
    #[prost(int32, optional, tag = "1")]
    pub name: Option<i32>,
    /// One per row, lowest first; empty: rows evenly spaced between min and max.
    #[prost(double, repeated, packed = "false", tag = "2")]
    pub beam_inclinations: Vec<f64>,
    #[prost(double, optional, tag = "3")]
    pub beam_inclination_min: Option<f64>,
    #[prost(double, optional, tag = "4")]
    pub beam_inclination_max: Option<f64>,
    /// Laser → vehicle.
    #[prost(message, optional, tag = "5")]
    pub extrinsic: Option<Transform>,
}

/// `Laser`: its two returns.
#[derive(Clone, PartialEq, Message)]
pub struct Laser {
    #[prost(int32, optional, tag = "1")]
    pub name: Option<i32>,
    #[prost(message, optional, tag = "2")]
    pub ri_return1: Option<RangeImage>,
    #[prost(message, optional, tag = "3")]
    pub ri_return2: Option<RangeImage>,
}

/// `RangeImage`: zlib-compressed `MatrixFloat`s.
#[derive(Clone, PartialEq, Message)]
pub struct RangeImage {
    /// [H, W, 4]: range, intensity, elongation, is-in-no-label-zone.
    #[prost(bytes = "vec", optional, tag = "2")]
    pub range_image_compressed: Option<Vec<u8>>,
    /// The TOP laser's only: [H, W, 6] per-pixel vehicle pose (roll, pitch, yaw, x, y, z) in
    /// the world frame, for the motion during the sweep.
    #[prost(bytes = "vec", optional, tag = "4")]
    pub range_image_pose_compressed: Option<Vec<u8>>,
}

/// `MatrixFloat`.
#[derive(Clone, PartialEq, Message)]
pub struct MatrixFloat {
    #[prost(float, repeated, packed = "true", tag = "1")]
    pub data: Vec<f32>,
    #[prost(message, optional, tag = "2")]
    pub shape: Option<MatrixShape>,
}

/// `MatrixShape`.
#[derive(Clone, PartialEq, Message)]
pub struct MatrixShape {
    #[prost(int32, repeated, packed = "false", tag = "1")]
    pub dims: Vec<i32>,
}

/// `CameraImage`. `name` is `CameraName.Name` (1 FRONT … 5 SIDE_RIGHT).
#[derive(Clone, PartialEq, Message)]
pub struct CameraImage {
    #[prost(int32, optional, tag = "1")]
    pub name: Option<i32>,
    /// JPEG.
    #[prost(bytes = "vec", optional, tag = "2")]
    pub image: Option<Vec<u8>>,
}

/// `CameraCalibration`.
#[derive(Clone, PartialEq, Message)]
pub struct CameraCalibration {
    #[prost(int32, optional, tag = "1")]
    pub name: Option<i32>,
    /// [f_u, f_v, c_u, c_v, k1, k2, p1, p2, k3].
    #[prost(double, repeated, packed = "false", tag = "2")]
    pub intrinsic: Vec<f64>,
    /// Camera (x forward, y left, z up) → vehicle.
    #[prost(message, optional, tag = "3")]
    pub extrinsic: Option<Transform>,
    #[prost(int32, optional, tag = "4")]
    pub width: Option<i32>,
    #[prost(int32, optional, tag = "5")]
    pub height: Option<i32>,
}

/// `LaserName.Name`.
pub const TOP: i32 = 1;

/// `LaserName.Name`'s names, by value.
pub fn laser_name(v: i32) -> String {
    match v {
        1 => "TOP".into(),
        2 => "FRONT".into(),
        3 => "SIDE_LEFT".into(),
        4 => "SIDE_RIGHT".into(),
        5 => "REAR".into(),
        v => format!("laser {v}"),
    }
}

/// `CameraName.Name`'s names, by value: the channels of a Waymo recording.
pub const CAMERAS: [&str; 9] =
    ["UNKNOWN", "FRONT", "FRONT_LEFT", "FRONT_RIGHT", "SIDE_LEFT", "SIDE_RIGHT", "REAR_LEFT", "REAR", "REAR_RIGHT"];

/// A camera's channel name.
pub fn camera_name(v: i32) -> String {
    usize::try_from(v).ok().and_then(|i| CAMERAS.get(i)).map_or_else(|| format!("camera {v}"), |n| n.to_string())
}

/// A decompressed matrix larger than this is refused: a TOP range image is 2.7 MB, its pixel
/// poses 4 MB.
const MAX_MATRIX_BYTES: u64 = 64 << 20;

/// At most this many pixels in a frame's range images (a real frame has about 470 000: the
/// TOP's 64 × 2650 and four 200 × 600): a record that claims more is not a Waymo frame's.
pub const MAX_PIXELS: usize = 2_000_000;

/// Where a frame's record is.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RecordAt {
    pub file: PathBuf,
    pub offset: u64,
}

impl RecordAt {
    fn err(&self, msg: impl std::fmt::Display) -> Error {
        Error::file(&self.file, format!("record at byte offset {}: {msg}", self.offset))
    }

    /// The record's sensor fields.
    pub fn read(&self) -> Result<SensorFrame> {
        let mut r = super::tfrecord::Reader::reopen(&self.file)?;
        r.seek(self.offset)?;
        let Some((_, bytes)) = r.next_record()? else { return Err(self.err("the file ends before it")) };
        SensorFrame::decode(bytes.as_slice()).map_err(|e| self.err(format!("not a Waymo `Frame` ({e})")))
    }
}

/// A zlib-compressed `MatrixFloat` of three dimensions: its values and [H, W, C].
fn matrix(bytes: &[u8], field: &str) -> std::result::Result<(Vec<f32>, [usize; 3]), String> {
    let mut raw = Vec::new();
    flate2::read::ZlibDecoder::new(bytes)
        .take(MAX_MATRIX_BYTES + 1)
        .read_to_end(&mut raw)
        .map_err(|e| format!("{field}: not zlib data ({e})"))?;
    if raw.len() as u64 > MAX_MATRIX_BYTES {
        return Err(format!("{field}: more than {MAX_MATRIX_BYTES} bytes decompressed, not a range image"));
    }
    let m = decode_matrix(&raw).map_err(|e| format!("{field}: not a MatrixFloat ({e})"))?;
    let dims = m.shape.map(|s| s.dims).unwrap_or_default();
    let Ok([h, w, c]) = <[i32; 3]>::try_from(dims.as_slice()) else {
        return Err(format!("{field}: shape {dims:?}, expected [height, width, channels]"));
    };
    let n = [h, w, c].map(|d| usize::try_from(d).unwrap_or(0));
    if n.contains(&0) || n[0].checked_mul(n[1]).and_then(|p| p.checked_mul(n[2])) != Some(m.data.len()) {
        return Err(format!("{field}: shape {dims:?} does not hold its {} values", m.data.len()));
    }
    Ok((m.data, n))
}

/// A `MatrixFloat`, its packed `data` read straight from the bytes (prost reads a float at a
/// time: a third of a frame's decoding); any other layout goes to prost.
fn decode_matrix(raw: &[u8]) -> std::result::Result<MatrixFloat, prost::DecodeError> {
    let (mut at, mut m) = (0usize, MatrixFloat::default());
    while at < raw.len() {
        let Some(key) = super::varint(raw, &mut at) else { return MatrixFloat::decode(raw) };
        let end = super::varint(raw, &mut at).and_then(|n| at.checked_add(usize::try_from(n).ok()?));
        let Some(bytes) = end.filter(|_| key & 7 == 2).and_then(|e| raw.get(at..e)) else {
            return MatrixFloat::decode(raw);
        };
        match key >> 3 {
            1 if bytes.len() % 4 == 0 => {
                m.data.extend(bytes.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])))
            }
            2 => m.shape = Some(MatrixShape::decode(bytes)?),
            _ => return MatrixFloat::decode(raw),
        }
        at += bytes.len();
    }
    Ok(m)
}

/// `data` of shape `dims` as a zlib-compressed `MatrixFloat` (for `synth`).
pub fn compressed_matrix(data: Vec<f32>, dims: [usize; 3]) -> Vec<u8> {
    use std::io::Write;
    let m = MatrixFloat { data, shape: Some(MatrixShape { dims: dims.map(|d| d as i32).to_vec() }) };
    let mut z = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::fast());
    z.write_all(&m.encode_to_vec()).expect("writing to memory");
    z.finish().expect("writing to memory")
}

/// A checked 4×4 row-major rigid transform.
fn transform(t: Option<&Transform>, field: &str) -> std::result::Result<Matrix4<f64>, String> {
    let v = t.map(|t| t.transform.as_slice()).unwrap_or_default();
    let Ok(m) = <[f64; 16]>::try_from(v) else {
        return Err(format!("{field}: {} values, expected 16 (a 4×4 matrix)", v.len()));
    };
    if let Some(why) = super::rigid_defect(&m) {
        return Err(format!("{field}: not a rigid transform: {why}"));
    }
    Ok(Matrix4::from_row_slice(&m))
}

/// `transform_utils.get_rotation_matrix`: yaw · pitch · roll.
fn rotation(roll: f64, pitch: f64, yaw: f64) -> Matrix3<f64> {
    (Rotation3::from_axis_angle(&Vector3::z_axis(), yaw)
        * Rotation3::from_axis_angle(&Vector3::y_axis(), pitch)
        * Rotation3::from_axis_angle(&Vector3::x_axis(), roll))
    .into_inner()
}

/// One laser's first-return points in the vehicle frame: x, y, z, intensity, for every pixel
/// of range > 0 in row-major order (docs/waymo.md "Sensor data").
fn laser_points(
    c: &LaserCalibration,
    ri: &RangeImage,
    frame_pose: &Matrix4<f64>,
    name: &str,
    budget: &mut usize,
) -> std::result::Result<Vec<[f64; 4]>, String> {
    let field = |f: &str| format!("lasers[{name}].ri_return1.{f}");
    let (data, [h, w, ch]) =
        matrix(ri.range_image_compressed.as_deref().unwrap_or_default(), &field("range_image_compressed"))?;
    if h * w > *budget {
        return Err(format!(
            "{}: {h} × {w} pixels, more than the {MAX_PIXELS} a frame's range images may have together",
            field("range_image_compressed")
        ));
    }
    *budget -= h * w;
    let cal = |f: &str| format!("context.laser_calibrations[{name}].{f}");
    let mut incl: Vec<f64> = if c.beam_inclinations.is_empty() {
        let (lo, hi) = (c.beam_inclination_min.unwrap_or(0.0), c.beam_inclination_max.unwrap_or(0.0));
        (0..h).map(|i| (0.5 + i as f64) / h as f64 * (hi - lo) + lo).collect()
    } else if c.beam_inclinations.len() == h {
        c.beam_inclinations.clone()
    } else {
        return Err(format!(
            "{}: {} values for a range image of {h} rows",
            cal("beam_inclinations"),
            c.beam_inclinations.len()
        ));
    };
    if let Some(v) = incl.iter().find(|v| !v.is_finite()) {
        return Err(format!("{}: {v} is not a finite number", cal("beam_inclinations")));
    }
    // Row 0 is the highest beam.
    incl.reverse();
    let incl: Vec<(f64, f64)> = incl.into_iter().map(f64::sin_cos).collect();
    let e = transform(c.extrinsic.as_ref(), &cal("extrinsic"))?;
    let pixel_pose = match ri.range_image_pose_compressed.as_deref().filter(|b| !b.is_empty()) {
        Some(b) if c.name == Some(TOP) => {
            let (p, dims) = matrix(b, &field("range_image_pose_compressed"))?;
            if dims != [h, w, 6] {
                return Err(format!(
                    "{}: shape {dims:?}, expected [{h}, {w}, 6] as the range image",
                    field("range_image_pose_compressed")
                ));
            }
            if let Some(k) = p.iter().position(|v| !v.is_finite()) {
                return Err(format!(
                    "{}: pixel (row {}, column {}) has a pose value that is not a finite number",
                    field("range_image_pose_compressed"),
                    k / 6 / w,
                    k / 6 % w
                ));
            }
            Some(p)
        }
        _ => None,
    };
    let az_correction = e[(1, 0)].atan2(e[(0, 0)]);
    let azimuth: Vec<(f64, f64)> = (0..w)
        .map(|k| (((w - k) as f64 - 0.5) / w as f64 * 2.0 - 1.0) * PI - az_correction)
        .map(f64::sin_cos)
        .collect();
    let (er, et) = (e.fixed_view::<3, 3>(0, 0).into_owned(), e.fixed_view::<3, 1>(0, 3).into_owned());
    let inv = frame_pose.try_inverse().ok_or("the frame's pose has no inverse")?;
    let (vr, vt) = (inv.fixed_view::<3, 3>(0, 0).into_owned(), inv.fixed_view::<3, 1>(0, 3).into_owned());
    // Laser → vehicle of a pixel: the extrinsic, or with a pixel pose, extrinsic, pixel pose
    // (→ world) and the frame pose's inverse in one affine map.
    let map = |q: &[f32]| {
        let m = rotation(q[0] as f64, q[1] as f64, q[2] as f64);
        (vr * m * er, vr * (m * et + Vector3::new(q[3] as f64, q[4] as f64, q[5] as f64)) + vt)
    };
    // A column's pixels fire together and share a pose (Waymo's do): one map per column then.
    let columns: Option<Vec<(Matrix3<f64>, Vector3<f64>)>> = pixel_pose.as_ref().and_then(|pp| {
        let shared = pp.chunks_exact(w * 6).all(|row| row == &pp[..w * 6]);
        shared.then(|| pp[..w * 6].chunks_exact(6).map(map).collect())
    });
    let mut out = Vec::with_capacity(h * w);
    for (row, &(si, ci)) in incl.iter().enumerate() {
        for (col, &(sa, ca)) in azimuth.iter().enumerate() {
            let px = row * w + col;
            let r = data[px * ch] as f64;
            if !r.is_finite() || r <= 0.0 {
                continue;
            }
            let (a, b) = match (&columns, &pixel_pose) {
                (Some(c), _) => c[col],
                (None, Some(pp)) => map(&pp[px * 6..px * 6 + 6]),
                (None, None) => (er, et),
            };
            let p = a * Vector3::new(ca * ci * r, sa * ci * r, si * r) + b;
            let intensity = if ch > 1 { data[px * ch + 1] as f64 } else { 0.0 };
            out.push([p.x, p.y, p.z, if intensity.is_finite() { intensity } else { 0.0 }]);
        }
    }
    Ok(out)
}

/// Every laser's first-return points in the vehicle frame, lasers in name order (TOP first),
/// as the official conversion lists them; `None` when the frame has no range image.
pub fn points(f: &SensorFrame) -> std::result::Result<Option<Vec<[f64; 4]>>, String> {
    let pose = transform(f.pose.as_ref(), "pose")?;
    let mut calibs: Vec<&LaserCalibration> = f.context.iter().flat_map(|c| &c.laser_calibrations).collect();
    calibs.sort_by_key(|c| c.name.unwrap_or(0));
    if let Some(w) = calibs.windows(2).find(|w| w[0].name == w[1].name) {
        return Err(format!(
            "context.laser_calibrations: two calibrations of laser {}",
            laser_name(w[0].name.unwrap_or(0))
        ));
    }
    let mut out: Option<Vec<[f64; 4]>> = None;
    let mut budget = MAX_PIXELS;
    for c in calibs {
        let name = laser_name(c.name.unwrap_or(0));
        // The last entry of a laser, as the official code's dict keeps it.
        let ri = f.lasers.iter().rfind(|l| l.name == c.name).and_then(|l| l.ri_return1.as_ref());
        let Some(ri) = ri.filter(|r| r.range_image_compressed.as_ref().is_some_and(|b| !b.is_empty())) else {
            continue;
        };
        out.get_or_insert_with(Vec::new).extend(laser_points(c, ri, &pose, &name, &mut budget)?);
    }
    Ok(out)
}

/// The frame's camera images of `channels`, each with its pinhole (camera → vehicle; the
/// lens distortion is not modelled) and JPEG bytes, moved out of the frame. A camera without
/// a usable calibration, or an image that is not a JPEG, is named in the second list.
pub fn shots(f: &mut SensorFrame, channels: &[String], file: &std::path::Path) -> (Vec<(Shot, Vec<u8>)>, Vec<String>) {
    let (mut out, mut bad) = (Vec::new(), Vec::new());
    let calibs = f.context.as_ref().map(|c| c.camera_calibrations.as_slice()).unwrap_or_default();
    for img in &mut f.images {
        let channel = camera_name(img.name.unwrap_or(0));
        if !channels.contains(&channel) {
            continue;
        }
        let field = |f: &str| format!("context.camera_calibrations[{channel}].{f}");
        let shot = (|| {
            let c = calibs.iter().find(|c| c.name == img.name).ok_or_else(|| format!("{}: missing", field("name")))?;
            let k = &c.intrinsic;
            if k.len() < 4 || !k[..4].iter().all(|v| v.is_finite()) || k[0] <= 0.0 || k[1] <= 0.0 {
                return Err(format!("{}: {k:?}, expected f_u, f_v > 0, c_u, c_v, …", field("intrinsic")));
            }
            let (width, height) = (c.width.unwrap_or(0), c.height.unwrap_or(0));
            if !(1..=20_000).contains(&width) || !(1..=20_000).contains(&height) {
                return Err(format!("{}: {width} × {height} is not an image size", field("width/height")));
            }
            let e = transform(c.extrinsic.as_ref(), &field("extrinsic"))?;
            // The viewer's camera axes into Waymo's camera frame, then the extrinsic.
            let r = e.fixed_view::<3, 3>(0, 0).into_owned() * crate::data::sensors::camera_axes_to_vehicle();
            let to = crate::data::sensors::rigid_of(r, e.fixed_view::<3, 1>(0, 3).into_owned())
                .ok_or_else(|| format!("{}: not a rigid transform", field("extrinsic")))?;
            Ok(Shot {
                channel: channel.clone(),
                file: file.to_owned(),
                to_global: to,
                intrinsic: [[k[0], 0.0, k[2]], [0.0, k[1], k[3]], [0.0, 0.0, 1.0]],
                width: width as u32,
                height: height as u32,
            })
        })();
        let data = img.image.take().unwrap_or_default();
        match shot {
            Ok(_) if !data.starts_with(&[0xFF, 0xD8, 0xFF]) => bad.push(format!("images[{channel}].image: not a JPEG")),
            Ok(s) => out.push((s, data)),
            Err(e) => bad.push(e),
        }
    }
    out.sort_by_key(|(s, _)| channels.iter().position(|c| *c == s.channel));
    (out, bad)
}

/// What a frame record has: whether any laser has a range image, and its cameras' channels
/// (the session's first recorded frame tells the recording's layout).
pub fn contents(f: &SensorFrame) -> (bool, Vec<String>) {
    let calibrated = |l: &Laser| f.context.iter().flat_map(|c| &c.laser_calibrations).any(|c| c.name == l.name);
    let lidar = f
        .lasers
        .iter()
        .any(|l| calibrated(l) && l.ri_return1.as_ref().is_some_and(|r| r.range_image_compressed.is_some()));
    let mut cams: Vec<i32> = f.images.iter().filter_map(|i| i.name).collect();
    cams.sort_unstable();
    cams.dedup();
    (lidar, cams.into_iter().map(camera_name).collect())
}

/// A frame's sensor data placed with `to_global` (its pose: vehicle → world): the points
/// (none without a range image) and the images of `channels`; the faults of single images
/// are listed, a fault of the record or a range image is the error.
pub struct Sensed {
    pub points: Option<Vec<[f64; 4]>>,
    pub shots: Vec<(Shot, Vec<u8>)>,
    pub faults: Vec<String>,
}

pub fn read(at: &RecordAt, to_global: &Rigid, channels: &[String]) -> Result<Sensed> {
    let mut f = at.read()?;
    let points = points(&f).map_err(|e| at.err(e))?.map(|pts| {
        pts.into_iter()
            .map(|p| {
                let g = to_global * Point3::new(p[0], p[1], p[2]);
                [g.x, g.y, g.z, p[3]]
            })
            .collect()
    });
    let (mut shots, faults) = shots(&mut f, channels, &at.file);
    for (s, _) in &mut shots {
        s.to_global = to_global * s.to_global;
    }
    let faults = faults.into_iter().map(|e| at.err(e).to_string()).collect();
    Ok(Sensed { points, shots, faults })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn compressed(data: &[f32], dims: [usize; 3]) -> Vec<u8> {
        compressed_matrix(data.to_vec(), dims)
    }

    const I: [f64; 16] = super::super::input::IDENTITY;

    fn frame(ranges: &[f32], h: usize, w: usize, incl: Vec<f64>) -> SensorFrame {
        let data: Vec<f32> = ranges.iter().flat_map(|&r| [r, 0.5, 0.0, 0.0]).collect();
        SensorFrame {
            context: Some(SensorContext {
                camera_calibrations: vec![],
                laser_calibrations: vec![LaserCalibration {
                    name: Some(2),
                    beam_inclinations: incl,
                    beam_inclination_min: Some(-0.1),
                    beam_inclination_max: Some(0.1),
                    extrinsic: Some(Transform { transform: I.to_vec() }),
                }],
            }),
            pose: Some(Transform { transform: I.to_vec() }),
            images: vec![],
            lasers: vec![Laser {
                name: Some(2),
                ri_return1: Some(RangeImage {
                    range_image_compressed: Some(compressed(&data, [h, w, 4])),
                    range_image_pose_compressed: None,
                }),
                ri_return2: None,
            }],
        }
    }

    #[test]
    fn a_column_looks_where_the_official_azimuth_says_and_empty_pixels_are_dropped() {
        // One row (inclination 0), four columns: azimuths 3π/4, π/4, −π/4, −3π/4.
        let f = frame(&[10.0, -1.0, 0.0, 10.0], 1, 4, vec![0.0]);
        let p = points(&f).unwrap().unwrap();
        assert_eq!(p.len(), 2);
        let s = 10.0 / 2f64.sqrt();
        assert!((p[0][0] + s).abs() < 1e-9 && (p[0][1] - s).abs() < 1e-9 && p[0][2].abs() < 1e-9, "{p:?}");
        assert!((p[1][0] + s).abs() < 1e-9 && (p[1][1] + s).abs() < 1e-9, "{p:?}");
        assert_eq!(p[0][3], 0.5);
    }

    #[test]
    fn a_matrix_reads_alike_packed_unpacked_and_split() {
        let m = MatrixFloat { data: vec![1.5, -2.0, 3.25], shape: Some(MatrixShape { dims: vec![1, 1, 3] }) };
        let packed = m.encode_to_vec();
        assert_eq!(decode_matrix(&packed).unwrap(), m);
        // Unpacked floats (key 0x0d, fixed32 each), and a packed run split in two.
        let mut unpacked: Vec<u8> = m.data.iter().flat_map(|v| [&[0x0d][..], &v.to_le_bytes()].concat()).collect();
        unpacked.extend(m.shape.as_ref().map(|s| [&[0x12, 6][..], &s.encode_to_vec()].concat()).unwrap());
        assert_eq!(decode_matrix(&unpacked).unwrap(), m);
        let mut split = vec![0x0a, 4];
        split.extend(1.5f32.to_le_bytes());
        split.extend([0x0a, 8]);
        split.extend((-2.0f32).to_le_bytes());
        split.extend(3.25f32.to_le_bytes());
        split.extend(&packed[packed.len() - 8..]);
        assert_eq!(decode_matrix(&split).unwrap(), m);
        assert!(decode_matrix(&[0x0a, 200]).is_err());
    }

    #[test]
    fn a_pose_per_pixel_is_applied_pixel_by_pixel() {
        // Two rows, one column; the lower pixel's pose is 10 m further along x (no column
        // shares a pose, so each pixel gets its own).
        let mut f = frame(&[5.0, 5.0], 2, 1, vec![0.0, 0.0]);
        f.lasers[0].name = Some(TOP);
        f.context.as_mut().unwrap().laser_calibrations[0].name = Some(TOP);
        let poses = vec![0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 10.0, 0.0, 0.0];
        f.lasers[0].ri_return1.as_mut().unwrap().range_image_pose_compressed = Some(compressed(&poses, [2, 1, 6]));
        let p = points(&f).unwrap().unwrap();
        assert!((p[0][0] - 5.0).abs() < 1e-9 && (p[1][0] - 15.0).abs() < 1e-9, "{p:?}");
    }

    #[test]
    fn rows_without_inclinations_are_spread_from_the_top_down() {
        // Two rows between −0.1 and 0.1: −0.05 and 0.05, reversed (row 0 the highest).
        let f = frame(&[1.0, 1.0], 2, 1, vec![]);
        let p = points(&f).unwrap().unwrap();
        assert!((p[0][2] - 0.05f64.sin()).abs() < 1e-9 && (p[1][2] + 0.05f64.sin()).abs() < 1e-9, "{p:?}");
    }

    #[test]
    fn a_bad_range_image_is_named_by_laser_and_field() {
        let mut f = frame(&[1.0, 1.0], 2, 1, vec![0.0]);
        let e = points(&f).unwrap_err();
        assert!(e.contains("laser_calibrations[FRONT].beam_inclinations") && e.contains("2 rows"), "{e}");
        f.lasers[0].ri_return1.as_mut().unwrap().range_image_compressed = Some(compressed(&[1.0; 16], [2, 2, 4]));
        f.context.as_mut().unwrap().laser_calibrations[0].beam_inclinations.clear();
        assert_eq!(points(&f).unwrap().unwrap().len(), 4);
        f.lasers[0].ri_return1.as_mut().unwrap().range_image_compressed = Some(compressed(&[1.0; 7], [2, 2, 2]));
        let e = points(&f).unwrap_err();
        assert!(e.contains("lasers[FRONT].ri_return1.range_image_compressed") && e.contains("7 values"), "{e}");
        f.lasers[0].ri_return1.as_mut().unwrap().range_image_compressed = Some(b"not zlib".to_vec());
        assert!(points(&f).unwrap_err().contains("not zlib data"));
        // Two calibrations of one laser would decode its image twice.
        let mut twice = f.clone();
        let c = twice.context.as_ref().unwrap().laser_calibrations[0].clone();
        twice.context.as_mut().unwrap().laser_calibrations.push(c);
        assert!(points(&twice).unwrap_err().contains("two calibrations of laser FRONT"));
        // A small record claiming millions of pixels (one-channel 1.0s compress to nothing).
        f.lasers[0].ri_return1.as_mut().unwrap().range_image_compressed =
            Some(compressed(&vec![1.0; 2_100_000], [2100, 1000, 1]));
        assert!(points(&f).unwrap_err().contains("2100 × 1000 pixels, more than the 2000000"));
        // A zlib bomb: 100 MB of zeros stops at the bound.
        use std::io::Write;
        let mut z = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::best());
        z.write_all(&vec![0u8; 100 << 20]).unwrap();
        f.lasers[0].ri_return1.as_mut().unwrap().range_image_compressed = Some(z.finish().unwrap());
        assert!(points(&f).unwrap_err().contains("more than"));
    }
}
