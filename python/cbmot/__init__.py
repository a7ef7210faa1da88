"""cbmot: the confidence-based 3D multi-object tracker of Benbarka, Schröder and Zell ("Score
refinement for confidence-based 3D multi-object tracking") as a visual debugger, from Python.

A thin layer over the Rust core the ``cbmot`` command line uses: what a call returns is what the
CLI writes for the same input (``cbmot.track`` equals ``cbmot track --out``, ``cbmot.evaluate``
equals ``cbmot eval --eval-out``'s ``metrics_summary.json``). The GIL is released while the core
works. Notes the CLI prints on stderr (a default chosen for the input) are ``UserWarning``\\ s.

See docs/python.md in the repository for a walk-through.
"""

from __future__ import annotations

import json
import os
from typing import Any, Dict, List, Optional, Sequence, Union

import numpy as np

from . import _cbmot
from ._cbmot import PARAMETERS, PRESETS, __version__

PathLike = Union[str, "os.PathLike[str]"]

__all__ = [
    "Tracker",
    "read_frames",
    "track",
    "evaluate",
    "hota",
    "results",
    "replay",
    "compare",
    "Recorder",
    "kitti",
    "waymo",
    "PARAMETERS",
    "PRESETS",
    "__version__",
]


class Tracker:
    """The tracker core, stepped frame by frame (paper Fig. 1: predict, match, score update,
    filter update, object death).

    ``preset`` is ``"cbmot"`` (the paper's confidence-based tracker), ``"count-based"``
    (CenterPoint's) or ``"ab3dmot"``. Every other keyword is a tracker parameter of the CLI's
    parameter table, by its flag's name with underscores: ``score_decay=0.2``,
    ``update="multiplication"``, ``max_age=40`` (or ``None`` for unlimited), ``min_hits``,
    ``det_th``, ``active_th``, ``dlt_th``, ``motion="kf-ca"``, ``metric``, ``matcher``,
    ``lifecycle``, ``output_rule`` (see ``cbmot.PARAMETERS``). An unknown name is a
    ``TypeError``; a value out of range a ``ValueError`` that gives the range.

    ``dataset`` applies the defaults ``cbmot track`` takes for that input when a parameter is not
    given: ``"kitti"`` replaces the point tracker by ``motion="kf-3d"`` (KITTI detections carry
    no velocities), ``"waymo"`` takes CenterPoint's Waymo gates.

    ``trace=False`` keeps no step trace (:meth:`trace` then raises): on the benchmark set a
    step loop then takes 0.89 s instead of 1.33 s (docs/benchmarks.md).
    """

    def __init__(self, preset: str = "cbmot", *, dataset: str = "nuscenes", trace: bool = True, **params: Any) -> None:
        self._core = _cbmot.Tracker(preset, dataset=dataset, trace=trace, **params)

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
    ) -> Dict[str, Any]:
        """Tracks one frame.

        Arrays (anything numpy converts to float64): ``translation`` (N, 3) and ``size`` (N, 3,
        width, length, height) in metres, ``rotation`` (N, 4) a quaternion w, x, y, z,
        ``velocity`` (N, 2) in m/s, ``score`` (N,) detection scores in [0, 1]; ``name`` the N
        class names (nuScenes': car, pedestrian, …); ``timestamp`` the frame's time in seconds.
        ``first=True`` starts a new scene (tracklets, IDs and the clock reset).

        Returns the frame's written tracks as numpy arrays, one row per box, in the tracker's
        list order: ``tracking_id``, ``translation``, ``size``, ``rotation``, ``velocity``,
        ``tracking_score`` (the refined score c), ``tracking_name``, and each box's tracklet
        state: ``active`` (the active counter), ``age`` (frames since its last match, 1 on a
        match), ``hits`` (matches since birth), ``misses`` (consecutive frames unmatched),
        ``score_before_decay`` (c of the previous frame; NaN at birth), ``detection_frame`` and
        ``detection_index`` (the step and row of the detection the box is from).

        A wrong shape, a NaN or a value out of range is a ``ValueError`` naming the array and row.
        """
        return self._core.step(translation, size, rotation, velocity, score, name, timestamp, first=first)

    def trace(self) -> List[Dict[str, Any]]:
        """The last step's decision for every tracklet: ``id``, ``class``, ``kind`` (what happened:
        ``{"kind": "matched", "det": i, "cost": c}``, ``born`` with its ``reason``, ``coasting``
        with its gate ``candidates``, ``died`` with its ``reason``), the predicted centre, the
        scores ``c_prev``, ``c_hat`` (after decay), ``s`` (the detection's) and ``c_new``, the
        counters and whether it was written. Tracklets in list order, then the deaths. Empty
        before the first step."""
        frame = self.frame_trace()
        return frame["tracklets"] if frame is not None else []

    def frame_trace(self) -> Optional[Dict[str, Any]]:
        """The last step's whole trace: ``frame``, ``scene``, ``tau`` (seconds since the previous
        frame), ``detections``, ``candidate_pairs``, ``matches``, ``tracklets`` (see
        :meth:`trace`), ``scene_reset_ids`` and ``wiped``; one line of ``cbmot track --trace``.
        ``None`` before the first step."""
        return json.loads(self._core.trace_json())

    @property
    def config(self) -> Dict[str, Any]:
        """The configuration, as ``cbmot track --print-config`` prints it."""
        return json.loads(self._core.config_json())

    @property
    def flags(self) -> str:
        """The ``cbmot track`` flags that give this configuration."""
        return self._core.flags

    @property
    def births(self) -> int:
        """Tracklets born so far, over all scenes."""
        return self._core.births

    @property
    def frames(self) -> int:
        """Frames stepped so far."""
        return self._core.frames

    def __repr__(self) -> str:
        return f"cbmot.Tracker({self.flags})"


