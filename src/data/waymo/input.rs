//! A Waymo run's input and output: segment frames (poses) and detections become the
//! tracker's frames in the world frame; the tracker's boxes go back to each frame's vehicle
//! frame as tracking results.

use std::collections::HashMap;
use std::path::Path;

use super::{ObjectType, WaymoBox, WaymoFrame, WaymoObject};
use crate::data::error::{Error, Result};
use crate::detections::{BoxGeom, Class, Detection, Frame};
use crate::geometry::{quat_yaw, yaw_quat};
use crate::tracker::OutputBox;

/// The tracker class of a Waymo type. Signs are tracked only when asked (CenterPoint's Waymo
/// tracker drops them: `det3d/datasets/waymo/waymo_common.py`, "ignore sign class"), as the
/// static traffic-cone class.
pub fn tracker_class(t: ObjectType, signs: bool) -> Option<Class> {
    match t {
        ObjectType::Vehicle => Some(Class::Car),
        ObjectType::Pedestrian => Some(Class::Pedestrian),
        ObjectType::Cyclist => Some(Class::Bicycle),
        ObjectType::Sign => signs.then_some(Class::TrafficCone),
    }
}

/// The Waymo type a tracker class is written as.
pub fn waymo_type(c: Class) -> ObjectType {
    match c {
        Class::Pedestrian => ObjectType::Pedestrian,
        Class::Bicycle | Class::Motorcycle => ObjectType::Cyclist,
        Class::TrafficCone | Class::Barrier => ObjectType::Sign,
        _ => ObjectType::Vehicle,
    }
}

/// A rigid pose, split for the box transforms.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    pub r: [[f64; 3]; 3],
    pub t: [f64; 3],
}

impl Pose {
    pub fn of(m: &[f64; 16]) -> Pose {
        let r = [[m[0], m[1], m[2]], [m[4], m[5], m[6]], [m[8], m[9], m[10]]];
        Pose { r, t: [m[3], m[7], m[11]] }
    }

    /// As a rigid transform (the pose is checked to be one when read).
    pub fn rigid(&self) -> crate::data::sensors::Rigid {
        let r = nalgebra::Matrix3::from_fn(|i, j| self.r[i][j]);
        let q = nalgebra::UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(r));
        crate::data::sensors::Rigid::from_parts(nalgebra::Translation3::new(self.t[0], self.t[1], self.t[2]), q)
    }

    /// The rotation's yaw, as CenterPoint adds it to a box heading (`atan2(R10, R00)`).
    pub fn yaw(&self) -> f64 {
        self.r[1][0].atan2(self.r[0][0])
    }

    pub fn to_world(&self, p: [f64; 3]) -> [f64; 3] {
        let r = &self.r;
        std::array::from_fn(|i| r[i][0] * p[0] + r[i][1] * p[1] + r[i][2] * p[2] + self.t[i])
    }

    pub fn to_vehicle(&self, p: [f64; 3]) -> [f64; 3] {
        let d = [p[0] - self.t[0], p[1] - self.t[1], p[2] - self.t[2]];
        let r = &self.r;
        std::array::from_fn(|i| r[0][i] * d[0] + r[1][i] * d[1] + r[2][i] * d[2])
    }

    /// A vehicle-frame velocity (vx, vy, 0) rotated into the world, z dropped.
    pub fn velocity_to_world(&self, v: [f64; 2]) -> [f64; 2] {
        [self.r[0][0] * v[0] + self.r[0][1] * v[1], self.r[1][0] * v[0] + self.r[1][1] * v[1]]
    }

    pub fn velocity_to_vehicle(&self, v: [f64; 2]) -> [f64; 2] {
        [self.r[0][0] * v[0] + self.r[1][0] * v[1], self.r[0][1] * v[0] + self.r[1][1] * v[1]]
    }
}

/// An angle in (−π, π].
fn wrap(a: f64) -> f64 {
    let tau = std::f64::consts::TAU;
    let w = a - tau * (a / tau).round();
    if w <= -std::f64::consts::PI {
        w + tau
    } else {
        w
    }
}

/// A vehicle-frame box in the world (nuScenes geometry: size is width, length, height).
pub fn box_to_world(p: &Pose, b: &WaymoBox, speed: Option<[f64; 2]>) -> BoxGeom {
    BoxGeom {
        translation: p.to_world(b.center),
        size: [b.width, b.length, b.height],
        rotation: yaw_quat(wrap(b.heading + p.yaw())),
        velocity: speed.map_or([0.0, 0.0], |v| p.velocity_to_world(v)),
    }
}

