//! Embedded blueprints: recordings open ready to use, framed on the ego, scores readable.
//!
//! Rerun 0.36's Rust blueprint builder has no setter for a 3D view's eye or a time series view's
//! axes and time window. A blueprint is data, though: the viewport, containers and views are
//! archetypes at `viewport`, `container/<id>` and `view/<id>` of the blueprint store, and a view's
//! properties are archetypes at `view/<id>/<Archetype>` (what the Python SDK writes). So this
//! module writes that tree itself, with its own (deterministic) ids.

use rerun::external::re_log_types::{BlueprintActivationCommand, LogMsg};
use rerun::external::re_sdk_types::blueprint::{archetypes as bp, components as bpc};
use rerun::external::re_sdk_types::datatypes::{AbsoluteTimeRange, TimeInt, TimeRange, TimeRangeBoundary, Uuid};
use rerun::{AsComponents, RecordingStream, RecordingStreamBuilder, SerializedComponentBatch};

use super::layout::Paths;
use crate::detections::Class;

/// The timeline every view and the time panel use.
pub const TIMELINE: &str = "frame";
/// Key frames before and after the time cursor shown by the score views.
pub const WINDOW_BEFORE: i64 = 20;
pub const WINDOW_AFTER: i64 = 5;
/// The score axis: a little below 0 (deaths at 0 stay visible) to a little above 1; with a
/// legend, headroom above 1 keeps the legend (top left) clear of the data.
pub const SCORE_RANGE: [f64; 2] = [-0.05, 1.05];
pub const SCORE_RANGE_LEGEND: [f64; 2] = [-0.05, 1.45];

/// How the 3D views open: the eye's position and where it looks, in the run's world frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Eye {
    pub position: [f32; 3],
    pub look_target: [f32; 3],
}

impl Eye {
    /// nuScenes: the world is centred on the ego every frame, in global orientation. From above,
    /// south of the ego, with the evaluation range (50 m around it) in the picture.
    pub const EGO_50M: Eye = Eye { position: [0.0, -55.0, 70.0], look_target: [0.0, 0.0, 0.0] };
    /// KITTI: the tracker frame is the sensor's (x forward, z up); from above and behind the
    /// sensor, looking along the camera's field of view.
    pub const KITTI_CAMERA: Eye = Eye { position: [-18.0, 0.0, 26.0], look_target: [22.0, 0.0, 0.0] };
    /// Waymo: the vehicle frame (x forward, z up at the ego); from above and behind the ego,
    /// looking ahead over the 75 m the top LIDAR labels.
    pub const VEHICLE: Eye = Eye { position: [-30.0, 0.0, 42.0], look_target: [28.0, 0.0, 0.0] };

    /// A failure crop: close to the case's box at `target` (the recording's frame at the
    /// case's frame), from behind along x when the frame looks `along_x` (KITTI's sensor,
    /// Waymo's vehicle), from the south on nuScenes, and from above, so that the neighbours
    /// within ~15 m of a vehicle are in the picture; for a person or a two-wheeler, whose
    /// neighbours are a metre away, from 10 m and steeper (a swap between two pedestrians is
    /// unreadable from 21 m).
    pub fn near(target: [f64; 2], along_x: bool, class: Class) -> Eye {
        let t = [target[0] as f32, target[1] as f32, 0.0];
        // (back, up): a small object's neighbours are often one behind the other, so steeper.
        let (back, up) = if class.is_small() {
            (4.0, 9.0)
        } else if along_x {
            (14.0, 16.0)
        } else {
            (16.0, 20.0)
        };
        let position = if along_x { [t[0] - back, t[1], up] } else { [t[0], t[1] - back, up] };
        Eye { position, look_target: t }
    }

    fn archetype(&self) -> bp::EyeControls3D {
        bp::EyeControls3D::new()
            .with_kind(bpc::Eye3DKind::Orbital)
            .with_position(self.position)
            .with_look_target(self.look_target)
            .with_eye_up([0.0, 0.0, 1.0])
    }
}

