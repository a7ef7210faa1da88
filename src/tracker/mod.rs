//! The tracker core: pure and deterministic. One call to [`Tracker::step`] per frame runs the
//! paper's pipeline (Fig. 1): predict → match → score update → filter update → object death,
//! and returns what it writes; with a trace requested it also says what it decided and why.

pub mod config;
pub mod lifecycle;
pub mod matching;
pub mod motion;
pub mod score;
pub mod trace;

use crate::detections::{BoxGeom, Class, DetRef, Detection, Frame};
use crate::geometry::quat_yaw;
use config::{Motion, TrackerConfig};
use matching::{DetView, TrackView};
use motion::{back_projection, Kalman};
use trace::{BirthReason, DeathReason, FrameTrace, StepKind, TrackletStep};

pub use config::{Preset, UpdateFn};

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
}

impl Tracker {
    pub fn new(cfg: TrackerConfig) -> Self {
        Tracker { cfg, tracks: Vec::new(), counter: 0, ts_prev: 0.0, scene: -1, births: 0 }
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

    /// One frame of the pipeline. Returns the boxes written for this frame, in list order.
    pub fn step(&mut self, input: FrameInput, mut trace: Option<&mut FrameTrace>) -> Vec<OutputBox> {
        // A copy keeps the borrow checker out of the way of `self.counter`; it is a few words.
        let cfg_owned = self.cfg.clone();
        let cfg = &cfg_owned;
        if let Some(t) = trace.as_deref_mut() {
            *t = FrameTrace::default();
        }
        // Driver (spec §2): a scene start resets tracklets, IDs and the clock.
        if input.first || self.scene < 0 {
            self.scene += 1;
            if let Some(t) = trace.as_deref_mut() {
                t.scene_reset_ids = self.tracks.iter().map(|k| k.id).collect();
            }
            self.tracks.clear();
            self.counter = 0;
            self.ts_prev = input.timestamp;
        }
        let tau = input.timestamp - self.ts_prev;
        self.ts_prev = input.timestamp;
        if let Some(t) = trace.as_deref_mut() {
            t.frame = input.index;
            t.scene = self.scene as u32;
            t.tau = tau;
            t.detections = input.detections.len() as u32;
            t.dropped_unknown = input.dropped_unknown as u32;
        }

        // §5.1: nothing detected at all wipes every tracklet; IDs keep counting.
        if input.detections.is_empty() && input.dropped_unknown == 0 {
            let old = std::mem::take(&mut self.tracks);
            if let Some(t) = trace.as_deref_mut() {
                t.wiped = !old.is_empty();
                for k in &old {
                    t.tracklets.push(step_of(
                        k,
                        StepKind::Died { reason: DeathReason::EmptyFrame, candidates: 0 },
                        None,
                        Some(k.c),
                        None,
                        None,
                        k.c,
                        false,
                        None,
                    ));
                }
            }
            return Vec::new();
        }

        let motion = cfg.motion;
        let dets = input.detections;
        // §5.2: back-projection of each detection into the previous frame.
        let offs: Vec<[f64; 2]> = dets.iter().map(|d| back_projection(d.geom.velocity, tau)).collect();
        let no_tracklets = self.tracks.is_empty();

        // Predict (Kalman: every tracklet, coasting ones too).
        if !no_tracklets {
            for k in &mut self.tracks {
                if let Some(kf) = &mut k.kf {
                    kf.predict(tau);
                }
            }
        }

        let assoc = if no_tracklets {
            None
        } else {
            let det_views: Vec<DetView> = dets
                .iter()
                .zip(&offs)
                .map(|(d, off)| {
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
                })
                .collect();
            let track_views: Vec<TrackView> = self
                .tracks
                .iter()
                .map(|k| {
                    let pos = predicted_position(k);
                    let mut geom = k.geom;
                    geom.translation[0] = pos[0];
                    geom.translation[1] = pos[1];
                    if let Some(f @ Kalman::Box3d(_)) = &k.kf {
                        // The whole predicted box takes part in (G)IoU matching.
                        geom = f.box_geom(&k.geom);
                    }
                    TrackView { class: k.class, gate_pos: [pos[0] as f32, pos[1] as f32], geom, kf: k.kf.as_ref() }
                })
                .collect();
            Some(matching::associate(cfg, &det_views, &track_views))
        };

        let old = std::mem::take(&mut self.tracks);
        let mut new_list: Vec<Tracklet> = Vec::with_capacity(old.len() + dets.len());
        let mut deaths: Vec<TrackletStep> = Vec::new();
        let mut matched_track = vec![false; old.len()];
        let want = trace.is_some();
        let mut steps: Vec<TrackletStep> = Vec::new();

        // §5.7a: matched pairs, ascending detection index.
        if let Some(a) = &assoc {
            for (i, m) in a.det_match.iter().enumerate() {
                let Some((j, cost)) = *m else { continue };
                matched_track[j] = true;
                let prev = &old[j];
                let d = &dets[i];
                let c_hat = score::decay_matched(prev.c, cfg.score_decay);
                let c = score::update(cfg.update, c_hat, d.score);
                let mut geom = d.geom;
                let ct = [d.geom.translation[0], d.geom.translation[1]];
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
                    ct,
                    off: offs[i],
                    kf,
                    c,
                    age: 1,
                    active: prev.active + 1,
                    hits: prev.hits + 1,
                };
                if want {
                    let out = is_written(cfg, &k);
                    steps.push(step_of(
                        &k,
                        StepKind::Matched { det: i as u32, cost },
                        Some(predicted_position(prev)),
                        Some(prev.c),
                        Some(c_hat),
                        Some(d.score),
                        c,
                        out,
                        Some(prev.active),
                    ));
                }
                new_list.push(k);
            }
        }

        // §5.7b / §5.3: unmatched detections are born, ascending index.
        for (i, d) in dets.iter().enumerate() {
            if assoc.as_ref().is_some_and(|a| a.det_match[i].is_some()) {
                continue;
            }
            self.counter += 1;
            self.births += 1;
            let ct = [d.geom.translation[0], d.geom.translation[1]];
            let kf = match motion {
                Motion::Point => None,
                Motion::KfCa => Some(Kalman::new_ca(ct, d.geom.velocity)),
                Motion::KfCv => Some(Kalman::new_cv(ct, d.geom.velocity)),
                Motion::Kf3d => Some(Kalman::new_box(&d.geom)),
            };
            let k = Tracklet {
                id: self.counter,
                class: d.class,
                geom: d.geom,
                src: DetRef { frame: input.index, index: i as u32 },
                ct,
                off: offs[i],
                kf,
                c: d.score,
                age: 1,
                active: lifecycle::birth_active(cfg, d.score, no_tracklets),
                hits: 1,
            };
            if want {
                let reason = match &assoc {
                    None => BirthReason::NoTracklets,
                    Some(a) if a.det_candidates[i] == 0 => BirthReason::NoCandidate,
                    Some(_) => BirthReason::CandidatesTaken,
                };
                let out = is_written(cfg, &k);
                steps.push(step_of(
                    &k,
                    StepKind::Born { det: i as u32, reason },
                    None,
                    None,
                    None,
                    Some(d.score),
                    k.c,
                    out,
                    None,
                ));
            }
            new_list.push(k);
        }

        // §5.7c: unmatched tracklets coast or die, ascending old index.
        for (j, mut k) in old.into_iter().enumerate() {
            if matched_track[j] {
                continue;
            }
            let candidates = assoc.as_ref().map_or(0, |a| a.track_candidates[j]);
            let c_prev = k.c;
            let predicted = predicted_position(&k);
            k.c = score::decay_unmatched(k.c, cfg.score_decay);
            let active_before = k.active;
            match lifecycle::coast(cfg, k.age, k.active, k.c) {
                Ok((age, active)) => {
                    k.age = age;
                    k.active = active;
                    if k.kf.is_none() {
                        // Coast by the offset of the last matched frame (quirk Q4).
                        k.ct = [k.ct[0] + (-k.off[0]), k.ct[1] + (-k.off[1])];
                    }
                    if let Some(f @ Kalman::Box3d(_)) = &k.kf {
                        // AB3DMOT writes a coasting track at its predicted box.
                        k.geom = f.box_geom(&k.geom);
                    }
                    if want {
                        let out = is_written(cfg, &k);
                        steps.push(step_of(
                            &k,
                            StepKind::Coasting { candidates },
                            Some(predicted),
                            Some(c_prev),
                            Some(k.c),
                            None,
                            k.c,
                            out,
                            Some(active_before),
                        ));
                    }
                    new_list.push(k);
                }
                Err(reason) => {
                    if want {
                        deaths.push(step_of(
                            &k,
                            StepKind::Died { reason, candidates },
                            Some(predicted),
                            Some(c_prev),
                            Some(k.c),
                            None,
                            k.c,
                            false,
                            Some(active_before),
                        ));
                    }
                }
            }
        }

        self.tracks = new_list;
        if let Some(t) = trace {
            if let Some(a) = &assoc {
                t.candidate_pairs = a.candidate_pairs;
                t.matches = a.det_match.iter().filter(|m| m.is_some()).count() as u32;
            }
            steps.extend(deaths);
            t.tracklets = steps;
        }
        self.output()
    }

