//! The streaming segmenter: grey frames in, one [`MotionFrame`] per frame out, segments
//! released online with a bounded lag ([`crate::online`]) and the rest at the end.

use crate::cleanup::{clean_up, runs, smoothing_at};
use crate::online::{backward_pass, label, segment_filter, OnlineSegments};
use crate::params::{Boundaries, MotionParams};
use crate::zoom::{fit_beta, CellPoint};
use crate::{Error, Result};
use egomap_format::{MotionFrame, MotionSummary, Segment, SegmentKind};
use egomap_opencv::lk::{resize_grey, GridFlow, GridTracker};

/// One decoded frame, 8-bit grey, row-major without padding.
#[derive(Clone, Copy, Debug)]
pub struct GreyFrame<'a> {
    /// `width * height` bytes.
    pub data: &'a [u8],
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// Index of the frame in the source (strictly increasing; gaps allowed, e.g. a stride).
    pub frame_index: u64,
    /// Presentation time, seconds.
    pub timestamp: f64,
}

/// Processing size for a `width × height` frame: `process_width` wide (never upscaled),
/// height scaled to keep the aspect ratio.
pub fn processing_size(width: u32, height: u32, process_width: u32) -> (u32, u32) {
    if width <= process_width {
        return (width, height);
    }
    let h =
        (u64::from(height) * u64::from(process_width) + u64::from(width) / 2) / u64::from(width);
    (process_width, (h as u32).max(1))
}

/// Motion segmentation run online over a stream of frames.
///
/// Per frame: downscale, track the grid from the previous frame, fit β*, smooth to β̂ and
/// label (β̂ > threshold: transition). Defined behaviour on bad input:
///
/// - The first frame has no pair: it reports β* = β̂ = 1, no tracked cells, visit; it is not
///   counted as a fallback.
/// - No fit (fewer than `min_tracked_cells` cells tracked, e.g. black, blank or
///   featureless frames): β* = `fallback_beta` (1), counted in
///   [`MotionSummary::fallback_frames`]. Frozen frames track with zero flow and give β* = 1
///   without a fallback.
/// - A frame of a different size from the one before: tracking restarts at that frame (no
///   pair across the change, so it is a fallback frame) and
///   [`size_changes`](Self::size_changes) counts it.
/// - A buffer that does not match its size, or a frame index not after the previous one: an
///   error, and the segmenter state is unchanged.
///
/// Segments: [`take_segments`](Self::take_segments) returns the segments that have become
/// final (they can no longer change), at most [`lag_frames`](Self::lag_frames) processed
/// frames after their last frame; [`finish`](Self::finish) returns the rest. Together they
/// equal [`segments_from_betas`] on the pushed β*. Memory is bounded by that lag (the filter's
/// look-ahead window), not by the video's length, as long as segments are taken; if they are
/// never taken, `finish` returns them all (a few dozen bytes per segment).
#[derive(Debug)]
pub struct MotionSegmenter {
    params: MotionParams,
    fps: f64,
    s: f64,
    rate_exponent: f64,
    tracker: GridTracker,
    beta_hat: f64,
    last_index: Option<u64>,
    source_size: Option<(u32, u32)>,
    fallback_frames: u64,
    size_changes: u64,
    rejected_frames: u64,
    frames: u64,
    segments: OnlineSegments,
}

impl MotionSegmenter {
    /// A segmenter for frames processed at `fps` frames per second (the rate of the frames
    /// actually pushed, after any stride).
    pub fn new(params: MotionParams, fps: f64) -> Result<Self> {
        params.validate()?;
        if !(fps > 0.0 && fps.is_finite()) {
            return Err(Error::InvalidParams(format!(
                "frame rate must be finite and > 0, got {fps}"
            )));
        }
        let s = smoothing_at(params.smoothing, params.reference_fps, fps);
        let rate_exponent = if params.rate_normalise {
            params.reference_fps / fps
        } else {
            1.0
        };
        let tracker = GridTracker::new(params.lk.clone())?;
        let segments = OnlineSegments::new(&params, fps);
        Ok(MotionSegmenter {
            params,
            fps,
            s,
            rate_exponent,
            tracker,
            beta_hat: 1.0,
            last_index: None,
            source_size: None,
            fallback_frames: 0,
            size_changes: 0,
            rejected_frames: 0,
            frames: 0,
            segments,
        })
    }

