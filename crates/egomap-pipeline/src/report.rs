//! What `egomap run` tells its user while it works: per-stage progress bars for people,
//! one JSON object per line for scripts (`--log-json`), or nothing but warnings (`--quiet`).
//!
//! The stages only bump atomic counters ([`Counters`]); a watcher thread reads them a few
//! times a second and draws the bars or prints a progress line, so reporting never slows
//! or blocks a stage.

use std::io::Write;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use crossbeam_channel::{bounded, Sender};
use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget};
use serde_json::{json, Value};

use crate::progress::{counts_line, Display};

/// How the run reports.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LogMode {
    /// Progress bars and messages on stderr (bars on a terminal, a line every few seconds
    /// otherwise).
    Human,
    /// Warnings only.
    Quiet,
    /// One JSON object per line on stdout; nothing else on stdout.
    Json,
}

/// Items done per stage of one video, and the map's size so far.
#[derive(Debug, Default)]
pub struct Counters {
    /// Frames decoded.
    pub decoded: AtomicU64,
    /// Frames through motion segmentation.
    pub motion: AtomicU64,
    /// Frames quantised.
    pub quantised: AtomicU64,
    /// Observations through the map.
    pub mapped: AtomicU64,
    /// Segments released by the motion stage.
    pub segments: AtomicU64,
    /// Visits decided.
    pub visits: AtomicU64,
    /// Stations in the map.
    pub stations: AtomicU64,
    /// Views over all stations.
    pub views: AtomicU64,
}

impl Counters {
    /// Add one to `c`.
    pub fn bump(c: &AtomicU64) {
        c.fetch_add(1, Ordering::Relaxed);
    }

    fn get(c: &AtomicU64) -> u64 {
        c.load(Ordering::Relaxed)
    }
}

/// The run's reporter.
pub struct Reporter {
    mode: LogMode,
    out: Mutex<Box<dyn Write + Send>>,
}

impl std::fmt::Debug for Reporter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Reporter")
            .field("mode", &self.mode)
            .finish()
    }
}

impl Reporter {
    /// A reporter in `mode`, JSON events on stdout.
    pub fn new(mode: LogMode) -> Self {
        Reporter::to_writer(mode, Box::new(std::io::stdout()))
    }

    /// A reporter in `mode` whose JSON events go to `out`.
    pub fn to_writer(mode: LogMode, out: Box<dyn Write + Send>) -> Self {
        Reporter {
            mode,
            out: Mutex::new(out),
        }
    }

    /// Print one JSON event (JSON mode only); `event` names it.
    pub fn event(&self, event: &str, mut fields: Value) {
        if self.mode != LogMode::Json {
            return;
        }
        if let Value::Object(m) = &mut fields {
            m.insert("event".into(), Value::String(event.into()));
        }
        if let Ok(mut out) = self.out.lock() {
            let _ = writeln!(out, "{fields}");
            let _ = out.flush();
        }
    }

    /// Something the user should know about even when quiet.
    pub fn warn(&self, message: &str) {
        match self.mode {
            LogMode::Json => self.event("warning", json!({ "message": message })),
            _ => eprintln!("egomap: warning: {message}"),
        }
    }

    /// A note for a person (not shown when quiet).
    pub fn info(&self, message: &str) {
        match self.mode {
            LogMode::Json => self.event("info", json!({ "message": message })),
            LogMode::Human => eprintln!("egomap: {message}"),
            LogMode::Quiet => {}
        }
    }

    /// Watch one video's counters until [`Watch::finish`]. `frames` is the decoder's
    /// expected frame count, `observations` the quantiser's, when known.
    pub fn watch(
        self: &Arc<Self>,
        video: &str,
        frames: Option<u64>,
        observations: Option<u64>,
        counters: Arc<Counters>,
    ) -> Watch {
        let (stop_tx, stop_rx) = bounded::<()>(1);
        let me = Arc::clone(self);
        let video = video.to_string();
        let handle = std::thread::Builder::new()
            .name("egomap-progress".into())
            .spawn(move || {
                let t0 = Instant::now();
                let display = match me.mode {
                    LogMode::Human => Display::detect(false),
                    _ => Display::Hidden,
                };
                let bars = (display == Display::Bars).then(|| Bars::new(frames, observations));
                let mut last_line = t0;
                let period = match me.mode {
                    LogMode::Json => Duration::from_secs(1),
                    _ => Duration::from_millis(200),
                };
                loop {
                    let stopped = !matches!(
                        stop_rx.recv_timeout(period),
                        Err(crossbeam_channel::RecvTimeoutError::Timeout)
                    );
                    if let Some(b) = &bars {
                        b.update(&counters);
                    }
                    if let Display::Lines { period } = display {
                        // Without a terminal: a line every period, and a last one for a
                        // video that took long enough to have had one.
                        let due = last_line.elapsed() >= period;
                        if due || (stopped && t0.elapsed() >= period) {
                            last_line = Instant::now();
                            eprintln!(
                                "egomap: {}",
                                progress_line(
                                    &video,
                                    t0.elapsed(),
                                    frames,
                                    observations,
                                    &counters
                                )
                            );
                        }
                    }
                    if me.mode == LogMode::Json {
                        me.event(
                            "progress",
                            progress_json(
                                &video,
                                t0.elapsed(),
                                frames,
                                observations,
                                &counters,
                                stopped,
                            ),
                        );
                    }
                    if stopped {
                        if let Some(b) = &bars {
                            b.finish();
                        }
                        return;
                    }
                }
            })
            .ok();
        Watch {
            stop: Some(stop_tx),
            handle,
        }
    }
}