def read_frames(
    detections: Optional[PathLike] = None,
    *,
    dataroot: Optional[PathLike] = None,
    version: Optional[str] = None,
    split: Optional[str] = None,
    frames: Optional[PathLike] = None,
    score_transform: Optional[str] = None,
    tracker: Optional[Tracker] = None,
) -> List[Dict[str, Any]]:
    """The frames of a nuScenes input as ``cbmot track`` reads them: a dataroot's split (default:
    the bundled demo) with its ``detections.json``, or a ``frames`` file with ``detections``.
    Scores are read for ``tracker`` (default: the cbmot preset), as the CLI does: logits go
    through a sigmoid when the score update needs probabilities (a ``UserWarning`` says so).

    Each frame is a dict: ``token``, ``timestamp`` (s), ``first``, ``scene`` and ``detections``,
    the arrays :meth:`Tracker.step` takes (``t.step(**f["detections"], timestamp=f["timestamp"],
    first=f["first"])``).
    """
    core = tracker._core if tracker is not None else None
    return _cbmot.read_frames(
        detections,
        dataroot=dataroot,
        version=version,
        split=split,
        frames=frames,
        score_transform=score_transform,
        tracker=core,
    )


def track(
    detections: Optional[PathLike] = None,
    *,
    dataroot: Optional[PathLike] = None,
    version: Optional[str] = None,
    split: Optional[str] = None,
    frames: Optional[PathLike] = None,
    score_transform: Optional[str] = None,
    preset: str = "cbmot",
    **params: Any,
) -> Dict[str, Any]:
    """``cbmot track``: the tracking results dict (nuScenes submission format, ``results`` and
    ``meta``) that ``cbmot track --out FILE`` writes for the same input and parameters."""
    text = _cbmot.track_json(
        detections,
        dataroot=dataroot,
        version=version,
        split=split,
        frames=frames,
        score_transform=score_transform,
        preset=preset,
        **params,
    )
    return json.loads(text)


def evaluate(
    results: Union[PathLike, Dict[str, Any]],
    *,
    dataroot: Optional[PathLike] = None,
    version: Optional[str] = None,
    split: Optional[str] = None,
    lenient: bool = False,
) -> Dict[str, Any]:
    """``cbmot eval``: the nuScenes tracking metrics of ``results`` (a results file, or the dict
    :func:`track` returns) against the dataroot's split (default: the demo), as the dict of the
    devkit's ``metrics_summary.json``, identical to the official devkit's. ``lenient``: missing
    samples count as empty and extra samples are ignored, with warnings."""
    if isinstance(results, dict):
        content = json.dumps(results, default=_plain).encode()
        return json.loads(
            _cbmot.evaluate_json(
                "<results dict>", content, dataroot=dataroot, version=version, split=split, lenient=lenient
            )
        )
    return json.loads(
        _cbmot.evaluate_json(results, None, dataroot=dataroot, version=version, split=split, lenient=lenient)
    )