    /// The parameters in use.
    pub fn params(&self) -> &MotionParams {
        &self.params
    }

    /// The processed frame rate the segmenter was made for.
    pub fn fps(&self) -> f64 {
        self.fps
    }

    /// The per-frame smoothing factor at this frame rate.
    pub fn smoothing_factor(&self) -> f64 {
        self.s
    }

    /// Frames pushed so far.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// The longest a segment waits, in processed frames after its last frame, before
    /// [`take_segments`](Self::take_segments) returns it: the segment filter's look-ahead
    /// plus the two minimum durations (669 frames, 26.8 s, at 25 fps with the defaults; see
    /// [`crate::online`]).
    pub fn lag_frames(&self) -> u64 {
        self.segments.lag_frames()
    }

    /// Segments that have become final since the last call, in time order. Their
    /// concatenation with what [`finish`](Self::finish) returns is the batch result.
    pub fn take_segments(&mut self) -> Vec<Segment> {
        std::iter::from_fn(|| self.segments.pop()).collect()
    }

    /// Frames so far whose β* fell back.
    pub fn fallback_frames(&self) -> u64 {
        self.fallback_frames
    }

    /// Frames so far whose β* was beyond [`MotionParams::max_zoom_step`] and entered the
    /// smoothing as 1.
    pub fn rejected_frames(&self) -> u64 {
        self.rejected_frames
    }

    /// Frame-size changes seen so far.
    pub fn size_changes(&self) -> u64 {
        self.size_changes
    }

    /// Processes one frame.
    pub fn push(&mut self, frame: GreyFrame<'_>) -> Result<MotionFrame> {
        let n = u64::from(frame.width) * u64::from(frame.height);
        if frame.width == 0 || frame.height == 0 || frame.data.len() as u64 != n {
            return Err(Error::FrameBuffer {
                frame_index: frame.frame_index,
                width: frame.width,
                height: frame.height,
                len: frame.data.len(),
            });
        }
        if let Some(prev) = self.last_index {
            if frame.frame_index <= prev {
                return Err(Error::FrameOrder {
                    previous: prev,
                    got: frame.frame_index,
                });
            }
        }
        let size = (frame.width, frame.height);
        let size_changed = self.source_size.is_some_and(|s| s != size);
        let (pw, ph) = processing_size(frame.width, frame.height, self.params.process_width);
        let small;
        let pixels: &[u8] = if (pw, ph) == size {
            frame.data
        } else {
            small = resize_grey(frame.data, frame.width, frame.height, pw, ph)?;
            &small
        };
        if size_changed {
            self.tracker.reset();
        }
        let flow = self.tracker.push(pixels, pw, ph)?;
        // Everything fallible is done: commit the frame.
        if size_changed {
            self.size_changes += 1;
        }
        let first = self.last_index.is_none();
        self.last_index = Some(frame.frame_index);
        self.source_size = Some(size);

        let (fit, tracked) = match &flow {
            Some(flow) => (self.fit(flow), flow.tracked_cells()),
            None => (None, 0),
        };
        let beta_star = match fit {
            Some(b) => b.powf(self.rate_exponent),
            None => {
                if !first {
                    self.fallback_frames += 1;
                }
                self.params.fallback_beta
            }
        };
        let gated = gate(beta_star, &self.params);
        if gated != beta_star {
            self.rejected_frames += 1;
        }
        self.beta_hat = self.s * self.beta_hat + (1.0 - self.s) * gated;
        let raw_label = label(self.beta_hat, self.params.threshold);
        self.frames += 1;
        self.segments.push(frame.frame_index, beta_star);
        Ok(MotionFrame {
            frame_index: frame.frame_index,
            timestamp: frame.timestamp,
            beta_star,
            beta_hat: self.beta_hat,
            tracked_cells: tracked.min(usize::from(u16::MAX)) as u16,
            raw_label,
        })
    }

