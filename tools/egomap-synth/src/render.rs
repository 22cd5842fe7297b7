//! Rendering: panoramas and corridor tiles built once from the photos (with mip pyramids),
//! then per frame a warp of the panorama (visits) or a ray-cast corridor (walks), motion
//! blur by averaging sub-frame poses, lighting, vignetting, sensor noise and occluding
//! hands. Our own integer sampler ([`crate::texture`]), rows stepped incrementally, rows
//! in parallel with rayon: deterministic and fast.
use std::path::PathBuf;
use std::sync::LazyLock;

use rayon::prelude::*;

use crate::image::{default_data_dir, Image, PhotoCache};
use crate::plan::{Gaze, Light, Plan, Pose, WalkPose};
use crate::rng::{key, mix, Rng};
use crate::texture::{
    average8, blend, fast_log2, reciprocal, round8_lanes, scale, LaneGrid, Lanes, Texture,
    MAX_SUMMED,
};
use crate::world::World;
use crate::{Error, Result};

/// Version of the renderer's output: bumped whenever the same plan and parameters would
/// give different pixels, so that cached videos ([`crate::cached_video`]) are rendered
/// afresh. 2: integer sampler with mip levels, walks blurred along per-pixel motion.
pub(crate) const RENDER_VERSION: u32 = 2;

/// How to render: output size and rate, duration, which video, nuisances, codec.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderParams {
    /// Frame width, pixels. Default 640.
    pub width: u32,
    /// Frame height, pixels. Default 360.
    pub height: u32,
    /// Frames per second. Default 25 (the paper's GoPro footage, SPEC §4).
    pub fps: f64,
    /// Length of the video, minutes. Default 10.
    pub minutes: f64,
    /// Which video ("morning") of the world: each has its own route and lighting of the
    /// day. Default 0.
    pub video: u32,
    /// Folder holding `photos/` (see `tools/scripts/fetch-data.sh`). Default: `$EGOMAP_DATA`,
    /// else the workspace's `data/`.
    pub data_dir: Option<PathBuf>,
    /// Average sub-frame poses over the shutter interval. Default true.
    pub motion_blur: bool,
    /// Shutter open time as a fraction of the frame interval. Default 0.5 (1/50 s at
    /// 25 fps, a typical indoor auto-exposure).
    pub shutter: f64,
    /// Sensor noise, multiples of the default (read noise 1.5 DN plus shot noise, rising
    /// when exposure is low). Default 1; 0 turns it off.
    pub noise: f64,
    /// Darkening at the image corners (fraction). Default 0.25, a wide-angle lens.
    pub vignetting: f64,
    /// Draw occluding hands where the plan has them. Default false.
    pub hands: bool,
    /// Codec for video files; None picks the best that works here (H.264 if available).
    pub codec: Option<egomap_opencv::writer::Codec>,
    /// Largest panorama height in pixels (memory bound for big outputs). Default 1400.
    pub max_panorama_height: u32,
}

impl Default for RenderParams {
    fn default() -> Self {
        RenderParams {
            width: 640,
            height: 360,
            fps: 25.0,
            minutes: 10.0,
            video: 0,
            data_dir: None,
            motion_blur: true,
            shutter: 0.5,
            noise: 1.0,
            vignetting: 0.25,
            hands: false,
            codec: None,
            max_panorama_height: 1400,
        }
    }
}

impl RenderParams {
    /// Checks ranges.
    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(Error::InvalidParams(m));
        if !(32..=7680).contains(&self.width) || !(32..=4320).contains(&self.height) {
            return bad(format!(
                "size {}x{} (32..7680 × 32..4320)",
                self.width, self.height
            ));
        }
        if self.width % 2 != 0 || self.height % 2 != 0 {
            return bad(format!(
                "size {}x{} must be even (4:2:0 codecs)",
                self.width, self.height
            ));
        }
        if !(self.fps >= 1.0 && self.fps <= 240.0) {
            return bad(format!("fps {}", self.fps));
        }
        if !(self.minutes > 0.0
            && self.minutes.is_finite()
            && self.minutes * 60.0 * self.fps < 1e10)
        {
            return bad(format!("minutes {}", self.minutes));
        }
        if !(0.0..=1.0).contains(&self.shutter) || !(0.0..=10.0).contains(&self.noise) {
            return bad(format!("shutter {} / noise {}", self.shutter, self.noise));
        }
        if !(0.0..0.9).contains(&self.vignetting) {
            return bad(format!("vignetting {}", self.vignetting));
        }
        if self.max_panorama_height < 64 {
            return bad(format!("max_panorama_height {}", self.max_panorama_height));
        }
        Ok(())
    }

    /// Number of frames of the video.
    pub fn frame_count(&self) -> u64 {
        ((self.minutes * 60.0 * self.fps).round() as u64).max(1)
    }

    pub(crate) fn data_dir(&self) -> PathBuf {
        self.data_dir.clone().unwrap_or_else(default_data_dir)
    }
}

/// Distance from the camera at which a station's view fills the frame, metres: the view
/// surface is "a few metres away", and the corridor's cross-section is sized so
/// its end wall fills the frame from there.
const VIEW_DISTANCE_M: f64 = 2.7;

/// Geometry of the output camera and corridor, derived from world and size.
#[derive(Clone, Debug)]
pub(crate) struct Geometry {
    w: usize,
    h: usize,
    /// Focal length, pixels.
    f: f64,
    /// Panorama pixels per output pixel at zoom 1.
    s0: f64,
    /// Panorama pixels per panorama unit.
    pano_scale: f64,
    /// Corridor half width and half height, metres.
    half_w: f64,
    half_h: f64,
}

