//! The motion bench's input, shared with the `throughput` example so that both measure the
//! same frames: 100 grey frames of 640 × 360, a zoom with a little pan over a real photo.
//! (A file in a subfolder of `benches/` is not a bench target of its own; both include it
//! with `#[path]`.)

use std::path::{Path, PathBuf};

use opencv::core::{Mat, Point2f, Size};
use opencv::prelude::*;
use opencv::{imgcodecs, imgproc};

/// The data folder: `$EGOMAP_DATA`, else the workspace's `data/`.
pub fn data_dir() -> PathBuf {
    egomap_testkit::data_dir()
}

/// The photo, relative to the data folder.
pub const PHOTO: &str = "photos/lomiri-16.04/Bridge_by_Sander_Klootwijk.jpg";

/// The 100 frames, each `640 * 360` bytes, from [`PHOTO`] under `data_dir`.
pub fn zoom_frames(data_dir: &Path) -> Result<Vec<Vec<u8>>, Box<dyn std::error::Error>> {
    let p = data_dir.join(PHOTO);
    let src = imgcodecs::imread(
        p.to_string_lossy().into_owned(),
        imgcodecs::IMREAD_GRAYSCALE,
    )?;
    if src.empty() {
        return Err(format!("cannot read {}", p.display()).into());
    }
    let c = Point2f::new(src.cols() as f32 / 2.0, src.rows() as f32 / 2.0);
    let mut out = Vec::new();
    for t in 0..100 {
        let t = f64::from(t);
        let mut m = imgproc::get_rotation_matrix_2d(c, 0.0, 0.3 * 1.01f64.powf(t))?;
        *m.at_2d_mut::<f64>(0, 2)? += 320.0 - f64::from(c.x) + 2.0 * t;
        *m.at_2d_mut::<f64>(1, 2)? += 180.0 - f64::from(c.y);
        let mut w = Mat::default();
        imgproc::warp_affine(
            &src,
            &mut w,
            &m,
            Size::new(640, 360),
            imgproc::INTER_LINEAR,
            opencv::core::BORDER_REFLECT,
            opencv::core::Scalar::default(),
        )?;
        out.push(w.data_bytes()?.to_vec());
    }
    Ok(out)
}
