//! OpenCV's SIFT (Lowe 2004; in OpenCV's main `features2d` module since 4.4), the
//! alternative to our SURF: 128-d float descriptors.
//!
//! ```no_run
//! use egomap_opencv::images::read_gray;
//! use egomap_opencv::sift::{sift_detect_and_describe, SiftParams};
//! # fn main() -> egomap_opencv::Result<()> {
//! let img = read_gray("data/photos/opencv/graf1.png", None)?;
//! let params = SiftParams { max_features: 500, ..SiftParams::default() };
//! let f = sift_detect_and_describe(img.view(), &params)?;
//! assert_eq!(f.descriptors.len(), f.keypoints.len() * 128);
//! # Ok(()) }
//! ```
use opencv::core::{KeyPoint, Mat, Vector};
use opencv::features2d::SIFT;
use opencv::prelude::*;

use crate::images::GrayView;
use crate::{Error, Result};

/// Length of a SIFT descriptor.
pub const SIFT_DIM: usize = 128;

/// SIFT parameters, with `cv::SIFT::create`'s meaning.
#[derive(Clone, Debug, PartialEq)]
pub struct SiftParams {
    /// Keep at most this many keypoints, the strongest by response; 0 keeps all. Default 0
    /// (OpenCV's `nfeatures` default).
    pub max_features: usize,
    /// Layers per octave. Default 3 (OpenCV; Lowe's paper).
    pub n_octave_layers: u32,
    /// Contrast threshold (divided by the layer count inside OpenCV). Default 0.04 (OpenCV).
    pub contrast_threshold: f64,
    /// Edge threshold: larger keeps more edge-like features. Default 10 (OpenCV; Lowe).
    pub edge_threshold: f64,
    /// Sigma of the Gaussian at octave 0. Default 1.6 (OpenCV; Lowe).
    pub sigma: f64,
}

impl Default for SiftParams {
    fn default() -> Self {
        SiftParams {
            max_features: 0,
            n_octave_layers: 3,
            contrast_threshold: 0.04,
            edge_threshold: 10.0,
            sigma: 1.6,
        }
    }
}

impl SiftParams {
    /// Checks every field.
    pub fn validate(&self) -> Result<()> {
        let bad = |s: String| Err(Error::InvalidParams(format!("sift: {s}")));
        if self.max_features > i32::MAX as usize {
            return bad(format!("max_features {} is too large", self.max_features));
        }
        if self.n_octave_layers == 0 || self.n_octave_layers > 32 {
            return bad(format!(
                "n_octave_layers {} is not in 1..=32",
                self.n_octave_layers
            ));
        }
        for (name, v) in [
            ("contrast_threshold", self.contrast_threshold),
            ("edge_threshold", self.edge_threshold),
            ("sigma", self.sigma),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(format!("{name} {v} is not a positive number"));
            }
        }
        Ok(())
    }
}

/// A detected keypoint, in pixel coordinates of the input image.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Keypoint {
    /// Column, pixels.
    pub x: f32,
    /// Row, pixels.
    pub y: f32,
    /// Diameter of the meaningful neighbourhood, pixels.
    pub size: f32,
    /// Orientation in degrees, [0, 360).
    pub angle: f32,
    /// Detector response (local contrast).
    pub response: f32,
    /// Octave (OpenCV's packed octave/layer value).
    pub octave: i32,
}

/// Keypoints and their descriptors.
#[derive(Clone, Debug, PartialEq)]
pub struct SiftFeatures {
    /// One per descriptor.
    pub keypoints: Vec<Keypoint>,
    /// `keypoints.len() * dim` values, row-major.
    pub descriptors: Vec<f32>,
    /// Descriptor length, [`SIFT_DIM`].
    pub dim: usize,
}

