//! Ctrl-C for sessions on a real cell: the first SIGINT sets a flag the cell looks at every
//! cycle (it then sends END to the robot and stops the sensor's stream, and the command exits
//! with an error); a second one ends the process at once, as usual.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, OnceLock};

static STOP: OnceLock<Arc<AtomicBool>> = OnceLock::new();

extern "C" fn on_sigint(_: libc::c_int) {
    // An atomic load (the flag was set before the handler), a swap and `_exit`: all
    // async-signal-safe.
    let Some(stop) = STOP.get() else { return };
    if stop.swap(true, Ordering::SeqCst) {
        // SAFETY: `_exit` is async-signal-safe and takes any status.
        unsafe { libc::_exit(130) };
    }
}

/// The flag the first Ctrl-C sets, from this call on.
pub fn flag() -> Arc<AtomicBool> {
    let stop = STOP
        .get_or_init(|| Arc::new(AtomicBool::new(false)))
        .clone();
    // SAFETY: `on_sigint` does only what a signal handler may (above); `signal` with a valid
    // handler has no other precondition.
    unsafe {
        libc::signal(libc::SIGINT, on_sigint as *const () as libc::sighandler_t);
    }
    stop
}
