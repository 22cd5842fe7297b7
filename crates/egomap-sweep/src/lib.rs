//! The experiment of paper Fig. 3 (`egomap sweep`) as a library: the full model and the
//! one-view ablation (§7.4) over a range of one model parameter (or a grid of two), the
//! offline k-means baseline over k, each with automatic and manual segmentation; a CSV of
//! every run and the figure AMI against the number of learned stations, plus heat maps for
//! a grid.
//!
//! Every run starts a fresh map and feeds it every video in order (several videos continue
//! one map), and is scored on all videos pooled (§7.3 matching per video, one contingency
//! table). Quantised frames are read once into memory and shared by all runs, which run in
//! parallel. Written up in `docs/sweep.md`.
#![deny(missing_docs)]

use std::collections::BTreeSet;
use std::convert::Infallible;
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};

use egomap_eval::{
    evaluate_matching, kmeans_baseline, visit_mean_vectors, EvalReport, FigureOptions, Heatmap,
    Matching, PredictedVisit, SweepFigure, SweepMarker, SweepPoint, SweepSeries,
};
use egomap_format::{FrameObservation, Segment, SegmentKind, Vocabulary};
use egomap_map::{
    run_stream, DetectorRates, Event, FinalVisit, Map, MapParams, NewStationThreshold,
};
use egomap_pipeline::ThresholdKind;
use rayon::prelude::*;

use error::{bail, ensure, Context};
pub use error::{Error, Result};

mod error;

use egomap_pipeline::atomic::AtomicFile;
use egomap_pipeline::files;
use egomap_pipeline::naming::{unique_video_name, video_name};
use egomap_pipeline::progress::Progress;
use egomap_pipeline::ModelParams;

/// A model parameter a sweep can vary.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum SweepParam {
    /// The new-station threshold's number (its form is --threshold-kind).
    Threshold,
    /// Detector true-positive rate P(z=1|e=1).
    PDetect,
    /// Detector true-negative rate P(z=0|e=0).
    PReject,
    /// Prior count of every view and station transition (paper §6.5: 5).
    PriorCount,
    /// Views with fewer updates are deleted (authors' code: 3).
    MinViewUpdates,
    /// Growth of the mean-field margin with the map, per √(2 ln M) (MapParams::margin_growth).
    MarginGrowth,
}

impl SweepParam {
    fn name(self) -> &'static str {
        match self {
            SweepParam::Threshold => "threshold",
            SweepParam::PDetect => "p-detect",
            SweepParam::PReject => "p-reject",
            SweepParam::PriorCount => "prior-count",
            SweepParam::MinViewUpdates => "min-view-updates",
            SweepParam::MarginGrowth => "margin-growth",
        }
    }

    /// The axis label of figures.
    fn label(self, kind: ThresholdKind) -> String {
        match self {
            SweepParam::Threshold => match kind {
                ThresholdKind::ExpectedPrior => "log T offset (nats/frame)".into(),
                ThresholdKind::PerFrame => "log T (nats/frame)".into(),
                ThresholdKind::PerWord => "log T / D (nats/word)".into(),
                ThresholdKind::Relative => "margin over prior view (nats/word)".into(),
                ThresholdKind::MeanField => "margin over mean field (nats/word)".into(),
                ThresholdKind::OwnStation => "share of the visit's own-station gain".into(),
            },
            SweepParam::PDetect => "P(z=1|e=1)".into(),
            SweepParam::PReject => "P(z=0|e=0)".into(),
            SweepParam::PriorCount => "transition prior count".into(),
            SweepParam::MinViewUpdates => "minimum view updates".into(),
            SweepParam::MarginGrowth => "margin growth (nats/word per √(2 ln M))".into(),
        }
    }

    /// Every parameter, in the order their names are listed.
    const ALL: [SweepParam; 6] = [
        SweepParam::Threshold,
        SweepParam::PDetect,
        SweepParam::PReject,
        SweepParam::PriorCount,
        SweepParam::MinViewUpdates,
        SweepParam::MarginGrowth,
    ];

    /// The parameter named `s` (as `--param` spells it, in any case).
    fn parse(s: &str) -> Result<SweepParam> {
        SweepParam::ALL
            .into_iter()
            .find(|p| p.name().eq_ignore_ascii_case(s))
            .ok_or_else(|| {
                Error::Message(format!(
                    "unknown parameter {s:?} (one of threshold, p-detect, p-reject, prior-count, \
                     min-view-updates, margin-growth)"
                ))
            })
    }

    /// `base` with this parameter set to `v`, validated.
    fn apply(self, base: &MapParams, v: f64) -> Result<MapParams> {
        let mut p = base.clone();
        match self {
            SweepParam::Threshold => p.new_station = p.new_station.with_value(v),
            SweepParam::PDetect => {
                p.p_detect = v;
                p.detector = DetectorRates::Fixed;
            }
            SweepParam::PReject => {
                p.p_reject = v;
                p.detector = DetectorRates::Fixed;
            }
            SweepParam::PriorCount => p.transition_prior_count = v,
            SweepParam::MarginGrowth => p.margin_growth = v,
            SweepParam::MinViewUpdates => {
                ensure!(
                    v >= 0.0 && v.fract() == 0.0 && v <= 1e9,
                    "min-view-updates must be a whole number >= 0, got {v}"
                );
                p.min_view_updates = v as u64;
            }
        }
        p.validate()
            .with_context(|| format!("{} = {v}", self.name()))?;
        Ok(p)
    }
}

/// A method of Fig. 3.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum Method {
    /// The full model: stations with view graphs.
    Full,
    /// The ablation of §7.4: at most one view per station.
    OneView,
    /// Offline k-means on per-visit mean binary word vectors, over k.
    Kmeans,
    /// The map's default decision, what `egomap map` does with no model flag: one run per
    /// segmentation, a row of sweep.csv and a labelled cross on the figure.
    Default,
}

impl Method {
    fn name(self) -> &'static str {
        match self {
            Method::Full => "full",
            Method::OneView => "one-view",
            Method::Kmeans => "kmeans",
            Method::Default => "default",
        }
    }

    fn legend(self) -> &'static str {
        match self {
            Method::Full => "full model",
            Method::OneView => "one view per station",
            Method::Kmeans => "k-means",
            Method::Default => "default decision",
        }
    }
}

