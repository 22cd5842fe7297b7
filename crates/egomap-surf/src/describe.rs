//! Orientation assignment and the 4x4-subregion descriptor.
//!
//! Orientation, [`Orientation::Haar`], follows OpenCV's `SURFInvoker`: Haar wavelets of side
//! `4s` sampled at grid points `s` apart within radius `6s`, weighted by a Gaussian of sigma
//! `2.5s`, and the largest vector sum in a 60° window slid in 5° steps; the wavelets sit at
//! sub-pixel positions here, where OpenCV rounds them to whole pixels. The default,
//! [`Orientation::Isotropic`], keeps the disc, the Gaussian and the 60° window but replaces
//! the Haar wavelet by a Scharr-weighted gradient of box means, sampled twice as densely:
//! a box Haar wavelet bends the direction of an edge towards the nearest axis (by up to 8°
//! at 22.5°), so the angle moves by several degrees when the image rotates, and that, not
//! the descriptor, was what limited rotation invariance (docs/surf.md). The descriptor samples a 21x21 grid
//! of cells of side `s` rotated to that orientation, takes 2x2 differences between
//! neighbouring cells (20x20 gradients, Gaussian-weighted with sigma `3.3s`), and sums them
//! over 4x4 subregions. OpenCV resamples a rotated window pixel by pixel and shrinks it with
//! area interpolation; here each cell's area mean is read from the integral image instead
//! (exact area average of an axis-aligned cell at the rotated position), which costs
//! O(1) per cell whatever the keypoint size. [`Descriptor::MSurf`] uses the same cells on a
//! 25x25 grid, with overlapping Gaussian-weighted subregions (`sums_msurf`).
//!
//! The hot loops have AVX2 builds (`*_avx2`, chosen at run time) that perform the portable
//! code's operations in the same order, so angles and descriptors do not depend on the CPU.

use crate::gauss::{ScaleSpace, Split};
use crate::integral::Integral;
use crate::{Descriptor, KeyPoint, Orientation};

/// Radius of the orientation sampling disc, in units of `s` (OpenCV `ORI_RADIUS`).
const ORI_RADIUS: i32 = 6;
/// Gaussian sigma of the orientation samples, in units of `s` (OpenCV `SURF_ORI_SIGMA`).
const ORI_SIGMA: f32 = 2.5;
/// Sliding window width in degrees (OpenCV `ORI_WIN`, the paper's π/3).
const ORI_WIN: i32 = 60;
/// Window step in degrees (OpenCV `SURF_ORI_SEARCH_INC`).
const ORI_SEARCH_INC: usize = 5;
/// Side of the gradient grid (OpenCV `PATCH_SZ`): 20 cells, 5 per subregion.
const PATCH: usize = 20;
/// Gaussian sigma of the descriptor weights, in cells (OpenCV `SURF_DESC_SIGMA`).
const DESC_SIGMA: f32 = 3.3;
/// Orientation reported for upright keypoints (OpenCV: `360 - 90`).
pub(crate) const UPRIGHT_ANGLE: f32 = 270.0;

/// Isotropic orientation: lattice steps per `s` (samples `s / 2` apart).
const ISO_SUB: i32 = 2;
/// Isotropic orientation: sample disc radius in lattice steps (`6s`, as `ORI_RADIUS`).
const ISO_RADIUS: i32 = ORI_RADIUS * ISO_SUB;
/// Isotropic orientation: samples per side of the disc's bounding square.
const ISO_DIAM: usize = 2 * ISO_RADIUS as usize + 1;
/// Isotropic orientation: side of one of the 3x3 gradient cells in lattice steps (`1.5s`, so
/// the 3x3 cells span `4.5s`, about the Haar wavelet's `4s`), so that every cell corner lies
/// on the lattice and one table interpolation per lattice point serves all samples.
const ISO_CELL: usize = 3;
/// Lattice points per side: the disc's diameter plus one window.
const ISO_SPAN: usize = 2 * ISO_RADIUS as usize + 3 * ISO_CELL + 1;
/// Box sums of one cell, per lattice position.
const ISO_BOXES: usize = ISO_SPAN - ISO_CELL;
/// Scharr's smoothing weights across the derivative (3, 10, 3), the 3x3 weights with the
/// smallest angular error (Scharr 2000).
const SCHARR: [f32; 3] = [3.0, 10.0, 3.0];

/// `atan2(y, x)` in degrees `[0, 360)`, max error about 0.01° (OpenCV's `fastAtan2`
/// polynomial): only used to pick a 1° histogram bin.
#[inline(always)]
fn fast_atan2_deg(y: f32, x: f32) -> f32 {
    const P1: f32 = 0.999_787_9 * 57.295_78;
    const P3: f32 = -0.325_808_4 * 57.295_78;
    const P5: f32 = 0.155_578_65 * 57.295_78;
    const P7: f32 = -0.044_326_556 * 57.295_78;
    let (ax, ay) = (x.abs(), y.abs());
    let poly = |c: f32| {
        let c2 = c * c;
        (((P7 * c2 + P5) * c2 + P3) * c2 + P1) * c
    };
    // Selects rather than branches (the same values), so that a row of samples vectorises.
    let steep = ax < ay;
    let (num, den) = if steep { (ax, ay) } else { (ay, ax) };
    let p = poly(num / (den + f32::MIN_POSITIVE));
    let a = if steep { 90.0 - p } else { p };
    let a = if x < 0.0 { 180.0 - a } else { a };
    if y < 0.0 {
        360.0 - a
    } else {
        a
    }
}

/// The 1° histogram bin of the direction of `(x, y)`: the nearest whole degree (the angle
/// is >= 0), 360 wrapping to 0.
#[inline(always)]
fn degree_bin(y: f32, x: f32) -> usize {
    let b = (fast_atan2_deg(y, x) + 0.5) as usize;
    if b >= 360 {
        b - 360
    } else {
        b
    }
}

/// `getGaussianKernel(n, sigma)`: normalised samples at `i - (n - 1) / 2`.
fn gaussian(n: usize, sigma: f32) -> Vec<f32> {
    let c = (n as f32 - 1.0) / 2.0;
    let g: Vec<f32> = (0..n)
        .map(|i| (-(i as f32 - c).powi(2) / (2.0 * sigma * sigma)).exp())
        .collect();
    let s: f32 = g.iter().sum();
    g.into_iter().map(|v| v / s).collect()
}

