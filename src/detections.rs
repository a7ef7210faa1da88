//! Detections: the tracker's input, one 3D box per detector output, grouped into frames.

use serde::{Deserialize, Serialize};

/// The ten nuScenes detection classes, in the reference's internal order (spec §3).
/// The first seven are the tracking classes written to the output.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Class {
    Bicycle,
    Bus,
    Car,
    Motorcycle,
    Pedestrian,
    Trailer,
    Truck,
    ConstructionVehicle,
    Barrier,
    TrafficCone,
}

impl Class {
    /// A person, a two-wheeler or a small static object: about a metre across, so that the
    /// viewer frames it closer and marks it smaller than a vehicle.
    pub fn is_small(self) -> bool {
        matches!(self, Class::Pedestrian | Class::Bicycle | Class::Motorcycle | Class::TrafficCone | Class::Barrier)
    }

    pub const ALL: [Class; 10] = [
        Class::Bicycle,
        Class::Bus,
        Class::Car,
        Class::Motorcycle,
        Class::Pedestrian,
        Class::Trailer,
        Class::Truck,
        Class::ConstructionVehicle,
        Class::Barrier,
        Class::TrafficCone,
    ];
    /// The nuScenes tracking classes (written to tracking output), sorted by name.
    pub const TRACKING: [Class; 7] =
        [Class::Bicycle, Class::Bus, Class::Car, Class::Motorcycle, Class::Pedestrian, Class::Trailer, Class::Truck];

    pub fn name(self) -> &'static str {
        match self {
            Class::Bicycle => "bicycle",
            Class::Bus => "bus",
            Class::Car => "car",
            Class::Motorcycle => "motorcycle",
            Class::Pedestrian => "pedestrian",
            Class::Trailer => "trailer",
            Class::Truck => "truck",
            Class::ConstructionVehicle => "construction_vehicle",
            Class::Barrier => "barrier",
            Class::TrafficCone => "traffic_cone",
        }
    }

    pub fn from_name(name: &str) -> Option<Class> {
        Class::ALL.iter().copied().find(|c| c.name() == name)
    }

    pub fn index(self) -> usize {
        self as usize
    }

    /// Whether the class is one of the seven nuScenes tracking classes.
    pub fn is_tracking(self) -> bool {
        self.index() < 7
    }

    /// The ten names, comma-separated (for a message about an unknown class).
    pub fn known() -> String {
        Class::ALL.iter().map(|c| c.name()).collect::<Vec<_>>().join(", ")
    }

    /// The message for a tracking result of class `name` that is not a tracking class: the
    /// devkit knows only the seven.
    pub fn not_tracking(name: &str) -> String {
        let seven: Vec<&str> = Class::TRACKING.iter().map(|c| c.name()).collect();
        format!("{name:?} is not a tracking class ({})", seven.join(", "))
    }
}

impl std::fmt::Display for Class {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Where a box came from: frame index in processing order and record index inside that frame's
/// list in the input file. Sinks use it to look up fields the tracker does not read.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct DetRef {
    pub frame: u32,
    pub index: u32,
}

/// The geometry of a 3D box as nuScenes stores it (global frame, metres, quaternion w,x,y,z).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BoxGeom {
    pub translation: [f64; 3],
    /// nuScenes order: width, length, height.
    pub size: [f64; 3],
    pub rotation: [f64; 4],
    pub velocity: [f64; 2],
}

/// One detection of a frame, validated.
#[derive(Clone, Debug, PartialEq)]
pub struct Detection {
    pub geom: BoxGeom,
    pub class: Class,
    pub score: f64,
    pub attribute: String,
    /// Fields of the input record the tracker does not use, carried through unchanged.
    pub extra: Vec<(String, serde_json::Value)>,
}

/// One key frame of a scene, with its detections in file order.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    pub token: String,
    /// Seconds (f64), as the reference reads them.
    pub timestamp: f64,
    /// First frame of a scene: the tracker resets here.
    pub first: bool,
    /// Name of the scene, when known (nuScenes dataroot); otherwise "scene-<k>".
    pub scene: String,
    pub detections: Vec<Detection>,
    /// Records of this frame whose class is not one of the ten, skipped on explicit request.
    /// They still make the frame non-empty (spec §5.1 counts raw detections).
    pub skipped_unknown: usize,
}

/// Most detections one frame may have. Association compares every detection with every
/// tracklet in its gate: 100 000 detections packed in one frame took 85 s and 21 GB in one step.
/// A detector's output after NMS has hundreds (nuScenes' evaluation takes at most 500 boxes a
/// sample).
pub const MAX_DETECTIONS_PER_FRAME: usize = 10_000;

/// The first frame with more than [`MAX_DETECTIONS_PER_FRAME`] detections, as an error message.
pub fn check_frame_sizes(frames: &[Frame]) -> Result<(), String> {
    match frames.iter().find(|f| f.detections.len() > MAX_DETECTIONS_PER_FRAME) {
        Some(f) => Err(too_many_detections(&f.token, f.detections.len())),
        None => Ok(()),
    }
}

/// The message of a frame with `n` detections, more than a frame may have.
pub fn too_many_detections(frame: &str, n: usize) -> String {
    format!(
        "frame {frame} has {n} detections, more than the {MAX_DETECTIONS_PER_FRAME} a frame may have \
         (association compares each with every tracklet near it; a detector's output after NMS has hundreds: \
         filter by score first)"
    )
}

/// The scenes of an ordered frame list, as index ranges: a scene starts at every frame flagged
/// `first` and at the list's first frame (spec §2). The one place frames are cut into scenes.
pub fn scene_ranges(frames: &[Frame]) -> Vec<std::ops::Range<usize>> {
    let mut starts: Vec<usize> = (0..frames.len()).filter(|&i| i == 0 || frames[i].first).collect();
    let ends: Vec<usize> = starts.iter().skip(1).copied().chain(std::iter::once(frames.len())).collect();
    if frames.is_empty() {
        starts.clear();
    }
    starts.into_iter().zip(ends).map(|(a, b)| a..b).collect()
}

impl Frame {
    /// A frame is empty (and wipes every track, spec §5.1) when nothing at all was detected.
    pub fn is_empty_input(&self) -> bool {
        self.detections.is_empty() && self.skipped_unknown == 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(first: bool) -> Frame {
        Frame {
            token: String::new(),
            timestamp: 0.0,
            first,
            scene: String::new(),
            detections: vec![],
            skipped_unknown: 0,
        }
    }

    #[test]
    fn scenes_start_at_first_frames_and_at_the_start() {
        let f: Vec<Frame> = [false, false, true, true, false].into_iter().map(frame).collect();
        assert_eq!(scene_ranges(&f), vec![0..2, 2..3, 3..5]);
        assert_eq!(scene_ranges(&f[..1]), vec![0..1]);
        assert!(scene_ranges(&[]).is_empty());
    }

    #[test]
    fn class_names_round_trip_and_order() {
        for (i, c) in Class::ALL.iter().enumerate() {
            assert_eq!(c.index(), i);
            assert_eq!(Class::from_name(c.name()), Some(*c));
        }
        assert!(Class::Truck.is_tracking());
        assert!(!Class::Barrier.is_tracking());
        assert_eq!(Class::from_name("vehicle.car"), None);
        let mut sorted = Class::TRACKING.map(|c| c.name());
        sorted.sort();
        assert_eq!(sorted, Class::TRACKING.map(|c| c.name()));
    }
}
