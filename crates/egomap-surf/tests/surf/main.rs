//! Integration tests on real images.
