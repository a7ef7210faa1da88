//! The entity-path layout of a recording, and its colours, in one place.

use rerun::Rgba32;

use crate::detections::Class;

/// Paths of one run's subtree `/<run>/…` (see docs/recording.md).
#[derive(Clone, Debug)]
pub struct Paths {
    pub run: String,
}

impl Paths {
    pub fn new(run: &str) -> Self {
        Paths { run: sanitize(run) }
    }
    pub fn world(&self) -> String {
        format!("{}/world", self.run)
    }
    pub fn world_item(&self, item: &str) -> String {
        format!("{}/world/{item}", self.run)
    }
    pub fn scores_root(&self) -> String {
        format!("{}/scores", self.run)
    }
    /// The score series of one tracklet: `/<run>/scores/<scene>/T<id>`.
    pub fn score(&self, scene: &str, id: u32) -> String {
        format!("{}/scores/{}/T{id}", self.run, sanitize(scene))
    }
    /// The fused-score series of one common ID: `/<run>/scores/<scene>/F<id>`.
    pub fn fused_score(&self, scene: &str, id: u32) -> String {
        format!("{}/scores/{}/F{id}", self.run, sanitize(scene))
    }
    pub fn stats_root(&self) -> String {
        format!("{}/stats", self.run)
    }
    pub fn stat(&self, name: &str) -> String {
        format!("{}/stats/{name}", self.run)
    }
    pub fn events(&self) -> String {
        format!("{}/events", self.run)
    }
    /// One row per evaluation failure event (ID switch, false positive, miss).
    pub fn failures(&self) -> String {
        format!("{}/failures", self.run)
    }
    /// What the colours of the 3D view mean (a static text document).
    pub fn legend(&self) -> String {
        format!("{}/legend", self.run)
    }
    /// The event rows about the focused tracklets.
    pub fn focus_events(&self) -> String {
        format!("{}/focus/events", self.run)
    }
    /// The scores of written tracklets without a series of their own, batched per class:
    /// `/<run>/scores/<scene>/short/<class>`.
    pub fn short_scores(&self, scene: &str, class: Class) -> String {
        format!("{}/scores/{}/short/{}", self.run, sanitize(scene), class.name())
    }
}

/// How a recording names the classes: nuScenes' names, or on Waymo input Waymo's types (the
/// tracker's car is a vehicle, its bicycle a cyclist, its traffic cone a sign).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ClassNames {
    #[default]
    NuScenes,
    Waymo,
}

impl ClassNames {
    pub fn of(self, c: Class) -> &'static str {
        match self {
            ClassNames::NuScenes => c.name(),
            ClassNames::Waymo => crate::data::waymo::input::waymo_type(c).name(),
        }
    }
}

/// Every colour of a recording but the per-id and per-class ones, in one place.
pub mod palette {
    use rerun::Rgba32;

    pub const TRACKLETS: Rgba32 = Rgba32::from_rgb(80, 200, 120);
    pub const ACTIVE: Rgba32 = Rgba32::from_rgb(40, 140, 255);
    pub const DETECTIONS: Rgba32 = Rgba32::from_rgb(160, 160, 160);
    pub const MATCH: Rgba32 = Rgba32::from_rgb(255, 200, 0);
    pub const BIRTH: Rgba32 = Rgba32::from_rgb(0, 200, 255);
    pub const DEATH: Rgba32 = Rgba32::from_rgb(255, 60, 60);
    pub const FP: Rgba32 = Rgba32::from_rgb(255, 0, 160);
    pub const FN: Rgba32 = Rgba32::from_rgb(255, 140, 0);
    pub const IDS: Rgba32 = Rgba32::from_rgb(200, 0, 255);
    pub const GT: Rgba32 = Rgba32::from_rgb(235, 235, 235);
    pub const EGO: Rgba32 = Rgba32::from_rgb(255, 255, 255);
    pub const LIDAR: Rgba32 = Rgba32::from_rgb(0, 190, 255);
    pub const CAMERA: Rgba32 = Rgba32::from_rgb(255, 120, 0);
    pub const PAIR: Rgba32 = Rgba32::from_rgb(255, 230, 0);
    pub const FUSED: Rgba32 = Rgba32::from_rgb(255, 255, 255);
    /// `compare`: boxes only side A / only side B writes, and boxes linked differently.
    pub const ONLY_A: Rgba32 = Rgba32::from_rgb(255, 120, 60);
    pub const ONLY_B: Rgba32 = Rgba32::from_rgb(60, 160, 255);
    pub const LINKED: Rgba32 = Rgba32::from_rgb(230, 60, 200);
    /// Written boxes of tracklets out of focus.
    pub const DIMMED: Rgba32 = Rgba32::from_unmultiplied_rgba(150, 150, 150, 60);
}

