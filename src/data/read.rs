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

/// The bound in force: `CBMOT_MAX_INPUT_BYTES` or [`DEFAULT_MAX_BYTES`]. A value that is no
/// whole number is an error, not the default (issue 28, class 2: `abc` was ignored).
pub fn max_bytes() -> Result<u64> {
    match std::env::var("CBMOT_MAX_INPUT_BYTES") {
        Err(std::env::VarError::NotPresent) => Ok(DEFAULT_MAX_BYTES),
        Ok(v) if v.trim().parse::<u64>().is_ok() => Ok(v.trim().parse().expect("checked")),
        Ok(v) => Err(Error::file(
            Path::new("CBMOT_MAX_INPUT_BYTES"),
            format!("{v:?} is not a whole number of bytes (0..={})", u64::MAX),
        )),
        Err(_) => Err(Error::file(Path::new("CBMOT_MAX_INPUT_BYTES"), "is not valid UTF-8")),
    }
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
    read_bounded(path, kind, max_bytes()?)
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

/// Parses a JSON input, and refuses an object that names a key twice (issue 28, class 2: a box
/// field took the last value, a score map the first, a split file the last, and the files'
/// own writers, Python's `json.load` among them, give no warning). The typed parse comes
/// first, so its message (a field's type) wins on a file that has both faults.
pub fn parse_json<'a, T: serde::Deserialize<'a>>(path: &Path, bytes: &'a [u8]) -> Result<T> {
    let v = serde_json::from_slice(bytes).map_err(|e| typed_error::<T>(path, bytes, e))?;
    unique_keys(path, bytes)?;
    Ok(v)
}

/// A typed parse's error, with where in the document it is when the value (not the syntax) is
/// wrong (issue 28, class 9: a string timestamp in a table named only line and column). The
/// path comes from a second parse that tracks it, on this error path only.
fn typed_error<'a, T: serde::Deserialize<'a>>(path: &Path, bytes: &'a [u8], e: serde_json::Error) -> Error {
    let plain = Error::json(path, e);
    let Error::Json { line, column, msg, .. } = &plain else { return plain };
    let mut de = serde_json::Deserializer::from_slice(bytes);
    let Err(traced) = serde_path_to_error::deserialize::<_, T>(&mut de) else { return plain };
    if traced.inner().classify() != serde_json::error::Category::Data {
        return plain;
    }
    match where_in(traced.path()) {
        Some(at) => Error::Json { path: path.to_owned(), line: *line, column: *column, msg: format!("{at}: {msg}") },
        None => plain,
    }
}

/// A value's place as the other messages say it: `record N` of a table (1-based), then the
/// field's path (`record 3, field `num_lidar_pts``, `field `results.tok[2].tracking_score``).
fn where_in(p: &serde_path_to_error::Path) -> Option<String> {
    use serde_path_to_error::Segment;
    let mut segs = p.iter().peekable();
    let record = match segs.peek() {
        Some(Segment::Seq { index }) => {
            let i = *index;
            segs.next();
            Some(i + 1)
        }
        _ => None,
    };
    let mut field = String::new();
    for s in segs {
        match s {
            Segment::Seq { index } => field.push_str(&format!("[{index}]")),
            Segment::Map { key } | Segment::Enum { variant: key } => {
                if !field.is_empty() {
                    field.push('.');
                }
                field.push_str(key);
            }
            Segment::Unknown => field.push_str(".?"),
        }
    }
    match (record, field.is_empty()) {
        (None, true) => None,
        (Some(r), true) => Some(format!("record {r}")),
        (None, false) => Some(format!("field `{field}`")),
        (Some(r), false) => Some(format!("record {r}, field `{field}`")),
    }
}

/// Refuses a JSON object that names a key twice, at its position. The bytes are valid JSON
/// (the typed parse ran first), so one scan of its structure does: strings found with memchr,
/// numbers and literals skipped unparsed (a serde pass over every value added a third to the
/// 150-scene evaluation). Keys compare as decoded: `"a"` and `"\u0061"` are one key.
pub fn unique_keys(path: &Path, bytes: &[u8]) -> Result<()> {
    match duplicate_key(bytes) {
        None => Ok(()),
        Some((at, key)) => {
            let line = 1 + memchr::memchr_iter(b'\n', &bytes[..at]).count();
            let column = at - bytes[..at].iter().rposition(|&b| b == b'\n').map_or(0, |k| k + 1) + 1;
            Err(Error::Json { path: path.to_owned(), line, column, msg: super::error::key_twice(&key) })
        }
    }
}

/// An object being scanned: its keys so far, a list while short, a set past 32 keys (a
/// results file's tokens, a split file).
#[derive(Default)]
struct Object<'a> {
    few: Vec<std::borrow::Cow<'a, [u8]>>,
    many: std::collections::HashSet<std::borrow::Cow<'a, [u8]>>,
}

impl<'a> Object<'a> {
    /// Adds a key; false when it was there.
    fn insert(&mut self, k: std::borrow::Cow<'a, [u8]>) -> bool {
        if self.many.is_empty() && self.few.len() < 32 {
            if self.few.contains(&k) {
                return false;
            }
            self.few.push(k);
            return true;
        }
        if self.many.is_empty() {
            self.many.extend(self.few.drain(..));
        }
        self.many.insert(k)
    }
}

