//! Segments to and from the annotation CSV: the export of predicted segments and the
//! "manual segmentation" import, through the format crate's one codec
//! ([`egomap_format::annotation`], schema there and in `docs/evaluation.md`); visits may be
//! unlabelled (predictions have no station).

use crate::{Error, Result};
use egomap_format::annotation::Labels;
use egomap_format::{Segment, SegmentKind};
use std::path::Path;

/// The header line.
pub const HEADER: [&str; 4] = egomap_format::annotation::HEADER;

/// Writes `segments` to the CSV file `path`, atomically ([`egomap_format::AtomicFile`]:
/// the target is replaced only by the whole new file).
pub fn write_segments(path: &Path, segments: &[Segment]) -> Result<()> {
    Ok(egomap_format::annotation::write(path, segments)?)
}

/// Reads the annotation CSV file `path`; a malformed row is [`Error::Csv`] with its line.
pub fn read_segments(path: &Path) -> Result<Vec<Segment>> {
    egomap_format::annotation::read(path, Labels::Optional).map_err(|e| match e {
        egomap_format::Error::Annotation { path, line, reason } => {
            Error::Csv { path, line, reason }
        }
        egomap_format::Error::Io { path, source } => Error::Io { path, source },
        other => Error::Format(other),
    })
}

/// Per-frame labels of `segments` for frames `0..n` (`None` where no segment covers a frame).
pub fn frame_labels(segments: &[Segment], n: u64) -> Vec<Option<SegmentKind>> {
    let mut out = vec![None; n as usize];
    for s in segments {
        if s.start_frame >= n {
            continue;
        }
        let end = s.end_frame.min(n - 1);
        for l in &mut out[s.start_frame as usize..=end as usize] {
            *l = Some(s.kind);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn seg(a: u64, b: u64, k: SegmentKind, l: Option<&str>) -> Segment {
        Segment {
            start_frame: a,
            end_frame: b,
            kind: k,
            label: l.map(str::to_string),
        }
    }

    #[test]
    fn segments_round_trip_and_errors_name_the_line() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.csv");
        let segs = vec![
            seg(0, 249, SegmentKind::Visit, Some("kitchen, east")),
            seg(250, 330, SegmentKind::Transition, None),
            seg(331, 900, SegmentKind::Visit, None),
        ];
        write_segments(&p, &segs).unwrap();
        assert_eq!(read_segments(&p).unwrap(), segs);
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
        let bad = dir.path().join("bad.csv");
        std::fs::write(&bad, "start_frame,end_frame,kind,station\n0,5,walk,a\n").unwrap();
        let e = read_segments(&bad).unwrap_err();
        assert!(matches!(e, Error::Csv { line: 2, .. }), "{e}");
        assert!(
            e.to_string()
                .starts_with(&format!("{}: line 2", bad.display())),
            "{e}"
        );
        let e = read_segments(Path::new("/nonexistent/gt.csv")).unwrap_err();
        assert!(e.to_string().contains("/nonexistent/gt.csv"));
    }

    #[test]
    fn frame_labels_cover_segments_and_leave_gaps() {
        let segs = [
            seg(1, 2, SegmentKind::Visit, None),
            seg(4, 10, SegmentKind::Transition, None),
        ];
        let l = frame_labels(&segs, 6);
        use SegmentKind::*;
        assert_eq!(
            l,
            vec![
                None,
                Some(Visit),
                Some(Visit),
                None,
                Some(Transition),
                Some(Transition)
            ]
        );
    }
}
