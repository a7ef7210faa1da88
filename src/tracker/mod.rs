//! The tracker core: pure and deterministic. One call to [`Tracker::step`] per frame runs the
//! paper's pipeline (Fig. 1): predict → match → score update → filter update → object death,
//! and returns what it writes; with a trace requested it also says what it decided and why.

pub mod config;
pub mod lifecycle;
pub mod matching;
pub mod motion;
pub mod params;
pub mod replayed;
pub mod score;
pub mod trace;

use crate::detections::{BoxGeom, Class, DetRef, Detection, Frame};
use crate::geometry::quat_yaw;
use config::{Motion, OutputRule, TrackerConfig};
use matching::{Association, DetView, TrackView};
use motion::{back_projection, Kalman};
use trace::{BirthReason, DeathReason, FrameTrace, StepKind, TrackletStep};

pub use config::{Choice, Preset, UpdateFn};

/// A tracklet: the box it was last matched to, its motion state and its refined score.
#[derive(Clone, Debug, PartialEq)]
pub struct Tracklet {
    pub id: u32,
    pub class: Class,
    /// Box of the last matched detection (Kalman: filtered centre and velocity). Stale while
    /// coasting (quirk Q4).
    pub geom: BoxGeom,
    /// The detection the box came from.
    pub src: DetRef,
    /// Internal BEV position (the point tracker moves it while coasting).
    pub ct: [f64; 2],
    /// Back-projection offset stored at the last match.
    pub off: [f64; 2],
    pub kf: Option<Kalman>,
    /// Refined score c.
    pub c: f64,
    /// Frames since the last match (1 on the frame of a match).
    pub age: u32,
    /// Active counter (not a boolean, spec §4).
    pub active: u32,
    /// Matches since birth, the birth included.
    pub hits: u32,
}

/// One written box.
#[derive(Clone, Debug, PartialEq)]
pub struct OutputBox {
    pub id: u32,
    pub class: Class,
    pub score: f64,
    pub geom: BoxGeom,
    pub src: DetRef,
}

/// Input of one step: a frame's timestamp, scene flag and detections in file order.
#[derive(Clone, Copy)]
pub struct FrameInput<'a> {
    pub index: u32,
    pub timestamp: f64,
    pub first: bool,
    pub detections: &'a [Detection],
    /// Records dropped for an unknown class: the frame is not empty if there were any.
    pub dropped_unknown: usize,
}

impl<'a> FrameInput<'a> {
    pub fn from_frame(index: usize, f: &'a Frame) -> Self {
        FrameInput {
            index: index as u32,
            timestamp: f.timestamp,
            first: f.first,
            detections: &f.detections,
            dropped_unknown: f.skipped_unknown,
        }
    }
}

#[derive(Clone, Debug)]
pub struct Tracker {
    cfg: TrackerConfig,
    tracks: Vec<Tracklet>,
    counter: u32,
    ts_prev: f64,
    scene: i64,
    births: u64,
    /// Frames of the current scene stepped so far, this one included (AB3DMOT's output rule).
    scene_frames: u32,
}

impl Tracker {
    pub fn new(cfg: TrackerConfig) -> Self {
        Tracker { cfg, tracks: Vec::new(), counter: 0, ts_prev: 0.0, scene: -1, births: 0, scene_frames: 0 }
    }

    pub fn config(&self) -> &TrackerConfig {
        &self.cfg
    }

    /// Tracklets born since the tracker was created, over all scenes.
    pub fn births(&self) -> u64 {
        self.births
    }

    /// The complete tracklet list after the last step, in list order (coasting and inactive
    /// tracklets and internal-only classes included).
    pub fn tracklets(&self) -> &[Tracklet] {
        &self.tracks
    }

