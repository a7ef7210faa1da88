//! Filtering / motion models: where a tracklet is expected in the next frame.
//!
//! The point tracker keeps no filter: the detection is back-projected by its own velocity
//! (spec §5). The Kalman variants predict the tracklet forward instead (spec §10).

use std::f64::consts::PI;

use nalgebra::{Matrix2, SMatrix, SVector, Vector2};

use crate::detections::BoxGeom;
use crate::geometry::{quat_yaw, yaw_quat};

/// Back-projection offset of a detection into the previous frame: (−v·τ), in f64.
pub fn back_projection(velocity: [f64; 2], tau: f64) -> [f64; 2] {
    [(-velocity[0]) * tau, (-velocity[1]) * tau]
}

/// Kalman filter state of a tracklet.
#[derive(Clone, Debug, PartialEq)]
pub enum Kalman {
    /// The reference's constant-acceleration filter: x = [p, v, a] (2-D each), F with τ² (quirk Q7).
    Ca { x: SVector<f64, 6>, p: SMatrix<f64, 6, 6> },
    /// Constant velocity: x = [p, v].
    Cv { x: SVector<f64, 4>, p: SMatrix<f64, 4, 4> },
    /// AB3DMOT's 3D box filter: x = [x, y, z, θ, l, w, h, vx, vy, vz] in AB3DMOT's own box
    /// parameterisation (KITTI's camera frame: x right, y down, z forward, (x, y, z) the centre
    /// of the bottom face, θ = KITTI's ry), constant velocity per frame step, the whole box
    /// measured; `tau` is the last step's length, for velocities in m/s.
    /// Boxed: the point tracker's tracklets should not carry 900 bytes of unused filter.
    Box3d(Box<Box3dState>),
}

/// State of the AB3DMOT box filter.
#[derive(Clone, Debug, PartialEq)]
pub struct Box3dState {
    pub x: SVector<f64, 10>,
    pub p: SMatrix<f64, 10, 10>,
    pub tau: f64,
}

/// An angle in [−π, π), as AB3DMOT's `within_range`.
pub fn within_range(mut a: f64) -> f64 {
    use std::f64::consts::PI;
    if a >= PI {
        a -= 2.0 * PI;
    }
    if a < -PI {
        a += 2.0 * PI;
    }
    a
}

/// AB3DMOT's orientation correction: turns the predicted heading by π when it and the observed
/// one are more than 90° apart (a box seen from the other end), then unwraps across ±π.
pub fn orientation_correction(pre: f64, obs: f64) -> (f64, f64) {
    use std::f64::consts::PI;
    let (mut pre, obs) = (within_range(pre), within_range(obs));
    let d = (obs - pre).abs();
    if d > PI / 2.0 && d < PI * 3.0 / 2.0 {
        pre = within_range(pre + PI);
    }
    if (obs - pre).abs() >= PI * 3.0 / 2.0 {
        if obs > 0.0 {
            pre += 2.0 * PI;
        } else {
            pre -= 2.0 * PI;
        }
    }
    (pre, obs)
}

/// A box in AB3DMOT's parameterisation [x, y, z, ry, l, w, h] (camera frame, bottom-face
/// centre). The inverse of the KITTI reader's change into the tracker frame (X = z, Y = −x,
/// Z = −y + h/2, yaw = −ry − π/2, size [w, l, h]), with the same operations, so that a KITTI box
/// comes back as it was read, to rounding. The noise matrices (I) act on these coordinates, as
/// in AB3DMOT; in the tracker frame they would not (the box centre mixes y and h).
pub fn ab3dmot_box(g: &BoxGeom) -> [f64; 7] {
    let [w, l, h] = g.size;
    [
        -g.translation[1],
        -(g.translation[2] - h / 2.0),
        g.translation[0],
        wrap_angle(-quat_yaw(g.rotation) - PI / 2.0),
        l,
        w,
        h,
    ]
}

/// The tracker-frame box of an AB3DMOT state (its first seven values).
fn geom_of_ab3dmot(x: &[f64]) -> BoxGeom {
    BoxGeom {
        translation: [x[2], -x[0], -x[1] + x[6] / 2.0],
        size: [x[5], x[4], x[6]],
        rotation: yaw_quat(wrap_angle(-x[3] - PI / 2.0)),
        velocity: [0.0, 0.0],
    }
}

/// An angle in [−π, π) (as the KITTI reader wraps it).
fn wrap_angle(a: f64) -> f64 {
    let mut a = a % (2.0 * PI);
    if a >= PI {
        a -= 2.0 * PI;
    }
    if a < -PI {
        a += 2.0 * PI;
    }
    a
}

