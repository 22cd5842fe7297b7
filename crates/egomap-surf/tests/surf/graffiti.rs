//! graf1 -> graf3 (a 40° viewpoint change of a planar wall) with opencv-doc's ground-truth
//! homography H1to3p. Measured with `tools/scripts/surf_compare.py` on the same images
//! (docs/surf.md): OpenCV SIFT's matching score is 0.212 with all its keypoints
//! (2655 / 2023 in the common region) and 0.266 capped at 1000; mahotas SURF's is 0.051.

use egomap_surf::{detect_and_describe, Descriptor, SurfParams};

use crate::common::{evaluate, load, load_homography, Img, Region, Scores};

fn run(a: &Img, b: &Img, p: &SurfParams) -> Scores {
    let h = load_homography("photos/opencv/H1to3p.xml");
    let region = Region {
        w1: a.w,
        h1: a.h,
        w2: b.w,
        h2: b.h,
        disc: None,
    };
    let (fa, fb) = (
        detect_and_describe(&a.view(), p).unwrap(),
        detect_and_describe(&b.view(), p).unwrap(),
    );
    evaluate(&fa, &fb, &h, &region)
}

#[test]
fn graffiti_scores_are_pinned() {
    let (a, b) = (
        load("photos/opencv/graf1.png"),
        load("photos/opencv/graf3.png"),
    );
    // Default parameters (OpenCV's, 128-d): the detector reproduces OpenCV SURF's keypoints
    // (4805 on graf1 with OpenCV's grey conversion); in the common region 4776 / 3544.
    let all = run(&a, &b, &SurfParams::default());
    eprintln!("graf default: {all:?}");
    assert!(
        (4600..=4950).contains(&all.n1) && (3400..=3700).contains(&all.n2),
        "{all:?}"
    );
    assert!((0.28..=0.34).contains(&all.repeatability), "{all:?}");
    // 0.087 (0.069 with OpenCV's Haar orientation).
    assert!((0.078..=0.10).contains(&all.matching_score), "{all:?}");

    // At SIFT's keypoint count (1000 strongest), SURF's score is 0.156 (0.148 with the Haar
    // orientation; SIFT: 0.266).
    let capped = run(
        &a,
        &b,
        &SurfParams {
            max_keypoints: Some(1000),
            ..Default::default()
        },
    );
    eprintln!("graf max 1000: {capped:?}");
    assert!(
        (0.145..=0.18).contains(&capped.matching_score),
        "{capped:?}"
    );

    // The orientation step matters here (the homography rotates the wall by ~20°): upright
    // descriptors match far worse on the same keypoints.
    let upright = run(
        &a,
        &b,
        &SurfParams {
            max_keypoints: Some(1000),
            upright: true,
            ..Default::default()
        },
    );
    eprintln!("graf max 1000 upright: {upright:?}");
    assert!(
        upright.matching_score < 0.6 * capped.matching_score,
        "{upright:?} vs {capped:?}"
    );
}

/// M-SURF (overlapping Gaussian-weighted subregions) on the same keypoints: measured 0.130
/// with all keypoints and 0.215 at the strongest 1000 (SURF 0.087 / 0.156, SIFT 0.212 /
/// 0.266; docs/surf.md; the script's PNG grey conversion gives 0.221). The floors fail if
/// M-SURF falls back to SURF's level.
#[test]
fn msurf_graffiti_scores_are_pinned() {
    let (a, b) = (
        load("photos/opencv/graf1.png"),
        load("photos/opencv/graf3.png"),
    );
    let msurf = |max_keypoints| SurfParams {
        max_keypoints,
        descriptor: Descriptor::MSurf,
        ..Default::default()
    };
    let all = run(&a, &b, &msurf(None));
    eprintln!("graf M-SURF default: {all:?}");
    assert!((0.115..=0.15).contains(&all.matching_score), "{all:?}");
    let capped = run(&a, &b, &msurf(Some(1000)));
    eprintln!("graf M-SURF max 1000: {capped:?}");
    assert!(
        (0.195..=0.24).contains(&capped.matching_score),
        "{capped:?}"
    );
    // Same keypoints as SURF, so the difference is the descriptor's: more correct matches.
    let surf = run(
        &a,
        &b,
        &SurfParams {
            max_keypoints: Some(1000),
            ..Default::default()
        },
    );
    assert_eq!((capped.n1, capped.n2), (surf.n1, surf.n2));
    assert!(
        capped.correct as f64 > 1.25 * surf.correct as f64,
        "{capped:?} vs {surf:?}"
    );
}
