//! Summed-area table of an 8-bit image.

use rayon::prelude::*;

use crate::GrayImage;

/// The table at `(x1, y) - (x0, y)`, bilinear, for `y` between rows `iy` and `iy + 1` at
/// fraction `fy` (`xs`: whole and fractional parts of x0 and x1, each at most
/// `stride - 2`), relative to entry `base`. One slice per row pair, so that the compiler sees
/// every index inside it.
#[inline(always)]
fn row_pair(d: &[u32], st: usize, iy: usize, fy: f64, xs: [(usize, f64); 2], base: u32) -> f64 {
    let r = &d[iy * st..][..2 * st];
    let rel = |v: u32| f64::from(v.wrapping_sub(base) as i32);
    let [(ix0, fx0), (ix1, fx1)] = xs;
    let mut v = [0.0f64; 2];
    for (k, o) in [0, st].into_iter().enumerate() {
        let (a0, b0) = (rel(r[o + ix0]), rel(r[o + ix0 + 1]));
        let (a1, b1) = (rel(r[o + ix1]), rel(r[o + ix1 + 1]));
        v[k] = (a1 + fx1 * (b1 - a1)) - (a0 + fx0 * (b0 - a0));
    }
    v[0] + fy * (v[1] - v[0])
}

/// Table entry `r[i]` relative to `base`, as `f64` (exact: relative entries are box sums
/// of the image, below 2³¹).
#[inline(always)]
fn rel(r: &[u32], i: usize, base: u32) -> f64 {
    f64::from(r[i].wrapping_sub(base) as i32)
}

/// Integral image with one extra leading row and column of zeros, as OpenCV's `integral`:
/// `at(x, y)` is the sum of pixels `[0, x) x [0, y)`.
///
/// Entries are `u32` with wrapping arithmetic: a box sum taken as the wrapping difference of
/// four entries is exact whenever the box itself sums below 2³¹, whatever the image size.
#[derive(Debug)]
pub(crate) struct Integral {
    pub(crate) data: Vec<u32>,
    /// Row length of `data` (`width + 1`).
    pub(crate) stride: usize,
    /// Image width in pixels.
    pub(crate) width: usize,
    /// Image height in pixels.
    pub(crate) height: usize,
}

impl Integral {
    pub(crate) fn new(img: &GrayImage<'_>) -> Self {
        let (w, h) = (img.width, img.height);
        let stride = w + 1;
        let mut data = vec![0u32; stride * (h + 1)];
        // Two passes instead of one: the rows' running sums in parallel (each is a chain of
        // dependent adds), then each row plus the one above, top to bottom (independent
        // adds along the row, vectorised). The same wrapping sums.
        data[stride..]
            .par_chunks_mut(stride)
            .with_min_len(16)
            .enumerate()
            .for_each(|(y, row)| {
                let mut run = 0u32;
                for (o, &p) in row[1..].iter_mut().zip(img.row(y)) {
                    run = run.wrapping_add(u32::from(p));
                    *o = run;
                }
            });
        for y in 1..h {
            let (above, below) = data.split_at_mut((y + 1) * stride);
            let above = &above[y * stride..];
            for (b, a) in below[..stride].iter_mut().zip(above) {
                *b = b.wrapping_add(*a);
            }
        }
        Self {
            data,
            stride,
            width: w,
            height: h,
        }
    }

    /// Sum of the pixels in `[x0, x1) x [y0, y1)` (integer corners inside the table): the
    /// reference for the detector's inlined box sums.
    #[cfg(test)]
    pub(crate) fn box_sum(&self, x0: usize, y0: usize, x1: usize, y1: usize) -> f32 {
        let d = &self.data;
        let (r0, r1) = (y0 * self.stride, y1 * self.stride);
        let s = d[r1 + x1]
            .wrapping_sub(d[r0 + x1])
            .wrapping_sub(d[r1 + x0])
            .wrapping_add(d[r0 + x0]);
        s as i32 as f32
    }

