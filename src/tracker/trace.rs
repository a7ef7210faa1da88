//! The step trace: what the tracker decided in a frame, and why. Built from indices and small
//! structs only, so that it stays cheap; sinks (the Rerun recorder, tests) turn it into text.

use serde::Serialize;

use crate::detections::Class;

/// Why a tracklet died.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum DeathReason {
    /// Its score after decay was at or below the deletion threshold (c − σ ≤ dlt-th).
    Score,
    /// It missed max-age consecutive frames.
    MaxAge,
    /// A new scene started.
    SceneReset,
    /// The frame had no detections at all, which wipes every tracklet (quirk Q1).
    EmptyFrame,
    /// Another tracker ended it (a decisions file replayed) and did not say why.
    Unstated,
}

impl DeathReason {
    pub fn describe(self) -> &'static str {
        match self {
            DeathReason::Score => "score at or below dlt-th",
            DeathReason::MaxAge => "max-age reached",
            DeathReason::SceneReset => "scene reset",
            DeathReason::EmptyFrame => "empty frame",
            DeathReason::Unstated => "ended by its tracker",
        }
    }
}

/// Why a detection started a new tracklet.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum BirthReason {
    /// There were no tracklets to match (scene start, after a wipe, after every tracklet died).
    NoTracklets,
    /// No tracklet of its class was inside the gate.
    NoCandidate,
    /// Every tracklet inside its gate was taken by another detection.
    CandidatesTaken,
    /// Another tracker started it (a decisions file replayed) and did not say why.
    Unstated,
}

/// What happened to a tracklet in this frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum StepKind {
    /// Matched detection `det` (index in the frame's detection list) at association cost `cost`.
    Matched { det: u32, cost: f64 },
    /// Born from detection `det`.
    Born { det: u32, reason: BirthReason },
    /// Unmatched and kept (coasting). `candidates` = detections that had it inside their gate
    /// (0: none was close enough; > 0: it lost them to other tracklets; None: another tracker's
    /// decision, whose gate is not known).
    Coasting { candidates: Option<u32> },
    /// Unmatched and deleted.
    Died { reason: DeathReason, candidates: Option<u32> },
    /// Written by another tracker (a results file replayed): that it was written is all that
    /// is known, not why (no match, decay or death).
    Written,
}

/// One tracklet's step.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TrackletStep {
    pub id: u32,
    pub class: Class,
    pub kind: StepKind,
    /// Predicted BEV centre used for association (None for births).
    pub predicted: Option<[f64; 2]>,
    /// Predicted velocity (Kalman) or the last box velocity (point tracker).
    pub velocity: [f64; 2],
    /// Box the tracklet holds after the step: centre, size (w, l, h), yaw.
    pub center: [f64; 3],
    pub size: [f64; 3],
    pub yaw: f64,
    /// c_{t−1} (None for births).
    pub c_prev: Option<f64>,
    /// ĉ, the estimate after decay (matched: clamped; coasting: not clamped).
    pub c_hat: Option<f64>,
    /// Detection score s (matched and born).
    pub s: Option<f64>,
    /// c_t (for deaths: the decayed score that killed it).
    pub c_new: f64,
    pub age: u32,
    pub hits: u32,
    pub active_before: Option<u32>,
    pub active_after: u32,
    /// Whether the tracklet is written to the tracking output this frame.
    pub output: bool,
}

impl TrackletStep {
    pub fn is_death(&self) -> bool {
        matches!(self.kind, StepKind::Died { .. })
    }
}

/// Everything the tracker decided in one frame.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct FrameTrace {
    /// Frame index in processing order.
    pub frame: u32,
    /// Scene index (0-based, in processing order).
    pub scene: u32,
    /// Time lag τ to the previous frame (s).
    pub tau: f64,
    /// Detections of a known class, and records dropped for an unknown class.
    pub detections: u32,
    pub dropped_unknown: u32,
    /// Number of (detection, tracklet) pairs inside the gate.
    pub candidate_pairs: u32,
    pub matches: u32,
    /// Tracklets in the new list order, then the deaths of this frame.
    pub tracklets: Vec<TrackletStep>,
    /// Tracklet IDs of the previous scene, dropped because this frame starts a new one.
    pub scene_reset_ids: Vec<u32>,
    /// The frame had no detections and wiped every tracklet.
    pub wiped: bool,
}

impl FrameTrace {
    pub fn births(&self) -> impl Iterator<Item = &TrackletStep> {
        self.tracklets.iter().filter(|t| matches!(t.kind, StepKind::Born { .. }))
    }
    pub fn deaths(&self) -> impl Iterator<Item = &TrackletStep> {
        self.tracklets.iter().filter(|t| t.is_death())
    }
    pub fn alive(&self) -> impl Iterator<Item = &TrackletStep> {
        self.tracklets.iter().filter(|t| !t.is_death())
    }
}