/// A view of the blueprint.
#[derive(Debug)]
pub struct View {
    pub name: String,
    /// The view class: "3D", "TimeSeries", "TextLog".
    pub class: &'static str,
    pub origin: String,
    pub contents: Vec<String>,
    /// Property archetypes, logged at `view/<id>/<name>`.
    pub properties: Vec<(&'static str, Vec<SerializedComponentBatch>)>,
}

impl View {
    fn new(class: &'static str, name: impl Into<String>, origin: impl Into<String>) -> Self {
        View {
            name: name.into(),
            class,
            origin: origin.into(),
            contents: vec!["$origin/**".into()],
            properties: Vec::new(),
        }
    }
    pub fn spatial_3d(name: impl Into<String>, origin: impl Into<String>, eye: Eye) -> Self {
        View::new("3D", name, origin).with_property("EyeControls3D", &eye.archetype())
    }
    /// A time series of scores: y from a little below the span's low end (0) to its high end
    /// (1); `window`: the key frames around the time cursor only (else the whole timeline);
    /// `legend`: shown in the top-left corner.
    pub fn scores(
        name: impl Into<String>,
        origin: impl Into<String>,
        span: ScoreSpan,
        window: bool,
        legend: bool,
    ) -> Self {
        let range = span.axis(legend);
        let mut v = View::new("TimeSeries", name, origin)
            .with_property(
                "ScalarAxis",
                &bp::ScalarAxis::new().with_range(rerun::components::Range1D::new(range[0], range[1])),
            )
            .with_property(
                "PlotLegend",
                &bp::PlotLegend::new().with_corner(bpc::Corner2D::LeftTop).with_visible(legend),
            );
        if window {
            let range = TimeRange {
                start: TimeRangeBoundary::CursorRelative(TimeInt(-WINDOW_BEFORE)),
                end: TimeRangeBoundary::CursorRelative(TimeInt(WINDOW_AFTER)),
            };
            v = v
                .with_property(
                    "VisibleTimeRanges",
                    &bp::VisibleTimeRanges::new([bpc::VisibleTimeRange(
                        rerun::external::re_sdk_types::datatypes::VisibleTimeRange { timeline: TIMELINE.into(), range },
                    )]),
                )
                .with_property("TimeAxis", &bp::TimeAxis::new().with_view_range(range));
        }
        v
    }
    pub fn time_series(name: impl Into<String>, origin: impl Into<String>) -> Self {
        View::new("TimeSeries", name, origin)
    }
    pub fn text_log(name: impl Into<String>, origin: impl Into<String>) -> Self {
        View::new("TextLog", name, origin)
    }
    pub fn text_document(name: impl Into<String>, origin: impl Into<String>) -> Self {
        View::new("TextDocument", name, origin)
    }
    pub fn with_contents(mut self, contents: impl IntoIterator<Item = String>) -> Self {
        self.contents = contents.into_iter().collect();
        self
    }
    pub fn with_property(mut self, name: &'static str, archetype: &dyn AsComponents) -> Self {
        self.properties.push((name, archetype.as_serialized_batches()));
        self
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    Horizontal,
    Vertical,
    Tabs,
}

/// A container or a view.
#[derive(Debug)]
pub enum Node {
    Container { kind: Kind, name: Option<String>, children: Vec<Node>, shares: Vec<f32> },
    View(View),
}

impl From<View> for Node {
    fn from(v: View) -> Node {
        Node::View(v)
    }
}

pub fn horizontal(children: impl IntoIterator<Item = Node>, shares: &[f32]) -> Node {
    Node::Container {
        kind: Kind::Horizontal,
        name: None,
        children: children.into_iter().collect(),
        shares: shares.to_vec(),
    }
}
pub fn vertical(children: impl IntoIterator<Item = Node>, shares: &[f32]) -> Node {
    Node::Container {
        kind: Kind::Vertical,
        name: None,
        children: children.into_iter().collect(),
        shares: shares.to_vec(),
    }
}
/// Tabs; the first is active.
pub fn tabs(children: impl IntoIterator<Item = Node>) -> Node {
    Node::Container { kind: Kind::Tabs, name: None, children: children.into_iter().collect(), shares: Vec::new() }
}

/// A whole blueprint: the viewport's root, panels collapsed but the time panel, on `frame`.
#[derive(Debug)]
pub struct Blueprint {
    pub root: Node,
    /// Open the selection panel (the focus blueprint shows the state of what is clicked).
    pub selection_panel: bool,
    /// Frames the time panel marks as selected (`frame` timeline, inclusive): a failure crop's
    /// case, from the frame before it. Rerun 0.36's blueprint cannot place the time cursor, so the case is marked instead.
    pub time_selection: Option<(i64, i64)>,
}

/// A node's id: its kind (a view's class) and its position in the tree, as a UUID. The viewer
/// keeps a view's state by id across sessions of the application: an id that named a view of
/// another class in another layout (replay's and compare's trees differ) makes that view fail
/// ("Failed to downcast view's state"), so the class is part of the id.
fn node_id(node: &Node, n: usize) -> [u8; 16] {
    let tag = match node {
        Node::View(v) => v.class,
        Node::Container { .. } => "container",
    };
    let h = blake3::hash(format!("cbmot-blueprint/{tag}/{n}").as_bytes());
    let mut b = [0u8; 16];
    b.copy_from_slice(&h.as_bytes()[..16]);
    b[6] = (b[6] & 0x0f) | 0x40; // version 4 layout, as the viewer's ids
    b[8] = (b[8] & 0x3f) | 0x80;
    b
}

fn uuid_text(b: &[u8; 16]) -> String {
    let h: String = b.iter().map(|x| format!("{x:02x}")).collect();
    format!("{}-{}-{}-{}-{}", &h[0..8], &h[8..12], &h[12..16], &h[16..20], &h[20..32])
}

impl Blueprint {
    pub fn new(root: Node) -> Self {
        Blueprint { root, selection_panel: false, time_selection: None }
    }

