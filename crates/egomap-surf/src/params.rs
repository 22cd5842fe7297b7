//! SURF parameters, with OpenCV's `xfeatures2d::SURF::create` defaults.

use crate::{Error, Result};

/// Wavelet (box filter) size of the first layer of the first octave (OpenCV `SURF_HAAR_SIZE0`).
pub(crate) const HAAR_SIZE0: usize = 9;
/// Filter size increment between layers of octave 0 (OpenCV `SURF_HAAR_SIZE_INC`).
pub(crate) const HAAR_SIZE_INC: usize = 6;
/// Largest box-filter side the 32-bit integral image can sum without overflow
/// (255 × 2900² < 2³¹).
pub(crate) const MAX_FILTER_SIZE: usize = 2900;

/// How the dominant orientation is measured (both use SURF's disc of radius 6s, Gaussian
/// weights of sigma 2.5s and the largest vector sum in a 60° window).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum Orientation {
    /// OpenCV's `xfeatures2d::SURF`: Haar wavelets of side 4s at grid points s apart, the
    /// window slid in 5° steps (the wavelets at sub-pixel positions, where OpenCV rounds them
    /// to whole pixels; angles agree with OpenCV's to about 0.5°, median).
    Haar,
    /// A deviation from OpenCV for rotation invariance (the default): Scharr-weighted
    /// gradients (3, 10, 3) of 3x3 box means of side 1.5s at points s/2 apart, the window
    /// slid in 1° steps. A box Haar wavelet bends edge directions towards the image axes, so
    /// the Haar angle of a keypoint moves by several degrees when the image turns (median
    /// 4.7° at 45° on building.jpg, against 1.2° for this one); see docs/surf.md. Keypoint
    /// positions, sizes and responses do not change, only the angles, and so the
    /// descriptors.
    #[default]
    Isotropic,
    /// A further deviation for rotation invariance (an option): the same disc, Gaussian
    /// weights, `s / 2` lattice and 1° window steps as [`Orientation::Isotropic`], but the
    /// gradients are central differences of the Gaussian pyramid's layer nearest `1.5s`
    /// (interpolated bilinearly at the exact sample positions) instead of box means from the
    /// integral image (mixed between the two layers whose blur brackets 1.5s), and the hard
    /// window's direction is refined by mean shift with a smooth cos² window of ±60°, which
    /// does not jump when a gradient crosses the window's edge. A Gaussian derivative has
    /// no preferred axis at all, so the angle follows a turned image more closely: the 90th
    /// percentile of the angle error at 15–60° on building.jpg is 1.7–2.0° against 4.2–5.1°
    /// (docs/surf.md, "The Gaussian orientation and descriptor in Rust"). The layers are those of
    /// [`Detector::GaussianHessian`]'s pyramid, built for the purpose with the other
    /// detector.
    Gaussian,
}

/// Which descriptor is computed from the oriented window (both 64 or 128-d, `extended`
/// splitting the sums by sign in the same way).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum Descriptor {
    /// SURF's (Bay et al. 2008, as OpenCV): a 20s window, 4x4 disjoint subregions of 5x5
    /// gradient samples, one Gaussian (sigma 3.3s) over the window.
    #[default]
    Surf,
    /// M-SURF (Agrawal, Konolige and Blas 2008, as OpenSURF): a 24s window, 4x4 subregions
    /// of 9x9 samples overlapping their neighbours by 4, each Gaussian-weighted (sigma 2.5s)
    /// about its own centre, and the subregions weighted by a Gaussian (sigma 1.5
    /// subregions) about the keypoint. Smoother under small shifts and viewpoint change;
    /// about 1.5x the descriptor's cost. See docs/surf.md for the measured difference.
    MSurf,
    /// A deviation for rotation invariance (an option): SURF's 20s window of 4x4
    /// subregions of 5x5 samples `s` apart with the 3.3s Gaussian weights and the same sums,
    /// but each sample is the gradient of the Gaussian pyramid's layer nearest `s` (the
    /// detection scale), interpolated at the sample's rotated position and rotated into the
    /// keypoint's frame, instead of differences of axis-aligned box means. Use it with
    /// [`Orientation::Gaussian`]: alone it gains nothing (docs/surf.md); together, on the
    /// Gaussian detector's keypoints, the matching score at 15–135° keeps 0.83–0.87 of its
    /// 0° value on building.jpg and 0.94 on graf1, about SIFT's, at 0.10–0.14 above SIFT's
    /// score.
    Gaussian,
}