    /// β* for a frame pair, or `None` when it cannot be fitted (too few cells, degenerate or
    /// non-positive).
    fn fit(&self, flow: &GridFlow) -> Option<f64> {
        let (w, h) = (f64::from(flow.width), f64::from(flow.height));
        let cells: Vec<CellPoint> = flow
            .cells
            .iter()
            .filter(|c| c.tracked)
            .map(|c| {
                CellPoint::from_pixels(
                    f64::from(c.centre_x),
                    f64::from(c.centre_y),
                    f64::from(c.dx),
                    f64::from(c.dy),
                    w,
                    h,
                )
            })
            .collect();
        if cells.len() < usize::from(self.params.min_tracked_cells) {
            return None;
        }
        fit_beta(&cells, self.params.focal_length, self.params.fit).filter(|b| *b > 0.0)
    }

    /// Ends the stream: the segments not yet taken with
    /// [`take_segments`](Self::take_segments) (all of them if none were taken): labels from
    /// the causal or zero-phase curve (see [`Boundaries`]), the minimum-duration clean-up, and
    /// segments that cover every frame from the first pushed index to the last (a segment
    /// ends where the next begins, so frames skipped by a stride belong to the segment before
    /// them). No frames: no segments. One frame: one visit.
    pub fn finish(self) -> MotionSummary {
        MotionSummary {
            segments: self.segments.finish(),
            fallback_frames: self.fallback_frames,
        }
    }
}

/// The causal smoothing of `betas`: β̂_t = s β̂_{t−1} + (1 − s) β*_t from β̂ = 1, exactly as
/// [`MotionSegmenter::push`] computes it.
pub fn smooth_causal(betas: &[f64], s: f64) -> Vec<f64> {
    let mut b = 1.0f64;
    betas
        .iter()
        .map(|&x| {
            b = s * b + (1.0 - s) * x;
            b
        })
        .collect()
}

/// Zero-phase smoothing of `betas` ([`Boundaries::ZeroPhase`]): the causal filter, then the
/// same filter run backwards over its output (like `filtfilt`), so the lag of the forward
/// pass is cancelled by the backward one. The backward pass at frame t starts from the
/// forward value at t + `lookahead` (or the last frame, if sooner) and runs back to t: a
/// finite look-ahead, so the same curve can be computed online
/// ([`crate::online::lookahead_frames`] chooses it so the truncated weight is negligible).
pub fn smooth_zero_phase(betas: &[f64], s: f64, lookahead: usize) -> Vec<f64> {
    let fwd = smooth_causal(betas, s);
    let n = fwd.len();
    (0..n)
        .map(|t| {
            let m = (t + lookahead).min(n - 1);
            backward_pass(s, fwd[t..=m].iter().rev().copied())
        })
        .collect()
}

/// β* as it enters the smoothing: 1 when further than `max_zoom_step` from 1.
pub fn gate(beta_star: f64, params: &MotionParams) -> f64 {
    if (beta_star - 1.0).abs() > params.max_zoom_step {
        1.0
    } else {
        beta_star
    }
}

/// The curve that [`segments_from_betas`] thresholds: the causal β̂ or the zero-phase
/// smoothing of `betas`, as `params.boundaries` says, at `fps`.
pub fn segment_curve(betas: &[f64], fps: f64, params: &MotionParams) -> Vec<f64> {
    let (s, lookahead) = segment_filter(params, fps);
    let betas: Vec<f64> = betas.iter().map(|&b| gate(b, params)).collect();
    match params.boundaries {
        Boundaries::Causal => smooth_causal(&betas, s),
        Boundaries::ZeroPhase => smooth_zero_phase(&betas, s, lookahead),
    }
}

