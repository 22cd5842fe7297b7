//! Running a map over one video's frame stream and its segments, and the CSV outputs.

use std::io::Write;

use serde::{Deserialize, Serialize};

use egomap_format::{FrameObservation, Segment, SegmentKind};

use crate::{Error, FrameLocalisation, Hypothesis, Map, Result, StationId};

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
    /// What the map remembers of the frame's MAP station (None in transitions and while
    /// the new-station hypothesis leads).
    pub recall: Option<Recall>,
}

/// What the map remembers of a known station, for a caller that wants context with the
/// localisation ("last time here", "usually here for"), as of the frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Recall {
    /// Earlier visits of the station (decided before the visit in progress).
    pub visits: usize,
    /// Seconds from the end of the station's last visit to this frame, when that visit was
    /// in the same video (timestamps of different videos are not comparable).
    pub since_last: Option<f64>,
    /// The station's median visit duration, seconds.
    pub usual_dwell: Option<f64>,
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
    /// The second most probable hypothesis, if any ([`crate::VisitDecision::runner_up`]).
    pub runner_up: Option<Hypothesis>,
    /// Log posterior of the decision minus the runner-up's, nats.
    pub log_odds: Option<f64>,
    /// Log posterior of the decision minus the new-station hypothesis's, nats (None when
    /// the visit made a new station).
    pub log_odds_new: Option<f64>,
    /// The segment's label (ground-truth segments carry one), for evaluation.
    pub label: Option<String>,
    /// The winning (or best) known station's share of the visit's own-station gain
    /// ([`crate::VisitDecision::own_share`]).
    pub own_share: Option<f64>,
    /// The decision was close ([`crate::VisitDecision::close`]).
    pub close: bool,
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
    /// What the revision at the video's end did (with [`MapParams::revise`](crate::MapParams::revise)).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub revision: Option<crate::Revision>,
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

/// Where a video's mapping stands at its last segment boundary: everything before
/// `next_segment` is final (visits decided and learnt, rows reported), nothing after it has
/// touched the map. Saved with the map, it lets an interrupted video resume there.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StreamPosition {
    /// The first segment not yet finished.
    pub next_segment: usize,
    /// Totals over the finished segments.
    pub summary: StreamSummary,
}

/// The map over one video's frames and segments, fed incrementally: segments as the motion
/// stage releases them, frames as they are quantised. [`run_stream`] is this fed all
/// segments first, so the online and the batch paths make the same calls on the map in the
/// same order and give identical results.
///
/// A frame may be pushed once the segment covering it has been pushed
/// ([`covered_until`](Self::covered_until)); frames come in increasing order, segments sorted
/// and non-overlapping. A visit is decided when the first frame after it arrives, or at
/// [`finish`](Self::finish).
#[derive(Debug)]
pub struct StreamRunner<'a> {
    map: &'a mut Map,
    video_id: String,
    segments: Vec<Segment>,
    summary: StreamSummary,
    /// Totals at the start of the open segment (what [`StreamPosition`] reports).
    at_boundary: StreamSummary,
    cursor: usize,
    open: Option<usize>,
    last: Option<u64>,
    max_step: u64,
}

impl<'a> StreamRunner<'a> {
    /// Start video `video_id` on `map` (flat station prior, eq 9).
    pub fn new(map: &'a mut Map, video_id: &str) -> Result<Self> {
        map.begin_video(video_id)?;
        Ok(StreamRunner::at(map, video_id, StreamPosition::default()))
    }

    /// Continue video `video_id` from `position`, a boundary reported by
    /// [`position`](Self::position) of an earlier runner over the same video and segments,
    /// on the map as saved at that boundary. The segments before `position.next_segment`
    /// must be pushed again (they are checked, not re-run); frames before the start of
    /// that segment must not be pushed.
    pub fn resume(map: &'a mut Map, video_id: &str, position: StreamPosition) -> Result<Self> {
        if map.in_visit() {
            return Err(Error::VisitState(
                "cannot resume a video while a visit is in progress",
            ));
        }
        if map.video() != Some(video_id) {
            return Err(Error::SegmentMismatch(format!(
                "the map was saved in video {:?}, not in {video_id:?}: cannot resume it there",
                map.video().unwrap_or("(none)")
            )));
        }
        Ok(StreamRunner::at(map, video_id, position))
    }