    /// §9: the written boxes, in list order.
    fn output(&self) -> Vec<OutputBox> {
        self.tracks
            .iter()
            .filter(|k| is_written(&self.cfg, k))
            .map(|k| OutputBox { id: k.id, class: k.class, score: k.c, geom: k.geom, src: k.src })
            .collect()
    }
}

fn is_written(cfg: &TrackerConfig, k: &Tracklet) -> bool {
    k.class.is_tracking() && lifecycle::is_output(cfg, k.active)
}

/// Where association expects a tracklet this frame: the Kalman prediction, or the internal
/// position for the point tracker (detections are back-projected instead).
fn predicted_position(k: &Tracklet) -> [f64; 2] {
    match &k.kf {
        Some(f) => f.position(),
        None => k.ct,
    }
}

#[allow(clippy::too_many_arguments)]
fn step_of(
    k: &Tracklet,
    kind: StepKind,
    predicted: Option<[f64; 2]>,
    c_prev: Option<f64>,
    c_hat: Option<f64>,
    s: Option<f64>,
    c_new: f64,
    output: bool,
    active_before: Option<u32>,
) -> TrackletStep {
    TrackletStep {
        id: k.id,
        class: k.class,
        kind,
        predicted,
        velocity: k.kf.as_ref().map_or(k.geom.velocity, |f| f.velocity()),
        center: {
            let p = predicted_position(k);
            [p[0], p[1], k.geom.translation[2]]
        },
        size: k.geom.size,
        yaw: quat_yaw(k.geom.rotation),
        c_prev,
        c_hat,
        s,
        c_new,
        age: k.age,
        hits: k.hits,
        active_before,
        active_after: k.active,
        output,
    }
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
