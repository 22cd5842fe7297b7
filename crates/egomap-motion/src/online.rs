//! Segments released online, with a bounded lag, equal to the batch result.
//!
//! [`segments_from_betas`](crate::segments_from_betas) needs the future twice: the
//! zero-phase filter's backward pass, and the minimum-duration clean-up (a run's fate depends
//! on its length). [`OnlineSegments`] computes the same segments while β* streams in:
//!
//! 1. **Filter with a finite look-ahead.** The backward pass of the zero-phase filter at
//!    frame t starts from the forward value at t + L (or the last frame, if sooner) and runs
//!    back to t, so it needs only L frames of future. L is where the weight left on frames
//!    further ahead, s^L, falls under [`MotionParams::zero_phase_tail`] (10⁻³: L = 344
//!    frames, 13.8 s, at 25 fps with the default s). The batch path uses the same definition
//!    (see [`smooth_zero_phase`](crate::smooth_zero_phase)), so both compute the same numbers in the
//!    same order. The causal filter (the paper's) needs no look-ahead (L = 0).
//! 2. **Clean-up as a state machine.** With the default order (transitions first): a
//!    transition run of raw labels that reaches 3 s can no longer be removed; a visit, once
//!    short transitions are absorbed, that reaches 10 s can no longer be removed. So a visit
//!    segment is final once the transition after it has lasted 3 s, and a transition segment
//!    once the visit after it has lasted 10 s. The authors' order is the same machine with
//!    the kinds swapped.
//!
//! **Lag.** A visit segment (default order) is final once the transition after it has
//! lasted 3 s; a transition segment once the visit after it has lasted 10 s, counting short
//! walks inside that visit, which must themselves end first (< 3 s). With the filter's
//! look-ahead L, a segment ending at processed frame e is released at the latest when frame
//! e + [`OnlineSegments::lag_frames`] has been pushed, where the lag is
//! L + ⌈fps · min_visit⌉ + ⌈fps · min_transition⌉ frames: 669 frames, 26.8 s, at 25 fps with
//! the defaults (visits at most L + 75 frames, 16.8 s, after they end).
//!
//! **Memory**: the look-ahead window (L + 1 values) and a constant-size state, whatever the
//! video's length; released segments wait in a queue until taken.
//!
//! **Exactness**: released segments followed by [`finish`](OnlineSegments::finish) equal
//! [`segments_from_betas`](crate::segments_from_betas) on the same β*, segment for segment
//! (property tests in this module and in `tests/online.rs`).

use crate::cleanup::{clean_up, smoothing_at, CleanupOrder, Run};
use crate::params::{Boundaries, MotionParams};
use crate::segmenter::gate;
use egomap_format::{Segment, SegmentKind};
use std::collections::VecDeque;

/// Look-ahead of the zero-phase backward pass in frames: the smallest L with s^L ≤ `tail`
/// (0 when s = 0).
pub fn lookahead_frames(s: f64, tail: f64) -> usize {
    if s <= 0.0 {
        return 0;
    }
    // s < 1 and 0 < tail < 1 are validated, so the ratio is finite and positive.
    (tail.ln() / s.ln()).ceil().max(0.0) as usize
}

/// The backward pass over forward values f_t..f_m, given last to first: starts at f_m and
/// runs b ← s·b + (1 − s)·f_k down to k = t. One function for the batch and the online path,
/// so both round identically.
pub(crate) fn backward_pass(s: f64, mut rev: impl Iterator<Item = f64>) -> f64 {
    let mut b = rev.next().unwrap_or(1.0);
    for f in rev {
        b = s * b + (1.0 - s) * f;
    }
    b
}

/// The smoothing used for segments at `fps`: per-frame factor and look-ahead in frames.
pub(crate) fn segment_filter(params: &MotionParams, fps: f64) -> (f64, usize) {
    let s = smoothing_at(params.smoothing, params.reference_fps, fps);
    match params.boundaries {
        Boundaries::Causal => (s, 0),
        // Each pass with half the time constant (s²), so that the two passes together
        // smooth about as much as the paper's single pass.
        Boundaries::ZeroPhase => {
            let s2 = s * s;
            (s2, lookahead_frames(s2, params.zero_phase_tail))
        }
    }
}

/// The label of a smoothed value.
pub(crate) fn label(curve: f64, threshold: f64) -> SegmentKind {
    if curve > threshold {
        SegmentKind::Transition
    } else {
        SegmentKind::Visit
    }
}

