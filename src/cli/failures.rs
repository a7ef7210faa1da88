//! `cbmot failures`: the evaluation's failure cases, ranked, each with a `cbmot replay` command
//! that crops it.

use anyhow::{bail, Result};
use clap::{Args, ValueEnum};

use super::args::{refuse_tracker_flags, FusionArgs, InputArgs, TrackerArgs};
use super::session::{CropArgs, Session};
use crate::eval::failures::{event_counts, window, Case, CaseKind};
use crate::tracker::Preset;

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Kind {
    /// ID switches
    Ids,
    /// false positives
    Fp,
    /// runs of misses
    Fn,
    /// GT tracks covered by more than one tracker id, worst association first (listed only
    /// when asked for)
    Assoc,
}

impl Kind {
    fn case_kind(self) -> CaseKind {
        match self {
            Kind::Ids => CaseKind::Ids,
            Kind::Fp => CaseKind::Fp,
            Kind::Fn => CaseKind::Fn,
            Kind::Assoc => CaseKind::Assoc,
        }
    }
}

#[derive(Args, Debug)]
// Negative numbers are values, so that a value out of range gets its range in the message.
#[command(allow_negative_numbers = true)]
pub struct FailuresArgs {
    #[command(flatten)]
    pub input: InputArgs,
    #[command(flatten)]
    pub tracker: TrackerArgs,
    #[command(flatten)]
    pub fusion: FusionArgs,
    /// List at most this many cases (0 to 1 000 000; 0 prints the summary only).
    #[arg(long, default_value_t = 20, value_name = "N", value_parser = super::args::count::<0, 1_000_000>, allow_hyphen_values = true)]
    pub top: usize,
    /// Only cases of this kind (repeatable). Ranks stay those of the whole list.
    #[arg(long, value_enum)]
    pub kind: Vec<Kind>,
    /// Score threshold of the evaluation pass, on the written scores' scale (any threshold the
    /// evaluation prints). Default: each class's best-MOTA threshold.
    #[arg(long, allow_negative_numbers = true)]
    pub threshold: Option<f64>,
    /// Only cases of this class (repeatable; nuScenes names: car, pedestrian, bicycle, …; KITTI's
    /// Cyclist is bicycle). Ranks stay those of the whole list.
    #[arg(long = "class", value_name = "CLASS", value_parser = parse_class)]
    pub classes: Vec<crate::detections::Class>,
    /// Only this scene's cases (repeatable).
    #[arg(long = "scene", value_name = "NAME")]
    pub scenes: Vec<String>,
    /// KITTI input: the 3D IoU a box needs to match a label.
    #[arg(long, default_value_t = 0.25)]
    pub iou_threshold: f64,
    /// Print the list as JSON (objects with a `kind` field: ids, fp, fn).
    #[arg(long)]
    pub json: bool,
    /// List the failures of another tracker's results instead of cbmot's: a nuScenes tracking
    /// results JSON, with --kitti a folder of `<seq>.txt` files, or on Waymo input an `Objects`
    /// file (with --waymo-gt, segments optional). The printed replay commands
    /// crop them (`replay --results FILE --failure KEY`). Tracker flags are refused with it.
    #[arg(long, value_name = "FILE|DIR")]
    pub results: Option<std::path::PathBuf>,
}

fn parse_class(s: &str) -> std::result::Result<crate::detections::Class, String> {
    // KITTI's and Waymo's names of the classes they share with nuScenes.
    let name = match s.to_ascii_lowercase().as_str() {
        "cyclist" => "bicycle".to_string(),
        "vehicle" => "car".to_string(),
        "sign" => "traffic_cone".to_string(),
        n => n.to_string(),
    };
    crate::detections::Class::from_name(&name).ok_or_else(|| {
        let all: Vec<&str> = crate::detections::Class::ALL.iter().map(|c| c.name()).collect();
        format!("unknown class {s:?} (one of {})", all.join(", "))
    })
}

