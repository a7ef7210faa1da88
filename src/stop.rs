//! Whether the user asked a long run to stop (Ctrl-C). The command line handles the signal
//! itself: it removes its temporary files and exits ([`crate::data::atomic`]). A program that
//! embeds cbmot (the Python package) keeps its own signal handling, and says through
//! [`take_over`] how to ask it; no handler of cbmot's replaces the program's then.

use std::sync::Mutex;

static CHECK: Mutex<Option<fn() -> bool>> = Mutex::new(None);

/// From now on, [`requested`] asks `check`, and cbmot installs no signal handler.
pub fn take_over(check: fn() -> bool) {
    *CHECK.lock().unwrap_or_else(|e| e.into_inner()) = Some(check);
}

/// Whether an embedding program handles the signals ([`take_over`]).
pub fn embedded() -> bool {
    CHECK.lock().unwrap_or_else(|e| e.into_inner()).is_some()
}

/// Whether the embedding program asks to stop now (false without one).
pub fn requested() -> bool {
    let check = *CHECK.lock().unwrap_or_else(|e| e.into_inner());
    check.is_some_and(|f| f())
}