/// Detects SIFT keypoints in an 8-bit grey image and describes them (128-d).
pub fn sift_detect_and_describe(image: GrayView<'_>, params: &SiftParams) -> Result<SiftFeatures> {
    params.validate()?;
    let mat = image.to_mat()?;
    let mut sift = SIFT::create(
        params.max_features as i32,
        params.n_octave_layers as i32,
        params.contrast_threshold,
        params.edge_threshold,
        params.sigma,
    )?;
    let mut kps: Vector<KeyPoint> = Vector::new();
    let mut desc = Mat::default();
    sift.detect_and_compute(&mat, &opencv::core::no_array(), &mut kps, &mut desc, false)?;
    let n = kps.len();
    if n == 0 {
        return Ok(SiftFeatures {
            keypoints: Vec::new(),
            descriptors: Vec::new(),
            dim: SIFT_DIM,
        });
    }
    if desc.rows() as usize != n || desc.cols() as usize != SIFT_DIM {
        return Err(Error::FrameSize {
            width: image.width,
            height: image.height,
            reason: format!(
                "SIFT returned {}x{} descriptors for {n} keypoints",
                desc.rows(),
                desc.cols()
            ),
        });
    }
    let mut descriptors = Vec::with_capacity(n * SIFT_DIM);
    if desc.is_continuous() {
        descriptors.extend_from_slice(desc.data_typed::<f32>()?);
    } else {
        for r in 0..n as i32 {
            descriptors.extend_from_slice(desc.at_row::<f32>(r)?);
        }
    }
    let keypoints = kps
        .iter()
        .map(|k| {
            let p = k.pt();
            Keypoint {
                x: p.x,
                y: p.y,
                size: k.size(),
                angle: k.angle(),
                response: k.response(),
                octave: k.octave(),
            }
        })
        .collect();
    Ok(SiftFeatures {
        keypoints,
        descriptors,
        dim: SIFT_DIM,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::images::read_gray;
    use std::path::PathBuf;

    fn photo(name: &str) -> PathBuf {
        egomap_testkit::data_file(&format!("photos/opencv/{name}"))
    }

    #[test]
    fn describes_a_real_photo_with_unit_scale_descriptors() {
        let img = read_gray(photo("graf1.png"), None).unwrap();
        let p = SiftParams {
            max_features: 300,
            ..Default::default()
        };
        let f = sift_detect_and_describe(img.view(), &p).unwrap();
        // nfeatures keeps the best 300; ties at the cut may add a few (OpenCV's retainBest).
        assert!(
            (250..=310).contains(&f.keypoints.len()),
            "{}",
            f.keypoints.len()
        );
        assert_eq!(f.descriptors.len(), f.keypoints.len() * SIFT_DIM);
        for (k, d) in f.keypoints.iter().zip(f.descriptors.chunks(SIFT_DIM)) {
            assert!(k.x >= 0.0 && k.x < 800.0 && k.y >= 0.0 && k.y < 640.0);
            // OpenCV's float SIFT descriptors are clipped and scaled to 512 in L2 norm.
            let norm = d.iter().map(|v| v * v).sum::<f32>().sqrt();
            assert!((norm - 512.0).abs() < 6.0, "norm {norm}");
        }
    }

    #[test]
    fn blank_image_has_no_features() {
        let data = vec![128u8; 200 * 100];
        let v = GrayView {
            data: &data,
            width: 200,
            height: 100,
            stride: 200,
        };
        let f = sift_detect_and_describe(v, &SiftParams::default()).unwrap();
        assert!(f.keypoints.is_empty() && f.descriptors.is_empty());
    }

    #[test]
    fn strided_input_equals_packed_input() {
        let img = read_gray(photo("box.png"), None).unwrap();
        let (w, h) = (img.width as usize, img.height as usize);
        let stride = w + 7;
        let mut padded = vec![255u8; stride * h];
        for y in 0..h {
            padded[y * stride..y * stride + w].copy_from_slice(&img.data[y * w..(y + 1) * w]);
        }
        let v = GrayView {
            data: &padded,
            width: img.width,
            height: img.height,
            stride,
        };
        let a = sift_detect_and_describe(img.view(), &SiftParams::default()).unwrap();
        let b = sift_detect_and_describe(v, &SiftParams::default()).unwrap();
        assert!(!a.keypoints.is_empty());
        assert_eq!(a, b);
    }
}
