//! graf1 -> graf3 (40° viewpoint change) with the ground-truth homography H1to3p.

use egomap_surf::{detect_and_describe, SurfParams};

use crate::common::{evaluate, load, load_homography, Region};

#[test]
fn graffiti_matching_score_measure() {
    let (a, b) = (load("photos/opencv/graf1.png"), load("photos/opencv/graf3.png"));
    let h = load_homography("photos/opencv/H1to3p.xml");
    let region = Region { w1: a.w, h1: a.h, w2: b.w, h2: b.h, disc: None };
    for upright in [false, true] {
        let p = SurfParams { upright, ..Default::default() };
        let (fa, fb) = (detect_and_describe(&a.view(), &p).unwrap(), detect_and_describe(&b.view(), &p).unwrap());
        let s = evaluate(&fa, &fb, &h, &region);
        eprintln!("graf upright={upright}: {} / {} kps, {s:?}", fa.len(), fb.len());
    }
}