/// The direction of the largest vector sum over a 60° window of the 1° histogram `bins`,
/// the window slid in steps of `inc` degrees, in image axes (y down) `[0, 360)`.
#[inline(always)]
fn dominant(bins: &[[f32; 2]; 360], inc: usize) -> f32 {
    // Window at `i` takes angles whose rounded value is within 29° either way (OpenCV:
    // `d < 30 || d > 330`): a circular running sum over the histogram.
    let reach = ORI_WIN / 2 - 1;
    let (mut sx, mut sy) = (0.0f32, 0.0f32);
    for d in -reach..=reach {
        let b = d.rem_euclid(360) as usize;
        sx += bins[b][0];
        sy += bins[b][1];
    }
    let (mut best, mut bx, mut by) = (0.0f32, 0.0f32, 0.0f32);
    for i in 0..360usize {
        if i % inc == 0 {
            let m = sx * sx + sy * sy;
            if m > best {
                (best, bx, by) = (m, sx, sy);
            }
        }
        let leave = (i as i32 - reach).rem_euclid(360) as usize;
        let enter = (i as i32 + reach + 1).rem_euclid(360) as usize;
        sx += bins[enter][0] - bins[leave][0];
        sy += bins[enter][1] - bins[leave][1];
    }
    // Back to image axes (y down), as OpenCV's `fastAtan2(-besty, bestx)`.
    let mut dir = (-by).atan2(bx).to_degrees();
    if dir < 0.0 {
        dir += 360.0;
    }
    if dir >= 360.0 {
        dir -= 360.0;
    }
    dir
}

/// Half-width in degrees of [`smooth_dominant`]'s window (the hard window's 60° width at
/// half its height).
const SMOOTH_REACH: f32 = 60.0;

/// `(cos, sin)` of `3b°` for each 1° bin `b`: `cos²(1.5 (b - c)°) = (1 + cos 3b cos 3c +
/// sin 3b sin 3c) / 2` gives [`smooth_dominant`]'s weights without a cosine per bin.
fn smooth_table() -> [[f32; 2]; 360] {
    std::array::from_fn(|b| {
        let (s, c) = (3.0 * b as f32).to_radians().sin_cos();
        [c, s]
    })
}

/// Refines a dominant direction `start` (degrees, image axes, from [`dominant`]) by mean
/// shift with a smooth window: the direction of the histogram's vector sum weighted by
/// `cos²` of 1.5 times the angle from the current direction (zero beyond ±60°, half at
/// ±30°), repeated until it moves by less than 0.01°. The hard 60° window's direction jumps
/// whenever a strong gradient crosses its edge, which a turned image does; the smooth
/// window moves continuously (on building.jpg turned 15–60°, the 90th percentile of the
/// angle error falls from 3.1–3.5° to 1.6–2.0°, docs/surf.md). Only for
/// [`Orientation::Gaussian`]: changing the other methods would change the features of
/// existing vocabularies.
fn smooth_dominant(bins: &[[f32; 2]; 360], table: &[[f32; 2]; 360], start: f32) -> f32 {
    // `bins` hold the Haar wavelet's signs (y up): the direction in those axes is `-start`.
    let mut theta = (-start).rem_euclid(360.0);
    for _ in 0..20 {
        let (sin3, cos3) = (3.0 * theta).to_radians().sin_cos();
        let (mut sx, mut sy) = (0.0f32, 0.0f32);
        let first = (theta - SMOOTH_REACH).ceil() as i32;
        let last = (theta + SMOOTH_REACH).floor() as i32;
        for b in first..=last {
            let i = b.rem_euclid(360) as usize;
            let w = 0.5 * (1.0 + table[i][0] * cos3 + table[i][1] * sin3);
            sx += w * bins[i][0];
            sy += w * bins[i][1];
        }
        if sx == 0.0 && sy == 0.0 {
            break;
        }
        let next = sy.atan2(sx).to_degrees().rem_euclid(360.0);
        let moved = ((next - theta + 540.0).rem_euclid(360.0) - 180.0).abs();
        theta = next;
        if moved < 0.01 {
            break;
        }
    }
    let dir = (-theta).rem_euclid(360.0);
    // `rem_euclid` can round up to exactly 360 for tiny negative inputs.
    if dir >= 360.0 {
        0.0
    } else {
        dir
    }
}

/// Cells per side of the descriptor grid: 20 gradients need 21 cells.
const CELLS: usize = PATCH + 1;
/// M-SURF: gradients per side of the grid (a window of 24s, Agrawal et al. 2008).
const MS_PATCH: usize = 24;
/// M-SURF: cells per side.
const MS_CELLS: usize = MS_PATCH + 1;
/// M-SURF: gradients per side of a subregion (9, overlapping its neighbours by 4), and the
/// distance between subregion starts (5, as SURF's subregions).
const MS_SUB: usize = 9;
const MS_SUB_STEP: usize = 5;
/// M-SURF: Gaussian sigma of the gradient weights within a subregion, in units of `s`, and
/// of the subregion weights, in subregions (OpenSURF's 2.5 and 1.5).
const MS_SIGMA: f32 = 2.5;
const MS_SUB_SIGMA: f32 = 1.5;

/// The descriptor's grid of `N x N` cells of side `s` centred on the keypoint and rotated
/// to its angle; each cell's value is the image's exact area mean over an axis-aligned box
/// at the cell's rotated centre.
#[derive(Debug, Clone, Copy)]
struct CellGrid {
    x: f32,
    y: f32,
    s: f32,
    sin: f32,
    cos: f32,
    /// Box sides: the cell side, no larger than the image.
    cw: f32,
    ch: f32,
    /// Largest box corner positions (boxes falling off the image are moved back inside,
    /// which approximates OpenCV's replicated border).
    x_max: f32,
    y_max: f32,
    /// Table entry near the keypoint, that table values are taken relative to.
    base: u32,
    inv_area: f64,
}

impl CellGrid {
    fn new(ii: &Integral, kp: &KeyPoint) -> Self {
        let s = kp.size * 1.2 / 9.0;
        let (sin, cos) = kp.angle.to_radians().sin_cos();
        let (w, h) = (ii.width as f32, ii.height as f32);
        let (cw, ch) = (s.min(w), s.min(h));
        Self {
            x: kp.x,
            y: kp.y,
            s,
            sin,
            cos,
            cw,
            ch,
            x_max: w - cw,
            y_max: h - ch,
            // Table values relative to the keypoint's entry stay small (see `box_sum_rel`).
            base: ii.entry_near(kp.x + 0.5, kp.y + 0.5),
            inv_area: 1.0 / f64::from(cw * ch),
        }
    }

    /// Top-left corner of cell `(i, j)`'s box of an `N x N` grid in table coordinates
    /// (pixel k spans [k, k + 1)). Cell column j runs along the dominant direction.
    #[inline(always)]
    fn corner<const N: usize>(&self, i: usize, j: usize) -> (f32, f32) {
        let mid = (N - 1) as f32 / 2.0;
        let v = (i as f32 - mid) * self.s;
        let u = (j as f32 - mid) * self.s;
        let cx = self.x + u * self.cos - v * self.sin;
        let cy = self.y + u * self.sin + v * self.cos;
        let x0 = (cx + 0.5 - self.cw / 2.0).max(0.0).min(self.x_max);
        let y0 = (cy + 0.5 - self.ch / 2.0).max(0.0).min(self.y_max);
        (x0, y0)
    }