/// The `cbmot replay` command line that crops the case of `key`: this command's input,
/// tracker, fusion, --scene and --threshold flags, then `--failure KEY` (checked on replay).
fn replay_command(key: &str) -> String {
    let own_valued = ["--top", "--kind", "--class"];
    let own_flags = ["--json"];
    let mut out = vec!["cbmot".to_string(), "replay".to_string()];
    let mut args = std::env::args().skip_while(|a| a != "failures").skip(1).peekable();
    while let Some(a) = args.next() {
        let name = a.split('=').next().unwrap_or("").to_string();
        if own_flags.contains(&name.as_str()) {
            continue;
        }
        if own_valued.contains(&name.as_str()) {
            if !a.contains('=') {
                args.next();
            }
            continue;
        }
        out.push(if a.contains(' ') { format!("'{a}'") } else { a });
    }
    out.push(format!("--failure {key}"));
    out.join(" ")
}

fn case_json(rank: usize, c: &Case, key: &str, command: &str) -> serde_json::Value {
    let (a, b) = window(c, 10, 10);
    serde_json::json!({
        "rank": rank,
        "key": key,
        "kind": c.kind.name(),
        "scene": c.scene,
        "frame": c.frame,
        "frames": c.frames,
        "events": c.events,
        "class": c.class,
        "gt_id": c.gt_id,
        "tracker_ids": c.tracker_ids,
        "score": c.score,
        "distance": c.distance,
        "assoc_accuracy": c.assoc_accuracy,
        "nearest": c.nearest,
        "switch": c.switch,
        "threshold": c.threshold,
        "frame_range": format!("{a}..{b}"),
        "replay": command,
    })
}

/// With fusion, what wrote each of a case's common IDs: `T82` (a LIDAR tracklet) or `camera`
/// (a camera-only box), in the order of the case's IDs.
fn writers(tracklets: &[(u32, Option<u32>)]) -> Vec<String> {
    tracklets.iter().map(|(_, t)| t.map_or("camera".to_string(), |t| format!("T{t}"))).collect()
}

/// A GT or tracker ID as the list shows it: nuScenes instance tokens cut to 12 characters.
fn short(id: &str) -> String {
    id.chars().take(12).collect()
}

/// What a case is, in words, with its tracker IDs as shown.
fn case_what(c: &Case, ids: &[String]) -> String {
    match c.kind {
        CaseKind::Ids if c.events > 1 => format!("{} swaps {} in {} fr", c.events, ids.join("↔"), c.frames),
        CaseKind::Ids => format!("ID switch {}", ids.join(" → ")),
        CaseKind::Fp if c.frames > c.events => {
            format!("false track {} in {} of {} fr", ids.join(","), c.events, c.frames)
        }
        CaseKind::Fp if c.frames > 1 => format!("false track {} for {} fr", ids.join(","), c.frames),
        CaseKind::Fp => format!("false positive {}", ids.join(",")),
        CaseKind::Fn => format!("missed for {} frame(s)", c.frames),
        CaseKind::Assoc => format!(
            "{} ids over {} fr, {} change{}, assoc {:.2}",
            c.tracker_ids.len(),
            c.frames,
            c.events,
            if c.events == 1 { "" } else { "s" },
            c.assoc_accuracy.unwrap_or(f64::NAN)
        ),
    }
}

/// Refuses a `--class` the input's evaluation has no cases of (issue 28: `--class barrier`
/// listed 0 cases, as if the tracker had no failure there): nuScenes' seven tracking classes,
/// KITTI's three, Waymo's four types.
fn evaluated_classes(input: &super::args::InputArgs, classes: &[crate::detections::Class]) -> Result<()> {
    use crate::detections::Class;
    let (set, names): (Vec<Class>, String) = if input.kitti.is_some() {
        (vec![Class::Car, Class::Pedestrian, Class::Bicycle], "KITTI's classes (car, pedestrian, cyclist)".into())
    } else if input.waymo_frames.is_some() || input.waymo_gt.is_some() {
        (WAYMO_CLASSES.to_vec(), "Waymo's types (vehicle, pedestrian, cyclist, sign)".into())
    } else {
        let t: Vec<Class> = Class::ALL.into_iter().filter(|c| c.is_tracking()).collect();
        let n: Vec<&str> = t.iter().map(|c| c.name()).collect();
        (t, format!("the nuScenes tracking classes ({})", n.join(", ")))
    };
    match classes.iter().find(|c| !set.contains(c)) {
        Some(c) => bail!("--class {c}: not one of {names}: the evaluation has no cases of it"),
        None => Ok(()),
    }
}

