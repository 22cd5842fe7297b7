//! Synthetic rotations, scalings, blur and noise of a real photo (opencv-doc's
//! building.jpg, area-downscaled to 521x360), scored against the original.

use egomap_surf::{
    describe, detect, detect_and_describe, Descriptor, Detector, Features, KeyPoint, Orientation,
    SurfParams,
};
use rayon::prelude::*;

use crate::common::{
    apply, blur, evaluate, load, noise, resize, rotate, scale, shift, Homography, Img, Region,
    Scores, SHIFT,
};

const IDENTITY: Homography = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

fn photo() -> Img {
    resize(&load("photos/opencv/building.jpg"), 521, 360)
}

fn params() -> SurfParams {
    // The strongest 800 keep the tests quick; the ranking is the detector's.
    SurfParams {
        max_keypoints: Some(800),
        ..Default::default()
    }
}

fn pair(img: &Img, f1: &Features, b: &Img, h: &Homography, disc: bool, p: &SurfParams) -> Scores {
    let f2 = detect_and_describe(&b.view(), p).unwrap();
    let r = 0.45 * img.w.min(img.h) as f64;
    let disc = disc.then(|| ((img.w as f64 - 1.0) / 2.0, (img.h as f64 - 1.0) / 2.0, r));
    let s = evaluate(
        f1,
        &f2,
        h,
        &Region {
            w1: img.w,
            h1: img.h,
            w2: b.w,
            h2: b.h,
            disc,
        },
    );
    assert!(s.correct <= s.matches && s.matches <= s.n1, "{s:?}");
    s
}

/// The image rotated by `deg`, or for 0° shifted by [`SHIFT`] (the same bilinear resampling
/// as a rotation, so 0° is not trivially perfect).
fn turned(img: &Img, deg: f64) -> (Img, Homography) {
    if deg == 0.0 {
        shift(img, SHIFT)
    } else {
        rotate(img, deg)
    }
}

/// Both parameter sets on `img` against its shifted 0° and its turns by 30° and 45° (the
/// full pipeline, central disc): `(angle, scores of a, scores of b)` per angle, printed with
/// the sets' labels.
fn against_under_rotation(
    name: &str,
    img: &Img,
    (la, a): (&str, &SurfParams),
    (lb, b): (&str, &SurfParams),
) -> Vec<(f64, Scores, Scores)> {
    let (fa, fb) = (
        detect_and_describe(&img.view(), a).unwrap(),
        detect_and_describe(&img.view(), b).unwrap(),
    );
    [0.0, 30.0, 45.0]
        .into_iter()
        .map(|deg| {
            let (t, h) = turned(img, deg);
            let (s, u) = (
                pair(img, &fa, &t, &h, true, a),
                pair(img, &fb, &t, &h, true, b),
            );
            eprintln!(
                "{name} {deg}°: {la} rep {:.3} ms {:.3}, {lb} rep {:.3} ms {:.3}",
                s.repeatability, s.matching_score, u.repeatability, u.matching_score
            );
            (deg, s, u)
        })
        .collect()
}

/// Fraction of keypoints whose descriptor's nearest neighbour (no ratio test) among all the
/// rotated image's descriptors is its own transformed keypoint: OpenCV's
/// `DescriptorRotationInvariance` protocol (keypoints carried over by the known rotation,
/// orientation recomputed by `describe`), which isolates the descriptor from the detector.
fn descriptor_inliers(img: &Img, kps: &[KeyPoint], deg: f64, p: &SurfParams) -> f64 {
    let f0 = describe(&img.view(), kps, p).unwrap();
    let (b, h) = turned(img, deg);
    let moved: Vec<KeyPoint> = f0
        .keypoints
        .iter()
        .map(|k| {
            let (x, y) = apply(&h, f64::from(k.x), f64::from(k.y));
            KeyPoint {
                x: x as f32,
                y: y as f32,
                ..*k
            }
        })
        .collect();
    let f1 = describe(&b.view(), &moved, p).unwrap();
    assert_eq!(
        f1.len(),
        f0.len(),
        "all keypoints are well inside: none may be dropped"
    );
    let hits = (0..f0.len())
        .into_par_iter()
        .filter(|&i| {
            let q = f0.descriptor(i);
            let nn = (0..f1.len())
                .min_by(|&a, &b| {
                    let d = |j: usize| {
                        f1.descriptor(j)
                            .iter()
                            .zip(q)
                            .map(|(x, y)| (x - y) * (x - y))
                            .sum::<f32>()
                    };
                    d(a).total_cmp(&d(b))
                })
                .unwrap();
            let (k, m) = (&f1.keypoints[i], &f1.keypoints[nn]);
            circle_iou(k, m) >= 0.5
        })
        .count();
    hits as f64 / f0.len() as f64
}

