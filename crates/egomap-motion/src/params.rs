//! Every parameter of motion segmentation, with its source.

use crate::cleanup::CleanupOrder;
use crate::zoom::ZoomFit;
use crate::{Error, Result};
use egomap_opencv::lk::LkParams;

/// How the segments are derived from β*.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Boundaries {
    /// The paper: segments from the causal β̂ (what [`MotionFrame::raw_label`] reports). An
    /// exponential filter lags, so transitions are found late: with s = 0.99 at 25 fps and a
    /// walking zoom of 2 %/frame, about 2 s late at the start and 3.6 s late at the end.
    ///
    /// [`MotionFrame::raw_label`]: egomap_format::MotionFrame::raw_label
    Causal,
    /// Segments from β* filtered forward and then backward (zero phase, like `filtfilt`),
    /// computed at [`finish`](crate::MotionSegmenter::finish). Each pass uses s² (half the
    /// time constant: 2 s at s = 0.99), so the two together smooth about as much as the
    /// paper's one pass (the same pass twice would halve the peak of a 5 s walk). The
    /// per-frame β̂ and raw labels stay causal. Beyond the paper: removes the lag.
    #[default]
    ZeroPhase,
}

/// Parameters of motion segmentation (SPEC §4, paper §4). Defaults and their sources are
/// given per field; `stamas02/EgoMap` is the authors' public code.
#[derive(Clone, Debug, PartialEq)]
pub struct MotionParams {
    /// Corner detection and Lucas–Kanade tracking (grid 10 × 5, maxCorners 100, quality
    /// 0.3, min distance 7, window 15 × 15, 2 pyramid levels: authors' code).
    pub lk: LkParams,
    /// Frames are downscaled to this width (keeping the aspect ratio; never upscaled) before
    /// tracking. Default 320: speed (SPEC §4 "downscaled for speed"; the authors resize to
    /// 640 × 480). β is a scale ratio, so it does not depend on this.
    pub process_width: u32,
    /// f of the zoom model, in normalised image units. Default 150 (authors'
    /// `estimate_z_transition`).
    pub focal_length: f64,
    /// Which least-squares model gives β*. Default [`ZoomFit::Zoom`], the paper's.
    pub fit: ZoomFit,
    /// Minimum tracked cells for a fit; with fewer, β* falls back to
    /// [`fallback_beta`](Self::fallback_beta) and the frame is counted. Default 1 (SPEC §4:
    /// "the cells that tracked").
    pub min_tracked_cells: u16,
    /// β* used when no fit is possible (no cell tracked: black or featureless frames).
    /// Default 1: no evidence of forward motion, so β̂ decays towards "no motion".
    pub fallback_beta: f64,
    /// β* further than this from 1 (after rate normalisation) is treated as a failed fit:
    /// β = 1 enters the smoothing instead (the frame's `beta_star` still reports the fit).
    /// Default 0.05, i.e. 5 % zoom per 1/25 s, beyond any walking pace (a 2 %/frame walk is
    /// brisk). Beyond the paper: on the synthetic videos, head turns give single-frame fits
    /// of β* ≈ 0.7–0.9 that pulled β̂ down to 0.95 for seconds and hid a 3.6 s walk.
    pub max_zoom_step: f64,
    /// Smoothing factor s at [`reference_fps`](Self::reference_fps). Default 0.99 (paper §4,
    /// authors' `--smooth 0.99`).
    pub smoothing: f64,
    /// The frame rate at which `smoothing` and `threshold` are defined. Default 25 (SPEC §4:
    /// "s = 0.99 at 25 fps").
    pub reference_fps: f64,
    /// Convert β* to the zoom per reference frame period, β*^(reference_fps/fps), before
    /// smoothing and thresholding, so that the threshold means the same walking speed at
    /// any frame rate (at 50 fps each frame pair sees half the zoom). Default true; it is
    /// the identity at 25 fps.
    pub rate_normalise: bool,
    /// Transition when β̂ > threshold. Default 1.008 (paper §7, authors'
    /// `--threshold 1.008`).
    pub threshold: f64,
    /// Visits shorter than this many seconds are removed. Default 10 (authors'
    /// `--min-visit-seconds 10`).
    pub min_visit_seconds: f64,
    /// Transitions shorter than this many seconds are removed. Default 3 (authors'
    /// `--min-transition-seconds 3`).
    pub min_transition_seconds: f64,
    /// Which short runs go first. Default [`CleanupOrder::TransitionsFirst`] (see
    /// [`cleanup`](crate::cleanup)).
    pub cleanup_order: CleanupOrder,
    /// Causal (paper) or zero-phase segment boundaries. Default [`Boundaries::ZeroPhase`]
    /// (measured in docs/motion.md).
    pub boundaries: Boundaries,
    /// The zero-phase filter's backward pass looks this far ahead: the weight it leaves on
    /// frames further ahead is at most this. Default 10⁻³, i.e. 344 frames (13.8 s) at
    /// 25 fps with s = 0.99 per pass s² (0.9801³⁴⁴ < 10⁻³); a shift of β̂ of at most
    /// 10⁻³ · 0.05 (the gate), far under the threshold's margin. Beyond the paper: it bounds
    /// the online lag ([`crate::online`]) and memory.
    pub zero_phase_tail: f64,
}