def hota(input: Union[PathLike, Dict[str, Any]]) -> Dict[str, Any]:
    """``cbmot hota``: TrackEval's HOTA and Identity (to 1e-9) of a HOTA input, a file (what
    ``cbmot eval --hota-input`` writes) or a dict of that form: per class, per sequence, per frame
    ``gt_ids``, ``tracker_ids`` and the similarities, as non-zero ``pairs`` or the whole
    ``similarity`` matrix (a numpy array is taken as it is, flattened row-major). Returns each
    class's ``metrics``, ``curves`` (per α) and ``identity``, and the classes ``combined``
    (class- and detection-averaged), as ``cbmot hota --out`` writes them (docs/hota.md)."""
    if isinstance(input, dict):
        _matrix_shapes(input)
        content = json.dumps(input, default=_flat).encode()
        return json.loads(_cbmot.hota_json("<hota input dict>", content))
    return json.loads(_cbmot.hota_json(input, None))


def _matrix_shapes(doc: Dict[str, Any]) -> None:
    """A numpy ``similarity`` matrix must be GT × tracker: flattened, a transposed one would
    have the right length and give wrong numbers."""
    for c, cls in enumerate(doc.get("classes") or []):
        for s, seq in enumerate(cls.get("sequences") or [] if isinstance(cls, dict) else []):
            for f, frame in enumerate(seq.get("frames") or [] if isinstance(seq, dict) else []):
                m = frame.get("similarity") if isinstance(frame, dict) else None
                if m is None or not hasattr(m, "ndim") or m.ndim == 1:
                    continue
                want = (len(frame.get("gt_ids", [])), len(frame.get("tracker_ids", [])))
                if tuple(m.shape) != want:
                    raise ValueError(
                        f"<hota input dict>: classes[{c}], sequences[{s}], frames[{f}], field `similarity`: "
                        f"a matrix of shape {tuple(m.shape)}, not GT × tracker {want}"
                    )


def _flat(o: Any) -> Any:
    """numpy values in a HOTA input dict: a matrix row-major, as the file holds it."""
    if hasattr(o, "ravel"):
        return o.ravel().tolist()
    return _plain(o)


def _plain(o: Any) -> Any:
    """numpy scalars and arrays in a results dict, as json writes Python's own."""
    if hasattr(o, "tolist"):
        return o.tolist()
    raise TypeError(f"Object of type {type(o).__name__} is not JSON serializable")


def results(frames: Sequence[Union[str, Dict[str, Any]]], outputs: Sequence[Dict[str, Any]]) -> Dict[str, Any]:
    """Tracking results in the nuScenes submission format from a loop over
    :meth:`Tracker.step`: ``frames[i]`` (a frame of :func:`read_frames`, or its sample token) and
    ``outputs[i]`` (what ``step`` returned for it). The dict is what ``cbmot track`` writes for
    the same boxes, for :func:`evaluate` or ``json.dump``."""
    tokens = [f if isinstance(f, str) else f["token"] for f in frames]
    return json.loads(_cbmot.results_json(tokens, list(outputs)))


