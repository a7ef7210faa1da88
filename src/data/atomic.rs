//! Every output file of cbmot goes through here, so that an output never destroys anything and
//! never leaves anything behind:
//!
//! - a regular file is written to a uniquely named temporary file beside its target (created
//!   exclusively, so two writers of one path never share one) and renamed over the target once
//!   it is complete and synced: a reader never sees a half-written file, a failed run leaves the
//!   old file in place, and of two concurrent writers the last rename wins with a whole file;
//! - a symbolic link is followed: the file it points to is replaced, the link stays;
//! - a character device or a FIFO (`--out /dev/stdout`, a named pipe) is written directly;
//!   a directory, a block device or a socket is refused before anything is written;
//! - a path that is one of the command's inputs (the same file by device and inode, through any
//!   link) is refused: every input is read through [`super::read`], which notes it;
//! - every temporary file is removed on every error path (a failed write, flush, sync or rename),
//!   and on SIGINT or SIGTERM by [`install_interrupt_cleanup`];
//! - a set of files ([`OutputSet`]) lands whole or not at all.
//!
//! Errors name the path the user gave, never the hidden temporary one.

use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Write};
use std::os::unix::fs::{FileTypeExt, MetadataExt};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Mutex, MutexGuard};

use super::error::{Error, Result};

/// Temporary files that exist right now; removed by the interrupt handler. Creating, renaming
/// and removing them happens under this lock, so the handler never misses one.
static TEMPS: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());
/// (device, inode, path) of every file read as input by this process.
static INPUTS: Mutex<Vec<(u64, u64, PathBuf)>> = Mutex::new(Vec::new());
static COUNTER: AtomicU64 = AtomicU64::new(0);
/// Folders this process created for outputs that have not landed yet; removed by the
/// interrupt handler when empty (issue 28, class 10: SIGINT left them).
static DIRS: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());
/// Folders already searched for the temporary files of dead processes (once per process).
static RECLAIMED: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

/// Notes a file read as input, so that no output of this process replaces it.
pub fn note_input(path: &Path, meta: &std::fs::Metadata) {
    if meta.file_type().is_file() {
        lock(&INPUTS).push((meta.dev(), meta.ino(), path.to_owned()));
    }
}

/// Notes every regular file of `dir` as an input (not its subfolders): a dataroot's tables are
/// the input of a command that reads any of them, read now or later, and no output replaces one.
pub fn note_inputs_in(dir: &Path) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    let mut inputs = lock(&INPUTS);
    for e in entries.flatten() {
        let Ok(meta) = std::fs::metadata(e.path()) else { continue };
        if meta.file_type().is_file() && !inputs.iter().any(|(d, i, _)| (*d, *i) == (meta.dev(), meta.ino())) {
            inputs.push((meta.dev(), meta.ino(), e.path()));
        }
    }
}

/// The input a path is, if any: same device and inode, and the input's path still leads there
/// (an inode number of a deleted input may be reused by another file).
fn input_at(meta: &std::fs::Metadata) -> Option<PathBuf> {
    let same = |m: &std::fs::Metadata| m.dev() == meta.dev() && m.ino() == meta.ino();
    lock(&INPUTS)
        .iter()
        .find(|(d, i, p)| *d == meta.dev() && *i == meta.ino() && std::fs::metadata(p).is_ok_and(|m| same(&m)))
        .map(|e| e.2.clone())
}

/// On SIGINT and SIGTERM: remove every temporary file, say so, and exit with status 130.
/// Installed once, at the start of the command line program.
pub fn install_interrupt_cleanup() {
    let _ = ctrlc::set_handler(|| {
        // Holding the lock until exit: no temporary file can be created or renamed after this.
        let temps = lock(&TEMPS);
        for p in temps.iter() {
            let _ = std::fs::remove_file(p);
        }
        // Then the folders made for the outputs, deepest first; only empty ones go.
        let mut dirs = lock(&DIRS).clone();
        dirs.sort_by_key(|d| std::cmp::Reverse(d.components().count()));
        for d in &dirs {
            let _ = std::fs::remove_dir(d);
        }
        eprintln!("interrupted: stopped without writing any output (partial files removed)");
        std::process::exit(130);
    });
}

/// Budget for the fault-injection hook (tests only): `CBMOT_FAULT_FULL_AFTER=N` makes every
/// output fail like a full disk after N bytes.
fn fault_budget() -> Option<u64> {
    std::env::var("CBMOT_FAULT_FULL_AFTER").ok().and_then(|v| v.parse().ok())
}

/// The second fault-injection hook (tests only): `CBMOT_FAULT_STALL_MS=N` waits N ms after each
/// temporary file is created, so that a test can signal or race a writer mid-write.
fn fault_stall() {
    if let Some(ms) = std::env::var("CBMOT_FAULT_STALL_MS").ok().and_then(|v| v.parse().ok()) {
        std::thread::sleep(std::time::Duration::from_millis(ms));
    }
}

/// The file an output stream goes to, with the fault-injection hook.
pub struct OutFile {
    file: File,
    budget: Option<u64>,
}

