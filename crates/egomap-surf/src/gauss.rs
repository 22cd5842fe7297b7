//! The Gaussian-derivative detector ([`Detector::GaussianHessian`](crate::Detector)): the
//! scale-normalised determinant of the Hessian on a Gaussian pyramid, searched and
//! interpolated as the Fast-Hessian layers are.
//!
//! Per octave (the image halved each time): `n_octave_layers + 2` layers blurred
//! incrementally to `σ_k = 1.6 · 2^(k / n_octave_layers)` octave pixels; in each, the
//! Hessian from finite differences of the blurred image whose errors turn with the image
//! (see `response_row`) and the response `(6.25 σ²)² (Lxx Lyy − Lxy²)`; 3x3x3 non-maximum
//! suppression in the middle layers above the threshold; the same quadratic interpolation
//! as Fast-Hessian. The next octave starts from layer `n_octave_layers` (`2 σ_0`), halved
//! by 2x2 means. A Gaussian's derivatives are rotation covariant, where SURF's box filters
//! are not (docs/surf.md).
//!
//! With [`Detector::GaussianHessianDoubled`](crate::Detector) the pyramid starts from the
//! input enlarged 2x (SIFT's doubled base), with every σ doubled in octave pixels: the same
//! scales, sampled twice as finely (octave `o` steps `2^(o - 1)` input pixels).
//!
//! The layers can be kept ([`ScaleSpace`]) for the Gaussian orientation and descriptor,
//! which read interpolated gradients from them at any position and blur ([`Gradients`]).

use rayon::prelude::*;

use crate::hessian::{interpolate, keypoint_greater, laplacian_sign};
use crate::{Detector, GrayImage, KeyPoint, SurfParams};

/// Scale of the first layer of each octave, in the octave's pixels (Lowe 2004). With three
/// layers per octave the first searched layer is `1.6 · 2^(1/3) = 2.0`, the scale of SURF's
/// first searched filter (15x15, `s = 1.2 · 15 / 9`), and octave `o` searches
/// `2.0 · 2^o ..= 3.2 · 2^o`, covering Fast-Hessian's 2.0–26 with four octaves.
const SIGMA0: f32 = 1.6;

/// Blur assumed in the input image (Lowe 2004's 0.5 for a camera image).
const SIGMA_IN: f32 = 0.5;

/// SURF's `Dxx` (difference of lobe means, as OpenCV normalises it) is `l² Lxx` on a
/// quadratic, with lobe width `l = L / 3 = σ / 0.4`: `6.25 σ² Lxx`. Scaling `σ² L··` by this
/// gives responses in Fast-Hessian's units, so `hessian_threshold` keeps its meaning.
const BOX_UNITS: f32 = 6.25;

/// Keypoint size per unit of scale: SURF's `size = 9 s / 1.2`, so that the orientation and
/// the descriptor (which work from `s = 1.2 size / 9`) see `s = σ`.
const SIZE_PER_SIGMA: f32 = 9.0 / 1.2;

/// Gaussian kernels reach `4 σ` (OpenCV's `GaussianBlur` for float images).
const KERNEL_SIGMAS: f32 = 4.0;

/// Rows per parallel task in the row-wise passes.
const MIN_ROWS: usize = 8;

/// A float image, row-major without padding.
#[derive(Debug, Clone)]
struct Plane {
    w: usize,
    h: usize,
    px: Vec<f32>,
}

impl Plane {
    fn from_gray(img: &GrayImage<'_>) -> Self {
        let (w, h) = (img.width, img.height);
        let mut px = Vec::with_capacity(w * h);
        for y in 0..h {
            px.extend(
                img.data[y * img.stride..][..w]
                    .iter()
                    .map(|&v| f32::from(v)),
            );
        }
        Self { w, h, px }
    }

    fn row(&self, y: usize) -> &[f32] {
        &self.px[y * self.w..(y + 1) * self.w]
    }

    /// Double size by bilinear interpolation with OpenCV's `INTER_LINEAR` pixel-centre
    /// mapping (output pixel `i` samples input coordinate `i / 2 - 1/4`, so each output pair
    /// weighs its input pixel 3/4 and the neighbour on its side 1/4) and replicated borders,
    /// as SIFT doubles its base image. Separable: along rows, then along columns.
    fn doubled(&self) -> Self {
        let (w, h) = (self.w, self.h);
        // An input position's two outputs along one axis: `(3 c + before) / 4` and
        // `(3 c + after) / 4`, the neighbours clamped to the edge.
        let pair =
            |before: f32, c: f32, after: f32| (0.75 * c + 0.25 * before, 0.75 * c + 0.25 * after);
        let mut wide = vec![0.0f32; 2 * w * h];
        wide.par_chunks_mut(2 * w)
            .with_min_len(MIN_ROWS)
            .enumerate()
            .for_each(|(y, out)| {
                let row = self.row(y);
                for (x, o) in out.chunks_exact_mut(2).enumerate() {
                    let (a, b) = pair(row[x.saturating_sub(1)], row[x], row[(x + 1).min(w - 1)]);
                    o[0] = a;
                    o[1] = b;
                }
            });
        let w2 = 2 * w;
        let mut px = vec![0.0f32; w2 * 2 * h];
        px.par_chunks_mut(2 * w2)
            .with_min_len(MIN_ROWS)
            .enumerate()
            .for_each(|(y, out)| {
                let at = |yy: usize| &wide[yy * w2..(yy + 1) * w2];
                let (up, c, down) = (at(y.saturating_sub(1)), at(y), at((y + 1).min(h - 1)));
                let (top, bottom) = out.split_at_mut(w2);
                for i in 0..w2 {
                    let (a, b) = pair(up[i], c[i], down[i]);
                    top[i] = a;
                    bottom[i] = b;
                }
            });
        Self {
            w: w2,
            h: 2 * h,
            px,
        }
    }