/// Which detector finds the keypoints (both give OpenCV-style [`KeyPoint`](crate::KeyPoint)s
/// that the orientation and the descriptor use unchanged).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum Detector {
    /// SURF's Fast-Hessian (the default): box-filter approximations of `Dxx`, `Dyy`, `Dxy`
    /// from the integral image, filter sizes 9, 15, 21, 27, 33 doubling per octave, exactly
    /// OpenCV's keypoints. The box filters are not rotation covariant: repeatability falls
    /// from 0.86–0.87 at 0° to 0.42–0.55 at 15–135° on building and graf1 (docs/surf.md).
    #[default]
    FastHessian,
    /// A deviation from SURF for rotation invariance: the scale-normalised determinant of
    /// the Hessian from Gaussian derivatives (Lindeberg 1998) on a Gaussian pyramid (each
    /// octave blurred in `n_octave_layers + 2` steps from σ = 1.6, then halved; central
    /// differences of the blurred image), with the same 3x3x3 maxima above
    /// `hessian_threshold` and quadratic interpolation. Responses are scaled to
    /// Fast-Hessian's units (`(6.25 σ²)² det`), sizes to its convention (`size = 9 σ / 1.2`,
    /// not rounded); with the defaults it searches σ = 2.0–25.6, about Fast-Hessian's
    /// 2.0–26. The Hessian's finite differences have rotation-covariant errors.
    /// Repeatability 0.83–0.86 at 15–135° against 0.90 at 0° on building and graf1
    /// (docs/surf.md); fewer keypoints at the same threshold (about half), and not OpenCV's;
    /// 1.4x Fast-Hessian's CPU time per frame. With [`Orientation::Gaussian`] and
    /// [`Descriptor::Gaussian`] the matching score at 15–135° keeps 0.83–0.87 (building) and
    /// 0.94 (graf1) of its 0° value, at about 2.5x Fast-Hessian's CPU time.
    GaussianHessian,
    /// [`Detector::GaussianHessian`] on a doubled base image, as SIFT's (Lowe 2004, §3.3):
    /// the pyramid is built on the input enlarged 2x (bilinear, OpenCV's `INTER_LINEAR`
    /// pixel-centre mapping; the input's assumed blur 0.5 becomes 1.0 doubled pixels), so
    /// every octave samples its layers twice as finely (octave `o` has a step of `2^(o-1)`
    /// input pixels) while searching the same scales (σ = 2.0–25.6 input pixels with the
    /// defaults), and keypoints come back in input coordinates and sizes with the same
    /// meaning. The Gaussian orientation and descriptor then read the finer layers too.
    /// With [`Orientation::Gaussian`] and [`Descriptor::Gaussian`] the matching score at
    /// 15–135° keeps 0.95–0.99 of its 0° value on natively rotated building.jpg (0.87–0.89
    /// on the plain pyramid), at 4x the kept layers' memory and about 2.5x the all-Gaussian
    /// CPU time (docs/surf.md, "The doubled base").
    GaussianHessianDoubled,
}

/// Parameters of the detector and descriptor.
///
/// Field names and defaults follow OpenCV's `cv::xfeatures2d::SURF::create(hessianThreshold =
/// 100, nOctaves = 4, nOctaveLayers = 3, extended = false, upright = false)`, except
/// `extended`, which defaults to `true` here: the EgoMap paper (SPEC §3) uses 128-d SURF, and
/// `orientation`, which defaults to a more rotation-invariant method than OpenCV's (set
/// [`Orientation::Haar`] for OpenCV's angles).
#[derive(Debug, Clone, PartialEq)]
pub struct SurfParams {
    /// Keep only maxima whose approximated Hessian determinant exceeds this. The determinant is
    /// scaled as in OpenCV (box filters normalised by their area, pixel values 0–255), so the
    /// same threshold gives OpenCV-like keypoint counts ([`Detector::GaussianHessian`] scales
    /// its responses to the same units). Default 100 (OpenCV).
    pub hessian_threshold: f64,
    /// Number of octaves; each doubles the filter sizes and the sampling step. Default 4
    /// (OpenCV, and the original SURF binary).
    pub n_octaves: usize,
    /// Number of layers per octave in which maxima are searched (two more layers per octave
    /// are computed for the 3×3×3 neighbourhood). Default 3 (OpenCV).
    pub n_octave_layers: usize,
    /// `true`: 128-d descriptor (sums split by the sign of the other derivative); `false`:
    /// 64-d. Default `true`: the EgoMap paper's dictionary is 128-d SURF (OpenCV's default is
    /// `false`).
    pub extended: bool,
    /// `true`: skip the orientation assignment and describe every keypoint upright (angle
    /// 270°, as OpenCV reports it). Default `false` (OpenCV): rotation invariant.
    pub upright: bool,
    /// Keep only the strongest N keypoints by response (after the orientation step, which
    /// may drop a few at the image border). Default `None`: keep all (OpenCV has no cap).
    pub max_keypoints: Option<usize>,
    /// How orientations are measured (ignored when `upright`). Default
    /// [`Orientation::Isotropic`], a documented deviation from OpenCV's
    /// [`Orientation::Haar`] that makes descriptors much more rotation invariant.
    pub orientation: Orientation,
    /// The descriptor layout. Default [`Descriptor::Surf`].
    pub descriptor: Descriptor,
    /// The detector. Default [`Detector::FastHessian`] (SURF's and OpenCV's keypoints);
    /// [`Detector::GaussianHessian`] is much more repeatable under rotation,
    /// [`Detector::GaussianHessianDoubled`] the same on a doubled base image.
    pub detector: Detector,
}