impl Write for OutFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        if let Some(b) = &mut self.budget {
            if *b < buf.len() as u64 {
                return Err(std::io::Error::from_raw_os_error(28)); // ENOSPC
            }
            *b -= buf.len() as u64;
        }
        self.file.write(buf)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.file.flush()
    }
}

/// Where an output goes once its symlinks are followed.
enum Target {
    /// A regular file (or nothing yet) at this path: written through a temporary file.
    File(PathBuf),
    /// A character device or FIFO: written in place.
    Direct(PathBuf),
}

/// Follows `path` through its symlinks and checks what is there.
fn resolve(shown: &Path) -> Result<Target> {
    // What the kernel finds at the end of the links (it also follows /proc's links to pipes,
    // as /dev/stdout is when stdout is a pipe).
    match std::fs::metadata(shown) {
        Ok(m) if m.file_type().is_char_device() || m.file_type().is_fifo() => {
            return Ok(Target::Direct(shown.to_owned()))
        }
        Ok(m) if m.is_file() => {
            if let Some(input) = input_at(&m) {
                return Err(destroys_input(shown, &input));
            }
            if let Ok(real) = std::fs::canonicalize(shown) {
                return Ok(Target::File(real));
            }
        }
        _ => {}
    }
    let mut p = shown.to_owned();
    for _ in 0..40 {
        let meta = match std::fs::symlink_metadata(&p) {
            Ok(m) => m,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Target::File(p)),
            Err(e) if e.kind() == std::io::ErrorKind::NotADirectory => {
                // Name the file on the way (`--trace afile/x` said "Not a directory").
                let file = p.ancestors().skip(1).find(|a| std::fs::metadata(a).is_ok_and(|m| !m.is_dir()));
                return Err(match file {
                    Some(f) => Error::file(shown, format!("{} is a file, so no file can be made in it", f.display())),
                    None => Error::io(shown, e),
                });
            }
            Err(e) => return Err(Error::io(shown, e)),
        };
        let ft = meta.file_type();
        if ft.is_symlink() {
            let link = std::fs::read_link(&p).map_err(|e| Error::io(shown, e))?;
            p = match p.parent() {
                Some(dir) => dir.join(link),
                None => link,
            };
            continue;
        }
        if ft.is_dir() {
            return Err(Error::file(shown, "is a directory; give a file path for the output"));
        }
        if ft.is_char_device() || ft.is_fifo() {
            return Ok(Target::Direct(p));
        }
        if ft.is_block_device() || ft.is_socket() {
            return Err(Error::file(
                shown,
                "is a block device or socket; outputs go to regular files, character devices or FIFOs",
            ));
        }
        if let Some(input) = input_at(&meta) {
            return Err(destroys_input(shown, &input));
        }
        return Ok(Target::File(p));
    }
    Err(Error::file(shown, "too many levels of symbolic links"))
}

/// Creates a temporary file beside `target`, exclusively, and registers it; with the folders
/// made for it (removed again, when empty, unless kept: issue 28, class 10).
fn create_temp(shown: &Path, target: &Path) -> Result<(PathBuf, File, CreatedDir)> {
    let dir = match target.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_owned(),
        _ => PathBuf::from("."),
    };
    let made = if dir.is_dir() { CreatedDir { created: Vec::new() } } else { create_output_dir(&dir)? };
    reclaim_dead_temps(&dir);
    // The unique part goes before the extension: writers that pick a format by extension
    // (the PNG encoder) see the target's.
    let stem = target.file_stem().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "out".into());
    let ext = target.extension().map(|e| format!(".{}", e.to_string_lossy())).unwrap_or_default();
    loop {
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let tmp = dir.join(format!(".{stem}.tmp-{}-{n}{ext}", std::process::id()));
        let mut temps = lock(&TEMPS);
        match OpenOptions::new().write(true).create_new(true).open(&tmp) {
            Ok(f) => {
                temps.push(tmp.clone());
                return Ok((tmp, f, made));
            }
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(Error::io(shown, e)),
        }
    }
}

/// A folder an output set writes into, created with its missing parents if need be. Unless
/// [`CreatedDir::keep`] is called once the outputs have landed, the folders it created are
/// removed again if empty: a command that fails leaves no empty folder behind (issue 28,
/// class 10). A folder that held anything, or existed before, is never removed.
#[must_use = "call keep() once the outputs have landed"]
pub struct CreatedDir {
    /// The folders created, deepest first.
    created: Vec<PathBuf>,
}

