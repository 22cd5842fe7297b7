//! Placeholder so the workspace manifest parses; replaced by its owner.
fn main() {}
