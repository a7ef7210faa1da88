"""Errors are Python exceptions with the CLI's messages: a parameter by name and range, an
array by name and row, a missing file by path."""

import subprocess
import sys

import numpy as np
import pytest

import cbmot


def row(n=1, **over):
    a = {
        "translation": np.zeros((n, 3)),
        "size": np.ones((n, 3)),
        "rotation": np.tile([1.0, 0, 0, 0], (n, 1)),
        "velocity": np.zeros((n, 2)),
        "score": np.full(n, 0.5),
        "name": ["car"] * n,
    }
    a.update(over)
    return a


def test_an_unknown_parameter_is_a_type_error_naming_it():
    with pytest.raises(TypeError, match="score_dacay"):
        cbmot.Tracker(score_dacay=0.1)
    with pytest.raises(TypeError, match="score_decay: expected a number, got str"):
        cbmot.Tracker(score_decay="0.1")
    with pytest.raises(TypeError, match="min_hits: expected a whole number"):
        cbmot.Tracker(min_hits=1.5)


@pytest.mark.parametrize(
    "params, message",
    [
        ({"score_decay": 1.5}, r"score_decay: must be in \[0, 1\], got 1.5"),
        ({"score_decay": float("nan")}, "score_decay: must be a finite number"),
        ({"max_age": 0}, r"max_age: must be in \[1, "),
        ({"max_age": 2**32}, r"max_age: must be in \[1, 4294967295\]"),
        ({"update": "mul"}, "one of: overwrite, addition, max, multiplication, parallel-addition"),
        ({"metric": "mahalanobis"}, "needs a Kalman filter"),
    ],
)
def test_a_value_out_of_range_is_a_value_error_with_the_range(params, message):
    with pytest.raises(ValueError, match=message):
        cbmot.Tracker(**params)


def test_bad_presets_and_datasets():
    with pytest.raises(ValueError, match="count-based, cbmot, ab3dmot"):
        cbmot.Tracker("centerpoint")
    with pytest.raises(ValueError, match="nuscenes, kitti, waymo"):
        cbmot.Tracker(dataset="argoverse")


@pytest.mark.parametrize(
    "over, exc, message",
    [
        ({"size": np.ones((1, 2))}, ValueError, r"size: expected shape \(N, 3\), got \[1, 2\]"),
        ({"rotation": [[1.0, 0, 0, 0], [0, 0, 0, 0]]}, ValueError, "rotation: 2 rows, but translation has 1"),
        ({"translation": [[0, np.nan, 0]]}, ValueError, r"translation\[0\]: not a finite number: NaN"),
        ({"rotation": [[0.0, 0, 0, 0]]}, ValueError, r"rotation\[0\]: zero quaternion"),
        ({"size": [[1, -1, 1]]}, ValueError, r"size\[0\]: negative size"),
        ({"score": [1.5]}, ValueError, r"score\[0\]: score 1.5 is outside \[0, 1\]"),
        ({"name": ["cat"]}, ValueError, r'name\[0\]: unknown class "cat"'),
        ({"name": "car"}, TypeError, "one string"),
        ({"translation": "abc"}, TypeError, "translation: expected an array of numbers"),
    ],
)
def test_a_bad_array_names_the_array_and_row(over, exc, message):
    t = cbmot.Tracker()
    with pytest.raises(exc, match=message):
        t.step(**row(**over), timestamp=0.0, first=True)
    assert t.frames == 0  # nothing was stepped


def test_time_may_not_go_backwards_inside_a_scene():
    t = cbmot.Tracker(motion="kf-ca")
    t.step(**row(), timestamp=10.0, first=True)
    t.step(**row(), timestamp=10.5)
    with pytest.raises(ValueError, match=r"timestamp: goes backwards inside a scene \(9 after 10.5\)"):
        t.step(**row(), timestamp=9.0)
    assert t.frames == 2
    t.step(**row(), timestamp=9.0, first=True)  # a new scene may start earlier


@pytest.mark.parametrize("shape", [(3, 0), (0, 5), (0, 7)])
def test_an_empty_array_of_the_wrong_width_is_refused(shape):
    t = cbmot.Tracker()
    arrays = {k: np.zeros(shape) for k in ("translation", "size", "rotation", "velocity")}
    with pytest.raises(ValueError, match=r"translation: expected shape \(N, 3\), got \[" + str(shape[0])):
        t.step(**arrays, score=[], name=[], timestamp=0.0, first=True)


