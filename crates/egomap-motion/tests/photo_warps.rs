//! β* on frames made by warping a real photo by known amounts, and the segmenter's defined
//! behaviour on bad input.

mod common;

use egomap_format::{MotionFrame, SegmentKind};
use egomap_motion::{metrics, GreyFrame, MotionParams, MotionSegmenter};
use opencv::prelude::*;

const W: i32 = 640;
const H: i32 = 360;

fn run(
    frames: &[Vec<u8>],
    w: u32,
    h: u32,
    params: MotionParams,
) -> (Vec<MotionFrame>, egomap_format::MotionSummary) {
    run_at(frames, w, h, 25.0, params)
}

/// [`run`] at `fps` frames per second.
fn run_at(
    frames: &[Vec<u8>],
    w: u32,
    h: u32,
    fps: f64,
    params: MotionParams,
) -> (Vec<MotionFrame>, egomap_format::MotionSummary) {
    let mut seg = MotionSegmenter::new(params.clone(), fps).unwrap();
    let mut online = Vec::new();
    let out: Vec<MotionFrame> = frames
        .iter()
        .enumerate()
        .map(|(i, f)| {
            let m = seg
                .push(GreyFrame {
                    data: f,
                    width: w,
                    height: h,
                    frame_index: i as u64,
                    timestamp: i as f64 / fps,
                })
                .unwrap();
            // Segments released online, while the frames stream.
            online.extend(seg.take_segments());
            m
        })
        .collect();
    let mut summary = seg.finish();
    online.append(&mut summary.segments);
    // Online equals batch on the same β*.
    let batch = egomap_motion::segments_from_betas(
        &out.iter().map(|m| m.frame_index).collect::<Vec<_>>(),
        &out.iter().map(|m| m.beta_star).collect::<Vec<_>>(),
        fps,
        &params,
    );
    assert_eq!(online, batch);
    summary.segments = online;
    (out, summary)
}

fn betas(out: &[MotionFrame]) -> Vec<f64> {
    out[1..].iter().map(|m| m.beta_star).collect()
}

fn median(v: &[f64]) -> f64 {
    metrics::median(v).unwrap()
}

/// Frames of `photo` warped per frame t by scale(t), angle(t) and shift(t).
fn sequence_of(
    photo: &str,
    scale: impl Fn(f64) -> f64,
    angle: impl Fn(f64) -> f64,
    shift: impl Fn(f64) -> (f64, f64),
    n: usize,
) -> Vec<Vec<u8>> {
    let src = common::photo(photo);
    (0..n)
        .map(|t| {
            let t = t as f64;
            let (tx, ty) = shift(t);
            common::warp(&src, scale(t), angle(t), tx, ty, W, H)
        })
        .collect()
}

/// The opencv-doc building photo (868 × 600): texture in every cell.
fn sequence(
    scale: impl Fn(f64) -> f64,
    angle: impl Fn(f64) -> f64,
    shift: impl Fn(f64) -> (f64, f64),
    n: usize,
) -> Vec<Vec<u8>> {
    sequence_of("photos/opencv/building.jpg", scale, angle, shift, n)
}

#[test]
fn expansion_of_one_and_a_half_percent_per_frame_gives_beta_1_015() {
    let frames = sequence(|t| 0.75 * 1.015f64.powf(t), |_| 0.0, |_| (0.0, 0.0), 25);
    let (out, _) = run(&frames, W as u32, H as u32, MotionParams::default());
    let b = betas(&out);
    let m = median(&b);
    assert!((m - 1.015).abs() < 0.0015, "median β* {m}, all {b:?}");
    assert!(
        out[1..].iter().all(|f| f.tracked_cells >= 40),
        "{:?}",
        out.iter().map(|f| f.tracked_cells).collect::<Vec<_>>()
    );
}

#[test]
fn contraction_gives_beta_below_one() {
    let frames = sequence(|t| 1.4 / 1.015f64.powf(t), |_| 0.0, |_| (0.0, 0.0), 25);
    let (out, _) = run(&frames, W as u32, H as u32, MotionParams::default());
    let m = median(&betas(&out));
    assert!((m - 1.0 / 1.015).abs() < 0.0015, "median β* {m}");
}

#[test]
fn pans_and_rolls_are_not_zoom() {
    let pan = sequence(|_| 1.0, |_| 0.0, |t| (4.0 * t, -1.5 * t), 25);
    let (out, _) = run(&pan, W as u32, H as u32, MotionParams::default());
    let b = betas(&out);
    assert!(b.iter().all(|x| (x - 1.0).abs() < 0.002), "pan β* {b:?}");
    let roll = sequence(|_| 1.0, |t| 0.5 * t, |_| (0.0, 0.0), 25);
    let (out, _) = run(&roll, W as u32, H as u32, MotionParams::default());
    let b = betas(&out);
    assert!(b.iter().all(|x| (x - 1.0).abs() < 0.003), "roll β* {b:?}");
}