impl Geometry {
    fn new(world: &World, params: &RenderParams) -> Geometry {
        let (w, h) = (params.width as usize, params.height as usize);
        // The vertical field of view is the 16:9 one of the configured horizontal field.
        let tan_v = (world.camera.hfov_deg.to_radians() / 2.0).tan() * 9.0 / 16.0;
        let f = (h as f64 / 2.0) / tan_v;
        let pano_scale =
            (h as f64 / world.camera.view_height).min(params.max_panorama_height as f64);
        let s0 = world.camera.view_height * pano_scale / h as f64;
        Geometry {
            w,
            h,
            f,
            s0,
            pano_scale,
            half_w: VIEW_DISTANCE_M * (w as f64 / 2.0) / f,
            half_h: VIEW_DISTANCE_M * (h as f64 / 2.0) / f,
        }
    }
}

/// Everything built from the photos for one world at one output size: the station
/// panoramas and the corridor tiles, each with its mip pyramid. Shared by all videos of
/// the world.
#[derive(Debug)]
pub struct Assets {
    geometry: Geometry,
    panoramas: Vec<Texture>,
    /// Wall, floor and ceiling versions of each corridor tile.
    tiles: [Vec<Texture>; 3],
    tile_px: usize,
}

/// Mip levels kept per texture: enough for the end wall of the longest corridor (38 m
/// seen from 2.7 m is 14× smaller: 4 levels) with room to spare.
const MIP_LEVELS: usize = 7;

impl Assets {
    /// Decodes the photos the world uses and composes panoramas and tiles at the scale
    /// `params` needs.
    pub fn load(world: &World, params: &RenderParams) -> Result<Assets> {
        world.validate()?;
        params.validate()?;
        let geometry = Geometry::new(world, params);
        let mut photos = PhotoCache::new(params.data_dir());
        let ph = geometry.pano_scale.round().max(8.0) as usize;
        let mut panoramas = Vec::with_capacity(world.stations.len());
        for st in &world.stations {
            let pano = build_panorama(st, ph, &mut photos)?;
            panoramas.push(Texture::new(&pano, MIP_LEVELS));
        }
        // Tile resolution: nearest wall points are about VIEW_DISTANCE_M / 1.5 away at the
        // image corners; resolve them at about one texel per pixel.
        let tile_px = ((2.0 * geometry.half_h * geometry.f / (VIEW_DISTANCE_M / 1.5)).round()
            as usize)
            .clamp(64, 768);
        let mut walls = Vec::new();
        let mut floors = Vec::new();
        let mut ceilings = Vec::new();
        let mut r = Rng::new(world.seed, "tiles", 0);
        for crop in &world.corridor_tiles {
            let photo = photos.get(&crop.photo, (tile_px as f64 / crop.scale) as usize)?;
            let mut tile = photo.crop_resized(crop, 1.0, tile_px, tile_px)?;
            // Wall paint: many of the corridor photos are grey; give each a tint.
            let tint =
                [r.range(0.85, 1.1), r.range(0.9, 1.05), r.range(0.85, 1.15)].map(|g| g as f32);
            let mut floor = tile.clone();
            floor.tone([0.55, 0.55, 0.6], 0.35);
            let mut ceiling = tile.clone();
            ceiling.tone([1.0, 1.0, 1.0], 0.65);
            tile.tone(tint, 0.0);
            walls.push(Texture::new(&tile, MIP_LEVELS));
            floors.push(Texture::new(&floor, MIP_LEVELS));
            ceilings.push(Texture::new(&ceiling, MIP_LEVELS));
        }
        Ok(Assets {
            geometry,
            panoramas,
            tiles: [walls, floors, ceilings],
            tile_px,
        })
    }

    /// The composed panorama of station `i` at full resolution (a copy, for looking at).
    pub fn panorama(&self, i: usize) -> Option<Image> {
        self.panoramas.get(i).map(Texture::to_image)
    }

    /// Output size these assets were built for.
    pub fn size(&self) -> (u32, u32) {
        (self.geometry.w as u32, self.geometry.h as u32)
    }

    /// Approximate memory held, bytes (panoramas and tiles with their mip levels).
    pub fn bytes(&self) -> usize {
        self.panoramas.iter().map(Texture::bytes).sum::<usize>()
            + self
                .tiles
                .iter()
                .flatten()
                .map(Texture::bytes)
                .sum::<usize>()
    }
}

