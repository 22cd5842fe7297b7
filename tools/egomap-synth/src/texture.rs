//! Textures for rendering: an 8-bit BGR image with its mip pyramid, and an integer
//! bilinear sampler that works on all three channels at once.
//!
//! Why integer and packed: the renderer takes one to ten bilinear samples per output pixel
//! (motion blur), so the sampler is the inner loop of the whole generator. A texel is
//! widened into one `u64` with a 21-bit lane per channel ([`Lanes`]); one multiply then
//! weights all three channels, and sums of up to 32 samples still fit in a lane. Integer
//! arithmetic also makes frames bit-identical on every machine.
//!
//! Why mip levels: walls far down a corridor and the end wall showing the next station are
//! minified many times; sampling the full-size texture there aliases (shimmering corners
//! the motion stage would track) and misses the cache on every tap. Each level halves the
//! previous one by 2 × 2 box averaging, as in classic mip-mapping (Williams 1983).
use crate::image::Image;

/// Three channels (B, G, R) packed in one `u64`, 21 bits apart. A lane holds a channel in
/// 8.8 fixed point (at most 255 × 256) or a sum of up to 32 such values.
pub(crate) type Lanes = u64;

/// Bit distance between lanes.
const LANE: u32 = 21;
/// The low 8 bits of every lane.
const M8: Lanes = 0xff | (0xff << LANE) | (0xff << (2 * LANE));
/// 128 in every lane: rounding before a right shift by 8.
const HALF: Lanes = 128 | (128 << LANE) | (128 << (2 * LANE));
/// A lane's full width.
const LANE_MASK: u64 = (1 << LANE) - 1;

/// Spreads the three bytes B, G, R at the bottom of `t` into lanes.
#[inline(always)]
fn spread(t: u64) -> Lanes {
    (t & 0xff) | ((t & 0xff00) << (LANE - 8)) | ((t & 0xff_0000) << (2 * LANE - 16))
}

/// An 8.8 colour (B, G, R, each 0..=255 × 256) as lanes.
#[cfg(test)]
fn lanes_from_rgb88(c: [u32; 3]) -> Lanes {
    c[0] as u64 | ((c[1] as u64) << LANE) | ((c[2] as u64) << (2 * LANE))
}

/// Lanes holding 8.8 values, rounded back to 8 bits per lane (still in lanes).
#[inline(always)]
fn round8(v: Lanes) -> Lanes {
    ((v + HALF) >> 8) & M8
}

/// 8.8 lanes rounded to 8-bit lanes (each 0..=255): the form [`LaneGrid`] stores.
#[inline(always)]
pub(crate) fn round8_lanes(v: Lanes) -> Lanes {
    round8(v)
}

/// Blends two 8.8 lane values: `a · (256 − w) / 256 + b · w / 256`, w in 0..=256.
#[inline(always)]
pub(crate) fn blend(a: Lanes, b: Lanes, w: u64) -> Lanes {
    round8(a) * (256 - w) + round8(b) * w
}

/// Scales an 8.8 lane value by `g / 256`, g in 0..=256.
#[inline(always)]
pub(crate) fn scale(a: Lanes, g: u64) -> Lanes {
    round8(a) * g
}

/// The three lanes of `v` divided by `n` (with `recip` = 2^24 / n, see [`reciprocal`]) and
/// by 256, rounded: the 8-bit average of `n` summed 8.8 samples.
#[inline(always)]
pub(crate) fn average8(v: Lanes, recip: u64) -> [u8; 3] {
    let ch = |k: u32| {
        let lane = (v >> (k * LANE)) & LANE_MASK;
        ((lane * recip + (1 << 31)) >> 32).min(255) as u8
    };
    [ch(0), ch(1), ch(2)]
}

/// `2^24 / n` rounded: with [`average8`], divides a sum of `n` 8.8 samples down to 8 bits.
pub(crate) fn reciprocal(n: usize) -> u64 {
    let n = n.max(1) as u64;
    ((1u64 << 24) + n / 2) / n
}

/// Most samples [`Lanes`] can sum without overflowing a lane.
pub(crate) const MAX_SUMMED: usize = 32;

