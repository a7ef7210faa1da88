//! Notes and warnings for the user (a default chosen, a file left out), said once per process:
//! compare's two sides and a crop's second read would say them again. They go to stderr; a
//! caller that is not the CLI (the Python package) can take them instead ([`take_over`]).

use std::sync::Mutex;

static SAID: Mutex<Vec<String>> = Mutex::new(Vec::new());
static SINK: Mutex<Option<fn(&str)>> = Mutex::new(None);

/// Says `line` unless it was said before.
pub fn say_once(line: &str) {
    let mut said = SAID.lock().unwrap_or_else(|e| e.into_inner());
    if said.iter().any(|s| s == line) {
        return;
    }
    said.push(line.to_string());
    drop(said);
    match *SINK.lock().unwrap_or_else(|e| e.into_inner()) {
        Some(f) => f(line),
        None => eprintln!("{line}"),
    }
}

/// Sends every later note to `sink` instead of stderr.
pub fn take_over(sink: fn(&str)) {
    *SINK.lock().unwrap_or_else(|e| e.into_inner()) = Some(sink);
}

#[cfg(test)]
mod tests {
    #[test]
    fn a_note_is_said_once() {
        static GOT: std::sync::Mutex<Vec<String>> = std::sync::Mutex::new(Vec::new());
        super::take_over(|l| GOT.lock().unwrap().push(l.to_string()));
        // Other tests of the process may say theirs meanwhile: only these lines are counted.
        super::say_once("notes test: a");
        super::say_once("notes test: a");
        super::say_once("notes test: b");
        let got = GOT.lock().unwrap();
        let count = |l: &str| got.iter().filter(|g| *g == l).count();
        assert_eq!((count("notes test: a"), count("notes test: b")), (1, 1));
    }
}