    /// The mean of cell `(i, j)`.
    #[inline(always)]
    fn cell<const N: usize>(&self, ii: &Integral, i: usize, j: usize) -> f32 {
        let (x0, y0) = self.corner::<N>(i, j);
        let sum = ii.box_sum_rel(x0, y0, x0 + self.cw, y0 + self.ch, self.base);
        (sum * self.inv_area) as f32
    }

    /// All cell means, one at a time (the portable path and the reference).
    fn cells<const N: usize>(&self, ii: &Integral, out: &mut [[f32; N]; N]) {
        for (i, row) in out.iter_mut().enumerate() {
            for (j, c) in row.iter_mut().enumerate() {
                *c = self.cell::<N>(ii, i, j);
            }
        }
    }

    /// [`Self::cells`] four cells at a time with AVX2: the 16 table entries of each box
    /// are gathered, and the interpolation is done in `f64` lanes. Every operation is the
    /// scalar path's, in the same order (no FMA), so the values are bit-identical (tested).
    /// The scattered table reads were most of the descriptor's cost.
    ///
    /// # Safety
    /// The CPU must support AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn cells_avx2<const N: usize>(&self, ii: &Integral, out: &mut [[f32; N]; N]) {
        use std::arch::x86_64::*;
        // SAFETY: the caller guarantees AVX2; the gathers read inside the table (below).
        // (One block: the intrinsics are unsafe functions before Rust 1.87, the MSRV is
        // 1.85.)
        #[allow(unused_unsafe)]
        unsafe {
            // Gather offsets are i32: fall back on tables too large for them (never for video
            // frames).
            if i32::try_from(ii.data.len()).is_err() {
                return self.cells(ii, out);
            }
            let flat = out.as_flattened_mut();
            let st = ii.stride as i32;
            let ptr = ii.data.as_ptr() as *const i32;
            let (s, mid) = (_mm_set1_ps(self.s), _mm_set1_ps((N - 1) as f32 / 2.0));
            let (sin, cos) = (_mm_set1_ps(self.sin), _mm_set1_ps(self.cos));
            let (kx, ky) = (_mm_set1_ps(self.x), _mm_set1_ps(self.y));
            let (half, zero) = (_mm_set1_ps(0.5), _mm_setzero_ps());
            let (hw, hh) = (_mm_set1_ps(self.cw / 2.0), _mm_set1_ps(self.ch / 2.0));
            let (xmax, ymax) = (_mm_set1_ps(self.x_max), _mm_set1_ps(self.y_max));
            let (cw, ch) = (_mm_set1_ps(self.cw), _mm_set1_ps(self.ch));
            let base = _mm_set1_epi32(self.base as i32);
            let inv_area = _mm256_set1_pd(self.inv_area);
            // `(v as i32).clamp(0, n - 1)` and `f64::from(v - i as f32)`, for v >= 0 (truncation
            // is then `as i32`'s rounding).
            let split = |v: __m128, n: usize| {
                let i = _mm_cvttps_epi32(v);
                let i = _mm_min_epi32(
                    _mm_max_epi32(i, _mm_setzero_si128()),
                    _mm_set1_epi32(n as i32 - 1),
                );
                (i, _mm256_cvtps_pd(_mm_sub_ps(v, _mm_cvtepi32_ps(i))))
            };
            // Table entries at `idx`, relative to `base`, as f64.
            let at = |idx: __m128i| {
                // Every index is `iy * stride + ix` with `iy <= height` and `ix <= width` (the
                // splits clamp to `n - 1`, one more is added), inside the table of
                // `(height + 1) * stride` entries.
                let v = _mm_i32gather_epi32::<4>(ptr, idx);
                _mm256_cvtepi32_pd(_mm_sub_epi32(v, base))
            };
            let one = _mm_set1_epi32(1);
            let stv = _mm_set1_epi32(st);
            let full = flat.len() / 4 * 4;
            for q in (0..full).step_by(4) {
                // Cells q..q + 4 of the row-major grid: (i, j) per lane.
                let (mut is, mut js) = ([0.0f32; 4], [0.0f32; 4]);
                let (mut i, mut j) = (q / N, q % N);
                for l in 0..4 {
                    (is[l], js[l]) = (i as f32, j as f32);
                    j += 1;
                    if j == N {
                        (i, j) = (i + 1, 0);
                    }
                }
                let (iv, jv) = (_mm_loadu_ps(is.as_ptr()), _mm_loadu_ps(js.as_ptr()));
                let u = _mm_mul_ps(_mm_sub_ps(jv, mid), s);
                let v = _mm_mul_ps(_mm_sub_ps(iv, mid), s);
                let cx = _mm_sub_ps(_mm_add_ps(kx, _mm_mul_ps(u, cos)), _mm_mul_ps(v, sin));
                let cy = _mm_add_ps(_mm_add_ps(ky, _mm_mul_ps(u, sin)), _mm_mul_ps(v, cos));
                let x0 = _mm_min_ps(_mm_max_ps(_mm_sub_ps(_mm_add_ps(cx, half), hw), zero), xmax);
                let y0 = _mm_min_ps(_mm_max_ps(_mm_sub_ps(_mm_add_ps(cy, half), hh), zero), ymax);
                let (ix0, fx0) = split(x0, ii.width);
                let (ix1, fx1) = split(_mm_add_ps(x0, cw), ii.width);
                let (iy0, fy0) = split(y0, ii.height);
                let (iy1, fy1) = split(_mm_add_ps(y0, ch), ii.height);
                // As `row_pair`: x interpolation on rows iy and iy + 1, then y.
                let row_pair = |iy: __m128i, fy: __m256d| {
                    let r0 = _mm_mullo_epi32(iy, stv);
                    let mut v = [_mm256_setzero_pd(); 2];
                    for (k, r) in [r0, _mm_add_epi32(r0, stv)].into_iter().enumerate() {
                        let (p0, p1) = (_mm_add_epi32(r, ix0), _mm_add_epi32(r, ix1));
                        let (a0, b0) = (at(p0), at(_mm_add_epi32(p0, one)));
                        let (a1, b1) = (at(p1), at(_mm_add_epi32(p1, one)));
                        let left = _mm256_add_pd(a0, _mm256_mul_pd(fx0, _mm256_sub_pd(b0, a0)));
                        let right = _mm256_add_pd(a1, _mm256_mul_pd(fx1, _mm256_sub_pd(b1, a1)));
                        v[k] = _mm256_sub_pd(right, left);
                    }
                    _mm256_add_pd(v[0], _mm256_mul_pd(fy, _mm256_sub_pd(v[1], v[0])))
                };
                let sum = _mm256_sub_pd(row_pair(iy1, fy1), row_pair(iy0, fy0));
                let mean = _mm256_cvtpd_ps(_mm256_mul_pd(sum, inv_area));
                _mm_storeu_ps(flat[q..q + 4].as_mut_ptr(), mean);
            }
            for (q, c) in flat.iter_mut().enumerate().skip(full) {
                *c = self.cell::<N>(ii, q / N, q % N);
            }
        }
    }
}