/// Intersection over union of the keypoints' discs (radius size / 2), OpenCV's
/// `calcIntersectRatio` criterion for a correct match in its invariance tests.
fn circle_iou(a: &KeyPoint, b: &KeyPoint) -> f64 {
    let (r0, r1) = (f64::from(a.size) / 2.0, f64::from(b.size) / 2.0);
    let c = f64::from(a.x - b.x).hypot(f64::from(a.y - b.y));
    let pi = std::f64::consts::PI;
    let inter = if r0 + r1 <= c {
        0.0
    } else if c + r0.min(r1) <= r0.max(r1) {
        pi * r0.min(r1).powi(2)
    } else {
        let a0 = 2.0 * ((r0 * r0 + c * c - r1 * r1) / (2.0 * r0 * c)).acos();
        let a1 = 2.0 * ((r1 * r1 + c * c - r0 * r0) / (2.0 * r1 * c)).acos();
        0.5 * r0 * r0 * (a0 - a0.sin()) + 0.5 * r1 * r1 * (a1 - a1.sin())
    };
    inter / (pi * (r0 * r0 + r1 * r1) - inter)
}

/// Keypoints of `img` whose descriptor patch (radius ~ 14 s) stays inside at every angle.
fn central_keypoints(img: &Img) -> Vec<KeyPoint> {
    let (cx, cy) = ((img.w as f32 - 1.0) / 2.0, (img.h as f32 - 1.0) / 2.0);
    let r = cx.min(cy);
    detect(&img.view(), &params())
        .unwrap()
        .into_iter()
        .filter(|k| (k.x - cx).hypot(k.y - cy) + 14.0 * 1.2 * k.size / 9.0 < r)
        .collect()
}

#[test]
fn descriptor_is_rotation_invariant() {
    let p = params();
    let haar = SurfParams {
        orientation: Orientation::Haar,
        ..params()
    };
    let up = SurfParams {
        upright: true,
        ..params()
    };
    // (image, floor at every angle for the default orientation). Measured (docs/surf.md):
    // building 0.94 at 0° (shifted), 0.81-0.86 at 15-135°; graf1 0.97-0.99 at every angle.
    for (name, img, floor) in [
        ("building", photo(), 0.78),
        ("graf1", load("photos/opencv/graf1.png"), 0.92),
    ] {
        let kps = central_keypoints(&img);
        assert!(kps.len() > 200, "{name}: {} keypoints", kps.len());
        for deg in [0.0, 15.0, 30.0, 45.0, 90.0, 135.0, 180.0, 300.0] {
            let r = descriptor_inliers(&img, &kps, deg, &p);
            let rh = descriptor_inliers(&img, &kps, deg, &haar);
            eprintln!("{name} descriptor rotation {deg}°: {r:.3} (Haar orientation {rh:.3})");
            // OpenCV's own test asks 0.83 of its SURF at every angle (on Tsukuba, which is not
            // available here).
            assert!(r >= floor, "{name} {deg}°: inlier ratio {r:.3} < {floor}");
            // OpenCV's Haar orientation is the weak link at non-right angles (building at
            // 45°: 0.51 against 0.82).
            if deg % 90.0 != 0.0 {
                assert!(
                    r > rh + 0.05,
                    "{name} {deg}°: isotropic {r:.3}, Haar {rh:.3}"
                );
            }
        }
        // The orientation step is what carries this: upright descriptors fall apart at 45°.
        let upright = descriptor_inliers(&img, &kps, 45.0, &up);
        eprintln!("{name} upright at 45°: {upright:.3}");
        assert!(upright < 0.15, "{name} upright at 45°: {upright:.3}");
    }
}

