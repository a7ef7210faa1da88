//! Another tracker's results, read for the debugger (`replay --results`, `failures --results`):
//! per frame of the input, the boxes it wrote, under its own IDs. Whole-number IDs are kept as
//! they are (T12 is the file's "12"); a file with other IDs ("car_12", UUIDs) gets numbers in
//! order of first sight, and [`GivenTracks::names`] maps them back.

use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};

use super::error::{Error, Result};
use super::kitti::{class_of, frame_of_token, read_label_rows, results_file, Integers};
use crate::detections::{DetRef, Frame};
use crate::tracker::OutputBox;

/// A results file (nuScenes JSON) or folder (KITTI `<seq>.txt`), aligned with a session's frames.
#[derive(Clone, Debug)]
pub struct GivenTracks {
    /// The file or folder given.
    pub path: PathBuf,
    /// The files read (one per sequence on KITTI), for the recording's input table.
    pub files: Vec<PathBuf>,
    /// Per frame of the session, the boxes written there.
    pub outputs: Vec<Vec<OutputBox>>,
    /// When the file's IDs are not all whole numbers: `names[n]` is the file's ID of T<n>.
    pub names: Option<Vec<String>>,
    /// KITTI results: evaluated from their files, as `cbmot eval --kitti` does.
    pub kitti: bool,
    /// Waymo results: the objects as read (vehicle frame), evaluated as `cbmot eval
    /// --waymo-gt` does, not rebuilt from the world-frame boxes.
    pub waymo: Option<std::sync::Arc<Vec<crate::data::waymo::WaymoObject>>>,
    /// What a user should know about the file (boxes outside the input, frames it leaves empty).
    pub notes: Vec<String>,
    /// Per frame, what the tracker said it decided (a decisions file), when given.
    pub decisions: Option<Vec<crate::tracker::replayed::FrameDecisions>>,
}

impl GivenTracks {
    /// Reads nuScenes tracking results for `frames` (by sample token). Samples of other scenes
    /// are left out; a file with no sample of the input is an error (another split, another
    /// dataroot). IDs restart nowhere: a file's ID names one track.
    pub fn read_nuscenes(path: &Path, frames: &[Frame]) -> Result<GivenTracks> {
        let raw = crate::eval::input::parse_tracking_file(path)?;
        let set = super::results::validate_tracking(path, raw)?;
        let pos: HashMap<&str, usize> = frames.iter().enumerate().map(|(i, f)| (f.token.as_str(), i)).collect();
        let mut rows: Vec<Vec<(&super::results::TrackingBox, u32)>> = vec![Vec::new(); frames.len()];
        for (token, boxes) in &set.samples {
            if let Some(&i) = pos.get(token.as_str()) {
                rows[i] = boxes.iter().enumerate().map(|(k, b)| (b, k as u32)).collect();
            }
        }
        let covered = set.samples.iter().filter(|(t, _)| pos.contains_key(t.as_str())).count();
        // The evaluation's own limit: a file it refuses is refused here too, not half-evaluated.
        if let Some((t, b)) = set.samples.iter().find(|(_, b)| b.len() > crate::eval::nuscenes::MAX_BOXES_PER_SAMPLE) {
            return Err(Error::file(
                path,
                format!(
                    "sample {t} has {} boxes, more than the {} allowed",
                    b.len(),
                    crate::eval::nuscenes::MAX_BOXES_PER_SAMPLE
                ),
            ));
        }
        // The evaluation's rule too (`cbmot eval` refuses such a file): the devkit knows the
        // seven tracking classes only, and a barrier's box has no class range to filter it by.
        for (t, boxes) in &set.samples {
            if let Some((k, b)) = boxes.iter().enumerate().find(|(_, b)| !b.class.is_tracking()) {
                let msg = crate::detections::Class::not_tracking(b.class.name());
                return Err(Error::field(path, super::error::record(t, k), "tracking_name", msg));
            }
        }
        if covered == 0 {
            return Err(Error::file(
                path,
                format!(
                    "none of its {} samples is a frame of the input (another split or dataroot? --dataroot, --version, --split choose the frames)",
                    set.samples.len()
                ),
            ));
        }
        let mut ids = Ids::new(rows.iter().flatten().map(|(b, _)| b.id.as_str()));
        let outputs = rows
            .iter()
            .enumerate()
            .map(|(i, r)| {
                r.iter()
                    .map(|&(b, k)| OutputBox {
                        id: ids.number(&b.id),
                        class: b.class,
                        score: b.score,
                        geom: b.geom,
                        src: DetRef { frame: i as u32, index: k },
                    })
                    .collect()
            })
            .collect();
        let mut notes = Vec::new();
        if covered < set.samples.len() {
            notes.push(format!(
                "{}: {} of its {} samples are no frame of the input (another split or scene?): left out",
                path.display(),
                set.samples.len() - covered,
                set.samples.len()
            ));
        }
        let twice: usize =
            rows.iter().map(|r| r.len() - r.iter().map(|(b, _)| &b.id).collect::<HashSet<_>>().len()).sum();
        if twice > 0 {
            notes.push(format!(
                "{}: {twice} boxes repeat a tracking_id already written in their sample (one ID, two boxes in a frame)",
                path.display()
            ));
        }
        if covered < frames.len() {
            notes.push(format!(
                "{} of the input's {} frames have no entry in the results: shown without tracks",
                frames.len() - covered,
                frames.len()
            ));
        }
        Ok(GivenTracks::of_file(path, outputs, ids, None, notes))
    }

