//! Fast-Hessian detector: box-filter approximations of the Hessian determinant on a
//! pyramid of filter sizes, 3x3x3 non-maximum suppression, quadratic interpolation.
//!
//! Layout and sampling follow OpenCV's `xfeatures2d` SURF (`fastHessianDetector`,
//! `calcLayerDetAndTrace`, `findMaximaInLayer`), so responses, sizes and positions are
//! directly comparable with it.

use rayon::prelude::*;

use crate::integral::Integral;
use crate::params::{HAAR_SIZE0, HAAR_SIZE_INC};
use crate::{KeyPoint, SurfParams};

/// Filter positions evaluated together by the row kernel: one AVX2 register of `f32` (two
/// SSE2 ones).
const LANES: usize = 8;

/// Relative weight of the mixed derivative in the determinant, `(|L_xy|_F |D_xx|_F /
/// |L_xx|_F |D_xy|_F)² = 0.9²` (Bay et al. 2008, eq. 4; OpenCV uses the same 0.81).
const DXY_WEIGHT: f32 = 0.81;

/// One axis-aligned box of a filter, as offsets of its four corners in a table from the
/// entry of the filter's top-left corner, and its weight (sign / lobe area).
#[derive(Debug, Clone, Copy)]
struct BoxOff {
    o00: usize,
    o01: usize,
    o10: usize,
    o11: usize,
    w: f32,
}

impl BoxOff {
    /// `at(x, y)`: offset of table column `x`, row `y` from the filter's corner.
    fn new(
        at: &impl Fn(usize, usize) -> usize,
        x0: usize,
        y0: usize,
        x1: usize,
        y1: usize,
        w: f32,
    ) -> Self {
        Self {
            o00: at(x0, y0),
            o01: at(x1, y0),
            o10: at(x0, y1),
            o11: at(x1, y1),
            w,
        }
    }

    /// `w` times the box sum for the filter corner at table index `p`. The wrapping sum is
    /// exact (see [`Integral`]); every path below computes a response from these values in
    /// the same order, so stored and directly evaluated responses are bit-identical.
    #[inline(always)]
    fn value(&self, d: &[u32], p: usize) -> f32 {
        let s = d[p + self.o11]
            .wrapping_sub(d[p + self.o01])
            .wrapping_sub(d[p + self.o10])
            .wrapping_add(d[p + self.o00]);
        self.w * (s as i32 as f32)
    }
}

/// The second-derivative box filters of side `size` (a 9x9 pattern scaled by `size / 9`):
/// `Dxx` and `Dyy` as a whole band minus three times its middle third (same as lobes
/// +1 -2 +1, which have equal areas for every SURF size), `Dxy` as four quadrant boxes.
#[derive(Debug, Clone, Copy)]
struct HessianFilter {
    dxx: [BoxOff; 2],
    dyy: [BoxOff; 2],
    dxy: [BoxOff; 4],
}

/// `round(k * size / 9)`, OpenCV's `resizeHaarPattern` scaling. For SURF sizes
/// (`(9 + 6 l) << o`) the fraction is never one half, so rounding mode does not matter.
fn scaled(k: usize, size: usize) -> usize {
    (2 * k * size + 9) / 18
}

impl HessianFilter {
    /// The filter of side `size` in a table where `at(x, y)` is the offset of column `x`,
    /// row `y` from the filter's top-left corner.
    fn new(size: usize, at: impl Fn(usize, usize) -> usize) -> Self {
        let r = |k| scaled(k, size);
        let lobe = (r(3) * (r(7) - r(2))) as f32;
        let quad = ((r(4) - r(1)) * (r(4) - r(1))) as f32;
        let at = &at;
        Self {
            dxx: [
                BoxOff::new(at, 0, r(2), size, r(7), 1.0 / lobe),
                BoxOff::new(at, r(3), r(2), r(6), r(7), -3.0 / lobe),
            ],
            dyy: [
                BoxOff::new(at, r(2), 0, r(7), size, 1.0 / lobe),
                BoxOff::new(at, r(2), r(3), r(7), r(6), -3.0 / lobe),
            ],
            dxy: [
                BoxOff::new(at, r(1), r(1), r(4), r(4), 1.0 / quad),
                BoxOff::new(at, r(5), r(1), r(8), r(4), -1.0 / quad),
                BoxOff::new(at, r(1), r(5), r(4), r(8), -1.0 / quad),
                BoxOff::new(at, r(5), r(5), r(8), r(8), 1.0 / quad),
            ],
        }
    }

    /// `(Dxx, Dyy, Dxy)` with the filter's top-left corner at table index `p`: the boxes
    /// added in order to 0, as the row kernel does.
    #[inline]
    fn eval(&self, d: &[u32], p: usize) -> (f32, f32, f32) {
        let sum = |bs: &[BoxOff]| bs.iter().fold(0.0f32, |acc, b| acc + b.value(d, p));
        (sum(&self.dxx), sum(&self.dyy), sum(&self.dxy))
    }

    /// The approximated Hessian determinant at table index `p`.
    #[inline]
    fn det(&self, d: &[u32], p: usize) -> f32 {
        let (xx, yy, xy) = self.eval(d, p);
        determinant(xx, yy, xy)
    }
}

