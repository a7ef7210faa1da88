//! The sensor data under a recording: each recorded frame's LIDAR points and camera images,
//! shared by every run of the recording (`/sensors/…`, outside the runs' subtrees) and placed
//! in the frame the runs' 3D views show (see [`super::View`]).

use rerun::{Color, RecordingStream};

use super::view::View;
use crate::data::sensors::Shot;

pub type Result<T> = std::result::Result<T, rerun::RecordingStreamError>;

/// Entity paths.
pub const ROOT: &str = "sensors";
pub const LIDAR: &str = "sensors/lidar";

pub fn camera(channel: &str) -> String {
    format!("sensors/cameras/{}", super::layout::sanitize(channel))
}

/// What the points are coloured by.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum PointColor {
    /// Height above the ground: dark blue-grey low, pale high, so that boxes stay readable.
    #[default]
    Height,
    /// The return's intensity.
    Intensity,
}

/// How the points are drawn.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PointStyle {
    pub color: PointColor,
    /// Keep one point per cube of this side (m); none: every point.
    pub voxel: Option<f64>,
}

/// One frame's sensor data, read: the points in the global frame (x, y, z, intensity) and how
/// many of them the key-frame sweep has (the first ones; none when it could not be read), and
/// each camera's image.
#[derive(Debug, Default)]
pub struct SensorFrame {
    pub points: Vec<[f64; 4]>,
    pub key_points: Option<usize>,
    pub images: Vec<(Shot, Vec<u8>, &'static str)>,
}

/// Bytes a frame's sensor data adds to the recording, by kind.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SensorBytes {
    pub points: u64,
    pub images: u64,
}

impl std::ops::AddAssign for SensorBytes {
    fn add_assign(&mut self, o: Self) {
        self.points += o.points;
        self.images += o.images;
    }
}

/// One point per voxel of side `s` (the first in file order), in place.
pub fn voxel_downsample(points: &mut Vec<[f32; 3]>, colors: &mut Vec<Color>, s: f64) {
    let mut seen = std::collections::HashSet::with_capacity(points.len());
    let mut k = 0;
    for i in 0..points.len() {
        let p = points[i];
        let key =
            ((p[0] as f64 / s).floor() as i64, (p[1] as f64 / s).floor() as i64, (p[2] as f64 / s).floor() as i64);
        if seen.insert(key) {
            points[k] = p;
            colors[k] = colors[i];
            k += 1;
        }
    }
    points.truncate(k);
    colors.truncate(k);
}

/// A point's colour: low saturation and dim, under the boxes' colours.
fn point_color(style: PointColor, height: f64, intensity: f64) -> Color {
    let t = match style {
        PointColor::Height => ((height + 0.5) / 3.5).clamp(0.0, 1.0),
        PointColor::Intensity => intensity.clamp(0.0, 1.0),
    };
    let mix = |a: f64, b: f64| (a + (b - a) * t) as u8;
    Color::from_unmultiplied_rgba(mix(55.0, 210.0), mix(70.0, 200.0), mix(110.0, 170.0), 200)
}

/// Logs a frame's points and images in `view` (the frame's recording frame); returns the bytes.
/// The images are moved into the recording (they are the frame's largest part). What the frame
/// lacks of `channels` (and the points) is cleared: the viewer would show the last frame's.
pub fn log_frame(
    rec: &RecordingStream,
    f: &mut SensorFrame,
    view: &View,
    style: &PointStyle,
    channels: &[String],
) -> Result<SensorBytes> {
    let mut bytes = SensorBytes::default();
    if f.points.is_empty() {
        rec.log(LIDAR, &rerun::Clear::flat())?;
    } else {
        let mut pts: Vec<[f32; 3]> = Vec::with_capacity(f.points.len());
        for p in &f.points {
            pts.push(view.point([p[0], p[1], p[2]]));
        }
        // Heights from the frame's ground (its lowest points: KITTI's sensor frame puts it
        // 1.7 m down), intensities on the frame's own scale (KITTI 0–1, nuScenes 0–255).
        let mut zs: Vec<f32> = pts.iter().map(|p| p[2]).collect();
        let k = zs.len() / 50;
        let ground = *zs.select_nth_unstable_by(k, f32::total_cmp).1 as f64;
        let top = f.points.iter().map(|p| p[3]).fold(0.0f64, f64::max).max(1e-9);
        let mut colors: Vec<Color> = pts
            .iter()
            .zip(&f.points)
            .map(|(q, p)| point_color(style.color, q[2] as f64 - ground, p[3] / top))
            .collect();
        if let Some(s) = style.voxel {
            voxel_downsample(&mut pts, &mut colors, s);
        }
        bytes.points = pts.len() as u64 * 16;
        // In UI points: a point stays a dot at any distance, under the boxes.
        let radius = rerun::components::Radius::new_ui_points(1.2);
        rec.log(LIDAR, &rerun::Points3D::new(pts).with_colors(colors).with_radii([radius]))?;
    }
    for ch in channels.iter().filter(|c| !f.images.iter().any(|(s, _, _)| &s.channel == *c)) {
        rec.log(camera(ch), &rerun::Clear::recursive())?;
    }
    for (shot, data, media) in f.images.drain(..) {
        let path = camera(&shot.channel);
        let t = shot.to_global.translation.vector;
        let at = view.point([t.x, t.y, t.z]);
        let q = view.turn(shot.to_global.rotation);
        let k = shot.intrinsic;
        rec.log(path.as_str(), &rerun::Transform3D::from_translation_rotation(at, rerun::Quaternion::from_xyzw(q)))?;
        rec.log(
            path.as_str(),
            &rerun::Pinhole::from_focal_length_and_resolution(
                [k[0][0] as f32, k[1][1] as f32],
                [shot.width as f32, shot.height as f32],
            )
            .with_principal_point([k[0][2] as f32, k[1][2] as f32])
            .with_image_plane_distance(2.0),
        )?;
        bytes.images += data.len() as u64;
        rec.log(format!("{path}/image"), &rerun::EncodedImage::new(data).with_media_type(media))?;
    }
    Ok(bytes)
}