/// Which segmentations to run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum SegChoice {
    /// The --segments files (from `egomap segment`).
    Auto,
    /// The ground-truth segments of the --gt files.
    Manual,
    /// Both (needs --segments).
    Both,
}

/// One video: its frames in memory, its ground truth and its automatic segments.
#[derive(Debug)]
struct Video {
    name: String,
    frames: Vec<FrameObservation>,
    truth: Vec<Segment>,
    auto: Option<Vec<Segment>>,
}

/// A segmentation: its name and, per video, the segments the runs use.
#[derive(Debug)]
struct Segmentation {
    name: &'static str,
    per_video: Vec<Vec<Segment>>,
}

/// One run's scores (None: nothing matched the ground truth).
#[derive(Clone, Debug)]
struct Outcome {
    method: Method,
    segmentation: &'static str,
    value: f64,
    value2: Option<f64>,
    visits: usize,
    stations: usize,
    /// Views of the final map, in all and at most in one station (model runs only).
    views: Option<(usize, usize)>,
    scores: Option<RowScores>,
}

#[derive(Clone, Copy, Debug)]
struct RowScores {
    ami: f64,
    nmi: f64,
    ari: f64,
    purity: f64,
}

impl RowScores {
    fn of(r: &EvalReport) -> Self {
        RowScores {
            ami: r.ami(),
            nmi: r.scores.nmi.max,
            ari: r.scores.ari,
            purity: r.scores.purity,
        }
    }
}

/// Parses FROM:TO:COUNT or a comma list.
fn parse_range(s: &str) -> Result<Vec<f64>> {
    let num = |x: &str| -> Result<f64> {
        let v: f64 = x
            .trim()
            .parse()
            .with_context(|| format!("{x:?} is not a number (in {s:?})"))?;
        ensure!(v.is_finite(), "{x:?} is not finite");
        Ok(v)
    };
    let parts: Vec<&str> = s.split(':').collect();
    let values = match parts.as_slice() {
        [one] => one.split(',').map(num).collect::<Result<Vec<_>>>()?,
        [a, b, n] => {
            let (a, b) = (num(a)?, num(b)?);
            let n: usize = n
                .trim()
                .parse()
                .with_context(|| format!("count {n:?} in {s:?}"))?;
            ensure!((1..=10_000).contains(&n), "count {n} in {s:?} (1 to 10000)");
            if n == 1 {
                vec![a]
            } else {
                (0..n)
                    .map(|i| {
                        let v = a + (b - a) * i as f64 / (n - 1) as f64;
                        // Tidy 0.30000000000000004 into 0.3 for the CSV and the ticks.
                        (v * 1e12).round() / 1e12
                    })
                    .collect()
            }
        }
        _ => bail!("range {s:?}: expected FROM:TO:COUNT or a,b,c"),
    };
    ensure!(!values.is_empty(), "range {s:?} is empty");
    Ok(values)
}

/// Margins (nats per present word) of the default threshold sweep: dense near 0, where
/// the margin kinds change decisions fastest, and out to where every visit is new.
const DEFAULT_MARGINS: [f64; 17] = [
    -0.1, -0.05, -0.02, 0.0, 0.01, 0.02, 0.05, 0.1, 0.2, 0.35, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 5.0,
];

/// Frame statistics the default constant-threshold range is placed with.
#[derive(Clone, Copy, Debug)]
struct FrameStats {
    /// Mean log-likelihood of a frame under the prior view (every word at its marginal).
    prior_ll: f64,
    /// Mean number of words per frame.
    words: f64,
    /// The ExpectedPrior threshold's log T at offset 0.
    expected_prior: f64,
    /// Vocabulary size.
    d: usize,
}

fn frame_stats(videos: &[Video], vocab: &Vocabulary, base: &MapParams) -> Result<FrameStats> {
    let with = |t: NewStationThreshold| -> Result<Map> {
        let p = MapParams {
            new_station: t,
            ..base.clone()
        };
        Ok(Map::from_marginals(vocab.marginals.clone(), 0, p)?)
    };
    let relative = with(NewStationThreshold::RelativeToPrior { margin: 0.0 })?;
    let expected = with(NewStationThreshold::ExpectedPrior { offset: 0.0 })?;
    let (mut ll, mut words, mut n) = (0.0, 0.0, 0usize);
    for f in videos.iter().flat_map(|v| &v.frames) {
        ll += relative.new_station_log_t(&f.words)?;
        words += f.words.len() as f64;
        n += 1;
    }
    ensure!(n > 0, "the frame files hold no frames");
    Ok(FrameStats {
        prior_ll: ll / n as f64,
        words: words / n as f64,
        expected_prior: expected.new_station_log_t(&[])?,
        d: vocab.k as usize,
    })
}

/// The default values of `param`. The mean-field margin takes 0 to 0.25 in steps of 0.005:
/// on the synthetic worlds one station to every visit new, with the true count's window
/// 0.015 wide on a hard world (docs/results.md). The relative margin takes
/// [`DEFAULT_MARGINS`] directly; constant thresholds (a log T per frame) are placed where
/// those margins would put the average frame: log T = (mean prior-view log-likelihood) +
/// margin × (mean words per frame).
fn default_values(param: SweepParam, kind: ThresholdKind, stats: &FrameStats) -> Vec<f64> {
    let tidy = |v: f64| (v * 1e6).round() / 1e6;
    match param {
        SweepParam::Threshold if kind == ThresholdKind::MeanField => {
            (0..=50).map(|i| tidy(0.005 * i as f64)).collect()
        }
        SweepParam::Threshold if kind == ThresholdKind::OwnStation => {
            (0..=19).map(|i| tidy(0.05 * i as f64)).collect()
        }
        SweepParam::Threshold => DEFAULT_MARGINS
            .iter()
            .map(|&m| {
                let log_t = stats.prior_ll + m * stats.words;
                match kind {
                    ThresholdKind::Relative
                    | ThresholdKind::MeanField
                    | ThresholdKind::OwnStation => m,
                    ThresholdKind::PerFrame => tidy(log_t),
                    ThresholdKind::PerWord => tidy(log_t / stats.d.max(1) as f64),
                    ThresholdKind::ExpectedPrior => tidy(log_t - stats.expected_prior),
                }
            })
            .collect(),
        SweepParam::PDetect => (0..14).map(|i| tidy(0.3 + 0.05 * i as f64)).collect(),
        SweepParam::PReject => vec![0.5, 0.6, 0.68, 0.8, 0.9, 0.95, 0.98, 0.99, 0.995, 0.999],
        SweepParam::PriorCount => vec![0.1, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0],
        SweepParam::MinViewUpdates => (1..=8).map(f64::from).collect(),
        SweepParam::MarginGrowth => (0..=8).map(|i| tidy(0.005 * i as f64)).collect(),
    }
}

