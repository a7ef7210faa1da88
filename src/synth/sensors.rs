//! LIDAR-like points and small camera images for a generated dataroot: a spinning LIDAR's rays
//! hit the annotated boxes (the nearest hit wins, so a box hides what is behind it) or the
//! ground, and six cameras see the boxes as shaded blocks. Deterministic: no random stream is
//! drawn, so the rest of the dataset is unchanged by them.

use nalgebra::{Matrix3, Rotation3, UnitQuaternion};

use super::scene::Sample;

/// Where LIDAR_TOP sits on the ego (the calibrated_sensor row; nuScenes' is close to it).
pub const LIDAR_MOUNT: [f64; 3] = [0.94, 0.0, 1.84];

/// The cameras: channel and yaw on the ego (nuScenes' six, at its mounting angles).
pub const CAMERAS: [(&str, f64); 6] = [
    ("CAM_FRONT", 0.0),
    ("CAM_FRONT_RIGHT", -55.0),
    ("CAM_BACK_RIGHT", -110.0),
    ("CAM_BACK", 180.0),
    ("CAM_BACK_LEFT", 110.0),
    ("CAM_FRONT_LEFT", 55.0),
];

/// Camera mount: 1.5 m forward of the ego origin on its axis of view, 1.5 m up.
const CAMERA_HEIGHT: f64 = 1.5;

/// The LIDAR's and cameras' resolution.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SensorSpec {
    /// Beams between −25° and +5° elevation, and columns around 360°.
    pub beams: usize,
    pub columns: usize,
    /// Ground hits kept: one in this many (the ground is most of a sweep and says least).
    pub ground_every: usize,
    pub image: (u32, u32),
    /// Horizontal field of view of each camera, degrees.
    pub fov: f64,
    /// Pixel noise in the images, so that they compress about as a camera's photos do (the
    /// size of a recording is mostly its sensor data).
    pub texture: bool,
}

impl SensorSpec {
    /// The bundled demo's: sparse enough to keep `data/demo` a few MB.
    pub const DEMO: SensorSpec =
        SensorSpec { beams: 16, columns: 300, ground_every: 8, image: (192, 108), fov: 70.0, texture: false };
}

/// Rays stop at this range (m).
const MAX_RANGE: f64 = 70.0;

/// A box of the scene in the global frame: centre, half sizes (along its length, width,
/// height), yaw.
struct Obb {
    c: [f64; 3],
    h: [f64; 3],
    yaw: f64,
}

fn obbs(s: &Sample) -> Vec<Obb> {
    s.anns
        .iter()
        .map(|a| Obb {
            c: a.translation,
            h: [a.size[1] / 2.0, a.size[0] / 2.0, a.size[2] / 2.0],
            yaw: crate::geometry::quat_yaw(a.rotation),
        })
        .collect()
}

/// The distance along a ray (origin `o`, unit direction `d`) to where it enters the box.
fn hit(b: &Obb, o: [f64; 3], d: [f64; 3]) -> Option<f64> {
    let (s, c) = b.yaw.sin_cos();
    let to = |v: [f64; 3]| [c * v[0] + s * v[1], -s * v[0] + c * v[1], v[2]];
    let lo = to([o[0] - b.c[0], o[1] - b.c[1], o[2] - b.c[2]]);
    let ld = to(d);
    let (mut t0, mut t1) = (0.0f64, MAX_RANGE);
    for k in 0..3 {
        if ld[k].abs() < 1e-12 {
            if lo[k].abs() > b.h[k] {
                return None;
            }
            continue;
        }
        let (a, z) = ((-b.h[k] - lo[k]) / ld[k], (b.h[k] - lo[k]) / ld[k]);
        t0 = t0.max(a.min(z));
        t1 = t1.min(a.max(z));
        if t0 > t1 {
            return None;
        }
    }
    (t0 > 0.0).then_some(t0)
}

/// Where a ray from `origin` along the unit direction `d` returns, and its intensity: the
/// nearest box, else the ground (when `ground` is kept), within range.
fn first_return(near: &[&Obb], origin: [f64; 3], d: [f64; 3], ground: bool) -> Option<(f64, f64)> {
    let object = near.iter().filter_map(|b| hit(b, origin, d)).min_by(f64::total_cmp);
    let g = (d[2] < 0.0).then(|| -origin[2] / d[2]).filter(|&t| t <= MAX_RANGE);
    match (object, g) {
        // 2 cm into the box: a return on a face would count in or out of it by rounding.
        (Some(t), g) if g.is_none_or(|g| t < g) => Some((t + 0.02, 60.0)),
        (_, Some(g)) if ground => Some((g, 8.0)),
        _ => None,
    }
}

/// The boxes a sensor at `origin` can see.
fn near(boxes: &[Obb], origin: [f64; 3]) -> Vec<&Obb> {
    boxes.iter().filter(|b| (b.c[0] - origin[0]).hypot(b.c[1] - origin[1]) < MAX_RANGE + 10.0).collect()
}

