//! The soak test of the stage graph (`egomap soak`): one long video streamed from any frame
//! source, no file, checking that memory stays flat with video length and that no frame is
//! lost: frames from the source = decoded = through motion, and frames quantised =
//! localised = rows in `localisation.csv`.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use egomap_format::{SourceInfo, Vocabulary};
use egomap_map::Map;
use egomap_motion::MotionParams;
use egomap_opencv::reader::GrayFrame;
use egomap_quantise::Quantiser;
use serde_json::{json, Value};

use crate::error::{bail, err, Context, Result};
use crate::faults::Faults;
use crate::files;
use crate::model::ModelParams;
use crate::outputs::CsvSink;
use crate::report::{Counters, Reporter};
use crate::stages::{Outcome, VideoJob};

/// What a soak runs: the vocabulary, where it writes, and how it samples.
#[derive(Clone, Debug)]
pub struct SoakParams {
    /// The vocabulary (.egv).
    pub vocab: PathBuf,
    /// Output folder (created): map, CSVs, intermediates, soak.json.
    pub output: PathBuf,
    /// Bag-of-words rate, frames per second (0: every frame).
    pub rate: f64,
    /// Seconds between memory samples (at least 0.1 is used).
    pub sample_seconds: f64,
    /// The map model's parameters.
    pub model: ModelParams,
}

/// A soak ready to stream: its output folder made and its vocabulary read.
#[derive(Debug)]
pub struct Soak {
    params: SoakParams,
    vocab: Vocabulary,
}

/// What a soak measured.
#[derive(Debug)]
pub struct SoakReport {
    /// Everything measured, as written to `soak.json`.
    pub json: Value,
    /// Where it was written.
    pub file: PathBuf,
    /// Seconds of video streamed.
    pub video_seconds: f64,
    /// Wall seconds taken.
    pub wall_seconds: f64,
    /// Frames the source was to give.
    pub frames_total: u64,
    /// Frames it gave.
    pub frames_rendered: u64,
    /// Frames decoded.
    pub frames_decoded: u64,
    /// Frames through motion segmentation.
    pub frames_motion: u64,
    /// Frames quantised.
    pub observations: u64,
    /// Observations the map localised.
    pub observations_mapped: u64,
    /// Rows of `localisation.csv`.
    pub localisation_rows: u64,
    /// Visits.
    pub visits: usize,
    /// Stations of the final map.
    pub stations: usize,
    /// Peak resident set size over the first half of the video after a warm-up tenth,
    /// bytes.
    pub rss_peak_first_half: u64,
    /// Peak resident set size over the second half, bytes.
    pub rss_peak_second_half: u64,
    /// Every frame accounted for at every stage.
    pub frames_accounted: bool,
    /// The second half's peak within 10 % (and 16 MB) of the first half's.
    pub rss_flat: bool,
}

impl SoakReport {
    /// Refuse a soak that lost frames or whose memory grew with video length.
    pub fn check(&self) -> Result<()> {
        if !self.frames_accounted {
            bail!("frames lost: see {}", self.file.display());
        }
        if !self.rss_flat {
            bail!("memory grew with video length: see {}", self.file.display());
        }
        Ok(())
    }
}

/// Resident set size of this process, bytes (Linux; None elsewhere).
pub fn rss_bytes() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmRSS:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

impl Soak {
    /// Make the output folder and read the vocabulary; stops at the next safe point on
    /// SIGINT or SIGTERM from now on.
    pub fn prepare(params: &SoakParams) -> Result<Soak> {
        crate::interrupt::install();
        std::fs::create_dir_all(&params.output)
            .with_context(|| format!("creating {}", params.output.display()))?;
        let vocab = files::load_vocab_for_quantising(&params.vocab)?;
        Ok(Soak {
            params: params.clone(),
            vocab,
        })
    }

