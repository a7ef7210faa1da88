//! `synth --format waymo`: the synthetic scenes as a Waymo Open Dataset case. Each scene is a
//! context at 10 Hz: one segment TFRecord of frames (context name, timestamp, vehicle pose,
//! laser labels with difficulty levels), ground truth and detections as `Objects` files, all
//! in each frame's vehicle frame. With sensors, each frame also has a TOP range image (with
//! per-pixel poses and its calibration) and five camera JPEGs, as a Waymo frame has.

use std::path::Path;

use rayon::prelude::*;

use super::scene::{generate_scene, Sample, SynthScene};
use super::SynthConfig;
use crate::data::atomic::OutputSet;
use crate::data::waymo::input::{waymo_type, Pose};
use crate::data::waymo::{frame_record, tfrecord, ObjectType, WaymoBox, WaymoFrame, WaymoObject};
use crate::data::Result;
use crate::geometry::quat_yaw;

/// Waymo's LEVEL_2: a box with at most this many LIDAR points (else LEVEL_1).
const LEVEL_2_MAX_POINTS: i64 = 5;

/// The Waymo type of a nuScenes category; None for what Waymo does not label.
fn category_type(category: &str) -> Option<ObjectType> {
    if category.starts_with("vehicle.bicycle") || category.starts_with("vehicle.motorcycle") {
        Some(ObjectType::Cyclist)
    } else if category.starts_with("vehicle.") {
        Some(ObjectType::Vehicle)
    } else if category.starts_with("human.pedestrian") {
        Some(ObjectType::Pedestrian)
    } else if category.starts_with("movable_object.") {
        Some(ObjectType::Sign)
    } else {
        None
    }
}

/// The vehicle pose of a sample: the ego's position and yaw (flat ground).
fn pose(s: &Sample) -> [f64; 16] {
    let (sn, c) = s.ego_yaw.sin_cos();
    [c, -sn, 0.0, s.ego[0], sn, c, 0.0, s.ego[1], 0.0, 0.0, 1.0, s.ego[2], 0.0, 0.0, 0.0, 1.0]
}

fn vehicle_box(p: &Pose, translation: [f64; 3], size: [f64; 3], rotation: [f64; 4]) -> WaymoBox {
    let yaw = quat_yaw(rotation) - p.yaw();
    WaymoBox {
        center: p.to_vehicle(translation),
        length: size[1],
        width: size[0],
        height: size[2],
        heading: yaw.sin().atan2(yaw.cos()),
    }
}

/// One scene as a context: its frames (with labels) and its detections.
fn context(scene: &SynthScene, name: &str) -> (Vec<WaymoFrame>, Vec<WaymoObject>) {
    let mut frames = Vec::with_capacity(scene.samples.len());
    let mut dets = Vec::new();
    for s in &scene.samples {
        let m = pose(s);
        let p = Pose::of(&m);
        let object = |bx, kind, id: String, score| WaymoObject {
            context: name.to_string(),
            timestamp: s.timestamp,
            bx,
            kind,
            id,
            score,
            overlap_with_nlz: false,
            detection_difficulty: 0,
            tracking_difficulty: 0,
            speed: None,
        };
        let labels = s
            .anns
            .iter()
            .filter(|a| a.num_lidar_pts > 0)
            .filter_map(|a| {
                let inst = &scene.instances[a.instance];
                let kind = category_type(inst.category)?;
                let level = if a.num_lidar_pts <= LEVEL_2_MAX_POINTS { 2 } else { 1 };
                let bx = vehicle_box(&p, a.translation, a.size, a.rotation);
                Some(WaymoObject {
                    detection_difficulty: level,
                    tracking_difficulty: level,
                    ..object(bx, kind, inst.token.clone(), 1.0)
                })
            })
            .collect();
        for d in &s.dets {
            let bx = vehicle_box(&p, d.translation, d.size, d.rotation);
            let speed = Some(p.velocity_to_vehicle(d.velocity));
            dets.push(WaymoObject { speed, ..object(bx, waymo_type(d.class), String::new(), d.score as f32) });
        }
        frames.push(WaymoFrame { context: name.to_string(), timestamp: s.timestamp, pose: m, labels, record: None });
    }
    (frames, dets)
}