/// The smoothed curve, streamed: one value per pushed β*, L frames late.
#[derive(Debug, Clone)]
struct CurveStream {
    s: f64,
    lookahead: usize,
    zero_phase: bool,
    forward: f64,
    /// (frame index, forward value) of frames whose curve value is not out yet.
    window: VecDeque<(u64, f64)>,
}

impl CurveStream {
    fn new(params: &MotionParams, fps: f64) -> Self {
        let (s, lookahead) = segment_filter(params, fps);
        CurveStream {
            s,
            lookahead,
            zero_phase: params.boundaries == Boundaries::ZeroPhase,
            forward: 1.0,
            window: VecDeque::with_capacity(lookahead + 1),
        }
    }

    /// Pushes a gated β*; returns (index, curve value) of the frame that became known.
    fn push(&mut self, index: u64, gated: f64) -> Option<(u64, f64)> {
        self.forward = self.s * self.forward + (1.0 - self.s) * gated;
        if !self.zero_phase {
            return Some((index, self.forward));
        }
        self.window.push_back((index, self.forward));
        if self.window.len() <= self.lookahead {
            return None;
        }
        let v = backward_pass(self.s, self.window.iter().rev().map(|w| w.1));
        self.window.pop_front().map(|(i, _)| (i, v))
    }

    /// The frames still waiting for their future, with their values now that the stream
    /// has ended (the backward pass starts from the last frame).
    fn finish(mut self) -> Vec<(u64, f64)> {
        let mut out = Vec::with_capacity(self.window.len());
        while !self.window.is_empty() {
            let v = backward_pass(self.s, self.window.iter().rev().map(|w| w.1));
            if let Some((i, _)) = self.window.pop_front() {
                out.push((i, v));
            }
        }
        out
    }
}

/// A processed-frame position and its frame index.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Mark {
    pos: u64,
    index: u64,
}

/// The current run of raw (uncleaned) labels.
#[derive(Clone, Copy, Debug)]
struct RawRun {
    kind: SegmentKind,
    start: Mark,
    len: u64,
    /// A run of the first-pass kind that has reached its minimum: it will not be removed.
    kept: bool,
}

/// The kind of the open (unreleased) final segment, once known.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Open {
    Undecided,
    First,
    Second,
}

/// The minimum-duration clean-up of [`clean_up`], streamed over labels.
///
/// Vocabulary, for the default order (transitions first): the *first* kind A is the one whose
/// short runs the first pass removes (transition), the *second* kind B the other (visit).
/// After pass 1, the B runs are the spans of raw B labels and short raw A runs between the
/// kept (long) A runs; pass 2 turns short B runs into A. So the final B segments are exactly
/// the long pass-1 B runs, and everything between them is A.
#[derive(Clone, Debug)]
struct CleanupStream {
    first: SegmentKind,
    min_first: f64,
    min_second: f64,
    order: CleanupOrder,
    fps: f64,
    min_visit_seconds: f64,
    min_transition_seconds: f64,
    /// Labels consumed.
    count: u64,
    last_index: Option<u64>,
    /// Start of the unreleased part.
    from: Mark,
    open: Open,
    /// Kind of the last released segment.
    last_released: Option<SegmentKind>,
    /// The current pass-1 B run: its start, and whether it has reached `min_second`.
    second_run: Option<(Mark, bool)>,
    raw: Option<RawRun>,
    released: VecDeque<Segment>,
}

fn other(k: SegmentKind) -> SegmentKind {
    match k {
        SegmentKind::Visit => SegmentKind::Transition,
        SegmentKind::Transition => SegmentKind::Visit,
    }
}

impl CleanupStream {
    fn new(params: &MotionParams, fps: f64) -> Self {
        let (min_v, min_t) = (
            params.min_visit_seconds * fps,
            params.min_transition_seconds * fps,
        );
        let (first, min_first, min_second) = match params.cleanup_order {
            CleanupOrder::TransitionsFirst => (SegmentKind::Transition, min_t, min_v),
            CleanupOrder::VisitsFirst => (SegmentKind::Visit, min_v, min_t),
        };
        CleanupStream {
            first,
            min_first,
            min_second,
            order: params.cleanup_order,
            fps,
            min_visit_seconds: params.min_visit_seconds,
            min_transition_seconds: params.min_transition_seconds,
            count: 0,
            last_index: None,
            from: Mark { pos: 0, index: 0 },
            open: Open::Undecided,
            last_released: None,
            second_run: None,
            raw: None,
            released: VecDeque::new(),
        }
    }