/// Waymo's TOP LIDAR: where it sits on the vehicle (its calibration's translation) and its
/// beams' inclinations, lowest and highest (radians; the real one's −17.6° and +2.4°).
pub const WAYMO_TOP_MOUNT: [f64; 3] = [1.43, 0.0, 2.184];
pub const WAYMO_TOP_INCLINATION: (f64, f64) = (-0.3072, 0.0419);

/// Waymo's five cameras (`CameraName.Name`) and their yaw on the vehicle, degrees.
pub const WAYMO_CAMERAS: [(i32, f64); 5] = [(1, 0.0), (2, 45.0), (3, -45.0), (4, 90.0), (5, -90.0)];

/// One sample's TOP range image in Waymo's layout ([beams, columns, 4]: range, intensity,
/// elongation, no-label-zone): row 0 the highest beam, rows evenly spaced between
/// [`WAYMO_TOP_INCLINATION`]'s ends, column k at azimuth ((W − k − 0.5) / W · 2 − 1) · π, and
/// range −1 where there is no return (or the ground's is not kept, as [`lidar_sweep`] keeps
/// one in `ground_every`).
pub fn waymo_range_image(s: &Sample, spec: &SensorSpec) -> Vec<f32> {
    let (h, w) = (spec.beams, spec.columns);
    let boxes = obbs(s);
    let (sy, cy) = s.ego_yaw.sin_cos();
    let m = WAYMO_TOP_MOUNT;
    let origin = [s.ego[0] + cy * m[0] - sy * m[1], s.ego[1] + sy * m[0] + cy * m[1], s.ego[2] + m[2]];
    let near = near(&boxes, origin);
    let (lo, hi) = WAYMO_TOP_INCLINATION;
    let mut out = vec![0f32; h * w * 4];
    for row in 0..h {
        let el = (0.5 + (h - 1 - row) as f64) / h as f64 * (hi - lo) + lo;
        for col in 0..w {
            let az = (((w - col) as f64 - 0.5) / w as f64 * 2.0 - 1.0) * std::f64::consts::PI;
            let ds = [el.cos() * az.cos(), el.cos() * az.sin(), el.sin()];
            let d = [cy * ds[0] - sy * ds[1], sy * ds[0] + cy * ds[1], ds[2]];
            let kept_ground = (row * w + col).is_multiple_of(spec.ground_every.max(1));
            let px = &mut out[(row * w + col) * 4..(row * w + col) * 4 + 4];
            match first_return(&near, origin, d, kept_ground) {
                Some((t, intensity)) => px[..2].copy_from_slice(&[t as f32, intensity as f32 / 255.0]),
                None => px[0] = -1.0,
            }
        }
    }
    out
}

/// One sample's LIDAR sweep in the sensor frame (x forward, y left, z up at the mount), as a
/// nuScenes `.pcd.bin`: x, y, z, intensity, ring, float32 little-endian.
pub fn lidar_sweep(s: &Sample, spec: &SensorSpec) -> Vec<u8> {
    let boxes = obbs(s);
    let (sy, cy) = s.ego_yaw.sin_cos();
    let m = LIDAR_MOUNT;
    let origin = [s.ego[0] + cy * m[0] - sy * m[1], s.ego[1] + sy * m[0] + cy * m[1], s.ego[2] + m[2]];
    let near = near(&boxes, origin);
    let mut out = Vec::new();
    for beam in 0..spec.beams {
        let el = (-25.0 + 30.0 * beam as f64 / (spec.beams.max(2) - 1) as f64).to_radians();
        for col in 0..spec.columns {
            let az = std::f64::consts::TAU * col as f64 / spec.columns as f64;
            // Direction in the sensor frame, then turned with the ego.
            let ds = [el.cos() * az.cos(), el.cos() * az.sin(), el.sin()];
            let d = [cy * ds[0] - sy * ds[1], sy * ds[0] + cy * ds[1], ds[2]];
            let kept_ground = (beam * spec.columns + col).is_multiple_of(spec.ground_every.max(1));
            let Some((t, intensity)) = first_return(&near, origin, d, kept_ground) else { continue };
            for v in [ds[0] * t, ds[1] * t, ds[2] * t, intensity, beam as f64] {
                out.extend_from_slice(&(v as f32).to_le_bytes());
            }
        }
    }
    out
}

/// A camera's pose on the ego: (rotation camera → ego as nuScenes' [w, x, y, z], translation).
pub fn camera_mount(yaw_deg: f64) -> ([f64; 4], [f64; 3]) {
    let (s, c) = yaw_deg.to_radians().sin_cos();
    // Columns: the camera's x (right), y (down), z (forward) in ego coordinates.
    let m = Matrix3::new(s, 0.0, c, -c, 0.0, s, 0.0, -1.0, 0.0);
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(m));
    ([q.w, q.i, q.j, q.k], [1.5 * c, 1.5 * s, CAMERA_HEIGHT])
}

/// The camera's 3×3 intrinsics for `spec`.
pub fn intrinsic(spec: &SensorSpec) -> [[f64; 3]; 3] {
    let (w, h) = (spec.image.0 as f64, spec.image.1 as f64);
    let f = w / 2.0 / (spec.fov.to_radians() / 2.0).tan();
    [[f, 0.0, w / 2.0], [0.0, f, h / 2.0], [0.0, 0.0, 1.0]]
}

