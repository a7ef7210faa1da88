//! Tracking results as the evaluation reads them: the devkit's field rules and sample coverage,
//! from a file or straight from the tracker.

use std::collections::HashMap;
use std::path::Path;

use serde_json::Value;

use super::nuscenes::{EvalBox, Interner, Predictions, MAX_BOXES_PER_SAMPLE};
use crate::data::error::{record, Error, Result};
use crate::data::nuscenes::{GroundTruth, PREDEFINED_SPLITS};
use crate::data::results::{parse_results, RawRecord, RawResults};
use crate::detections::{Class, Frame};
use crate::tracker::OutputBox;

/// Rewrites the bare tokens `NaN`, `Infinity` and `-Infinity` (Python's json) outside strings to
/// `null`, `"Infinity"` and `"-Infinity"`, so that serde_json can read devkit-made files and
/// infinities stay distinct from NaN ([`crate::data::results::PyNum`]). Returns None when there
/// are none.
pub fn python_json_to_strict(bytes: &[u8]) -> Option<Vec<u8>> {
    // Jumps between the bytes that matter with memchr (the byte loop was 9 % of the CPU of a
    // 150-scene evaluation): outside strings a quote, `N` or `I`; inside, a quote or backslash.
    let mut out: Option<Vec<u8>> = None;
    let (mut i, mut last) = (0usize, 0usize);
    while let Some(k) = memchr::memchr3(b'"', b'N', b'I', &bytes[i..]) {
        i += k;
        match bytes[i] {
            b'"' => {
                i += 1;
                // To the string's closing quote, escapes skipped.
                loop {
                    // An escape may end the file: `get` past its end finds nothing.
                    let Some(k) = bytes.get(i..).and_then(|r| memchr::memchr2(b'"', b'\\', r)) else {
                        i = bytes.len();
                        break;
                    };
                    i += k;
                    if bytes[i] == b'\\' {
                        i += 2;
                        continue;
                    }
                    i += 1;
                    break;
                }
                if i >= bytes.len() {
                    break;
                }
            }
            c => {
                let (at, n, with): (usize, usize, &[u8]) = if c == b'N' && bytes[i..].starts_with(b"NaN") {
                    (i, 3, b"null")
                } else if c == b'I' && bytes[i..].starts_with(b"Infinity") {
                    if i > 0 && bytes[i - 1] == b'-' {
                        (i - 1, 9, b"\"-Infinity\"")
                    } else {
                        (i, 8, b"\"Infinity\"")
                    }
                } else {
                    i += 1;
                    continue;
                };
                let o = out.get_or_insert_with(|| Vec::with_capacity(bytes.len() + 64));
                o.extend_from_slice(&bytes[last..at]);
                o.extend_from_slice(with);
                i = at + n;
                last = i;
            }
        }
    }
    out.map(|mut o| {
        o.extend_from_slice(&bytes[last..]);
        o
    })
}

fn infinity(x: f64) -> &'static str {
    if x > 0.0 {
        "Infinity"
    } else {
        "-Infinity"
    }
}

/// How strictly sample coverage is checked.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Coverage {
    /// Missing samples become empty and extra samples are ignored, with warnings.
    pub lenient: bool,
}

/// Tracking results read for evaluation.
pub struct EvalInput {
    pub predictions: Predictions,
    pub meta: Value,
    pub warnings: Vec<String>,
}

fn first_tokens<'a>(it: impl Iterator<Item = &'a str>) -> String {
    let v: Vec<&str> = it.take(3).collect();
    v.join(", ")
}

fn id_key(v: &Value) -> Option<(String, String)> {
    match v {
        Value::String(s) => Some((format!("s{s}"), s.clone())),
        Value::Number(n) => Some((format!("n{n}"), n.to_string())),
        Value::Bool(b) => Some((format!("b{b}"), b.to_string())),
        _ => None,
    }
}