/// The classes Waymo's types become (vehicle, pedestrian, cyclist, sign).
const WAYMO_CLASSES: [crate::detections::Class; 4] = [
    crate::detections::Class::Car,
    crate::detections::Class::Pedestrian,
    crate::detections::Class::Bicycle,
    crate::detections::Class::TrafficCone,
];

/// One case as a line; `prefix` names the evaluated output's ids (`T` tracklets, `F` fused).
/// With fusion, `fused` says what wrote the IDs (see [`writers`]).
/// With the input's point files, `points` is the number of LIDAR points in the case's box.
fn case_line(
    rank: usize,
    c: &Case,
    prefix: &str,
    fused: Option<&[String]>,
    names: crate::record::layout::ClassNames,
    points: Option<u32>,
) -> String {
    let ids: Vec<String> = c.tracker_ids.iter().map(|i| format!("{prefix}{i}")).collect();
    let what = case_what(c, &ids);
    // The first switch's kind: what the previous track did, where the new one came from.
    let what = match c.switch {
        Some(k) => format!("{what} ({})", k.name()),
        None => what,
    };
    let near = c.nearest.as_ref();
    // The other side's box: a false positive's GT object, a miss's written box (a switch's is in the row).
    let beside =
        near.filter(|_| c.kind != CaseKind::Ids).map(|n| format!("  nearest {}", short(&n.id))).unwrap_or_default();
    format!(
        "{rank:>4}  {:<14} frame {:>3}  {:<10} {:<39} GT {:<12} score {:<6} dist {:<6} iou {:<5} th {}{beside}",
        c.scene,
        c.frame,
        names.of(c.class),
        what,
        c.gt_id.as_deref().map_or("-".to_string(), short),
        c.score.map_or("-".into(), |s| format!("{s:.3}")),
        near.map(|n| n.distance).or(c.distance).map_or("-".into(), |d| format!("{d:.2}")),
        near.and_then(|n| n.iou).map_or("-".into(), |v| format!("{v:.2}")),
        crate::eval::kitti::threshold_text(c.threshold, 3)
    ) + &points.map(|n| format!("  {n} LIDAR point{} in the box", if n == 1 { "" } else { "s" })).unwrap_or_default()
        + &fused.filter(|w| !w.is_empty()).map(|w| format!("  written by {}", w.join(" → "))).unwrap_or_default()
}