/// A world box back in a frame's vehicle frame.
pub fn box_to_vehicle(p: &Pose, g: &BoxGeom) -> WaymoBox {
    WaymoBox {
        center: p.to_vehicle(g.translation),
        length: g.size[1],
        width: g.size[0],
        height: g.size[2],
        heading: wrap(quat_yaw(g.rotation) - p.yaw()),
    }
}

/// The tracker's input from a Waymo run, with what is needed to write its results back.
#[derive(Debug, Default)]
pub struct WaymoRun {
    /// In time order within each context, contexts by name; world coordinates.
    pub frames: Vec<Frame>,
    pub poses: Vec<Pose>,
    /// (context, timestamp) of each frame.
    pub keys: Vec<(String, i64)>,
    /// Every frame's laser labels (ground truth, when the segments have labels).
    pub labels: Vec<WaymoObject>,
    /// Detections of a type that is not tracked (signs, unless asked).
    pub skipped: usize,
    /// Detections with `metadata.speed_x/speed_y`.
    pub with_speed: usize,
    /// Where each frame's record is (none without segments).
    pub records: Vec<Option<super::sensors::RecordAt>>,
}

/// The frame token of a Waymo frame: `<context>@<timestamp>`.
pub fn token(context: &str, ts: i64) -> String {
    format!("{context}@{ts}")
}

/// Puts each detection into its frame (every detection must have one) and every frame into
/// the world frame with its pose.
pub fn assemble(
    frames_path: &Path,
    frames: Vec<WaymoFrame>,
    dets_path: &Path,
    dets: Vec<WaymoObject>,
    signs: bool,
) -> Result<WaymoRun> {
    if frames.is_empty() {
        return Err(Error::file(frames_path, "holds no frames"));
    }
    let index: HashMap<(&str, i64), usize> =
        frames.iter().enumerate().map(|(i, f)| ((f.context.as_str(), f.timestamp), i)).collect();
    let contexts: HashMap<&str, (i64, i64, usize)> = frames.iter().fold(HashMap::new(), |mut m, f| {
        let e = m.entry(f.context.as_str()).or_insert((f.timestamp, f.timestamp, 0));
        *e = (e.0.min(f.timestamp), e.1.max(f.timestamp), e.2 + 1);
        m
    });
    let mut run = WaymoRun::default();
    let mut per_frame: Vec<Vec<Detection>> = vec![Vec::new(); frames.len()];
    let poses: Vec<Pose> = frames.iter().map(|f| Pose::of(&f.pose)).collect();
    for (i, d) in dets.iter().enumerate() {
        let at = || format!("object {i} (context {}, timestamp {})", super::shown(&d.context), d.timestamp);
        let Some(&k) = index.get(&(d.context.as_str(), d.timestamp)) else {
            let why = match contexts.get(d.context.as_str()) {
                None => format!("no frame of this context in {}", frames_path.display()),
                Some((a, b, n)) => format!("the context's {n} frames ({a} … {b}) have none at this timestamp"),
            };
            let field =
                if contexts.contains_key(d.context.as_str()) { "frame_timestamp_micros" } else { "context_name" };
            return Err(Error::field(dets_path, at(), field, why));
        };
        let Some(class) = tracker_class(d.kind, signs) else {
            run.skipped += 1;
            continue;
        };
        run.with_speed += d.speed.is_some() as usize;
        per_frame[k].push(Detection {
            geom: box_to_world(&poses[k], &d.bx, d.speed),
            class,
            score: d.score as f64,
            attribute: String::new(),
            extra: Vec::new(),
        });
    }
    for (k, (f, dets)) in frames.into_iter().zip(per_frame).enumerate() {
        let first = k == 0 || run.keys[k - 1].0 != f.context;
        run.frames.push(Frame {
            token: token(&f.context, f.timestamp),
            timestamp: f.timestamp as f64 * 1e-6,
            first,
            scene: f.context.clone(),
            detections: dets,
            skipped_unknown: 0,
        });
        run.keys.push((f.context, f.timestamp));
        run.labels.extend(f.labels);
        run.records.push(f.record);
    }
    run.poses = poses;
    Ok(run)
}

/// The tracker's boxes as tracking results in each frame's vehicle frame.
pub fn results(run: &WaymoRun, outputs: &[Vec<OutputBox>]) -> Vec<WaymoObject> {
    results_of(&run.poses, &run.keys, outputs)
}

/// [`results`] of frames given by their poses and (context, timestamp) keys.
pub fn results_of(poses: &[Pose], keys: &[(String, i64)], outputs: &[Vec<OutputBox>]) -> Vec<WaymoObject> {
    let mut out = Vec::with_capacity(outputs.iter().map(|o| o.len()).sum());
    for ((boxes, pose), (context, ts)) in outputs.iter().zip(poses).zip(keys) {
        for b in boxes {
            out.push(WaymoObject {
                context: context.clone(),
                timestamp: *ts,
                bx: box_to_vehicle(pose, &b.geom),
                kind: waymo_type(b.class),
                id: b.id.to_string(),
                score: b.score as f32,
                overlap_with_nlz: false,
                detection_difficulty: 0,
                tracking_difficulty: 0,
                speed: Some(pose.velocity_to_vehicle(b.geom.velocity)),
            });
        }
    }
    out
}

