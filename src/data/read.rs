//! Every input file of cbmot is read through here: with a size bound (a regular file is checked
//! by its length before reading, a pipe or device is read up to the bound and refused past it),
//! refused at its first bytes when it cannot be what is expected (JSON that does not start with
//! `{` or `[`, text with NUL bytes), a UTF-8 byte order mark skipped, and noted as an input so
//! that no output of the same command replaces it ([`super::atomic`]).

use std::io::Read;
use std::path::Path;

use super::error::{Error, Result};

/// The default bound on one input file: 4 GiB (nuScenes' largest table is about 0.6 GB).
pub const DEFAULT_MAX_BYTES: u64 = 4 << 30;

/// The bound in force: `CBMOT_MAX_INPUT_BYTES` or [`DEFAULT_MAX_BYTES`].
pub fn max_bytes() -> u64 {
    std::env::var("CBMOT_MAX_INPUT_BYTES").ok().and_then(|v| v.parse().ok()).unwrap_or(DEFAULT_MAX_BYTES)
}

/// What a file is expected to hold.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// A JSON object or array.
    Json,
    /// UTF-8 text (KITTI and MOTChallenge files).
    Text,
    /// Bytes of any value (protobuf files): no first-bytes check, no byte order mark.
    Binary,
}

const BOM: &[u8] = b"\xEF\xBB\xBF";
/// How much is read before the first-bytes check.
const HEAD: usize = 4096;

fn too_big(path: &Path, limit: u64, what: &str) -> Error {
    Error::file(
        path,
        format!("{what} more than the input limit of {limit} bytes (set CBMOT_MAX_INPUT_BYTES to raise it)"),
    )
}

fn describe(bytes: &[u8]) -> String {
    let head: Vec<String> = bytes.iter().take(8).map(|b| format!("{b:02x}")).collect();
    format!("bytes {}", head.join(" "))
}

/// The first-bytes check: None when the head is acceptable so far.
fn check_head(path: &Path, head: &[u8], kind: Kind, complete: bool) -> Result<()> {
    match kind {
        Kind::Json => match head.iter().find(|b| !b.is_ascii_whitespace()) {
            Some(b'{') | Some(b'[') => Ok(()),
            Some(_) => {
                let k = head.iter().position(|b| !b.is_ascii_whitespace()).unwrap_or(0);
                let shown = match std::str::from_utf8(&head[k..(k + 16).min(head.len())]) {
                    Ok(s) if s.chars().all(|c| !c.is_control()) => format!("{s:?}"),
                    _ => describe(&head[k..]),
                };
                Err(Error::file(path, format!("not a JSON file: expected `{{` or `[` at its start, found {shown}")))
            }
            None if complete => Err(Error::file(path, "is empty, expected a JSON object")),
            None => Ok(()),
        },
        Kind::Text => match head.iter().position(|&b| b == 0) {
            Some(k) => Err(Error::file(path, format!("not a text file: byte {k} is a NUL byte"))),
            None => Ok(()),
        },
        Kind::Binary => Ok(()),
    }
}

/// Whether `s` names one entry of a folder: not empty, no separator, not `.` or `..`. A name
/// that becomes a path component (a version, a detector) must not leave its root (issue 28).
pub fn is_one_component(s: &str) -> bool {
    !s.is_empty() && s != "." && s != ".." && !s.contains(['/', '\\', '\0'])
}

/// Reads a whole input file within the bound. The UTF-8 byte order mark, if any, is dropped.
pub fn read_input(path: &Path, kind: Kind) -> Result<Vec<u8>> {
    read_bounded(path, kind, max_bytes())
}