/// A running progress watcher; [`Watch::finish`] (or dropping it) stops it after a last
/// update.
#[derive(Debug)]
pub struct Watch {
    stop: Option<Sender<()>>,
    handle: Option<std::thread::JoinHandle<()>>,
}

impl Watch {
    /// Draw the final state and stop.
    pub fn finish(mut self) {
        self.stop_now();
    }

    fn stop_now(&mut self) {
        self.stop.take();
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

impl Drop for Watch {
    fn drop(&mut self) {
        self.stop_now();
    }
}

fn stage_json(done: u64, total: Option<u64>, secs: f64) -> Value {
    let rate = if secs > 0.0 { done as f64 / secs } else { 0.0 };
    let eta = total.and_then(|t| (rate > 0.0).then(|| t.saturating_sub(done) as f64 / rate));
    json!({ "done": done, "total": total, "per_s": rate, "eta_s": eta })
}

fn progress_json(
    video: &str,
    elapsed: Duration,
    frames: Option<u64>,
    observations: Option<u64>,
    c: &Counters,
    last: bool,
) -> Value {
    let s = elapsed.as_secs_f64();
    json!({
        "video": video,
        "elapsed_s": s,
        "final": last,
        "decode": stage_json(Counters::get(&c.decoded), frames, s),
        "motion": stage_json(Counters::get(&c.motion), frames, s),
        "quantise": stage_json(Counters::get(&c.quantised), observations, s),
        "map": stage_json(Counters::get(&c.mapped), observations, s),
        "segments": Counters::get(&c.segments),
        "visits": Counters::get(&c.visits),
        "stations": Counters::get(&c.stations),
        "views": Counters::get(&c.views),
    })
}

/// "video_0: 12 min 05 s; decoded 1200/4500 frames (27 %), ...; 3 visits, 2 stations".
fn progress_line(
    video: &str,
    elapsed: Duration,
    frames: Option<u64>,
    observations: Option<u64>,
    c: &Counters,
) -> String {
    format!(
        "{video}: {}; decoded {}; mapped {}; {} segments, {} visits, {} stations",
        crate::progress::duration(elapsed.as_secs_f64()),
        counts_line(Counters::get(&c.decoded), frames, "frames", elapsed),
        counts_line(
            Counters::get(&c.mapped),
            observations,
            "observations",
            elapsed
        ),
        Counters::get(&c.segments),
        Counters::get(&c.visits),
        Counters::get(&c.stations),
    )
}

struct Bars {
    _multi: MultiProgress,
    decode: ProgressBar,
    motion: ProgressBar,
    quantise: ProgressBar,
    map: ProgressBar,
}

impl Bars {
    fn new(frames: Option<u64>, observations: Option<u64>) -> Self {
        let multi = MultiProgress::with_draw_target(ProgressDrawTarget::stderr_with_hz(5));
        let bar = |name: &str, total: Option<u64>, unit: &str| {
            multi.add(crate::progress::styled_bar(name, total, unit))
        };
        Bars {
            decode: bar("decode", frames, "frames"),
            motion: bar("motion", frames, "frames"),
            quantise: bar("quantise", observations, "frames"),
            map: bar("map", observations, "frames"),
            _multi: multi,
        }
    }

    fn update(&self, c: &Counters) {
        self.decode.set_position(Counters::get(&c.decoded));
        self.motion.set_position(Counters::get(&c.motion));
        self.motion
            .set_message(format!("{} segments", Counters::get(&c.segments)));
        self.quantise.set_position(Counters::get(&c.quantised));
        self.map.set_position(Counters::get(&c.mapped));
        self.map.set_message(format!(
            "{} visits, {} stations, {} views",
            Counters::get(&c.visits),
            Counters::get(&c.stations),
            Counters::get(&c.views)
        ));
    }

    fn finish(&self) {
        for b in [&self.decode, &self.motion, &self.quantise, &self.map] {
            b.finish();
        }
    }
}
