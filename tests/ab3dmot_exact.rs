//! `cbmot track --kitti ROOT --preset ab3dmot` against AB3DMOT's own tracker (its main.py with
//! ego-motion compensation off, run by scripts/ab3dmot_reference.py on the KITTI val split):
//! row by row, every sequence, the three classes. A row agrees when frame and class are equal,
//! the 7 box values h w l x y z ry and the score agree on the 1e-3 grid (ry modulo 2π: AB3DMOT
//! writes a birth's ry as the detector gave it, up to 3.1416, cbmot in [−π, π)), and the track
//! IDs map one-to-one within a sequence and class. The golden keeps a digest of each row's
//! values, not the values: they are the licensed detections'. Runs on the licensed data
//! (CBMOT_SHARED_DATA).

// 3.1416 below is an angle as AB3DMOT writes it (6 decimals of a detection's ry), not π.
#![allow(clippy::approx_constant)]

mod common;

use std::collections::HashMap;
use std::f64::consts::PI;
use std::path::Path;
use std::process::Command;

/// A cbmot result row: frame, id, class, h w l x y z ry, score.
#[derive(Clone, Debug)]
struct Row {
    frame: u32,
    id: i64,
    class: String,
    boxv: [f64; 7],
    score: f64,
}

/// A golden row: AB3DMOT's frame, id, class and the digest of its values (the values are the
/// licensed detections' and are not kept; see scripts/ab3dmot_reference.py).
#[derive(Clone, Debug)]
struct GoldenRow {
    frame: u32,
    id: i64,
    class: String,
    digest: u64,
}

fn parse_ours(line: &str) -> Row {
    let c: Vec<&str> = line.split_whitespace().collect();
    let f = |s: &str| s.parse::<f64>().unwrap_or_else(|_| panic!("bad number {s:?} in {line:?}"));
    assert_eq!(c.len(), 18, "{line:?}");
    let mut boxv = [0.0; 7];
    for k in 0..7 {
        boxv[k] = f(c[10 + k]);
    }
    Row { frame: c[0].parse().unwrap(), id: c[1].parse().unwrap(), class: c[2].to_string(), boxv, score: f(c[17]) }
}

fn parse_golden(line: &str) -> GoldenRow {
    let c: Vec<&str> = line.split_whitespace().collect();
    assert_eq!(c.len(), 4, "{line:?}");
    GoldenRow {
        frame: c[0].parse().unwrap(),
        id: c[1].parse().unwrap(),
        class: c[2].to_string(),
        digest: u64::from_str_radix(c[3], 16).unwrap(),
    }
}

fn lines(p: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    text.lines().filter(|l| !l.trim().is_empty()).map(String::from).collect()
}

fn fnv1a64(text: &str) -> u64 {
    let mut h: u64 = 0xCBF2_9CE4_8422_2325;
    for b in text.bytes() {
        h = (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01B3);
    }
    h
}

/// The digest of a row whose values round to `q` (scripts/ab3dmot_reference.py's `digest`).
fn digest_of(frame: u32, class: &str, q: &[i64]) -> u64 {
    let words: Vec<String> = q.iter().map(|v| v.to_string()).collect();
    fnv1a64(&format!("{frame} {class} {}", words.join(" ")))
}

/// The row's values as the digest reads them: h w l x y z ry (ry in [−π, π)) and the score.
fn values(r: &Row) -> [f64; 8] {
    let mut v = [0.0; 8];
    v[..7].copy_from_slice(&r.boxv);
    v[6] = (v[6] + PI).rem_euclid(2.0 * PI) - PI;
    v[7] = r.score;
    v
}

fn grid(x: f64) -> i64 {
    (x * 1000.0 + 0.5).floor() as i64
}

/// Every digest a golden row agreeing with `r` can have: each value rounded to the 1e-3 grid
/// from anywhere within 2e-4 of it (so values equal to 1e-4 always agree).
fn candidate_digests(r: &Row) -> Vec<u64> {
    let mut qs: Vec<Vec<i64>> = vec![Vec::new()];
    for x in values(r) {
        let (lo, hi) = (grid(x - 2e-4), grid(x + 2e-4));
        qs = qs.into_iter().flat_map(|q| (lo..=hi).map(move |g| [q.clone(), vec![g]].concat())).collect();
    }
    qs.iter().map(|q| digest_of(r.frame, &r.class, q)).collect()
}