class Recorder:
    """Records a tracker of your own in cbmot's views: log each frame's tracks, and on
    :meth:`close` cbmot replays them as ``cbmot replay --results`` does. The recording has your
    boxes under ``/<label>/world/tracklets``, the GT, the evaluation's failure markers (FP, FN, ID
    switches at each class's best-MOTA threshold), the failures log, one score series per track
    and the blueprint, as for cbmot's own runs.

    ``out`` is the ``.rrd`` to write. ``label`` names the run (``/<label>/…``). ``gt`` is where
    the ground truth is: a nuScenes dataroot (the same as ``dataroot=``) or a KITTI tracking
    root (the same as ``kitti=``; the frames are then those of :func:`cbmot.kitti.read_frames`
    and the recording is ``cbmot replay --kitti ROOT --results DIR`` of the sequences logged).
    The input keywords (``dataroot``, ``version``, ``split``, ``frames``, ``detections``,
    ``kitti``, ``kitti_split``) say which frames and ground truth the tracks are on, as for
    :func:`track`; every other keyword is a ``cbmot replay`` flag (``frame_range="5..9"``,
    ``scene=["scene-0001"]``, ``recording_id=``, ``spawn=True``). Without either, the bundled
    demo.

    Your tracker's decisions, where it has them, are recorded as cbmot's own are: give each
    track's ``state`` (and for matches the detection and cost) and the frame's ``deaths`` to
    :meth:`log`, and the recording draws the match lines with their costs, the births and the
    deaths, and logs them (``cbmot replay --results … --decisions …``).

    Use it as a context manager: the recording is written when the block ends without an
    exception, and nothing is written otherwise.
    """

    def __init__(
        self, out: PathLike = "recording.rrd", *, label: str = "python", gt: Optional[PathLike] = None, **flags: Any
    ) -> None:
        if gt is not None:
            key = "kitti" if _is_kitti_root(gt) else "dataroot"
            if flags.get(key) is not None and os.fspath(flags[key]) != os.fspath(gt):
                raise ValueError(f"Recorder: gt={os.fspath(gt)!r} and {key}={os.fspath(flags[key])!r} name two inputs")
            flags[key] = gt
        self.out = out
        self.label = label
        self._flags = flags
        self._kitti = flags.get("kitti") is not None
        self._tokens: List[str] = []
        self._outputs: List[Dict[str, Any]] = []
        self._decisions: List[str] = []
        self._closed = False
        self._seen: set = set()

    def log(
        self,
        frame: Union[str, Dict[str, Any]],
        tracks: Dict[str, Any],
        *,
        deaths: Union[None, Sequence[Any], Dict[str, Any]] = None,
    ) -> None:
        """Adds one frame's tracks: ``frame`` is a frame of :func:`read_frames` or its sample
        token; ``tracks`` has the arrays :meth:`Tracker.step` returns (``tracking_id``,
        ``translation``, ``size``, ``rotation``, ``velocity``, ``tracking_score``,
        ``tracking_name``). Frames in the input's order.

        Your tracker's decisions, optional: ``tracks["state"]``, one of ``"matched"``,
        ``"born"``, ``"coasting"`` per track; ``tracks["detection_index"]``, the index in the
        frame's detections (as :func:`read_frames` gives them) of the detection each matched or
        born track took; ``tracks["cost"]``, each match's association cost (NaN where none);
        ``tracks["score_before"]``, each track's score before this frame (NaN where none).
        ``deaths`` are the IDs your tracker ended in this frame: a list of IDs, or a dict with
        ``tracking_id`` and ``reason`` (``"score"``, ``"max-age"`` or None per ID). A death is
        drawn where the ID was last written; one of an ID never written is not shown.

        On KITTI, ``tracks["detection_frame"]`` (the index of the logged frame) and
        ``tracks["detection_index"]`` (−1: none), as :meth:`Tracker.step` returns them, name the
        detection behind each box: its row takes that detection's 2D box and alpha. A box with
        none gets its 3D box projected into image 2 (KITTI's evaluation ignores a row without a
        2D box).

        Everything is checked here (a ``ValueError`` names the field and row) and copied:
        changing the arrays afterwards changes nothing."""
        if self._closed:
            raise RuntimeError("Recorder.log after close()")
        token = frame if isinstance(frame, str) else frame["token"]
        keys = ("tracking_id", "translation", "size", "rotation", "velocity", "tracking_score", "tracking_name")
        missing = [k for k in keys if k not in tracks]
        if missing:
            raise ValueError(f"Recorder.log: tracks has no {', '.join(missing)}")
        # On KITTI a row takes the 2D box of the detection behind it (Tracker.step's columns).
        keys += tuple(k for k in ("detection_frame", "detection_index") if self._kitti and k in tracks)
        copy = {k: (list(tracks[k]) if k == "tracking_name" else np.array(tracks[k], copy=True)) for k in keys}
        if token in self._seen:
            raise ValueError(f"Recorder.log: frame {token} is logged twice")
        _cbmot.results_json([token], [copy])  # the checks, now rather than at close()
        detections = None if isinstance(frame, str) else len(frame["detections"]["score"])
        line = _decision_line(token, copy["tracking_id"], tracks, deaths, detections)
        self._seen.add(token)
        self._tokens.append(token)
        self._outputs.append(copy)
        if line is not None:
            self._decisions.append(line)

    @property
    def results(self) -> Dict[str, Any]:
        """The tracks logged so far: a tracking results dict (what :func:`evaluate` takes), or on
        KITTI the text of each sequence's ``<seq>.txt`` (what :func:`cbmot.kitti.evaluate` takes)."""
        if self._kitti:
            detector = self._flags.get("kitti_detector") or "pointrcnn"
            return dict(_cbmot.kitti_results(self._flags["kitti"], self._tokens, self._outputs, detector=detector))
        return json.loads(_cbmot.results_json(self._tokens, self._outputs))

    @property
    def decisions(self) -> str:
        """The decisions logged so far, as the text of a decisions file (one JSON line per frame
        that states any; ``cbmot replay --results … --decisions FILE`` reads it)."""
        return "".join(line + "\n" for line in self._decisions)

    def close(self) -> None:
        """Writes the recording (through a results file in a temporary folder, removed after)."""
        import tempfile

        if self._closed:
            raise RuntimeError("Recorder.close: already closed")
        if not self._tokens:
            raise ValueError("Recorder.close: no frame was logged")
        self._closed = True

        flags = dict(self._flags)
        with tempfile.TemporaryDirectory(prefix="cbmot-recorder-") as d:
            if self._kitti:
                path = os.path.join(d, "results")
                os.mkdir(path)
                texts = self.results
                for seq, text in texts.items():
                    with open(os.path.join(path, f"{seq}.txt"), "w") as fh:
                        fh.write(text)
                # The sequences logged, unless told which (the folder holds one file for each).
                if flags.get("kitti_split") is None:
                    flags["kitti_split"] = ",".join(texts)
            else:
                path = os.path.join(d, "tracks.json")
                with open(path, "w") as fh:
                    fh.write(_cbmot.results_json(self._tokens, self._outputs))
            decisions = None
            if self._decisions:
                decisions = os.path.join(d, "decisions.jsonl")
                with open(decisions, "w") as fh:
                    fh.write(self.decisions)
            replay(out=self.out, results=path, decisions=decisions, label=self.label, **flags)

    def __enter__(self) -> "Recorder":
        return self

    def __exit__(self, kind: Any, value: Any, tb: Any) -> None:
        if kind is None:
            self.close()