fn build_panorama(st: &crate::world::Station, ph: usize, photos: &mut PhotoCache) -> Result<Image> {
    let pw = (st.width * ph as f64).round() as usize;
    let mut pano = Image::filled(pw, ph, [90, 100, 110]);
    // Neighbouring photos cross-fade over this many units.
    let overlap = 0.06;
    for (i, piece) in st.pieces.iter().enumerate() {
        let x0 = (piece.x0 - if i > 0 { overlap } else { 0.0 }).max(0.0);
        let x1 = (piece.x1 + overlap).min(st.width);
        let (px0, px1) = (
            (x0 * ph as f64).round() as i64,
            (x1 * ph as f64).round() as i64,
        );
        let w = (px1 - px0).max(1) as usize;
        let photo = photos.get(&piece.crop.photo, (ph as f64 / piece.crop.scale) as usize)?;
        let img = photo.crop_resized(&piece.crop, (x1 - x0).max(0.01), w, ph)?;
        let ramp = (2.0 * overlap * ph as f64).max(1.0) as f32;
        let first = i == 0;
        pano.blend_from(&img, px0, 0, |x, _| {
            if first {
                1.0
            } else {
                (x as f32 / ramp).min(1.0)
            }
        });
    }
    for patch in &st.patches {
        let hpx = (patch.height * ph as f64).round().max(2.0) as usize;
        let wpx = (patch.height * patch.aspect * ph as f64).round().max(2.0) as usize;
        let photo = photos.get(&patch.crop.photo, (hpx as f64 / patch.crop.scale) as usize)?;
        let img = photo.crop_resized(&patch.crop, patch.aspect, wpx, hpx)?;
        let cx = (patch.cx * ph as f64).round() as i64;
        let cy = (patch.cy * ph as f64).round() as i64;
        if patch.framed {
            let border = (hpx / 18).max(2);
            let frame = Image::filled(wpx + 2 * border, hpx + 2 * border, [28, 28, 30]);
            pano.blend_from(
                &frame,
                cx - (wpx / 2 + border) as i64,
                cy - (hpx / 2 + border) as i64,
                |_, _| 1.0,
            );
        }
        // A one-pixel soft edge so pasted photos do not look cut out with scissors.
        let (ww, hh) = (wpx as f32, hpx as f32);
        pano.blend_from(
            &img,
            cx - (wpx / 2) as i64,
            cy - (hpx / 2) as i64,
            |x, y| {
                let d = (x as f32 + 0.5)
                    .min(ww - x as f32 - 0.5)
                    .min(y as f32 + 0.5)
                    .min(hh - y as f32 - 0.5);
                d.clamp(0.0, 1.0)
            },
        );
    }
    Ok(pano)
}

/// 16.16 fixed point of a texture coordinate. `as` saturates, so coordinates far outside
/// any texture stay far outside (and are clamped by the sampler), never wrap.
#[inline(always)]
fn fx(v: f32) -> i64 {
    (v * 65536.0) as i64
}

/// Level of detail in 1/256 levels for a footprint of `area` texels² per output pixel:
/// the level whose texels are as large as the footprint (√area texels across).
#[inline(always)]
fn lod_of_area(area: f32) -> i32 {
    (0.5 * fast_log2(area) * 256.0) as i32
}

/// [`lod_of_area`] of `num / den` without the division (log2 of a ratio is a difference).
#[inline(always)]
fn lod_of_ratio(num: f32, den: f32) -> i32 {
    (0.5 * (fast_log2(num) - fast_log2(den)) * 256.0) as i32
}

/// Added to the level of detail of corridor faces, in 1/256 levels. Isotropic mip-mapping
/// picks one level per pixel; on a receding wall the footprint is long along the corridor
/// and short across it, and their geometric mean (√area) blurs across a little and aliases
/// along a little. A quarter level leans towards blur: shimmering texture would give the
/// motion stage spurious tracks.
const WALL_LOD_BIAS: i32 = 64;

/// Levels of detail below this (1/8 level, 1/256 units) are sampled from level 0 alone: a
/// visit's lean-in zoom of under a percent minifies by far less than a level.
const LOD_EPS: i32 = 32;

/// A pose prepared for sampling rows of the output image.
enum Prepared<'a> {
    Look(Affine<'a>),
    Walk(Box<WalkCtx<'a>>),
}

/// Output pixel (relative to the image centre) to panorama pixel: a rotation and scale
/// (roll and zoom) plus the gaze point.
#[derive(Clone, Copy)]
struct Affine<'a> {
    pano: &'a Texture,
    ox: f32,
    oy: f32,
    a: f32,
    b: f32,
    /// Panorama texels per output pixel, squared (the footprint area at zoom 1).
    area: f32,
}

impl<'a> Affine<'a> {
    fn new(pano: &'a Texture, g: &Gaze, geo: &Geometry) -> Self {
        let s = geo.s0 / g.zoom;
        Affine {
            pano,
            ox: (g.x * geo.pano_scale) as f32,
            oy: (g.y * geo.pano_scale) as f32,
            a: (g.roll.cos() * s) as f32,
            b: (g.roll.sin() * s) as f32,
            area: (s * s) as f32,
        }
    }

    /// Sample at output pixel offset (px, py) from the centre, `lod` as [`Texture::sample`].
    #[inline(always)]
    fn sample(&self, px: f32, py: f32, lod: i32) -> Lanes {
        self.pano.sample(
            fx(self.ox + self.a * px - self.b * py),
            fx(self.oy + self.b * px + self.a * py),
            lod,
        )
    }

    /// Adds one row of samples to `acc`: `py` is the row's offset from the image centre,
    /// `px0` the first pixel's. The panorama position moves by a constant step per pixel,
    /// so the row is stepped in fixed point (no per-pixel float work).
    fn add_row(&self, px0: f64, py: f64, acc: &mut [Lanes]) {
        let (ox, oy, a, b) = (self.ox as f64, self.oy as f64, self.a as f64, self.b as f64);
        let x0 = ((ox + a * px0 - b * py) * 65536.0).round() as i64;
        let y0 = ((oy + b * px0 + a * py) * 65536.0).round() as i64;
        let (dx, dy) = ((a * 65536.0).round() as i64, (b * 65536.0).round() as i64);
        let lod = lod_of_area(self.area);
        if lod <= LOD_EPS {
            // Visits: the panorama is never minified (s0 ≤ 1), so level 0 only.
            let level = self.pano.level(0);
            for (i, s) in acc.iter_mut().enumerate() {
                let i = i as i64;
                *s += level.bilinear(x0 + i * dx, y0 + i * dy);
            }
        } else {
            for (i, s) in acc.iter_mut().enumerate() {
                let i = i as i64;
                *s += self.pano.sample(x0 + i * dx, y0 + i * dy, lod);
            }
        }
    }
}