    /// Half size by 2x2 means: pixel `(x, y)` of the result covers `[2x, 2x + 2) x [2y, 2y + 2)`
    /// (an odd last row or column is dropped). Means rather than every second pixel so that a
    /// turn by a multiple of 90° of an even-sided image maps the blocks onto each other.
    fn halve(&self, pool: &mut Pool) -> Self {
        let (w, h) = (self.w / 2, self.h / 2);
        let mut px = pool.take(w * h);
        for (y, out) in px.chunks_exact_mut(w.max(1)).enumerate().take(h) {
            let (a, b) = (self.row(2 * y), self.row(2 * y + 1));
            for ((o, a), b) in out.iter_mut().zip(a.chunks_exact(2)).zip(b.chunks_exact(2)) {
                *o = 0.25 * ((a[0] + a[1]) + (b[0] + b[1]));
            }
        }
        Self { w, h, px }
    }
}

/// One blurred layer of the pyramid, kept for the Gaussian orientation and descriptor.
#[derive(Debug, Clone)]
pub(crate) struct Layer {
    /// Full-resolution pixels per plane pixel: `2^octave`, or `2^(octave - 1)` on a doubled
    /// base (a power of two, so exact in `f32`).
    step: f32,
    /// The layer's blur in full-resolution pixels.
    sigma: f32,
    plane: Plane,
}

/// The pyramid's blurred layers, from which [`Orientation::Gaussian`](crate::Orientation)
/// and [`Descriptor::Gaussian`](crate::Descriptor) read Gaussian-smoothed gradients at any
/// position.
#[derive(Debug, Clone, Default)]
pub(crate) struct ScaleSpace {
    layers: Vec<Layer>,
}

/// One layer to sample, and the map from full-resolution pixel-centre coordinates to its
/// pixels.
#[derive(Debug, Clone, Copy)]
struct Sampler<'a> {
    plane: &'a Plane,
    /// Layer pixels per full-resolution pixel.
    inv_f: f32,
    /// Full-resolution coordinate of layer pixel 0's centre.
    origin: f32,
    /// Clamp bounds of sample positions, in layer pixels: every sample reads a 4x4
    /// neighbourhood, so positions stay in `[1, w - 2)` (the border gradient is repeated,
    /// as a replicated border would give).
    x_max: f32,
    y_max: f32,
}

impl<'a> Sampler<'a> {
    fn new(layer: &'a Layer) -> Self {
        let f = layer.step;
        Sampler {
            plane: &layer.plane,
            inv_f: 1.0 / f,
            origin: (f - 1.0) / 2.0,
            x_max: layer.plane.w as f32 - 2.0 - 1e-3,
            y_max: layer.plane.h as f32 - 2.0 - 1e-3,
        }
    }

    /// The layer pixel left of (or above) full-resolution coordinate `v` and the fraction
    /// beyond it, the position moved inside `[1, max]` first.
    #[inline(always)]
    fn split(&self, v: f32, max: f32) -> (usize, f32) {
        let v = ((v - self.origin) * self.inv_f).clamp(1.0, max);
        let i = v as usize;
        (i, v - i as f32)
    }

    /// The gradient `(∂x, ∂y)` (y down, per full-resolution pixel) at a split position:
    /// central differences at the four surrounding layer pixels, interpolated bilinearly.
    #[inline(always)]
    fn gradient(&self, (x0, fx): (usize, f32), (y0, fy): (usize, f32)) -> (f32, f32) {
        let w = self.plane.w;
        let p = &self.plane.px;
        let c = y0 * w + x0;
        let gx = |i: usize| p[i + 1] - p[i - 1];
        let gy = |i: usize| p[i + w] - p[i - w];
        let lerp = |a: f32, b: f32, t: f32| a + t * (b - a);
        let dx = lerp(
            lerp(gx(c), gx(c + 1), fx),
            lerp(gx(c + w), gx(c + w + 1), fx),
            fy,
        );
        let dy = lerp(
            lerp(gy(c), gy(c + 1), fx),
            lerp(gy(c + w), gy(c + w + 1), fx),
            fy,
        );
        let k = 0.5 * self.inv_f;
        (k * dx, k * dy)
    }
}

/// A full-resolution coordinate split into layer pixel and fraction in both layers of a
/// [`Gradients`] (see [`Gradients::split_x`]), so that a lattice of samples splits each row
/// and column once.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Split {
    lo: (usize, f32),
    hi: (usize, f32),
}

/// Gradients at one blur, read from the two layers whose blurs bracket it and mixed
/// linearly in log σ, so that the blur read moves continuously with the keypoint's scale
/// (a single nearest layer would jump by `2^(1/n_octave_layers)`).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Gradients<'a> {
    lo: Sampler<'a>,
    hi: Sampler<'a>,
    /// Weight of `hi`.
    t: f32,
}