/// The sign of the Laplacian Dxx + Dyy at a keypoint (SURF's `laplacian`: bright blob on
/// dark or the reverse; descriptors of opposite signs are never matched). 0 when flat.
pub(crate) fn laplacian_sign(trace: f32) -> i8 {
    if trace > 0.0 {
        1
    } else if trace < 0.0 {
        -1
    } else {
        0
    }
}

#[inline(always)]
fn determinant(xx: f32, yy: f32, xy: f32) -> f32 {
    xx * yy - DXY_WEIGHT * xy * xy
}

/// The filter as the row kernel evaluates it. Every box of a SURF filter spans one of five
/// row pairs ("strips"): `(r2, r7)` for both `Dxx` boxes, `(0, size)` and `(r3, r6)` for
/// the `Dyy` ones, `(r1, r4)` and `(r5, r8)` for the `Dxy` quadrants. The difference of a
/// strip's two table rows is taken once per filter row, and each box sum is then the
/// difference of two entries of it, instead of four table entries: the same wrapping
/// integer sums, so the same values.
#[derive(Debug, Clone, Copy)]
struct RowFilter {
    /// Table rows `(y0, y1)` of each strip, relative to the filter's top row.
    strips: [(usize, usize); 5],
    /// The layout of the strip differences (see [`Regrouped`]).
    layout: Regrouped,
    /// The column remainders (modulo the step) that each strip's boxes read: only those
    /// classes of its difference are computed.
    phases: [[Option<usize>; 4]; 5],
    /// Boxes `(strip, x0, x1, weight)`, `x0, x1` as offsets in a (regrouped) table row,
    /// in `HessianFilter`'s order.
    dxx: [(usize, usize, usize, f32); 2],
    dyy: [(usize, usize, usize, f32); 2],
    dxy: [(usize, usize, usize, f32); 4],
}

impl RowFilter {
    fn new(size: usize, layout: Regrouped) -> Self {
        let r = |k| scaled(k, size);
        let lobe = (r(3) * (r(7) - r(2))) as f32;
        let quad = ((r(4) - r(1)) * (r(4) - r(1))) as f32;
        let c = |x| layout.at(x);
        // Box column edges per strip, for the phases.
        let edges: [[usize; 4]; 5] = [
            [0, size, r(3), r(6)],
            [r(2), r(7), r(2), r(7)],
            [r(2), r(7), r(2), r(7)],
            [r(1), r(4), r(5), r(8)],
            [r(1), r(4), r(5), r(8)],
        ];
        let phases = edges.map(|e| {
            let mut out = [None; 4];
            for (k, x) in e.iter().enumerate() {
                let p = x % layout.step;
                if !out[..k].contains(&Some(p)) {
                    out[k] = Some(p);
                }
            }
            out
        });
        Self {
            strips: [
                (r(2), r(7)),
                (0, size),
                (r(3), r(6)),
                (r(1), r(4)),
                (r(5), r(8)),
            ],
            layout,
            phases,
            dxx: [
                (0, c(0), c(size), 1.0 / lobe),
                (0, c(r(3)), c(r(6)), -3.0 / lobe),
            ],
            dyy: [
                (1, c(r(2)), c(r(7)), 1.0 / lobe),
                (2, c(r(2)), c(r(7)), -3.0 / lobe),
            ],
            dxy: [
                (3, c(r(1)), c(r(4)), 1.0 / quad),
                (3, c(r(5)), c(r(8)), -1.0 / quad),
                (4, c(r(1)), c(r(4)), -1.0 / quad),
                (4, c(r(5)), c(r(8)), 1.0 / quad),
            ],
        }
    }
}

/// `run[j..j + L]` as an array, unchecked.
///
/// # Safety
/// `j + L <= run.len()`.
#[inline(always)]
unsafe fn lanes<const L: usize>(run: &[u32], j: usize) -> &[u32; L] {
    debug_assert!(j + L <= run.len());
    // SAFETY: in bounds (the caller), and `[u32; L]` has `u32`'s alignment.
    unsafe { &*(run.as_ptr().add(j) as *const [u32; L]) }
}

/// Sums of weighted boxes over `L` consecutive filter positions starting at `j`:
/// `runs[k]` holds box `k`'s strip difference at its left and right edges for all `n`
/// positions, and its weight.
///
/// # Safety
/// `j + L <= n`, the length of every run.
#[inline(always)]
unsafe fn box_sums<const L: usize, const B: usize>(
    runs: &[(&[u32], &[u32], f32); B],
    j: usize,
) -> [f32; L] {
    let mut acc = [0.0f32; L];
    for &(left, right, w) in runs {
        // SAFETY: the caller's bound (the bounds checks here would cost a third of the
        // kernel).
        let (a, b) = unsafe { (lanes::<L>(left, j), lanes::<L>(right, j)) };
        for l in 0..L {
            let s = b[l].wrapping_sub(a[l]);
            // The same operations in the same order as `BoxOff::value` and `eval`.
            acc[l] += w * (s as i32 as f32);
        }
    }
    acc
}

/// One box's two strip-difference runs (left and right edge) over `n` positions, and its
/// weight.
type BoxRun<'a> = (&'a [u32], &'a [u32], f32);

