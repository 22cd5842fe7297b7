//! What a report is built from, read from a run's output folder: the visits CSV, the
//! keyframe index, the β̂ curves of kept motion files, and the evaluation.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use egomap_format::{FileKind, MotionFrame, Segment, StreamReader};
use egomap_map::StationId;

use crate::keyframes::{KeyframeIndex, INDEX_FILE};
use crate::{Error, Result};

/// One visit as `visits.csv` records it: the columns the report shows.
#[derive(Clone, Debug, PartialEq, Deserialize)]
pub struct VisitLine {
    /// The video.
    pub video: String,
    /// First frame of the visit's segment.
    pub start_frame: u64,
    /// Last frame of the segment (inclusive).
    pub end_frame: u64,
    /// Time of the first observed frame, seconds.
    pub start_time: f64,
    /// Time of the last observed frame, seconds.
    pub end_time: f64,
    /// The station assigned online.
    pub station: StationId,
    /// The visit created its station.
    pub is_new: bool,
    /// Posterior of the decision.
    pub posterior: f64,
    /// The known station's share of the visit's own-station gain (empty for other
    /// thresholds).
    #[serde(default)]
    pub own_share: Option<f64>,
    /// The decision was close: a low-confidence decision.
    #[serde(default)]
    pub close: bool,
}

/// Read the visits of a `visits.csv`.
pub fn read_visits(path: impl AsRef<Path>) -> Result<Vec<VisitLine>> {
    let path = path.as_ref();
    let csv_err = |source| Error::Csv {
        path: path.to_path_buf(),
        source,
    };
    let mut rdr = csv::Reader::from_path(path).map_err(csv_err)?;
    rdr.deserialize().map(|r| r.map_err(csv_err)).collect()
}

/// A video's smoothed zoom β̂ over time, thinned for drawing.
#[derive(Clone, Debug, PartialEq)]
pub struct MotionCurve {
    /// (time in seconds, β̂): at most [`MotionCurve::MAX_POINTS`] points, each the largest
    /// β̂ of its stretch of frames, so a short transition peak is never thinned away.
    pub points: Vec<(f64, f64)>,
    /// Timestamp of the last frame, seconds.
    pub duration: f64,
}

impl MotionCurve {
    /// Points kept per video.
    pub const MAX_POINTS: usize = 1500;

    /// The curve of a motion file (`.egs`), read record by record.
    pub fn read(path: impl AsRef<Path>) -> Result<MotionCurve> {
        let path = path.as_ref();
        let mut r = StreamReader::<MotionFrame>::open(path, FileKind::Motion)?;
        // The record count is known only at the end: buckets of `per` frames, doubled (and
        // neighbouring points merged) whenever the points outgrow the budget.
        let mut per = 1u64;
        let mut points: Vec<(f64, f64)> = Vec::new();
        let mut bucket: Option<(f64, f64)> = None;
        let mut i = 0u64;
        let mut duration = 0.0f64;
        let peak = |a: (f64, f64), b: (f64, f64)| if b.1 > a.1 { b } else { a };
        while let Some(m) = r.next_record()? {
            duration = duration.max(m.timestamp);
            let p = (m.timestamp, m.beta_hat);
            bucket = Some(bucket.map_or(p, |b| peak(b, p)));
            i += 1;
            if i % per == 0 {
                points.extend(bucket.take());
                if points.len() >= Self::MAX_POINTS {
                    points = points
                        .chunks(2)
                        .map(|c| c.iter().copied().fold(c[0], peak))
                        .collect();
                    per *= 2;
                }
            }
        }
        points.extend(bucket);
        Ok(MotionCurve { points, duration })
    }
}

/// Ground truth for the evaluation section: per video, its name and segments.
#[derive(Clone, Debug, Default)]
pub struct Truth {
    /// (video, segments), in the run's order.
    pub videos: Vec<(String, Vec<Segment>)>,
}

/// The evaluation the report shows, and what it scored.
#[derive(Clone, Debug)]
pub struct Evaluation {
    /// The scores, contingency table and matched pairs.
    pub report: egomap_eval::EvalReport,
    /// The video names, in the matching's order (`MatchedPair::video` indexes this).
    pub videos: Vec<String>,
    /// The assignments file scored, and what it holds.
    pub scored: String,
}

/// Score the assignments CSV at `assignments` against the ground truth, the way `egomap
/// run --gt` does (every video's visits matched with its annotation, pooled).
pub fn evaluate(assignments: &Path, truth: &Truth, scored: &str) -> Result<Evaluation> {
    let by_video = egomap_eval::group_by_video(egomap_eval::read_assignments(assignments)?);
    let mut matching: Option<egomap_eval::Matching> = None;
    for (name, segs) in &truth.videos {
        let pred = by_video.get(name).cloned().unwrap_or_default();
        match &mut matching {
            None => matching = Some(egomap_eval::match_visits(&pred, segs)?),
            Some(m) => m.add_video(&pred, segs)?,
        }
    }
    let Some(m) = matching else {
        return Err(Error::Invalid {
            path: assignments.to_path_buf(),
            reason: "no ground truth to evaluate against".into(),
        });
    };
    Ok(Evaluation {
        report: egomap_eval::evaluate_matching(m)?,
        videos: truth.videos.iter().map(|v| v.0.clone()).collect(),
        scored: scored.to_string(),
    })
}

/// Everything a report shows besides the map itself.
#[derive(Clone, Debug, Default)]
pub struct ReportInputs {
    /// The visits, in the run's order.
    pub visits: Vec<VisitLine>,
    /// The keyframe index, when the run kept keyframes.
    pub keyframes: Option<KeyframeIndex>,
    /// Per video: its β̂ curve, when its motion file was kept.
    pub motion: BTreeMap<String, MotionCurve>,
    /// Per video: the β̂ plot's file relative to the output folder, when there is one.
    pub beta_plots: BTreeMap<String, String>,
    /// The evaluation, with ground truth.
    pub evaluation: Option<Evaluation>,
}

impl ReportInputs {
    /// The files of a run's output folder `dir` that a report reads, besides `map.egm`.
    pub fn files(dir: &Path) -> Vec<PathBuf> {
        vec![dir.join("visits.csv"), dir.join(INDEX_FILE)]
    }

    /// Read what the output folder `dir` holds: `visits.csv` (required), `keyframes.json`,
    /// `intermediates/VIDEO.egs` and `VIDEO.beta.svg` where they exist.
    pub fn read(dir: impl AsRef<Path>) -> Result<ReportInputs> {
        let dir = dir.as_ref();
        let visits = read_visits(dir.join("visits.csv"))?;
        let index = dir.join(INDEX_FILE);
        let keyframes = if index.exists() {
            Some(KeyframeIndex::read(&index)?)
        } else {
            None
        };
        let mut videos: Vec<String> = Vec::new();
        for v in &visits {
            if !videos.contains(&v.video) {
                videos.push(v.video.clone());
            }
        }
        let mut motion = BTreeMap::new();
        let mut beta_plots = BTreeMap::new();
        for v in &videos {
            let egs = dir.join("intermediates").join(format!("{v}.egs"));
            if egs.exists() {
                motion.insert(v.clone(), MotionCurve::read(&egs)?);
            }
            let svg = format!("{v}.beta.svg");
            if dir.join(&svg).exists() {
                beta_plots.insert(v.clone(), svg);
            }
        }
        Ok(ReportInputs {
            visits,
            keyframes,
            motion,
            beta_plots,
            evaluation: None,
        })
    }
}
