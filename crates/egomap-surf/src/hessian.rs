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

/// Rows of a response layer computed per parallel task: big enough to amortise the task,
/// small enough to balance five octave-0 layers over two cores.
const ROWS_PER_TASK: usize = 16;

/// Relative weight of the mixed derivative in the determinant, `(|L_xy|_F |D_xx|_F /
/// |L_xx|_F |D_xy|_F)² = 0.9²` (Bay et al. 2008, eq. 4; OpenCV uses the same 0.81).
const DXY_WEIGHT: f32 = 0.81;

/// One axis-aligned box of a filter, as offsets of its four corners in the integral table
/// from the filter's top-left corner, and its weight (sign / lobe area).
#[derive(Debug, Clone, Copy)]
struct BoxOff {
    o00: usize,
    o01: usize,
    o10: usize,
    o11: usize,
    w: f32,
}

impl BoxOff {
    fn new(stride: usize, x0: usize, y0: usize, x1: usize, y1: usize, w: f32) -> Self {
        Self {
            o00: y0 * stride + x0,
            o01: y0 * stride + x1,
            o10: y1 * stride + x0,
            o11: y1 * stride + x1,
            w,
        }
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
    fn new(size: usize, stride: usize) -> Self {
        let r = |k| scaled(k, size);
        let lobe = (r(3) * (r(7) - r(2))) as f32;
        let quad = ((r(4) - r(1)) * (r(4) - r(1))) as f32;
        Self {
            dxx: [
                BoxOff::new(stride, 0, r(2), size, r(7), 1.0 / lobe),
                BoxOff::new(stride, r(3), r(2), r(6), r(7), -3.0 / lobe),
            ],
            dyy: [
                BoxOff::new(stride, r(2), 0, r(7), size, 1.0 / lobe),
                BoxOff::new(stride, r(2), r(3), r(7), r(6), -3.0 / lobe),
            ],
            dxy: [
                BoxOff::new(stride, r(1), r(1), r(4), r(4), 1.0 / quad),
                BoxOff::new(stride, r(5), r(1), r(8), r(4), -1.0 / quad),
                BoxOff::new(stride, r(1), r(5), r(4), r(8), -1.0 / quad),
                BoxOff::new(stride, r(5), r(5), r(8), r(8), 1.0 / quad),
            ],
        }
    }

    /// `(Dxx, Dyy, Dxy)` with the filter's top-left corner at table index `p`.
    #[inline]
    fn eval(&self, d: &[u32], p: usize) -> (f32, f32, f32) {
        let one = |b: &BoxOff| {
            let s = d[p + b.o11]
                .wrapping_sub(d[p + b.o01])
                .wrapping_sub(d[p + b.o10])
                .wrapping_add(d[p + b.o00]);
            b.w * (s as i32 as f32)
        };
        let sum = |bs: &[BoxOff]| bs.iter().map(one).sum::<f32>();
        (sum(&self.dxx), sum(&self.dyy), sum(&self.dxy))
    }
}

/// Adds `b.w` times the box sums of `acc.len()` consecutive filter positions (one table
/// column apart), starting at table index `base`: four shifted slices, which the compiler
/// vectorises.
/// `first` overwrites `acc` (as adding to zeros would, without the zeroing pass).
#[inline]
fn add_box(acc: &mut [f32], d: &[u32], base: usize, b: &BoxOff, first: bool) {
    let n = acc.len();
    let a = &d[base + b.o00..][..n];
    let bb = &d[base + b.o01..][..n];
    let c = &d[base + b.o10..][..n];
    let e = &d[base + b.o11..][..n];
    let sums = a.iter().zip(bb).zip(c).zip(e).map(|(((a, bb), c), e)| {
        let s = e.wrapping_sub(*bb).wrapping_sub(*c).wrapping_add(*a);
        b.w * (s as i32 as f32)
    });
    if first {
        // `0 + v`, not `v`: a -0 sum becomes +0 as when adding to zeros (bit-identical layers).
        acc.iter_mut().zip(sums).for_each(|(o, v)| *o = 0.0 + v);
    } else {
        acc.iter_mut().zip(sums).for_each(|(o, v)| *o += v);
    }
}

/// One layer of Hessian determinants.
///
/// Sample `(r, c)` is the filter whose top-left corner is at table position
/// `((r - margin) * step, (c - margin) * step)`, `margin = (size / 2) / step`, so that every
/// layer of an octave is aligned on the same image positions (OpenCV's layout). Samples
/// whose filter leaves the image are 0.
#[derive(Debug)]
pub(crate) struct Layer {
    pub(crate) size: usize,
    pub(crate) step: usize,
    pub(crate) rows: usize,
    pub(crate) cols: usize,
    pub(crate) det: Vec<f32>,
}

impl Layer {
    fn new(ii: &Integral, size: usize, step: usize) -> Self {
        let rows = ii.height / step;
        let cols = ii.width / step;
        Self {
            size,
            step,
            rows,
            cols,
            det: vec![0.0; rows * cols],
        }
    }

    fn margin(&self) -> usize {
        (self.size / 2) / self.step
    }

