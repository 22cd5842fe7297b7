//! The two CSV files of evaluation: the ground-truth annotation and the map's visit
//! assignments. Schemas are in `docs/evaluation.md`.

use std::fs::File;
use std::path::Path;

use egomap_format::{AtomicFile, Segment};
use serde::{Deserialize, Serialize};

use crate::{Error, PredictedVisit, Result};

/// Header of the annotation CSV.
pub const ANNOTATION_HEADER: [&str; 4] = egomap_format::annotation::HEADER;

/// Header of the visit-assignments CSV.
pub const ASSIGNMENTS_HEADER: [&str; 8] = [
    "video",
    "visit",
    "start_frame",
    "end_frame",
    "start_time",
    "end_time",
    "station",
    "is_new",
];

fn reader(path: &Path) -> Result<csv::Reader<File>> {
    let file = File::open(path).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .comment(Some(b'#'))
        .from_reader(file))
}

fn csv_err(path: &Path) -> impl Fn(csv::Error) -> Error + '_ {
    move |source| Error::Csv {
        path: path.to_path_buf(),
        source,
    }
}

fn invalid(path: &Path, line: u64, message: String) -> Error {
    Error::InvalidRow {
        path: path.to_path_buf(),
        line,
        message,
    }
}

/// Reads a ground-truth annotation (the format crate's codec,
/// [`egomap_format::annotation`]): header `start_frame,end_frame,kind,station`, `kind`
/// `visit` or `transition`, `station` required for visits and empty for transitions, frames
/// inclusive, segments non-overlapping (they need not cover every frame). Lines starting
/// with `#` are comments. Segments come back sorted by start frame.
pub fn read_annotation(path: impl AsRef<Path>) -> Result<Vec<Segment>> {
    let path = path.as_ref();
    egomap_format::annotation::read(path, egomap_format::annotation::Labels::Required).map_err(
        |e| match e {
            egomap_format::Error::Annotation { path, line, reason } => Error::InvalidRow {
                path,
                line,
                message: reason,
            },
            egomap_format::Error::Io { path, source } => Error::Io { path, source },
            source => Error::Format {
                path: path.to_path_buf(),
                source,
            },
        },
    )
}

/// Writes an annotation (atomically: a temporary file, then rename).
pub fn write_annotation(path: impl AsRef<Path>, segments: &[Segment]) -> Result<()> {
    let path = path.as_ref();
    egomap_format::annotation::write(path, segments).map_err(|source| Error::Format {
        path: path.to_path_buf(),
        source,
    })
}

/// One row of the visit-assignments CSV the map writes: one line per visit.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct VisitAssignment {
    /// Video (file name or id) the visit belongs to.
    pub video: String,
    /// Visit number within the map's run, from 0.
    pub visit: u64,
    /// First frame of the visit.
    pub start_frame: u64,
    /// Last frame of the visit (inclusive).
    pub end_frame: u64,
    /// Time of the first frame, seconds.
    pub start_time: f64,
    /// Time of the last frame, seconds.
    pub end_time: f64,
    /// The station the visit was assigned to (MAP station, or the one it created).
    pub station: String,
    /// The visit created its station.
    pub is_new: bool,
}

#[derive(Deserialize)]
struct AssignmentRow {
    #[serde(default)]
    video: Option<String>,
    start_frame: u64,
    end_frame: u64,
    station: String,
}

