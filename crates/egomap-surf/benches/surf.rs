//! SURF detect + describe on a real photo (lomiri wallpaper "Bridge", area-downscaled) at
//! 640x360, 1280x720 and 1920x1080, all keypoints and capped at the strongest 500, with the
//! default descriptor and with M-SURF at 500, and the Gaussian-Hessian detector at 500
//! (threshold 1, so that it finds 500 at 640x360 too), with the box-filter orientation and
//! descriptor and with the Gaussian ones, and the doubled-base Gaussian detector with the
//! Gaussian orientation and descriptor (the most rotation invariant, docs/surf.md).
//!
//! `cargo bench -p egomap-surf --bench surf` (threads: `RAYON_NUM_THREADS`). Needs the data
//! from `tools/scripts/fetch-data.sh`.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use egomap_surf::{
    detect, detect_and_describe, Descriptor, Detector, GrayImage, Orientation, SurfParams,
};

const PHOTO: &str = "photos/lomiri-16.04/Bridge_by_Sander_Klootwijk.jpg";

fn load() -> image::GrayImage {
    let path = egomap_testkit::data_dir().join(PHOTO);
    image::open(&path)
        .unwrap_or_else(|e| panic!("{}: {e}; run tools/scripts/fetch-data.sh", path.display()))
        .into_luma8()
}

fn bench(c: &mut Criterion) {
    let photo = load();
    let mut g = c.benchmark_group("surf");
    g.sample_size(20);
    for (w, h) in [(640u32, 360u32), (1280, 720), (1920, 1080)] {
        let img = image::imageops::resize(&photo, w, h, image::imageops::FilterType::Triangle);
        let gray = GrayImage::new(img.as_raw(), w as usize, h as usize, w as usize).unwrap();
        g.throughput(Throughput::Elements(u64::from(w * h)));
        let iso = Orientation::Isotropic;
        for (label, cap, orientation, descriptor, detector) in [
            ("all", None, iso, Descriptor::Surf, Detector::FastHessian),
            (
                "max500",
                Some(500),
                iso,
                Descriptor::Surf,
                Detector::FastHessian,
            ),
            (
                "msurf-max500",
                Some(500),
                iso,
                Descriptor::MSurf,
                Detector::FastHessian,
            ),
            (
                "gauss-max500",
                Some(500),
                iso,
                Descriptor::Surf,
                Detector::GaussianHessian,
            ),
            (
                "allgauss-max500",
                Some(500),
                Orientation::Gaussian,
                Descriptor::Gaussian,
                Detector::GaussianHessian,
            ),
            (
                "allgauss2x-max500",
                Some(500),
                Orientation::Gaussian,
                Descriptor::Gaussian,
                Detector::GaussianHessianDoubled,
            ),
        ] {
            let p = SurfParams {
                max_keypoints: cap,
                orientation,
                descriptor,
                detector,
                hessian_threshold: if detector != Detector::FastHessian {
                    1.0
                } else {
                    100.0
                },
                ..Default::default()
            };
            let n = detect_and_describe(&gray, &p).unwrap().len();
            let id = format!("{w}x{h}/{label}/{n}kp");
            g.bench_function(BenchmarkId::new("detect_and_describe", &id), |b| {
                b.iter(|| detect_and_describe(&gray, &p).unwrap())
            });
        }
        let p = SurfParams::default();
        g.bench_function(BenchmarkId::new("detect", format!("{w}x{h}")), |b| {
            b.iter(|| detect(&gray, &p).unwrap())
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
