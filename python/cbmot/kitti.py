"""KITTI tracking input and AB3DMOT's 3D MOT evaluation, as ``cbmot track --kitti`` and
``cbmot eval --kitti`` run them."""

from __future__ import annotations

import json
import os
from typing import Any, Dict, List, Optional, Sequence, Union

from . import _cbmot

__all__ = ["read_frames", "track", "evaluate"]

PathLike = Union[str, "os.PathLike[str]"]


def read_frames(root: PathLike, split: str = "val", *, detector: str = "pointrcnn", tracker: Any = None) -> List[Dict[str, Any]]:
    """The frames of a KITTI tracking root's sequences (``val``: the seqmap's 11, ``train``,
    ``all``, or ``"0001,0006"``), in the tracker's z-up frame, 10 Hz, as ``cbmot track --kitti``
    reads them for ``tracker`` (default: ``Tracker(dataset="kitti")``; PointRCNN's logits go
    through a sigmoid when its score update needs probabilities). Frames as
    :func:`cbmot.read_frames` gives them; ``scene`` is the sequence."""
    core = tracker._core if tracker is not None else None
    return _cbmot.kitti_read_frames(root, split, detector=detector, tracker=core)


def track(
    root: PathLike,
    split: str = "val",
    *,
    detector: str = "pointrcnn",
    out: Optional[PathLike] = None,
    preset: str = "cbmot",
    **params: Any,
) -> Dict[str, str]:
    """``cbmot track --kitti``: the text of each sequence's KITTI result file, by sequence, as the
    CLI writes them (and into the folder ``out`` when given). Parameters as :class:`cbmot.Tracker`
    takes them, with KITTI's defaults."""
    return dict(_cbmot.kitti_track(root, split, detector=detector, out=out, preset=preset, **params))


def evaluate(
    root: PathLike,
    results: Union[PathLike, Dict[str, str]],
    split: str = "val",
    *,
    classes: Optional[Sequence[str]] = None,
    iou_thresholds: Optional[Sequence[float]] = None,
    curves: bool = False,
) -> Dict[str, Any]:
    """``cbmot eval --kitti --json``: AB3DMOT's sAMOTA, AMOTA, AMOTP and CLEAR MOT per class and
    3D IoU threshold (default car, pedestrian, cyclist at 0.25, 0.5, 0.7) of ``results``, a folder
    of ``<seq>.txt`` files or the dict :func:`track` returns. ``curves`` adds the per-recall
    curves (as ``kitti_metrics.json`` has them)."""
    if isinstance(classes, str):
        raise TypeError("classes: expected a list of class names, got one string")
    text = _cbmot.kitti_evaluate_json(
        root,
        results,
        split,
        classes=list(classes) if classes is not None else None,
        iou_thresholds=list(iou_thresholds) if iou_thresholds is not None else None,
        curves=curves,
    )
    return json.loads(text)
