//! Arguments shared by the subcommands: input selection and tracker flags.

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use anyhow::{bail, Result};
use clap::builder::{PossibleValuesParser, TypedValueParser};
use clap::{Arg, ArgMatches, Args};

use crate::data::results::ScoreTransform;
use crate::tracker::config::{Choice, Preset, TrackerConfig};
use crate::tracker::params::{Kind, Param, Value, PARAMS};

pub use crate::session::input::{demo_dir, waymo_motion, waymo_motion_of_file, Inputs};

/// The input flags, parsed into [`Inputs`] (see [`InputArgs`]).
#[derive(Args, Debug, Clone, Default)]
struct InputFlags {
    /// nuScenes dataroot (frame order, ground truth, ego poses). Default: the bundled demo.
    #[arg(long, value_name = "DIR", conflicts_with = "frames")]
    pub dataroot: Option<PathBuf>,
    /// nuScenes version folder, e.g. v1.0-trainval. Default: from <dataroot>/synth_info.json.
    #[arg(long)]
    pub version: Option<String>,
    /// Split: val, mini_val, ... or a key of <dataroot>/<version>/splits.json.
    #[arg(long)]
    pub split: Option<String>,
    /// Frame order as a frames file {"frames": [{"token", "timestamp", "first"}]} instead of a dataroot.
    #[arg(long, value_name = "FILE")]
    pub frames: Option<PathBuf>,
    /// Detection results (nuScenes format). Default: <dataroot>/detections.json.
    #[arg(long, value_name = "FILE")]
    pub detections: Option<PathBuf>,
    /// How to read detection scores: `none`, `sigmoid` for detectors that write logits, or
    /// `sigmoid:T` with a temperature T > 0 (s = 1 / (1 + e^(−x/T))). Default: as the file has
    /// them, unless they leave [0, 1] and the tracker's score update needs probabilities: then
    /// `sigmoid`, said in one line.
    #[arg(long, value_name = "none|sigmoid|sigmoid:T")]
    pub score_transform: Option<ScoreTransform>,
    /// Map raw scores with a quantile map fitted by `cbmot score-map` (instead of
    /// --score-transform): each score becomes its level among the fitting split's scores.
    #[arg(long, value_name = "FILE")]
    pub score_map: Option<PathBuf>,
    /// Skip (and count) boxes whose class is not one of the ten nuScenes detection classes.
    #[arg(long)]
    pub skip_unknown_classes: bool,
    /// Treat a frame with no entry in the detections file as an empty frame instead of an error.
    #[arg(long)]
    pub missing_frames_empty: bool,
    /// A KITTI tracking root (detections/<detector>_<Class>/, label_02/, the seqmap) instead of
    /// nuScenes input. KITTI detections have no velocities: the default motion model is then
    /// kf-3d. PointRCNN scores are logits: read through a sigmoid when the score update needs it.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["dataroot", "frames", "detections"])]
    pub kitti: Option<PathBuf>,
    /// KITTI sequences: val (the 11-sequence seqmap), train, all, or a list like 0001,0006.
    #[arg(long, default_value = "val", value_name = "SPLIT")]
    pub kitti_split: String,
    /// KITTI detector folder prefix (detections/<detector>_Car/ …).
    #[arg(long, default_value = "pointrcnn")]
    pub kitti_detector: String,
    /// Waymo Open Dataset segments (a segment-*.tfrecord file or a folder of them): each frame's
    /// context, timestamp and vehicle pose, instead of nuScenes input. The detections are an
    /// `Objects` file (--detections DETS.bin) in each frame's vehicle frame.
    #[arg(long, value_name = "PATH", conflicts_with_all = ["dataroot", "frames", "kitti"])]
    pub waymo_frames: Option<PathBuf>,
    /// With --waymo-frames: track signs too (CenterPoint's Waymo tracker, and by default cbmot,
    /// track vehicles, pedestrians and cyclists only).
    #[arg(long, requires = "waymo_frames")]
    pub waymo_signs: bool,
    /// Waymo ground truth: an `Objects` file (e.g. the validation set's gt.bin), or segment
    /// TFRecords with laser labels. Default with --waymo-frames: the segments' own labels.
    /// Without --waymo-frames (with --results TRACKS.bin): the frames are those the two files
    /// name, each in its own vehicle frame (there are no poses).
    #[arg(long, value_name = "PATH", conflicts_with_all = ["dataroot", "frames", "kitti"])]
    pub waymo_gt: Option<PathBuf>,
}

