//! Video encoding through OpenCV's `VideoWriter`, for the synthetic generator.
//!
//! Which encoders exist depends on how OpenCV and FFmpeg were built, so the writer probes at
//! run time: [`best_codec`] tries H.264 in MP4 first (what cameras such as the GoPro write),
//! then MPEG-4 part 2 in MP4, then Motion-JPEG in AVI (OpenCV's built-in fallback, always
//! present), and reports which one works.
//!
//! ```no_run
//! use egomap_opencv::writer::{best_codec, VideoWriter};
//! # fn main() -> egomap_opencv::Result<()> {
//! let codec = best_codec()?;
//! let path = format!("clip.{}", codec.extension());
//! let mut w = VideoWriter::create(&path, codec, 64, 36, 25.0)?;
//! w.write_bgr(&vec![128u8; 64 * 36 * 3])?;
//! let frames = w.finish()?;
//! assert_eq!(frames, 1);
//! # Ok(()) }
//! ```
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use opencv::core::{Mat, Size, Vec3b};
use opencv::prelude::*;
use opencv::videoio;

use crate::{Error, Result};

/// A codec and the container it is written in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum Codec {
    /// H.264 (FourCC `avc1`) in MP4, through FFmpeg's encoder (libx264 on Debian).
    H264,
    /// MPEG-4 part 2 (FourCC `mp4v`) in MP4, through FFmpeg's native encoder.
    Mpeg4,
    /// Motion-JPEG (FourCC `MJPG`) in AVI: OpenCV's own encoder, present in every build.
    Mjpeg,
}

impl Codec {
    /// Every codec, in order of preference (closest to real camera footage first).
    pub const PREFERENCE: [Codec; 3] = [Codec::H264, Codec::Mpeg4, Codec::Mjpeg];

    /// The FourCC passed to OpenCV.
    pub fn fourcc_chars(self) -> [char; 4] {
        match self {
            Codec::H264 => ['a', 'v', 'c', '1'],
            Codec::Mpeg4 => ['m', 'p', '4', 'v'],
            Codec::Mjpeg => ['M', 'J', 'P', 'G'],
        }
    }

    /// The file extension of the container ("mp4" or "avi").
    pub fn extension(self) -> &'static str {
        match self {
            Codec::H264 | Codec::Mpeg4 => "mp4",
            Codec::Mjpeg => "avi",
        }
    }

    /// A short name: "h264", "mpeg4" or "mjpeg" (also accepted by [`Codec::from_name`]).
    pub fn name(self) -> &'static str {
        match self {
            Codec::H264 => "h264",
            Codec::Mpeg4 => "mpeg4",
            Codec::Mjpeg => "mjpeg",
        }
    }

    /// The codec called `name` ("h264", "mpeg4"/"mp4v", "mjpeg"/"mjpg"), if any.
    pub fn from_name(name: &str) -> Option<Codec> {
        match name.to_ascii_lowercase().as_str() {
            "h264" | "avc1" | "avc" => Some(Codec::H264),
            "mpeg4" | "mp4v" => Some(Codec::Mpeg4),
            "mjpeg" | "mjpg" => Some(Codec::Mjpeg),
            _ => None,
        }
    }

    fn fourcc(self) -> Result<i32> {
        let [a, b, c, d] = self.fourcc_chars();
        Ok(videoio::VideoWriter::fourcc(a, b, c, d)?)
    }
}

impl std::fmt::Display for Codec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Whether `codec` can really encode here: writes a few tiny frames to a temporary file and
/// reads the file back with OpenCV. Opening alone is not enough: some FFmpeg builds open a
/// writer for a codec they then fail to encode.
pub fn probe(codec: Codec) -> bool {
    probe_inner(codec).unwrap_or(false)
}

fn probe_inner(codec: Codec) -> Result<bool> {
    let dir = std::env::temp_dir();
    let path = dir.join(format!(
        "egomap-codec-probe-{}-{}.{}",
        std::process::id(),
        codec.name(),
        codec.extension()
    ));
    let result = (|| -> Result<bool> {
        let (w, h) = (64, 48);
        let mut writer = match VideoWriter::create(&path, codec, w, h, 25.0) {
            Ok(writer) => writer,
            Err(_) => return Ok(false),
        };
        let mut frame = vec![0u8; (w * h * 3) as usize];
        for i in 0..4u8 {
            frame.iter_mut().enumerate().for_each(|(k, p)| {
                *p = (k as u8).wrapping_mul(7).wrapping_add(i * 40);
            });
            writer.write_bgr(&frame)?;
        }
        writer.finish()?;
        let mut cap = videoio::VideoCapture::from_file(path.as_os_str(), videoio::CAP_ANY)?;
        if !cap.is_opened()? {
            return Ok(false);
        }
        let mut mat = Mat::default();
        Ok(cap.read(&mut mat)? && mat.cols() == w as i32 && mat.rows() == h as i32)
    })();
    // The probe file is scratch: failing to remove it is harmless.
    let _ = std::fs::remove_file(&path);
    result
}

/// The most preferred codec of [`Codec::PREFERENCE`] that works in this OpenCV build,
/// probed once per process.
pub fn best_codec() -> Result<Codec> {
    static BEST: OnceLock<Option<Codec>> = OnceLock::new();
    BEST.get_or_init(|| Codec::PREFERENCE.into_iter().find(|&c| probe(c)))
        .ok_or_else(|| Error::Encode {
            path: std::env::temp_dir(),
            reason: "no video encoder works in this OpenCV build (tried H.264/MP4, MPEG-4/MP4, MJPEG/AVI)"
                .to_string(),
        })
}