/// Blur of the gradients [`Orientation::Gaussian`] reads, in units of `s`: `1.5s`, where
/// the box methods' cells are `1.5s` (isotropic) or `4s` (Haar) wide. Chosen on building.jpg
/// among 0.7, 1.0, 1.5 and 2 (`tools/scripts/surf_probes.py pairs --gauss-orientation`):
/// 1.5 gave the smallest angle errors under rotation.
const GAUSS_ORI_BLUR: f32 = 1.5;
/// Blur of the gradients [`Descriptor::Gaussian`] reads, in units of `s`: the detection
/// scale itself (`tools/scripts/gauss_descriptor_prototype.py --c-desc`).
const GAUSS_DESC_BLUR: f32 = 1.0;

/// What the orientation and the descriptor read: the integral image (the box methods) and,
/// when a Gaussian method is asked for, the pyramid's layers. The callers build the layers
/// whenever [`SurfParams::uses_scale_space`](crate::SurfParams) says so; without them a
/// Gaussian orientation finds none (the keypoint is dropped).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Source<'a> {
    pub(crate) ii: &'a Integral,
    pub(crate) ss: Option<&'a ScaleSpace>,
}

/// Tables shared by all keypoints.
#[derive(Debug)]
pub(crate) struct Describer {
    /// Orientation sample offsets (in units of `s`) and their Gaussian weights.
    ori: Vec<(i32, i32, f32)>,
    /// Isotropic orientation samples, one entry per row `v` of the disc (the row of each
    /// sample window's top-left cell corner, in lattice steps from the lattice origin): the
    /// first and last column `u` in the disc, and the Gaussian weight of every column.
    iso_rows: [(usize, usize, [f32; ISO_DIAM]); ISO_DIAM],
    /// Descriptor weights, `PATCH x PATCH`.
    weights: Vec<f32>,
    /// M-SURF: gradient weights along one axis of a subregion (the 2-D Gaussian is their
    /// product), and the 16 subregion weights.
    ms_weights: [f32; MS_SUB],
    ms_sub_weights: [f32; 16],
    /// [`smooth_table`], for [`Orientation::Gaussian`].
    smooth: [[f32; 2]; 360],
}

impl Describer {
    pub(crate) fn new() -> Self {
        let g = gaussian((2 * ORI_RADIUS + 1) as usize, ORI_SIGMA);
        let mut ori = Vec::new();
        for i in -ORI_RADIUS..=ORI_RADIUS {
            for j in -ORI_RADIUS..=ORI_RADIUS {
                if i * i + j * j <= ORI_RADIUS * ORI_RADIUS {
                    ori.push((
                        i,
                        j,
                        g[(i + ORI_RADIUS) as usize] * g[(j + ORI_RADIUS) as usize],
                    ));
                }
            }
        }
        // Same Gaussian (sigma 2.5s) on the finer grid; normalisation does not matter for the
        // argmax.
        let sigma = ORI_SIGMA * ISO_SUB as f32;
        let iso_rows = std::array::from_fn(|v| {
            let j = v as i32 - ISO_RADIUS;
            let inside = |i: i32| i * i + j * j <= ISO_RADIUS * ISO_RADIUS;
            let first = (-ISO_RADIUS..=ISO_RADIUS).find(|&i| inside(i)).unwrap_or(0);
            let g = std::array::from_fn(|u| {
                let i = u as i32 - ISO_RADIUS;
                (-((i * i + j * j) as f32) / (2.0 * sigma * sigma)).exp()
            });
            (
                (first + ISO_RADIUS) as usize,
                (ISO_RADIUS - first) as usize,
                g,
            )
        });
        let gd = gaussian(PATCH, DESC_SIGMA);
        let weights = (0..PATCH * PATCH)
            .map(|k| gd[k / PATCH] * gd[k % PATCH])
            .collect();
        // M-SURF weights (OpenSURF's unnormalised Gaussians; the final normalisation makes
        // the scale irrelevant). Subregion centres sit on gradient 4 of 9, and 1.5 subregions
        // either side of the keypoint at most.
        let gauss = |d2: f32, sigma: f32| (-d2 / (2.0 * sigma * sigma)).exp();
        let c = (MS_SUB - 1) as f32 / 2.0;
        let ms_weights = std::array::from_fn(|a| {
            let d = a as f32 - c;
            gauss(d * d, MS_SIGMA)
        });
        let ms_sub_weights = std::array::from_fn(|k| {
            let (da, db) = ((k / 4) as f32 - 1.5, (k % 4) as f32 - 1.5);
            gauss(da * da + db * db, MS_SUB_SIGMA)
        });
        Self {
            ori,
            iso_rows,
            weights,
            ms_weights,
            ms_sub_weights,
            smooth: smooth_table(),
        }
    }

