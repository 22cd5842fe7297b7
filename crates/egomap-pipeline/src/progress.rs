//! Progress a person can read: a bar on a terminal, a plain line every few seconds on stderr
//! when there is no terminal (a log file, a batch job), nothing when asked to be quiet.

use std::io::IsTerminal;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// Seconds between progress lines without a terminal, unless `EGOMAP_PROGRESS_SECONDS` says
/// otherwise.
pub const DEFAULT_LINE_SECONDS: f64 = 10.0;

/// How progress is shown on stderr: bars on a terminal, lines elsewhere.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Display {
    /// Nothing (quiet).
    Hidden,
    /// indicatif bars (stderr is a terminal).
    Bars,
    /// One plain line every `period` (stderr is a file or a pipe).
    Lines {
        /// Time between two lines.
        period: Duration,
    },
}

impl Display {
    /// The display for this process: hidden when `quiet`, bars on a terminal, else lines
    /// every `EGOMAP_PROGRESS_SECONDS` (default 10 s).
    pub fn detect(quiet: bool) -> Self {
        if quiet {
            Display::Hidden
        } else if std::io::stderr().is_terminal() {
            Display::Bars
        } else {
            Display::Lines {
                period: line_period(),
            }
        }
    }
}

fn line_period() -> Duration {
    let secs = std::env::var("EGOMAP_PROGRESS_SECONDS")
        .ok()
        .and_then(|s| s.trim().parse::<f64>().ok())
        .filter(|s| s.is_finite() && *s > 0.0)
        .unwrap_or(DEFAULT_LINE_SECONDS);
    Duration::from_secs_f64(secs)
}

/// "1,200/4,500 frames (27 %), 40.1/s, ETA 1 min 22 s" for a stage that has done `done` of
/// `total` in `elapsed`.
pub fn counts_line(done: u64, total: Option<u64>, unit: &str, elapsed: Duration) -> String {
    let secs = elapsed.as_secs_f64();
    let rate = if secs > 0.0 { done as f64 / secs } else { 0.0 };
    match total {
        Some(t) if t > 0 => {
            let pct = 100.0 * done as f64 / t as f64;
            let eta = if rate > 0.0 && done < t {
                format!(", ETA {}", duration(t.saturating_sub(done) as f64 / rate))
            } else {
                String::new()
            };
            format!("{done}/{t} {unit} ({pct:.0} %), {rate:.1}/s{eta}")
        }
        _ => format!("{done} {unit}, {rate:.1}/s"),
    }
}

/// "42 s", "3 min 05 s", "2 h 07 min".
pub fn duration(secs: f64) -> String {
    let s = secs.max(0.0).round() as u64;
    if s < 60 {
        format!("{s} s")
    } else if s < 3600 {
        format!("{} min {:02} s", s / 60, s % 60)
    } else {
        format!("{} h {:02} min", s / 3600, (s % 3600) / 60)
    }
}

/// A bar for `stage` over `total` items called `unit` (a spinner when unknown): prefix,
/// counts, rate, ETA and a message, the one look of every bar.
pub fn styled_bar(stage: &str, total: Option<u64>, unit: &str) -> ProgressBar {
    let bar = match total {
        Some(n) => ProgressBar::new(n),
        None => ProgressBar::new_spinner(),
    };
    let template = if total.is_some() {
        format!("{{prefix:>9}} [{{bar:30}}] {{pos}}/{{len}} {unit} {{per_sec}} ETA {{eta}} {{msg}}")
    } else {
        format!("{{prefix:>9}} {{spinner}} {{pos}} {unit} {{per_sec}} {{msg}}")
    };
    if let Ok(style) = ProgressStyle::with_template(&template) {
        bar.set_style(style.progress_chars("=> "));
    }
    bar.set_prefix(stage.to_string());
    bar
}

/// A stage's progress: items, rate, ETA and a message.
#[derive(Debug)]
pub struct Progress {
    bar: ProgressBar,
    lines: Option<Lines>,
}

#[derive(Debug)]
struct Lines {
    stage: String,
    unit: String,
    total: Option<u64>,
    period: Duration,
    start: Instant,
    state: Mutex<LineState>,
}

#[derive(Debug)]
struct LineState {
    done: u64,
    last: Instant,
    message: String,
}

impl Progress {
    /// A bar for `stage` over `total` frames (a spinner when unknown).
    pub fn new(stage: &str, total: Option<u64>, quiet: bool) -> Self {
        Progress::with_unit(stage, total, "frames", quiet)
    }

    /// A bar for `stage` over `total` items called `unit` (images, iterations, runs).
    pub fn with_unit(stage: &str, total: Option<u64>, unit: &str, quiet: bool) -> Self {
        let display = Display::detect(quiet);
        let bar = styled_bar(stage, total, unit);
        if display != Display::Bars {
            bar.set_draw_target(ProgressDrawTarget::hidden());
        }
        if display == Display::Bars {
            bar.enable_steady_tick(Duration::from_millis(250));
        }
        let lines = match display {
            Display::Lines { period } => {
                let now = Instant::now();
                Some(Lines {
                    stage: stage.to_string(),
                    unit: unit.to_string(),
                    total,
                    period,
                    start: now,
                    state: Mutex::new(LineState {
                        done: 0,
                        last: now,
                        message: String::new(),
                    }),
                })
            }
            _ => None,
        };
        Progress { bar, lines }
    }

    /// Count `n` more items.
    pub fn inc(&self, n: u64) {
        self.bar.inc(n);
        if let Some(l) = &self.lines {
            if let Ok(mut s) = l.state.lock() {
                s.done += n;
                if s.last.elapsed() >= l.period {
                    s.last = Instant::now();
                    l.print(&s);
                }
            }
        }
    }

    /// Set the message after the counters.
    pub fn set_message(&self, msg: String) {
        if let Some(l) = &self.lines {
            if let Ok(mut s) = l.state.lock() {
                s.message.clone_from(&msg);
            }
        }
        self.bar.set_message(msg);
    }

    /// Close the bar, leaving its last state on screen (without a terminal: a last line, if
    /// the stage ran long enough to have printed one).
    pub fn finish(&self) {
        self.bar.finish();
        if let Some(l) = &self.lines {
            if let Ok(s) = l.state.lock() {
                if l.start.elapsed() >= l.period {
                    l.print(&s);
                }
            }
        }
    }
}

impl Lines {
    fn print(&self, s: &LineState) {
        let mut line = format!(
            "egomap: {}: {}",
            self.stage,
            counts_line(s.done, self.total, &self.unit, self.start.elapsed())
        );
        if !s.message.is_empty() {
            line.push_str("; ");
            line.push_str(&s.message);
        }
        eprintln!("{line}");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_line_gives_counts_share_rate_and_time_left() {
        let l = counts_line(1200, Some(4500), "frames", Duration::from_secs(30));
        assert_eq!(l, "1200/4500 frames (27 %), 40.0/s, ETA 1 min 23 s");
        let l = counts_line(7, None, "frames", Duration::from_secs(2));
        assert_eq!(l, "7 frames, 3.5/s");
        let l = counts_line(10, Some(10), "runs", Duration::from_secs(5));
        assert_eq!(l, "10/10 runs (100 %), 2.0/s");
        assert_eq!(duration(7325.0), "2 h 02 min");
        assert_eq!(duration(59.4), "59 s");
    }
}