/// One sub-frame pose of a walk down a corridor, prepared for ray casting: the corridor is
/// a box (side walls at x = ±half_w, floor and ceiling at y = ±half_h, end wall at end_z)
/// and each pixel's ray hits one of its faces.
struct WalkCtx<'a> {
    rot: [[f32; 3]; 3],
    pos: [f32; 3],
    inv_f: f32,
    half_w: f32,
    half_h: f32,
    view_d: f32,
    end_z: f32,
    /// Image half size in pixels: the end wall and the departed view map ±half_w metres
    /// to ±these pixels.
    img_half: (f32, f32),
    depart: Affine<'a>,
    /// Opacity of the departed view in 1/256 (0: gone).
    depart_alpha: u64,
    arrive: Affine<'a>,
    tiles: &'a [Vec<Texture>; 3],
    tile_px: f32,
    corridor_key: u64,
    reversed: bool,
    /// Footprint factors: texels² per (m² · pixel²) of a pixel ray on a face, for the
    /// walls (tile height 2·half_h), floor and ceiling (tile width 2·half_w) and end wall.
    area_wall: f32,
    area_floor: f32,
    area_end: f32,
    /// 1 / tile side, metres: walls are 2·half_h tall, floor and ceiling 2·half_w wide.
    inv_wall: f32,
    inv_floor: f32,
}

impl WalkCtx<'_> {
    /// Tile sample on face set `set` (0 walls, 1 floor, 2 ceiling), face `wall`, at
    /// distance `s` along the corridor and `r` across the face.
    #[inline(always)]
    /// `inv_len` is 1 / the tile's side in metres (a multiply per pixel, not a divide).
    fn tile(&self, set: usize, wall: u64, s: f32, r: f32, inv_len: f32, lod: i32) -> Lanes {
        // s >= 0 (the walk runs from z = 0 to the end wall), so truncation is the floor.
        let q = s.max(0.0) * inv_len;
        let k = q as u64;
        let set_tiles = &self.tiles[set];
        let hash =
            mix(self.corridor_key ^ wall.wrapping_mul(0x9E37) ^ k.wrapping_mul(0x1_0000_0001));
        let id = (((hash >> 32) * set_tiles.len() as u64) >> 32) as usize;
        let u = (q - k as f32) * self.tile_px;
        let v = r * inv_len * self.tile_px;
        match set_tiles.get(id) {
            Some(t) => t.sample(fx(u), fx(v), lod),
            None => 0,
        }
    }

    /// The colour (8.8 lanes) seen along the camera ray `d` (not normalised; its forward
    /// component is about 1), and the ray parameter of the surface seen (the point is
    /// `pos + t · d`).
    #[inline(always)]
    fn sample(&self, d: [f32; 3]) -> (Lanes, f32) {
        let c = self.pos;
        // Branch-free face distances: copysign picks the face the ray heads for; a ray
        // parallel to a face gives +inf (the numerator has the sign of the zero).
        let tx = (self.half_w.copysign(d[0]) - c[0]) / d[0];
        let ty = (self.half_h.copysign(d[1]) - c[1]) / d[1];
        let tz = if d[2] > 0.0 {
            (self.end_z - c[2]) / d[2]
        } else {
            f32::INFINITY
        };
        let t = tx.min(ty).min(tz);
        // The footprint of a pixel on a face with normal n is t² / (f² |d·n|) m² (the
        // pixel's solid angle spread over the oblique face); inv_f² is folded into area_*.
        let col = if tz <= tx && tz <= ty {
            let x = c[0] + tz * d[0];
            let y = c[1] + tz * d[1];
            let lod = lod_of_ratio(tz * tz * self.area_end, d[2]);
            self.arrive.sample(
                x / self.half_w * self.img_half.0,
                y / self.half_h * self.img_half.1,
                lod,
            )
        } else {
            let z = c[2] + t * d[2];
            let s = if self.reversed { self.end_z - z } else { z };
            if tx <= ty {
                let y = c[1] + tx * d[1];
                let left = d[0] < 0.0;
                let wall = if left != self.reversed { 0 } else { 1 };
                let lod = lod_of_ratio(tx * tx * self.area_wall, d[0].abs()) + WALL_LOD_BIAS;
                self.tile(0, wall, s, y + self.half_h, self.inv_wall, lod)
            } else {
                let x = c[0] + ty * d[0];
                let (set, wall) = if d[1] > 0.0 { (1, 2) } else { (2, 3) };
                let x = if self.reversed { -x } else { x };
                let lod = lod_of_ratio(ty * ty * self.area_floor, d[1].abs()) + WALL_LOD_BIAS;
                self.tile(set, wall, s, x + self.half_w, self.inv_floor, lod)
            }
        };
        // Light falls off a little down the corridor (beyond where views are seen from).
        let atten = 256.0 / (1.0 + 0.025 * (t - self.view_d).max(0.0));
        let mut col = scale(col, atten as u64);
        let mut seen = t;
        if self.depart_alpha > 0 && d[2] > 0.0 {
            let tp = (self.view_d - c[2]) / d[2];
            if tp > 0.0 {
                let x = c[0] + tp * d[0];
                let y = c[1] + tp * d[1];
                if x.abs() <= self.half_w && y.abs() <= self.half_h {
                    // Seen from in front of its plane: never minified.
                    let dep = self.depart.sample(
                        x / self.half_w * self.img_half.0,
                        y / self.half_h * self.img_half.1,
                        0,
                    );
                    col = blend(col, dep, self.depart_alpha);
                    if self.depart_alpha >= 128 {
                        seen = tp;
                    }
                }
            }
        }
        (col, seen)
    }

    /// The ray direction of the row at `py` (offset from the image centre) for the pixel
    /// at `px0`, and its step per pixel: R · (px/f, py/f, 1) is linear along the row.
    fn row_rays(&self, px0: f64, py: f64) -> ([f32; 3], [f32; 3]) {
        let m = &self.rot;
        let (u0, v) = (px0 as f32 * self.inv_f, py as f32 * self.inv_f);
        let row = [0, 1, 2].map(|i| m[i][0] * u0 + m[i][1] * v + m[i][2]);
        let step = [0, 1, 2].map(|i| m[i][0] * self.inv_f);
        (row, step)
    }

    /// Adds one row of samples to `acc` (offsets from the image centre as
    /// [`Affine::add_row`]).
    fn add_row(&self, px0: f64, py: f64, acc: &mut [Lanes]) {
        let (row, step) = self.row_rays(px0, py);
        for (i, s) in acc.iter_mut().enumerate() {
            let k = i as f32;
            let d = [
                row[0] + k * step[0],
                row[1] + k * step[1],
                row[2] + k * step[2],
            ];
            *s += self.sample(d).0;
        }
    }

    /// Renders one row at this (mid-shutter) pose into `sharp` (8-bit lanes) and, for each
    /// pixel, the image motion of the surface point it sees between the shutter's opening
    /// and closing poses (`open`, `close`) into `motion` (pixels, x and y).
    fn cast_row(
        &self,
        px0: f64,
        py: f64,
        open: &Camera3,
        close: &Camera3,
        sharp: &mut [Lanes],
        motion: &mut [[f32; 2]],
    ) {
        let (row, step) = self.row_rays(px0, py);
        let c = self.pos;
        let ray = |i: usize| {
            let k = i as f32;
            [
                row[0] + k * step[0],
                row[1] + k * step[1],
                row[2] + k * step[2],
            ]
        };
        let flow = |d: [f32; 3], t: f32| {
            let p = [c[0] + t * d[0], c[1] + t * d[1], c[2] + t * d[2]];
            match (open.project(p), close.project(p)) {
                (Some(a), Some(b)) => [b[0] - a[0], b[1] - a[1]],
                _ => [0.0; 2],
            }
        };
        let last = sharp.len().saturating_sub(1);
        for (i, (s, m)) in sharp.iter_mut().zip(motion.iter_mut()).enumerate() {
            let d = ray(i);
            let (col, t) = self.sample(d);
            *s = round8_lanes(col);
            // The motion field is continuous (faces meet at the corridor's edges) and
            // smooth within a face: project every FLOW_STEP-th pixel, interpolate between.
            if i % FLOW_STEP == 0 || i == last {
                *m = flow(d, t);
            }
        }
        for k in (0..last).step_by(FLOW_STEP) {
            let end = (k + FLOW_STEP).min(last);
            let (a, b) = (motion[k], motion[end]);
            let span = (end - k) as f32;
            for (j, m) in motion[k + 1..end].iter_mut().enumerate() {
                let u = (j + 1) as f32 / span;
                *m = [a[0] + (b[0] - a[0]) * u, a[1] + (b[1] - a[1]) * u];
            }
        }
    }
}

