//! Every spec citation in src/ resolves in docs/spec/: "§5.4" to a numbered heading of the spec
//! file it cites, "quirk Q4" / "defect D2" / "W5" to a bold label. docs/spec/README.md says how a
//! citation reads and which file it cites; this test is that rule, written down.

use std::collections::BTreeSet;
use std::fs;
use std::path::{Path, PathBuf};

/// The spec files code cites.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Spec {
    Tracker,
    Eval,
    Waymo,
    Hota,
}

impl Spec {
    fn file(self) -> &'static str {
        match self {
            Spec::Tracker => "tracker.md",
            Spec::Eval => "nuscenes-eval.md",
            Spec::Waymo => "waymo-eval.md",
            Spec::Hota => "hota.md",
        }
    }

    /// Module convention: src/eval/waymo.rs cites the Waymo metric's spec, the rest of
    /// src/eval/** the nuScenes evaluation spec, everything else the tracker spec.
    fn default_for(path: &str) -> Spec {
        let path = path.replace('\\', "/");
        if path.starts_with("src/eval/waymo") {
            Spec::Waymo
        } else if path.starts_with("src/eval/hota") {
            Spec::Hota
        } else if path.starts_with("src/eval/") {
            Spec::Eval
        } else {
            Spec::Tracker
        }
    }

    /// The spec a label letter names: quirks and defects are the tracker spec's §12, worked examples
    /// (W1–W10) the evaluation spec's §10.
    fn of_label(letter: char) -> Spec {
        if letter == 'W' {
            Spec::Eval
        } else {
            Spec::Tracker
        }
    }

    /// An explicit name just before a "§" overrides the module convention.
    fn named_at_end(prefix: &str) -> Option<Spec> {
        let p = prefix.trim_end().trim_end_matches(['(', ',', ':']).trim_end().to_lowercase();
        let eval = ["nuscenes-eval", "nuscenes-eval.md", "eval spec", "evaluation spec"];
        let tracker = ["tracker.md", "tracker spec"];
        if p.ends_with("waymo-eval") || p.ends_with("waymo-eval.md") {
            Some(Spec::Waymo)
        } else if p.ends_with("hota") || p.ends_with("hota.md") {
            Some(Spec::Hota)
        } else if eval.iter().any(|n| p.ends_with(n)) {
            Some(Spec::Eval)
        } else if tracker.iter().any(|n| p.ends_with(n)) {
            Some(Spec::Tracker)
        } else {
            None
        }
    }
}

/// Label letters: quirk, defect, worked example.
const LABEL_LETTERS: [char; 3] = ['Q', 'D', 'W'];

/// What one spec file defines: numbered headings ("5", "5.4", "5.7a") and bold labels ("Q4").
struct Anchors {
    sections: BTreeSet<String>,
    labels: BTreeSet<String>,
}

fn anchors(text: &str) -> Anchors {
    let mut sections = BTreeSet::new();
    let mut labels = BTreeSet::new();
    for line in text.lines() {
        if let Some(heading) = line.strip_prefix('#') {
            let first = heading.trim_start_matches('#').split_whitespace().next().unwrap_or("");
            let number = first.trim_end_matches('.');
            if number.starts_with(|c: char| c.is_ascii_digit()) {
                sections.insert(number.to_string());
            }
        }
        for (i, _) in line.match_indices("**") {
            if let Some(label) = label_at(&line[i + 2..]) {
                labels.insert(label);
            }
        }
    }
    Anchors { sections, labels }
}

/// "Q4" when `s` starts with a label letter, digits and then no letter or digit.
fn label_at(s: &str) -> Option<String> {
    let mut chars = s.chars();
    let letter = chars.next().filter(|c| LABEL_LETTERS.contains(c))?;
    let rest = chars.as_str();
    let digits: String = rest.chars().take_while(|c| c.is_ascii_digit()).collect();
    let after = rest[digits.len()..].chars().next();
    if digits.is_empty() || after.is_some_and(|c| c.is_alphanumeric() || c == '_') {
        return None;
    }
    Some(format!("{letter}{digits}"))
}

/// One citation as written: a section of a spec file, or a label.
#[derive(Debug, PartialEq)]
enum Cite {
    Section(Spec, String),
    Label(String),
}