/// The runs of every box of `f` (Dxx, Dyy, Dxy) over `n` consecutive positions: what both
/// row kernels read.
#[inline(always)]
#[allow(clippy::type_complexity)]
fn box_runs<'a>(
    strips: &'a [Vec<u32>; 5],
    f: &RowFilter,
    n: usize,
) -> ([BoxRun<'a>; 2], [BoxRun<'a>; 2], [BoxRun<'a>; 4]) {
    let runs = |&(k, x0, x1, w): &(usize, usize, usize, f32)| {
        let d = &strips[k];
        (&d[x0..][..n], &d[x1..][..n], w)
    };
    (
        f.dxx.map(|b| runs(&b)),
        f.dyy.map(|b| runs(&b)),
        f.dxy.map(|b| runs(&b)),
    )
}

/// Determinants of `out.len()` consecutive filter positions, one entry apart in `strips`
/// (the strip differences of this filter row, `RowFilter::strips` order). Fused: all
/// eight boxes of a block of positions are summed in registers.
#[inline(always)]
fn det_row_impl(strips: &[Vec<u32>; 5], f: &RowFilter, out: &mut [f32]) {
    let n = out.len();
    let (xx, yy, xy) = box_runs(strips, f, n);
    let mut j = 0;
    while j + LANES <= n {
        // SAFETY: j + LANES <= n, every run's length.
        let (sxx, syy, sxy) = unsafe {
            (
                box_sums::<LANES, 2>(&xx, j),
                box_sums::<LANES, 2>(&yy, j),
                box_sums::<LANES, 4>(&xy, j),
            )
        };
        for (l, o) in out[j..j + LANES].iter_mut().enumerate() {
            *o = determinant(sxx[l], syy[l], sxy[l]);
        }
        j += LANES;
    }
    for (k, o) in out.iter_mut().enumerate().skip(j) {
        // SAFETY: k < n.
        let ([sxx], [syy], [sxy]) = unsafe {
            (
                box_sums::<1, 2>(&xx, k),
                box_sums::<1, 2>(&yy, k),
                box_sums::<1, 4>(&xy, k),
            )
        };
        *o = determinant(sxx, syy, sxy);
    }
}

/// [`det_row_impl`] with AVX2 intrinsics, eight positions per instruction. The
/// compiler's own vectorisation of the generic kernel for AVX2 shuffles lanes across
/// blocks and spills; written out, it is five instructions per box and block. The same
/// operations in the same order (no FMA), so bit-identical (tested).
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn det_row_avx2(strips: &[Vec<u32>; 5], f: &RowFilter, out: &mut [f32]) {
    use std::arch::x86_64::*;
    let n = out.len();
    let (xx, yy, xy) = box_runs(strips, f, n);
    let full = n / LANES * LANES;
    // SAFETY: AVX2 is present (the caller); every load reads `run[j..j + 8]` with
    // `j + 8 <= n`, the length of every run, and the store `out[j..j + 8]`.
    // (One block: the intrinsics are unsafe functions before Rust 1.87, the MSRV is 1.85.)
    #[allow(unused_unsafe)]
    unsafe {
        let sums = |runs: &[(&[u32], &[u32], f32)], j: usize| {
            let mut acc = _mm256_setzero_ps();
            for &(left, right, w) in runs {
                let a = _mm256_loadu_si256(left.as_ptr().add(j) as *const __m256i);
                let b = _mm256_loadu_si256(right.as_ptr().add(j) as *const __m256i);
                let v = _mm256_mul_ps(
                    _mm256_set1_ps(w),
                    _mm256_cvtepi32_ps(_mm256_sub_epi32(b, a)),
                );
                acc = _mm256_add_ps(acc, v);
            }
            acc
        };
        let weight = _mm256_set1_ps(DXY_WEIGHT);
        for j in (0..full).step_by(LANES) {
            let (sxx, syy, sxy) = (sums(&xx, j), sums(&yy, j), sums(&xy, j));
            // xx * yy - DXY_WEIGHT * xy * xy, as `determinant`.
            let det = _mm256_sub_ps(
                _mm256_mul_ps(sxx, syy),
                _mm256_mul_ps(_mm256_mul_ps(weight, sxy), sxy),
            );
            _mm256_storeu_ps(out.as_mut_ptr().add(j), det);
        }
    }
    for (k, o) in out.iter_mut().enumerate().skip(full) {
        // SAFETY: k < n.
        let ([sxx], [syy], [sxy]) = unsafe {
            (
                box_sums::<1, 2>(&xx, k),
                box_sums::<1, 2>(&yy, k),
                box_sums::<1, 4>(&xy, k),
            )
        };
        *o = determinant(sxx, syy, sxy);
    }
}

/// The portable build of [`det_row_impl`] (SSE2 on x86_64).
fn det_row_portable(strips: &[Vec<u32>; 5], f: &RowFilter, out: &mut [f32]) {
    det_row_impl(strips, f, out);
}

/// The differences of the strips' table rows for the filter row whose top is table row
/// `top` of the integral table `d` (`stride` entries per row), in the filter's regrouped
/// layout: only the column classes that the boxes read. For step 1 a contiguous
/// difference; above, a strided read (cheaper than a regrouped copy of the whole table per
/// octave, which also cost a megabyte of fresh, page-faulted memory per frame).
#[inline(always)]
fn strip_diffs(d: &[u32], stride: usize, top: usize, f: &RowFilter, strips: &mut [Vec<u32>; 5]) {
    let Regrouped { step, phase_len } = f.layout;
    for ((diff, &(y0, y1)), phases) in strips.iter_mut().zip(&f.strips).zip(&f.phases) {
        let a = &d[(top + y0) * stride..][..stride];
        let b = &d[(top + y1) * stride..][..stride];
        if step == 1 {
            for ((o, a), b) in diff.iter_mut().zip(a).zip(b) {
                *o = b.wrapping_sub(*a);
            }
            continue;
        }
        for &p in phases.iter().flatten() {
            // (A step wider than the image leaves classes with no columns.)
            let (a, b) = (a.get(p..).unwrap_or(&[]), b.get(p..).unwrap_or(&[]));
            let out = &mut diff[p * phase_len..][..phase_len];
            // The first entry of each `step`-wide chunk (cheaper than `step_by`).
            for ((o, a), b) in out.iter_mut().zip(a.chunks(step)).zip(b.chunks(step)) {
                *o = b[0].wrapping_sub(a[0]);
            }
        }
    }
}

/// [`strip_diffs`] compiled for AVX2.
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn strip_diffs_avx2(
    d: &[u32],
    stride: usize,
    top: usize,
    f: &RowFilter,
    strips: &mut [Vec<u32>; 5],
) {
    strip_diffs(d, stride, top, f, strips);
}

/// One row of determinants: the filter row with its top at table row `top` of `d`
/// (`stride` entries per row), `strips` as scratch. Dispatched at run time so that the
/// build needs no `-C target-cpu`; `simd` allows AVX2 (tests compare both paths).
fn det_row(
    d: &[u32],
    stride: usize,
    top: usize,
    f: &RowFilter,
    strips: &mut [Vec<u32>; 5],
    out: &mut [f32],
    simd: bool,
) {
    #[cfg(target_arch = "x86_64")]
    if simd && std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: AVX2 support was checked on the line above.
        unsafe {
            strip_diffs_avx2(d, stride, top, f, strips);
            det_row_avx2(strips, f, out);
        }
        return;
    }
    let _ = simd;
    strip_diffs(d, stride, top, f, strips);
    det_row_portable(strips, f, out);
}