pub fn run(a: FailuresArgs) -> Result<()> {
    let crop = CropArgs {
        scenes: a.scenes.clone(),
        range: None,
        max_series: 0,
        no_gt: false,
        focus: Vec::new(),
        failure: None,
        threshold: a.threshold,
        iou_threshold: a.iou_threshold,
        spawn: false,
        connect: None,
        recording_id: None,
        // The LIDAR points inside each case's box, when the input has point files.
        sensors: super::session::SensorArgs::default(),
    };
    crop.check()?;
    evaluated_classes(&a.input, &a.classes)?;
    let ev = match &a.results {
        Some(p) => {
            refuse_tracker_flags(&a.tracker, &a.fusion)?;
            let session = Session::load_under_results(&a.input, &crop.plain(), p)?;
            let given = session.read_results(p)?;
            let ev = session.evaluate_given(
                &given,
                &crate::session::Cutoffs { threshold: a.threshold, thresholds: None, iou: a.iou_threshold },
            )?;
            ev.map(|e| (session, e, Some(given)))
        }
        None => {
            let mut cfg = a.tracker.config_for(Preset::Cbmot, &a.input)?;
            super::args::waymo_motion_of_file(&a.input, &mut cfg, a.tracker.gives("motion"))?;
            let fcfg = a.fusion.config(None)?;
            let session = Session::load(&a.input, &crop.plain(), &cfg)?;
            let cams = a.fusion.cameras_of(&fcfg, &a.input, &session.frames, &session.elsewhere)?;
            let fusion = fcfg.as_ref().map(|f| (f, cams.as_slice()));
            let ev = session.evaluate(
                &cfg,
                fusion,
                &crate::session::Cutoffs { threshold: a.threshold, thresholds: None, iou: a.iou_threshold },
            )?;
            ev.map(|e| (session, e, None))
        }
    };
    let Some((session, ev, given)) = ev else {
        bail!("no ground truth: `cbmot failures` needs a dataroot with annotations, --kitti labels or Waymo's (--waymo-gt)");
    };
    let cases = session.cases(&ev);
    let prefix = crate::record::run::id_prefix(ev.sources.is_some());
    // A results file's own IDs, when the list numbers them (they are not whole numbers).
    let names = |c: &Case| -> Option<Vec<String>> {
        let g = given.as_ref().filter(|g| g.names.is_some())?;
        Some(c.tracker_ids.iter().map(|&id| g.name(id)).collect())
    };
    let (ids, fp, fn_) = event_counts(&cases);
    let kinds: Vec<CaseKind> = a.kind.iter().map(|k| k.case_kind()).collect();
    // Association cases overlap the others (a switch is in both): asked for, or not shown.
    let of_kind = |c: &Case| if kinds.is_empty() { c.kind != CaseKind::Assoc } else { kinds.contains(&c.kind) };
    let shown: Vec<(usize, &Case)> = cases
        .iter()
        .enumerate()
        .map(|(i, c)| (i + 1, c))
        .filter(|(_, c)| of_kind(c))
        .filter(|(_, c)| a.classes.is_empty() || a.classes.contains(&c.class))
        .take(a.top)
        .collect();
    if a.json {
        let list: Vec<serde_json::Value> = shown
            .iter()
            .map(|&(r, c)| {
                let key = c.key(prefix);
                let mut v = case_json(r, c, &key, &replay_command(&key));
                if ev.sources.is_some() {
                    // The LIDAR tracklet behind each common ID (null: a camera-only box).
                    let t: Vec<Option<u32>> = session.case_tracklets(&ev, c).iter().map(|x| x.1).collect();
                    v["lidar_tracklets"] = serde_json::json!(t);
                }
                if let Some(n) = names(c) {
                    v["tracker_names"] = serde_json::json!(n);
                }
                if let Some(n) = session.case_points(&ev, c) {
                    v["lidar_points"] = serde_json::json!(n);
                }
                if let Some(w) = &session.waymo {
                    // The case's first frame by its key, and the type by Waymo's name.
                    v["type"] = serde_json::json!(session.class_names().of(c.class));
                    v["timestamp"] = serde_json::json!(session.frame_of_case(c).map(|k| w.keys[k].1));
                }
                v
            })
            .collect();
        super::out::outln!("{}", serde_json::to_string_pretty(&list)?)?;
    } else {
        for &(r, c) in &shown {
            let w = ev.sources.is_some().then(|| writers(&session.case_tracklets(&ev, c)));
            let points = session.case_points(&ev, c);
            let line = case_line(r, c, prefix, w.as_deref(), session.class_names(), points);
            match names(c) {
                Some(n) => super::out::outln!("{line}  (the file's IDs: {})", n.join(", "))?,
                None => super::out::outln!("{line}")?,
            }
            super::out::outln!("      {}", replay_command(&c.key(prefix)))?;
        }
    }
    let at = match (a.threshold, session.waymo.is_some()) {
        (Some(t), true) => format!("score cutoff {t}"),
        (Some(t), false) => format!("threshold {t}"),
        (None, true) => "each type's LEVEL_2 best score cutoff".into(),
        (None, false) => "each class's best-MOTA threshold".into(),
    };
    eprintln!(
        "{} of {} cases listed; failure events at {at}: {ids} ID switches, {fp} false positives, {fn_} misses",
        shown.len(),
        cases.iter().filter(|c| of_kind(c)).count()
    );
    match (ev.counts, session.waymo.is_some()) {
        (Some((m, fp, miss)), true) => eprintln!(
            "the Waymo evaluation's LEVEL_2 counts there: {m} mismatches, {fp} false positives, {miss} misses"
        ),
        (Some((e_ids, e_fp, e_fn)), false) => eprintln!(
            "the {} evaluation's counts at these thresholds: {e_ids} ID switches, {e_fp} false positives, {e_fn} misses",
            ev.name
        ),
        (None, _) => {}
    }
    if let Some((_, m)) = ev.hota.iter().find(|(c, _)| c.is_none()) {
        eprintln!(
            "HOTA at each class's best-MOTA threshold (mean over classes): DetA {:.3}, AssA {:.3}, HOTA {:.3} (detection errors lower DetA, association errors AssA)",
            m.deta, m.assa, m.hota
        );
    }
    Ok(())
}