    fn at(map: &'a mut Map, video_id: &str, position: StreamPosition) -> Self {
        StreamRunner {
            map,
            video_id: video_id.to_string(),
            segments: Vec::new(),
            summary: position.summary.clone(),
            at_boundary: position.summary,
            cursor: position.next_segment,
            open: None,
            last: None,
            max_step: 1,
        }
    }

    /// Add the next segment.
    pub fn push_segment(&mut self, segment: Segment) -> Result<()> {
        let i = self.segments.len();
        if segment.start_frame > segment.end_frame {
            return Err(Error::SegmentMismatch(format!(
                "segment {i} starts at frame {} after its end {}",
                segment.start_frame, segment.end_frame
            )));
        }
        if let Some(prev) = self.segments.last() {
            if segment.start_frame <= prev.end_frame {
                return Err(Error::SegmentMismatch(format!(
                    "segment {i} (frames {}–{}) overlaps or precedes segment {} (frames {}–{})",
                    segment.start_frame,
                    segment.end_frame,
                    i - 1,
                    prev.start_frame,
                    prev.end_frame
                )));
            }
        }
        self.segments.push(segment);
        Ok(())
    }

    /// Segments pushed so far.
    pub fn segments(&self) -> &[Segment] {
        &self.segments
    }

    /// The last frame covered by the segments pushed so far (None before the first).
    pub fn covered_until(&self) -> Option<u64> {
        self.segments.last().map(|s| s.end_frame)
    }

    /// The last boundary: every segment before it is final.
    pub fn position(&self) -> StreamPosition {
        StreamPosition {
            next_segment: self.open.unwrap_or(self.cursor),
            summary: if self.open.is_some() {
                self.at_boundary.clone()
            } else {
                self.summary.clone()
            },
        }
    }

    /// The first frame of the segment at [`position`](Self::position), once pushed.
    pub fn boundary_frame(&self) -> Option<u64> {
        self.segments
            .get(self.position().next_segment)
            .map(|s| s.start_frame)
    }

    /// Totals so far.
    pub fn summary(&self) -> &StreamSummary {
        &self.summary
    }