    fn release(&mut self, end: Mark, kind: SegmentKind) {
        self.released.push_back(Segment {
            start_frame: self.from.index,
            // A segment ends where the next begins (frames skipped by a stride belong to the
            // segment before them), as in the batch path.
            end_frame: end.index - 1,
            kind,
            label: None,
        });
        self.from = end;
        self.last_released = Some(kind);
    }

    fn push(&mut self, index: u64, kind: SegmentKind) {
        let here = Mark {
            pos: self.count,
            index,
        };
        self.count += 1;
        self.last_index = Some(index);
        if self.count == 1 {
            self.from = here;
        }
        let a = self.first;
        match &mut self.raw {
            Some(r) if r.kind == kind => r.len += 1,
            slot => {
                if let Some(closed) = *slot {
                    if closed.kind == a {
                        if closed.kept {
                            // A kept A run ends: a pass-1 B run starts here.
                            self.second_run = Some((here, false));
                        } else if self.second_run.is_none() {
                            // A short A run at the very start: absorbed into the B run after it.
                            self.second_run = Some((closed.start, false));
                        }
                    }
                } else if kind != a {
                    self.second_run = Some((here, false));
                }
                *slot = Some(RawRun {
                    kind,
                    start: here,
                    len: 1,
                    kept: false,
                });
            }
        }
        let Some(raw) = self.raw else { return };
        if raw.kind == a && !raw.kept && raw.len as f64 >= self.min_first {
            // This A run will not be removed: the B run before it (if any) ends at its start.
            if let Some(r) = &mut self.raw {
                r.kept = true;
            }
            let end = raw.start;
            match self.second_run.take() {
                Some((_, true)) => {
                    // A long B run: final; the open segment becomes A.
                    self.release(end, other(a));
                    self.open = Open::First;
                }
                // A short B run becomes A in pass 2 (and there are two pass-1 runs now).
                Some((_, false)) | None => {
                    if self.open == Open::Undecided {
                        self.open = Open::First;
                    }
                }
            }
        }
        if raw.kind != a {
            if let Some((start, long)) = self.second_run {
                if !long && (here.pos + 1 - start.pos) as f64 >= self.min_second {
                    self.second_run = Some((start, true));
                    if self.open == Open::First {
                        self.release(start, a);
                    }
                    self.open = Open::Second;
                }
            }
        }
    }

    /// Segments the frames pushed since the last release into, now that the stream has
    /// ended: the batch clean-up over a compressed copy of the unreleased part, preceded by
    /// a run standing for the released history.
    fn finish(mut self) -> Vec<Segment> {
        let mut out: Vec<Segment> = self.released.drain(..).collect();
        let (Some(raw), Some(last_index)) = (self.raw, self.last_index) else {
            return out;
        };
        let n = self.count;
        let a = self.first;
        // (kind, start, end) in processed positions, and each start's frame index.
        let mut parts: Vec<(SegmentKind, Mark, u64)> = Vec::new();
        let second_start = self.second_run.map(|(m, _)| m);
        if self.open == Open::First {
            parts.push((a, self.from, second_start.map_or(n, |m| m.pos)));
        }
        match second_start {
            Some(s) => {
                let open_a = raw.kind == a && !raw.kept;
                let end = if open_a { raw.start.pos } else { n };
                parts.push((other(a), s, end));
                if open_a {
                    parts.push((a, raw.start, n));
                }
            }
            None if self.open != Open::First => parts.push((a, self.from, n)),
            None => {}
        }
        parts.retain(|p| p.2 > p.1.pos);
        // The released history ends with a segment of `last_released` kind that the clean-up
        // keeps; one run at its kind's minimum stands for it.
        let context = self.last_released.map(|k| {
            let min = if k == a {
                self.min_first
            } else {
                self.min_second
            };
            (k, (min.ceil().max(1.0)) as usize)
        });
        let offset = context.map_or(0, |c| c.1);
        let base = self.from.pos;
        let mut runs: Vec<Run> = Vec::with_capacity(parts.len() + 1);
        let mut starts: Vec<(usize, u64)> = Vec::with_capacity(parts.len());
        if let Some((k, len)) = context {
            runs.push(Run {
                kind: k,
                start: 0,
                len,
            });
        }
        for (k, m, end) in &parts {
            let start = offset + (m.pos - base) as usize;
            runs.push(Run {
                kind: *k,
                start,
                len: (end - m.pos) as usize,
            });
            starts.push((start, m.index));
        }
        let cleaned = clean_up(
            runs,
            self.fps,
            self.min_visit_seconds,
            self.min_transition_seconds,
            self.order,
        );
        // Merging only removes run starts, so each remaining start is one of `starts`.
        let tail: Vec<(u64, SegmentKind)> = cleaned
            .iter()
            .filter(|r| r.start >= offset)
            .filter_map(|r| {
                starts
                    .iter()
                    .find(|s| s.0 == r.start)
                    .map(|s| (s.1, r.kind))
            })
            .collect();
        for (i, &(start, kind)) in tail.iter().enumerate() {
            let end_frame = tail.get(i + 1).map_or(last_index, |next| next.0 - 1);
            out.push(Segment {
                start_frame: start,
                end_frame,
                kind,
                label: None,
            });
        }
        out
    }
}

