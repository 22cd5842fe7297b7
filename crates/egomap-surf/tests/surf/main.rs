//! Integration tests of egomap-surf on real images (opencv-doc's graffiti pair and photos;
//! run `tools/scripts/fetch-data.sh` first). One binary, several topics.

mod api;
mod common;
mod graffiti;
mod invariance;
