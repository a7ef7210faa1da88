//! Late fusion of LIDAR tracklets and camera tracklets (paper §III-D; spec §11–12): the
//! confidence-based ensemble (a tracklet seen by both modalities gains confidence, one seen by a
//! single modality decays) and the voting baselines it is compared with. Pure: the tracker's
//! state is only read.

use std::collections::HashMap;

use serde::{Deserialize, Serialize};

use crate::detections::{BoxGeom, Class, DetRef, Frame};
use crate::tracker::config::{TrackerConfig, CENTER_GATES};
use crate::tracker::trace::FrameTrace;
use crate::tracker::{FrameInput, OutputBox, Tracker, Tracklet};

/// How the two modalities' tracklets are combined.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FusionRule {
    /// The paper's score refinement across modalities (multiplication of decayed scores).
    Confidence,
    /// Voting: every object either modality proposes.
    Affirmative,
    /// Voting: objects a majority of the modalities see. With two modalities a majority is both,
    /// so this equals `unanimous`.
    Consensus,
    /// Voting: objects every modality sees.
    Unanimous,
}

crate::choices!(FusionRule {
    Confidence = "confidence",
    Affirmative = "affirmative",
    Consensus = "consensus",
    Unanimous = "unanimous",
});

impl FusionRule {
    pub fn name(self) -> &'static str {
        match self {
            FusionRule::Confidence => "confidence",
            FusionRule::Affirmative => "affirmative",
            FusionRule::Consensus => "consensus",
            FusionRule::Unanimous => "unanimous",
        }
    }
}

/// Fusion hyperparameters (spec §1, late fusion table).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FusionConfig {
    pub rule: FusionRule,
    /// σ₁: decay of LIDAR tracklet scores.
    pub decay_lidar: f64,
    /// σ₂: decay of camera tracklet scores.
    pub decay_camera: f64,
    /// ★: decay only the tracklets the other modality did not confirm.
    pub star: bool,
    /// θ_f: a fused item scoring below it is dropped.
    pub dlt_th: f64,
    pub v_min: f64,
    pub v_max: f64,
    pub v_weight: f64,
    /// Reproduce the reference implementation, ID defects D2–D4 included.
    pub reference_compat: bool,
}

impl Default for FusionConfig {
    fn default() -> Self {
        FusionConfig {
            rule: FusionRule::Confidence,
            decay_lidar: 0.2,
            decay_camera: 0.4,
            star: false,
            dlt_th: 0.0,
            v_min: 0.4,
            v_max: 1.9,
            v_weight: 0.8,
            reference_compat: false,
        }
    }
}

impl FusionConfig {
    pub fn validate(&self) -> Result<(), String> {
        for (n, v) in [
            ("decay-lidar", self.decay_lidar),
            ("decay-camera", self.decay_camera),
            ("fusion-dlt-th", self.dlt_th),
            ("fusion-v-min", self.v_min),
            ("fusion-v-max", self.v_max),
            ("fusion-v-weight", self.v_weight),
        ] {
            if !v.is_finite() {
                return Err(format!("--{n} must be a finite number, got {v}"));
            }
        }
        if self.v_min > self.v_max {
            return Err(format!("--fusion-v-min {} is above --fusion-v-max {}", self.v_min, self.v_max));
        }
        Ok(())
    }
}

/// A camera tracklet box of one frame.
#[derive(Clone, Debug, PartialEq)]
pub struct CameraBox {
    /// The camera tracker's ID (an integer ≥ 1, unique within a scene).
    pub id: u64,
    /// `tracking_name`: the class used for gating.
    pub class: Class,
    /// `detection_name` (or the tracking name): the class written.
    pub out_class: Class,
    pub score: f64,
    pub geom: BoxGeom,
}

/// Where a fused item comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Origin {
    /// A LIDAR tracklet (by tracker ID) matched to a camera tracklet (by camera ID).
    Fused {
        track: u32,
        camera: u64,
    },
    Lidar {
        track: u32,
    },
    Camera {
        camera: u64,
    },
}

/// One written box of the fused output.
#[derive(Clone, Debug, PartialEq)]
pub struct FusedBox {
    /// Common ID.
    pub id: u32,
    pub class: Class,
    pub score: f64,
    pub geom: BoxGeom,
    pub origin: Origin,
    /// The LIDAR detection behind the box (LIDAR and fused items).
    pub src: Option<DetRef>,
}

