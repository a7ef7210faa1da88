"""cbmot.Recorder: a tracker of the user's own, recorded with cbmot's views. Its results are
the boxes logged, and its recording is `cbmot replay --results` of them: the same failures
log and markers (checked through the CLI on the same results file)."""

import json
import os
import re
import subprocess

import numpy as np
import pytest

import cbmot
from test_recording import rerun_cli, store_ids, verify  # noqa: F401  (fixture and helpers)


TRACKING = {"bicycle", "bus", "car", "motorcycle", "pedestrian", "trailer", "truck"}


def my_tracker(frames, classes=TRACKING):
    """A user's "tracker": every detection above 0.3 is a track, its ID its row (IDs switch)."""
    for f in frames:
        d = f["detections"]
        keep = (np.asarray(d["score"]) > 0.3) & np.array([n in classes for n in d["name"]], dtype=bool)
        yield f, {
            "tracking_id": np.arange(int(keep.sum())),
            "translation": d["translation"][keep],
            "size": d["size"][keep],
            "rotation": d["rotation"][keep],
            "velocity": d["velocity"][keep],
            "tracking_score": d["score"][keep],
            "tracking_name": [n for n, k in zip(d["name"], keep) if k],
        }


def entities(rerun_cli, path):
    out = subprocess.run([rerun_cli, "rrd", "print", str(path)], check=True, capture_output=True, text=True).stdout
    return set(re.findall(r"(/mine/[A-Za-z_/]+)", out))


def test_a_recorder_records_the_users_tracks_with_cbmots_views(rerun_cli, cli, tmp_path):
    frames = cbmot.read_frames()
    out = tmp_path / "mine.rrd"
    with cbmot.Recorder(out, label="mine", recording_id="pytest-recorder") as rec:
        for f, tracks in my_tracker(frames):
            rec.log(f, tracks)
        results = rec.results
    verify(rerun_cli, out)
    assert store_ids(rerun_cli, out) >= {("Recording", "cbmot", "pytest-recorder")}
    ents = entities(rerun_cli, out)
    for e in ("/mine/world/tracklets", "/mine/world/gt", "/mine/world/eval/ids", "/mine/failures"):
        assert any(x.startswith(e) for x in ents), (e, sorted(ents)[:20])
    # The logged boxes are the results, and cbmot's evaluation of them is the CLI's.
    assert sum(len(v) for v in results["results"].values()) == sum(len(t["tracking_id"]) for _, t in my_tracker(frames))
    p = tmp_path / "tracks.json"
    p.write_text(json.dumps(results))
    # The same file through the CLI: the failure events the recording marks (this "tracker"
    # switches IDs all the time) are the evaluation's.
    r = cli("failures", "--results", p)
    summary = r.stdout + r.stderr
    switches = re.search(r"best-MOTA threshold: (\d+) ID switches", summary)
    assert switches and int(switches.group(1)) > 100, summary[-400:]
    assert f"evaluation's counts at these thresholds: {switches.group(1)} ID switches" in summary
    assert not [n for n in os.listdir(tmp_path) if n.startswith("cbmot-recorder-")]


def test_a_box_of_a_class_the_evaluation_does_not_track_is_refused(tmp_path):
    out = tmp_path / "x.rrd"
    rec = cbmot.Recorder(out)
    with pytest.raises(ValueError, match=r'tracking_name\[\d+\]: "barrier" is not a tracking class'):
        for f, tracks in my_tracker(cbmot.read_frames(), classes=TRACKING | {"barrier"}):
            rec.log(f, tracks)
    assert not out.exists() and not list(tmp_path.iterdir())


def test_a_logged_frame_is_a_copy_and_a_recorder_closes_once(tmp_path):
    frames = cbmot.read_frames()
    rec = cbmot.Recorder(tmp_path / "r.rrd", frame_range="0..2")
    with pytest.raises(ValueError, match="no frame was logged"):
        rec.close()
    rec = cbmot.Recorder(tmp_path / "r.rrd", frame_range="0..2")
    for f, tracks in my_tracker(frames):
        rec.log(f, tracks)
        tracks["tracking_score"][:] = 0.123
    assert 0.123 not in [b["tracking_score"] for bs in rec.results["results"].values() for b in bs]
    with pytest.raises(ValueError, match="logged twice"):
        rec.log(frames[0], next(my_tracker(frames[:1]))[1])
    rec.close()
    with pytest.raises(RuntimeError, match="already closed"):
        rec.close()
    with pytest.raises(RuntimeError, match="after close"):
        rec.log(frames[0], {})


def test_nothing_is_written_after_an_exception(tmp_path):
    out = tmp_path / "never.rrd"
    frames = cbmot.read_frames()
    with pytest.raises(RuntimeError):
        with cbmot.Recorder(out) as rec:
            for f, tracks in my_tracker(frames[:3]):
                rec.log(f, tracks)
            raise RuntimeError("the user's loop failed")
    assert not out.exists()