    /// Dominant orientation in degrees `[0, 360)`, OpenCV's convention (image axes, y down),
    /// or `None` when the keypoint is too large for the image or no sample fits inside it.
    pub(crate) fn orientation(
        &self,
        src: Source<'_>,
        kp: &KeyPoint,
        m: Orientation,
    ) -> Option<f32> {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: AVX2 support was checked on the line above.
            return unsafe { self.orientation_avx2(src, kp, m) };
        }
        self.orientation_impl(src, kp, m, false)
    }

    /// [`Self::orientation_impl`] compiled for AVX2: wider registers for the lattice and the
    /// samples, the same operations (no FMA contraction), so the same angles.
    ///
    /// # Safety
    /// The CPU must support AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn orientation_avx2(
        &self,
        src: Source<'_>,
        kp: &KeyPoint,
        m: Orientation,
    ) -> Option<f32> {
        self.orientation_impl(src, kp, m, true)
    }

    /// `simd`: use AVX2 gathers for the lattice (only from [`Self::orientation_avx2`]).
    #[inline(always)]
    fn orientation_impl(
        &self,
        src: Source<'_>,
        kp: &KeyPoint,
        m: Orientation,
        simd: bool,
    ) -> Option<f32> {
        match m {
            Orientation::Haar => self.orientation_haar(src.ii, kp),
            Orientation::Isotropic => self.orientation_isotropic(src.ii, kp, simd),
            Orientation::Gaussian => self.orientation_gaussian(src, kp),
        }
    }

    /// [`Orientation::Gaussian`]: the isotropic method's disc, lattice, weights and window
    /// on gradients of the pyramid layer nearest `1.5s`, each interpolated at its sample's
    /// exact position. Samples off the image are left out, as the box methods leave out
    /// windows that do not fit.
    #[inline(always)]
    fn orientation_gaussian(&self, src: Source<'_>, kp: &KeyPoint) -> Option<f32> {
        let s = kp.size * 1.2 / 9.0;
        let (w, h) = (src.ii.width as f32, src.ii.height as f32);
        // Same size bound as the box methods, so all keep the same keypoints.
        let wav = 2.0 * (2.0 * s).round();
        if h + 1.0 < wav || w + 1.0 < wav || wav <= 0.0 {
            return None;
        }
        let g = src.ss?.gradients(GAUSS_ORI_BLUR * s)?;
        let step = s / ISO_SUB as f32;
        // The lattice is axis-aligned: its columns and rows are split into layer pixels once.
        let offset = |k: usize| (k as f32 - ISO_RADIUS as f32) * step;
        let xs: [f32; ISO_DIAM] = std::array::from_fn(|u| kp.x + offset(u));
        let ys: [f32; ISO_DIAM] = std::array::from_fn(|v| kp.y + offset(v));
        let cols: [Split; ISO_DIAM] = std::array::from_fn(|u| g.split_x(xs[u]));
        let inside = |c: f32, n: f32| (0.0..=n - 1.0).contains(&c);
        let mut bins = [[0.0f32; 2]; 360];
        let mut any = false;
        for (v, &(u_first, u_last, ref wv)) in self.iso_rows.iter().enumerate() {
            if !inside(ys[v], h) {
                continue;
            }
            let row = g.split_y(ys[v]);
            for (u, &wu) in wv.iter().enumerate().take(u_last + 1).skip(u_first) {
                if !inside(xs[u], w) {
                    continue;
                }
                any = true;
                let (gx, gy) = g.at_split(cols[u], row);
                // `dominant` takes the Haar wavelet's signs: y up.
                let (vx, vy) = (gx * wu, -gy * wu);
                if vx == 0.0 && vy == 0.0 {
                    continue;
                }
                let bin = &mut bins[degree_bin(vy, vx)];
                bin[0] += vx;
                bin[1] += vy;
            }
        }
        any.then(|| smooth_dominant(&bins, &self.smooth, dominant(&bins, 1)))
    }

    /// [`Orientation::Isotropic`]: Scharr gradients of 1.5s box means on a lattice `s / 2`
    /// apart, the same 6s disc, 2.5s Gaussian and 60° window as SURF, the window slid in 1°
    /// steps (not 5°).
    #[inline(always)]
    fn orientation_isotropic(&self, ii: &Integral, kp: &KeyPoint, simd: bool) -> Option<f32> {
        let s = kp.size * 1.2 / 9.0;
        let (w, h) = (ii.width as f32, ii.height as f32);
        // Same size bound as the Haar method, so both keep the same keypoints.
        let wav = 2.0 * (2.0 * s).round();
        if h + 1.0 < wav || w + 1.0 < wav || wav <= 0.0 {
            return None;
        }
        let step = s / ISO_SUB as f32;
        // Lattice point k sits at table coordinate `kp + 0.5 + (k - half) step` (pixel centre
        // c spans [c, c + 1) in table coordinates), `half` centring the lattice on the
        // keypoint.
        let half = (ISO_SPAN - 1) as f32 / 2.0;
        let coords = |c: f32| -> [f32; ISO_SPAN] {
            std::array::from_fn(|k| c + 0.5 + (k as f32 - half) * step)
        };
        let (xs, ys) = (coords(kp.x), coords(kp.y));
        // A sample is usable if its whole window lies inside the table; the lattice points
        // are increasing, so the first and last corners decide.
        let first_x = xs.iter().position(|&v| v >= 0.0)?;
        let first_y = ys.iter().position(|&v| v >= 0.0)?;
        let last_x = xs.iter().rposition(|&v| v <= w)?;
        let last_y = ys.iter().rposition(|&v| v <= h)?;
        let mut table = [[0.0f64; ISO_SPAN]; ISO_SPAN];
        ii.lattice(&xs, &ys, simd, &mut table);
        // Box sums of one cell (ISO_CELL lattice steps) with its top-left corner at (u, v).
        // (f64 table values: they are large, their differences small.)
        let mut boxes = [[0.0f32; ISO_BOXES]; ISO_BOXES];
        for (v, row) in boxes.iter_mut().enumerate() {
            let (t0, t1) = (&table[v], &table[v + ISO_CELL]);
            for (u, b) in row.iter_mut().enumerate() {
                *b = (t1[u + ISO_CELL] - t1[u] - t0[u + ISO_CELL] + t0[u]) as f32;
            }
        }
        let mut bins = [[0.0f32; 2]; 360];
        let mut any = false;
        const C: usize = ISO_CELL;
        let rows = |v: usize| &boxes[v];
        // One disc row at a time: the gradients of all its columns are computed together
        // (contiguous, vectorised; columns outside the disc or the image are computed and
        // not used), then binned in column order, the order of a sample-by-sample loop, so
        // the sums are the same.
        for (v, &(u_first, u_last, ref g)) in self.iso_rows.iter().enumerate() {
            if v < first_y || v + 3 * C > last_y {
                continue;
            }
            // Usable columns: the window's left edge at or after `first_x`, its right edge
            // (3 cells on) at or before `last_x`.
            let Some(u_max) = last_x.checked_sub(3 * C) else {
                continue;
            };
            let (u0, u1) = (u_first.max(first_x), u_last.min(u_max));
            if u0 > u1 {
                continue;
            }
            let (mut vx, mut vy) = ([0.0f32; ISO_DIAM], [0.0f32; ISO_DIAM]);
            let (top, bottom) = (rows(v), rows(v + 2 * C));
            for (k, wk) in SCHARR.iter().enumerate() {
                // Right column minus left, top row minus bottom (the Haar wavelet's signs).
                let r = rows(v + k * C);
                for u in 0..ISO_DIAM {
                    vx[u] += wk * (r[u + 2 * C] - r[u]);
                    vy[u] += wk * (top[u + k * C] - bottom[u + k * C]);
                }
            }
            let mut bin = [0usize; ISO_DIAM];
            for u in 0..ISO_DIAM {
                (vx[u], vy[u]) = (vx[u] * g[u], vy[u] * g[u]);
                bin[u] = degree_bin(vy[u], vx[u]);
            }
            any = true;
            for u in u0..=u1 {
                if vx[u] == 0.0 && vy[u] == 0.0 {
                    continue;
                }
                let b = &mut bins[bin[u]];
                b[0] += vx[u];
                b[1] += vy[u];
            }
        }
        any.then(|| dominant(&bins, 1))
    }

    /// [`Orientation::Haar`]: OpenCV's wavelets and grid (at sub-pixel positions).
    #[inline(always)]
    fn orientation_haar(&self, ii: &Integral, kp: &KeyPoint) -> Option<f32> {
        let s = kp.size * 1.2 / 9.0;
        // Even wavelet side, so the pattern is symmetric about its centre.
        let wav = 2 * (2.0 * s).round() as i64;
        let (w, h) = (ii.width as i64, ii.height as i64);
        // OpenCV's bound is against the table (`sum->rows`), one larger than the image.
        if h + 1 < wav || w + 1 < wav || wav <= 0 {
            return None;
        }
        let wf = wav as f32;
        let mut bins = [[0.0f32; 2]; 360];
        let mut any = false;
        for &(i, j, g) in &self.ori {
            // Sub-pixel wavelet positions (OpenCV rounds them to whole pixels): the samples
            // then move continuously with the image, which steadies the angle under rotation
            // (descriptor inliers at 90°: 0.75 -> 0.92 in the rotation test). Table
            // coordinates: pixel centre c spans [c, c + 1).
            let x0 = kp.x + i as f32 * s + 0.5 - wf / 2.0;
            let y0 = kp.y + j as f32 * s + 0.5 - wf / 2.0;
            if x0 < 0.0 || y0 < 0.0 || x0 + wf > w as f32 || y0 + wf > h as f32 {
                continue;
            }
            let (vx, vy) = ii.haar(x0, y0, wf);
            let (vx, vy) = (vx * g, vy * g);
            let mut a = vy.atan2(vx).to_degrees();
            if a < 0.0 {
                a += 360.0;
            }
            let b = (a.round() as usize) % 360;
            bins[b][0] += vx;
            bins[b][1] += vy;
            any = true;
        }
        any.then(|| dominant(&bins, ORI_SEARCH_INC))
    }

    /// Writes the unit-length descriptor of `kp` (oriented by `kp.angle`) into `out`
    /// (64 or 128 values).
    pub(crate) fn describe(
        &self,
        src: Source<'_>,
        kp: &KeyPoint,
        kind: Descriptor,
        out: &mut [f32],
    ) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: AVX2 support was checked on the line above.
            return unsafe { self.describe_avx2(src, kp, kind, out) };
        }
        self.describe_impl(src, kp, kind, out, false)
    }

    /// [`Self::describe_impl`] compiled for AVX2 (same operations, same values).
    ///
    /// # Safety
    /// The CPU must support AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn describe_avx2(
        &self,
        src: Source<'_>,
        kp: &KeyPoint,
        kind: Descriptor,
        out: &mut [f32],
    ) {
        self.describe_impl(src, kp, kind, out, true)
    }

    /// `simd`: read the cells with the AVX2 gather kernel (only from [`Self::describe_avx2`]).
    #[inline(always)]
    fn describe_impl(
        &self,
        src: Source<'_>,
        kp: &KeyPoint,
        kind: Descriptor,
        out: &mut [f32],
        simd: bool,
    ) {
        let ii = src.ii;
        match kind {
            Descriptor::Surf => {
                let mut cells = [[0.0f32; CELLS]; CELLS];
                CellGrid::new(ii, kp).fill(ii, &mut cells, simd);
                self.sums_surf(&cells, out);
            }
            Descriptor::MSurf => {
                let mut cells = [[0.0f32; MS_CELLS]; MS_CELLS];
                CellGrid::new(ii, kp).fill(ii, &mut cells, simd);
                self.sums_msurf(&cells, out);
            }
            Descriptor::Gaussian => self.sums_gaussian(src.ss, kp, out),
        }
        // Unit length gives contrast invariance.
        let norm = out
            .iter()
            .map(|v| f64::from(*v) * f64::from(*v))
            .sum::<f64>()
            .sqrt();
        let scale = (1.0 / (norm + f64::from(f32::EPSILON))) as f32;
        out.iter_mut().for_each(|v| *v *= scale);
    }

    /// [`Descriptor::Surf`]: Gaussian-weighted (sigma 3.3s) gradients summed over 4x4
    /// disjoint subregions of 5x5.
    #[inline(always)]
    fn sums_surf(&self, cells: &[[f32; CELLS]; CELLS], out: &mut [f32]) {
        // Weighted gradients, 2x2 differences of neighbouring cells (contiguous rows, so
        // they vectorise).
        let (mut tx, mut ty) = ([[0.0f32; PATCH]; PATCH], [[0.0f32; PATCH]; PATCH]);
        for i in 0..PATCH {
            let (p0, p1) = (&cells[i], &cells[i + 1]);
            let wgt = &self.weights[i * PATCH..][..PATCH];
            for j in 0..PATCH {
                tx[i][j] = (p0[j + 1] - p0[j] + p1[j + 1] - p1[j]) * wgt[j];
                ty[i][j] = (p1[j] - p0[j] + p1[j + 1] - p0[j + 1]) * wgt[j];
            }
        }
        subregion_sums(&tx, &ty, out);
    }

    /// [`Descriptor::Gaussian`]: SURF's 20x20 samples `s` apart on the keypoint's rotated
    /// grid, each the gradient of the pyramid layer nearest `s` interpolated at the sample's
    /// position and turned into the keypoint's frame, Gaussian-weighted (3.3s) and summed as
    /// SURF's. Samples off the image take the gradient at its edge (a replicated border, as
    /// OpenCV's descriptor window). Without layers the sums are zero.
    #[inline(always)]
    fn sums_gaussian(&self, ss: Option<&ScaleSpace>, kp: &KeyPoint, out: &mut [f32]) {
        out.fill(0.0);
        let s = kp.size * 1.2 / 9.0;
        let Some(g) = ss.and_then(|ss| ss.gradients(GAUSS_DESC_BLUR * s)) else {
            return;
        };
        let (sin, cos) = kp.angle.to_radians().sin_cos();
        let mid = (PATCH - 1) as f32 / 2.0;
        let (mut tx, mut ty) = ([[0.0f32; PATCH]; PATCH], [[0.0f32; PATCH]; PATCH]);
        for i in 0..PATCH {
            let v = (i as f32 - mid) * s;
            let wgt = &self.weights[i * PATCH..][..PATCH];
            for j in 0..PATCH {
                // Column j runs along the dominant direction, as in `CellGrid`.
                let u = (j as f32 - mid) * s;
                let (gx, gy) = g.at(kp.x + u * cos - v * sin, kp.y + u * sin + v * cos);
                tx[i][j] = (cos * gx + sin * gy) * wgt[j];
                ty[i][j] = (cos * gy - sin * gx) * wgt[j];
            }
        }
        subregion_sums(&tx, &ty, out);
    }

    /// [`Descriptor::MSurf`] (Agrawal, Konolige and Blas 2008, "CenSurE", as OpenSURF): a
    /// 24s window of 24x24 unweighted gradients; 4x4 subregions of 9x9 gradients whose
    /// starts are 5 apart, so that neighbours share a band of 4 (each gradient counts in
    /// up to four subregions); each subregion's gradients Gaussian-weighted (sigma 2.5s)
    /// about its own centre, and each subregion weighted by a Gaussian (sigma 1.5) of its
    /// centre's distance from the keypoint, in subregions. A gradient moving across a
    /// subregion border then changes the descriptor gradually, not in a step, which is
    /// what makes it more robust to small shifts and shape changes.
    #[inline(always)]
    fn sums_msurf(&self, cells: &[[f32; MS_CELLS]; MS_CELLS], out: &mut [f32]) {
        let (mut tx, mut ty) = (
            [[0.0f32; MS_PATCH]; MS_PATCH],
            [[0.0f32; MS_PATCH]; MS_PATCH],
        );
        for i in 0..MS_PATCH {
            let (p0, p1) = (&cells[i], &cells[i + 1]);
            for j in 0..MS_PATCH {
                tx[i][j] = p0[j + 1] - p0[j] + p1[j + 1] - p1[j];
                ty[i][j] = p1[j] - p0[j] + p1[j + 1] - p0[j + 1];
            }
        }
        // The Gaussian within a subregion is separable and positive, so the weighting can
        // follow the sign split and absolute values: each gradient's terms (x, y, |x|, |y|, or
        // the sign-split eight, as lanes) are weighted down the columns of each band of
        // subregions they fall in (one or two), and the column sums along each subregion's
        // row; 2 x 9 weights per term instead of 81.
        let extended = out.len() == 128;
        let g = &self.ms_weights;
        // cols[qy][j]: column j's terms weighted down subregion row qy.
        let mut cols = [[[0.0f32; 8]; MS_PATCH]; 4];
        for i in 0..MS_PATCH {
            let mut row = [[0.0f32; 8]; MS_PATCH];
            for (t, (&x, &y)) in row.iter_mut().zip(tx[i].iter().zip(&ty[i])) {
                *t = terms(x, y, extended);
            }
            // The subregion rows containing gradient row i: 5 qy <= i < 5 qy + 9.
            let first = i.saturating_sub(MS_SUB - 1).div_ceil(MS_SUB_STEP);
            let last = (i / MS_SUB_STEP).min(3);
            for (qy, col) in cols.iter_mut().enumerate().take(last + 1).skip(first) {
                let w = g[i - qy * MS_SUB_STEP];
                for (c, t) in col.as_flattened_mut().iter_mut().zip(row.as_flattened()) {
                    *c += w * t;
                }
            }
        }
        let per = if extended { 8 } else { 4 };
        for (sub, v) in out.chunks_exact_mut(per).enumerate() {
            let (qy, qx) = (sub / 4, sub % 4);
            let mut sum = [0.0f32; 8];
            for (col, w) in cols[qy][qx * MS_SUB_STEP..][..MS_SUB].iter().zip(g) {
                for (s, c) in sum.iter_mut().zip(col) {
                    *s += w * c;
                }
            }
            let w = self.ms_sub_weights[sub];
            for (o, s) in v.iter_mut().zip(sum) {
                *o = s * w;
            }
        }
    }
}