/// The input flags of a command: they parse into the library's [`Inputs`], which the command
/// uses through this wrapper (`a.input.load(…)`, `a.input.detections`).
#[derive(Debug, Clone, Default)]
pub struct InputArgs(pub Inputs);

impl std::ops::Deref for InputArgs {
    type Target = Inputs;
    fn deref(&self) -> &Inputs {
        &self.0
    }
}

impl std::ops::DerefMut for InputArgs {
    fn deref_mut(&mut self) -> &mut Inputs {
        &mut self.0
    }
}

impl From<InputFlags> for Inputs {
    fn from(f: InputFlags) -> Inputs {
        Inputs {
            dataroot: f.dataroot,
            version: f.version,
            split: f.split,
            frames: f.frames,
            detections: f.detections,
            score_transform: f.score_transform,
            score_map: f.score_map,
            skip_unknown_classes: f.skip_unknown_classes,
            missing_frames_empty: f.missing_frames_empty,
            kitti: f.kitti,
            kitti_split: f.kitti_split,
            kitti_detector: f.kitti_detector,
            waymo_frames: f.waymo_frames,
            waymo_signs: f.waymo_signs,
            waymo_gt: f.waymo_gt,
        }
    }
}

impl From<Inputs> for InputFlags {
    fn from(i: Inputs) -> InputFlags {
        InputFlags {
            dataroot: i.dataroot,
            version: i.version,
            split: i.split,
            frames: i.frames,
            detections: i.detections,
            score_transform: i.score_transform,
            score_map: i.score_map,
            skip_unknown_classes: i.skip_unknown_classes,
            missing_frames_empty: i.missing_frames_empty,
            kitti: i.kitti,
            kitti_split: i.kitti_split,
            kitti_detector: i.kitti_detector,
            waymo_frames: i.waymo_frames,
            waymo_signs: i.waymo_signs,
            waymo_gt: i.waymo_gt,
        }
    }
}

impl clap::Args for InputArgs {
    fn augment_args(cmd: clap::Command) -> clap::Command {
        InputFlags::augment_args(cmd)
    }
    fn augment_args_for_update(cmd: clap::Command) -> clap::Command {
        InputFlags::augment_args_for_update(cmd)
    }
}

impl clap::FromArgMatches for InputArgs {
    fn from_arg_matches(m: &ArgMatches) -> Result<Self, clap::Error> {
        InputFlags::from_arg_matches(m).map(|f| InputArgs(f.into()))
    }
    fn update_from_arg_matches(&mut self, m: &ArgMatches) -> Result<(), clap::Error> {
        let mut f = InputFlags::from(self.0.clone());
        f.update_from_arg_matches(m)?;
        self.0 = f.into();
        Ok(())
    }
}

/// A run's label (a subtree name of the recording, repeated in every entity path and log
/// line): 1 to 100 characters, so that a stray 100 kB argument cannot make a 700 MB recording.
pub fn label(s: &str) -> std::result::Result<String, String> {
    match s.chars().count() {
        1..=100 => Ok(s.to_string()),
        0 => Err("a label is 1 to 100 characters, got an empty one".into()),
        n => Err(format!("a label is 1 to 100 characters, got {n}")),
    }
}

/// A clap value parser for a whole number in `LO..=HI`: one message for every such flag,
/// with the value and the range, a negative or a too large one included (issue 28, class 9:
/// "-1" was an unexpected argument, "invalid digit" or "too large to fit"). Pair it with
/// `allow_hyphen_values` so that clap hands "-1" over as a value.
pub fn whole<const LO: u64, const HI: u64>(s: &str) -> std::result::Result<u64, String> {
    let t = s.trim();
    match t.parse::<u64>() {
        Ok(v) if (LO..=HI).contains(&v) => Ok(v),
        _ if t.parse::<i128>().is_ok() => Err(format!("{t} is not in {LO}..={HI}")),
        _ => Err(format!("{t:?} is not a whole number in {LO}..={HI}")),
    }
}

