//! `cbmot._cbmot`: the Python bindings. Conversion only: every call goes to the library API
//! the CLI also calls (`cbmot::session::run`, `cbmot::tracker`), and the results come back as
//! the CLI writes them (JSON text, which the package's Python side parses) or as numpy arrays.
//! The GIL is released while the core works.

use std::path::PathBuf;
use std::sync::Mutex;

use numpy::{AllowTypeChange, IntoPyArray, PyArray1, PyArrayLikeDyn, PyUntypedArrayMethods};
use pyo3::exceptions::{PyFileNotFoundError, PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use cbmot::data::results::{check_geom, check_score, ScoreTransform};
use cbmot::detections::{BoxGeom, Class, DetRef, Detection, Frame};
use cbmot::session::error::Error;
use cbmot::session::input::Inputs;
use cbmot::session::run::{self, Dataset};
use cbmot::tracker::config::{Choice, Preset, TrackerConfig};
use cbmot::tracker::params::{self, Kind, Param, Value, PARAMS};
use cbmot::tracker::trace::FrameTrace;
use cbmot::tracker::{FrameInput, OutputBox};

// The CLI's allocator (src/main.rs), for the same speed; Python's own objects keep pymalloc.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

// ---------------------------------------------------------------------------------------------
// Errors and notes

/// A session error as the Python exception a user expects, with the CLI's message.
fn py_err(e: Error) -> PyErr {
    let msg = e.to_string();
    match e.root() {
        Error::Data(cbmot::data::Error::Io { err, .. }) if err.kind() == std::io::ErrorKind::NotFound => {
            PyFileNotFoundError::new_err(msg)
        }
        Error::Recording(_) => PyRuntimeError::new_err(msg),
        _ => PyValueError::new_err(msg),
    }
}

fn data_err(e: cbmot::data::Error) -> PyErr {
    py_err(Error::Data(e))
}

/// The notes the library says (a default chosen, a file left out), kept until the call returns
/// and then given to Python's `warnings.warn`, so that a user can filter or record them.
static NOTES: Mutex<Vec<String>> = Mutex::new(Vec::new());

fn keep_note(line: &str) {
    NOTES.lock().unwrap_or_else(|e| e.into_inner()).push(line.to_string());
}

fn warn_notes(py: Python<'_>) -> PyResult<()> {
    let notes = std::mem::take(&mut *NOTES.lock().unwrap_or_else(|e| e.into_inner()));
    if notes.is_empty() {
        return Ok(());
    }
    let warnings = py.import("warnings")?;
    for n in notes {
        warnings.call_method1("warn", (n, py.get_type::<pyo3::exceptions::PyUserWarning>(), 2))?;
    }
    Ok(())
}

/// Runs `f` without the GIL, then says its notes.
fn detached<T: Send>(py: Python<'_>, f: impl FnOnce() -> T + Send) -> PyResult<T> {
    let out = py.detach(f);
    warn_notes(py)?;
    // Ctrl-C during the call: Python's own exception, not the core's "interrupted" error.
    if let Some(e) = INTERRUPT.lock().unwrap_or_else(|e| e.into_inner()).take() {
        return Err(e);
    }
    Ok(out)
}

/// What Python's signal handlers raised while the core worked (Ctrl-C: KeyboardInterrupt).
static INTERRUPT: Mutex<Option<PyErr>> = Mutex::new(None);

/// Runs Python's signal handlers; the core asks between frames, the GIL released
/// (`cbmot::stop`). An exception they raise stops the core and is raised when the call returns;
/// Python's handlers stay Python's (cbmot installs none of its own in this process).
fn python_interrupted() -> bool {
    Python::attach(|py| match py.check_signals() {
        Ok(()) => false,
        Err(e) => {
            *INTERRUPT.lock().unwrap_or_else(|e| e.into_inner()) = Some(e);
            true
        }
    })
}

// ---------------------------------------------------------------------------------------------
// Tracker parameters

/// The preset's name, checked.
fn preset_of(name: &str) -> PyResult<Preset> {
    Preset::from_name(name)
        .ok_or_else(|| PyValueError::new_err(format!("preset {name:?}: one of {}", Preset::NAMES.join(", "))))
}

fn dataset_of(name: &str) -> PyResult<Dataset> {
    Dataset::from_name(name)
        .ok_or_else(|| PyValueError::new_err(format!("dataset {name:?}: one of {}", Dataset::NAMES.join(", "))))
}

/// A keyword argument's name as the parameter table spells it (`score_decay` → `score-decay`).
fn param_named(key: &str) -> PyResult<&'static Param> {
    let name = key.replace('_', "-");
    params::param(&name).ok_or_else(|| {
        let known: Vec<String> = PARAMS.iter().map(|p| p.name.replace('-', "_")).collect();
        PyTypeError::new_err(format!(
            "unexpected keyword argument {key:?}: not a tracker parameter (the parameters: {})",
            known.join(", ")
        ))
    })
}