/// SURF's sums of weighted gradients `(tx, ty)` (along and across the keypoint's direction)
/// over 4x4 disjoint subregions of 5x5, into `out` (64 or 128 values, not normalised).
#[inline(always)]
fn subregion_sums(tx: &[[f32; PATCH]; PATCH], ty: &[[f32; PATCH]; PATCH], out: &mut [f32]) {
    // Sums over the 4x4 subregions of 5x5 gradients: the four subregions of a band in
    // four lanes, each summing its gradients in row-major order as a gradient-by-gradient
    // loop would (the same values). Branch-free: adding +0 leaves a sum unchanged (the
    // sums start at +0 and never become -0).
    let extended = out.len() == 128;
    const SUB: usize = PATCH / 4;
    let mut sums = [[[0.0f32; 4]; 8]; 4];
    for i in 0..PATCH {
        let band = &mut sums[i / SUB];
        for jj in 0..SUB {
            for q in 0..4 {
                let (x, y) = (tx[i][q * SUB + jj], ty[i][q * SUB + jj]);
                accumulate(&mut band.each_mut().map(|c| &mut c[q]), x, y, extended);
            }
        }
    }
    let per = if extended { 8 } else { 4 };
    for (sub, v) in out.chunks_exact_mut(per).enumerate() {
        let (band, q) = (sub / 4, sub % 4);
        for (c, o) in v.iter_mut().enumerate() {
            *o = sums[band][c][q];
        }
    }
}