/// Joins a flag that takes a value with a next word that is a number starting with `-`
/// (`--score-decay -inf` → `--score-decay=-inf`), so that clap hands it over as the value and
/// the flag's own parser says what is wrong with it (issue 28, class 9: `-inf`, `-NaN` and
/// `-.5` gave clap's "unexpected argument '-i' found", which names neither flag nor range).
/// `cmd` is the command the words are for; its subcommand is found by the first word that
/// names one.
pub fn join_hyphen_numbers(cmd: &clap::Command, words: Vec<String>) -> Vec<String> {
    let mut cmd = cmd;
    let mut out: Vec<String> = Vec::with_capacity(words.len());
    let mut words = words.into_iter().peekable();
    while let Some(w) = words.next() {
        if let Some(sub) = cmd.find_subcommand(&w) {
            cmd = sub;
        }
        let takes_value = w.strip_prefix("--").filter(|l| !l.contains('=')).is_some_and(|long| {
            cmd.get_arguments().any(|a| a.get_long() == Some(long) && a.get_action().takes_values())
        });
        let negative = words.peek().is_some_and(|n| n.len() > 1 && n.starts_with('-') && n[1..].parse::<f64>().is_ok());
        if takes_value && negative {
            let v = words.next().expect("peeked");
            out.push(format!("{w}={v}"));
        } else {
            out.push(w);
        }
    }
    out
}

/// [`whole`] as a `u32`.
pub fn whole32<const LO: u64, const HI: u64>(s: &str) -> std::result::Result<u32, String> {
    whole::<LO, HI>(s).map(|v| v as u32)
}

/// [`whole`] as a `u8`.
pub fn whole8<const LO: u64, const HI: u64>(s: &str) -> std::result::Result<u8, String> {
    whole::<LO, HI>(s).map(|v| v as u8)
}

/// [`whole`] as a `usize` (a count).
pub fn count<const LO: u64, const HI: u64>(s: &str) -> std::result::Result<usize, String> {
    whole::<LO, HI>(s).map(|v| v as usize)
}

/// A clap value parser for a [`Choice`]: its names are the possible values.
pub fn choice<T: Choice + Send + Sync>() -> impl TypedValueParser<Value = T> {
    PossibleValuesParser::new(T::NAMES).map(|s| T::from_name(&s).expect("one of the possible values"))
}

/// `--preset` and one flag per tracker hyperparameter, all from the parameter table
/// ([`PARAMS`]): the flag is `--{name}`, its help and valid values are the parameter's own.
#[derive(Debug, Clone, Default)]
pub struct TrackerArgs {
    pub preset: Option<Preset>,
    /// The hyperparameters given on the command line, in table order.
    pub overrides: Vec<(&'static Param, Value)>,
}

/// The flag of one hyperparameter, parsed and range-checked by its definition.
pub fn param_arg(p: &'static Param, help: String) -> Arg {
    let help = match p.range_text() {
        Some(r) => format!("{help} ({r})"),
        None => help,
    };
    let arg = Arg::new(p.name).long(p.name).help(help).value_name(p.value_name);
    match p.kind {
        Kind::Choice(names) => arg.value_parser(PossibleValuesParser::new(names).try_map(move |s| p.parse(&s))),
        // Negative thresholds are values, not flags.
        _ => arg.allow_negative_numbers(true).value_parser(move |s: &str| p.parse(s)),
    }
}

impl clap::Args for TrackerArgs {
    fn augment_args(cmd: clap::Command) -> clap::Command {
        let preset = Arg::new("preset")
            .long("preset")
            .help("Starting configuration; every flag below overrides it")
            .value_parser(choice::<Preset>());
        cmd.arg(preset).args(PARAMS.iter().map(|p| param_arg(p, p.help.to_string())))
    }