impl FusedBox {
    /// As a tracker output box. Camera items have no LIDAR detection: their `src` is
    /// `{frame: u32::MAX, index: camera id}`, distinct per camera tracklet.
    pub fn output(&self) -> OutputBox {
        let src = match (self.src, self.origin) {
            (Some(s), _) => s,
            (None, Origin::Camera { camera }) => DetRef { frame: u32::MAX, index: camera as u32 },
            (None, _) => DetRef { frame: u32::MAX, index: u32::MAX },
        };
        OutputBox { id: self.id, class: self.class, score: self.score, geom: self.geom, src }
    }
}

/// Why an item was not written.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Dropped {
    /// fs < θ_f.
    Score,
    /// A voting rule needs both modalities.
    Vote,
    /// The LIDAR tracklet is not active (active < min-hits), spec Q8.
    Inactive,
    /// Internal-only class.
    Class,
}

/// A cross-modal pair the assignment accepted.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FusionPair {
    pub track: u32,
    pub camera: u64,
    pub track_xy: [f64; 2],
    pub camera_xy: [f64; 2],
    pub distance: f64,
    /// gate[class] · g (the velocity-adaptive gate).
    pub gate: f64,
}

/// One item of the fusion step, written or not.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FusionItem {
    pub origin: Origin,
    pub class: Class,
    pub xy: [f64; 2],
    /// The item's box (the LIDAR tracklet's box for LIDAR and fused items).
    #[serde(skip)]
    pub geom: BoxGeom,
    /// Fused score.
    pub score: f64,
    /// Common ID (None when dropped before the ID bookkeeping).
    pub id: Option<u32>,
    pub dropped: Option<Dropped>,
}

/// What the fusion step decided in one frame, for the recorder.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct FusionTrace {
    pub pairs: Vec<FusionPair>,
    pub items: Vec<FusionItem>,
    /// Common IDs first given out in this frame.
    pub births: Vec<u32>,
    /// Common IDs written in the previous frame of the scene and not in this one.
    pub ended: Vec<u32>,
    /// Merges of two known IDs (paper profile): (younger, older kept).
    pub merges: Vec<(u32, u32)>,
    /// Duplicates within the frame given a fresh ID (paper profile): (duplicated, fresh).
    pub renumbered: Vec<(u32, u32)>,
}

/// glibc's pow(x, 2.0), as the reference squares (spec §14.7); black_box keeps LLVM from folding
/// it into x·x.
fn sq(x: f64) -> f64 {
    x.powf(std::hint::black_box(2.0))
}

/// Per-scene median speeds m[(class, attribute)] over all raw LIDAR detections of the scene.
pub fn median_speeds(frames: &[Frame]) -> HashMap<(Class, String), f64> {
    let mut by: HashMap<(Class, String), Vec<f64>> = HashMap::new();
    for f in frames {
        for d in &f.detections {
            let v = d.geom.velocity;
            by.entry((d.class, d.attribute.clone())).or_default().push((sq(v[0]) + sq(v[1])).sqrt());
        }
    }
    by.into_iter()
        .map(|(k, mut v)| {
            v.sort_by(f64::total_cmp);
            let n = v.len();
            let m = if n % 2 == 1 { v[n / 2] } else { (v[n / 2 - 1] + v[n / 2]) / 2.0 };
            (k, m)
        })
        .collect()
}

/// The fusion state of one scene.
#[derive(Clone, Debug)]
pub struct Fuser {
    cfg: FusionConfig,
    /// LIDAR track ID → (common ID, birth frame of the common ID).
    map1: HashMap<u32, (u32, u32)>,
    /// Camera tracklet ID → (common ID, birth frame).
    map2: HashMap<u64, (u32, u32)>,
    counter: u32,
    frame: u32,
    medians: HashMap<(Class, String), f64>,
    prev_written: Vec<u32>,
}

impl Fuser {
    pub fn new(cfg: FusionConfig) -> Self {
        Fuser {
            cfg,
            map1: HashMap::new(),
            map2: HashMap::new(),
            counter: 1,
            frame: 0,
            medians: HashMap::new(),
            prev_written: Vec::new(),
        }
    }

    pub fn config(&self) -> &FusionConfig {
        &self.cfg
    }