def test_numpy_integers_and_huge_numbers():
    t = cbmot.Tracker(max_age=np.int64(3), min_hits=np.int32(2), score_decay=np.float32(0.25))
    assert t.config["max_age"] == 3 and t.config["min_hits"] == 2
    with pytest.raises(TypeError, match="max_age: expected a whole number, got bool"):
        cbmot.Tracker(max_age=True)
    with pytest.raises(ValueError, match=r"score_decay: must be in \[0, 1\]"):
        cbmot.Tracker(score_decay=10**400)


def test_results_refuse_what_eval_would_refuse():
    t = cbmot.Tracker()
    frames = cbmot.read_frames()[:2]
    outs = [t.step(**f["detections"], timestamp=f["timestamp"], first=f["first"]) for f in frames]
    with pytest.raises(ValueError, match="frames\\[1\\]: sample token .* is given twice"):
        cbmot.results([frames[0], frames[0]], outs)
    bad = dict(outs[1], tracking_score=np.full(len(outs[1]["tracking_id"]), np.nan))
    with pytest.raises(ValueError, match=r"outputs\[1\]: tracking_score\[0\]: not a finite number"):
        cbmot.results(frames, [outs[0], bad])
    twice = dict(outs[1], tracking_id=np.zeros(len(outs[1]["tracking_id"]), dtype=int))
    with pytest.raises(ValueError, match=r"outputs\[1\]: tracking_id\[1\]: 0 is written twice in this frame"):
        cbmot.results(frames, [outs[0], twice])
    with pytest.raises(ValueError, match=r'outputs\[0\]: no key "size"'):
        cbmot.results(frames[:1], [{k: v for k, v in outs[0].items() if k != "size"}])


def test_replay_flags_keep_their_values():
    flags = cbmot._flags({"recording_id": "-x", "max_age": None, "no_gt": np.True_, "spawn": False, "scene": ["a", "b"]})
    assert flags == ["--recording-id=-x", "--max-age=unlimited", "--no-gt", "--scene=a,b"]


def test_a_bad_timestamp():
    with pytest.raises(ValueError, match="timestamp: not a finite number"):
        cbmot.Tracker().step(**row(), timestamp=float("inf"))


def test_no_detections_is_an_empty_frame():
    t = cbmot.Tracker()
    t.step(**row(), timestamp=0.0, first=True)
    empty = dict(translation=[], size=[], rotation=[], velocity=[], score=[], name=[])
    out = t.step(**empty, timestamp=0.5)
    assert out["translation"].shape == (0, 3) and len(out["tracking_id"]) == 0
    fresh = cbmot.Tracker()
    assert fresh.frame_trace() is None and fresh.trace() == []


def test_a_missing_file_is_file_not_found(tmp_path):
    with pytest.raises(FileNotFoundError, match=str(tmp_path / "nope")):
        cbmot.track(dataroot=tmp_path / "nope")
    with pytest.raises(FileNotFoundError, match="nope.json"):
        cbmot.evaluate(tmp_path / "nope.json")


def test_a_bad_results_file_is_a_value_error_naming_it(tmp_path):
    p = tmp_path / "bad.json"
    p.write_text('{"results": {}, "meta": ')
    with pytest.raises(ValueError, match="bad.json"):
        cbmot.evaluate(p)


def test_notes_are_warnings():
    # In a process of its own: a note is said once per process.
    code = (
        "import warnings, cbmot\n"
        "with warnings.catch_warnings(record=True) as w:\n"
        "    warnings.simplefilter('always')\n"
        "    cbmot.Tracker(dataset='kitti')\n"
        "print([(x.category.__name__, str(x.message)) for x in w])\n"
    )
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True)
    assert "UserWarning" in out.stdout and "kf-3d" in out.stdout, out
    assert out.stderr == ""


def test_a_step_with_too_many_detections_is_refused():
    n = 10_001
    with pytest.raises(ValueError, match="has 10001 detections, more than the 10000 a frame may have"):
        cbmot.Tracker().step(**row(n), timestamp=0.0, first=True)
