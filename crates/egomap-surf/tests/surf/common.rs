//! Test support: real images, synthetic transforms with known geometry, and the evaluation
//! measures (repeatability, matching score) shared with `tools/scripts/surf_compare.py`.

use std::path::PathBuf;

use egomap_surf::{Features, GrayImage, KeyPoint};
use rayon::prelude::*;

/// An owned grey image.
#[derive(Debug, Clone)]
pub struct Img {
    pub px: Vec<u8>,
    pub w: usize,
    pub h: usize,
}

impl Img {
    pub fn view(&self) -> GrayImage<'_> {
        GrayImage::new(&self.px, self.w, self.h, self.w).unwrap()
    }

    fn at(&self, x: usize, y: usize) -> f32 {
        f32::from(self.px[y * self.w + x])
    }

    /// Bilinear sample at pixel-centre coordinates, `None` outside.
    fn bilinear(&self, x: f32, y: f32) -> Option<f32> {
        if x < 0.0 || y < 0.0 || x > (self.w - 1) as f32 || y > (self.h - 1) as f32 {
            return None;
        }
        let (x0, y0) = (x.floor() as usize, y.floor() as usize);
        let (x1, y1) = ((x0 + 1).min(self.w - 1), (y0 + 1).min(self.h - 1));
        let (fx, fy) = (x - x0 as f32, y - y0 as f32);
        let top = self.at(x0, y0) * (1.0 - fx) + self.at(x1, y0) * fx;
        let bot = self.at(x0, y1) * (1.0 - fx) + self.at(x1, y1) * fx;
        Some(top * (1.0 - fy) + bot * fy)
    }
}

/// The data folder: `EGOMAP_DATA`, else the workspace's `data/`.
pub fn data_dir() -> PathBuf {
    egomap_testkit::data_dir()
}