/// One level of a pyramid: B, G, R bytes, row-major, followed by 8 bytes of padding so
/// that every texel can be read with one 8-byte load.
#[derive(Clone, Debug)]
pub(crate) struct Level {
    w: usize,
    h: usize,
    data: Vec<u8>,
    /// Largest coordinate (16.16 fixed point, texel corners at integers) whose bilinear
    /// footprint stays inside: keeps x0 + 1 < w.
    x_max: i64,
    y_max: i64,
}

impl Level {
    fn new(w: usize, h: usize, mut data: Vec<u8>) -> Level {
        data.extend_from_slice(&[0; 8]);
        Level {
            w,
            h,
            data,
            x_max: (((w.max(2) - 1) as i64) << 16) - 1,
            y_max: (((h.max(2) - 1) as i64) << 16) - 1,
        }
    }

    #[inline(always)]
    fn load(&self, i: usize) -> u64 {
        self.data
            .get(i..)
            .and_then(|s| s.first_chunk::<8>())
            .map_or(0, |b| u64::from_le_bytes(*b))
    }

    /// Bilinear sample at (x, y) in 16.16 fixed-point pixel coordinates of this level, pixel
    /// centres at i + 0.5, clamped to the edge. Returns 8.8 lanes.
    #[inline(always)]
    pub(crate) fn bilinear(&self, x: i64, y: i64) -> Lanes {
        let xf = (x - 0x8000).clamp(0, self.x_max);
        let yf = (y - 0x8000).clamp(0, self.y_max);
        let (x0, y0) = ((xf >> 16) as usize, (yf >> 16) as usize);
        let fx = ((xf >> 8) & 0xff) as u64;
        let fy = ((yf >> 8) & 0xff) as u64;
        let i = (y0 * self.w + x0) * 3;
        let top = self.load(i);
        // (A one-texel-high image, never built, would read the zero padding here.)
        let bot = self.load(i + self.w * 3);
        let t = spread(top) * (256 - fx) + spread(top >> 24) * fx;
        let b = spread(bot) * (256 - fx) + spread(bot >> 24) * fx;
        round8(t) * (256 - fy) + round8(b) * fy
    }
}

/// A rendered image kept as 8-bit lanes per pixel (see [`round8_lanes`]), for sampling
/// again: motion blur gathers taps from the sharp frame.
pub(crate) struct LaneGrid<'a> {
    pub(crate) w: usize,
    pub(crate) h: usize,
    pub(crate) data: &'a [Lanes],
}

impl LaneGrid<'_> {
    /// Bilinear sample as [`Level::bilinear`], returning 8.8 lanes.
    #[inline(always)]
    pub(crate) fn bilinear(&self, x: i64, y: i64) -> Lanes {
        let x_max = (((self.w.max(2) - 1) as i64) << 16) - 1;
        let y_max = (((self.h.max(2) - 1) as i64) << 16) - 1;
        let xf = (x - 0x8000).clamp(0, x_max);
        let yf = (y - 0x8000).clamp(0, y_max);
        let (x0, y0) = ((xf >> 16) as usize, (yf >> 16) as usize);
        let fx = ((xf >> 8) & 0xff) as u64;
        let fy = ((yf >> 8) & 0xff) as u64;
        let i = y0 * self.w + x0;
        let px = |k: usize| self.data.get(k).copied().unwrap_or(0);
        let t = px(i) * (256 - fx) + px(i + 1) * fx;
        let b = px(i + self.w) * (256 - fx) + px(i + self.w + 1) * fx;
        round8(t) * (256 - fy) + round8(b) * fy
    }
}

/// A texture and its mip pyramid (level 0 is the full image; each next one is half the
/// size, down to a few texels).
#[derive(Clone, Debug)]
pub(crate) struct Texture {
    levels: Vec<Level>,
}

/// The pyramid stops when a side would fall below this many texels.
const MIN_SIDE: usize = 4;

impl Texture {
    /// Builds the pyramid of `img`. `levels` caps its depth (1 = no mip levels).
    pub(crate) fn new(img: &Image, levels: usize) -> Texture {
        let mut out = vec![Level::new(img.width, img.height, img.data.clone())];
        while out.len() < levels.max(1) {
            let Some(prev) = out.last() else { break };
            if prev.w / 2 < MIN_SIDE || prev.h / 2 < MIN_SIDE {
                break;
            }
            let next = halve(prev);
            out.push(next);
        }
        Texture { levels: out }
    }

