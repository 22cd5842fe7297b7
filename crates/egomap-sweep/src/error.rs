//! The sweep's error is the pipeline's ([`egomap_pipeline::Error`]): the experiment reads
//! and writes the pipeline's files and adds no failure of its own, only messages and the
//! context of what it was doing. Its `Display` and `source` chain read exactly as the command
//! line prints them (outermost first, joined by ": ").

pub use egomap_pipeline::error::{Context, Error, Result};

/// Return an [`Error::Message`] made by `format!`.
macro_rules! bail {
    ($($arg:tt)*) => {
        return Err($crate::error::Error::Message(format!($($arg)*)))
    };
}

/// Return an [`Error::Message`] made by `format!` unless `cond` holds.
macro_rules! ensure {
    ($cond:expr, $($arg:tt)*) => {
        if !$cond {
            $crate::error::bail!($($arg)*);
        }
    };
}

pub(crate) use {bail, ensure};