    fn augment_args_for_update(cmd: clap::Command) -> clap::Command {
        Self::augment_args(cmd)
    }
}

impl clap::FromArgMatches for TrackerArgs {
    fn from_arg_matches(m: &ArgMatches) -> std::result::Result<Self, clap::Error> {
        let mut a = TrackerArgs::default();
        a.update_from_arg_matches(m)?;
        Ok(a)
    }

    fn update_from_arg_matches(&mut self, m: &ArgMatches) -> std::result::Result<(), clap::Error> {
        if let Some(p) = m.get_one::<Preset>("preset") {
            self.preset = Some(*p);
        }
        for p in &PARAMS {
            if let Some(v) = m.get_one::<Value>(p.name) {
                self.overrides.retain(|(q, _)| q.name != p.name);
                self.overrides.push((p, *v));
            }
        }
        Ok(())
    }
}

impl TrackerArgs {
    /// The configuration for this input: [`TrackerArgs::config`], with the point tracker
    /// replaced by kf-3d on KITTI unless `--motion` was given (KITTI detections have no
    /// velocities, so the point tracker would predict no motion), said in one line.
    pub fn config_for(&self, default_preset: Preset, input: &Inputs) -> Result<TrackerConfig> {
        let dataset = crate::session::run::Dataset::of(input);
        Ok(crate::session::run::tracker_config(self.preset.unwrap_or(default_preset), &self.overrides, dataset)?)
    }

    /// Whether the command line set this hyperparameter.
    pub fn gives(&self, name: &str) -> bool {
        self.overrides.iter().any(|(p, _)| p.name == name)
    }

    /// A run's name from its flags: the preset, then each flag given and its value
    /// (`ab3dmot_score-decay_0.2`), so that a run with changed settings is not named as the preset.
    pub fn label(&self, default_preset: Preset) -> String {
        let mut label = self.preset.unwrap_or(default_preset).name().to_string();
        for (p, v) in &self.overrides {
            label.push_str(&format!("_{}_{}", p.name, p.show(*v)));
        }
        label
    }

