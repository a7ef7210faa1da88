//! The command line: one file per subcommand; arguments → configuration → library calls.

pub mod args;
pub mod compare;
pub mod eval;
pub mod failures;
pub mod fuse;
pub mod hota;
pub mod out;
pub mod replay;
pub mod score_map;
pub mod session;
pub mod sweep;
pub mod synth;
pub mod track;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

#[derive(Parser, Debug)]
#[command(name = "cbmot", version, about = "Confidence-based 3D multi-object tracking, every decision visible")]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Replay detections through the tracker and record every step to a Rerun .rrd file.
    Replay(replay::ReplayArgs),
    /// Two tracker configurations on the same frames, side by side in one Rerun recording.
    Compare(compare::CompareArgs),
    /// Track detections and write nuScenes tracking results.
    Track(track::TrackArgs),
    /// Track and fuse LIDAR tracklets with camera tracklets (late-fusion ensemble); `track` with
    /// `--fusion confidence` by default, and `--ablation` for the paper's Table III.
    Fuse(fuse::FuseArgs),
    /// The evaluation's failure cases (ID switches, false positives, misses), ranked, each with
    /// a `cbmot replay` command that crops it.
    Failures(failures::FailuresArgs),
    /// Evaluate tracking results with the nuScenes tracking metrics (identical to the devkit).
    Eval(eval::EvalArgs),
    /// HOTA and the identity metrics (TrackEval's, to 1e-9) of a file of per-frame ids and
    /// similarities: what `eval --hota-input` writes, or your own 3D similarities.
    Hota(hota::HotaArgs),
    /// The paper's ablation study: a grid over tracker hyperparameters, tracked and evaluated per point.
    Sweep(sweep::SweepArgs),
    /// Fit a quantile score map on a split's raw detection scores (for `--score-map`).
    ScoreMap(score_map::ScoreMapArgs),
    /// Generate a synthetic nuScenes-format dataroot with detections and camera tracklets.
    Synth(synth::SynthArgs),
}

/// A value given twice to one list flag (`--scene a --scene a`, `--focus T1,T1`, a sweep grid
/// `0.1,0.1`): an error for every list flag alike, since a repeat would be recorded, tracked or
/// evaluated twice (issue 28). Also what stops a list of 20 000 repeated items at once.
fn repeated_value(matches: &clap::ArgMatches) -> Option<String> {
    use clap::CommandFactory;
    let (name, sub) = matches.subcommand()?;
    let cmd = Cli::command();
    let cmd = cmd.find_subcommand(name)?;
    for arg in cmd.get_arguments() {
        let Ok(Some(raw)) = sub.try_get_raw(arg.get_id().as_str()) else { continue };
        let mut seen = std::collections::HashSet::new();
        for v in raw {
            // Numbers by value: 0.5 and 0.50 are one IoU threshold.
            let text = v.to_string_lossy();
            let key = text.trim().parse::<f64>().map_or_else(|_| text.to_string(), |x| format!("{x:e}"));
            if !seen.insert(key) {
                let flag = arg.get_long().map_or_else(|| arg.get_id().to_string(), |l| format!("--{l}"));
                return Some(format!(
                    "{flag} {}: given twice (each value of a list is taken once)",
                    v.to_string_lossy()
                ));
            }
        }
    }
    None
}

/// Flags that act on one kind of input only, and that input's flag.
const KITTI_ONLY: [&str; 4] = ["kitti_split", "kitti_detector", "kitti_out", "iou_threshold"];

/// A flag given on the command line that has no effect on this input (issue 28: `--kitti-out`
/// or `--iou-threshold` on nuScenes input were accepted and did nothing). clap's own `requires`
/// cannot say it: it drops the requirement of `--kitti` as soon as `--dataroot`, which
/// conflicts with it, is given.
fn ignored_flag(matches: &clap::ArgMatches) -> Option<String> {
    use clap::parser::ValueSource;
    let (_, sub) = matches.subcommand()?;
    let given =
        |id: &str| matches!(sub.try_get_raw(id), Ok(Some(_))) && sub.value_source(id) == Some(ValueSource::CommandLine);
    if matches!(sub.try_get_raw("kitti"), Ok(Some(_))) {
        return None;
    }
    let id = KITTI_ONLY.into_iter().find(|id| given(id))?;
    Some(format!("--{}: applies to KITTI input only (--kitti DIR)", id.replace('_', "-")))
}