    /// Reads a KITTI results folder (`<seq>.txt` per sequence of `frames`, AB3DMOT's rows with
    /// a score column) in the tracker's frame (x forward, y left, z up at the sensor). Rows of
    /// classes other than Car, Pedestrian and Cyclist are left out, as the evaluation does.
    pub fn read_kitti(dir: &Path, frames: &[Frame]) -> Result<GivenTracks> {
        let index: HashMap<(&str, u32), usize> =
            frames.iter().enumerate().map(|(i, f)| ((f.scene.as_str(), frame_of_token(&f.token)), i)).collect();
        let mut outputs: Vec<Vec<OutputBox>> = vec![Vec::new(); frames.len()];
        let (mut files, mut notes) = (Vec::new(), Vec::new());
        let mut seqs: Vec<&str> = frames.iter().map(|f| f.scene.as_str()).collect();
        seqs.dedup();
        for seq in seqs {
            let p = results_file(dir, seq, "sequence of the input; --kitti-split chooses them")?;
            let (mut outside, mut other) = (0usize, 0usize);
            for (k, r) in read_label_rows(&p, Integers::Script, true)?.into_iter().enumerate() {
                let Some(class) = class_of(&r.kind) else {
                    other += 1;
                    continue;
                };
                let Some(&i) = index.get(&(seq, r.frame)) else {
                    outside += 1;
                    continue;
                };
                let id = u32::try_from(r.track_id).map_err(|_| {
                    let why = if r.track_id < 0 { "negative" } else { "over 4294967295, the largest ID kept" };
                    Error::field(&p, format!("frame {}", r.frame), "track_id", format!("{} is {why}", r.track_id))
                })?;
                let score = r.score.ok_or_else(|| {
                    Error::field(
                        &p,
                        format!("frame {}", r.frame),
                        "score",
                        "missing: results rows have 18 columns, the last the score",
                    )
                })?;
                outputs[i].push(OutputBox {
                    id,
                    class,
                    score,
                    geom: r.cam.geom(),
                    src: DetRef { frame: i as u32, index: k as u32 },
                });
            }
            if outside > 0 {
                notes.push(format!(
                    "{}: {outside} rows in frames past the sequence's input frames, left out",
                    p.display()
                ));
            }
            if other > 0 {
                notes.push(format!(
                    "{}: {other} rows of other classes than Car, Pedestrian, Cyclist, left out",
                    p.display()
                ));
            }
            files.push(p);
        }
        Ok(GivenTracks {
            path: dir.to_owned(),
            files,
            outputs,
            names: None,
            kitti: true,
            waymo: None,
            notes,
            decisions: None,
        })
    }

