//! SURF (Bay, Ess, Tuytelaars and Van Gool 2008) in pure Rust: the Fast-Hessian detector and
//! 64- or 128-d descriptors, with the semantics and defaults of OpenCV's
//! `cv::xfeatures2d::SURF`, and no OpenCV dependency.
//!
//! The input is an 8-bit grey image borrowed as a slice ([`GrayImage`]). The pipeline:
//! an integral image; box-filter approximations of the Hessian determinant for
//! `n_octaves x (n_octave_layers + 2)` filter sizes (9, 15, 21, 27 doubling per octave, with
//! the sampling step doubling too); 3x3x3 non-maximum suppression above
//! `hessian_threshold`; sub-pixel and sub-scale interpolation by a quadratic fit; a dominant
//! orientation from Haar wavelet responses in a sliding 60° window (unless `upright`); and
//! the descriptor from 4x4 subregions of Haar responses, 64-d or 128-d `extended` (sums
//! split by sign), normalised to unit length. Layers, keypoints and descriptors are computed
//! in parallel with rayon.
//!
//! The box filters are not rotation covariant: when the image turns by 15–135°, a large part
//! of the Fast-Hessian keypoints move or vanish (repeatability 0.86 at 0° but 0.42–0.55 on
//! building and graf1). [`Detector::GaussianHessian`], an option, finds the same kind of
//! keypoints (determinant-of-Hessian blobs, same scale range, sizes and response units) from
//! Gaussian derivatives on a pyramid instead, and keeps 0.83–0.86. With it,
//! [`Orientation::Gaussian`] and [`Descriptor::Gaussian`] read the orientation and the
//! descriptor from the pyramid's layers too, at exact rotated positions: the matching score
//! at 15–135° then keeps 0.83–0.87 (building) and 0.94 (graf1) of its 0° value, against
//! 0.26–0.51 for the defaults (docs/surf.md has the measurements and the cost). The default
//! stays Fast-Hessian, OpenCV's keypoints.
//!
//! ```
//! use egomap_surf::{detect_and_describe, GrayImage, SurfParams};
//! # fn main() -> egomap_surf::Result<()> {
//! // A dark square on a light background: its corners are blobs at several scales.
//! let (w, h) = (96, 96);
//! let px: Vec<u8> = (0..w * h)
//!     .map(|k| if (30..66).contains(&(k % w)) && (30..66).contains(&(k / w)) { 40 } else { 220 })
//!     .collect();
//! let img = GrayImage::new(&px, w, h, w)?;
//! let f = detect_and_describe(&img, &SurfParams::default())?;
//! assert!(!f.keypoints.is_empty());
//! assert_eq!(f.dim, 128);
//! assert_eq!(f.descriptors.len(), f.keypoints.len() * 128);
//! let first = &f.descriptors[..128];
//! assert!((first.iter().map(|v| v * v).sum::<f32>() - 1.0).abs() < 1e-3);
//! # Ok(()) }
//! ```
#![deny(missing_docs)]
#![cfg_attr(not(test), warn(clippy::unwrap_used))]

mod describe;
mod error;
mod gauss;
mod hessian;
mod image;
mod integral;
mod params;

use rayon::prelude::*;

pub use error::{Error, Result};
pub use image::GrayImage;
pub use params::{Descriptor, Detector, Orientation, SurfParams};

use describe::{Describer, Source, UPRIGHT_ANGLE};
use gauss::ScaleSpace;
use integral::Integral;

/// A detected interest point, with OpenCV's `cv::KeyPoint` conventions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KeyPoint {
    /// Column of the centre, pixel-centre coordinates (pixel `k` spans `[k - 0.5, k + 0.5]`).
    pub x: f32,
    /// Row of the centre, same convention.
    pub y: f32,
    /// Side of the box filter that found it (9, 15, ... pixels), interpolated and rounded;
    /// the scale is `s = 1.2 * size / 9`. [`Detector::GaussianHessian`] reports its
    /// Gaussian's σ in the same convention, `9 σ / 1.2`, not rounded.
    pub size: f32,
    /// Dominant orientation in degrees `[0, 360)`, in image axes (x right, y down), as
    /// OpenCV reports it; 270 in upright mode.
    pub angle: f32,
    /// Approximated Hessian determinant at the maximum (the detector's score; for
    /// [`Detector::GaussianHessian`] the scale-normalised determinant in the same units).
    pub response: f32,
    /// Octave (0-based) in which it was found: the range of scales (octave `o` of the
    /// Gaussian detectors searches σ = `2.0 · 2^o ..= 3.2 · 2^o`, also on the doubled base,
    /// whose octave `o` samples every `2^(o - 1)` pixels).
    pub octave: i32,
    /// Sign of the Laplacian (trace of the Hessian): 1 for dark blobs on light background,
    /// -1 for light on dark, 0 if zero. Matching only like signs is a cheap speed-up.
    pub laplacian: i8,
}

/// Keypoints and their descriptors.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Features {
    /// The described keypoints, strongest first.
    pub keypoints: Vec<KeyPoint>,
    /// `keypoints.len() * dim` values, row-major, each row of unit L2 length.
    pub descriptors: Vec<f32>,
    /// Descriptor length: 64, or 128 if extended.
    pub dim: usize,
}

impl Features {
    /// Number of keypoints.
    pub fn len(&self) -> usize {
        self.keypoints.len()
    }