pub fn main() -> ExitCode {
    use clap::{CommandFactory, FromArgMatches};
    let cmd = Cli::command();
    // Words that are not UTF-8 go to clap as they are (its message names them).
    let words: Option<Vec<String>> = std::env::args_os().map(|a| a.into_string().ok()).collect();
    let parsed = match words {
        Some(words) => {
            let words = args::join_hyphen_numbers(&cmd, words);
            cmd.try_get_matches_from(words)
        }
        None => cmd.try_get_matches(),
    };
    let matches = match parsed {
        Ok(m) => m,
        Err(e) => return clap_exit(e),
    };
    if let Some(e) = repeated_value(&matches).or_else(|| ignored_flag(&matches)) {
        eprintln!("error: {e}");
        return ExitCode::FAILURE;
    }
    args::note_command_line(&matches);
    let cli = Cli::from_arg_matches(&matches).unwrap_or_else(|e| e.exit());
    // RERUN=off would make the Rerun SDK drop everything silently (and its blueprint sender panic):
    // a user who asks for a recording gets one. Done first, while the process has one thread.
    if matches!(cli.command, Command::Replay(_) | Command::Compare(_)) {
        if let Ok(v) = std::env::var("RERUN") {
            if matches!(v.to_ascii_lowercase().as_str(), "off" | "0" | "false" | "no") {
                eprintln!("note: RERUN={v} is ignored: cbmot writes the recording you asked for");
                std::env::remove_var("RERUN");
            }
        }
    }
    // SIGINT and SIGTERM remove every partial output before the process ends (after the
    // environment edit above: the handler runs on a thread of its own).
    crate::data::atomic::install_interrupt_cleanup();
    let run = crate::data::read::max_bytes().map_err(anyhow::Error::from).and_then(|_| dispatch(cli.command));
    match run {
        Ok(()) => ExitCode::SUCCESS,
        // The reader of stdout has gone (`| head`): nothing more to say.
        Err(e) if e.is::<out::Closed>() => ExitCode::SUCCESS,
        Err(e) => {
            use std::io::Write;
            // Stderr itself may be full or closed: the exit code still tells.
            let _ = writeln!(std::io::stderr(), "error: {}", shown(&format!("{e:#}")));
            ExitCode::FAILURE
        }
    }
}

/// The most characters of an error line.
const SHOWN_MAX: usize = 2000;

/// Ends on a clap error (or --help) as clap does, unless its message quotes a long or
/// control-character token: then bounded and escaped as every other error is (issue 28,
/// class 9: a 100 kB --recording-id was echoed whole by clap).
fn clap_exit(e: clap::Error) -> ExitCode {
    let plain = e.render().to_string();
    let long_word = plain.split([' ', '\n']).any(|w| w.chars().count() > 200);
    let tame =
        !long_word && plain.len() <= SHOWN_MAX && !plain.chars().any(|c| c.is_control() && c != '\n' && c != '\t');
    if tame || !e.use_stderr() {
        e.exit()
    }
    use std::io::Write;
    let text = shown(&long_words_cut(&plain));
    let _ = writeln!(std::io::stderr(), "{}", text.trim_end());
    ExitCode::from(2)
}

/// Each word of more than 200 characters cut to its first 100 (and the count of the rest), so
/// that what clap says after a quoted value (the range, the reason) is still shown.
fn long_words_cut(msg: &str) -> String {
    let mut out = String::with_capacity(msg.len().min(4 * SHOWN_MAX));
    for (i, line) in msg.split('\n').enumerate() {
        if i > 0 {
            out.push('\n');
        }
        for (j, w) in line.split(' ').enumerate() {
            if j > 0 {
                out.push(' ');
            }
            let n = w.chars().count();
            if n > 200 {
                out.extend(w.chars().take(100));
                out.push_str(&format!("… ({} more characters)", n - 100));
            } else {
                out.push_str(w);
            }
        }
    }
    out
}

fn dispatch(command: Command) -> anyhow::Result<()> {
    match command {
        Command::Track(a) => track::run(a),
        Command::Replay(a) => replay::run(a),
        Command::Compare(a) => compare::run(a),
        Command::Synth(a) => synth::run(a),
        Command::Eval(a) => eval::run(a),
        Command::Failures(a) => failures::run(a),
        Command::Sweep(a) => sweep::run(a),
        Command::Fuse(a) => fuse::run(a),
        Command::ScoreMap(a) => score_map::run(a),
        Command::Hota(a) => hota::run(a),
    }
}

/// Why [`run_args`] failed, with the message the binary prints after "error: ".
#[derive(Debug, PartialEq)]
pub enum CommandError {
    /// A flag the command does not have.
    UnknownFlag(String),
    /// An input file that is not there.
    NotFound(String),
    /// Anything else: a bad value, a bad input, a failed write.
    Failed(String),
}

