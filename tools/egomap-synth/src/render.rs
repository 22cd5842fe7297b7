//! Rendering: panoramas and corridor tiles built once from the photos, then per frame a
//! warp of the panorama (visits) or a ray-cast corridor (walks), motion blur by averaging
//! sub-frame poses, lighting, vignetting, sensor noise and occluding hands. Our own
//! bilinear sampler, parallel over rows with rayon: deterministic and fast.
use std::path::PathBuf;
use std::sync::LazyLock;

use rayon::prelude::*;

use crate::image::{default_data_dir, Image, PhotoCache};
use crate::plan::{Gaze, Light, Plan, Pose, WalkPose};
use crate::rng::{key, mix, Rng};
use crate::world::World;
use crate::{Error, Result};

/// How to render: output size and rate, duration, which video, nuisances, codec.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderParams {
    /// Frame width, pixels. Default 640 (issue #3).
    pub width: u32,
    /// Frame height, pixels. Default 360 (issue #3).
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
/// surface is "a few metres away" (issue #3), and the corridor's cross-section is sized so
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
/// panoramas and the corridor tiles. Shared by all videos of the world.
#[derive(Debug)]
pub struct Assets {
    geometry: Geometry,
    panoramas: Vec<Image>,
    /// Wall, floor and ceiling versions of each corridor tile.
    tiles: [Vec<Image>; 3],
    tile_px: usize,
}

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
            panoramas.push(build_panorama(st, ph, &mut photos)?);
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
            walls.push(tile);
            floors.push(floor);
            ceilings.push(ceiling);
        }
        Ok(Assets {
            geometry,
            panoramas,
            tiles: [walls, floors, ceilings],
            tile_px,
        })
    }

    /// The composed panorama of station `i` (for looking at).
    pub fn panorama(&self, i: usize) -> Option<&Image> {
        self.panoramas.get(i)
    }

    /// Output size these assets were built for.
    pub fn size(&self) -> (u32, u32) {
        (self.geometry.w as u32, self.geometry.h as u32)
    }

    /// Approximate memory held, bytes.
    pub fn bytes(&self) -> usize {
        self.panoramas.iter().map(|p| p.data.len()).sum::<usize>()
            + self
                .tiles
                .iter()
                .flatten()
                .map(|t| t.data.len())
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

/// Bilinear sample of `img` at continuous pixel coordinates (pixel centres at i + 0.5),
/// clamped to the edge.
#[inline(always)]
fn bilinear(img: &Image, x: f32, y: f32) -> [f32; 3] {
    let w = img.width;
    let h = img.height;
    let x = (x - 0.5).clamp(0.0, w as f32 - 1.001);
    let y = (y - 0.5).clamp(0.0, h as f32 - 1.001);
    let x0 = x as usize;
    let y0 = y as usize;
    let fx = x - x0 as f32;
    let fy = y - y0 as f32;
    let i00 = (y0 * w + x0) * 3;
    let i01 = i00 + w * 3;
    // Two slice checks instead of twelve index checks.
    let top = &img.data[i00..i00 + 6];
    let bot = &img.data[i01..i01 + 6];
    let mut out = [0.0f32; 3];
    for c in 0..3 {
        let t = top[c] as f32 + (top[c + 3] as f32 - top[c] as f32) * fx;
        let b = bot[c] as f32 + (bot[c + 3] as f32 - bot[c] as f32) * fx;
        out[c] = t + (b - t) * fy;
    }
    out
}

/// A pose prepared for per-pixel sampling.
enum Prepared<'a> {
    Look(Affine<'a>),
    Walk(Box<WalkCtx<'a>>),
}

/// Output pixel (relative to the image centre) to panorama pixel.
#[derive(Clone, Copy)]
struct Affine<'a> {
    pano: &'a Image,
    ox: f32,
    oy: f32,
    a: f32,
    b: f32,
}

impl<'a> Affine<'a> {
    fn new(pano: &'a Image, g: &Gaze, geo: &Geometry) -> Self {
        let s = (geo.s0 / g.zoom) as f32;
        Affine {
            pano,
            ox: (g.x * geo.pano_scale) as f32,
            oy: (g.y * geo.pano_scale) as f32,
            a: g.roll.cos() as f32 * s,
            b: g.roll.sin() as f32 * s,
        }
    }
    #[inline(always)]
    fn sample(&self, px: f32, py: f32) -> [f32; 3] {
        bilinear(
            self.pano,
            self.ox + self.a * px - self.b * py,
            self.oy + self.b * px + self.a * py,
        )
    }
}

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
    depart_alpha: f32,
    arrive: Affine<'a>,
    tiles: &'a [Vec<Image>; 3],
    tile_px: f32,
    corridor_key: u64,
    reversed: bool,
}

