"""Shared fixtures: the repository, the `cbmot` binary the CLI side of each comparison runs
(`cargo build --release` makes it; CBMOT_BIN overrides), and the licensed KITTI data
(CBMOT_SHARED_DATA, as the Rust tests read it)."""

import os
import pathlib
import subprocess

import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]
DEMO = REPO / "data" / "demo"


@pytest.fixture(scope="session")
def cli():
    exe = pathlib.Path(os.environ.get("CBMOT_BIN", REPO / "target" / "release" / "cbmot"))
    if not exe.is_file():
        pytest.fail(f"no cbmot binary at {exe}: run `cargo build --release` first (or set CBMOT_BIN)")

    def run(*args, **kw):
        return subprocess.run([str(exe), *map(str, args)], check=True, capture_output=True, text=True, **kw)

    return run


@pytest.fixture(scope="session")
def kitti_root():
    shared = os.environ.get("CBMOT_SHARED_DATA")
    if not shared:
        pytest.skip("CBMOT_SHARED_DATA is not set: the KITTI comparisons need the licensed data")
    root = pathlib.Path(shared) / "kitti"
    if not root.is_dir():
        pytest.fail(f"CBMOT_SHARED_DATA is set but {root} is missing")
    return root