/// The layout of strip differences for an octave of sampling step `step`: each row's
/// columns regrouped by their remainder modulo `step` (all columns `p, p + step, ...`
/// together, `phase_len` entries per class). The octave reads every box corner at columns
/// `j * step + x` for consecutive samples `j`: strided in the table, consecutive here, so
/// the row kernel reads contiguous runs in every octave, instead of evaluating the filters
/// at all columns and keeping every `step`-th (`step` times the work) or gathering strided
/// entries (about three times the instructions of contiguous loads).
#[derive(Debug, Clone, Copy)]
struct Regrouped {
    step: usize,
    phase_len: usize,
}

impl Regrouped {
    fn new(stride: usize, step: usize) -> Self {
        Self {
            step,
            phase_len: stride.div_ceil(step),
        }
    }

    /// Entries per regrouped row.
    fn row_len(&self) -> usize {
        self.step * self.phase_len
    }

    /// Offset of table column `x` in a regrouped row.
    fn at(&self, x: usize) -> usize {
        (x % self.step) * self.phase_len + x / self.step
    }
}

/// One layer of Hessian determinants.
///
/// Sample `(r, c)` is the filter whose top-left corner is at table position
/// `((r - margin) * step, (c - margin) * step)`, `margin = (size / 2) / step`, so that every
/// layer of an octave is aligned on the same image positions (OpenCV's layout). Samples
/// whose filter leaves the image are 0.
///
/// The first and last layer of each octave only serve as the neighbours of candidate
/// maxima in the layers next to them: they are not stored (`det` empty) but evaluated at
/// those few positions ([`Layer::at`]), which saves two fifths of the filter evaluations.
#[derive(Debug)]
pub(crate) struct Layer {
    pub(crate) size: usize,
    pub(crate) step: usize,
    pub(crate) rows: usize,
    pub(crate) cols: usize,
    /// Filter positions per column and per row whose filter fits inside the image.
    samples_i: usize,
    samples_j: usize,
    /// The filter in the integral table, for direct evaluation.
    filter: HessianFilter,
    /// Stored samples, rows `row0..` (a band of the layer, or all of it); empty if the layer
    /// is not stored.
    pub(crate) det: Vec<f32>,
    row0: usize,
}

impl Layer {
    fn new(ii: &Integral, size: usize, step: usize) -> Self {
        let fits = size <= ii.height && size <= ii.width;
        let st = ii.stride;
        Self {
            size,
            step,
            rows: ii.height / step,
            cols: ii.width / step,
            samples_i: if fits {
                1 + (ii.height - size) / step
            } else {
                0
            },
            samples_j: if fits {
                1 + (ii.width - size) / step
            } else {
                0
            },
            filter: HessianFilter::new(size, |x, y| y * st + x),
            det: Vec::new(),
            row0: 0,
        }
    }

