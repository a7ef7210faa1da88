//! Rerun recordings: the tracker's step trace and the evaluation's failure events as entities
//! in 3D and as time series. The layout is in [`layout`] (and docs/recording.md); files are
//! written atomically through [`crate::data::atomic`] (a unique hidden temporary file beside the
//! target, renamed once the stream is closed and its footer written).

pub mod blueprint;
pub mod diff;
pub mod fields;
pub mod frames;
pub mod layout;
pub mod run;
pub mod sensors;
pub mod view;

use std::path::{Path, PathBuf};

use rerun::{RecordingStream, RecordingStreamBuilder};

pub use blueprint::{Blueprint, Eye};
pub use run::{FrameView, FusionView, RunRecorder};
pub use view::{Ego, View};

/// The application id; blueprints bind to it.
pub const APP_ID: &str = "cbmot";

#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("{path}: {msg}")]
    File { path: PathBuf, msg: String },
    #[error("recording: {0}")]
    Stream(#[from] rerun::RecordingStreamError),
    #[error("{0}")]
    Viewer(String),
}

/// Where a recording goes (Rerun's own sink conventions): a file, a viewer spawned for it, a
/// running viewer, or several at once.
#[derive(Clone, Debug, Default)]
pub struct Sinks {
    /// Saved atomically to this file.
    pub out: Option<PathBuf>,
    /// Streamed live to a viewer started for it.
    pub spawn: bool,
    /// Streamed live to a running viewer at this URL (`rerun+http://127.0.0.1:9876/proxy`).
    pub connect: Option<String>,
    /// The recording ID (default: a new one), so that other data logged under it joins it.
    pub recording_id: Option<String>,
}

impl Sinks {
    pub fn file(path: &Path) -> Self {
        Sinks { out: Some(path.to_owned()), ..Default::default() }
    }
    /// Checks what can be checked before any input is read: the `--connect` URL, and for
    /// `--spawn` a viewer to start (`rerun` on the PATH) or one already listening on the port
    /// (which `rerun::spawn` then uses). Without it the error came after the input was loaded
    /// and evaluated, seconds to minutes into a large replay.
    ///
    /// A `--connect` address where nothing listens is not waited for (the stream would retry
    /// for as long as the replay runs, and say nothing): with `--out` the recording goes to the
    /// file only, said once; without, it is an error naming the address.
    pub fn check(&mut self) -> Result<()> {
        if let Some(url) = self.connect.clone() {
            let uri = proxy_uri(&url, "--connect")?;
            let addr = format!("{}:{}", uri.origin.host, uri.origin.port);
            if let Err(why) = viewer_answers(&addr) {
                let why = format!("--connect {url}: {why}");
                if self.out.is_none() {
                    return Err(Error::Viewer(format!(
                        "{why} (start one with `rerun`, or save the recording with --out)"
                    )));
                }
                crate::notes::say_once(&format!("warning: {why}: the recording goes to --out only"));
                self.connect = None;
            }
        }
        if self.spawn {
            let opts = rerun::SpawnOptions::default();
            let listening =
                std::net::TcpStream::connect_timeout(&opts.connect_addr(), std::time::Duration::from_millis(300))
                    .is_ok();
            if !listening && !on_path(&opts.executable_name) {
                return Err(Error::Viewer(format!(
                    "--spawn needs the Rerun viewer: no `{}` on the PATH and no viewer listening on port {} \
                     (pip install rerun-sdk==0.36.3; or save with --out and open the file later)",
                    opts.executable_name, opts.port
                )));
            }
        }
        Ok(())
    }