impl ScaleSpace {
    /// Gradients at blur `sigma` (full-resolution pixels), or `None` if no layer is at least
    /// 4 pixels on each side. Below the finest layer or above the coarsest, that layer
    /// alone. On equal blurs (an octave's top layer and the next octave's first) the finer
    /// octave is read.
    pub(crate) fn gradients(&self, sigma: f32) -> Option<Gradients<'_>> {
        let usable = || {
            self.layers
                .iter()
                .filter(|l| l.plane.w >= 4 && l.plane.h >= 4)
        };
        let finer =
            |a: &&Layer, b: &&Layer| a.sigma.total_cmp(&b.sigma).then(b.step.total_cmp(&a.step));
        let lo = usable().filter(|l| l.sigma <= sigma).max_by(finer);
        let hi = usable()
            .filter(|l| l.sigma >= sigma)
            .min_by(|a, b| a.sigma.total_cmp(&b.sigma).then(a.step.total_cmp(&b.step)));
        let (lo, hi) = match (lo, hi) {
            (Some(lo), Some(hi)) => (lo, hi),
            (Some(one), None) | (None, Some(one)) => (one, one),
            (None, None) => return None,
        };
        let t = if hi.sigma > lo.sigma {
            (sigma / lo.sigma).ln() / (hi.sigma / lo.sigma).ln()
        } else {
            0.0
        };
        Some(Gradients {
            lo: Sampler::new(lo),
            hi: Sampler::new(hi),
            t,
        })
    }
}

impl Gradients<'_> {
    /// Full-resolution column `x` split for both layers (positions off the image move to
    /// its edge).
    #[inline(always)]
    pub(crate) fn split_x(&self, x: f32) -> Split {
        Split {
            lo: self.lo.split(x, self.lo.x_max),
            hi: self.hi.split(x, self.hi.x_max),
        }
    }

    /// Full-resolution row `y` split for both layers.
    #[inline(always)]
    pub(crate) fn split_y(&self, y: f32) -> Split {
        Split {
            lo: self.lo.split(y, self.lo.y_max),
            hi: self.hi.split(y, self.hi.y_max),
        }
    }

    /// The gradient `(∂x, ∂y)` (y down, per full-resolution pixel) at split coordinates.
    #[inline(always)]
    pub(crate) fn at_split(&self, x: Split, y: Split) -> (f32, f32) {
        let (ax, ay) = self.lo.gradient(x.lo, y.lo);
        if self.t <= 0.0 {
            return (ax, ay);
        }
        let (bx, by) = self.hi.gradient(x.hi, y.hi);
        (ax + self.t * (bx - ax), ay + self.t * (by - ay))
    }

    /// The gradient `(∂x, ∂y)` (y down, per full-resolution pixel) at full-resolution
    /// pixel-centre coordinates `(x, y)`; positions off the image read its edge.
    #[inline(always)]
    pub(crate) fn at(&self, x: f32, y: f32) -> (f32, f32) {
        self.at_split(self.split_x(x), self.split_y(y))
    }
}

/// Buffers of one call, reused across layers and octaves, so that a frame's working set
/// (six full-size planes: two layers, three response layers and the blur's
/// intermediate) is allocated and page-faulted once rather than once per layer.
#[derive(Debug, Default)]
struct Pool(Vec<Vec<f32>>);

impl Pool {
    /// A buffer of `n` values with unspecified contents: every caller overwrites all of them.
    fn take(&mut self, n: usize) -> Vec<f32> {
        let mut v = self.0.pop().unwrap_or_default();
        v.resize(n, 0.0);
        v
    }

    fn give(&mut self, v: Vec<f32>) {
        self.0.push(v);
    }
}

/// `i` reflected into `0..n` (OpenCV's `BORDER_REFLECT`: `-1 -> 0`, `n -> n - 1`).
fn reflect(mut i: isize, n: usize) -> usize {
    let n = n as isize;
    loop {
        if i < 0 {
            i = -i - 1;
        } else if i >= n {
            i = 2 * n - 1 - i;
        } else {
            return i as usize;
        }
    }
}

/// The right half of a normalised Gaussian kernel, centre first.
fn half_kernel(sigma: f32) -> Vec<f32> {
    let r = ((KERNEL_SIGMAS * sigma).ceil() as usize).max(1);
    let k: Vec<f32> = (0..=r)
        .map(|i| (-((i * i) as f32) / (2.0 * sigma * sigma)).exp())
        .collect();
    let total = k[0] + 2.0 * k[1..].iter().sum::<f32>();
    k.into_iter().map(|v| v / total).collect()
}

/// `true` if the AVX2 builds of the row loops can run. They are the portable loops compiled
/// with wider registers: the same operations in the same order (no FMA contraction), so the
/// same values.
fn avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// One output row of a symmetric convolution: `out = k[0] c + Σ_t k[t] (a_t + b_t)`, where
/// `rows(t) = (a_t, b_t)` are the input rows (or shifted row slices) `t` taps either side
/// and `rows(0).0` is the centre `c`.
#[inline(always)]
fn convolve_row<'a>(out: &mut [f32], k: &[f32], rows: impl Fn(usize) -> (&'a [f32], &'a [f32])) {
    let n = out.len();
    let c = &rows(0).0[..n];
    for i in 0..n {
        out[i] = k[0] * c[i];
    }
    for (t, &kt) in k.iter().enumerate().skip(1) {
        let (a, b) = rows(t);
        let (a, b) = (&a[..n], &b[..n]);
        for i in 0..n {
            out[i] += kt * (a[i] + b[i]);
        }
    }
}