fn eval_box(path: &Path, token: &str, i: usize, r: &RawRecord, ids: &mut Interner) -> Result<EvalBox> {
    let loc = || record(token, i);
    let list = |name: &str, v: &Option<crate::data::results::NumList>, n: usize, nan_ok: bool| -> Result<[f64; 4]> {
        let v = v.as_ref().ok_or_else(|| Error::field(path, loc(), name, "missing"))?;
        if v.len != n {
            return Err(Error::field(path, loc(), name, format!("expected {n} numbers, found {}", v.len)));
        }
        if !nan_ok && v.vals[..n].iter().any(|x| x.is_nan()) {
            return Err(Error::field(path, loc(), name, "NaN is not allowed here"));
        }
        if let Some(x) = v.vals[..n].iter().find(|x| x.is_infinite()) {
            return Err(Error::field(path, loc(), name, format!("{} is not allowed", infinity(*x))));
        }
        if let Some(x) = v.vals[..n].iter().find(|x| x.abs() > crate::data::results::MAX_ABS) {
            return Err(Error::field(
                path,
                loc(),
                name,
                format!("{x:e} is outside ±{:e}", crate::data::results::MAX_ABS),
            ));
        }
        Ok(v.vals)
    };
    let t = list("translation", &r.translation, 3, false)?;
    let s = list("size", &r.size, 3, false)?;
    let q = list("rotation", &r.rotation, 4, false)?;
    let v = list("velocity", &r.velocity, 2, true)?;
    let name = r.tracking_name.as_deref().ok_or_else(|| Error::field(path, loc(), "tracking_name", "missing"))?;
    let class = Class::from_name(name)
        .filter(|c| c.is_tracking())
        .ok_or_else(|| Error::field(path, loc(), "tracking_name", Class::not_tracking(name)))?;
    let score = r.tracking_score.unwrap_or(-1.0);
    if score.is_nan() {
        return Err(Error::field(path, loc(), "tracking_score", "NaN is not allowed"));
    }
    if score.is_infinite() {
        return Err(Error::field(path, loc(), "tracking_score", format!("{} is not allowed", infinity(score))));
    }
    let idv = r.tracking_id.as_ref().ok_or_else(|| Error::field(path, loc(), "tracking_id", "missing"))?;
    let (key, disp) = id_key(idv).ok_or_else(|| {
        Error::field(path, loc(), "tracking_id", format!("expected a string or a number, found {idv}"))
    })?;
    let num_pts = match r.extra.iter().find(|(k, _)| k == "num_pts") {
        None => -1,
        Some((_, Value::Number(n))) => n.as_i64().or_else(|| n.as_f64().map(|f| f as i64)).unwrap_or(-1),
        Some((_, other)) => {
            return Err(Error::field(path, loc(), "num_pts", format!("expected a number, found {other}")))
        }
    };
    Ok(EvalBox {
        class,
        id: ids.id(&key, &disp),
        translation: [t[0], t[1], t[2]],
        size: [s[0], s[1], s[2]],
        rotation: q,
        velocity: [v[0], v[1]],
        score,
        num_pts,
        source: Some(i as u32),
    })
}

/// Reads tracking results for the GT's samples, with the devkit's rules (spec §2.3).
pub fn read_tracking_results(path: &Path, gt: &GroundTruth, split: &str, cov: Coverage) -> Result<EvalInput> {
    let raw = parse_tracking_file(path)?;
    validate_tracking_results(path, raw, gt, split, cov)
}

/// Parses a tracking-results file, Python's NaN tokens included (no validation yet).
pub fn parse_tracking_file(path: &Path) -> Result<RawResults> {
    let bytes = crate::data::read::read_input(path, crate::data::read::Kind::Json)?;
    let strict = python_json_to_strict(&bytes);
    parse_results(path, strict.as_deref().unwrap_or(&bytes))
}

/// Checks parsed tracking results against the GT's samples (coverage, fields, box limits).
pub fn validate_tracking_results(
    path: &Path,
    raw: RawResults,
    gt: &GroundTruth,
    split: &str,
    cov: Coverage,
) -> Result<EvalInput> {
    let meta = raw.meta.ok_or_else(|| Error::file(path, "missing top-level field `meta`"))?;
    let predefined = PREDEFINED_SPLITS.iter().any(|(n, _)| *n == split);
    let pos: HashMap<&str, usize> = gt.samples.iter().enumerate().map(|(i, s)| (s.token.as_str(), i)).collect();
    let mut warnings = Vec::new();
    let extra: Vec<&str> = raw.results.iter().map(|(t, _)| t.as_str()).filter(|t| !pos.contains_key(t)).collect();
    if !extra.is_empty() && predefined && !cov.lenient {
        let (tokens, are) = if extra.len() == 1 { ("token", "is") } else { ("tokens", "are") };
        return Err(Error::file(path, format!(
            "{} sample {tokens} {are} not in split {split:?} (first: {}); the devkit requires the results to cover exactly the split (--lenient ignores them)",
            extra.len(),
            first_tokens(extra.iter().copied())
        )));
    }
    if !extra.is_empty() && predefined {
        let tokens = if extra.len() == 1 { "token that is" } else { "tokens that are" };
        warnings.push(format!("ignored {} sample {tokens} not in split {split:?}", extra.len()));
    }
    let mut ids = Interner::default();
    let mut samples: Vec<Option<Vec<EvalBox>>> = vec![None; gt.samples.len()];
    for (token, records) in &raw.results {
        let Some(&k) = pos.get(token.as_str()) else { continue };
        if records.len() > MAX_BOXES_PER_SAMPLE {
            return Err(Error::file(
                path,
                format!("sample {token} has {} boxes, more than the {MAX_BOXES_PER_SAMPLE} allowed", records.len()),
            ));
        }
        samples[k] = Some(
            records.iter().enumerate().map(|(i, r)| eval_box(path, token, i, r, &mut ids)).collect::<Result<_>>()?,
        );
    }
    let missing: Vec<&str> =
        gt.samples.iter().zip(&samples).filter(|(_, s)| s.is_none()).map(|(g, _)| g.token.as_str()).collect();
    if !missing.is_empty() {
        if !cov.lenient {
            return Err(Error::file(
                path,
                format!(
                    "{} of the {} samples of split {split:?} have no entry (first: {}); --lenient treats them as empty",
                    missing.len(),
                    gt.samples.len(),
                    first_tokens(missing.iter().copied())
                ),
            ));
        }
        warnings.push(format!("{} samples of split {split:?} have no entry and count as empty", missing.len()));
    }
    let samples: Vec<Vec<EvalBox>> = samples.into_iter().map(Option::unwrap_or_default).collect();
    if samples.iter().all(|s| s.is_empty()) {
        warnings.push(
            "the results hold no box at all (the devkit crashes here; every class with GT gets its worst values)"
                .into(),
        );
    }
    Ok(EvalInput { predictions: Predictions { samples, ids: ids.names }, meta, warnings })
}