    /// Number of levels.
    #[cfg(test)]
    fn depth(&self) -> usize {
        self.levels.len()
    }

    /// Level `k` (clamped to the coarsest).
    #[inline(always)]
    pub(crate) fn level(&self, k: usize) -> &Level {
        &self.levels[k.min(self.levels.len() - 1)]
    }

    /// A copy of level 0 as an image.
    pub(crate) fn to_image(&self) -> Image {
        let l = &self.levels[0];
        Image {
            width: l.w,
            height: l.h,
            data: l.data[..l.w * l.h * 3].to_vec(),
        }
    }

    /// Bytes held.
    pub(crate) fn bytes(&self) -> usize {
        self.levels.iter().map(|l| l.data.len()).sum()
    }

    /// Trilinear sample: (x, y) are level-0 coordinates in 16.16 fixed point, `lod` the
    /// level of detail in 1/256 levels (0 = full size; each 256 halves the resolution).
    /// Blends the two nearest levels so that resolution changes smoothly as a surface
    /// recedes (no visible seam where the level switches).
    #[inline(always)]
    pub(crate) fn sample(&self, x: i64, y: i64, lod: i32) -> Lanes {
        if lod <= 0 {
            return self.levels[0].bilinear(x, y);
        }
        let k = (lod >> 8) as usize;
        let last = self.levels.len() - 1;
        if k >= last {
            let s = last as u32;
            return self.levels[last].bilinear(x >> s, y >> s);
        }
        let w = (lod & 0xff) as u64;
        let a = self.levels[k].bilinear(x >> k, y >> k);
        if w == 0 {
            return a;
        }
        let b = self.levels[k + 1].bilinear(x >> (k + 1), y >> (k + 1));
        blend(a, b, w)
    }
}

/// Halves a level by averaging 2 × 2 blocks (the odd last row or column is dropped:
/// at most one texel of the finer level, invisible at the coarser one).
fn halve(l: &Level) -> Level {
    let (w, h) = (l.w / 2, l.h / 2);
    let mut data = Vec::with_capacity(w * h * 3 + 8);
    let row = l.w * 3;
    for y in 0..h {
        let r0 = &l.data[2 * y * row..2 * y * row + row];
        let r1 = &l.data[(2 * y + 1) * row..(2 * y + 1) * row + row];
        for x in 0..w {
            for c in 0..3 {
                let i = 6 * x + c;
                let s = r0[i] as u32 + r0[i + 3] as u32 + r1[i] as u32 + r1[i + 3] as u32;
                data.push(((s + 2) / 4) as u8);
            }
        }
    }
    Level::new(w, h, data)
}