/// [`convolve_row`] compiled for AVX2.
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn convolve_row_avx2<'a>(
    out: &mut [f32],
    k: &[f32],
    rows: impl Fn(usize) -> (&'a [f32], &'a [f32]),
) {
    convolve_row(out, k, rows);
}

/// [`convolve_row`], with AVX2 if `simd` (which the caller has checked with [`avx2`]).
#[inline(always)]
fn convolve<'a>(
    simd: bool,
    out: &mut [f32],
    k: &[f32],
    rows: impl Fn(usize) -> (&'a [f32], &'a [f32]),
) {
    #[cfg(target_arch = "x86_64")]
    if simd {
        // SAFETY: `simd` is only true when `avx2()` reported AVX2.
        return unsafe { convolve_row_avx2(out, k, rows) };
    }
    let _ = simd;
    convolve_row(out, k, rows);
}

/// Separable Gaussian blur with reflected borders. Each pass adds the symmetric taps of
/// whole shifted rows (vectorised by the compiler). `simd`: see [`avx2`].
fn blur(src: &Plane, sigma: f32, simd: bool, pool: &mut Pool) -> Plane {
    let k = half_kernel(sigma);
    let r = k.len() - 1;
    let (w, h) = (src.w, src.h);
    let mut tmp = pool.take(w * h);
    tmp.par_chunks_mut(w)
        .with_min_len(MIN_ROWS)
        .enumerate()
        .for_each_init(Vec::new, |pad, (y, out)| {
            let row = src.row(y);
            // The row with `r` reflected pixels either side.
            pad.clear();
            pad.extend((0..r).map(|i| row[reflect(i as isize - r as isize, w)]));
            pad.extend_from_slice(row);
            pad.extend((w..w + r).map(|i| row[reflect(i as isize, w)]));
            let pad: &[f32] = pad;
            convolve(simd, out, &k, |t| (&pad[r - t..], &pad[r + t..]));
        });
    let mut px = pool.take(w * h);
    px.par_chunks_mut(w)
        .with_min_len(MIN_ROWS)
        .enumerate()
        .for_each(|(y, out)| {
            let tmp = &tmp;
            let row = move |dy: isize| {
                let yy = reflect(y as isize + dy, h);
                &tmp[yy * w..(yy + 1) * w]
            };
            convolve(simd, out, &k, |t| (row(-(t as isize)), row(t as isize)));
        });
    pool.give(tmp);
    Plane { w, h, px }
}

/// `(Lxx, Lyy, Lxy)` of `l` at an interior pixel, by central differences (only the sign of
/// the trace is taken from it, which the plainer stencils give as well).
#[inline(always)]
fn hessian_at(l: &Plane, x: usize, y: usize) -> (f32, f32, f32) {
    let w = l.w;
    let p = &l.px;
    let c = y * w + x;
    let xx = p[c + 1] - 2.0 * p[c] + p[c - 1];
    let yy = p[c + w] - 2.0 * p[c] + p[c - w];
    let xy = (p[c + w + 1] - p[c + w - 1] - p[c - w + 1] + p[c - w - 1]) * 0.25;
    (xx, yy, xy)
}

/// The response layer `(6.25 σ²)² det H`, zero on the two-pixel border.
fn response(l: &Plane, sigma: f32, simd: bool, pool: &mut Pool) -> Vec<f32> {
    let (w, h) = (l.w, l.h);
    let c = BOX_UNITS * sigma * sigma;
    let c2 = c * c;
    let mut out = pool.take(w * h);
    if w < 5 || h < 5 {
        out.fill(0.0);
        return out;
    }
    out.par_chunks_mut(w)
        .with_min_len(MIN_ROWS)
        .enumerate()
        .for_each(|(y, row)| {
            if y < 2 || y >= h - 2 {
                row.fill(0.0);
                return;
            }
            row[..2].fill(0.0);
            row[w - 2..].fill(0.0);
            let rows = [
                l.row(y - 2),
                l.row(y - 1),
                l.row(y),
                l.row(y + 1),
                l.row(y + 2),
            ];
            #[cfg(target_arch = "x86_64")]
            if simd {
                // SAFETY: `simd` is only true when `avx2()` reported AVX2.
                return unsafe { response_row_avx2(row, rows, c2) };
            }
            response_row(row, rows, c2);
        });
    out
}

/// One row of [`response`]: `out[x]` for `2..w - 2` from rows `y - 2..=y + 2`.
///
/// The stencils have rotation-covariant errors: `Lxx` is `[1, 8, -18, 8, 1] / 12` along x
/// smoothed by `[1, 4, 1] / 6` across (`Lyy` the transpose) and `Lxy` the four-corner
/// difference, so each computes `(1 + h²/6 ∇²) L··` to fourth order: the same operator on
/// all three, hence a Hessian that turns with the image. The plain `[1, -2, 1]` stencil's
/// error is `h²/12 ∂x⁴`, against the corner stencil's `h²/6 ∂xy ∇²`: at σ = 2 a few percent,
/// and axis-dependent.
#[inline(always)]
fn response_row(out: &mut [f32], r: [&[f32]; 5], c2: f32) {
    const K0: f32 = 1.0 / 12.0;
    const K1: f32 = 8.0 / 12.0;
    const K2: f32 = -18.0 / 12.0;
    const S0: f32 = 1.0 / 6.0;
    const S1: f32 = 4.0 / 6.0;
    let n = out.len() - 4;
    let o = &mut out[2..2 + n];
    // at[k][c]: row y - 2 + k from column x - 2 + c, for the n outputs.
    let at: [[&[f32]; 5]; 5] = std::array::from_fn(|k| std::array::from_fn(|c| &r[k][c..c + n]));
    // Lxx reads the five columns of rows y - 1, y, y + 1; Lyy the five rows of columns
    // x - 1, x, x + 1.
    let rows = [at[1], at[2], at[3]];
    let cols: [[&[f32]; 5]; 3] = std::array::from_fn(|c| std::array::from_fn(|k| at[k][c + 1]));
    // The second difference [1, 8, -18, 8, 1] / 12 along five taps.
    let d2 = |t: &[&[f32]; 5], i: usize| {
        K0 * (t[0][i] + t[4][i]) + K1 * (t[1][i] + t[3][i]) + K2 * t[2][i]
    };
    for (i, o) in o.iter_mut().enumerate() {
        let xx = S1 * d2(&rows[1], i) + S0 * (d2(&rows[0], i) + d2(&rows[2], i));
        let yy = S1 * d2(&cols[1], i) + S0 * (d2(&cols[0], i) + d2(&cols[2], i));
        let xy = (at[3][3][i] - at[3][1][i] - at[1][3][i] + at[1][1][i]) * 0.25;
        *o = c2 * (xx * yy - xy * xy);
    }
}

