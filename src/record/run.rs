//! One tracker run → entities under `/<run>/`: the 3D scene, per-tracklet score series, counts,
//! an event log and a failure log. Consumes the tracker's step trace; knows nothing of how it was
//! made. One `log_*` function per entity kind; every 3D instance carries its fields (a
//! `cbmot.*` archetype beside the geometry), so that clicking it shows the state.

use std::collections::{BTreeMap, HashMap, HashSet};

use rerun::{
    AsComponents, Color, FillMode, LineStrips3D, RecordingStream, Rgba32, Scalars, SeriesLines, SeriesPoints, TextLog,
    TextLogLevel, TimeColumn,
};

use super::fields::{arrows, batch, boxes, lines, points, put, texts, Classed, Colored, Fields, Labelled, TextColumn};
use super::layout::{class_color, class_id, id_color, inactive_color, palette, score_color, ClassNames, Paths};
use super::view::{Ego, View};
use crate::data::nuscenes::GtSample;
use crate::detections::{Class, Frame};
use crate::eval::nuscenes::{FailureKind, FrameEvent};
use crate::fusion::{CameraBox, Dropped, FusedBox, FusionTrace, Origin};
use crate::geometry::yaw_quat;
use crate::tracker::trace::{BirthReason, FrameTrace, StepKind, TrackletStep};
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
    /// Where the ego is (nuScenes, Waymo): the 3D view is centred on it.
    pub ego: Option<Ego>,
    pub gt: Option<&'a GtSample>,
    pub events: Option<&'a [FrameEvent]>,
    /// The late-fusion step, when fusion is on.
    pub fusion: Option<FusionView<'a>>,
    /// The key-frame LIDAR sweep's points (global frame), when the input has them: each box
    /// carries the number inside it.
    pub lidar: Option<&'a [[f64; 4]]>,
}

/// What the recorder needs of one frame's fusion step.
pub struct FusionView<'a> {
    pub cams: &'a [CameraBox],
    pub trace: &'a FusionTrace,
    pub fused: &'a [FusedBox],
}

/// The failure kinds a user goes through (true positives and fragmentations are not listed).
pub const LISTED_FAILURES: [FailureKind; 3] = [FailureKind::IdSwitch, FailureKind::Fp, FailureKind::Fn];

/// One tracklet's buffered score series.
#[derive(Default)]
struct Series {
    class: Option<Class>,
    frames: Vec<i64>,
    times: Vec<f64>,
    c: Vec<f64>,
    c_hat: (Vec<i64>, Vec<f64>, Vec<f64>),
    s: (Vec<i64>, Vec<f64>, Vec<f64>),
    /// The written box's score, at the frames it is written.
    written: Vec<(i64, f64, f64)>,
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

/// Text rows of a log entity, sent as columns at the end (one log call per row would cost
/// more than the tracking itself on a large run).
#[derive(Default)]
struct Rows {
    frames: Vec<i64>,
    times: Vec<f64>,
    texts: TextColumn,
    levels: TextColumn,
}

impl Rows {
    fn push(&mut self, f: i64, t: f64, text: &str, level: &'static str) {
        self.frames.push(f);
        self.times.push(t);
        self.texts.push(text);
        self.levels.push(level);
    }

    fn send(self, rec: &RecordingStream, path: String) -> Result<()> {
        if self.frames.is_empty() {
            return Ok(());
        }
        let mut log = TextLog::update_fields();
        log.text = batch(self.texts, TextLog::descriptor_text());
        log.level = batch(self.levels, TextLog::descriptor_level());
        rec.send_columns(
            path,
            [
                TimeColumn::new_sequence("frame", self.frames),
                TimeColumn::new_timestamp_secs_since_epoch("time", self.times),
            ],
            log.columns_of_unit_batches()?,
        )
    }
}

/// The tracklets to lead the eye to: their series always written, their boxes highlighted.
#[derive(Clone, Debug, Default)]
pub struct FocusSet {
    /// Tracklet ids in focus (in every recorded scene).
    pub ids: HashSet<u32>,
    /// With fusion: common IDs in focus (a fused box is in focus by its ID or its LIDAR tracklet).
    pub fused: HashSet<u32>,
}

impl FocusSet {
    fn is_empty(&self) -> bool {
        self.ids.is_empty() && self.fused.is_empty()
    }
}

/// The most score series of their own (one entity each) a recording may hold, over its runs
/// and focus. Rerun 0.36's file footer lists every entity's components, and with 8500–9000
/// series it has more flatbuffer tables than the reader's verifier allows: `rerun rrd verify`
/// fails with "TooManyTables" and the viewer cannot read the footer (measured here: 8000
/// series verify, 9000 fail, also as 2 × 4500 in a `compare`; issue 28, class 7).
pub const MAX_SERIES_PER_RECORDING: usize = 5000;

/// Checks that `runs` runs of at most `max_series` series each, plus `focus` tracklets per run
/// (whose series are always written), stay within [`MAX_SERIES_PER_RECORDING`].
pub fn series_budget(runs: usize, max_series: usize, focus: usize) -> std::result::Result<(), String> {
    let total = runs.saturating_mul(max_series.saturating_add(focus));
    if total <= MAX_SERIES_PER_RECORDING {
        return Ok(());
    }
    let what = match (runs, focus) {
        (1, 0) => format!("--max-series {max_series}"),
        (1, _) => format!("--max-series {max_series} and a focus of {focus} tracklets"),
        (_, 0) => format!("--max-series {max_series} for each of {runs} runs"),
        _ => format!("--max-series {max_series} and a focus of {focus} tracklets, for each of {runs} runs"),
    };
    Err(format!(
        "{what}: {total} score series, more than the {MAX_SERIES_PER_RECORDING} a recording can hold (the viewer \
         cannot read a recording with about 8500 or more); lower --max-series, or focus on fewer"
    ))
}

/// Records one run. Call [`RunRecorder::frame`] per frame, then [`RunRecorder::finish`].
pub struct RunRecorder {
    pub paths: Paths,
    scene_index: Option<u32>,
    scene: String,
    /// The current frame's world → recording transform.
    view: View,
    series: HashMap<u32, Series>,
    /// Fused-score series by common ID.
    fused_series: HashMap<u32, Series>,
    /// Scores of written tracklets without their own series, per class and frame.
    short: BTreeMap<(Class, i64), (f64, Vec<f64>)>,
    written: HashMap<u32, bool>,
    /// Consecutive misses per tracklet (the trace has age and hits only).
    misses: HashMap<u32, u32>,
    /// Past written positions of the focused tracklets (this scene).
    trails: BTreeMap<u32, Vec<[f64; 3]>>,
    /// With fusion the failure events name common IDs: the LIDAR tracklet behind each common ID
    /// written this frame, and behind each one's latest earlier write in the scene.
    fused_now: HashMap<u32, Option<u32>>,
    fused_before: HashMap<u32, Option<u32>>,
    /// The scene `fused_before` is of (it also learns from frames stepped but not recorded).
    fused_scene: Option<u32>,
    stats: Stats,
    events: Rows,
    failures: Rows,
    focus_events: Rows,
    pub focus: FocusSet,
    /// (scene index, tracklet id) of tracklets involved in a listed failure.
    pub failure_ids: HashSet<(u32, u32)>,
    /// Per class: the score threshold of the failure events, for the failure log.
    pub thresholds: Vec<(Class, f64)>,
    /// Per class: the association gate's radius, for the classes whose metric is a centre
    /// distance (an overlap gate has no radius); drawn around each focused prediction.
    pub gates: Vec<(Class, f64)>,
    /// The run replays a results file: no matches, births or deaths to count (unknown, not 0).
    pub replays_results: bool,
    /// The results come with their tracker's decisions (a decisions file): its matches,
    /// births and deaths are drawn and counted.
    pub decided: bool,
    /// How the classes are named in labels, logs and fields (Waymo's types on Waymo input).
    pub class_names: ClassNames,
    /// Tracklets with a score series of their own, and those whose scores went to the per-class
    /// series (never matched after birth, or over the cap).
    pub series_written: usize,
    pub series_skipped: usize,
    pub max_series: usize,
    /// Scene origins (subtracted from global coordinates, which f32 resolves only to ~1e-4 m).
    pub origins: Vec<(String, [f64; 3])>,
    /// The height of the top of each written ID's last box in the scene: the marker height of
    /// a false positive on a box the evaluation interpolated (nuScenes fills a track's gaps),
    /// which the tracker did not write in that frame.
    last_top: HashMap<u32, f64>,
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
        BirthReason::Unstated => "started by its tracker",
    }
}