/// log2 of a positive finite `x`, piecewise linear between powers of two (exact at them,
/// off by at most 0.086): level-of-detail selection needs no more, and it costs two
/// instructions instead of a libm call.
#[inline(always)]
pub(crate) fn fast_log2(x: f32) -> f32 {
    let bits = x.max(1e-30).to_bits() as i32;
    (bits - (127 << 23)) as f32 * (1.0 / (1u32 << 23) as f32)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn image(w: usize, h: usize, f: impl Fn(usize, usize, usize) -> u8) -> Image {
        let mut data = Vec::with_capacity(w * h * 3);
        for y in 0..h {
            for x in 0..w {
                for c in 0..3 {
                    data.push(f(x, y, c));
                }
            }
        }
        Image {
            width: w,
            height: h,
            data,
        }
    }

    /// The obvious floating-point bilinear sample (pixel centres at i + 0.5, clamped).
    fn reference(img: &Image, x: f64, y: f64) -> [f64; 3] {
        let x = (x - 0.5).clamp(0.0, img.width as f64 - 1.0);
        let y = (y - 0.5).clamp(0.0, img.height as f64 - 1.0);
        let (x0, y0) = (
            (x.floor() as usize).min(img.width - 2),
            (y.floor() as usize).min(img.height - 2),
        );
        let (fx, fy) = (x - x0 as f64, y - y0 as f64);
        let p = |x: usize, y: usize, c: usize| img.data[(y * img.width + x) * 3 + c] as f64;
        [0, 1, 2].map(|c| {
            let t = p(x0, y0, c) * (1.0 - fx) + p(x0 + 1, y0, c) * fx;
            let b = p(x0, y0 + 1, c) * (1.0 - fx) + p(x0 + 1, y0 + 1, c) * fx;
            t + (b - t) * fy
        })
    }

    fn to_fx(v: f64) -> i64 {
        (v * 65536.0).round() as i64
    }

    /// Largest error of the integer sampler against the float reference over points
    /// inside, on the edges and outside the image (clamped).
    fn worst_error(img: &Image) -> f64 {
        let tex = Texture::new(img, 1);
        let mut worst: f64 = 0.0;
        for i in 0..4000 {
            let x = -3.0 + (i as f64 * 0.6180339) % (img.width as f64 + 6.0);
            let y = -3.0 + (i as f64 * 0.4142135) % (img.height as f64 + 6.0);
            let got = average8(tex.level(0).bilinear(to_fx(x), to_fx(y)), reciprocal(1));
            let want = reference(img, x, y);
            for c in 0..3 {
                worst = worst.max((got[c] as f64 - want[c]).abs());
            }
        }
        worst
    }

    #[test]
    fn bilinear_matches_the_float_reference() {
        // Photo-like content (neighbours differ by a few levels): within one level, the
        // final rounding plus a little from the 8-bit weights.
        let smooth = image(37, 23, |x, y, c| (x * 2 + y * 3 + c * 20) as u8);
        let e = worst_error(&smooth);
        assert!(e <= 1.05, "smooth: worst error {e}");
        // Hard steps (up to 255 between neighbours): the weights are quantised to 1/256 in
        // x and y, so the bound grows to 1 + 2 · 255 / 256 levels.
        let hard = image(37, 23, |x, y, c| ((x * 37 + y * 91 + c * 50) % 256) as u8);
        let e = worst_error(&hard);
        assert!(e <= 1.0 + 2.0 * 255.0 / 256.0, "hard: worst error {e}");
    }

    #[test]
    fn sums_of_samples_average_back_exactly() {
        let img = image(8, 8, |x, y, c| {
            [17u8, 200, 255][c].wrapping_add((x + y) as u8)
        });
        let tex = Texture::new(&img, 1);
        for n in [1usize, 3, 7, 10, MAX_SUMMED] {
            let mut acc = 0;
            for _ in 0..n {
                // Texel centre: exact.
                acc += tex.level(0).bilinear(to_fx(2.5), to_fx(5.5));
            }
            assert_eq!(average8(acc, reciprocal(n)), img.get(2, 5), "n = {n}");
        }
    }

    #[test]
    fn mip_levels_average_blocks_and_trilinear_blends_between_them() {
        // Columns alternate black and white: level 1 is flat grey.
        let img = image(64, 32, |x, _, _| if x % 2 == 0 { 0 } else { 255 });
        let tex = Texture::new(&img, 8);
        assert_eq!(tex.depth(), 4); // 64x32, 32x16, 16x8, 8x4
        assert_eq!(tex.level(1).w, 32);
        let g = average8(tex.level(1).bilinear(to_fx(7.3), to_fx(3.9)), reciprocal(1));
        assert_eq!(g, [128, 128, 128]);
        // Halfway between level 0 at a black texel centre and grey level 1.
        let s = average8(tex.sample(to_fx(10.5), to_fx(8.5), 128), reciprocal(1));
        assert!((s[0] as i32 - 64).abs() <= 1, "{s:?}");
        // Beyond the coarsest level: the coarsest.
        let s = average8(tex.sample(to_fx(10.5), to_fx(8.5), 256 * 20), reciprocal(1));
        assert_eq!(s, [128, 128, 128]);
    }

    #[test]
    fn fast_log2_is_close() {
        for &x in &[0.01f32, 0.5, 1.0, 1.5, 2.0, 3.0, 100.0, 1e6] {
            assert!((fast_log2(x) - x.log2()).abs() < 0.09, "{x}");
        }
    }

    #[test]
    fn blend_and_scale_are_exact_at_the_ends() {
        let a = lanes_from_rgb88([10 << 8, 20 << 8, 30 << 8]);
        let b = lanes_from_rgb88([200 << 8, 100 << 8, 0]);
        assert_eq!(average8(blend(a, b, 0), reciprocal(1)), [10, 20, 30]);
        assert_eq!(average8(blend(a, b, 256), reciprocal(1)), [200, 100, 0]);
        assert_eq!(average8(scale(b, 128), reciprocal(1)), [100, 50, 0]);
    }
}