    /// Every view with its blueprint path (`view/<id>`), in tree order.
    pub fn views(&self) -> Vec<(String, &View)> {
        let mut out = Vec::new();
        let mut n = 0;
        fn walk<'a>(node: &'a Node, n: &mut usize, out: &mut Vec<(String, &'a View)>) {
            let id = uuid_text(&node_id(node, *n));
            *n += 1;
            match node {
                Node::View(v) => out.push((format!("view/{id}"), v)),
                Node::Container { children, .. } => children.iter().for_each(|c| walk(c, n, out)),
            }
        }
        walk(&self.root, &mut n, &mut out);
        out
    }

    fn log_node(rec: &RecordingStream, node: &Node, n: &mut usize) -> rerun::RecordingStreamResult<(String, [u8; 16])> {
        let id = node_id(node, *n);
        *n += 1;
        match node {
            Node::View(v) => {
                let path = format!("view/{}", uuid_text(&id));
                rec.log(
                    format!("{path}/ViewContents"),
                    &bp::ViewContents::new(v.contents.iter().map(|q| bpc::QueryExpression(q.as_str().into()))),
                )?;
                rec.log(
                    path.clone(),
                    &bp::ViewBlueprint::new(bpc::ViewClass(v.class.into()))
                        .with_display_name(rerun::components::Name(v.name.as_str().into()))
                        .with_space_origin(v.origin.as_str()),
                )?;
                for (name, batches) in &v.properties {
                    rec.log_serialized_batches(format!("{path}/{name}"), false, batches.iter().cloned())?;
                }
                Ok((path, id))
            }
            Node::Container { kind, name, children, shares } => {
                let mut paths = Vec::with_capacity(children.len());
                for c in children {
                    paths.push(Self::log_node(rec, c, n)?.0);
                }
                let k = match kind {
                    Kind::Horizontal => bpc::ContainerKind::Horizontal,
                    Kind::Vertical => bpc::ContainerKind::Vertical,
                    Kind::Tabs => bpc::ContainerKind::Tabs,
                };
                let mut arch = bp::ContainerBlueprint::new(k)
                    .with_contents(paths.iter().map(|p| bpc::IncludedContent(p.as_str().into())));
                if let Some(name) = name {
                    arch = arch.with_display_name(rerun::components::Name(name.as_str().into()));
                }
                if !shares.is_empty() {
                    let s = shares.iter().map(|&x| bpc::ColumnShare(x.into()));
                    arch = match kind {
                        Kind::Horizontal => arch.with_col_shares(s),
                        _ => arch.with_row_shares(shares.iter().map(|&x| bpc::RowShare(x.into()))),
                    };
                }
                if *kind == Kind::Tabs {
                    if let Some(first) = paths.first() {
                        arch = arch.with_active_tab(bpc::ActiveTab(first.as_str().into()));
                    }
                }
                let path = format!("container/{}", uuid_text(&id));
                rec.log(path.clone(), &arch)?;
                Ok((path, id))
            }
        }
    }