fn state_text(k: &StepKind) -> &'static str {
    match k {
        StepKind::Matched { .. } => "matched",
        StepKind::Born { .. } => "born",
        StepKind::Coasting { .. } => "coasting",
        StepKind::Died { .. } => "died",
        StepKind::Written => "written (results file)",
    }
}

/// The first six characters of a token (GT instances are 32 hex digits), for labels.
fn short(token: &str) -> &str {
    token.char_indices().nth(6).map_or(token, |(i, _)| &token[..i])
}

/// Each common ID written in a frame with the LIDAR tracklet behind its first box (an ID is
/// on two boxes only with `--reference-compat`; `Session::tracklet_of` takes the first too).
fn fused_writers(fused: &[FusedBox]) -> HashMap<u32, Option<u32>> {
    let mut m = HashMap::with_capacity(fused.len());
    for b in fused {
        m.entry(b.id).or_insert(b.origin.lidar_track());
    }
    m
}

/// The tracker id a failure event names, as a number (the tracker's own output).
fn pred_id(e: &FrameEvent) -> Option<u32> {
    e.pred.as_ref().and_then(|p| p.0.parse().ok())
}

/// The prefix of the evaluated output's ids: `T` for tracklets, `F` for fused common IDs.
pub fn id_prefix(fused: bool) -> &'static str {
    if fused {
        "F"
    } else {
        "T"
    }
}

/// A failure event as one line: what happened, to whom (ids with `prefix`), at which threshold;
/// the class as the dataset `names` it.
pub fn failure_text(e: &FrameEvent, threshold: Option<f64>, prefix: &str, names: ClassNames) -> String {
    let gt = |e: &FrameEvent| e.gt.as_ref().map_or("?".to_string(), |g| g.0.clone());
    let pred = |e: &FrameEvent| e.pred.as_ref().map_or("?".to_string(), |p| format!("{prefix}{}", p.0));
    let dist = e.distance.map_or(String::new(), |d| format!(", {d:.2} m"));
    let th = threshold.map_or(String::new(), |t| format!(" [threshold {}]", crate::eval::kitti::threshold_text(t, 3)));
    let class = names.of(e.class);
    match e.kind {
        FailureKind::IdSwitch => format!(
            "ID switch {class}: GT {} was {prefix}{}, now {}{dist}{th}",
            gt(e),
            e.previous_pred.as_deref().unwrap_or("?"),
            pred(e)
        ),
        FailureKind::Fp => format!(
            "false positive {class}: {} (score {}) matches no GT{th}",
            pred(e),
            e.score.map_or("?".into(), |s| format!("{s:.3}"))
        ),
        FailureKind::Fn => format!("miss {class}: GT {} not tracked{th}", gt(e)),
        FailureKind::Tp => format!("match {class}: GT {} ↔ {}{dist}", gt(e), pred(e)),
        FailureKind::Fragmentation => format!("fragment {class}: GT {} tracked again by {}", gt(e), pred(e)),
    }
}

/// The fields of tracklet steps, one value per instance, for the selection panel. Numbers as
/// scalars (cheap to write: a recording holds millions of instances), the id and the state as
/// text; the class is the instance's class id (the annotation context names it).
fn tracklet_fields(steps: &[&TrackletStep], misses: &HashMap<u32, u32>) -> Fields {
    let num = |f: fn(&TrackletStep) -> f64| steps.iter().map(move |s| f(s));
    Fields::new("cbmot.Tracklet")
        .texts("id", texts!(steps, |s| "T{}", s.id))
        .scalars("c", num(|s| s.c_new))
        .scalars("c_hat", num(|s| s.c_hat.unwrap_or(f64::NAN)))
        .scalars("s", num(|s| s.s.unwrap_or(f64::NAN)))
        .scalars("age", num(|s| s.age as f64))
        .scalars("hits", num(|s| s.hits as f64))
        .scalars("misses", steps.iter().map(|s| misses.get(&s.id).copied().unwrap_or(0) as f64))
        .scalars("active_counter", num(|s| s.active_after as f64))
        .scalars("active", num(|s| if s.output { 1.0 } else { 0.0 }))
        .texts("state", TextColumn::of(steps, |t, s| t.push_str(state_text(&s.kind))))
        .scalars(
            "matched_detection",
            num(|s| match s.kind {
                StepKind::Matched { det, .. } | StepKind::Born { det, .. } => det as f64,
                _ => f64::NAN,
            }),
        )
        .scalars(
            "cost",
            num(|s| match s.kind {
                StepKind::Matched { cost, .. } => cost,
                _ => f64::NAN,
            }),
        )
}

/// With the frame's LIDAR points, the number inside each box (the `lidar_points` field: a miss
/// of a box with 2 points is the detector's, one with 200 the tracker's).
fn with_points<'g>(
    fields: Fields,
    v: &FrameView,
    boxes: impl Iterator<Item = &'g crate::detections::BoxGeom>,
) -> Fields {
    use rayon::prelude::*;
    match v.lidar {
        Some(p) => {
            let boxes: Vec<&crate::detections::BoxGeom> = boxes.collect();
            let n: Vec<f64> = boxes.par_iter().map(|g| crate::data::sensors::points_in_box(p, g) as f64).collect();
            fields.scalars("lidar_points", n)
        }
        None => fields,
    }
}

fn log_with(rec: &RecordingStream, path: String, geometry: &dyn AsComponents, fields: &dyn AsComponents) -> Result<()> {
    rec.log(path, &[geometry, fields])
}

