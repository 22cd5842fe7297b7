//! Progress bars a person can read, silent when asked or when stderr is not a terminal.

use std::time::Duration;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// A stage's progress bar: frames, rate, ETA and a message.
#[derive(Debug)]
pub struct Progress {
    bar: ProgressBar,
}

impl Progress {
    /// A bar for `stage` over `total` items (a spinner when unknown).
    pub fn new(stage: &str, total: Option<u64>, quiet: bool) -> Self {
        let bar = match total {
            Some(n) => ProgressBar::new(n),
            None => ProgressBar::new_spinner(),
        };
        if quiet {
            bar.set_draw_target(ProgressDrawTarget::hidden());
        }
        let template = if total.is_some() {
            "{prefix:>9} [{bar:30}] {pos}/{len} frames {per_sec} ETA {eta} {msg}"
        } else {
            "{prefix:>9} {spinner} {pos} frames {per_sec} {msg}"
        };
        if let Ok(style) = ProgressStyle::with_template(template) {
            bar.set_style(style.progress_chars("=> "));
        }
        bar.set_prefix(stage.to_string());
        bar.enable_steady_tick(Duration::from_millis(250));
        Progress { bar }
    }

    /// Count `n` more items.
    pub fn inc(&self, n: u64) {
        self.bar.inc(n);
    }

    /// Set the message after the counters.
    pub fn set_message(&self, msg: String) {
        self.bar.set_message(msg);
    }

    /// Close the bar, leaving its last state on screen.
    pub fn finish(&self) {
        self.bar.finish();
    }
}