/// Segments covering every frame up to `last_frame`: gaps (an annotation need not cover
/// every frame) become transitions, which the map skips and the evaluation ignores.
fn cover(segments: &[Segment], last_frame: u64) -> Vec<Segment> {
    let gap = |a: u64, b: u64| Segment {
        start_frame: a,
        end_frame: b,
        kind: SegmentKind::Transition,
        label: None,
    };
    let mut out = Vec::with_capacity(segments.len() + 2);
    let mut next = 0u64;
    for s in segments {
        if s.start_frame > next {
            out.push(gap(next, s.start_frame - 1));
        }
        out.push(s.clone());
        next = s.end_frame.saturating_add(1);
    }
    if next <= last_frame {
        out.push(gap(next, last_frame));
    }
    out
}

/// One model run: a fresh map over every video in order, scored on all videos pooled.
fn run_model(
    videos: &[Video],
    seg: &Segmentation,
    marginals: &[f64],
    fingerprint: u64,
    params: MapParams,
    progress: &Progress,
) -> Result<Outcome0> {
    const BATCH: u64 = 256;
    let mut map = Map::from_marginals(marginals.to_vec(), fingerprint, params)?;
    let mut per_video = Vec::with_capacity(videos.len());
    for (v, segments) in videos.iter().zip(&seg.per_video) {
        let mut predicted = Vec::new();
        let mut n = 0u64;
        let mut sink = |e: Event| match e {
            Event::Visit(r) => predicted.push(PredictedVisit {
                video: Some(v.name.clone()),
                start_frame: r.start_frame,
                end_frame: r.end_frame,
                station: r.station.to_string(),
            }),
            Event::Frame(_) => {
                n += 1;
                if n % BATCH == 0 {
                    progress.inc(BATCH);
                }
            }
            _ => {}
        };
        run_stream(
            &mut map,
            v.frames.iter().cloned().map(Ok::<_, Infallible>),
            segments,
            &v.name,
            &mut sink,
        )
        .with_context(|| format!("mapping {} ({} segmentation)", v.name, seg.name))?;
        progress.inc(n % BATCH);
        per_video.push(predicted);
    }
    if let Some(fin) = map.final_visits() {
        final_assignments(&fin, &mut per_video)?;
    }
    let mut matching = Matching::default();
    let mut visits = 0;
    for (v, predicted) in videos.iter().zip(&per_video) {
        visits += predicted.len();
        matching.add_video(predicted, &v.truth)?;
    }
    let mut views = (0, 0);
    for s in 0..map.num_stations() {
        let n = map.num_views(s as egomap_map::StationId)?;
        views = (views.0 + n, views.1.max(n));
    }
    Ok((visits, Some(views), evaluate_matching(matching).ok()))
}

/// Replace the online decisions by the map's final assignment of every visit
/// ([`Map::final_visits`], for a map that revises past decisions): the final visit of the
/// same video whose first observed frame lies in the predicted visit's segment.
fn final_assignments(fin: &[FinalVisit], per_video: &mut [Vec<PredictedVisit>]) -> Result<()> {
    for predicted in per_video.iter_mut() {
        for p in predicted.iter_mut() {
            let video = p.video.as_deref().unwrap_or_default();
            let Some(v) = fin.iter().find(|v| {
                v.record.video_id == video
                    && (p.start_frame..=p.end_frame).contains(&v.record.start_frame)
            }) else {
                bail!(
                    "no visit of the final map starts in frames {}–{} of {video}",
                    p.start_frame,
                    p.end_frame
                );
            };
            p.station = v.station.to_string();
        }
    }
    Ok(())
}

/// The k-means baseline's data for one segmentation: one mean binary word vector per
/// visit with at least one frame (as the map skips empty visits), and each vector's owner.
struct VisitVectors {
    vectors: Vec<Vec<f64>>,
    owners: Vec<(usize, Segment)>,
}

fn visit_vectors(videos: &[Video], seg: &Segmentation, d: usize) -> Result<VisitVectors> {
    let mut vectors = Vec::new();
    let mut owners = Vec::new();
    for (vi, (v, segments)) in videos.iter().zip(&seg.per_video).enumerate() {
        let visits: Vec<Segment> = segments
            .iter()
            .filter(|s| s.kind == SegmentKind::Visit)
            .cloned()
            .collect();
        let (m, counts) = visit_mean_vectors(&v.frames, &visits, d)?;
        for ((x, c), s) in m.into_iter().zip(counts).zip(visits) {
            if c > 0 {
                vectors.push(x);
                owners.push((vi, s));
            }
        }
    }
    // Words absent from every visit add nothing to any distance: drop them (exact) so
    // k-means works in the words the visits use, not the whole vocabulary.
    let used: Vec<usize> = (0..d)
        .filter(|&j| vectors.iter().any(|x| x[j] != 0.0))
        .collect();
    for x in &mut vectors {
        *x = used.iter().map(|&j| x[j]).collect();
    }
    Ok(VisitVectors { vectors, owners })
}

fn run_kmeans(videos: &[Video], data: &VisitVectors, k: usize, seed: u64) -> Result<Outcome0> {
    let labels = kmeans_baseline(&data.vectors, k, seed)?;
    let mut per_video: Vec<Vec<PredictedVisit>> = vec![Vec::new(); videos.len()];
    for ((vi, s), l) in data.owners.iter().zip(&labels) {
        per_video[*vi].push(PredictedVisit {
            video: Some(videos[*vi].name.clone()),
            start_frame: s.start_frame,
            end_frame: s.end_frame,
            station: l.to_string(),
        });
    }
    let mut matching = Matching::default();
    for (v, p) in videos.iter().zip(&per_video) {
        matching.add_video(p, &v.truth)?;
    }
    Ok((labels.len(), None, evaluate_matching(matching).ok()))
}

