//! The common IDs of the fused output (spec §11.2 step 3, defects D2–D3): the maps from LIDAR
//! and camera tracklets to common IDs, the per-scene counter, and which tracklet wrote which ID
//! in the previous frame, in one type.
//!
//! Paper profile, output continuity first (the decisions are what [`Merge`] and [`Renumber`]
//! record):
//! - a common ID written in the previous frame keeps being written for the same LIDAR tracklet;
//!   when that tracklet pairs with a camera tracklet bound to another common ID, the camera side
//!   is re-bound to the written one;
//! - otherwise an ID the camera tracklet was written with in the previous frame is kept and the
//!   LIDAR side is re-bound to it, unless the LIDAR tracklet still carries the ID it was last
//!   written with and the camera's ID was given out after that write (it stood in for the object
//!   while the tracklet coasted): then the LIDAR tracklet keeps its ID;
//! - when neither side was written in the previous frame, a LIDAR tracklet keeps the ID it was
//!   last written with earlier in its life (it coasted in between), else the older ID wins
//!   (earlier birth frame, the LIDAR side on ties): the rule the reference means (D2);
//! - IDs are unique within a frame (D3). The renumbering that makes them so never takes an ID
//!   from the LIDAR tracklet that was written with it in the previous frame; after that the LIDAR
//!   tracklet last written with it earlier (it coasted in between) keeps it, then the camera
//!   tracklet written with it in the previous frame, then the first item in output order. The
//!   LIDAR tracklet is the one that carries an object's identity: a camera-only item written with
//!   the object's ID while its LIDAR tracklet coasted is a stand-in, and gives the ID back when
//!   the LIDAR tracklet is written again (docs/fuse.md measures this order against the camera
//!   first: ★ AMOTA 0.8482 against 0.8453 on the 150-scene set).
//! - An item with a LIDAR side that loses such a contest takes back the ID its LIDAR tracklet
//!   was last written with (a tracklet back from a coast that paired with a camera tracklet
//!   written with another tracklet's ID) when no item of the frame carries it and no other LIDAR
//!   tracklet still alive was written with it in the previous frame; else it gets a fresh one.
//! - A camera-only item that loses such a contest is a second box of an object whose ID is
//!   written this frame: it is written with a fresh ID for this frame only, and its camera
//!   tracklet stays bound to the object's ID (re-binding it made every later pairing a merge).
//!
//! The reference profile reproduces D2 (a merge changes nothing) and D3 (duplicates written).

use std::collections::{HashMap, HashSet};
use std::fmt;

use serde::Serialize;

use super::{FusedBox, Origin};

/// A map entry: the common ID and the frame it was first given out in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Entry {
    id: u32,
    birth: u32,
}

/// A LIDAR tracklet's last written item: its common ID and the frame.
#[derive(Clone, Copy, Debug)]
struct Written {
    entry: Entry,
    frame: u32,
}

/// Why a decision kept the common ID it kept.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Kept {
    /// The LIDAR tracklet was written with it in the previous frame.
    LidarWritten,
    /// The camera tracklet was written with it in the previous frame (the LIDAR one was not).
    CameraWritten,
    /// Neither was written in the previous frame; the LIDAR tracklet was last written with it
    /// earlier in its life.
    LidarWrittenBefore,
    /// The LIDAR tracklet was last written with it earlier in its life; the camera tracklet's ID,
    /// written in the previous frame, was given out after that.
    CameraIdNewer,
    /// Neither side was written with its ID in the previous frame: the older ID (D2's intent).
    Older,
    /// Renumbering: no item of the frame has a claim on the ID, so the first item in output
    /// order keeps it.
    First,
}

impl Kept {
    /// The strength of a claim in the renumbering (the LIDAR tracklet carries the identity).
    fn rank(self) -> u8 {
        match self {
            Kept::LidarWritten => 3,
            Kept::LidarWrittenBefore | Kept::CameraIdNewer => 2,
            Kept::CameraWritten => 1,
            Kept::Older | Kept::First => 0,
        }
    }

    fn reason(self) -> &'static str {
        match self {
            Kept::LidarWritten => "the LIDAR tracklet was written with it last frame",
            Kept::CameraWritten => "the camera tracklet was written with it last frame",
            Kept::LidarWrittenBefore => "the LIDAR tracklet was last written with it",
            Kept::CameraIdNewer => {
                "the LIDAR tracklet was last written with it; the camera's ID was given out after that"
            }
            Kept::Older => "neither was written last frame: the older ID",
            Kept::First => "first in output order",
        }
    }
}

