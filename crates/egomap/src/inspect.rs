//! `egomap inspect`: any intermediate file's header and a summary of its contents.

use std::path::Path;

use anyhow::{Context, Result};
use egomap_format::{
    read_object, EndStatus, FileKind, FrameObservation, MotionFrame, MotionSummary, SourceInfo,
    StreamReader, Vocabulary,
};

/// Print the header of `path` and a kind-specific summary.
pub fn inspect(path: &Path) -> Result<()> {
    let probe = StreamReader::<()>::open_any(path)?;
    let h = probe.header().clone();
    drop(probe);
    println!("file:       {}", path.display());
    println!("kind:       {} (.{})", h.kind, h.kind.extension());
    println!("format:     version {}", h.format_version);
    println!("written by: {}", h.producer);
    println!(
        "dims:       descriptor length {}, vocabulary size {}",
        h.dims.descriptor_len, h.dims.vocab_size
    );
    match h.kind {
        FileKind::Vocabulary => {
            let (_, v): (_, Vocabulary) = read_object(path, FileKind::Vocabulary)?;
            let s = &v.stats;
            println!(
                "descriptor: {} ({}-d), k = {}, seed {}",
                v.kind, v.dim, v.k, v.seed
            );
            println!(
                "training:   {} images used, {} skipped, {} without features",
                s.images_used,
                s.images_skipped.len(),
                s.images_without_features
            );
            for sk in s.images_skipped.iter().take(10) {
                println!("            skipped {}: {}", sk.path, sk.reason);
            }
            println!(
                "            {} descriptors extracted, {} trained on",
                s.descriptors_extracted, s.descriptors_trained
            );
            println!(
                "k-means:    {} iterations, final inertia {:.6e}, {:.1} s",
                s.iterations, s.final_inertia, s.seconds
            );
            let used = v.marginals.iter().filter(|&&m| m > 0.0).count();
            let mean = v.marginals.iter().sum::<f64>() / v.marginals.len().max(1) as f64;
            println!(
                "marginals:  mean P(e=1) {mean:.4}, {used} of {} words seen in training",
                v.k
            );
        }
        FileKind::Frames => {
            let mut r = StreamReader::<FrameObservation>::open(path, FileKind::Frames)?;
            let src: SourceInfo = r.preamble()?;
            print_source(&src);
            let (mut n, mut words, mut empty) = (0u64, 0u64, 0u64);
            let (mut first, mut last) = (None, None);
            while let Some(o) = r.next_record().context("reading records")? {
                n += 1;
                words += o.words.len() as u64;
                empty += u64::from(o.words.is_empty());
                first.get_or_insert(o.timestamp);
                last = Some(o.timestamp);
            }
            println!(
                "records:    {n} frames, {:.1} words per frame on average, {empty} without features",
                words as f64 / n.max(1) as f64
            );
            if let (Some(a), Some(b)) = (first, last) {
                println!("time span:  {a:.2} s to {b:.2} s");
            }
            print_end(r.trailer().map(|t| &t.status));
        }
        FileKind::Motion => {
            let mut r = StreamReader::<MotionFrame>::open(path, FileKind::Motion)?;
            let src: SourceInfo = r.preamble()?;
            print_source(&src);
            let (mut n, mut max_hat) = (0u64, f64::NEG_INFINITY);
            while let Some(m) = r.next_record().context("reading records")? {
                n += 1;
                max_hat = max_hat.max(m.beta_hat);
            }
            println!("records:    {n} frames, max smoothed zoom {max_hat:.5}");
            if let Some(s) = r.summary::<MotionSummary>()? {
                let visits = s
                    .segments
                    .iter()
                    .filter(|x| x.kind == egomap_format::SegmentKind::Visit)
                    .count();
                println!(
                    "segments:   {} ({visits} visits, {} transitions), {} fallback frames",
                    s.segments.len(),
                    s.segments.len() - visits,
                    s.fallback_frames
                );
            }
            print_end(r.trailer().map(|t| &t.status));
        }
        FileKind::Map => {
            let map = egomap_pipeline::files::load_map(path)?;
            let s = map.summary();
            let json = serde_json::to_string_pretty(&s)?;
            // The summary can be long (E, every view): show its head, point to the rest.
            let lines: Vec<&str> = json.lines().collect();
            println!("stations:   {}", map.num_stations());
            for l in lines.iter().take(40) {
                println!("  {l}");
            }
            if lines.len() > 40 {
                println!(
                    "  ... ({} more lines; `egomap map --json` writes it all)",
                    lines.len() - 40
                );
            }
        }
        _ => {}
    }
    Ok(())
}

fn print_source(s: &SourceInfo) {
    println!(
        "source:     {} ({}x{}, {:.3} fps, {} frames), processed at {:.3} fps",
        s.source,
        s.width,
        s.height,
        s.fps,
        s.frame_count.map_or("?".to_string(), |c| c.to_string()),
        s.processed_fps
    );
}

fn print_end(status: Option<&EndStatus>) {
    match status {
        Some(EndStatus::Complete) => println!("status:     complete"),
        Some(EndStatus::Stopped { reason }) => println!("status:     STOPPED EARLY: {reason}"),
        None => println!("status:     unknown"),
    }
}