    fn live(&self, lost: &Lost) -> Result<Vec<Box<dyn rerun::sink::LogSink>>> {
        let mut v: Vec<Box<dyn rerun::sink::LogSink>> = Vec::new();
        let grpc = |url: &str, what: &str| -> Result<Box<dyn rerun::sink::LogSink>> {
            let sink = rerun::sink::GrpcSink::new(proxy_uri(url, what)?);
            Ok(Box::new(Live::new(sink, format!("{what} {url}"), lost.clone())?))
        };
        if self.spawn {
            let opts = rerun::SpawnOptions::default();
            rerun::spawn(&opts).map_err(|e| Error::Viewer(format!("--spawn: {e}")))?;
            // A viewer that cannot start (no display) exits at once: waited for a few seconds,
            // not for ever (issue 28, class 5).
            match spawned_answers(&format!("127.0.0.1:{}", opts.port)) {
                Ok(()) => v.push(grpc(&format!("rerun+http://127.0.0.1:{}/proxy", opts.port), "--spawn")?),
                Err(why) if self.out.is_some() => {
                    crate::notes::say_once(&format!("warning: --spawn: {why}: the recording goes to --out only"))
                }
                Err(why) => return Err(Error::Viewer(format!("--spawn: {why} (save the recording with --out)"))),
            }
        }
        if let Some(url) = &self.connect {
            v.push(grpc(url, "--connect")?);
        }
        Ok(v)
    }
}

pub type Result<T> = std::result::Result<T, Error>;

/// What the live viewers did not take: one line per viewer.
type Lost = std::sync::Arc<std::sync::Mutex<Vec<String>>>;

/// A viewer's stream beside the file: its failure to take the recording is said (and kept in
/// `lost`), not returned, so that the file still lands; it is waited for at most
/// [`VIEWER_FLUSH`] at the end (issue 28, class 5: a viewer that stopped answering held the
/// flush for 30–45 s, and its error discarded the `--out` file it had nothing to do with).
///
/// The gRPC sink runs on a thread of its own behind a bounded queue: its `send` blocks while
/// the viewer grants no flow-control window, and a viewer that answered the probe and then
/// took nothing held the replay forever. A viewer that takes nothing for [`VIEWER_STALL`] is
/// given up (said once); the file goes on.
struct Live {
    tx: crossbeam_channel::Sender<ToViewer>,
    name: String,
    lost: Lost,
    gone: std::sync::atomic::AtomicBool,
    batcher: rerun::log::ChunkBatcherConfig,
}

/// What the recording hands a viewer's thread.
enum ToViewer {
    Msg(rerun::log::LogMsg),
    Flush(std::time::Duration, crossbeam_channel::Sender<std::result::Result<(), rerun::sink::SinkFlushError>>),
}

/// The longest the end of a recording waits for a live viewer to take the rest.
const VIEWER_FLUSH: std::time::Duration = std::time::Duration::from_secs(10);
/// The longest a live viewer may take nothing before it is given up.
const VIEWER_STALL: std::time::Duration = std::time::Duration::from_secs(10);

impl Live {
    fn new(sink: rerun::sink::GrpcSink, name: String, lost: Lost) -> Result<Live> {
        use rerun::sink::LogSink as _;
        let batcher = sink.default_batcher_config();
        let (tx, rx) = crossbeam_channel::bounded::<ToViewer>(64);
        std::thread::Builder::new()
            .name("cbmot-viewer".into())
            .spawn(move || {
                for m in rx {
                    match m {
                        ToViewer::Msg(msg) => sink.send(msg),
                        ToViewer::Flush(t, done) => {
                            let _ = done.send(sink.flush_blocking(t));
                        }
                    }
                }
            })
            .map_err(|e| Error::Viewer(format!("{name}: {e}")))?;
        Ok(Live { tx, name, lost, gone: false.into(), batcher })
    }

    /// Gives the viewer up, saying why once.
    fn give_up(&self, why: &str) {
        if !self.gone.swap(true, std::sync::atomic::Ordering::Relaxed) {
            self.lost.lock().unwrap_or_else(|p| p.into_inner()).push(format!("{}: the viewer {why}", self.name));
        }
    }

    fn is_gone(&self) -> bool {
        self.gone.load(std::sync::atomic::Ordering::Relaxed)
    }