    /// The blueprint as messages of a fresh blueprint store of `app_id`, activation last.
    fn messages(&self, app_id: &'static str) -> rerun::RecordingStreamResult<Vec<LogMsg>> {
        let (rec, storage) = RecordingStreamBuilder::new(app_id).blueprint().memory()?;
        rec.set_time_sequence("blueprint", 0);
        // The viewport's root must be a container (every builder here makes one).
        debug_assert!(matches!(self.root, Node::Container { .. }));
        let (_, root_id) = Self::log_node(&rec, &self.root, &mut 0)?;
        rec.log(
            "viewport",
            &bp::ViewportBlueprint::new()
                .with_root_container(bpc::RootContainer(Uuid { bytes: root_id }))
                .with_auto_layout(false)
                .with_auto_views(false),
        )?;
        let collapsed = bp::PanelBlueprint::new().with_state(bpc::PanelState::Collapsed);
        rec.log("blueprint_panel", &collapsed)?;
        let sel = if self.selection_panel { bpc::PanelState::Expanded } else { bpc::PanelState::Collapsed };
        rec.log("selection_panel", &bp::PanelBlueprint::new().with_state(sel))?;
        let mut time_panel = bp::TimePanelBlueprint::new().with_timeline(TIMELINE);
        if let Some((min, max)) = self.time_selection {
            time_panel = time_panel.with_time_selection(AbsoluteTimeRange { min: TimeInt(min), max: TimeInt(max) });
        }
        rec.log("time_panel", &time_panel)?;
        rec.flush_blocking().ok();
        Ok(storage.take())
    }

    /// Sends the blueprint to `rec`, active and the application's default.
    pub fn send(&self, rec: &RecordingStream, app_id: &'static str) -> rerun::RecordingStreamResult<()> {
        let msgs = self.messages(app_id)?;
        let Some(id) = msgs.first().map(|m| m.store_id().clone()) else { return Ok(()) };
        rec.send_blueprint(
            msgs,
            BlueprintActivationCommand { blueprint_id: id, make_active: true, make_default: true },
        );
        Ok(())
    }
}

impl Blueprint {
    /// With the recording's sensor data: the LIDAR points in every 3D view, and under each 3D
    /// view a row of the cameras, each with that run's written boxes, GT and failure markers
    /// projected into the image (the focus colours as in 3D).
    pub fn with_sensors(mut self, lidar: bool, cameras: &[String]) -> Self {
        let root = std::mem::replace(&mut self.root, horizontal([], &[]));
        self.root = sensors_into(root, lidar, cameras);
        self
    }
}

fn sensors_into(node: Node, lidar: bool, cameras: &[String]) -> Node {
    match node {
        Node::View(mut v) if v.class == "3D" => {
            if lidar {
                v.contents.push(format!("+ /{}/**", super::sensors::LIDAR));
            }
            if cameras.is_empty() {
                return v.into();
            }
            let world = v.origin.clone();
            let row = cameras.iter().map(|ch| {
                View::new("2D", ch.clone(), format!("/{}", super::sensors::camera(ch)))
                    .with_contents([
                        "$origin/**".to_string(),
                        format!("+ {world}/tracklets/**"),
                        format!("+ {world}/fused/**"),
                        format!("+ {world}/gt/**"),
                        format!("+ {world}/eval/**"),
                    ])
                    .into()
            });
            vertical([v.into(), horizontal(row, &[])], &[3.0, 1.0])
        }
        Node::View(v) => v.into(),
        Node::Container { kind, name, children, shares } => Node::Container {
            kind,
            name,
            children: children.into_iter().map(|c| sensors_into(c, lidar, cameras)).collect(),
            shares,
        },
    }
}

/// What a run's score views show: every tracklet, or the focused ones first.
#[derive(Clone, Debug, Default)]
pub struct Focus {
    /// Score-series entity paths of the focused tracklets (`/<run>/scores/<scene>/T17`).
    pub series: Vec<String>,
    /// Their event log (`/<run>/focus/events`).
    pub events: Option<String>,
    /// The span of the run's scores, which the score axis covers.
    pub span: ScoreSpan,
    /// The focused tracklets' own span, when narrower than the run's is worth it (a results
    /// file's raw scores: the run's reach 16, a focused track's often 3).
    pub focus_span: Option<ScoreSpan>,
}

/// The lowest and highest score a run's series can hold: [0, 1] for probabilities, wider for
/// a detector's or another tracker's raw scores (AB3DMOT writes logits up to ~16).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScoreSpan(pub f64, pub f64);

impl Default for ScoreSpan {
    fn default() -> Self {
        ScoreSpan(0.0, 1.0)
    }
}

impl ScoreSpan {
    /// [0, 1], widened to every finite score of `scores`.
    pub fn of(scores: impl Iterator<Item = f64>) -> ScoreSpan {
        scores.filter(|s| s.is_finite()).fold(ScoreSpan::default(), |m, s| ScoreSpan(m.0.min(s), m.1.max(s)))
    }

