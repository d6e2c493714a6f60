//! Ctrl-C: a SIGINT handler that only sets a flag. The simulation loop polls [`requested`] and stops;
//! the output writer refuses to rename files into place once it is set, so an interrupted run leaves
//! no output behind. (Setting an atomic is one of the few things a signal handler may safely do.)

use std::sync::atomic::{AtomicBool, Ordering};

static REQUESTED: AtomicBool = AtomicBool::new(false);

/// True once SIGINT arrived (after [`install`]) or [`request`] was called.
pub fn requested() -> bool {
    REQUESTED.load(Ordering::Relaxed)
}

/// Marks the run as interrupted (what the signal handler does; also used by tests).
pub fn request() {
    REQUESTED.store(true, Ordering::Relaxed);
}

/// Clears the flag (for tests and for a process that runs several models).
pub fn clear() {
    REQUESTED.store(false, Ordering::Relaxed);
}

#[cfg(unix)]
mod unix {
    use super::REQUESTED;
    use std::sync::atomic::Ordering;

    const SIGINT: i32 = 2;

    unsafe extern "C" {
        // POSIX signal(2); the handler is passed as a plain address. Returns the previous handler.
        fn signal(signum: i32, handler: usize) -> usize;
    }

    extern "C" fn on_sigint(_signum: i32) {
        REQUESTED.store(true, Ordering::Relaxed);
    }

    pub fn install() {
        let handler: extern "C" fn(i32) = on_sigint;
        // SAFETY: the handler only stores to a static atomic, which is async-signal-safe.
        unsafe {
            signal(SIGINT, handler as usize);
        }
    }
}

/// Installs the SIGINT handler: Ctrl-C then sets the flag instead of killing the process. A second
/// Ctrl-C is not special; the loop checks the flag often enough to stop promptly.
pub fn install() {
    #[cfg(unix)]
    unix::install();
}
