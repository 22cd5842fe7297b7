//! What the map's examples read: quantised frames and the labelled visits of an annotation.

use std::path::Path;

use egomap_format::{FileKind, FrameObservation, SegmentKind, StreamReader};

/// The examples' result: any error, printed by `main`.
pub type Res<T> = std::result::Result<T, Box<dyn std::error::Error>>;

/// Every frame of a frames file (.egq).
pub fn frames(path: &Path) -> Res<Vec<FrameObservation>> {
    let r = StreamReader::<FrameObservation>::open(path, FileKind::Frames)?;
    Ok(r.collect::<std::result::Result<Vec<_>, _>>()?)
}

/// Labelled visits of an annotation CSV (`egomap_eval::read_annotation`): (start, end, label).
pub fn visits(path: &Path) -> Res<Vec<(u64, u64, String)>> {
    Ok(egomap_eval::read_annotation(path)?
        .into_iter()
        .filter(|s| s.kind == SegmentKind::Visit)
        .filter_map(|s| Some((s.start_frame, s.end_frame, s.label?)))
        .collect())
}