/// Writes 8-bit BGR frames of a fixed size to a video file.
#[derive(Debug)]
pub struct VideoWriter {
    writer: videoio::VideoWriter,
    path: PathBuf,
    codec: Codec,
    width: u32,
    height: u32,
    frames: u64,
}

impl VideoWriter {
    /// Opens `path` for writing `width` × `height` frames at `fps` with `codec`. The path's
    /// extension should match [`Codec::extension`] (FFmpeg picks the container from it).
    pub fn create(
        path: impl AsRef<Path>,
        codec: Codec,
        width: u32,
        height: u32,
        fps: f64,
    ) -> Result<Self> {
        let path = path.as_ref().to_path_buf();
        let fail = |reason: String| Error::Encode {
            path: path.clone(),
            reason,
        };
        if width == 0 || height == 0 || width > i32::MAX as u32 || height > i32::MAX as u32 {
            return Err(fail(format!("bad frame size {width}x{height}")));
        }
        if !(fps.is_finite() && fps > 0.0) {
            return Err(fail(format!("bad frame rate {fps}")));
        }
        // FFmpeg for the MP4 codecs, OpenCV's own AVI muxer for MJPEG (it needs no FFmpeg).
        let api = match codec {
            Codec::H264 | Codec::Mpeg4 => videoio::CAP_FFMPEG,
            Codec::Mjpeg => videoio::CAP_OPENCV_MJPEG,
        };
        let writer = videoio::VideoWriter::new_with_backend(
            path.as_os_str(),
            api,
            codec.fourcc()?,
            fps,
            Size::new(width as i32, height as i32),
            true,
        )?;
        if !writer.is_opened()? {
            return Err(fail(format!("OpenCV cannot open a {codec} writer here")));
        }
        Ok(VideoWriter {
            writer,
            path,
            codec,
            width,
            height,
            frames: 0,
        })
    }

    /// Appends one frame: `bgr` holds `width * height * 3` bytes, row-major, B, G, R.
    pub fn write_bgr(&mut self, bgr: &[u8]) -> Result<()> {
        let expected = self.width as usize * self.height as usize * 3;
        if bgr.len() != expected {
            return Err(Error::Encode {
                path: self.path.clone(),
                reason: format!("frame has {} bytes, expected {expected}", bgr.len()),
            });
        }
        let mat =
            Mat::new_rows_cols_with_bytes::<Vec3b>(self.height as i32, self.width as i32, bgr)?;
        self.writer.write(&mat)?;
        self.frames += 1;
        Ok(())
    }

    /// The codec in use.
    pub fn codec(&self) -> Codec {
        self.codec
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Frames written so far.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// Flushes and closes the file; returns the number of frames written.
    pub fn finish(mut self) -> Result<u64> {
        self.writer.release()?;
        Ok(self.frames)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(w: usize, h: usize, t: usize) -> Vec<u8> {
        // Smooth moving gradients: compress well, so decoded frames stay close to the input.
        let mut f = vec![0u8; w * h * 3];
        for y in 0..h {
            for x in 0..w {
                let i = (y * w + x) * 3;
                f[i] = ((x + t * 3) % 256) as u8;
                f[i + 1] = ((y * 2) % 256) as u8;
                f[i + 2] = (((x + y) / 2) % 256) as u8;
            }
        }
        f
    }

    #[test]
    fn best_codec_round_trips_frames() {
        let codec = best_codec().expect("some codec works");
        eprintln!("best codec here: {codec}");
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(format!("t.{}", codec.extension()));
        let (w, h) = (160usize, 96usize);
        let mut wr = VideoWriter::create(&path, codec, w as u32, h as u32, 25.0).unwrap();
        for t in 0..12 {
            wr.write_bgr(&frame(w, h, t)).unwrap();
        }
        assert_eq!(wr.finish().unwrap(), 12);

        let mut cap =
            videoio::VideoCapture::from_file(path.to_str().unwrap(), videoio::CAP_ANY).unwrap();
        assert!(cap.is_opened().unwrap());
        let mut n = 0;
        let mut mat = Mat::default();
        while cap.read(&mut mat).unwrap() {
            assert_eq!((mat.cols() as usize, mat.rows() as usize), (w, h));
            let want = frame(w, h, n);
            let got = mat.data_bytes().unwrap();
            let mse: f64 = want
                .iter()
                .zip(got)
                .map(|(&a, &b)| (a as f64 - b as f64).powi(2))
                .sum::<f64>()
                / want.len() as f64;
            let psnr = 10.0 * (255.0f64 * 255.0 / mse.max(1e-9)).log10();
            assert!(psnr > 28.0, "frame {n}: PSNR {psnr:.1} dB");
            n += 1;
        }
        assert_eq!(n, 12);
    }

    #[test]
    fn wrong_frame_size_is_an_error_naming_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("x.avi");
        let mut wr = VideoWriter::create(&path, Codec::Mjpeg, 32, 32, 25.0).unwrap();
        let err = wr.write_bgr(&[0u8; 10]).unwrap_err();
        assert!(err.to_string().contains("x.avi"), "{err}");
    }

    #[test]
    fn codec_names_round_trip() {
        for c in Codec::PREFERENCE {
            assert_eq!(Codec::from_name(c.name()), Some(c));
        }
        assert_eq!(Codec::from_name("bogus"), None);
    }
}