impl Default for SurfParams {
    fn default() -> Self {
        Self {
            hessian_threshold: 100.0,
            n_octaves: 4,
            n_octave_layers: 3,
            extended: true,
            upright: false,
            max_keypoints: None,
            orientation: Orientation::Isotropic,
            descriptor: Descriptor::Surf,
            detector: Detector::FastHessian,
        }
    }
}

impl SurfParams {
    /// Checks every field's range.
    pub fn validate(&self) -> Result<()> {
        if !(self.hessian_threshold.is_finite() && self.hessian_threshold >= 0.0) {
            return Err(Error::InvalidParam {
                name: "hessian_threshold",
                value: self.hessian_threshold.to_string(),
                reason: "must be finite and >= 0",
            });
        }
        if self.n_octaves == 0 {
            return Err(Error::InvalidParam {
                name: "n_octaves",
                value: self.n_octaves.to_string(),
                reason: "must be >= 1",
            });
        }
        if self.n_octave_layers == 0 {
            return Err(Error::InvalidParam {
                name: "n_octave_layers",
                value: self.n_octave_layers.to_string(),
                reason: "must be >= 1",
            });
        }
        // Only box filters are bounded by the integral image; the Gaussian pyramid stops at
        // the octave that is too small to search.
        if self.detector == Detector::FastHessian
            && self
                .largest_filter_size()
                .is_none_or(|s| s > MAX_FILTER_SIZE)
        {
            return Err(Error::InvalidParam {
                name: "n_octaves",
                value: format!(
                    "{} (with n_octave_layers {})",
                    self.n_octaves, self.n_octave_layers
                ),
                reason: "the largest box filter must be at most 2900 pixels wide",
            });
        }
        if self.max_keypoints == Some(0) {
            return Err(Error::InvalidParam {
                name: "max_keypoints",
                value: "Some(0)".to_string(),
                reason: "must be None or >= 1",
            });
        }
        Ok(())
    }

    /// `true` if the orientation or the descriptor reads the Gaussian pyramid's layers.
    pub(crate) fn uses_scale_space(&self) -> bool {
        (!self.upright && self.orientation == Orientation::Gaussian)
            || self.descriptor == Descriptor::Gaussian
    }

    /// Descriptor length: 128 if `extended`, else 64.
    pub fn descriptor_len(&self) -> usize {
        if self.extended {
            128
        } else {
            64
        }
    }

    /// Side of the largest box filter, `(9 + 6 (layers + 1)) << (octaves - 1)`, if it fits.
    fn largest_filter_size(&self) -> Option<usize> {
        let base = HAAR_SIZE_INC
            .checked_mul(self.n_octave_layers.checked_add(1)?)?
            .checked_add(HAAR_SIZE0)?;
        let shift = u32::try_from(self.n_octaves - 1).ok()?;
        if shift >= 20 {
            return None;
        }
        base.checked_mul(1usize << shift)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate_and_bad_values_are_named() {
        assert!(SurfParams::default().validate().is_ok());
        // No box-filter bound for the Gaussian pyramids.
        for detector in [Detector::GaussianHessian, Detector::GaussianHessianDoubled] {
            assert!(SurfParams {
                n_octaves: 12,
                detector,
                ..Default::default()
            }
            .validate()
            .is_ok());
        }
        for (p, name) in [
            (
                SurfParams {
                    hessian_threshold: -1.0,
                    ..Default::default()
                },
                "hessian_threshold",
            ),
            (
                SurfParams {
                    hessian_threshold: f64::NAN,
                    ..Default::default()
                },
                "hessian_threshold",
            ),
            (
                SurfParams {
                    n_octaves: 0,
                    ..Default::default()
                },
                "n_octaves",
            ),
            (
                SurfParams {
                    n_octaves: 12,
                    ..Default::default()
                },
                "n_octaves",
            ),
            (
                SurfParams {
                    n_octave_layers: 0,
                    detector: Detector::GaussianHessian,
                    ..Default::default()
                },
                "n_octave_layers",
            ),
            (
                SurfParams {
                    n_octave_layers: 0,
                    ..Default::default()
                },
                "n_octave_layers",
            ),
            (
                SurfParams {
                    max_keypoints: Some(0),
                    ..Default::default()
                },
                "max_keypoints",
            ),
        ] {
            match p.validate() {
                Err(Error::InvalidParam { name: n, .. }) => assert_eq!(n, name),
                other => panic!("{p:?}: expected InvalidParam({name}), got {other:?}"),
            }
        }
    }
}