/// One keyword argument's value, read as its parameter's kind and checked against its range.
fn param_value(p: &'static Param, key: &str, v: &Bound<'_, PyAny>) -> PyResult<Value> {
    let type_err = |what: &str| PyTypeError::new_err(format!("{key}: expected {what}, got {}", type_name(v)));
    let value = match p.kind {
        Kind::Real { .. } => {
            if v.is_instance_of::<pyo3::types::PyBool>() || v.is_instance_of::<pyo3::types::PyString>() {
                return Err(type_err("a number"));
            }
            match v.extract::<f64>() {
                Ok(x) => Value::Real(x),
                // An int too large for a float is out of any range.
                Err(_) if v.is_instance_of::<pyo3::types::PyInt>() => {
                    let Kind::Real { lo, hi } = p.kind else { unreachable!("a real parameter") };
                    return Err(PyValueError::new_err(format!("{key}: must be in [{lo}, {hi}], got {v}")));
                }
                Err(_) => return Err(type_err("a number")),
            }
        }
        Kind::Count => Value::Count(whole(key, v, 0)?),
        Kind::MaxAge => {
            if v.is_none() {
                Value::Age(None)
            } else if let Ok(s) = v.extract::<String>() {
                p.parse(&s).map_err(|e| PyValueError::new_err(format!("{key}: {e}")))?
            } else {
                Value::Age(Some(whole(key, v, 1)?))
            }
        }
        Kind::Choice(_) => {
            let s: String = v.extract().map_err(|_| type_err("a string"))?;
            return p.parse(&s).map_err(|e| PyValueError::new_err(format!("{key}: {e}")));
        }
    };
    p.check(value).map_err(|e| PyValueError::new_err(format!("{key}: {e}")))?;
    Ok(value)
}

/// A whole number in [lo, 2³²−1].
fn whole(key: &str, v: &Bound<'_, PyAny>, lo: i64) -> PyResult<u32> {
    // Python's and numpy's integers (anything with __index__), not bools or floats.
    let n: Option<i128> = if v.is_instance_of::<pyo3::types::PyBool>() || is_numpy_bool(v) {
        None
    } else {
        v.call_method0("__index__").ok().and_then(|i| i.extract().ok())
    };
    let Some(n) = n else {
        return Err(PyTypeError::new_err(format!("{key}: expected a whole number, got {}", type_name(v))));
    };
    if n < lo as i128 || n > u32::MAX as i128 {
        return Err(PyValueError::new_err(format!("{key}: must be in [{lo}, {}], got {n}", u32::MAX)));
    }
    Ok(n as u32)
}

fn is_numpy_bool(v: &Bound<'_, PyAny>) -> bool {
    type_name(v) == "bool_" || type_name(v) == "bool"
}

fn type_name(v: &Bound<'_, PyAny>) -> String {
    v.get_type().name().map(|n| n.to_string()).unwrap_or_else(|_| "?".into())
}