/// Loads `data/<rel>` as grey with OpenCV's BT.601 weights (`cvtColor(BGR2GRAY)`'s fixed
/// point), so numbers compare with the OpenCV-side script.
pub fn load(rel: &str) -> Img {
    let path = data_dir().join(rel);
    assert!(
        path.exists(),
        "{} is missing: run tools/scripts/fetch-data.sh to fetch the test data (or set EGOMAP_DATA)",
        path.display()
    );
    let rgb = image::open(&path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .into_rgb8();
    let (w, h) = (rgb.width() as usize, rgb.height() as usize);
    let px = rgb
        .pixels()
        .map(|p| {
            let [r, g, b] = p.0.map(u32::from);
            ((r * 4899 + g * 9617 + b * 1868 + (1 << 13)) >> 14) as u8
        })
        .collect();
    Img { px, w, h }
}

/// Resizes by area averaging when shrinking (OpenCV's INTER_AREA) and bilinearly when
/// enlarging.
pub fn resize(img: &Img, w: usize, h: usize) -> Img {
    if w >= img.w && h >= img.h {
        let (sx, sy) = (img.w as f32 / w as f32, img.h as f32 / h as f32);
        let mut px = vec![0u8; w * h];
        for y in 0..h {
            for x in 0..w {
                let fx = ((x as f32 + 0.5) * sx - 0.5).clamp(0.0, (img.w - 1) as f32);
                let fy = ((y as f32 + 0.5) * sy - 0.5).clamp(0.0, (img.h - 1) as f32);
                px[y * w + x] = img.bilinear(fx, fy).unwrap_or(0.0).round() as u8;
            }
        }
        return Img { px, w, h };
    }
    // Separable area weights: output pixel i covers source [i * f, (i + 1) * f).
    let weights = |n_in: usize, n_out: usize| -> Vec<Vec<(usize, f32)>> {
        let f = n_in as f64 / n_out as f64;
        (0..n_out)
            .map(|i| {
                let (a, b) = (i as f64 * f, (i + 1) as f64 * f);
                (a.floor() as usize..(b.ceil() as usize).min(n_in))
                    .map(|k| (k, ((b.min(k as f64 + 1.0) - a.max(k as f64)) / f) as f32))
                    .filter(|&(_, wt)| wt > 0.0)
                    .collect()
            })
            .collect()
    };
    let (wx, wy) = (weights(img.w, w), weights(img.h, h));
    let mut tmp = vec![0.0f32; w * img.h];
    for y in 0..img.h {
        for (x, ws) in wx.iter().enumerate() {
            tmp[y * w + x] = ws.iter().map(|&(k, wt)| wt * img.at(k, y)).sum();
        }
    }
    let mut px = vec![0u8; w * h];
    for (y, ws) in wy.iter().enumerate() {
        for x in 0..w {
            let v: f32 = ws.iter().map(|&(k, wt)| wt * tmp[k * w + x]).sum();
            px[y * w + x] = v.round().clamp(0.0, 255.0) as u8;
        }
    }
    Img { px, w, h }
}

/// A 3x3 homography mapping image-1 pixel-centre coordinates to image 2's.
pub type Homography = [[f64; 3]; 3];

pub fn apply(h: &Homography, x: f64, y: f64) -> (f64, f64) {
    let w = h[2][0] * x + h[2][1] * y + h[2][2];
    (
        (h[0][0] * x + h[0][1] * y + h[0][2]) / w,
        (h[1][0] * x + h[1][1] * y + h[1][2]) / w,
    )
}

pub fn invert(h: &Homography) -> Homography {
    let m = h;
    let det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
        - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
    let c =
        |r0: usize, c0: usize, r1: usize, c1: usize| m[r0][c0] * m[r1][c1] - m[r0][c1] * m[r1][c0];
    [
        [
            c(1, 1, 2, 2) / det,
            -c(0, 1, 2, 2) / det,
            c(0, 1, 1, 2) / det,
        ],
        [
            -c(1, 0, 2, 2) / det,
            c(0, 0, 2, 2) / det,
            -c(0, 0, 1, 2) / det,
        ],
        [
            c(1, 0, 2, 1) / det,
            -c(0, 0, 2, 1) / det,
            c(0, 0, 1, 1) / det,
        ],
    ]
}

/// Local linear scale of `h` at a point: `sqrt(|det J|)`.
pub fn local_scale(h: &Homography, x: f64, y: f64) -> f64 {
    let e = 0.5;
    let (ax, ay) = apply(h, x + e, y);
    let (bx, by) = apply(h, x - e, y);
    let (cx, cy) = apply(h, x, y + e);
    let (dx, dy) = apply(h, x, y - e);
    let (j00, j10, j01, j11) = (
        (ax - bx) / (2.0 * e),
        (ay - by) / (2.0 * e),
        (cx - dx) / (2.0 * e),
        (cy - dy) / (2.0 * e),
    );
    (j00 * j11 - j01 * j10).abs().sqrt()
}

/// Reads the 3x3 matrix from an OpenCV FileStorage XML file (`H1to3p.xml`).
pub fn load_homography(rel: &str) -> Homography {
    let path = data_dir().join(rel);
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| {
        panic!(
            "{}: {e}; run tools/scripts/fetch-data.sh to fetch the test data",
            path.display()
        )
    });
    let body = text
        .split("<data>")
        .nth(1)
        .and_then(|s| s.split("</data>").next())
        .expect("no <data> in homography file");
    let v: Vec<f64> = body
        .split_whitespace()
        .map(|t| t.parse().unwrap())
        .collect();
    assert_eq!(v.len(), 9, "{}: expected 9 numbers", path.display());
    [[v[0], v[1], v[2]], [v[3], v[4], v[5]], [v[6], v[7], v[8]]]
}

/// Rotates by `deg` (counter-clockwise as seen on screen) about the centre, on a canvas of
/// the same size, bilinear; pixels from outside are 0. Returns the image and the map from
/// source to result.
pub fn rotate(img: &Img, deg: f64) -> (Img, Homography) {
    let (cx, cy) = ((img.w as f64 - 1.0) / 2.0, (img.h as f64 - 1.0) / 2.0);
    let (s, c) = (-deg.to_radians()).sin_cos();
    // y is down, so a screen-counter-clockwise rotation is a negative angle in image axes.
    let h: Homography = [
        [c, -s, cx - c * cx + s * cy],
        [s, c, cy - s * cx - c * cy],
        [0.0, 0.0, 1.0],
    ];
    (warp(img, &h, img.w, img.h), h)
}

/// Sub-pixel shift of the 0° reference in the rotation tests: bilinear interpolation at
/// phase `t` blurs by a variance `t (1 - t)` per axis, which a rotation's phases (uniform over
/// [0, 1)) average to 1/6; this `t` gives exactly 1/6. So the 0° pair goes through the same
/// resampling, on average, as the rotated pairs, instead of comparing an image with itself.
/// Same value as `SHIFT` in `tools/scripts/surf_compare.py`.
pub const SHIFT: f64 = 0.211_324_865_405_187_1;

/// Translates by `(t, t)` pixels, bilinear, same canvas (the rotation tests' 0° case).
pub fn shift(img: &Img, t: f64) -> (Img, Homography) {
    let h: Homography = [[1.0, 0.0, t], [0.0, 1.0, t], [0.0, 0.0, 1.0]];
    (warp(img, &h, img.w, img.h), h)
}

