//! Test helpers: the data folder, photo warps and video decoding with OpenCV directly.
#![allow(dead_code)]

use opencv::core::{Mat, Point2f, Size};
use opencv::prelude::*;
use opencv::{imgcodecs, imgproc, videoio};
use std::path::PathBuf;

/// The data folder (`$EGOMAP_DATA` or the repository's `data/`), which must exist.
pub fn data_dir() -> PathBuf {
    egomap_testkit::data_with(&["video/bikes.mp4", "photos/opencv/building.jpg"])
}

/// A photo decoded to grey.
pub fn photo(rel: &str) -> Mat {
    let p = data_dir().join(rel);
    let m = imgcodecs::imread(p.to_str().unwrap(), imgcodecs::IMREAD_GRAYSCALE).unwrap();
    assert!(!m.empty(), "cannot decode {}", p.display());
    m
}

/// `src` scaled by `scale` and rotated by `angle_deg` about its centre, shifted by
/// (`tx`, `ty`) pixels, and the central `w × h` window cut out.
pub fn warp(src: &Mat, scale: f64, angle_deg: f64, tx: f64, ty: f64, w: i32, h: i32) -> Vec<u8> {
    let c = Point2f::new(src.cols() as f32 / 2.0, src.rows() as f32 / 2.0);
    let mut m = imgproc::get_rotation_matrix_2d(c, angle_deg, scale).unwrap();
    // Move the source centre to the output centre, plus the shift.
    *m.at_2d_mut::<f64>(0, 2).unwrap() += f64::from(w) / 2.0 - f64::from(c.x) + tx;
    *m.at_2d_mut::<f64>(1, 2).unwrap() += f64::from(h) / 2.0 - f64::from(c.y) + ty;
    let mut out = Mat::default();
    imgproc::warp_affine(
        src,
        &mut out,
        &m,
        Size::new(w, h),
        imgproc::INTER_LINEAR,
        opencv::core::BORDER_REFLECT,
        opencv::core::Scalar::default(),
    )
    .unwrap();
    out.data_bytes().unwrap().to_vec()
}

/// Decodes every frame of a video to grey: (width, height, fps, frames).
pub fn decode(path: &std::path::Path) -> (u32, u32, f64, Vec<Vec<u8>>) {
    let mut cap =
        videoio::VideoCapture::from_file(path.to_str().unwrap(), videoio::CAP_ANY).unwrap();
    assert!(cap.is_opened().unwrap(), "cannot open {}", path.display());
    let fps = cap.get(videoio::CAP_PROP_FPS).unwrap();
    let (mut bgr, mut grey) = (Mat::default(), Mat::default());
    let mut frames = Vec::new();
    let (mut w, mut h) = (0, 0);
    while cap.read(&mut bgr).unwrap() {
        if bgr.empty() {
            break;
        }
        imgproc::cvt_color_def(&bgr, &mut grey, imgproc::COLOR_BGR2GRAY).unwrap();
        w = grey.cols() as u32;
        h = grey.rows() as u32;
        frames.push(grey.data_bytes().unwrap().to_vec());
    }
    (w, h, fps, frames)
}