    fn hand(&self, m: ToViewer) -> bool {
        match self.tx.send_timeout(m, VIEWER_STALL) {
            Ok(()) => true,
            Err(_) => {
                self.give_up(&format!("took nothing for {} s, and was given up", VIEWER_STALL.as_secs()));
                false
            }
        }
    }
}

impl rerun::sink::LogSink for Live {
    fn send(&self, msg: rerun::log::LogMsg) {
        if !self.is_gone() {
            self.hand(ToViewer::Msg(msg));
        }
    }

    fn flush_blocking(&self, timeout: std::time::Duration) -> std::result::Result<(), rerun::sink::SinkFlushError> {
        let wait = timeout.min(VIEWER_FLUSH);
        let (done, result) = crossbeam_channel::bounded(1);
        if self.is_gone() || !self.hand(ToViewer::Flush(wait, done)) {
            return Ok(());
        }
        match result.recv_timeout(wait + std::time::Duration::from_secs(1)) {
            Ok(Ok(())) => {}
            Ok(Err(rerun::sink::SinkFlushError::Timeout)) | Err(_) => {
                self.give_up(&format!("did not take the rest in {} s", wait.as_secs()))
            }
            Ok(Err(e)) => self.give_up(&format!("stopped taking it ({e})")),
        }
        Ok(())
    }

    fn default_batcher_config(&self) -> rerun::log::ChunkBatcherConfig {
        self.batcher
    }
}

fn proxy_uri(url: &str, flag: &str) -> Result<rerun::external::re_uri::ProxyUri> {
    let uri = url.parse::<rerun::external::re_uri::ProxyUri>().map_err(|e| {
        let e = e.to_string().replace(":: ", ": ");
        Error::Viewer(format!("{flag} {url}: {e} (a viewer's address is rerun+http://HOST:PORT/proxy)"))
    })?;
    if uri.origin.port == 0 {
        return Err(Error::Viewer(format!("{flag} {url}: port 0 is no port a viewer listens on")));
    }
    Ok(uri)
}

/// How long a spawned viewer may take to start answering.
const SPAWN_WAIT: std::time::Duration = std::time::Duration::from_secs(8);

/// Whether the viewer `--spawn` started answers at `addr` within [`SPAWN_WAIT`].
fn spawned_answers(addr: &str) -> std::result::Result<(), String> {
    let start = std::time::Instant::now();
    loop {
        match viewer_answers(addr) {
            Ok(()) => return Ok(()),
            Err(_) if start.elapsed() < SPAWN_WAIT => std::thread::sleep(std::time::Duration::from_millis(250)),
            Err(why) => {
                return Err(format!(
                    "the viewer it started did not answer in {} s ({why}; did it exit? `rerun` alone shows why)",
                    SPAWN_WAIT.as_secs()
                ))
            }
        }
    }
}

/// How long a viewer may take to accept the connection, and then to answer it.
const VIEWER_WAIT: std::time::Duration = std::time::Duration::from_secs(3);