/// A LIDAR and a camera tracklet of two different known common IDs were paired: one side was
/// re-bound to the other's ID (paper profile).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Merge {
    pub track: u32,
    pub camera: u64,
    /// The common ID the pair carries from now on.
    pub kept: u32,
    /// The common ID the re-bound side gave up.
    pub gave_way: u32,
    /// True when the camera side was re-bound (the LIDAR side's ID was kept).
    pub camera_rebound: bool,
    pub because: Kept,
}

impl fmt::Display for Merge {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (moved, stays) = if self.camera_rebound {
            (format!("C{}", self.camera), format!("L{}", self.track))
        } else {
            (format!("L{}", self.track), format!("C{}", self.camera))
        };
        write!(
            f,
            "F{} gives way to F{}: {moved} re-bound to {stays}'s ID ({})",
            self.gave_way,
            self.kept,
            self.because.reason()
        )
    }
}

/// A common ID was on two written items of one frame: `moved` got another ID (paper profile).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Renumber {
    pub id: u32,
    /// The ID `moved` carries instead: a fresh one, or its LIDAR tracklet's last written one.
    pub given: u32,
    /// The item that keeps `id`.
    pub keeper: Origin,
    /// The item that now carries `given`.
    pub moved: Origin,
    pub because: Kept,
    /// True for a camera-only `moved` item: `given` is its ID for this frame only and its camera
    /// tracklet stays bound to `id`. Otherwise its tracklets are re-bound to `given`.
    pub stand_in: bool,
    /// True when `given` is the ID `moved`'s LIDAR tracklet was last written with (taken back).
    pub restored: bool,
}

impl fmt::Display for Renumber {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "F{} twice in this frame: {} keeps it ({}), ", self.id, self.keeper, self.because.reason())?;
        if self.restored {
            return write!(f, "{} takes back F{}, its LIDAR tracklet's last written ID", self.moved, self.given);
        }
        write!(f, "{} becomes F{}", self.moved, self.given)?;
        if self.stand_in {
            write!(f, " for this frame (it stays bound to F{})", self.id)?;
        }
        Ok(())
    }
}

/// What the ID bookkeeping decided in one frame.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct IdLog {
    /// Common IDs first given out in this frame.
    pub births: Vec<u32>,
    pub merges: Vec<Merge>,
    pub renumbered: Vec<Renumber>,
}

/// The common-ID state of one scene.
#[derive(Clone, Debug)]
pub struct CommonIds {
    reference_compat: bool,
    /// LIDAR track ID → common ID (map₁).
    lidar: HashMap<u32, Entry>,
    /// Camera tracklet ID → common ID (map₂).
    camera: HashMap<u64, Entry>,
    counter: u32,
    frame: u32,
    /// What each LIDAR tracklet's item was last written with, and when (kept for the scene).
    lidar_written: HashMap<u32, Written>,
    /// The LIDAR tracklet written with each common ID in the previous frame.
    lidar_by_id: HashMap<u32, u32>,
    /// The same for camera tracklets (camera-only items and the camera side of pairs).
    camera_written: HashMap<u64, u32>,
    /// The common IDs written in the previous frame (for the ended IDs).
    prev_written: Vec<u32>,
}

impl CommonIds {
    pub fn new(reference_compat: bool) -> Self {
        CommonIds {
            reference_compat,
            lidar: HashMap::new(),
            camera: HashMap::new(),
            counter: 1,
            frame: 0,
            lidar_written: HashMap::new(),
            lidar_by_id: HashMap::new(),
            camera_written: HashMap::new(),
            prev_written: Vec::new(),
        }
    }

    /// Scene start (spec §11.1): empty maps, the counter back to 1.
    pub fn start_scene(&mut self) {
        *self = CommonIds::new(self.reference_compat);
    }

    /// The frame counter advances (spec §11.2).
    pub fn next_frame(&mut self) {
        self.frame += 1;
    }

    fn fresh(&mut self, log: &mut IdLog) -> Entry {
        let e = Entry { id: self.counter, birth: self.frame };
        self.counter += 1;
        log.births.push(e.id);
        e
    }