/// [`response_row`] compiled for AVX2.
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn response_row_avx2(out: &mut [f32], rows: [&[f32]; 5], c2: f32) {
    response_row(out, rows, c2);
}

/// Margin (octave pixels) of searched layer `k`: the Gaussian of the layer above fits
/// within three sigmas, plus the neighbourhood.
fn margin(sigma_above: f32) -> usize {
    (3.0 * sigma_above).ceil() as usize + 1
}

/// Keypoints of the Gaussian detector, strongest first (the order of
/// [`keypoint_greater`]), angles unset (-1), and, if `keep`, the pyramid's layers for the
/// Gaussian orientation and descriptor.
pub(crate) fn find_keypoints(
    img: &GrayImage<'_>,
    p: &SurfParams,
    keep: bool,
) -> (Vec<KeyPoint>, Option<ScaleSpace>) {
    pyramid(img, p, true, keep)
}

/// The pyramid's layers alone, without searching them (the Gaussian orientation or
/// descriptor on keypoints from elsewhere).
pub(crate) fn scale_space(img: &GrayImage<'_>, p: &SurfParams) -> ScaleSpace {
    let (_, ss) = pyramid(img, p, false, true);
    ss.unwrap_or_default()
}

/// The pyramid, searched for keypoints if `search`, its layers kept if `keep`.
fn pyramid(
    img: &GrayImage<'_>,
    p: &SurfParams,
    search: bool,
    keep: bool,
) -> (Vec<KeyPoint>, Option<ScaleSpace>) {
    let nl = p.n_octave_layers;
    let threshold = p.hessian_threshold as f32;
    // On a doubled base every octave's pixels are half as wide, so the same scales are twice
    // as many of its pixels: `zoom` octave pixels per `2^o` full-resolution pixels. (1.0
    // otherwise, which leaves every value below as it was without the option.)
    let doubled = p.detector == Detector::GaussianHessianDoubled;
    let zoom: f32 = if doubled { 2.0 } else { 1.0 };
    // Full-resolution pixels per pixel of octave `o`.
    let pitch = |o: usize| (1usize << o) as f32 / zoom;
    // Layer blurs in octave pixels (the same in every octave).
    let sigmas: Vec<f32> = (0..nl + 2)
        .map(|k| zoom * SIGMA0 * (k as f32 / nl as f32).exp2())
        .collect();
    let simd = avx2();
    let mut pool = Pool::default();
    let input = Plane::from_gray(img);
    let input = if doubled { input.doubled() } else { input };
    let sigma_in = zoom * SIGMA_IN;
    let mut base = blur(
        &input,
        (sigmas[0] * sigmas[0] - sigma_in * sigma_in).sqrt(),
        simd,
        &mut pool,
    );
    // The unblurred (perhaps doubled) input is not read again: free it before the octaves'
    // buffers are allocated.
    drop(input);
    let mut kps = Vec::new();
    let mut kept = keep.then(ScaleSpace::default);
    // Hands a finished layer back: to the scale space if it is kept, else to the pool.
    let retire =
        |kept: &mut Option<ScaleSpace>, layer: Plane, o: usize, k: usize, pool: &mut Pool| {
            match kept.as_mut() {
                Some(ss) => ss.layers.push(Layer {
                    step: pitch(o),
                    sigma: sigmas[k] * pitch(o),
                    plane: layer,
                }),
                None => pool.give(layer.px),
            }
        };
    for o in 0..p.n_octaves {
        // Nothing to search once the smallest margin leaves no interior row or column.
        if base.w.min(base.h) <= 2 * margin(sigmas[2]) {
            break;
        }
        let (w, h) = (base.w, base.h);
        // Layers are made one at a time; layer `k - 1` is searched once the responses of
        // `k - 2..=k` exist, and only those three responses and two layers are kept.
        let mut r_before: Option<Vec<f32>> = None;
        let mut r_prev = search.then(|| response(&base, sigmas[0], simd, &mut pool));
        let mut prev = base;
        let mut next_base = None;
        for k in 1..nl + 2 {
            let step = (sigmas[k] * sigmas[k] - sigmas[k - 1] * sigmas[k - 1]).sqrt();
            let cur = blur(&prev, step, simd, &mut pool);
            let r_cur = search.then(|| response(&cur, sigmas[k], simd, &mut pool));
            let c = k - 1;
            let m = margin(sigmas[k]);
            if let (Some(r0), Some(r1), Some(r2)) = (&r_before, &r_prev, &r_cur) {
                if w > 2 * m && h > 2 * m {
                    let r = [r0.as_slice(), r1.as_slice(), r2.as_slice()];
                    let found: Vec<KeyPoint> = (m..h - m)
                        .into_par_iter()
                        .with_min_len(MIN_ROWS)
                        .flat_map_iter(|y| {
                            maxima_in_row(&prev, r, (o, pitch(o)), c, y, m, threshold, p)
                        })
                        .collect();
                    kps.extend(found);
                }
            }
            if let Some(old) =
                std::mem::replace(&mut r_before, std::mem::replace(&mut r_prev, r_cur))
            {
                pool.give(old);
            }
            let done = std::mem::replace(&mut prev, cur);
            if c == nl {
                next_base = Some(done);
            } else {
                retire(&mut kept, done, o, c, &mut pool);
            }
        }
        retire(&mut kept, prev, o, nl + 1, &mut pool);
        for r in [r_prev, r_before].into_iter().flatten() {
            pool.give(r);
        }
        let Some(last) = next_base else {
            break;
        };
        base = last.halve(&mut pool);
        retire(&mut kept, last, o, nl, &mut pool);
    }
    kps.sort_by(keypoint_greater);
    (kps, kept)
}

