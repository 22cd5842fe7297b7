//! Descriptor extraction by kind: our SURF (`egomap-surf`, the paper's 128-d extended SURF by
//! default) or OpenCV's SIFT (`egomap-opencv`), behind one call, so that every stage that
//! needs descriptors (vocabulary training, quantisation) picks them from the vocabulary's
//! [`DescriptorKind`] and nothing else.
//!
//! ```no_run
//! use egomap_features::{extract, FeatureParams};
//! use egomap_format::{DescriptorKind, SurfLayout, SurfOrientation};
//! use egomap_opencv::images::read_gray;
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let img = read_gray("data/photos/opencv/graf1.png", Some(640))?;
//! let d = extract(DescriptorKind::PAPER, &FeatureParams::default(), img.view())?;
//! assert_eq!(d.dim, 128);
//! assert_eq!(d.data.len(), d.n * d.dim);
//! # Ok(()) }
//! ```
#![deny(missing_docs)]
#![cfg_attr(not(test), warn(clippy::unwrap_used))]

use egomap_format::{DescriptorKind, SurfDetector, SurfLayout, SurfOrientation};
use egomap_opencv::images::GrayView;
use egomap_opencv::sift::{sift_detect_and_describe, SiftParams};
use egomap_surf::SurfParams;

/// Errors from descriptor extraction.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// SURF failed (invalid parameters or image).
    #[error("SURF: {0}")]
    Surf(#[from] egomap_surf::Error),
    /// OpenCV failed (SIFT, or image conversion).
    #[error(transparent)]
    OpenCv(#[from] egomap_opencv::Error),
    /// A descriptor kind this build does not know how to extract.
    #[error("descriptor kind {0} is not supported by this build")]
    UnsupportedKind(DescriptorKind),
    /// A descriptor kind an earlier build extracted and this one no longer does (the first
    /// Gaussian-Hessian detector): its vocabulary must be trained again.
    #[error(
        "descriptor kind {0} was made by an earlier build's Gaussian-Hessian detector, which \
         this build replaced; train the vocabulary again (egomap vocab train ... --detector \
         gaussian-hessian)"
    )]
    RetiredKind(DescriptorKind),
    /// The extractor returned descriptors of an unexpected shape (a bug, reported not
    /// hidden).
    #[error("{kind}: extractor returned {len} values for {n} descriptors of length {dim}")]
    Shape {
        /// The kind asked for.
        kind: DescriptorKind,
        /// Values returned.
        len: usize,
        /// Descriptors returned.
        n: usize,
        /// Expected descriptor length.
        dim: usize,
    },
}

/// Result with this crate's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

/// Extraction parameters for every kind; [`extract`] uses the part its kind needs.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FeatureParams {
    /// SURF settings. `extended`, `upright`, `orientation`, `descriptor` and `detector` are
    /// taken from the [`DescriptorKind`] and the values here are ignored, so that a
    /// vocabulary's kind always decides. Default
    /// [`SurfParams::default`]: OpenCV's `xfeatures2d::SURF` defaults (hessian threshold 100,
    /// 4 octaves, 3 layers), which is what the authors' code (`stamas02/EgoMap`,
    /// `SURF_create()` with `setExtended(True)`) ran, with every keypoint kept.
    pub surf: SurfParams,
    /// SIFT settings. Default [`SiftParams::default`]: OpenCV's `SIFT::create()` defaults,
    /// as the authors' code used for its "SIFT" option.
    pub sift: SiftParams,
}

impl FeatureParams {
    /// Sets the cap on features per image for every kind (`None`: keep all). SURF and SIFT
    /// both keep the strongest by detector response.
    pub fn with_max_features(mut self, max: Option<usize>) -> Self {
        self.surf.max_keypoints = max;
        self.sift.max_features = max.unwrap_or(0);
        self
    }

    /// Checks the parameters of `kind` (the other kind's are not looked at).
    pub fn validate(&self, kind: DescriptorKind) -> Result<()> {
        match kind {
            DescriptorKind::Surf { .. }
            | DescriptorKind::SurfVariant { .. }
            | DescriptorKind::SurfDetected { .. } => Ok(self.surf_for(kind)?.validate()?),
            DescriptorKind::Sift => Ok(self.sift.validate()?),
            other => Err(Error::UnsupportedKind(other)),
        }
    }