    /// The common ID of a (not dropped) item; binds its tracklets first.
    pub fn bind(&mut self, origin: Origin, log: &mut IdLog) -> u32 {
        match origin {
            Origin::Fused { track, camera } => self.bind_pair(track, camera, log),
            Origin::Lidar { track } => match self.lidar.get(&track) {
                Some(e) => e.id,
                None => {
                    let e = self.fresh(log);
                    self.lidar.insert(track, e);
                    e.id
                }
            },
            Origin::Camera { camera } => match self.camera.get(&camera) {
                Some(e) => e.id,
                None => {
                    let e = self.fresh(log);
                    self.camera.insert(camera, e);
                    e.id
                }
            },
        }
    }

    fn bind_pair(&mut self, track: u32, camera: u64, log: &mut IdLog) -> u32 {
        let e = match (self.lidar.get(&track).copied(), self.camera.get(&camera).copied()) {
            (None, None) => self.fresh(log),
            (Some(e), None) | (None, Some(e)) => e,
            (Some(a), Some(b)) if a.id == b.id => a,
            // D2: the reference means to merge but writes to a copy, so both entries stay.
            (Some(a), Some(_)) if self.reference_compat => return a.id,
            (Some(a), Some(b)) => {
                let last = self.lidar_written.get(&track).copied();
                let lidar_written = last.is_some_and(|w| w.entry.id == a.id);
                let camera_written = self.camera_written.get(&camera) == Some(&b.id);
                // An ID given out after the LIDAR tracklet was last written (with its ID) stood in
                // for it while it was not written.
                let camera_newer = lidar_written && last.is_some_and(|w| b.birth > w.frame);
                let because = if lidar_written && self.written_last_frame(track) {
                    Kept::LidarWritten
                } else if camera_written && !camera_newer {
                    Kept::CameraWritten
                } else if camera_written {
                    Kept::CameraIdNewer
                } else if lidar_written {
                    Kept::LidarWrittenBefore
                } else {
                    Kept::Older
                };
                let lidar_kept = match because {
                    Kept::LidarWritten | Kept::LidarWrittenBefore | Kept::CameraIdNewer => true,
                    Kept::CameraWritten => false,
                    _ => a.birth <= b.birth,
                };
                let (kept, gave_way) = if lidar_kept { (a, b) } else { (b, a) };
                log.merges.push(Merge {
                    track,
                    camera,
                    kept: kept.id,
                    gave_way: gave_way.id,
                    camera_rebound: lidar_kept,
                    because,
                });
                kept
            }
        };
        self.lidar.insert(track, e);
        self.camera.insert(camera, e);
        e.id
    }

    /// The common ID LIDAR tracklet `track` was last written with.
    fn last_written(&self, track: u32) -> Option<u32> {
        self.lidar_written.get(&track).map(|w| w.entry.id)
    }

    /// Whether LIDAR tracklet `track` was written in the previous frame.
    fn written_last_frame(&self, track: u32) -> bool {
        self.lidar_written.get(&track).is_some_and(|w| w.frame + 1 == self.frame)
    }

    /// Whether a LIDAR tracklet other than `track`, alive in this frame (`live`), was written with
    /// `id` in the previous frame.
    fn lidar_written_last(&self, id: u32, track: u32, live: &impl Fn(u32) -> bool) -> bool {
        self.lidar_by_id.get(&id).is_some_and(|&t| t != track && live(t))
    }

    /// The claim of `b`'s item on its ID (strongest first, see [`Kept::rank`]): its LIDAR
    /// tracklet was written with it in the previous frame, or earlier; its camera tracklet was
    /// written with it in the previous frame; none.
    fn claim(&self, b: &FusedBox) -> Kept {
        let (track, camera) = sources(b.origin);
        let lidar = track.is_some_and(|t| self.last_written(t) == Some(b.id));
        if lidar && track.is_some_and(|t| self.written_last_frame(t)) {
            Kept::LidarWritten
        } else if lidar {
            Kept::LidarWrittenBefore
        } else if camera.is_some_and(|c| self.camera_written.get(&c) == Some(&b.id)) {
            Kept::CameraWritten
        } else {
            Kept::First
        }
    }