/// The keyword arguments as parameter overrides, in table order.
fn overrides(kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<Vec<(&'static Param, Value)>> {
    let mut out: Vec<(&'static Param, Value)> = Vec::new();
    if let Some(kw) = kwargs {
        for (k, v) in kw.iter() {
            let key: String = k.extract()?;
            let p = param_named(&key)?;
            out.push((p, param_value(p, &key, &v)?));
        }
    }
    out.sort_by_key(|(p, _)| PARAMS.iter().position(|q| q.name == p.name));
    Ok(out)
}

fn config_of(preset: &str, dataset: Dataset, kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<TrackerConfig> {
    let ov = overrides(kwargs)?;
    run::tracker_config(preset_of(preset)?, &ov, dataset).map_err(py_err)
}

// ---------------------------------------------------------------------------------------------
// Arrays

/// `name`'s rows of `k` numbers each: an (N, k) array, or an empty array for no rows.
fn rows<const K: usize>(name: &str, v: &Bound<'_, PyAny>) -> PyResult<Vec<[f64; K]>> {
    let a: PyArrayLikeDyn<'_, f64, AllowTypeChange> = v
        .extract()
        .map_err(|_| PyTypeError::new_err(format!("{name}: expected an array of numbers of shape (N, {K})")))?;
    let shape = a.shape().to_vec();
    match shape.as_slice() {
        // `[]`: no rows.
        [0] => return Ok(Vec::new()),
        [_, k] if *k == K => {}
        _ => return Err(PyValueError::new_err(format!("{name}: expected shape (N, {K}), got {shape:?}"))),
    }
    let view = a.as_array();
    Ok((0..shape[0]).map(|i| std::array::from_fn(|j| view[[i, j]])).collect())
}

fn column(name: &str, v: &Bound<'_, PyAny>) -> PyResult<Vec<f64>> {
    let a: PyArrayLikeDyn<'_, f64, AllowTypeChange> =
        v.extract().map_err(|_| PyTypeError::new_err(format!("{name}: expected an array of numbers of shape (N,)")))?;
    if a.ndim() != 1 {
        return Err(PyValueError::new_err(format!("{name}: expected shape (N,), got {:?}", a.shape())));
    }
    Ok(a.as_array().iter().copied().collect())
}

fn same_len(name: &str, n: usize, want: usize) -> PyResult<()> {
    if n != want {
        return Err(PyValueError::new_err(format!("{name}: {n} rows, but translation has {want}")));
    }
    Ok(())
}

/// One frame's detections from the step's arrays, each row checked as a file's record is.
#[allow(clippy::too_many_arguments)]
fn detections(
    translation: &Bound<'_, PyAny>,
    size: &Bound<'_, PyAny>,
    rotation: &Bound<'_, PyAny>,
    velocity: &Bound<'_, PyAny>,
    score: &Bound<'_, PyAny>,
    name: &Bound<'_, PyAny>,
) -> PyResult<Vec<Detection>> {
    let t = rows::<3>("translation", translation)?;
    let s = rows::<3>("size", size)?;
    let q = rows::<4>("rotation", rotation)?;
    let v = rows::<2>("velocity", velocity)?;
    let sc = column("score", score)?;
    if name.is_instance_of::<pyo3::types::PyString>() {
        return Err(PyTypeError::new_err("name: expected a list of N class names, got one string"));
    }
    let names: Vec<String> =
        name.extract().map_err(|_| PyTypeError::new_err("name: expected a list of N class names (strings)"))?;
    let n = t.len();
    if n > cbmot::detections::MAX_DETECTIONS_PER_FRAME {
        return Err(PyValueError::new_err(format!(
            "translation: {}",
            cbmot::detections::too_many_detections("of this step", n)
        )));
    }
    same_len("size", s.len(), n)?;
    same_len("rotation", q.len(), n)?;
    same_len("velocity", v.len(), n)?;
    same_len("score", sc.len(), n)?;
    same_len("name", names.len(), n)?;
    (0..n)
        .map(|i| {
            let geom = BoxGeom { translation: t[i], size: s[i], rotation: q[i], velocity: v[i] };
            check_geom(&geom).map_err(|(field, msg)| PyValueError::new_err(format!("{field}[{i}]: {msg}")))?;
            let score = check_score(sc[i], ScoreTransform::None, "a detector's logits go through a sigmoid first")
                .map_err(|msg| PyValueError::new_err(format!("score[{i}]: {msg}")))?;
            let class = Class::from_name(&names[i]).ok_or_else(|| {
                PyValueError::new_err(format!("name[{i}]: unknown class {:?} (known: {})", names[i], Class::known()))
            })?;
            Ok(Detection { geom, class, score, attribute: String::new(), extra: Vec::new() })
        })
        .collect()
}

fn array2<'py, const K: usize>(py: Python<'py>, rows: impl Iterator<Item = [f64; K]>) -> PyResult<Bound<'py, PyAny>> {
    let flat: Vec<f64> = rows.flat_map(|r| r.into_iter()).collect();
    let n = flat.len() / K;
    let a = numpy::ndarray::Array2::from_shape_vec((n, K), flat).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    Ok(a.into_pyarray(py).into_any())
}

/// A frame's detections as the step's arrays (what `read_frames` gives per frame).
fn detection_arrays<'py>(py: Python<'py>, dets: &[Detection]) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("translation", array2(py, dets.iter().map(|x| x.geom.translation))?)?;
    d.set_item("size", array2(py, dets.iter().map(|x| x.geom.size))?)?;
    d.set_item("rotation", array2(py, dets.iter().map(|x| x.geom.rotation))?)?;
    d.set_item("velocity", array2(py, dets.iter().map(|x| x.geom.velocity))?)?;
    d.set_item("score", PyArray1::from_vec(py, dets.iter().map(|x| x.score).collect()))?;
    d.set_item("name", PyList::new(py, dets.iter().map(|x| x.class.name()))?)?;
    Ok(d)
}

fn frame_dict<'py>(py: Python<'py>, f: &Frame) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("token", &f.token)?;
    d.set_item("timestamp", f.timestamp)?;
    d.set_item("first", f.first)?;
    d.set_item("scene", &f.scene)?;
    d.set_item("detections", detection_arrays(py, &f.detections)?)?;
    Ok(d)
}

// ---------------------------------------------------------------------------------------------
// The tracker

/// The tracker core, stepped one frame at a time (see cbmot/__init__.pyi).
#[pyclass(module = "cbmot._cbmot", name = "Tracker")]
struct PyTracker {
    tracker: cbmot::tracker::Tracker,
    /// The last step's trace, when traces are kept.
    trace: Option<FrameTrace>,
    steps: u32,
    /// The last step's timestamp, until a scene starts: time may not go backwards inside one.
    last_time: Option<f64>,
}

#[pymethods]
impl PyTracker {
    #[new]
    #[pyo3(signature = (preset = "cbmot", *, dataset = "nuscenes", trace = true, **params))]
    fn new(preset: &str, dataset: &str, trace: bool, params: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let cfg = config_of(preset, dataset_of(dataset)?, params)?;
        Python::attach(warn_notes)?;
        let trace = trace.then(FrameTrace::default);
        Ok(PyTracker { tracker: cbmot::tracker::Tracker::new(cfg), trace, steps: 0, last_time: None })
    }

