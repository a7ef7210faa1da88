//! 3D box geometry: yaw from quaternions, bird's-eye-view footprints, IoU and GIoU.

use crate::detections::BoxGeom;

/// Yaw (rotation about +z) of a nuScenes quaternion [w, x, y, z].
pub fn quat_yaw(q: [f64; 4]) -> f64 {
    let [w, x, y, z] = q;
    (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z))
}

/// Quaternion [w, x, y, z] of a pure yaw.
pub fn yaw_quat(yaw: f64) -> [f64; 4] {
    [(yaw / 2.0).cos(), 0.0, 0.0, (yaw / 2.0).sin()]
}

/// Counter-clockwise corners of the BEV footprint. nuScenes size is [width, length, height],
/// the length lies along the heading.
pub fn bev_corners(b: &BoxGeom) -> [[f64; 2]; 4] {
    let yaw = quat_yaw(b.rotation);
    let (s, c) = yaw.sin_cos();
    let (hl, hw) = (b.size[1] / 2.0, b.size[0] / 2.0);
    let [x, y, _] = b.translation;
    let local = [[hl, hw], [-hl, hw], [-hl, -hw], [hl, -hw]];
    // Counter-clockwise order after the rotation: (+l,+w), (-l,+w), (-l,-w), (+l,-w).
    local.map(|[u, v]| [x + c * u - s * v, y + s * u + c * v])
}

/// Shoelace area (positive for counter-clockwise polygons).
pub fn polygon_area(p: &[[f64; 2]]) -> f64 {
    let n = p.len();
    if n < 3 {
        return 0.0;
    }
    let mut a = 0.0;
    for i in 0..n {
        let j = (i + 1) % n;
        a += p[i][0] * p[j][1] - p[j][0] * p[i][1];
    }
    a / 2.0
}

fn cross(o: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
}

/// Intersection of two convex counter-clockwise polygons (Sutherland–Hodgman clipping).
pub fn convex_intersection(subject: &[[f64; 2]], clip: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let mut out: Vec<[f64; 2]> = subject.to_vec();
    for i in 0..clip.len() {
        if out.is_empty() {
            break;
        }
        let (a, b) = (clip[i], clip[(i + 1) % clip.len()]);
        let input = std::mem::take(&mut out);
        for k in 0..input.len() {
            let p = input[k];
            let q = input[(k + 1) % input.len()];
            let (dp, dq) = (cross(a, b, p), cross(a, b, q));
            if dp >= 0.0 {
                out.push(p);
            }
            if (dp >= 0.0) != (dq >= 0.0) {
                let t = dp / (dp - dq);
                out.push([p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])]);
            }
        }
    }
    out
}

/// Convex hull (Andrew's monotone chain), counter-clockwise.
pub fn convex_hull(points: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let mut pts = points.to_vec();
    pts.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    pts.dedup();
    if pts.len() < 3 {
        return pts;
    }
    let mut hull: Vec<[f64; 2]> = Vec::with_capacity(2 * pts.len());
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &[f64; 2]>> =
            if pass == 0 { Box::new(pts.iter()) } else { Box::new(pts.iter().rev()) };
        for &p in iter {
            while hull.len() >= start + 2 && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0 {
                hull.pop();
            }
            hull.push(p);
        }
        hull.pop();
    }
    hull
}

fn z_range(b: &BoxGeom) -> (f64, f64) {
    // nuScenes translation is the box centre.
    (b.translation[2] - b.size[2] / 2.0, b.translation[2] + b.size[2] / 2.0)
}

/// BEV IoU of two boxes.
pub fn bev_iou(a: &BoxGeom, b: &BoxGeom) -> f64 {
    let (pa, pb) = (bev_corners(a), bev_corners(b));
    let inter = polygon_area(&convex_intersection(&pa, &pb));
    let union = polygon_area(&pa) + polygon_area(&pb) - inter;
    if union <= 0.0 {
        0.0
    } else {
        inter / union
    }
}

/// 3D IoU of two boxes: rotated footprints' intersection times the vertical overlap.
pub fn iou_3d(a: &BoxGeom, b: &BoxGeom) -> f64 {
    let (pa, pb) = (bev_corners(a), bev_corners(b));
    let (a0, a1) = z_range(a);
    let (b0, b1) = z_range(b);
    let overlap_h = (a1.min(b1) - a0.max(b0)).max(0.0);
    if overlap_h == 0.0 {
        return 0.0;
    }
    let inter = polygon_area(&convex_intersection(&pa, &pb)) * overlap_h;
    let union = polygon_area(&pa) * (a1 - a0) + polygon_area(&pb) * (b1 - b0) - inter;
    if union > 0.0 {
        inter / union
    } else {
        0.0
    }
}