/// Reads predicted visits from an assignments CSV. Only `start_frame`, `end_frame` and
/// `station` are required; `video` is used when present; other columns are ignored.
pub fn read_assignments(path: impl AsRef<Path>) -> Result<Vec<PredictedVisit>> {
    let path = path.as_ref();
    let mut rdr = reader(path)?;
    let headers = rdr.headers().map_err(csv_err(path))?.clone();
    for col in ["start_frame", "end_frame", "station"] {
        if !headers.iter().any(|h| h == col) {
            return Err(invalid(
                path,
                1,
                format!(
                    "no column {col:?} (header: {})",
                    headers.iter().collect::<Vec<_>>().join(",")
                ),
            ));
        }
    }
    let mut out = Vec::new();
    for rec in rdr.records() {
        let rec = rec.map_err(csv_err(path))?;
        let line = rec.position().map_or(0, |p| p.line());
        let row: AssignmentRow = rec.deserialize(Some(&headers)).map_err(csv_err(path))?;
        if row.start_frame > row.end_frame {
            return Err(invalid(
                path,
                line,
                format!(
                    "start_frame {} after end_frame {}",
                    row.start_frame, row.end_frame
                ),
            ));
        }
        if row.station.is_empty() {
            return Err(invalid(path, line, "empty station".into()));
        }
        out.push(PredictedVisit {
            video: row.video.filter(|v| !v.is_empty()),
            start_frame: row.start_frame,
            end_frame: row.end_frame,
            station: row.station,
        });
    }
    Ok(out)
}

/// Reads every column of an assignments CSV (all eight are required).
pub fn read_assignment_rows(path: impl AsRef<Path>) -> Result<Vec<VisitAssignment>> {
    let path = path.as_ref();
    let mut rdr = reader(path)?;
    rdr.deserialize()
        .map(|r| r.map_err(csv_err(path)))
        .collect()
}

/// Writes an assignments CSV (atomically).
pub fn write_assignments(path: impl AsRef<Path>, rows: &[VisitAssignment]) -> Result<()> {
    let path = path.as_ref();
    atomic_csv(path, |w| {
        w.write_record(ASSIGNMENTS_HEADER)?;
        for r in rows {
            w.write_record([
                r.video.clone(),
                r.visit.to_string(),
                r.start_frame.to_string(),
                r.end_frame.to_string(),
                egomap_format::decimal(r.start_time),
                egomap_format::decimal(r.end_time),
                r.station.clone(),
                r.is_new.to_string(),
            ])?;
        }
        Ok(())
    })
}

/// Write a CSV atomically with the format crate's writer ([`egomap_format::AtomicFile`]):
/// the target is replaced only when the whole file is written.
fn atomic_csv(
    path: &Path,
    body: impl FnOnce(&mut csv::Writer<&mut AtomicFile>) -> std::result::Result<(), csv::Error>,
) -> Result<()> {
    let fmt = |e: egomap_format::Error| Error::Format {
        path: path.to_path_buf(),
        source: e,
    };
    let mut file = AtomicFile::create(path).map_err(fmt)?;
    {
        let mut w = csv::Writer::from_writer(&mut file);
        body(&mut w).map_err(csv_err(path))?;
        w.flush().map_err(|source| Error::Io {
            path: path.to_path_buf(),
            source,
        })?;
    }
    file.commit().map_err(fmt)
}