/// Segments from stored β* (`betas[i]` for frame `indices[i]`, rate-normalised as
/// [`MotionFrame::beta_star`] reports it) under `params` at `fps`: what
/// [`MotionSegmenter::finish`] computes, without tracking again. Use it to sweep the
/// threshold, the smoothing or the clean-up over a motion file.
pub fn segments_from_betas(
    indices: &[u64],
    betas: &[f64],
    fps: f64,
    params: &MotionParams,
) -> Vec<Segment> {
    let n = indices.len().min(betas.len());
    let smoothed = segment_curve(&betas[..n], fps, params);
    let labels: Vec<SegmentKind> = smoothed
        .iter()
        .map(|&b| label(b, params.threshold))
        .collect();
    let cleaned = clean_up(
        runs(&labels),
        fps,
        params.min_visit_seconds,
        params.min_transition_seconds,
        params.cleanup_order,
    );
    let mut out = Vec::with_capacity(cleaned.len());
    for (i, r) in cleaned.iter().enumerate() {
        let start_frame = indices[r.start];
        let end_frame = match cleaned.get(i + 1) {
            Some(next) => indices[next.start] - 1,
            None => indices[r.start + r.len - 1],
        };
        out.push(Segment {
            start_frame,
            end_frame,
            kind: r.kind,
            label: None,
        });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outlier_fits_are_gated_but_walking_zoom_is_not() {
        let p = MotionParams::default();
        assert_eq!(gate(0.8, &p), 1.0);
        assert_eq!(gate(1.2, &p), 1.0);
        assert_eq!(gate(1.02, &p), 1.02);
        assert_eq!(gate(0.8, &MotionParams::paper()), 0.8);
        // A head-turn spike inside a walk does not break the transition.
        let mut betas = vec![1.0; 400];
        betas.extend(vec![1.02; 250]);
        betas.extend(vec![1.0; 400]);
        betas[500] = 0.6;
        let idx: Vec<u64> = (0..betas.len() as u64).collect();
        let segs = segments_from_betas(&idx, &betas, 25.0, &p);
        let kinds: Vec<_> = segs.iter().map(|s| s.kind).collect();
        assert_eq!(
            kinds,
            vec![
                SegmentKind::Visit,
                SegmentKind::Transition,
                SegmentKind::Visit
            ]
        );
        let t = &segs[1];
        assert!(
            (t.start_frame as i64 - 400).abs() <= 25 && (t.end_frame as i64 - 649).abs() <= 25,
            "{t:?}"
        );
    }

    #[test]
    fn processing_size_keeps_aspect_and_never_upscales() {
        assert_eq!(processing_size(1920, 1080, 320), (320, 180));
        assert_eq!(processing_size(640, 272, 320), (320, 136));
        assert_eq!(processing_size(200, 100, 320), (200, 100));
        assert_eq!(processing_size(10000, 1, 320), (320, 1));
    }

    #[test]
    fn rejects_bad_frame_rates_and_buffers() {
        assert!(MotionSegmenter::new(MotionParams::default(), 0.0).is_err());
        assert!(MotionSegmenter::new(MotionParams::default(), f64::NAN).is_err());
        let mut m = MotionSegmenter::new(MotionParams::default(), 25.0).unwrap();
        let buf = vec![0u8; 99];
        let f = GreyFrame {
            data: &buf,
            width: 10,
            height: 10,
            frame_index: 0,
            timestamp: 0.0,
        };
        assert!(matches!(m.push(f), Err(Error::FrameBuffer { .. })));
        assert_eq!(m.frames(), 0);
    }

    #[test]
    fn empty_and_single_frame_streams() {
        let m = MotionSegmenter::new(MotionParams::default(), 25.0).unwrap();
        assert_eq!(m.finish(), MotionSummary::default());
        let mut m = MotionSegmenter::new(MotionParams::default(), 25.0).unwrap();
        let buf = vec![0u8; 64 * 48];
        let out = m
            .push(GreyFrame {
                data: &buf,
                width: 64,
                height: 48,
                frame_index: 7,
                timestamp: 0.28,
            })
            .unwrap();
        assert_eq!(
            (out.beta_star, out.beta_hat, out.tracked_cells),
            (1.0, 1.0, 0)
        );
        let s = m.finish();
        assert_eq!(s.fallback_frames, 0);
        assert_eq!(
            s.segments,
            vec![Segment {
                start_frame: 7,
                end_frame: 7,
                kind: SegmentKind::Visit,
                label: None
            }]
        );
    }
}