    /// Fills `det` (in parallel over row blocks).
    fn compute(&mut self, ii: &Integral) {
        if self.size > ii.height || self.size > ii.width || self.cols == 0 {
            return;
        }
        let (size, step, cols) = (self.size, self.step, self.cols);
        let samples_i = 1 + (ii.height - size) / step;
        let samples_j = 1 + (ii.width - size) / step;
        let margin = self.margin();
        let filter = HessianFilter::new(size, ii.stride);
        let d = &ii.data;
        self.det
            .par_chunks_mut(cols * ROWS_PER_TASK)
            .enumerate()
            .for_each(|(chunk, out)| {
                // Octaves above the first sample every `step` columns. Gathering strided
                // table entries costs about three times the vectorised contiguous pass, so the
                // filters are evaluated at every column from the first sample to the last and
                // every `step`-th kept: the same sums in the same order, about half the
                // instructions of a strided gather for steps 2 and 4.
                let full = (samples_j - 1) * step + 1;
                let mut dxx = vec![0.0f32; full];
                let mut dyy = vec![0.0f32; full];
                let mut dxy = vec![0.0f32; full];
                for (k, row) in out.chunks_mut(cols).enumerate() {
                    let r = chunk * ROWS_PER_TASK + k;
                    let Some(i) = r.checked_sub(margin).filter(|&i| i < samples_i) else {
                        continue;
                    };
                    let base = i * step * ii.stride;
                    for (acc, boxes) in [
                        (&mut dxx, &filter.dxx[..]),
                        (&mut dyy, &filter.dyy[..]),
                        (&mut dxy, &filter.dxy[..]),
                    ] {
                        for (k, b) in boxes.iter().enumerate() {
                            add_box(acc, d, base, b, k == 0);
                        }
                    }
                    let n = samples_j.min(cols - margin);
                    let picked = dxx
                        .iter()
                        .step_by(step)
                        .zip(dyy.iter().step_by(step))
                        .zip(dxy.iter().step_by(step));
                    for (o, ((xx, yy), xy)) in row[margin..margin + n].iter_mut().zip(picked) {
                        *o = xx * yy - DXY_WEIGHT * xy * xy;
                    }
                }
            });
    }
}

/// All `(n_octave_layers + 2) * n_octaves` response layers.
pub(crate) fn build_layers(ii: &Integral, p: &SurfParams) -> Vec<Layer> {
    let per_octave = p.n_octave_layers + 2;
    let mut layers: Vec<Layer> = (0..p.n_octaves)
        .flat_map(|o| {
            (0..per_octave).map(move |l| ((HAAR_SIZE0 + HAAR_SIZE_INC * l) << o, 1usize << o))
        })
        .map(|(size, step)| Layer::new(ii, size, step))
        .collect();
    layers.par_iter_mut().for_each(|l| l.compute(ii));
    layers
}

/// Newton step of the quadratic fit to the 3x3x3 neighbourhood `n[s][y * 3 + x]` (Brown
/// and Lowe 2002, as in OpenCV's `interpolateKeypoint`): the offset `(dx, dy, ds)` in
/// samples, or `None` when the system is singular or the peak is more than one sample away.
fn interpolate(n: &[[f32; 9]; 3]) -> Option<[f64; 3]> {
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

/// Scale-space maxima above the threshold in the middle layers, interpolated, sorted by
/// OpenCV's `KeypointGreater` (response, then size, octave, position).
pub(crate) fn find_maxima(ii: &Integral, layers: &[Layer], p: &SurfParams) -> Vec<KeyPoint> {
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
                .with_min_len(ROWS_PER_TASK)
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
    let row = &layer.det[r * cols..(r + 1) * cols];
    for (c, &v) in row
        .iter()
        .enumerate()
        .take(cols.saturating_sub(margin))
        .skip(margin)
    {
        if v <= threshold {
            continue;
        }
        let mut n = [[0.0f32; 9]; 3];
        for (s, l) in [below, layer, above].into_iter().enumerate() {
            for dy in 0..3 {
                let base = (r + dy - 1) * cols + c - 1;
                n[s][dy * 3..dy * 3 + 3].copy_from_slice(&l.det[base..base + 3]);
            }
        }
        let is_max = n
            .iter()
            .flatten()
            .enumerate()
            .all(|(k, &x)| k == 13 || v > x);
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
        let (xx, yy, _) = HessianFilter::new(size, ii.stride).eval(&ii.data, ti * ii.stride + tj);
        let trace = xx + yy;
        out.push(KeyPoint {
            x: (tj as f64 + half + off[0] * step as f64) as f32,
            y: (ti as f64 + half + off[1] * step as f64) as f32,
            size: (size as f64 + off[2] * ds).round() as f32,
            angle: -1.0,
            response: v,
            octave: octave as i32,
            laplacian: if trace > 0.0 {
                1
            } else if trace < 0.0 {
                -1
            } else {
                0
            },
        });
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

    #[test]
    fn layers_match_direct_box_filters() {
        let (w, h) = (97, 80);
        let px: Vec<u8> = (0..w * h)
            .map(|i| ((i * 7919 + (i / w) * 31) % 256) as u8)
            .collect();
        let img = GrayImage::new(&px, w, h, w).unwrap();
        let ii = Integral::new(&img);
        let p = SurfParams {
            n_octaves: 3,
            ..Default::default()
        };
        let layers = build_layers(&ii, &p);
        assert_eq!(layers.len(), 15);
        for l in &layers {
            let m = l.margin();
            for r in 0..l.rows {
                for c in 0..l.cols {
                    let got = l.det[r * l.cols + c];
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
                    } else {
                        assert_eq!(got, 0.0, "size {} ({r},{c}) outside", l.size);
                    }
                }
            }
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
