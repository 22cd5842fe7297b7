//! The per-visit and per-frame CSVs, written from the map's events by both `egomap map`
//! and `egomap run`.
//!
//! Frame rows are held back until the segment they lie in is finished, so the files only
//! ever hold whole segments: when a run stops in the middle of a visit, the visit is
//! discarded from the map (it goes back to the last visit boundary) and from the CSVs alike,
//! and `--resume` redoes it from its start.

use std::path::{Path, PathBuf};

use crate::error::{Context, Result};
use egomap_map::{Event, FrameCsvWriter, FrameRow, VisitCsvWriter, VisitRow};

use crate::atomic::AtomicFile;
use crate::faults::{Faults, Stage, StageError};

/// Rows in the two CSVs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct CsvRows {
    /// Rows of the per-visit CSV.
    pub visits: u64,
    /// Rows of the per-frame CSV.
    pub frames: u64,
}

/// Writes `visits.csv` and `localisation.csv` atomically from map events.
#[derive(Debug)]
pub struct CsvSink {
    /// The two files being written; None after a failed [`CsvSink::save`].
    files: Option<Writers>,
    paths: (PathBuf, PathBuf),
    pending: Vec<FrameRow>,
    rows: CsvRows,
    error: Option<StageError>,
    /// A row failed to write: the files are incomplete and must not be committed.
    broken: bool,
    faults: Faults,
    /// Since the last [`CsvSink::video_confidence`]: close decisions, visits, and the
    /// stations a close decision made or joined (flagged, not hidden).
    confidence: Confidence,
}

/// The visits and frames CSVs being written.
#[derive(Debug)]
struct Writers {
    visits: VisitCsvWriter<AtomicFile>,
    frames: FrameCsvWriter<AtomicFile>,
}

impl Writers {
    /// Start both files; with `earlier`, copy that many rows of the files now at those
    /// paths first. Returns the rows copied.
    fn open(visits: &Path, frames: &Path, earlier: Option<CsvRows>) -> Result<(Self, CsvRows)> {
        let mut v = VisitCsvWriter::new(AtomicFile::create(visits)?)?;
        let mut f = FrameCsvWriter::new(AtomicFile::create(frames)?)?;
        let mut rows = CsvRows::default();
        if let Some(want) = earlier {
            let open = |p: &Path| {
                std::fs::File::open(p)
                    .map(std::io::BufReader::new)
                    .with_context(|| format!("opening {} to continue it", p.display()))
            };
            if want.visits > 0 {
                rows.visits = v
                    .copy_rows_from(open(visits)?, want.visits)
                    .with_context(|| format!("continuing {}", visits.display()))?;
            }
            if want.frames > 0 {
                rows.frames = f
                    .copy_rows_from(open(frames)?, want.frames)
                    .with_context(|| format!("continuing {}", frames.display()))?;
            }
            if rows != want {
                crate::error::bail!(
                    "{} and {} hold fewer rows ({} and {}) than the checkpoint says ({} and {})",
                    visits.display(),
                    frames.display(),
                    rows.visits,
                    rows.frames,
                    want.visits,
                    want.frames
                );
            }
        }
        Ok((
            Writers {
                visits: v,
                frames: f,
            },
            rows,
        ))
    }

    fn commit(self) -> Result<()> {
        self.visits.finish()?.commit()?;
        self.frames.finish()?.commit()?;
        Ok(())
    }
}

/// How sure one video's decisions were.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Confidence {
    /// Close decisions ([`egomap_map::VisitDecision::close`]).
    pub close: u64,
    /// Decisions.
    pub visits: u64,
    /// Stations a close decision made or joined.
    pub stations: std::collections::BTreeSet<u32>,
}

/// What one video did to the map, for scripts: `egomap map --summary` writes one, and
/// `egomap run`'s `summary.json` lists one per video.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct VideoSummary {
    /// The video's id in the map.
    pub video: String,
    /// Frames mapped (the quantised observations).
    pub frames: u64,
    /// Of them, frames inside visits.
    pub visit_frames: u64,
    /// Visits decided.
    pub visits: u64,
    /// Visits that made a new station.
    pub new_stations: u64,
    /// Stations in the map after the video.
    pub stations: u64,
    /// Decisions that were close ([`egomap_map::VisitDecision::close`]).
    pub close_decisions: u64,
    /// Stations a close decision made or joined: check these first.
    pub close_stations: Vec<u32>,
}

