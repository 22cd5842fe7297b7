//! Evaluation of learned maps against ground truth (paper §§7.3–7.4, SPEC §6): visit
//! matching, the contingency table, AMI with the exact expected mutual information and its
//! companions (NMI, ARI, purity), reading and writing the annotation and assignment CSVs,
//! the offline k-means baseline, and the figures (visit matching on a circle, the map as a
//! graph, AMI against station count, heat maps).
//!
//! Scores of two labelings:
//!
//! ```
//! use egomap_eval::{AverageMethod, Scores};
//! let truth = ["desk", "desk", "kitchen", "kitchen", "lab", "lab"];
//! let learned = [0, 0, 1, 1, 1, 2];
//! let s = Scores::from_labels(&truth, &learned).unwrap();
//! assert!(s.ami.get(AverageMethod::Max) > 0.3 && s.ami.max < 1.0);
//! assert_eq!(s.pred_clusters, 3);
//! ```
#![deny(missing_docs)]
#![cfg_attr(not(test), warn(clippy::unwrap_used))]

mod contingency;
mod csvio;
mod error;
pub mod figures;
mod kmeans;
mod matching;
mod metrics;
mod report;
mod special;

pub use contingency::Contingency;
pub use csvio::{
    group_by_video, read_annotation, read_assignment_rows, read_assignments, write_annotation,
    write_assignments, VisitAssignment, ANNOTATION_HEADER, ASSIGNMENTS_HEADER,
};
pub use error::{Error, Result};
pub use figures::{
    map_graph_dot, FigureOptions, Heatmap, MapGraph, MatchingCircle, SweepFigure, SweepMarker,
    SweepPoint, SweepSeries,
};
pub use kmeans::{
    kmeans, kmeans_baseline, predicted_from_labels, visit_mean_vectors, KMeansParams, KMeansResult,
};
pub use matching::{match_visits, natural_cmp, MatchedPair, Matching, PredictedVisit};
pub use metrics::{
    ami, ari, entropy, expected_mutual_info, mutual_info, nmi, purity, AverageMethod, InfoTerms,
    PerAverage, Scores,
};
pub use report::{evaluate, evaluate_matching, EvalReport};
pub use special::ln_gamma;