/// Pixels between exact motion vectors along a row (see [`WalkCtx::cast_row`]).
const FLOW_STEP: usize = 8;

/// A camera pose for projecting points: world to camera is Rᵀ · (X − c).
struct Camera3 {
    rt: [[f32; 3]; 3],
    c: [f32; 3],
    f: f32,
}

impl Camera3 {
    fn of(w: &WalkPose, f: f64) -> Camera3 {
        let r = rotation(w.rot[0], w.rot[1], w.rot[2]);
        Camera3 {
            rt: [0, 1, 2].map(|i| [0, 1, 2].map(|j| r[j][i])),
            c: w.pos.map(|x| x as f32),
            f: f as f32,
        }
    }

    /// Image position of world point `p` relative to the image centre, pixels; None
    /// behind the camera.
    #[inline(always)]
    fn project(&self, p: [f32; 3]) -> Option<[f32; 2]> {
        let v = [p[0] - self.c[0], p[1] - self.c[1], p[2] - self.c[2]];
        let q = self.rt.map(|r| r[0] * v[0] + r[1] * v[1] + r[2] * v[2]);
        (q[2] > 1e-3).then(|| {
            let s = self.f / q[2];
            [q[0] * s, q[1] * s]
        })
    }
}

fn rotation(yaw: f64, pitch: f64, roll: f64) -> [[f32; 3]; 3] {
    // Camera axes: x right, y down, z forward. R = Ry(yaw) · Rx(pitch) · Rz(roll).
    let (sy, cy) = yaw.sin_cos();
    let (sp, cp) = pitch.sin_cos();
    let (sr, cr) = roll.sin_cos();
    let ry = [[cy, 0.0, sy], [0.0, 1.0, 0.0], [-sy, 0.0, cy]];
    let rx = [[1.0, 0.0, 0.0], [0.0, cp, -sp], [0.0, sp, cp]];
    let rz = [[cr, -sr, 0.0], [sr, cr, 0.0], [0.0, 0.0, 1.0]];
    let mul = |a: [[f64; 3]; 3], b: [[f64; 3]; 3]| {
        let mut m = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                m[i][j] = (0..3).map(|k| a[i][k] * b[k][j]).sum();
            }
        }
        m
    };
    mul(mul(ry, rx), rz).map(|r| r.map(|x| x as f32))
}