    fn margin(&self) -> usize {
        (self.size / 2) / self.step
    }

    /// The filter position `(i, j)` of sample `(r, c)`, if its filter fits in the image.
    #[inline]
    fn position(&self, r: usize, c: usize) -> Option<(usize, usize)> {
        let m = self.margin();
        let i = r
            .checked_sub(m)
            .filter(|&i| i < self.samples_i && r < self.rows)?;
        let j = c
            .checked_sub(m)
            .filter(|&j| j < self.samples_j && c < self.cols)?;
        Some((i, j))
    }

    /// Sample `(r, c)`: stored, or evaluated directly (bit-identical) if the layer is not
    /// stored.
    #[inline]
    fn at(&self, ii: &Integral, r: usize, c: usize) -> f32 {
        if !self.det.is_empty() {
            return self.det[(r - self.row0) * self.cols + c];
        }
        match self.position(r, c) {
            Some((i, j)) => self.filter.det(&ii.data, (i * ii.stride + j) * self.step),
            None => 0.0,
        }
    }

    /// Computes and stores rows `lo..hi`; `simd` allows the AVX2 kernel (tests compare it
    /// with the portable one).
    fn compute_rows(&mut self, ii: &Integral, lo: usize, hi: usize, simd: bool) {
        let (step, cols, margin, samples_i) = (self.step, self.cols, self.margin(), self.samples_i);
        self.row0 = lo;
        self.det = vec![0.0; hi.saturating_sub(lo) * cols];
        if samples_i == 0 || cols == 0 {
            return;
        }
        let layout = Regrouped::new(ii.stride, step);
        let filter = RowFilter::new(self.size, layout);
        let n = self.samples_j.min(cols - margin);
        // Strip differences of the current filter row, reused across rows.
        let mut strips: [Vec<u32>; 5] = std::array::from_fn(|_| vec![0u32; layout.row_len()]);
        for (k, row) in self.det.chunks_mut(cols).enumerate() {
            let Some(i) = (lo + k).checked_sub(margin).filter(|&i| i < samples_i) else {
                continue;
            };
            let out = &mut row[margin..margin + n];
            det_row(
                &ii.data,
                ii.stride,
                i * step,
                &filter,
                &mut strips,
                out,
                simd,
            );
        }
    }
}

/// Rows of an octave's layers computed and searched by one task: enough to balance two
/// cores over the octaves (23 tasks at 640x360), few enough that the two extra rows each
/// band computes for its neighbourhoods cost little (6 %).
const BAND: usize = 32;

/// Scale-space maxima above the threshold, interpolated, sorted by OpenCV's
/// `KeypointGreater` (response, then size, octave, position).
///
/// Each task takes a band of rows of one octave: it computes the band's rows (and one more
/// either side) of the octave's middle layers and searches them at once, so that no whole
/// layer is ever stored (a 640x360 frame's layers took 4 MB of fresh memory, page-faulted
/// every frame, and a barrier between computing and searching) and the rows are searched
/// while in cache.
pub(crate) fn find_keypoints(ii: &Integral, p: &SurfParams) -> Vec<KeyPoint> {
    let threshold = p.hessian_threshold as f32;
    let tasks: Vec<(usize, usize)> = (0..p.n_octaves)
        .flat_map(|o| (0..ii.height >> o).step_by(BAND).map(move |r0| (o, r0)))
        .collect();
    let mut kps: Vec<KeyPoint> = tasks
        .par_iter()
        .flat_map_iter(|&(o, r0)| band_keypoints(ii, p, o, r0, threshold, true))
        .collect();
    kps.sort_by(keypoint_greater);
    kps
}

/// The octave's layers (the middle ones stored for the rows this band needs).
fn octave_layers(ii: &Integral, p: &SurfParams, o: usize) -> Vec<Layer> {
    (0..p.n_octave_layers + 2)
        .map(|l| Layer::new(ii, (HAAR_SIZE0 + HAAR_SIZE_INC * l) << o, 1 << o))
        .collect()
}

/// Rows `(margin, end)` of middle layer `li` in which maxima are searched: the neighbourhood
/// must lie inside the next layer's filter margin.
fn search_rows(layers: &[Layer], li: usize) -> (usize, usize) {
    let margin = layers[li + 1].margin() + 1;
    (margin, layers[li].rows.saturating_sub(margin))
}

fn band_keypoints(
    ii: &Integral,
    p: &SurfParams,
    o: usize,
    r0: usize,
    threshold: f32,
    simd: bool,
) -> Vec<KeyPoint> {
    let mut layers = octave_layers(ii, p, o);
    let middle = 1..=p.n_octave_layers;
    let r1 = (r0 + BAND).min(layers[0].rows);
    // Rows searched in any middle layer, and with their neighbours the rows computed.
    let (first, last) = middle
        .clone()
        .map(|li| search_rows(&layers, li))
        .fold((usize::MAX, 0), |(a, b), (m, e)| (a.min(m), b.max(e)));
    let (s0, s1) = (r0.max(first), r1.min(last));
    if s0 >= s1 {
        return Vec::new();
    }
    for l in &mut layers[middle.clone()] {
        l.compute_rows(ii, s0 - 1, s1 + 1, simd);
    }
    let mut out = Vec::new();
    for li in middle {
        let (margin, end) = search_rows(&layers, li);
        for r in s0.max(margin)..s1.min(end) {
            out.extend(maxima_in_row(ii, &layers, li, o, r, margin, threshold));
        }
    }
    out
}