    /// Reads Waymo tracking results (an `Objects` file, vehicle frame) for `frames`, whose
    /// poses and (context, timestamp) keys are given: boxes go to the tracker's (world) frame.
    /// Objects of other frames are left out and counted; a file with none of the frames is an
    /// error. A file's ID names one track within its context (the metric's rule).
    /// `elsewhere`: the tokens of the input's frames that the session leaves out (`--scene`),
    /// whose objects are left out without a word.
    pub fn read_waymo(
        path: &Path,
        frames: &[Frame],
        poses: &[crate::data::waymo::input::Pose],
        keys: &[(String, i64)],
        elsewhere: &HashSet<String>,
    ) -> Result<GivenTracks> {
        use crate::data::waymo::{input, read_objects, Role};
        let objects = read_objects(path, Role::Results)?;
        let index: HashMap<(&str, i64), usize> =
            keys.iter().enumerate().map(|(i, (c, t))| ((c.as_str(), *t), i)).collect();
        let placed: Vec<(usize, usize)> = objects
            .iter()
            .enumerate()
            .filter_map(|(k, o)| index.get(&(o.context.as_str(), o.timestamp)).map(|&i| (i, k)))
            .collect();
        let left_out = objects.iter().filter(|o| elsewhere.contains(&input::token(&o.context, o.timestamp))).count();
        if placed.is_empty() && left_out == 0 && !objects.is_empty() {
            return Err(Error::file(
                path,
                format!("none of its {} objects is in a frame of the input (other segments?)", objects.len()),
            ));
        }
        let mut rows: Vec<Vec<usize>> = vec![Vec::new(); frames.len()];
        for &(i, k) in &placed {
            rows[i].push(k);
        }
        // Numbered over the whole file, so that a --scene crop keeps the whole list's numbers.
        let mut ids = Ids::new(objects.iter().map(|o| o.id.as_str()));
        for o in &objects {
            ids.number(&o.id);
        }
        let outputs: Vec<Vec<OutputBox>> = rows
            .iter()
            .enumerate()
            .map(|(i, r)| {
                r.iter()
                    .map(|&k| {
                        let o = &objects[k];
                        OutputBox {
                            id: ids.number(&o.id),
                            class: input::tracker_class(o.kind, true).expect("every type has a class"),
                            score: o.score as f64,
                            geom: input::box_to_world(&poses[i], &o.bx, o.speed),
                            src: DetRef { frame: i as u32, index: k as u32 },
                        }
                    })
                    .collect()
            })
            .collect();
        let mut notes = Vec::new();
        if placed.len() + left_out < objects.len() {
            notes.push(format!(
                "{}: {} of its {} objects are in no frame of the input (other segments?): left out",
                path.display(),
                objects.len() - placed.len() - left_out,
                objects.len()
            ));
        }
        let twice: usize = rows
            .iter()
            .map(|r| r.len() - r.iter().map(|&k| objects[k].id.as_str()).collect::<HashSet<_>>().len())
            .sum();
        if twice > 0 {
            notes.push(format!(
                "{}: {twice} objects repeat an ID already in their frame: as the official metric does, only the first is evaluated (waymo-eval §1.2)",
                path.display()
            ));
        }
        Ok(GivenTracks::of_file(path, outputs, ids, Some(std::sync::Arc::new(objects)), notes))
    }

