#!/usr/bin/env python3
"""cbmot benchmarks: whole-process wall time and peak memory, with baselines measured in the same run.

Usage: python3 scripts/bench.py [synth|track|eval|replay|sweep|all] [--runs N] [--dir bench-out]

`synth` times `cbmot synth` on the 150 scenes x 40 frames x ~200 detections set.
`eval` times `cbmot eval` on that set, and the official devkit on a 2-scene subset of the same
density (from target/devkit-venv, which .ci/run creates).
`replay` times `cbmot replay` on that set (whole, --no-gt, and one scene) against `cbmot track`.
`track` times `cbmot track` on that set against `cbmot track --parse-only` (reading, parsing and
validating the same detections file), with the output on the working disk and on tmpfs.
`waymo` times `cbmot eval --waymo-gt` on a Waymo-val-sized synthetic set (200 contexts x 200
frames) against the official Waymo metric (scripts/waymo_oracle.py, one run, from the throwaway
venv in $CBMOT_WAYMO_VENV, default /tmp/wv; see scripts/waymo_goldens.py), and `cbmot track
--waymo-frames` against its --parse-only.
`python` times the Python package's Tracker.step loop over that set's frames
(scripts/bench_python_step.py, in the venv $CBMOT_PY_VENV, default target/py-venv, with cbmot
installed: `pip install ./python`) against the tracking time of `cbmot track` on the same frames
(CBMOT_TIMING's "track" figure, measured in the same run), and the pure-Python cost of building
the arrays from the detections file.
`hota` times HOTA and Identity: `cbmot eval` with and without them on the 150-scene set and on
the Waymo set; then, on the input cbmot computed from (`--hota-input`), `cbmot hota --input`
against TrackEval's HOTA and Identity (scripts/hota_whole_eval.py, one run, in the venv
$CBMOT_TRACKEVAL_VENV, default /tmp/tev; see scripts/hota_goldens.py), both as whole processes,
and TrackEval's metric alone (its inputs in memory) against the HOTA part of `cbmot eval`.
`sweep` times the paper's 270-point grid on that set (one run) against one `cbmot track` + `cbmot eval`.
Each figure is the median of N runs (default 3) after one warm-up run, so the input is in the page cache.
"""
import argparse
import os
import statistics
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BIN = os.path.join(ROOT, "target", "release", "cbmot")
BIG = ["--scenes", "150", "--frames", "40", "--objects", "500", "--false-positives", "10", "--sensors", "none"]


def run(cmd):
    """Runs cmd, returns (seconds, peak RSS in MB)."""
    t0 = time.perf_counter()
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, ru = os.wait4(p.pid, 0)
    dt = time.perf_counter() - t0
    err = p.stderr.read().decode()
    if os.waitstatus_to_exitcode(status) != 0:
        sys.exit(f"failed: {' '.join(cmd)}\n{err}")
    return dt, ru.ru_maxrss / 1024.0


def measure(name, cmd, runs):
    run(cmd)  # warm-up: page cache, lazy allocations
    res = [run(cmd) for _ in range(runs)]
    t = statistics.median(r[0] for r in res)
    m = max(r[1] for r in res)
    print(f"  {name:<44} {t:7.2f} s   peak {m:7.0f} MB   (runs: {', '.join(f'{r[0]:.2f}' for r in res)})")
    return t, m


def ensure_big(d):
    root = os.path.join(d, "synth150")
    if not os.path.exists(os.path.join(root, "synth_info.json")):
        subprocess.check_call([BIN, "synth", "--out", root] + BIG, stderr=subprocess.DEVNULL)
    return root


def bench_synth(d, runs):
    print("synth: 150 scenes x 40 frames, --objects 500 --false-positives 10")
    out = os.path.join(d, "synth150-timing")
    t, _ = measure("cbmot synth " + " ".join(BIG), [BIN, "synth", "--out", out] + BIG, runs)
    size = sum(os.path.getsize(os.path.join(dp, f)) for dp, _, fs in os.walk(out) for f in fs)
    dets = os.path.getsize(os.path.join(out, "detections.json"))
    print(f"  output {size / 1e6:.0f} MB in all, detections.json {dets / 1e6:.0f} MB")