/// A run's visit count, views (model runs) and evaluation (None: nothing matched).
type Outcome0 = (usize, Option<(usize, usize)>, Option<EvalReport>);

fn outcome(
    method: Method,
    segmentation: &'static str,
    value: f64,
    value2: Option<f64>,
    (visits, views, report): Outcome0,
) -> Outcome {
    Outcome {
        method,
        segmentation,
        value,
        value2,
        visits,
        views,
        stations: report.as_ref().map_or(0, |r| r.learned_station_count()),
        scores: report.as_ref().map(RowScores::of),
    }
}

/// A number for the CSV and tick labels: shortest form that reads back exactly.
fn num(v: f64) -> String {
    egomap_format::decimal(v)
}

fn write_csv(
    path: &Path,
    rows: &[Outcome],
    param: SweepParam,
    grid: Option<SweepParam>,
) -> Result<()> {
    let mut out = String::from("method,segmentation,param,value,");
    if grid.is_some() {
        out.push_str("param2,value2,");
    }
    out.push_str("stations,visits,views,max_views,ami,nmi,ari,purity\n");
    for r in rows {
        let (pname, p2) = if r.method == Method::Kmeans {
            ("k", None)
        } else if r.method == Method::Default {
            // The default's own threshold number (its kind need not be the swept one).
            ("default", None)
        } else {
            (param.name(), grid)
        };
        let _ = write!(
            out,
            "{},{},{pname},{},",
            r.method.name(),
            r.segmentation,
            num(r.value)
        );
        if grid.is_some() {
            match (p2, r.value2) {
                (Some(p2), Some(v2)) => {
                    let _ = write!(out, "{},{},", p2.name(), num(v2));
                }
                _ => out.push_str(",,"),
            }
        }
        let _ = write!(out, "{},{},", r.stations, r.visits);
        match r.views {
            Some((all, most)) => {
                let _ = write!(out, "{all},{most},");
            }
            None => out.push_str(",,"),
        }
        match r.scores {
            Some(s) => {
                let _ = writeln!(
                    out,
                    "{:.6},{:.6},{:.6},{:.6}",
                    s.ami, s.nmi, s.ari, s.purity
                );
            }
            None => out.push_str(",,,\n"),
        }
    }
    let mut f = AtomicFile::create(path)?;
    f.write_all(out.as_bytes())
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(f.commit()?)
}

fn seg_legend(name: &str) -> &'static str {
    if name == "auto" {
        "automatic segmentation"
    } else {
        "manual segmentation"
    }
}