    /// One frame of the pipeline (paper Fig. 1). Returns the boxes written for this frame, in
    /// list order; with `trace` given, also what was decided for every tracklet and why.
    pub fn step(&mut self, input: FrameInput, trace: Option<&mut FrameTrace>) -> Vec<OutputBox> {
        // A copy keeps the borrow checker out of the way of the tracklet list; it is a few words.
        let cfg = self.cfg.clone();
        let mut rec = StepRecorder::start(trace);
        self.start_scene(&input, &mut rec);
        let tau = self.advance_clock(input.timestamp);
        rec.frame(&input, self.scene as u32, tau);
        self.scene_frames += 1;
        let frames = self.scene_frames;
        // The reference's loop ends every tracklet on a frame without detections; AB3DMOT's
        // tracklets coast through it.
        if input.detections.is_empty() && input.dropped_unknown == 0 && cfg.output_rule == OutputRule::Active {
            self.wipe(&mut rec);
            return Vec::new();
        }
        let dets = input.detections;
        // §5.2: back-projection of each detection into the previous frame.
        let offs: Vec<[f64; 2]> = dets.iter().map(|d| back_projection(d.geom.velocity, tau)).collect();
        let no_tracklets = self.tracks.is_empty();
        self.predict(tau);
        let assoc = (!no_tracklets).then(|| self.associate(&cfg, dets, &offs));
        let old = std::mem::take(&mut self.tracks);
        let mut next = Vec::with_capacity(old.len() + dets.len());
        let det_match = assoc.as_ref().map(|a| a.det_match.as_slice());
        let matched = update_matched(&cfg, frames, &input, &offs, &old, det_match, &mut next, &mut rec);
        self.birth(&cfg, frames, &input, &offs, assoc.as_ref(), &mut next, &mut rec);
        coast_or_die(&cfg, frames, old, &matched, assoc.as_ref(), &mut next, &mut rec);
        self.tracks = next;
        rec.finish(assoc.as_ref());
        self.emit()
    }

    /// Driver (spec §2): a scene start resets tracklets, IDs and the clock.
    fn start_scene(&mut self, input: &FrameInput, rec: &mut StepRecorder) {
        if input.first || self.scene < 0 {
            self.scene += 1;
            rec.scene_reset(&self.tracks);
            self.tracks.clear();
            self.counter = 0;
            self.ts_prev = input.timestamp;
            self.scene_frames = 0;
        }
    }

    /// Seconds since the previous frame (0 on a scene's first frame).
    fn advance_clock(&mut self, timestamp: f64) -> f64 {
        let tau = timestamp - self.ts_prev;
        self.ts_prev = timestamp;
        tau
    }

    /// §5.1: nothing detected at all wipes every tracklet; IDs keep counting.
    fn wipe(&mut self, rec: &mut StepRecorder) {
        let old = std::mem::take(&mut self.tracks);
        rec.wiped(&old);
    }

    /// Predict: the Kalman variants move every tracklet, coasting ones too (the point tracker
    /// back-projects the detections instead).
    fn predict(&mut self, tau: f64) {
        for k in &mut self.tracks {
            if let Some(kf) = &mut k.kf {
                kf.predict(tau);
            }
        }
    }

    /// Associate: gates, costs and the assignment of this frame's detections to the tracklets.
    fn associate(&self, cfg: &TrackerConfig, dets: &[Detection], offs: &[[f64; 2]]) -> Association {
        let det_views: Vec<DetView> = dets.iter().zip(offs).map(|(d, off)| det_view(cfg.motion, d, *off)).collect();
        let track_views: Vec<TrackView> = self.tracks.iter().map(track_view).collect();
        matching::associate(cfg, &det_views, &track_views)
    }

    /// §5.7b / §5.3: unmatched detections are born, ascending index.
    #[allow(clippy::too_many_arguments)]
    fn birth(
        &mut self,
        cfg: &TrackerConfig,
        frames: u32,
        input: &FrameInput,
        offs: &[[f64; 2]],
        assoc: Option<&Association>,
        next: &mut Vec<Tracklet>,
        rec: &mut StepRecorder,
    ) {
        for (i, d) in input.detections.iter().enumerate() {
            if assoc.is_some_and(|a| a.det_match[i].is_some()) {
                continue;
            }
            self.counter += 1;
            self.births += 1;
            let k = newborn(cfg, self.counter, input.index, i, d, offs[i], assoc.is_none());
            let reason = match assoc {
                None => BirthReason::NoTracklets,
                Some(a) if a.det_candidates[i] == 0 => BirthReason::NoCandidate,
                Some(_) => BirthReason::CandidatesTaken,
            };
            rec.born(&k, i as u32, reason, d.score, is_written(cfg, &k, frames));
            next.push(k);
        }
    }