    /// `true` if there are none.
    pub fn is_empty(&self) -> bool {
        self.keypoints.is_empty()
    }

    /// Descriptor of keypoint `i`.
    pub fn descriptor(&self, i: usize) -> &[f32] {
        &self.descriptors[i * self.dim..(i + 1) * self.dim]
    }
}

/// Detects keypoints, strongest first, with their orientations (OpenCV's `detect`, which
/// also assigns orientations). Keypoints too close to the border for any orientation
/// sample are dropped, as in OpenCV; then `max_keypoints` is applied.
pub fn detect(img: &GrayImage<'_>, p: &SurfParams) -> Result<Vec<KeyPoint>> {
    img.validate()?;
    p.validate()?;
    let ii = Integral::new(img);
    let (kps, _) = detect_on(img, &ii, p, &Describer::new());
    Ok(kps)
}

/// Detects keypoints and describes them: [`detect`] then [`describe`] sharing one integral
/// image (and one Gaussian pyramid, where one is used).
pub fn detect_and_describe(img: &GrayImage<'_>, p: &SurfParams) -> Result<Features> {
    img.validate()?;
    p.validate()?;
    let ii = Integral::new(img);
    let d = Describer::new();
    let (kps, ss) = detect_on(img, &ii, p, &d);
    let src = Source {
        ii: &ii,
        ss: ss.as_ref(),
    };
    Ok(describe_on(src, kps, p, &d))
}

/// Describes the given keypoints. As OpenCV's `compute`, the orientation is recomputed
/// (unless `upright`, where it is 270°), so the returned keypoints carry the angle used.
/// Keypoints with a non-finite position or a non-positive size, and keypoints for which no
/// orientation sample fits inside the image, are dropped: [`Features::keypoints`] lists the
/// survivors in input order. `max_keypoints` is not applied here.
pub fn describe(img: &GrayImage<'_>, kps: &[KeyPoint], p: &SurfParams) -> Result<Features> {
    img.validate()?;
    p.validate()?;
    let ii = Integral::new(img);
    let d = Describer::new();
    let ss = p.uses_scale_space().then(|| gauss::scale_space(img, p));
    let src = Source {
        ii: &ii,
        ss: ss.as_ref(),
    };
    let usable = kps
        .iter()
        .filter(|k| k.x.is_finite() && k.y.is_finite() && k.size.is_finite() && k.size > 0.0);
    let oriented = orient(src, usable.copied().collect(), p, &d);
    Ok(describe_on(src, oriented, p, &d))
}

/// Keypoints with orientations, and the Gaussian pyramid's layers if the orientation or
/// the descriptor reads them (the Gaussian detector's own, or built for the purpose).
fn detect_on(
    img: &GrayImage<'_>,
    ii: &Integral,
    p: &SurfParams,
    d: &Describer,
) -> (Vec<KeyPoint>, Option<ScaleSpace>) {
    let keep = p.uses_scale_space();
    let (kps, ss) = match p.detector {
        Detector::FastHessian => (
            hessian::find_keypoints(ii, p),
            keep.then(|| gauss::scale_space(img, p)),
        ),
        Detector::GaussianHessian | Detector::GaussianHessianDoubled => {
            gauss::find_keypoints(img, p, keep)
        }
    };
    let src = Source {
        ii,
        ss: ss.as_ref(),
    };
    let Some(n) = p.max_keypoints else {
        return (orient(src, kps, p, d), ss);
    };
    // Orient only as many of the strongest as needed to keep `n` (a few are dropped at the
    // border; another round covers any shortfall), instead of all of them.
    let mut kept = Vec::with_capacity(n.min(kps.len()));
    let mut rest = kps.as_slice();
    while kept.len() < n && !rest.is_empty() {
        let want = n - kept.len();
        let take = (want + want / 64 + 4).min(rest.len());
        kept.extend(orient(src, rest[..take].to_vec(), p, d));
        rest = &rest[take..];
    }
    kept.truncate(n);
    (kept, ss)
}

/// Assigns orientations in parallel, dropping keypoints that get none (order kept).
fn orient(src: Source<'_>, kps: Vec<KeyPoint>, p: &SurfParams, d: &Describer) -> Vec<KeyPoint> {
    let (w, h) = (src.ii.width as f32, src.ii.height as f32);
    kps.into_par_iter()
        .with_min_len(16)
        .filter_map(|mut kp| {
            if p.upright {
                // OpenCV keeps upright keypoints unless the wavelet outgrows the image.
                let wav = 2.0 * (2.0 * kp.size * 1.2 / 9.0).round();
                if wav > w + 1.0 || wav > h + 1.0 {
                    return None;
                }
                kp.angle = UPRIGHT_ANGLE;
            } else {
                kp.angle = d.orientation(src, &kp, p.orientation)?;
            }
            Some(kp)
        })
        .collect()
}

fn describe_on(
    src: Source<'_>,
    keypoints: Vec<KeyPoint>,
    p: &SurfParams,
    d: &Describer,
) -> Features {
    let dim = p.descriptor_len();
    let mut descriptors = vec![0.0f32; keypoints.len() * dim];
    descriptors
        .par_chunks_mut(dim)
        .zip(keypoints.par_iter())
        .with_min_len(8)
        .for_each(|(out, kp)| d.describe(src, kp, p.descriptor, out));
    Features {
        keypoints,
        descriptors,
        dim,
    }
}
