//! One tracker run → entities under `/<run>/`: the 3D scene, per-tracklet score series, counts
//! and an event log. Consumes the tracker's step trace; knows nothing of how it was made.

use std::collections::HashMap;

use rerun::{
    Arrows3D, Boxes3D, Color, FillMode, LineStrips3D, Points3D, RecordingStream, Rgba32, Scalars, SeriesLines,
    SeriesPoints, TextLog, TextLogLevel, TimeColumn,
};

use super::layout::{class_color, class_id, id_color, score_color, Paths};
use crate::data::nuscenes::GtSample;
use crate::detections::{Class, Frame};
use crate::eval::nuscenes::{FailureKind, FrameEvent};
use crate::fusion::{CameraBox, Dropped, FusedBox, FusionTrace, Origin};
use crate::geometry::yaw_quat;
use crate::tracker::trace::{BirthReason, FrameTrace, StepKind};
use crate::tracker::OutputBox;

pub type Result<T> = std::result::Result<T, rerun::RecordingStreamError>;

/// What the recorder needs of one frame.
pub struct FrameView<'a> {
    /// Index on the `frame` timeline.
    pub frame_index: i64,
    /// Sample time in seconds (the `time` timeline).
    pub timestamp: f64,
    pub scene_index: u32,
    pub scene: &'a str,
    pub frame: &'a Frame,
    pub trace: &'a FrameTrace,
    pub out: &'a [OutputBox],
    pub ego: Option<[f64; 3]>,
    pub gt: Option<&'a GtSample>,
    pub events: Option<&'a [FrameEvent]>,
    /// The late-fusion step, when fusion is on.
    pub fusion: Option<FusionView<'a>>,
}

/// What the recorder needs of one frame's fusion step.
pub struct FusionView<'a> {
    pub cams: &'a [CameraBox],
    pub trace: &'a FusionTrace,
    pub fused: &'a [FusedBox],
}

/// Colours of the two modalities in the fusion view.
const LIDAR_COLOR: (u8, u8, u8) = (0, 190, 255);
const CAMERA_COLOR: (u8, u8, u8) = (255, 120, 0);

#[derive(Default)]
struct Series {
    frames: Vec<i64>,
    times: Vec<f64>,
    c: Vec<f64>,
    c_hat: (Vec<i64>, Vec<f64>, Vec<f64>),
    s: (Vec<i64>, Vec<f64>, Vec<f64>),
    hits: u32,
}

