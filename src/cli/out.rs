//! Standard output as an error path: a full device or a closed pipe is a one-line error or a
//! quiet end, never a panic ("failed printing to stdout"), as `println!` would give.

use std::io::Write;

/// Stdout was closed by the reader (`cbmot failures | head`): the command ends quietly with
/// success, as the most careful command-line tools do.
#[derive(Debug, thiserror::Error)]
#[error("stdout closed")]
pub struct Closed;

/// Writes `text` to stdout.
pub fn print(text: &str) -> anyhow::Result<()> {
    let mut out = std::io::stdout().lock();
    let r = out.write_all(text.as_bytes()).and_then(|_| out.flush());
    match r {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Err(Closed.into()),
        Err(e) => Err(anyhow::anyhow!("writing to stdout: {e}")),
    }
}

/// `println!` through [`print`]: `outln!("{x}")?`.
macro_rules! outln {
    ($($t:tt)*) => {
        $crate::cli::out::print(&format!("{}\n", format_args!($($t)*)))
    };
}
pub(crate) use outln;

/// `print!` through [`print`].
macro_rules! out {
    ($($t:tt)*) => {
        $crate::cli::out::print(&format!($($t)*))
    };
}
pub(crate) use out;