/// Scales by `f` about the origin corner (pixel-centre convention); canvas scaled too.
pub fn scale(img: &Img, f: f64) -> (Img, Homography) {
    let (w, h) = (
        (img.w as f64 * f).round() as usize,
        (img.h as f64 * f).round() as usize,
    );
    let out = resize(img, w, h);
    let (fx, fy) = (w as f64 / img.w as f64, h as f64 / img.h as f64);
    (
        out,
        [
            [fx, 0.0, 0.5 * fx - 0.5],
            [0.0, fy, 0.5 * fy - 0.5],
            [0.0, 0.0, 1.0],
        ],
    )
}

/// `dst(p) = src(h⁻¹ p)`, bilinear, 0 outside.
pub fn warp(img: &Img, h: &Homography, w: usize, hh: usize) -> Img {
    let inv = invert(h);
    let px = (0..w * hh)
        .into_par_iter()
        .map(|k| {
            let (x, y) = apply(&inv, (k % w) as f64, (k / w) as f64);
            img.bilinear(x as f32, y as f32)
                .map_or(0, |v| v.round() as u8)
        })
        .collect();
    Img { px, w, h: hh }
}

/// Gaussian blur with `sigma` (separable, kernel radius 3 sigma, replicated border).
pub fn blur(img: &Img, sigma: f32) -> Img {
    let r = (3.0 * sigma).ceil() as isize;
    let k: Vec<f32> = (-r..=r)
        .map(|i| (-(i * i) as f32 / (2.0 * sigma * sigma)).exp())
        .collect();
    let ks: f32 = k.iter().sum();
    let pass = |src: &[f32], w: usize, h: usize, horizontal: bool| -> Vec<f32> {
        let mut out = vec![0.0f32; w * h];
        for y in 0..h {
            for x in 0..w {
                let mut acc = 0.0;
                for (t, kv) in k.iter().enumerate() {
                    let o = t as isize - r;
                    let (xx, yy) = if horizontal {
                        ((x as isize + o).clamp(0, w as isize - 1) as usize, y)
                    } else {
                        (x, (y as isize + o).clamp(0, h as isize - 1) as usize)
                    };
                    acc += kv * src[yy * w + xx];
                }
                out[y * w + x] = acc / ks;
            }
        }
        out
    };
    let f: Vec<f32> = img.px.iter().map(|&v| f32::from(v)).collect();
    let a = pass(&f, img.w, img.h, true);
    let b = pass(&a, img.w, img.h, false);
    Img {
        px: b
            .iter()
            .map(|v| v.round().clamp(0.0, 255.0) as u8)
            .collect(),
        w: img.w,
        h: img.h,
    }
}

