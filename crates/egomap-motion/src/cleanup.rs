//! Smoothing and the minimum-duration clean-up that turn per-frame labels into segments.
//!
//! # Smoothing at any frame rate
//!
//! β̂_t = s′ β̂_{t−1} + (1 − s′) β*_t with s′ = s^(r/fps), where s = 0.99 is the paper's value
//! at the reference rate r = 25 frames/s. After one second the weight of the past is
//! s′^fps = s^r whatever the frame rate, so the time constant in seconds is kept
//! (1/(1 − 0.99) = 100 frames = 4 s at 25 fps).
//!
//! # Clean-up rule
//!
//! The raw labels (β̂ above the threshold: transition) are grouped into runs. A run is
//! *short* when it lasts less than its kind's minimum (visits 10 s, transitions 3 s, the
//! authors' `segment_visit.py` defaults), measured as the number of processed frames divided
//! by the processed frame rate. Clean-up flips short runs to the other kind and merges them
//! with their neighbours, in two passes whose order is [`CleanupOrder`]:
//!
//! - [`CleanupOrder::TransitionsFirst`] (default): first every short transition becomes
//!   visit, the runs are merged, then every short visit becomes transition. Brief spurious
//!   transitions (a head movement inside a visit) vanish before they can make the visits
//!   around them look short.
//! - [`CleanupOrder::VisitsFirst`]: the authors' order. Short visits go first, so a 3 s
//!   visit, a 1 s spurious transition and a 6 s visit become one 10 s transition.
//!
//! Runs are flipped only when they have a neighbour to merge into: a video that is one
//! short run (a 5 s clip of a visit) keeps its label. Each pass decides on the runs as they
//! stand at its start (all short runs of the kind flip together), so the result does not
//! depend on the order of the runs in time.

use egomap_format::SegmentKind;

/// Per-frame smoothing factor for `fps` that keeps the time constant of `s` at
/// `reference_fps`: s^(reference_fps / fps).
pub fn smoothing_at(s: f64, reference_fps: f64, fps: f64) -> f64 {
    s.powf(reference_fps / fps)
}

/// Which short runs are removed first.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum CleanupOrder {
    /// Short transitions first, then short visits.
    #[default]
    TransitionsFirst,
    /// Short visits first, then short transitions (the authors' `segment_visit.py`).
    VisitsFirst,
}

/// A run of equal labels over processed frames `start .. start + len`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Run {
    /// Visit or transition.
    pub kind: SegmentKind,
    /// Position of its first frame among the processed frames.
    pub start: usize,
    /// Number of processed frames.
    pub len: usize,
}

/// Groups labels into runs.
pub fn runs(labels: &[SegmentKind]) -> Vec<Run> {
    let mut out: Vec<Run> = Vec::new();
    for (i, &k) in labels.iter().enumerate() {
        match out.last_mut() {
            Some(r) if r.kind == k => r.len += 1,
            _ => out.push(Run {
                kind: k,
                start: i,
                len: 1,
            }),
        }
    }
    out
}

fn merge(runs: Vec<Run>) -> Vec<Run> {
    let mut out: Vec<Run> = Vec::with_capacity(runs.len());
    for r in runs {
        match out.last_mut() {
            Some(last) if last.kind == r.kind => last.len += r.len,
            _ => out.push(r),
        }
    }
    out
}

fn other(k: SegmentKind) -> SegmentKind {
    match k {
        SegmentKind::Visit => SegmentKind::Transition,
        SegmentKind::Transition => SegmentKind::Visit,
    }
}

/// Flips every run of `kind` shorter than `min_frames` frames (if it has a neighbour), then
/// merges.
fn pass(runs: Vec<Run>, kind: SegmentKind, min_frames: f64) -> Vec<Run> {
    if runs.len() < 2 {
        return runs;
    }
    let flipped = runs
        .into_iter()
        .map(|mut r| {
            if r.kind == kind && (r.len as f64) < min_frames {
                r.kind = other(kind);
            }
            r
        })
        .collect();
    merge(flipped)
}

