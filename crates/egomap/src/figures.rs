//! The learned map as a picture (paper Fig. 1a): PNG, SVG and DOT; and the visit matching
//! against ground truth (Fig. 2b): PNG and SVG.

use std::path::Path;

use anyhow::Result;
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