    /// §9: emit the written boxes, in list order.
    fn emit(&self) -> Vec<OutputBox> {
        self.tracks
            .iter()
            .filter(|k| is_written(&self.cfg, k, self.scene_frames))
            .map(|k| OutputBox { id: k.id, class: k.class, score: k.c, geom: k.geom, src: k.src })
            .collect()
    }
}

/// How association sees a detection: its gating position (back-projected for the point tracker)
/// and its box.
fn det_view(motion: Motion, d: &Detection, off: [f64; 2]) -> DetView {
    let ct = [d.geom.translation[0], d.geom.translation[1]];
    let gate_pos = match motion {
        // f32(ct) + f32(off), added in f32 (spec §5.4, §14.2).
        Motion::Point => [ct[0] as f32 + off[0] as f32, ct[1] as f32 + off[1] as f32],
        Motion::KfCa | Motion::KfCv | Motion::Kf3d => [ct[0] as f32, ct[1] as f32],
    };
    let mut geom = d.geom;
    if motion == Motion::Point {
        geom.translation[0] += off[0];
        geom.translation[1] += off[1];
    }
    DetView { class: d.class, gate_pos, meas: ct, geom }
}

/// How association sees a tracklet: its predicted position and box.
fn track_view(k: &Tracklet) -> TrackView<'_> {
    let pos = predicted_position(k);
    let mut geom = k.geom;
    geom.translation[0] = pos[0];
    geom.translation[1] = pos[1];
    if let Some(f @ Kalman::Box3d(_)) = &k.kf {
        // The whole predicted box takes part in (G)IoU matching.
        geom = f.box_geom(&k.geom);
    }
    TrackView { class: k.class, gate_pos: [pos[0] as f32, pos[1] as f32], geom, kf: k.kf.as_ref() }
}

/// §5.7a: update the matched tracklets (score update, filter update), ascending detection index.
/// Returns which of the old tracklets were matched.
#[allow(clippy::too_many_arguments)]
fn update_matched(
    cfg: &TrackerConfig,
    frames: u32,
    input: &FrameInput,
    offs: &[[f64; 2]],
    old: &[Tracklet],
    det_match: Option<&[Option<(usize, f64)>]>,
    next: &mut Vec<Tracklet>,
    rec: &mut StepRecorder,
) -> Vec<bool> {
    let mut matched = vec![false; old.len()];
    for (i, m) in det_match.unwrap_or_default().iter().enumerate() {
        let Some((j, cost)) = *m else { continue };
        matched[j] = true;
        let (prev, d) = (&old[j], &input.detections[i]);
        let c_hat = score::decay_matched(prev.c, cfg.score_decay);
        let c = score::update(cfg.update, c_hat, d.score);
        let mut geom = d.geom;
        let mut kf = prev.kf.clone();
        if let Some(f) = &mut kf {
            f.update_box(&d.geom);
            geom = f.box_geom(&d.geom);
        }
        let k = Tracklet {
            id: prev.id,
            class: d.class,
            geom,
            src: DetRef { frame: input.index, index: i as u32 },
            ct: [d.geom.translation[0], d.geom.translation[1]],
            off: offs[i],
            kf,
            c,
            age: 1,
            active: prev.active + 1,
            hits: prev.hits + 1,
        };
        rec.matched(&k, prev, c_hat, d.score, StepKind::Matched { det: i as u32, cost }, is_written(cfg, &k, frames));
        next.push(k);
    }
    matched
}

/// A tracklet born from detection `i`.
fn newborn(
    cfg: &TrackerConfig,
    id: u32,
    frame: u32,
    i: usize,
    d: &Detection,
    off: [f64; 2],
    no_tracklets: bool,
) -> Tracklet {
    let ct = [d.geom.translation[0], d.geom.translation[1]];
    let kf = match cfg.motion {
        Motion::Point => None,
        Motion::KfCa => Some(Kalman::new_ca(ct, d.geom.velocity)),
        Motion::KfCv => Some(Kalman::new_cv(ct, d.geom.velocity)),
        Motion::Kf3d => Some(Kalman::new_box(&d.geom)),
    };
    Tracklet {
        id,
        class: d.class,
        geom: d.geom,
        src: DetRef { frame, index: i as u32 },
        ct,
        off,
        kf,
        c: d.score,
        age: 1,
        active: lifecycle::birth_active(cfg, d.class, d.score, no_tracklets),
        hits: 1,
    }
}