    #[pyo3(signature = (translation, size, rotation, velocity, score, name, timestamp, *, first = false))]
    #[allow(clippy::too_many_arguments)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        translation: &Bound<'py, PyAny>,
        size: &Bound<'py, PyAny>,
        rotation: &Bound<'py, PyAny>,
        velocity: &Bound<'py, PyAny>,
        score: &Bound<'py, PyAny>,
        name: &Bound<'py, PyAny>,
        timestamp: f64,
        first: bool,
    ) -> PyResult<Bound<'py, PyDict>> {
        if !timestamp.is_finite() {
            return Err(PyValueError::new_err(format!("timestamp: not a finite number: {timestamp}")));
        }
        if let Some(prev) = self.last_time.filter(|&p| !first && timestamp < p) {
            return Err(PyValueError::new_err(format!(
                "timestamp: goes backwards inside a scene ({timestamp} after {prev}); first=True starts a new scene"
            )));
        }
        let dets = detections(translation, size, rotation, velocity, score, name)?;
        let index = self.steps;
        let input = FrameInput { index, timestamp, first, detections: &dets, dropped_unknown: 0 };
        // Each tracklet's score before the step, by ID (IDs restart with a scene).
        let mut before: Vec<(u32, f64)> =
            if first { Vec::new() } else { self.tracker.tracklets().iter().map(|t| (t.id, t.c)).collect() };
        before.sort_unstable_by_key(|p| p.0);
        let (tracker, trace) = (&mut self.tracker, &mut self.trace);
        let out = py.detach(|| tracker.step(input, trace.as_mut()));
        self.steps += 1;
        self.last_time = Some(timestamp);
        self.written(py, &out, &before)
    }

    /// The last step's tracklet decisions, as JSON (parsed by the Python side).
    fn trace_json(&self) -> PyResult<String> {
        let Some(trace) = &self.trace else {
            return Err(PyRuntimeError::new_err("this Tracker was made with trace=False: it keeps no trace"));
        };
        if self.steps == 0 {
            return Ok("null".into());
        }
        serde_json::to_string(trace).map_err(|e| PyRuntimeError::new_err(e.to_string()))
    }

    /// The configuration as `cbmot track --print-config` prints it, as JSON.
    fn config_json(&self) -> PyResult<String> {
        serde_json::to_string(self.tracker.config()).map_err(|e| PyRuntimeError::new_err(e.to_string()))
    }

    /// The `cbmot track` flags that give this configuration.
    #[getter]
    fn flags(&self) -> String {
        params::flags(self.tracker.config())
    }

    /// Tracklets born so far, over all scenes.
    #[getter]
    fn births(&self) -> u64 {
        self.tracker.births()
    }

    /// Frames stepped so far.
    #[getter]
    fn frames(&self) -> u32 {
        self.steps
    }
}

impl PyTracker {
    /// The written boxes as numpy arrays, with each box's tracklet state.
    fn written<'py>(&self, py: Python<'py>, out: &[OutputBox], before: &[(u32, f64)]) -> PyResult<Bound<'py, PyDict>> {
        // The written boxes are tracklets of the list, in its order: one walk pairs them.
        let tracks = self.tracker.tracklets();
        let mut j = 0;
        let state: Vec<(&OutputBox, Option<&cbmot::tracker::Tracklet>)> = out
            .iter()
            .map(|b| {
                let t = tracks[j..].iter().position(|t| t.id == b.id).map(|k| {
                    j += k;
                    &tracks[j]
                });
                (b, t)
            })
            .collect();
        type Row<'a> = (&'a OutputBox, Option<&'a cbmot::tracker::Tracklet>);
        let ints = |f: &dyn Fn(&Row) -> i64| PyArray1::from_vec(py, state.iter().map(f).collect());
        let counter = |f: fn(&cbmot::tracker::Tracklet) -> u32| ints(&move |r: &Row| r.1.map_or(0, |t| f(t) as i64));
        let prev = |b: &OutputBox| before.binary_search_by_key(&b.id, |p| p.0).map_or(f64::NAN, |k| before[k].1);
        let d = PyDict::new(py);
        d.set_item("tracking_id", ints(&|r| r.0.id as i64))?;
        d.set_item("translation", array2(py, out.iter().map(|b| b.geom.translation))?)?;
        d.set_item("size", array2(py, out.iter().map(|b| b.geom.size))?)?;
        d.set_item("rotation", array2(py, out.iter().map(|b| b.geom.rotation))?)?;
        d.set_item("velocity", array2(py, out.iter().map(|b| b.geom.velocity))?)?;
        d.set_item("tracking_score", PyArray1::from_vec(py, out.iter().map(|b| b.score).collect()))?;
        d.set_item("tracking_name", PyList::new(py, out.iter().map(|b| b.class.name()))?)?;
        d.set_item("active", counter(|t| t.active))?;
        d.set_item("age", counter(|t| t.age))?;
        d.set_item("hits", counter(|t| t.hits))?;
        d.set_item("misses", counter(|t| t.age.saturating_sub(1)))?;
        d.set_item("score_before_decay", PyArray1::from_vec(py, out.iter().map(prev).collect()))?;
        d.set_item("detection_frame", ints(&|r| r.0.src.frame as i64))?;
        d.set_item("detection_index", ints(&|r| r.0.src.index as i64))?;
        Ok(d)
    }
}

// ---------------------------------------------------------------------------------------------
// Whole runs

#[allow(clippy::too_many_arguments)]
fn nuscenes_inputs(
    detections: Option<PathBuf>,
    dataroot: Option<PathBuf>,
    version: Option<String>,
    split: Option<String>,
    frames: Option<PathBuf>,
    score_transform: Option<&str>,
) -> PyResult<Inputs> {
    let score_transform = score_transform
        .map(|s| s.parse::<ScoreTransform>().map_err(|e| PyValueError::new_err(format!("score_transform: {e}"))))
        .transpose()?;
    Ok(Inputs { dataroot, version, split, frames, detections, score_transform, ..Default::default() })
}