impl<'a> Prepared<'a> {
    fn new(pose: &Pose, assets: &'a Assets, world: &World) -> Self {
        let geo = &assets.geometry;
        match pose {
            Pose::Look { station, gaze } => {
                Prepared::Look(Affine::new(&assets.panoramas[*station], gaze, geo))
            }
            Pose::Walk(w) => Prepared::Walk(Box::new(walk_ctx(w, assets, world))),
        }
    }

    fn add_row(&self, px0: f64, py: f64, acc: &mut [Lanes]) {
        match self {
            Prepared::Look(a) => a.add_row(px0, py, acc),
            Prepared::Walk(w) => w.add_row(px0, py, acc),
        }
    }
}

fn walk_ctx<'a>(w: &WalkPose, assets: &'a Assets, world: &World) -> WalkCtx<'a> {
    let geo = &assets.geometry;
    let inv_f2 = 1.0 / (geo.f * geo.f);
    let tile_px = assets.tile_px as f64;
    let arrive = Affine::new(&assets.panoramas[w.arrive.0], &w.arrive.1, geo);
    // End-wall texels per metre: ±half_w metres are ±w/2 output pixels at the view
    // distance, each √area panorama texels.
    let end_density = (geo.w as f64 / 2.0) / geo.half_w;
    WalkCtx {
        rot: rotation(w.rot[0], w.rot[1], w.rot[2]),
        pos: w.pos.map(|x| x as f32),
        inv_f: (1.0 / geo.f) as f32,
        half_w: geo.half_w as f32,
        half_h: geo.half_h as f32,
        view_d: VIEW_DISTANCE_M as f32,
        end_z: (w.distance + VIEW_DISTANCE_M) as f32,
        img_half: (geo.w as f32 / 2.0, geo.h as f32 / 2.0),
        depart: Affine::new(&assets.panoramas[w.depart.0], &w.depart.1, geo),
        depart_alpha: (w.depart_alpha.clamp(0.0, 1.0) * 256.0).round() as u64,
        area_end: (inv_f2 * end_density * end_density * arrive.area as f64) as f32,
        arrive,
        tiles: &assets.tiles,
        tile_px: assets.tile_px as f32,
        corridor_key: key(
            world.seed,
            "corridor",
            w.corridor.0 as u64,
            w.corridor.1 as u64,
        ),
        reversed: w.reversed,
        area_wall: (inv_f2 * (tile_px / (2.0 * geo.half_h)).powi(2)) as f32,
        area_floor: (inv_f2 * (tile_px / (2.0 * geo.half_w)).powi(2)) as f32,
        inv_wall: (0.5 / geo.half_h) as f32,
        inv_floor: (0.5 / geo.half_w) as f32,
    }
}

/// Approximate image motion over `dt` seconds around `frame`, in output pixels (the most
/// any pixel moves), to choose how many sub-frame samples motion blur needs.
fn image_motion(plan: &Plan, world: &World, geo: &Geometry, frame: u64, dt: f64) -> f64 {
    let a = plan.pose(world, frame, -dt / 2.0);
    let b = plan.pose(world, frame, dt / 2.0);
    let half_diag = 0.5 * (geo.w as f64).hypot(geo.h as f64);
    match (a, b) {
        (Pose::Look { gaze: g, .. }, Pose::Look { gaze: h, .. }) => {
            let per_unit = geo.pano_scale / geo.s0;
            (g.x - h.x).hypot(g.y - h.y) * per_unit
                + (g.roll - h.roll).abs() * half_diag
                + (g.zoom - h.zoom).abs() * half_diag
        }
        (Pose::Walk(p), Pose::Walk(q)) => {
            let dz = (p.pos[2] - q.pos[2]).abs();
            // The floor at the image corners is the nearest surface: about 1.5× closer
            // than the view distance.
            let expansion = half_diag * dz / (VIEW_DISTANCE_M / 1.5);
            let rot = (0..3).map(|i| (p.rot[i] - q.rot[i]).abs()).sum::<f64>() * geo.f;
            let shift = (p.pos[0] - q.pos[0]).hypot(p.pos[1] - q.pos[1]) * geo.f / VIEW_DISTANCE_M;
            expansion + rot + shift
        }
        _ => 0.0,
    }
}

/// Most sub-frame samples per frame (fast pans): one per 2 px of motion up to this.
const MAX_BLUR_SAMPLES: usize = 10;

/// 64 Ki standard-normal values in 1/64 units: sensor noise is read from it at random
/// offsets per row and frame (a per-pixel generator would cost more than the warp).
static NOISE: LazyLock<Vec<i16>> = LazyLock::new(|| {
    let mut r = Rng::new(0x5eed, "sensor-noise", 0);
    (0..1 << 16)
        .map(|_| (r.normal() * 64.0).round().clamp(-320.0, 320.0) as i16)
        .collect()
});

/// A rendered frame's pixels.
pub(crate) struct Pixels {
    pub bgr: Vec<u8>,
    pub grey: Vec<u8>,
}

fn tone_lut(light: &Light) -> [[u8; 256]; 3] {
    let mut lut = [[0u8; 256]; 3];
    for c in 0..3 {
        // Exposure acts on linear light; with a 2.2 gamma that is a gain of (e·wb)^(1/2.2)
        // on the coded value. A soft shoulder stands in for the camera's highlight roll-off.
        let gain = (light.exposure * light.wb[c]).powf(1.0 / 2.2);
        for (i, out) in lut[c].iter_mut().enumerate() {
            let y = i as f64 * gain;
            let y = if y > 200.0 {
                200.0 + 55.0 * (1.0 - (-(y - 200.0) / 55.0).exp())
            } else {
                y
            };
            *out = y.round().clamp(0.0, 255.0) as u8;
        }
    }
    lut
}