/// 12 s of a jittery visit, 5 s of walking (2 % zoom per frame), 12 s of visit.
#[test]
fn a_walk_between_two_visits_is_one_transition() {
    let fps = 25.0;
    let (v1, walk, v2) = (300usize, 125usize, 300usize);
    let jitter = |t: f64| ((t * 0.37).sin() * 2.0, (t * 0.23).cos() * 1.5);
    let scale = move |t: f64| {
        let k = (t - v1 as f64).clamp(0.0, walk as f64);
        0.21 * 1.02f64.powf(k)
    };
    // A large textured photo (3088 × 2056), so the 11-fold zoom stays inside it.
    let frames = sequence_of(
        "photos/lomiri-16.04/picosdeeuropa_by_Aitzol_Berasategi.jpg",
        scale,
        |t| (t * 0.05).sin() * 0.3,
        jitter,
        v1 + walk + v2,
    );
    let truth = vec![
        egomap_format::Segment {
            start_frame: 0,
            end_frame: v1 as u64 - 1,
            kind: SegmentKind::Visit,
            label: None,
        },
        egomap_format::Segment {
            start_frame: v1 as u64,
            end_frame: (v1 + walk) as u64 - 1,
            kind: SegmentKind::Transition,
            label: None,
        },
        egomap_format::Segment {
            start_frame: (v1 + walk) as u64,
            end_frame: (v1 + walk + v2) as u64 - 1,
            kind: SegmentKind::Visit,
            label: None,
        },
    ];
    let (out, summary) = run(&frames, W as u32, H as u32, MotionParams::default());
    let kinds: Vec<_> = summary.segments.iter().map(|s| s.kind).collect();
    assert_eq!(
        kinds,
        vec![
            SegmentKind::Visit,
            SegmentKind::Transition,
            SegmentKind::Visit
        ],
        "{:?}",
        summary.segments
    );
    let s = metrics::score(&summary.segments, &truth, out.len() as u64, fps);
    eprintln!(
        "default: F1 {:.3}, boundary errors {:?} s",
        s.f1, s.boundary_errors
    );
    assert!(
        s.boundary_errors.iter().all(|e| *e <= 1.5),
        "{:?}",
        s.boundary_errors
    );
    assert!(s.f1 >= 0.8, "F1 {}", s.f1);
    assert_eq!(summary.fallback_frames, 0);
    // The paper's causal β̂ lags: its transition starts late. (Its clean-up order then
    // also swallows the final visit, which the lag shortens to under 10 s.)
    let paper = egomap_motion::segments_from_betas(
        &out.iter().map(|m| m.frame_index).collect::<Vec<_>>(),
        &out.iter().map(|m| m.beta_star).collect::<Vec<_>>(),
        fps,
        &MotionParams::paper(),
    );
    let start = paper
        .iter()
        .find(|s| s.kind == SegmentKind::Transition)
        .expect("paper finds the walk")
        .start_frame;
    eprintln!("paper: {paper:?}");
    assert!(
        start as f64 > v1 as f64 + 1.0 * fps,
        "causal start {start} should lag the walk at {v1}"
    );
}

#[test]
fn black_frames_fall_back_and_frozen_frames_do_not() {
    let black = vec![vec![0u8; (W * H) as usize]; 10];
    let (out, summary) = run(&black, W as u32, H as u32, MotionParams::default());
    assert!(out
        .iter()
        .all(|m| m.beta_star == 1.0 && m.tracked_cells == 0));
    assert_eq!(summary.fallback_frames, 9);
    assert_eq!(summary.segments.len(), 1);

    let still = sequence(|_| 1.0, |_| 0.0, |_| (0.0, 0.0), 1);
    let frozen = vec![still[0].clone(); 10];
    let (out, summary) = run(&frozen, W as u32, H as u32, MotionParams::default());
    assert_eq!(summary.fallback_frames, 0);
    // Zero flow fits β* = Σ X g(X) / Σ g(X)², a few parts in a million below 1 (g(u) ≠ u).
    assert!(out[1..]
        .iter()
        .all(|m| (m.beta_star - 1.0).abs() < 1e-5 && m.tracked_cells >= 40));
}

#[test]
fn a_frame_size_change_restarts_tracking() {
    let big = sequence(|_| 1.0, |_| 0.0, |t| (t, 0.0), 5);
    let src = common::photo("photos/opencv/building.jpg");
    let small: Vec<Vec<u8>> = (0..5)
        .map(|t| common::warp(&src, 0.6, 0.0, t as f64, 0.0, 400, 300))
        .collect();
    let mut seg = MotionSegmenter::new(MotionParams::default(), 25.0).unwrap();
    let mut out = Vec::new();
    for (i, f) in big.iter().enumerate() {
        out.push(
            seg.push(GreyFrame {
                data: f,
                width: W as u32,
                height: H as u32,
                frame_index: i as u64,
                timestamp: 0.0,
            })
            .unwrap(),
        );
    }
    for (i, f) in small.iter().enumerate() {
        out.push(
            seg.push(GreyFrame {
                data: f,
                width: 400,
                height: 300,
                frame_index: 5 + i as u64,
                timestamp: 0.0,
            })
            .unwrap(),
        );
    }
    assert_eq!(seg.size_changes(), 1);
    assert_eq!(seg.fallback_frames(), 1);
    assert_eq!(out[5].tracked_cells, 0);
    assert!(out[6].tracked_cells > 0);
    // Going backwards in frame index is an error and changes nothing.
    let e = seg.push(GreyFrame {
        data: &small[0],
        width: 400,
        height: 300,
        frame_index: 3,
        timestamp: 0.0,
    });
    assert!(e.unwrap_err().to_string().contains("does not follow"));
    assert_eq!(seg.frames(), 10);
    let summary = seg.finish();
    assert_eq!(summary.segments.last().unwrap().end_frame, 9);
}

#[test]
fn bikes_video_has_no_transition() {
    let path = common::data_dir().join("video/bikes.mp4");
    let (w, h, fps, frames) = common::decode(&path);
    assert!(frames.len() >= 200, "{} frames", frames.len());
    for params in [MotionParams::default(), MotionParams::paper()] {
        let (out, s) = run_at(&frames, w, h, fps, params);
        let max_hat = out.iter().map(|m| m.beta_hat).fold(0.0f64, f64::max);
        eprintln!("bikes: max β̂ {max_hat:.5}, fallbacks {}", s.fallback_frames);
        assert!(
            s.segments.iter().all(|s| s.kind == SegmentKind::Visit),
            "{:?}",
            s.segments
        );
    }
    let _ = Mat::default();
}
