"""The Waymo Open Dataset: segment TFRecords and `Objects` files in, Waymo tracking results out,
and the official tracking metric, as ``cbmot track --waymo-frames`` and ``cbmot eval
--waymo-gt`` run them."""

from __future__ import annotations

import json
import os
from typing import Any, Dict, Optional, Union

from . import _cbmot

__all__ = ["track", "evaluate"]

PathLike = Union[str, "os.PathLike[str]"]


def track(
    frames: PathLike,
    detections: PathLike,
    *,
    out: Optional[PathLike] = None,
    signs: bool = False,
    preset: str = "cbmot",
    **params: Any,
) -> bytes:
    """``cbmot track --waymo-frames FRAMES --detections DETECTIONS``: the tracking results as the
    bytes of a Waymo ``Objects`` file, the CLI's byte for byte (written to ``out`` too when
    given). ``frames``: a segment TFRecord or a folder of them; ``signs``: track signs too.
    Parameters as :class:`cbmot.Tracker` takes them, with Waymo's defaults."""
    return _cbmot.waymo_track(frames, detections, out=out, signs=signs, preset=preset, **params)


def evaluate(gt: PathLike, results: PathLike) -> Dict[str, Any]:
    """``cbmot eval --waymo-gt GT --results RESULTS --json``: the official Waymo tracking metric
    (MOTA, MOTP, misses, mismatches, false positives per type and difficulty level), identical
    to waymo-open-dataset 1.6.7's. ``gt``: an ``Objects`` file or segment TFRecords with labels."""
    return json.loads(_cbmot.waymo_evaluate_json(gt, results))