/// The boxes the evaluated output writes in the frame, with their IDs: the fused boxes when
/// fusing, else the tracker's.
fn written<'a>(v: &'a FrameView) -> Box<dyn Iterator<Item = (u32, &'a crate::detections::BoxGeom)> + 'a> {
    match &v.fusion {
        Some(fv) => Box::new(fv.fused.iter().map(|b| (b.id, &b.geom))),
        None => Box::new(v.out.iter().map(|b| (b.id, &b.geom))),
    }
}

/// A failure marker's radius: under a person's or two-wheeler's width, so that two neighbours'
/// markers (a swap) stay apart and leave their boxes visible.
fn marker_radius(class: Class) -> f32 {
    if class.is_small() {
        0.2
    } else {
        0.45
    }
}

/// A trail's point: 0.2 m above the view's ground, under the box.
fn on_ground(mut p: [f32; 3]) -> [f32; 3] {
    p[2] = 0.2;
    p
}

fn box_top(g: &crate::detections::BoxGeom) -> f64 {
    g.translation[2] + g.size[2] / 2.0
}

/// How far above the top of its box a failure marker floats: close enough to be read as that
/// box's, far enough not to hide inside it.
pub const MARKER_ABOVE_BOX: f64 = 0.2;

/// Where a failure event's marker goes, in the frame's (global or sensor) coordinates: above the
/// box it is about, looked up in the frame by its ID — the GT object of a miss or a switch, the
/// written box of a false positive (of a switch too when the GT box is not in the frame). `None`
/// when the frame has neither box.
fn marker_anchor(v: &FrameView, e: &FrameEvent) -> Option<[f64; 3]> {
    let above = |t: [f64; 3], top: f64| [t[0], t[1], top + MARKER_ABOVE_BOX];
    let gt_box = || {
        let (id, _) = e.gt.as_ref()?;
        let b = v.gt?.boxes.iter().find(|b| &b.instance == id)?;
        Some(above(b.translation, b.translation[2] + b.size[2] / 2.0))
    };
    let pred_box = || {
        let id: u32 = e.pred.as_ref()?.0.parse().ok()?;
        written(v).find(|(i, _)| *i == id).map(|(_, g)| above(g.translation, box_top(g)))
    };
    match e.kind {
        FailureKind::Fp => pred_box(),
        _ => gt_box().or_else(pred_box),
    }
}

impl RunRecorder {
    pub fn new(run: &str, max_series: usize) -> Self {
        RunRecorder {
            paths: Paths::new(run),
            scene_index: None,
            scene: String::new(),
            view: View::default(),
            series: HashMap::new(),
            fused_series: HashMap::new(),
            short: BTreeMap::new(),
            written: HashMap::new(),
            misses: HashMap::new(),
            trails: BTreeMap::new(),
            stats: Stats::default(),
            events: Rows::default(),
            failures: Rows::default(),
            focus_events: Rows::default(),
            fused_now: HashMap::new(),
            fused_before: HashMap::new(),
            fused_scene: None,
            focus: FocusSet::default(),
            failure_ids: HashSet::new(),
            thresholds: Vec::new(),
            replays_results: false,
            decided: false,
            class_names: ClassNames::default(),
            gates: Vec::new(),
            series_written: 0,
            series_skipped: 0,
            max_series,
            origins: Vec::new(),
            last_top: HashMap::new(),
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

    /// Static parts of the run: coordinate system, class annotation context, series styles.
    pub fn begin(&self, rec: &RecordingStream) -> Result<()> {
        rec.log_static(self.paths.world(), &rerun::ViewCoordinates::RIGHT_HAND_Z_UP())?;
        rec.log_static(self.paths.legend(), &rerun::TextDocument::from_markdown(self.legend()))?;
        let ctx =
            rerun::AnnotationContext::new(Class::ALL.map(|c| (class_id(c), self.class_names.of(c), class_color(c))));
        rec.log_static(self.paths.world(), &ctx)?;
        for (name, color) in [
            ("tracklets", palette::TRACKLETS),
            ("active", palette::ACTIVE),
            ("written", palette::ACTIVE),
            ("detections", palette::DETECTIONS),
            ("matches", palette::MATCH),
            ("births", palette::BIRTH),
            ("deaths", palette::DEATH),
            ("fp", palette::FP),
            ("fn", palette::FN),
            ("ids", palette::IDS),
            ("fused", palette::FUSED),
            ("cross-modal pairs", palette::PAIR),
        ] {
            // A results file's run counts what it wrote; a tracker's its decisions.
            let decisions = ["matches", "births", "deaths"].contains(&name);
            let skip = match self.replays_results {
                true => ["tracklets", "active"].contains(&name) || (decisions && !self.decided),
                false => name == "written",
            };
            if skip {
                continue;
            }
            rec.log_static(self.paths.stat(name), &SeriesLines::new().with_names([name]).with_colors([color]))?;
        }
        Ok(())
    }

    /// What the run steps: the tracker `tracker` (its gates are drawn), or with none another
    /// tracker's results (only what it wrote is counted).
    pub fn stepping(&mut self, tracker: Option<&crate::tracker::config::TrackerConfig>) {
        self.replays_results = tracker.is_none();
        self.gates = tracker.map(|c| c.distance_gates()).unwrap_or_default();
    }

    /// The 3D view's colour key, from the palette the recorder draws with; a results file's
    /// run leaves out what only a tracker has (matches, births, deaths, hidden tracklets).
    pub fn legend(&self) -> String {
        let hex = |c: rerun::Rgba32| {
            let [r, g, b, _] = c.to_array();
            format!("`#{r:02x}{g:02x}{b:02x}`")
        };
        let mut rows = vec![
            format!("- **white wireframe** {}: ground truth (`GT car 26802a`)", hex(palette::GT)),
            format!(
                "- **wireframe by score**, dark purple {} (0) → teal {} (0.5) → yellow {} (1, and any raw score above): detections (`car s=0.71` on hover)",
                hex(score_color(0.0)),
                hex(score_color(0.5)),
                hex(score_color(1.0))
            ),
        ];
        if self.replays_results {
            rows.push(
                "- **solid, one colour per ID**: the results file's boxes (`T17 c=0.83`: its ID and written score)"
                    .into(),
            );
        } else {
            rows.push("- **solid, one colour per ID**: the boxes the tracker writes (`T17 c=0.83`)".into());
            rows.push(
                "- **pale translucent, the ID's colour**: tracklets alive but not written (`T17 c=0.41 inactive`)"
                    .into(),
            );
        }
        rows.push(format!(
            "- **grey translucent** {}: written boxes out of focus (a focus or `--failure` crop)",
            hex(palette::DIMMED)
        ));
        rows.push(format!(
            "- **spheres**: ID switch {} (`IDS T3 → T7`), false positive {}, miss {}, on the box they are about (the evaluation's, at its thresholds)",
            hex(palette::IDS),
            hex(palette::FP),
            hex(palette::FN)
        ));
        rows.push("- **lines in an ID's colour**: a focused track's trail, its written positions so far".into());
        if self.decided {
            rows.push(format!(
                "- **yellow lines** {}: the results' tracker's matches, detection → where it last wrote the ID (`T17 0.42`: the cost it gave)",
                hex(palette::MATCH)
            ));
            rows.push(format!(
                "- **points**: birth {}, death {} where its last box was (`T17 died: ended by its tracker`)",
                hex(palette::BIRTH),
                hex(palette::DEATH)
            ));
        }
        if !self.replays_results {
            rows.push(format!(
                "- **yellow lines** {}: matches, detection → the tracklet's prediction (`T17 0.42`: the cost)",
                hex(palette::MATCH)
            ));
            rows.push(format!(
                "- **points**: birth {}, death {} (`T17 died: max-age reached`)",
                hex(palette::BIRTH),
                hex(palette::DEATH)
            ));
            rows.push(
                "- **rings in an ID's colour**: a focused tracklet's association gate around its prediction (`T17 gate 3.0 m`; centre-distance metrics only, an overlap gate has no radius)"
                    .into(),
            );
        }
        rows.push(format!("- **white point** {}: the ego (nuScenes)", hex(palette::EGO)));
        rows.push(format!(
            "- with `--fusion`: LIDAR tracklets {} and camera tracklets {} (wireframes), their pairs {}, fused boxes one colour per common ID",
            hex(palette::LIDAR),
            hex(palette::CAMERA),
            hex(palette::PAIR)
        ));
        rows.push(format!(
            "- in `compare`: spheres over boxes only run A {} or only run B {} writes",
            hex(palette::ONLY_A),
            hex(palette::ONLY_B)
        ));
        format!("# What the 3D view's colours mean\n\n{}\n", rows.join("\n"))
    }

    /// The current frame's world → recording transform.
    pub fn view(&self) -> View {
        self.view
    }

    fn is_focus(&self, id: u32) -> bool {
        self.focus.ids.contains(&id)
    }

    fn start_scene(&mut self, rec: &RecordingStream, v: &FrameView) -> Result<()> {
        self.finish_scene(rec)?;
        self.last_top.clear();
        self.scene_index = Some(v.scene_index);
        self.scene = v.scene.to_string();
        self.view = match &v.ego {
            Some(e) => View::of_ego(e),
            None => {
                let at = v.frame.detections.first().map_or([0.0; 3], |d| d.geom.translation);
                let origin = [at[0], at[1], 0.0];
                self.origins.push((self.scene.clone(), origin));
                View::shifted(origin)
            }
        };
        let o = self.view.origin;
        let text = format!("scene {} starts (origin {:.1}, {:.1})", v.scene, o[0], o[1]);
        self.events.push(v.frame_index, v.timestamp, &text, TextLogLevel::INFO);
        Ok(())
    }

    /// Logs one frame. The caller has set the stream's `frame` and `time` timelines.
    pub fn frame(&mut self, rec: &RecordingStream, v: &FrameView) -> Result<()> {
        if self.scene_index != Some(v.scene_index) {
            self.start_scene(rec, v)?;
        }
        // With ego poses the view is centred on the ego vehicle every frame (what moves around it
        // is what a perception engineer looks at), in its vehicle frame on Waymo; otherwise on
        // the scene's origin.
        if let Some(e) = &v.ego {
            self.view = View::of_ego(e);
        }
        if let Some(fv) = &v.fusion {
            self.fused_scene(v.scene_index);
            self.fused_now = fused_writers(fv.fused);
        }
        self.count_misses(v.trace);
        self.log_detections(rec, v)?;
        self.log_tracklets(rec, v)?;
        self.log_inactive(rec, v)?;
        // A results file's tracker predicted where it alone knows.
        if !self.replays_results {
            self.log_predicted(rec, v)?;
        }
        self.log_velocities(rec, v)?;
        self.log_matches(rec, v)?;
        self.log_births(rec, v)?;
        self.log_deaths(rec, v)?;
        self.log_ego(rec, v)?;
        self.log_gt(rec, v)?;
        self.log_trails(rec, v)?;
        self.log_gates(rec, v)?;
        let failures = self.log_failures(rec, v)?;
        self.remember_tops(v);
        self.step_events(v);
        self.buffer_series(v);
        for id in v.trace.deaths().map(|s| s.id).collect::<Vec<_>>() {
            self.emit_series(rec, id)?;
        }
        let mut counts = self.counts(v);
        if v.events.is_some() {
            counts.extend(failures);
        }
        if let Some(fv) = &v.fusion {
            self.fusion_frame(rec, v, fv)?;
            counts.extend([("fused", fv.fused.len() as f64), ("cross-modal pairs", fv.trace.pairs.len() as f64)]);
            self.fused_before.extend(self.fused_now.drain());
        }
        self.stats.push(v.frame_index, v.timestamp, &counts);
        Ok(())
    }

    fn count_misses(&mut self, trace: &FrameTrace) {
        for s in &trace.tracklets {
            match s.kind {
                StepKind::Coasting { .. } => *self.misses.entry(s.id).or_insert(0) += 1,
                StepKind::Died { .. } => {
                    self.misses.remove(&s.id);
                }
                _ => {
                    self.misses.insert(s.id, 0);
                }
            }
        }
    }

    fn counts(&self, v: &FrameView) -> Vec<(&'static str, f64)> {
        if self.replays_results {
            let mut c = vec![("written", v.out.len() as f64), ("detections", v.frame.detections.len() as f64)];
            if self.decided {
                c.push(("matches", v.trace.matches as f64));
                c.push(("births", v.trace.births().count() as f64));
                c.push(("deaths", v.trace.deaths().count() as f64));
            }
            return c;
        }
        vec![
            ("tracklets", v.trace.alive().count() as f64),
            ("active", v.out.len() as f64),
            ("detections", v.frame.detections.len() as f64),
            ("matches", v.trace.matches as f64),
            ("births", v.trace.births().count() as f64),
            ("deaths", v.trace.deaths().count() as f64 + v.trace.scene_reset_ids.len() as f64),
        ]
    }

    /// Detections: wireframes coloured by score; fields: index, class, s, what took it.
    fn log_detections(&self, rec: &RecordingStream, v: &FrameView) -> Result<()> {
        let (o, dets) = (self.view, &v.frame.detections);
        // The tracklet that took each detection (matched or born from it), and the cost.
        let mut taken = vec![(f64::NAN, f64::NAN); dets.len()];
        for s in &v.trace.tracklets {
            match s.kind {
                StepKind::Matched { det, cost } => taken[det as usize] = (s.id as f64, cost),
                StepKind::Born { det, .. } => taken[det as usize] = (s.id as f64, f64::NAN),
                _ => {}
            }
        }
        let geometry = boxes(
            dets.iter().map(|d| o.point(d.geom.translation)),
            dets.iter().map(|d| half(d.geom.size)),
            dets.iter().map(|d| o.rotation(d.geom.rotation)),
        )
        .colored(dets.iter().map(|d| score_color(d.score)))
        .classed(dets.iter().map(|d| class_id(d.class)))
        .labelled(texts!(dets, |d| "{} s={:.2}", self.class_names.of(d.class), d.score))
        .with_show_labels(false)
        .with_radii([0.03])
        .with_fill_mode(FillMode::MajorWireframe);
        let fields = Fields::new("cbmot.Detection")
            .scalars("index", (0..dets.len()).map(|i| i as f64))
            .scalars("s", dets.iter().map(|d| d.score))
            .scalars("taken_by", taken.iter().map(|t| t.0))
            .scalars("cost", taken.iter().map(|t| t.1));
        let fields = with_points(fields, v, dets.iter().map(|d| &d.geom));
        log_with(rec, self.paths.world_item("detections"), &geometry, &fields)
    }

    /// The steps of `ids` in this frame's trace, in that order.
    fn steps_of<'a>(v: &'a FrameView, ids: impl Iterator<Item = u32>) -> Vec<&'a TrackletStep> {
        let by_id: HashMap<u32, &TrackletStep> = v.trace.alive().map(|s| (s.id, s)).collect();
        ids.filter_map(|id| by_id.get(&id).copied()).collect()
    }

    /// Written tracklets: the boxes the tracker outputs (stale while coasting), colour per id;
    /// with a focus, the focused ones bright and labelled, the others dimmed.
    fn log_tracklets(&self, rec: &RecordingStream, v: &FrameView) -> Result<()> {
        let (o, si) = (self.view, v.scene_index);
        let out: Vec<&OutputBox> = {
            let steps: HashSet<u32> = v.trace.alive().map(|s| s.id).collect();
            // Only boxes with a step carry fields; the tracker writes alive tracklets only.
            v.out.iter().filter(|b| steps.contains(&b.id)).collect()
        };
        let steps = Self::steps_of(v, out.iter().map(|b| b.id));
        let focused = !self.focus.is_empty();
        let color = |b: &OutputBox| {
            if focused && !self.tracklet_in_focus(b.id) {
                palette::DIMMED
            } else {
                id_color(si, b.id)
            }
        };
        let geometry = boxes(
            out.iter().map(|b| o.point(b.geom.translation)),
            out.iter().map(|b| half(b.geom.size)),
            out.iter().map(|b| o.rotation(b.geom.rotation)),
        )
        .colored(out.iter().map(|b| color(b)))
        // With a focus only the focused boxes are labelled (a crowd of labels hides them); the
        // others keep their id in the selection panel.
        .labelled(TextColumn::of(&out, |t, b| {
            if !focused || self.tracklet_in_focus(b.id) {
                put(t, format_args!("T{} c={:.2}", b.id, b.score));
            }
        }))
        // With fusion the written box is the fused one, labelled on top of this one.
        .with_show_labels(v.fusion.is_none())
        .classed(out.iter().map(|b| class_id(b.class)))
        .with_fill_mode(FillMode::Solid);
        let fields = with_points(tracklet_fields(&steps, &self.misses), v, out.iter().map(|b| &b.geom));
        log_with(rec, self.paths.world_item("tracklets"), &geometry, &fields)
    }

    /// Alive but not written (inactive, or internal classes): dimmed, at their internal position.
    fn log_inactive(&self, rec: &RecordingStream, v: &FrameView) -> Result<()> {
        let (o, si) = (self.view, v.scene_index);
        let inactive: Vec<&TrackletStep> = v.trace.alive().filter(|s| !s.output).collect();
        let geometry = boxes(
            inactive.iter().map(|s| o.point(s.center)),
            inactive.iter().map(|s| half(s.size)),
            inactive.iter().map(|s| o.rotation(yaw_quat(s.yaw))),
        )
        .colored(inactive.iter().map(|s| inactive_color(si, s.id)))
        .labelled(texts!(&inactive, |s| "T{} c={:.2} inactive", s.id, s.c_new))
        .with_show_labels(false)
        .with_radii([0.02])
        .with_fill_mode(FillMode::MajorWireframe);
        log_with(rec, self.paths.world_item("inactive"), &geometry, &tracklet_fields(&inactive, &self.misses))
    }

    /// Where each existing tracklet was predicted before association.
    fn log_predicted(&self, rec: &RecordingStream, v: &FrameView) -> Result<()> {
        let (o, si) = (self.view, v.scene_index);
        let predicted: Vec<_> = v.trace.tracklets.iter().filter_map(|s| s.predicted.map(|q| (s, q))).collect();
        let geometry = points(predicted.iter().map(|(s, q)| o.point([q[0], q[1], s.center[2]])))
            .colored(predicted.iter().map(|(s, _)| id_color(si, s.id)))
            .labelled(texts!(&predicted, |(s, _)| "T{} predicted", s.id))
            .with_show_labels(false)
            .with_radii([0.15]);
        // The tracklet's box carries its whole state; the prediction names it.
        let fields = Fields::new("cbmot.Prediction")
            .scalars("tracklet", predicted.iter().map(|(s, _)| s.id as f64))
            .scalars("c_prev", predicted.iter().map(|(s, _)| s.c_prev.unwrap_or(f64::NAN)));
        log_with(rec, self.paths.world_item("predicted"), &geometry, &fields)
    }

    fn log_velocities(&self, rec: &RecordingStream, v: &FrameView) -> Result<()> {
        let (o, si) = (self.view, v.scene_index);
        rec.log(
            self.paths.world_item("velocities"),
            &arrows(
                v.out
                    .iter()
                    .map(|b| o.vector(b.geom.velocity))
                    .map(|w| [(w[0] * 0.5) as f32, (w[1] * 0.5) as f32, 0.0]),
                v.out.iter().map(|b| o.point(b.geom.translation)),
            )
            .colored(v.out.iter().map(|b| id_color(si, b.id))),
        )
    }

    /// Match lines: detection → the tracklet's predicted position, labelled with the cost.
    fn log_matches(&self, rec: &RecordingStream, v: &FrameView) -> Result<()> {
        let (o, dets) = (self.view, &v.frame.detections);
        let matches: Vec<_> = v
            .trace
            .tracklets
            .iter()
            .filter_map(|s| match s.kind {
                StepKind::Matched { det, cost } => Some((s, det as usize, cost)),
                _ => None,
            })
            .collect();
        let geometry = lines(matches.iter().map(|(s, det, _)| {
            let q = s.predicted.unwrap_or([s.center[0], s.center[1]]);
            [o.point(dets[*det].geom.translation), o.point([q[0], q[1], dets[*det].geom.translation[2]])]
        }))
        .labelled(texts!(&matches, |(s, _, cost)| "T{} {:.2}", s.id, cost))
        .with_show_labels(false)
        .with_colors([Color::from(palette::MATCH)])
        .with_radii([0.05]);
        let fields = Fields::new("cbmot.Match")
            .scalars("tracklet", matches.iter().map(|(s, _, _)| s.id as f64))
            .scalars("detection", matches.iter().map(|(_, d, _)| *d as f64))
            .scalars("cost", matches.iter().map(|(_, _, c)| *c))
            .scalars("s", matches.iter().map(|(s, _, _)| s.s.unwrap_or(f64::NAN)));
        log_with(rec, self.paths.world_item("matches"), &geometry, &fields)
    }

    fn log_births(&self, rec: &RecordingStream, v: &FrameView) -> Result<()> {
        let births: Vec<&TrackletStep> = v.trace.births().collect();
        let geometry = points(births.iter().map(|s| self.view.point(s.center)))
            .labelled(texts!(&births, |s| "T{} born", s.id))
            .with_show_labels(false)
            .with_colors([Color::from(palette::BIRTH)])
            .with_radii([0.35]);
        let reason = TextColumn::of(&births, |t, s| {
            if let StepKind::Born { reason, .. } = s.kind {
                t.push_str(birth_text(reason));
            }
        });
        let fields = tracklet_fields(&births, &self.misses).texts("birth", reason);
        log_with(rec, self.paths.world_item("births"), &geometry, &fields)
    }

    fn log_deaths(&self, rec: &RecordingStream, v: &FrameView) -> Result<()> {
        let deaths: Vec<&TrackletStep> = v.trace.deaths().collect();
        let reason = |s: &TrackletStep| match s.kind {
            StepKind::Died { reason, .. } => reason.describe(),
            _ => "",
        };
        let geometry = points(deaths.iter().map(|s| self.view.point(s.center)))
            .labelled(texts!(&deaths, |s| "T{} died: {}", s.id, reason(s)))
            .with_show_labels(false)
            .with_colors([Color::from(palette::DEATH)])
            .with_radii([0.35]);
        let fields = tracklet_fields(&deaths, &self.misses)
            .texts("death", TextColumn::of(&deaths, |t, s| t.push_str(reason(s))));
        log_with(rec, self.paths.world_item("deaths"), &geometry, &fields)
    }

    fn log_ego(&self, rec: &RecordingStream, v: &FrameView) -> Result<()> {
        let Some(e) = &v.ego else { return Ok(()) };
        // 1 m above the ground under the ego.
        let mut at = self.view.point(e.position);
        at[2] = 1.0;
        rec.log(
            self.paths.world_item("ego"),
            &points([at]).with_labels(["ego"]).with_radii([0.8]).with_colors([Color::from(palette::EGO)]),
        )
    }

    fn log_gt(&self, rec: &RecordingStream, v: &FrameView) -> Result<()> {
        let Some(gt) = v.gt else { return Ok(()) };
        let geometry = boxes(
            gt.boxes.iter().map(|b| self.view.point(b.translation)),
            gt.boxes.iter().map(|b| half(b.size)),
            gt.boxes.iter().map(|b| self.view.rotation(b.rotation)),
        )
        .labelled(texts!(&gt.boxes, |b| "GT {} {}", self.class_names.of(b.class), short(&b.instance)))
        .with_show_labels(false)
        .with_colors([Color::from(palette::GT)])
        .with_radii([0.015])
        .with_fill_mode(FillMode::MajorWireframe);
        let fields = Fields::new("cbmot.GroundTruth")
            .texts("instance", TextColumn::of(&gt.boxes, |t, b| t.push_str(&b.instance)));
        let geoms: Vec<crate::detections::BoxGeom> = gt.boxes.iter().map(|b| b.geom()).collect();
        let fields = with_points(fields, v, geoms.iter());
        log_with(rec, self.paths.world_item("gt"), &geometry, &fields)
    }

    /// The past written positions of the focused tracklets, as lines.
    fn log_trails(&mut self, rec: &RecordingStream, v: &FrameView) -> Result<()> {
        if self.focus.ids.is_empty() {
            return Ok(());
        }
        for b in v.out.iter().filter(|b| self.focus.ids.contains(&b.id)) {
            self.trails.entry(b.id).or_default().push(b.geom.translation);
        }
        // Kept in global coordinates: the ego-centred frame moves, so they are re-based each frame.
        let (o, si) = (self.view, v.scene_index);
        let ids: Vec<u32> = self.trails.keys().copied().collect();
        rec.log(
            self.paths.world_item("focus/trails"),
            &LineStrips3D::new(
                self.trails.values().map(|t| t.iter().map(|&p| on_ground(o.point(p))).collect::<Vec<_>>()),
            )
            .colored(ids.iter().map(|&id| id_color(si, id)))
            .labelled(texts!(&ids, |id| "T{id} trail"))
            // On hover only: the box and the gate ring carry the ID where the trail ends.
            .with_show_labels(false)
            .with_radii([0.08]),
        )
    }

    /// The association gate around each focused tracklet's prediction: a detection (moved back
    /// by its velocity with the point tracker) can be matched to it only inside the ring.
    fn log_gates(&self, rec: &RecordingStream, v: &FrameView) -> Result<()> {
        if self.focus.ids.is_empty() || self.gates.is_empty() {
            return Ok(());
        }
        let (o, si) = (self.view, v.scene_index);
        let gated: Vec<(&TrackletStep, [f64; 2], f64)> = v
            .trace
            .tracklets
            .iter()
            .filter(|s| self.focus.ids.contains(&s.id))
            .filter_map(|s| {
                let r = self.gates.iter().find(|g| g.0 == s.class)?.1;
                Some((s, s.predicted?, r))
            })
            .collect();
        const N: usize = 48;
        // At the prediction's height, as its point is drawn (KITTI's ground is 1.7 m below the sensor).
        let ring = |c: [f64; 2], z: f64, r: f64| -> Vec<[f32; 3]> {
            (0..=N)
                .map(|k| {
                    let a = k as f64 * std::f64::consts::TAU / N as f64;
                    o.point([c[0] + r * a.cos(), c[1] + r * a.sin(), z])
                })
                .collect()
        };
        rec.log(
            self.paths.world_item("focus/gates"),
            &LineStrips3D::new(gated.iter().map(|(s, c, r)| ring(*c, s.center[2], *r)))
                .colored(gated.iter().map(|(s, _, _)| id_color(si, s.id)))
                .labelled(texts!(&gated, |(s, _, r)| "T{} gate {r:.1} m", s.id))
                .with_radii([0.03]),
        )
    }

    /// The evaluation's failures: markers in 3D, rows in the failure log; returns the counts.
    fn log_failures(&mut self, rec: &RecordingStream, v: &FrameView) -> Result<Vec<(&'static str, f64)>> {
        let Some(fev) = v.events else { return Ok(Vec::new()) };
        let o = self.view;
        // The evaluated output's ids: tracklets, or common IDs of the fused output.
        let pfx = id_prefix(v.fusion.is_some());
        let mut counts = Vec::new();
        for (kind, name, color) in [
            (FailureKind::Fp, "fp", palette::FP),
            (FailureKind::Fn, "fn", palette::FN),
            (FailureKind::IdSwitch, "ids", palette::IDS),
        ] {
            // Only events whose box is in the frame get a marker (the failure log lists them all).
            let placed: Vec<(&FrameEvent, [f32; 3])> = fev
                .iter()
                .filter(|e| e.kind == kind)
                .filter_map(|e| marker_anchor(v, e).or_else(|| self.interpolated_anchor(e)).map(|p| (e, o.point(p))))
                .collect();
            let sel: Vec<&FrameEvent> = placed.iter().map(|x| x.0).collect();
            fn pred(e: &FrameEvent) -> &str {
                e.pred.as_ref().map_or("?", |x| x.0.as_str())
            }
            let label = TextColumn::of(&sel, |t, e| match kind {
                FailureKind::Fp => put(t, format_args!("FP {pfx}{}", pred(e))),
                FailureKind::Fn => put(
                    t,
                    format_args!("FN {} {}", self.class_names.of(e.class), e.gt.as_ref().map_or("", |x| short(&x.0))),
                ),
                _ => put(t, format_args!("IDS {pfx}{} → {pfx}{}", e.previous_pred.as_deref().unwrap_or("?"), pred(e))),
            });
            let geometry = points(placed.iter().map(|x| x.1))
                .labelled(label)
                .with_show_labels(kind == FailureKind::IdSwitch)
                .with_colors([Color::from(color)])
                .with_radii(sel.iter().map(|e| marker_radius(e.class)));
            let tracker_ids = TextColumn::of(&sel, |t, e| {
                if let Some(p) = &e.previous_pred {
                    put(t, format_args!("{pfx}{p} → "));
                }
                match &e.pred {
                    Some(p) => put(t, format_args!("{pfx}{}", p.0)),
                    None => t.push_str("none"),
                }
            });
            let fields = Fields::new("cbmot.Failure")
                .texts("kind", TextColumn::repeat(name, sel.len()))
                .texts("class", texts!(&sel, |e| "{}", self.class_names.of(e.class)))
                .texts("gt_id", TextColumn::of(&sel, |t, e| t.push_str(e.gt.as_ref().map_or("none", |g| &g.0))))
                .texts("tracker_ids", tracker_ids)
                .scalars("distance", sel.iter().map(|e| e.distance.unwrap_or(f64::NAN)))
                .scalars("score", sel.iter().map(|e| e.score.unwrap_or(f64::NAN)))
                .scalars("threshold", sel.iter().map(|e| self.threshold(e.class).unwrap_or(f64::NAN)));
            log_with(rec, self.paths.world_item(&format!("eval/{name}")), &geometry, &fields)?;
            counts.push((name, sel.len() as f64));
        }
        for e in fev.iter().filter(|e| LISTED_FAILURES.contains(&e.kind)) {
            let level = if e.kind == FailureKind::IdSwitch { TextLogLevel::WARN } else { TextLogLevel::INFO };
            let text = failure_text(e, self.threshold(e.class), pfx, self.class_names);
            if e.kind == FailureKind::IdSwitch {
                self.events.push(v.frame_index, v.timestamp, &text, level);
            }
            if self.involves_focus(e, v.fusion.is_some()) {
                self.focus_events.push(v.frame_index, v.timestamp, &text, level);
            }
            self.failures.push(v.frame_index, v.timestamp, &text, level);
        }
        Ok(counts)
    }

    /// A false positive on a box the evaluation interpolated: at the event's position, at the
    /// height of the ID's last written box.
    fn interpolated_anchor(&self, e: &FrameEvent) -> Option<[f64; 3]> {
        let (id, xy) = e.pred.as_ref()?;
        let top = self.last_top.get(&id.parse().ok()?)?;
        Some([xy[0], xy[1], top + MARKER_ABOVE_BOX])
    }

    fn remember_tops(&mut self, v: &FrameView) {
        self.last_top.extend(written(v).map(|(id, g)| (id, box_top(g))));
    }

    fn threshold(&self, class: Class) -> Option<f64> {
        self.thresholds.iter().find(|(c, _)| *c == class).map(|x| x.1)
    }

    /// Whether a failure event involves a focused tracklet: by its IDs, or with fusion by the
    /// LIDAR tracklets that wrote them (the new ID this frame, the previous one before).
    fn involves_focus(&self, e: &FrameEvent, fused: bool) -> bool {
        let prev = e.previous_pred.as_ref().and_then(|p| p.parse().ok());
        if !fused {
            return pred_id(e).into_iter().chain(prev).any(|id| self.is_focus(id));
        }
        if pred_id(e).into_iter().chain(prev).any(|id| self.focus.fused.contains(&id)) {
            return true;
        }
        let now = pred_id(e).and_then(|id| self.fused_now.get(&id).copied().flatten());
        let before = prev.and_then(|id| self.fused_before.get(&id).copied().flatten());
        now.into_iter().chain(before).any(|t| self.is_focus(t))
    }

    /// With fusion, a frame stepped but not recorded (before a `--frame-range`): which LIDAR
    /// tracklet wrote each common ID, for the failure events of the recorded frames after it.
    pub fn unrecorded(&mut self, scene_index: u32, fused: &[FusedBox]) {
        self.fused_scene(scene_index);
        self.fused_before.extend(fused_writers(fused));
    }

    /// Forgets the writers of common IDs at a scene change (IDs restart in every scene).
    fn fused_scene(&mut self, scene_index: u32) {
        if self.fused_scene != Some(scene_index) {
            self.fused_before.clear();
            self.fused_scene = Some(scene_index);
        }
    }

    /// Whether a fusion item or decision involves a focused LIDAR tracklet.
    fn origin_in_focus(&self, o: Origin) -> bool {
        o.lidar_track().is_some_and(|t| self.is_focus(t))
    }

    /// Whether a tracklet is in focus: by its id, or with fusion by the focused common ID it
    /// writes this frame.
    fn tracklet_in_focus(&self, id: u32) -> bool {
        self.is_focus(id) || self.fused_now.iter().any(|(c, t)| *t == Some(id) && self.focus.fused.contains(c))
    }

    /// Whether a written fused box is in focus: its common ID, or its LIDAR tracklet.
    fn fused_in_focus(&self, b: &FusedBox) -> bool {
        self.focus.fused.contains(&b.id) || self.origin_in_focus(b.origin)
    }

    /// An event row, also in the focus events when `focus`.
    fn push_event(&mut self, v: &FrameView, text: &str, level: &'static str, focus: bool) {
        if focus {
            self.focus_events.push(v.frame_index, v.timestamp, text, level);
        }
        self.events.push(v.frame_index, v.timestamp, text, level);
    }

    /// Event rows: births, output changes, deaths, empty frames.
    fn step_events(&mut self, v: &FrameView) {
        let (f, t) = (v.frame_index, v.timestamp);
        if v.trace.wiped {
            let text = "empty frame: every tracklet dropped (IDs keep counting)".to_string();
            self.events.push(f, t, &text, TextLogLevel::WARN);
        }
        for s in &v.trace.tracklets {
            let row = match s.kind {
                StepKind::Born { reason, .. } => {
                    let written = if s.output {
                        ", written"
                    } else if !s.class.is_tracking() {
                        " (internal class, never written)"
                    } else {
                        ", not written yet"
                    };
                    let text = format!(
                        "T{} born ({}): {} s={:.2}{written}",
                        s.id,
                        birth_text(reason),
                        s.class,
                        s.s.unwrap_or(f64::NAN)
                    );
                    Some((text, TextLogLevel::DEBUG))
                }
                StepKind::Died { reason, .. } => {
                    // Another tracker's death has no decayed score: its last written one.
                    let c = match s.c_new.is_nan() {
                        true => format!("last written c={:.3}", s.c_prev.unwrap_or(f64::NAN)),
                        false => format!("c after decay {:.3}", s.c_new),
                    };
                    Some((format!("T{} died: {} ({c}, age {})", s.id, reason.describe(), s.age), TextLogLevel::WARN))
                }
                // A results file says only what was written: when an ID appears, and again after
                // a gap (its tracker's matches and misses, when stated, have no active counter).
                StepKind::Written | StepKind::Matched { .. } | StepKind::Coasting { .. } if self.replays_results => {
                    (!self.written.contains_key(&s.id)).then(|| {
                        let what = if s.hits == 1 { "first written" } else { "written again" };
                        (format!("T{} {what}: {} c={:.3}", s.id, s.class, s.c_new), TextLogLevel::DEBUG)
                    })
                }
                _ => {
                    let was = self.written.get(&s.id).copied().unwrap_or(false);
                    (was != s.output).then(|| {
                        let text = if s.output {
                            format!("T{} written again (active {} ≥ min-hits)", s.id, s.active_after)
                        } else {
                            format!("T{} no longer written (active {}, c={:.3})", s.id, s.active_after, s.c_new)
                        };
                        (text, TextLogLevel::INFO)
                    })
                }
            };
            if let Some((text, level)) = row {
                if self.is_focus(s.id) {
                    self.focus_events.push(f, t, &text, level);
                }
                self.events.push(f, t, &text, level);
            }
        }
        if !self.focus.ids.is_empty() {
            let focused: Vec<&TrackletStep> = v.trace.tracklets.iter().filter(|s| self.is_focus(s.id)).collect();
            for s in focused {
                if let StepKind::Matched { det, cost } = s.kind {
                    let text = format!("T{} matched detection #{det} at cost {cost:.3}: c {:.3}", s.id, s.c_new);
                    self.focus_events.push(f, t, &text, TextLogLevel::TRACE);
                } else if let StepKind::Coasting { candidates } = s.kind {
                    let text = match candidates {
                        Some(n) => {
                            let why = if n == 0 { "no detection in its gate" } else { "its candidates went to others" };
                            format!("T{} unmatched ({why}): ĉ {:.3}", s.id, s.c_new)
                        }
                        // Another tracker's: its written score, not a decayed one.
                        None => format!("T{} coasting (no detection, its tracker says): c {:.3}", s.id, s.c_new),
                    };
                    self.focus_events.push(f, t, &text, TextLogLevel::DEBUG);
                }
            }
        }
        self.written.clear();
        for s in v.trace.alive() {
            self.written.insert(s.id, s.output);
        }
    }

    /// Score series, buffered per tracklet and sent as columns when it ends.
    fn buffer_series(&mut self, v: &FrameView) {
        let (f, t) = (v.frame_index, v.timestamp);
        for s in &v.trace.tracklets {
            let e = self.series.entry(s.id).or_default();
            e.class = Some(s.class);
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
        for b in v.out {
            if let Some(e) = self.series.get_mut(&b.id) {
                e.written.push((f, t, b.score));
            }
        }
    }

    /// The late-fusion step: both modalities' tracklets, pairs, the fused output, its series and
    /// its events.
    fn fusion_frame(&mut self, rec: &RecordingStream, v: &FrameView, fv: &FusionView) -> Result<()> {
        self.log_fusion_lidar(rec, fv)?;
        self.log_fusion_camera(rec, fv)?;
        self.log_fusion_pairs(rec, fv)?;
        self.log_fusion_fused(rec, v, fv)?;
        self.fusion_events(v, fv);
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

    fn log_fusion_lidar(&self, rec: &RecordingStream, fv: &FusionView) -> Result<()> {
        let o = self.view;
        let lidar: Vec<_> = fv.trace.items.iter().filter(|i| !matches!(i.origin, Origin::Camera { .. })).collect();
        let name = |i: &crate::fusion::FusionItem| match i.origin {
            Origin::Fused { track, camera } => format!("L{track}+C{camera}"),
            Origin::Lidar { track } => format!("L{track}"),
            Origin::Camera { .. } => String::new(),
        };
        let geometry = boxes(
            lidar.iter().map(|i| o.point([i.xy[0], i.xy[1], i.geom.translation[2]])),
            lidar.iter().map(|i| half(i.geom.size)),
            lidar.iter().map(|i| o.rotation(i.geom.rotation)),
        )
        .labelled(texts!(&lidar, |i| "{} fs={:.2}", name(i), i.score))
        .with_show_labels(false)
        .with_colors([Color::from(palette::LIDAR)])
        .with_radii([0.03])
        .with_fill_mode(FillMode::MajorWireframe);
        let fields = Fields::new("cbmot.FusionItem")
            .texts("source", texts!(&lidar, |i| "{}", name(i)))
            .texts("class", texts!(&lidar, |i| "{}", i.class))
            .scalars("fused_score", lidar.iter().map(|i| i.score))
            .texts(
                "common_id",
                TextColumn::of(&lidar, |t, i| match i.id {
                    Some(x) => put(t, format_args!("F{x}")),
                    None => t.push_str("none"),
                }),
            )
            .texts(
                "dropped",
                TextColumn::of(&lidar, |t, i| match i.dropped {
                    Some(d) => put(t, format_args!("{d:?}")),
                    None => t.push_str("no"),
                }),
            );
        log_with(rec, self.paths.world_item("fusion/lidar"), &geometry, &fields)
    }

    fn log_fusion_camera(&self, rec: &RecordingStream, fv: &FusionView) -> Result<()> {
        let o = self.view;
        let geometry = boxes(
            fv.cams.iter().map(|c| o.point(c.geom.translation)),
            fv.cams.iter().map(|c| half(c.geom.size)),
            fv.cams.iter().map(|c| o.rotation(c.geom.rotation)),
        )
        .labelled(texts!(fv.cams, |c| "C{} s={:.2}", c.id, c.score))
        .with_show_labels(false)
        .with_colors([Color::from(palette::CAMERA)])
        .with_radii([0.03])
        .with_fill_mode(FillMode::MajorWireframe);
        let fields = Fields::new("cbmot.CameraTracklet")
            .texts("id", texts!(fv.cams, |c| "C{}", c.id))
            .texts("class", texts!(fv.cams, |c| "{}", c.class))
            .scalars("s", fv.cams.iter().map(|c| c.score));
        log_with(rec, self.paths.world_item("fusion/camera"), &geometry, &fields)
    }

    fn log_fusion_pairs(&self, rec: &RecordingStream, fv: &FusionView) -> Result<()> {
        let (o, pairs) = (self.view, &fv.trace.pairs);
        let geometry =
            lines(pairs.iter().map(|q| {
                [o.point([q.track_xy[0], q.track_xy[1], 1.0]), o.point([q.camera_xy[0], q.camera_xy[1], 1.0])]
            }))
            .labelled(texts!(pairs, |q| "L{}–C{} {:.2} m ≤ {:.2}", q.track, q.camera, q.distance, q.gate))
            .with_show_labels(false)
            .with_colors([Color::from(palette::PAIR)])
            .with_radii([0.06]);
        let fields = Fields::new("cbmot.CrossModalPair")
            .texts("lidar", texts!(pairs, |q| "L{}", q.track))
            .texts("camera", texts!(pairs, |q| "C{}", q.camera))
            .scalars("distance", pairs.iter().map(|q| q.distance))
            .scalars("gate", pairs.iter().map(|q| q.gate));
        log_with(rec, self.paths.world_item("fusion/pairs"), &geometry, &fields)
    }

    fn log_fusion_fused(&self, rec: &RecordingStream, v: &FrameView, fv: &FusionView) -> Result<()> {
        let (o, si) = (self.view, v.scene_index);
        let from = |b: &FusedBox| match b.origin {
            Origin::Fused { track, camera } => format!("L{track}+C{camera}"),
            Origin::Lidar { track } => format!("L{track}"),
            Origin::Camera { camera } => format!("C{camera}"),
        };
        let geometry = boxes(
            fv.fused.iter().map(|b| o.point(b.geom.translation)),
            fv.fused.iter().map(|b| half(b.geom.size)),
            fv.fused.iter().map(|b| o.rotation(b.geom.rotation)),
        )
        .colored(fv.fused.iter().map(|b| {
            if self.focus.is_empty() || self.fused_in_focus(b) {
                id_color(si, b.id)
            } else {
                palette::DIMMED
            }
        }))
        // With a focus only the focused fused boxes are labelled, as the tracklets are; the
        // others keep their ID in the selection panel (fields below).
        .labelled(TextColumn::of(fv.fused, |t, b| {
            if self.focus.is_empty() || self.fused_in_focus(b) {
                put(t, format_args!("F{} {} fs={:.2}", b.id, from(b), b.score));
            }
        }))
        .with_show_labels(true)
        .classed(fv.fused.iter().map(|b| class_id(b.class)))
        .with_fill_mode(FillMode::Solid);
        let fields = Fields::new("cbmot.FusedBox")
            .texts("id", texts!(fv.fused, |b| "F{}", b.id))
            .texts("class", texts!(fv.fused, |b| "{}", b.class))
            .texts("from", texts!(fv.fused, |b| "{}", b.origin))
            .scalars("fused_score", fv.fused.iter().map(|b| b.score));
        log_with(rec, self.paths.world_item("fusion/fused"), &geometry, &fields)
    }

    /// The fusion step's events; those of focused LIDAR tracklets also in the focus events.
    fn fusion_events(&mut self, v: &FrameView, fv: &FusionView) {
        for &id in &fv.trace.births {
            let (text, lidar) = match fv.trace.items.iter().find(|i| i.id == Some(id)) {
                Some(it) => {
                    (format!("F{id} born from {} (fs={:.3})", it.origin, it.score), self.origin_in_focus(it.origin))
                }
                None => (format!("F{id} born"), false),
            };
            let focus = lidar || self.focus.fused.contains(&id);
            self.push_event(v, &text, TextLogLevel::DEBUG, focus);
        }
        // Each ID decision of the fusion step says who kept the ID and why.
        for m in &fv.trace.merges {
            let focus = self.is_focus(m.track) || [m.kept, m.gave_way].iter().any(|id| self.focus.fused.contains(id));
            self.push_event(v, &m.to_string(), TextLogLevel::INFO, focus);
        }
        for r in &fv.trace.renumbered {
            let focus = self.origin_in_focus(r.keeper)
                || self.origin_in_focus(r.moved)
                || [r.id, r.given].iter().any(|id| self.focus.fused.contains(id));
            self.push_event(v, &r.to_string(), TextLogLevel::WARN, focus);
        }
        for &id in &fv.trace.ended {
            let focus = self.focus.fused.contains(&id)
                || self.fused_before.get(&id).copied().flatten().is_some_and(|t| self.is_focus(t));
            self.push_event(v, &format!("F{id} no longer written"), TextLogLevel::INFO, focus);
        }
        for it in &fv.trace.items {
            if it.dropped == Some(Dropped::Inactive) && matches!(it.origin, Origin::Fused { .. }) {
                let text = format!("{} matched but dropped: the LIDAR tracklet is inactive (min-hits)", it.origin);
                let focus = self.origin_in_focus(it.origin);
                self.push_event(v, &text, TextLogLevel::DEBUG, focus);
            }
        }
    }

    fn emit_fused_series(&mut self, rec: &RecordingStream, id: u32) -> Result<()> {
        let Some(s) = self.fused_series.remove(&id) else { return Ok(()) };
        let focus = self.focus.fused.contains(&id);
        if !focus && (s.hits < 2 || self.series_written >= self.max_series) {
            self.series_skipped += 1;
            return Ok(());
        }
        self.series_written += 1;
        let path = self.paths.fused_score(&self.scene, id);
        let color = id_color(self.scene_index.unwrap_or(0), id);
        rec.log_static(
            path.clone(),
            &SeriesLines::new().with_names([format!("F{id} fused")]).with_colors([color]).with_widths([if focus {
                3.5
            } else {
                2.5
            }]),
        )?;
        send_scalars(rec, path, &s.frames, &s.times, s.c)
    }

    /// Whether a tracklet gets a series of its own: in focus (always), or involved in a failure
    /// or matched after birth, within the cap (--max-series). Over the cap its scores are in its
    /// class's batched series: on a whole dataset every false-positive birth is "involved", and
    /// a series each (37 054 on the 150-scene set) made replay 9x track; a crop has room.
    fn wants_series(&self, id: u32, s: &Series) -> bool {
        if self.is_focus(id) {
            return true;
        }
        let failure = self.failure_ids.contains(&(self.scene_index.unwrap_or(0), id));
        (failure || s.hits >= 2) && !s.frames.is_empty() && self.series_written < self.max_series
    }

    fn emit_series(&mut self, rec: &RecordingStream, id: u32) -> Result<()> {
        let Some(s) = self.series.remove(&id) else { return Ok(()) };
        if s.frames.is_empty() {
            return Ok(());
        }
        if !self.wants_series(id, &s) {
            // A one-frame tracklet's written score still goes into its class's series.
            self.series_skipped += 1;
            let class = s.class.unwrap_or(Class::Car);
            for (f, t, c) in s.written {
                self.short.entry((class, f)).or_insert((t, Vec::new())).1.push(c);
            }
            return Ok(());
        }
        self.series_written += 1;
        let path = self.paths.score(&self.scene, id);
        let color = id_color(self.scene_index.unwrap_or(0), id);
        let width = if self.is_focus(id) { 3.5 } else { 2.0 };
        rec.log_static(
            path.clone(),
            &SeriesLines::new().with_names([format!("T{id} c")]).with_colors([color]).with_widths([width]),
        )?;
        send_scalars(rec, path.clone(), &s.frames, &s.times, s.c)?;
        if !s.c_hat.0.is_empty() {
            let ph = format!("{path}/c_hat");
            rec.log_static(
                ph.clone(),
                &SeriesLines::new().with_names([format!("T{id} ĉ")]).with_colors([color]).with_widths([0.7]),
            )?;
            send_scalars(rec, ph, &s.c_hat.0, &s.c_hat.1, s.c_hat.2)?;
        }
        if !s.s.0.is_empty() {
            let ps = format!("{path}/s");
            rec.log_static(
                ps.clone(),
                &SeriesPoints::new().with_names([format!("T{id} s")]).with_colors([color]).with_marker_sizes([3.0]),
            )?;
            send_scalars(rec, ps, &s.s.0, &s.s.1, s.s.2)?;
        }
        Ok(())
    }

    /// The per-class series of written scores of tracklets without their own series.
    fn emit_short(&mut self, rec: &RecordingStream) -> Result<()> {
        let short = std::mem::take(&mut self.short);
        let mut by_class: BTreeMap<Class, ShortColumns> = BTreeMap::new();
        for ((class, f), (t, vals)) in short {
            let e = by_class.entry(class).or_default();
            e.0.push(f);
            e.1.push(t);
            e.2.push(vals);
        }
        for (class, (frames, times, rows)) in by_class {
            // The viewer expects the same number of scalars in every row (else it flags the view
            // with a warning): every frame gets the class's widest row, the gaps NaN (not drawn).
            let width = rows.iter().map(Vec::len).max().unwrap_or(0);
            let n_rows = rows.len();
            let padded: Vec<f64> = rows
                .into_iter()
                .flat_map(|r| {
                    let gap = width - r.len();
                    r.into_iter().chain(std::iter::repeat_n(f64::NAN, gap))
                })
                .collect();
            let path = self.paths.short_scores(&self.scene, class);
            rec.log_static(
                path.clone(),
                &SeriesPoints::new()
                    .with_names(vec![format!("{class}: tracklets without a series"); width])
                    .with_colors(vec![class_color(class); width])
                    .with_marker_sizes(vec![2.5; width]),
            )?;
            rec.send_columns(
                path,
                [TimeColumn::new_sequence("frame", frames), TimeColumn::new_timestamp_secs_since_epoch("time", times)],
                Scalars::new(padded).columns(vec![width; n_rows])?,
            )?;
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
        self.emit_short(rec)?;
        let mut ids: Vec<u32> = self.fused_series.keys().copied().collect();
        ids.sort_unstable();
        for id in ids {
            self.emit_fused_series(rec, id)?;
        }
        self.written.clear();
        self.misses.clear();
        self.trails.clear();
        Ok(())
    }

    /// Ends the run: remaining series, the event and failure logs and the per-frame counts.
    pub fn finish(&mut self, rec: &RecordingStream) -> Result<()> {
        self.finish_scene(rec)?;
        std::mem::take(&mut self.events).send(rec, self.paths.events())?;
        std::mem::take(&mut self.failures).send(rec, self.paths.failures())?;
        std::mem::take(&mut self.focus_events).send(rec, self.paths.focus_events())?;
        let st = std::mem::take(&mut self.stats);
        for (name, mut vals) in st.values {
            vals.resize(st.frames.len(), f64::NAN);
            send_scalars(rec, self.paths.stat(name), &st.frames, &st.times, vals)?;
        }
        Ok(())
    }
}

/// One class's batched series: frames, times and each frame's values.
type ShortColumns = (Vec<i64>, Vec<f64>, Vec<Vec<f64>>);

fn send_scalars(rec: &RecordingStream, path: String, frames: &[i64], times: &[f64], vals: Vec<f64>) -> Result<()> {
    rec.send_columns(
        path,
        [
            TimeColumn::new_sequence("frame", frames.iter().copied()),
            TimeColumn::new_timestamp_secs_since_epoch("time", times.iter().copied()),
        ],
        Scalars::new(vals).columns_of_unit_batches()?,
    )
}

/// Colour helper for callers outside the module (compare's markers).
pub fn color(c: Rgba32) -> Color {
    Color::from(c)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::nuscenes::{FailureKind, FrameEvent};

    #[test]
    fn failure_lines_name_the_evaluated_ids() {
        let e = FrameEvent {
            kind: FailureKind::IdSwitch,
            class: Class::Car,
            gt: Some(("GT-é".into(), [0.0, 0.0])),
            pred: Some(("5".into(), [0.5, 0.0])),
            distance: Some(0.5),
            previous_pred: Some("3".into()),
            score: Some(0.9),
        };
        assert_eq!(
            failure_text(&e, Some(0.6), "T", ClassNames::NuScenes),
            "ID switch car: GT GT-é was T3, now T5, 0.50 m [threshold 0.600]"
        );
        assert_eq!(failure_text(&e, None, "F", ClassNames::NuScenes), "ID switch car: GT GT-é was F3, now F5, 0.50 m");
        let fp = FrameEvent { kind: FailureKind::Fp, gt: None, previous_pred: None, distance: None, ..e };
        assert_eq!(
            failure_text(&fp, None, "F", ClassNames::NuScenes),
            "false positive car: F5 (score 0.900) matches no GT"
        );
    }
}