    /// The map being run.
    pub fn map(&self) -> &Map {
        self.map
    }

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
            video_id: self.video_id.clone(),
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
            runner_up: d.runner_up,
            log_odds: d.log_odds,
            log_odds_new: d.log_odds_new,
            label: seg.label.clone(),
            own_share: d.own_share,
            close: d.close,
        }));
        self.summary.visits += 1;
        self.summary.new_stations += d.is_new as usize;
        Ok(())
    }

    /// No frame before `frame_index` is still to come: finish the segments that end before
    /// it, so that a visit is decided as soon as its last frame is in, without waiting for
    /// the segment after it to be released. [`push_frame`](Self::push_frame) does the same
    /// for its frame, so calling this early changes when, not what, the map computes.
    pub fn frames_reached(&mut self, frame_index: u64, sink: &mut dyn FnMut(Event)) -> Result<()> {
        while self.cursor < self.segments.len()
            && self.segments[self.cursor].end_frame < frame_index
        {
            if self.open == Some(self.cursor) {
                self.close(sink)?;
            } else if self.segments[self.cursor].kind == SegmentKind::Visit {
                self.summary.empty_visits += 1;
            }
            self.cursor += 1;
        }
        Ok(())
    }

    /// Process one frame: localise it if it lies in a visit, deciding the visit before it
    /// first if this frame is past its end.
    pub fn push_frame(&mut self, f: &FrameObservation, sink: &mut dyn FnMut(Event)) -> Result<()> {
        if let Some(p) = self.last {
            if f.frame_index <= p {
                return Err(Error::FramesOutOfOrder {
                    frame_index: f.frame_index,
                    previous: p,
                });
            }
            self.max_step = self.max_step.max(f.frame_index - p);
        }
        self.last = Some(f.frame_index);
        self.frames_reached(f.frame_index, sink)?;
        if self.cursor == self.segments.len()
            || self.segments[self.cursor].start_frame > f.frame_index
        {
            return Err(Error::SegmentMismatch(format!(
                "frame {} is not covered by any segment",
                f.frame_index
            )));
        }
        if self.open != Some(self.cursor) {
            self.at_boundary = self.summary.clone();
        }
        self.summary.frames += 1;
        let cursor = self.cursor;
        let kind = self.segments[cursor].kind;
        let loc = match kind {
            SegmentKind::Visit => {
                if self.open != Some(cursor) {
                    self.map.begin_visit()?;
                    self.open = Some(cursor);
                }
                self.summary.visit_frames += 1;
                Some(self.map.observe(f)?)
            }
            SegmentKind::Transition => {
                self.open = Some(cursor);
                None
            }
        };
        let recall = match loc.as_ref().map(|l| l.map_station) {
            Some(Hypothesis::Known(s)) => self.recall(s, f.timestamp),
            _ => None,
        };
        sink(Event::Frame(FrameRow {
            video_id: self.video_id.clone(),
            frame_index: f.frame_index,
            timestamp: f.timestamp,
            segment: cursor,
            kind,
            localisation: loc,
            recall,
        }));
        Ok(())
    }

    /// [`Recall`] of known station `s` at time `t` of this video.
    fn recall(&self, s: StationId, t: f64) -> Option<Recall> {
        let h = self.map.history(s).ok()?;
        let mut d: Vec<f64> = h.iter().map(|v| v.duration).collect();
        d.sort_by(f64::total_cmp);
        let n = d.len();
        let usual_dwell = match n {
            0 => None,
            _ if n % 2 == 1 => Some(d[n / 2]),
            _ => Some(0.5 * (d[n / 2 - 1] + d[n / 2])),
        };
        let since_last = h
            .last()
            .filter(|v| v.video_id == self.video_id)
            .map(|v| t - v.end_time);
        Some(Recall {
            visits: n,
            since_last,
            usual_dwell,
        })
    }

    /// End the video: decide the visit in progress and check that the segments after the
    /// last frame are only what a processing stride skipped.
    pub fn finish(mut self, sink: &mut dyn FnMut(Event)) -> Result<StreamSummary> {
        if let Err(e) = self.close(sink) {
            self.map.abort_visit();
            return Err(e);
        }
        let Some(last) = self.last else {
            if self.segments.len() <= self.cursor {
                return Ok(self.summary);
            }
            return Err(Error::SegmentMismatch(
                "the frame stream is empty but segments were given".into(),
            ));
        };
        // Segments after the last frame: within one processing stride they are frames the
        // stride skipped; further out they belong to another (longer) video.
        for (i, s) in self.segments.iter().enumerate().skip(self.cursor + 1) {
            if s.start_frame > last + self.max_step {
                return Err(Error::SegmentMismatch(format!(
                    "segment {i} (frames {}–{}) lies beyond the last frame {last}",
                    s.start_frame, s.end_frame
                )));
            }
            if s.kind == SegmentKind::Visit {
                self.summary.empty_visits += 1;
            }
        }
        if self.map.params().revise != crate::Revise::Off {
            // Beyond the paper (MapParams::revise): the video's end is where past decisions
            // are revised; the rows already reported stay the online decisions.
            self.summary.revision = Some(self.map.revise()?);
        }
        Ok(self.summary)
    }

    /// Stop without finishing: the visit in progress is discarded, the map stays at the
    /// last boundary, which is returned.
    pub fn abort(self) -> StreamPosition {
        let pos = self.position();
        self.map.abort_visit();
        pos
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
    check_segments(segments)?;
    let mut r = StreamRunner::new(map, video_id)?;
    let res = (|| {
        for s in segments {
            r.push_segment(s.clone())?;
        }
        for item in frames {
            let f = item.map_err(|e| Error::Frames(e.into()))?;
            r.push_frame(&f, sink)?;
        }
        Ok(())
    })();
    match res {
        Ok(()) => r.finish(sink),
        Err(e) => {
            r.abort();
            Err(e)
        }
    }
}

fn f(x: f64) -> String {
    egomap_format::decimal(x)
}