def bench_track(d, runs):
    root = ensure_big(d)
    dets = os.path.getsize(os.path.join(root, "detections.json"))
    print(f"track: {root} (detections.json {dets / 1e6:.0f} MB)")
    base, _ = measure("baseline: cbmot track --parse-only", [BIN, "track", "--dataroot", root, "--parse-only"], runs)
    t_disk, m = measure("cbmot track (output on the working disk)", [BIN, "track", "-q", "--dataroot", root, "--out", os.path.join(d, "tracks.json")], runs)
    shm = "/dev/shm" if os.path.isdir("/dev/shm") else d
    t_shm, _ = measure(f"cbmot track (output on {shm})", [BIN, "track", "-q", "--dataroot", root, "--out", os.path.join(shm, "cbmot-bench-tracks.json")], runs)
    print(f"  ratio track / parse: {t_disk / base:.2f} (disk), {t_shm / base:.2f} ({shm}); peak memory {m:.0f} MB")


def bench_eval(d, runs):
    root = ensure_big(d)
    tracks = os.path.join(d, "tracks.json")
    if not os.path.exists(tracks):
        subprocess.check_call([BIN, "track", "-q", "--dataroot", root, "--out", tracks], stderr=subprocess.DEVNULL)
    print(f"eval: {root}, 150 scenes (6000 samples)")
    t_big, m = measure("cbmot eval (150 scenes)", [BIN, "eval", "--dataroot", root, "--results", tracks], runs)
    t_plain, _ = measure("cbmot eval --no-hota (150 scenes)", [BIN, "eval", "--dataroot", root, "--results", tracks, "--no-hota"], runs)
    print(f"  HOTA and identity add {100 * (t_big / t_plain - 1):.0f} % to cbmot eval ({t_big:.2f} s against {t_plain:.2f} s)")
    # The devkit on a subset of the same density (2 scenes of the same generator settings).
    sub = os.path.join(d, "synth2")
    if not os.path.exists(os.path.join(sub, "synth_info.json")):
        subprocess.check_call([BIN, "synth", "--out", sub, "--scenes", "2"] + BIG[2:], stderr=subprocess.DEVNULL)
        subprocess.check_call([BIN, "track", "-q", "--dataroot", sub, "--out", os.path.join(sub, "tracks.json")], stderr=subprocess.DEVNULL)
    py = os.path.join(ROOT, "target", "devkit-venv", "bin", "python")
    if not os.path.exists(py):
        print("  (devkit comparison skipped: run .ci/run once to create target/devkit-venv)")
        return
    t_sub, _ = measure("cbmot eval (2 scenes)", [BIN, "eval", "--dataroot", sub, "--results", os.path.join(sub, "tracks.json")], runs)
    t_dk, _ = measure("nuscenes-devkit 1.2.0 (2 scenes)", [py, os.path.join(ROOT, "scripts", "devkit_eval.py"), sub, "v1.0-synth", "synth_val", os.path.join(sub, "tracks.json"), os.path.join(d, "devkit-out")], 1)
    print(f"  devkit / cbmot on the 2-scene subset: {t_dk / t_sub:.0f}x; devkit per scene {t_dk / 2:.1f} s "
          f"(x150 = {t_dk * 75 / 60:.0f} min, extrapolated); cbmot 150 scenes {t_big:.2f} s, peak {m:.0f} MB")


def trackeval_seconds(py, inp):
    """TrackEval's time on a `--hota-input` file, as scripts/hota_whole_eval.py reports it."""
    out = os.path.join(os.path.dirname(inp), "trackeval-" + os.path.basename(inp))
    r = subprocess.run([py, os.path.join(ROOT, "scripts", "hota_whole_eval.py"), inp, out], capture_output=True, text=True, check=True)
    line = [l for l in r.stderr.splitlines() if l.startswith("TrackEval:")][0]
    return float(line.split()[1])


