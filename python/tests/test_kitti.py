"""The KITTI val split (../shared/data, CBMOT_SHARED_DATA): Tracker.step driven from Python
gives the ids, scores and boxes of `cbmot track --kitti`; cbmot.kitti.track writes its files
byte for byte; cbmot.kitti.evaluate equals `cbmot eval --kitti --json`."""

import json
import math

import pytest

import cbmot


@pytest.fixture(scope="module")
def cli_files(cli, kitti_root, tmp_path_factory):
    d = tmp_path_factory.mktemp("kitti")
    cli("track", "--quiet", "--kitti", kitti_root, "--kitti-out", d)
    return {p.stem: p.read_text() for p in sorted(d.glob("*.txt"))}


def cam_row(out, i):
    """A step's box as the KITTI file's columns: id, h w l x y z, score (the file's digits)."""
    w, l, h = out["size"][i]
    t = out["translation"][i]
    cam = (h, w, l, -t[1], -(t[2] - h / 2.0), t[0])
    return (int(out["tracking_id"][i]), *(f"{v:.6f}" for v in cam), f"{out['tracking_score'][i]:.6f}")


def file_rows(text):
    rows = {}
    for line in text.splitlines():
        c = line.split()
        rows.setdefault(int(c[0]), []).append((int(c[1]), *c[10:16], c[17]))
    return rows


def test_step_loop_gives_the_cli_rows(kitti_root, cli_files):
    t = cbmot.Tracker(dataset="kitti")
    assert t.config["motion"] == "kf-3d"
    frames = cbmot.kitti.read_frames(kitti_root, tracker=t)
    assert {f["scene"] for f in frames} == set(cli_files)
    got = {}
    for f in frames:
        out = t.step(**f["detections"], timestamp=f["timestamp"], first=f["first"])
        got.setdefault(f["scene"], []).append((f["token"], [cam_row(out, i) for i in range(len(out["tracking_id"]))]))
    n = 0
    for seq, text in cli_files.items():
        want = file_rows(text)
        for k, (token, rows) in enumerate(got[seq]):
            assert rows == want.get(k, []), f"{seq} frame {k} ({token})"
            n += len(rows)
    assert n == sum(len(t.splitlines()) for t in cli_files.values()) and n > 1000


def test_kitti_track_writes_the_cli_files(kitti_root, cli_files, tmp_path):
    texts = cbmot.kitti.track(kitti_root, out=tmp_path / "out")
    assert texts == cli_files
    assert {p.stem: p.read_text() for p in (tmp_path / "out").glob("*.txt")} == cli_files


def test_kitti_evaluate_equals_cbmot_eval(cli, kitti_root, cli_files, tmp_path):
    for seq, text in cli_files.items():
        (tmp_path / f"{seq}.txt").write_text(text)
    want = json.loads(cli("eval", "--kitti", kitti_root, "--results", tmp_path, "--json").stdout)
    assert cbmot.kitti.evaluate(kitti_root, tmp_path) == want
    assert cbmot.kitti.evaluate(kitti_root, cli_files) == want
    car = [r for r in want["results"] if r["class"] == "car"]
    assert car and all(math.isfinite(r["samota"]) for r in car), car[:1]