    /// The SURF settings for `kind`: everything the kind records (length, upright,
    /// orientation method, descriptor layout, detector) comes from the kind, the rest from
    /// `self.surf`.
    /// A kind recorded by a newer build with a method this one lacks is
    /// [`Error::UnsupportedKind`].
    fn surf_for(&self, kind: DescriptorKind) -> Result<SurfParams> {
        let mut p = self.surf.clone();
        if let Some((extended, upright, orientation, layout, detector)) = kind.surf_settings() {
            p.extended = extended;
            p.upright = upright;
            p.orientation = match orientation {
                SurfOrientation::Isotropic => egomap_surf::Orientation::Isotropic,
                SurfOrientation::Haar => egomap_surf::Orientation::Haar,
                SurfOrientation::Gaussian => egomap_surf::Orientation::Gaussian,
                _ => return Err(Error::UnsupportedKind(kind)),
            };
            p.descriptor = match layout {
                SurfLayout::Surf => egomap_surf::Descriptor::Surf,
                SurfLayout::MSurf => egomap_surf::Descriptor::MSurf,
                SurfLayout::Gaussian => egomap_surf::Descriptor::Gaussian,
                _ => return Err(Error::UnsupportedKind(kind)),
            };
            p.detector = match detector {
                SurfDetector::FastHessian => egomap_surf::Detector::FastHessian,
                SurfDetector::GaussianHessian => egomap_surf::Detector::GaussianHessian,
                SurfDetector::GaussianHessianDoubled => {
                    egomap_surf::Detector::GaussianHessianDoubled
                }
                SurfDetector::GaussianHessianV1 => return Err(Error::RetiredKind(kind)),
                _ => return Err(Error::UnsupportedKind(kind)),
            };
        }
        Ok(p)
    }
}

/// Descriptors of one image: `n` rows of `dim` values, row-major.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Descriptors {
    /// `n * dim` values.
    pub data: Vec<f32>,
    /// Number of descriptors (keypoints).
    pub n: usize,
    /// Descriptor length (`kind.len()`).
    pub dim: usize,
}

impl Descriptors {
    /// Descriptor `i`.
    pub fn row(&self, i: usize) -> &[f32] {
        &self.data[i * self.dim..(i + 1) * self.dim]
    }
}

/// Detects keypoints in an 8-bit grey image and describes them with `kind`.
///
/// SURF descriptors have unit L2 length; OpenCV's float SIFT descriptors have L2 length 512
/// (its fixed-point scaling). A vocabulary is trained and used with one kind, so the scales
/// never mix.
pub fn extract(
    kind: DescriptorKind,
    params: &FeatureParams,
    image: GrayView<'_>,
) -> Result<Descriptors> {
    let dim = kind.len();
    let (data, n) = match kind {
        DescriptorKind::Surf { .. }
        | DescriptorKind::SurfVariant { .. }
        | DescriptorKind::SurfDetected { .. } => {
            let img = egomap_surf::GrayImage::new(
                image.data,
                image.width as usize,
                image.height as usize,
                image.stride,
            )?;
            let f = egomap_surf::detect_and_describe(&img, &params.surf_for(kind)?)?;
            let n = f.keypoints.len();
            if f.dim != dim {
                return Err(Error::Shape {
                    kind,
                    len: f.descriptors.len(),
                    n,
                    dim,
                });
            }
            (f.descriptors, n)
        }
        DescriptorKind::Sift => {
            let f = sift_detect_and_describe(image, &params.sift)?;
            let n = f.keypoints.len();
            (f.descriptors, n)
        }
        other => return Err(Error::UnsupportedKind(other)),
    };
    if data.len() != n * dim {
        return Err(Error::Shape {
            kind,
            len: data.len(),
            n,
            dim,
        });
    }
    Ok(Descriptors { data, n, dim })
}

#[cfg(test)]
mod tests {
    use super::*;
    use egomap_opencv::images::{read_gray, GrayImage};

    fn photo(name: &str) -> GrayImage {
        let p = egomap_testkit::data_file(&format!("photos/opencv/{name}"));
        read_gray(p, Some(640)).unwrap()
    }

    fn norms(d: &Descriptors) -> Vec<f32> {
        (0..d.n)
            .map(|i| d.row(i).iter().map(|v| v * v).sum::<f32>().sqrt())
            .collect()
    }