/// A section number at the start of `s`: "5", "5.4", "5.7a" ("§5.7a:"), with its length in bytes.
fn section_at(s: &str) -> Option<(String, usize)> {
    let bytes = s.as_bytes();
    let digits = |from: usize| (from..bytes.len()).take_while(|&k| bytes[k].is_ascii_digit()).count();
    let mut end = digits(0);
    if end == 0 {
        return None;
    }
    while end + 1 < bytes.len() && bytes[end] == b'.' && bytes[end + 1].is_ascii_digit() {
        end += 1 + digits(end + 1);
    }
    let letter = bytes.get(end).is_some_and(|b| b.is_ascii_lowercase());
    let after_letter = bytes.get(end + 1).is_none_or(|b| !b.is_ascii_alphanumeric());
    if letter && after_letter {
        end += 1;
    }
    Some((s[..end].to_string(), end))
}

/// The text a comment line holds before `upto`, without the line's comment marker.
fn text_before(line: &str, upto: usize) -> &str {
    let before = line[..upto].trim_start();
    before.trim_start_matches("//!").trim_start_matches("///").trim_start_matches("//").trim_start()
}

/// The citations on one line. `prev` is the line before (a name at its end applies to a "§" that
/// opens this line); `default` is the file the module cites. Err: a "§" that reads as no section.
fn citations(line: &str, prev: &str, default: Spec, labels_anywhere: bool) -> Vec<Result<Cite, String>> {
    let mut out = Vec::new();
    let mut last: Option<(usize, Spec)> = None;
    for (at, _) in line.match_indices('§') {
        if last.is_some_and(|(end, _)| at < end) {
            continue; // the far end of a range "§5–§9", read with its start
        }
        let rest = &line[at + '§'.len_utf8()..];
        let Some((first, len)) = section_at(rest) else {
            let next = rest.chars().next();
            // "§V", "§III-D": the paper's sections (Roman numerals); "§ numbers": no citation.
            if !next.is_none_or(|c| c.is_whitespace() || "IVX".contains(c)) {
                out.push(Err(format!("unreadable citation \"§{}\"", rest.chars().take(8).collect::<String>())));
            }
            continue;
        };
        let spec = match last {
            Some((end, spec)) if line[end..at].chars().all(|c| " ,/;&–-and".contains(c)) => {
                Spec::named_at_end(&line[end..at]).unwrap_or(spec)
            }
            _ => {
                let before = text_before(line, at);
                let named = if before.is_empty() { Spec::named_at_end(prev) } else { Spec::named_at_end(before) };
                named.unwrap_or(default)
            }
        };
        out.push(Ok(Cite::Section(spec, first)));
        let mut end = at + '§'.len_utf8() + len;
        // A range "§3.2–3.3", "§11–12", "§5–§9": its other end must exist too.
        let tail = &line[end..];
        for dash in ["–", "-"] {
            if let Some(t) = tail.strip_prefix(dash) {
                let t2 = t.strip_prefix('§').unwrap_or(t);
                if let Some((second, len2)) = section_at(t2) {
                    out.push(Ok(Cite::Section(spec, second)));
                    end += dash.len() + (t.len() - t2.len()) + len2;
                }
            }
        }
        last = Some((end, spec));
    }
    // Labels only in comment text for code (a string or a name may hold "Q1"); anywhere in the specs.
    let scan = if labels_anywhere { Some(line) } else { line.find("//").map(|i| &line[i..]) };
    if let Some(text) = scan {
        for (i, c) in text.char_indices() {
            let boundary = text[..i].chars().next_back().is_none_or(|p| !p.is_alphanumeric() && p != '_');
            if LABEL_LETTERS.contains(&c) && boundary {
                if let Some(label) = label_at(&text[i..]) {
                    out.push(Ok(Cite::Label(label)));
                }
            }
        }
    }
    out
}

fn spec_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/spec")
}

struct Specs {
    tracker: Anchors,
    eval: Anchors,
    waymo: Anchors,
    hota: Anchors,
}

impl Specs {
    fn load() -> Specs {
        let read =
            |s: Spec| fs::read_to_string(spec_dir().join(s.file())).unwrap_or_else(|e| panic!("{}: {e}", s.file()));
        Specs {
            tracker: anchors(&read(Spec::Tracker)),
            eval: anchors(&read(Spec::Eval)),
            waymo: anchors(&read(Spec::Waymo)),
            hota: anchors(&read(Spec::Hota)),
        }
    }