/// Checks, before any work, that `dir` can become an output folder (issue 28, class 4: a
/// regular file there said "File exists (os error 17)", a read-only parent "Permission
/// denied", both after the work): it is a folder or absent, and the folder it is or would be
/// created in is writable. `flag` names it in the message.
pub fn check_output_dir(flag: &str, dir: &Path) -> Result<()> {
    let shown = format!("{flag} {}", dir.display());
    // The deepest folder that exists: the outputs (or the folders for them) are made in it.
    let mut p = dir;
    let base = loop {
        match std::fs::metadata(p) {
            Ok(m) if m.is_dir() => break p.to_owned(),
            Ok(_) if p == dir => return Err(Error::file(Path::new(&shown), "is a file, expected a folder")),
            Ok(_) => {
                let msg = format!("{} is a file, so no folder can be made in it", p.display());
                return Err(Error::file(Path::new(&shown), msg));
            }
            Err(_) => {}
        }
        match p.parent() {
            Some(q) if !q.as_os_str().is_empty() => p = q,
            _ => break PathBuf::from("."),
        }
    };
    if rustix::fs::access(&base, rustix::fs::Access::WRITE_OK).is_err() {
        let msg = format!("{} is not writable, so the outputs cannot be made there", base.display());
        return Err(Error::file(Path::new(&shown), msg));
    }
    // Permission bits do not tell it all (issue 28, class 4: under /proc, root passes the
    // check and the folder failed after the work): a folder is made there and removed.
    let probe = base.join(format!(".cbmot-check-{}-{}", std::process::id(), COUNTER.fetch_add(1, Ordering::Relaxed)));
    if let Err(e) = std::fs::create_dir(&probe) {
        let msg = format!("no folder can be made in {} ({e}), so the outputs cannot be made there", base.display());
        return Err(Error::file(Path::new(&shown), msg));
    }
    let _ = std::fs::remove_dir(&probe);
    Ok(())
}

/// Creates `dir` (and its missing parents) for outputs; see [`CreatedDir`].
fn create_output_dir(dir: &Path) -> Result<CreatedDir> {
    let mut created = Vec::new();
    let mut p = dir;
    while !p.as_os_str().is_empty() && std::fs::symlink_metadata(p).is_err() {
        created.push(p.to_owned());
        match p.parent() {
            Some(q) => p = q,
            None => break,
        }
    }
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    lock(&DIRS).extend(created.iter().cloned());
    Ok(CreatedDir { created })
}

impl CreatedDir {
    /// The outputs landed: the folders stay.
    pub fn keep(mut self) {
        forget_dirs(&self.created);
        self.created.clear();
    }
}

impl Drop for CreatedDir {
    fn drop(&mut self) {
        for d in &self.created {
            // Only an empty folder can be removed; one that holds anything stays.
            let _ = std::fs::remove_dir(d);
        }
        forget_dirs(&self.created);
    }
}

/// Takes folders off the interrupt handler's list (they landed, or are gone).
fn forget_dirs(dirs: &[PathBuf]) {
    if !dirs.is_empty() {
        lock(&DIRS).retain(|d| !dirs.contains(d));
    }
}

/// The process id in a temporary file's name (`.<stem>.tmp-<pid>-<n><ext>`), if it is one.
fn temp_owner(name: &str) -> Option<u32> {
    let (head, rest) = name.strip_prefix('.')?.rsplit_once(".tmp-")?;
    let (pid, rest) = rest.split_once('-')?;
    let n_end = rest.find(|c: char| !c.is_ascii_digit()).unwrap_or(rest.len());
    let ext = &rest[n_end..];
    let plain = ext.is_empty() || (ext.starts_with('.') && !ext[1..].contains(['.', '/']));
    (!head.is_empty() && n_end > 0 && plain && pid.bytes().all(|b| b.is_ascii_digit()))
        .then(|| pid.parse().ok())
        .flatten()
}

/// Removes, once per folder and process, the temporary files a killed cbmot left in `dir`
/// (SIGKILL runs no clean-up): those named by the pattern of [`create_temp`] whose process no
/// longer exists (Linux: no `/proc/<pid>`; elsewhere nothing is removed). Said once.
fn reclaim_dead_temps(dir: &Path) {
    {
        let mut done = lock(&RECLAIMED);
        if done.iter().any(|d| d == dir) {
            return;
        }
        done.push(dir.to_owned());
    }
    if !Path::new("/proc/self").exists() {
        return;
    }
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    let me = std::process::id();
    let mut removed = 0;
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let Some(pid) = temp_owner(&name) else { continue };
        let regular = e.file_type().is_ok_and(|t| t.is_file());
        if pid != me
            && regular
            && !Path::new(&format!("/proc/{pid}")).exists()
            && std::fs::remove_file(e.path()).is_ok()
        {
            removed += 1;
        }
    }
    if removed > 0 {
        crate::notes::say_once(&format!(
            "note: removed {removed} temporary file(s) that a killed cbmot left in {}",
            dir.display()
        ));
    }
}

fn unregister(tmp: &Path, temps: &mut Vec<PathBuf>) {
    temps.retain(|p| p != tmp);
}

/// The error of an output that is an input of the command.
fn destroys_input(shown: &Path, input: &Path) -> Error {
    let msg = format!(
        "is an input of this command ({}); writing it would destroy it, choose another output path",
        input.display()
    );
    Error::file(shown, msg)
}

/// Removes a temporary file (on every error path).
fn discard(tmp: &Path) {
    let mut temps = lock(&TEMPS);
    let _ = std::fs::remove_file(tmp);
    unregister(tmp, &mut temps);
}

