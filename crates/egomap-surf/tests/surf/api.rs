//! The public API's contracts, on a real image (graf1, halved).

use egomap_surf::{
    describe, detect, detect_and_describe, Descriptor, Detector, Error, Features, GrayImage,
    KeyPoint, Orientation, SurfParams,
};

use crate::common::{load, resize, Img};

fn image() -> Img {
    resize(&load("photos/opencv/graf1.png"), 400, 320)
}

#[test]
fn stride_padding_does_not_change_results() {
    let img = image();
    let stride = img.w + 13;
    let mut padded = vec![0xAAu8; stride * img.h];
    for y in 0..img.h {
        padded[y * stride..y * stride + img.w].copy_from_slice(&img.px[y * img.w..(y + 1) * img.w]);
    }
    let p = SurfParams::default();
    let a = detect_and_describe(&img.view(), &p).unwrap();
    let b =
        detect_and_describe(&GrayImage::new(&padded, img.w, img.h, stride).unwrap(), &p).unwrap();
    assert!(a.len() > 100);
    assert_eq!(a, b);
    // Deterministic whatever the thread schedule.
    assert_eq!(a, detect_and_describe(&img.view(), &p).unwrap());
}

#[test]
fn caps_thresholds_and_dims() {
    let img = image();
    let all = detect(&img.view(), &SurfParams::default()).unwrap();
    assert!(
        all.windows(2).all(|w| w[0].response >= w[1].response),
        "strongest first"
    );
    assert!(all
        .iter()
        .all(|k| k.response > 100.0 && (0.0..360.0).contains(&k.angle)));
    let capped = detect(
        &img.view(),
        &SurfParams {
            max_keypoints: Some(50),
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(capped[..], all[..50]);
    let strong = detect(
        &img.view(),
        &SurfParams {
            hessian_threshold: 2000.0,
            ..Default::default()
        },
    )
    .unwrap();
    assert!(!strong.is_empty() && strong.len() < all.len() / 2);
    assert_eq!(
        strong[..],
        all[..strong.len()],
        "a higher threshold keeps a prefix"
    );

    let f64d = detect_and_describe(
        &img.view(),
        &SurfParams {
            extended: false,
            ..Default::default()
        },
    )
    .unwrap();
    let f128 = detect_and_describe(&img.view(), &SurfParams::default()).unwrap();
    assert_eq!((f64d.dim, f128.dim), (64, 128));
    assert_eq!(f64d.keypoints, f128.keypoints);
    for f in [&f64d, &f128] {
        for i in 0..f.len() {
            let n: f32 = f.descriptor(i).iter().map(|v| v * v).sum();
            assert!(
                (n - 1.0).abs() < 1e-3,
                "descriptor {i} has squared norm {n}"
            );
        }
    }
    let up = detect_and_describe(
        &img.view(),
        &SurfParams {
            upright: true,
            ..Default::default()
        },
    )
    .unwrap();
    assert!(up.keypoints.iter().all(|k| k.angle == 270.0));
    assert_ne!(up.descriptors, f128.descriptors);
}

#[test]
fn describe_reproduces_detect_and_describe() {
    let img = image();
    let p = SurfParams::default();
    let full = detect_and_describe(&img.view(), &p).unwrap();
    let kps = detect(&img.view(), &p).unwrap();
    let again = describe(&img.view(), &kps, &p).unwrap();
    assert_eq!(full, again);
    // Unusable keypoints are dropped, the rest kept in order.
    let mut odd = kps[..5].to_vec();
    odd[1].size = -3.0;
    odd[3].x = f32::NAN;
    let some = describe(&img.view(), &odd, &p).unwrap();
    assert_eq!(some.keypoints, vec![kps[0], kps[2], kps[4]]);
    assert_eq!(some.descriptor(1), full.descriptor(2));
}

#[test]
fn bad_inputs_are_errors() {
    let img = image();
    let bad = GrayImage {
        data: &img.px[..10],
        width: img.w,
        height: img.h,
        stride: img.w,
    };
    assert!(matches!(
        detect(&bad, &SurfParams::default()),
        Err(Error::InvalidImage { .. })
    ));
    let p = SurfParams {
        n_octaves: 0,
        ..Default::default()
    };
    assert!(matches!(
        detect(&img.view(), &p),
        Err(Error::InvalidParam {
            name: "n_octaves",
            ..
        })
    ));
    // Tiny and flat images are valid and have no keypoints.
    let flat = vec![77u8; 64 * 48];
    assert!(detect(
        &GrayImage::new(&flat, 64, 48, 64).unwrap(),
        &SurfParams::default()
    )
    .unwrap()
    .is_empty());
    let tiny = [0u8, 255, 255, 0];
    assert!(detect(
        &GrayImage::new(&tiny, 2, 2, 2).unwrap(),
        &SurfParams::default()
    )
    .unwrap()
    .is_empty());
}

/// The Gaussian-Hessian detector keeps the contracts of the default one: stride-independent,
/// deterministic, strongest first above the threshold, caps and higher thresholds keep a
/// prefix, `describe` reproduces `detect_and_describe`; and any octave or layer count runs.
/// The same on the doubled base, whose keypoints are other ones in the same ranges.
#[test]
fn gaussian_hessian_contracts() {
    let img = image();
    let plain = gaussian_hessian_contracts_for(&img, Detector::GaussianHessian);
    let doubled = gaussian_hessian_contracts_for(&img, Detector::GaussianHessianDoubled);
    assert_ne!(plain.keypoints, doubled.keypoints);
}

fn gaussian_hessian_contracts_for(img: &Img, detector: Detector) -> Features {
    let p = SurfParams {
        detector,
        ..Default::default()
    };
    let f = detect_and_describe(&img.view(), &p).unwrap();
    assert!(f.len() > 100, "{} keypoints", f.len());
    let stride = img.w + 7;
    let mut padded = vec![0x55u8; stride * img.h];
    for y in 0..img.h {
        padded[y * stride..y * stride + img.w].copy_from_slice(&img.px[y * img.w..(y + 1) * img.w]);
    }
    let b =
        detect_and_describe(&GrayImage::new(&padded, img.w, img.h, stride).unwrap(), &p).unwrap();
    assert_eq!(f, b);
    assert_eq!(f, detect_and_describe(&img.view(), &p).unwrap());
    let kps = &f.keypoints;
    assert!(kps.windows(2).all(|w| w[0].response >= w[1].response));
    let (w, h) = (img.w as f32, img.h as f32);
    assert!(kps.iter().all(|k| k.response > 100.0
        && (0.0..360.0).contains(&k.angle)
        && (0.0..w).contains(&k.x)
        && (0.0..h).contains(&k.y)
        // Searched scales 2.0-25.6, interpolated up to a layer beyond: σ 1.6-32, sizes
        // 12-240 (9 σ / 1.2).
        && (11.9..=240.5).contains(&k.size)
        && k.laplacian != 0));
    // The default detector is unchanged by the option's existence, and differs from it.
    assert_ne!(
        kps[..],
        detect(&img.view(), &SurfParams::default()).unwrap()[..]
    );
    let capped = detect(
        &img.view(),
        &SurfParams {
            max_keypoints: Some(40),
            ..p.clone()
        },
    )
    .unwrap();
    assert_eq!(capped[..], kps[..40]);
    let strong = detect(
        &img.view(),
        &SurfParams {
            hessian_threshold: 1000.0,
            ..p.clone()
        },
    )
    .unwrap();
    assert!(!strong.is_empty() && strong.len() < kps.len());
    assert_eq!(strong[..], kps[..strong.len()]);
    assert_eq!(describe(&img.view(), kps, &p).unwrap(), f);
    // Other pyramid shapes: more octaves than the image has (they stop when it is too small;
    // no box-filter bound), one or five layers per octave.
    for (octaves, layers) in [(12, 3), (2, 1), (4, 5)] {
        let q = SurfParams {
            n_octaves: octaves,
            n_octave_layers: layers,
            ..p.clone()
        };
        let k: Vec<KeyPoint> = detect(&img.view(), &q).unwrap();
        assert!(k.len() > 50, "{octaves} x {layers}: {} keypoints", k.len());
    }
    // Tiny and flat images have no keypoints.
    let flat = vec![77u8; 64 * 48];
    assert!(detect(&GrayImage::new(&flat, 64, 48, 64).unwrap(), &p)
        .unwrap()
        .is_empty());
    for (w, h) in [(1, 1), (2, 2), (3, 40), (40, 3), (17, 17)] {
        let px: Vec<u8> = (0..w * h).map(|i| ((i * 37) % 256) as u8).collect();
        assert!(detect(&GrayImage::new(&px, w, h, w).unwrap(), &p)
            .unwrap()
            .is_empty());
    }
    f
}

/// The Gaussian orientation and descriptor keep the same contracts with either detector:
/// stride-independent, deterministic, `describe` (which builds the pyramid for itself)
/// reproduces `detect_and_describe`, the keypoints are the detector's (only the angles and
/// descriptors change), unit-length descriptors of both lengths; upright mode ignores the
/// Gaussian orientation; tiny images give no keypoints and no panic.
#[test]
fn gaussian_orientation_and_descriptor_contracts() {
    let img = image();
    for detector in [
        Detector::FastHessian,
        Detector::GaussianHessian,
        Detector::GaussianHessianDoubled,
    ] {
        let boxes = SurfParams {
            detector,
            max_keypoints: Some(300),
            ..Default::default()
        };
        let p = SurfParams {
            orientation: Orientation::Gaussian,
            descriptor: Descriptor::Gaussian,
            ..boxes.clone()
        };
        let f = detect_and_describe(&img.view(), &p).unwrap();
        assert_eq!(f.len(), 300, "{detector:?}");
        let stride = img.w + 5;
        let mut padded = vec![0xAAu8; stride * img.h];
        for y in 0..img.h {
            padded[y * stride..y * stride + img.w]
                .copy_from_slice(&img.px[y * img.w..(y + 1) * img.w]);
        }
        let padded = GrayImage::new(&padded, img.w, img.h, stride).unwrap();
        assert_eq!(f, detect_and_describe(&padded, &p).unwrap(), "{detector:?}");
        assert_eq!(describe(&img.view(), &f.keypoints, &p).unwrap(), f);
        // Same positions, sizes and responses as with the box methods; other angles.
        let b = detect_and_describe(&img.view(), &boxes).unwrap();
        let place = |k: &KeyPoint| (k.x, k.y, k.size, k.response);
        let (same, turned) = f
            .keypoints
            .iter()
            .zip(&b.keypoints)
            .fold((0, 0), |(s, t), (g, k)| {
                (
                    s + usize::from(place(g) == place(k)),
                    t + usize::from(g.angle != k.angle),
                )
            });
        assert!(
            same >= 295 && turned > 250,
            "{detector:?}: {same} same, {turned} turned"
        );
        for i in 0..f.len() {
            let n: f32 = f.descriptor(i).iter().map(|v| v * v).sum();
            assert!((n - 1.0).abs() < 1e-3, "{detector:?} {i}: |d|² {n}");
        }
        let short = detect_and_describe(
            &img.view(),
            &SurfParams {
                extended: false,
                ..p.clone()
            },
        )
        .unwrap();
        assert_eq!((short.dim, short.len()), (64, 300));
        // Upright: the angle is 270° and the Gaussian orientation plays no part.
        let up = |o| SurfParams {
            upright: true,
            orientation: o,
            ..p.clone()
        };
        let u = detect_and_describe(&img.view(), &up(Orientation::Gaussian)).unwrap();
        assert!(u.keypoints.iter().all(|k| k.angle == 270.0));
        assert_eq!(
            u,
            detect_and_describe(&img.view(), &up(Orientation::Haar)).unwrap()
        );
        for (w, h) in [(1, 1), (3, 40), (17, 17), (40, 30)] {
            let px: Vec<u8> = (0..w * h).map(|i| ((i * 37) % 256) as u8).collect();
            let tiny = GrayImage::new(&px, w, h, w).unwrap();
            let t = detect_and_describe(&tiny, &p).unwrap();
            assert_eq!(t.descriptors.len(), t.len() * 128);
        }
        // Keypoints from elsewhere at absurd places and sizes: described or dropped, never a
        // panic; one inside the image with an ordinary size is kept.
        let k0 = f.keypoints[0];
        let odd: Vec<KeyPoint> = [
            (k0.x, k0.y, k0.size),
            (-1e6, 5.0, 15.0),
            (5.0, 1e9, 15.0),
            (k0.x, k0.y, 1e6),
            (k0.x, k0.y, 1e-6),
            (img.w as f32 + 40.0, -30.0, 30.0),
        ]
        .into_iter()
        .map(|(x, y, size)| KeyPoint { x, y, size, ..k0 })
        .collect();
        let d = describe(&img.view(), &odd, &p).unwrap();
        assert!(
            !d.is_empty() && d.keypoints[0] == k0,
            "{detector:?}: {:?}",
            d.keypoints
        );
        assert_eq!(d.descriptor(0), f.descriptor(0));
        assert!(d.descriptors.iter().all(|v| v.is_finite()));
    }
}

/// The Gaussian orientation and descriptor read the layers of whichever pyramid the
/// detector builds: on a smooth image (nothing finer than the layers' sampling), the same
/// keypoints described from the doubled base's layers (half the pixel step, so the planes
/// and their interpolation differ) give about the same angles and descriptors as from the
/// plain pyramid's: the layers record their step, and the gradients map full-resolution
/// positions into them.
#[test]
fn gaussian_descriptors_agree_between_plain_and_doubled_pyramids() {
    let (w, h) = (240usize, 200usize);
    // Broad bumps and a slow wave: smooth at every searched scale.
    let bumps = [
        (112.3f32, 87.1f32, 9.0f32, 90.0f32),
        (131.6, 110.2, 13.0, -70.0),
        (108.0, 116.4, 6.5, 60.0),
    ];
    let px: Vec<u8> = (0..w * h)
        .map(|i| {
            let (x, y) = ((i % w) as f32, (i / w) as f32);
            let v = bumps.iter().fold(
                110.0 + 20.0 * (0.05 * x + 0.03 * y).sin(),
                |v, &(cx, cy, s, a)| {
                    v + a * (-((x - cx).powi(2) + (y - cy).powi(2)) / (2.0 * s * s)).exp()
                },
            );
            v.round().clamp(0.0, 255.0) as u8
        })
        .collect();
    let img = GrayImage::new(&px, w, h, w).unwrap();
    // Windows (20s wide, turned: up to 14.2 s from the centre, s = 1.2 size / 9) inside the
    // image, so that neither pyramid reads its border.
    let kps: Vec<KeyPoint> = [
        (110.0f32, 90.0f32, 15.0f32),
        (125.5, 106.3, 30.0),
        (110.2, 110.7, 22.5),
        (120.0, 100.0, 45.0),
    ]
    .into_iter()
    .map(|(x, y, size)| KeyPoint {
        x,
        y,
        size,
        angle: -1.0,
        response: 1.0,
        octave: 0,
        laplacian: 1,
    })
    .collect();
    let p = |detector| SurfParams {
        detector,
        orientation: Orientation::Gaussian,
        descriptor: Descriptor::Gaussian,
        ..Default::default()
    };
    let a = describe(&img, &kps, &p(Detector::GaussianHessian)).unwrap();
    let b = describe(&img, &kps, &p(Detector::GaussianHessianDoubled)).unwrap();
    assert_eq!((a.len(), b.len()), (kps.len(), kps.len()));
    assert_ne!(
        a.descriptors, b.descriptors,
        "the doubled base reads other layers"
    );
    for i in 0..a.len() {
        let (ka, kb) = (a.keypoints[i], b.keypoints[i]);
        let turn = ((ka.angle - kb.angle + 540.0) % 360.0 - 180.0).abs();
        let d: f32 = a
            .descriptor(i)
            .iter()
            .zip(b.descriptor(i))
            .map(|(u, v)| (u - v) * (u - v))
            .sum::<f32>()
            .sqrt();
        eprintln!(
            "keypoint {i}: angles {} / {} ({turn}°), descriptor distance {d}",
            ka.angle, kb.angle
        );
        // Measured 0.04-0.3° and 0.001-0.007 (unit-length descriptors).
        assert!(
            turn < 0.6 && d < 0.02,
            "keypoint {i}: {turn}° apart, distance {d}"
        );
    }
}