/// All `(n_octave_layers + 2) * n_octaves` response layers, the middle ones of each octave
/// stored whole (see [`Layer`]): the reference for the banded search.
#[cfg(test)]
fn build_layers_with(ii: &Integral, p: &SurfParams, simd: bool) -> Vec<Layer> {
    let mut layers: Vec<Layer> = (0..p.n_octaves)
        .flat_map(|o| octave_layers(ii, p, o))
        .collect();
    let per_octave = p.n_octave_layers + 2;
    for (k, l) in layers.iter_mut().enumerate() {
        if (1..per_octave - 1).contains(&(k % per_octave)) {
            let rows = l.rows;
            l.compute_rows(ii, 0, rows, simd);
        }
    }
    layers
}

/// Newton step of the quadratic fit to the 3x3x3 neighbourhood `n[s][y * 3 + x]` (Brown
/// and Lowe 2002, as in OpenCV's `interpolateKeypoint`): the offset `(dx, dy, ds)` in
/// samples, or `None` when the system is singular or the peak is more than one sample away.
pub(crate) fn interpolate(n: &[[f32; 9]; 3]) -> Option<[f64; 3]> {
    let v = |s: usize, k: usize| f64::from(n[s][k]);
    let b = [
        -(v(1, 5) - v(1, 3)) / 2.0,
        -(v(1, 7) - v(1, 1)) / 2.0,
        -(v(2, 4) - v(0, 4)) / 2.0,
    ];
    let dxx = v(1, 3) - 2.0 * v(1, 4) + v(1, 5);
    let dyy = v(1, 1) - 2.0 * v(1, 4) + v(1, 7);
    let dss = v(0, 4) - 2.0 * v(1, 4) + v(2, 4);
    let dxy = (v(1, 8) - v(1, 6) - v(1, 2) + v(1, 0)) / 4.0;
    let dxs = (v(2, 5) - v(2, 3) - v(0, 5) + v(0, 3)) / 4.0;
    let dys = (v(2, 7) - v(2, 1) - v(0, 7) + v(0, 1)) / 4.0;
    let x = solve3([[dxx, dxy, dxs], [dxy, dyy, dys], [dxs, dys, dss]], b)?;
    let ok = x.iter().any(|&e| e != 0.0) && x.iter().all(|e| e.abs() <= 1.0);
    ok.then_some(x)
}

/// Solves `a x = b` by Gaussian elimination with partial pivoting; `None` if singular.
fn solve3(mut a: [[f64; 3]; 3], mut b: [f64; 3]) -> Option<[f64; 3]> {
    for col in 0..3 {
        let piv = (col..3).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))?;
        if a[piv][col].abs() < f64::EPSILON * 1e3 {
            return None;
        }
        a.swap(col, piv);
        b.swap(col, piv);
        for r in col + 1..3 {
            let f = a[r][col] / a[col][col];
            let pivot_row = a[col];
            for (x, p) in a[r].iter_mut().zip(pivot_row).skip(col) {
                *x -= f * p;
            }
            b[r] -= f * b[col];
        }
    }
    let mut x = [0.0; 3];
    for r in (0..3).rev() {
        let s: f64 = (r + 1..3).map(|c| a[r][c] * x[c]).sum();
        x[r] = (b[r] - s) / a[r][r];
    }
    x.iter().all(|e| e.is_finite()).then_some(x)
}

/// [`find_keypoints`] on whole stored layers: the reference for the banded search.
#[cfg(test)]
fn find_maxima(ii: &Integral, layers: &[Layer], p: &SurfParams) -> Vec<KeyPoint> {
    let per_octave = p.n_octave_layers + 2;
    let threshold = p.hessian_threshold as f32;
    let middle: Vec<(usize, usize)> = (0..p.n_octaves)
        .flat_map(|o| (1..=p.n_octave_layers).map(move |l| (o, o * per_octave + l)))
        .collect();
    let mut kps: Vec<KeyPoint> = middle
        .par_iter()
        .flat_map(|&(octave, li)| {
            let layer = &layers[li];
            let margin = layers[li + 1].margin() + 1;
            let end = layer.rows.saturating_sub(margin);
            (margin..end.max(margin))
                .into_par_iter()
                .with_min_len(16)
                .flat_map_iter(move |r| maxima_in_row(ii, layers, li, octave, r, margin, threshold))
        })
        .collect();
    kps.sort_by(keypoint_greater);
    kps
}

