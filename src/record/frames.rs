//! The frame loop `replay` and `compare` share: each run steps its pipeline on every frame (the
//! tracker needs the whole scene), and the recorded frames are logged with the time set here.

use std::sync::atomic::{AtomicBool, Ordering};

use rerun::RecordingStream;

use super::run::{FrameView, FusionView, RunRecorder};
use super::Recording;
use crate::data::kitti::IMAGE_2 as KITTI_IMAGE;
use crate::data::nuscenes::GtSample;
use crate::detections::Frame;
use crate::eval::nuscenes::FrameEvent;
use crate::fusion::{FusionTrace, Pipeline, Step};
use crate::tracker::replayed::Replayed;
use crate::tracker::trace::FrameTrace;

/// The frames a recording walks through.
pub struct Input<'a> {
    pub frames: &'a [Frame],
    /// Frames to record (the others are tracked but not logged).
    pub recorded: &'a [bool],
    /// Scene index of each frame.
    pub scene_of: &'a [u32],
    pub scene_names: &'a [String],
    /// Per frame: its ground truth, if any.
    pub gt: Vec<Option<&'a GtSample>>,
    /// Per frame: where the ego is, when the input knows (the view is centred on it).
    pub egos: Vec<Option<super::view::Ego>>,
    /// The sensor data of the frames (points and images), recorded beside the runs.
    pub sensors: Option<&'a crate::data::sensors::Sensors>,
    pub point_style: super::sensors::PointStyle,
    /// Per scene: the camera's 3×4 projection matrix (KITTI image 2), drawn as a frustum.
    pub cameras: Vec<Option<[f64; 12]>>,
}

/// What a run steps: the tracker (and fusion) on the detections, or another tracker's results.
pub enum Source<'a> {
    Tracker(Pipeline<'a>),
    Results(Replayed<'a>),
}

impl<'a> From<Pipeline<'a>> for Source<'a> {
    fn from(p: Pipeline<'a>) -> Self {
        Source::Tracker(p)
    }
}

impl<'a> From<Replayed<'a>> for Source<'a> {
    fn from(r: Replayed<'a>) -> Self {
        Source::Results(r)
    }
}

impl<'a> Source<'a> {
    /// `given` results replayed, else the tracker `cfg` (fused with `fusion`) on `frames`.
    pub fn of(
        given: Option<&'a [Vec<crate::tracker::OutputBox>]>,
        cfg: &crate::tracker::config::TrackerConfig,
        fusion: Option<(&crate::fusion::FusionConfig, &'a [Vec<crate::fusion::CameraBox>])>,
        frames: &'a [Frame],
    ) -> Self {
        match given {
            Some(outputs) => Source::Results(Replayed::new(frames, outputs)),
            None => Source::Tracker(Pipeline::new(cfg, fusion, frames)),
        }
    }

    /// With the results' tracker's decisions (none: only what it wrote is known).
    pub fn with_decisions(self, decisions: Option<&'a crate::tracker::replayed::Decisions>) -> Self {
        match self {
            Source::Results(r) => Source::Results(r.with_decisions(decisions)),
            s => s,
        }
    }

    fn step(&mut self, i: usize, trace: &mut FrameTrace, ftrace: &mut FusionTrace) -> Step {
        match self {
            Source::Tracker(p) => p.step(i, Some(trace), Some(ftrace)),
            Source::Results(r) => Step { lidar: r.step(i, Some(trace)), fused: None },
        }
    }

    fn cams(&self, i: usize) -> &[crate::fusion::CameraBox] {
        match self {
            Source::Tracker(p) => p.cams(i),
            Source::Results(_) => &[],
        }
    }
}

/// One run of a recording: what it steps, its recorder and its failure events per frame.
pub struct Run<'a> {
    pub source: Source<'a>,
    pub recorder: RunRecorder,
    pub events: Vec<Option<&'a [FrameEvent]>>,
    trace: FrameTrace,
    ftrace: FusionTrace,
}

impl<'a> Run<'a> {
    pub fn new(source: impl Into<Source<'a>>, recorder: RunRecorder, events: Vec<Option<&'a [FrameEvent]>>) -> Self {
        Run { source: source.into(), recorder, events, trace: FrameTrace::default(), ftrace: FusionTrace::default() }
    }
}