/// Whether a gRPC server answers at `addr` (host:port), or why not. A TCP accept is not
/// enough (issue 28, class 5: a listener that never answered made the stream wait 30–45 s at
/// the end and then lose the `--out` file; a plain HTTP server was blamed on the file): the
/// HTTP/2 preface is sent, and a viewer answers it with its SETTINGS frame at once.
fn viewer_answers(addr: &str) -> std::result::Result<(), String> {
    use std::io::{Read, Write};
    use std::net::ToSocketAddrs;
    let addrs: Vec<_> = addr.to_socket_addrs().map_err(|e| format!("{addr} is not an address ({e})"))?.collect();
    let mut conn = addrs
        .iter()
        .find_map(|sa| std::net::TcpStream::connect_timeout(sa, std::time::Duration::from_secs(1)).ok())
        .ok_or_else(|| format!("no viewer listens at {addr}"))?;
    // The client preface (RFC 9113, section 3.4) and an empty SETTINGS frame.
    let mut hello = b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n".to_vec();
    hello.extend_from_slice(&[0, 0, 0, 4, 0, 0, 0, 0, 0]);
    let silent = || {
        format!(
            "something at {addr} accepted the connection but did not answer in {} s (not a Rerun viewer?)",
            VIEWER_WAIT.as_secs()
        )
    };
    let closed = || format!("the server at {addr} closed the connection without answering: not a Rerun viewer");
    conn.set_write_timeout(Some(VIEWER_WAIT)).and_then(|_| conn.write_all(&hello)).map_err(|e| {
        if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) {
            silent()
        } else {
            closed()
        }
    })?;
    conn.set_read_timeout(Some(VIEWER_WAIT)).map_err(|e| e.to_string())?;
    let mut head = [0u8; 9];
    let mut got = 0;
    while got < head.len() {
        match conn.read(&mut head[got..]) {
            Ok(0) => break,
            Ok(n) => got += n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) if got == 0 && matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) => {
                return Err(silent())
            }
            Err(_) => break,
        }
    }
    if got == head.len() && head[3] == 4 {
        return Ok(());
    }
    let said = String::from_utf8_lossy(&head[..got]);
    Err(if said.starts_with("HTTP/") {
        format!("the server at {addr} speaks HTTP/1, not gRPC: not a Rerun viewer")
    } else if got == 0 {
        closed()
    } else {
        format!("the server at {addr} does not answer as a gRPC server does: not a Rerun viewer")
    })
}

/// An executable file of this name in a directory of the PATH.
fn on_path(name: &str) -> bool {
    #[cfg(unix)]
    let runnable = |m: &std::fs::Metadata| std::os::unix::fs::PermissionsExt::mode(&m.permissions()) & 0o111 != 0;
    #[cfg(not(unix))]
    let runnable = |_: &std::fs::Metadata| true;
    std::env::var_os("PATH").is_some_and(|paths| {
        std::env::split_paths(&paths)
            .any(|d| std::fs::metadata(d.join(name)).is_ok_and(|m| m.is_file() && runnable(&m)))
    })
}

/// An open recording. Dropped without [`Recording::finish`], it leaves no file behind.
pub struct Recording {
    rec: Option<RecordingStream>,
    /// The output file (None in memory); the stream writes to its temporary path.
    file: Option<crate::data::atomic::AtomicFile>,
    /// What live viewers did not take.
    lost: Lost,
}

/// The deepest cause of an error, which is what a user can act on.
fn root_cause(e: &dyn std::error::Error) -> String {
    let mut e = e;
    while let Some(s) = e.source() {
        e = s;
    }
    e.to_string()
}

fn file_error(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::File { path: path.to_owned(), msg: e.to_string() }
}

impl Recording {
    /// A recording written to `target` (atomically), with an embedded blueprint.
    pub fn create(target: &Path, name: &str, blueprint: &blueprint::Blueprint) -> Result<Self> {
        Self::open(&Sinks::file(target), name, blueprint)
    }

    /// A recording sent to `sinks`: the file atomically (through [`crate::data::atomic`]), the
    /// viewers live.
    pub fn open(sinks: &Sinks, name: &str, blueprint: &blueprint::Blueprint) -> Result<Self> {
        let file = match &sinks.out {
            Some(target) => {
                if let Some(dir) = target.parent().filter(|d| !d.as_os_str().is_empty()) {
                    std::fs::create_dir_all(dir)
                        .map_err(|e| Error::File { path: dir.to_owned(), msg: e.to_string() })?;
                }
                Some(crate::data::atomic::AtomicFile::create(target).map_err(|e| Error::File {
                    path: target.to_owned(),
                    msg: e.to_string().trim_start_matches(&format!("{}: ", target.display())).to_string(),
                })?)
            }
            None => None,
        };
        let partial = file.as_ref().map(|f| f.temp_path().to_owned());
        // Ignore RERUN=off: the user asked for a recording, an empty one would be a silent loss.
        let mut builder = RecordingStreamBuilder::new(APP_ID).recording_name(name).enabled(true);
        if let Some(id) = &sinks.recording_id {
            builder = builder.recording_id(id.clone());
        }
        let lost = Lost::default();
        let mut live = sinks.live(&lost)?;
        let rec = match (&partial, live.is_empty()) {
            (Some(p), true) => {
                // Rerun's sink error repeats its chain at each level: say the root, with the path.
                let shown = sinks.out.as_deref().unwrap_or(p);
                builder.save(p).map_err(|e| file_error(shown, root_cause(&e)))?
            }
            (p, _) => {
                if let Some(p) = p {
                    let file = rerun::sink::FileSink::new(p)
                        .map_err(|e| Error::File { path: p.clone(), msg: e.to_string() })?;
                    live.push(Box::new(file));
                }
                if live.is_empty() {
                    return Err(Error::Viewer("no sink: give --out, --spawn or --connect".into()));
                }
                builder.set_sinks(live)?
            }
        };
        blueprint.send(&rec, APP_ID)?;
        rec.set_log_time_enabled(false);
        Ok(Recording { rec: Some(rec), file, lost })
    }

