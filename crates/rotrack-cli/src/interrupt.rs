//! Ctrl-C and SIGTERM for commands that write results as they go (`rotrack run`): the first SIGINT
//! or SIGTERM asks the command to stop after the frame in progress, so that what it wrote is a
//! complete prefix under the final name (temporaries removed); a second one ends the process at
//! once. Either way the exit status is 128 + the signal, as the signal would give: 130 for SIGINT,
//! 143 for SIGTERM.

use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};

/// Set by the first SIGINT or SIGTERM.
static STOP: AtomicBool = AtomicBool::new(false);

/// The signal that set [`STOP`] (0: none yet).
static SIGNAL: AtomicI32 = AtomicI32::new(0);

/// The exit status of a command that SIGINT ended: 128 + SIGINT.
pub const INTERRUPTED_STATUS: u8 = 130;

/// The exit status of a command that SIGTERM ended: 128 + SIGTERM.
pub const TERMINATED_STATUS: u8 = 143;

/// The command stopped early because of SIGINT or SIGTERM (after writing what it had).
#[derive(Debug)]
pub struct Interrupted(pub String);

impl std::fmt::Display for Interrupted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if status() == TERMINATED_STATUS {
            write!(f, "interrupted by SIGTERM: {}", self.0)
        } else {
            write!(f, "interrupted: {}", self.0)
        }
    }
}

impl std::error::Error for Interrupted {}

/// The exit status for the signal that stopped the command: 143 after SIGTERM, else 130.
pub fn status() -> u8 {
    #[cfg(unix)]
    if SIGNAL.load(Ordering::SeqCst) == libc::SIGTERM {
        return TERMINATED_STATUS;
    }
    INTERRUPTED_STATUS
}

#[cfg(unix)]
extern "C" fn on_signal(sig: libc::c_int) {
    // Only async-signal-safe calls here: atomics and `_exit`.
    // The first signal is recorded before the flag is set, so the status names it.
    if SIGNAL
        .compare_exchange(0, sig, Ordering::SeqCst, Ordering::SeqCst)
        .is_err()
        || STOP.swap(true, Ordering::SeqCst)
    {
        // SAFETY: `_exit` is async-signal-safe and takes any status; it does not return.
        unsafe { libc::_exit(128 + sig) };
    }
}

/// Installs the handler for SIGINT and SIGTERM and returns the flag it sets.
pub fn install() -> &'static AtomicBool {
    #[cfg(unix)]
    // SAFETY: the handler only touches atomics and calls `_exit`, both async-signal-safe.
    unsafe {
        let handler: extern "C" fn(libc::c_int) = on_signal;
        libc::signal(libc::SIGINT, handler as libc::sighandler_t);
        libc::signal(libc::SIGTERM, handler as libc::sighandler_t);
    }
    &STOP
}