/// Maxima of response layer `k` (`r[1]`, with `r[0]` below and `r[2]` above) in row `y`,
/// at least `m` from the sides, in octave `octave.0` whose pixels are `octave.1`
/// full-resolution pixels wide.
#[allow(clippy::too_many_arguments)]
fn maxima_in_row(
    layer: &Plane,
    r: [&[f32]; 3],
    octave: (usize, f32),
    k: usize,
    y: usize,
    m: usize,
    threshold: f32,
    p: &SurfParams,
) -> Vec<KeyPoint> {
    let w = layer.w;
    let mid = &r[1][y * w..(y + 1) * w];
    let mut out = Vec::new();
    const BLOCK: usize = 32;
    for (b, block) in mid[m..w - m].chunks(BLOCK).enumerate() {
        // Above the threshold and both row neighbours, as a bit mask built without branches
        // (vectorised): most samples fail here, before any 3x3x3 work.
        let start = m + b * BLOCK;
        let (left, right) = (&mid[start - 1..], &mid[start + 1..]);
        let mut mask = 0u32;
        for (i, ((&v, &a), &c)) in block.iter().zip(left).zip(right).enumerate() {
            mask |= u32::from((v > threshold) & (v > a) & (v > c)) << i;
        }
        while mask != 0 {
            let i = mask.trailing_zeros() as usize;
            mask &= mask - 1;
            out.extend(maximum_at(layer, r, octave, k, start + i, y, p));
        }
    }
    out
}