    /// D3, paper profile: a common ID on two written items of the frame stays with the item whose
    /// LIDAR tracklet was written with it in the previous frame, else whose LIDAR tracklet was last
    /// written with it, else whose camera tracklet was written with it in the previous frame, else
    /// with the first. Every other item with a LIDAR side takes back the ID its LIDAR tracklet was
    /// last written with when no item of the frame carries that ID and no other live LIDAR
    /// tracklet was written with it in the previous frame, else gets a fresh one; its tracklets
    /// are re-bound to it. A camera-only item gets a fresh ID for this frame only (a stand-in):
    /// its camera tracklet stays bound. `live` tells whether a LIDAR tracklet is in this frame's
    /// tracklet list.
    pub fn renumber(&mut self, out: &mut [FusedBox], live: impl Fn(u32) -> bool, log: &mut IdLog) {
        if self.reference_compat {
            return;
        }
        let mut seen = HashSet::with_capacity(out.len());
        let dups: HashSet<u32> = out.iter().map(|b| b.id).filter(|&id| !seen.insert(id)).collect();
        if dups.is_empty() {
            return;
        }
        // The keeper of each duplicated ID: the highest claim, the first item among equals.
        let mut keeper: HashMap<u32, (usize, Kept)> = HashMap::new();
        for (k, b) in out.iter().enumerate().filter(|(_, b)| dups.contains(&b.id)) {
            let claim = self.claim(b);
            keeper
                .entry(b.id)
                .and_modify(|e| {
                    if claim.rank() > e.1.rank() {
                        *e = (k, claim)
                    }
                })
                .or_insert((k, claim));
        }
        let mut taken: HashSet<u32> = out.iter().map(|b| b.id).collect();
        for k in 0..out.len() {
            let id = out[k].id;
            let Some(&(kk, claim)) = keeper.get(&id) else { continue };
            if kk == k {
                continue;
            }
            let (track, camera) = sources(out[k].origin);
            let stand_in = track.is_none();
            // Not an ID of this frame, nor one another LIDAR tracklet still alive was written with
            // last frame (it keeps its claim; a camera-only box written with it held it for this
            // tracklet).
            let back = track
                .and_then(|t| self.lidar_written.get(&t).map(|w| (t, w.entry)))
                .filter(|&(t, e)| !taken.contains(&e.id) && !self.lidar_written_last(e.id, t, &live))
                .map(|(_, e)| e);
            let restored = back.is_some();
            let e = match back {
                Some(e) => e,
                None => self.fresh(log),
            };
            taken.insert(e.id);
            if let Some(t) = track {
                self.lidar.insert(t, e);
                if let Some(c) = camera {
                    self.camera.insert(c, e);
                }
            }
            let (keeper, moved) = (out[kk].origin, out[k].origin);
            log.renumbered.push(Renumber { id, given: e.id, keeper, moved, because: claim, stand_in, restored });
            out[k].id = e.id;
        }
    }

    /// Frame end: remembers what was written; returns the IDs written in the previous frame and
    /// not in this one (sorted).
    pub fn end_frame(&mut self, out: &[FusedBox]) -> Vec<u32> {
        self.camera_written.clear();
        self.lidar_by_id.clear();
        for b in out {
            let (track, camera) = sources(b.origin);
            if let Some(t) = track {
                // The item's ID is its LIDAR tracklet's binding (bind and renumber keep them equal).
                let entry = self.lidar[&t];
                debug_assert_eq!(entry.id, b.id);
                self.lidar_written.insert(t, Written { entry, frame: self.frame });
                self.lidar_by_id.insert(entry.id, t);
            }
            if let Some(c) = camera {
                self.camera_written.insert(c, b.id);
            }
        }
        let written: HashSet<u32> = out.iter().map(|b| b.id).collect();
        let mut ended: Vec<u32> = self.prev_written.iter().copied().filter(|id| !written.contains(id)).collect();
        ended.sort_unstable();
        ended.dedup();
        self.prev_written = out.iter().map(|b| b.id).collect();
        ended
    }
}

/// The LIDAR and camera tracklets behind an item.
pub(super) fn sources(o: Origin) -> (Option<u32>, Option<u64>) {
    match o {
        Origin::Fused { track, camera } => (Some(track), Some(camera)),
        Origin::Lidar { track } => (Some(track), None),
        Origin::Camera { camera } => (None, Some(camera)),
    }
}

impl Origin {
    /// The LIDAR tracklet behind the item (none for a camera-only one).
    pub fn lidar_track(self) -> Option<u32> {
        sources(self).0
    }
}

impl fmt::Display for Origin {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Origin::Fused { track, camera } => write!(f, "L{track} + C{camera}"),
            Origin::Lidar { track } => write!(f, "L{track} alone"),
            Origin::Camera { camera } => write!(f, "C{camera} alone"),
        }
    }
}