    /// Resets the state at a scene start; `scene` holds all frames of the scene (§11.1: the
    /// median speeds look at the whole scene).
    pub fn start_scene(&mut self, scene: &[Frame]) {
        self.map1.clear();
        self.map2.clear();
        self.counter = 1;
        self.frame = 0;
        self.medians = median_speeds(scene);
        self.prev_written.clear();
    }

    fn fresh(&mut self) -> u32 {
        let id = self.counter;
        self.counter += 1;
        id
    }

    /// One frame: `t1` the tracker's complete tracklet list with each tracklet's attribute, `t2`
    /// the camera tracklets in file order, `min_hits` the tracker's H.
    pub fn step(
        &mut self,
        t1: &[Tracklet],
        attrs: &[&str],
        t2: &[CameraBox],
        min_hits: u32,
        mut trace: Option<&mut FusionTrace>,
    ) -> Vec<FusedBox> {
        self.frame += 1;
        let frame = self.frame;
        let cfg = self.cfg.clone();
        if let Some(t) = trace.as_deref_mut() {
            *t = FusionTrace::default();
        }
        // 1–2. Velocity-adaptive gates and greedy assignment (rows T1 in order, nearest free
        // valid column, ties to the lowest column).
        let mut cam_of: Vec<Option<usize>> = vec![None; t1.len()];
        let mut taken = vec![false; t2.len()];
        for (i, tr) in t1.iter().enumerate() {
            let sp = (sq(tr.geom.velocity[0]) + sq(tr.geom.velocity[1])).sqrt();
            let m = self.medians.get(&(tr.class, attrs[i].to_string())).copied().unwrap_or(0.0);
            let g = if m == 0.0 {
                if sp == 0.0 {
                    1.0
                } else {
                    cfg.v_max
                }
            } else {
                (sp / m).powf(cfg.v_weight).max(cfg.v_min).min(cfg.v_max)
            };
            let gate = CENTER_GATES.get(tr.class) * g;
            let mut best: Option<(usize, f64)> = None;
            for (j, c) in t2.iter().enumerate() {
                if taken[j] || c.class != tr.class {
                    continue;
                }
                let d = (sq(tr.ct[0] - c.geom.translation[0]) + sq(tr.ct[1] - c.geom.translation[1])).sqrt();
                if d <= gate && best.is_none_or(|(_, bd)| d < bd) {
                    best = Some((j, d));
                }
            }
            if let Some((j, d)) = best {
                taken[j] = true;
                cam_of[i] = Some(j);
                if let Some(t) = trace.as_deref_mut() {
                    let c = &t2[j];
                    t.pairs.push(FusionPair {
                        track: tr.id,
                        camera: c.id,
                        track_xy: tr.ct,
                        camera_xy: [c.geom.translation[0], c.geom.translation[1]],
                        distance: d,
                        gate,
                    });
                }
            }
        }
        // 3. Scores and common IDs; 4. filters. Items: LIDAR (T1 order), then unmatched camera.
        let (s1d, s2d) = (cfg.decay_lidar, cfg.decay_camera);
        let mut out: Vec<FusedBox> = Vec::new();
        let mut items: Vec<FusionItem> = Vec::new();
        let mut births: Vec<u32> = Vec::new();
        let mut merges: Vec<(u32, u32)> = Vec::new();
        for (i, tr) in t1.iter().enumerate() {
            let xy = tr.ct;
            let (origin, fs) = match cam_of[i] {
                Some(j) => {
                    let c = &t2[j];
                    let fs = match cfg.rule {
                        FusionRule::Confidence => {
                            let (s1, s2) = if cfg.star { (tr.c, c.score) } else { (tr.c - s1d, c.score - s2d) };
                            1.0 - (1.0 - s1) * (1.0 - s2)
                        }
                        _ => (tr.c + c.score) / 2.0,
                    };
                    (Origin::Fused { track: tr.id, camera: c.id }, fs)
                }
                None => {
                    let fs = match cfg.rule {
                        FusionRule::Confidence => tr.c - s1d,
                        _ => tr.c,
                    };
                    (Origin::Lidar { track: tr.id }, fs)
                }
            };
            let mut item =
                FusionItem { origin, class: tr.class, xy, geom: tr.geom, score: fs, id: None, dropped: None };
            if let Some(d) = self.drop_reason(origin, fs) {
                item.dropped = Some(d);
                items.push(item);
                continue;
            }
            let id = match origin {
                Origin::Fused { track, camera } => {
                    match (self.map1.get(&track).copied(), self.map2.get(&camera).copied()) {
                        (None, None) => {
                            let id = self.fresh();
                            births.push(id);
                            self.map1.insert(track, (id, frame));
                            self.map2.insert(camera, (id, frame));
                        }
                        (Some(e), None) => {
                            self.map2.insert(camera, e);
                        }
                        (None, Some(e)) => {
                            self.map1.insert(track, e);
                        }
                        (Some(a), Some(b)) => {
                            // D2: the reference means to keep the older common ID but writes to
                            // a copy; the paper profile does the rewrite (LIDAR wins ties).
                            if a.0 != b.0 && !cfg.reference_compat {
                                if a.1 <= b.1 {
                                    self.map2.insert(camera, a);
                                    merges.push((b.0, a.0));
                                } else {
                                    self.map1.insert(track, b);
                                    merges.push((a.0, b.0));
                                }
                            }
                        }
                    }
                    self.map1[&track].0
                }
                Origin::Lidar { track } => {
                    if !self.map1.contains_key(&track) {
                        let id = self.fresh();
                        births.push(id);
                        self.map1.insert(track, (id, frame));
                    }
                    self.map1[&track].0
                }
                Origin::Camera { .. } => unreachable!("camera items come below"),
            };
            item.id = Some(id);
            if tr.active < min_hits {
                item.dropped = Some(Dropped::Inactive);
            } else if !tr.class.is_tracking() {
                item.dropped = Some(Dropped::Class);
            } else {
                out.push(FusedBox { id, class: tr.class, score: fs, geom: tr.geom, origin, src: Some(tr.src) });
            }
            items.push(item);
        }
        for (j, c) in t2.iter().enumerate() {
            if taken[j] {
                continue;
            }
            let fs = match cfg.rule {
                FusionRule::Confidence => c.score - s2d,
                _ => c.score,
            };
            let origin = Origin::Camera { camera: c.id };
            let xy = [c.geom.translation[0], c.geom.translation[1]];
            let mut item =
                FusionItem { origin, class: c.out_class, xy, geom: c.geom, score: fs, id: None, dropped: None };
            if let Some(d) = self.drop_reason(origin, fs) {
                item.dropped = Some(d);
                items.push(item);
                continue;
            }
            if !self.map2.contains_key(&c.id) {
                let id = self.fresh();
                births.push(id);
                self.map2.insert(c.id, (id, frame));
            }
            let id = self.map2[&c.id].0;
            item.id = Some(id);
            if c.out_class.is_tracking() {
                out.push(FusedBox { id, class: c.out_class, score: fs, geom: c.geom, origin, src: None });
            } else {
                item.dropped = Some(Dropped::Class);
            }
            items.push(item);
        }
        // D3: the reference can write one common ID twice in a frame; the paper profile gives
        // the later item a fresh ID and re-binds its sources to it.
        let mut renumbered = Vec::new();
        if !cfg.reference_compat {
            let mut seen = std::collections::HashSet::new();
            for b in out.iter_mut() {
                if seen.insert(b.id) {
                    continue;
                }
                let fresh = self.fresh();
                births.push(fresh);
                renumbered.push((b.id, fresh));
                match b.origin {
                    Origin::Fused { track, camera } => {
                        self.map1.insert(track, (fresh, frame));
                        self.map2.insert(camera, (fresh, frame));
                    }
                    Origin::Lidar { track } => {
                        self.map1.insert(track, (fresh, frame));
                    }
                    Origin::Camera { camera } => {
                        self.map2.insert(camera, (fresh, frame));
                    }
                }
                b.id = fresh;
                seen.insert(fresh);
            }
        }
        let written: Vec<u32> = out.iter().map(|b| b.id).collect();
        if let Some(t) = trace {
            t.items = items;
            t.births = births;
            t.merges = merges;
            t.renumbered = renumbered;
            t.ended = self.prev_written.iter().copied().filter(|id| !written.contains(id)).collect();
            t.ended.sort_unstable();
            t.ended.dedup();
        }
        self.prev_written = written;
        out
    }