/// Writes [`FrameRow`]s as CSV:
/// `video,frame,time,kind,station,posterior,view,unmodelled,top,visits_before,since_last,usual_dwell`,
/// where `station` is a station id, `new`, or empty in transitions, `top` lists
/// `station:posterior` pairs separated by `;`, and the last three are the [`Recall`] of a
/// known MAP station (empty otherwise).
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
            "visits_before",
            "since_last",
            "usual_dwell",
        ])?;
        Ok(FrameCsvWriter { w })
    }

    /// Write one row.
    pub fn write(&mut self, row: &FrameRow) -> Result<()> {
        let rc = row.recall.as_ref();
        let (station, post, view, unmod, top) = match &row.localisation {
            None => Default::default(),
            Some(l) => (
                l.map_station.to_string(),
                l.top.first().map(|t| f(t.posterior)).unwrap_or_default(),
                l.map_view.map(|v| v.to_string()).unwrap_or_default(),
                l.unmodelled_won.to_string(),
                l.top
                    .iter()
                    .map(|t| format!("{}:{}", t.station, f(t.posterior)))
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
            rc.map(|r| r.visits.to_string()).unwrap_or_default(),
            rc.and_then(|r| r.since_last).map(f).unwrap_or_default(),
            rc.and_then(|r| r.usual_dwell).map(f).unwrap_or_default(),
        ])?;
        Ok(())
    }

    /// Copy the data rows of an earlier CSV of the same kind (its header is checked and
    /// skipped), at most `max_rows` of them, so that a resumed run's file continues the
    /// interrupted one. Returns the rows copied.
    pub fn copy_rows_from(&mut self, earlier: impl std::io::Read, max_rows: u64) -> Result<u64> {
        copy_csv_rows(&mut self.w, earlier, 12, max_rows)
    }

    /// Flush and return the writer.
    pub fn finish(self) -> Result<W> {
        self.w
            .into_inner()
            .map_err(|e| Error::Csv(csv::Error::from(e.into_error())))
    }
}

/// Copies at most `max_rows` data rows of an earlier CSV with `columns` columns (its header is
/// checked and skipped) into `w`; returns the rows copied. Shared by the frame and visit CSV
/// writers for resumed runs.
fn copy_csv_rows<W: Write>(
    w: &mut csv::Writer<W>,
    earlier: impl std::io::Read,
    columns: usize,
    max_rows: u64,
) -> Result<u64> {
    let mut r = csv::Reader::from_reader(earlier);
    let header = r.headers()?.clone();
    if header.len() != columns {
        return Err(Error::CsvShape(format!(
            "it has {} columns, not {columns}",
            header.len()
        )));
    }
    let mut n = 0;
    for rec in r.records() {
        if n == max_rows {
            break;
        }
        w.write_record(&rec?)?;
        n += 1;
    }
    Ok(n)
}

/// Writes [`VisitRow`]s as CSV:
/// `video,visit,segment,start_frame,end_frame,start_time,end_time,frames,station,is_new,posterior,label,runner_up,log_odds,log_odds_new`
/// (`runner_up` is a station id or `new`; the log odds are in nats; empty cells for "none").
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
            "runner_up",
            "log_odds",
            "log_odds_new",
            "own_share",
            "close",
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
            row.runner_up.map(|h| h.to_string()).unwrap_or_default(),
            row.log_odds.map(f).unwrap_or_default(),
            row.log_odds_new.map(f).unwrap_or_default(),
            row.own_share.map(f).unwrap_or_default(),
            row.close.to_string(),
        ])?;
        Ok(())
    }

    /// Copy the data rows of an earlier CSV of the same kind (its header is checked and
    /// skipped), at most `max_rows` of them, so that a resumed run's file continues the
    /// interrupted one. Returns the rows copied.
    pub fn copy_rows_from(&mut self, earlier: impl std::io::Read, max_rows: u64) -> Result<u64> {
        copy_csv_rows(&mut self.w, earlier, 17, max_rows)
    }

    /// Flush and return the writer.
    pub fn finish(self) -> Result<W> {
        self.w
            .into_inner()
            .map_err(|e| Error::Csv(csv::Error::from(e.into_error())))
    }
}