impl Default for MotionParams {
    fn default() -> Self {
        MotionParams {
            lk: LkParams::default(),
            process_width: 320,
            focal_length: 150.0,
            fit: ZoomFit::Zoom,
            min_tracked_cells: 1,
            fallback_beta: 1.0,
            max_zoom_step: 0.05,
            smoothing: 0.99,
            reference_fps: 25.0,
            rate_normalise: true,
            threshold: 1.008,
            min_visit_seconds: 10.0,
            min_transition_seconds: 3.0,
            cleanup_order: CleanupOrder::TransitionsFirst,
            boundaries: Boundaries::ZeroPhase,
            zero_phase_tail: 1e-3,
        }
    }
}

impl MotionParams {
    /// The paper's method as published: causal boundaries, the authors' clean-up order and
    /// no outlier gate on β*.
    pub fn paper() -> Self {
        MotionParams {
            max_zoom_step: f64::INFINITY,
            cleanup_order: CleanupOrder::VisitsFirst,
            boundaries: Boundaries::Causal,
            ..MotionParams::default()
        }
    }

    /// Checks every field is in range.
    pub fn validate(&self) -> Result<()> {
        let bad = |m: &str| Err(Error::InvalidParams(m.to_string()));
        self.lk.validate()?;
        if self.process_width < 16 {
            return bad("process_width must be at least 16");
        }
        if !(self.focal_length > 0.0 && self.focal_length.is_finite()) {
            return bad("focal_length must be finite and > 0");
        }
        if self.min_tracked_cells == 0 {
            return bad("min_tracked_cells must be at least 1");
        }
        if !(self.fallback_beta > 0.0 && self.fallback_beta.is_finite()) {
            return bad("fallback_beta must be finite and > 0");
        }
        if self.max_zoom_step.is_nan() || self.max_zoom_step <= 0.0 {
            return bad("max_zoom_step must be > 0 (use infinity to keep every fit)");
        }
        if !(0.0..1.0).contains(&self.smoothing) {
            return bad("smoothing must be in [0, 1)");
        }
        if !(self.reference_fps > 0.0 && self.reference_fps.is_finite()) {
            return bad("reference_fps must be finite and > 0");
        }
        if !(self.threshold > 0.0 && self.threshold.is_finite()) {
            return bad("threshold must be finite and > 0");
        }
        let ok = |v: f64| v >= 0.0 && v.is_finite();
        if !ok(self.min_visit_seconds) || !ok(self.min_transition_seconds) {
            return bad("minimum durations must be finite and >= 0");
        }
        if !(self.zero_phase_tail > 0.0 && self.zero_phase_tail < 1.0) {
            return bad("zero_phase_tail must be in (0, 1)");
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate_and_bad_values_do_not() {
        assert!(MotionParams::default().validate().is_ok());
        assert!(MotionParams::paper().validate().is_ok());
        for p in [
            MotionParams {
                smoothing: 1.0,
                ..Default::default()
            },
            MotionParams {
                threshold: f64::NAN,
                ..Default::default()
            },
            MotionParams {
                process_width: 0,
                ..Default::default()
            },
            MotionParams {
                min_visit_seconds: -1.0,
                ..Default::default()
            },
            MotionParams {
                lk: LkParams {
                    win_size: 1,
                    ..Default::default()
                },
                ..Default::default()
            },
        ] {
            assert!(p.validate().is_err(), "{p:?}");
        }
    }
}