    #[test]
    fn every_kind_gives_its_length_on_a_real_photo() {
        let img = photo("graf1.png");
        let p = FeatureParams::default().with_max_features(Some(300));
        for (kind, unit) in [
            (DescriptorKind::PAPER, 1.0),
            (
                DescriptorKind::Surf {
                    extended: false,
                    upright: true,
                },
                1.0,
            ),
            (DescriptorKind::Sift, 512.0),
        ] {
            let d = extract(kind, &p, img.view()).unwrap();
            assert_eq!(d.dim, kind.len(), "{kind}");
            assert!(d.n > 100 && d.n <= 310, "{kind}: {} features", d.n);
            assert_eq!(d.data.len(), d.n * d.dim);
            for n in norms(&d) {
                assert!((n - unit).abs() < 0.02 * unit, "{kind}: norm {n}");
            }
        }
    }

    #[test]
    fn the_kind_overrides_the_surf_params() {
        let img = photo("box.png");
        let mut p = FeatureParams::default();
        p.surf.extended = false;
        p.surf.upright = true;
        let d = extract(DescriptorKind::PAPER, &p, img.view()).unwrap();
        assert_eq!(d.dim, 128);
        let up = extract(
            DescriptorKind::Surf {
                extended: true,
                upright: true,
            },
            &p,
            img.view(),
        )
        .unwrap();
        // Same keypoints, different orientation handling: different descriptors.
        assert_eq!(up.dim, 128);
        assert_ne!(d.data, up.data);
    }

    #[test]
    fn the_kind_chooses_orientation_and_layout() {
        let img = photo("box.png");
        let p = FeatureParams::default();
        let kinds = [
            DescriptorKind::PAPER,
            DescriptorKind::surf(
                true,
                false,
                SurfOrientation::Haar,
                SurfLayout::Surf,
                SurfDetector::FastHessian,
            ),
            DescriptorKind::surf(
                true,
                false,
                SurfOrientation::Isotropic,
                SurfLayout::MSurf,
                SurfDetector::FastHessian,
            ),
            DescriptorKind::surf(
                true,
                false,
                SurfOrientation::Gaussian,
                SurfLayout::Gaussian,
                SurfDetector::FastHessian,
            ),
        ];
        let d: Vec<Descriptors> = kinds
            .iter()
            .map(|&k| extract(k, &p, img.view()).unwrap())
            .collect();
        // Same detector, so the same keypoints; each kind its own descriptors.
        assert!(d.iter().all(|x| x.n == d[0].n && x.dim == 128));
        for i in 0..d.len() {
            for j in 0..i {
                assert_ne!(d[i].data, d[j].data, "{} and {}", kinds[i], kinds[j]);
            }
        }
        // And they are what egomap-surf gives for those settings.
        let haar = SurfParams {
            orientation: egomap_surf::Orientation::Haar,
            ..SurfParams::default()
        };
        let img2 = egomap_surf::GrayImage::new(
            img.view().data,
            img.view().width as usize,
            img.view().height as usize,
            img.view().stride,
        )
        .unwrap();
        let direct = egomap_surf::detect_and_describe(&img2, &haar).unwrap();
        assert_eq!(direct.descriptors, d[1].data);
        let gaussian = SurfParams {
            orientation: egomap_surf::Orientation::Gaussian,
            descriptor: egomap_surf::Descriptor::Gaussian,
            ..SurfParams::default()
        };
        let direct = egomap_surf::detect_and_describe(&img2, &gaussian).unwrap();
        assert_eq!(direct.descriptors, d[3].data);
    }

