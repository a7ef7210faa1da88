"""Waymo: cbmot.waymo.track gives `cbmot track --waymo-frames`'s Objects file byte for byte,
and cbmot.waymo.evaluate `cbmot eval --waymo-gt --json`'s metrics, on a synthetic Waymo case
(`cbmot synth --format waymo`)."""

import json

import pytest

import cbmot


@pytest.fixture(scope="module")
def case(cli, tmp_path_factory):
    d = tmp_path_factory.mktemp("waymo")
    cli("synth", "--format", "waymo", "--out", d, "--scenes", "2", "--frames", "20", "--objects", "30", "--sensors", "none")
    return d


def test_track_and_evaluate_equal_the_cli(cli, case, tmp_path):
    seg, det = case / "segments", case / "detections.bin"
    cli("track", "--quiet", "--waymo-frames", seg, "--detections", det, "--out", tmp_path / "cli.bin", "--score-decay", "0.1")
    got = cbmot.waymo.track(seg, det, out=tmp_path / "py.bin", score_decay=0.1)
    want = (tmp_path / "cli.bin").read_bytes()
    assert got == want and (tmp_path / "py.bin").read_bytes() == want and len(want) > 1000
    metrics = json.loads(cli("eval", "--waymo-gt", seg, "--results", tmp_path / "cli.bin", "--json").stdout)
    assert cbmot.waymo.evaluate(seg, tmp_path / "py.bin") == metrics


def test_a_missing_segment_folder(tmp_path):
    with pytest.raises(FileNotFoundError):
        cbmot.waymo.track(tmp_path / "none", tmp_path / "none.bin")
