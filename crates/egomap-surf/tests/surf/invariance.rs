//! Synthetic rotations, scalings, blur and noise of real photos.

use egomap_surf::{detect_and_describe, SurfParams};

use crate::common::{blur, evaluate, load, noise, resize, rotate, scale, Img, Region};

fn photo() -> Img {
    let img = load("photos/opencv/building.jpg");
    resize(&img, 521, 360)
}

#[test]
fn measure_all() {
    let img = photo();
    let p = SurfParams::default();
    let f1 = detect_and_describe(&img.view(), &p).unwrap();
    let id = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let r = 0.45 * img.w.min(img.h) as f64;
    let disc = Some(((img.w as f64 - 1.0) / 2.0, (img.h as f64 - 1.0) / 2.0, r));
    for deg in [0.0, 15.0, 30.0, 45.0, 60.0, 90.0, 135.0, 180.0] {
        let (b, h) = rotate(&img, deg);
        let f2 = detect_and_describe(&b.view(), &p).unwrap();
        let s = evaluate(&f1, &f2, &h, &Region { w1: img.w, h1: img.h, w2: b.w, h2: b.h, disc });
        eprintln!("rot {deg}: {s:?}");
    }
    for f in [0.5, 0.7, 1.4, 2.0] {
        let (b, h) = scale(&img, f);
        let f2 = detect_and_describe(&b.view(), &p).unwrap();
        let s = evaluate(&f1, &f2, &h, &Region { w1: img.w, h1: img.h, w2: b.w, h2: b.h, disc: None });
        eprintln!("scale {f}: {s:?}");
    }
    for sg in [1.0, 2.0] {
        let b = blur(&img, sg);
        let f2 = detect_and_describe(&b.view(), &p).unwrap();
        let s = evaluate(&f1, &f2, &id, &Region { w1: img.w, h1: img.h, w2: b.w, h2: b.h, disc: None });
        eprintln!("blur {sg}: {s:?}");
    }
    for sg in [5.0, 10.0] {
        let b = noise(&img, sg, 7);
        let f2 = detect_and_describe(&b.view(), &p).unwrap();
        let s = evaluate(&f1, &f2, &id, &Region { w1: img.w, h1: img.h, w2: b.w, h2: b.h, disc: None });
        eprintln!("noise {sg}: {s:?}");
    }
}