/// Segments from a stream of β*, released as soon as they can no longer change (see the
/// module docs for the lag and the exactness guarantee).
#[derive(Clone, Debug)]
pub struct OnlineSegments {
    params: MotionParams,
    threshold: f64,
    curve: CurveStream,
    cleanup: CleanupStream,
    lag: u64,
}

impl OnlineSegments {
    /// Segments for β* at `fps` processed frames per second under `params` (validated by
    /// the caller, e.g. [`MotionSegmenter::new`](crate::MotionSegmenter::new)).
    pub fn new(params: &MotionParams, fps: f64) -> Self {
        let curve = CurveStream::new(params, fps);
        // A kind's run is kept at its ⌈minimum⌉-th frame; a visit's count may wait for a short
        // walk inside it to end (under ⌈minimum⌉ of the other kind): see the module docs.
        let frames = |sec: f64| (sec * fps).ceil().max(0.0) as u64;
        let cleanup = frames(params.min_visit_seconds) + frames(params.min_transition_seconds);
        let lag = curve.lookahead as u64 + cleanup.max(1);
        OnlineSegments {
            params: params.clone(),
            threshold: params.threshold,
            curve,
            cleanup: CleanupStream::new(params, fps),
            lag,
        }
    }

    /// The most processed frames that can follow a segment's last frame before it is
    /// released: look-ahead of the filter plus both minimum durations (at least 1).
    pub fn lag_frames(&self) -> u64 {
        self.lag
    }

    /// Look-ahead of the segment filter, frames (0 for causal boundaries).
    pub fn lookahead_frames(&self) -> usize {
        self.curve.lookahead
    }

    /// Pushes frame `index`'s β* (rate-normalised, as [`MotionFrame::beta_star`] reports
    /// it). Indices must increase; the caller checks.
    ///
    /// [`MotionFrame::beta_star`]: egomap_format::MotionFrame::beta_star
    pub fn push(&mut self, index: u64, beta_star: f64) {
        if let Some((i, v)) = self.curve.push(index, gate(beta_star, &self.params)) {
            self.cleanup.push(i, label(v, self.threshold));
        }
    }

    /// The next segment that has become final, oldest first.
    pub fn pop(&mut self) -> Option<Segment> {
        self.cleanup.released.pop_front()
    }

    /// Segments final but not yet taken.
    pub fn pending(&self) -> usize {
        self.cleanup.released.len()
    }