/// Pairs AB3DMOT's rows with cbmot's per (frame, class) by their values, then checks that the
/// IDs map one-to-one per sequence and class. Returns the identical rows; notes the mismatches.
fn compare_sequence(seq: &str, ab: &[GoldenRow], ours: &[Row], notes: &mut Vec<String>) -> usize {
    let mut by_key: HashMap<(u32, &str), Vec<usize>> = HashMap::new();
    for (k, r) in ours.iter().enumerate() {
        by_key.entry((r.frame, r.class.as_str())).or_default().push(k);
    }
    let cands: Vec<Vec<u64>> = ours.iter().map(candidate_digests).collect();
    let mut used = vec![false; ours.len()];
    let mut pairs: Vec<(usize, usize)> = Vec::new();
    for (a, r) in ab.iter().enumerate() {
        let found = by_key
            .get(&(r.frame, r.class.as_str()))
            .and_then(|ks| ks.iter().copied().find(|&k| !used[k] && cands[k].contains(&r.digest)));
        match found {
            Some(k) => {
                used[k] = true;
                pairs.push((a, k));
            }
            None => notes.push(format!("{seq}: AB3DMOT row not in cbmot's: {r:?}")),
        }
    }
    for (k, r) in ours.iter().enumerate() {
        if !used[k] {
            notes.push(format!("{seq}: cbmot row not in AB3DMOT's: {r:?}"));
        }
    }
    // One-to-one IDs per class: AB3DMOT id → cbmot id and back.
    let mut fwd: HashMap<(&str, i64), i64> = HashMap::new();
    let mut bwd: HashMap<(&str, i64), i64> = HashMap::new();
    let mut identical = 0;
    for &(a, k) in &pairs {
        let (ra, ro) = (&ab[a], &ours[k]);
        let f = *fwd.entry((ra.class.as_str(), ra.id)).or_insert(ro.id);
        let b = *bwd.entry((ro.class.as_str(), ro.id)).or_insert(ra.id);
        if f == ro.id && b == ra.id {
            identical += 1;
        } else {
            notes.push(format!("{seq}: IDs do not map one-to-one: AB3DMOT {ra:?} vs cbmot {ro:?}"));
        }
    }
    identical
}

#[test]
fn ab3dmot_preset_reproduces_ab3dmots_rows() {
    let Some(data) = common::shared_data() else { return };
    let kitti = data.join("kitti");
    let out = tempfile::tempdir().unwrap();
    let st = Command::new(env!("CARGO_BIN_EXE_cbmot"))
        .args(["track", "-q", "--kitti"])
        .arg(&kitti)
        .args(["--preset", "ab3dmot", "--kitti-out"])
        .arg(out.path())
        .status()
        .unwrap();
    assert!(st.success());
    let golden = common::golden("ab3dmot");
    let seqmap = std::fs::read_to_string(kitti.join("evaluate_tracking.seqmap.val")).unwrap();
    let seqs: Vec<&str> = seqmap.lines().filter_map(|l| l.split_whitespace().next()).collect();
    assert_eq!(seqs.len(), 11);
    let (mut total, mut identical, mut notes) = (0, 0, Vec::new());
    for seq in &seqs {
        let ab: Vec<GoldenRow> = lines(&golden.join(format!("{seq}.txt"))).iter().map(|l| parse_golden(l)).collect();
        let ours: Vec<Row> = lines(&out.path().join(format!("{seq}.txt"))).iter().map(|l| parse_ours(l)).collect();
        total += ab.len().max(ours.len());
        identical += compare_sequence(seq, &ab, &ours, &mut notes);
    }
    eprintln!("{identical} of {total} rows identical to AB3DMOT's");
    for n in notes.iter().take(20) {
        eprintln!("{n}");
    }
    assert!(notes.is_empty(), "{} differences, {identical} of {total} rows identical", notes.len());
    assert!(total > 40_000, "{total} rows");
}

#[test]
fn the_digest_is_the_scripts() {
    // scripts/ab3dmot_reference.py: digest(3, 'Car', [1.5, 1.6, 4.0, 2.0, 1.7, 20.0, 3.1416, 9.5])
    let r = Row { frame: 3, id: 1, class: "Car".into(), boxv: [1.5, 1.6, 4.0, 2.0, 1.7, 20.0, 3.1416], score: 9.5 };
    assert!(candidate_digests(&r).contains(&0xb7a7_2e14_ce33_7c4c));
}

#[test]
fn the_comparison_catches_a_changed_row() {
    let row = |id, x: f64, ry: f64| Row {
        frame: 3,
        id,
        class: "Car".into(),
        boxv: [1.5, 1.6, 4.0, x, 1.7, 20.0, ry],
        score: 9.5,
    };
    // A golden row as the script writes it: the digest of the exact values.
    let golden = |r: &Row| GoldenRow {
        frame: r.frame,
        id: r.id,
        class: r.class.clone(),
        digest: digest_of(r.frame, &r.class, &values(r).map(grid)),
    };
    let ab = vec![golden(&row(7, 2.0, 3.1416)), golden(&row(8, 5.0, 0.1))];
    let mut notes = Vec::new();
    // ry modulo 2π, a value 5e-5 off, IDs renamed one-to-one: identical.
    let ours = vec![row(2, 5.0, 0.1), row(1, 2.00005, 3.1416 - 2.0 * PI)];
    assert_eq!(compare_sequence("s", &ab, &ours, &mut notes), 2, "{notes:?}");
    // A box moved by 2e-3, and two AB3DMOT IDs on one cbmot ID.
    let ours = vec![row(1, 5.002, 0.1), row(1, 2.0, 3.1416)];
    assert_eq!(compare_sequence("s", &ab, &ours, &mut notes), 1);
    assert_eq!(notes.len(), 2, "{notes:?}");
    let ours = vec![row(1, 5.0, 0.1), row(1, 2.0, 3.1416)];
    notes.clear();
    assert_eq!(compare_sequence("s", &ab, &ours, &mut notes), 1);
    assert!(notes[0].contains("one-to-one"), "{notes:?}");
}