/// Why writing beside `target` fails, if it does: a probe of 64 KiB written and synced in its
/// folder (a full disk shows as "No space left on device"), then removed.
pub fn probe_space(target: &Path) -> Option<std::io::Error> {
    let (tmp, mut f, _made) = match create_temp(target, target) {
        Ok(x) => x,
        Err(Error::Io { err, .. }) => return Some(err),
        Err(_) => return None,
    };
    let r = f.write_all(&[0u8; 1 << 16]).and_then(|_| f.sync_all());
    drop(f);
    discard(&tmp);
    r.err()
}

/// A file being written; it appears at its path only when [`AtomicFile::commit`] succeeds.
/// Dropping it without committing removes the temporary file.
pub struct AtomicFile {
    /// The path as given, for messages.
    shown: PathBuf,
    /// The resolved target; for a direct output the device or FIFO itself.
    target: PathBuf,
    /// The temporary file, None for a direct output.
    tmp: Option<PathBuf>,
    writer: Option<BufWriter<OutFile>>,
    /// The folders made for it; dropped after the temporary file, so removed when it does not land.
    made: Option<CreatedDir>,
}

/// Opens a device or FIFO for writing in place. Opening a FIFO no program reads waits until
/// one does: that is said first (issue 28, class 5), found by a non-blocking open, which
/// fails with ENXIO when there is no reader. The wait can succeed, so there is no time-out;
/// Ctrl-C stops it.
fn open_direct(shown: &Path, p: &Path) -> Result<File> {
    use std::os::unix::fs::OpenOptionsExt;
    let is_fifo = std::fs::metadata(p).is_ok_and(|m| m.file_type().is_fifo());
    if is_fifo {
        let nonblock = rustix::fs::OFlags::NONBLOCK;
        match OpenOptions::new().write(true).custom_flags(nonblock.bits() as i32).open(p) {
            // A reader is there and has seen this writer open: keep this descriptor (closing
            // it would give the reader its end of file), blocking from now on.
            Ok(f) => {
                let flags = rustix::fs::fcntl_getfl(&f).map_err(|e| Error::io(shown, e.into()))?;
                rustix::fs::fcntl_setfl(&f, flags - nonblock).map_err(|e| Error::io(shown, e.into()))?;
                return Ok(f);
            }
            Err(e) if e.raw_os_error() == Some(rustix::io::Errno::NXIO.raw_os_error()) => {
                crate::notes::say_once(&format!(
                    "{}: a named pipe no program reads yet: waiting for one to open it (Ctrl-C stops)",
                    shown.display()
                ));
            }
            Err(_) => {}
        }
    }
    OpenOptions::new().write(true).open(p).map_err(|e| Error::io(shown, e))
}

impl AtomicFile {
    pub fn create(path: &Path) -> Result<Self> {
        let (target, tmp, file, made) = match resolve(path)? {
            Target::Direct(p) => {
                let f = open_direct(path, &p)?;
                (p, None, f, None)
            }
            Target::File(p) => {
                let (tmp, f, made) = create_temp(path, &p)?;
                fault_stall();
                (p, Some(tmp), f, Some(made))
            }
        };
        let out = OutFile { file, budget: fault_budget() };
        let writer = Some(BufWriter::with_capacity(1 << 20, out));
        Ok(AtomicFile { shown: path.to_owned(), target, tmp, writer, made })
    }

    /// The path as the user gave it (for messages).
    pub fn path(&self) -> &Path {
        &self.shown
    }

    pub fn writer(&mut self) -> &mut BufWriter<OutFile> {
        self.writer.as_mut().expect("writer present until commit")
    }

    /// Path to write to, for writers that need a path, not a stream (the temporary file, or the
    /// device or FIFO itself).
    pub fn temp_path(&self) -> &Path {
        self.tmp.as_deref().unwrap_or(&self.target)
    }

    /// Whether the output is a device or FIFO written in place.
    pub fn is_direct(&self) -> bool {
        self.tmp.is_none()
    }

    /// An error of writing this output, naming the path as given.
    pub fn error(&self, e: std::io::Error) -> Error {
        Error::io(&self.shown, e)
    }

    /// Flushes and syncs the temporary file (the step that fails on a full disk), without
    /// moving it into place; once (a staged file is finished already).
    fn finish_writing(&mut self) -> Result<()> {
        let Some(w) = self.writer.take() else { return Ok(()) };
        let out = w.into_inner().map_err(|e| Error::io(&self.shown, e.into_error()))?;
        if self.tmp.is_some() {
            out.file.sync_all().map_err(|e| Error::io(&self.shown, e))?;
        }
        Ok(())
    }

    /// Completes the file and moves it into place.
    pub fn commit(mut self) -> Result<()> {
        self.finish_writing()?;
        self.rename_into_place()
    }