/// §5.7c: unmatched tracklets coast (score decay, motion) or die (object death), ascending old
/// index.
fn coast_or_die(
    cfg: &TrackerConfig,
    frames: u32,
    old: Vec<Tracklet>,
    matched: &[bool],
    assoc: Option<&Association>,
    next: &mut Vec<Tracklet>,
    rec: &mut StepRecorder,
) {
    for (j, mut k) in old.into_iter().enumerate() {
        if matched[j] {
            continue;
        }
        let candidates = assoc.map_or(0, |a| a.track_candidates[j]);
        let before = Before::of(&k);
        k.c = score::decay_unmatched(k.c, cfg.score_decay);
        match lifecycle::coast(cfg, k.class, k.age, k.active, k.c) {
            Ok((age, active)) => {
                k.age = age;
                k.active = active;
                coast(&mut k);
                rec.coasting(&k, before, candidates, is_written(cfg, &k, frames));
                next.push(k);
            }
            Err(reason) => rec.died(&k, before, reason, candidates),
        }
    }
}

/// Moves a coasting tracklet's box on.
fn coast(k: &mut Tracklet) {
    if k.kf.is_none() {
        // Coast by the offset of the last matched frame (quirk Q4).
        k.ct = [k.ct[0] + (-k.off[0]), k.ct[1] + (-k.off[1])];
    }
    if let Some(f @ Kalman::Box3d(_)) = &k.kf {
        // AB3DMOT writes a coasting track at its predicted box.
        k.geom = f.box_geom(&k.geom);
    }
}

/// Whether a tracklet is written in the `frames`-th frame of its scene.
fn is_written(cfg: &TrackerConfig, k: &Tracklet, frames: u32) -> bool {
    k.class.is_tracking() && lifecycle::is_output(cfg, k.class, k.active, k.hits, frames)
}

/// Where association expects a tracklet this frame: the Kalman prediction, or the internal
/// position for the point tracker (detections are back-projected instead).
fn predicted_position(k: &Tracklet) -> [f64; 2] {
    match &k.kf {
        Some(f) => f.position(),
        None => k.ct,
    }
}

/// What a tracklet was before this frame's update, as the trace reports it.
#[derive(Clone, Copy)]
struct Before {
    predicted: [f64; 2],
    c_prev: f64,
    active: u32,
}

impl Before {
    fn of(k: &Tracklet) -> Self {
        Before { predicted: predicted_position(k), c_prev: k.c, active: k.active }
    }
}

/// Builds the frame's trace when one was asked for, and does nothing otherwise. Steps are kept
/// in the order the stages see them (matched, born, coasting), deaths last.
struct StepRecorder<'a> {
    trace: Option<&'a mut FrameTrace>,
    deaths: Vec<TrackletStep>,
}

impl<'a> StepRecorder<'a> {
    fn start(mut trace: Option<&'a mut FrameTrace>) -> Self {
        if let Some(t) = trace.as_deref_mut() {
            *t = FrameTrace::default();
        }
        StepRecorder { trace, deaths: Vec::new() }
    }

    fn scene_reset(&mut self, tracks: &[Tracklet]) {
        if let Some(t) = self.trace.as_deref_mut() {
            t.scene_reset_ids = tracks.iter().map(|k| k.id).collect();
        }
    }

    fn frame(&mut self, input: &FrameInput, scene: u32, tau: f64) {
        if let Some(t) = self.trace.as_deref_mut() {
            t.frame = input.index;
            t.scene = scene;
            t.tau = tau;
            t.detections = input.detections.len() as u32;
            t.dropped_unknown = input.dropped_unknown as u32;
        }
    }

    fn wiped(&mut self, old: &[Tracklet]) {
        if let Some(t) = self.trace.as_deref_mut() {
            t.wiped = !old.is_empty();
            for k in old {
                let kind = StepKind::Died { reason: DeathReason::EmptyFrame, candidates: Some(0) };
                t.tracklets.push(TrackletStep { c_prev: Some(k.c), ..step_of(k, kind, false) });
            }
        }
    }