    fn drop_reason(&self, origin: Origin, fs: f64) -> Option<Dropped> {
        match self.cfg.rule {
            FusionRule::Confidence => (fs < self.cfg.dlt_th).then_some(Dropped::Score),
            FusionRule::Affirmative => None,
            FusionRule::Consensus | FusionRule::Unanimous => {
                (!matches!(origin, Origin::Fused { .. })).then_some(Dropped::Vote)
            }
        }
    }
}

/// The tracker and the fusion step, frame by frame.
pub struct FusedTracker<'a> {
    pub tracker: Tracker,
    pub fuser: Fuser,
    frames: &'a [Frame],
}

impl<'a> FusedTracker<'a> {
    pub fn new(cfg: TrackerConfig, fcfg: FusionConfig, frames: &'a [Frame]) -> Self {
        FusedTracker { tracker: Tracker::new(cfg), fuser: Fuser::new(fcfg), frames }
    }

    /// Frame `i`: tracks it (the LIDAR output is returned too) and fuses with its camera boxes.
    pub fn step(
        &mut self,
        i: usize,
        cams: &[CameraBox],
        trace: Option<&mut FrameTrace>,
        ftrace: Option<&mut FusionTrace>,
    ) -> (Vec<OutputBox>, Vec<FusedBox>) {
        let f = &self.frames[i];
        if f.first || i == 0 {
            let end = self.frames[i + 1..].iter().position(|g| g.first).map_or(self.frames.len(), |k| i + 1 + k);
            self.fuser.start_scene(&self.frames[i..end]);
        }
        let lidar = self.tracker.step(FrameInput::from_frame(i, f), trace);
        let t1 = self.tracker.tracklets();
        let attrs: Vec<&str> = t1
            .iter()
            .map(|t| {
                self.frames
                    .get(t.src.frame as usize)
                    .and_then(|g| g.detections.get(t.src.index as usize))
                    .map_or("", |d| d.attribute.as_str())
            })
            .collect();
        let fused = self.fuser.step(t1, &attrs, cams, self.tracker.config().min_hits, ftrace);
        (lidar, fused)
    }
}