/// Adds Gaussian noise of standard deviation `sigma` grey levels (seeded, reproducible).
pub fn noise(img: &Img, sigma: f32, seed: u64) -> Img {
    let mut state = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let mut uniform = move || {
        // xorshift64*: plenty for test noise.
        state ^= state >> 12;
        state ^= state << 25;
        state ^= state >> 27;
        ((state.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    };
    let px = img
        .px
        .iter()
        .map(|&v| {
            let g = (-2.0 * uniform().ln()).sqrt() * (std::f64::consts::TAU * uniform()).cos();
            (f64::from(v) + f64::from(sigma) * g)
                .round()
                .clamp(0.0, 255.0) as u8
        })
        .collect();
    Img {
        px,
        w: img.w,
        h: img.h,
    }
}

/// Which image-1 points take part: inside image 1, mapped inside image 2 at least `border`
/// pixels from its edge, and (if given) within the disc `(cx, cy, r)` of image 1.
#[derive(Debug, Clone, Copy)]
pub struct Region {
    pub w1: usize,
    pub h1: usize,
    pub w2: usize,
    pub h2: usize,
    pub disc: Option<(f64, f64, f64)>,
}

impl Region {
    pub fn contains(&self, h: &Homography, x: f64, y: f64) -> bool {
        let inside = |x: f64, y: f64, w: usize, hh: usize| {
            x >= 0.0 && y >= 0.0 && x <= (w - 1) as f64 && y <= (hh - 1) as f64
        };
        let (x2, y2) = apply(h, x, y);
        inside(x, y, self.w1, self.h1)
            && inside(x2, y2, self.w2, self.h2)
            && self
                .disc
                .is_none_or(|(cx, cy, r)| (x - cx).hypot(y - cy) <= r)
    }
}

/// The measures of one image pair.
#[derive(Debug, Clone, Copy)]
pub struct Scores {
    /// Keypoints of each image in the common region.
    pub n1: usize,
    pub n2: usize,
    /// Fraction of min(n1, n2) with a mutual nearest keypoint within `EPS` pixels and a
    /// size ratio within [1/1.5, 1.5].
    pub repeatability: f64,
    /// Ratio-test (0.8) nearest-neighbour matches.
    pub matches: usize,
    /// Of which within `EPS` pixels of the true position.
    pub correct: usize,
    /// correct / min(n1, n2).
    pub matching_score: f64,
}

/// Position tolerance in pixels of the coarser of the two images.
pub const EPS: f64 = 3.0;
/// Nearest-neighbour ratio test threshold (Lowe 2004).
pub const RATIO: f32 = 0.8;

/// Position error of a correspondence, in pixels of the coarser image.
fn error(h: &Homography, a: &KeyPoint, b: &KeyPoint) -> f64 {
    let (x, y) = apply(h, f64::from(a.x), f64::from(a.y));
    let e = (x - f64::from(b.x)).hypot(y - f64::from(b.y));
    e / local_scale(h, f64::from(a.x), f64::from(a.y)).max(1.0)
}

pub fn evaluate(f1: &Features, f2: &Features, h: &Homography, region: &Region) -> Scores {
    let inv = invert(h);
    let keep1: Vec<usize> = (0..f1.len())
        .filter(|&i| {
            region.contains(
                h,
                f64::from(f1.keypoints[i].x),
                f64::from(f1.keypoints[i].y),
            )
        })
        .collect();
    let keep2: Vec<usize> = (0..f2.len())
        .filter(|&j| {
            let (x, y) = apply(
                &inv,
                f64::from(f2.keypoints[j].x),
                f64::from(f2.keypoints[j].y),
            );
            region.contains(h, x, y)
        })
        .collect();
    let (n1, n2) = (keep1.len(), keep2.len());
    let denom = n1.min(n2).max(1) as f64;

    // Repeatability: mutual nearest neighbours in position, within EPS and size ratio 1.5.
    let geo_nn = |from: &[usize],
                  fa: &Features,
                  to: &[usize],
                  fb: &Features,
                  hab: &Homography|
     -> Vec<Option<usize>> {
        from.par_iter()
            .map(|&i| {
                to.iter()
                    .map(|&j| (j, error(hab, &fa.keypoints[i], &fb.keypoints[j])))
                    .min_by(|a, b| a.1.total_cmp(&b.1))
                    .map(|(j, _)| j)
            })
            .collect()
    };
    let nn12 = geo_nn(&keep1, f1, &keep2, f2, h);
    let nn21 = geo_nn(&keep2, f2, &keep1, f1, &inv);
    let pos2: std::collections::HashMap<usize, usize> =
        keep2.iter().enumerate().map(|(k, &j)| (j, k)).collect();
    let mut repeated = 0usize;
    for (a, &i) in keep1.iter().enumerate() {
        let Some(j) = nn12[a] else { continue };
        if nn21[pos2[&j]] != Some(i) {
            continue;
        }
        let (k1, k2) = (&f1.keypoints[i], &f2.keypoints[j]);
        let expected = f64::from(k1.size) * local_scale(h, f64::from(k1.x), f64::from(k1.y));
        let ratio = f64::from(k2.size) / expected;
        if error(h, k1, k2) < EPS && (1.0 / 1.5..=1.5).contains(&ratio) {
            repeated += 1;
        }
    }

    // Matching: nearest neighbour in descriptor space with the ratio test.
    let d2: Vec<&[f32]> = keep2.iter().map(|&j| f2.descriptor(j)).collect();
    let results: Vec<Option<(usize, bool)>> = keep1
        .par_iter()
        .map(|&i| {
            let q = f1.descriptor(i);
            let (mut best, mut second, mut arg) = (f32::INFINITY, f32::INFINITY, usize::MAX);
            for (k, d) in d2.iter().enumerate() {
                let dist: f32 = q.iter().zip(d.iter()).map(|(a, b)| (a - b) * (a - b)).sum();
                if dist < best {
                    second = best;
                    best = dist;
                    arg = k;
                } else if dist < second {
                    second = dist;
                }
            }
            // Squared distances: compare against the squared ratio.
            (arg != usize::MAX && best < RATIO * RATIO * second).then(|| {
                let j = keep2[arg];
                (j, error(h, &f1.keypoints[i], &f2.keypoints[j]) < EPS)
            })
        })
        .collect();
    let matches = results.iter().flatten().count();
    let correct = results.iter().flatten().filter(|(_, ok)| *ok).count();
    Scores {
        n1,
        n2,
        repeatability: (repeated as f64 / denom).min(1.0),
        matches,
        correct,
        matching_score: correct as f64 / denom,
    }
}
