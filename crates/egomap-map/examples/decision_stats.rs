//! The evidence behind new-station decisions, visit by visit, on a world with ground truth.
//!
//! Builds a map from the ground-truth assignment (each annotated visit goes to its true
//! station, a label's first visit makes its station) and, before each visit is assigned,
//! prints what every hypothesis scored: per known station its log-likelihood gain over the
//! global mean-field view, and the visit's own-station gain. That is what tells a rule for
//! "new station" that separates revisits from first visits across worlds and vocabularies
//! from one that only fits the world it was tuned on.
//!
//! ```sh
//! cargo run --release -p egomap-map --example decision_stats -- VOCAB.egv \
//!     video_0.egq video_0.gt.csv [video_1.egq video_1.gt.csv ...] > stats.csv
//! ```
//!
//! Columns: video, visit, label, first (the label's first visit), frames, words, own (own
//! station's gain over the mean field), then per known station `gain:label` pairs joined by
//! `;` (log-likelihood gain over the mean field, nats). Detector rates: `P_DETECT`,
//! `P_REJECT` in the environment (default: fitted to the first visit, as the map does).

use std::collections::BTreeMap;
use std::path::Path;

mod support;

use egomap_format::{read_object, FileKind, FrameObservation, Vocabulary};
use egomap_map::{DetectorRates, Hypothesis, Map, MapParams, NewStationThreshold};
use support::{frames, visits, Res};

fn env(name: &str) -> Option<f64> {
    std::env::var(name).ok().and_then(|v| v.parse().ok())
}

fn main() -> Res<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() < 3 || args.len() % 2 == 0 {
        return Err(
            "usage: decision_stats VOCAB.egv FRAMES.egq GT.csv [FRAMES.egq GT.csv ...]".into(),
        );
    }
    let (_, vocab): (_, Vocabulary) = read_object(&args[0], FileKind::Vocabulary)?;
    let defaults = MapParams::default();
    let fixed = env("P_DETECT").is_some() || env("P_REJECT").is_some();
    let params = MapParams {
        p_detect: env("P_DETECT").unwrap_or(defaults.p_detect),
        p_reject: env("P_REJECT").unwrap_or(defaults.p_reject),
        detector: if fixed {
            DetectorRates::Fixed
        } else {
            DetectorRates::FitFirstVisit
        },
        new_station: NewStationThreshold::OwnStation { fraction: 0.5 },
        ..defaults
    };
    let mut map = Map::new(&vocab, params)?;
    let mut station_of: BTreeMap<String, u32> = BTreeMap::new();
    let mut labels: Vec<String> = Vec::new();
    println!("video,visit,label,first,frames,words,own,stations");
    for (v, pair) in args[1..].chunks(2).enumerate() {
        let fr = frames(Path::new(&pair[0]))?;
        let gt = visits(Path::new(&pair[1]))?;
        map.begin_video(&format!("video_{v}"))?;
        for (i, (a, b, label)) in gt.iter().enumerate() {
            let inside: Vec<&FrameObservation> = fr
                .iter()
                .filter(|f| f.frame_index >= *a && f.frame_index <= *b)
                .collect();
            if inside.is_empty() {
                continue;
            }
            map.begin_visit()?;
            for f in &inside {
                map.observe(f)?;
            }
            let sc = map.visit_scores().ok_or("no visit")?;
            let g = sc.mean_field;
            let known: Vec<String> = sc
                .station_log_likelihood
                .iter()
                .zip(&labels)
                .map(|(l, lab)| format!("{:.3}:{lab}", l - g))
                .collect();
            let first = !station_of.contains_key(label);
            println!(
                "{v},{i},{label},{},{},{},{:.3},{}",
                first as u8,
                sc.frames,
                sc.words,
                sc.own_station.unwrap_or(f64::NAN) - g,
                known.join(";")
            );
            let hyp = match station_of.get(label) {
                Some(&s) => Hypothesis::Known(s),
                None => Hypothesis::New,
            };
            let d = map.end_visit_as(hyp)?;
            if v == 0 && i == 0 {
                let p = map.params();
                eprintln!(
                    "detector: p_detect {:.4}, p_reject {:.4} ({:?})",
                    p.p_detect, p.p_reject, p.detector
                );
            }
            if d.is_new {
                station_of.insert(label.clone(), d.station);
                labels.push(label.clone());
            }
        }
    }
    Ok(())
}
