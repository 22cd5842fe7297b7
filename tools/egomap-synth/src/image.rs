//! A plain 8-bit BGR image, photo decoding (OpenCV) and the few operations panoramas need.
use std::collections::HashMap;
use std::path::{Path, PathBuf};

use opencv::core::{Mat, Rect, Size, Vec3b};
use opencv::prelude::*;
use opencv::{imgcodecs, imgproc};

use crate::world::PhotoCrop;
use crate::{Error, Result};

/// An 8-bit image, 3 channels in B, G, R order, row-major without padding.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Image {
    /// Width, pixels.
    pub width: usize,
    /// Height, pixels.
    pub height: usize,
    /// `width * height * 3` bytes.
    pub data: Vec<u8>,
}

impl Image {
    /// A `width` × `height` image filled with one BGR colour.
    pub fn filled(width: usize, height: usize, bgr: [u8; 3]) -> Self {
        let mut data = Vec::with_capacity(width * height * 3);
        for _ in 0..width * height {
            data.extend_from_slice(&bgr);
        }
        Image {
            width,
            height,
            data,
        }
    }

    fn from_mat(mat: &Mat) -> Result<Self> {
        let owned;
        let mat = if mat.is_continuous() {
            mat
        } else {
            owned = mat.try_clone()?;
            &owned
        };
        Ok(Image {
            width: mat.cols() as usize,
            height: mat.rows() as usize,
            data: mat.data_bytes()?.to_vec(),
        })
    }

    /// The pixel at (x, y).
    pub fn get(&self, x: usize, y: usize) -> [u8; 3] {
        let i = (y * self.width + x) * 3;
        [self.data[i], self.data[i + 1], self.data[i + 2]]
    }

    /// Writes the image as PNG (for looking at frames and panoramas).
    pub fn write_png(&self, path: impl AsRef<Path>) -> Result<()> {
        let path = path.as_ref();
        let mat = Mat::new_rows_cols_with_bytes::<Vec3b>(
            self.height as i32,
            self.width as i32,
            &self.data,
        )?;
        let ok = imgcodecs::imwrite(path.as_os_str(), &mat, &opencv::core::Vector::new())?;
        if !ok {
            return Err(Error::io(path, std::io::Error::other("imwrite failed")));
        }
        Ok(())
    }

    /// Cuts the rectangle of `crop` with aspect `aspect` (width / height) out of this photo,
    /// flips it if asked, and resizes it to `out_w` × `out_h` (area averaging when shrinking).
    pub fn crop_resized(
        &self,
        crop: &PhotoCrop,
        aspect: f64,
        out_w: usize,
        out_h: usize,
    ) -> Result<Image> {
        let (pw, ph) = (self.width as f64, self.height as f64);
        let mut ch = crop.scale.clamp(0.01, 1.0) * ph;
        let mut cw = ch * aspect;
        if cw > pw {
            cw = pw;
            ch = cw / aspect;
        }
        let x0 = (crop.cx * pw - cw / 2.0).clamp(0.0, pw - cw);
        let y0 = (crop.cy * ph - ch / 2.0).clamp(0.0, ph - ch);
        let rect = Rect::new(
            x0.round() as i32,
            y0.round() as i32,
            (cw.round() as i32).clamp(1, self.width as i32 - x0.round() as i32),
            (ch.round() as i32).clamp(1, self.height as i32 - y0.round() as i32),
        );
        let src = Mat::new_rows_cols_with_bytes::<Vec3b>(
            self.height as i32,
            self.width as i32,
            &self.data,
        )?;
        let roi = Mat::roi(&src, rect)?;
        let mut dst = Mat::default();
        let shrinking = out_w < rect.width as usize;
        let interp = if shrinking {
            imgproc::INTER_AREA
        } else {
            imgproc::INTER_LINEAR
        };
        imgproc::resize(
            &roi,
            &mut dst,
            Size::new(out_w.max(1) as i32, out_h.max(1) as i32),
            0.0,
            0.0,
            interp,
        )?;
        let mut img = Image::from_mat(&dst)?;
        if crop.flip {
            img.flip_horizontal();
        }
        Ok(img)
    }

    fn flip_horizontal(&mut self) {
        let w = self.width;
        for row in self.data.chunks_exact_mut(w * 3) {
            for x in 0..w / 2 {
                for c in 0..3 {
                    row.swap(x * 3 + c, (w - 1 - x) * 3 + c);
                }
            }
        }
    }