/// Rows rendered per rayon task: enough to amortise scheduling, few enough that two cores
/// share a 360-row frame evenly.
const ROWS_PER_TASK: usize = 8;

/// Renders frame `frame` of `plan`.
pub(crate) fn render_frame(
    plan: &Plan,
    world: &World,
    assets: &Assets,
    params: &RenderParams,
    noise_key: u64,
    frame: u64,
) -> Pixels {
    let geo = &assets.geometry;
    let (w, h) = (geo.w, geo.h);
    let exposure_dt = params.shutter / plan.fps;
    let samples = if params.motion_blur && exposure_dt > 0.0 {
        let motion = image_motion(plan, world, geo, frame, exposure_dt);
        // One sample per 2 px of motion: finer steps cost more than they show.
        ((motion / 2.0).ceil() as usize).clamp(1, MAX_BLUR_SAMPLES.min(MAX_SUMMED))
    } else {
        1
    };
    let (cx, cy) = (w as f32 / 2.0, h as f32 / 2.0);
    let px0 = 0.5 - cx as f64;
    // Walks: one ray cast per pixel at mid-shutter, then blur along each pixel's own
    // motion (see `WalkBlur`). Visits: average whole sub-frame warps (cheap per sample).
    let walk_blur = match plan.pose(world, frame, 0.0) {
        Pose::Walk(mid) if samples > 1 => {
            let open = plan.pose(world, frame, -exposure_dt / 2.0);
            let close = plan.pose(world, frame, exposure_dt / 2.0);
            match (open, close) {
                (Pose::Walk(a), Pose::Walk(b)) => Some(WalkBlur::render(
                    &walk_ctx(&mid, assets, world),
                    &Camera3::of(&a, geo.f),
                    &Camera3::of(&b, geo.f),
                    w,
                    h,
                    px0,
                )),
                _ => None,
            }
        }
        _ => None,
    };
    let poses: Vec<Prepared<'_>> = if walk_blur.is_some() {
        Vec::new()
    } else {
        (0..samples)
            .map(|k| {
                let dt = if samples == 1 {
                    0.0
                } else {
                    exposure_dt * (k as f64 / (samples - 1) as f64 - 0.5)
                };
                Prepared::new(&plan.pose(world, frame, dt), assets, world)
            })
            .collect()
    };
    let recip = reciprocal(samples);
    let light = plan.light(frame);
    let lut = tone_lut(&light);
    let hands: Vec<_> = if params.hands {
        plan.hands(frame)
    } else {
        Vec::new()
    };
    // Read noise plus shot noise, amplified when the exposure is short (dim light).
    let noise_gain = (params.noise * light.exposure.powf(-0.35).clamp(0.5, 3.0)) as f32;
    let vig = params.vignetting as f32;
    let r2_norm = 1.0 / ((w * w + h * h) as f32 / 4.0);
    let noise = &*NOISE;
    // Per frame: noise amplitude per channel and coded value, in noise-table units.
    let mut amp = [[0.0f32; 256]; 3];
    for c in 0..3 {
        for v in 0..256 {
            amp[c][v] = noise_gain * (2.25 + 0.02 * lut[c][v] as f32).sqrt() / 64.0;
        }
    }
    // Vignetting's horizontal term, the same on every row.
    let vig_x: Vec<f32> = (0..w)
        .map(|x| {
            let px = x as f32 + 0.5 - cx;
            vig * px * px * r2_norm
        })
        .collect();
    let mut bgr = vec![0u8; w * h * 3];
    let mut grey = vec![0u8; w * h];
    bgr.par_chunks_mut(w * 3 * ROWS_PER_TASK)
        .zip(grey.par_chunks_mut(w * ROWS_PER_TASK))
        .enumerate()
        .for_each(|(chunk, (rows, grows))| {
            // One accumulation row per task, reused for its rows.
            let mut acc = vec![0 as Lanes; w];
            let mut cols = vec![[0u8; 3]; w];
            for (r, (row, grow)) in rows
                .chunks_exact_mut(w * 3)
                .zip(grows.chunks_exact_mut(w))
                .enumerate()
            {
                let y = chunk * ROWS_PER_TASK + r;
                let py = y as f32 + 0.5 - cy;
                let noff = (mix(noise_key
                    ^ frame.wrapping_mul(0x2545_F491_4F6C_DD1D)
                    ^ ((y as u64) << 40))
                    & 0xffff) as usize;
                // Sampling first (the tight loops, one pose at a time), then the average,
                // hands, tone, noise and luma in one pass.
                match &walk_blur {
                    Some(blur) => blur.gather_row(y, &mut cols),
                    None => {
                        acc.fill(0);
                        for p in &poses {
                            p.add_row(px0, py as f64, &mut acc);
                        }
                        for (col, &a) in cols.iter_mut().zip(acc.iter()) {
                            *col = average8(a, recip);
                        }
                    }
                }
                for (hand, presence) in &hands {
                    hand_over_row(&mut cols, hand, *presence as f32, y as f32 + 0.5, w, h);
                }
                let v_y = 1.0 - vig * py * py * r2_norm;
                for (x, ((col, out), g)) in cols
                    .iter()
                    .zip(row.chunks_exact_mut(3))
                    .zip(grow.iter_mut())
                    .enumerate()
                {
                    let v = v_y - vig_x[x];
                    let mut sum = 0u32;
                    for c in 0..3 {
                        let idx = col[c] as usize;
                        let toned = lut[c][idx] as f32 * v;
                        let n = noise[(noff + x * 3 + c) & 0xffff] as f32 * amp[c][idx];
                        // `as u8` saturates: +0.5 then truncation rounds and clamps in one step.
                        let o = (toned + n + 0.5) as u8;
                        out[c] = o;
                        sum += LUMA[c] * o as u32;
                    }
                    // ITU-R BT.601 luma, as OpenCV's BGR2GRAY.
                    *g = ((sum + 128) >> 8) as u8;
                }
            }
        });
    Pixels { bgr, grey }
}