impl VideoSummary {
    /// The summary of `video` from its stream summary, the map's size after it and its
    /// decisions' confidence.
    pub fn new(
        video: &str,
        s: &egomap_map::StreamSummary,
        stations: usize,
        c: &Confidence,
    ) -> Self {
        VideoSummary {
            video: video.to_string(),
            frames: s.frames,
            visit_frames: s.visit_frames,
            visits: s.visits as u64,
            new_stations: s.new_stations as u64,
            stations: stations as u64,
            close_decisions: c.close,
            close_stations: c.stations.iter().copied().collect(),
        }
    }
}

/// A line on how sure a video's decisions were, under the map's threshold `t`: how many
/// were close ([`egomap_map::VisitDecision::close`]), what close means, and which stations a
/// close decision made or joined.
pub fn confidence_line(c: &Confidence, t: egomap_map::NewStationThreshold) -> String {
    let egomap_map::NewStationThreshold::OwnStation { fraction: f } = t else {
        // Only the own-station rule tells close decisions (VisitDecision::close).
        return format!("{} decisions", c.visits);
    };
    let band = (f - egomap_map::CLOSE_SHARE, f + egomap_map::CLOSE_SHARE);
    if c.close == 0 {
        return format!("none of its {} decisions was close", c.visits);
    }
    let stations: Vec<String> = c.stations.iter().map(u32::to_string).collect();
    format!(
        "{} of its {} decisions close: a known station explained {:.0}-{:.0} % of what the \
         visit explains of itself (column `close` of the visits CSV; check those visits \
         first); low-confidence station(s): {}",
        c.close,
        c.visits,
        band.0 * 100.0,
        band.1 * 100.0,
        stations.join(", ")
    )
}

/// A line on what the revision at a video's end did ([`egomap_map::Revision`]), or None
/// when the map does not revise.
pub fn revision_line(summary: &egomap_map::StreamSummary) -> Option<String> {
    let r = summary.revision.as_ref()?;
    if r.moves.is_empty() {
        return Some("revision: every past decision stands".into());
    }
    let fragments = match r.fragments_merged {
        0 => String::new(),
        n => format!(" ({n} station(s) merged whole as fragments of another)"),
    };
    Some(format!(
        "revision: {} move(s) in {} pass(es){fragments}, {} -> {} stations{}",
        r.moves.len(),
        r.passes,
        r.stations_before,
        r.stations_after,
        if r.cycled {
            "; the last pass's moves undid one another, so the visits it moved sit between \
             stations (see final-visits.csv)"
        } else {
            ""
        }
    ))
}

impl CsvSink {
    /// Start both files. With `earlier` = (visit rows, frame rows), the first that many
    /// rows of the existing files at those paths come first (continuing a checkpoint whose
    /// row counts are known; rows written after it are dropped).
    pub fn create(visits: &Path, frames: &Path, earlier: Option<CsvRows>) -> Result<Self> {
        let (files, rows) = Writers::open(visits, frames, earlier)?;
        Ok(CsvSink {
            files: Some(files),
            paths: (visits.to_path_buf(), frames.to_path_buf()),
            pending: Vec::new(),
            rows,
            error: None,
            broken: false,
            faults: Faults::none(),
            confidence: Confidence::default(),
        })
    }

    /// Inject failures (tests).
    pub fn set_faults(&mut self, faults: Faults) {
        self.faults = faults;
    }

    fn keep_first(&mut self, e: StageError) {
        self.broken = true;
        self.error.get_or_insert(e);
    }