    fn rename_into_place(&mut self) -> Result<()> {
        let Some(tmp) = self.tmp.take() else { return Ok(()) };
        // Checked again here: a file read after the output was created (a LIDAR sweep or an
        // image a recording reads frame by frame) is an input too, and no output replaces it.
        if let Some(input) = std::fs::metadata(&self.target).ok().and_then(|m| input_at(&m)) {
            discard(&tmp);
            return Err(destroys_input(&self.shown, &input));
        }
        let mut temps = lock(&TEMPS);
        let r = std::fs::rename(&tmp, &self.target);
        if r.is_err() {
            let _ = std::fs::remove_file(&tmp);
        }
        unregister(&tmp, &mut temps);
        if r.is_ok() {
            if let Some(m) = self.made.take() {
                m.keep();
            }
        }
        r.map_err(|e| Error::io(&self.shown, e))
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        self.writer.take();
        if let Some(tmp) = self.tmp.take() {
            discard(&tmp);
        }
    }
}

/// Checks an output path before the work, as [`AtomicFile::create`] will (issue 28, class 1:
/// an input, or a folder, at an output's path was found only when the output was written).
pub fn check_output(path: &Path) -> Result<()> {
    if let Target::File(p) = resolve(path)? {
        let dir = p.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
        // Where the file (or the folders for it) will be made: as for an output folder, so that
        // `--events /proc/x.jsonl` is refused before the work, not after it (issue 28, class 4).
        check_output_dir("", dir).map_err(|e| match e {
            Error::File { msg, .. } if msg.starts_with("is a file") => {
                Error::file(path, format!("{} is a file, so no file can be made in it", dir.display()))
            }
            Error::File { msg, .. } => Error::file(path, msg),
            e => e,
        })?;
    }
    Ok(())
}

impl Drop for OutputSet {
    fn drop(&mut self) {
        self.discard_files();
        // Last made first: an earlier folder may hold a later one (root/, then root/maps/).
        while self.dirs.pop().is_some() {}
    }
}

/// Whether two output paths name one file: where each leads ([`leads_to`]).
pub fn same_file(a: &Path, b: &Path) -> bool {
    leads_to(a).is_some_and(|x| Some(x) == leads_to(b))
}

/// Where a path leads, for files that do not exist yet too: absolute, every symbolic link on
/// the way followed (a dangling one to where it points), `.` and `..` taken as the kernel
/// takes them (after the link before them). Issue 28, class 1: `--out x.json --trace
/// sub/../x.json`, and a link to a file not yet written, compared as different paths.
pub fn leads_to(p: &Path) -> Option<PathBuf> {
    leads_to_within(p, 40)
}

fn leads_to_within(p: &Path, links: u32) -> Option<PathBuf> {
    use std::path::Component;
    let mut out = PathBuf::new();
    for c in std::path::absolute(p).ok()?.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => {
                out.pop();
            }
            c => {
                out.push(c);
                let Ok(m) = std::fs::symlink_metadata(&out) else { continue };
                if m.file_type().is_symlink() {
                    let link = std::fs::read_link(&out).ok()?;
                    out.pop();
                    out = leads_to_within(&out.join(link), links.checked_sub(1)?)?;
                }
            }
        }
    }
    Some(out)
}

/// Writes a whole file atomically.
pub fn write_atomic(target: &Path, f: impl FnOnce(&mut dyn Write) -> std::io::Result<()>) -> Result<()> {
    let mut a = AtomicFile::create(target)?;
    f(a.writer()).map_err(|e| a.error(e))?;
    a.commit()
}

/// Writes a file of a set without landing it, for writers that run in parallel: the file is
/// complete and lands with the set it is [added](OutputSet::add) to, or not at all.
pub fn stage(target: &Path, f: impl FnOnce(&mut dyn Write) -> std::io::Result<()>) -> Result<AtomicFile> {
    let mut a = AtomicFile::create(target)?;
    f(a.writer()).map_err(|e| a.error(e))?;
    a.finish_writing()?;
    Ok(a)
}

/// Several files that land together: each is written completely first (a full disk fails here,
/// before any target is touched); then each target is moved into place, the previous content
/// kept aside until all have moved; if a move fails, the moved ones are put back.
#[derive(Default)]
pub struct OutputSet {
    /// Declared before `dirs`: on drop the temporary files go first, so that the folders the
    /// set created are empty and are removed too.
    files: Vec<AtomicFile>,
    /// Each file's position in `files` by its resolved target (a synth dataroot has ~10⁵ files).
    index: std::collections::HashMap<PathBuf, usize>,
    /// Folders created for the set's files, kept only when the set lands.
    dirs: Vec<CreatedDir>,
    /// What to say once the set has landed ("wrote …"): said only when it is true.
    notes: Vec<String>,
}

impl OutputSet {
    pub fn new() -> Self {
        OutputSet::default()
    }

    /// Whether `path` is one of the set's targets.
    pub fn holds(&self, path: &Path) -> bool {
        match resolve(path) {
            Ok(Target::Direct(p) | Target::File(p)) => self.index.contains_key(&p),
            Err(_) => false,
        }
    }