/// Tracks and fuses every frame; `cams[i]` are frame i's camera tracklets.
pub fn run(cfg: &TrackerConfig, fcfg: &FusionConfig, frames: &[Frame], cams: &[Vec<CameraBox>]) -> Vec<Vec<OutputBox>> {
    let mut p = Pipeline::new(cfg, Some((fcfg, cams)), frames);
    (0..frames.len()).map(|i| p.step(i, None, None).into_written()).collect()
}

/// The written boxes of every frame: tracked, and fused when `fusion` is given.
pub fn run_with(
    cfg: &TrackerConfig,
    fusion: Option<(&FusionConfig, &[Vec<CameraBox>])>,
    frames: &[Frame],
) -> Vec<Vec<OutputBox>> {
    match fusion {
        None => crate::tracker::run(cfg, frames, None),
        Some((f, cams)) => run(cfg, f, frames, cams),
    }
}

/// The tracker alone, or the tracker and the fusion step: what a command steps frame by frame.
pub enum Pipeline<'a> {
    Lidar(Tracker, &'a [Frame]),
    /// Boxed: the fusion state is large and one pipeline exists per run.
    Fused(Box<FusedTracker<'a>>, &'a [Vec<CameraBox>]),
}

/// One frame of a [`Pipeline`].
pub struct Step {
    /// The LIDAR tracker's written boxes.
    pub lidar: Vec<OutputBox>,
    /// With fusion: the fused boxes, which are then what the pipeline writes.
    pub fused: Option<Vec<FusedBox>>,
}

impl Step {
    /// The boxes the pipeline writes.
    pub fn written(&self) -> Vec<OutputBox> {
        match &self.fused {
            Some(f) => f.iter().map(FusedBox::output).collect(),
            None => self.lidar.clone(),
        }
    }

    pub fn into_written(self) -> Vec<OutputBox> {
        match self.fused {
            Some(f) => f.iter().map(FusedBox::output).collect(),
            None => self.lidar,
        }
    }
}