/// 3D IoU and 3D GIoU of two boxes (GIoU's enclosing volume: BEV convex hull × vertical span).
pub fn iou_giou_3d(a: &BoxGeom, b: &BoxGeom) -> (f64, f64) {
    let (pa, pb) = (bev_corners(a), bev_corners(b));
    let inter_bev = polygon_area(&convex_intersection(&pa, &pb));
    let (a0, a1) = z_range(a);
    let (b0, b1) = z_range(b);
    let overlap_h = (a1.min(b1) - a0.max(b0)).max(0.0);
    let inter = inter_bev * overlap_h;
    let va = polygon_area(&pa) * (a1 - a0);
    let vb = polygon_area(&pb) * (b1 - b0);
    let union = va + vb - inter;
    let all: Vec<[f64; 2]> = pa.iter().chain(pb.iter()).copied().collect();
    let hull = polygon_area(&convex_hull(&all)) * (a1.max(b1) - a0.min(b0));
    let iou = if union > 0.0 { inter / union } else { 0.0 };
    let giou = if hull > 0.0 { iou - (hull - union) / hull } else { iou };
    (iou, giou)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bx(x: f64, y: f64, w: f64, l: f64, yaw: f64) -> BoxGeom {
        BoxGeom { translation: [x, y, 0.0], size: [w, l, 2.0], rotation: yaw_quat(yaw), velocity: [0.0, 0.0] }
    }

    #[test]
    fn iou_3d_of_known_overlaps_and_equal_to_the_giou_pass() {
        let a = bx(0.0, 0.0, 2.0, 2.0, 0.0);
        assert_eq!(iou_3d(&a, &a), 1.0);
        // Half the footprint shared: 2 / (4 + 4 − 2).
        assert!((iou_3d(&a, &bx(1.0, 0.0, 2.0, 2.0, 0.0)) - 1.0 / 3.0).abs() < 1e-12);
        // A square turned by 90° is itself.
        assert!((iou_3d(&a, &bx(0.0, 0.0, 2.0, 2.0, std::f64::consts::FRAC_PI_2)) - 1.0).abs() < 1e-12);
        // Half the height shared: the same 1/3.
        let mut up = a;
        up.translation[2] = 1.0;
        assert!((iou_3d(&a, &up) - 1.0 / 3.0).abs() < 1e-12);
        up.translation[2] = 2.5;
        assert_eq!(iou_3d(&a, &up), 0.0);
        for k in 0..50 {
            let f = k as f64;
            let (p, q) = (bx(0.1 * f, 0.05 * f, 1.8, 4.5, 0.3 * f), bx(1.0, 0.5, 2.0, 4.0, -0.2 * f));
            assert!((iou_3d(&p, &q) - iou_giou_3d(&p, &q).0).abs() < 1e-12, "case {k}");
        }
    }

    #[test]
    fn yaw_round_trip() {
        for yaw in [-3.0, -1.0, 0.0, 0.5, 2.9] {
            assert!((quat_yaw(yaw_quat(yaw)) - yaw).abs() < 1e-12);
        }
    }

    #[test]
    fn identical_boxes_have_iou_one() {
        let a = bx(1.0, 2.0, 2.0, 4.0, 0.3);
        assert!((bev_iou(&a, &a) - 1.0).abs() < 1e-12);
        let (iou, giou) = iou_giou_3d(&a, &a);
        assert!((iou - 1.0).abs() < 1e-12 && (giou - 1.0).abs() < 1e-12);
    }

    #[test]
    fn half_shifted_axis_aligned_boxes() {
        // 2×4 boxes (w=2 along y, l=4 along x) shifted by 2 m in x: intersection 2×2=4, union 12.
        let a = bx(0.0, 0.0, 2.0, 4.0, 0.0);
        let b = bx(2.0, 0.0, 2.0, 4.0, 0.0);
        assert!((bev_iou(&a, &b) - 4.0 / 12.0).abs() < 1e-12);
        // Rotating a box by 90° swaps its footprint.
        let c = bx(0.0, 0.0, 2.0, 4.0, std::f64::consts::FRAC_PI_2);
        // Cross shape: intersection 2×2 = 4, union 8 + 8 − 4 = 12.
        assert!((bev_iou(&a, &c) - 4.0 / 12.0).abs() < 1e-9);
    }

    #[test]
    fn disjoint_boxes_have_negative_giou() {
        let a = bx(0.0, 0.0, 2.0, 2.0, 0.0);
        let b = bx(4.0, 0.0, 2.0, 2.0, 0.0);
        let (iou, giou) = iou_giou_3d(&a, &b);
        assert_eq!(iou, 0.0);
        // Hull 6×2×2 = 24, union 16: giou = −8/24.
        assert!((giou + 8.0 / 24.0).abs() < 1e-12);
    }
}
