//! Another tracker's decisions (`replay --results R --decisions D`, the Python `Recorder`): per
//! frame, which of its written boxes it matched to which detection and at what cost, which it
//! started, which coasted, and which IDs it ended. JSON lines, one object per frame; the format
//! is in docs/replay.md ("Your tracker's decisions").

use std::collections::HashMap;
use std::path::Path;

use serde::Deserialize;

use super::error::{Error, Result};
use super::given::GivenTracks;
use crate::detections::Frame;
use crate::tracker::replayed::{BoxDecision, Decided, FrameDecisions};
use crate::tracker::trace::DeathReason;
use crate::tracker::OutputBox;

/// One line: a frame's decisions. Unknown and repeated keys are errors (a typo is not a default).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Line {
    token: String,
    #[serde(default)]
    tracks: Vec<Track>,
    #[serde(default)]
    deaths: Vec<Death>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Track {
    tracking_id: Id,
    state: State,
    detection: Option<u32>,
    cost: Option<f64>,
    score_before: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Death {
    tracking_id: Id,
    reason: Option<Reason>,
}

/// A tracking ID as the results file has it: text, or a whole number written as one.
#[derive(Deserialize)]
#[serde(untagged, expecting = "a tracking ID (a string or a whole number)")]
enum Id {
    Text(String),
    Number(u64),
}

impl Id {
    fn text(&self) -> String {
        match self {
            Id::Text(s) => s.clone(),
            Id::Number(n) => n.to_string(),
        }
    }
}

#[derive(Deserialize, Clone, Copy, PartialEq)]
#[serde(rename_all = "kebab-case")]
enum State {
    Matched,
    Born,
    Coasting,
}

#[derive(Deserialize, Clone, Copy)]
#[serde(rename_all = "kebab-case")]
enum Reason {
    Score,
    MaxAge,
}

/// Reads `path` for the session's `frames` and the `given` results on them. Lines of frames
/// outside the input are left out (a crop, another scene); a file none of whose lines is a
/// frame of the input is an error. Returns the decisions per frame and the notes to print.
pub fn read(path: &Path, frames: &[Frame], given: &GivenTracks) -> Result<(Vec<FrameDecisions>, Vec<String>)> {
    let text = super::read::read_text(path)?;
    let pos: HashMap<&str, usize> = frames.iter().enumerate().map(|(i, f)| (f.token.as_str(), i)).collect();
    let number = given.numbers();
    let mut out = vec![FrameDecisions::default(); frames.len()];
    let mut line_of = vec![0usize; frames.len()];
    let (mut lines, mut unseen) = (0usize, 0usize);
    for (k, raw) in text.lines().enumerate() {
        let n = k + 1;
        if raw.trim().is_empty() {
            continue;
        }
        lines += 1;
        let line = parse_line(path, n, raw)?;
        let Some(&i) = pos.get(line.token.as_str()) else { continue };
        if line_of[i] > 0 {
            let msg = format!("frame {} has a line already (line {})", line.token, line_of[i]);
            return Err(Error::field(path, format!("line {n}"), "token", msg));
        }
        line_of[i] = n;
        let (d, unnamed) = frame_decisions(path, n, &line, &frames[i], &given.outputs[i], &number)?;
        out[i] = d;
        unseen += unnamed;
    }
    let covered = line_of.iter().filter(|&&n| n > 0).count();
    if lines > 0 && covered == 0 {
        return Err(Error::file(
            path,
            format!("none of its {lines} lines is a frame of the recording (another split, or a crop outside them?)"),
        ));
    }
    unseen += drop_unseen_deaths(frames, &given.outputs, &mut out);
    let mut notes = Vec::new();
    if unseen > 0 {
        notes.push(format!(
            "{}: {unseen} deaths name IDs not written earlier in their scene (tracks never output?): not shown",
            path.display()
        ));
    }
    Ok((out, notes))
}

fn parse_line(path: &Path, n: usize, raw: &str) -> Result<Line> {
    // serde_json counts lines within the one it is given: the file's line is `n`.
    let syntax = |e: serde_json::Error| match Error::json(path, e) {
        Error::Json { path, column, msg, .. } => Error::Json { path, line: n, column, msg },
        other => other,
    };
    let mut de = serde_json::Deserializer::from_str(raw);
    let line: Line = serde_path_to_error::deserialize(&mut de).map_err(|e| {
        let field = e.path().to_string();
        let inner = e.into_inner();
        match inner.classify() {
            serde_json::error::Category::Data if field != "." => {
                let msg = inner.to_string();
                let msg = msg.rfind(" at line ").map_or(msg.clone(), |k| msg[..k].to_string());
                Error::field(path, format!("line {n}"), &field, msg)
            }
            _ => syntax(inner),
        }
    })?;
    de.end().map_err(syntax)?;
    Ok(line)
}

/// One line's decisions about frame `f`'s written boxes `out`, each checked against them, and
/// the number of deaths of IDs the results never wrote (not shown).
fn frame_decisions(
    path: &Path,
    n: usize,
    line: &Line,
    f: &Frame,
    out: &[OutputBox],
    number: &dyn Fn(&str) -> Option<u32>,
) -> Result<(FrameDecisions, usize)> {
    let mut boxes: Vec<Option<BoxDecision>> = vec![None; out.len()];
    let mut named: Vec<Option<usize>> = vec![None; out.len()];
    for (j, t) in line.tracks.iter().enumerate() {
        let at = format!("line {n}, tracks[{j}]");
        let id = t.tracking_id.text();
        let k = number(&id).and_then(|num| out.iter().position(|b| b.id == num)).ok_or_else(|| {
            let msg = format!("{id:?} is not written in frame {} of the results file", line.token);
            Error::field(path, &at, "tracking_id", msg)
        })?;
        if let Some(first) = named[k] {
            let msg = format!("{id:?} is named twice in this line (tracks[{first}] and tracks[{j}])");
            return Err(Error::field(path, &at, "tracking_id", msg));
        }
        named[k] = Some(j);
        boxes[k] = Some(BoxDecision { decided: decided(path, &at, t, f)?, score_before: t.score_before });
    }
    let (mut deaths, mut unnamed) = (Vec::with_capacity(line.deaths.len()), 0);
    for (j, d) in line.deaths.iter().enumerate() {
        let id = d.tracking_id.text();
        let reason = match d.reason {
            Some(Reason::Score) => DeathReason::Score,
            Some(Reason::MaxAge) => DeathReason::MaxAge,
            None => DeathReason::Unstated,
        };
        // An ID the results never wrote has no number: like one not written before, not shown.
        match number(&id) {
            Some(num) if out.iter().any(|b| b.id == num) => {
                let msg = format!("{id:?} is written in this frame, so it cannot end here");
                return Err(Error::field(path, format!("line {n}, deaths[{j}]"), "tracking_id", msg));
            }
            Some(num) => deaths.push((num, reason)),
            None => unnamed += 1,
        }
    }
    Ok((FrameDecisions { boxes, deaths }, unnamed))
}

/// What a track's state and detection say, checked against the frame's detections.
fn decided(path: &Path, at: &str, t: &Track, f: &Frame) -> Result<Decided> {
    let needs = |what: &str| {
        Error::field(
            path,
            at,
            "detection",
            format!("a {what} track names its detection (its index in the frame's detections)"),
        )
    };
    let det = match (t.state, t.detection) {
        (State::Coasting, Some(d)) => {
            let msg = format!("a coasting track has no detection in the frame, found {d}");
            return Err(Error::field(path, at, "detection", msg));
        }
        (State::Matched, None) => return Err(needs("matched")),
        (State::Born, None) => return Err(needs("born")),
        (_, d) => d,
    };
    if let Some(d) = det.filter(|&d| d as usize >= f.detections.len()) {
        let msg = match f.detections.len() {
            0 => format!("{d}: frame {} has no detections", f.token),
            m => format!("{d}: frame {} has {m} detections (0 to {})", f.token, m - 1),
        };
        return Err(Error::field(path, at, "detection", msg));
    }
    if let (Some(c), false) = (t.cost, t.state == State::Matched) {
        return Err(Error::field(path, at, "cost", format!("{c}: only a matched track has a cost")));
    }
    Ok(match (t.state, det) {
        (State::Matched, Some(det)) => Decided::Matched { det, cost: t.cost.unwrap_or(f64::NAN) },
        (State::Born, Some(det)) => Decided::Born { det },
        _ => Decided::Coasting,
    })
}

/// Deaths: of IDs written earlier in their scene. Those of IDs never written there are dropped
/// (a tracker ends tentative tracks it never output), and counted.
fn drop_unseen_deaths(frames: &[Frame], outputs: &[Vec<OutputBox>], decisions: &mut [FrameDecisions]) -> usize {
    let mut alive = std::collections::HashSet::new();
    let mut unseen = 0;
    for (i, f) in frames.iter().enumerate() {
        if f.first {
            alive.clear();
        }
        let d = &mut decisions[i];
        let before = d.deaths.len();
        d.deaths.retain(|(id, _)| alive.contains(id));
        unseen += before - d.deaths.len();
        alive.extend(outputs[i].iter().map(|b| b.id));
        for (id, _) in &d.deaths {
            alive.remove(id);
        }
    }
    unseen
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::detections::{BoxGeom, Class, DetRef, Detection};

    const GEOM: BoxGeom = BoxGeom {
        translation: [1.0, 2.0, 0.5],
        size: [2.0, 4.0, 1.5],
        rotation: [1.0, 0.0, 0.0, 0.0],
        velocity: [0.0; 2],
    };

    fn frame(token: &str, first: bool, dets: usize) -> Frame {
        let det = |k: usize| Detection {
            class: Class::Car,
            score: 0.5 + k as f64 / 10.0,
            geom: GEOM,
            attribute: String::new(),
            extra: vec![],
        };
        Frame {
            token: token.into(),
            timestamp: 0.0,
            first,
            scene: "s".into(),
            detections: (0..dets).map(det).collect(),
            skipped_unknown: 0,
        }
    }

    fn given(outputs: Vec<Vec<u32>>) -> GivenTracks {
        let outputs = outputs
            .into_iter()
            .map(|ids| {
                ids.into_iter()
                    .map(|id| OutputBox {
                        id,
                        class: Class::Car,
                        score: 0.8,
                        geom: GEOM,
                        src: DetRef { frame: 0, index: 0 },
                    })
                    .collect()
            })
            .collect();
        GivenTracks {
            path: "r.json".into(),
            files: vec![],
            outputs,
            names: None,
            kitti: false,
            waymo: None,
            notes: vec![],
            decisions: None,
        }
    }

    fn read_text(text: &str) -> Result<(Vec<FrameDecisions>, Vec<String>)> {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("d.jsonl");
        std::fs::write(&p, text).unwrap();
        let frames = [frame("a", true, 2), frame("b", false, 3), frame("c", false, 0)];
        let r = read(&p, &frames, &given(vec![vec![1, 2], vec![1, 3], vec![3]]));
        r.map_err(|e| {
            let s = e.to_string().replace(&p.display().to_string(), "d.jsonl");
            Error::file(Path::new("x"), s)
        })
    }

    fn err(text: &str) -> String {
        read_text(text).err().map(|e| e.to_string().trim_start_matches("x: ").to_string()).unwrap_or_default()
    }

    #[test]
    fn a_line_states_each_boxs_decision_and_the_deaths_of_its_frame() {
        let (d, notes) = read_text(concat!(
            r#"{"token": "a", "tracks": [{"tracking_id": "1", "state": "born", "detection": 1}]}"#,
            "\n\n",
            r#"{"token": "b", "tracks": [{"tracking_id": 3, "state": "born", "detection": 0}, {"tracking_id": "1", "state": "matched", "detection": 2, "cost": 0.25, "score_before": 0.7}], "deaths": [{"tracking_id": "2", "reason": "max-age"}, {"tracking_id": "9"}]}"#,
            "\n",
            r#"{"token": "c", "tracks": [{"tracking_id": "3", "state": "coasting"}], "deaths": [{"tracking_id": "1"}]}"#,
            "\n",
            r#"{"token": "other-scene"}"#,
        ))
        .unwrap();
        assert_eq!(d[0].boxes, vec![Some(BoxDecision { decided: Decided::Born { det: 1 }, score_before: None }), None]);
        assert_eq!(
            d[1].boxes,
            vec![
                Some(BoxDecision { decided: Decided::Matched { det: 2, cost: 0.25 }, score_before: Some(0.7) }),
                Some(BoxDecision { decided: Decided::Born { det: 0 }, score_before: None }),
            ]
        );
        // T9 was never written: its death is not shown, and said.
        assert_eq!(d[1].deaths, vec![(2, DeathReason::MaxAge)]);
        assert_eq!(d[2].deaths, vec![(1, DeathReason::Unstated)]);
        assert_eq!(d[2].boxes, vec![Some(BoxDecision { decided: Decided::Coasting, score_before: None })]);
        assert_eq!(notes.len(), 1, "{notes:?}");
        assert!(notes[0].contains("1 deaths name IDs not written earlier"), "{notes:?}");
    }

    #[test]
    fn each_bad_line_names_the_line_and_the_field() {
        let cases = [
            (r#"{"token": "a", "tracks": [{"tracking_id": "5", "state": "born", "detection": 0}]}"#,
             r#"line 1, tracks[0], field `tracking_id`: "5" is not written in frame a of the results file"#),
            (r#"{"token": "a", "tracks": [{"tracking_id": "1", "state": "matched"}]}"#,
             "field `detection`: a matched track names its detection"),
            (r#"{"token": "a", "tracks": [{"tracking_id": "1", "state": "matched", "detection": 2}]}"#,
             "line 1, tracks[0], field `detection`: 2: frame a has 2 detections (0 to 1)"),
            (r#"{"token": "a", "tracks": [{"tracking_id": "1", "state": "coasting", "detection": 0}]}"#,
             "a coasting track has no detection in the frame, found 0"),
            (r#"{"token": "a", "tracks": [{"tracking_id": "1", "state": "born", "detection": 0, "cost": 1}]}"#,
             "field `cost`: 1: only a matched track has a cost"),
            (r#"{"token": "a", "tracks": [{"tracking_id": "1", "state": "lost"}]}"#,
             "line 1, field `tracks[0].state`: unknown variant `lost`, expected one of `matched`, `born`, `coasting`"),
            (r#"{"token": "a", "tracks": [{"tracking_id": "1", "state": "born", "detection": "0"}]}"#,
             "line 1, field `tracks[0].detection`: invalid type: string \"0\", expected u32"),
            (r#"{"token": "a", "tracks": [{"tracking_id": "1", "state": "born", "stat": "born", "detection": 0}]}"#,
             "field `tracks[0].stat`: unknown field `stat`, expected one of `tracking_id`, `state`"),
            (r#"{"token": "a", "tracks": [{"tracking_id": "1", "state": "born", "state": "matched", "detection": 0}]}"#,
             "field `tracks[0]`: duplicate field `state`"),
            (r#"{"token": "a", "tracks": [{"tracking_id": "1", "state": "coasting"}, {"tracking_id": 1, "state": "coasting"}]}"#,
             r#"line 1, tracks[1], field `tracking_id`: "1" is named twice in this line (tracks[0] and tracks[1])"#),
            (r#"{"token": "b", "deaths": [{"tracking_id": "3"}]}"#,
             r#"line 1, deaths[0], field `tracking_id`: "3" is written in this frame, so it cannot end here"#),
            ("{\"token\": \"a\"}\n{\"token\": \"a\"}", "line 2, field `token`: frame a has a line already (line 1)"),
            (r#"{"token": "a", "tracks": [}"#, "d.jsonl:1:27: malformed JSON"),
            (r#"{"token": "a"} {"token": "b"}"#, "d.jsonl:1:16: malformed JSON: trailing characters"),
            (r#"{"token": "z"}"#, "none of its 1 lines is a frame of the recording"),
        ];
        let wrong: Vec<String> = cases
            .iter()
            .map(|(text, want)| (text, want, err(text)))
            .filter(|(_, want, got)| !got.contains(*want))
            .map(|(text, want, got)| format!("{text}\n got: {got}\nwant: {want}"))
            .collect();
        assert!(wrong.is_empty(), "{}", wrong.join("\n"));
    }
}