/// The keypoint at `(x, y)` of response layer `k` if it is a maximum there (see
/// [`maxima_in_row`], which has checked the threshold and the row neighbours).
#[allow(clippy::too_many_arguments)]
#[inline]
fn maximum_at(
    layer: &Plane,
    r: [&[f32]; 3],
    (octave, step): (usize, f32),
    k: usize,
    x: usize,
    y: usize,
    p: &SurfParams,
) -> Option<KeyPoint> {
    let w = layer.w;
    let mid = &r[1][y * w..(y + 1) * w];
    let v = mid[x];
    // n[s][dy * 3 + dx]: the 3x3 neighbourhoods below, in and above this layer.
    let mut n = [[0.0f32; 9]; 3];
    for s in [1, 0, 2] {
        for (i, e) in n[s].iter_mut().enumerate() {
            *e = r[s][(y + i / 3 - 1) * w + x + i % 3 - 1];
        }
        let is_max = n[s]
            .iter()
            .enumerate()
            .all(|(i, &e)| (s == 1 && i == 4) || v > e);
        if !is_max {
            return None;
        }
    }
    let off = interpolate(&n)?;
    // Octave pixel `x` covers full-resolution pixels `[f x, f (x + 1))`.
    let f = f64::from(step);
    let centre = (f - 1.0) / 2.0;
    let level = octave as f64 + (k as f64 + off[2]) / p.n_octave_layers as f64;
    let sigma = f64::from(SIGMA0) * level.exp2();
    let (xx, yy, _) = hessian_at(layer, x, y);
    let trace = xx + yy;
    Some(KeyPoint {
        x: ((x as f64 + off[0]) * f + centre) as f32,
        y: ((y as f64 + off[1]) * f + centre) as f32,
        size: (sigma * f64::from(SIZE_PER_SIGMA)) as f32,
        angle: -1.0,
        response: v,
        octave: octave as i32,
        laplacian: laplacian_sign(trace),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plane(w: usize, h: usize, f: impl Fn(usize, usize) -> f32) -> Plane {
        let px = (0..w * h).map(|i| f(i % w, i / w)).collect();
        Plane { w, h, px }
    }

    #[test]
    fn blur_matches_direct_convolution() {
        let src = plane(23, 17, |x, y| {
            ((x * 7 + y * 13) % 29) as f32 + (x * y) as f32 * 0.1
        });
        let sigma = 1.7;
        let mut pool = Pool::default();
        let got = blur(&src, sigma, false, &mut pool);
        let fast = blur(&src, sigma, avx2(), &mut pool);
        assert_eq!(got.px, fast.px, "AVX2 build is bit-identical");
        let k = half_kernel(sigma);
        let r = k.len() as isize - 1;
        let weight = |d: isize| k[d.unsigned_abs()];
        for y in 0..src.h {
            for x in 0..src.w {
                let mut acc = 0.0f64;
                for dy in -r..=r {
                    for dx in -r..=r {
                        let (sx, sy) = (
                            reflect(x as isize + dx, src.w),
                            reflect(y as isize + dy, src.h),
                        );
                        acc += f64::from(weight(dx) * weight(dy) * src.px[sy * src.w + sx]);
                    }
                }
                let g = f64::from(got.px[y * src.w + x]);
                assert!((g - acc).abs() < 1e-3, "({x}, {y}): {g} vs {acc}");
            }
        }
        let total: f32 = k[0] + 2.0 * k[1..].iter().sum::<f32>();
        assert!((total - 1.0).abs() < 1e-6);
    }

    #[test]
    fn reflect_and_halve() {
        assert_eq!(
            (-3..8).map(|i| reflect(i, 5)).collect::<Vec<_>>(),
            [2, 1, 0, 0, 1, 2, 3, 4, 4, 3, 2]
        );
        assert_eq!(reflect(-4, 1), 0);
        let p = plane(5, 5, |x, y| (10 * y + x) as f32);
        let d = p.halve(&mut Pool::default());
        assert_eq!((d.w, d.h), (2, 2));
        assert_eq!(d.px, [5.5, 7.5, 25.5, 27.5]);
    }

    #[test]
    fn response_is_box_units_on_a_quadratic() {
        // I = (x² + y²) / 2 - 3xy / 4: Lxx = Lyy = 1, Lxy = -3/4, det = 7/16.
        let l = plane(9, 9, |x, y| {
            let (x, y) = (x as f32 - 4.0, y as f32 - 4.0);
            (x * x + y * y) / 2.0 - 0.75 * x * y
        });
        let s = 2.0;
        let mut pool = Pool::default();
        // A reused buffer's old contents must not show (the border is zeroed too).
        pool.give(vec![f32::NAN; 81]);
        let r = response(&l, s, false, &mut pool);
        assert_eq!(r, response(&l, s, avx2(), &mut pool));
        assert!(r.iter().all(|v| v.is_finite()));
        let want = (BOX_UNITS * s * s).powi(2) * 7.0 / 16.0;
        assert!((r[4 * 9 + 4] - want).abs() < 1e-3 * want);
        assert_eq!(r[0], 0.0);
    }

    /// A dark Gaussian blob of scale `sb` is found at its centre with `σ ≈ sb`, the maximum
    /// of the scale-normalised determinant (Lindeberg 1998), and a positive Laplacian, by
    /// both Gaussian detectors: the doubled base reports full-resolution positions, sizes and
    /// octaves. (The centres avoid the middle between two octave pixels, where the maximum
    /// is a tie.)
    #[test]
    fn finds_a_gaussian_blob_at_its_scale() {
        for (sb, cx, cy) in [
            (3.0f32, 60.3f32, 57.8f32),
            (6.0, 63.6, 64.2),
            (11.0, 64.0, 63.2),
        ] {
            let found = [Detector::GaussianHessian, Detector::GaussianHessianDoubled]
                .map(|detector| blob_keypoint(sb, cx, cy, detector));
            // The same scale range either way: the same octave, σ within a few percent.
            let [a, b] = found;
            assert_eq!(a.octave, b.octave, "{sb}: {a:?} {b:?}");
            assert!((a.size / b.size - 1.0).abs() < 0.06, "{sb}: {a:?} {b:?}");
        }
    }

    fn blob_keypoint(sb: f32, cx: f32, cy: f32, detector: Detector) -> KeyPoint {
        {
            let (w, h) = (128, 128);
            let px: Vec<u8> = (0..w * h)
                .map(|i| {
                    let (x, y) = ((i % w) as f32 - cx, (i / w) as f32 - cy);
                    (220.0 - 160.0 * (-(x * x + y * y) / (2.0 * sb * sb)).exp()).round() as u8
                })
                .collect();
            let img = GrayImage::new(&px, w, h, w).unwrap();
            let p = SurfParams {
                detector,
                ..SurfParams::default()
            };
            let (kps, _) = find_keypoints(&img, &p, false);
            let k = kps.first().unwrap_or_else(|| panic!("{sb}: no keypoint"));
            let sigma = k.size / SIZE_PER_SIGMA;
            // Within a tenth of the octave's pixel (at least 0.3 px): the quadratic fit of
            // a peak sampled 2^octave pixels apart (half that on the doubled base).
            let spacing = match detector {
                Detector::GaussianHessianDoubled => (1u32 << k.octave) as f32 / 2.0,
                _ => (1u32 << k.octave) as f32,
            };
            let tol = 0.3f32.max(0.1 * spacing);
            assert!(
                (k.x - cx).abs() < tol && (k.y - cy).abs() < tol,
                "{sb} {detector:?}: {k:?}"
            );
            // The pyramid takes the input to be blurred by 0.5 already; this blob is not, so
            // the maximum is at σ² = sb² - 0.25.
            let expected = (sb * sb - SIGMA_IN * SIGMA_IN).sqrt();
            assert!(
                (sigma / expected - 1.0).abs() < 0.12,
                "{sb} {detector:?}: σ {sigma}, {k:?}"
            );
            assert_eq!(k.laplacian, 1);
            assert!(kps.windows(2).all(|p| p[0].response >= p[1].response));
            *k
        }
    }

    /// The gradients read at any blur are in full-resolution units and positions, whichever
    /// octave serves them: on a ramp (which blurring leaves unchanged inside the image) the
    /// slope itself, and at the centre of a blob none, with the slope pointing out of a dark
    /// blob beside it.
    #[test]
    fn gradients_are_in_full_resolution_units_and_positions() {
        let (w, h) = (256, 192);
        let ramp: Vec<u8> = (0..w * h)
            .map(|i| (40.0 + 0.5 * (i % w) as f32 + 0.25 * (i / w) as f32).round() as u8)
            .collect();
        let (cx, cy, sb) = (130.3f32, 94.6f32, 9.0f32);
        let blob: Vec<u8> = (0..w * h)
            .map(|i| {
                let (x, y) = ((i % w) as f32 - cx, (i / w) as f32 - cy);
                (220.0 - 150.0 * (-(x * x + y * y) / (2.0 * sb * sb)).exp()).round() as u8
            })
            .collect();
        let spaces = |detector| {
            let p = SurfParams {
                detector,
                ..SurfParams::default()
            };
            let ramp_ss = scale_space(&GrayImage::new(&ramp, w, h, w).unwrap(), &p);
            let blob_ss = scale_space(&GrayImage::new(&blob, w, h, w).unwrap(), &p);
            (ramp_ss, blob_ss)
        };
        let plain = spaces(Detector::GaussianHessian);
        let doubled = spaces(Detector::GaussianHessianDoubled);
        // Octaves 0 to 3: steps 1 to 8, or 0.5 to 4 on the doubled base.
        let steps = |ss: &ScaleSpace| {
            let s: Vec<f32> = ss.layers.iter().map(|l| l.step).collect();
            (
                s.iter().copied().fold(f32::MAX, f32::min),
                s.iter().copied().fold(0.0, f32::max),
            )
        };
        assert_eq!(steps(&plain.0), (1.0, 8.0));
        assert_eq!(steps(&doubled.0), (0.5, 4.0));
        check_gradients(&plain.0, &plain.1, (cx, cy));
        check_gradients(&doubled.0, &doubled.1, (cx, cy));
        // Against the exact gradient of the blob blurred by σ (beyond the input's assumed
        // 0.5): central differences `h` pixels apart read `f' + h²/6 f'''`, so the coarse
        // octaves of the plain pyramid read up to a tenth low (σ = 20 from octave 3, h = 8),
        // and the doubled base, with half the step in every octave, about a quarter of that.
        for sigma in [1.6f32, 2.2, 3.2, 5.0, 9.7, 20.0] {
            let (a, b) = (
                plain.1.gradients(sigma).unwrap(),
                doubled.1.gradients(sigma).unwrap(),
            );
            let s2 = sb * sb + sigma * sigma - SIGMA_IN * SIGMA_IN;
            for (x, y) in [(cx + 6.0, cy), (cx - 3.3, cy + 7.1), (cx + 11.8, cy - 9.4)] {
                let (dx, dy) = (x - cx, y - cy);
                let k = 150.0 * sb * sb / (s2 * s2) * (-(dx * dx + dy * dy) / (2.0 * s2)).exp();
                let exact = (k * dx, k * dy);
                let err =
                    |g: (f32, f32)| (g.0 - exact.0).hypot(g.1 - exact.1) / exact.0.hypot(exact.1);
                let (e_plain, e_doubled) = (err(a.at(x, y)), err(b.at(x, y)));
                assert!(
                    e_doubled < 0.025 && e_plain < 0.12 && e_doubled <= e_plain + 1e-3,
                    "σ {sigma} at ({x}, {y}): relative error {e_plain} plain, {e_doubled} doubled"
                );
            }
        }
        // Nothing to read without layers.
        assert!(ScaleSpace::default().gradients(2.0).is_none());
    }

    /// [`gradients_are_in_full_resolution_units_and_positions`] on one pyramid.
    fn check_gradients(ramp_ss: &ScaleSpace, blob_ss: &ScaleSpace, (cx, cy): (f32, f32)) {
        // Blends between layers (2.2, 5, 9.7) as well as exact layers.
        for sigma in [1.6f32, 2.2, 3.2, 5.0, 9.7, 12.8, 20.0] {
            let g = ramp_ss.gradients(sigma).unwrap();
            let (gx, gy) = g.at(128.4, 96.7);
            assert!(
                (gx - 0.5).abs() < 0.02 && (gy - 0.25).abs() < 0.02,
                "σ {sigma}: ramp gradient ({gx}, {gy})"
            );
            let g = blob_ss.gradients(sigma).unwrap();
            let (mx, my) = g.at(cx + 6.0, cy);
            let (zx, zy) = g.at(cx, cy);
            assert!(
                mx > 0.0 && my.abs() < 0.05 * mx,
                "σ {sigma}: beside ({mx}, {my})"
            );
            assert!(
                zx.hypot(zy) < 0.05 * mx,
                "σ {sigma}: centre ({zx}, {zy}), beside {mx}"
            );
        }
        // Between two layers the blend moves with σ: the blob's slope beside it falls as
        // the blur grows.
        let slope = |s: f32| blob_ss.gradients(s).unwrap().at(cx + 6.0, cy).0;
        assert!(slope(4.0) > slope(4.5) && slope(4.5) > slope(5.0));
    }
}
