"""The KITTI val split (../shared/data, CBMOT_SHARED_DATA): Tracker.step driven from Python
gives the ids, scores and boxes of `cbmot track --kitti`; cbmot.kitti.track writes its files
byte for byte; cbmot.kitti.evaluate equals `cbmot eval --kitti --json`."""

import json
import math

import pytest

import cbmot
from test_recorder import entities
from test_recording import rerun_cli, verify  # noqa: F401  (fixture and helper)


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


def test_a_recorder_on_kitti_writes_the_cli_rows_and_records_the_decisions(rerun_cli, cli, kitti_root, cli_files, tmp_path):
    """Recorder(gt=KITTI root): a step loop's logged boxes are the CLI's 3D rows of each sequence
    logged, evaluated as `cbmot eval --kitti` evaluates them; the recording verifies and draws
    the tracker's matches."""
    t = cbmot.Tracker(dataset="kitti", trace=True)
    frames = cbmot.kitti.read_frames(kitti_root, "0001", tracker=t)
    out = tmp_path / "k.rrd"
    with cbmot.Recorder(out, label="mine", gt=kitti_root) as rec:
        for f in frames:
            o = t.step(**f["detections"], timestamp=f["timestamp"], first=f["first"])
            steps = {s["id"]: s["kind"] for s in t.frame_trace()["tracklets"]}
            kinds = [steps[int(i)] for i in o["tracking_id"]]
            o["state"] = [k["kind"] for k in kinds]
            o["detection_index"] = [k.get("det", -1) for k in kinds]
            o["cost"] = [k.get("cost", math.nan) for k in kinds]
            rec.log(f, o)
        results = rec.results
    # Step's detection_frame/detection_index name each box's detection: its 2D box and alpha,
    # so the rows are the CLI's, byte for byte.
    assert list(results) == ["0001"] and results["0001"] == cli_files["0001"]
    verify(rerun_cli, out)
    ents = entities(rerun_cli, out)
    assert {"/mine/world/tracklets", "/mine/world/matches", "/mine/world/gt"} <= ents, sorted(ents)[:30]
    d = tmp_path / "res"
    d.mkdir()
    (d / "0001.txt").write_text(results["0001"])
    ours = cbmot.kitti.evaluate(kitti_root, d, "0001")
    theirs = json.loads(cli("eval", "--kitti", kitti_root, "--kitti-split", "0001", "--results", cli_files_dir(cli_files, tmp_path), "--json").stdout)
    assert ours == theirs


def test_a_kitti_box_without_its_detection_gets_its_projected_2d_box(kitti_root, cli_files):
    """Without detection columns a row's 2D box is its 3D box projected into image 2 (a row of
    -1s would be ignored by the evaluation: under 25 px high); the 3D columns are unchanged."""
    t = cbmot.Tracker(dataset="kitti")
    rec = cbmot.Recorder(gt=kitti_root)
    for f in cbmot.kitti.read_frames(kitti_root, "0001", tracker=t):
        o = t.step(**f["detections"], timestamp=f["timestamp"], first=f["first"])
        rec.log(f, {k: v for k, v in o.items() if k not in ("detection_frame", "detection_index")})
    rows = [line.split() for line in rec.results["0001"].splitlines()]
    cli_rows = [line.split() for line in cli_files["0001"].splitlines()]
    assert [(r[:3], r[10:]) for r in rows] == [(r[:3], r[10:]) for r in cli_rows]
    heights = [float(r[9]) - float(r[7]) for r in rows]
    assert all(h > 0 for h in heights) and len(rows) > 100
    # Close to the detector's own 2D boxes: the median difference in height under 1 % (0.35 %
    # measured on 0001).
    rel = sorted(abs(h - (float(c[9]) - float(c[7]))) / (float(c[9]) - float(c[7])) for h, c in zip(heights, cli_rows))
    assert rel[len(rel) // 2] < 0.01, rel[len(rel) // 2]


def cli_files_dir(files, tmp_path):
    d = tmp_path / "cli"
    d.mkdir()
    for seq, text in files.items():
        (d / f"{seq}.txt").write_text(text)
    return d
