//! Segments to and from the annotation CSV (SPEC §6): the export of predicted segments and
//! the "manual segmentation" import.
//!
//! Schema: a header line `start_frame,end_frame,kind,station`, then one row per segment:
//!
//! | column | meaning |
//! |---|---|
//! | `start_frame` | first frame index of the segment (0-based, as decoded) |
//! | `end_frame` | last frame index, inclusive (≥ `start_frame`) |
//! | `kind` | `visit` or `transition` |
//! | `station` | the station label of a visit; empty for transitions and for unlabelled (predicted) visits |
//!
//! Rows must be in time order and must not overlap. Gaps are allowed (frames that belong to
//! no segment, e.g. unannotated); predictions written by [`write_segments`] have none.
//! Surrounding spaces are trimmed; `kind` is case-insensitive.

use crate::{Error, Result};
use egomap_format::{Segment, SegmentKind};
use std::io::{Read, Write};
use std::path::Path;

/// The header line.
pub const HEADER: [&str; 4] = ["start_frame", "end_frame", "kind", "station"];

/// Writes `segments` as annotation CSV to `out`; `path` names the destination in errors.
pub fn write_segments_to(out: impl Write, segments: &[Segment], path: &Path) -> Result<()> {
    let io = |e: std::io::Error| Error::Io {
        path: path.to_path_buf(),
        source: e,
    };
    let mut w = csv::Writer::from_writer(out);
    let csv_err = |e: csv::Error| Error::Io {
        path: path.to_path_buf(),
        source: std::io::Error::other(e),
    };
    w.write_record(HEADER).map_err(csv_err)?;
    for s in segments {
        w.write_record([
            s.start_frame.to_string(),
            s.end_frame.to_string(),
            s.kind.as_str().to_string(),
            s.label.clone().unwrap_or_default(),
        ])
        .map_err(csv_err)?;
    }
    w.flush().map_err(io)
}

/// Writes `segments` to the CSV file `path`, atomically ([`egomap_format::AtomicFile`]:
/// the target is replaced only by the whole new file).
pub fn write_segments(path: &Path, segments: &[Segment]) -> Result<()> {
    let mut buf = Vec::new();
    write_segments_to(&mut buf, segments, path)?;
    Ok(egomap_format::write_atomic(path, &buf)?)
}

/// Reads annotation CSV from `input`; `path` names the source in errors.
pub fn read_segments_from(input: impl Read, path: &Path) -> Result<Vec<Segment>> {
    let err = |line: u64, reason: String| Error::Csv {
        path: path.to_path_buf(),
        line,
        reason,
    };
    let mut r = csv::ReaderBuilder::new()
        .has_headers(true)
        .trim(csv::Trim::All)
        .flexible(false)
        .from_reader(input);
    let header = r.headers().map_err(|e| err(1, e.to_string()))?.clone();
    if header.iter().collect::<Vec<_>>() != HEADER {
        return Err(err(
            1,
            format!(
                "header must be `{}`, found `{}`",
                HEADER.join(","),
                header.iter().collect::<Vec<_>>().join(",")
            ),
        ));
    }
    let mut out: Vec<Segment> = Vec::new();
    for (i, rec) in r.records().enumerate() {
        let line = i as u64 + 2;
        let rec = rec.map_err(|e| err(line, e.to_string()))?;
        let num = |j: usize, name: &str| -> Result<u64> {
            rec[j]
                .parse::<u64>()
                .map_err(|_| err(line, format!("{name} `{}` is not a frame index", &rec[j])))
        };
        let start_frame = num(0, "start_frame")?;
        let end_frame = num(1, "end_frame")?;
        if end_frame < start_frame {
            return Err(err(
                line,
                format!("end_frame {end_frame} before start_frame {start_frame}"),
            ));
        }
        let kind = match rec[2].to_ascii_lowercase().as_str() {
            "visit" => SegmentKind::Visit,
            "transition" => SegmentKind::Transition,
            other => {
                return Err(err(
                    line,
                    format!("kind `{other}` is neither visit nor transition"),
                ))
            }
        };
        if let Some(prev) = out.last() {
            if start_frame <= prev.end_frame {
                return Err(err(
                    line,
                    format!(
                        "segment starts at {start_frame}, not after the previous one's end {}",
                        prev.end_frame
                    ),
                ));
            }
        }
        let label = (!rec[3].is_empty()).then(|| rec[3].to_string());
        out.push(Segment {
            start_frame,
            end_frame,
            kind,
            label,
        });
    }
    Ok(out)
}

/// Reads the annotation CSV file `path`.
pub fn read_segments(path: &Path) -> Result<Vec<Segment>> {
    let f = std::fs::File::open(path).map_err(|e| Error::Io {
        path: path.to_path_buf(),
        source: e,
    })?;
    read_segments_from(std::io::BufReader::new(f), path)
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
    fn round_trip_through_a_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.csv");
        let segs = vec![
            seg(0, 249, SegmentKind::Visit, Some("kitchen, east")),
            seg(250, 330, SegmentKind::Transition, None),
            seg(331, 900, SegmentKind::Visit, None),
        ];
        write_segments(&p, &segs).unwrap();
        let text = std::fs::read_to_string(&p).unwrap();
        assert!(
            text.starts_with("start_frame,end_frame,kind,station\n0,249,visit,\"kitchen, east\"\n"),
            "{text}"
        );
        assert_eq!(read_segments(&p).unwrap(), segs);
        // No temporary file left behind.
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn hand_written_csv_is_accepted() {
        let text = "start_frame, end_frame, kind, station\n0, 10, Visit, desk\n20,30,TRANSITION,\n";
        let s = read_segments_from(text.as_bytes(), Path::new("gt.csv")).unwrap();
        assert_eq!(
            s,
            vec![
                seg(0, 10, SegmentKind::Visit, Some("desk")),
                seg(20, 30, SegmentKind::Transition, None)
            ]
        );
    }

    #[test]
    fn malformed_csv_names_file_and_line() {
        let cases = [
            ("start,end,kind,station\n", 1, "header"),
            (
                "start_frame,end_frame,kind,station\n0,5,visit,a\n5,9,visit,b\n",
                3,
                "not after",
            ),
            (
                "start_frame,end_frame,kind,station\n9,5,visit,a\n",
                2,
                "before",
            ),
            (
                "start_frame,end_frame,kind,station\n0,5,walk,a\n",
                2,
                "neither",
            ),
            (
                "start_frame,end_frame,kind,station\n-1,5,visit,a\n",
                2,
                "frame index",
            ),
            ("start_frame,end_frame,kind,station\n0,5,visit\n", 2, ""),
        ];
        for (text, line, needle) in cases {
            let e = read_segments_from(text.as_bytes(), Path::new("gt.csv")).unwrap_err();
            let msg = e.to_string();
            assert!(msg.starts_with("gt.csv: line "), "{msg}");
            assert!(
                matches!(e, Error::Csv { line: l, .. } if l == line),
                "{msg}"
            );
            assert!(msg.contains(needle), "{msg}");
        }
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