    /// Refuses a second output to the same file: the later one would replace the earlier.
    fn check_distinct(&self, target: &Path) -> Result<()> {
        let resolved = resolve(target)?;
        let t = match &resolved {
            Target::Direct(p) | Target::File(p) => p,
        };
        if let Some(other) = self.index.get(t).map(|&i| &self.files[i]) {
            return Err(Error::file(
                target,
                format!(
                    "is also another output of this command ({}): give each output its own path",
                    other.shown.display()
                ),
            ));
        }
        Ok(())
    }

    /// Creates an output folder of the set (and its missing parents); a set that does not land
    /// removes the folders it created again, when empty.
    pub fn create_dir(&mut self, dir: &Path) -> Result<()> {
        self.dirs.push(create_output_dir(dir)?);
        Ok(())
    }

    /// Drops the files last first: a folder made for the first is removed once the later files
    /// in it are gone.
    fn discard_files(&mut self) {
        while self.files.pop().is_some() {}
        self.index.clear();
    }

    fn push(&mut self, a: AtomicFile) {
        self.index.insert(a.target.clone(), self.files.len());
        self.files.push(a);
    }

    /// A line for stderr once the set has landed.
    pub fn say(&mut self, note: String) {
        self.notes.push(note);
    }

    /// Adds a file already written through its own [`AtomicFile`] (a stream written while the
    /// work runs): it lands with the rest of the set.
    pub fn add(&mut self, mut a: AtomicFile) -> Result<()> {
        self.check_distinct(&a.shown)?;
        a.finish_writing()?;
        self.push(a);
        Ok(())
    }

    /// Adds a file written by `f`; an error discards the whole set.
    pub fn write(&mut self, target: &Path, f: impl FnOnce(&mut dyn Write) -> std::io::Result<()>) -> Result<()> {
        self.check_distinct(target)?;
        let mut a = AtomicFile::create(target)?;
        f(a.writer()).map_err(|e| a.error(e))?;
        a.finish_writing()?;
        self.push(a);
        Ok(())
    }

    /// Adds a file written by `f` to a path (the temporary file's), for writers that take
    /// paths; when `f` returns false it wrote nothing and the file is left out of the set.
    pub fn write_path<E: std::fmt::Display>(
        &mut self,
        target: &Path,
        f: impl FnOnce(&Path) -> std::result::Result<bool, E>,
    ) -> Result<bool> {
        self.check_distinct(target)?;
        let mut a = AtomicFile::create(target)?;
        let p = a.temp_path().to_owned();
        if !f(&p).map_err(|e| Error::file(target, e.to_string()))? {
            return Ok(false);
        }
        a.finish_writing()?;
        self.push(a);
        Ok(true)
    }

    /// Moves every file into place, or none.
    pub fn commit(mut self) -> Result<()> {
        // As for one file: an input read since the outputs were created is refused (all of them
        // are then dropped, none moved).
        for a in &self.files {
            if let Some(input) = std::fs::metadata(&a.target).ok().and_then(|m| input_at(&m)) {
                return Err(destroys_input(&a.shown, &input));
            }
        }
        // The previous content of each target, kept under a temporary name (a hard link).
        let mut backups: Vec<Option<PathBuf>> = Vec::new();
        let direct: Vec<bool> = self.files.iter().map(AtomicFile::is_direct).collect();
        let mut result = Ok(());
        for a in &self.files {
            if a.tmp.is_none() || !a.target.is_file() {
                backups.push(None);
                continue;
            }
            match create_temp(&a.shown, &a.target) {
                Ok((b, f, _)) => {
                    drop(f);
                    let linked = std::fs::remove_file(&b).and_then(|_| std::fs::hard_link(&a.target, &b));
                    match linked {
                        Ok(()) => backups.push(Some(b)),
                        Err(e) => {
                            discard(&b);
                            result = Err(Error::io(&a.shown, e));
                            break;
                        }
                    }
                }
                Err(e) => {
                    result = Err(e);
                    break;
                }
            }
        }
        let mut moved = 0;
        if result.is_ok() {
            for a in self.files.iter_mut() {
                if let Err(e) = a.rename_into_place() {
                    result = Err(e);
                    break;
                }
                moved += 1;
            }
        }
        if result.is_err() {
            // Put back what moved: the old content where there was one, nothing where there was none.
            for ((a, b), &direct) in self.files.iter().zip(&backups).zip(&direct).take(moved) {
                match b {
                    Some(b) => {
                        let _ = std::fs::rename(b, &a.target);
                    }
                    None if direct => {}
                    None => {
                        let _ = std::fs::remove_file(&a.target);
                    }
                }
            }
        }
        for b in backups.iter().flatten() {
            discard(b);
        }
        self.discard_files();
        if result.is_ok() {
            for d in self.dirs.drain(..) {
                d.keep();
            }
            for n in self.notes.drain(..) {
                eprintln!("{n}");
            }
        }
        result
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> =
            std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
        v.sort();
        v
    }