/// Motion blur of a walking frame: the frame rendered sharp at mid-shutter, and each
/// pixel's image motion over the shutter interval (from projecting the surface point it
/// sees into the opening and closing poses). Each output pixel then averages taps of the
/// sharp frame along its own motion, one tap per 2 px of motion as for visits: the same
/// blur as averaging whole sub-frame ray casts (up to the usual gather approximation of
/// using the motion at the pixel itself), at the cost of one ray cast instead of several,
/// and with sharp pixels near the focus of expansion costing a single tap.
struct WalkBlur {
    w: usize,
    h: usize,
    sharp: Vec<Lanes>,
    motion: Vec<[f32; 2]>,
    recips: [u64; MAX_BLUR_SAMPLES + 1],
}

impl WalkBlur {
    fn render(
        mid: &WalkCtx<'_>,
        open: &Camera3,
        close: &Camera3,
        w: usize,
        h: usize,
        px0: f64,
    ) -> WalkBlur {
        let mut sharp = vec![0 as Lanes; w * h];
        let mut motion = vec![[0.0f32; 2]; w * h];
        let cy = h as f64 / 2.0;
        sharp
            .par_chunks_mut(w)
            .zip(motion.par_chunks_mut(w))
            .enumerate()
            .with_min_len(ROWS_PER_TASK)
            .for_each(|(y, (srow, mrow))| {
                mid.cast_row(px0, y as f64 + 0.5 - cy, open, close, srow, mrow);
            });
        WalkBlur {
            w,
            h,
            sharp,
            motion,
            recips: std::array::from_fn(reciprocal),
        }
    }

    /// The blurred row `y`, 8 bits per channel.
    fn gather_row(&self, y: usize, cols: &mut [[u8; 3]]) {
        let grid = LaneGrid {
            w: self.w,
            h: self.h,
            data: &self.sharp,
        };
        let row = y * self.w;
        for (x, col) in cols.iter_mut().enumerate() {
            let [mx, my] = self.motion.get(row + x).copied().unwrap_or([0.0; 2]);
            let n = (((mx * mx + my * my).sqrt() / 2.0).ceil() as usize).clamp(1, MAX_BLUR_SAMPLES);
            if n == 1 {
                let s = self.sharp.get(row + x).copied().unwrap_or(0);
                *col = average8(s << 8, self.recips[1]);
                continue;
            }
            // Taps from −m/2 to +m/2 around the pixel centre, 16.16 fixed point.
            let (cxf, cyf) = ((x as i64) << 16 | 0x8000, (y as i64) << 16 | 0x8000);
            let (sx, sy) = (mx / (n - 1) as f32, my / (n - 1) as f32);
            let mut acc: Lanes = 0;
            for k in 0..n {
                let u = k as f32 - 0.5 * (n - 1) as f32;
                acc += grid.bilinear(cxf + fx(u * sx), cyf + fx(u * sy));
            }
            *col = average8(acc, self.recips[n]);
        }
    }
}

/// BT.601 luma weights of B, G, R in 1/256.
const LUMA: [u32; 3] = [29, 150, 77];

/// Draws a hand over row `y` (pixel centre) of `cols`: only the columns the hand's
/// ellipse covers are touched.
fn hand_over_row(
    cols: &mut [[u8; 3]],
    hand: &crate::plan::Hand,
    presence: f32,
    y: f32,
    w: usize,
    h: usize,
) {
    let (wf, hf) = (w as f32, h as f32);
    let size = hand.size as f32 * hf;
    let (ax, ay) = (0.42 * size, 0.62 * size);
    let hx = hand.x as f32 * wf;
    let hy = hf + ay * (1.0 - 1.4 * presence);
    let dy = (y - hy) / ay;
    if dy.abs() >= 1.0 {
        return;
    }
    let half = ax * (1.0 - dy * dy).sqrt();
    let x0 = ((hx - half - 0.5).floor().max(0.0) as usize).min(w);
    let x1 = ((hx + half + 0.5).ceil().max(0.0) as usize).min(w);
    for (x, px) in cols.iter_mut().enumerate().take(x1).skip(x0) {
        let mut col = px.map(|v| v as f32);
        hand_over(&mut col, hand, x as f32 + 0.5, dy, hx, ax);
        *px = col.map(|v| (v + 0.5) as u8);
    }
}

/// A hand rising into the bottom of the frame: a soft, shaded ellipse of skin colour.
#[inline]
fn hand_over(col: &mut [f32; 3], hand: &crate::plan::Hand, x: f32, dy: f32, hx: f32, ax: f32) {
    let dx = (x - hx) / ax;
    let r2 = dx * dx + dy * dy;
    if r2 >= 1.0 {
        return;
    }
    // Soft edge over the outer few percent, shading darker towards the rim.
    let alpha = ((1.0 - r2) / 0.08).min(1.0);
    let shade = 0.7 + 0.3 * (1.0 - r2);
    for c in 0..3 {
        col[c] = col[c] * (1.0 - alpha) + hand.colour[c] as f32 * shade * alpha;
    }
}
