//! Late fusion of LIDAR tracklets and camera tracklets (paper §III-D; spec §11–12): the
//! confidence-based ensemble (a tracklet seen by both modalities gains confidence, one seen by a
//! single modality decays) and the voting baselines it is compared with. Pure: the tracker's
//! state is only read.

pub mod ablation;
mod ids;
mod pipeline;

use std::collections::HashMap;

use serde::{Deserialize, Serialize};

use crate::detections::{BoxGeom, Class, DetRef, Frame};
use crate::tracker::config::CENTER_GATES;
use crate::tracker::{OutputBox, Tracklet};
use ids::{CommonIds, IdLog};
pub use ids::{Kept, Merge, Renumber};
pub use pipeline::{run, run_with_sources, Pipeline, Sources, Step};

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
    /// The upper bound of a fusion flag's range, which starts at 0 (stated in `--help`, checked
    /// by [`Self::validate`]). Decays and the deletion threshold act on scores in [0, 1]; the
    /// gate's factors and exponent are non-negative (a negative decay wrote tracking scores of
    /// 2.2), and bounded far past any useful value.
    pub fn max_of(flag: &str) -> f64 {
        match flag {
            "fusion-v-min" | "fusion-v-max" => 100.0,
            "fusion-v-weight" => 10.0,
            _ => 1.0,
        }
    }

    /// The numeric fusion flags and their values here: what `validate` checks, and with the
    /// defaults what `--help` states.
    pub fn numeric_flags(&self) -> [(&'static str, f64); 6] {
        [
            ("decay-lidar", self.decay_lidar),
            ("decay-camera", self.decay_camera),
            ("fusion-dlt-th", self.dlt_th),
            ("fusion-v-min", self.v_min),
            ("fusion-v-max", self.v_max),
            ("fusion-v-weight", self.v_weight),
        ]
    }

    pub fn validate(&self) -> Result<(), String> {
        for (n, v) in self.numeric_flags() {
            if !v.is_finite() {
                return Err(format!("--{n} must be a finite number, got {v}"));
            }
            let max = Self::max_of(n);
            if !(0.0..=max).contains(&v) {
                return Err(format!("--{n} {}: a number in [0, {max}]", crate::tracker::params::number_text(v)));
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
    /// Pairs of two different known common IDs and the ID each kept (paper profile).
    pub merges: Vec<Merge>,
    /// Duplicates within the frame given another ID (paper profile).
    pub renumbered: Vec<Renumber>,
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

/// An item between the stages: the trace item, and what the filter and the output need.
struct Candidate {
    item: FusionItem,
    /// The LIDAR detection behind a LIDAR or fused item.
    src: Option<DetRef>,
    /// A LIDAR item whose tracklet is not active (active < min-hits).
    inactive: bool,
}

/// The fusion state of one scene.
#[derive(Clone, Debug)]
pub struct Fuser {
    cfg: FusionConfig,
    ids: CommonIds,
    medians: HashMap<(Class, String), f64>,
}

impl Fuser {
    pub fn new(cfg: FusionConfig) -> Self {
        let ids = CommonIds::new(cfg.reference_compat);
        Fuser { cfg, ids, medians: HashMap::new() }
    }

    pub fn config(&self) -> &FusionConfig {
        &self.cfg
    }

    /// Resets the state at a scene start; `scene` holds all frames of the scene (§11.1: the
    /// median speeds look at the whole scene).
    pub fn start_scene(&mut self, scene: &[Frame]) {
        self.ids.start_scene();
        self.medians = median_speeds(scene);
    }

    /// One frame: `t1` the tracker's complete tracklet list with each tracklet's attribute, `t2`
    /// the camera tracklets in file order, `min_hits` the tracker's H.
    pub fn step(
        &mut self,
        t1: &[Tracklet],
        attrs: &[&str],
        t2: &[CameraBox],
        min_hits: u32,
        trace: Option<&mut FusionTrace>,
    ) -> Vec<FusedBox> {
        self.ids.next_frame();
        let pairs = self.assign(t1, attrs, t2);
        let mut items = self.score(t1, t2, &pairs, min_hits);
        let mut log = IdLog::default();
        self.bind_ids(&mut items, &mut log);
        let mut out = filter(&mut items);
        self.ids.renumber(&mut out, |track| t1.iter().any(|t| t.id == track), &mut log);
        let ended = self.ids.end_frame(&out);
        if let Some(t) = trace {
            *t = FusionTrace {
                pairs: pairs.into_iter().flatten().map(|(_, p)| p).collect(),
                items: items.into_iter().map(|c| c.item).collect(),
                births: log.births,
                ended,
                merges: log.merges,
                renumbered: log.renumbered,
            };
        }
        out
    }

    /// Step 1, gate: the pairing radius gate[class] · g of a LIDAR tracklet, g the
    /// velocity-adaptive factor from its speed and its (class, attribute)'s median speed.
    fn gate(&self, tr: &Tracklet, attr: &str) -> f64 {
        let sp = (sq(tr.geom.velocity[0]) + sq(tr.geom.velocity[1])).sqrt();
        let m = self.medians.get(&(tr.class, attr.to_string())).copied().unwrap_or(0.0);
        let g = if m == 0.0 {
            if sp == 0.0 {
                1.0
            } else {
                self.cfg.v_max
            }
        } else {
            (sp / m).powf(self.cfg.v_weight).max(self.cfg.v_min).min(self.cfg.v_max)
        };
        CENTER_GATES.get(tr.class) * g
    }

    /// Step 2, assign greedily: LIDAR tracklets in order each take the nearest free camera
    /// tracklet of their class within their gate (ties to the lowest index). Per LIDAR tracklet:
    /// its camera tracklet's index and the pair.
    fn assign(&self, t1: &[Tracklet], attrs: &[&str], t2: &[CameraBox]) -> Vec<Option<(usize, FusionPair)>> {
        let mut taken = vec![false; t2.len()];
        t1.iter()
            .zip(attrs)
            .map(|(tr, attr)| {
                let gate = self.gate(tr, attr);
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
                best.map(|(j, distance)| {
                    taken[j] = true;
                    let c = &t2[j];
                    let camera_xy = [c.geom.translation[0], c.geom.translation[1]];
                    (j, FusionPair { track: tr.id, camera: c.id, track_xy: tr.ct, camera_xy, distance, gate })
                })
            })
            .collect()
    }

    /// Step 3, score: the items (LIDAR tracklets in order, then the unmatched camera tracklets)
    /// with their fused scores; items below θ_f (or failing a vote) are marked dropped.
    fn score(
        &self,
        t1: &[Tracklet],
        t2: &[CameraBox],
        pairs: &[Option<(usize, FusionPair)>],
        min_hits: u32,
    ) -> Vec<Candidate> {
        let cfg = &self.cfg;
        let confidence = cfg.rule == FusionRule::Confidence;
        let mut matched = vec![false; t2.len()];
        let mut items = Vec::with_capacity(t1.len() + t2.len());
        for (tr, pair) in t1.iter().zip(pairs) {
            let (origin, score) = match pair {
                Some((j, _)) => {
                    matched[*j] = true;
                    let c = &t2[*j];
                    let fs = if !confidence {
                        (tr.c + c.score) / 2.0
                    } else if cfg.star {
                        1.0 - (1.0 - tr.c) * (1.0 - c.score)
                    } else {
                        1.0 - (1.0 - (tr.c - cfg.decay_lidar)) * (1.0 - (c.score - cfg.decay_camera))
                    };
                    (Origin::Fused { track: tr.id, camera: c.id }, fs)
                }
                None => (Origin::Lidar { track: tr.id }, if confidence { tr.c - cfg.decay_lidar } else { tr.c }),
            };
            let item = FusionItem {
                origin,
                class: tr.class,
                xy: tr.ct,
                geom: tr.geom,
                score,
                id: None,
                dropped: self.drop_reason(origin, score),
            };
            items.push(Candidate { item, src: Some(tr.src), inactive: tr.active < min_hits });
        }
        for (c, _) in t2.iter().zip(&matched).filter(|(_, m)| !**m) {
            let origin = Origin::Camera { camera: c.id };
            let score = if confidence { c.score - cfg.decay_camera } else { c.score };
            let item = FusionItem {
                origin,
                class: c.out_class,
                xy: [c.geom.translation[0], c.geom.translation[1]],
                geom: c.geom,
                score,
                id: None,
                dropped: self.drop_reason(origin, score),
            };
            items.push(Candidate { item, src: None, inactive: false });
        }
        items
    }

    /// Step 4, bind IDs: every item that passed the score gives its tracklets a common ID, in
    /// item order (before the filter, as the reference does: spec §11.2 step 4).
    fn bind_ids(&mut self, items: &mut [Candidate], log: &mut IdLog) {
        for c in items.iter_mut().filter(|c| c.item.dropped.is_none()) {
            c.item.id = Some(self.ids.bind(c.item.origin, log));
        }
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

/// Step 5, filter: inactive LIDAR tracklets (with their camera partner, spec Q8) and the
/// internal-only classes are not written. The written boxes, in item order.
fn filter(items: &mut [Candidate]) -> Vec<FusedBox> {
    let mut out = Vec::with_capacity(items.len());
    for c in items.iter_mut() {
        let Some(id) = c.item.id else { continue };
        if c.inactive {
            c.item.dropped = Some(Dropped::Inactive);
        } else if !c.item.class.is_tracking() {
            c.item.dropped = Some(Dropped::Class);
        } else {
            let it = &c.item;
            out.push(FusedBox { id, class: it.class, score: it.score, geom: it.geom, origin: it.origin, src: c.src });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use ids::sources;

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

    /// Steps and returns the trace too.
    fn traced(f: &mut Fuser, t1: &[Tracklet], t2: &[CameraBox]) -> (Vec<u32>, FusionTrace) {
        let attrs = vec![""; t1.len()];
        let mut tr = FusionTrace::default();
        let out = f.step(t1, &attrs, t2, 1, Some(&mut tr));
        (out.iter().map(|b| b.id).collect(), tr)
    }

    #[test]
    fn a_written_lidar_id_is_kept_when_it_meets_an_older_camera_id() {
        for reference in [false, true] {
            let mut f = fuser(FusionRule::Confidence, reference);
            assert_eq!(ids(&step(&mut f, &[], &[cam(8, 0.5, 0.8)])), vec![1]); // C8: common 1
                                                                               // L1 far from C8: common 2, both written.
            assert_eq!(ids(&step(&mut f, &[track(1, 50.0, 0.9, 1)], &[cam(8, 0.5, 0.8)])), vec![2, 1]);
            // L1 meets C8, whose ID is older: L1 keeps the 2 it was written with, C8 is re-bound.
            let (m, tr) = traced(&mut f, &[track(1, 0.0, 0.9, 1)], &[cam(8, 0.5, 0.8)]);
            assert_eq!(m, vec![2], "reference {reference}");
            if reference {
                assert!(tr.merges.is_empty(), "D2: no merge");
            } else {
                let want = Merge {
                    track: 1,
                    camera: 8,
                    kept: 2,
                    gave_way: 1,
                    camera_rebound: true,
                    because: Kept::LidarWritten,
                };
                assert_eq!(tr.merges, vec![want]);
                assert_eq!(tr.ended, vec![1], "nothing holds 1 any more");
            }
            // C8 seen alone later: the paper profile wrote its merge, the reference lost it (D2).
            let later = step(&mut f, &[], &[cam(8, 0.5, 0.8)]);
            assert_eq!(ids(&later), if reference { vec![1] } else { vec![2] }, "reference {reference}");
        }
    }

    #[test]
    fn a_lidar_tracklet_not_written_takes_the_written_camera_id() {
        let mut f = fuser(FusionRule::Confidence, false);
        // L1 inactive (bound to 1, not written) far from C8 (2, written).
        assert_eq!(ids(&step(&mut f, &[track(1, 50.0, 0.9, 0)], &[cam(8, 0.5, 0.8)])), vec![2]);
        // Same birth frame, so the older-ID rule would keep L1's 1 (LIDAR wins ties); the written
        // camera ID wins instead.
        let (m, tr) = traced(&mut f, &[track(1, 0.0, 0.9, 1)], &[cam(8, 0.5, 0.8)]);
        assert_eq!(m, vec![2]);
        let want =
            Merge { track: 1, camera: 8, kept: 2, gave_way: 1, camera_rebound: false, because: Kept::CameraWritten };
        assert_eq!(tr.merges, vec![want]);
        assert_eq!(ids(&step(&mut f, &[track(1, 0.0, 0.9, 1)], &[])), vec![2], "L1 stays re-bound");
    }

    #[test]
    fn a_camera_id_given_out_while_the_lidar_tracklet_coasted_gives_way() {
        // Frame 1: L1 written with 1. Frame 2: L1 coasts (not written) far away; C8 appears
        // alone: 2, given out after L1's last write. Frame 3: L1 back, paired with C8.
        let mut f = fuser(FusionRule::Confidence, false);
        assert_eq!(ids(&step(&mut f, &[track(1, 0.0, 0.9, 1)], &[])), vec![1]);
        assert_eq!(ids(&step(&mut f, &[track(1, 50.0, 0.9, 0)], &[cam(8, 0.5, 0.8)])), vec![2]);
        let (m, tr) = traced(&mut f, &[track(1, 0.0, 0.9, 1)], &[cam(8, 0.5, 0.8)]);
        assert_eq!(m, vec![1], "L1 keeps its ID");
        let want =
            Merge { track: 1, camera: 8, kept: 1, gave_way: 2, camera_rebound: true, because: Kept::CameraIdNewer };
        assert_eq!(tr.merges, vec![want]);
        assert_eq!(
            tr.merges[0].to_string(),
            "F2 gives way to F1: C8 re-bound to L1's ID (the LIDAR tracklet was last written with it; the camera's \
             ID was given out after that)"
        );
        // Control: L1 re-bound while not written (frame 3: inactive, paired with C8, written with
        // 2), then back with C9, whose 3 is newer than L1's last write: L1's binding is not the ID
        // it was last written with, so nothing of its own is kept and C9's written ID wins.
        let mut f = fuser(FusionRule::Confidence, false);
        assert_eq!(ids(&step(&mut f, &[track(1, 0.0, 0.9, 1)], &[cam(8, 50.0, 0.8)])), vec![1, 2]);
        let cams = [cam(8, 50.0, 0.8), cam(9, 80.0, 0.8)];
        assert_eq!(ids(&step(&mut f, &[track(1, 0.0, 0.9, 0)], &cams)), vec![2, 3]);
        assert_eq!(ids(&step(&mut f, &[track(1, 50.0, 0.9, 0)], &cams)), vec![3], "L1 + C8 not written");
        let (m, tr) = traced(&mut f, &[track(1, 80.0, 0.9, 1)], &[cam(9, 80.0, 0.8)]);
        assert_eq!(m, vec![3]);
        let want =
            Merge { track: 1, camera: 9, kept: 3, gave_way: 2, camera_rebound: false, because: Kept::CameraWritten };
        assert_eq!(tr.merges, vec![want]);
        // Control: C8's ID already existed when L1 was last written, so the written camera ID wins.
        let mut f = fuser(FusionRule::Confidence, false);
        assert_eq!(ids(&step(&mut f, &[track(1, 50.0, 0.9, 1)], &[cam(8, 0.5, 0.8)])), vec![1, 2]);
        assert_eq!(ids(&step(&mut f, &[track(1, 50.0, 0.9, 0)], &[cam(8, 0.5, 0.8)])), vec![2]);
        let (m, tr) = traced(&mut f, &[track(1, 0.0, 0.9, 1)], &[cam(8, 0.5, 0.8)]);
        assert_eq!(m, vec![2]);
        assert_eq!(tr.merges[0].because, Kept::CameraWritten);
    }

    #[test]
    fn the_older_id_wins_when_neither_side_was_written() {
        let mut f = fuser(FusionRule::Confidence, false);
        // L1 (inactive) + C7: common 1, not written (spec Q8).
        assert!(step(&mut f, &[track(1, 0.0, 0.9, 0)], &[cam(7, 0.5, 0.8)]).is_empty());
        // L2 born inactive far away: common 2, not written; C7 still with L1, not written.
        assert!(step(&mut f, &[track(1, 0.0, 0.9, 0), track(2, 50.0, 0.9, 0)], &[cam(7, 0.5, 0.8)]).is_empty());
        // L2, now active, meets C7: neither was written, C7's 1 is older than L2's 2.
        let (m, tr) = traced(&mut f, &[track(2, 0.0, 0.9, 1)], &[cam(7, 0.5, 0.8)]);
        assert_eq!(m, vec![1]);
        let want = Merge { track: 2, camera: 7, kept: 1, gave_way: 2, camera_rebound: false, because: Kept::Older };
        assert_eq!(tr.merges, vec![want]);
        assert_eq!(
            tr.merges[0].to_string(),
            "F2 gives way to F1: L2 re-bound to C7's ID (neither was written last frame: the older ID)"
        );
    }

    #[test]
    fn a_lidar_tracklet_keeps_its_last_written_id_across_a_gap() {
        let mut f = fuser(FusionRule::Confidence, false);
        let inactive_pair = [track(1, 0.0, 0.9, 0)];
        assert!(step(&mut f, &inactive_pair, &[cam(8, 0.5, 0.8)]).is_empty()); // L1 + C8: 1
        let l2 = |active| track(2, 50.0, 0.9, active);
        assert_eq!(ids(&step(&mut f, &[inactive_pair[0].clone(), l2(1)], &[cam(8, 0.5, 0.8)])), vec![2]);
        assert!(step(&mut f, &[inactive_pair[0].clone(), l2(0)], &[cam(8, 0.5, 0.8)]).is_empty()); // L2 coasts
                                                                                                   // L2 meets C8: neither written last frame, C8's 1 is older, but L2 was written with 2.
        let (m, tr) = traced(&mut f, &[track(2, 0.0, 0.9, 1)], &[cam(8, 0.5, 0.8)]);
        assert_eq!(m, vec![2]);
        assert_eq!(tr.merges[0].because, Kept::LidarWrittenBefore);
        assert!(tr.merges[0].camera_rebound);
    }

    #[test]
    fn renumbering_never_takes_a_written_lidar_id() {
        let mut f = fuser(FusionRule::Confidence, false);
        assert_eq!(ids(&step(&mut f, &[track(1, 0.0, 0.9, 1)], &[cam(7, 0.5, 0.8)])), vec![1]);
        // L1 coasts (not written), C7 seen apart is written alone with the pair's 1: a stand-in.
        assert_eq!(ids(&step(&mut f, &[track(1, 0.0, 0.9, 0)], &[cam(7, 50.0, 0.8)])), vec![1]);
        // L1 written again, still apart from C7: both carry 1. L1, last written with it before
        // it coasted, takes it back from C7 (written with it last frame); C7 gets a fresh ID for
        // this frame and stays bound to 1.
        let (v, tr) = traced(&mut f, &[track(1, 0.0, 0.9, 1)], &[cam(7, 50.0, 0.8)]);
        assert_eq!(v, vec![1, 2]);
        let want = Renumber {
            id: 1,
            given: 2,
            keeper: Origin::Lidar { track: 1 },
            moved: Origin::Camera { camera: 7 },
            because: Kept::LidarWrittenBefore,
            stand_in: true,
            restored: false,
        };
        assert_eq!(tr.renumbered, vec![want]);
        assert_eq!(tr.births, vec![2]);
        assert_eq!(
            tr.renumbered[0].to_string(),
            "F1 twice in this frame: L1 alone keeps it (the LIDAR tracklet was last written with it), C7 alone becomes F2 for this frame (it stays bound to F1)"
        );
        // Paired again: one ID, no merge (C7 was never re-bound).
        let (v, tr) = traced(&mut f, &[track(1, 0.0, 0.9, 1)], &[cam(7, 0.5, 0.8)]);
        assert_eq!((v, tr.merges.len()), (vec![1], 0));
    }

    #[test]
    fn a_renumbered_lidar_tracklet_takes_back_its_last_written_id() {
        let mut f = fuser(FusionRule::Confidence, false);
        let t1 = [track(1, 0.0, 0.9, 1), track(2, 30.0, 0.9, 1)];
        assert_eq!(ids(&step(&mut f, &t1, &[cam(7, 0.5, 0.8), cam(8, 30.5, 0.8)])), vec![1, 2]);
        // L1 coasts (not written); L2 + C8 go on with 2.
        assert_eq!(ids(&step(&mut f, &[track(1, 0.0, 0.9, 0), t1[1].clone()], &[cam(8, 30.5, 0.8)])), vec![2]);
        // L1 is back and takes C8 (written last frame with 2, so the pair takes 2), while L2,
        // written with 2 last frame, is alone: L2 keeps 2, and L1 + C8 take back L1's 1 (no
        // item of the frame carries it) rather than a fresh ID.
        let (v, tr) = traced(&mut f, &[track(1, 30.2, 0.9, 1), track(2, 31.5, 0.9, 1)], &[cam(8, 30.5, 0.8)]);
        assert_eq!(v, vec![1, 2]);
        assert!(tr.births.is_empty());
        let r = &tr.renumbered[0];
        assert_eq!((r.id, r.given, r.because, r.restored), (2, 1, Kept::LidarWritten, true));
        assert_eq!(
            r.to_string(),
            "F2 twice in this frame: L2 alone keeps it (the LIDAR tracklet was written with it last frame), L1 + C8 takes back F1, its LIDAR tracklet's last written ID"
        );
        // C8 went with L1: the pair keeps 1 next frame without a merge.
        let (v, tr) = traced(&mut f, &[track(1, 30.2, 0.9, 1), track(2, 31.5, 0.9, 1)], &[cam(8, 30.3, 0.8)]);
        assert_eq!((v, tr.merges.len()), (vec![1, 2], 0));
    }

    #[test]
    fn a_take_back_never_takes_an_id_written_last_frame() {
        let mut f = fuser(FusionRule::Confidence, false);
        let l2 = track(2, 30.0, 0.9, 1);
        assert_eq!(
            ids(&step(&mut f, &[track(1, 0.0, 0.9, 1), l2.clone()], &[cam(7, 0.5, 0.8), cam(8, 30.5, 0.8)])),
            vec![1, 2]
        );
        // L1 coasts far away; a new L3 pairs with C7 and is written with 1.
        let t1 = [track(1, 100.0, 0.9, 0), l2.clone(), track(3, 0.0, 0.9, 1)];
        assert_eq!(ids(&step(&mut f, &t1, &[cam(7, 0.5, 0.8), cam(8, 30.5, 0.8)])), vec![2, 1]);
        // L3 coasts; L1 is back, takes C8 and loses its 2 to L2. L1's last written 1 was L3's last
        // frame: L1 gets a fresh ID, not 1.
        let t1 = [track(1, 30.2, 0.9, 1), track(2, 31.5, 0.9, 1), track(3, 200.0, 0.9, 0)];
        let (v, tr) = traced(&mut f, &t1, &[cam(8, 30.5, 0.8)]);
        assert_eq!(v, vec![3, 2]);
        assert!(!tr.renumbered[0].restored);
        // L3 back with C7 keeps 1.
        let t1 = [track(1, 30.2, 0.9, 1), track(2, 31.5, 0.9, 1), track(3, 0.0, 0.9, 1)];
        assert_eq!(ids(&step(&mut f, &t1, &[cam(7, 0.5, 0.8)])), vec![3, 2, 1]);
    }

    #[test]
    fn without_claims_the_first_item_keeps_the_id_and_a_stand_in_is_fresh_each_frame() {
        let mut f = fuser(FusionRule::Confidence, false);
        assert_eq!(ids(&step(&mut f, &[], &[cam(7, 0.5, 0.8)])), vec![1]); // C7 alone: 1
                                                                           // L3 (inactive) + C9: 2, not written.
        assert!(step(&mut f, &[track(3, 20.0, 0.9, 0)], &[cam(9, 20.5, 0.8)]).is_empty());
        // L3 active and apart from C9: both carry 2, neither was ever written with it, so the
        // first in output order (L3) keeps it; C7 keeps its 1 (no rival).
        let (v, tr) = traced(&mut f, &[track(3, 20.0, 0.9, 1)], &[cam(7, 0.5, 0.8), cam(9, 60.0, 0.8)]);
        assert_eq!(v, vec![2, 1, 3]);
        assert_eq!(tr.renumbered.len(), 1);
        assert_eq!((tr.renumbered[0].because, tr.renumbered[0].stand_in), (Kept::First, true));
        // Still apart: L3 keeps 2 (written last frame); C9, still bound to 2, is a new stand-in.
        let (v, tr) = traced(&mut f, &[track(3, 20.0, 0.9, 1)], &[cam(9, 60.0, 0.8)]);
        assert_eq!(v, vec![2, 4]);
        assert_eq!(tr.renumbered[0].because, Kept::LidarWritten);
    }

    #[test]
    fn a_camera_id_written_last_frame_beats_a_pair_without_a_claim() {
        let mut f = fuser(FusionRule::Confidence, false);
        // L1 (inactive) + C7: 1, not written. Then L1 is gone and C7 alone is written with 1.
        assert!(step(&mut f, &[track(1, 0.0, 0.9, 0)], &[cam(7, 0.5, 0.8)]).is_empty());
        assert_eq!(ids(&step(&mut f, &[], &[cam(7, 0.5, 0.8)])), vec![1]);
        // L1 is back in the list, active, next to C8 (unknown: it takes L1's 1); C7 is apart.
        let (v, tr) = traced(&mut f, &[track(1, 30.0, 0.9, 1)], &[cam(8, 30.5, 0.8), cam(7, 0.5, 0.8)]);
        // L1 was never written, C7 was written with 1 last frame: C7 keeps it, L1 + C8 move.
        assert_eq!(v, vec![2, 1]);
        let r = &tr.renumbered[0];
        assert_eq!((r.because, r.stand_in, r.keeper), (Kept::CameraWritten, false, Origin::Camera { camera: 7 }));
        // The pair was re-bound to its fresh ID (it has a LIDAR side).
        assert_eq!(ids(&step(&mut f, &[track(1, 30.0, 0.9, 1)], &[cam(8, 30.5, 0.8)])), vec![2]);
    }

    #[test]
    fn ids_are_unique_within_a_frame() {
        for reference in [false, true] {
            let mut f = fuser(FusionRule::Confidence, reference);
            step(&mut f, &[track(1, 0.0, 0.9, 1)], &[cam(7, 0.5, 0.8)]);
            // Both sources of common 1 are now seen apart (too far to be paired).
            let (v, tr) = traced(&mut f, &[track(1, 0.0, 0.9, 1)], &[cam(7, 50.0, 0.8)]);
            if reference {
                assert_eq!(v, vec![1, 1], "D3 reproduced");
                assert!(tr.renumbered.is_empty());
            } else {
                // The pair's written box was L1's: L1 keeps 1, C7 is a stand-in.
                assert_eq!(v, vec![1, 2]);
                assert_eq!((tr.renumbered[0].because, tr.renumbered[0].stand_in), (Kept::LidarWritten, true));
                // Without L1, C7 alone carries the object's ID again.
                assert_eq!(ids(&step(&mut f, &[], &[cam(7, 50.0, 0.8)])), vec![1]);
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

    /// One random frame: per pool slot, whether that LIDAR (camera) tracklet is present, its x
    /// (a few metres apart, so pairs form and break), activity and score.
    #[derive(Clone, Debug)]
    struct RandomFrame {
        lidar: Vec<(bool, f64, bool, f64)>,
        camera: Vec<(bool, f64, f64)>,
    }

    fn random_frames() -> impl proptest::strategy::Strategy<Value = Vec<RandomFrame>> {
        use proptest::prelude::*;
        let lidar = proptest::collection::vec((any::<bool>(), 0.0..20.0, prop::bool::weighted(0.8), 0.0..1.0), 6);
        let camera = proptest::collection::vec((any::<bool>(), 0.0..20.0, 0.0..1.0), 6);
        proptest::collection::vec((lidar, camera).prop_map(|(lidar, camera)| RandomFrame { lidar, camera }), 2..40)
    }

    proptest::proptest! {
        /// Output continuity (paper profile): a LIDAR tracklet written in consecutive frames keeps
        /// its written ID; a camera tracklet written alone in consecutive frames keeps its written
        /// ID, and a pair whose LIDAR side was not written takes the ID its camera side was written
        /// with, unless a LIDAR tracklet last written with that ID is written with it again (the
        /// camera-only item then becomes a stand-in, which the trace records) or that ID was given
        /// out after the LIDAR side was last written with the ID it still carries (then that ID is
        /// kept, and the merge says why); a renumbering takes
        /// an ID from a LIDAR tracklet last written with it only for another such tracklet; a
        /// renumbered item with a LIDAR side takes back its tracklet's last written ID exactly when
        /// no other item carries it in this frame and no other LIDAR tracklet still alive was
        /// written with it in the previous one; IDs are unique in every frame.
        #[test]
        fn written_ids_are_kept(frames in random_frames(), star: bool) {
            let mut f = Fuser::new(FusionConfig { star, ..FusionConfig::default() });
            f.start_scene(&[]);
            let (mut prev_l, mut prev_c): (HashMap<u32, u32>, HashMap<u64, u32>) = Default::default();
            let mut prev_alone: HashMap<u64, u32> = HashMap::new();
            let mut last_l: HashMap<u32, u32> = HashMap::new();
            // The frame each LIDAR tracklet was last written in, and each ID was given out in.
            let (mut last_frame, mut born): (HashMap<u32, usize>, HashMap<u32, usize>) = Default::default();
            let mut n_kept = 0;
            for (fi, fr) in frames.iter().enumerate() {
                let t1: Vec<Tracklet> = fr.lidar.iter().enumerate().filter(|(_, l)| l.0)
                    .map(|(k, &(_, x, active, c))| track(k as u32 + 1, x, c, active as u32)).collect();
                let t2: Vec<CameraBox> = fr.camera.iter().enumerate().filter(|(_, c)| c.0)
                    .map(|(k, &(_, x, s))| cam(k as u64 + 1, x, s)).collect();
                let mut trace = FusionTrace::default();
                let out = f.step(&t1, &vec![""; t1.len()], &t2, 1, Some(&mut trace));
                let mut seen = std::collections::HashSet::new();
                for b in &out {
                    proptest::prop_assert!(seen.insert(b.id), "ID {} twice", b.id);
                }
                born.extend(trace.births.iter().map(|&id| (id, fi)));
                // An ID given out after LIDAR tracklet t was last written.
                let newer = |id: u32, t: u32| last_frame.get(&t).is_some_and(|&l| born[&id] > l);
                for m in &trace.merges {
                    match m.because {
                        Kept::CameraWritten => {
                            proptest::prop_assert_eq!(prev_c.get(&m.camera), Some(&m.kept), "{}", m);
                            // Unless the LIDAR side was re-bound since its last write.
                            proptest::prop_assert!(
                                !newer(m.kept, m.track) || last_l.get(&m.track) != Some(&m.gave_way),
                                "{}",
                                m
                            );
                        }
                        Kept::CameraIdNewer => {
                            proptest::prop_assert_eq!(prev_c.get(&m.camera), Some(&m.gave_way), "{}", m);
                            proptest::prop_assert_eq!(last_l.get(&m.track), Some(&m.kept), "{}", m);
                            proptest::prop_assert!(newer(m.gave_way, m.track) && !prev_l.contains_key(&m.track), "{}", m);
                        }
                        _ => {}
                    }
                }
                // IDs a LIDAR tracklet last written with them takes back in this frame.
                let lidar_again: std::collections::HashSet<u32> = out.iter()
                    .filter_map(|b| match b.origin {
                        Origin::Lidar { track } | Origin::Fused { track, .. } => {
                            last_l.get(&track).copied().filter(|&id| id == b.id)
                        }
                        Origin::Camera { .. } => None,
                    })
                    .collect();
                let stand_ins: HashMap<u64, u32> = trace.renumbered.iter()
                    .filter(|r| r.stand_in)
                    .filter_map(|r| match r.moved { Origin::Camera { camera } => Some((camera, r.given)), _ => None })
                    .collect();
                // A renumbering takes an ID from a LIDAR tracklet last written with it only for a
                // LIDAR tracklet written with it in the previous frame, or last written with it too
                // (then the first in output order keeps it).
                for r in &trace.renumbered {
                    // An item with a LIDAR side takes back its tracklet's last written ID unless
                    // another item of the frame carries it or another LIDAR tracklet, still alive,
                    // was written with it last frame.
                    if let Some(&w) = sources(r.moved).0.and_then(|t| last_l.get(&t)) {
                        let elsewhere = out.iter().any(|b| b.id == w && b.origin != r.moved);
                        let lidar_last = prev_l.iter().any(|(&t, &id)| {
                            id == w && Some(t) != sources(r.moved).0 && t1.iter().any(|x| x.id == t)
                        });
                        proptest::prop_assert_eq!(r.restored, !elsewhere && !lidar_last, "{}", r);
                        proptest::prop_assert!(!r.restored || r.given == w, "{}", r);
                    } else {
                        proptest::prop_assert!(!r.restored, "{}", r);
                    }
                    if let Some(t) = sources(r.moved).0.filter(|t| last_l.get(t) == Some(&r.id)) {
                        let keeper = sources(r.keeper).0;
                        proptest::prop_assert!(
                            keeper.is_some_and(|k| last_l.get(&k) == Some(&r.id))
                                && (r.because != Kept::LidarWrittenBefore || prev_l.get(&t) != Some(&r.id)),
                            "L{} lost F{} to {}", t, r.id, r.keeper
                        );
                    }
                }
                for b in &out {
                    let (track, camera) = sources(b.origin);
                    if let Some(&id) = track.and_then(|t| prev_l.get(&t)) {
                        proptest::prop_assert_eq!(b.id, id, "L{:?} changed ID", track);
                        n_kept += 1;
                        continue;
                    }
                    let Some(c) = camera else { continue };
                    let written = if track.is_none() { prev_alone.get(&c) } else { prev_c.get(&c) };
                    // An ID given out after the pair's LIDAR side was last written is not taken.
                    let written = written.filter(|&&id| !track.is_some_and(|t| newer(id, t)));
                    if let Some(&id) = written {
                        if lidar_again.contains(&id) {
                            if track.is_none() {
                                proptest::prop_assert_eq!(stand_ins.get(&c), Some(&b.id), "C{} not a stand-in", c);
                            }
                        } else {
                            proptest::prop_assert_eq!(b.id, id, "C{} lost its written ID", c);
                        }
                    }
                }
                prev_l.clear();
                prev_c.clear();
                prev_alone.clear();
                for b in &out {
                    let (track, camera) = sources(b.origin);
                    if let Some(t) = track {
                        prev_l.insert(t, b.id);
                        last_l.insert(t, b.id);
                        last_frame.insert(t, fi);
                    }
                    // A stand-in ID is the camera tracklet's for one frame only.
                    if let Some(c) = camera.filter(|c| stand_ins.get(c) != Some(&b.id)) {
                        prev_c.insert(c, b.id);
                        if track.is_none() {
                            prev_alone.insert(c, b.id);
                        }
                    }
                }
            }
            // The property is about something: LIDAR tracklets written in consecutive frames occur.
            proptest::prop_assume!(n_kept > 0);
        }
    }
}