    /// The folders an output set creates go again unless it landed; what existed or holds a
    /// file stays.
    #[test]
    fn a_created_output_folder_goes_unless_kept() {
        let dir = tempfile::tempdir().unwrap();
        let nested = dir.path().join("a/b/c");
        drop(create_output_dir(&nested).unwrap());
        assert!(!dir.path().join("a").exists());
        create_output_dir(&nested).unwrap().keep();
        assert!(nested.is_dir());
        // Existing: never removed.
        drop(create_output_dir(&nested).unwrap());
        assert!(nested.is_dir());
        // A created folder that got a file stays, and so do its parents.
        let other = dir.path().join("x/y");
        let made = create_output_dir(&other).unwrap();
        std::fs::write(other.join("f"), b"1").unwrap();
        drop(made);
        assert!(other.join("f").is_file());
    }

    #[test]
    fn a_temporary_files_name_gives_its_process() {
        assert_eq!(temp_owner(".run.tmp-4242-17.rrd"), Some(4242));
        assert_eq!(temp_owner(".metrics_summary.tmp-7-0.json"), Some(7));
        assert_eq!(temp_owner(".x.tmp-7-0"), Some(7));
        for other in ["run.tmp-4242-17.rrd", ".run.tmp-42a-1.rrd", ".run.tmp-42-.rrd", "..tmp-1-1", ".a.tmp-1-1.b.c"] {
            assert_eq!(temp_owner(other), None, "{other}");
        }
    }

    /// Issue 28, class 10: the temporary files of a process that died without cleaning up (a
    /// SIGKILL) are removed by the next write into their folder; a live process's stay, and so
    /// does a file that only looks like one.
    #[test]
    fn the_next_write_reclaims_the_temporary_files_of_dead_processes() {
        let dir = tempfile::tempdir().unwrap();
        // A process that has ended: its id, now free (reuse within the test is improbable).
        let mut child = std::process::Command::new("true").spawn().unwrap();
        let dead = child.id();
        child.wait().unwrap();
        let stale = dir.path().join(format!(".run.tmp-{dead}-3.rrd"));
        let live = dir.path().join(format!(".run.tmp-{}-99.rrd", std::process::id()));
        let dir_like = dir.path().join(format!(".d.tmp-{dead}-1"));
        for p in [&stale, &live] {
            std::fs::write(p, b"x").unwrap();
        }
        std::fs::create_dir(&dir_like).unwrap();
        let out = dir.path().join("out.json");
        write_atomic(&out, |w| w.write_all(b"{}")).unwrap();
        assert!(!stale.exists() && live.exists() && dir_like.exists());
        assert_eq!(std::fs::read(&out).unwrap(), b"{}");
    }

    /// A file read after the output was opened (a recording's LIDAR sweeps) is not replaced:
    /// the commit refuses it, alone or in a set, and leaves no temporary file.
    #[test]
    fn an_input_read_after_the_output_was_opened_is_not_replaced() {
        let dir = tempfile::tempdir().unwrap();
        let sweep = dir.path().join("sweep.bin");
        std::fs::write(&sweep, b"points").unwrap();
        let mut a = AtomicFile::create(&sweep).unwrap();
        a.writer().write_all(b"recording").unwrap();
        crate::data::read::read_input(&sweep, crate::data::read::Kind::Binary).unwrap();
        let e = a.commit().unwrap_err().to_string();
        assert!(e.contains("is an input of this command"), "{e}");
        let image = dir.path().join("image.jpg");
        std::fs::write(&image, b"pixels").unwrap();
        let mut set = OutputSet::new();
        set.write(&image, |w| w.write_all(b"recording")).unwrap();
        crate::data::read::read_input(&image, crate::data::read::Kind::Binary).unwrap();
        assert!(set.commit().unwrap_err().to_string().contains("is an input of this command"));
        assert_eq!(std::fs::read(&sweep).unwrap(), b"points");
        assert_eq!(std::fs::read(&image).unwrap(), b"pixels");
        assert_eq!(names(dir.path()), vec!["image.jpg".to_string(), "sweep.bin".to_string()]);
    }