impl WalkCtx<'_> {
    #[inline(always)]
    fn tile(&self, set: usize, wall: u64, s: f32, r: f32, tile_len: f32) -> [f32; 3] {
        // s >= 0 (the walk runs from z = 0 to the end wall), so truncation is the floor.
        let q = s / tile_len;
        let k = q as u64;
        let set_tiles = &self.tiles[set];
        let hash =
            mix(self.corridor_key ^ wall.wrapping_mul(0x9E37) ^ k.wrapping_mul(0x1_0000_0001));
        let id = (((hash >> 32) * set_tiles.len() as u64) >> 32) as usize;
        let u = (q - k as f32) * self.tile_px;
        let v = (r / (2.0 * if set == 0 { self.half_h } else { self.half_w })) * self.tile_px;
        bilinear(&set_tiles[id], u, v)
    }

    #[inline(always)]
    fn sample(&self, px: f32, py: f32) -> [f32; 3] {
        let (u, v) = (px * self.inv_f, py * self.inv_f);
        let m = &self.rot;
        let d = [
            m[0][0] * u + m[0][1] * v + m[0][2],
            m[1][0] * u + m[1][1] * v + m[1][2],
            m[2][0] * u + m[2][1] * v + m[2][2],
        ];
        let c = self.pos;
        let inf = f32::INFINITY;
        let tx = if d[0] > 0.0 {
            (self.half_w - c[0]) / d[0]
        } else if d[0] < 0.0 {
            (-self.half_w - c[0]) / d[0]
        } else {
            inf
        };
        let ty = if d[1] > 0.0 {
            (self.half_h - c[1]) / d[1]
        } else if d[1] < 0.0 {
            (-self.half_h - c[1]) / d[1]
        } else {
            inf
        };
        let tz = if d[2] > 0.0 {
            (self.end_z - c[2]) / d[2]
        } else {
            inf
        };
        let t = tx.min(ty).min(tz);
        let mut col = if tz <= tx && tz <= ty {
            let x = c[0] + tz * d[0];
            let y = c[1] + tz * d[1];
            self.arrive.sample(
                x / self.half_w * self.img_half.0,
                y / self.half_h * self.img_half.1,
            )
        } else {
            let z = c[2] + t * d[2];
            let s = if self.reversed { self.end_z - z } else { z };
            if tx <= ty {
                let y = c[1] + tx * d[1];
                let left = d[0] < 0.0;
                let wall = if left != self.reversed { 0 } else { 1 };
                self.tile(0, wall, s, y + self.half_h, 2.0 * self.half_h)
            } else {
                let x = c[0] + ty * d[0];
                let (set, wall) = if d[1] > 0.0 { (1, 2) } else { (2, 3) };
                let x = if self.reversed { -x } else { x };
                self.tile(set, wall, s, x + self.half_w, 2.0 * self.half_w)
            }
        };
        // Light falls off a little down the corridor (beyond where views are seen from).
        let atten = 1.0 / (1.0 + 0.025 * (t - self.view_d).max(0.0));
        for ch in col.iter_mut() {
            *ch *= atten;
        }
        if self.depart_alpha > 0.0 && d[2] > 0.0 {
            let tp = (self.view_d - c[2]) / d[2];
            if tp > 0.0 {
                let x = c[0] + tp * d[0];
                let y = c[1] + tp * d[1];
                if x.abs() <= self.half_w && y.abs() <= self.half_h {
                    let dep = self.depart.sample(
                        x / self.half_w * self.img_half.0,
                        y / self.half_h * self.img_half.1,
                    );
                    let a = self.depart_alpha;
                    for (ch, d) in col.iter_mut().zip(dep) {
                        *ch = *ch * (1.0 - a) + d * a;
                    }
                }
            }
        }
        col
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

    #[inline(always)]
    fn sample(&self, px: f32, py: f32) -> [f32; 3] {
        match self {
            Prepared::Look(a) => a.sample(px, py),
            Prepared::Walk(w) => w.sample(px, py),
        }
    }
}

