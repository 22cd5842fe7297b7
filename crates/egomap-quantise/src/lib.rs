//! Quantisation: frames to binary bags of visual words.
//!
//! Not implemented yet: this crate is a placeholder laid down by the workspace skeleton
//! (issue #2); its stage issue fills it.
#![deny(missing_docs)]