/// Per-frame counts, emitted as columns at the end.
#[derive(Default)]
struct Stats {
    frames: Vec<i64>,
    times: Vec<f64>,
    values: Vec<(&'static str, Vec<f64>)>,
}

impl Stats {
    fn push(&mut self, f: i64, t: f64, vals: &[(&'static str, f64)]) {
        self.frames.push(f);
        self.times.push(t);
        for &(name, v) in vals {
            match self.values.iter_mut().find(|(n, _)| *n == name) {
                Some((_, col)) => col.push(v),
                None => {
                    // A series that starts late gets NaN for the frames before.
                    let mut col = vec![f64::NAN; self.frames.len() - 1];
                    col.push(v);
                    self.values.push((name, col));
                }
            }
        }
    }
}

/// Records one run. Call [`RunRecorder::frame`] per frame, then [`RunRecorder::finish`].
pub struct RunRecorder {
    pub paths: Paths,
    scene_index: Option<u32>,
    scene: String,
    origin: [f64; 3],
    series: HashMap<u32, Series>,
    /// Fused-score series by common ID.
    fused_series: HashMap<u32, Series>,
    written: HashMap<u32, bool>,
    stats: Stats,
    /// Event log rows: frame, time, text, level.
    events: (Vec<i64>, Vec<f64>, Vec<String>, Vec<&'static str>),
    /// Tracklets with a score series, and those skipped (single-frame tracklets, or over the cap).
    pub series_written: usize,
    pub series_skipped: usize,
    pub max_series: usize,
    /// Scene origins (subtracted from global coordinates, which f32 resolves only to ~1e-4 m).
    pub origins: Vec<(String, [f64; 3])>,
}

fn rel(p: [f64; 3], o: [f64; 3]) -> [f32; 3] {
    [(p[0] - o[0]) as f32, (p[1] - o[1]) as f32, (p[2] - o[2]) as f32]
}

fn quat(q: [f64; 4]) -> rerun::Quaternion {
    rerun::Quaternion::from_xyzw([q[1] as f32, q[2] as f32, q[3] as f32, q[0] as f32])
}

/// nuScenes [w, l, h] → Rerun half sizes along the box axes (length along x).
fn half(s: [f64; 3]) -> [f32; 3] {
    [(s[1] / 2.0) as f32, (s[0] / 2.0) as f32, (s[2] / 2.0) as f32]
}

fn birth_text(r: BirthReason) -> &'static str {
    match r {
        BirthReason::NoTracklets => "no tracklets to match",
        BirthReason::NoCandidate => "no tracklet of its class in the gate",
        BirthReason::CandidatesTaken => "every tracklet in its gate was taken",
    }
}

impl RunRecorder {
    pub fn new(run: &str, max_series: usize) -> Self {
        RunRecorder {
            paths: Paths::new(run),
            scene_index: None,
            scene: String::new(),
            origin: [0.0; 3],
            series: HashMap::new(),
            fused_series: HashMap::new(),
            written: HashMap::new(),
            stats: Stats::default(),
            events: Default::default(),
            series_written: 0,
            series_skipped: 0,
            max_series,
            origins: Vec::new(),
        }
    }

    /// The camera the boxes were annotated in (KITTI's image 2), as a frustum at the sensor:
    /// `p` is its 3×4 projection matrix (rectified camera coordinates to pixels), the image
    /// `width × height`. Logged at the current time, so each scene can have its own.
    pub fn camera(&self, rec: &RecordingStream, p: &[f64; 12], width: f64, height: f64) -> Result<()> {
        // The tracker frame is x forward, y left, z up at the sensor: the camera's axes as
        // Rerun names them (FLU), so no transform is needed.
        rec.log(
            self.paths.world_item("camera"),
            &rerun::Pinhole::from_focal_length_and_resolution(
                [p[0] as f32, p[5] as f32],
                [width as f32, height as f32],
            )
            .with_principal_point([p[2] as f32, p[6] as f32])
            .with_camera_xyz(rerun::components::ViewCoordinates::FLU)
            .with_image_plane_distance(8.0),
        )
    }

    /// Static parts of the run: coordinate system and class annotation context.
    pub fn begin(&self, rec: &RecordingStream) -> Result<()> {
        rec.log_static(self.paths.world(), &rerun::ViewCoordinates::RIGHT_HAND_Z_UP())?;
        let ctx = rerun::AnnotationContext::new(Class::ALL.map(|c| (class_id(c), c.name(), class_color(c))));
        rec.log_static(self.paths.world(), &ctx)?;
        for (name, color) in [
            ("tracklets", Rgba32::from_rgb(80, 200, 120)),
            ("active", Rgba32::from_rgb(40, 140, 255)),
            ("detections", Rgba32::from_rgb(160, 160, 160)),
            ("matches", Rgba32::from_rgb(255, 200, 0)),
            ("births", Rgba32::from_rgb(0, 200, 255)),
            ("deaths", Rgba32::from_rgb(255, 80, 80)),
            ("fp", Rgba32::from_rgb(255, 0, 160)),
            ("fn", Rgba32::from_rgb(255, 140, 0)),
            ("ids", Rgba32::from_rgb(200, 0, 255)),
            ("fused", Rgba32::from_rgb(255, 255, 255)),
            ("cross-modal pairs", Rgba32::from_rgb(255, 230, 0)),
        ] {
            rec.log_static(self.paths.stat(name), &SeriesLines::new().with_names([name]).with_colors([color]))?;
        }
        Ok(())
    }

    /// The origin subtracted from global coordinates in the current frame.
    pub fn origin(&self) -> [f64; 3] {
        self.origin
    }

    fn start_scene(&mut self, rec: &RecordingStream, v: &FrameView) -> Result<()> {
        self.finish_scene(rec)?;
        let mut ev: Vec<(String, &'static str)> = Vec::new();
        self.scene_index = Some(v.scene_index);
        self.scene = v.scene.to_string();
        self.origin = v.ego.or_else(|| v.frame.detections.first().map(|d| d.geom.translation)).unwrap_or([0.0; 3]);
        self.origin[2] = 0.0;
        if v.ego.is_none() {
            self.origins.push((self.scene.clone(), self.origin));
        }
        ev.push((
            format!("scene {} starts (origin {:.1}, {:.1})", v.scene, self.origin[0], self.origin[1]),
            TextLogLevel::INFO,
        ));
        self.push_events(v, ev);
        Ok(())
    }

    /// Logs one frame. The caller has set the stream's `frame` and `time` timelines.
    pub fn frame(&mut self, rec: &RecordingStream, v: &FrameView) -> Result<()> {
        if self.scene_index != Some(v.scene_index) {
            self.start_scene(rec, v)?;
        }
        // Event texts of this frame; sent as columns at the end (one log call per event would
        // cost more than the tracking itself on a large run).
        let mut ev: Vec<(String, &'static str)> = Vec::new();
        // With ego poses the view is centred on the ego vehicle every frame (what moves around it
        // is what a perception engineer looks at); otherwise on the scene's origin.
        if let Some(e) = v.ego {
            self.origin = [e[0], e[1], 0.0];
        }
        let o = self.origin;
        let p = &self.paths;
        let dets = &v.frame.detections;

        // Detections: wireframes coloured by score.
        rec.log(
            p.world_item("detections"),
            &Boxes3D::from_centers_and_half_sizes(
                dets.iter().map(|d| rel(d.geom.translation, o)),
                dets.iter().map(|d| half(d.geom.size)),
            )
            .with_quaternions(dets.iter().map(|d| quat(d.geom.rotation)))
            .with_colors(dets.iter().map(|d| Color::from(score_color(d.score))))
            .with_class_ids(dets.iter().map(|d| class_id(d.class)))
            .with_labels(dets.iter().map(|d| format!("{} s={:.2}", d.class, d.score)))
            .with_show_labels(false)
            .with_radii([0.03])
            .with_fill_mode(FillMode::MajorWireframe),
        )?;

        // Written tracklets: the boxes the tracker outputs (stale while coasting), colour per id.
        let si = v.scene_index;
        rec.log(
            p.world_item("tracklets"),
            &Boxes3D::from_centers_and_half_sizes(
                v.out.iter().map(|b| rel(b.geom.translation, o)),
                v.out.iter().map(|b| half(b.geom.size)),
            )
            .with_quaternions(v.out.iter().map(|b| quat(b.geom.rotation)))
            .with_colors(v.out.iter().map(|b| Color::from(id_color(si, b.id))))
            .with_labels(v.out.iter().map(|b| format!("{} c={:.2}", b.id, b.score)))
            .with_show_labels(true)
            .with_class_ids(v.out.iter().map(|b| class_id(b.class)))
            .with_fill_mode(FillMode::Solid),
        )?;
        // Alive but not written (inactive, or internal classes): dimmed, at their internal position.
        let inactive: Vec<_> = v.trace.alive().filter(|s| !s.output).collect();
        rec.log(
            p.world_item("inactive"),
            &Boxes3D::from_centers_and_half_sizes(
                inactive.iter().map(|s| rel(s.center, o)),
                inactive.iter().map(|s| half(s.size)),
            )
            .with_quaternions(inactive.iter().map(|s| quat(yaw_quat(s.yaw))))
            .with_colors(inactive.iter().map(|s| {
                let [r, g, b, _] = id_color(si, s.id).to_array();
                Color::from(Rgba32::from_unmultiplied_rgba(r / 2 + 60, g / 2 + 60, b / 2 + 60, 140))
            }))
            .with_labels(inactive.iter().map(|s| format!("{} c={:.2} inactive", s.id, s.c_new)))
            .with_show_labels(false)
            .with_radii([0.02])
            .with_fill_mode(FillMode::MajorWireframe),
        )?;
        // Where each existing tracklet was predicted before association.
        let predicted: Vec<_> = v.trace.tracklets.iter().filter_map(|s| s.predicted.map(|q| (s, q))).collect();
        rec.log(
            p.world_item("predicted"),
            &Points3D::new(predicted.iter().map(|(s, q)| rel([q[0], q[1], s.center[2]], o)))
                .with_colors(predicted.iter().map(|(s, _)| Color::from(id_color(si, s.id))))
                .with_labels(predicted.iter().map(|(s, _)| format!("T{} predicted", s.id)))
                .with_show_labels(false)
                .with_radii([0.15]),
        )?;
        rec.log(
            p.world_item("velocities"),
            &Arrows3D::from_vectors(
                v.out.iter().map(|b| [(b.geom.velocity[0] * 0.5) as f32, (b.geom.velocity[1] * 0.5) as f32, 0.0]),
            )
            .with_origins(v.out.iter().map(|b| rel(b.geom.translation, o)))
            .with_colors(v.out.iter().map(|b| Color::from(id_color(si, b.id)))),
        )?;
        // Match lines: detection → the tracklet's predicted position, labelled with the cost.
        let matches: Vec<_> = v
            .trace
            .tracklets
            .iter()
            .filter_map(|s| match s.kind {
                StepKind::Matched { det, cost } => Some((s, det as usize, cost)),
                _ => None,
            })
            .collect();
        rec.log(
            p.world_item("matches"),
            &LineStrips3D::new(matches.iter().map(|(s, det, _)| {
                let q = s.predicted.unwrap_or([s.center[0], s.center[1]]);
                vec![rel(dets[*det].geom.translation, o), rel([q[0], q[1], dets[*det].geom.translation[2]], o)]
            }))
            .with_labels(matches.iter().map(|(s, _, cost)| format!("T{} {:.2}", s.id, cost)))
            .with_show_labels(false)
            .with_colors([Color::from_rgb(255, 200, 0)])
            .with_radii([0.05]),
        )?;
        let births: Vec<_> = v.trace.births().collect();
        rec.log(
            p.world_item("births"),
            &Points3D::new(births.iter().map(|s| rel(s.center, o)))
                .with_labels(births.iter().map(|s| format!("T{} born", s.id)))
                .with_show_labels(false)
                .with_colors([Color::from_rgb(0, 200, 255)])
                .with_radii([0.35]),
        )?;
        let deaths: Vec<_> = v.trace.deaths().collect();
        rec.log(
            p.world_item("deaths"),
            &Points3D::new(deaths.iter().map(|s| rel(s.center, o)))
                .with_labels(deaths.iter().map(|s| match s.kind {
                    StepKind::Died { reason, .. } => format!("T{} died: {}", s.id, reason.describe()),
                    _ => String::new(),
                }))
                .with_show_labels(false)
                .with_colors([Color::from_rgb(255, 60, 60)])
                .with_radii([0.35]),
        )?;
        if let Some(e) = v.ego {
            rec.log(
                p.world_item("ego"),
                &Points3D::new([rel([e[0], e[1], 1.0], o)])
                    .with_labels(["ego"])
                    .with_radii([0.8])
                    .with_colors([Color::from_rgb(255, 255, 255)]),
            )?;
        }
        if let Some(gt) = v.gt {
            rec.log(
                p.world_item("gt"),
                &Boxes3D::from_centers_and_half_sizes(
                    gt.boxes.iter().map(|b| rel(b.translation, o)),
                    gt.boxes.iter().map(|b| half(b.size)),
                )
                .with_quaternions(gt.boxes.iter().map(|b| quat(b.rotation)))
                .with_labels(
                    gt.boxes.iter().map(|b| format!("GT {} {}", b.class, &b.instance[..b.instance.len().min(6)])),
                )
                .with_show_labels(false)
                .with_colors([Color::from_rgb(235, 235, 235)])
                .with_radii([0.015])
                .with_fill_mode(FillMode::MajorWireframe),
            )?;
        }
        let mut n_fp = 0.0;
        let mut n_fn = 0.0;
        let mut n_ids = 0.0;
        if let Some(fev) = v.events {
            for (kind, name) in [(FailureKind::Fp, "fp"), (FailureKind::Fn, "fn"), (FailureKind::IdSwitch, "ids")] {
                let sel: Vec<&FrameEvent> = fev.iter().filter(|e| e.kind == kind).collect();
                let pos = |e: &FrameEvent| {
                    e.pred
                        .as_ref()
                        .filter(|_| kind == FailureKind::Fp)
                        .or(e.gt.as_ref())
                        .map(|x| x.1)
                        .unwrap_or([0.0, 0.0])
                };
                let label = |e: &FrameEvent| match kind {
                    FailureKind::Fp => format!("FP T{}", e.pred.as_ref().map_or("?", |x| x.0.as_str())),
                    FailureKind::Fn => {
                        format!("FN {} {}", e.class, e.gt.as_ref().map_or("", |x| &x.0[..x.0.len().min(6)]))
                    }
                    _ => format!(
                        "IDS T{} → T{}",
                        e.previous_pred.as_deref().unwrap_or("?"),
                        e.pred.as_ref().map_or("?", |x| x.0.as_str())
                    ),
                };
                let color = match kind {
                    FailureKind::Fp => Color::from_rgb(255, 0, 160),
                    FailureKind::Fn => Color::from_rgb(255, 140, 0),
                    _ => Color::from_rgb(200, 0, 255),
                };
                rec.log(
                    p.world_item(&format!("eval/{name}")),
                    &Points3D::new(sel.iter().map(|e| rel([pos(e)[0], pos(e)[1], 2.0], o)))
                        .with_labels(sel.iter().map(|e| label(e)))
                        .with_show_labels(kind == FailureKind::IdSwitch)
                        .with_colors([color])
                        .with_radii([0.45]),
                )?;
                match kind {
                    FailureKind::Fp => n_fp = sel.len() as f64,
                    FailureKind::Fn => n_fn = sel.len() as f64,
                    _ => {
                        n_ids = sel.len() as f64;
                        for e in sel {
                            ev.push(((format!("ID switch: {}", label(e))).to_string(), TextLogLevel::WARN));
                        }
                    }
                }
            }
        }

        // Events: births, output changes, deaths.
        if v.trace.wiped {
            ev.push((("empty frame: every tracklet dropped (IDs keep counting)").to_string(), TextLogLevel::WARN));
        }
        for s in &v.trace.tracklets {
            match s.kind {
                StepKind::Born { reason, .. } => {
                    ev.push((
                        (format!(
                            "T{} born ({}): {} s={:.2}{}",
                            s.id,
                            birth_text(reason),
                            s.class,
                            s.s.unwrap_or(f64::NAN),
                            if s.output {
                                ", written"
                            } else if !s.class.is_tracking() {
                                " (internal class, never written)"
                            } else {
                                ", not written yet"
                            }
                        ))
                        .to_string(),
                        TextLogLevel::DEBUG,
                    ));
                }
                StepKind::Died { reason, .. } => {
                    ev.push((
                        (format!(
                            "T{} died: {} (c after decay {:.3}, age {})",
                            s.id,
                            reason.describe(),
                            s.c_new,
                            s.age
                        ))
                        .to_string(),
                        TextLogLevel::WARN,
                    ));
                }
                _ => {
                    let was = self.written.get(&s.id).copied().unwrap_or(false);
                    if was != s.output {
                        let text = if s.output {
                            format!("T{} written again (active {} ≥ min-hits)", s.id, s.active_after)
                        } else {
                            format!("T{} no longer written (active {}, c={:.3})", s.id, s.active_after, s.c_new)
                        };
                        ev.push(((text).to_string(), TextLogLevel::INFO));
                    }
                }
            }
        }
        self.written.clear();
        for s in v.trace.alive() {
            self.written.insert(s.id, s.output);
        }

        // Score series, buffered per tracklet and sent as columns when it ends.
        let (f, t) = (v.frame_index, v.timestamp);
        for s in &v.trace.tracklets {
            let e = self.series.entry(s.id).or_default();
            e.hits = e.hits.max(s.hits);
            if let Some(ch) = s.c_hat {
                e.c_hat.0.push(f);
                e.c_hat.1.push(t);
                e.c_hat.2.push(ch);
            }
            if let Some(sv) = s.s {
                e.s.0.push(f);
                e.s.1.push(t);
                e.s.2.push(sv);
            }
            if !s.is_death() {
                e.frames.push(f);
                e.times.push(t);
                e.c.push(s.c_new);
            }
        }
        for s in &deaths {
            self.emit_series(rec, s.id)?;
        }

        let mut fusion_counts = Vec::new();
        if let Some(fv) = &v.fusion {
            self.fusion_frame(rec, v, fv, &mut ev)?;
            fusion_counts = vec![("fused", fv.fused.len() as f64), ("cross-modal pairs", fv.trace.pairs.len() as f64)];
        }
        let mut counts = vec![
            ("tracklets", v.trace.alive().count() as f64),
            ("active", v.out.len() as f64),
            ("detections", dets.len() as f64),
            ("matches", v.trace.matches as f64),
            ("births", births.len() as f64),
            ("deaths", deaths.len() as f64 + v.trace.scene_reset_ids.len() as f64),
        ];
        if v.events.is_some() {
            counts.extend([("fp", n_fp), ("fn", n_fn), ("ids", n_ids)]);
        }
        counts.extend(fusion_counts);
        self.stats.push(f, t, &counts);
        self.push_events(v, ev);
        Ok(())
    }

    /// The fusion step: both modalities' tracklets in their colours, cross-modal pair lines, the
    /// fused output, fused-score series and fusion births, ends, merges and renumberings.
    fn fusion_frame(
        &mut self,
        rec: &RecordingStream,
        v: &FrameView,
        fv: &FusionView,
        ev: &mut Vec<(String, &'static str)>,
    ) -> Result<()> {
        let o = self.origin;
        let p = &self.paths;
        let si = v.scene_index;
        let (lr, lg, lb) = LIDAR_COLOR;
        let (cr, cg, cb) = CAMERA_COLOR;
        let lidar: Vec<_> = fv.trace.items.iter().filter(|i| !matches!(i.origin, Origin::Camera { .. })).collect();
        rec.log(
            p.world_item("fusion/lidar"),
            &Boxes3D::from_centers_and_half_sizes(
                lidar.iter().map(|i| rel([i.xy[0], i.xy[1], i.geom.translation[2]], o)),
                lidar.iter().map(|i| half(i.geom.size)),
            )
            .with_quaternions(lidar.iter().map(|i| quat(i.geom.rotation)))
            .with_labels(lidar.iter().map(|i| match i.origin {
                Origin::Fused { track, camera } => format!("L{track}+C{camera} fs={:.2}", i.score),
                Origin::Lidar { track } => format!("L{track} fs={:.2}", i.score),
                Origin::Camera { .. } => String::new(),
            }))
            .with_show_labels(false)
            .with_colors([Color::from_rgb(lr, lg, lb)])
            .with_radii([0.03])
            .with_fill_mode(FillMode::MajorWireframe),
        )?;
        rec.log(
            p.world_item("fusion/camera"),
            &Boxes3D::from_centers_and_half_sizes(
                fv.cams.iter().map(|c| rel(c.geom.translation, o)),
                fv.cams.iter().map(|c| half(c.geom.size)),
            )
            .with_quaternions(fv.cams.iter().map(|c| quat(c.geom.rotation)))
            .with_labels(fv.cams.iter().map(|c| format!("C{} s={:.2}", c.id, c.score)))
            .with_show_labels(false)
            .with_colors([Color::from_rgb(cr, cg, cb)])
            .with_radii([0.03])
            .with_fill_mode(FillMode::MajorWireframe),
        )?;
        let pairs = &fv.trace.pairs;
        rec.log(
            p.world_item("fusion/pairs"),
            &LineStrips3D::new(pairs.iter().map(|q| {
                vec![rel([q.track_xy[0], q.track_xy[1], 1.0], o), rel([q.camera_xy[0], q.camera_xy[1], 1.0], o)]
            }))
            .with_labels(
                pairs.iter().map(|q| format!("L{}–C{} {:.2} m ≤ {:.2}", q.track, q.camera, q.distance, q.gate)),
            )
            .with_show_labels(false)
            .with_colors([Color::from_rgb(255, 230, 0)])
            .with_radii([0.06]),
        )?;
        rec.log(
            p.world_item("fusion/fused"),
            &Boxes3D::from_centers_and_half_sizes(
                fv.fused.iter().map(|b| rel(b.geom.translation, o)),
                fv.fused.iter().map(|b| half(b.geom.size)),
            )
            .with_quaternions(fv.fused.iter().map(|b| quat(b.geom.rotation)))
            .with_colors(fv.fused.iter().map(|b| Color::from(id_color(si, b.id))))
            .with_labels(fv.fused.iter().map(|b| {
                let from = match b.origin {
                    Origin::Fused { .. } => "L+C",
                    Origin::Lidar { .. } => "L",
                    Origin::Camera { .. } => "C",
                };
                format!("F{} {from} fs={:.2}", b.id, b.score)
            }))
            .with_show_labels(true)
            .with_class_ids(fv.fused.iter().map(|b| class_id(b.class)))
            .with_fill_mode(FillMode::Solid),
        )?;
        for &id in &fv.trace.births {
            if let Some(it) = fv.trace.items.iter().find(|i| i.id == Some(id)) {
                ev.push((format!("F{id} born from {} (fs={:.3})", it.origin, it.score), TextLogLevel::DEBUG));
            } else {
                ev.push((format!("F{id} born"), TextLogLevel::DEBUG));
            }
        }
        for m in &fv.trace.merges {
            ev.push((m.to_string(), TextLogLevel::INFO));
        }
        for r in &fv.trace.renumbered {
            ev.push((r.to_string(), TextLogLevel::WARN));
        }
        for &id in &fv.trace.ended {
            ev.push((format!("F{id} no longer written"), TextLogLevel::INFO));
        }
        for it in &fv.trace.items {
            if it.dropped == Some(Dropped::Inactive) && matches!(it.origin, Origin::Fused { .. }) {
                ev.push((
                    format!("{} matched but dropped: the LIDAR tracklet is inactive (min-hits)", it.origin),
                    TextLogLevel::DEBUG,
                ));
            }
        }
        let (f, t) = (v.frame_index, v.timestamp);
        for b in fv.fused {
            let e = self.fused_series.entry(b.id).or_default();
            e.frames.push(f);
            e.times.push(t);
            e.c.push(b.score);
            e.hits += 1;
        }
        for &id in &fv.trace.ended {
            self.emit_fused_series(rec, id)?;
        }
        Ok(())
    }

    fn emit_fused_series(&mut self, rec: &RecordingStream, id: u32) -> Result<()> {
        let Some(s) = self.fused_series.remove(&id) else { return Ok(()) };
        if s.hits < 2 || self.series_written >= self.max_series {
            self.series_skipped += 1;
            return Ok(());
        }
        self.series_written += 1;
        let path = self.paths.fused_score(&self.scene, id);
        let color = id_color(self.scene_index.unwrap_or(0), id);
        rec.log_static(
            path.clone(),
            &SeriesLines::new().with_names([format!("F{id} fused")]).with_colors([color]).with_widths([2.5]),
        )?;
        rec.send_columns(
            path,
            [
                TimeColumn::new_sequence("frame", s.frames.iter().copied()),
                TimeColumn::new_timestamp_secs_since_epoch("time", s.times.iter().copied()),
            ],
            Scalars::new(s.c).columns_of_unit_batches()?,
        )?;
        Ok(())
    }

    fn push_events(&mut self, v: &FrameView, ev: Vec<(String, &'static str)>) {
        for (text, level) in ev {
            self.events.0.push(v.frame_index);
            self.events.1.push(v.timestamp);
            self.events.2.push(text);
            self.events.3.push(level);
        }
    }

    fn emit_series(&mut self, rec: &RecordingStream, id: u32) -> Result<()> {
        let Some(s) = self.series.remove(&id) else { return Ok(()) };
        // Tracklets never matched after their birth have one point: the 3D label says it all.
        if s.hits < 2 || s.frames.is_empty() {
            self.series_skipped += 1;
            return Ok(());
        }
        if self.series_written >= self.max_series {
            self.series_skipped += 1;
            return Ok(());
        }
        self.series_written += 1;
        let path = self.paths.score(&self.scene, id);
        let color = id_color(self.scene_index.unwrap_or(0), id);
        rec.log_static(
            path.clone(),
            &SeriesLines::new().with_names([format!("T{id} c")]).with_colors([color]).with_widths([2.0]),
        )?;
        let cols = |fr: &[i64], tm: &[f64]| {
            [
                TimeColumn::new_sequence("frame", fr.iter().copied()),
                TimeColumn::new_timestamp_secs_since_epoch("time", tm.iter().copied()),
            ]
        };
        rec.send_columns(path.clone(), cols(&s.frames, &s.times), Scalars::new(s.c).columns_of_unit_batches()?)?;
        if !s.c_hat.0.is_empty() {
            let ph = format!("{path}/c_hat");
            rec.log_static(
                ph.clone(),
                &SeriesLines::new().with_names([format!("T{id} ĉ")]).with_colors([color]).with_widths([0.7]),
            )?;
            rec.send_columns(ph, cols(&s.c_hat.0, &s.c_hat.1), Scalars::new(s.c_hat.2).columns_of_unit_batches()?)?;
        }
        if !s.s.0.is_empty() {
            let ps = format!("{path}/s");
            rec.log_static(
                ps.clone(),
                &SeriesPoints::new().with_names([format!("T{id} s")]).with_colors([color]).with_marker_sizes([3.0]),
            )?;
            rec.send_columns(ps, cols(&s.s.0, &s.s.1), Scalars::new(s.s.2).columns_of_unit_batches()?)?;
        }
        Ok(())
    }

    /// Emits the series of the tracklets still alive at the end of a scene.
    pub fn finish_scene(&mut self, rec: &RecordingStream) -> Result<()> {
        let mut ids: Vec<u32> = self.series.keys().copied().collect();
        ids.sort_unstable();
        for id in ids {
            self.emit_series(rec, id)?;
        }
        let mut ids: Vec<u32> = self.fused_series.keys().copied().collect();
        ids.sort_unstable();
        for id in ids {
            self.emit_fused_series(rec, id)?;
        }
        self.written.clear();
        Ok(())
    }

    /// Ends the run: remaining series, the event log and the per-frame counts.
    pub fn finish(&mut self, rec: &RecordingStream) -> Result<()> {
        self.finish_scene(rec)?;
        let (frames, times, texts, levels) = std::mem::take(&mut self.events);
        if !frames.is_empty() {
            rec.send_columns(
                self.paths.events(),
                [TimeColumn::new_sequence("frame", frames), TimeColumn::new_timestamp_secs_since_epoch("time", times)],
                TextLog::update_fields().with_many_text(texts).with_many_level(levels).columns_of_unit_batches()?,
            )?;
        }
        let st = std::mem::take(&mut self.stats);
        for (name, vals) in st.values {
            let mut vals = vals;
            vals.resize(st.frames.len(), f64::NAN);
            rec.send_columns(
                self.paths.stat(name),
                [
                    TimeColumn::new_sequence("frame", st.frames.iter().copied()),
                    TimeColumn::new_timestamp_secs_since_epoch("time", st.times.iter().copied()),
                ],
                Scalars::new(vals).columns_of_unit_batches()?,
            )?;
        }
        Ok(())
    }
}