    fn write_frame(&mut self, row: &FrameRow) {
        if let Err(e) = self.faults.check(Stage::Writer, self.rows.frames) {
            return self.keep_first(e);
        }
        self.rows.frames += 1;
        let res = match self.files.as_mut() {
            Some(w) => w.frames.write(row).map_err(crate::Error::from),
            None => Err(crate::error::err!("closed after a failed save")),
        };
        if let Err(e) = res {
            let path = self.paths.1.display().to_string();
            self.keep_first(StageError::new(Stage::Writer, e.context(path)));
        }
    }

    fn write_visit(&mut self, row: &VisitRow) {
        self.rows.visits += 1;
        self.confidence.visits += 1;
        if row.close {
            self.confidence.close += 1;
            self.confidence.stations.insert(row.station);
        }
        let res = match self.files.as_mut() {
            Some(w) => w.visits.write(row).map_err(crate::Error::from),
            None => Err(crate::error::err!("closed after a failed save")),
        };
        if let Err(e) = res {
            let path = self.paths.0.display().to_string();
            self.keep_first(StageError::new(Stage::Writer, e.context(path)));
        }
    }

    /// Write the rows of segments before `segment`.
    fn flush_before(&mut self, segment: usize) {
        let keep = self.pending.iter().position(|r| r.segment >= segment);
        let done: Vec<FrameRow> = match keep {
            Some(i) => self.pending.drain(..i).collect(),
            None => std::mem::take(&mut self.pending),
        };
        for r in &done {
            self.write_frame(r);
        }
    }

    /// Take one event from the map.
    pub fn event(&mut self, e: &Event) {
        match e {
            Event::Frame(row) => {
                self.flush_before(row.segment);
                self.pending.push(row.clone());
            }
            Event::Visit(row) => self.write_visit(row),
            _ => {}
        }
    }

    /// The first write error so far, if any (then stop feeding events).
    pub fn take_error(&mut self) -> Option<StageError> {
        self.error.take()
    }

    /// The video ended: every row held back is final.
    pub fn end_video(&mut self) {
        self.flush_before(usize::MAX);
    }

    /// The video stopped at the boundary before `next_segment`: rows before it are final,
    /// later ones are dropped (the map dropped them too).
    pub fn stop_video(&mut self, next_segment: usize) {
        self.flush_before(next_segment);
        self.pending.clear();
    }

    /// The map is at the boundary before `next_segment` and goes on: the rows before it
    /// are final and written. True when no row after it is held back (none should be: the
    /// map has not reached that segment), so the files end at the boundary.
    pub fn at_boundary(&mut self, next_segment: usize) -> bool {
        self.flush_before(next_segment);
        self.pending.is_empty()
    }

    /// How sure the decisions since the last call were: one video's, called when it ends.
    pub fn video_confidence(&mut self) -> Confidence {
        std::mem::take(&mut self.confidence)
    }

    /// Rows written so far (held-back rows not counted).
    pub fn rows(&self) -> CsvRows {
        self.rows
    }

    /// Flush, sync and rename both files into place.
    pub fn commit(mut self) -> Result<()> {
        self.check_whole()?;
        self.files
            .take()
            .context("internal: the CSVs were closed by a failed save")?
            .commit()
    }

    /// Commit both files as [`commit`](Self::commit) does and go on writing them: new files
    /// start with the rows just committed, so a checkpoint inside a video keeps every row
    /// so far. After a failure the sink takes no more rows.
    pub fn save(&mut self) -> Result<()> {
        let res = self.check_whole().and_then(|()| {
            self.files
                .take()
                .context("internal: the CSVs were closed by a failed save")?
                .commit()?;
            let (files, _) = Writers::open(&self.paths.0, &self.paths.1, Some(self.rows))?;
            self.files = Some(files);
            Ok(())
        });
        if res.is_err() {
            self.broken = true;
        }
        res
    }

    /// An error if a row failed to write (the files are incomplete).
    fn check_whole(&mut self) -> Result<()> {
        if let Some(e) = self.error.take() {
            self.broken = true;
            return Err(e.into());
        }
        if self.broken {
            crate::error::bail!(
                "{} and {} are incomplete after a write error: not saved",
                self.paths.0.display(),
                self.paths.1.display()
            );
        }
        Ok(())
    }
}