    fn of(&self, spec: Spec) -> &Anchors {
        match spec {
            Spec::Tracker => &self.tracker,
            Spec::Eval => &self.eval,
            Spec::Waymo => &self.waymo,
            Spec::Hota => &self.hota,
        }
    }

    /// Why a citation does not resolve, or None when it does.
    fn unresolved(&self, cite: &Cite) -> Option<String> {
        match cite {
            Cite::Section(spec, s) if !self.of(*spec).sections.contains(s) => {
                Some(format!("§{s} is no heading of docs/spec/{}", spec.file()))
            }
            Cite::Label(l) => {
                let spec = Spec::of_label(l.chars().next().unwrap());
                (!self.of(spec).labels.contains(l)).then(|| format!("{l} is no label of docs/spec/{}", spec.file()))
            }
            Cite::Section(..) => None,
        }
    }

    /// "path:line: why" for every citation of `text` that does not resolve; and the number checked.
    fn check(&self, path: &str, text: &str, default: Spec, labels_anywhere: bool) -> (Vec<String>, usize) {
        let mut failures = Vec::new();
        let mut checked = 0;
        let mut prev = "";
        for (n, line) in text.lines().enumerate() {
            for cite in citations(line, prev, default, labels_anywhere) {
                checked += 1;
                let why = match cite {
                    Ok(c) => self.unresolved(&c),
                    Err(e) => Some(e),
                };
                if let Some(why) = why {
                    failures.push(format!("{path}:{}: {why}: {}", n + 1, line.trim()));
                }
            }
            prev = line;
        }
        (failures, checked)
    }
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

#[test]
fn every_citation_in_src_resolves_in_docs_spec() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let specs = Specs::load();
    let mut files = Vec::new();
    rust_files(&root.join("src"), &mut files);
    files.sort();
    let mut failures = Vec::new();
    let mut checked = 0;
    for file in &files {
        let rel = file.strip_prefix(root).unwrap().to_string_lossy().replace('\\', "/");
        let text = fs::read_to_string(file).unwrap();
        let (f, n) = specs.check(&rel, &text, Spec::default_for(&rel), false);
        failures.extend(f);
        checked += n;
    }
    // The scanner must find the citations there are (about 80 when this test was written).
    assert!(checked >= 40, "only {checked} citations found in src/: is the scanner broken?");
    assert!(
        failures.is_empty(),
        "{} citation(s) in src/ do not resolve in docs/spec/:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

#[test]
fn the_specs_own_cross_references_resolve() {
    let specs = Specs::load();
    let mut failures = Vec::new();
    for spec in [Spec::Tracker, Spec::Eval, Spec::Waymo] {
        let text = fs::read_to_string(spec_dir().join(spec.file())).unwrap();
        failures.extend(specs.check(&format!("docs/spec/{}", spec.file()), &text, spec, true).0);
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn every_quirk_defect_and_worked_example_has_its_label() {
    let specs = Specs::load();
    for l in (1..=9).map(|k| format!("Q{k}")).chain((1..=7).map(|k| format!("D{k}"))) {
        assert!(specs.tracker.labels.contains(&l), "{l} missing from docs/spec/tracker.md");
    }
    for l in (1..=10).map(|k| format!("W{k}")) {
        assert!(specs.eval.labels.contains(&l), "{l} missing from docs/spec/nuscenes-eval.md");
    }
}

/// The checker on lines written here, against the real docs/spec: it must tell a wrong citation.
fn failures_of(path: &str, text: &str) -> Vec<String> {
    Specs::load().check(path, text, Spec::default_for(path), false).0
}

#[test]
fn a_wrong_citation_is_reported_with_its_file_and_line() {
    let text = "fn f() {}\n// spec §5.9 (no such step) and quirk Q10\n/// §5.7a: fine\n";
    let f = failures_of("src/tracker/x.rs", text);
    assert_eq!(f.len(), 2, "{f:?}");
    assert!(f[0].starts_with("src/tracker/x.rs:2: §5.9 is no heading of docs/spec/tracker.md"), "{f:?}");
    assert!(f[1].starts_with("src/tracker/x.rs:2: Q10 is no label of docs/spec/tracker.md"), "{f:?}");
}

#[test]
fn the_module_decides_the_file_unless_the_comment_names_one() {
    // §9.1 is the devkit distance in the eval spec; the tracker spec's §9 has no subsections.
    assert!(failures_of("src/eval/nuscenes.rs", "// §9.1").is_empty());
    assert_eq!(failures_of("src/tracker/mod.rs", "// §9.1").len(), 1);
    assert!(failures_of("src/tracker/mod.rs", "// eval spec §9.1, §5.2").is_empty());
    assert!(failures_of("src/data/nuscenes.rs", "//! the minimal tables (spec nuscenes-eval §2.1)").is_empty());
    // §14 exists only in the tracker spec.
    assert_eq!(failures_of("src/eval/numeric.rs", "// §14.4").len(), 1);
    assert!(failures_of("src/eval/numeric.rs", "// tracker spec §14.4").is_empty());
    // A name at the end of the previous line applies to a "§" that opens the next.
    assert!(failures_of("src/tracker/a.rs", "// as the eval spec\n// §9.1 says").is_empty());
}

#[test]
fn ranges_lists_labels_and_paper_sections_are_read() {
    let cites = |s: &str| citations(s, "", Spec::Tracker, false).into_iter().map(Result::unwrap).collect::<Vec<_>>();
    let t = |s: &str| Cite::Section(Spec::Tracker, s.to_string());
    assert_eq!(cites("// spec §11–12, §5.7b / §5.3"), vec![t("11"), t("12"), t("5.7b"), t("5.3")]);
    assert_eq!(cites("// §5–§9 and §3.2-3.3."), vec![t("5"), t("9"), t("3.2"), t("3.3")]);
    assert_eq!(cites("// paper §III-D, its §V (§ numbers)"), vec![]);
    assert_eq!(
        cites("// ID defects D2–D4 (spec §12 D4), 3-D, Q8."),
        vec![
            t("12"),
            Cite::Label("D2".into()),
            Cite::Label("D4".into()),
            Cite::Label("D4".into()),
            Cite::Label("Q8".into())
        ]
    );
    // Outside a comment a "Q1" is code, not a citation.
    assert_eq!(cites("let D2 = 1;"), vec![]);
    assert!(citations("// §x", "", Spec::Tracker, false)[0].is_err());
}

/// GitHub's anchor of a heading: lower case, spaces to hyphens, punctuation dropped.
fn slug(heading: &str) -> String {
    let text = heading.trim_start_matches('#').trim().to_lowercase();
    text.chars()
        .filter_map(|c| if c == ' ' { Some('-') } else { (c.is_alphanumeric() || "-_".contains(c)).then_some(c) })
        .collect()
}

/// The anchors a link can name in a spec file: heading slugs and `<a id="…">`.
fn link_targets(text: &str) -> BTreeSet<String> {
    let mut ids: BTreeSet<String> = text.lines().filter(|l| l.starts_with('#')).map(slug).collect();
    for (i, _) in text.match_indices("<a id=\"") {
        let rest = &text[i + 7..];
        ids.insert(rest[..rest.find('"').unwrap()].to_string());
    }
    ids
}

fn markdown_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            markdown_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "md") {
            out.push(path);
        }
    }
}

#[test]
fn links_into_docs_spec_resolve() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let spec_dir = spec_dir();
    let mut pages = vec![root.join("README.md")];
    markdown_files(&root.join("docs"), &mut pages);
    let mut failures = Vec::new();
    let mut links = 0;
    for page in &pages {
        let text = fs::read_to_string(page).unwrap();
        for (i, _) in text.match_indices("](") {
            let target = &text[i + 2..];
            let Some(end) = target.find(')') else { continue };
            let (file, anchor) = target[..end].split_once('#').unwrap_or((&target[..end], ""));
            if file.contains("://") || file.is_empty() {
                continue;
            }
            let path = page.parent().unwrap().join(file);
            let in_spec = path.parent().and_then(|p| p.canonicalize().ok()) == spec_dir.canonicalize().ok()
                || path.canonicalize().ok() == spec_dir.canonicalize().ok();
            if !in_spec {
                continue;
            }
            links += 1;
            let line = text[..i].lines().count();
            let page = page.strip_prefix(root).unwrap().display();
            match fs::read_to_string(&path) {
                Err(_) => failures.push(format!("{page}:{line}: {file} does not exist")),
                Ok(t) if !anchor.is_empty() && !link_targets(&t).contains(anchor) => {
                    failures.push(format!("{page}:{line}: {file} has no anchor #{anchor}"))
                }
                Ok(_) => {}
            }
        }
    }
    assert!(links >= 5, "only {links} links into docs/spec/ found");
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