    /// Stream `frames` (the video `info` describes, `name` in the map) through the stage
    /// graph into a new map, sampling memory against video time, and write `soak.json`.
    pub fn run<I>(
        &self,
        name: &str,
        info: SourceInfo,
        frames: I,
        reporter: &Arc<Reporter>,
    ) -> Result<SoakReport>
    where
        I: Iterator<Item = Result<GrayFrame, egomap_opencv::Error>>,
    {
        let cmd = &self.params;
        let vocab = &self.vocab;
        let total = info
            .frame_count
            .ok_or_else(|| err!("{name}: the source does not say how many frames it has"))?;
        let fps = info.fps;
        let rendered = AtomicU64::new(0);
        let frames = frames.inspect(|_| {
            rendered.fetch_add(1, Ordering::Relaxed);
        });

        // (The folder rate does not apply: the source carries its own.)
        let qparams = files::quantise_params(cmd.rate, 0, 25.0, 0, false);
        let quantiser = Quantiser::new(vocab, &qparams)?;
        let motion = MotionParams::default();
        let mut map = Map::new(vocab, cmd.model.map_params()?)?;
        let visits_csv = cmd.output.join("visits.csv");
        let frames_csv = cmd.output.join("localisation.csv");
        let mut sink = CsvSink::create(&visits_csv, &frames_csv, None)?;
        let frames_file = cmd.output.join(format!("{name}.egq"));
        let motion_file = cmd.output.join(format!("{name}.egs"));
        let faults = Faults::none();
        let job = VideoJob {
            name,
            source: info,
            vocab,
            stride: qparams.reader.stride,
            quantiser: &quantiser,
            motion: &motion,
            frames_file: &frames_file,
            motion_file: &motion_file,
            manual: None,
            resume: None,
            faults: &faults,
            keyframes: None,
        };
        let counters = Arc::new(Counters::default());

        // Memory samples against video time, taken on a thread of their own.
        let done = Arc::new(AtomicBool::new(false));
        let sampler = {
            let (done, counters) = (Arc::clone(&done), Arc::clone(&counters));
            let period = Duration::from_secs_f64(cmd.sample_seconds.max(0.1));
            std::thread::spawn(move || {
                let mut samples: Vec<(f64, u64)> = Vec::new();
                while !done.load(Ordering::Relaxed) {
                    if let Some(r) = rss_bytes() {
                        let t = counters.decoded.load(Ordering::Relaxed) as f64 / fps;
                        samples.push((t, r));
                    }
                    std::thread::sleep(period);
                }
                samples
            })
        };
        let t0 = Instant::now();
        let expected_obs =
            Some((total as f64 * crate::stages::bow_fps(job.stride, fps) / fps).ceil() as u64);
        let watch = reporter.watch(name, Some(total), expected_obs, Arc::clone(&counters));
        let run =
            crate::stages::run_video(job, frames, &mut map, &mut sink, None, &counters, reporter);
        watch.finish();
        done.store(true, Ordering::Relaxed);
        let samples = sampler.join().unwrap_or_default();
        let run = run?;
        let wall = t0.elapsed().as_secs_f64();
        let visits = match run.outcome {
            Outcome::Finished { summary, .. } => summary.visits,
            Outcome::Stopped { error: Some(e), .. } => return Err(e.into()),
            Outcome::Stopped { error: None, .. } => bail!("interrupted"),
        };
        sink.end_video();
        let rows = sink.rows();
        sink.commit()?;
        files::save_map(&cmd.output.join("map.egm"), &map)?;

        let get = |c: &AtomicU64| c.load(Ordering::Relaxed);
        let rendered = rendered.load(Ordering::Relaxed);
        let accounted = rendered == total
            && get(&counters.decoded) == total
            && get(&counters.motion) == total
            && run.observations == get(&counters.mapped)
            && run.observations == rows.frames;
        // Flat: the peak over the last half of the video is within 10 % (and 16 MB) of the
        // peak over the first half after a warm-up tenth.
        let video_s = total as f64 / fps;
        let peak = |lo: f64, hi: f64| {
            samples
                .iter()
                .filter(|(t, _)| *t >= lo && *t < hi)
                .map(|s| s.1)
                .max()
                .unwrap_or(0)
        };
        let early = peak(video_s * 0.1, video_s * 0.5);
        let late = peak(video_s * 0.5, f64::INFINITY);
        let flat = late <= early + (early / 10).max(16 << 20);
        let report = json!({
            "video_seconds": video_s, "wall_seconds": wall,
            "real_time_multiple": video_s / wall.max(1e-9),
            "frames_total": total, "frames_rendered": rendered,
            "frames_decoded": get(&counters.decoded), "frames_motion": get(&counters.motion),
            "observations": run.observations, "observations_mapped": get(&counters.mapped),
            "localisation_rows": rows.frames, "visits": visits, "stations": map.num_stations(),
            "rss_peak_first_half_mb": early as f64 / 1048576.0,
            "rss_peak_second_half_mb": late as f64 / 1048576.0,
            "rss_samples": samples.iter().map(|(t, r)| json!([t, r / 1024])).collect::<Vec<_>>(),
            "frames_accounted": accounted, "rss_flat": flat,
        });
        let file = cmd.output.join("soak.json");
        crate::atomic::write_file(&file, serde_json::to_string_pretty(&report)?.as_bytes())?;
        Ok(SoakReport {
            json: report,
            file,
            video_seconds: video_s,
            wall_seconds: wall,
            frames_total: total,
            frames_rendered: rendered,
            frames_decoded: get(&counters.decoded),
            frames_motion: get(&counters.motion),
            observations: run.observations,
            observations_mapped: get(&counters.mapped),
            localisation_rows: rows.frames,
            visits,
            stations: map.num_stations(),
            rss_peak_first_half: early,
            rss_peak_second_half: late,
            frames_accounted: accounted,
            rss_flat: flat,
        })
    }
}