/// A gradient's terms in a subregion's sums, as eight lanes: `(x, y, |x|, |y|)` (and four
/// zeros), or if `extended` x and |x| split by the sign of y, then y and |y| split by the
/// sign of x.
#[inline(always)]
fn terms(x: f32, y: f32, extended: bool) -> [f32; 8] {
    let (ax, ay) = (x.abs(), y.abs());
    if extended {
        let (py, px) = (y >= 0.0, x >= 0.0);
        let sel = |c: bool, v: f32| if c { v } else { 0.0 };
        [
            sel(py, x),
            sel(py, ax),
            sel(!py, x),
            sel(!py, ax),
            sel(px, y),
            sel(px, ay),
            sel(!px, y),
            sel(!px, ay),
        ]
    } else {
        [x, y, ax, ay, 0.0, 0.0, 0.0, 0.0]
    }
}

/// Adds one gradient `(x, y)` to a subregion's sums: `(Σx, Σy, Σ|x|, Σ|y|)`, or if
/// `extended` the sums of x and |x| split by the sign of y, then of y and |y| split by the
/// sign of x. Branch-free: adding +0 leaves a sum unchanged (sums start at +0 and never
/// become -0), so the values are those of the branching form.
#[inline(always)]
fn accumulate(v: &mut [&mut f32; 8], x: f32, y: f32, extended: bool) {
    let (ax, ay) = (x.abs(), y.abs());
    if extended {
        let (py, px) = (y >= 0.0, x >= 0.0);
        *v[0] += if py { x } else { 0.0 };
        *v[1] += if py { ax } else { 0.0 };
        *v[2] += if py { 0.0 } else { x };
        *v[3] += if py { 0.0 } else { ax };
        *v[4] += if px { y } else { 0.0 };
        *v[5] += if px { ay } else { 0.0 };
        *v[6] += if px { 0.0 } else { y };
        *v[7] += if px { 0.0 } else { ay };
    } else {
        *v[0] += x;
        *v[1] += y;
        *v[2] += ax;
        *v[3] += ay;
    }
}