    /// Multiplies every channel by `gain` (per B, G, R) and mixes towards grey by `flatten`
    /// (0 keeps the contrast, 1 gives a flat grey): tints corridor floors and ceilings.
    pub fn tone(&mut self, gain: [f32; 3], flatten: f32) {
        for px in self.data.chunks_exact_mut(3) {
            let grey = 0.114 * px[0] as f32 + 0.587 * px[1] as f32 + 0.299 * px[2] as f32;
            for c in 0..3 {
                let v = (px[c] as f32 * (1.0 - flatten) + grey * flatten) * gain[c];
                px[c] = v.round().clamp(0.0, 255.0) as u8;
            }
        }
    }

    /// Alpha-blends `src` onto this image with its top-left corner at (x0, y0); `alpha(x, y)`
    /// in 0..=1 is evaluated in `src` coordinates. Parts outside this image are dropped.
    pub fn blend_from(
        &mut self,
        src: &Image,
        x0: i64,
        y0: i64,
        alpha: impl Fn(usize, usize) -> f32,
    ) {
        for sy in 0..src.height {
            let ty = y0 + sy as i64;
            if ty < 0 || ty >= self.height as i64 {
                continue;
            }
            for sx in 0..src.width {
                let tx = x0 + sx as i64;
                if tx < 0 || tx >= self.width as i64 {
                    continue;
                }
                let a = alpha(sx, sy);
                if a <= 0.0 {
                    continue;
                }
                let si = (sy * src.width + sx) * 3;
                let ti = (ty as usize * self.width + tx as usize) * 3;
                for c in 0..3 {
                    let v = self.data[ti + c] as f32 * (1.0 - a) + src.data[si + c] as f32 * a;
                    // v is in 0..=255: +0.5 and the saturating cast round it exactly as
                    // `round()` would, without a libm call per channel.
                    self.data[ti + c] = (v + 0.5) as u8;
                }
            }
        }
    }
}

/// Where the photos live: `$EGOMAP_DATA`, else the workspace's `data/` folder.
pub fn default_data_dir() -> PathBuf {
    match std::env::var_os("EGOMAP_DATA") {
        Some(dir) => PathBuf::from(dir),
        None => Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data"),
    }
}

/// Decodes photos once each, at the smallest JPEG reduction that still gives at least the
/// pixels asked for (decoding a 24-megapixel wallpaper at full size costs a quarter second).
#[derive(Debug)]
pub(crate) struct PhotoCache {
    dir: PathBuf,
    photos: HashMap<(String, i32), Image>,
}

impl PhotoCache {
    pub(crate) fn new(dir: impl Into<PathBuf>) -> Self {
        PhotoCache {
            dir: dir.into(),
            photos: HashMap::new(),
        }
    }

    fn decode(&self, name: &str, flags: i32) -> Result<Image> {
        let path = self.dir.join("photos").join(name);
        if !path.is_file() {
            return Err(Error::Photo {
                path,
                reason: "missing".into(),
            });
        }
        let mat = imgcodecs::imread(path.as_os_str(), flags)?;
        if mat.empty() {
            return Err(Error::Photo {
                path,
                reason: "cannot decode".into(),
            });
        }
        Image::from_mat(&mat)
    }

    /// The photo `name` (relative to `data/photos/`), decoded so that its height is at least
    /// `min_height` pixels when the original allows it.
    pub(crate) fn get(&mut self, name: &str, min_height: usize) -> Result<&Image> {
        const REDUCED: [(i32, usize); 4] = [
            (imgcodecs::IMREAD_REDUCED_COLOR_8, 8),
            (imgcodecs::IMREAD_REDUCED_COLOR_4, 4),
            (imgcodecs::IMREAD_REDUCED_COLOR_2, 2),
            (imgcodecs::IMREAD_COLOR, 1),
        ];
        // A thumbnail first (cheap: JPEG decodes at 1/8 in the DCT domain) gives the size.
        let key8 = (name.to_string(), REDUCED[0].0);
        if !self.photos.contains_key(&key8) {
            let thumb = self.decode(name, REDUCED[0].0)?;
            self.photos.insert(key8.clone(), thumb);
        }
        let full_height = self.photos[&key8].height * 8;
        let &(flags, _) = REDUCED
            .iter()
            .find(|&&(_, r)| full_height / r >= min_height)
            .unwrap_or(&REDUCED[3]);
        let key = (name.to_string(), flags);
        if !self.photos.contains_key(&key) {
            let img = self.decode(name, flags)?;
            self.photos.insert(key.clone(), img);
        }
        Ok(&self.photos[&key])
    }
}