#[test]
fn full_pipeline_under_rotation() {
    let img = photo();
    let p = params();
    let f1 = detect_and_describe(&img.view(), &p).unwrap();
    let mut scores = Vec::new();
    for deg in [0.0, 15.0, 45.0, 90.0, 180.0] {
        let (b, h) = turned(&img, deg);
        let s = pair(&img, &f1, &b, &h, true, &p);
        eprintln!("rotate {deg}°: {s:?}");
        scores.push(s);
    }
    // 0° is shifted by a fraction of a pixel (the same resampling as the rotations).
    // Measured (strongest 800): matching score 0.78 at 0°, 0.41 / 0.29 at 15° / 45°, 0.67 at
    // 90° (a half-pixel shifted pixel grid on this canvas), 0.92 at 180° (a pixel
    // permutation). What is lost at 15-45° is mostly the detector: repeatability 0.90 at 0°
    // but 0.59-0.65, because the box filters are not isotropic (docs/surf.md).
    assert!(scores[0].matching_score > 0.65, "{:?}", scores[0]);
    assert!(scores[4].matching_score > 0.85, "{:?}", scores[4]);
    assert!(scores[3].matching_score > 0.55, "{:?}", scores[3]);
    for s in &scores[1..3] {
        assert!(s.repeatability > 0.50 && s.matching_score > 0.25, "{s:?}");
    }
    // Upright SURF at 45° is far worse than oriented SURF.
    let up = SurfParams {
        upright: true,
        ..params()
    };
    let fu = detect_and_describe(&img.view(), &up).unwrap();
    let (b, h) = rotate(&img, 45.0);
    let su = pair(&img, &fu, &b, &h, true, &up);
    eprintln!("upright rotate 45°: {su:?}");
    assert!(su.matching_score < 0.5 * scores[2].matching_score, "{su:?}");
}

#[test]
fn scale_blur_and_noise() {
    let img = photo();
    let p = params();
    let f1 = detect_and_describe(&img.view(), &p).unwrap();
    let mut results = Vec::new();
    for f in [0.5, 0.7, 1.4, 2.0] {
        let (b, h) = scale(&img, f);
        // Measured 0.35 (0.7x) to 0.43 (1.4x).
        results.push((
            format!("scale {f}"),
            pair(&img, &f1, &b, &h, false, &p),
            0.30,
        ));
    }
    // Measured 0.62 and 0.25.
    for (s, floor) in [(1.0, 0.55), (2.0, 0.20)] {
        results.push((
            format!("blur {s}"),
            pair(&img, &f1, &blur(&img, s), &IDENTITY, false, &p),
            floor,
        ));
    }
    // Measured 0.78 and 0.64.
    for (s, floor) in [(5.0, 0.70), (10.0, 0.55)] {
        results.push((
            format!("noise {s}"),
            pair(&img, &f1, &noise(&img, s, 7), &IDENTITY, false, &p),
            floor,
        ));
    }
    for (label, s, floor) in &results {
        eprintln!("{label}: {s:?}");
        assert!(s.matching_score >= *floor, "{label}: {s:?}");
    }
}

/// M-SURF against SURF on the same keypoints (strongest 800 of building): full-pipeline
/// matching scores under rotation, scaling and blur, and the descriptor-only rotation test.
#[test]
fn msurf_against_surf() {
    let img = photo();
    let p = params();
    let m = SurfParams {
        descriptor: Descriptor::MSurf,
        ..params()
    };
    let (fs, fm) = (
        detect_and_describe(&img.view(), &p).unwrap(),
        detect_and_describe(&img.view(), &m).unwrap(),
    );
    // (case, M-SURF floor). Measured SURF / M-SURF: shifted 0° 0.777 / 0.854, 15° 0.413 /
    // 0.488, 45° 0.293 / 0.341, scale 0.7x 0.412 / 0.456, 1.4x 0.441 / 0.490, blur σ=2 0.260
    // / 0.385 (docs/surf.md has the all-keypoint tables).
    let cases: Vec<(&str, Img, Homography, f64)> = vec![
        ("rotate 0", turned(&img, 0.0).0, turned(&img, 0.0).1, 0.80),
        (
            "rotate 15",
            turned(&img, 15.0).0,
            turned(&img, 15.0).1,
            0.44,
        ),
        (
            "rotate 45",
            turned(&img, 45.0).0,
            turned(&img, 45.0).1,
            0.31,
        ),
        ("scale 0.7", scale(&img, 0.7).0, scale(&img, 0.7).1, 0.42),
        ("scale 1.4", scale(&img, 1.4).0, scale(&img, 1.4).1, 0.45),
        ("blur 2", blur(&img, 2.0), IDENTITY, 0.35),
    ];
    for (label, b, h, floor) in &cases {
        let disc = label.starts_with("rotate");
        let s = pair(&img, &fs, b, h, disc, &p);
        let t = pair(&img, &fm, b, h, disc, &m);
        eprintln!(
            "{label}: SURF {:.3}, M-SURF {:.3}",
            s.matching_score, t.matching_score
        );
        assert!(t.matching_score >= *floor, "{label}: M-SURF {t:?}");
        assert!(
            t.matching_score > s.matching_score + 0.02,
            "{label}: M-SURF {:.3}, SURF {:.3}",
            t.matching_score,
            s.matching_score
        );
    }
    // Descriptor only (keypoints carried over): measured SURF 0.856 / 0.818, M-SURF 0.923 /
    // 0.856 at 15° / 45°.
    let kps = central_keypoints(&img);
    for (deg, floor) in [(15.0, 0.88), (45.0, 0.83)] {
        let r = descriptor_inliers(&img, &kps, deg, &p);
        let rm = descriptor_inliers(&img, &kps, deg, &m);
        eprintln!("descriptor rotation {deg}: SURF {r:.3}, M-SURF {rm:.3}");
        assert!(
            rm >= floor && rm > r + 0.02,
            "{deg}°: M-SURF {rm:.3}, SURF {r:.3}"
        );
    }
}