    /// Mean of the image over the axis-aligned box `[x0, x1) x [y0, y1)` with real-valued
    /// bounds in integral-table coordinates (pixel `k` covers `[k, k + 1)`). The box must lie
    /// inside `[0, width] x [0, height]` and be non-empty.
    ///
    /// This is the true area average of the image seen as piecewise constant: partial
    /// pixels are weighted by their coverage. Per axis, the covered pixels are the whole
    /// ones in `[floor x0, floor x1)`, less a fraction of the first column, plus a fraction
    /// of the last; the nine products of these ranges are exact integer box sums over 16
    /// table entries, so no large table values ever meet floating point.
    #[cfg(test)]
    pub(crate) fn box_mean(&self, x0: f32, y0: f32, x1: f32, y1: f32) -> f32 {
        let split = |v: f32, n: usize| {
            let i = (v.max(0.0) as usize).min(n - 1);
            (i, v - i as f32)
        };
        let ((ix0, fx0), (ix1, fx1)) = (split(x0, self.width), split(x1, self.width));
        let ((iy0, fy0), (iy1, fy1)) = (split(y0, self.height), split(y1, self.height));
        let d = &self.data;
        let mut t = [[0u32; 4]; 4];
        for (row, y) in t.iter_mut().zip([iy0, iy0 + 1, iy1, iy1 + 1]) {
            let r = y * self.stride;
            *row = [d[r + ix0], d[r + ix0 + 1], d[r + ix1], d[r + ix1 + 1]];
        }
        let sum = |xa: usize, xb: usize, ya: usize, yb: usize| {
            t[yb][xb]
                .wrapping_sub(t[yb][xa])
                .wrapping_sub(t[ya][xb])
                .wrapping_add(t[ya][xa]) as i32 as f32
        };
        // Per axis: whole pixels (entries 0..2), first partial (0..1), last partial (2..3).
        let (wx, wy) = ([1.0, -fx0, fx1], [1.0, -fy0, fy1]);
        const R: [(usize, usize); 3] = [(0, 2), (0, 1), (2, 3)];
        let mut acc = 0.0f32;
        for (i, &(xa, xb)) in R.iter().enumerate() {
            for (j, &(ya, yb)) in R.iter().enumerate() {
                acc += wx[i] * wy[j] * sum(xa, xb, ya, yb);
            }
        }
        acc / ((x1 - x0) * (y1 - y0))
    }
    /// Sum of the image over `[x0, x1) x [y0, y1)` (real bounds inside the table, `x0 <= x1`,
    /// `y0 <= y1`), the table interpolated bilinearly at the four corners (the
    /// exact integral of the piecewise-constant image), relative to entry `base`. The same
    /// value as `box_mean` times the area, in a third of the instructions; `f64` keeps the
    /// differences of the large relative values exact to far below a grey level.
    #[inline(always)]
    pub(crate) fn box_sum_rel(&self, x0: f32, y0: f32, x1: f32, y1: f32, base: u32) -> f64 {
        // i32 conversions are single instructions (usize ones are not); the table is far
        // smaller than 2³¹ entries per side.
        let split = |v: f32, n: usize| {
            let i = (v as i32).clamp(0, n as i32 - 1);
            (i as usize, f64::from(v - i as f32))
        };
        let (ix0, fx0) = split(x0, self.width);
        let (ix1, fx1) = split(x1, self.width);
        let (iy0, fy0) = split(y0, self.height);
        let (iy1, fy1) = split(y1, self.height);
        let st = self.stride;
        let xs = [(ix0, fx0), (ix1, fx1)];
        row_pair(&self.data, st, iy1, fy1, xs, base) - row_pair(&self.data, st, iy0, fy0, xs, base)
    }

    /// Entry of the table nearest `(x, y)` (clamped into it): a `base` for `box_sum_rel` near
    /// the values to be differenced, so that the relative values stay small.
    #[inline(always)]
    pub(crate) fn entry_near(&self, x: f32, y: f32) -> u32 {
        let ix = (x.max(0.0) as usize).min(self.width);
        let iy = (y.max(0.0) as usize).min(self.height);
        self.data[iy * self.stride + ix]
    }

