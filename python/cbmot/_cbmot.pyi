"""Type stubs of the compiled bindings (python/src/lib.rs). The public API is cbmot's Python
modules, which wrap these; each returns what the CLI writes (JSON text where the CLI writes a
file, parsed by the wrappers)."""

import os
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

_Path = Union[str, "os.PathLike[str]"]

PARAMETERS: List[str]
PRESETS: List[str]
__version__: str

class Tracker:
    def __init__(self, preset: str = "cbmot", *, dataset: str = "nuscenes", trace: bool = True, **params: Any) -> None: ...
    def step(
        self,
        translation: Any,
        size: Any,
        rotation: Any,
        velocity: Any,
        score: Any,
        name: Sequence[str],
        timestamp: float,
        *,
        first: bool = False,
    ) -> Dict[str, Any]: ...
    def trace_json(self) -> str: ...
    def config_json(self) -> str: ...
    @property
    def flags(self) -> str: ...
    @property
    def births(self) -> int: ...
    @property
    def frames(self) -> int: ...

def read_frames(
    detections: Optional[_Path] = None,
    *,
    dataroot: Optional[_Path] = None,
    version: Optional[str] = None,
    split: Optional[str] = None,
    frames: Optional[_Path] = None,
    score_transform: Optional[str] = None,
    tracker: Optional[Tracker] = None,
) -> List[Dict[str, Any]]: ...
def track_json(
    detections: Optional[_Path] = None,
    *,
    dataroot: Optional[_Path] = None,
    version: Optional[str] = None,
    split: Optional[str] = None,
    frames: Optional[_Path] = None,
    score_transform: Optional[str] = None,
    preset: str = "cbmot",
    **params: Any,
) -> str: ...
def evaluate_json(
    results: _Path,
    content: Optional[bytes] = None,
    *,
    dataroot: Optional[_Path] = None,
    version: Optional[str] = None,
    split: Optional[str] = None,
    lenient: bool = False,
) -> str: ...
def hota_json(input: _Path, content: Optional[bytes] = None) -> str: ...
def results_json(tokens: Sequence[str], outputs: Sequence[Dict[str, Any]]) -> str: ...
def kitti_results(
    root: _Path, tokens: Sequence[str], outputs: Sequence[Dict[str, Any]], *, detector: str = "pointrcnn"
) -> List[Tuple[str, str]]: ...
def kitti_read_frames(
    root: _Path, split: str = "val", *, detector: str = "pointrcnn", tracker: Optional[Tracker] = None
) -> List[Dict[str, Any]]: ...
def kitti_track(
    root: _Path,
    split: str = "val",
    *,
    detector: str = "pointrcnn",
    out: Optional[_Path] = None,
    preset: str = "cbmot",
    **params: Any,
) -> List[Tuple[str, str]]: ...
def kitti_evaluate_json(
    root: _Path,
    results: Union[_Path, Dict[str, str]],
    split: str = "val",
    *,
    classes: Optional[Sequence[str]] = None,
    iou_thresholds: Optional[Sequence[float]] = None,
    curves: bool = False,
) -> str: ...
def run_command(args: Sequence[str]) -> None: ...
def waymo_track(
    frames: _Path,
    detections: _Path,
    *,
    out: Optional[_Path] = None,
    signs: bool = False,
    preset: str = "cbmot",
    **params: Any,
) -> bytes: ...
def waymo_evaluate_json(gt: _Path, results: _Path) -> str: ...