/// The Gaussian-Hessian detector against Fast-Hessian under rotation, full pipeline
/// (strongest 800 each, default descriptor), on building and graf1: repeatability and
/// matching score at the shifted 0°, 30° and 45°.
#[test]
fn gaussian_hessian_under_rotation() {
    let fast = params();
    let gauss = SurfParams {
        detector: Detector::GaussianHessian,
        ..params()
    };
    // (image, floors at 30° and 45° for the Gaussian detector's repeatability and matching
    // score). Measured (docs/surf.md), Fast-Hessian / Gaussian Hessian, repeatability and
    // matching score: building 0° 0.901 0.777 / 0.905 0.805, 30° 0.612 0.293 / 0.867 0.600,
    // 45° 0.593 0.293 / 0.869 0.596; graf1 0° 0.929 0.920 / 0.928 0.912, 30° 0.587 0.493 /
    // 0.894 0.838, 45° 0.585 0.475 / 0.899 0.834.
    for (name, img, rep_floor, ms_floor) in [
        ("building", photo(), 0.82, 0.55),
        ("graf1", load("photos/opencv/graf1.png"), 0.86, 0.79),
    ] {
        let mut at0 = None;
        let scores = against_under_rotation(
            name,
            &img,
            ("Fast-Hessian", &fast),
            ("Gaussian Hessian", &gauss),
        );
        for (deg, s, t) in scores {
            let Some(t0) = at0 else {
                // At 0° it gives up little against the box filters (0.01-0.03).
                assert!(
                    t.repeatability > s.repeatability - 0.06,
                    "{name}: {t:?} {s:?}"
                );
                assert!(t.matching_score > 0.70, "{name}: {t:?}");
                at0 = Some(t.repeatability);
                continue;
            };
            assert!(
                t.repeatability >= rep_floor && t.matching_score >= ms_floor,
                "{name} {deg}°: {t:?}"
            );
            // Near its own 0° level (0.03-0.04 below it), where Fast-Hessian loses 0.29-0.34.
            assert!(
                t.repeatability > t0 - 0.08,
                "{name} {deg}°: {t:?}, 0°: {t0:.3}"
            );
            // And far above Fast-Hessian (measured +0.26-0.31 and +0.31-0.36).
            assert!(
                t.repeatability > s.repeatability + 0.15
                    && t.matching_score > s.matching_score + 0.20,
                "{name} {deg}°: Gaussian {t:?}, Fast-Hessian {s:?}"
            );
        }
    }
}

