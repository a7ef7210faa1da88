"""The bundled demo: a Python loop over Tracker.step gives exactly the bytes `cbmot track`
writes, and its traces are `cbmot track --trace`'s lines; cbmot.track and cbmot.evaluate equal
the CLI's files."""

import json
from collections import defaultdict

import numpy as np
import pytest

import cbmot
from conftest import DEMO

PARAMS = [
    ("cbmot", {}),
    ("count-based", {}),
    ("cbmot", {"update": "parallel-addition", "score_decay": 0.05, "motion": "kf-ca", "max_age": None}),
]


@pytest.fixture(scope="module")
def cli_tracks(cli, tmp_path_factory):
    """`cbmot track` of the demo for each parameter set: (tracks bytes, trace lines)."""
    out = {}
    for i, (preset, params) in enumerate(PARAMS):
        d = tmp_path_factory.mktemp(f"cli{i}")
        flags = [f"--preset={preset}"]
        for k, v in params.items():
            flags.append(f"--{k.replace('_', '-')}={'unlimited' if v is None else v}")
        cli("track", "--quiet", "--out", d / "tracks.json", "--trace", d / "trace.jsonl", *flags)
        out[i] = ((d / "tracks.json").read_text(), (d / "trace.jsonl").read_text().splitlines())
    return out


def loop(tracker, frames):
    outputs, traces = [], []
    for f in frames:
        outputs.append(tracker.step(**f["detections"], timestamp=f["timestamp"], first=f["first"]))
        traces.append(tracker.frame_trace())
    return outputs, traces


@pytest.mark.parametrize("case", range(len(PARAMS)))
def test_step_loop_gives_the_cli_bytes_and_traces(case, cli_tracks):
    preset, params = PARAMS[case]
    t = cbmot.Tracker(preset, **params)
    frames = cbmot.read_frames(tracker=t)
    outputs, traces = loop(t, frames)
    tracks, lines = cli_tracks[case]
    tokens = [f["token"] for f in frames]
    assert cbmot._cbmot.results_json(tokens, outputs) == tracks
    assert cbmot.results(frames, outputs) == json.loads(tracks)
    assert len(lines) == len(traces)
    for i, (line, tr) in enumerate(zip(lines, traces)):
        assert json.loads(line) == tr, f"frame {i}"
    assert t.frames == len(frames)


def test_arrays_built_in_python_give_the_same_tracks(cli_tracks):
    """The user's path: the detections file parsed with json, arrays built per frame."""
    dets = json.loads((DEMO / "detections.json").read_text())["results"]
    frames = cbmot.read_frames()
    t = cbmot.Tracker()
    outputs = []
    for f in frames:
        boxes = dets.get(f["token"], [])
        col = defaultdict(list)
        for b in boxes:
            for k in ("translation", "size", "rotation", "velocity"):
                col[k].append(b[k])
            col["score"].append(b["detection_score"])
            col["name"].append(b["detection_name"])
        arr = lambda k, n: np.asarray(col[k], dtype=np.float64).reshape(-1, n)  # noqa: E731
        out = t.step(
            arr("translation", 3),
            arr("size", 3),
            arr("rotation", 4),
            arr("velocity", 2),
            np.asarray(col["score"], dtype=np.float64),
            col["name"],
            f["timestamp"],
            first=f["first"],
        )
        outputs.append(out)
    assert cbmot.results(frames, outputs) == json.loads(cli_tracks[0][0])


def test_step_arrays_are_the_written_boxes(cli_tracks):
    t = cbmot.Tracker()
    frames = cbmot.read_frames(tracker=t)
    results = json.loads(cli_tracks[0][0])["results"]
    for f in frames:
        out = t.step(**f["detections"], timestamp=f["timestamp"], first=f["first"])
        want = results[f["token"]]
        assert [b["tracking_id"] for b in want] == [str(i) for i in out["tracking_id"]]
        assert [b["tracking_score"] for b in want] == list(out["tracking_score"])
        assert [b["translation"] for b in want] == out["translation"].tolist()
        assert [b["tracking_name"] for b in want] == out["tracking_name"]
        # Each written box's tracklet state, against the trace of the same step.
        steps = {s["id"]: s for s in t.trace() if s["kind"]["kind"] != "died"}
        for i, tid in enumerate(out["tracking_id"]):
            s = steps[int(tid)]
            assert out["hits"][i] == s["hits"] and out["age"][i] == s["age"]
            assert out["active"][i] == s["active_after"] and out["misses"][i] == s["age"] - 1
            prev = s["c_prev"]
            assert (np.isnan(out["score_before_decay"][i]) and prev is None) or out["score_before_decay"][i] == prev


def test_track_equals_the_cli_file(cli_tracks):
    assert cbmot.track() == json.loads(cli_tracks[0][0])
    preset, params = PARAMS[2]
    assert cbmot.track(preset=preset, **params) == json.loads(cli_tracks[2][0])


def test_evaluate_equals_cbmot_eval(cli, cli_tracks, tmp_path):
    (tmp_path / "tracks.json").write_text(cli_tracks[0][0])
    cli("eval", "--results", tmp_path / "tracks.json", "--eval-out", tmp_path / "eval")
    want = json.loads((tmp_path / "eval" / "metrics_summary.json").read_text())

    def metrics(m):
        # Every value but the wall time, which the devkit's file carries too.
        assert m.pop("eval_time") >= 0
        return m

    want = metrics(want)
    assert metrics(cbmot.evaluate(tmp_path / "tracks.json")) == want
    assert metrics(cbmot.evaluate(str(tmp_path / "tracks.json"), dataroot=DEMO)) == want
    assert metrics(cbmot.evaluate(cbmot.track())) == want
    assert want["amota"] > 0.5  # the demo is tracked, not empty


def test_config_is_print_config(cli):
    t = cbmot.Tracker("count-based", max_age=5)
    want = json.loads(cli("track", "--print-config", "--preset", "count-based", "--max-age", "5").stdout)
    assert t.config == want
    assert "--max-age 5" in t.flags


def test_without_a_trace_the_outputs_are_the_same(cli_tracks):
    frames = cbmot.read_frames()
    t = cbmot.Tracker(trace=False)
    outputs = [t.step(**f["detections"], timestamp=f["timestamp"], first=f["first"]) for f in frames]
    assert cbmot._cbmot.results_json([f["token"] for f in frames], outputs) == cli_tracks[0][0]
    with pytest.raises(RuntimeError, match="trace=False"):
        t.trace()