/// Predictions straight from the tracker (`cbmot track --eval`), as the written file would give.
pub fn from_tracker(gt: &GroundTruth, frames: &[Frame], outputs: &[Vec<OutputBox>]) -> Result<Predictions> {
    let pos: HashMap<&str, usize> = frames.iter().enumerate().map(|(i, f)| (f.token.as_str(), i)).collect();
    // Tracker ids are small integers (they restart in every scene): interned through a table
    // rather than as strings, with the same result as reading the written file.
    let mut table: Vec<u32> = Vec::new();
    let mut names: Vec<String> = Vec::new();
    let mut samples = Vec::with_capacity(gt.samples.len());
    for s in &gt.samples {
        let k = *pos.get(s.token.as_str()).ok_or_else(|| {
            Error::file(Path::new("<tracker output>"), format!("GT sample {} was not tracked", s.token))
        })?;
        samples.push(
            outputs[k]
                .iter()
                .enumerate()
                .map(|(i, b)| {
                    let t = b.id as usize;
                    if t >= table.len() {
                        table.resize(t + 1, u32::MAX);
                    }
                    if table[t] == u32::MAX {
                        table[t] = names.len() as u32;
                        names.push(b.id.to_string());
                    }
                    EvalBox {
                        class: b.class,
                        id: table[t],
                        translation: b.geom.translation,
                        size: b.geom.size,
                        rotation: b.geom.rotation,
                        velocity: b.geom.velocity,
                        score: b.score,
                        num_pts: -1,
                        source: Some(i as u32),
                    }
                })
                .collect(),
        );
    }
    Ok(Predictions { samples, ids: names })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The byte-by-byte loop this module had before the memchr version: the reference the
    /// property test compares with.
    fn byte_loop(bytes: &[u8]) -> Option<Vec<u8>> {
        let mut out: Option<Vec<u8>> = None;
        let (mut i, mut in_str, mut last) = (0usize, false, 0usize);
        while i < bytes.len() {
            let c = bytes[i];
            if in_str {
                if c == b'\\' {
                    i += 2;
                    continue;
                }
                if c == b'"' {
                    in_str = false;
                }
                i += 1;
                continue;
            }
            if c == b'"' {
                in_str = true;
                i += 1;
                continue;
            }
            let tok: Option<(usize, &[u8])> = if bytes[i..].starts_with(b"NaN") {
                Some((3, b"null"))
            } else if bytes[i..].starts_with(b"Infinity") {
                Some((8, b"\"Infinity\""))
            } else if bytes[i..].starts_with(b"-Infinity") {
                Some((9, b"\"-Infinity\""))
            } else {
                None
            };
            if let Some((n, with)) = tok {
                let o = out.get_or_insert_with(|| Vec::with_capacity(bytes.len() + 64));
                o.extend_from_slice(&bytes[last..i]);
                o.extend_from_slice(with);
                i += n;
                last = i;
                continue;
            }
            i += 1;
        }
        out.map(|mut o| {
            o.extend_from_slice(&bytes[last..]);
            o
        })
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig { cases: 2000, ..Default::default() })]
        /// The memchr version rewrites exactly what the byte loop did, on text made of the
        /// tokens, quotes, escapes and digits that matter.
        #[test]
        fn the_memchr_rewrite_is_the_byte_loop(parts in proptest::collection::vec(
            proptest::sample::select(vec!["NaN", "Infinity", "-Infinity", "-", "\"", "\\", "\\\"", "N", "I", "a", "1", ", ", "[", "]", "{", "}", ":"]), 0..40)) {
            let s: String = parts.concat();
            proptest::prop_assert_eq!(python_json_to_strict(s.as_bytes()), byte_loop(s.as_bytes()), "{}", s);
        }
    }

    #[test]
    fn python_tokens_become_null_outside_strings() {
        let s = br#"{"a": NaN, "b": [Infinity, -Infinity], "c": "NaN inside", "d": "esc \" NaN"}"#;
        let o = String::from_utf8(python_json_to_strict(s).unwrap()).unwrap();
        assert_eq!(o, r#"{"a": null, "b": ["Infinity", "-Infinity"], "c": "NaN inside", "d": "esc \" NaN"}"#);
        assert!(python_json_to_strict(br#"{"a": 1}"#).is_none());
        // An escape at the very end (the property test's first find: the memchr version read
        // past the end there).
        assert!(python_json_to_strict(b"\"\"\"\\").is_none());
        assert_eq!(python_json_to_strict(b"[-Infinity]").unwrap(), b"[\"-Infinity\"]");
    }
}
