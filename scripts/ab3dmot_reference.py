#!/usr/bin/env python3
"""Runs AB3DMOT's own tracker (main.py of github.com/xinshuoweng/AB3DMOT) on the KITTI val split
here, as plain Python, and writes its result rows as the goldens of tests/ab3dmot_exact.rs.

usage: python3 scripts/ab3dmot_reference.py AB3DMOT_CHECKOUT [--kitti ../shared/data/kitti]
                                            [--out tests/golden/ab3dmot] [--keep DIR]
  needs numpy, scipy, filterpy==1.4.5, pyyaml and easydict (AB3DMOT's requirements.txt); numba
  is replaced by a no-op decorator. Nothing of the checkout is copied into this repository: the
  scratch folder is in /tmp and removed afterwards (--keep DIR keeps AB3DMOT's raw result files
  there).

What is set up around AB3DMOT's unchanged code, and why:
  - configs/KITTI.yml with `ego_com: false` (the oxts ego poses are not in the shared data);
    oxts files are empty JSON lists, never read with ego_com off;
  - image_02/<seq>/ holds empty files 000000.png .. for the seqmap's frame count: AB3DMOT lists
    that folder only for the frame range;
  - calib/<seq>.txt are the shared calibration files (AB3DMOT parses them, the tracker does not
    use them with ego_com off);
  - the Xinshuo toolbox helpers (xinshuo_io, xinshuo_miscellaneous), cv2 and the visualisation
    module are small stand-ins (visualisation is off in the config);
  - the detections are the shared PointRCNN files, linked as data/KITTI/detection/<det>_<Cat>_val.

Each golden file <seq>.txt holds one line per AB3DMOT row of that sequence (data_0/<seq>.txt,
all three classes combined): frame, track ID, class and a digest of the row's values. The values
themselves are not kept: they are the licensed PointRCNN detections' boxes and scores (filtered),
and the shared data must not be copied into the repository. The digest is FNV-1a 64 of
"frame class q(h) q(w) q(l) q(x) q(y) z(z) q(ry) q(score)", q(v) = floor(1000 v + 0.5), with ry
first brought to [-pi, pi); tests/ab3dmot_exact.rs computes the same digest from cbmot's rows,
for every rounding within 2e-4 of its values. --keep DIR keeps AB3DMOT's full rows outside the
repository, to look at a difference.
"""
import argparse
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CLASSES = ["Car", "Pedestrian", "Cyclist"]

FILES = ["main.py", "AB3DMOT_libs/__init__.py", "AB3DMOT_libs/box.py", "AB3DMOT_libs/dist_metrics.py",
         "AB3DMOT_libs/io.py", "AB3DMOT_libs/kalman_filter.py", "AB3DMOT_libs/kitti_calib.py",
         "AB3DMOT_libs/kitti_oxts.py", "AB3DMOT_libs/matching.py", "AB3DMOT_libs/model.py",
         "AB3DMOT_libs/utils.py", "AB3DMOT_libs/nuScenes_split.py", "scripts/__init__.py",
         "scripts/post_processing/__init__.py", "scripts/post_processing/combine_trk_cat.py"]

STUBS = {
    "numba.py": "def jit(*a, **k):\n    return a[0] if a and callable(a[0]) else (lambda f: f)\n",
    "cv2.py": "",
    "AB3DMOT_libs/vis.py": "def vis_obj(*a, **k):\n    raise RuntimeError('visualisation is off')\n",
    "xinshuo_io.py": '''import os
def mkdir_if_missing(p):
    d = p if os.path.splitext(p)[1] == '' else os.path.dirname(p)
    os.makedirs(d, exist_ok=True)
def is_path_exists(p):
    return os.path.exists(p)
def fileparts(p):
    d, f = os.path.split(p); n, e = os.path.splitext(f); return d, n, e
def load_list_from_folder(d):
    l = sorted(os.path.join(d, f) for f in os.listdir(d)); return l, len(l)
def load_txt_file(p):
    with open(p) as f: l = f.read().splitlines()
    return l, len(l)
def save_txt_file(lines, p):
    with open(p, 'w') as f:
        for x in lines: f.write(x + '\\n')
''',
    "xinshuo_miscellaneous.py": '''import time
def get_timestring():
    return time.strftime('%Y%m%d_%Hh%Mm%Ss')
def print_log(s, log=None, display=True):
    if display: print(s)
def merge_listoflist(ll, unique=False):
    out = []
    for l in ll:
        for x in l:
            if not (unique and x in out): out.append(x)
    return out
''',
}


def read_seqmap(path):
    seqs = []
    with open(path) as f:
        for line in f:
            p = line.split()
            if p:
                seqs.append((p[0], int(p[3])))
    return seqs


