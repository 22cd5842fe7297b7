//! The annotation CSV, the one codec of segments as text: ground truth (`egomap eval`,
//! `--gt`), the segments `egomap segment --csv` exports, and the generator's ground truth.
//!
//! Header `start_frame,end_frame,kind,station`, then one row per segment: frames inclusive
//! and 0-based as decoded, `kind` `visit` or `transition` (any case), `station` the visit's
//! label, empty for transitions (and for unlabelled, predicted visits). Columns are found by
//! name, surrounding spaces are trimmed, lines starting with `#` are comments. Segments must
//! not overlap; gaps are allowed (unannotated frames). They come back sorted by start frame.
//! Schema in `docs/evaluation.md`.

use std::io::Read;
use std::path::Path;

use crate::{write_atomic, Error, Result, Segment, SegmentKind};

/// The header line's columns.
pub const HEADER: [&str; 4] = ["start_frame", "end_frame", "kind", "station"];

/// Whether every visit must carry a station label.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Labels {
    /// Ground truth: every visit names its station.
    Required,
    /// Predicted segments: a visit may have no label.
    Optional,
}

/// The annotation CSV text of `segments`.
pub fn to_csv(segments: &[Segment]) -> String {
    let mut s = String::with_capacity(32 * segments.len() + 40);
    s.push_str(&HEADER.join(","));
    s.push('\n');
    for seg in segments {
        s.push_str(&format!(
            "{},{},{},{}\n",
            seg.start_frame,
            seg.end_frame,
            seg.kind.as_str(),
            quoted(seg.label.as_deref().unwrap_or(""))
        ));
    }
    s
}

/// A CSV field: quoted when it holds a comma, a quote or a line break.
fn quoted(field: &str) -> String {
    if field.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", field.replace('"', "\"\""))
    } else {
        field.to_string()
    }
}

/// Writes `segments` to `path` atomically: the target is replaced only by the whole file.
pub fn write(path: impl AsRef<Path>, segments: &[Segment]) -> Result<()> {
    write_atomic(path, to_csv(segments).as_bytes())
}

/// Reads the annotation CSV file `path`.
pub fn read(path: impl AsRef<Path>, labels: Labels) -> Result<Vec<Segment>> {
    let path = path.as_ref();
    let f = std::fs::File::open(path).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })?;
    read_from(std::io::BufReader::new(f), path, labels)
}

fn invalid(path: &Path, line: u64, reason: String) -> Error {
    Error::Annotation {
        path: path.to_path_buf(),
        line,
        reason,
    }
}

/// Splits one CSV line into trimmed fields (double quotes enclose a field; `""` inside is a
/// quote).
fn fields(line: &str) -> std::result::Result<Vec<String>, String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut chars = line.chars().peekable();
    let mut quoted = false;
    let mut was_quoted = false;
    while let Some(c) = chars.next() {
        match (quoted, c) {
            (true, '"') if chars.peek() == Some(&'"') => {
                cur.push('"');
                chars.next();
            }
            (true, '"') => quoted = false,
            (true, c) => cur.push(c),
            (false, '"') if cur.trim().is_empty() => {
                cur.clear();
                quoted = true;
                was_quoted = true;
            }
            (false, ',') => {
                out.push(if was_quoted {
                    cur.clone()
                } else {
                    cur.trim().to_string()
                });
                cur.clear();
                was_quoted = false;
            }
            (false, c) => cur.push(c),
        }
    }
    if quoted {
        return Err("a quoted field is not closed".into());
    }
    out.push(if was_quoted {
        cur
    } else {
        cur.trim().to_string()
    });
    Ok(out)
}