/// One camera's image of a sample, as RGB pixels: sky, ground darker with distance, and each
/// box in front of the camera as the rectangle its corners span, far ones first, shaded by
/// distance.
pub fn camera_image(s: &Sample, yaw_deg: f64, spec: &SensorSpec) -> Vec<u8> {
    let (w, h) = (spec.image.0 as usize, spec.image.1 as usize);
    let k = intrinsic(spec);
    let (q, t) = camera_mount(yaw_deg);
    let cam_to_ego = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]));
    let (sy, cy) = s.ego_yaw.sin_cos();
    let cam_at = [s.ego[0] + cy * t[0] - sy * t[1], s.ego[1] + sy * t[0] + cy * t[1], s.ego[2] + t[2]];
    // Global → camera: undo the ego's yaw and the mount.
    let to_cam = |p: [f64; 3]| {
        let d = [p[0] - cam_at[0], p[1] - cam_at[1], p[2] - cam_at[2]];
        let e = nalgebra::Vector3::new(cy * d[0] + sy * d[1], -sy * d[0] + cy * d[1], d[2]);
        cam_to_ego.inverse() * e
    };
    let mut px = vec![0u8; w * h * 3];
    let horizon = k[1][2];
    for y in 0..h {
        let c: [u8; 3] = if (y as f64) < horizon { [150, 170, 190] } else { [70, 72, 75] };
        for x in 0..w {
            px[(y * w + x) * 3..(y * w + x) * 3 + 3].copy_from_slice(&c);
        }
    }
    let mut rects: Vec<(f64, [i64; 4], [u8; 3])> = Vec::new();
    for b in obbs(s) {
        let (sb, cb) = b.yaw.sin_cos();
        let mut corners = Vec::with_capacity(8);
        for (u, v, z) in (0..8).map(|i| (i & 1, (i >> 1) & 1, (i >> 2) & 1)) {
            let (u, v) = ((2.0 * u as f64 - 1.0) * b.h[0], (2.0 * v as f64 - 1.0) * b.h[1]);
            let p = [b.c[0] + cb * u - sb * v, b.c[1] + sb * u + cb * v, b.c[2] + (2.0 * z as f64 - 1.0) * b.h[2]];
            corners.push(to_cam(p));
        }
        if corners.iter().any(|c| c.z < 0.5) {
            continue;
        }
        let depth = corners.iter().map(|c| c.z).fold(f64::INFINITY, f64::min);
        if depth > MAX_RANGE {
            continue;
        }
        let xs = corners.iter().map(|c| k[0][0] * c.x / c.z + k[0][2]);
        let ys = corners.iter().map(|c| k[1][1] * c.y / c.z + k[1][2]);
        let (x0, x1) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
        let (y0, y1) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
        let shade = (1.0 - depth / MAX_RANGE).clamp(0.25, 1.0);
        let tone = |c: f64| (c * shade) as u8;
        rects.push((depth, [x0 as i64, y0 as i64, x1 as i64, y1 as i64], [tone(200.0), tone(90.0), tone(60.0)]));
    }
    rects.sort_by(|a, b| b.0.total_cmp(&a.0));
    for (_, [x0, y0, x1, y1], c) in rects {
        for y in y0.max(0)..=y1.min(h as i64 - 1) {
            for x in x0.max(0)..=x1.min(w as i64 - 1) {
                let i = (y as usize * w + x as usize) * 3;
                px[i..i + 3].copy_from_slice(&c);
            }
        }
    }
    if spec.texture {
        // A fixed hash per pixel (no random stream), ±6 levels: about a camera photo's JPEG size.
        for (i, v) in px.iter_mut().enumerate() {
            let n = (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15).rotate_left(17).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            *v = (*v as i32 + ((n >> 60) as i32 * 3) / 4 - 6).clamp(0, 255) as u8;
        }
    }
    px
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_camera_mount_looks_along_its_yaw() {
        // CAM_FRONT_LEFT (55°): the camera's z axis (forward) is the ego's (cos 55°, sin 55°, 0).
        let (q, _) = camera_mount(55.0);
        let r = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]));
        let z = r * nalgebra::Vector3::z();
        let (s, c) = 55f64.to_radians().sin_cos();
        assert!((z.x - c).abs() < 1e-12 && (z.y - s).abs() < 1e-12 && z.z.abs() < 1e-12);
        // Its y axis (image down) is the ego's −z.
        assert!(((r * nalgebra::Vector3::y()).z + 1.0).abs() < 1e-12);
    }

    #[test]
    fn a_ray_enters_the_nearest_face() {
        let b = Obb { c: [10.0, 0.0, 1.0], h: [2.0, 1.0, 1.0], yaw: 0.0 };
        assert!((hit(&b, [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]).unwrap() - 8.0).abs() < 1e-12);
        assert!(hit(&b, [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]).is_none());
    }
}