/// Process noise spectral density of the CV model (m²/s³): accelerations of about 1.4 m/s².
const CV_ACCEL_VAR: f64 = 2.0;
/// Measurement noise of the CV model (m²): detector centres are good to about 0.5 m.
const CV_MEAS_VAR: f64 = 0.25;

impl Kalman {
    pub fn new_ca(pos: [f64; 2], vel: [f64; 2]) -> Self {
        let x = SVector::<f64, 6>::from([pos[0], pos[1], vel[0], vel[1], 0.0, 0.0]);
        Kalman::Ca { x, p: SMatrix::<f64, 6, 6>::identity() * 10.0 }
    }

    pub fn new_cv(pos: [f64; 2], vel: [f64; 2]) -> Self {
        let x = SVector::<f64, 4>::from([pos[0], pos[1], vel[0], vel[1]]);
        let p = SMatrix::<f64, 4, 4>::from_diagonal(&SVector::<f64, 4>::from([1.0, 1.0, 10.0, 10.0]));
        Kalman::Cv { x, p }
    }

    /// AB3DMOT's initial filter: P = 10·I, velocities 10⁴ (one box says nothing of its speed).
    pub fn new_box(g: &BoxGeom) -> Self {
        let b = ab3dmot_box(g);
        let x = SVector::<f64, 10>::from([b[0], b[1], b[2], b[3], b[4], b[5], b[6], 0.0, 0.0, 0.0]);
        let mut d = SVector::<f64, 10>::repeat(10.0);
        for k in 7..10 {
            d[k] = 10_000.0;
        }
        Kalman::Box3d(Box::new(Box3dState { x, p: SMatrix::<f64, 10, 10>::from_diagonal(&d), tau: 0.0 }))
    }

    /// The bird's-eye-view position in the tracker frame.
    pub fn position(&self) -> [f64; 2] {
        match self {
            Kalman::Ca { x, .. } => [x[0], x[1]],
            Kalman::Cv { x, .. } => [x[0], x[1]],
            // Camera z forward is X, camera x right is −Y.
            Kalman::Box3d(b) => [b.x[2], -b.x[0]],
        }
    }

    /// Velocity in m/s.
    pub fn velocity(&self) -> [f64; 2] {
        match self {
            Kalman::Ca { x, .. } => [x[2], x[3]],
            Kalman::Cv { x, .. } => [x[2], x[3]],
            Kalman::Box3d(b) => {
                let (x, tau) = (&b.x, b.tau);
                if tau > 0.0 {
                    [x[9] / tau, -x[7] / tau]
                } else {
                    [0.0, 0.0]
                }
            }
        }
    }

    /// The filtered box (Box3d only; the others filter the centre alone).
    pub fn box_geom(&self, template: &BoxGeom) -> BoxGeom {
        match self {
            Kalman::Box3d(b) => BoxGeom { velocity: self.velocity(), ..geom_of_ab3dmot(b.x.as_slice()) },
            _ => {
                let mut g = *template;
                let p = self.position();
                g.translation[0] = p[0];
                g.translation[1] = p[1];
                g.velocity = self.velocity();
                g
            }
        }
    }

    pub fn predict(&mut self, tau: f64) {
        match self {
            Kalman::Ca { x, p } => {
                let mut f = SMatrix::<f64, 6, 6>::identity();
                let t2 = tau * tau;
                f[(0, 2)] = tau;
                f[(1, 3)] = tau;
                f[(0, 4)] = t2;
                f[(1, 5)] = t2;
                f[(2, 4)] = tau;
                f[(3, 5)] = tau;
                *x = f * *x;
                *p = f * *p * f.transpose() + SMatrix::<f64, 6, 6>::identity();
            }
            Kalman::Cv { x, p } => {
                let mut f = SMatrix::<f64, 4, 4>::identity();
                f[(0, 2)] = tau;
                f[(1, 3)] = tau;
                // Discrete white-noise acceleration model.
                let (t2, t3) = (tau * tau / 2.0, tau * tau * tau / 3.0);
                let mut q = SMatrix::<f64, 4, 4>::zeros();
                for k in 0..2 {
                    q[(k, k)] = t3 * CV_ACCEL_VAR;
                    q[(k, k + 2)] = t2 * CV_ACCEL_VAR;
                    q[(k + 2, k)] = t2 * CV_ACCEL_VAR;
                    q[(k + 2, k + 2)] = tau * CV_ACCEL_VAR;
                }
                *x = f * *x;
                *p = f * *p * f.transpose() + q;
            }
            Kalman::Box3d(b) => {
                let Box3dState { x, p, tau: t } = &mut **b;
                // One step per frame, whatever τ (AB3DMOT's model); Q = I, 0.01 for velocities.
                let mut f = SMatrix::<f64, 10, 10>::identity();
                for k in 0..3 {
                    f[(k, k + 7)] = 1.0;
                }
                let mut q = SMatrix::<f64, 10, 10>::identity();
                for k in 7..10 {
                    q[(k, k)] = 0.01;
                }
                *x = f * *x;
                *p = f * *p * f.transpose() + q;
                x[3] = within_range(x[3]);
                *t = tau;
            }
        }
    }