    /// The number the recording gives the file's ID `name` (see [`GivenTracks::names`]).
    pub fn numbers(&self) -> impl Fn(&str) -> Option<u32> + '_ {
        let by_name: Option<HashMap<&str, u32>> =
            self.names.as_ref().map(|n| n.iter().enumerate().map(|(i, s)| (s.as_str(), i as u32)).collect());
        move |name: &str| match &by_name {
            Some(m) => m.get(name).copied(),
            None => name.parse().ok(),
        }
    }

    /// The tracks of one results file (nuScenes JSON, Waymo `Objects`), numbered by `ids`.
    fn of_file(
        path: &Path,
        outputs: Vec<Vec<OutputBox>>,
        ids: Ids,
        waymo: Option<std::sync::Arc<Vec<crate::data::waymo::WaymoObject>>>,
        notes: Vec<String>,
    ) -> GivenTracks {
        GivenTracks {
            path: path.to_owned(),
            files: vec![path.to_owned()],
            outputs,
            names: ids.names(),
            kitti: false,
            waymo,
            notes,
            decisions: None,
        }
    }

    /// The tracks of the frames `keep` says (a crop to whole scenes of the frames read).
    pub fn keep(&self, keep: impl Iterator<Item = bool>) -> GivenTracks {
        fn kept<T: Clone>(v: &[T], keep: &[bool]) -> Vec<T> {
            v.iter().zip(keep).filter(|(_, k)| **k).map(|(o, _)| o.clone()).collect()
        }
        let keep: Vec<bool> = keep.collect();
        let decisions = self.decisions.as_deref().map(|d| kept(d, &keep));
        GivenTracks { outputs: kept(&self.outputs, &keep), decisions, ..self.clone() }
    }

    /// With the tracker's decisions on these frames ([`super::decisions::read`]); its notes said.
    pub fn read_decisions(&mut self, path: &Path, frames: &[Frame]) -> Result<Vec<String>> {
        let (d, notes) = super::decisions::read(path, frames, self)?;
        self.decisions = Some(d);
        Ok(notes)
    }

    /// The file's own name of tracker ID `id`.
    pub fn name(&self, id: u32) -> String {
        match &self.names {
            Some(n) => n.get(id as usize).cloned().unwrap_or_else(|| id.to_string()),
            None => id.to_string(),
        }
    }
}

/// The numbers of a file's IDs: the IDs themselves when every one is a whole number that fits,
/// else numbers in order of first sight.
struct Ids {
    numbered: Option<HashMap<String, u32>>,
    names: Vec<String>,
}

impl Ids {
    fn new<'a>(all: impl Iterator<Item = &'a str> + Clone) -> Ids {
        // Only the canonical spelling: "053" and "+53" are other IDs than "53" to an evaluation.
        let whole = all.clone().all(|s| s.parse::<u32>().is_ok_and(|n| n < u32::MAX && n.to_string() == s));
        Ids { numbered: (!whole).then(HashMap::new), names: Vec::new() }
    }

    fn number(&mut self, id: &str) -> u32 {
        let Some(m) = &mut self.numbered else { return id.parse().expect("checked whole") };
        *m.entry(id.to_string()).or_insert_with(|| {
            self.names.push(id.to_string());
            self.names.len() as u32 - 1
        })
    }

    fn names(self) -> Option<Vec<String>> {
        self.numbered.map(|_| self.names)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn whole_ids_are_kept_and_others_numbered_in_order_of_first_sight() {
        let mut ids = Ids::new(["12", "3", "12"].into_iter());
        assert_eq!((ids.number("12"), ids.number("3")), (12, 3));
        assert_eq!(ids.names(), None);
        let mut ids = Ids::new(["53", "053"].into_iter());
        assert_eq!((ids.number("53"), ids.number("053")), (0, 1), "two IDs to an evaluation");
        let mut ids = Ids::new(["car_7", "3", "car_7"].into_iter());
        assert_eq!((ids.number("car_7"), ids.number("3"), ids.number("car_7")), (0, 1, 0));
        assert_eq!(ids.names(), Some(vec!["car_7".to_string(), "3".to_string()]));
    }
}