    pub fn config(&self, default_preset: Preset) -> Result<TrackerConfig> {
        let nuscenes = crate::session::run::Dataset::NuScenes;
        Ok(crate::session::run::tracker_config(self.preset.unwrap_or(default_preset), &self.overrides, nuscenes)?)
    }
}

/// `--results` replays another tracker's output: tracker and fusion flags would change
/// nothing in it, so they are refused rather than ignored.
pub fn refuse_tracker_flags(t: &TrackerArgs, f: &FusionArgs) -> Result<()> {
    let mut set: Vec<String> = t.preset.map(|_| "--preset".to_string()).into_iter().collect();
    set.extend(t.overrides.iter().map(|(p, _)| format!("--{}", p.name)));
    if f.fusion.is_some() {
        set.push("--fusion".into());
    }
    if !set.is_empty() {
        bail!(
            "--results replays another tracker's output: {} would change nothing in it (drop {}, or leave out --results to run cbmot's tracker)",
            set.join(", "),
            if set.len() == 1 { "it" } else { "them" }
        );
    }
    Ok(())
}

/// The default run name of a results file or folder: `results_<its name>`.
pub fn results_label(p: &Path) -> String {
    let name = p.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    crate::record::layout::sanitize(&format!("results_{name}"))
}

/// The arguments (clap ids) the last parsed command line gave, whatever their values: a flag
/// given its default value is still given. The refusals of flags without effect compared with
/// the default, so `track --iou-thresholds 0.25,0.5,0.7` without `--eval` slipped them.
static ON_COMMAND_LINE: std::sync::Mutex<Vec<String>> = std::sync::Mutex::new(Vec::new());

/// Notes the subcommand's arguments that came from the command line (not defaults).
pub fn note_command_line(matches: &clap::ArgMatches) {
    use clap::parser::ValueSource;
    let Some((_, sub)) = matches.subcommand() else { return };
    let ids = sub.ids().filter(|id| sub.value_source(id.as_str()) == Some(ValueSource::CommandLine));
    let ids: Vec<String> = ids.map(|id| id.to_string()).collect();
    *ON_COMMAND_LINE.lock().unwrap_or_else(|e| e.into_inner()) = ids;
}

/// Whether the command line gave the flag `--some-flag` (its clap id is `some_flag`; see
/// [`note_command_line`]).
pub fn on_command_line(flag: &str) -> bool {
    let id = flag.trim_start_matches('-').replace('-', "_");
    ON_COMMAND_LINE.lock().unwrap_or_else(|e| e.into_inner()).contains(&id)
}

/// The names of the flags whose condition holds (the flags a command line set), in order.
pub fn flags_given(flags: &[(&'static str, bool)]) -> Vec<&'static str> {
    flags.iter().filter_map(|&(name, set)| set.then_some(name)).collect()
}

/// Late fusion with camera tracklets (off unless `--fusion` is given; `cbmot fuse` turns it on).
#[derive(Args, Debug, Clone, Default)]
pub struct FusionArgs {
    /// Fuse the LIDAR tracklets with camera tracklets by this rule (confidence = the paper's).
    #[arg(long, value_parser = choice::<crate::fusion::FusionRule>(), value_name = "RULE")]
    pub fusion: Option<crate::fusion::FusionRule>,
    /// Camera tracklets (tracking-results format). Default: <dataroot>/camera_tracks.json.
    #[arg(long, value_name = "FILE")]
    pub camera: Option<PathBuf>,
    #[arg(long, value_name = "SIGMA", help = fusion_help("decay-lidar", "σ₁: decay of LIDAR tracklet scores in the fusion"))]
    pub decay_lidar: Option<f64>,
    #[arg(long, value_name = "SIGMA", help = fusion_help("decay-camera", "σ₂: decay of camera tracklet scores in the fusion"))]
    pub decay_camera: Option<f64>,
    /// ★: decay only tracklets the other modality did not confirm (the authors' fusion run).
    #[arg(long)]
    pub star: bool,
    #[arg(long, value_name = "TH", help = fusion_help("fusion-dlt-th", "θ_f: fused items scoring below it are dropped"))]
    pub fusion_dlt_th: Option<f64>,
    #[arg(long, value_name = "FACTOR", help = fusion_help("fusion-v-min", "Velocity gate: minimum factor"))]
    pub fusion_v_min: Option<f64>,
    #[arg(long, value_name = "FACTOR", help = fusion_help("fusion-v-max", "Velocity gate: maximum factor (≥ --fusion-v-min)"))]
    pub fusion_v_max: Option<f64>,
    #[arg(long, value_name = "W", help = fusion_help("fusion-v-weight", "Velocity gate: exponent w of (speed / median speed)"))]
    pub fusion_v_weight: Option<f64>,
    /// Reproduce the reference implementation's fusion exactly, ID defects included (IDs "3.0",
    /// lost ID merges, duplicate IDs in a frame).
    #[arg(long)]
    pub reference_compat: bool,
}

/// A fusion flag's help: what it is, its range and its default, from the fusion's own
/// definitions (issue 28, class 2: every numeric flag states its range in `--help`).
fn fusion_help(flag: &str, what: &str) -> String {
    let defaults = crate::fusion::FusionConfig::default().numeric_flags();
    let default = defaults.iter().find(|(n, _)| *n == flag).map_or(f64::NAN, |(_, v)| *v);
    format!("{what}; in [0, {}] (default {default})", crate::fusion::FusionConfig::max_of(flag))
}

impl FusionArgs {
    /// The fusion configuration, or None when fusion is off (`default_rule` for `cbmot fuse`).
    pub fn config(
        &self,
        default_rule: Option<crate::fusion::FusionRule>,
    ) -> Result<Option<crate::fusion::FusionConfig>> {
        let Some(rule) = self.fusion.or(default_rule) else {
            let given = flags_given(&[
                ("--camera", self.camera.is_some()),
                ("--decay-lidar", self.decay_lidar.is_some()),
                ("--decay-camera", self.decay_camera.is_some()),
                ("--star", self.star),
                ("--fusion-dlt-th", self.fusion_dlt_th.is_some()),
                ("--fusion-v-min", self.fusion_v_min.is_some()),
                ("--fusion-v-max", self.fusion_v_max.is_some()),
                ("--fusion-v-weight", self.fusion_v_weight.is_some()),
                ("--reference-compat", self.reference_compat),
            ]);
            if !given.is_empty() {
                bail!("fusion options ({}) given without --fusion RULE (or use `cbmot fuse`)", given.join(", "));
            }
            return Ok(None);
        };
        let mut c = crate::fusion::FusionConfig {
            rule,
            star: self.star,
            reference_compat: self.reference_compat,
            ..Default::default()
        };
        if let Some(v) = self.decay_lidar {
            c.decay_lidar = v;
        }
        if let Some(v) = self.decay_camera {
            c.decay_camera = v;
        }
        if let Some(v) = self.fusion_dlt_th {
            c.dlt_th = v;
        }
        if let Some(v) = self.fusion_v_min {
            c.v_min = v;
        }
        if let Some(v) = self.fusion_v_max {
            c.v_max = v;
        }
        if let Some(v) = self.fusion_v_weight {
            c.v_weight = v;
        }
        c.validate().map_err(anyhow::Error::msg)?;
        Ok(Some(c))
    }

    /// The camera tracklet file: the flag, or the dataroot's camera_tracks.json.
    pub fn camera_path(&self, input: &Inputs) -> Result<PathBuf> {
        Ok(crate::session::camera_path(self.camera.as_deref(), input)?)
    }

    /// The camera tracklets for `frames` when `fusion` is on (none otherwise).
    pub fn cameras(
        &self,
        fusion: &Option<crate::fusion::FusionConfig>,
        input: &Inputs,
        frames: &[crate::detections::Frame],
    ) -> Result<Vec<Vec<crate::fusion::CameraBox>>> {
        self.cameras_of(fusion, input, frames, &HashSet::new())
    }

    /// [`Self::cameras`] for a crop of the input: `elsewhere` holds the tokens of the frames
    /// left out (the camera file's entries for them are expected, not warned about).
    pub fn cameras_of(
        &self,
        fusion: &Option<crate::fusion::FusionConfig>,
        input: &Inputs,
        frames: &[crate::detections::Frame],
        elsewhere: &HashSet<String>,
    ) -> Result<Vec<Vec<crate::fusion::CameraBox>>> {
        let fusion = fusion.clone().map(|config| crate::session::Fusion { config, camera: self.camera.clone() });
        Ok(crate::session::camera_tracks(fusion.as_ref(), input, frames, elsewhere)?)
    }

    /// Reads the camera tracklets for `frames` (warnings said), fusion on or not (`cbmot fuse`).
    pub fn load(
        &self,
        input: &Inputs,
        frames: &[crate::detections::Frame],
    ) -> Result<Vec<Vec<crate::fusion::CameraBox>>> {
        Ok(crate::session::read_camera_tracks(self.camera.as_deref(), input, frames, &HashSet::new())?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_fusion_flag_without_fusion_is_refused() {
        type Set = fn(&mut FusionArgs);
        let flags: [(&str, Set); 9] = [
            ("--camera", |a| a.camera = Some("c.json".into())),
            ("--decay-lidar", |a| a.decay_lidar = Some(0.1)),
            ("--decay-camera", |a| a.decay_camera = Some(0.1)),
            ("--star", |a| a.star = true),
            ("--fusion-dlt-th", |a| a.fusion_dlt_th = Some(0.1)),
            ("--fusion-v-min", |a| a.fusion_v_min = Some(0.5)),
            ("--fusion-v-max", |a| a.fusion_v_max = Some(1.5)),
            ("--fusion-v-weight", |a| a.fusion_v_weight = Some(0.5)),
            ("--reference-compat", |a| a.reference_compat = true),
        ];
        assert_eq!(FusionArgs::default().config(None).unwrap(), None);
        for (name, set) in flags {
            let mut a = FusionArgs::default();
            set(&mut a);
            let e = a.config(None).expect_err(name).to_string();
            assert!(e.contains(name) && e.contains("without --fusion"), "{name}: {e}");
            // With a rule (or `cbmot fuse`'s default) the same flag is taken.
            assert!(a.config(Some(crate::fusion::FusionRule::Confidence)).unwrap().is_some(), "{name}");
        }
    }
}