    /// Measurement update with a whole box (Box3d), after AB3DMOT's orientation correction;
    /// the other filters take its centre.
    pub fn update_box(&mut self, g: &BoxGeom) {
        let Kalman::Box3d(b) = self else {
            self.update([g.translation[0], g.translation[1]]);
            return;
        };
        let Box3dState { x, p, .. } = &mut **b;
        let m = ab3dmot_box(g);
        let (pre, obs) = orientation_correction(x[3], m[3]);
        x[3] = pre;
        let z = SVector::<f64, 7>::from([m[0], m[1], m[2], obs, m[4], m[5], m[6]]);
        let mut h = SMatrix::<f64, 7, 10>::zeros();
        for k in 0..7 {
            h[(k, k)] = 1.0;
        }
        let rm = SMatrix::<f64, 7, 7>::identity();
        let y = z - h * *x;
        let s = h * *p * h.transpose() + rm;
        let si = s.try_inverse().unwrap_or_else(SMatrix::<f64, 7, 7>::zeros);
        let k = *p * h.transpose() * si;
        *x += k * y;
        let ikh = SMatrix::<f64, 10, 10>::identity() - k * h;
        *p = ikh * *p * ikh.transpose() + k * rm * k.transpose();
        x[3] = within_range(x[3]);
    }

    fn meas_var(&self) -> f64 {
        match self {
            Kalman::Ca { .. } | Kalman::Box3d(_) => 1.0,
            Kalman::Cv { .. } => CV_MEAS_VAR,
        }
    }

    /// Innovation covariance S = H P Hᵀ + R of the position measurement.
    pub fn innovation_cov(&self) -> Matrix2<f64> {
        let pp = match self {
            Kalman::Ca { p, .. } => p.fixed_view::<2, 2>(0, 0).into_owned(),
            Kalman::Cv { p, .. } => p.fixed_view::<2, 2>(0, 0).into_owned(),
            // Tracker (X, Y) = camera (z, −x).
            Kalman::Box3d(b) => Matrix2::new(b.p[(2, 2)], -b.p[(2, 0)], -b.p[(0, 2)], b.p[(0, 0)]),
        };
        pp + Matrix2::identity() * self.meas_var()
    }

    /// Mahalanobis distance of a measured position from the predicted one.
    pub fn mahalanobis(&self, z: [f64; 2]) -> f64 {
        let pos = self.position();
        let y = Vector2::new(z[0] - pos[0], z[1] - pos[1]);
        match self.innovation_cov().try_inverse() {
            Some(si) => (y.transpose() * si * y)[(0, 0)].max(0.0).sqrt(),
            None => f64::INFINITY,
        }
    }

    /// Measurement update with a position, Joseph form (as the reference's filterpy does).
    pub fn update(&mut self, z: [f64; 2]) {
        let r = self.meas_var();
        match self {
            Kalman::Ca { x, p } => joseph_update::<6>(x, p, [0, 1], z, r),
            Kalman::Cv { x, p } => joseph_update::<4>(x, p, [0, 1], z, r),
            // Tracker (X, Y) measures camera (z, −x).
            Kalman::Box3d(b) => joseph_update::<10>(&mut b.x, &mut b.p, [2, 0], [z[0], -z[1]], r),
        }
    }
}