/// Runs a command from its arguments (the first is the program's name) as the binary does,
/// without exiting the process and without taking over SIGINT: the Python package's `replay`
/// and `compare`.
pub fn run_args(args: impl IntoIterator<Item = String>) -> std::result::Result<(), CommandError> {
    use clap::{CommandFactory, FromArgMatches};
    let clap_error = |e: clap::Error| match e.kind() {
        clap::error::ErrorKind::UnknownArgument => CommandError::UnknownFlag(e.render().to_string()),
        _ => CommandError::Failed(e.render().to_string()),
    };
    let cmd = Cli::command();
    let args = args::join_hyphen_numbers(&cmd, args.into_iter().collect());
    let matches = cmd.try_get_matches_from(args).map_err(clap_error)?;
    if let Some(e) = repeated_value(&matches).or_else(|| ignored_flag(&matches)) {
        return Err(CommandError::Failed(e));
    }
    args::note_command_line(&matches);
    let cli = Cli::from_arg_matches(&matches).map_err(clap_error)?;
    match dispatch(cli.command) {
        Err(e) if !e.is::<out::Closed>() => {
            let msg = format!("{e:#}");
            Err(if is_not_found(&e) { CommandError::NotFound(msg) } else { CommandError::Failed(msg) })
        }
        _ => Ok(()),
    }
}

/// An error as printed: control characters of the input escaped (an ESC in a token would
/// drive the terminal; issue 28, class 9), and at most 2000 characters (a 100 kB token was
/// printed whole), with the count of the rest. Newlines stay: clap's messages have them.
fn shown(msg: &str) -> String {
    // The bound holds for what is printed: escapes and the marker of the rest count in it.
    const MAX: usize = SHOWN_MAX - 40;
    let mut out = String::new();
    let mut len = 0;
    for (k, c) in msg.chars().enumerate() {
        let piece: String = match c {
            '\n' => "\n".into(),
            c if c.is_control() => c.escape_default().collect(),
            c => c.into(),
        };
        let n = piece.chars().count();
        if len + n > MAX {
            out.push_str(&format!("… ({} more characters)", msg.chars().count() - k));
            return out;
        }
        out.push_str(&piece);
        len += n;
    }
    out
}

/// Whether an error is, at its root, a file that is not there.
fn is_not_found(e: &anyhow::Error) -> bool {
    let missing = |d: &crate::data::Error| matches!(d, crate::data::Error::Io { err, .. } if err.kind() == std::io::ErrorKind::NotFound);
    e.chain().any(|c| {
        c.downcast_ref::<crate::data::Error>().is_some_and(missing)
            || c.downcast_ref::<crate::session::error::Error>()
                .is_some_and(|s| matches!(s.root(), crate::session::error::Error::Data(d) if missing(d)))
            || c.downcast_ref::<std::io::Error>().is_some_and(|io| io.kind() == std::io::ErrorKind::NotFound)
    })
}

pub use crate::notes::say_once;

/// A progress bar on stderr for long runs; hidden when quiet, short or not a terminal.
pub fn progress(len: u64, quiet: bool, what: &str) -> indicatif::ProgressBar {
    use std::io::IsTerminal;
    if quiet || len < 500 || !std::io::stderr().is_terminal() {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(len);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} frames ({eta})")
            .expect("valid template")
            .progress_chars("=> "),
    );
    bar.set_message(what.to_string());
    bar
}

#[cfg(test)]
mod tests {
    /// Issue 28, class 9: an error line escapes the input's control characters and stops at
    /// 2000 characters, saying how many more there were.
    #[test]
    fn an_error_is_shown_escaped_and_bounded() {
        assert_eq!(super::shown("token \u{1b}[31mred\u{7}"), "token \\u{1b}[31mred\\u{7}");
        assert_eq!(super::shown("line 1\nline 2"), "line 1\nline 2");
        let long = format!("t{}", "x".repeat(100_000));
        let s = super::shown(&long);
        assert!(s.starts_with("txx") && s.ends_with("… (98041 more characters)"), "{}", &s[s.len() - 40..]);
        assert!(s.chars().count() <= 2000, "{}", s.chars().count());
        // Escapes count: 1000 ESC characters escape to 6000.
        let s = super::shown(&"\u{1b}".repeat(1000));
        assert!(s.chars().count() <= 2000 && s.ends_with("(674 more characters)"), "{}", &s[s.len() - 40..]);
    }
}
