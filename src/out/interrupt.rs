//! Ctrl-C and termination: a handler for SIGINT, SIGTERM and SIGHUP that only sets a flag. The
//! simulation loop polls [`requested`] and stops; the output writer stops writing and refuses to
//! rename files into place once it is set, removing its temporary files, so an interrupted run
//! leaves no output behind. (Setting an atomic is one of the few things a signal handler may safely
//! do.)

use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};

static REQUESTED: AtomicBool = AtomicBool::new(false);
/// The signal that set [`REQUESTED`] (0: none, or [`request`]).
static SIGNAL: AtomicI32 = AtomicI32::new(0);

/// True once SIGINT, SIGTERM or SIGHUP arrived (after [`install`]) or [`request`] was called.
pub fn requested() -> bool {
    REQUESTED.load(Ordering::Relaxed)
}

/// Marks the run as interrupted (what the signal handler does; also used by tests).
pub fn request() {
    REQUESTED.store(true, Ordering::Relaxed);
}

/// Clears the flag (for tests and for a process that runs several models).
pub fn clear() {
    SIGNAL.store(0, Ordering::Relaxed);
    REQUESTED.store(false, Ordering::Relaxed);
}

/// `"interrupted"`, or `"terminated (SIGTERM)"` / `"interrupted (SIGHUP)"` for a signal other than
/// Ctrl-C's SIGINT.
pub fn what() -> &'static str {
    match SIGNAL.load(Ordering::Relaxed) {
        1 => "interrupted (SIGHUP)",
        15 => "terminated (SIGTERM)",
        _ => "interrupted",
    }
}

#[cfg(unix)]
mod unix {
    use super::{REQUESTED, SIGNAL};
    use std::sync::atomic::Ordering;

    /// SIGHUP, SIGINT and SIGTERM have these numbers on every Unix.
    const SIGNALS: [i32; 3] = [1, 2, 15];
    /// SIG_IGN: a signal ignored when the process started (`nohup` ignores SIGHUP) stays ignored.
    const SIG_IGN: usize = 1;

    /// SIG_DFL: the signal's default action (for these three: end the process).
    const SIG_DFL: usize = 0;

    unsafe extern "C" {
        // POSIX signal(2); the handler is passed as a plain address. Returns the previous handler.
        fn signal(signum: i32, handler: usize) -> usize;
        // POSIX raise(3)
        fn raise(signum: i32) -> i32;
    }

    extern "C" fn on_signal(signum: i32) {
        // A second signal ends the process at once, as without the handler: a run stuck where the
        // flag is not polled (a long `while` in a mechanism, MuJoCo) can still be stopped without
        // SIGKILL. signal() and raise() are async-signal-safe.
        if REQUESTED.load(Ordering::Relaxed) {
            // SAFETY: restores the default action and re-sends the signal to this process.
            unsafe {
                signal(signum, SIG_DFL);
                raise(signum);
            }
            return;
        }
        // the signal first, so that whoever sees the flag also sees which signal set it
        SIGNAL.store(signum, Ordering::Relaxed);
        REQUESTED.store(true, Ordering::Relaxed);
    }

    pub fn install() {
        let handler: extern "C" fn(i32) = on_signal;
        for s in SIGNALS {
            // SAFETY: the handler only stores to static atomics, which is async-signal-safe.
            unsafe {
                if signal(s, handler as usize) == SIG_IGN {
                    signal(s, SIG_IGN);
                }
            }
        }
    }
}

/// Installs the handler: Ctrl-C (SIGINT), SIGTERM and SIGHUP then set the flag instead of killing
/// the process; a second one (after the flag is set) ends the process as it would without the
/// handler.
pub fn install() {
    #[cfg(unix)]
    unix::install();
}