    /// Haar wavelet responses of the square `[x0, x0 + side) x [y0, y0 + side)` at
    /// sub-pixel position (table coordinates, inside the table): x is the right half's mean
    /// minus the left's, y the top half's minus the bottom's (OpenCV's signs).
    ///
    /// The table is interpolated bilinearly at the 3x3 corners and midpoints (exact area
    /// integrals, as [`Self::box_mean`]), relative to one entry so that the values stay
    /// small enough for `f32`: 36 reads instead of 64 for four separate box means.
    #[inline(always)]
    pub(crate) fn haar(&self, x0: f32, y0: f32, side: f32) -> (f32, f32) {
        let d = &self.data;
        let split = |v: f32, n: usize| {
            let i = (v.max(0.0) as usize).min(n - 1);
            (i, v - i as f32)
        };
        let half = side / 2.0;
        let xs = [x0, x0 + half, x0 + side].map(|x| split(x, self.width));
        let ys = [y0, y0 + half, y0 + side].map(|y| split(y, self.height));
        let base = d[ys[0].0 * self.stride + xs[0].0];
        let rel = |i: usize| d[i].wrapping_sub(base) as i32 as f32;
        let mut t = [[0.0f32; 3]; 3];
        for (row, &(iy, fy)) in t.iter_mut().zip(&ys) {
            for (v, &(ix, fx)) in row.iter_mut().zip(&xs) {
                let i = iy * self.stride + ix;
                let (a, b, c, e) = (
                    rel(i),
                    rel(i + 1),
                    rel(i + self.stride),
                    rel(i + self.stride + 1),
                );
                *v = a + fx * (b - a) + fy * (c - a) + fx * fy * (a - b - c + e);
            }
        }
        let area = |xa: usize, xb: usize, ya: usize, yb: usize| {
            t[yb][xb] - t[yb][xa] - t[ya][xb] + t[ya][xa]
        };
        let norm = 1.0 / (side * half);
        let vx = (area(1, 2, 0, 2) - area(0, 1, 0, 2)) * norm;
        let vy = (area(0, 2, 0, 1) - area(0, 2, 1, 2)) * norm;
        (vx, vy)
    }
    /// The table interpolated bilinearly (an exact area integral of the piecewise-constant
    /// image) at every point of the grid `xs x ys` (table coordinates, clamped into the
    /// table), relative to the first point's table entry: `out[row][col]` for `(xs[col],
    /// ys[row])`. One call serves all of a keypoint's overlapping orientation windows.
    /// `simd`: read the table rows with AVX2 gathers (same values); only where AVX2 is known
    /// to be present.
    #[inline(always)]
    pub(crate) fn lattice<const N: usize>(
        &self,
        xs: &[f32; N],
        ys: &[f32; N],
        simd: bool,
        out: &mut [[f64; N]; N],
    ) {
        let split = |v: f32, n: usize| {
            let v = v.clamp(0.0, n as f32);
            let i = (v as usize).min(n - 1);
            (i, f64::from(v - i as f32))
        };
        let (mut ix, mut fx) = ([0usize; N], [0.0f64; N]);
        for (k, &x) in xs.iter().enumerate() {
            (ix[k], fx[k]) = split(x, self.width);
        }
        let cy = ys.map(|y| split(y, self.height));
        let base = self.data[cy[0].0 * self.stride + ix[0]];
        // Separable: each table row is interpolated along x once (`xrow`), and each lattice
        // row interpolates two of those along y. The lattice rows are increasing, so
        // consecutive ones often share table rows (always when the step is below a pixel):
        // fewer than half the x interpolations of a point-by-point evaluation, with the same
        // operations per point, hence the same values.
        let xrow = |iy: usize, row: &mut [f64; N]| {
            #[cfg(target_arch = "x86_64")]
            if simd {
                // SAFETY: `simd` is only set where AVX2 is present.
                return unsafe { self.xrow_avx2(iy, &ix, &fx, base, row) };
            }
            let _ = simd;
            self.xrow(iy, &ix, &fx, base, row);
        };
        let (mut top, mut bottom) = ([0.0f64; N], [0.0f64; N]);
        let mut top_row = None;
        for (row, &(iy, fy)) in out.iter_mut().zip(&cy) {
            if top_row != Some(iy) {
                if top_row.is_some() && top_row == iy.checked_sub(1) {
                    top = bottom;
                } else {
                    xrow(iy, &mut top);
                }
                xrow(iy + 1, &mut bottom);
                top_row = Some(iy);
            }
            for ((v, t), b) in row.iter_mut().zip(&top).zip(&bottom) {
                *v = t + fy * (b - t);
            }
        }
    }

    /// Table row `iy` interpolated at columns `ix + fx`, relative to `base`.
    #[inline(always)]
    fn xrow<const N: usize>(
        &self,
        iy: usize,
        ix: &[usize; N],
        fx: &[f64; N],
        base: u32,
        out: &mut [f64; N],
    ) {
        let r = &self.data[iy * self.stride..][..self.stride];
        for ((o, &i), &f) in out.iter_mut().zip(ix).zip(fx) {
            let (a, b) = (rel(r, i, base), rel(r, i + 1, base));
            *o = a + f * (b - a);
        }
    }