/// Applies the minimum-duration clean-up (see the module docs) to `runs` of frames processed
/// at `fps`.
pub fn clean_up(
    runs: Vec<Run>,
    fps: f64,
    min_visit_seconds: f64,
    min_transition_seconds: f64,
    order: CleanupOrder,
) -> Vec<Run> {
    let min_v = min_visit_seconds * fps;
    let min_t = min_transition_seconds * fps;
    let runs = merge(runs);
    match order {
        CleanupOrder::TransitionsFirst => {
            let r = pass(runs, SegmentKind::Transition, min_t);
            pass(r, SegmentKind::Visit, min_v)
        }
        CleanupOrder::VisitsFirst => {
            let r = pass(runs, SegmentKind::Visit, min_v);
            pass(r, SegmentKind::Transition, min_t)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use SegmentKind::{Transition as T, Visit as V};

    fn labels(spec: &[(SegmentKind, usize)]) -> Vec<SegmentKind> {
        spec.iter()
            .flat_map(|&(k, n)| std::iter::repeat_n(k, n))
            .collect()
    }

    fn kinds_lens(r: &[Run]) -> Vec<(SegmentKind, usize)> {
        r.iter().map(|r| (r.kind, r.len)).collect()
    }

    #[test]
    fn smoothing_keeps_the_time_constant() {
        let s25 = smoothing_at(0.99, 25.0, 25.0);
        assert!((s25 - 0.99).abs() < 1e-15);
        // One second of decay is the same at 25, 50 and 12.5 fps.
        for fps in [12.5, 30.0, 50.0] {
            let s = smoothing_at(0.99, 25.0, fps);
            assert!((s.powf(fps) - 0.99f64.powi(25)).abs() < 1e-12);
        }
    }

    #[test]
    fn runs_group_labels() {
        let r = runs(&labels(&[(V, 3), (T, 2), (V, 1)]));
        assert_eq!(
            r,
            vec![
                Run {
                    kind: V,
                    start: 0,
                    len: 3
                },
                Run {
                    kind: T,
                    start: 3,
                    len: 2
                },
                Run {
                    kind: V,
                    start: 5,
                    len: 1
                }
            ]
        );
        assert!(runs(&[]).is_empty());
    }

    #[test]
    fn short_spike_inside_a_visit_is_removed() {
        // 1 fps for readability: 3 s visit, 1 s spike, 6 s visit.
        let r = runs(&labels(&[(V, 3), (T, 1), (V, 6)]));
        let tf = clean_up(r.clone(), 1.0, 10.0, 3.0, CleanupOrder::TransitionsFirst);
        assert_eq!(kinds_lens(&tf), vec![(V, 10)]);
        // The authors' order turns it into one transition.
        let vf = clean_up(r, 1.0, 10.0, 3.0, CleanupOrder::VisitsFirst);
        assert_eq!(kinds_lens(&vf), vec![(T, 10)]);
    }

    #[test]
    fn brief_stop_while_walking_joins_the_transition() {
        let r = runs(&labels(&[(V, 20), (T, 5), (V, 4), (T, 6), (V, 30)]));
        for order in [CleanupOrder::TransitionsFirst, CleanupOrder::VisitsFirst] {
            let c = clean_up(r.clone(), 1.0, 10.0, 3.0, order);
            assert_eq!(kinds_lens(&c), vec![(V, 20), (T, 15), (V, 30)], "{order:?}");
        }
    }

    #[test]
    fn long_runs_survive_and_lone_runs_keep_their_label() {
        let r = runs(&labels(&[(V, 10), (T, 3), (V, 12)]));
        let c = clean_up(r.clone(), 1.0, 10.0, 3.0, CleanupOrder::TransitionsFirst);
        assert_eq!(c, r);
        let lone = runs(&labels(&[(V, 4)]));
        assert_eq!(
            clean_up(lone.clone(), 1.0, 10.0, 3.0, CleanupOrder::VisitsFirst),
            lone
        );
    }

    #[test]
    fn durations_are_in_seconds() {
        // At 25 fps, 2 s = 50 frames of transition is short, 3 s = 75 frames is not.
        let short = runs(&labels(&[(V, 500), (T, 50), (V, 500)]));
        let c = clean_up(short, 25.0, 10.0, 3.0, CleanupOrder::TransitionsFirst);
        assert_eq!(kinds_lens(&c), vec![(V, 1050)]);
        let ok = runs(&labels(&[(V, 500), (T, 75), (V, 500)]));
        let c = clean_up(ok, 25.0, 10.0, 3.0, CleanupOrder::TransitionsFirst);
        assert_eq!(c.len(), 3);
    }
}