/// A sample's sensor fields (TOP range image and pixel poses, five camera JPEGs, their
/// calibrations) as a `Frame` message of their own: appended to the frame's record, they merge
/// into it (protobuf messages concatenate).
fn sensor_fields(s: &Sample, spec: &super::sensors::SensorSpec) -> Result<Vec<u8>> {
    use super::sensors::{camera_image, intrinsic, waymo_range_image, WAYMO_CAMERAS, WAYMO_TOP_INCLINATION};
    use crate::data::waymo::proto::Transform;
    use crate::data::waymo::sensors::*;
    let at = |yaw: f64, t: [f64; 3]| {
        let (sn, c) = yaw.sin_cos();
        Some(Transform {
            transform: vec![c, -sn, 0.0, t[0], sn, c, 0.0, t[1], 0.0, 0.0, 1.0, t[2], 0.0, 0.0, 0.0, 1.0],
        })
    };
    let (h, w) = (spec.beams, spec.columns);
    // The synthetic car does not move during a sweep: every pixel has the frame's pose.
    let pixel = [0.0, 0.0, s.ego_yaw as f32, s.ego[0] as f32, s.ego[1] as f32, s.ego[2] as f32];
    let poses: Vec<f32> = (0..h * w).flat_map(|_| pixel).collect();
    let laser = Laser {
        name: Some(TOP),
        ri_return1: Some(RangeImage {
            range_image_compressed: Some(compressed_matrix(waymo_range_image(s, spec), [h, w, 4])),
            range_image_pose_compressed: Some(compressed_matrix(poses, [h, w, 6])),
        }),
        ri_return2: None,
    };
    let calibration = LaserCalibration {
        name: Some(TOP),
        beam_inclinations: Vec::new(),
        beam_inclination_min: Some(WAYMO_TOP_INCLINATION.0),
        beam_inclination_max: Some(WAYMO_TOP_INCLINATION.1),
        extrinsic: at(0.0, super::sensors::WAYMO_TOP_MOUNT),
    };
    let k = intrinsic(spec);
    let (mut images, mut cams) = (Vec::new(), Vec::new());
    for (name, yaw) in WAYMO_CAMERAS {
        let mut jpg = Vec::new();
        image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpg, 80)
            .encode(&camera_image(s, yaw, spec), spec.image.0, spec.image.1, image::ExtendedColorType::Rgb8)
            .map_err(|e| crate::data::Error::file(Path::new("."), format!("encoding a camera image: {e}")))?;
        images.push(CameraImage { name: Some(name), image: Some(jpg) });
        // camera_image's mount (super::sensors::camera_mount), in Waymo's camera axes.
        let (sn, c) = yaw.to_radians().sin_cos();
        cams.push(CameraCalibration {
            name: Some(name),
            intrinsic: vec![k[0][0], k[1][1], k[0][2], k[1][2], 0.0, 0.0, 0.0, 0.0, 0.0],
            extrinsic: at(yaw.to_radians(), [1.5 * c, 1.5 * sn, 1.5]),
            width: Some(spec.image.0 as i32),
            height: Some(spec.image.1 as i32),
        });
    }
    use prost::Message;
    Ok(SensorFrame {
        context: Some(SensorContext { camera_calibrations: cams, laser_calibrations: vec![calibration] }),
        pose: None,
        images,
        lasers: vec![laser],
    }
    .encode_to_vec())
}

/// What was written.
#[derive(Debug)]
pub struct WaymoSummary {
    pub contexts: usize,
    pub frames: usize,
    pub labels: usize,
    pub detections: usize,
}

