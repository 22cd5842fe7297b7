//! How much of a visit each station explains, frame by frame, on a world with ground truth.
//!
//! For every annotated visit, a map is learnt from all the *other* visits by their true
//! stations (in chronological order, as the revision relearns a map), and the visit is
//! localised against it. Per known station it prints the visit's gain over the map's
//! mean field (G_m, as in `decision_stats`), the visit's own-station gain (G_own), and two
//! coverages: the share of the visit's frames whose gain under the station is at least the
//! own station's gain for that frame (`cover1`), and at least half of it (`cover_half`).
//! This is what tells whether "a station explains part of the visit as well as the visit
//! explains itself" (two sides of one room) separates from "a station explains all of it
//! half as well" (look-alike rooms).
//!
//! ```sh
//! cargo run --release -p egomap-map --example coverage_stats -- VOCAB.egv \
//!     video_0.egq video_0.gt.csv [video_1.egq video_1.gt.csv ...] > coverage.csv
//! ```
//!
//! Columns: video, visit, label, frames, own, station (its true label), same (1 when it is
//! the visit's own label), gain, cover1, cover_half. The detector rates are fitted to the
//! first visit once, as the map does, and then fixed for every leave-one-out map.

use std::collections::BTreeMap;
use std::path::Path;

mod support;

use egomap_format::{read_object, FileKind, FrameObservation, Vocabulary};
use egomap_map::{DetectorRates, Hypothesis, Map, MapParams, NewStationThreshold};
use support::{frames, visits, Res};

/// One annotated visit: its video, its frames and its label.
struct Visit {
    video: usize,
    index: usize,
    label: String,
    frames: Vec<FrameObservation>,
}

fn read_visits(args: &[String]) -> Res<Vec<Visit>> {
    let mut out = Vec::new();
    for (v, pair) in args.chunks(2).enumerate() {
        let fr = frames(Path::new(&pair[0]))?;
        for (i, (a, b, label)) in visits(Path::new(&pair[1]))?.into_iter().enumerate() {
            let inside: Vec<FrameObservation> = fr
                .iter()
                .filter(|f| f.frame_index >= a && f.frame_index <= b)
                .cloned()
                .collect();
            if !inside.is_empty() {
                out.push(Visit {
                    video: v,
                    index: i,
                    label,
                    frames: inside,
                });
            }
        }
    }
    Ok(out)
}

/// A map learnt from `visits` except `skip`, each joining its true station; the labels of
/// its stations by id.
fn map_without(
    vocab: &Vocabulary,
    params: &MapParams,
    visits: &[Visit],
    skip: Option<usize>,
) -> Res<(Map, Vec<String>)> {
    let mut map = Map::new(vocab, params.clone())?;
    let mut station_of: BTreeMap<&str, u32> = BTreeMap::new();
    let mut labels = Vec::new();
    let mut video = usize::MAX;
    for (j, v) in visits.iter().enumerate() {
        if Some(j) == skip {
            continue;
        }
        if v.video != video {
            map.begin_video(&format!("video_{}", v.video))?;
            video = v.video;
        }
        map.begin_visit()?;
        for f in &v.frames {
            map.observe(f)?;
        }
        let hyp = match station_of.get(v.label.as_str()) {
            Some(&s) => Hypothesis::Known(s),
            None => Hypothesis::New,
        };
        let d = map.end_visit_as(hyp)?;
        if d.is_new {
            station_of.insert(&v.label, d.station);
            labels.push(v.label.clone());
        }
    }
    Ok((map, labels))
}

fn main() -> Res<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() < 3 || args.len() % 2 == 0 {
        return Err(
            "usage: coverage_stats VOCAB.egv FRAMES.egq GT.csv [FRAMES.egq GT.csv ...]".into(),
        );
    }
    let (_, vocab): (_, Vocabulary) = read_object(&args[0], FileKind::Vocabulary)?;
    let visits = read_visits(&args[1..])?;
    let mut params = MapParams {
        new_station: NewStationThreshold::OwnStation { fraction: 0.5 },
        ..MapParams::default()
    };
    // The rates the map would fit to its first visit, then fixed for every map below.
    let (full, _) = map_without(&vocab, &params, &visits, None)?;
    params.p_detect = full.params().p_detect;
    params.p_reject = full.params().p_reject;
    params.detector = DetectorRates::Fixed;
    eprintln!(
        "detector: p_detect {:.4}, p_reject {:.4}; {} visits",
        params.p_detect,
        params.p_reject,
        visits.len()
    );
    println!("video,visit,label,frames,own,station,same,gain,cover1,cover_half,half");
    for (i, v) in visits.iter().enumerate() {
        let (mut map, labels) = map_without(&vocab, &params, &visits, Some(i))?;
        map.begin_video("scratch")?;
        map.begin_visit()?;
        let m = labels.len();
        let (mut prev_ll, mut prev_g, mut prev_own) = (vec![0.0; m], 0.0, 0.0);
        let mut per_frame: Vec<(Vec<f64>, f64)> = Vec::new();
        for f in &v.frames {
            map.observe(f)?;
            let sc = map.visit_scores().ok_or("no visit")?;
            let own = sc.own_station.unwrap_or(f64::NAN);
            let dg = sc.mean_field - prev_g;
            let gains: Vec<f64> = sc
                .station_log_likelihood
                .iter()
                .zip(&prev_ll)
                .map(|(l, p)| l - p - dg)
                .collect();
            per_frame.push((gains, own - prev_own - dg));
            prev_ll = sc.station_log_likelihood.clone();
            prev_g = sc.mean_field;
            prev_own = own;
        }
        let sc = map.visit_scores().ok_or("no visit")?;
        map.abort_visit();
        let own = sc.own_station.unwrap_or(f64::NAN) - sc.mean_field;
        let n = per_frame.len() as f64;
        // The visit's first half as a station, scoring its second half.
        let half = {
            let (mut map, _) = map_without(&vocab, &params, &visits, Some(i))?;
            map.begin_video("halves")?;
            let mid = v.frames.len() / 2;
            map.begin_visit()?;
            for f in &v.frames[..mid] {
                map.observe(f)?;
            }
            map.end_visit_as(Hypothesis::New)?;
            map.begin_visit()?;
            for f in &v.frames[mid..] {
                map.observe(f)?;
            }
            let sc = map.visit_scores().ok_or("no visit")?;
            map.abort_visit();
            let last = sc.station_log_likelihood.len() - 1;
            (sc.station_log_likelihood[last] - sc.mean_field)
                / (sc.own_station.unwrap_or(f64::NAN) - sc.mean_field)
        };
        for (k, label) in labels.iter().enumerate() {
            let gain = sc.station_log_likelihood[k] - sc.mean_field;
            let c1 = per_frame.iter().filter(|(g, o)| g[k] >= *o).count() as f64 / n;
            let ch = per_frame.iter().filter(|(g, o)| g[k] >= 0.5 * o).count() as f64 / n;
            println!(
                "{},{},{},{},{own:.3},{label},{},{gain:.3},{c1:.4},{ch:.4},{half:.4}",
                v.video,
                v.index,
                v.label,
                v.frames.len(),
                (*label == v.label) as u8,
            );
        }
    }
    Ok(())
}