/// Splits predicted visits by their `video` column (visits without one go under "").
pub fn group_by_video(
    visits: Vec<PredictedVisit>,
) -> std::collections::BTreeMap<String, Vec<PredictedVisit>> {
    let mut m = std::collections::BTreeMap::<String, Vec<PredictedVisit>>::new();
    for v in visits {
        m.entry(v.video.clone().unwrap_or_default())
            .or_default()
            .push(v);
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn annotation_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let p = write(
            dir.path(),
            "gt.csv",
            "# video 1\nstart_frame,end_frame,kind,station\n0,99,visit,desk\n100,120,transition,\n 121 , 200 , Visit , kitchen\n",
        );
        let segs = read_annotation(&p).unwrap();
        assert_eq!(segs.len(), 3);
        assert_eq!(segs[1].kind, egomap_format::SegmentKind::Transition);
        assert_eq!(segs[1].label, None);
        assert_eq!(segs[2].label.as_deref(), Some("kitchen"));
        let q = dir.path().join("out.csv");
        write_annotation(&q, &segs).unwrap();
        assert_eq!(read_annotation(&q).unwrap(), segs);
        let text = std::fs::read_to_string(&q).unwrap();
        assert!(text.starts_with(
            "start_frame,end_frame,kind,station\n0,99,visit,desk\n100,120,transition,\n"
        ));
    }

    #[test]
    fn annotation_errors_name_the_line() {
        let dir = tempfile::tempdir().unwrap();
        let cases = [
            (
                "start_frame,end_frame,kind,station\n0,9,visit,a\n10,5,visit,b\n",
                3,
                "after",
            ),
            (
                "start_frame,end_frame,kind,station\n0,9,stay,a\n",
                2,
                "kind",
            ),
            (
                "start_frame,end_frame,kind,station\n0,9,visit,\n",
                2,
                "needs a station",
            ),
            (
                "start_frame,end_frame,kind,station\n0,9,transition,a\n",
                2,
                "no station",
            ),
            (
                "start_frame,end_frame,kind,station\n0,9,visit,a\n9,20,visit,b\n",
                3,
                "overlaps",
            ),
            ("start,end,kind,station\n0,9,visit,a\n", 1, "no column"),
        ];
        for (i, (text, want_line, want_msg)) in cases.iter().enumerate() {
            let p = write(dir.path(), &format!("bad{i}.csv"), text);
            match read_annotation(&p) {
                Err(Error::InvalidRow {
                    line,
                    message,
                    path,
                }) => {
                    assert_eq!(line, *want_line, "{text}: {message}");
                    assert!(message.contains(want_msg), "{message}");
                    assert_eq!(path, p);
                }
                other => panic!("{text}: {other:?}"),
            }
        }
        let p = write(
            dir.path(),
            "notnum.csv",
            "start_frame,end_frame,kind,station\nx,9,visit,a\n",
        );
        let e = read_annotation(&p).unwrap_err();
        assert!(
            matches!(&e, Error::InvalidRow { line: 2, message, .. } if message.contains("frame index")),
            "{e:?}"
        );
        assert!(e.to_string().contains("notnum.csv"));
        let e = read_annotation(dir.path().join("missing.csv")).unwrap_err();
        assert!(matches!(e, Error::Io { .. }) && e.to_string().contains("missing.csv"));
    }

    #[test]
    fn assignments_round_trip_and_minimal_reader() {
        let dir = tempfile::tempdir().unwrap();
        let rows = vec![
            VisitAssignment {
                video: "day1.mp4".into(),
                visit: 0,
                start_frame: 0,
                end_frame: 250,
                start_time: 0.0,
                end_time: 10.0,
                station: "0".into(),
                is_new: true,
            },
            VisitAssignment {
                video: "day1.mp4".into(),
                visit: 1,
                start_frame: 400,
                end_frame: 900,
                start_time: 16.0,
                end_time: 36.0,
                station: "0".into(),
                is_new: false,
            },
        ];
        let p = dir.path().join("visits.csv");
        write_assignments(&p, &rows).unwrap();
        let text = std::fs::read_to_string(&p).unwrap();
        assert!(text.starts_with(&ASSIGNMENTS_HEADER.join(",")), "{text}");
        assert_eq!(read_assignment_rows(&p).unwrap(), rows);
        let v = read_assignments(&p).unwrap();
        assert_eq!(v[1].start_frame, 400);
        assert_eq!(v[1].video.as_deref(), Some("day1.mp4"));
        // Minimal file: three columns in any order, extra columns ignored.
        let q = write(
            dir.path(),
            "min.csv",
            "station,extra,end_frame,start_frame\n3,x,20,10\n",
        );
        let v = read_assignments(&q).unwrap();
        assert_eq!(
            v,
            vec![PredictedVisit {
                video: None,
                start_frame: 10,
                end_frame: 20,
                station: "3".into()
            }]
        );
        let r = write(dir.path(), "nostation.csv", "start_frame,end_frame\n1,2\n");
        assert!(matches!(
            read_assignments(&r),
            Err(Error::InvalidRow { line: 1, .. })
        ));
        let g = group_by_video(read_assignments(&p).unwrap());
        assert_eq!(g["day1.mp4"].len(), 2);
    }
}