/// A tracklet's colour when it is not written: its id colour, paler and translucent.
pub fn inactive_color(scene: u32, id: u32) -> Rgba32 {
    let [r, g, b, _] = id_color(scene, id).to_array();
    Rgba32::from_unmultiplied_rgba(r / 2 + 60, g / 2 + 60, b / 2 + 60, 140)
}

/// Entity path parts may not contain `/` or spaces; keep names readable. A part of dots only
/// (`.`, `..`) would read as a path step in the viewer (issue 28, class 3): its dots become `_`.
pub fn sanitize(s: &str) -> String {
    let out: String = s
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() || c == '-' || c == '_' || c == '.' { c } else { '_' })
        .collect();
    if out.is_empty() {
        "run".into()
    } else if out.bytes().all(|b| b == b'.') {
        "_".repeat(out.len())
    } else {
        out
    }
}

/// A stable, well-separated colour per (scene, id): golden-ratio hues.
pub fn id_color(scene: u32, id: u32) -> Rgba32 {
    // t - floor(t) is t % 1.0 exactly for t ≥ 0, without the libm fmod call (millions of
    // instances are coloured per replay).
    let t = id as f64 * 0.618_033_988_75 + scene as f64 * 0.137;
    hue_color((t - t.floor()) * 6.0)
}

/// The colour of hue sector position h ∈ [0, 6) at saturation 0.75, value 0.95.
fn hue_color(h: f64) -> Rgba32 {
    let (s, v) = (0.75, 0.95);
    let c = v * s;
    let x = c * (1.0 - ((h - 2.0 * (h / 2.0).floor()) - 1.0).abs());
    let (r, g, b) = match h as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = v - c;
    let to = |u: f64| ((u + m) * 255.0).round() as u8;
    Rgba32::from_rgb(to(r), to(g), to(b))
}

/// Detection colour by score: dark blue (0) → teal → yellow (1), a viridis-like ramp.
pub fn score_color(s: f64) -> Rgba32 {
    let stops = [(0.0, [68.0, 1.0, 84.0]), (0.5, [33.0, 145.0, 140.0]), (1.0, [253.0, 231.0, 37.0])];
    let s = s.clamp(0.0, 1.0);
    let (a, b) = if s <= 0.5 { (stops[0], stops[1]) } else { (stops[1], stops[2]) };
    let t = (s - a.0) / (b.0 - a.0);
    let c: [u8; 3] = std::array::from_fn(|k| (a.1[k] + t * (b.1[k] - a.1[k])).round() as u8);
    Rgba32::from_rgb(c[0], c[1], c[2])
}

/// Class colours of the annotation context (class id = index + 1).
pub fn class_color(c: Class) -> Rgba32 {
    match c {
        Class::Car => Rgba32::from_rgb(80, 160, 255),
        Class::Truck => Rgba32::from_rgb(40, 90, 200),
        Class::Bus => Rgba32::from_rgb(150, 90, 230),
        Class::Trailer => Rgba32::from_rgb(120, 120, 200),
        Class::Pedestrian => Rgba32::from_rgb(255, 160, 60),
        Class::Bicycle => Rgba32::from_rgb(230, 80, 130),
        Class::Motorcycle => Rgba32::from_rgb(220, 60, 60),
        Class::ConstructionVehicle => Rgba32::from_rgb(200, 180, 60),
        Class::Barrier => Rgba32::from_rgb(160, 160, 160),
        Class::TrafficCone => Rgba32::from_rgb(255, 110, 0),
    }
}

pub fn class_id(c: Class) -> u16 {
    c.index() as u16 + 1
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Issue 28, class 3: a label of dots only is no path step (`compare --a-label ..` made
    /// `/../…`); `/`, spaces and control characters become `_`, as before.
    #[test]
    fn an_entity_path_part_is_never_a_path_step() {
        assert_eq!(sanitize(".."), "__");
        assert_eq!(sanitize("."), "_");
        assert_eq!(sanitize("../x"), ".._x");
        assert_eq!(sanitize("a b/c\n"), "a_b_c_");
        assert_eq!(sanitize("v1.0"), "v1.0");
        assert_eq!(sanitize(""), "run");
    }

    #[test]
    fn id_colours_are_those_of_the_fmod_formula() {
        // The hue as first written, with `%` (libm's fmod); h % 2.0 in the sector too.
        let fmod_color = |scene: u32, id: u32| {
            let h = ((id as f64 * 0.618_033_988_75 + scene as f64 * 0.137) % 1.0) * 6.0;
            assert_eq!(h - 2.0 * (h / 2.0).floor(), h % 2.0);
            hue_color(h)
        };
        for scene in [0, 1, 7, 149, 5000] {
            for id in (0..20_000).chain([u32::MAX / 3, u32::MAX]) {
                assert_eq!(id_color(scene, id), fmod_color(scene, id), "scene {scene} id {id}");
            }
        }
    }
}