/// [`read_input`] with an explicit bound.
pub fn read_bounded(path: &Path, kind: Kind, limit: u64) -> Result<Vec<u8>> {
    // Opening a named pipe waits for a writer: say so, or it looks like a hang (issue 28,
    // class 5). The wait can succeed, so there is no time-out; Ctrl-C stops it.
    if std::fs::metadata(path).is_ok_and(|m| std::os::unix::fs::FileTypeExt::is_fifo(&m.file_type())) {
        crate::notes::say_once(&format!(
            "{}: a named pipe: waiting for a program to write into it (Ctrl-C stops)",
            path.display()
        ));
    }
    let mut f = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let meta = f.metadata().map_err(|e| Error::io(path, e))?;
    if meta.is_dir() {
        return Err(Error::file(path, "is a directory, expected a file"));
    }
    let regular = meta.file_type().is_file();
    if regular && meta.len() > limit {
        return Err(too_big(path, limit, &format!("is {} bytes,", meta.len())));
    }
    super::atomic::note_input(path, &meta);
    // The head first: a file that cannot be what is expected is refused before the rest is read.
    let mut buf = Vec::with_capacity(HEAD);
    let mut chunk = vec![0u8; HEAD];
    loop {
        let n = match f.read(&mut chunk) {
            Ok(n) => n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(Error::io(path, e)),
        };
        if n == 0 {
            break;
        }
        if buf.len() as u64 + n as u64 > limit {
            return Err(too_big(path, limit, "holds"));
        }
        buf.extend_from_slice(&chunk[..n]);
        if buf.len() >= HEAD {
            let b = if kind == Kind::Binary { &buf[..] } else { buf.strip_prefix(BOM).unwrap_or(&buf) };
            check_head(path, b, kind, false)?;
            if regular {
                buf.reserve((meta.len() as usize).saturating_sub(buf.len()));
            }
            // The rest in one go, still bounded.
            let rest = limit - buf.len() as u64;
            let mut taken = (&mut f).take(rest + 1);
            taken.read_to_end(&mut buf).map_err(|e| Error::io(path, e))?;
            if buf.len() as u64 > limit {
                return Err(too_big(path, limit, "holds"));
            }
            break;
        }
    }
    let b = if kind == Kind::Binary { &buf[..] } else { buf.strip_prefix(BOM).unwrap_or(&buf) };
    check_head(path, b, kind, true)?;
    if kind != Kind::Binary && buf.starts_with(BOM) {
        buf.drain(..BOM.len());
    }
    Ok(buf)
}

/// Reads a whole UTF-8 text input within the bound.
pub fn read_text(path: &Path) -> Result<String> {
    let bytes = read_input(path, Kind::Text)?;
    String::from_utf8(bytes).map_err(|e| {
        let at = e.utf8_error().valid_up_to();
        Error::file(path, format!("not UTF-8 text: invalid byte at offset {at}"))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn json_is_refused_at_its_first_bytes() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("x.json");
        std::fs::write(&p, b"  hello").unwrap();
        let e = read_input(&p, Kind::Json).unwrap_err().to_string();
        assert!(e.contains("not a JSON file") && e.contains("\"hello\""), "{e}");
        std::fs::write(&p, b"\xEF\xBB\xBF{\"a\": 1}").unwrap();
        assert_eq!(read_input(&p, Kind::Json).unwrap(), b"{\"a\": 1}");
        std::fs::write(&p, b"   ").unwrap();
        assert!(read_input(&p, Kind::Json).unwrap_err().to_string().contains("is empty"));
        // /dev/zero: refused after its first 4 KiB, not read to the end of memory.
        let e = read_input(Path::new("/dev/zero"), Kind::Json).unwrap_err().to_string();
        assert!(e.contains("not a JSON file") && e.contains("bytes 00 00"), "{e}");
        let e = read_input(Path::new("/dev/zero"), Kind::Text).unwrap_err().to_string();
        assert!(e.contains("NUL byte"), "{e}");
    }

    #[test]
    fn sizes_are_bounded() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("x.json");
        std::fs::write(&p, format!("[{}]", "1,".repeat(5000) + "1")).unwrap();
        let e = read_bounded(&p, Kind::Json, 1000).unwrap_err().to_string();
        assert!(e.contains("is 10003 bytes, more than the input limit of 1000 bytes"), "{e}");
        assert_eq!(read_bounded(&p, Kind::Json, 10003).unwrap().len(), 10003);
        // A device without end: read up to the bound, then refused.
        let e = read_bounded(Path::new("/dev/urandom"), Kind::Text, 100_000).unwrap_err().to_string();
        assert!(e.contains("NUL byte") || e.contains("holds more than"), "{e}");
        let e = read_bounded(Path::new("/dev/zero"), Kind::Json, 10).unwrap_err().to_string();
        assert!(e.contains("holds more than the input limit of 10 bytes"), "{e}");
        let e = read_input(dir.path(), Kind::Json).unwrap_err().to_string();
        assert!(e.contains("is a directory"), "{e}");
    }
}
