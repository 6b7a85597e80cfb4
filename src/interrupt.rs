//! SIGINT and SIGTERM ask the run to stop at the end of the current step (it then writes a
//! checkpoint and its outputs marked `interrupted`); a second signal of either kind ends the
//! process at once. Before a run or a sweep has started ([`arm`]: `check`, a run's set-up and
//! its work estimate) there is nothing to save, and the first signal ends the process with
//! exit code 130.

use std::sync::atomic::{AtomicBool, Ordering};

static REQUESTED: AtomicBool = AtomicBool::new(false);
static ARMED: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_: libc::c_int) {
    if REQUESTED.swap(true, Ordering::SeqCst) || !ARMED.load(Ordering::SeqCst) {
        // SAFETY: _exit is async-signal-safe.
        unsafe { libc::_exit(130) };
    }
}

/// Installs the handlers (once per process; later calls do nothing more).
pub fn install() {
    let handler = on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
    // SAFETY: the handler only touches an atomic and calls the async-signal-safe _exit.
    unsafe {
        libc::signal(libc::SIGINT, handler);
        libc::signal(libc::SIGTERM, handler);
    }
}

/// Marks the start of work that a signal should stop cleanly (a run's time loop, a sweep):
/// from now on the first signal only asks for a stop.
pub fn arm() {
    ARMED.store(true, Ordering::SeqCst);
}

/// Whether a stop was requested.
pub fn requested() -> bool {
    REQUESTED.load(Ordering::SeqCst)
}

/// Asks for a stop (what the signal handler does; for tests and embedding programs).
pub fn request() {
    REQUESTED.store(true, Ordering::SeqCst);
}
