//! A progress bar on stderr for long runs. It is hidden with `--quiet`, when stderr is not a terminal
//! (CI, pipes, files) and for short runs, so logs never fill with bar redraws.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;

/// Steps below which no bar is shown (such a run ends before a bar would be useful).
const MIN_STEPS: u64 = 20_000;
/// The bar is updated every this many steps; indicatif's own rate limit does the rest.
pub const UPDATE_EVERY: u64 = 1024;

pub struct Progress {
    bar: Option<ProgressBar>,
}

impl Progress {
    /// A bar for `total` steps, or a silent stand-in.
    pub fn new(total: u64, quiet: bool) -> Progress {
        let visible = !quiet && total >= MIN_STEPS && std::io::stderr().is_terminal();
        if !visible {
            return Progress { bar: None };
        }
        let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
        let style =
            ProgressStyle::with_template("{bar:40} {percent:>3}% {pos}/{len} steps, {eta} left")
                .unwrap_or_else(|_| ProgressStyle::default_bar());
        bar.set_style(style);
        Progress { bar: Some(bar) }
    }

    pub fn is_visible(&self) -> bool {
        self.bar.is_some()
    }

    /// Call once per step with the number of steps done.
    #[inline]
    pub fn update(&self, done: u64) {
        if done.is_multiple_of(UPDATE_EVERY)
            && let Some(bar) = &self.bar
        {
            bar.set_position(done);
        }
    }

    /// Removes the bar from the terminal.
    pub fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}