def _is_kitti_root(p: PathLike) -> bool:
    """Whether ``p`` is a KITTI tracking root (its labels in ``label_02``), not a dataroot."""
    return os.path.isdir(os.path.join(os.fspath(p), "label_02"))


_STATES = ("matched", "born", "coasting")
_REASONS = ("score", "max-age")


def _column(tracks: Dict[str, Any], key: str, n: int, kind: type) -> Optional[np.ndarray]:
    """``tracks[key]`` as a 1-D array of ``n`` rows, or None when absent."""
    if key not in tracks:
        return None
    try:
        a = np.asarray(tracks[key], dtype=kind).reshape(-1)
    except (TypeError, ValueError):
        raise TypeError(f"Recorder.log: {key}: expected {'whole numbers' if kind is np.int64 else 'numbers'}") from None
    if len(a) != n:
        raise ValueError(f"Recorder.log: {key} has {len(a)} rows, tracking_id {n}")
    return a


def _decision_line(
    token: str, ids: np.ndarray, tracks: Dict[str, Any], deaths: Any, detections: Optional[int]
) -> Optional[str]:
    """One line of the decisions file (docs/replay.md) for a logged frame, or None when the
    frame states no decision. Checked as the file's reader checks it, with the names of
    :meth:`Recorder.log`."""
    if "state" not in tracks and deaths is None:
        return None
    line: Dict[str, Any] = {"token": token}
    n = len(ids)
    if "state" in tracks:
        states = list(tracks["state"])
        if len(states) != n:
            raise ValueError(f"Recorder.log: state has {len(states)} rows, tracking_id {n}")
        det = _column(tracks, "detection_index", n, np.int64)
        cost = _column(tracks, "cost", n, np.float64)
        before = _column(tracks, "score_before", n, np.float64)
        rows = []
        for i, s in enumerate(states):
            if s not in _STATES:
                raise ValueError(f"Recorder.log: state[{i}]: {s!r} is not one of {', '.join(_STATES)}")
            row: Dict[str, Any] = {"tracking_id": str(int(ids[i])), "state": s}
            if s != "coasting":
                if det is None or det[i] < 0:
                    raise ValueError(
                        f"Recorder.log: detection_index[{i}]: a {s} track names its detection (its index in the frame's detections)"
                    )
                if detections is not None and det[i] >= detections:
                    raise ValueError(f"Recorder.log: detection_index[{i}]: {det[i]}: the frame has {detections} detections")
                row["detection"] = int(det[i])
            for key, a in (("cost", cost if s == "matched" else None), ("score_before", before)):
                if a is not None and not np.isnan(a[i]):
                    if not np.isfinite(a[i]):
                        raise ValueError(f"Recorder.log: {key}[{i}]: {a[i]} is not a finite number")
                    row[key] = float(a[i])
            rows.append(row)
        line["tracks"] = rows
    if deaths is not None:
        if isinstance(deaths, dict):
            dead = np.asarray(deaths.get("tracking_id", []), dtype=np.int64).reshape(-1)
            reasons = list(deaths.get("reason", [None] * len(dead)))
            if len(reasons) != len(dead):
                raise ValueError(f"Recorder.log: deaths: reason has {len(reasons)} rows, tracking_id {len(dead)}")
        else:
            dead = np.asarray(list(deaths), dtype=np.int64).reshape(-1)
            reasons = [None] * len(dead)
        written = {int(x) for x in ids}
        rows = []
        for i, (d, r) in enumerate(zip(dead, reasons)):
            if int(d) in written:
                raise ValueError(f"Recorder.log: deaths[{i}]: {int(d)} is written in this frame, so it cannot end here")
            if r is not None and r not in _REASONS:
                raise ValueError(f"Recorder.log: deaths: reason[{i}]: {r!r} is not one of {', '.join(_REASONS)} or None")
            rows.append({"tracking_id": str(int(d)), **({"reason": r} if r is not None else {})})
        line["deaths"] = rows
    return json.dumps(line)