fn kitti_inputs(root: PathBuf, split: &str, detector: &str) -> Inputs {
    Inputs {
        kitti: Some(root),
        kitti_split: split.to_string(),
        kitti_detector: detector.to_string(),
        ..Default::default()
    }
}

/// The configuration an input's scores are read for: the tracker's, or the cbmot preset's with
/// the dataset's defaults.
fn reading_config(tracker: Option<&PyTracker>, dataset: Dataset) -> PyResult<TrackerConfig> {
    match tracker {
        Some(t) => Ok(t.tracker.config().clone()),
        None => run::tracker_config(Preset::Cbmot, &[], dataset).map_err(py_err),
    }
}

/// The frames of an input, read as `cbmot track` reads them for the tracker given.
fn frames_of(py: Python<'_>, inputs: &Inputs, cfg: &TrackerConfig) -> PyResult<Vec<Frame>> {
    detached(py, || run::read_frames(inputs, cfg))?.map_err(py_err)
}

fn frame_list<'py>(py: Python<'py>, frames: &[Frame]) -> PyResult<Bound<'py, PyList>> {
    let items = frames.iter().map(|f| frame_dict(py, f)).collect::<PyResult<Vec<_>>>()?;
    PyList::new(py, items)
}

#[pyfunction]
#[pyo3(signature = (detections = None, *, dataroot = None, version = None, split = None, frames = None, score_transform = None, tracker = None))]
#[allow(clippy::too_many_arguments)]
fn read_frames<'py>(
    py: Python<'py>,
    detections: Option<PathBuf>,
    dataroot: Option<PathBuf>,
    version: Option<String>,
    split: Option<String>,
    frames: Option<PathBuf>,
    score_transform: Option<&str>,
    tracker: Option<PyRef<'py, PyTracker>>,
) -> PyResult<Bound<'py, PyList>> {
    let inputs = nuscenes_inputs(detections, dataroot, version, split, frames, score_transform)?;
    frame_list(py, &frames_of(py, &inputs, &reading_config(tracker.as_deref(), Dataset::NuScenes)?)?)
}

#[pyfunction]
#[pyo3(signature = (detections = None, *, dataroot = None, version = None, split = None, frames = None, score_transform = None, preset = "cbmot", **params))]
#[allow(clippy::too_many_arguments)]
fn track_json(
    py: Python<'_>,
    detections: Option<PathBuf>,
    dataroot: Option<PathBuf>,
    version: Option<String>,
    split: Option<String>,
    frames: Option<PathBuf>,
    score_transform: Option<&str>,
    preset: &str,
    params: Option<&Bound<'_, PyDict>>,
) -> PyResult<String> {
    let inputs = nuscenes_inputs(detections, dataroot, version, split, frames, score_transform)?;
    let cfg = config_of(preset, Dataset::NuScenes, params)?;
    let frames = frames_of(py, &inputs, &cfg)?;
    let bytes = detached(py, || {
        let outputs = run::track(&cfg, &frames);
        run::results_json(&frames, &outputs)
    })?;
    String::from_utf8(bytes).map_err(|e| PyRuntimeError::new_err(e.to_string()))
}

#[pyfunction]
#[pyo3(signature = (results, content = None, *, dataroot = None, version = None, split = None, lenient = false))]
fn evaluate_json(
    py: Python<'_>,
    results: PathBuf,
    content: Option<Vec<u8>>,
    dataroot: Option<PathBuf>,
    version: Option<String>,
    split: Option<String>,
    lenient: bool,
) -> PyResult<String> {
    let root = dataroot.unwrap_or_else(cbmot::session::input::demo_dir);
    let inputs = Inputs { dataroot: Some(root.clone()), version, split, ..Default::default() };
    let (version, split) = inputs.version_split(&root).map_err(py_err)?;
    let cfg = cbmot::eval::nuscenes::EvalConfig::default();
    let e = detached(py, || {
        run::evaluate_nuscenes(&root, &version, &split, &results, content.as_deref(), lenient, &cfg)
            .map(|e| (run::summary_json(&e.result), e.input.warnings))
    })?
    .map_err(py_err)?;
    for w in e.1 {
        keep_note(&format!("warning: {w}"));
    }
    warn_notes(py)?;
    Ok(e.0)
}

/// `cbmot hota`: the result JSON of a HOTA input, from its file or its bytes.
#[pyfunction]
#[pyo3(signature = (input, content = None))]
fn hota_json(py: Python<'_>, input: PathBuf, content: Option<Vec<u8>>) -> PyResult<String> {
    use cbmot::session::hota::{evaluate_hota_file, hota_file_json};
    detached(py, || {
        let h = match &content {
            Some(bytes) => cbmot::data::hota_input::parse(&input, bytes),
            None => cbmot::data::hota_input::read(&input),
        }?;
        Ok::<_, cbmot::data::Error>(hota_file_json(&evaluate_hota_file(h)).to_string())
    })?
    .map_err(|e| py_err(e.into()))
}

