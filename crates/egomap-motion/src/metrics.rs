//! Accuracy of a segmentation against ground truth: frame-level precision, recall and F1 of
//! the transition class, and boundary errors.

use crate::annotation::frame_labels;
use egomap_format::{Segment, SegmentKind};

/// Scores of a predicted segmentation against ground truth.
#[derive(Clone, Debug, PartialEq)]
pub struct SegmentationScore {
    /// Frames compared (those the ground truth labels, among `0..n`).
    pub frames: u64,
    /// Frames both call transition.
    pub true_positives: u64,
    /// Predicted transition, truly visit.
    pub false_positives: u64,
    /// Predicted visit, truly transition.
    pub false_negatives: u64,
    /// Transition precision (1 when nothing is predicted transition).
    pub precision: f64,
    /// Transition recall (1 when nothing is truly transition).
    pub recall: f64,
    /// Harmonic mean of precision and recall (1 when both classes are absent from both).
    pub f1: f64,
    /// For each ground-truth boundary (a frame where the kind changes), the distance in
    /// seconds to the nearest predicted boundary; `f64::INFINITY` when nothing is predicted.
    pub boundary_errors: Vec<f64>,
    /// Median of `boundary_errors` (`None` when the ground truth has no boundary).
    pub median_boundary_error: Option<f64>,
}

/// Frame indices where the kind changes (the first frame of each segment after the first),
/// skipping changes across unlabelled gaps' far side only when kinds are equal.
pub fn boundaries(segments: &[Segment]) -> Vec<u64> {
    segments
        .windows(2)
        .filter(|w| w[0].kind != w[1].kind)
        .map(|w| w[1].start_frame)
        .collect()
}

/// Scores `predicted` against `truth` over frames `0..n` at `fps` frames per second.
pub fn score(predicted: &[Segment], truth: &[Segment], n: u64, fps: f64) -> SegmentationScore {
    let p = frame_labels(predicted, n);
    let t = frame_labels(truth, n);
    let (mut tp, mut fp, mut fn_, mut frames) = (0u64, 0u64, 0u64, 0u64);
    for (pl, tl) in p.iter().zip(&t) {
        let Some(tl) = tl else { continue };
        frames += 1;
        let pt = *pl == Some(SegmentKind::Transition);
        let tt = *tl == SegmentKind::Transition;
        match (pt, tt) {
            (true, true) => tp += 1,
            (true, false) => fp += 1,
            (false, true) => fn_ += 1,
            _ => {}
        }
    }
    let precision = if tp + fp == 0 {
        1.0
    } else {
        tp as f64 / (tp + fp) as f64
    };
    let recall = if tp + fn_ == 0 {
        1.0
    } else {
        tp as f64 / (tp + fn_) as f64
    };
    let f1 = if precision + recall == 0.0 {
        0.0
    } else {
        2.0 * precision * recall / (precision + recall)
    };
    let pb = boundaries(predicted);
    let boundary_errors: Vec<f64> = boundaries(truth)
        .iter()
        .map(|&b| {
            pb.iter()
                .map(|&q| (q as f64 - b as f64).abs() / fps)
                .fold(f64::INFINITY, f64::min)
        })
        .collect();
    let median_boundary_error = median(&boundary_errors);
    SegmentationScore {
        frames,
        true_positives: tp,
        false_positives: fp,
        false_negatives: fn_,
        precision,
        recall,
        f1,
        boundary_errors,
        median_boundary_error,
    }
}

/// Median (mean of the middle two for an even count); `None` for no values.
pub fn median(v: &[f64]) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let m = s.len() / 2;
    Some(if s.len() % 2 == 1 {
        s[m]
    } else {
        (s[m - 1] + s[m]) / 2.0
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use SegmentKind::{Transition as T, Visit as V};

    fn segs(spec: &[(u64, u64, SegmentKind)]) -> Vec<Segment> {
        spec.iter()
            .map(|&(a, b, k)| Segment {
                start_frame: a,
                end_frame: b,
                kind: k,
                label: None,
            })
            .collect()
    }

    #[test]
    fn perfect_and_shifted_predictions() {
        let truth = segs(&[(0, 99, V), (100, 149, T), (150, 299, V)]);
        let s = score(&truth, &truth, 300, 25.0);
        assert_eq!((s.f1, s.median_boundary_error), (1.0, Some(0.0)));
        // Predicted 25 frames late: 25 of 50 transition frames found, 25 false.
        let late = segs(&[(0, 124, V), (125, 174, T), (175, 299, V)]);
        let s = score(&late, &truth, 300, 25.0);
        assert_eq!(
            (s.true_positives, s.false_positives, s.false_negatives),
            (25, 25, 25)
        );
        assert!((s.f1 - 0.5).abs() < 1e-12);
        assert_eq!(s.boundary_errors, vec![1.0, 1.0]);
    }

    #[test]
    fn no_prediction_gives_infinite_boundary_error() {
        let truth = segs(&[(0, 99, V), (100, 149, T)]);
        let s = score(&segs(&[(0, 149, V)]), &truth, 150, 25.0);
        assert_eq!(s.f1, 0.0);
        assert_eq!(s.median_boundary_error, Some(f64::INFINITY));
    }

    #[test]
    fn median_of_even_and_odd() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median(&[4.0, 1.0, 2.0, 3.0]), Some(2.5));
        assert_eq!(median(&[]), None);
    }
}