/// The first key given twice in one object of valid JSON: its offset and the key. In valid
/// JSON a string is a key when a `:` follows it, and only `{`, `}` and strings matter: the
/// scan jumps from one to the next (memchr3), over numbers and arrays.
fn duplicate_key(bytes: &[u8]) -> Option<(usize, String)> {
    let mut objects: Vec<Object> = Vec::new();
    let mut i = 0;
    while let Some(k) = memchr::memchr3(b'"', b'{', b'}', &bytes[i..]) {
        let start = i + k;
        i = start + 1;
        match bytes[start] {
            b'{' => objects.push(Object::default()),
            b'}' => {
                objects.pop();
            }
            _ => {
                // To the closing quote, past escapes.
                let mut escaped = false;
                loop {
                    i += memchr::memchr2(b'"', b'\\', &bytes[i..])?;
                    if bytes[i] == b'\\' {
                        escaped = true;
                        i += 2;
                        continue;
                    }
                    break;
                }
                let end = i;
                i += 1;
                let colon = bytes[i..].iter().find(|b| !b.is_ascii_whitespace()) == Some(&b':');
                let Some(o) = objects.last_mut().filter(|_| colon) else { continue };
                let key = match escaped {
                    false => std::borrow::Cow::Borrowed(&bytes[start + 1..end]),
                    true => {
                        let s: String = serde_json::from_slice(&bytes[start..=end]).ok()?;
                        std::borrow::Cow::Owned(s.into_bytes())
                    }
                };
                if !o.insert(key.clone()) {
                    return Some((start, String::from_utf8_lossy(&key).into_owned()));
                }
            }
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Issue 28, class 2: a key twice in one object is found wherever the object is, and
    /// nothing else looks like one (a value equal to a key, one key in two objects, braces and
    /// quotes inside strings).
    #[test]
    fn a_key_given_twice_in_one_object_is_found() {
        let dup = |s: &str| duplicate_key(s.as_bytes());
        for ok in [
            r#"{"a": "a", "b": {"a": 1}, "c": [{"a": 1}, {"a": 2}]}"#,
            r#"{"a": "{\"a\": 1}", "b": "}", "c": "\\", "d": "\"a\":"}"#,
            r#"[{"a": 1}, {"a": 2}, "a", 1e5, null]"#,
            r#"{"x": {"a": 1}, "a": 2}"#,
        ] {
            serde_json::from_str::<serde_json::Value>(ok).expect(ok);
            assert_eq!(dup(ok), None, "{ok}");
        }
        let at = |s: &str, k: &str| (s.rfind(&format!("\"{k}\"")).unwrap(), k.to_string());
        let s = r#"{"a": 1, "b": {"c": [1, {"d": 1, "d" : 2}]}}"#;
        assert_eq!(dup(s), Some(at(s, "d")));
        let s = r#"{"a": 1, "\u0061": 2}"#;
        assert_eq!(dup(s), Some((9, "a".to_string())));
        // Past 32 keys the set takes over.
        let keys: Vec<String> = (0..100).map(|i| format!("\"k{i}\": {i}")).collect();
        let s = format!("{{{}, \"k7\": 0}}", keys.join(", "));
        assert_eq!(dup(&s), Some(at(&s, "k7")));
        // The error names the file, line and column, and the key.
        let e = unique_keys(Path::new("t.json"), b"{\n \"a\": 1,\n \"a\": 2}").unwrap_err().to_string();
        assert!(e.starts_with("t.json:3:2: ") && e.contains("the key \"a\" is given twice"), "{e}");
    }

    /// Issue 28, class 9: a value of the wrong type is named by its record and field, as well
    /// as its line and column; a syntax error keeps the plain message.
    #[test]
    fn a_wrong_value_names_its_record_and_field() {
        #[derive(Debug, serde::Deserialize)]
        #[allow(dead_code)]
        struct Rec<'a> {
            #[serde(borrow)]
            token: std::borrow::Cow<'a, str>,
            n: i64,
            xs: Vec<[f64; 2]>,
        }
        let p = Path::new("t.json");
        let e = |s: &'static str| parse_json::<Vec<Rec>>(p, s.as_bytes()).unwrap_err().to_string();
        let table = r#"[{"token": "a", "n": 1, "xs": []}, {"token": "b", "n": 3.5, "xs": []}]"#;
        assert_eq!(
            e(table),
            "t.json:1:58: malformed JSON: record 2, field `n`: invalid type: floating point `3.5`, expected i64"
        );
        let nested = r#"[{"token": "a", "n": 1, "xs": [[1, 2], [1, "x"]]}]"#;
        assert!(e(nested).contains(": record 1, field `xs[1][1]`: invalid type: string"), "{}", e(nested));
        let missing = r#"[{"token": "a", "n": 1, "xs": []}, {"token": "b"}]"#;
        assert!(e(missing).contains(": record 2: missing field `n`"), "{}", e(missing));
        let map = parse_json::<std::collections::HashMap<String, Vec<u32>>>(p, br#"{"s": [1, -2]}"#);
        assert!(map.unwrap_err().to_string().contains(": field `s[1]`: invalid value"));
        assert_eq!(e(r#"[{"token": "a", "n": 1,"#), "t.json:1:23: malformed JSON: EOF while parsing a value");
    }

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