fn maxima_in_row(
    ii: &Integral,
    layers: &[Layer],
    li: usize,
    octave: usize,
    r: usize,
    margin: usize,
    threshold: f32,
) -> Vec<KeyPoint> {
    let layer = &layers[li];
    let (below, above) = (&layers[li - 1], &layers[li + 1]);
    let cols = layer.cols;
    let (size, step) = (layer.size, layer.step);
    let mut out = Vec::new();
    let rows = |dr: usize| {
        let k = r + dr - 1 - layer.row0;
        &layer.det[k * cols..(k + 1) * cols]
    };
    let (up, mid, down) = (rows(0), rows(1), rows(2));
    // Neighbour layers in the order they are checked: stored ones first, so that most
    // candidates are rejected before any direct evaluation of an unstored layer.
    let mut order = [(0usize, below), (2, above)];
    order.sort_by_key(|(_, l)| l.det.is_empty());
    let end = cols.saturating_sub(margin);
    const BLOCK: usize = 32;
    let scan = mid.get(margin..end).unwrap_or(&[]);
    for (b, block) in scan.chunks(BLOCK).enumerate() {
        // Most samples are below the threshold: one branch-free (vectorised) count per block.
        if block.iter().filter(|&&v| v > threshold).count() == 0 {
            continue;
        }
        let start = margin + b * BLOCK;
        for (c, &v) in block.iter().enumerate().map(|(k, v)| (start + k, v)) {
            if v <= threshold {
                continue;
            }
            let own = [&up[c - 1..c + 2], &mid[c - 1..c + 2], &down[c - 1..c + 2]];
            let own_max = own
                .iter()
                .flat_map(|s| s.iter())
                .enumerate()
                .all(|(k, &x)| k == 4 || v > x);
            if !own_max {
                continue;
            }
            // n[s][dy * 3 + dx]: the 3x3 neighbourhoods below, in and above this layer.
            let mut n = [[0.0f32; 9]; 3];
            for (dst, src) in n[1].chunks_exact_mut(3).zip(own) {
                dst.copy_from_slice(src);
            }
            let mut is_max = true;
            for (s, l) in order {
                for (k, x) in n[s].iter_mut().enumerate() {
                    *x = l.at(ii, r + k / 3 - 1, c + k % 3 - 1);
                }
                is_max = n[s].iter().all(|&x| v > x);
                if !is_max {
                    break;
                }
            }
            if !is_max {
                continue;
            }
            let Some(off) = interpolate(&n) else {
                continue;
            };
            // Top-left corner of the filter in the table, and the filter centre in pixel-centre
            // coordinates (pixel k spans [k - 0.5, k + 0.5]).
            let m = size / 2 / step;
            let (ti, tj) = (step * (r - m), step * (c - m));
            let half = (size - 1) as f64 * 0.5;
            let ds = (size - below.size) as f64;
            let (xx, yy, _) = layer.filter.eval(&ii.data, ti * ii.stride + tj);
            let trace = xx + yy;
            out.push(KeyPoint {
                x: (tj as f64 + half + off[0] * step as f64) as f32,
                y: (ti as f64 + half + off[1] * step as f64) as f32,
                size: (size as f64 + off[2] * ds).round() as f32,
                angle: -1.0,
                response: v,
                octave: octave as i32,
                laplacian: laplacian_sign(trace),
            });
        }
    }
    out
}

