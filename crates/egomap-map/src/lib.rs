//! The probabilistic map of EgoMap (Suveges & McKenna; paper §§3, 5, 6): stations with view
//! graphs, online localisation of every frame, and learning at the end of every visit.
//!
//! A frame is a set of visual words. The map holds stations; each station holds views
//! (D-vectors of P(e_d = 1)), a view transition count matrix and a mean-field view, and the
//! map holds station transition counts. During a visit each frame updates a view filter per
//! station, the station likelihoods (forward algorithm) and the station posterior; at the
//! end of the visit the MAP station (or a new one) is learned from the visit's frames. The
//! model is written up equation by equation in `docs/model.md`.
//!
//! ```
//! use egomap_format::FrameObservation;
//! use egomap_map::{Hypothesis, Map, MapParams, NewStationThreshold};
//!
//! # fn main() -> egomap_map::Result<()> {
//! // A 50-word vocabulary where every word occurs in 10% of training images.
//! let params = MapParams {
//!     new_station: NewStationThreshold::RelativeToPrior { margin: 0.05 },
//!     ..MapParams::default()
//! };
//! let mut map = Map::from_marginals(vec![0.1; 50], 0, params)?;
//! let frame = |i: u64, words: &[u32]| FrameObservation {
//!     frame_index: i, timestamp: i as f64 / 25.0, words: words.to_vec(), counts: None, features: 0,
//! };
//! map.begin_video("monday")?;
//! map.begin_visit()?;
//! for i in 0..10 {
//!     map.observe(&frame(i, &[1, 2, 3, 4, 5]))?;
//! }
//! let first = map.end_visit()?;
//! assert!(first.is_new);
//! // The same content again is recognised as station 0.
//! map.begin_visit()?;
//! for i in 20..30 {
//!     let loc = map.observe(&frame(i, &[1, 2, 3, 4, 5]))?;
//!     assert_eq!(loc.map_station, Hypothesis::Known(0));
//! }
//! assert_eq!(map.end_visit()?.station, 0);
//! # Ok(()) }
//! ```
#![deny(missing_docs)]
#![cfg_attr(not(test), warn(clippy::unwrap_used))]

pub mod calibrate;
mod counts;
mod error;
pub mod kernel;
mod map;
mod params;
mod persist;
mod revise;
mod stream;

pub use calibrate::{estimate_detector, CalibrationParams, DetectorEstimate, WindowHistogram};
pub use error::{Error, Result};
pub use kernel::{dense_log_likelihood, Detector, LikelihoodTable};
pub use map::{
    vocabulary_fingerprint, FrameLocalisation, Hypothesis, Map, StationContext, StationId,
    StationScore, ViewId, VisitDecision, VisitRecord, VisitScores, CLOSE_SHARE,
};
pub use params::{DetectorRates, MapParams, NewStationThreshold, Revise, WeightStorage};
pub use persist::{MapSummary, StationSummary, ViewSummary, MAP_FILE_VERSION};
pub use revise::{FinalVisit, Revision, VisitMove, MAX_REVISION_PASSES, REVISION_MEMO_BYTES};
pub use stream::{
    run_stream, Event, FrameCsvWriter, FrameRow, Recall, StreamPosition, StreamRunner,
    StreamSummary, VisitCsvWriter, VisitRow,
};