/// Refuses a segments folder that holds segment files this run does not write (issue 28: an
/// earlier, larger synth's segments stayed, and `track --waymo-frames DIR/segments` read them
/// with the new ones). They are the user's to remove: a synth replaces, never deletes.
fn no_other_segments(segments: &Path, ours: &std::collections::HashSet<String>) -> Result<()> {
    let Ok(entries) = std::fs::read_dir(segments) else { return Ok(()) };
    let mut others: Vec<String> = entries
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".tfrecord") && !ours.contains(n))
        .collect();
    if others.is_empty() {
        return Ok(());
    }
    others.sort();
    let more = if others.len() > 3 { format!(" and {} more", others.len() - 3) } else { String::new() };
    Err(crate::data::Error::file(
        segments,
        format!(
            "holds segments this synth does not write ({}{more}): a folder of segments is read whole, so remove them or write elsewhere",
            others[..others.len().min(3)].join(", ")
        ),
    ))
}

/// Writes `DIR/segments/segment-<context>.tfrecord` (one per scene), `DIR/gt.bin` (the labels
/// as an `Objects` file) and `DIR/detections.bin`, all landing together.
pub fn write_waymo(dir: &Path, cfg: &SynthConfig) -> Result<WaymoSummary> {
    let cfg = SynthConfig { interval_us: super::WAYMO_INTERVAL_US, ..cfg.clone() };
    // Dense: the real TOP LIDAR's range image, 64 beams × 2650 columns (~150 000 returns).
    let spec = cfg.sensors.spec().map(|s| match cfg.sensors {
        super::SensorLevel::Dense => super::sensors::SensorSpec { beams: 64, columns: 2650, ..s },
        _ => s,
    });
    let with_sensors = cfg.sensor_scenes.unwrap_or(cfg.scenes);
    let name_of = |k: usize| format!("synth{:05}_{:04}_000_{:04}_000", cfg.seed % 100_000, k, k + 20);
    let segments = dir.join("segments");
    no_other_segments(&segments, &(0..cfg.scenes).map(|k| format!("segment-{}.tfrecord", name_of(k))).collect())?;
    let contexts: Vec<(String, Vec<WaymoFrame>, Vec<WaymoObject>, SynthScene)> = (0..cfg.scenes)
        .into_par_iter()
        .map(|k| {
            let name = name_of(k);
            let scene = generate_scene(&cfg, k);
            let (frames, dets) = context(&scene, &name);
            (name, frames, dets, scene)
        })
        .collect();
    std::fs::create_dir_all(&segments).map_err(|e| crate::data::Error::io(&segments, e))?;
    let mut set = OutputSet::new();
    let (mut labels, mut detections, mut n_frames) = (Vec::new(), Vec::new(), 0);
    for (k, (name, frames, dets, scene)) in contexts.iter().enumerate() {
        // One context's records at a time: a dense frame's sensor fields are a few MB.
        let records: Vec<Vec<u8>> = frames
            .par_iter()
            .zip(&scene.samples)
            .map(|(f, s)| -> Result<Vec<u8>> {
                let mut r = frame_record(f);
                if let Some(spec) = spec.as_ref().filter(|_| k < with_sensors) {
                    r.extend(sensor_fields(s, spec)?);
                }
                Ok(r)
            })
            .collect::<Result<_>>()?;
        set.write(&segments.join(format!("segment-{name}.tfrecord")), |w| {
            records.iter().try_for_each(|r| tfrecord::write_record(w, r))
        })?;
        labels.extend(frames.iter().flat_map(|f| f.labels.iter().cloned()));
        detections.extend(dets.iter().cloned());
        n_frames += frames.len();
    }
    let objects = crate::data::waymo::encode_objects;
    set.write(&dir.join("gt.bin"), |w| w.write_all(&objects(&labels)))?;
    set.write(&dir.join("detections.bin"), |w| w.write_all(&objects(&detections)))?;
    set.commit()?;
    Ok(WaymoSummary { contexts: contexts.len(), frames: n_frames, labels: labels.len(), detections: detections.len() })
}
