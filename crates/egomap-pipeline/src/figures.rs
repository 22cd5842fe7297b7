//! The learned map as a picture (paper Fig. 1a): PNG, SVG and DOT; and the visit matching
//! against ground truth (Fig. 2b): PNG and SVG.

use std::path::Path;

use crate::error::{Context, Result};
use egomap_map::Map;

/// Write `map.png`, `map.svg` and `map.dot` into `dir`.
pub fn map_figures(map: &Map, dir: &Path) -> Result<()> {
    let s = map.summary();
    let m = s.stations.len();
    if m == 0 {
        return Ok(());
    }
    let mut transitions = Vec::with_capacity(m * m);
    for row in &s.station_transition_counts {
        transitions.extend(row.iter().map(|&c| c as f64));
    }
    let graph = egomap_eval::MapGraph {
        station_ids: s.stations.iter().map(|st| st.id).collect(),
        visit_counts: s.stations.iter().map(|st| st.visits as u64).collect(),
        transitions,
        prior: 0.0,
        names: None,
        title: format!("learned map: {m} stations"),
    };
    let opts = egomap_eval::FigureOptions::default();
    graph.render(dir.join("map.png"), &opts)?;
    crate::atomic::write_file(&dir.join("map.svg"), graph.to_svg(&opts)?.as_bytes())?;
    crate::atomic::write_file(
        &dir.join("map.dot"),
        egomap_eval::map_graph_dot(&graph)?.as_bytes(),
    )?;
    Ok(())
}

/// Write `matching.png` and `matching.svg` (paper Fig. 2b) of `report` into `dir`.
pub fn matching_figures(report: &egomap_eval::EvalReport, dir: &Path) -> Result<()> {
    let circle = egomap_eval::MatchingCircle::from_report(report);
    let opts = egomap_eval::FigureOptions::default();
    circle.render(dir.join("matching.png"), &opts)?;
    crate::atomic::write_file(&dir.join("matching.svg"), circle.to_svg(&opts)?.as_bytes())?;
    Ok(())
}

/// Draw the β̂ plot (paper Fig. 2) to `path` (by extension; with none, both .png and .svg):
/// the zoom of every frame, the smoothed curve the segmentation thresholds, the predicted
/// segments and, when known, the ground truth.
pub fn beta_plot(
    path: &Path,
    frames: &[egomap_format::MotionFrame],
    predicted: &[egomap_format::Segment],
    truth: Option<&[egomap_format::Segment]>,
    params: &egomap_motion::MotionParams,
    fps: f64,
    title: &str,
) -> Result<()> {
    let betas: Vec<f64> = frames.iter().map(|f| f.beta_star).collect();
    let curve = egomap_motion::segment_curve(&betas, fps, params);
    let input = egomap_motion::plot::PlotInput {
        frames,
        predicted,
        truth,
        fps,
        segment_curve: Some(&curve),
        threshold: params.threshold,
        title,
    };
    for p in crate::files::plot_paths(path) {
        egomap_motion::plot::plot(&p, &input, 1400, 500)
            .with_context(|| format!("drawing {}", p.display()))?;
    }
    Ok(())
}