fn walk_ctx<'a>(w: &WalkPose, assets: &'a Assets, world: &World) -> WalkCtx<'a> {
    let geo = &assets.geometry;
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
        depart_alpha: w.depart_alpha as f32,
        arrive: Affine::new(&assets.panoramas[w.arrive.0], &w.arrive.1, geo),
        tiles: &assets.tiles,
        tile_px: assets.tile_px as f32,
        corridor_key: key(
            world.seed,
            "corridor",
            w.corridor.0 as u64,
            w.corridor.1 as u64,
        ),
        reversed: w.reversed,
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
        ((motion / 2.0).ceil() as usize).clamp(1, 10)
    } else {
        1
    };
    let poses: Vec<Prepared<'_>> = (0..samples)
        .map(|k| {
            let dt = if samples == 1 {
                0.0
            } else {
                exposure_dt * (k as f64 / (samples - 1) as f64 - 0.5)
            };
            Prepared::new(&plan.pose(world, frame, dt), assets, world)
        })
        .collect();
    let light = plan.light(frame);
    let lut = tone_lut(&light);
    let inv_samples = 1.0 / samples as f32;
    let hands: Vec<_> = if params.hands {
        plan.hands(frame)
    } else {
        Vec::new()
    };
    // Read noise plus shot noise, amplified when the exposure is short (dim light).
    let noise_gain = (params.noise * light.exposure.powf(-0.35).clamp(0.5, 3.0)) as f32;
    let vig = params.vignetting as f32;
    let r2_norm = 1.0 / ((w * w + h * h) as f32 / 4.0);
    let (cx, cy) = (w as f32 / 2.0, h as f32 / 2.0);
    let noise = &*NOISE;
    // Per frame: noise amplitude per channel and coded value, in noise-table units.
    let mut amp = [[0.0f32; 256]; 3];
    for c in 0..3 {
        for v in 0..256 {
            amp[c][v] = noise_gain * (2.25 + 0.02 * lut[c][v] as f32).sqrt() / 64.0;
        }
    }
    let single_look = match poses.as_slice() {
        [Prepared::Look(a)] => Some(*a),
        _ => None,
    };
    let mut bgr = vec![0u8; w * h * 3];
    let mut grey = vec![0u8; w * h];
    bgr.par_chunks_mut(w * 3)
        .zip(grey.par_chunks_mut(w))
        .enumerate()
        .for_each(|(y, (row, grow))| {
            let py = y as f32 + 0.5 - cy;
            let noff =
                (mix(noise_key ^ frame.wrapping_mul(0x2545_F491_4F6C_DD1D) ^ ((y as u64) << 40))
                    & 0xffff) as usize;
            // Sampling first (the tight loop), then tone, noise and luma.
            let mut cols = vec![[0.0f32; 3]; w];
            match single_look {
                Some(a) => {
                    for (x, col) in cols.iter_mut().enumerate() {
                        *col = a.sample(x as f32 + 0.5 - cx, py);
                    }
                }
                None => {
                    for (x, col) in cols.iter_mut().enumerate() {
                        let px = x as f32 + 0.5 - cx;
                        let mut acc = [0.0f32; 3];
                        for p in &poses {
                            let s = p.sample(px, py);
                            acc[0] += s[0];
                            acc[1] += s[1];
                            acc[2] += s[2];
                        }
                        *col = acc.map(|v| v * inv_samples);
                    }
                }
            }
            for (hand, presence) in &hands {
                for (x, col) in cols.iter_mut().enumerate() {
                    hand_over(
                        col,
                        hand,
                        *presence as f32,
                        x as f32 + 0.5,
                        y as f32 + 0.5,
                        w as f32,
                        h as f32,
                    );
                }
            }
            let py2 = py * py;
            for (x, ((col, out), g)) in cols
                .iter()
                .zip(row.chunks_exact_mut(3))
                .zip(grow.iter_mut())
                .enumerate()
            {
                let px = x as f32 + 0.5 - cx;
                let v = 1.0 - vig * (px * px + py2) * r2_norm;
                let mut sum = 0u32;
                for c in 0..3 {
                    // `as u8` saturates: +0.5 then truncation rounds and clamps in one step.
                    let idx = (col[c] + 0.5) as u8 as usize;
                    let toned = lut[c][idx] as f32 * v;
                    let n = noise[(noff + x * 3 + c) & 0xffff] as f32 * amp[c][idx];
                    let o = (toned + n + 0.5) as u8;
                    out[c] = o;
                    sum += LUMA[c] * o as u32;
                }
                // ITU-R BT.601 luma, as OpenCV's BGR2GRAY.
                *g = ((sum + 128) >> 8) as u8;
            }
        });
    Pixels { bgr, grey }
}

/// BT.601 luma weights of B, G, R in 1/256.
const LUMA: [u32; 3] = [29, 150, 77];

/// A hand rising into the bottom of the frame: a soft, shaded ellipse of skin colour.
#[inline]
fn hand_over(
    col: &mut [f32; 3],
    hand: &crate::plan::Hand,
    presence: f32,
    x: f32,
    y: f32,
    w: f32,
    h: f32,
) {
    let size = hand.size as f32 * h;
    let (ax, ay) = (0.42 * size, 0.62 * size);
    let hx = hand.x as f32 * w;
    let hy = h + ay * (1.0 - 1.4 * presence);
    let dx = (x - hx) / ax;
    let dy = (y - hy) / ay;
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