    #[test]
    fn file_appears_only_on_commit() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("out.json");
        let mut a = AtomicFile::create(&p).unwrap();
        a.writer().write_all(b"{}").unwrap();
        assert!(!p.exists());
        a.commit().unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"{}");
        assert_eq!(names(dir.path()), ["out.json"]);
    }

    #[test]
    fn dropped_file_leaves_old_content_and_no_temp() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("out.json");
        std::fs::write(&p, "old").unwrap();
        {
            let mut a = AtomicFile::create(&p).unwrap();
            a.writer().write_all(b"partial").unwrap();
        }
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "old");
        assert_eq!(names(dir.path()), ["out.json"]);
    }

    #[test]
    fn two_writers_of_one_path_get_their_own_temporary_files() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("out.txt");
        let mut a = AtomicFile::create(&p).unwrap();
        let mut b = AtomicFile::create(&p).unwrap();
        assert_ne!(a.temp_path(), b.temp_path());
        a.writer().write_all(b"first writer, a longer text").unwrap();
        b.writer().write_all(b"second").unwrap();
        a.commit().unwrap();
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "first writer, a longer text");
        b.commit().unwrap();
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "second");
        assert_eq!(names(dir.path()), ["out.txt"]);
    }

    #[test]
    fn symlinks_are_followed_and_directories_refused() {
        let dir = tempfile::tempdir().unwrap();
        let real = dir.path().join("real.txt");
        std::fs::write(&real, "old").unwrap();
        let link = dir.path().join("link.txt");
        std::os::unix::fs::symlink("real.txt", &link).unwrap();
        write_atomic(&link, |w| w.write_all(b"new")).unwrap();
        assert!(std::fs::symlink_metadata(&link).unwrap().file_type().is_symlink());
        assert_eq!(std::fs::read_to_string(&real).unwrap(), "new");
        let e = write_atomic(dir.path(), |w| w.write_all(b"x")).unwrap_err().to_string();
        assert!(e.contains("is a directory"), "{e}");
        assert_eq!(names(dir.path()), ["link.txt", "real.txt"]);
    }

    #[test]
    fn character_devices_are_written_in_place() {
        write_atomic(Path::new("/dev/null"), |w| w.write_all(b"discarded")).unwrap();
        assert!(std::fs::metadata("/dev/null").unwrap().file_type().is_char_device());
        // /dev/full fails like a full disk: the error names the device.
        let e = write_atomic(Path::new("/dev/full"), |w| w.write_all(b"x")).unwrap_err().to_string();
        assert!(e.starts_with("/dev/full: ") && e.contains("No space left"), "{e}");
    }

    #[test]
    fn a_set_lands_whole_or_not_at_all() {
        let dir = tempfile::tempdir().unwrap();
        let (a, b) = (dir.path().join("a.json"), dir.path().join("b.json"));
        std::fs::write(&a, "old a").unwrap();
        let mut set = OutputSet::new();
        set.write(&a, |w| w.write_all(b"new a")).unwrap();
        let e = set.write(&b, |_| Err(std::io::Error::from_raw_os_error(28))).unwrap_err().to_string();
        assert!(e.starts_with(&format!("{}: ", b.display())), "{e}");
        drop(set);
        assert_eq!(std::fs::read_to_string(&a).unwrap(), "old a");
        assert_eq!(names(dir.path()), ["a.json"]);
        // A rename that fails (the second target became a directory) puts the first back.
        std::fs::create_dir(&b).unwrap();
        std::fs::write(b.join("keep"), "").unwrap();
        let mut set = OutputSet::new();
        set.write(&a, |w| w.write_all(b"new a")).unwrap();
        let c = dir.path().join("c.json");
        set.write(&c, |w| w.write_all(b"new c")).unwrap();
        // Replace c's target by a non-empty directory after its temporary file was made.
        std::fs::create_dir(&c).unwrap();
        std::fs::write(c.join("keep"), "").unwrap();
        assert!(set.commit().is_err());
        assert_eq!(std::fs::read_to_string(&a).unwrap(), "old a");
        assert_eq!(names(dir.path()), ["a.json", "b.json", "c.json"]);
    }

    /// Issue 28, class 10: the folders made for a file or a set (an output path whose parents
    /// do not exist, `create_dir`) go again when it does not land, also when several of its
    /// files share the new folder; they stay when it lands.
    #[test]
    fn folders_made_for_outputs_go_unless_they_land() {
        let dir = tempfile::tempdir().unwrap();
        let new = dir.path().join("new/deeper");
        let e = write_atomic(&new.join("t.json"), |_| Err(std::io::Error::from_raw_os_error(28)));
        assert!(e.is_err());
        assert!(names(dir.path()).is_empty(), "{:?}", names(dir.path()));
        for fail in [true, false] {
            let mut set = OutputSet::new();
            set.write(&new.join("a.json"), |w| w.write_all(b"a")).unwrap();
            set.write(&new.join("b.json"), |w| w.write_all(b"b")).unwrap();
            set.create_dir(&dir.path().join("eo/x")).unwrap();
            set.write(&dir.path().join("eo/x/m.json"), |w| w.write_all(b"m")).unwrap();
            if fail {
                let e = set.write(&dir.path().join("c.json"), |_| Err(std::io::Error::from_raw_os_error(28)));
                assert!(e.is_err());
                drop(set);
                assert!(names(dir.path()).is_empty(), "{:?}", names(dir.path()));
            } else {
                set.commit().unwrap();
                assert_eq!(names(dir.path()), ["eo", "new"]);
                assert_eq!(names(&new), ["a.json", "b.json"]);
                assert_eq!(names(&dir.path().join("eo/x")), ["m.json"]);
            }
        }
    }

    /// Issue 28, class 4: a folder where none can be made (under /proc, which root's
    /// permission check passes) is found before the work; the check leaves nothing behind.
    #[test]
    fn an_output_folder_where_none_can_be_made_is_found_before_the_work() {
        let dir = tempfile::tempdir().unwrap();
        check_output_dir("--eval-out", &dir.path().join("a/b")).unwrap();
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
        if Path::new("/proc/self").exists() {
            let e = check_output_dir("--eval-out", Path::new("/proc/cbmot-o")).unwrap_err().to_string();
            assert!(e.starts_with("--eval-out /proc/cbmot-o: no folder can be made in /proc ("), "{e}");
        }
    }
}