#[pyfunction]
#[pyo3(signature = (root, split = "val", *, detector = "pointrcnn", tracker = None))]
fn kitti_read_frames<'py>(
    py: Python<'py>,
    root: PathBuf,
    split: &str,
    detector: &str,
    tracker: Option<PyRef<'py, PyTracker>>,
) -> PyResult<Bound<'py, PyList>> {
    let inputs = kitti_inputs(root, split, detector);
    frame_list(py, &frames_of(py, &inputs, &reading_config(tracker.as_deref(), Dataset::Kitti)?)?)
}

#[pyfunction]
#[pyo3(signature = (root, split = "val", *, detector = "pointrcnn", out = None, preset = "cbmot", **params))]
fn kitti_track(
    py: Python<'_>,
    root: PathBuf,
    split: &str,
    detector: &str,
    out: Option<PathBuf>,
    preset: &str,
    params: Option<&Bound<'_, PyDict>>,
) -> PyResult<Vec<(String, String)>> {
    let inputs = kitti_inputs(root, split, detector);
    let cfg = config_of(preset, Dataset::Kitti, params)?;
    let frames = frames_of(py, &inputs, &cfg)?;
    let texts = detached(py, || {
        let outputs = run::track(&cfg, &frames);
        cbmot::data::kitti::render_results(&frames, &outputs)
    })?;
    if let Some(dir) = out {
        detached(py, || cbmot::data::kitti::write_results(&dir, &texts))?.map_err(data_err)?;
    }
    Ok(texts)
}

/// `kitti.track`'s dict as result texts: a str per sequence, every evaluated sequence there (as
/// the folder needs its `<seq>.txt`; an empty text for a sequence without boxes).
fn kitti_texts(d: &Bound<'_, PyDict>, seqs: &[String]) -> PyResult<Vec<(String, String)>> {
    let mut v: Vec<(String, String)> = Vec::new();
    for (k, x) in d.iter() {
        let k: String = k.extract().map_err(|_| PyTypeError::new_err("results: the keys are sequence names (str)"))?;
        let text: String = x.extract().map_err(|_| {
            PyTypeError::new_err(format!("results[{k:?}]: expected the text of {k}.txt (str), got {}", type_name(&x)))
        })?;
        v.push((k, text));
    }
    if let Some(s) = seqs.iter().find(|s| !v.iter().any(|(k, _)| k == *s)) {
        return Err(PyValueError::new_err(format!(
            "results: no entry for sequence {s} (one per evaluated sequence, \"\" for one without boxes)"
        )));
    }
    v.sort();
    Ok(v)
}

#[pyfunction]
#[pyo3(signature = (root, results, split = "val", *, classes = None, iou_thresholds = None, curves = false))]
fn kitti_evaluate_json(
    py: Python<'_>,
    root: PathBuf,
    results: &Bound<'_, PyAny>,
    split: &str,
    classes: Option<Vec<String>>,
    iou_thresholds: Option<Vec<f64>>,
    curves: bool,
) -> PyResult<String> {
    use cbmot::eval::kitti::EvalClass;
    let classes = match classes {
        None => EvalClass::ALL.to_vec(),
        Some(names) => names
            .iter()
            .map(|n| {
                EvalClass::from_name(n).ok_or_else(|| {
                    PyValueError::new_err(format!("classes: {n:?} is not one of {}", EvalClass::NAMES.join(", ")))
                })
            })
            .collect::<PyResult<_>>()?,
    };
    let thresholds = iou_thresholds.unwrap_or_else(|| cbmot::eval::kitti::IOU_THRESHOLDS.to_vec());
    if classes.is_empty() || thresholds.is_empty() {
        return Err(PyValueError::new_err("classes and iou_thresholds: at least one each"));
    }
    let root = cbmot::data::kitti::KittiRoot::new(&root, "");
    let seqs = root.sequences(split).map_err(data_err)?;
    // A folder of <seq>.txt files, or the texts `kitti.track` returned.
    let texts: Option<Vec<(String, String)>> = match results.cast::<PyDict>() {
        Ok(d) => Some(kitti_texts(d, &seqs)?),
        Err(_) => None,
    };
    let dir: Option<PathBuf> = if texts.is_none() {
        Some(results.extract().map_err(|_| {
            PyTypeError::new_err("results: expected a folder of <seq>.txt files or the dict kitti.track returns")
        })?)
    } else {
        None
    };
    let e = detached(py, || {
        let res = match (&texts, &dir) {
            (Some(t), _) => cbmot::eval::kitti::Results::Texts(t),
            (None, Some(d)) => cbmot::eval::kitti::Results::Dir(d),
            (None, None) => unreachable!("one of the two"),
        };
        run::evaluate_kitti(&root, &seqs, res, &classes, &thresholds, true)
    })?
    .map_err(py_err)?;
    serde_json::to_string(&run::kitti_json(&e, curves)).map_err(|e| PyRuntimeError::new_err(e.to_string()))
}

