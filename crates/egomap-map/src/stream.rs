//! Running a map over one video's frame stream and its segments, and the CSV outputs.

use std::io::Write;

use serde::{Deserialize, Serialize};

use egomap_format::{FrameObservation, Segment, SegmentKind};

use crate::{Error, FrameLocalisation, Map, Result, StationId};

/// One processed frame's output row.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FrameRow {
    /// The video.
    pub video_id: String,
    /// Frame index in the video.
    pub frame_index: u64,
    /// Timestamp, seconds.
    pub timestamp: f64,
    /// Index of the segment the frame lies in.
    pub segment: usize,
    /// Visit or transition.
    pub kind: SegmentKind,
    /// The localisation (None in transitions: the map does not model them).
    pub localisation: Option<FrameLocalisation>,
}

/// One visit's assignment row.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct VisitRow {
    /// The video.
    pub video_id: String,
    /// Visit number within this run (0-based, visits with frames only).
    pub visit: usize,
    /// Index of the segment.
    pub segment: usize,
    /// The segment's first frame.
    pub start_frame: u64,
    /// The segment's last frame (inclusive).
    pub end_frame: u64,
    /// Timestamp of the first observed frame.
    pub start_time: f64,
    /// Timestamp of the last observed frame.
    pub end_time: f64,
    /// Frames observed.
    pub frames: u64,
    /// The station assigned.
    pub station: StationId,
    /// True when the visit created the station.
    pub is_new: bool,
    /// Posterior of the decision.
    pub posterior: f64,
    /// The segment's label (ground-truth segments carry one), for evaluation.
    pub label: Option<String>,
}

/// What [`run_stream`] reports as it goes.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum Event {
    /// A frame was processed.
    Frame(FrameRow),
    /// A visit ended and was assigned.
    Visit(VisitRow),
}

/// Totals of one [`run_stream`] call.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StreamSummary {
    /// Frames read.
    pub frames: u64,
    /// Frames inside visits (localised).
    pub visit_frames: u64,
    /// Visits assigned.
    pub visits: usize,
    /// Visits that created a station.
    pub new_stations: usize,
    /// Visit segments skipped because no processed frame fell inside them.
    pub empty_visits: usize,
}

fn check_segments(segments: &[Segment]) -> Result<()> {
    for (i, s) in segments.iter().enumerate() {
        if s.start_frame > s.end_frame {
            return Err(Error::SegmentMismatch(format!(
                "segment {i} starts at frame {} after its end {}",
                s.start_frame, s.end_frame
            )));
        }
        if i > 0 && s.start_frame <= segments[i - 1].end_frame {
            return Err(Error::SegmentMismatch(format!(
                "segment {i} (frames {}–{}) overlaps or precedes segment {} (frames {}–{})",
                s.start_frame,
                s.end_frame,
                i - 1,
                segments[i - 1].start_frame,
                segments[i - 1].end_frame
            )));
        }
    }
    Ok(())
}

struct Runner<'a> {
    map: &'a mut Map,
    segments: &'a [Segment],
    video_id: &'a str,
    summary: StreamSummary,
    open: Option<usize>,
}

impl Runner<'_> {
    fn close(&mut self, sink: &mut dyn FnMut(Event)) -> Result<()> {
        let Some(i) = self.open.take() else {
            return Ok(());
        };
        let seg = &self.segments[i];
        if seg.kind != SegmentKind::Visit {
            return Ok(());
        }
        if !self.map.in_visit() {
            self.summary.empty_visits += 1;
            return Ok(());
        }
        let first_last = self.map.visit_span();
        let d = self.map.end_visit()?;
        let (start_time, end_time) = first_last.unwrap_or((0.0, 0.0));
        sink(Event::Visit(VisitRow {
            video_id: self.video_id.to_string(),
            visit: self.summary.visits,
            segment: i,
            start_frame: seg.start_frame,
            end_frame: seg.end_frame,
            start_time,
            end_time,
            frames: d.frames,
            station: d.station,
            is_new: d.is_new,
            posterior: d.posterior,
            label: seg.label.clone(),
        }));
        self.summary.visits += 1;
        self.summary.new_stations += d.is_new as usize;
        Ok(())
    }

    fn run<I, E>(&mut self, frames: I, sink: &mut dyn FnMut(Event)) -> Result<()>
    where
        I: IntoIterator<Item = std::result::Result<FrameObservation, E>>,
        E: Into<Box<dyn std::error::Error + Send + Sync + 'static>>,
    {
        check_segments(self.segments)?;
        self.map.begin_video(self.video_id)?;
        let mut cursor = 0;
        let mut last: Option<u64> = None;
        let mut max_step = 1;
        for item in frames {
            let f = item.map_err(|e| Error::Frames(e.into()))?;
            if let Some(p) = last {
                if f.frame_index <= p {
                    return Err(Error::FramesOutOfOrder {
                        frame_index: f.frame_index,
                        previous: p,
                    });
                }
                max_step = max_step.max(f.frame_index - p);
            }
            last = Some(f.frame_index);
            self.summary.frames += 1;
            while cursor < self.segments.len() && self.segments[cursor].end_frame < f.frame_index {
                if self.open == Some(cursor) {
                    self.close(sink)?;
                } else if self.segments[cursor].kind == SegmentKind::Visit {
                    self.summary.empty_visits += 1;
                }
                cursor += 1;
            }
            if cursor == self.segments.len() || self.segments[cursor].start_frame > f.frame_index {
                return Err(Error::SegmentMismatch(format!(
                    "frame {} is not covered by any segment",
                    f.frame_index
                )));
            }
            let seg = &self.segments[cursor];
            let loc = match seg.kind {
                SegmentKind::Visit => {
                    if self.open != Some(cursor) {
                        self.map.begin_visit()?;
                        self.open = Some(cursor);
                    }
                    self.summary.visit_frames += 1;
                    Some(self.map.observe(&f)?)
                }
                SegmentKind::Transition => {
                    self.open = Some(cursor);
                    None
                }
            };
            sink(Event::Frame(FrameRow {
                video_id: self.video_id.to_string(),
                frame_index: f.frame_index,
                timestamp: f.timestamp,
                segment: cursor,
                kind: seg.kind,
                localisation: loc,
            }));
        }
        self.close(sink)?;
        let Some(last) = last else {
            if self.segments.is_empty() {
                return Ok(());
            }
            return Err(Error::SegmentMismatch(
                "the frame stream is empty but segments were given".into(),
            ));
        };
        // Segments after the last frame: within one processing stride they are frames the
        // stride skipped; further out they belong to another (longer) video.
        for (i, s) in self.segments.iter().enumerate().skip(cursor + 1) {
            if s.start_frame > last + max_step {
                return Err(Error::SegmentMismatch(format!(
                    "segment {i} (frames {}–{}) lies beyond the last frame {last}",
                    s.start_frame, s.end_frame
                )));
            }
            if s.kind == SegmentKind::Visit {
                self.summary.empty_visits += 1;
            }
        }
        Ok(())
    }
}