def bench_hota(d, runs):
    root = ensure_big(d)
    tracks = os.path.join(d, "tracks.json")
    if not os.path.exists(tracks):
        subprocess.check_call([BIN, "track", "-q", "--dataroot", root, "--out", tracks], stderr=subprocess.DEVNULL)
    wroot = os.path.join(d, "waymo200")
    wgt, wtracks = os.path.join(wroot, "gt.bin"), os.path.join(wroot, "tracks.bin")
    sets = [("nuScenes 150 scenes", [BIN, "eval", "--dataroot", root, "--results", tracks])]
    if os.path.exists(wtracks):
        sets.append(("Waymo 200 contexts", [BIN, "eval", "--waymo-gt", wgt, "--results", wtracks]))
    else:
        print(f"  (Waymo skipped: run `bench.py waymo` first to write {wtracks})")
    py = os.path.join(os.environ.get("CBMOT_TRACKEVAL_VENV", "/tmp/tev"), "bin", "python")
    for name, cmd in sets:
        print(f"hota: {name}")
        t_with, _ = measure("cbmot eval", cmd, runs)
        t_without, _ = measure("cbmot eval --no-hota", cmd + ["--no-hota"], runs)
        t_hota = t_with - t_without
        print(f"  HOTA and identity add {100 * (t_with / t_without - 1):.0f} % ({t_hota:.2f} s)")
        if not os.path.exists(py):
            print(f"  (TrackEval skipped: no {py}; see scripts/hota_goldens.py for the venv)")
            continue
        inp = os.path.join(d, "hota-input-" + name.split()[0].lower() + ".json")
        subprocess.check_call(cmd + ["--hota-input", inp], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        print(f"  the same matrices: {inp} ({os.path.getsize(inp) / 1e6:.0f} MB)")
        t_cli, _ = measure("cbmot hota --input (whole process)", [BIN, "hota", "--input", inp], runs)
        t0 = time.perf_counter()
        t_te = trackeval_seconds(py, inp)
        t_script = time.perf_counter() - t0
        print(f"  {'TrackEval 1.3.0 script, whole process (1 run)':<44} {t_script:7.2f} s")
        print(f"  {'  of which HOTA + Identity, inputs in memory':<44} {t_te:7.2f} s")
        part = f"{t_te / t_hota:.0f}x" if t_hota > 0 else "n/a (the HOTA part is within the runs' noise)"
        print(f"  same input, whole process each: TrackEval script / cbmot hota: {t_script / t_cli:.0f}x")
        print(f"  TrackEval's metric alone / cbmot's HOTA part of eval: {part}; / whole cbmot eval: {t_te / t_with:.1f}x")


def bench_replay(d, runs):
    root = ensure_big(d)
    print(f"replay: {root}, 150 scenes")
    t_track, _ = measure("baseline: cbmot track", [BIN, "track", "-q", "--dataroot", root, "--out", os.path.join(d, "tracks.json")], runs)
    rrd = os.path.join(d, "replay150.rrd")
    t_rep, m = measure("cbmot replay (GT, evaluation, failure events)", [BIN, "replay", "--dataroot", root, "--out", rrd], runs)
    size = os.path.getsize(rrd)
    rrd2 = os.path.join(d, "replay150-nogt.rrd")
    t_nogt, _ = measure("cbmot replay --no-gt", [BIN, "replay", "--no-gt", "--dataroot", root, "--out", rrd2], runs)
    size2 = os.path.getsize(rrd2)
    crop = os.path.join(d, "replay-one-scene.rrd")
    t_crop, _ = measure("cbmot replay --scene synth-0000", [BIN, "replay", "--dataroot", root, "--scene", "synth-0000", "--out", crop], runs)
    print(f"  ratio replay / track: {t_rep / t_track:.2f} (with GT), {t_nogt / t_track:.2f} (--no-gt); "
          f".rrd {size / 1e6:.0f} MB (--no-gt {size2 / 1e6:.0f} MB), one-scene crop {os.path.getsize(crop) / 1e6:.1f} MB; peak {m:.0f} MB")


def bench_sensors(d, runs):
    """A one-scene dataroot of realistic sensor density (synth --sensors dense: ~34 000 points per
    frame, six 1600x900 JPEGs of ~110 kB), replayed with and without its sensor data; and a
    --failure crop (21 frames) of a three-scene one."""
    sizes = {"sensors1": 1, "sensors3": 3}
    for name, n in sizes.items():
        root = os.path.join(d, name)
        if not os.path.exists(os.path.join(root, "synth_info.json")):
            subprocess.check_call([BIN, "synth", "--out", root, "--sensors", "dense", "--scenes", str(n), "--frames", "40",
                                   "--objects", "60"], stderr=subprocess.DEVNULL)
    one, three = (os.path.join(d, k) for k in sizes)
    big = os.path.join(d, "sensors150")
    if not os.path.exists(os.path.join(big, "synth_info.json")):
        subprocess.check_call([BIN, "synth", "--out", big] + BIG[:-2] + ["--sensors", "dense", "--sensor-scenes", "1"],
                              stderr=subprocess.DEVNULL)
    print(f"sensors: {one} (1 scene x 40 frames), {three} (3 scenes), synth --sensors dense")
    for label, extra, crop in [("whole scene", [], "one"), ("--failure 1 crop", ["--failure", "1"], "three")]:
        root = one if crop == "one" else three
        out = os.path.join(d, f"sensors-{crop}.rrd")
        t_s, _ = measure(f"replay {label}, with sensors", [BIN, "replay", "--dataroot", root, "--out", out] + extra, runs)
        size = os.path.getsize(out)
        out0 = os.path.join(d, f"sensors-{crop}-none.rrd")
        t_0, _ = measure(f"replay {label}, --no-sensors", [BIN, "replay", "--dataroot", root, "--no-sensors", "--out", out0] + extra, runs)
        print(f"  {label}: {t_s / t_0:.2f}x the time without sensors; .rrd {size / 1e6:.1f} MB (without {os.path.getsize(out0) / 1e6:.1f} MB)")
    # A one-scene crop of the 150-scene set, whose first scene has dense sensor files.
    out = os.path.join(d, "sensors-150-crop.rrd")
    crop = ["replay", "--dataroot", big, "--scene", "synth-0000"]
    t_s, _ = measure("replay --scene synth-0000 of 150, with sensors", [BIN] + crop + ["--out", out], runs)
    size = os.path.getsize(out)
    t_0, _ = measure("replay --scene synth-0000 of 150, --no-sensors", [BIN] + crop + ["--no-sensors", "--out", out], runs)
    print(f"  one-scene crop of 150 scenes: {t_s / t_0:.2f}x the time without sensors; .rrd {size / 1e6:.1f} MB")
    # Waymo: a 150-context set whose first context has the real TOP LIDAR's range image (64 x 2650,
    # ~150 000 returns per frame) and five 1600x900 JPEGs in its segment.
    wroot = os.path.join(d, "waymo-sensors150")
    if not os.path.exists(os.path.join(wroot, "gt.bin")):
        subprocess.check_call([BIN, "synth", "--format", "waymo", "--out", wroot, "--scenes", "150", "--sensors", "dense",
                               "--sensor-scenes", "1"], stderr=subprocess.DEVNULL)
    ctx = sorted(os.listdir(os.path.join(wroot, "segments")))[0][len("segment-"):-len(".tfrecord")]
    base = [BIN, "replay", "--waymo-frames", os.path.join(wroot, "segments"), "--detections",
            os.path.join(wroot, "detections.bin"), "--scene", ctx]
    for label, extra in [("whole context", []), ("--failure 1 crop", ["--failure", "1"])]:
        out = os.path.join(d, "waymo-sensors.rrd")
        t_s, _ = measure(f"waymo replay {label} of 150, with sensors", base + extra + ["--out", out], runs)
        size = os.path.getsize(out)
        t_0, _ = measure(f"waymo replay {label} of 150, --no-sensors", base + extra + ["--no-sensors", "--out", out], runs)
        print(f"  waymo {label} (one context of 150): {t_s / t_0:.2f}x the time without sensors; .rrd {size / 1e6:.1f} MB")


def bench_python(d, runs):
    import json
    root = ensure_big(d)
    py = os.path.join(os.environ.get("CBMOT_PY_VENV", os.path.join(ROOT, "target", "py-venv")), "bin", "python")
    if not os.path.exists(py):
        sys.exit(f"python: no venv at {py} (python3 -m venv target/py-venv; target/py-venv/bin/pip install numpy ./python)")
    print(f"python: Tracker.step over {root} against cbmot track's tracking time")
    out = os.path.join("/dev/shm" if os.path.isdir("/dev/shm") else d, "cbmot-bench-py-tracks.json")
    env = dict(os.environ, CBMOT_TIMING="1")
    cli, py_runs = [], []
    for i in range(runs + 1):  # the first of each is a warm-up
        p = subprocess.run([BIN, "track", "-q", "--dataroot", root, "--out", out], env=env, capture_output=True, text=True, check=True)
        line = next(l for l in p.stderr.splitlines() if l.startswith("timing:"))
        track_s = float(line.split("track ")[1].split(" s")[0])
        q = subprocess.run([py, os.path.join(ROOT, "scripts", "bench_python_step.py"), root], capture_output=True, text=True, check=True)
        r = json.loads(q.stdout.strip().splitlines()[-1])
        if i > 0:
            cli.append(track_s)
            py_runs.append(r)
    med = lambda xs: statistics.median(xs)  # noqa: E731
    t_cli = med(cli)
    t_step = med([r["step_loop"] for r in py_runs])
    print(f"  {'cbmot track: tracking (CBMOT_TIMING)':<44} {t_cli:7.2f} s   (runs: {', '.join(f'{x:.2f}' for x in cli)})")
    steps = ", ".join(f"{r['step_loop']:.2f}" for r in py_runs)
    print(f"  {'Python: Tracker.step loop':<44} {t_step:7.2f} s   (runs: {steps})")
    print(f"  {'Python: Tracker(trace=False).step loop':<44} {med([r['step_loop_no_trace'] for r in py_runs]):7.2f} s")
    print(f"  {'Python: cbmot.read_frames (arrays)':<44} {med([r['read_frames'] for r in py_runs]):7.2f} s")
    print(f"  {'user: json.load of detections.json':<44} {med([r['json_load'] for r in py_runs]):7.2f} s")
    print(f"  {'user: per-frame arrays built in Python':<44} {med([r['build_arrays'] for r in py_runs]):7.2f} s")
    r = py_runs[0]
    print(f"  {r['frames']} frames, {r['detections']} detections, {r['boxes']} boxes written; ratio step loop / cbmot track: {t_step / t_cli:.2f}")


def bench_sweep(d, runs):
    root = ensure_big(d)
    print(f"sweep: {root}, 150 scenes, the paper's 270-point grid")
    tracks = os.path.join(d, "tracks.json")
    t_track, _ = measure("baseline: cbmot track", [BIN, "track", "-q", "--dataroot", root, "--out", tracks], runs)
    t_eval, _ = measure("baseline: cbmot eval", [BIN, "eval", "--dataroot", root, "--results", tracks], runs)
    one = t_track + t_eval
    # The whole grid is long: one timed run, no warm-up (the baselines warmed the page cache).
    res = [run([BIN, "sweep", "-q", "--dataroot", root, "--out", os.path.join(d, "sweep150")]) for _ in range(1)]
    t, m = res[0]
    print(f"  {'cbmot sweep (270 points)':<44} {t:7.2f} s   peak {m:7.0f} MB")
    print(f"  per point {t / 270:.2f} s; one track + eval {one:.2f} s; "
          f"sweep / (270 x (track + eval)) = {t / (270 * one):.3f}; whole grid {t / 60:.1f} min")


# Without sensor data: the tracker and the metric read labels and boxes only.
WAYMO_SET = ["--scenes", "200", "--frames", "200", "--objects", "150", "--seed", "1", "--sensors", "none"]


def bench_waymo(d, runs):
    root = os.path.join(d, "waymo200")
    if not os.path.exists(os.path.join(root, "gt.bin")):
        subprocess.check_call([BIN, "synth", "--format", "waymo", "--out", root] + WAYMO_SET, stderr=subprocess.DEVNULL)
    seg, dets, gt = os.path.join(root, "segments"), os.path.join(root, "detections.bin"), os.path.join(root, "gt.bin")
    size = sum(os.path.getsize(os.path.join(seg, f)) for f in os.listdir(seg))
    print(f"waymo: {root}, 200 contexts x 200 frames (segments {size / 1e6:.0f} MB, detections.bin "
          f"{os.path.getsize(dets) / 1e6:.0f} MB, gt.bin {os.path.getsize(gt) / 1e6:.0f} MB)")
    track = [BIN, "track", "-q", "--waymo-frames", seg, "--detections", dets]
    base, _ = measure("baseline: cbmot track --waymo-frames --parse-only", track + ["--parse-only"], runs)
    t_disk, m = measure("cbmot track --waymo-frames (output on the working disk)", track + ["--out", os.path.join(root, "tracks.bin")], runs)
    shm = "/dev/shm" if os.path.isdir("/dev/shm") else d
    t_shm, _ = measure(f"cbmot track --waymo-frames (output on {shm})", track + ["--out", os.path.join(shm, "cbmot-bench-tracks.bin")], runs)
    print(f"  ratio track / parse: {t_disk / base:.2f} (disk), {t_shm / base:.2f} ({shm}); peak memory {m:.0f} MB")
    tracks = os.path.join(root, "tracks.bin")
    t_eval, m_eval = measure("cbmot eval --waymo-gt", [BIN, "eval", "--waymo-gt", gt, "--results", tracks], runs)
    py = os.path.join(os.environ.get("CBMOT_WAYMO_VENV", "/tmp/wv"), "bin", "python")
    if not os.path.exists(py):
        print(f"  (official metric skipped: no {py}; see scripts/waymo_goldens.py for the venv)")
        return
    oracle = [py, os.path.join(ROOT, "scripts", "waymo_oracle.py"), gt, tracks, os.path.join(root, "official.json")]
    t_off, m_off = run(oracle)
    print(f"  {'official waymo-open-dataset 1.6.7 op (1 run)':<44} {t_off:7.2f} s   peak {m_off:7.0f} MB")
    print(f"  official / cbmot eval: {t_off / t_eval:.0f}x; peak memory cbmot {m_eval:.0f} MB, official {m_off:.0f} MB")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("what", nargs="?", default="all",
                    choices=["synth", "track", "eval", "hota", "replay", "sensors", "python", "sweep", "waymo", "all"])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--dir", default=os.path.join(ROOT, "bench-out"))
    a = ap.parse_args()
    os.makedirs(a.dir, exist_ok=True)
    subprocess.check_call(["cargo", "build", "--release", "--quiet"], cwd=ROOT)
    print(f"machine: {os.cpu_count()} cores; cbmot {subprocess.check_output([BIN, '--version']).decode().strip()}")
    if a.what in ("synth", "all"):
        bench_synth(a.dir, a.runs)
    if a.what in ("track", "all"):
        bench_track(a.dir, a.runs)
    if a.what in ("eval", "all"):
        bench_eval(a.dir, a.runs)
    if a.what in ("hota", "all"):
        bench_hota(a.dir, a.runs)
    if a.what in ("replay", "all"):
        bench_replay(a.dir, a.runs)
    if a.what in ("sensors", "all"):
        bench_sensors(a.dir, a.runs)
    if a.what in ("python", "all"):
        bench_python(a.dir, a.runs)
    if a.what in ("sweep", "all"):
        bench_sweep(a.dir, a.runs)
    if a.what in ("waymo", "all"):
        bench_waymo(a.dir, a.runs)


if __name__ == "__main__":
    main()