/// OpenCV's `KeypointGreater`: strongest first; ties by larger size, higher octave, larger
/// y, smaller x, so the order is deterministic whatever the thread schedule.
pub(crate) fn keypoint_greater(a: &KeyPoint, b: &KeyPoint) -> std::cmp::Ordering {
    b.response
        .total_cmp(&a.response)
        .then(b.size.total_cmp(&a.size))
        .then(b.octave.cmp(&a.octave))
        .then(b.y.total_cmp(&a.y))
        .then(a.x.total_cmp(&b.x))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::GrayImage;

    /// Direct evaluation of OpenCV's three-lobe patterns, box by box, for the fast path.
    fn reference_det(ii: &Integral, size: usize, ti: usize, tj: usize) -> f32 {
        let r = |k| scaled(k, size);
        let bx = |x0, y0, x1, y1| {
            ii.box_sum(tj + x0, ti + y0, tj + x1, ti + y1) / ((x1 - x0) * (y1 - y0)) as f32
        };
        let dx =
            bx(0, r(2), r(3), r(7)) - 2.0 * bx(r(3), r(2), r(6), r(7)) + bx(r(6), r(2), size, r(7));
        let dy =
            bx(r(2), 0, r(7), r(3)) - 2.0 * bx(r(2), r(3), r(7), r(6)) + bx(r(2), r(6), r(7), size);
        let dxy =
            bx(r(1), r(1), r(4), r(4)) - bx(r(5), r(1), r(8), r(4)) - bx(r(1), r(5), r(4), r(8))
                + bx(r(5), r(5), r(8), r(8));
        dx * dy - 0.81 * dxy * dxy
    }

    /// A textured test image, wide enough for several octaves and for row tails that are
    /// not a multiple of the kernel's lanes.
    fn textured(w: usize, h: usize) -> Vec<u8> {
        (0..w * h)
            .map(|i| ((i * 7919 + (i / w) * 31) % 256) as u8)
            .collect()
    }

    #[test]
    fn layers_match_direct_box_filters() {
        let (w, h) = (203, 150);
        let px = textured(w, h);
        let img = GrayImage::new(&px, w, h, w).unwrap();
        let ii = Integral::new(&img);
        let p = SurfParams {
            n_octaves: 4,
            ..Default::default()
        };
        let layers = build_layers_with(&ii, &p, true);
        assert_eq!(layers.len(), 20);
        let mut checked = 0;
        for (k, l) in layers.iter().enumerate() {
            // Only the middle layers of each octave are stored.
            assert_eq!(l.det.is_empty(), k % 5 == 0 || k % 5 == 4, "layer {k}");
            let m = l.margin();
            for r in 0..l.rows {
                for c in 0..l.cols {
                    let got = l.at(&ii, r, c);
                    let (ti, tj) = (
                        (r as isize - m as isize) * l.step as isize,
                        (c as isize - m as isize) * l.step as isize,
                    );
                    let inside = ti >= 0
                        && tj >= 0
                        && ti as usize + l.size <= h
                        && tj as usize + l.size <= w;
                    if inside {
                        let want = reference_det(&ii, l.size, ti as usize, tj as usize);
                        assert!(
                            (got - want).abs() <= 1e-3 * want.abs().max(10.0),
                            "size {} ({r},{c}): {got} vs {want}",
                            l.size
                        );
                        checked += 1;
                    } else {
                        assert_eq!(got, 0.0, "size {} ({r},{c}) outside", l.size);
                    }
                }
            }
        }
        // Octave 3 (step 8) has filters that fit, so the regrouped tables are exercised.
        assert!(layers[16..].iter().any(|l| l.samples_i > 0) && checked > 50_000);
    }

    /// Stored responses (row kernel, regrouped tables, AVX2 if the CPU has it), the
    /// portable kernel and direct evaluation agree to the bit: the maxima search mixes
    /// stored and directly evaluated layers, and keypoints must not depend on the CPU.
    #[test]
    fn stored_portable_and_direct_responses_are_bit_identical() {
        let (w, h) = (203, 150);
        let px = textured(w, h);
        let img = GrayImage::new(&px, w, h, w).unwrap();
        let ii = Integral::new(&img);
        let p = SurfParams::default();
        let fast = build_layers_with(&ii, &p, true);
        let portable = build_layers_with(&ii, &p, false);
        let mut nonzero = 0;
        for (a, b) in fast.iter().zip(&portable) {
            assert_eq!(a.det.len(), b.det.len());
            for (k, (x, y)) in a.det.iter().zip(&b.det).enumerate() {
                assert_eq!(x.to_bits(), y.to_bits(), "size {} sample {k}", a.size);
            }
            // Direct evaluation of the same layer, as for an unstored one.
            let direct = Layer::new(&ii, a.size, a.step);
            for r in 0..a.rows.min(a.det.len()) {
                for c in 0..a.cols {
                    let (x, y) = (a.at(&ii, r, c), direct.at(&ii, r, c));
                    assert_eq!(x.to_bits(), y.to_bits(), "size {} ({r},{c})", a.size);
                    nonzero += usize::from(x != 0.0);
                }
            }
        }
        assert!(nonzero > 10_000, "{nonzero}");
    }

    /// The banded search finds exactly the keypoints of a search over whole stored layers,
    /// for several layer counts (so that bands meet every kind of margin).
    #[test]
    fn banded_search_equals_whole_layers() {
        let (w, h) = (203, 150);
        let px: Vec<u8> = (0..w * h)
            .map(|i| {
                let (x, y) = ((i % w) as f32, (i / w) as f32);
                (128.0 + 90.0 * (x * 0.19).sin() * (y * 0.23).cos() + ((i * 7919) % 17) as f32)
                    as u8
            })
            .collect();
        let img = GrayImage::new(&px, w, h, w).unwrap();
        let ii = Integral::new(&img);
        for layers in [1, 3, 4] {
            let p = SurfParams {
                n_octave_layers: layers,
                hessian_threshold: 10.0,
                ..Default::default()
            };
            let whole = find_maxima(&ii, &build_layers_with(&ii, &p, true), &p);
            let banded = find_keypoints(&ii, &p);
            assert!(whole.len() > 50, "{}", whole.len());
            assert_eq!(whole, banded, "{layers} layers");
        }
    }

    #[test]
    fn interpolation_recovers_a_quadratic_peak() {
        // f = -(x - 0.3)² - 2 (y + 0.2)² - 0.5 (s - 0.4)², sampled on the 3x3x3 grid.
        let f = |x: f64, y: f64, s: f64| {
            10.0 - (x - 0.3).powi(2) - 2.0 * (y + 0.2).powi(2) - 0.5 * (s - 0.4).powi(2)
        };
        let mut n = [[0.0f32; 9]; 3];
        for (s, layer) in n.iter_mut().enumerate() {
            for (k, v) in layer.iter_mut().enumerate() {
                let (x, y) = ((k % 3) as f64 - 1.0, (k / 3) as f64 - 1.0);
                *v = f(x, y, s as f64 - 1.0) as f32;
            }
        }
        let off = interpolate(&n).unwrap();
        for (got, want) in off.iter().zip([0.3, -0.2, 0.4]) {
            assert!((got - want).abs() < 1e-4, "{off:?}");
        }
        // A flat neighbourhood is singular: rejected.
        assert!(interpolate(&[[1.0; 9]; 3]).is_none());
    }
}