def decided(frames, scene):
    """cbmot's own tracker as "the user's": its boxes, and its decisions stated for Recorder.log
    (state, detection, cost, score before, deaths) from its trace."""
    t = cbmot.Tracker(trace=True)
    for f in (f for f in frames if f["scene"] == scene):
        d = f["detections"]
        out = t.step(d["translation"], d["size"], d["rotation"], d["velocity"], d["score"], d["name"],
                     f["timestamp"], first=f["first"])
        steps = {s["id"]: s for s in t.frame_trace()["tracklets"]}
        kinds = [steps[int(i)]["kind"] for i in out["tracking_id"]]
        tracks = dict(out)
        tracks["state"] = [k["kind"] for k in kinds]
        tracks["detection_index"] = [k.get("det", -1) for k in kinds]
        tracks["cost"] = [k.get("cost", np.nan) for k in kinds]
        tracks["score_before"] = [steps[int(i)]["c_prev"] or np.nan for i in out["tracking_id"]]
        dead = [s for s in steps.values() if s["kind"]["kind"] == "died"]
        reasons = [s["kind"]["reason"] if s["kind"]["reason"] in ("score", "max-age") else None for s in dead]
        yield f, tracks, {"tracking_id": [s["id"] for s in dead], "reason": reasons}


def test_a_trackers_decisions_are_recorded_as_its_matches_births_and_deaths(rerun_cli, tmp_path):
    frames = cbmot.read_frames()
    out = tmp_path / "mine.rrd"
    n_matches = 0
    with cbmot.Recorder(out, label="mine", scene=["synth-0000"]) as rec:
        for f, tracks, deaths in decided(frames, "synth-0000"):
            rec.log(f, tracks, deaths=deaths)
            n_matches += tracks["state"].count("matched")
    verify(rerun_cli, out)
    ents = entities(rerun_cli, out)
    for e in ("/mine/world/matches", "/mine/world/births", "/mine/world/deaths"):
        assert e in ents, (e, sorted(ents))
    printed = subprocess.run([rerun_cli, "rrd", "print", "-vvv", str(out)], check=True, capture_output=True,
                             text=True).stdout
    assert "started by its tracker" in printed and "score at or below dlt-th (last written c=" in printed
    assert n_matches > 50
    assert not [n for n in os.listdir(tmp_path) if n.startswith("cbmot-recorder-")]


@pytest.mark.parametrize("over, message", [
    ({"state": ["matched"]}, r"state has 1 rows, tracking_id 2"),
    ({"state": ["matched", "lost"], "detection_index": [0, 1]}, r"state\[1\]: 'lost' is not one of matched, born, coasting"),
    ({"state": ["matched", "born"]}, r"detection_index\[0\]: a matched track names its detection"),
    ({"state": ["matched", "born"], "detection_index": [0, -1]}, r"detection_index\[1\]: a born track names"),
    ({"state": ["matched", "born"], "detection_index": [0, 99]}, r"detection_index\[1\]: 99: the frame has \d+ detections"),
    ({"state": ["matched", "coasting"], "detection_index": [0, -1], "cost": [np.inf, 0]}, r"cost\[0\]: inf is not a finite"),
])
def test_a_bad_decision_names_the_field_and_row(over, message, tmp_path):
    f = cbmot.read_frames()[0]
    _, tracks = next(my_tracker([f]))
    tracks = {k: v[:2] for k, v in tracks.items()}
    rec = cbmot.Recorder(tmp_path / "x.rrd")
    with pytest.raises(ValueError, match=message):
        rec.log(f, {**tracks, **over})
    with pytest.raises(ValueError, match=r"deaths\[0\]: 1 is written in this frame"):
        rec.log(f, tracks, deaths=[1])
    with pytest.raises(ValueError, match=r"reason\[0\]: 'old' is not one of score, max-age or None"):
        rec.log(f, tracks, deaths={"tracking_id": [7], "reason": ["old"]})
    # Nothing was logged by the refused calls.
    rec.log(f, tracks, deaths=[7])
    assert len(rec.results["results"]) == 1


def test_the_nearest_neighbour_example_and_what_docs_replay_md_says_of_it(rerun_cli, cli, tmp_path):
    """python/examples/nearest_tracker.py runs as docs/replay.md shows, and its first failure
    is the one the page describes: T156 → T170 on a bicycle, T170 matched at cost 1.842."""
    import sys
    from conftest import REPO

    res, dec, out = tmp_path / "nearest.json", tmp_path / "nearest.jsonl", tmp_path / "nearest.rrd"
    subprocess.run([sys.executable, REPO / "python/examples/nearest_tracker.py", "--out", out,
                    "--results-out", res, "--decisions-out", dec], check=True, capture_output=True, cwd=tmp_path)
    verify(rerun_cli, out)
    first = cli("failures", "--results", res, "--top", "1").stdout
    assert re.search(r"^\s+1\s+synth-0000\s+frame\s+29\s+bicycle\s+ID switch T156 → T170 \(takeover\)", first, re.M), first
    frames = cbmot.read_frames()
    lines = {json.loads(x)["token"]: json.loads(x) for x in dec.read_text().splitlines()}
    at30 = {t["tracking_id"]: t for t in lines[frames[30]["token"]]["tracks"]}
    assert at30["170"]["state"] == "matched" and round(at30["170"]["cost"], 3) == 1.842, at30["170"]
    assert {t["tracking_id"]: t["state"] for t in lines[frames[29]["token"]]["tracks"]}["170"] == "born"
    crop = tmp_path / "crop.rrd"
    cli("replay", "--results", res, "--decisions", dec, "--failure", "1", "--frame-range", "22..31", "--out", crop)
    verify(rerun_cli, crop)