/// Series of Fig. 3: one per (method, segmentation). With a grid, each station count keeps
/// its best AMI over the grid (the upper envelope), so the lines stay readable.
fn sweep_series(rows: &[Outcome], segs: &[&'static str], grid: bool) -> Vec<SweepSeries> {
    let mut series = Vec::new();
    for &seg in segs {
        for method in [Method::Full, Method::OneView, Method::Kmeans] {
            let pts: Vec<SweepPoint> = rows
                .iter()
                .filter(|r| r.method == method && r.segmentation == seg)
                .filter_map(|r| {
                    r.scores.map(|s| SweepPoint {
                        stations: r.stations as f64,
                        ami: s.ami,
                    })
                })
                .collect();
            if pts.is_empty() {
                continue;
            }
            let points = if grid && method != Method::Kmeans {
                let mut best: std::collections::BTreeMap<u64, f64> = Default::default();
                for p in &pts {
                    let e = best.entry(p.stations as u64).or_insert(f64::NEG_INFINITY);
                    *e = e.max(p.ami);
                }
                best.into_iter()
                    .map(|(s, ami)| SweepPoint {
                        stations: s as f64,
                        ami,
                    })
                    .collect()
            } else {
                pts
            };
            let envelope = if grid && method != Method::Kmeans {
                ", best over grid"
            } else {
                ""
            };
            series.push(SweepSeries {
                method: if segs.len() > 1 {
                    format!("{} ({}{envelope})", method.legend(), seg_legend(seg))
                } else {
                    format!("{}{envelope}", method.legend())
                },
                points,
            });
        }
    }
    series
}

#[allow(clippy::too_many_arguments)]
fn write_heatmaps(
    out: &Path,
    rows: &[Outcome],
    segs: &[&'static str],
    param: SweepParam,
    values: &[f64],
    p2: SweepParam,
    values2: &[f64],
    kind: ThresholdKind,
    opts: &FigureOptions,
) -> Result<Vec<PathBuf>> {
    let mut written = Vec::new();
    let (nx, ny) = (values.len(), values2.len());
    for &seg in segs {
        for method in [Method::Full, Method::OneView] {
            let cells: Vec<&Outcome> = rows
                .iter()
                .filter(|r| r.method == method && r.segmentation == seg)
                .collect();
            if cells.is_empty() {
                continue;
            }
            let mut ami = vec![f64::NAN; nx * ny];
            let mut stations = vec![f64::NAN; nx * ny];
            let mut text = vec!["–".to_string(); nx * ny];
            let mut st_text = vec!["–".to_string(); nx * ny];
            for r in cells {
                let xi = values.iter().position(|&v| v == r.value);
                let yi = r
                    .value2
                    .and_then(|v2| values2.iter().position(|&v| v == v2));
                let (Some(xi), Some(yi)) = (xi, yi) else {
                    continue;
                };
                let i = yi * nx + xi;
                stations[i] = r.stations as f64;
                st_text[i] = r.stations.to_string();
                if let Some(s) = r.scores {
                    ami[i] = s.ami;
                    text[i] = format!("{:.2} ({})", s.ami, r.stations);
                }
            }
            let xt: Vec<String> = values.iter().map(|&v| num(v)).collect();
            let yt: Vec<String> = values2.iter().map(|&v| num(v)).collect();
            let what = format!("{}, {}", method.legend(), seg_legend(seg));
            // Fixed scales: AMI on [0, 1] (lower if a run scored below chance), stations from
            // 1, so equal cells do not get an arbitrary colour band around their value.
            let lo = ami
                .iter()
                .copied()
                .filter(|v| v.is_finite())
                .fold(0.0, f64::min);
            let top = stations
                .iter()
                .copied()
                .filter(|v| v.is_finite())
                .fold(2.0, f64::max);
            let mut h = Heatmap::new(
                param.label(kind),
                xt.clone(),
                p2.label(kind),
                yt.clone(),
                ami,
            )?;
            h.range = Some((lo, 1.0));
            h.title = format!("AMI (learned stations): {what}");
            h.cell_text = Some(text);
            let mut hs = Heatmap::new(param.label(kind), xt, p2.label(kind), yt, stations)?;
            hs.title = format!("Learned stations: {what}");
            hs.value_label = "stations".into();
            hs.range = Some((1.0, top));
            hs.cell_text = Some(st_text);
            let stem = format!("grid-{}-{seg}", method.name());
            for (fig, suffix) in [(&h, "ami"), (&hs, "stations")] {
                for ext in ["png", "svg"] {
                    let p = out.join(format!("{stem}-{suffix}.{ext}"));
                    fig.render(&p, opts)
                        .with_context(|| format!("drawing {}", p.display()))?;
                    written.push(p);
                }
            }
        }
    }
    Ok(written)
}

/// What a sweep is asked to do: its inputs, the parameter (or two) to sweep over which
/// values, the methods and segmentations to run, and where to write. Checked by
/// [`SweepParams::validate`] once, when the sweep is prepared.
#[derive(Clone, Debug)]
pub struct SweepParams {
    /// Quantised frames (.egq), one per video, in the order they continue one map.
    pub frames: Vec<PathBuf>,
    /// Ground-truth annotation CSVs, one per video (same order as `frames`).
    pub gt: Vec<PathBuf>,
    /// Automatic segments (.egs, or an annotation .csv), one per video, or none.
    pub segments: Vec<PathBuf>,
    /// The vocabulary the frames were quantised with.
    pub vocab: PathBuf,
    /// Output folder (created): sweep.csv, sweep.png, sweep.svg, heat maps for a grid.
    pub output: PathBuf,
    /// The model parameter to sweep.
    pub param: SweepParam,
    /// Its values: FROM:TO:COUNT or a list a,b,c (None: chosen per parameter and
    /// threshold kind to span one to many stations).
    pub values: Option<String>,
    /// A second parameter and its values, PARAM=RANGE (RANGE as `values`, or empty for the
    /// default): the full grid, with heat maps.
    pub grid: Option<String>,
    /// Methods to run.
    pub methods: Vec<Method>,
    /// Segmentations to run (None: both with `segments`, else manual).
    pub segmentation: Option<SegChoice>,
    /// Largest k of the k-means baseline (None: the larger of twice the true station count
    /// and the most stations a model run learned, at most the number of visits).
    pub kmeans_max: Option<usize>,
    /// Seed of the k-means baseline.
    pub seed: u64,
    /// Parallel runs (None: one per core).
    pub jobs: Option<usize>,
    /// No progress bar.
    pub quiet: bool,
    /// The model's parameters the swept values change.
    pub model: ModelParams,
}

impl SweepParams {
    /// Refuse inputs that do not fit together, saying which.
    pub fn validate(&self) -> Result<()> {
        ensure!(
            self.frames.len() == self.gt.len(),
            "{} --frames files but {} --gt files: give one annotation per video",
            self.frames.len(),
            self.gt.len()
        );
        ensure!(
            self.segments.is_empty() || self.segments.len() == self.frames.len(),
            "{} --frames files but {} --segments files: give one per video",
            self.frames.len(),
            self.segments.len()
        );
        ensure!(
            !self.model.one_view,
            "--one-view does not apply to a sweep: the ablation is a method (--methods one-view)"
        );
        ensure!(
            self.seg_choice() == SegChoice::Manual || !self.segments.is_empty(),
            "automatic segmentation needs --segments"
        );
        ensure!(!self.methods.is_empty(), "no method to run");
        Ok(())
    }

    /// The segmentations asked for, or their default.
    fn seg_choice(&self) -> SegChoice {
        self.segmentation.unwrap_or(if self.segments.is_empty() {
            SegChoice::Manual
        } else {
            SegChoice::Both
        })
    }
}

/// A sweep ready to run: its inputs read into memory, its runs laid out, its output folder
/// made.
#[derive(Debug)]
pub struct Sweep {
    cmd: SweepParams,
    methods: BTreeSet<Method>,
    grid: Option<(SweepParam, String)>,
    vocab: Vocabulary,
    videos: Vec<Video>,
    true_count: usize,
    segs: Vec<Segmentation>,
    values: Vec<f64>,
    values2: Option<Vec<f64>>,
    settings: Vec<(f64, Option<f64>, MapParams)>,
    kind: ThresholdKind,
    pool: rayon::ThreadPool,
}

/// One model run to make: the segmentation (by index), the method, the swept value(s) and
/// the map's parameters.
type ModelJob = (usize, Method, f64, Option<f64>, MapParams);

/// How a sweep ended.
#[derive(Debug)]
pub enum SweepEnd {
    /// Every run was made: the files written (CSV, figures, heat maps).
    Complete {
        /// The files written.
        written: Vec<PathBuf>,
    },
    /// A signal stopped it: the runs that finished are in `partial_csv`, no figure was
    /// drawn and an earlier complete sweep's files stay.
    Interrupted {
        /// Runs not made.
        skipped: usize,
        /// The CSV of the runs that finished.
        partial_csv: PathBuf,
    },
}

/// What a sweep found: the table of best scores per method and segmentation, and how it
/// ended.
#[derive(Debug)]
pub struct SweepReport {
    /// Per method and segmentation: runs, the best AMI, and the best AMI at the true
    /// station count, as a text table.
    pub summary: String,
    /// How the sweep ended.
    pub end: SweepEnd,
}

impl Sweep {
    /// Check `cmd`, read its inputs, lay out its runs and make its output folder.
    pub fn prepare(cmd: &SweepParams) -> Result<Sweep> {
        cmd.validate()?;
        let seg_choice = cmd.seg_choice();
        let methods: BTreeSet<Method> = cmd.methods.iter().copied().collect();
        let mut plan = egomap_format::PathPlan::new();
        plan.inputs("--frames", &cmd.frames)
            .inputs("--gt", &cmd.gt)
            .inputs("--segments", &cmd.segments)
            .input("--vocab", &cmd.vocab)
            .output_folder("-o", &cmd.output);
        if cmd.output.is_dir() {
            for f in ["sweep.csv", "sweep.png", "sweep.svg"] {
                plan.output("-o", &cmd.output.join(f));
            }
        }
        plan.check()?;
        let grid = match &cmd.grid {
            None => None,
            Some(g) => {
                let (name, range) = g.split_once('=').unwrap_or((g.as_str(), ""));
                let p2 = SweepParam::parse(name.trim())?;
                ensure!(
                    p2 != cmd.param,
                    "--grid must name another parameter than --param"
                );
                Some((p2, range.trim().to_string()))
            }
        };
        let mut base = cmd.model.map_params()?;
        if cmd.model.revise.is_none() {
            // The swept curves are the paper's model, which decides each visit once; the
            // `default` run beside them is the map's default, revision included.
            base.revise = egomap_map::Revise::Off;
        }
        let kind = cmd.model.threshold_kind;

        // Inputs, read once.
        let vocab = files::load_vocab(&cmd.vocab)?;
        let mut videos = Vec::new();
        let mut names = BTreeSet::new();
        for (i, (fp, gp)) in cmd.frames.iter().zip(&cmd.gt).enumerate() {
            let (source, _, frames) = files::read_frames(fp, Some(&vocab))?;
            let name = video_name(&source.source);
            ensure!(!frames.is_empty(), "{} holds no frames", fp.display());
            let truth = egomap_eval::read_annotation(gp)?;
            let auto = match cmd.segments.get(i) {
                Some(sp) if seg_choice != SegChoice::Manual => Some(files::load_segments(sp)?),
                _ => None,
            };
            videos.push(Video {
                // Two files of one source still need distinct names in the map's history.
                name: unique_video_name(&mut names, name),
                frames,
                truth,
                auto,
            });
        }
        let truth_stations: BTreeSet<&str> = videos
            .iter()
            .flat_map(|v| &v.truth)
            .filter(|s| s.kind == SegmentKind::Visit)
            .filter_map(|s| s.label.as_deref())
            .collect();
        let true_count = truth_stations.len();
        ensure!(true_count > 0, "the ground truth has no labelled visit");

        let mut segs: Vec<Segmentation> = Vec::new();
        let last = |v: &Video| v.frames.last().map_or(0, |f| f.frame_index);
        if matches!(seg_choice, SegChoice::Auto | SegChoice::Both) {
            segs.push(Segmentation {
                name: "auto",
                per_video: videos
                    .iter()
                    .map(|v| cover(v.auto.as_deref().unwrap_or(&[]), last(v)))
                    .collect(),
            });
        }
        if matches!(seg_choice, SegChoice::Manual | SegChoice::Both) {
            segs.push(Segmentation {
                name: "manual",
                per_video: videos.iter().map(|v| cover(&v.truth, last(v))).collect(),
            });
        }

        // Parameter values.
        let stats = frame_stats(&videos, &vocab, &base)?;
        let values = match &cmd.values {
            Some(s) => parse_range(s).context("--values")?,
            None => default_values(cmd.param, kind, &stats),
        };
        let values2 = match &grid {
            Some((_, r)) if !r.is_empty() => Some(parse_range(r).context("--grid")?),
            Some((p2, _)) => Some(default_values(*p2, kind, &stats)),
            None => None,
        };
        let mut settings: Vec<(f64, Option<f64>, MapParams)> = Vec::new();
        for &v in &values {
            let p = cmd.param.apply(&base, v)?;
            match (&grid, &values2) {
                (Some((p2, _)), Some(v2s)) => {
                    for &v2 in v2s {
                        settings.push((v, Some(v2), p2.apply(&p, v2)?));
                    }
                }
                _ => settings.push((v, None, p)),
            }
        }
        std::fs::create_dir_all(&cmd.output)
            .with_context(|| format!("creating {}", cmd.output.display()))?;

        let pool = {
            let mut b = rayon::ThreadPoolBuilder::new();
            if let Some(j) = cmd.jobs {
                ensure!(j > 0, "--jobs must be at least 1");
                b = b.num_threads(j);
            }
            b.build().context("starting the worker threads")?
        };
        egomap_pipeline::interrupt::install();
        Ok(Sweep {
            cmd: cmd.clone(),
            methods,
            grid,
            vocab,
            videos,
            true_count,
            segs,
            values,
            values2,
            settings,
            kind,
            pool,
        })
    }

    /// The model runs: (segmentation, method, setting), in output order.
    fn model_jobs(&self) -> Vec<ModelJob> {
        let model_methods: Vec<Method> = self
            .methods
            .iter()
            .copied()
            .filter(|m| !matches!(m, Method::Kmeans | Method::Default))
            .collect();
        let mut jobs: Vec<ModelJob> = Vec::new();
        for si in 0..self.segs.len() {
            if self.methods.contains(&Method::Default) {
                let d = MapParams::default();
                jobs.push((si, Method::Default, d.new_station.value(), None, d));
            }
            for &m in &model_methods {
                for (v, v2, p) in &self.settings {
                    let p = MapParams {
                        one_view_per_station: m == Method::OneView,
                        ..p.clone()
                    };
                    jobs.push((si, m, *v, *v2, p));
                }
            }
        }
        jobs
    }

    /// Frames in all videos: what each model run maps.
    fn total_frames(&self) -> u64 {
        self.videos.iter().map(|v| v.frames.len() as u64).sum()
    }

    /// One line saying what the sweep will do: the parameter(s) and their values, the
    /// model runs, the videos and frames, the true station count.
    pub fn announcement(&self) -> String {
        format!(
            "sweep of {} over {} value(s){}: {} model run(s) over {} video(s), {} frames \
             each; {} true station(s)",
            self.cmd.param.name(),
            self.values.len(),
            match (&self.grid, &self.values2) {
                (Some((p2, _)), Some(v2)) => format!(" × {} over {}", p2.name(), v2.len()),
                _ => String::new(),
            },
            self.model_jobs().len(),
            self.videos.len(),
            self.total_frames(),
            self.true_count
        )
    }

    /// Make every run (in parallel; a signal stops it after the runs under way), then write
    /// the CSV, the figure and, for a grid, the heat maps.
    pub fn run(self) -> Result<SweepReport> {
        let cmd = &self.cmd;
        let (videos, vocab, segs, true_count) =
            (&self.videos, &self.vocab, &self.segs, self.true_count);
        let seg_names: Vec<&'static str> = segs.iter().map(|s| s.name).collect();
        let fingerprint = egomap_map::vocabulary_fingerprint(vocab);
        let jobs = self.model_jobs();
        let total_frames = self.total_frames();
        let progress = Progress::new("sweep", Some(jobs.len() as u64 * total_frames), cmd.quiet);
        let done = std::sync::atomic::AtomicUsize::new(0);
        let model_results: Vec<Option<Result<Outcome>>> = self.pool.install(|| {
            jobs.par_iter()
                .map(|(si, m, v, v2, p)| {
                    if egomap_pipeline::interrupt::requested() {
                        return None;
                    }
                    let seg = &segs[*si];
                    let r = run_model(
                        videos,
                        seg,
                        &vocab.marginals,
                        fingerprint,
                        p.clone(),
                        &progress,
                    )
                    .with_context(|| format!("{} = {v}", cmd.param.name()))
                    .map(|r| outcome(*m, seg.name, *v, *v2, r));
                    let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
                    progress.set_message(format!("{n}/{} runs", jobs.len()));
                    Some(r)
                })
                .collect()
        });
        progress.finish();
        let mut rows: Vec<Outcome> = Vec::new();
        let mut skipped = 0;
        for r in model_results {
            match r {
                Some(r) => rows.push(r?),
                None => skipped += 1,
            }
        }

        // The k-means baseline over k, per segmentation.
        if self.methods.contains(&Method::Kmeans) && !egomap_pipeline::interrupt::requested() {
            let data: Vec<VisitVectors> = segs
                .iter()
                .map(|s| visit_vectors(videos, s, vocab.k as usize))
                .collect::<Result<_>>()?;
            let model_max = rows.iter().map(|r| r.stations).max().unwrap_or(0);
            let mut kjobs: Vec<(usize, usize)> = Vec::new();
            for (si, d) in data.iter().enumerate() {
                let n = d.vectors.len();
                let kmax = cmd
                    .kmeans_max
                    .unwrap_or((2 * true_count).max(model_max))
                    .min(n);
                kjobs.extend((1..=kmax).map(|k| (si, k)));
            }
            let bar = Progress::with_unit("k-means", Some(kjobs.len() as u64), "runs", cmd.quiet);
            let kres: Vec<Option<Result<Outcome>>> = self.pool.install(|| {
                kjobs
                    .par_iter()
                    .map(|&(si, k)| {
                        if egomap_pipeline::interrupt::requested() {
                            return None;
                        }
                        let r = run_kmeans(videos, &data[si], k, cmd.seed)
                            .with_context(|| format!("k-means with k = {k}"))
                            .map(|r| outcome(Method::Kmeans, segs[si].name, k as f64, None, r));
                        bar.inc(1);
                        Some(r)
                    })
                    .collect()
            });
            bar.finish();
            for r in kres {
                match r {
                    Some(r) => rows.push(r?),
                    None => skipped += 1,
                }
            }
        }

        // Outputs.
        let p2 = self.grid.as_ref().map(|g| g.0);
        if skipped > 0 {
            // Stopped: the runs that finished go under a name that says so; an earlier
            // complete sweep's CSV and figures stay as they were.
            let csv = egomap_format::partial_path(&cmd.output.join("sweep.csv"));
            write_csv(&csv, &rows, cmd.param, p2)?;
            return Ok(SweepReport {
                summary: summary(&rows, &seg_names, true_count),
                end: SweepEnd::Interrupted {
                    skipped,
                    partial_csv: csv,
                },
            });
        }
        let csv = cmd.output.join("sweep.csv");
        write_csv(&csv, &rows, cmd.param, p2)?;
        let mut written = vec![csv];
        let series = sweep_series(&rows, &seg_names, self.grid.is_some());
        let opts = FigureOptions::default();
        if series.iter().any(|s| !s.points.is_empty()) {
            let names: Vec<&str> = videos.iter().map(|v| v.name.as_str()).collect();
            let mut fig = SweepFigure::new(
                format!(
                    "AMI against learned stations: {} (sweep of {})",
                    shorten(&names.join(", "), 60),
                    cmd.param.name()
                ),
                series.clone(),
            );
            fig.true_stations = Some(true_count as f64);
            fig.markers = rows
                .iter()
                .filter(|r| r.method == Method::Default)
                .filter_map(|r| {
                    let label = if seg_names.len() > 1 {
                        format!("default ({})", r.segmentation)
                    } else {
                        "default".to_string()
                    };
                    r.scores.map(|s| SweepMarker {
                        label,
                        point: SweepPoint {
                            stations: r.stations as f64,
                            ami: s.ami,
                        },
                    })
                })
                .collect();
            for ext in ["png", "svg"] {
                let p = cmd.output.join(format!("sweep.{ext}"));
                fig.render(&p, &opts)
                    .with_context(|| format!("drawing {}", p.display()))?;
                written.push(p);
            }
        }
        if let (Some(p2), Some(v2)) = (p2, &self.values2) {
            written.extend(write_heatmaps(
                &cmd.output,
                &rows,
                &seg_names,
                cmd.param,
                &self.values,
                p2,
                v2,
                self.kind,
                &opts,
            )?);
        }
        Ok(SweepReport {
            summary: summary(&rows, &seg_names, true_count),
            end: SweepEnd::Complete { written },
        })
    }
}

fn shorten(s: &str, n: usize) -> String {
    if s.chars().count() <= n {
        s.to_string()
    } else {
        format!("{}…", s.chars().take(n).collect::<String>())
    }
}

/// Per method and segmentation: the best AMI, and the best AMI at the true station count.
fn summary(rows: &[Outcome], segs: &[&'static str], true_count: usize) -> String {
    let mut out = format!(
        "{:<10} {:<12} {:>5} {:>22} {:>24}\n",
        "method", "segmentation", "runs", "best AMI (stations)", "AMI at true count"
    );
    for &seg in segs {
        for method in [
            Method::Full,
            Method::OneView,
            Method::Kmeans,
            Method::Default,
        ] {
            let rs: Vec<&Outcome> = rows
                .iter()
                .filter(|r| r.method == method && r.segmentation == seg)
                .collect();
            if rs.is_empty() {
                continue;
            }
            let scored = rs.iter().filter_map(|r| r.scores.map(|s| (s.ami, r)));
            let best = scored
                .clone()
                .max_by(|a, b| a.0.total_cmp(&b.0).then(std::cmp::Ordering::Greater))
                .map_or("–".into(), |(a, r)| format!("{a:.4} ({})", r.stations));
            let at_true = scored
                .filter(|(_, r)| r.stations == true_count)
                .max_by(|a, b| a.0.total_cmp(&b.0).then(std::cmp::Ordering::Greater))
                .map_or("no run".into(), |(a, r)| {
                    format!("{a:.4} (value {})", num(r.value))
                });
            let _ = writeln!(
                out,
                "{:<10} {:<12} {:>5} {:>22} {:>24}",
                method.name(),
                seg,
                rs.len(),
                best,
                at_true
            );
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_revised_map_is_scored_on_its_final_assignment() {
        let visit = |video: &str, start: u64, station: egomap_map::StationId| FinalVisit {
            record: egomap_map::VisitRecord {
                video_id: video.into(),
                start_frame: start,
                end_frame: start + 20,
                start_time: 0.0,
                end_time: 1.0,
                duration: 1.0,
                frames: 5,
            },
            station,
            is_new: false,
        };
        let predicted = |video: &str, start: u64, station: &str| PredictedVisit {
            video: Some(video.into()),
            start_frame: start,
            end_frame: start + 30,
            station: station.into(),
        };
        // Online: a b a | b c. Final: the second video's first visit moved to station 0;
        // both videos have a visit starting in frames 0–30, told apart by video.
        let fin = [
            visit("a", 2, 0),
            visit("a", 102, 1),
            visit("a", 202, 0),
            visit("b", 5, 0),
            visit("b", 105, 2),
        ];
        let mut per_video = vec![
            vec![
                predicted("a", 0, "0"),
                predicted("a", 100, "1"),
                predicted("a", 200, "0"),
            ],
            vec![predicted("b", 0, "1"), predicted("b", 100, "2")],
        ];
        final_assignments(&fin, &mut per_video).unwrap();
        let got: Vec<Vec<&str>> = per_video
            .iter()
            .map(|v| v.iter().map(|p| p.station.as_str()).collect())
            .collect();
        assert_eq!(got, vec![vec!["0", "1", "0"], vec!["0", "2"]]);
        // A predicted visit with no final visit in its segment is an error, not a guess.
        let mut stray = vec![vec![predicted("a", 400, "3")]];
        assert!(final_assignments(&fin, &mut stray).is_err());
    }

    #[test]
    fn ranges_parse() {
        assert_eq!(
            parse_range("-0.1:0.3:5").unwrap(),
            [-0.1, 0.0, 0.1, 0.2, 0.3]
        );
        assert_eq!(parse_range("1,2.5, -3").unwrap(), [1.0, 2.5, -3.0]);
        assert_eq!(parse_range("7:9:1").unwrap(), [7.0]);
        assert!(parse_range("1:2").is_err());
        assert!(parse_range("a,b").is_err());
        assert!(parse_range("0:1:0").is_err());
        assert!(parse_range("nan").is_err());
    }

    #[test]
    fn cover_fills_gaps_with_transitions() {
        let v = |a, b| Segment {
            start_frame: a,
            end_frame: b,
            kind: SegmentKind::Visit,
            label: Some("x".into()),
        };
        let c = cover(&[v(5, 9), v(12, 20)], 30);
        let spans: Vec<(u64, u64, SegmentKind)> = c
            .iter()
            .map(|s| (s.start_frame, s.end_frame, s.kind))
            .collect();
        use SegmentKind::{Transition as T, Visit as V};
        assert_eq!(
            spans,
            [(0, 4, T), (5, 9, V), (10, 11, T), (12, 20, V), (21, 30, T)]
        );
        assert_eq!(cover(&[v(0, 30)], 30).len(), 1);
    }

    #[test]
    fn default_threshold_values_place_the_margins() {
        let s = FrameStats {
            prior_ll: -600.0,
            words: 50.0,
            expected_prior: -610.0,
            d: 1000,
        };
        let m = default_values(SweepParam::Threshold, ThresholdKind::MeanField, &s);
        assert_eq!((m.len(), m[0], m[16], m[50]), (51, 0.0, 0.08, 0.25));
        let r = default_values(SweepParam::Threshold, ThresholdKind::Relative, &s);
        assert_eq!(r, DEFAULT_MARGINS);
        let e = default_values(SweepParam::Threshold, ThresholdKind::ExpectedPrior, &s);
        // Margin 0 puts log T at the prior view's mean: offset = -600 - (-610).
        assert_eq!(e[3], 10.0);
        let f = default_values(SweepParam::Threshold, ThresholdKind::PerFrame, &s);
        assert_eq!(f[12], -550.0);
        let w = default_values(SweepParam::Threshold, ThresholdKind::PerWord, &s);
        assert_eq!(w[3], -0.6);
        for p in [SweepParam::PDetect, SweepParam::PReject] {
            let v = default_values(p, ThresholdKind::MeanField, &s);
            assert!(v.iter().all(|&x| x > 0.0 && x < 1.0), "{v:?}");
        }
    }

    #[test]
    fn params_apply_and_validate() {
        let b = MapParams {
            new_station: NewStationThreshold::MeanField { margin: 0.0 },
            ..MapParams::default()
        };
        let p = SweepParam::Threshold.apply(&b, 0.3).unwrap();
        assert_eq!(
            p.new_station,
            NewStationThreshold::MeanField { margin: 0.3 }
        );
        let fixed = SweepParam::PDetect.apply(&b, 0.9).unwrap();
        assert_eq!(fixed.p_detect, 0.9);
        // A swept rate is used as given, not refitted on the first visit.
        assert_eq!(fixed.detector, DetectorRates::Fixed);
        assert_eq!(b.detector, DetectorRates::FitFirstVisit);
        assert!(SweepParam::PReject.apply(&b, 1.0).is_err());
        assert!(SweepParam::MinViewUpdates.apply(&b, 2.5).is_err());
        assert_eq!(
            SweepParam::MinViewUpdates
                .apply(&b, 4.0)
                .unwrap()
                .min_view_updates,
            4
        );
        assert_eq!(SweepParam::parse("P-Detect").unwrap(), SweepParam::PDetect);
        assert!(SweepParam::parse("gamma").is_err());
    }
}