/// Run `map` over one video: begin/observe/end a visit for each visit segment, skip
/// transition frames, and report every frame and visit to `sink`.
///
/// Frames must be in increasing frame order; segments sorted, non-overlapping and covering
/// every frame. The video starts with a flat station prior (eq 9). On error the visit in
/// progress is discarded, so the map stays at the last visit boundary.
pub fn run_stream<I, E>(
    map: &mut Map,
    frames: I,
    segments: &[Segment],
    video_id: &str,
    sink: &mut dyn FnMut(Event),
) -> Result<StreamSummary>
where
    I: IntoIterator<Item = std::result::Result<FrameObservation, E>>,
    E: Into<Box<dyn std::error::Error + Send + Sync + 'static>>,
{
    let mut r = Runner {
        map,
        segments,
        video_id,
        summary: StreamSummary::default(),
        open: None,
    };
    match r.run(frames, sink) {
        Ok(()) => Ok(r.summary),
        Err(e) => {
            r.map.abort_visit();
            Err(e)
        }
    }
}

fn f(x: f64) -> String {
    format!("{x}")
}

/// Writes [`FrameRow`]s as CSV: `video,frame,time,kind,station,posterior,view,unmodelled,top`,
/// where `station` is a station id, `new`, or empty in transitions, and `top` lists
/// `station:posterior` pairs separated by `;`.
#[derive(Debug)]
pub struct FrameCsvWriter<W: Write> {
    w: csv::Writer<W>,
}

impl<W: Write> FrameCsvWriter<W> {
    /// Start the CSV, writing the header.
    pub fn new(writer: W) -> Result<Self> {
        let mut w = csv::Writer::from_writer(writer);
        w.write_record([
            "video",
            "frame",
            "time",
            "kind",
            "station",
            "posterior",
            "view",
            "unmodelled",
            "top",
        ])?;
        Ok(FrameCsvWriter { w })
    }

    /// Write one row.
    pub fn write(&mut self, row: &FrameRow) -> Result<()> {
        let (station, post, view, unmod, top) = match &row.localisation {
            None => Default::default(),
            Some(l) => (
                l.map_station.to_string(),
                l.top.first().map(|t| f(t.posterior)).unwrap_or_default(),
                l.map_view.map(|v| v.to_string()).unwrap_or_default(),
                l.unmodelled_won.to_string(),
                l.top
                    .iter()
                    .map(|t| format!("{}:{}", t.station, t.posterior))
                    .collect::<Vec<_>>()
                    .join(";"),
            ),
        };
        self.w.write_record([
            row.video_id.clone(),
            row.frame_index.to_string(),
            f(row.timestamp),
            row.kind.as_str().to_string(),
            station,
            post,
            view,
            unmod,
            top,
        ])?;
        Ok(())
    }

    /// Flush and return the writer.
    pub fn finish(self) -> Result<W> {
        self.w
            .into_inner()
            .map_err(|e| Error::Csv(csv::Error::from(e.into_error())))
    }
}

/// Writes [`VisitRow`]s as CSV:
/// `video,visit,segment,start_frame,end_frame,start_time,end_time,frames,station,is_new,posterior,label`.
#[derive(Debug)]
pub struct VisitCsvWriter<W: Write> {
    w: csv::Writer<W>,
}

impl<W: Write> VisitCsvWriter<W> {
    /// Start the CSV, writing the header.
    pub fn new(writer: W) -> Result<Self> {
        let mut w = csv::Writer::from_writer(writer);
        w.write_record([
            "video",
            "visit",
            "segment",
            "start_frame",
            "end_frame",
            "start_time",
            "end_time",
            "frames",
            "station",
            "is_new",
            "posterior",
            "label",
        ])?;
        Ok(VisitCsvWriter { w })
    }

    /// Write one row.
    pub fn write(&mut self, row: &VisitRow) -> Result<()> {
        self.w.write_record([
            row.video_id.clone(),
            row.visit.to_string(),
            row.segment.to_string(),
            row.start_frame.to_string(),
            row.end_frame.to_string(),
            f(row.start_time),
            f(row.end_time),
            row.frames.to_string(),
            row.station.to_string(),
            row.is_new.to_string(),
            f(row.posterior),
            row.label.clone().unwrap_or_default(),
        ])?;
        Ok(())
    }

    /// Flush and return the writer.
    pub fn finish(self) -> Result<W> {
        self.w
            .into_inner()
            .map_err(|e| Error::Csv(csv::Error::from(e.into_error())))
    }
}