/// The identity pose: a frame without a pose stays in its own vehicle frame.
pub const IDENTITY: [f64; 16] = [1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0];

/// Frames without segments (ground truth and results only): every (context, timestamp) the
/// objects name, contexts by name and each in time order, with the identity pose. A frame
/// that no file has an object in is not known, and not there.
pub fn frames_of_objects<'a>(sets: impl IntoIterator<Item = &'a [WaymoObject]>) -> Vec<WaymoFrame> {
    let mut keys: Vec<(&str, i64)> = sets.into_iter().flatten().map(|o| (o.context.as_str(), o.timestamp)).collect();
    keys.sort_unstable();
    keys.dedup();
    keys.into_iter()
        .map(|(c, t)| WaymoFrame {
            context: c.to_string(),
            timestamp: t,
            pose: IDENTITY,
            labels: Vec::new(),
            record: None,
        })
        .collect()
}

/// The ground truth of a run's frames as the recording shows it: per frame its objects in the
/// world frame (each object's ID its instance; signs as traffic cones), and the number of
/// objects in frames the run does not have.
pub fn ground_truth(run: &WaymoRun, gt: &[WaymoObject]) -> (crate::data::nuscenes::GroundTruth, usize) {
    use crate::data::nuscenes::{GroundTruth, GtBox, GtSample};
    let index: HashMap<(&str, i64), usize> =
        run.keys.iter().enumerate().map(|(i, (c, t))| ((c.as_str(), *t), i)).collect();
    let mut samples: Vec<GtSample> = run
        .frames
        .iter()
        .zip(&run.keys)
        .zip(&run.poses)
        .map(|((f, (_, ts)), p)| GtSample {
            token: f.token.clone(),
            scene: f.scene.clone(),
            timestamp_us: *ts,
            ego: p.t,
            boxes: Vec::new(),
            bike_racks: Vec::new(),
        })
        .collect();
    let mut outside = 0;
    for o in gt {
        let Some(&i) = index.get(&(o.context.as_str(), o.timestamp)) else {
            outside += 1;
            continue;
        };
        let g = box_to_world(&run.poses[i], &o.bx, None);
        samples[i].boxes.push(GtBox {
            instance: o.id.clone(),
            class: tracker_class(o.kind, true).expect("every type has a class"),
            translation: g.translation,
            size: g.size,
            rotation: g.rotation,
            num_pts: 0,
        });
    }
    (GroundTruth { samples }, outside)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_box_goes_to_the_world_and_back() {
        let (s, c) = 0.7f64.sin_cos();
        let m = [c, -s, 0.0, 100.0, s, c, 0.0, -50.0, 0.0, 0.0, 1.0, 2.0, 0.0, 0.0, 0.0, 1.0];
        let p = Pose::of(&m);
        let b = WaymoBox { center: [10.0, 2.0, 0.8], length: 4.5, width: 2.0, height: 1.6, heading: 3.0 };
        let g = box_to_world(&p, &b, Some([5.0, 0.0]));
        // The vehicle's x axis points at 0.7 rad in the world.
        assert!((g.translation[0] - (100.0 + 10.0 * c - 2.0 * s)).abs() < 1e-12);
        assert!((g.velocity[0] - 5.0 * c).abs() < 1e-12 && (g.velocity[1] - 5.0 * s).abs() < 1e-12);
        assert!((quat_yaw(g.rotation) - wrap(3.7)).abs() < 1e-12);
        let back = box_to_vehicle(&p, &g);
        for (a, b) in back.center.iter().zip(b.center) {
            assert!((a - b).abs() < 1e-9);
        }
        assert!((back.heading - 3.0).abs() < 1e-12);
        assert_eq!((back.length, back.width, back.height), (4.5, 2.0, 1.6));
        let v = p.velocity_to_vehicle(g.velocity);
        assert!((v[0] - 5.0).abs() < 1e-12 && v[1].abs() < 1e-12);
    }

    #[test]
    fn every_type_maps_and_signs_only_when_asked() {
        for t in ObjectType::ALL {
            match tracker_class(t, true) {
                Some(c) => assert_eq!(waymo_type(c), t),
                None => unreachable!(),
            }
        }
        assert_eq!(tracker_class(ObjectType::Sign, false), None);
    }
}
