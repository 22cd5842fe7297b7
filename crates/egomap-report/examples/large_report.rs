//! A report the size of a long deployment, for measuring its file size and load time:
//! a map of 50 stations learnt from synthetic observations over 20 hours of video (two
//! 10-hour videos, visits of 30 s to 5 min), its visits.csv, and a keyframe index at the
//! bound (12 views a station, each with 3 frames, and 8 visit frames) whose thumbnails are
//! copies of one JPEG.
//!
//! ```sh
//! cargo run --release -p egomap-report --example large_report -- OUT THUMB.jpg
//! chromium --headless --no-sandbox --dump-dom file://$PWD/OUT/report.html >/dev/null
//! ```

use std::io::Write;
use std::path::PathBuf;

use egomap_format::FrameObservation;
use egomap_map::{Hypothesis, Map, MapParams, StationId, VisitCsvWriter, VisitRow};
use egomap_report::{KeyframeBounds, KeyframeIndex, ReportInputs, Role};

const STATIONS: u32 = 50;
const D: usize = 6000;
const HOURS_PER_VIDEO: f64 = 10.0;

/// A small deterministic generator (no dependency for an example).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> u64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        self.0 >> 33
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n.max(1)
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let (Some(out), Some(jpeg)) = (args.next(), args.next()) else {
        return Err("usage: large_report OUT THUMB.jpg".into());
    };
    let out = PathBuf::from(out);
    let thumb = std::fs::read(&jpeg)?;
    std::fs::create_dir_all(out.join("keyframes"))?;
    let mut rng = Lcg(7);
    let mut map = Map::from_marginals(vec![0.03; D], 1, MapParams::default())?;
    // Each station has twelve views of 40 words, 10 of them its own.
    let words = |s: u32, v: u32, rng: &mut Lcg| -> Vec<u32> {
        let base = (s * 12 + v) * 10;
        let mut w: Vec<u32> = (0..40)
            .map(|i| (base + i) % D as u32)
            .filter(|_| rng.below(5) != 0)
            .collect();
        w.sort_unstable();
        w.dedup();
        w
    };
    let mut visits = VisitCsvWriter::new(std::fs::File::create(out.join("visits.csv"))?)?;
    let mut index_frames = Vec::new();
    let mut n = 0usize;
    for video in ["monday", "tuesday"] {
        map.begin_video(video)?;
        let mut t = 0.0f64;
        let mut frame = 0u64;
        while t < HOURS_PER_VIDEO * 3600.0 {
            t += 10.0 + rng.below(30) as f64; // a transition
            let station = rng.below(STATIONS as u64) as StationId;
            let dwell = 30.0 + rng.below(270) as f64;
            map.begin_visit()?;
            let start = (t * 25.0) as u64;
            // 36 observed frames spread over the visit, three per view.
            let mut first = None;
            for i in 0..36u64 {
                let ts = t + dwell * i as f64 / 35.0;
                frame = (ts * 25.0) as u64;
                first.get_or_insert((frame, ts));
                let obs = FrameObservation {
                    frame_index: frame,
                    timestamp: ts,
                    words: words(station, (i / 3) as u32, &mut rng),
                    counts: None,
                    features: 40,
                };
                map.observe(&obs)?;
            }
            let known = (station as usize) < map.num_stations();
            let d = map.end_visit_as(if known {
                Hypothesis::Known(station)
            } else {
                Hypothesis::New
            })?;
            let (f0, t0) = first.unwrap_or((start, t));
            visits.write(&VisitRow {
                video_id: video.into(),
                visit: n,
                segment: 2 * n + 1,
                start_frame: start,
                end_frame: frame,
                start_time: t0,
                end_time: t + dwell,
                frames: 36,
                station: d.station,
                is_new: d.is_new,
                posterior: 1.0,
                runner_up: None,
                log_odds: None,
                log_odds_new: None,
                label: None,
                own_share: Some(0.5 + (rng.below(50) as f64) / 100.0),
                close: rng.below(10) == 0,
            })?;
            index_frames.push((video, f0, t0, d.station));
            n += 1;
            t += dwell;
        }
    }
    visits.finish()?.flush()?;
    // A full index: every station at its bound, thumbnails all copies of one file.
    let bounds = KeyframeBounds::default();
    let mut keyframes = Vec::new();
    for s in 0..map.num_stations() as StationId {
        let views = map.views(s)?;
        let mine: Vec<_> = index_frames.iter().filter(|f| f.3 == s).collect();
        let mut k = 0usize;
        let mut push = |view, role, (video, f0, t0): (&str, u64, f64)| {
            let file = format!("keyframes/kf-s{s}-{k}.jpg");
            std::fs::write(out.join(&file), &thumb)?;
            k += 1;
            keyframes.push(egomap_report::Keyframe {
                file,
                video: video.into(),
                frame: f0,
                time: t0,
                station: s,
                visit_start: f0,
                view,
                fit: 100.0,
                roles: vec![role],
                width: 160,
                height: 90,
                words: Vec::new(),
            });
            Ok::<(), std::io::Error>(())
        };
        for (v, _) in views.iter().take(bounds.views_per_station) {
            for i in 0..bounds.per_view {
                let f = mine[i % mine.len()];
                push(Some(*v), Role::View, (f.0, f.1, f.2))?;
            }
        }
        for f in mine.iter().rev().take(bounds.visits_per_station) {
            push(None, Role::Visit, (f.0, f.1, f.2))?;
        }
    }
    let index = KeyframeIndex {
        format: "egomap-keyframes".into(),
        version: 1,
        bounds,
        thumbnail_max_side: 160,
        videos: vec!["monday".into(), "tuesday".into()],
        keyframes,
    };
    std::fs::write(out.join("keyframes.json"), serde_json::to_vec(&index)?)?;
    let inputs = ReportInputs::read(&out)?;
    let t0 = std::time::Instant::now();
    let html = egomap_report::render(&map, &inputs, "50 stations, 20 hours")?;
    let built = t0.elapsed();
    std::fs::write(out.join("report.html"), &html)?;
    println!(
        "{} stations, {n} visits, {} keyframes; report.html {} bytes, built in {:.2} s",
        map.num_stations(),
        index.keyframes.len(),
        html.len(),
        built.as_secs_f64()
    );
    Ok(())
}
