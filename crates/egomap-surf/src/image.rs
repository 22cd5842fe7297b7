//! A borrowed 8-bit grey image.

use crate::{Error, Result};

/// An 8-bit grey image borrowed from a byte slice, row-major with `stride` bytes per row.
///
/// Build it with [`GrayImage::new`], which checks that the slice holds every row.
#[derive(Debug, Clone, Copy)]
pub struct GrayImage<'a> {
    /// Pixel bytes; row `y` starts at `y * stride`.
    pub data: &'a [u8],
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Bytes from one row's start to the next (>= `width`).
    pub stride: usize,
}

impl<'a> GrayImage<'a> {
    /// Wraps `data` as a `width` x `height` image with `stride` bytes per row.
    ///
    /// Fails if either side is zero, the stride is shorter than a row, or the slice is
    /// shorter than `(height - 1) * stride + width`.
    pub fn new(data: &'a [u8], width: usize, height: usize, stride: usize) -> Result<Self> {
        let img = Self {
            data,
            width,
            height,
            stride,
        };
        img.validate()?;
        Ok(img)
    }

    /// Checks the fields (the entry points call this too, since the fields are public).
    pub fn validate(&self) -> Result<()> {
        let bad = |reason| Error::InvalidImage {
            width: self.width,
            height: self.height,
            stride: self.stride,
            len: self.data.len(),
            reason,
        };
        if self.width == 0 || self.height == 0 {
            return Err(bad("width and height must be >= 1"));
        }
        if self.stride < self.width {
            return Err(bad("stride is shorter than a row"));
        }
        let needed = (self.height - 1)
            .checked_mul(self.stride)
            .and_then(|n| n.checked_add(self.width))
            .ok_or_else(|| bad("size overflows usize"))?;
        if self.data.len() < needed {
            return Err(bad("slice is shorter than (height - 1) * stride + width"));
        }
        Ok(())
    }

    /// Row `y` (exactly `width` bytes). `y` must be `< height`.
    pub(crate) fn row(&self, y: usize) -> &'a [u8] {
        &self.data[y * self.stride..y * self.stride + self.width]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn new_checks_geometry() {
        let buf = [0u8; 12];
        assert!(GrayImage::new(&buf, 4, 3, 4).is_ok());
        // The last row needs only `width` bytes, not a full stride.
        assert!(GrayImage::new(&buf[..11], 3, 3, 4).is_ok());
        assert!(GrayImage::new(&buf[..10], 3, 3, 4).is_err());
        assert!(GrayImage::new(&buf, 0, 3, 4).is_err());
        assert!(GrayImage::new(&buf, 4, 0, 4).is_err());
        assert!(GrayImage::new(&buf, 5, 2, 4).is_err());
        assert!(GrayImage::new(&buf, 2, usize::MAX, usize::MAX).is_err());
        let img = GrayImage::new(&buf, 3, 3, 4).unwrap();
        assert_eq!(img.row(2).len(), 3);
    }
}
