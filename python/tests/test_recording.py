"""cbmot.replay and cbmot.compare write the CLI's recordings; with recording_id a user's own
rr.log data and cbmot's entities are one recording (same application and recording ID)."""

import os
import re
import shutil
import subprocess

import pytest

import cbmot


@pytest.fixture(scope="module")
def rerun_cli():
    exe = shutil.which("rerun") or os.path.join(os.path.dirname(os.sys.executable), "rerun")
    if not os.path.exists(exe):
        pytest.skip("no rerun CLI (pip install rerun-sdk==0.36.3) to read the recordings back")
    return exe


def store_ids(rerun_cli, path):
    out = subprocess.run([rerun_cli, "rrd", "print", str(path)], check=True, capture_output=True, text=True).stdout
    return set(re.findall(r'store_id: StoreId\(\s*(\w+),\s*"([^"]*)",\s*"([^"]*)"', out))


def verify(rerun_cli, path):
    r = subprocess.run([rerun_cli, "rrd", "verify", str(path)], capture_output=True, text=True)
    assert r.returncode == 0 and "1 file verified without error" in r.stdout + r.stderr, r


def test_replay_with_a_recording_id_joins_the_users_data(rerun_cli, tmp_path):
    rr = pytest.importorskip("rerun")
    rid = "pytest-kitti-0001"
    mine = tmp_path / "mine.rrd"
    rec = rr.RecordingStream("cbmot", recording_id=rid)
    rec.save(str(mine))
    rec.set_time("frame", sequence=1)
    rec.log("mine/points", rr.Points3D([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]]))
    rec.flush()
    rec.disconnect()
    out = tmp_path / "cbmot.rrd"
    cbmot.replay(out=out, recording_id=rid, frame_range="0..3")
    verify(rerun_cli, out)
    assert store_ids(rerun_cli, out) >= {("Recording", "cbmot", rid)}
    assert store_ids(rerun_cli, mine) == {("Recording", "cbmot", rid)}


def test_replay_and_compare_write_the_cli_recordings(rerun_cli, tmp_path):
    cbmot.replay(out=tmp_path / "r.rrd", frame_range="0..3", preset="count-based", max_age=5)
    cbmot.compare(out=tmp_path / "c.rrd", frame_range="0..3")
    for f in ("r.rrd", "c.rrd"):
        verify(rerun_cli, tmp_path / f)
    # A new recording ID by default.
    (kind, app, rid), = {s for s in store_ids(rerun_cli, tmp_path / "r.rrd") if s[0] == "Recording"}
    assert app == "cbmot" and rid


def test_errors_are_the_cli_messages_as_python_exceptions(tmp_path):
    with pytest.raises(ValueError, match="--score-decay"):
        cbmot.replay(out=tmp_path / "x.rrd", score_decay=3)
    with pytest.raises(TypeError, match="unexpected argument '--no-such-flag'"):
        cbmot.replay(out=tmp_path / "x.rrd", no_such_flag=True)
    with pytest.raises(FileNotFoundError, match="nope.json"):
        cbmot.replay(out=tmp_path / "x.rrd", results=tmp_path / "nope.json")
    assert not (tmp_path / "x.rrd").exists()


def test_a_recording_may_not_replace_a_sensor_file_it_reads(tmp_path):
    """A LIDAR sweep is read while recording, after the output was opened: it is refused when
    the recording would land on it, and the sweep is kept."""
    import shutil

    from conftest import DEMO

    demo = tmp_path / "demo"
    shutil.copytree(DEMO, demo)
    sweep = sorted((demo / "samples" / "LIDAR_TOP").iterdir())[0]
    before = sweep.read_bytes()
    with pytest.raises(ValueError, match="is an input of this command"):
        cbmot.replay(out=sweep, dataroot=demo)  # every key frame's sweep is read
    assert sweep.read_bytes() == before
    assert [p.name for p in sweep.parent.iterdir() if ".tmp" in p.name] == []


def test_a_recording_at_the_series_limit_verifies_and_one_past_it_is_refused(cli, rerun_cli, tmp_path):
    """Issue 28, class 7: with about 8500 score series Rerun's reader rejects the file's footer
    ("TooManyTables"); cbmot caps a recording at 5000 (runs and focus together) and refuses
    more. Eight scenes of 500 objects have over 5000 tracklets matched after birth."""
    ds = tmp_path / "s"
    cli("synth", "--out", ds, "--scenes", "8", "--objects", "500", "--false-positives", "10", "--sensors", "none")
    r = cli("replay", "--dataroot", ds, "--max-series", "5000", "--out", tmp_path / "r.rrd")
    assert "5000 score series" in r.stderr, r.stderr
    verify(rerun_cli, tmp_path / "r.rrd")
    cli("compare", "--dataroot", ds, "--max-series", "2500", "--out", tmp_path / "c.rrd")
    verify(rerun_cli, tmp_path / "c.rrd")
    with pytest.raises(subprocess.CalledProcessError) as e:
        cli("compare", "--dataroot", ds, "--max-series", "2501", "--out", tmp_path / "c2.rrd")
    assert "5002 score series, more than the 5000 a recording can hold" in e.value.stderr
    assert not (tmp_path / "c2.rrd").exists()