impl CellGrid {
    /// All cell means, with the AVX2 kernel if `simd` (set only where AVX2 is present).
    #[inline(always)]
    fn fill<const N: usize>(&self, ii: &Integral, cells: &mut [[f32; N]; N], simd: bool) {
        #[cfg(target_arch = "x86_64")]
        if simd {
            // SAFETY: `simd` is only set where AVX2 is present.
            return unsafe { self.cells_avx2(ii, cells) };
        }
        let _ = simd;
        self.cells(ii, cells);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::GrayImage;

    #[test]
    fn gaussian_kernel_is_normalised_and_symmetric() {
        let g = gaussian(13, 2.5);
        assert!((g.iter().sum::<f32>() - 1.0).abs() < 1e-6);
        for i in 0..13 {
            assert!((g[i] - g[12 - i]).abs() < 1e-7);
        }
        assert!(g[6] > g[5] && g[5] > g[0]);
    }

    #[test]
    fn fast_atan2_matches_the_library() {
        for k in 0..3600 {
            let a = (k as f32 / 10.0).to_radians();
            for r in [1e-3f32, 1.0, 250.0] {
                let (y, x) = (r * a.sin(), r * a.cos());
                let want = y.atan2(x).to_degrees().rem_euclid(360.0);
                let got = fast_atan2_deg(y, x);
                let diff = ((got - want + 540.0) % 360.0 - 180.0).abs();
                assert!(diff < 0.02, "({y}, {x}): {got} vs {want}");
            }
        }
    }

    /// The AVX2 cell kernel gives the portable path's values to the bit, for keypoints of
    /// all sizes and angles, near the borders and inside, on image sizes whose rows are
    /// not a multiple of the lanes.
    #[test]
    fn simd_cells_are_bit_identical() {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            let (w, h) = (157, 93);
            let px: Vec<u8> = (0..w * h)
                .map(|i| ((i * 7919 + (i / w) * 31) % 256) as u8)
                .collect();
            let img = GrayImage::new(&px, w, h, w).unwrap();
            let ii = Integral::new(&img);
            let mut n = 0;
            for (k, size) in [9.0f32, 13.0, 20.0, 47.0, 120.0, 300.0]
                .into_iter()
                .enumerate()
            {
                for (x, y) in [(2.0f32, 3.0f32), (78.3, 46.6), (150.9, 90.2), (10.5, 80.0)] {
                    for angle in [0.0f32, 33.3, 90.0, 211.7, 359.0] {
                        let kp = KeyPoint {
                            x,
                            y,
                            size,
                            angle: angle + k as f32,
                            response: 1.0,
                            octave: 0,
                            laplacian: 1,
                        };
                        let g = CellGrid::new(&ii, &kp);
                        let (mut a, mut b) = ([[0.0f32; CELLS]; CELLS], [[0.0f32; CELLS]; CELLS]);
                        g.cells(&ii, &mut a);
                        // SAFETY: AVX2 support was checked above.
                        unsafe { g.cells_avx2(&ii, &mut b) };
                        for (p, q) in a.as_flattened().iter().zip(b.as_flattened()) {
                            assert_eq!(p.to_bits(), q.to_bits(), "{kp:?}");
                        }
                        n += 1;
                    }
                }
            }
            assert_eq!(n, 120);
        }
    }

    /// The AVX2 builds of the orientation and the descriptor give the portable builds'
    /// angles and descriptors to the bit (both orientation methods, 64 and 128-d).
    #[test]
    fn simd_orientation_and_descriptor_are_bit_identical() {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            let (w, h) = (157, 93);
            let px: Vec<u8> = (0..w * h)
                .map(|i| {
                    let (x, y) = ((i % w) as f32, (i / w) as f32);
                    (128.0
                        + 60.0 * (x * 0.21 + y * 0.13).sin() * (y * 0.17).cos()
                        + ((i * 7919) % 23) as f32) as u8
                })
                .collect();
            let img = GrayImage::new(&px, w, h, w).unwrap();
            let ii = Integral::new(&img);
            let d = Describer::new();
            let mut n = 0;
            for size in [9.0f32, 15.0, 27.0, 51.0, 99.0] {
                for (x, y) in [(4.0f32, 5.0f32), (78.3, 46.6), (140.9, 80.2), (30.5, 70.0)] {
                    let mut kp = KeyPoint {
                        x,
                        y,
                        size,
                        angle: 0.0,
                        response: 1.0,
                        octave: 0,
                        laplacian: 1,
                    };
                    for m in [Orientation::Haar, Orientation::Isotropic] {
                        let src = Source { ii: &ii, ss: None };
                        let portable = d.orientation_impl(src, &kp, m, false);
                        // SAFETY: AVX2 support was checked above.
                        let fast = unsafe { d.orientation_avx2(src, &kp, m) };
                        assert_eq!(portable.map(f32::to_bits), fast.map(f32::to_bits), "{kp:?}");
                        kp.angle = portable.unwrap_or(0.0);
                        for (dim, kind) in [64, 128]
                            .into_iter()
                            .flat_map(|n| [(n, Descriptor::Surf), (n, Descriptor::MSurf)])
                        {
                            let (mut a, mut b) = (vec![0.0f32; dim], vec![0.0f32; dim]);
                            d.describe_impl(src, &kp, kind, &mut a, false);
                            // SAFETY: as above.
                            unsafe { d.describe_avx2(src, &kp, kind, &mut b) };
                            for (p, q) in a.iter().zip(&b) {
                                assert_eq!(p.to_bits(), q.to_bits(), "{kp:?} {dim}");
                            }
                            n += 1;
                        }
                    }
                }
            }
            assert_eq!(n, 160);
        }
    }

    /// A linear ramp has one gradient direction; the orientation must point along it, in
    /// OpenCV's convention (degrees, image axes with y down), whichever method measures it.
    #[test]
    fn orientation_follows_a_ramp() {
        let (w, h) = (120, 120);
        let d = Describer::new();
        for (m, deg) in [
            Orientation::Haar,
            Orientation::Isotropic,
            Orientation::Gaussian,
        ]
        .into_iter()
        .flat_map(|m| [0.0f32, 45.0, 90.0, 160.0, 250.0, 315.0].map(|d| (m, d)))
        {
            let (sn, cs) = deg.to_radians().sin_cos();
            let px: Vec<u8> = (0..w * h)
                .map(|k| {
                    let (x, y) = ((k % w) as f32 - 60.0, (k / w) as f32 - 60.0);
                    (128.0 + 1.5 * (x * cs + y * sn)).clamp(0.0, 255.0) as u8
                })
                .collect();
            let img = GrayImage::new(&px, w, h, w).unwrap();
            let ii = Integral::new(&img);
            let kp = KeyPoint {
                x: 60.0,
                y: 60.0,
                size: 15.0,
                angle: -1.0,
                response: 1.0,
                octave: 0,
                laplacian: 1,
            };
            let ss = crate::gauss::scale_space(&img, &crate::SurfParams::default());
            let src = Source {
                ii: &ii,
                ss: Some(&ss),
            };
            let a = d.orientation(src, &kp, m).unwrap();
            let diff = ((a - deg + 540.0) % 360.0 - 180.0).abs();
            assert!(diff < 3.0, "{m:?}, ramp at {deg}°: orientation {a}°");
        }
    }

    /// The smooth window refines to the centre of a symmetric bump of gradients, wherever
    /// it lies on the circle and whatever a weaker bump elsewhere does (the hard window's
    /// answer is only the start), and reports it in image axes like `dominant`.
    #[test]
    fn smooth_window_finds_the_centre_of_a_bump() {
        let table = smooth_table();
        for phi in [0.0f32, 37.3, 181.6, 359.5] {
            let bins: [[f32; 2]; 360] = std::array::from_fn(|b| {
                let d = |c: f32| ((b as f32 - c + 540.0) % 360.0) - 180.0;
                let w = (-(d(phi) / 12.0).powi(2)).exp()
                    + 0.4 * (-(d(phi + 100.0) / 8.0).powi(2)).exp();
                let (s, c) = (b as f32).to_radians().sin_cos();
                [w * c, w * s]
            });
            let start = dominant(&bins, 1);
            let got = smooth_dominant(&bins, &table, start);
            let want = (360.0 - phi) % 360.0;
            let err = ((got - want + 540.0) % 360.0 - 180.0).abs();
            assert!(err < 0.3, "bump at {phi}° (y up): {got}°, want {want}°");
            assert!((0.0..360.0).contains(&got));
        }
    }
}