    /// The axis: the span with [`SCORE_RANGE`]'s margins (with a legend, [`SCORE_RANGE_LEGEND`]'s
    /// headroom), scaled to the span's width.
    fn axis(self, legend: bool) -> [f64; 2] {
        let base = if legend { SCORE_RANGE_LEGEND } else { SCORE_RANGE };
        let w = self.1 - self.0;
        [self.0 + base[0] * w, self.1 + (base[1] - 1.0) * w]
    }
}

/// The score views of one run: a window around the cursor (the focused tracklets alone when
/// there is a focus), then the whole timeline one tab away.
fn scores(p: &Paths, focus: &Focus) -> Node {
    let root = format!("/{}", p.scores_root());
    let mut tabs_v: Vec<Node> = Vec::new();
    if !focus.series.is_empty() {
        tabs_v.push(
            View::scores(
                format!("{}: focus scores", p.run),
                root.clone(),
                focus.focus_span.unwrap_or(focus.span),
                true,
                true,
            )
            .with_contents(focus.series.iter().map(|s| format!("+ /{}/**", s.trim_start_matches('/'))))
            .into(),
        );
    }
    // With 100+ tracklets a legend would cover the plot: the series name shows on hover.
    let span = focus.span;
    tabs_v.push(View::scores(format!("{}: scores c, ĉ, s (window)", p.run), root.clone(), span, true, false).into());
    tabs_v.push(View::scores(format!("{}: scores, whole timeline", p.run), root, span, false, false).into());
    tabs(tabs_v)
}

fn events(p: &Paths, focus: &Focus) -> Node {
    let mut v: Vec<Node> = vec![View::text_log(format!("{}: failures", p.run), format!("/{}", p.failures())).into()];
    if let Some(e) = &focus.events {
        v.insert(
            0,
            View::text_log(format!("{}: focus events", p.run), format!("/{}", e.trim_start_matches('/'))).into(),
        );
    }
    v.push(View::text_log(format!("{}: events", p.run), format!("/{}", p.events())).into());
    v.push(View::text_document("colours", format!("/{}", p.legend())).into());
    tabs(v)
}

/// One run: the 3D view beside the score and count plots, the failure and event logs below.
pub fn replay(p: &Paths, eye: Eye, focus: &Focus) -> Blueprint {
    let mut b = Blueprint::new(vertical(
        [
            horizontal(
                [
                    View::spatial_3d(format!("{}: 3D", p.run), format!("/{}", p.world()), eye).into(),
                    vertical(
                        [
                            scores(p, focus),
                            View::time_series("counts per frame", format!("/{}", p.stats_root())).into(),
                        ],
                        &[3.0, 2.0],
                    ),
                ],
                &[3.0, 2.0],
            ),
            events(p, focus),
        ],
        &[4.0, 1.4],
    ));
    b.selection_panel = !focus.series.is_empty();
    b
}

/// Two runs side by side, both 3D views from the same eye: 3D over scores for each, then the
/// differing writes, the difference series, failures and events.
pub fn compare(a: &Paths, b: &Paths, eye: Eye, focus: (&Focus, &Focus)) -> Blueprint {
    let column = |p: &Paths, f: &Focus| {
        vertical(
            [View::spatial_3d(format!("{}: 3D", p.run), format!("/{}", p.world()), eye).into(), scores(p, f)],
            &[3.0, 2.0],
        )
    };
    Blueprint::new(vertical(
        [
            horizontal([column(a, focus.0), column(b, focus.1)], &[]),
            tabs([
                View::text_log("differing writes", "/diff/log").into(),
                View::time_series("where the outputs differ", "/diff")
                    .with_contents(["$origin/**".into(), "- /diff/log".into()])
                    .into(),
                View::text_log(format!("{}: failures", a.run), format!("/{}", a.failures())).into(),
                View::text_log(format!("{}: failures", b.run), format!("/{}", b.failures())).into(),
                View::text_log("events", "/")
                    .with_contents([format!("/{}", a.events()), format!("/{}", b.events())])
                    .into(),
                View::time_series(format!("{}: counts", a.run), format!("/{}", a.stats_root())).into(),
                View::time_series(format!("{}: counts", b.run), format!("/{}", b.stats_root())).into(),
                View::text_document("colours", format!("/{}", b.legend())).into(),
            ]),
        ],
        &[4.0, 1.6],
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_crop_looks_at_its_case_closer_and_steeper_for_a_pedestrian() {
        let dist = |e: &Eye| {
            let d: Vec<f32> = (0..3).map(|k| e.position[k] - e.look_target[k]).collect();
            (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
        };
        for kitti in [true, false] {
            let (car, ped) =
                (Eye::near([30.0, -2.0], kitti, Class::Car), Eye::near([30.0, -2.0], kitti, Class::Pedestrian));
            assert_eq!((car.look_target, ped.look_target), ([30.0, -2.0, 0.0], [30.0, -2.0, 0.0]));
            assert!(dist(&ped) < 10.0 && dist(&car) > 20.0, "{} {}", dist(&ped), dist(&car));
            // From higher above: two neighbours one behind the other stay apart in the picture.
            let elevation = |e: &Eye| (e.position[2] / dist(e)).asin();
            assert!(elevation(&ped) > elevation(&car) + 0.2);
        }
    }

    #[test]
    fn ids_are_uuids_and_stable() {
        let node: Node = View::text_log("events", "/").into();
        let a = uuid_text(&node_id(&node, 3));
        assert_eq!(a, uuid_text(&node_id(&node, 3)));
        assert_ne!(a, uuid_text(&node_id(&node, 4)));
        assert_eq!(a.len(), 36);
        assert_eq!(a.matches('-').count(), 4);
        assert_eq!(&a[14..15], "4");
    }

    /// The viewer keeps view state by id across sessions: one id must never name views of two
    /// classes in the layouts cbmot writes (replay with and without a focus, compare).
    #[test]
    fn a_view_id_names_one_class_in_every_layout() {
        let (a, b) = (Paths::new("count-based"), Paths::new("cbmot"));
        let focus = Focus {
            series: vec!["/cbmot/scores/s/T1".into()],
            events: Some("/cbmot/focus/events".into()),
            ..Focus::default()
        };
        let none = Focus::default();
        let layouts = [
            replay(&b, Eye::EGO_50M, &none),
            replay(&b, Eye::EGO_50M, &focus),
            compare(&a, &b, Eye::EGO_50M, (&none, &none)),
            compare(&a, &b, Eye::EGO_50M, (&focus, &focus)),
        ];
        let mut class_of: std::collections::HashMap<String, &str> = Default::default();
        for bp in &layouts {
            for (path, v) in bp.views() {
                let c = *class_of.entry(path.clone()).or_insert(v.class);
                assert_eq!(c, v.class, "{path} is a {c} view in one layout and a {} view in another", v.class);
            }
        }
    }

    #[test]
    fn every_3d_view_has_an_eye_and_score_windows_have_ranges() {
        let p = Paths::new("cbmot");
        let b = replay(&p, Eye::EGO_50M, &Focus::default());
        let views = b.views();
        let props = |v: &View| v.properties.iter().map(|(n, _)| *n).collect::<Vec<_>>();
        assert!(views.iter().any(|(_, v)| v.class == "3D"));
        for (_, v) in &views {
            match v.class {
                "3D" => assert!(props(v).contains(&"EyeControls3D"), "{}", v.name),
                "TimeSeries" if v.name.contains("window") => {
                    assert!(props(v).contains(&"VisibleTimeRanges") && props(v).contains(&"ScalarAxis"))
                }
                _ => {}
            }
        }
        assert!(views
            .iter()
            .any(|(_, v)| v.name.contains("whole timeline") && !props(v).contains(&"VisibleTimeRanges")));
    }

    #[test]
    fn the_score_axis_covers_the_span_with_the_same_margins() {
        assert_eq!(ScoreSpan::default().axis(false), SCORE_RANGE);
        assert_eq!(ScoreSpan::default().axis(true), SCORE_RANGE_LEGEND);
        let s = ScoreSpan::of([0.3, -2.0, 8.0, f64::NAN].into_iter());
        assert_eq!(s, ScoreSpan(-2.0, 8.0));
        assert_eq!(s.axis(false), [-2.5, 8.5]);
    }
}
