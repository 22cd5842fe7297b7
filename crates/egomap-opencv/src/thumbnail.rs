//! Small JPEG thumbnails of grey frames, for the keyframes a report shows.
//!
//! ```
//! use egomap_opencv::images::GrayView;
//! use egomap_opencv::thumbnail::jpeg_thumbnail;
//! # fn main() -> egomap_opencv::Result<()> {
//! let pixels: Vec<u8> = (0..640 * 360).map(|i| (i % 251) as u8).collect();
//! let view = GrayView { data: &pixels, width: 640, height: 360, stride: 640 };
//! let t = jpeg_thumbnail(view, 160, 80)?;
//! assert_eq!((t.width, t.height), (160, 90));
//! assert_eq!(&t.jpeg[..2], &[0xFF, 0xD8]); // a JPEG's start-of-image marker
//! # Ok(()) }
//! ```
use opencv::core::{Mat, Size, Vector};
use opencv::imgcodecs;
use opencv::imgproc;
use opencv::prelude::*;

use crate::images::GrayView;
use crate::{Error, Result};

/// A JPEG-encoded thumbnail and its size.
#[derive(Clone, PartialEq, Eq)]
pub struct Thumbnail {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// The JPEG file's bytes.
    pub jpeg: Vec<u8>,
}

impl std::fmt::Debug for Thumbnail {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Thumbnail")
            .field("width", &self.width)
            .field("height", &self.height)
            .field("jpeg", &format_args!("[{} bytes]", self.jpeg.len()))
            .finish()
    }
}

/// The frame shrunk (area averaging) so that neither side exceeds `max_side` pixels, as a
/// JPEG of `quality` (1–100). A frame that already fits keeps its size.
pub fn jpeg_thumbnail(frame: GrayView<'_>, max_side: u32, quality: u8) -> Result<Thumbnail> {
    if max_side == 0 || !(1..=100).contains(&quality) {
        return Err(Error::InvalidParams(format!(
            "thumbnail of at most {max_side} px at JPEG quality {quality}: need a size above 0 \
             and a quality of 1-100"
        )));
    }
    let (w, h) = crate::images::capped_size(frame.width, frame.height, max_side);
    let src = frame.to_mat()?;
    let small = if (w, h) == (frame.width, frame.height) {
        src
    } else {
        let mut r = Mat::default();
        imgproc::resize(
            &src,
            &mut r,
            Size::new(w as i32, h as i32),
            0.0,
            0.0,
            imgproc::INTER_AREA,
        )?;
        r
    };
    let mut buf = Vector::<u8>::new();
    let params = Vector::<i32>::from_slice(&[imgcodecs::IMWRITE_JPEG_QUALITY, i32::from(quality)]);
    if !imgcodecs::imencode(".jpg", &small, &mut buf, &params)? {
        return Err(Error::FrameSize {
            width: w,
            height: h,
            reason: "OpenCV could not encode it as JPEG".into(),
        });
    }
    Ok(Thumbnail {
        width: w,
        height: h,
        jpeg: buf.to_vec(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thumbnails_fit_the_bound_and_decode_back_to_the_frame() {
        // A left-dark, right-bright frame: the thumbnail must keep that layout.
        let (w, h) = (320u32, 240u32);
        let px: Vec<u8> = (0..w * h)
            .map(|i| if i % w < w / 2 { 20 } else { 230 })
            .collect();
        let view = GrayView {
            data: &px,
            width: w,
            height: h,
            stride: w as usize,
        };
        let t = jpeg_thumbnail(view, 100, 85).unwrap();
        assert_eq!((t.width, t.height), (100, 75));
        let back = imgcodecs::imdecode(
            &Vector::<u8>::from_slice(&t.jpeg),
            imgcodecs::IMREAD_GRAYSCALE,
        )
        .unwrap();
        assert_eq!((back.cols(), back.rows()), (100, 75));
        let left = *back.at_2d::<u8>(37, 10).unwrap();
        let right = *back.at_2d::<u8>(37, 90).unwrap();
        assert!(left < 40 && right > 210, "left {left}, right {right}");
        // A frame smaller than the bound keeps its size.
        let small = jpeg_thumbnail(
            GrayView {
                data: &px,
                width: 32,
                height: 24,
                stride: 32,
            },
            160,
            80,
        )
        .unwrap();
        assert_eq!((small.width, small.height), (32, 24));
        assert!(jpeg_thumbnail(view, 0, 80).is_err());
        assert!(jpeg_thumbnail(view, 160, 0).is_err());
    }
}