/// Joseph-form update with a measurement of the state values at `idx`.
fn joseph_update<const N: usize>(
    x: &mut SVector<f64, N>,
    p: &mut SMatrix<f64, N, N>,
    idx: [usize; 2],
    z: [f64; 2],
    r: f64,
) {
    let mut h = SMatrix::<f64, 2, N>::zeros();
    h[(0, idx[0])] = 1.0;
    h[(1, idx[1])] = 1.0;
    let rm = Matrix2::identity() * r;
    let y = Vector2::new(z[0], z[1]) - h * *x;
    let s = h * *p * h.transpose() + rm;
    // S is symmetric positive definite (P is, R = r·I with r > 0), so the inverse exists.
    let si = s.try_inverse().unwrap_or_else(Matrix2::zeros);
    let k = *p * h.transpose() * si;
    *x += k * y;
    let ikh = SMatrix::<f64, N, N>::identity() - k * h;
    *p = ikh * *p * ikh.transpose() + k * rm * k.transpose();
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ca_predict_uses_tau_squared() {
        let mut k = Kalman::new_ca([0.0, 0.0], [1.0, 0.0]);
        if let Kalman::Ca { x, .. } = &mut k {
            x[4] = 2.0; // a_x
        }
        k.predict(0.5);
        // p = v τ + a τ² = 0.5 + 2·0.25 (not ½ a τ²).
        assert_eq!(k.position(), [1.0, 0.0]);
        assert_eq!(k.velocity(), [2.0, 0.0]);
    }

    #[test]
    fn update_pulls_towards_the_measurement() {
        let mut k = Kalman::new_ca([0.0, 0.0], [0.0, 0.0]);
        k.predict(0.0);
        k.update([1.0, -1.0]);
        let p = k.position();
        // τ = 0: P = 10 + Q = 11, R = 1 → gain 11/12.
        assert!((p[0] - 11.0 / 12.0).abs() < 1e-12 && (p[1] + 11.0 / 12.0).abs() < 1e-12, "{p:?}");
    }

    #[test]
    fn cv_moves_at_constant_velocity_and_gates_by_mahalanobis() {
        let mut k = Kalman::new_cv([0.0, 0.0], [2.0, 1.0]);
        k.predict(0.5);
        assert_eq!(k.position(), [1.0, 0.5]);
        assert!(k.mahalanobis([1.0, 0.5]) == 0.0);
        assert!(k.mahalanobis([5.0, 0.5]) > k.mahalanobis([2.0, 0.5]));
    }

    #[test]
    fn orientation_is_corrected_to_an_acute_angle() {
        use std::f64::consts::PI;
        // A box observed from the other end: the prediction turns by π.
        let (pre, obs) = orientation_correction(0.1, 0.1 + PI - 0.05);
        assert!((pre - (0.1 + PI - 2.0 * PI)).abs() < 1e-12 || (obs - pre).abs() < PI / 2.0, "{pre} {obs}");
        assert!((obs - pre).abs() < PI / 2.0);
        // Across ±π: unwrapped so that the difference is small.
        let (pre, obs) = orientation_correction(PI - 0.05, -PI + 0.05);
        assert!((obs - pre).abs() < 0.2, "{pre} {obs}");
    }

    #[test]
    fn box_filter_moves_the_whole_box_at_constant_velocity() {
        let g = BoxGeom {
            translation: [0.0, 0.0, 1.0],
            size: [1.8, 4.5, 1.5],
            rotation: yaw_quat(0.3),
            velocity: [0.0; 2],
        };
        let mut k = Kalman::new_box(&g);
        for step in 1..=6 {
            k.predict(0.1);
            let mut m = g;
            m.translation[0] = step as f64; // 1 m per frame = 10 m/s
            k.update_box(&m);
        }
        let v = k.velocity();
        assert!((v[0] - 10.0).abs() < 1.5, "{v:?}");
        let b = k.box_geom(&g);
        assert!((b.size[1] - 4.5).abs() < 1e-6 && (quat_yaw(b.rotation) - 0.3).abs() < 1e-6, "{b:?}");
    }

    #[test]
    fn the_box_filter_runs_in_kittis_camera_frame() {
        use crate::data::kitti::CamBox;
        let cam = CamBox { h: 1.5, w: 1.6, l: 4.2, x: 2.9, y: 1.6, z: 6.4, ry: 3.1 };
        let g = cam.geom();
        // The state holds the camera box, as AB3DMOT's filter does.
        let Kalman::Box3d(b) = Kalman::new_box(&g) else { unreachable!() };
        let want = [cam.x, cam.y, cam.z, cam.ry, cam.l, cam.w, cam.h];
        for (k, w) in want.iter().enumerate() {
            assert!((b.x[k] - w).abs() < 1e-12, "{k}: {} vs {w}", b.x[k]);
        }
        // And comes back as the reader's box.
        let back = CamBox::from_geom(&Kalman::Box3d(b).box_geom(&g));
        for (p, q) in [(back.x, cam.x), (back.y, cam.y), (back.z, cam.z), (back.ry, cam.ry), (back.h, cam.h)] {
            assert!((p - q).abs() < 1e-12, "{back:?}");
        }
    }

    #[test]
    fn back_projection_is_minus_v_tau() {
        assert_eq!(back_projection([2.0, -4.0], 0.5), [-1.0, 2.0]);
        assert_eq!(back_projection([2.0, -4.0], 0.0), [-0.0, 0.0]);
    }
}