def _flags(kwargs: Dict[str, Any]) -> List[str]:
    """Keyword arguments as the CLI's flags: ``max_age=3`` → ``--max-age 3``, ``True`` → the
    bare flag, ``False``/``None`` left out, a list joined with commas."""
    args: List[str] = []
    for key, value in kwargs.items():
        flag = "--" + key.replace("_", "-")
        if key == "max_age" and value is None:
            value = "unlimited"  # as Tracker(max_age=None) reads it
        if value is None:
            continue
        if isinstance(value, (bool, np.bool_)):
            if value:
                args.append(flag)
            continue
        if isinstance(value, (list, tuple)):
            value = ",".join(str(v) for v in value)
        elif isinstance(value, os.PathLike):
            value = os.fspath(value)
        # One argument: a value that starts with "-" stays a value.
        args.append(f"{flag}={value}")
    return args


def replay(*, out: PathLike = "run.rrd", recording_id: Optional[str] = None, **flags: Any) -> None:
    """``cbmot replay``: the tracker's recording, written to ``out`` exactly as the CLI writes it.
    Every ``cbmot replay`` flag is a keyword (``dataroot=``, ``kitti=``, ``failure=3``,
    ``preset=``, ``score_decay=``, ``spawn=True``, …; see ``cbmot replay --help``).

    With ``recording_id=rr.get_recording_id()`` (after ``rr.init("cbmot", ...)``) the user's own
    ``rr.log`` calls and cbmot's entities open as one recording in the viewer."""
    _cbmot.run_command(["replay", *_flags({"out": out, "recording_id": recording_id, **flags})])


def compare(*, out: PathLike = "compare.rrd", recording_id: Optional[str] = None, **flags: Any) -> None:
    """``cbmot compare``: two runs side by side in one recording (``a=``, ``b=`` presets or
    ``a_results=``/``b_results=`` files, and every other ``cbmot compare`` flag)."""
    _cbmot.run_command(["compare", *_flags({"out": out, "recording_id": recording_id, **flags})])


from . import kitti, waymo  # noqa: E402  (they use the names above)