#[pyfunction]
#[pyo3(signature = (frames, detections, *, out = None, signs = false, preset = "cbmot", **params))]
#[allow(clippy::too_many_arguments)]
fn waymo_track(
    py: Python<'_>,
    frames: PathBuf,
    detections: PathBuf,
    out: Option<PathBuf>,
    signs: bool,
    preset: &str,
    params: Option<&Bound<'_, PyDict>>,
) -> PyResult<pyo3::Py<pyo3::types::PyBytes>> {
    let inputs =
        Inputs { waymo_frames: Some(frames), detections: Some(detections), waymo_signs: signs, ..Default::default() };
    let ov = overrides(params)?;
    let motion_given = ov.iter().any(|(p, _)| p.name == "motion");
    let cfg = run::tracker_config(preset_of(preset)?, &ov, Dataset::Waymo).map_err(py_err)?;
    let bytes = detached(py, || run::track_waymo(&inputs, cfg, motion_given))?.map_err(py_err)?;
    if let Some(p) = out {
        detached(py, || cbmot::data::atomic::write_atomic(&p, |w| w.write_all(&bytes)))?.map_err(data_err)?;
    }
    Ok(pyo3::types::PyBytes::new(py, &bytes).unbind())
}

#[pyfunction]
fn waymo_evaluate_json(py: Python<'_>, gt: PathBuf, results: PathBuf) -> PyResult<String> {
    let e = detached(py, || -> Result<_, cbmot::data::Error> {
        let (g, r) = (
            cbmot::session::input::read_waymo_gt(&gt)?,
            cbmot::data::waymo::read_objects(&results, cbmot::data::waymo::Role::Results)?,
        );
        Ok(run::evaluate_waymo(&g, &r, true, false))
    })?
    .map_err(data_err)?;
    serde_json::to_string(&e.to_json(false)).map_err(|e| PyRuntimeError::new_err(e.to_string()))
}

/// Tracking results in the nuScenes submission format from a Python loop's outputs: `tokens[i]`
/// and `outputs[i]` (a `Tracker.step` result) per frame, as JSON, byte for byte what
/// `cbmot track` writes for the same boxes.
#[pyfunction]
fn results_json(tokens: Vec<String>, outputs: Vec<Bound<'_, PyDict>>) -> PyResult<String> {
    let (frames, boxes) = logged_frames(tokens, &outputs)?;
    String::from_utf8(run::results_json(&frames, &boxes)).map_err(|e| PyRuntimeError::new_err(e.to_string()))
}

/// The KITTI counterpart of [`results_json`]: the text of each sequence's `<seq>.txt` for the
/// frames `tokens` of `root`, as `cbmot track --kitti-out` writes the same boxes
/// (`run::kitti_results`). A box's `detection_frame`/`detection_index` (as `Tracker.step`
/// returns them; −1: none) name the detection whose 2D box its row takes.
#[pyfunction]
#[pyo3(signature = (root, tokens, outputs, *, detector = "pointrcnn"))]
fn kitti_results(
    py: Python<'_>,
    root: PathBuf,
    tokens: Vec<String>,
    outputs: Vec<Bound<'_, PyDict>>,
    detector: &str,
) -> PyResult<Vec<(String, String)>> {
    let (_, mut boxes) = logged_frames(tokens.clone(), &outputs)?;
    for (i, (o, out)) in outputs.iter().zip(&mut boxes).enumerate() {
        let (Some(f), Some(d)) = (o.get_item("detection_frame")?, o.get_item("detection_index")?) else {
            for b in out.iter_mut() {
                b.src = DetRef { frame: i as u32, index: run::NO_DETECTION };
            }
            continue;
        };
        let whole = |name: &str, v: &Bound<'_, PyAny>| -> PyResult<Vec<i64>> {
            v.extract().map_err(|_| PyTypeError::new_err(format!("outputs[{i}]: {name}: expected whole numbers")))
        };
        let (f, d) = (whole("detection_frame", &f)?, whole("detection_index", &d)?);
        if f.len() != out.len() || d.len() != out.len() {
            return Err(PyValueError::new_err(format!(
                "outputs[{i}]: detection_frame has {} rows, detection_index {}, tracking_id {}",
                f.len(),
                d.len(),
                out.len()
            )));
        }
        for (b, (f, d)) in out.iter_mut().zip(f.into_iter().zip(d)) {
            b.src = match (u32::try_from(f), u32::try_from(d)) {
                (Ok(frame), Ok(index)) if index != run::NO_DETECTION => DetRef { frame, index },
                _ => DetRef { frame: i as u32, index: run::NO_DETECTION },
            };
        }
    }
    let root = cbmot::data::kitti::KittiRoot::new(root, detector);
    detached(py, || run::kitti_results(&root, &tokens, &boxes))?.map_err(py_err)
}