    /// Ends the stream: every segment not yet taken with [`pop`](Self::pop), up to the last
    /// frame pushed.
    pub fn finish(self) -> Vec<Segment> {
        let mut cleanup = self.cleanup;
        for (i, v) in self.curve.finish() {
            cleanup.push(i, label(v, self.threshold));
        }
        cleanup.finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cleanup::runs;
    use proptest::prelude::*;
    use SegmentKind::{Transition as T, Visit as V};

    /// The batch clean-up of `labels` at frame indices `idx`, as segments.
    fn batch(labels: &[SegmentKind], idx: &[u64], params: &MotionParams, fps: f64) -> Vec<Segment> {
        let cleaned = clean_up(
            runs(labels),
            fps,
            params.min_visit_seconds,
            params.min_transition_seconds,
            params.cleanup_order,
        );
        cleaned
            .iter()
            .enumerate()
            .map(|(i, r)| Segment {
                start_frame: idx[r.start],
                end_frame: cleaned
                    .get(i + 1)
                    .map_or(idx[r.start + r.len - 1], |n| idx[n.start] - 1),
                kind: r.kind,
                label: None,
            })
            .collect()
    }

    /// The streamed clean-up of the same labels, popping after every push.
    fn streamed(
        labels: &[SegmentKind],
        idx: &[u64],
        params: &MotionParams,
        fps: f64,
    ) -> Vec<Segment> {
        let mut c = CleanupStream::new(params, fps);
        let mut out = Vec::new();
        for (&k, &i) in labels.iter().zip(idx) {
            c.push(i, k);
            out.extend(c.released.drain(..));
        }
        out.extend(c.finish());
        out
    }

    fn params(order: CleanupOrder, min_v: f64, min_t: f64) -> MotionParams {
        MotionParams {
            cleanup_order: order,
            min_visit_seconds: min_v,
            min_transition_seconds: min_t,
            ..MotionParams::default()
        }
    }

    fn labels(spec: &[(SegmentKind, usize)]) -> Vec<SegmentKind> {
        spec.iter()
            .flat_map(|&(k, n)| std::iter::repeat_n(k, n))
            .collect()
    }

    #[test]
    fn lookahead_is_where_the_tail_weight_drops_under_the_tolerance() {
        let s2 = 0.99f64 * 0.99;
        let l = lookahead_frames(s2, 1e-3);
        assert!(s2.powi(l as i32) <= 1e-3 && s2.powi(l as i32 - 1) > 1e-3);
        assert_eq!(l, 344);
        assert_eq!(lookahead_frames(0.0, 1e-3), 0);
    }

    #[test]
    fn a_visit_is_released_once_the_walk_after_it_has_lasted_its_minimum() {
        // 1 fps: visits >= 10 s, transitions >= 3 s.
        let p = params(CleanupOrder::TransitionsFirst, 10.0, 3.0);
        let mut c = CleanupStream::new(&p, 1.0);
        let l = labels(&[(V, 12), (T, 5), (V, 11)]);
        let mut released_at = Vec::new();
        for (i, &k) in l.iter().enumerate() {
            c.push(i as u64, k);
            if let Some(s) = c.released.pop_front() {
                released_at.push((i, s));
            }
        }
        let seg = |a, b, kind| Segment {
            start_frame: a,
            end_frame: b,
            kind,
            label: None,
        };
        assert_eq!(
            released_at,
            vec![
                // The walk starts at 12 and is kept at its third frame, 14.
                (14, seg(0, 11, V)),
                // The visit starts at 17 and is kept at its tenth frame, 26.
                (26, seg(12, 16, T)),
            ]
        );
        assert_eq!(c.finish(), vec![seg(17, 27, V)]);
    }

    #[test]
    fn edge_cases_match_the_batch() {
        let cases: Vec<Vec<(SegmentKind, usize)>> = vec![
            vec![],
            vec![(V, 1)],
            vec![(T, 2)],
            vec![(T, 5)],
            vec![(V, 4), (T, 4)],
            vec![(T, 4), (V, 4)],
            vec![(T, 2), (V, 30)],
            vec![(V, 3), (T, 1), (V, 6)],
            vec![(V, 20), (T, 5), (V, 4), (T, 6), (V, 30)],
            vec![(T, 5), (V, 5), (T, 5), (V, 12), (T, 2)],
        ];
        for order in [CleanupOrder::TransitionsFirst, CleanupOrder::VisitsFirst] {
            for (min_v, min_t) in [(10.0, 3.0), (0.0, 0.0), (2.5, 7.0)] {
                let p = params(order, min_v, min_t);
                for spec in &cases {
                    let l = labels(spec);
                    let idx: Vec<u64> = (0..l.len() as u64).map(|i| 3 * i + 5).collect();
                    assert_eq!(
                        streamed(&l, &idx, &p, 1.0),
                        batch(&l, &idx, &p, 1.0),
                        "{order:?} {min_v} {min_t} {spec:?}"
                    );
                }
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

        /// Random run-length label sequences, both orders, random minima and index gaps.
        #[test]
        fn streamed_cleanup_equals_batch(
            spec in prop::collection::vec((any::<bool>(), 1usize..25), 0..30),
            gaps in prop::collection::vec(1u64..4, 800),
            visits_first in any::<bool>(),
            min_v in 0.0f64..15.0,
            min_t in 0.0f64..8.0,
        ) {
            let spec: Vec<(SegmentKind, usize)> =
                spec.iter().map(|&(t, n)| (if t { T } else { V }, n)).collect();
            let l = labels(&spec);
            let mut idx = Vec::with_capacity(l.len());
            let mut i = 0u64;
            for g in gaps.iter().cycle().take(l.len()) {
                i += g;
                idx.push(i);
            }
            let order = if visits_first { CleanupOrder::VisitsFirst } else { CleanupOrder::TransitionsFirst };
            let p = params(order, min_v, min_t);
            prop_assert_eq!(streamed(&l, &idx, &p, 1.0), batch(&l, &idx, &p, 1.0));
        }
    }
}