    /// An in-memory recording (tests).
    pub fn memory(name: &str, blueprint: &blueprint::Blueprint) -> Result<(Self, rerun::sink::MemorySinkStorage)> {
        let (rec, storage) = RecordingStreamBuilder::new(APP_ID).recording_name(name).enabled(true).memory()?;
        blueprint.send(&rec, APP_ID)?;
        rec.set_log_time_enabled(false);
        Ok((Recording { rec: Some(rec), file: None, lost: Lost::default() }, storage))
    }

    pub fn stream(&self) -> &RecordingStream {
        self.rec.as_ref().expect("stream open until finish")
    }

    /// Sets the `frame` and `time` timelines for what follows.
    pub fn set_time(&self, frame: i64, seconds: f64) {
        let r = self.stream();
        r.set_time_sequence("frame", frame);
        r.set_timestamp_secs_since_epoch("time", seconds);
    }

    /// The recording's bug-report metadata (`/__properties/cbmot`).
    pub fn properties(&self, markdown: &str) -> Result<()> {
        self.stream().send_property("cbmot", &rerun::TextDocument::from_markdown(markdown))?;
        Ok(())
    }

    /// Flushes, closes the stream (writing the footer) and moves the file into place.
    pub fn finish(mut self) -> Result<Option<PathBuf>> {
        let rec = self.rec.take().expect("stream open until finish");
        let flushed = rec.flush_blocking();
        drop(rec);
        let lost = std::mem::take(&mut *self.lost.lock().unwrap_or_else(|p| p.into_inner()));
        let Some(file) = self.file.take() else {
            // Live only: a viewer that did not take it is the error (it named no file before).
            if let Some(first) = lost.first() {
                return Err(Error::Viewer(first.clone()));
            }
            return flushed.map(|_| None).map_err(|e| Error::Viewer(format!("the recording stream: {e}")));
        };
        for l in &lost {
            crate::notes::say_once(&format!("warning: {l}; the whole recording is in {}", file.path().display()));
        }
        let target = file.path().to_owned();
        if let Err(e) = flushed {
            // The file sink reports a failed write as its thread ending; say why if we can.
            let why = crate::data::atomic::probe_space(&target)
                .map_or(e.to_string(), |io| format!("{io} (the recording stream stopped: {e})"));
            return Err(file_error(&target, format!("writing the recording failed: {why}")));
        }
        if !file.is_direct() {
            let len = std::fs::metadata(file.temp_path()).map(|m| m.len()).unwrap_or(0);
            if len == 0 {
                return Err(file_error(&target, "the recording stream wrote nothing"));
            }
        }
        file.commit()
            .map_err(|e| file_error(&target, e.to_string().trim_start_matches(&format!("{}: ", target.display()))))?;
        Ok(Some(target))
    }
}

impl Drop for Recording {
    fn drop(&mut self) {
        if let Some(rec) = self.rec.take() {
            drop(rec);
            // Dropping the uncommitted file removes its temporary file.
            self.file.take();
        }
    }
}
