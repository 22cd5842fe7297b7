//! The crate's one error type.

/// Everything that can go wrong in this crate.
///
/// SURF itself cannot fail on a valid image and valid parameters, so every variant names a
/// bad input.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The image's width, height, stride and slice length do not describe an image.
    #[error("invalid grey image {width}x{height} (stride {stride}, {len} bytes): {reason}")]
    InvalidImage {
        /// Width in pixels.
        width: usize,
        /// Height in pixels.
        height: usize,
        /// Bytes from one row's start to the next.
        stride: usize,
        /// Length of the pixel slice.
        len: usize,
        /// What is wrong with it.
        reason: &'static str,
    },
    /// A [`SurfParams`](crate::SurfParams) field is out of range.
    #[error("invalid SURF parameter `{name}` = {value}: {reason}")]
    InvalidParam {
        /// The field's name.
        name: &'static str,
        /// Its value, printed.
        value: String,
        /// The accepted range.
        reason: &'static str,
    },
}

/// This crate's result type.
pub type Result<T> = std::result::Result<T, Error>;
