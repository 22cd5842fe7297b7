//! Still images to 8-bit grey, for vocabulary training and tests.
//!
//! ```no_run
//! use egomap_opencv::images::read_gray;
//! # fn main() -> egomap_opencv::Result<()> {
//! // Decode, convert to grey and shrink so that the long side is at most 640 pixels.
//! let img = read_gray("data/photos/opencv/graf1.png", Some(640))?;
//! assert!(img.width.max(img.height) <= 640);
//! assert_eq!(img.data.len(), (img.width * img.height) as usize);
//! # Ok(()) }
//! ```
use std::path::Path;

use opencv::core::{Mat, Size};
use opencv::prelude::*;
use opencv::{imgcodecs, imgproc};

use crate::{Error, Result};

/// An owned 8-bit grey image, rows packed without padding (stride = width).
#[derive(Clone, PartialEq, Eq)]
pub struct GrayImage {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width * height` bytes, row-major.
    pub data: Vec<u8>,
}

impl std::fmt::Debug for GrayImage {
    // Printing megabytes of pixels helps nobody.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GrayImage")
            .field("width", &self.width)
            .field("height", &self.height)
            .field("data", &format_args!("[{} bytes]", self.data.len()))
            .finish()
    }
}

impl GrayImage {
    /// A borrowed view of the image.
    pub fn view(&self) -> GrayView<'_> {
        GrayView {
            data: &self.data,
            width: self.width,
            height: self.height,
            stride: self.width as usize,
        }
    }
}

/// A borrowed 8-bit grey image: `height` rows of `width` pixels, each row starting `stride`
/// bytes after the previous one.
#[derive(Clone, Copy, Debug)]
pub struct GrayView<'a> {
    /// Pixel rows; at least `stride * (height - 1) + width` bytes.
    pub data: &'a [u8],
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Bytes from the start of one row to the start of the next (at least `width`).
    pub stride: usize,
}

impl GrayView<'_> {
    /// Checks that the buffer holds the stated image.
    pub fn check(&self) -> Result<()> {
        let (w, h) = (self.width as usize, self.height as usize);
        let bad = |reason: String| Error::FrameSize {
            width: self.width,
            height: self.height,
            reason,
        };
        if w == 0 || h == 0 {
            return Err(bad("empty image".into()));
        }
        if self.width > i32::MAX as u32 || self.height > i32::MAX as u32 {
            return Err(bad("too large for OpenCV".into()));
        }
        if self.stride < w {
            return Err(bad(format!(
                "stride {} is less than the width",
                self.stride
            )));
        }
        let need = self.stride * (h - 1) + w;
        if self.data.len() < need {
            return Err(bad(format!(
                "buffer has {} bytes, needs {need}",
                self.data.len()
            )));
        }
        Ok(())
    }

    /// The image as an owned OpenCV `Mat` (CV_8UC1). Copies, so that the `Mat` owns its
    /// pixels and no lifetime ties it to the slice.
    pub(crate) fn to_mat(self) -> Result<Mat> {
        self.check()?;
        let (w, h) = (self.width as usize, self.height as usize);
        let mut packed = Vec::with_capacity(w * h);
        for row in 0..h {
            let start = row * self.stride;
            packed.extend_from_slice(&self.data[start..start + w]);
        }
        let m = Mat::new_rows_cols_with_data(self.height as i32, self.width as i32, &packed)?;
        Ok(m.try_clone()?)
    }
}

/// Interpolation for shrinking: area averaging does not alias; for enlarging (fixed output
/// sizes) linear is the usual choice.
fn interpolation(from: (u32, u32), to: (u32, u32)) -> i32 {
    if to.0 <= from.0 && to.1 <= from.1 {
        imgproc::INTER_AREA
    } else {
        imgproc::INTER_LINEAR
    }
}

/// The size of a `width × height` image after capping its long side at `max_side`
/// (unchanged when it already fits). Each side stays at least one pixel.
pub fn capped_size(width: u32, height: u32, max_side: u32) -> (u32, u32) {
    let long = width.max(height);
    if long <= max_side || max_side == 0 {
        return (width, height);
    }
    let scale = max_side as f64 / long as f64;
    let w = ((width as f64 * scale).round() as u32).clamp(1, max_side);
    let h = ((height as f64 * scale).round() as u32).clamp(1, max_side);
    (w, h)
}

/// Converts a decoded `Mat` (grey, BGR or BGRA, 8-bit) to a packed grey buffer of
/// `out` size, resizing when needed.
pub(crate) fn mat_to_gray(src: &Mat, out: (u32, u32)) -> Result<GrayImage> {
    let grey_owned;
    let grey: &Mat = match src.channels() {
        1 => src,
        3 => {
            let mut g = Mat::default();
            imgproc::cvt_color_def(src, &mut g, imgproc::COLOR_BGR2GRAY)?;
            grey_owned = g;
            &grey_owned
        }
        4 => {
            let mut g = Mat::default();
            imgproc::cvt_color_def(src, &mut g, imgproc::COLOR_BGRA2GRAY)?;
            grey_owned = g;
            &grey_owned
        }
        c => {
            return Err(Error::FrameSize {
                width: src.cols().max(0) as u32,
                height: src.rows().max(0) as u32,
                reason: format!("{c} channels; expected 1, 3 or 4"),
            })
        }
    };
    if grey.depth() != opencv::core::CV_8U {
        return Err(Error::FrameSize {
            width: grey.cols().max(0) as u32,
            height: grey.rows().max(0) as u32,
            reason: "not 8-bit".into(),
        });
    }
    let native = (grey.cols() as u32, grey.rows() as u32);
    let resized_owned;
    let fin: &Mat = if native == out {
        grey
    } else {
        let mut r = Mat::default();
        imgproc::resize(
            grey,
            &mut r,
            Size::new(out.0 as i32, out.1 as i32),
            0.0,
            0.0,
            interpolation(native, out),
        )?;
        resized_owned = r;
        &resized_owned
    };
    let (w, h) = (fin.cols() as usize, fin.rows() as usize);
    let mut data = Vec::with_capacity(w * h);
    if fin.is_continuous() {
        data.extend_from_slice(fin.data_bytes()?);
    } else {
        for row in 0..h as i32 {
            data.extend_from_slice(fin.at_row::<u8>(row)?);
        }
    }
    Ok(GrayImage {
        width: w as u32,
        height: h as u32,
        data,
    })
}

/// Decodes the image at `path` (any format OpenCV's imgcodecs reads: JPEG, PNG, PGM/PPM,
/// BMP, TIFF, WebP, ...) to 8-bit grey. With `max_side`, an image whose long side is larger
/// is shrunk (area interpolation, aspect ratio kept) so that the long side equals it.
///
/// Errors: [`Error::Io`] when the file cannot be read (missing, a directory, no
/// permission); [`Error::Decode`] when it is not an image OpenCV can decode. A JPEG that is
/// truncated part-way is decoded as far as libjpeg can and is not an error (OpenCV's own
/// behaviour; libjpeg warns on stderr).
pub fn read_gray(path: impl AsRef<Path>, max_side: Option<u32>) -> Result<GrayImage> {
    let path = path.as_ref();
    // OpenCV's imread says nothing about why it failed; look first so that the common
    // cases get a precise message.
    let meta = std::fs::metadata(path).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })?;
    if meta.is_dir() {
        return Err(Error::Io {
            path: path.to_path_buf(),
            source: std::io::Error::new(std::io::ErrorKind::InvalidInput, "is a directory"),
        });
    }
    // Read the bytes ourselves: permission errors surface as I/O errors, and non-UTF-8
    // paths work.
    let bytes = std::fs::read(path).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })?;
    decode_gray(&bytes, max_side).map_err(|e| match e {
        Error::Decode { reason, .. } => Error::Decode {
            path: path.to_path_buf(),
            reason,
        },
        Error::OpenCv(e) => Error::Decode {
            path: path.to_path_buf(),
            reason: format!("OpenCV: {e}"),
        },
        other => other,
    })
}

/// Decodes an encoded image held in memory (see [`read_gray`]). Errors name no file: the
/// path in an [`Error::Decode`] is empty.
pub fn decode_gray(bytes: &[u8], max_side: Option<u32>) -> Result<GrayImage> {
    if bytes.is_empty() {
        return Err(Error::Decode {
            path: Default::default(),
            reason: "empty file".into(),
        });
    }
    let buf = Mat::from_slice(bytes)?;
    let m = imgcodecs::imdecode(&buf, imgcodecs::IMREAD_GRAYSCALE)?;
    if m.empty() || m.rows() <= 0 || m.cols() <= 0 {
        return Err(Error::Decode {
            path: Default::default(),
            reason: "not an image OpenCV can decode (unknown format or corrupt data)".into(),
        });
    }
    let (w, h) = (m.cols() as u32, m.rows() as u32);
    let out = match max_side {
        Some(cap) => capped_size(w, h, cap),
        None => (w, h),
    };
    mat_to_gray(&m, out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    fn data_dir() -> PathBuf {
        egomap_testkit::data_with(&["photos/opencv/graf1.png"])
    }

    #[test]
    fn capped_size_keeps_aspect_and_caps_long_side() {
        assert_eq!(capped_size(1920, 1080, 640), (640, 360));
        assert_eq!(capped_size(1080, 1920, 640), (360, 640));
        assert_eq!(capped_size(300, 200, 640), (300, 200));
        assert_eq!(capped_size(5000, 1, 100), (100, 1));
    }

    #[test]
    fn reads_png_to_grey_of_the_right_size() {
        let img = read_gray(data_dir().join("photos/opencv/graf1.png"), None).unwrap();
        assert_eq!((img.width, img.height), (800, 640));
        assert_eq!(img.data.len(), 800 * 640);
        // A real photo, not a constant buffer.
        let (lo, hi) = img
            .data
            .iter()
            .fold((255u8, 0u8), |(lo, hi), &v| (lo.min(v), hi.max(v)));
        assert!(hi - lo > 100, "grey range {lo}..{hi}");
    }

    #[test]
    fn cap_shrinks_and_matches_opencv_grey_conversion() {
        let dir = data_dir();
        let full = read_gray(dir.join("photos/opencv/graf1.png"), None).unwrap();
        let small = read_gray(dir.join("photos/opencv/graf1.png"), Some(400)).unwrap();
        assert_eq!((small.width, small.height), (400, 320));
        // Area-averaging by exactly 2: each output pixel is the mean of a 2x2 block.
        let mut max_err = 0i32;
        for y in 0..320usize {
            for x in 0..400usize {
                let s: i32 = [(0, 0), (1, 0), (0, 1), (1, 1)]
                    .iter()
                    .map(|(dx, dy)| full.data[(2 * y + dy) * 800 + 2 * x + dx] as i32)
                    .sum();
                let d = (small.data[y * 400 + x] as i32 - (s + 2) / 4).abs();
                max_err = max_err.max(d);
            }
        }
        assert!(max_err <= 1, "max error {max_err}");
    }

    #[test]
    fn errors_name_the_file() {
        let tmp = tempfile::tempdir().unwrap();
        let missing = tmp.path().join("nope.jpg");
        let e = read_gray(&missing, None).unwrap_err();
        assert!(matches!(e, Error::Io { .. }), "{e}");
        assert!(e.to_string().contains("nope.jpg"), "{e}");

        let text = tmp.path().join("notes.png");
        std::fs::write(&text, b"this is not a PNG at all").unwrap();
        let e = read_gray(&text, None).unwrap_err();
        assert!(matches!(e, Error::Decode { .. }), "{e}");
        assert!(e.to_string().contains("notes.png"), "{e}");

        let empty = tmp.path().join("empty.jpg");
        std::fs::write(&empty, b"").unwrap();
        let e = read_gray(&empty, None).unwrap_err();
        assert!(e.to_string().contains("empty.jpg"), "{e}");

        let e = read_gray(tmp.path(), None).unwrap_err();
        assert!(matches!(e, Error::Io { .. }), "{e}");
    }

    #[test]
    fn view_check_rejects_short_buffers() {
        let data = vec![0u8; 10];
        let v = GrayView {
            data: &data,
            width: 4,
            height: 3,
            stride: 4,
        };
        assert!(v.check().is_err());
        let v = GrayView {
            data: &data,
            width: 4,
            height: 2,
            stride: 6,
        };
        assert!(v.check().is_ok());
        let v = GrayView {
            data: &data,
            width: 4,
            height: 2,
            stride: 3,
        };
        assert!(v.check().is_err());
    }

    #[test]
    fn strided_view_to_mat_drops_padding() {
        // 3x2 image in rows of 5 bytes: padding bytes must not leak into the Mat.
        let data = [1u8, 2, 3, 99, 99, 4, 5, 6];
        let v = GrayView {
            data: &data,
            width: 3,
            height: 2,
            stride: 5,
        };
        let m = v.to_mat().unwrap();
        assert_eq!(m.data_bytes().unwrap(), &[1, 2, 3, 4, 5, 6]);
    }
}
