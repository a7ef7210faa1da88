//! The coordinate frame a recording shows a frame in. The tracker works in global (nuScenes,
//! Waymo's world) or sensor (KITTI) coordinates; the 3D view shows them around the ego:
//! shifted to it on nuScenes (the global orientation kept), and in the vehicle frame on Waymo
//! (x forward, y left, z up at the ego), where the boxes read as the `Objects` files give them.

use crate::geometry::quat_yaw;

/// Where the ego is in one frame, in the tracker's coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ego {
    pub position: [f64; 3],
    /// The pose's rotation (vehicle → world), when the recording shows the vehicle frame.
    pub rotation: Option<[[f64; 3]; 3]>,
}

/// World → recording coordinates for one frame: `p − origin`, then with a rotation `Rᵀ(p − t)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct View {
    pub origin: [f64; 3],
    rotation: Option<([[f64; 3]; 3], f64)>,
}

impl Default for View {
    fn default() -> Self {
        View::shifted([0.0; 3])
    }
}

impl View {
    /// A translation only (f32 resolves global coordinates to ~1e-4 m only).
    pub fn shifted(origin: [f64; 3]) -> View {
        View { origin, rotation: None }
    }

    /// The frame an ego defines: on the ground below it with the global orientation, or its
    /// vehicle frame when the ego has a rotation.
    pub fn of_ego(e: &Ego) -> View {
        match e.rotation {
            None => View::shifted([e.position[0], e.position[1], 0.0]),
            Some(r) => View { origin: e.position, rotation: Some((r, r[1][0].atan2(r[0][0]))) },
        }
    }

    /// Whether the view turns with the ego (the vehicle frame).
    pub fn turns(&self) -> bool {
        self.rotation.is_some()
    }

    pub fn point(&self, p: [f64; 3]) -> [f32; 3] {
        let o = self.origin;
        let d = [p[0] - o[0], p[1] - o[1], p[2] - o[2]];
        match &self.rotation {
            None => [d[0] as f32, d[1] as f32, d[2] as f32],
            Some((r, _)) => std::array::from_fn(|i| (r[0][i] * d[0] + r[1][i] * d[1] + r[2][i] * d[2]) as f32),
        }
    }

    /// The same point in f64 (where the recording's frame is computed with, not drawn).
    pub fn point64(&self, p: [f64; 3]) -> [f64; 3] {
        let o = self.origin;
        let d = [p[0] - o[0], p[1] - o[1], p[2] - o[2]];
        match &self.rotation {
            None => d,
            Some((r, _)) => std::array::from_fn(|i| r[0][i] * d[0] + r[1][i] * d[1] + r[2][i] * d[2]),
        }
    }

    /// A box rotation (nuScenes [w, x, y, z]) as Rerun's [x, y, z, w] in this view: with a
    /// rotation, the box keeps its yaw relative to the ego's (boxes stay upright, as Waymo's are).
    pub fn rotation(&self, q: [f64; 4]) -> [f32; 4] {
        match &self.rotation {
            None => [q[1] as f32, q[2] as f32, q[3] as f32, q[0] as f32],
            Some((_, yaw)) => {
                let h = (quat_yaw(q) - yaw) / 2.0;
                [0.0, 0.0, h.sin() as f32, h.cos() as f32]
            }
        }
    }

    /// A sensor's orientation (→ global) in this view, as Rerun's [x, y, z, w].
    pub fn turn(&self, q: nalgebra::UnitQuaternion<f64>) -> [f32; 4] {
        let q = match &self.rotation {
            None => q,
            Some((r, _)) => {
                let m = nalgebra::Matrix3::from_fn(|i, j| r[i][j]);
                let r = nalgebra::UnitQuaternion::from_matrix_eps(&m, 1e-12, 100, nalgebra::UnitQuaternion::identity());
                r.inverse() * q
            }
        };
        [q.i as f32, q.j as f32, q.k as f32, q.w as f32]
    }

    /// A ground-plane vector (a velocity) in this view.
    pub fn vector(&self, v: [f64; 2]) -> [f64; 2] {
        match &self.rotation {
            None => v,
            Some((r, _)) => [r[0][0] * v[0] + r[1][0] * v[1], r[0][1] * v[0] + r[1][1] * v[1]],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::yaw_quat;

    fn turned(yaw: f64, t: [f64; 3]) -> View {
        let (s, c) = yaw.sin_cos();
        View::of_ego(&Ego { position: t, rotation: Some([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) })
    }

    #[test]
    fn the_vehicle_frame_puts_the_ego_at_the_origin_facing_x() {
        let v = turned(std::f64::consts::FRAC_PI_2, [100.0, 50.0, 3.0]);
        // 10 m ahead of an ego heading north (+y) is x = 10 in its frame.
        let p = v.point([100.0, 60.0, 4.0]);
        assert!((p[0] - 10.0).abs() < 1e-5 && p[1].abs() < 1e-5 && (p[2] - 1.0).abs() < 1e-6, "{p:?}");
        // A box heading north is aligned with the ego: yaw 0 in its frame.
        let q = v.rotation(yaw_quat(std::f64::consts::FRAC_PI_2));
        assert!(q[2].abs() < 1e-7 && (q[3] - 1.0).abs() < 1e-7, "{q:?}");
        // Moving north at 5 m/s is moving forward.
        let w = v.vector([0.0, 5.0]);
        assert!((w[0] - 5.0).abs() < 1e-12 && w[1].abs() < 1e-12);
    }

    #[test]
    fn a_shifted_view_keeps_orientation_and_height() {
        let v = View::of_ego(&Ego { position: [10.0, 20.0, 1.5], rotation: None });
        assert_eq!(v.point([11.0, 22.0, 0.5]), [1.0, 2.0, 0.5]);
        assert_eq!(v.rotation([0.5, 0.1, 0.2, 0.3]), [0.1, 0.2, 0.3, 0.5]);
        assert_eq!(v.vector([1.0, 2.0]), [1.0, 2.0]);
        assert!(!v.turns());
    }
}