    fn surf_image(img: &GrayImage) -> egomap_surf::GrayImage<'_> {
        let v = img.view();
        egomap_surf::GrayImage::new(v.data, v.width as usize, v.height as usize, v.stride).unwrap()
    }

    #[test]
    fn the_kind_chooses_the_detector() {
        let img = photo("graf1.png");
        let p = FeatureParams::default();
        let fast = extract(DescriptorKind::PAPER, &p, img.view()).unwrap();
        let gauss_kind = DescriptorKind::surf(
            true,
            false,
            SurfOrientation::Isotropic,
            SurfLayout::Surf,
            SurfDetector::GaussianHessian,
        );
        let gauss = extract(gauss_kind, &p, img.view()).unwrap();
        assert_eq!((fast.dim, gauss.dim), (128, 128));
        // The Gaussian detector finds about half of Fast-Hessian's maxima at the same
        // threshold (docs/surf.md: graf1 at full size 2433 against 4796).
        assert!(gauss.n > 100, "{} Gaussian keypoints", gauss.n);
        assert!(
            (gauss.n as f64) < 0.8 * fast.n as f64,
            "Gaussian {} against Fast-Hessian {}",
            gauss.n,
            fast.n
        );
        for n in norms(&gauss) {
            assert!((n - 1.0).abs() < 0.02, "norm {n}");
        }
        // Exactly what egomap-surf gives with that detector, and the kind decides even when
        // the params ask for the other detector.
        let direct = egomap_surf::detect_and_describe(
            &surf_image(&img),
            &SurfParams {
                detector: egomap_surf::Detector::GaussianHessian,
                ..SurfParams::default()
            },
        )
        .unwrap();
        assert_eq!(direct.descriptors, gauss.data);
        let mut asks_gauss = FeatureParams::default();
        asks_gauss.surf.detector = egomap_surf::Detector::GaussianHessian;
        assert_eq!(
            extract(DescriptorKind::PAPER, &asks_gauss, img.view()).unwrap(),
            fast
        );
        // A vocabulary of the first, retired Gaussian detector is refused, not fed today's
        // keypoints.
        let retired = DescriptorKind::surf(
            true,
            false,
            SurfOrientation::Isotropic,
            SurfLayout::Surf,
            SurfDetector::GaussianHessianV1,
        );
        let err = extract(retired, &p, img.view()).unwrap_err();
        assert!(
            matches!(err, Error::RetiredKind(k) if k == retired),
            "{err}"
        );
        assert!(
            err.to_string().contains("train the vocabulary again"),
            "{err}"
        );
        assert!(p.validate(retired).is_err());
        let mut asks_fast = FeatureParams::default();
        asks_fast.surf.detector = egomap_surf::Detector::FastHessian;
        assert_eq!(extract(gauss_kind, &asks_fast, img.view()).unwrap(), gauss);
        // The doubled-base kind runs egomap-surf's doubled-base detector (other keypoints
        // than the undoubled one's), whatever the params ask for.
        let doubled_kind = DescriptorKind::surf(
            true,
            false,
            SurfOrientation::Gaussian,
            SurfLayout::Gaussian,
            SurfDetector::GaussianHessianDoubled,
        );
        let doubled = extract(doubled_kind, &asks_fast, img.view()).unwrap();
        let all_gaussian = |detector| SurfParams {
            detector,
            orientation: egomap_surf::Orientation::Gaussian,
            descriptor: egomap_surf::Descriptor::Gaussian,
            ..SurfParams::default()
        };
        let direct = egomap_surf::detect_and_describe(
            &surf_image(&img),
            &all_gaussian(egomap_surf::Detector::GaussianHessianDoubled),
        )
        .unwrap();
        assert!(doubled.n > 100, "{} doubled-base keypoints", doubled.n);
        assert_eq!(direct.descriptors, doubled.data);
        let undoubled = egomap_surf::detect_and_describe(
            &surf_image(&img),
            &all_gaussian(egomap_surf::Detector::GaussianHessian),
        )
        .unwrap();
        assert_ne!(undoubled.keypoints, direct.keypoints);
    }

    #[test]
    fn blank_image_gives_no_descriptors_for_both_kinds() {
        let data = vec![90u8; 160 * 120];
        let v = GrayView {
            data: &data,
            width: 160,
            height: 120,
            stride: 160,
        };
        for kind in [DescriptorKind::PAPER, DescriptorKind::Sift] {
            let d = extract(kind, &FeatureParams::default(), v).unwrap();
            assert_eq!((d.n, d.data.len(), d.dim), (0, 0, kind.len()));
        }
    }

    #[test]
    fn bad_input_and_params_are_errors() {
        let data = vec![0u8; 10];
        let v = GrayView {
            data: &data,
            width: 4,
            height: 4,
            stride: 4,
        };
        assert!(extract(DescriptorKind::PAPER, &FeatureParams::default(), v).is_err());
        assert!(extract(DescriptorKind::Sift, &FeatureParams::default(), v).is_err());
        let mut p = FeatureParams::default();
        p.sift.sigma = -1.0;
        assert!(p.validate(DescriptorKind::Sift).is_err());
        assert!(p.validate(DescriptorKind::PAPER).is_ok());
    }
}