def setup(ab, kitti, work, seqs):
    for f in FILES:
        os.makedirs(os.path.dirname(os.path.join(work, f)) or work, exist_ok=True)
        shutil.copy(os.path.join(ab, f), os.path.join(work, f))
    for name, text in STUBS.items():
        with open(os.path.join(work, name), "w") as f:
            f.write(text)
    os.makedirs(os.path.join(work, "configs"))
    with open(os.path.join(ab, "configs", "KITTI.yml")) as f:
        cfg = f.read()
    lines = [("ego_com                      : false" if l.startswith("ego_com") else l) for l in cfg.splitlines()]
    if not any(l.startswith("ego_com") for l in lines):
        sys.exit("configs/KITTI.yml has no ego_com line")
    with open(os.path.join(work, "configs", "KITTI.yml"), "w") as f:
        f.write("\n".join(lines) + "\n")
    det = os.path.join(work, "data", "KITTI", "detection")
    os.makedirs(det)
    for c in CLASSES:
        os.symlink(os.path.join(kitti, "detections", f"pointrcnn_{c}"), os.path.join(det, f"pointrcnn_{c}_val"))
    tr = os.path.join(work, "data", "KITTI", "tracking", "training")
    os.makedirs(os.path.join(tr, "oxts"))
    os.symlink(os.path.join(kitti, "calib"), os.path.join(tr, "calib"))
    for seq, n in seqs:
        with open(os.path.join(tr, "oxts", seq + ".json"), "w") as f:
            f.write("[]")
        img = os.path.join(tr, "image_02", seq)
        os.makedirs(img)
        for i in range(n):
            open(os.path.join(img, "%06d.png" % i), "w").close()


def fnv1a64(text):
    h = 0xCBF29CE484222325
    for b in text.encode():
        h = ((h ^ b) * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
    return h


def digest(frame, cls, values):
    """The golden's digest of a row: see the module docstring (tests/ab3dmot_exact.rs mirrors it)."""
    v = list(values)
    v[6] = (v[6] + math.pi) % (2 * math.pi) - math.pi
    q = [str(math.floor(x * 1000.0 + 0.5)) for x in v]
    return "%016x" % fnv1a64(" ".join([str(frame), cls] + q))


def compact(src, dst):
    """frame id type digest from AB3DMOT's tracking-format rows (h w l x y z ry score digested)."""
    out = []
    with open(src) as f:
        for line in f:
            p = line.split()
            if not p:
                continue
            if len(p) == 18:  # AB3DMOT's tracking format
                vals = p[10:18]
            elif len(p) == 11:  # frame id type h w l x y z ry score
                vals = p[3:11]
            else:
                sys.exit(f"{src}: unexpected row {line!r}")
            out.append(" ".join([p[0], p[1], p[2], digest(int(p[0]), p[2], [float(x) for x in vals])]))
    tmp = dst + ".tmp"
    with open(tmp, "w") as f:
        f.write("\n".join(out) + "\n")
    os.replace(tmp, dst)
    return len(out)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("checkout")
    ap.add_argument("--kitti", default=os.path.join(ROOT, "..", "shared", "data", "kitti"))
    ap.add_argument("--out", default=os.path.join(ROOT, "tests", "golden", "ab3dmot"))
    ap.add_argument("--keep", help="copy AB3DMOT's raw result files (data_0/<seq>.txt) here")
    ap.add_argument("--from-rows", action="store_true",
                    help="CHECKOUT is a folder of AB3DMOT result files (from --keep): digest them, do not run AB3DMOT")
    a = ap.parse_args()
    if a.from_rows:
        os.makedirs(a.out, exist_ok=True)
        n = 0
        for name in sorted(os.listdir(a.checkout)):
            if name.endswith(".txt"):
                n += compact(os.path.join(a.checkout, name), os.path.join(a.out, name))
        print(f"wrote digests of {n} rows into {a.out}")
        return
    ab = os.path.abspath(a.checkout)
    kitti = os.path.abspath(a.kitti)
    seqs = read_seqmap(os.path.join(kitti, "evaluate_tracking.seqmap.val"))
    work = tempfile.mkdtemp(prefix="cbmot-ab3dmot.")
    try:
        setup(ab, kitti, work, seqs)
        t0 = time.perf_counter()
        p = subprocess.run([sys.executable, "main.py", "--dataset", "KITTI", "--split", "val", "--det_name",
                            "pointrcnn"], cwd=work, env={**os.environ, "PYTHONPATH": work},
                           capture_output=True, text=True)
        secs = time.perf_counter() - t0
        if p.returncode != 0:
            sys.exit(f"AB3DMOT's main.py failed:\n{p.stdout[-3000:]}\n{p.stderr[-3000:]}")
        for line in p.stdout.replace("\r", "\n").splitlines():
            if "FPS" in line:
                print(line.strip())
        frames = sum(n for _, n in seqs)
        print(f"AB3DMOT main.py: {secs:.1f} s whole process for {frames} frames x 3 classes")
        res = os.path.join(work, "results", "KITTI", "pointrcnn_val_H1", "data_0")
        os.makedirs(a.out, exist_ok=True)
        total = 0
        for seq, _ in seqs:
            total += compact(os.path.join(res, seq + ".txt"), os.path.join(a.out, seq + ".txt"))
        print(f"wrote {total} rows into {a.out}/<seq>.txt for {len(seqs)} sequences")
        if a.keep:
            os.makedirs(a.keep, exist_ok=True)
            for seq, _ in seqs:
                shutil.copy(os.path.join(res, seq + ".txt"), os.path.join(a.keep, seq + ".txt"))
    finally:
        shutil.rmtree(work)


if __name__ == "__main__":
    main()