/// Reads annotation CSV from `input`; `path` names the source in errors.
pub fn read_from(mut input: impl Read, path: &Path, labels: Labels) -> Result<Vec<Segment>> {
    let mut text = String::new();
    input
        .read_to_string(&mut text)
        .map_err(|source| Error::Io {
            path: path.to_path_buf(),
            source,
        })?;
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i as u64 + 1, l))
        .filter(|(_, l)| !l.trim_start().starts_with('#') && !l.trim().is_empty());
    let Some((hline, header)) = lines.next() else {
        return Err(invalid(path, 1, "empty file: no header".into()));
    };
    let header = fields(header).map_err(|e| invalid(path, hline, e))?;
    let col = |name: &str| header.iter().position(|h| h == name);
    let (Some(cs), Some(ce), Some(ck)) = (col("start_frame"), col("end_frame"), col("kind")) else {
        return Err(invalid(
            path,
            hline,
            format!(
                "no column start_frame, end_frame and kind (header: {}; expected {})",
                header.join(","),
                HEADER.join(",")
            ),
        ));
    };
    let cl = col("station");
    let mut segments: Vec<(u64, Segment)> = Vec::new();
    for (line, text) in lines {
        let f = fields(text).map_err(|e| invalid(path, line, e))?;
        if f.len() != header.len() {
            return Err(invalid(
                path,
                line,
                format!("{} fields, the header has {}", f.len(), header.len()),
            ));
        }
        let num = |j: usize, name: &str| -> Result<u64> {
            f[j].parse::<u64>().map_err(|_| {
                invalid(
                    path,
                    line,
                    format!("{name} `{}` is not a frame index", f[j]),
                )
            })
        };
        let (start_frame, end_frame) = (num(cs, "start_frame")?, num(ce, "end_frame")?);
        if start_frame > end_frame {
            return Err(invalid(
                path,
                line,
                format!("start_frame {start_frame} after end_frame {end_frame}"),
            ));
        }
        let kind = match f[ck].to_ascii_lowercase().as_str() {
            "visit" => SegmentKind::Visit,
            "transition" => SegmentKind::Transition,
            other => {
                return Err(invalid(
                    path,
                    line,
                    format!("kind `{other}` is neither visit nor transition"),
                ))
            }
        };
        let label = cl.map(|j| f[j].clone()).filter(|s| !s.is_empty());
        match (kind, &label, labels) {
            (SegmentKind::Visit, None, Labels::Required) => {
                return Err(invalid(path, line, "a visit needs a station label".into()))
            }
            (SegmentKind::Transition, Some(s), _) => {
                return Err(invalid(
                    path,
                    line,
                    format!("a transition has no station (got {s:?})"),
                ))
            }
            _ => {}
        }
        segments.push((
            line,
            Segment {
                start_frame,
                end_frame,
                kind,
                label,
            },
        ));
    }
    segments.sort_by_key(|(_, s)| (s.start_frame, s.end_frame));
    for w in segments.windows(2) {
        if w[1].1.start_frame <= w[0].1.end_frame {
            return Err(invalid(
                path,
                w[1].0,
                format!(
                    "segment {}..={} overlaps the segment {}..={} of line {}",
                    w[1].1.start_frame,
                    w[1].1.end_frame,
                    w[0].1.start_frame,
                    w[0].1.end_frame,
                    w[0].0
                ),
            ));
        }
    }
    Ok(segments.into_iter().map(|(_, s)| s).collect())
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

    fn read_text(text: &str, labels: Labels) -> Result<Vec<Segment>> {
        read_from(text.as_bytes(), Path::new("gt.csv"), labels)
    }

    #[test]
    fn segments_round_trip_through_the_text() {
        let segs = vec![
            seg(0, 249, SegmentKind::Visit, Some("kitchen, east")),
            seg(250, 330, SegmentKind::Transition, None),
            seg(331, 900, SegmentKind::Visit, None),
            seg(950, 990, SegmentKind::Visit, Some("the \"big\" desk")),
        ];
        let text = to_csv(&segs);
        assert!(
            text.starts_with("start_frame,end_frame,kind,station\n0,249,visit,\"kitchen, east\"\n"),
            "{text}"
        );
        assert_eq!(read_text(&text, Labels::Optional).unwrap(), segs);
        // Ground truth needs every visit labelled.
        let e = read_text(&text, Labels::Required).unwrap_err();
        assert!(
            e.to_string().contains("line 4: a visit needs a station"),
            "{e}"
        );
    }

    #[test]
    fn hand_written_csv_is_accepted() {
        let text = "# made by hand\nstart_frame, end_frame, kind, station\n20,30,TRANSITION,\n\
                    0, 10, Visit, desk\n";
        assert_eq!(
            read_text(text, Labels::Required).unwrap(),
            vec![
                seg(0, 10, SegmentKind::Visit, Some("desk")),
                seg(20, 30, SegmentKind::Transition, None)
            ]
        );
        // Columns by name, in any order; no station column at all for predictions.
        let text = "kind,end_frame,start_frame\nvisit,9,0\n";
        assert_eq!(
            read_text(text, Labels::Optional).unwrap(),
            vec![seg(0, 9, SegmentKind::Visit, None)]
        );
    }

    #[test]
    fn malformed_csv_names_file_and_line() {
        let h = "start_frame,end_frame,kind,station\n";
        let cases = [
            ("start,end,kind,station\n".to_string(), 1, "no column"),
            (format!("{h}0,5,visit,a\n5,9,visit,b\n"), 3, "overlaps"),
            (format!("{h}9,5,visit,a\n"), 2, "after end_frame"),
            (format!("{h}0,5,walk,a\n"), 2, "neither"),
            (format!("{h}-1,5,visit,a\n"), 2, "frame index"),
            (format!("{h}0,5,visit\n"), 2, "3 fields"),
            (format!("{h}0,9,transition,a\n"), 2, "no station"),
            (format!("{h}0,9,visit,\"a\n"), 2, "not closed"),
            (String::new(), 1, "no header"),
        ];
        for (text, line, needle) in cases {
            let e = read_text(&text, Labels::Required).unwrap_err();
            let msg = e.to_string();
            assert!(msg.starts_with("gt.csv: line "), "{msg}");
            assert!(
                matches!(e, Error::Annotation { line: l, .. } if l == line),
                "{text}: {msg}"
            );
            assert!(msg.contains(needle), "{text}: {msg}");
        }
        let e = read("/nonexistent/gt.csv", Labels::Required).unwrap_err();
        assert!(e.to_string().contains("/nonexistent/gt.csv"));
    }

    #[test]
    fn a_file_is_written_whole() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.csv");
        let segs = vec![seg(0, 9, SegmentKind::Visit, Some("a"))];
        write(&p, &segs).unwrap();
        assert_eq!(read(&p, Labels::Required).unwrap(), segs);
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }
}