/// What a frame hook sees of a frame.
pub struct Recorded<'s> {
    pub frame_index: i64,
    pub timestamp: f64,
    /// The frame starts a scene of the input (not merely of the recorded window).
    pub first: bool,
    /// The frame is logged (inside the recorded window); the hook sees the others too, as
    /// state before the window matters (which track a box continues).
    pub recorded: bool,
    /// Each run's step and recorder.
    pub steps: Vec<&'s Step>,
    pub recorders: Vec<&'s RunRecorder>,
}

#[derive(Debug, thiserror::Error)]
pub enum LoopError {
    #[error("interrupted: no recording written")]
    Interrupted,
    #[error("recording: {0}")]
    Stream(#[from] rerun::RecordingStreamError),
}

/// What the sensor data of a recording came to: bytes by kind, and the files that could not
/// be read (the frame is recorded without them).
#[derive(Debug, Default)]
pub struct SensorTally {
    pub bytes: super::sensors::SensorBytes,
    pub frames: usize,
    pub unreadable: Vec<String>,
}

/// Steps every run through every frame and logs the recorded ones (setting the `frame` and
/// `time` timelines), then calls `hook` for each frame (told whether it was recorded); ends
/// the runs. Returns the number of frames recorded and what their sensor data came to.
/// `stop` (Ctrl-C) ends the loop with [`LoopError::Interrupted`].
pub fn record(
    recording: &Recording,
    input: &Input,
    runs: &mut [Run],
    stop: &AtomicBool,
    hook: impl FnMut(&RecordingStream, &Recorded) -> Result<(), rerun::RecordingStreamError>,
) -> Result<(usize, SensorTally), LoopError> {
    // The sensor files of the recorded frames are read (and their points placed) one frame
    // ahead on another thread: they are most of a recording's bytes.
    std::thread::scope(|scope| {
        let (tx, rx) = std::sync::mpsc::sync_channel::<Sensed>(2);
        if input.sensors.is_some() {
            scope.spawn(move || {
                for i in (0..input.frames.len()).filter(|&i| input.recorded[i]) {
                    if tx.send(read_sensors(input, i)).is_err() {
                        break;
                    }
                }
            });
        } else {
            drop(tx);
        }
        record_frames(recording, input, runs, stop, hook, &rx)
    })
}

/// What the frame loop carries from frame to frame: the scene whose camera was logged last,
/// and the sensor data's tally.
#[derive(Default)]
struct LoopState {
    cam_scene: Option<u32>,
    tally: SensorTally,
}

use crate::data::sensors::Shot;

/// A recorded frame's sensor data as read, and the files that could not be.
type Sensed = (Option<super::sensors::SensorFrame>, Vec<String>);

fn record_frames(
    recording: &Recording,
    input: &Input,
    runs: &mut [Run],
    stop: &AtomicBool,
    mut hook: impl FnMut(&RecordingStream, &Recorded) -> Result<(), rerun::RecordingStreamError>,
    sensed: &std::sync::mpsc::Receiver<Sensed>,
) -> Result<(usize, SensorTally), LoopError> {
    let mut state = LoopState::default();
    let rec = recording.stream();
    for r in runs.iter() {
        r.recorder.begin(rec)?;
    }
    let mut n_rec = 0usize;
    let mut steps: Vec<Step> = Vec::with_capacity(runs.len());
    for (i, f) in input.frames.iter().enumerate() {
        if stop.load(Ordering::SeqCst) || crate::stop::requested() {
            return Err(LoopError::Interrupted);
        }
        steps.clear();
        for r in runs.iter_mut() {
            steps.push(r.source.step(i, &mut r.trace, &mut r.ftrace));
        }
        if input.recorded[i] {
            // The reader sends every recorded frame's, in order (none without sensor data).
            let (frame, unreadable) = sensed.recv().unwrap_or_default();
            state.tally.unreadable.extend(unreadable);
            state.tally.frames += frame.is_some() as usize;
            log_frame(recording, input, runs, &steps, i, frame, &mut state)?;
            n_rec += 1;
        } else {
            for (r, step) in runs.iter_mut().zip(&steps) {
                if let Some(fused) = &step.fused {
                    r.recorder.unrecorded(input.scene_of[i], fused);
                }
            }
        }
        let seen = Recorded {
            frame_index: i as i64,
            timestamp: f.timestamp,
            first: f.first || i == 0,
            recorded: input.recorded[i],
            steps: steps.iter().collect(),
            recorders: runs.iter().map(|r| &r.recorder).collect(),
        };
        hook(rec, &seen)?;
    }
    for r in runs.iter_mut() {
        r.recorder.finish(rec)?;
    }
    Ok((n_rec, state.tally))
}

/// Reads frame `i`'s sensor files: the key-frame sweep's points first. A file that cannot be
/// read is left out and named.
fn read_sensors(input: &Input, i: usize) -> Sensed {
    let mut unreadable = Vec::new();
    let Some(fs) = input.sensors.and_then(|s| s.frames.get(i)) else { return (None, unreadable) };
    if fs.is_empty() {
        return (None, unreadable);
    }
    let mut f = super::sensors::SensorFrame::default();
    if let Some((at, to_global)) = &fs.waymo {
        let channels = input.sensors.map(|s| s.channels.as_slice()).unwrap_or_default();
        match crate::data::waymo::sensors::read(at, to_global, channels) {
            Ok(s) => {
                f.key_points = s.points.as_ref().map(Vec::len);
                f.points = s.points.unwrap_or_default();
                f.images = s.shots.into_iter().map(|(shot, data)| (shot, data, "image/jpeg")).collect();
                unreadable.extend(s.faults);
            }
            // Nothing of the frame was read: it does not count as a frame with sensor data.
            Err(e) => {
                unreadable.push(e.to_string());
                return (None, unreadable);
            }
        }
    }
    for (k, s) in fs.sweeps.iter().enumerate() {
        match crate::data::sensors::sweep_points(s) {
            Ok(pts) => {
                if k == 0 {
                    f.key_points = Some(pts.len());
                }
                f.points.extend(pts);
            }
            Err(e) => unreadable.push(e.to_string()),
        }
    }
    for shot in &fs.shots {
        match crate::data::sensors::read_image(&shot.file) {
            // A size the index could not read (KITTI's `.png` that is a JPEG): from the file.
            Ok((data, media)) if shot.width == 0 => match crate::data::sensors::image_size(&data) {
                Some((width, height)) => f.images.push((Shot { width, height, ..shot.clone() }, data, media)),
                None => unreadable.push(format!("{}: an image whose size cannot be read", shot.file.display())),
            },
            Ok((data, media)) => f.images.push((shot.clone(), data, media)),
            Err(e) => unreadable.push(e.to_string()),
        }
    }
    (Some(f), unreadable)
}

/// Logs frame `i` of every run (its steps done): sets the time, the camera at a scene's first
/// recorded frame, and each run's frame view.
fn log_frame(
    recording: &Recording,
    input: &Input,
    runs: &mut [Run],
    steps: &[Step],
    i: usize,
    sensed: Option<super::sensors::SensorFrame>,
    state: &mut LoopState,
) -> Result<(), rerun::RecordingStreamError> {
    let LoopState { cam_scene, tally } = state;
    let rec = recording.stream();
    let f = &input.frames[i];
    let scene_index = input.scene_of[i];
    recording.set_time(i as i64, f.timestamp);
    let mut sensed = sensed;
    if let Some(all) = input.sensors {
        // The view the runs show this frame in (they centre it on the same ego). A frame
        // without sensor files clears the last one's.
        let view = input.egos[i].as_ref().map_or(super::View::default(), super::View::of_ego);
        let s = sensed.get_or_insert_with(Default::default);
        tally.bytes += super::sensors::log_frame(rec, s, &view, &input.point_style, &all.channels)?;
    }
    // Counts only from a key-frame sweep that was read.
    let key_points = sensed.as_ref().and_then(|s| Some(&s.points[..s.key_points?]));
    let new_scene = *cam_scene != Some(scene_index);
    *cam_scene = Some(scene_index);
    for (r, step) in runs.iter_mut().zip(steps) {
        if new_scene {
            if let Some(Some(p)) = input.cameras.get(scene_index as usize) {
                r.recorder.camera(rec, p, KITTI_IMAGE.0, KITTI_IMAGE.1)?;
            }
        }
        let gt = input.gt[i];
        let fusion = step.fused.as_ref().map(|fu| FusionView { cams: r.source.cams(i), trace: &r.ftrace, fused: fu });
        let view = FrameView {
            frame_index: i as i64,
            timestamp: f.timestamp,
            scene_index,
            scene: &input.scene_names[scene_index as usize],
            frame: f,
            trace: &r.trace,
            out: &step.lidar,
            ego: input.egos[i],
            gt,
            events: r.events.get(i).copied().flatten(),
            fusion,
            lidar: key_points,
        };
        r.recorder.frame(rec, &view)?;
    }
    Ok(())
}
