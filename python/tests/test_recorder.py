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