/// A loop's frames (their tokens only) and their written boxes, checked.
fn logged_frames(tokens: Vec<String>, outputs: &[Bound<'_, PyDict>]) -> PyResult<(Vec<Frame>, Vec<Vec<OutputBox>>)> {
    if tokens.len() != outputs.len() {
        return Err(PyValueError::new_err(format!("{} tokens but {} outputs", tokens.len(), outputs.len())));
    }
    let mut seen = std::collections::HashSet::new();
    if let Some((i, t)) = tokens.iter().enumerate().find(|(_, t)| !seen.insert(t.as_str())) {
        return Err(PyValueError::new_err(format!("frames[{i}]: sample token {t} is given twice")));
    }
    let frames: Vec<Frame> = tokens
        .into_iter()
        .map(|token| Frame {
            token,
            timestamp: 0.0,
            first: false,
            scene: String::new(),
            detections: Vec::new(),
            skipped_unknown: 0,
        })
        .collect();
    let boxes = outputs.iter().enumerate().map(|(i, o)| output_boxes(i, o)).collect::<PyResult<Vec<_>>>()?;
    Ok((frames, boxes))
}

/// A step result back into the written boxes.
fn output_boxes(frame: usize, o: &Bound<'_, PyDict>) -> PyResult<Vec<OutputBox>> {
    let err = |what: String| PyValueError::new_err(format!("outputs[{frame}]: {what}"));
    let get = |k: &str| o.get_item(k)?.ok_or_else(|| err(format!("no key {k:?}")));
    let ids: Vec<i128> = get("tracking_id")?
        .extract()
        .map_err(|_| PyTypeError::new_err(format!("outputs[{frame}]: tracking_id: expected whole numbers")))?;
    let t = rows::<3>("translation", &get("translation")?)?;
    let s = rows::<3>("size", &get("size")?)?;
    let q = rows::<4>("rotation", &get("rotation")?)?;
    let v = rows::<2>("velocity", &get("velocity")?)?;
    let sc = column("tracking_score", &get("tracking_score")?)?;
    let names: Vec<String> = get("tracking_name")?.extract().map_err(|_| {
        PyTypeError::new_err(format!("outputs[{frame}]: tracking_name: expected a list of class names"))
    })?;
    let n = ids.len();
    let lens = [("translation", t.len()), ("size", s.len()), ("rotation", q.len()), ("velocity", v.len())];
    let more = [("tracking_score", sc.len()), ("tracking_name", names.len())];
    if let Some((k, len)) = lens.into_iter().chain(more).find(|&(_, len)| len != n) {
        return Err(err(format!("{k} has {len} rows, tracking_id {n}")));
    }
    // The checks a results file's boxes get (`cbmot eval`'s), so that what is written is readable.
    let mut ids_seen = std::collections::HashSet::new();
    (0..n)
        .map(|i| {
            let class = Class::from_name(&names[i])
                .filter(|c| c.is_tracking())
                .ok_or_else(|| err(format!("tracking_name[{i}]: {}", Class::not_tracking(&names[i]))))?;
            let id = u32::try_from(ids[i])
                .map_err(|_| err(format!("tracking_id[{i}]: {} is not in [0, {}]", ids[i], u32::MAX)))?;
            if !ids_seen.insert(id) {
                return Err(err(format!("tracking_id[{i}]: {id} is written twice in this frame")));
            }
            let geom = BoxGeom { translation: t[i], size: s[i], rotation: q[i], velocity: v[i] };
            check_geom(&geom).map_err(|(field, msg)| err(format!("{field}[{i}]: {msg}")))?;
            let score = check_score(sc[i], ScoreTransform::None, "tracking scores are probabilities")
                .map_err(|msg| err(format!("tracking_score[{i}]: {msg}")))?;
            Ok(OutputBox { id, class, score, geom, src: DetRef { frame: frame as u32, index: 0 } })
        })
        .collect()
}

// ---------------------------------------------------------------------------------------------
// The CLI's recordings

/// Runs one `cbmot` command (`replay`, `compare`) with these arguments, as the binary would.
#[pyfunction]
fn run_command(py: Python<'_>, args: Vec<String>) -> PyResult<()> {
    use cbmot::cli::CommandError;
    let r = detached(py, || cbmot::cli::run_args(std::iter::once("cbmot".to_string()).chain(args)))?;
    r.map_err(|e| match e {
        CommandError::UnknownFlag(m) => PyTypeError::new_err(m),
        CommandError::NotFound(m) => PyFileNotFoundError::new_err(m),
        CommandError::Failed(m) => PyValueError::new_err(m),
    })
}

#[pymodule]
fn _cbmot(m: &Bound<'_, PyModule>) -> PyResult<()> {
    cbmot::notes::take_over(keep_note);
    cbmot::stop::take_over(python_interrupted);
    m.add_class::<PyTracker>()?;
    m.add_function(wrap_pyfunction!(read_frames, m)?)?;
    m.add_function(wrap_pyfunction!(track_json, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate_json, m)?)?;
    m.add_function(wrap_pyfunction!(hota_json, m)?)?;
    m.add_function(wrap_pyfunction!(results_json, m)?)?;
    m.add_function(wrap_pyfunction!(kitti_results, m)?)?;
    m.add_function(wrap_pyfunction!(kitti_read_frames, m)?)?;
    m.add_function(wrap_pyfunction!(kitti_track, m)?)?;
    m.add_function(wrap_pyfunction!(kitti_evaluate_json, m)?)?;
    m.add_function(wrap_pyfunction!(run_command, m)?)?;
    m.add_function(wrap_pyfunction!(waymo_track, m)?)?;
    m.add_function(wrap_pyfunction!(waymo_evaluate_json, m)?)?;
    let names: Vec<String> = PARAMS.iter().map(|p| p.name.replace('-', "_")).collect();
    m.add("PARAMETERS", names)?;
    let presets: Vec<&str> = Preset::NAMES.to_vec();
    m.add("PRESETS", presets)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