impl<'a> Pipeline<'a> {
    pub fn new(
        cfg: &TrackerConfig,
        fusion: Option<(&FusionConfig, &'a [Vec<CameraBox>])>,
        frames: &'a [Frame],
    ) -> Self {
        match fusion {
            None => Pipeline::Lidar(Tracker::new(cfg.clone()), frames),
            Some((f, cams)) => Pipeline::Fused(Box::new(FusedTracker::new(cfg.clone(), f.clone(), frames)), cams),
        }
    }

    pub fn tracker(&self) -> &Tracker {
        match self {
            Pipeline::Lidar(t, _) => t,
            Pipeline::Fused(ft, _) => &ft.tracker,
        }
    }

    /// Frame `i`, with the tracker's trace and (when fusing) the fusion trace if asked.
    pub fn step(&mut self, i: usize, trace: Option<&mut FrameTrace>, ftrace: Option<&mut FusionTrace>) -> Step {
        match self {
            Pipeline::Lidar(t, frames) => {
                Step { lidar: t.step(FrameInput::from_frame(i, &frames[i]), trace), fused: None }
            }
            Pipeline::Fused(ft, cams) => {
                let (lidar, fused) = ft.step(i, &cams[i], trace, ftrace);
                Step { lidar, fused: Some(fused) }
            }
        }
    }

    /// The camera tracklets of frame `i` (none without fusion).
    pub fn cams(&self, i: usize) -> &[CameraBox] {
        match self {
            Pipeline::Lidar(..) => &[],
            Pipeline::Fused(_, cams) => &cams[i],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn geom(x: f64, y: f64) -> BoxGeom {
        BoxGeom {
            translation: [x, y, 1.0],
            size: [1.9, 4.6, 1.7],
            rotation: [1.0, 0.0, 0.0, 0.0],
            velocity: [0.0, 0.0],
        }
    }

    fn track(id: u32, x: f64, c: f64, active: u32) -> Tracklet {
        Tracklet {
            id,
            class: Class::Car,
            geom: geom(x, 0.0),
            src: DetRef { frame: 0, index: 0 },
            ct: [x, 0.0],
            off: [0.0, 0.0],
            kf: None,
            c,
            age: 1,
            active,
            hits: 1,
        }
    }

    fn cam(id: u64, x: f64, s: f64) -> CameraBox {
        CameraBox { id, class: Class::Car, out_class: Class::Car, score: s, geom: geom(x, 0.0) }
    }

    fn step(f: &mut Fuser, t1: &[Tracklet], t2: &[CameraBox]) -> Vec<(u32, Origin, f64)> {
        let attrs = vec![""; t1.len()];
        f.step(t1, &attrs, t2, 1, None).iter().map(|b| (b.id, b.origin, b.score)).collect()
    }

    fn ids(v: &[(u32, Origin, f64)]) -> Vec<u32> {
        v.iter().map(|x| x.0).collect()
    }

    fn fuser(rule: FusionRule, reference_compat: bool) -> Fuser {
        let mut f = Fuser::new(FusionConfig { rule, reference_compat, ..FusionConfig::default() });
        f.start_scene(&[]);
        f
    }

    #[test]
    fn a_fused_object_keeps_one_id_across_frames_and_modalities() {
        let mut f = fuser(FusionRule::Confidence, false);
        let a = step(&mut f, &[track(1, 0.0, 0.9, 1)], &[cam(7, 0.5, 0.8)]);
        assert_eq!(a.len(), 1);
        assert!(matches!(a[0].1, Origin::Fused { track: 1, camera: 7 }));
        // fs = 1 − (1 − (0.9 − 0.2))(1 − (0.8 − 0.4)), spec §11.2 without ★.
        assert_eq!(a[0].2, 1.0 - (1.0 - (0.9 - 0.2)) * (1.0 - (0.8 - 0.4)));
        // The LIDAR tracklet alone next frame, then the camera tracklet alone: the same ID.
        let b = step(&mut f, &[track(1, 0.0, 0.9, 1)], &[]);
        let c = step(&mut f, &[], &[cam(7, 0.5, 0.8)]);
        assert_eq!((ids(&a), ids(&b), ids(&c)), (vec![1], vec![1], vec![1]));
    }

    #[test]
    fn the_younger_id_gives_way_when_two_known_ids_meet() {
        for reference in [false, true] {
            let mut f = fuser(FusionRule::Confidence, reference);
            step(&mut f, &[track(1, 0.0, 0.9, 1)], &[cam(7, 0.5, 0.8)]); // common 1, frame 1
            step(&mut f, &[track(1, 0.0, 0.9, 1)], &[cam(8, 100.0, 0.8)]); // camera 8: common 2
            let m = step(&mut f, &[track(1, 0.0, 0.9, 1)], &[cam(8, 0.5, 0.8)]); // 1 meets 8
            assert_eq!(ids(&m), vec![1]);
            let later = step(&mut f, &[], &[cam(8, 0.5, 0.8)]);
            // Paper: camera 8 now carries the older ID 1; reference (D2): the merge is lost.
            assert_eq!(ids(&later), if reference { vec![2] } else { vec![1] }, "reference {reference}");
        }
    }

    #[test]
    fn ids_are_unique_within_a_frame() {
        for reference in [false, true] {
            let mut f = fuser(FusionRule::Confidence, reference);
            step(&mut f, &[track(1, 0.0, 0.9, 1)], &[cam(7, 0.5, 0.8)]);
            // Both sources of common 1 are now seen apart (too far to be paired).
            let v = step(&mut f, &[track(1, 0.0, 0.9, 1)], &[cam(7, 50.0, 0.8)]);
            if reference {
                assert_eq!(ids(&v), vec![1, 1], "D3 reproduced");
            } else {
                assert_eq!(ids(&v), vec![1, 2]);
                // The camera tracklet keeps its fresh ID afterwards.
                assert_eq!(ids(&step(&mut f, &[], &[cam(7, 50.0, 0.8)])), vec![2]);
            }
        }
    }

    #[test]
    fn voting_rules() {
        let t1 = [track(1, 0.0, 0.9, 1), track(2, 30.0, 0.6, 1)];
        let t2 = [cam(7, 0.5, 0.5), cam(8, 60.0, 0.7)];
        let mut f = fuser(FusionRule::Affirmative, false);
        let a = step(&mut f, &t1, &t2);
        let scores: Vec<f64> = a.iter().map(|x| x.2).collect();
        assert_eq!(scores, vec![(0.9 + 0.5) / 2.0, 0.6, 0.7]);
        assert!(matches!(a[2].1, Origin::Camera { camera: 8 }));
        for rule in [FusionRule::Consensus, FusionRule::Unanimous] {
            let mut f = fuser(rule, false);
            let v = step(&mut f, &t1, &t2);
            assert_eq!(v.len(), 1, "{rule:?}");
            assert!(matches!(v[0].1, Origin::Fused { track: 1, camera: 7 }));
            assert_eq!(v[0].2, 0.7);
        }
    }

    #[test]
    fn inactive_lidar_tracklets_take_their_camera_partner_with_them() {
        // Spec Q8: with θ_act = 1 a coasting track (active 0) is not written, even when matched.
        let mut f = fuser(FusionRule::Confidence, false);
        let v = step(&mut f, &[track(1, 0.0, 0.9, 0)], &[cam(7, 0.5, 0.8)]);
        assert!(v.is_empty());
    }

    #[test]
    fn velocity_gate_widens_for_fast_tracklets() {
        let mut f = Fuser::new(FusionConfig::default());
        // Median speed 1 m/s for moving cars; a 4 m/s tracklet gets g = min(4^0.8, 1.9) = 1.9.
        let mut g = geom(0.0, 0.0);
        g.velocity = [1.0, 0.0];
        let d = crate::detections::Detection {
            geom: g,
            class: Class::Car,
            score: 0.5,
            attribute: "vehicle.moving".into(),
            extra: Vec::new(),
        };
        let fr = Frame {
            token: "t".into(),
            timestamp: 0.0,
            first: true,
            scene: "s".into(),
            detections: vec![d],
            skipped_unknown: 0,
        };
        f.start_scene(&[fr]);
        let mut t = track(1, 0.0, 0.9, 1);
        t.geom.velocity = [4.0, 0.0];
        let mut tr = FusionTrace::default();
        f.step(&[t], &["vehicle.moving"], &[cam(7, 5.0, 0.8)], 1, Some(&mut tr));
        assert_eq!(tr.pairs.len(), 1);
        assert!((tr.pairs[0].gate - 3.0 * 1.9).abs() < 1e-12, "{:?}", tr.pairs[0]);
        assert_eq!(tr.births, vec![1]);
    }
}