/// The Gaussian orientation and descriptor on the Gaussian detector's keypoints, against
/// the box-filter orientation and descriptor on the same keypoints, under rotation (strongest
/// 800 each) on building and graf1: the matching score at 30° and 45° as a fraction of the
/// shifted 0° score, which is what rotation invariance means.
#[test]
fn gaussian_orientation_and_descriptor_under_rotation() {
    let boxes = SurfParams {
        detector: Detector::GaussianHessian,
        ..params()
    };
    let gauss = SurfParams {
        orientation: Orientation::Gaussian,
        descriptor: Descriptor::Gaussian,
        ..boxes.clone()
    };
    // (image, floor of the ratio to 0° at 30° and 45°). Measured, boxes / Gaussian, matching
    // score at 0°, 30°, 45°: building 0.805 0.600 0.596 / 0.869 0.763 0.759 (ratios 0.75
    // 0.74 / 0.88 0.87); graf1 0.912 0.838 0.834 / 0.932 0.901 0.905 (0.92 0.92 / 0.97
    // 0.97). Repeatability is the same (the same keypoints): 0.905 0.867 0.869 and 0.928
    // 0.894 0.899, so the Gaussian ratio is near the repeatability's (0.96, 0.97).
    for (name, img, floor) in [
        ("building", photo(), 0.85),
        ("graf1", load("photos/opencv/graf1.png"), 0.95),
    ] {
        let (mut b0, mut g0) = (0.0, 0.0);
        for (deg, s, t) in
            against_under_rotation(name, &img, ("boxes", &boxes), ("Gaussian", &gauss))
        {
            if deg == 0.0 {
                (b0, g0) = (s.matching_score, t.matching_score);
                continue;
            }
            let (rb, rg) = (s.matching_score / b0, t.matching_score / g0);
            eprintln!("{name} {deg}°: ratio to 0° boxes {rb:.3}, Gaussian {rg:.3}");
            assert!(rg >= floor, "{name} {deg}°: ratio {rg:.3} < {floor}");
            // Above the box methods' ratio (measured +0.05-0.13) and their absolute score.
            assert!(
                rg > rb + 0.04 && t.matching_score > s.matching_score,
                "{name} {deg}°: Gaussian {t:?} ({rg:.3}), boxes {s:?} ({rb:.3})"
            );
        }
    }
}

/// The doubled base against the plain pyramid, both with the Gaussian orientation and
/// descriptor, under rotation (strongest 800 each) on building and graf1: the matching
/// score at 30° and 45° as a fraction of the shifted 0° score, which the doubled base keeps
/// whole ("within a few percent of the 0° score").
#[test]
fn doubled_base_under_rotation() {
    let plain = SurfParams {
        detector: Detector::GaussianHessian,
        orientation: Orientation::Gaussian,
        descriptor: Descriptor::Gaussian,
        ..params()
    };
    let doubled = SurfParams {
        detector: Detector::GaussianHessianDoubled,
        ..plain.clone()
    };
    // (image, floor of the doubled base's ratio to 0° at 30° and 45°, its least gain in
    // ratio over the plain pyramid). Measured, plain / doubled, matching score at 0°, 30°,
    // 45°: building 0.869 0.763 0.759 / 0.835 0.836 0.856 (ratios 0.88 0.87 / 1.00 1.02);
    // graf1 0.932 0.901 0.905 / 0.946 0.947 0.942 (0.97 0.97 / 1.00 1.00).
    for (name, img, floor, gain) in [
        ("building", photo(), 0.95, 0.08),
        ("graf1", load("photos/opencv/graf1.png"), 0.96, 0.01),
    ] {
        let (mut p0, mut d0) = (0.0, 0.0);
        for (deg, s, t) in
            against_under_rotation(name, &img, ("plain", &plain), ("doubled", &doubled))
        {
            if deg == 0.0 {
                // At 0° it gives up little (building -0.03, graf1 +0.01).
                assert!(
                    t.matching_score > s.matching_score - 0.06,
                    "{name}: doubled {t:?}, plain {s:?}"
                );
                (p0, d0) = (s.matching_score, t.matching_score);
                continue;
            }
            let (rp, rd) = (s.matching_score / p0, t.matching_score / d0);
            eprintln!("{name} {deg}°: ratio to 0° plain {rp:.3}, doubled {rd:.3}");
            assert!(rd >= floor, "{name} {deg}°: ratio {rd:.3} < {floor}");
            // Above the plain pyramid's ratio (measured +0.12-0.15 and +0.03-0.04) and its
            // absolute score (+0.07-0.10 and +0.04-0.05).
            assert!(
                rd > rp + gain && t.matching_score > s.matching_score,
                "{name} {deg}°: doubled {t:?} ({rd:.3}), plain {s:?} ({rp:.3})"
            )
        }
    }
}