    fn matched(&mut self, k: &Tracklet, prev: &Tracklet, c_hat: f64, s: f64, kind: StepKind, written: bool) {
        if let Some(t) = self.trace.as_deref_mut() {
            let before = Before::of(prev);
            t.tracklets.push(TrackletStep { c_hat: Some(c_hat), s: Some(s), ..with_before(k, kind, written, before) });
        }
    }

    fn born(&mut self, k: &Tracklet, det: u32, reason: BirthReason, s: f64, written: bool) {
        if let Some(t) = self.trace.as_deref_mut() {
            t.tracklets.push(TrackletStep { s: Some(s), ..step_of(k, StepKind::Born { det, reason }, written) });
        }
    }

    fn coasting(&mut self, k: &Tracklet, before: Before, candidates: u32, written: bool) {
        if let Some(t) = self.trace.as_deref_mut() {
            let kind = StepKind::Coasting { candidates: Some(candidates) };
            t.tracklets.push(TrackletStep { c_hat: Some(k.c), ..with_before(k, kind, written, before) });
        }
    }

    fn died(&mut self, k: &Tracklet, before: Before, reason: DeathReason, candidates: u32) {
        if self.trace.is_some() {
            let kind = StepKind::Died { reason, candidates: Some(candidates) };
            self.deaths.push(TrackletStep { c_hat: Some(k.c), ..with_before(k, kind, false, before) });
        }
    }

    fn finish(self, assoc: Option<&Association>) {
        if let Some(t) = self.trace {
            if let Some(a) = assoc {
                t.candidate_pairs = a.candidate_pairs;
                t.matches = a.det_match.iter().filter(|m| m.is_some()).count() as u32;
            }
            t.tracklets.extend(self.deaths);
        }
    }
}

/// A tracklet's step with its state before the update.
fn with_before(k: &Tracklet, kind: StepKind, written: bool, before: Before) -> TrackletStep {
    TrackletStep {
        predicted: Some(before.predicted),
        c_prev: Some(before.c_prev),
        active_before: Some(before.active),
        ..step_of(k, kind, written)
    }
}

/// A tracklet's step as it stands after the update; the before-fields are empty.
fn step_of(k: &Tracklet, kind: StepKind, output: bool) -> TrackletStep {
    TrackletStep {
        id: k.id,
        class: k.class,
        kind,
        predicted: None,
        velocity: k.kf.as_ref().map_or(k.geom.velocity, |f| f.velocity()),
        center: {
            let p = predicted_position(k);
            [p[0], p[1], k.geom.translation[2]]
        },
        size: k.geom.size,
        yaw: quat_yaw(k.geom.rotation),
        c_prev: None,
        c_hat: None,
        s: None,
        c_new: k.c,
        age: k.age,
        hits: k.hits,
        active_before: None,
        active_after: k.active,
        output,
    }
}

/// [`run`] with the scenes in parallel: a scene start resets everything (spec §2), so each
/// scene's boxes are those of the sequential run.
pub fn run_scenes(cfg: &TrackerConfig, frames: &[Frame]) -> Vec<Vec<OutputBox>> {
    use rayon::prelude::*;
    let scenes = crate::detections::scene_ranges(frames);
    let per: Vec<Vec<Vec<OutputBox>>> = scenes
        .into_par_iter()
        .map(|r| {
            let mut tracker = Tracker::new(cfg.clone());
            r.clone().map(|i| tracker.step(FrameInput::from_frame(i, &frames[i]), None)).collect()
        })
        .collect();
    per.into_iter().flatten().collect()
}

/// A consumer of each frame's trace and written boxes.
pub type TraceSink<'a> = dyn FnMut(&FrameTrace, &[OutputBox]) + 'a;

/// Runs a tracker over an ordered frame list, collecting the written boxes per frame.
/// `on_trace` sees every frame's trace when given.
pub fn run(cfg: &TrackerConfig, frames: &[Frame], mut on_trace: Option<&mut TraceSink>) -> Vec<Vec<OutputBox>> {
    let mut tracker = Tracker::new(cfg.clone());
    let mut trace = FrameTrace::default();
    frames
        .iter()
        .enumerate()
        .map(|(i, f)| {
            let input = FrameInput::from_frame(i, f);
            match on_trace.as_deref_mut() {
                Some(cb) => {
                    let out = tracker.step(input, Some(&mut trace));
                    cb(&trace, &out);
                    out
                }
                None => tracker.step(input, None),
            }
        })
        .collect()
}