    /// [`Self::xrow`] four columns at a time with AVX2 gathers, the same operations.
    ///
    /// # Safety
    /// The CPU must support AVX2; `iy <= height` and every `ix < width` (as the lattice's
    /// splits guarantee).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn xrow_avx2<const N: usize>(
        &self,
        iy: usize,
        ix: &[usize; N],
        fx: &[f64; N],
        base: u32,
        out: &mut [f64; N],
    ) {
        use std::arch::x86_64::*;
        let r = &self.data[iy * self.stride..][..self.stride];
        let full = if i32::try_from(self.stride).is_ok() {
            N / 4 * 4
        } else {
            0
        };
        // SAFETY: AVX2 is present (the caller); the gathers read `r[ix[k]]` and
        // `r[ix[k] + 1]`, inside the row since `ix[k] < width < stride`.
        // (One block: the intrinsics are unsafe functions before Rust 1.87, the MSRV is
        // 1.85.)
        #[allow(unused_unsafe)]
        unsafe {
            let ptr = r.as_ptr() as *const i32;
            let (basev, one) = (_mm_set1_epi32(base as i32), _mm_set1_epi32(1));
            for j in (0..full).step_by(4) {
                let idx = _mm_setr_epi32(
                    ix[j] as i32,
                    ix[j + 1] as i32,
                    ix[j + 2] as i32,
                    ix[j + 3] as i32,
                );
                let a =
                    _mm256_cvtepi32_pd(_mm_sub_epi32(_mm_i32gather_epi32::<4>(ptr, idx), basev));
                let b = _mm256_cvtepi32_pd(_mm_sub_epi32(
                    _mm_i32gather_epi32::<4>(ptr, _mm_add_epi32(idx, one)),
                    basev,
                ));
                let f = _mm256_loadu_pd(fx[j..j + 4].as_ptr());
                let v = _mm256_add_pd(a, _mm256_mul_pd(f, _mm256_sub_pd(b, a)));
                _mm256_storeu_pd(out[j..j + 4].as_mut_ptr(), v);
            }
        }
        for k in full..N {
            let (a, b) = (rel(r, ix[k], base), rel(r, ix[k] + 1, base));
            out[k] = a + fx[k] * (b - a);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pixels(w: usize, h: usize) -> Vec<u8> {
        (0..w * h)
            .map(|i| ((i * 37 + i / w * 11) % 251) as u8)
            .collect()
    }

    #[test]
    fn box_sums_match_brute_force() {
        let (w, h) = (13, 7);
        let px = pixels(w, h);
        let img = GrayImage::new(&px, w, h, w).unwrap();
        let ii = Integral::new(&img);
        for (x0, y0, x1, y1) in [(0, 0, w, h), (2, 1, 5, 6), (12, 6, 13, 7), (3, 3, 3, 5)] {
            let brute: u32 = (y0..y1)
                .flat_map(|y| (x0..x1).map(move |x| (x, y)))
                .map(|(x, y)| u32::from(px[y * w + x]))
                .sum();
            assert_eq!(
                ii.box_sum(x0, y0, x1, y1),
                brute as f32,
                "box {x0},{y0},{x1},{y1}"
            );
        }
    }

    #[test]
    fn box_mean_integrates_partial_pixels() {
        let (w, h) = (6, 5);
        let px = pixels(w, h);
        let img = GrayImage::new(&px, w, h, w).unwrap();
        let ii = Integral::new(&img);
        let (x0, y0, x1, y1) = (0.25f32, 1.5f32, 3.75f32, 4.0f32);
        // Brute force: integrate the piecewise-constant image on a fine grid.
        let n = 400;
        let mut acc = 0.0f64;
        for i in 0..n {
            for j in 0..n {
                let x = x0 + (x1 - x0) * (j as f32 + 0.5) / n as f32;
                let y = y0 + (y1 - y0) * (i as f32 + 0.5) / n as f32;
                acc += f64::from(px[y as usize * w + x as usize]);
            }
        }
        let brute = acc / f64::from(n * n);
        let got = f64::from(ii.box_mean(x0, y0, x1, y1));
        assert!((got - brute).abs() < 0.5, "box mean {got} vs brute {brute}");
        // Whole-pixel boxes are plain averages.
        let exact = ii.box_sum(1, 1, 4, 3) / 6.0;
        assert!((ii.box_mean(1.0, 1.0, 4.0, 3.0) - exact).abs() < 1e-3);
        // Haar responses are differences of half-box means.
        let (x0, y0, side) = (0.7f32, 0.4f32, 3.6f32);
        let (vx, vy) = ii.haar(x0, y0, side);
        let m = |a: f32, b: f32, c: f32, d: f32| ii.box_mean(a, b, c, d);
        let hx = m(x0 + 1.8, y0, x0 + 3.6, y0 + 3.6) - m(x0, y0, x0 + 1.8, y0 + 3.6);
        let hy = m(x0, y0, x0 + 3.6, y0 + 1.8) - m(x0, y0 + 1.8, x0 + 3.6, y0 + 3.6);
        assert!(
            (vx - hx).abs() < 1e-2 && (vy - hy).abs() < 1e-2,
            "{vx} {vy} vs {hx} {hy}"
        );
        // The bilinear table gives the same box means.
        let base = ii.entry_near(2.0, 2.0);
        for (x0, y0, x1, y1) in [
            (0.25f32, 1.5f32, 3.75f32, 4.0f32),
            (0.0, 0.0, 6.0, 5.0),
            (2.2, 3.1, 2.9, 3.6),
        ] {
            let want = f64::from(ii.box_mean(x0, y0, x1, y1));
            let fast = ii.box_sum_rel(x0, y0, x1, y1, base) / f64::from((x1 - x0) * (y1 - y0));
            assert!((fast - want).abs() < 1e-3, "{fast} vs {want}");
        }
        // A box inside one pixel is that pixel.
        let inner = ii.box_mean(2.2, 3.1, 2.9, 3.6);
        assert!((inner - f32::from(px[3 * w + 2])).abs() < 1e-3, "{inner}");
        // The far edge of the table is reachable.
        let last = f32::from(px[(h - 1) * w + w - 1]);
        assert!(
            (ii.box_mean(w as f32 - 1.0, h as f32 - 1.0, w as f32, h as f32) - last).abs() < 1e-3
        );
    }

    /// The AVX2 row reads give the portable lattice to the bit, on fine and coarse
    /// lattices, clamped at the borders.
    #[test]
    fn simd_lattice_is_bit_identical() {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            let (w, h) = (61, 47);
            let px = pixels(w, h);
            let img = GrayImage::new(&px, w, h, w).unwrap();
            let ii = Integral::new(&img);
            for (x0, y0, step) in [
                (-3.3f32, -2.0f32, 0.7f32),
                (5.1, 9.9, 1.3),
                (20.0, 14.2, 2.9),
            ] {
                let xs: [f32; 34] = std::array::from_fn(|k| x0 + k as f32 * step);
                let ys: [f32; 34] = std::array::from_fn(|k| y0 + k as f32 * step * 0.9);
                let (mut a, mut b) = ([[0.0f64; 34]; 34], [[0.0f64; 34]; 34]);
                ii.lattice(&xs, &ys, false, &mut a);
                ii.lattice(&xs, &ys, true, &mut b);
                for (p, q) in a.as_flattened().iter().zip(b.as_flattened()) {
                    assert_eq!(p.to_bits(), q.to_bits(), "step {step}");
                }
            }
        }
    }

    #[test]
    fn lattice_differences_are_area_integrals() {
        let (w, h) = (23, 17);
        let px = pixels(w, h);
        let img = GrayImage::new(&px, w, h, w).unwrap();
        let ii = Integral::new(&img);
        let xs: [f32; 5] = [1.3, 4.05, 7.7, 12.0, 22.9];
        let ys: [f32; 5] = [0.0, 2.6, 5.2, 9.9, 16.4];
        let mut t = [[0.0f64; 5]; 5];
        ii.lattice(&xs, &ys, false, &mut t);
        for r in 0..4 {
            for c in 0..4 {
                let sum = t[r + 1][c + 1] - t[r + 1][c] - t[r][c + 1] + t[r][c];
                let area = f64::from((xs[c + 1] - xs[c]) * (ys[r + 1] - ys[r]));
                let want = f64::from(ii.box_mean(xs[c], ys[r], xs[c + 1], ys[r + 1]));
                assert!(
                    (sum / area - want).abs() < 1e-3,
                    "cell ({r},{c}): {} vs {want}",
                    sum / area
                );
            }
        }
    }
}
