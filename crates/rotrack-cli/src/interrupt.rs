//! Ctrl-C for commands that write results as they go (`rotrack run`): the first SIGINT asks the
//! command to stop after the frame in progress, so that what it wrote is a complete prefix under
//! the final name; a second one ends the process at once (exit 130, as the signal would).

use std::sync::atomic::{AtomicBool, Ordering};

/// Set by the first SIGINT.
static STOP: AtomicBool = AtomicBool::new(false);

/// The exit status of a command that SIGINT ended: 128 + SIGINT.
pub const INTERRUPTED_STATUS: u8 = 130;

/// The command stopped early because of SIGINT (after writing what it had).
#[derive(Debug)]
pub struct Interrupted(pub String);

impl std::fmt::Display for Interrupted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "interrupted: {}", self.0)
    }
}

impl std::error::Error for Interrupted {}

#[cfg(unix)]
extern "C" fn on_sigint(_: libc::c_int) {
    // Only async-signal-safe calls here: an atomic swap and `_exit`.
    if STOP.swap(true, Ordering::SeqCst) {
        // SAFETY: `_exit` is async-signal-safe and takes any status; it does not return.
        unsafe { libc::_exit(i32::from(INTERRUPTED_STATUS)) };
    }
}

/// Installs the handler and returns the flag it sets.
pub fn install() -> &'static AtomicBool {
    #[cfg(unix)]
    // SAFETY: the handler only touches an atomic and calls `_exit`, both async-signal-safe.
    unsafe {
        let handler: extern "C" fn(libc::c_int) = on_sigint;
        libc::signal(libc::SIGINT, handler as libc::sighandler_t);
    }
    &STOP
}
