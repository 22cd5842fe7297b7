//! Online segments (`egomap_motion::online`) equal the batch result, and arrive within the
//! stated lag: random β* sequences, and β* sequences laid out on the synthetic generator's
//! ground truth (the fixtures of `fixtures/synth`).

use egomap_format::{Segment, SegmentKind};
use egomap_motion::cleanup::CleanupOrder;
use egomap_motion::online::OnlineSegments;
use egomap_motion::{annotation, segments_from_betas, Boundaries, MotionParams};
use proptest::prelude::*;
use std::path::PathBuf;

/// Streams `betas` at frame `indices`, popping after every push. Checks that every segment
/// comes out within the lag and returns the concatenation with `finish`, and how many came out before `finish`.
fn online(
    indices: &[u64],
    betas: &[f64],
    fps: f64,
    params: &MotionParams,
) -> (Vec<Segment>, usize) {
    let mut o = OnlineSegments::new(params, fps);
    let lag = o.lag_frames() as usize;
    let mut out: Vec<Segment> = Vec::new();
    for (p, (&i, &b)) in indices.iter().zip(betas).enumerate() {
        o.push(i, b);
        while let Some(s) = o.pop() {
            // Position of the segment's last frame among the pushed frames.
            let end = indices.partition_point(|&x| x <= s.end_frame) - 1;
            assert!(
                p - end <= lag,
                "segment {s:?} released {} frames after its end (lag {lag})",
                p - end
            );
            out.push(s);
        }
    }
    let released = out.len();
    out.extend(o.finish());
    (out, released)
}

/// Online equals batch; returns (segments, released before `finish`).
fn check(indices: &[u64], betas: &[f64], fps: f64, params: &MotionParams) -> (usize, usize) {
    let batch = segments_from_betas(indices, betas, fps, params);
    let (segs, released) = online(indices, betas, fps, params);
    assert_eq!(segs, batch, "{params:?} at {fps} fps");
    (segs.len(), released)
}

/// Small deterministic noise in [−1, 1] (a hash of the frame number).
fn noise(k: u64) -> f64 {
    let x = k.wrapping_mul(0x9E37_79B9_7F4A_7C15).rotate_left(17) ^ 0x5851_F42D_4C95_7F2D;
    (x >> 11) as f64 / (1u64 << 52) as f64 - 1.0
}

fn fixture(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures/synth")
        .join(rel)
}

fn all_params() -> Vec<MotionParams> {
    let mut v = Vec::new();
    for boundaries in [Boundaries::ZeroPhase, Boundaries::Causal] {
        for cleanup_order in [CleanupOrder::TransitionsFirst, CleanupOrder::VisitsFirst] {
            v.push(MotionParams {
                boundaries,
                cleanup_order,
                ..MotionParams::default()
            });
        }
    }
    v.push(MotionParams::paper());
    v
}

/// β* laid out on the generator's ground truth (nine 10-minute videos): about 1 during
/// visits, a walking zoom during transitions, noise, and head-turn outliers.
#[test]
fn synthetic_ground_truth_layouts_stream_as_in_batch() {
    let mut videos = 0;
    for world in ["easy-5-seed1", "hard-8-seed1", "hard-15-seed1"] {
        for k in 0..3 {
            let gt = annotation::read_segments(&fixture(&format!("{world}/video_{k}.gt.csv")))
                .expect("fixture ground truth");
            let n = gt.last().map_or(0, |s| s.end_frame + 1);
            let mut betas = vec![1.0; n as usize];
            for s in &gt {
                for f in s.start_frame..=s.end_frame {
                    let base = match s.kind {
                        SegmentKind::Transition => 1.017,
                        SegmentKind::Visit => 1.0,
                    };
                    let mut b = base + 0.006 * noise(f + 7919 * k);
                    if f % 97 == 13 {
                        b = 0.8; // a head turn: gated
                    }
                    betas[f as usize] = b;
                }
            }
            let idx: Vec<u64> = (0..n).collect();
            for p in all_params() {
                check(&idx, &betas, 25.0, &p);
            }
            // Online means online: with the defaults only the last segments (those within
            // the lag of the end) wait for `finish`.
            let (total, released) = check(&idx, &betas, 25.0, &MotionParams::default());
            assert!(total >= 5 && released + 2 >= total, "{released} of {total}");
            // Every second frame (a stride): the same at 12.5 fps.
            let idx2: Vec<u64> = (0..n).step_by(2).collect();
            let b2: Vec<f64> = idx2.iter().map(|&i| betas[i as usize]).collect();
            check(&idx2, &b2, 12.5, &MotionParams::default());
            videos += 1;
        }
    }
    assert_eq!(videos, 9);
}

#[test]
fn short_streams_match_the_batch() {
    for n in 0..5u64 {
        let idx: Vec<u64> = (0..n).collect();
        let betas = vec![1.03; n as usize];
        for p in all_params() {
            check(&idx, &betas, 25.0, &p);
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    /// Random piecewise levels of β* (visits, walks of any length, levels near the
    /// threshold), noise, outliers, strides, frame rates and parameters.
    #[test]
    fn random_beta_sequences_stream_as_in_batch(
        pieces in prop::collection::vec((0usize..5, 1usize..400), 0..25),
        outliers in prop::collection::vec(0usize..6000, 0..20),
        stride in 1u64..4,
        fps in prop::sample::select(vec![10.0, 25.0, 29.97, 50.0]),
        causal in any::<bool>(),
        visits_first in any::<bool>(),
        min_v in 0.0f64..12.0,
        min_t in 0.0f64..5.0,
        tail in prop::sample::select(vec![1e-2, 1e-3, 1e-6]),
        seed in any::<u64>(),
    ) {
        let levels = [1.0, 1.006, 1.008, 1.012, 1.02];
        let mut betas = Vec::new();
        for (l, n) in pieces {
            for _ in 0..n {
                let k = betas.len() as u64;
                betas.push(levels[l] + 0.004 * noise(k ^ seed));
            }
        }
        for o in outliers {
            if let Some(b) = betas.get_mut(o) {
                *b = if o % 2 == 0 { 0.7 } else { 1.3 };
            }
        }
        let idx: Vec<u64> = (0..betas.len() as u64).map(|i| 5 + i * stride).collect();
        let params = MotionParams {
            boundaries: if causal { Boundaries::Causal } else { Boundaries::ZeroPhase },
            cleanup_order: if visits_first { CleanupOrder::VisitsFirst } else { CleanupOrder::TransitionsFirst },
            min_visit_seconds: min_v,
            min_transition_seconds: min_t,
            zero_phase_tail: tail,
            ..MotionParams::default()
        };
        let batch = segments_from_betas(&idx, &betas, fps, &params);
        prop_assert_eq!(online(&idx, &betas, fps, &params).0, batch);
    }
}
