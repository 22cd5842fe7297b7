//! The HTML report of a run's folder (`report.html`), evaluated against the ground truth
//! when there is some: written by `egomap run` at its end and by `egomap report` later.

use std::path::{Path, PathBuf};

use egomap_map::Map;
use egomap_report::{ReportInputs, Truth};

use crate::error::{bail, Context, Result};

/// The ground truth of `videos` (the run's recordings by name) from `gt`, one file each.
pub fn truth_of(videos: &[String], gt: &[PathBuf]) -> Result<Option<Truth>> {
    if gt.is_empty() {
        return Ok(None);
    }
    if videos.len() != gt.len() {
        bail!(
            "{} ground-truth files for {} videos: give one --gt per video, in the run's order",
            gt.len(),
            videos.len()
        );
    }
    let videos = videos
        .iter()
        .zip(gt)
        .map(|(v, p)| {
            egomap_eval::read_annotation(p)
                .with_context(|| format!("--gt {}", p.display()))
                .map(|segs| (v.clone(), segs))
        })
        .collect::<Result<_>>()?;
    Ok(Some(Truth { videos }))
}

/// Build the report of the run in `dir` with `map`, evaluated against `truth` when given,
/// and write it atomically to `output`.
pub fn write(
    dir: &Path,
    map: &Map,
    truth: Option<&Truth>,
    output: &Path,
    title: &str,
) -> Result<()> {
    let mut inputs = ReportInputs::read(dir)?;
    if let Some(t) = truth {
        // With revision the online rows are comparable only within a video: score the
        // map's final assignment, as `egomap run` does.
        let (file, what) = if map.params().revise == egomap_map::Revise::Off {
            ("visits.csv", "visits.csv (the online decisions)")
        } else {
            (
                "final-visits.csv",
                "final-visits.csv (the map's final assignment after revision)",
            )
        };
        inputs.evaluation = Some(egomap_report::evaluate(&dir.join(file), t, what)?);
    }
    let html = egomap_report::render(map, &inputs, title)?;
    crate::atomic::write_file(output, html.as_bytes())
}
