//! Visit matching (paper §7.3): every predicted visit is paired with every ground-truth
//! visit it overlaps in time; each pair is one co-occurrence (ground-truth station,
//! learned station).

use std::cmp::Ordering;
use std::collections::BTreeMap;

use egomap_format::{Segment, SegmentKind};

use crate::{Error, Result};

/// One predicted visit: its frames (inclusive) and the learned station it was assigned to.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PredictedVisit {
    /// The video it belongs to, when the assignments name one (multi-video maps).
    pub video: Option<String>,
    /// First frame of the visit.
    pub start_frame: u64,
    /// Last frame of the visit (inclusive).
    pub end_frame: u64,
    /// Learned station label (the map's station id, a k-means cluster, ...).
    pub station: String,
}

/// One co-occurrence: a predicted visit overlapping a ground-truth visit.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize)]
pub struct MatchedPair {
    /// Which `match_visits` call (video) it came from, counting from 0.
    pub video: usize,
    /// Index of the predicted visit in that call's list.
    pub predicted: usize,
    /// Index of the ground-truth segment in that call's list.
    pub truth: usize,
    /// Ground-truth station label.
    pub truth_station: String,
    /// Learned station label.
    pub learned_station: String,
    /// Frames the two visits share.
    pub overlap_frames: u64,
}

/// The result of matching one or more videos' visits, pooled.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Matching {
    /// Every co-occurrence.
    pub pairs: Vec<MatchedPair>,
    /// Predicted visits seen.
    pub predicted_visits: usize,
    /// Ground-truth visits seen (transitions are not counted).
    pub truth_visits: usize,
    /// Predicted visits that overlap no ground-truth visit (they fall in ground-truth
    /// transitions or unannotated frames) and so contribute nothing.
    pub unmatched_predicted: usize,
    /// Ground-truth visits that no predicted visit overlaps.
    pub missed_truth: usize,
    /// Predicted visits per learned station (all of them, matched or not).
    pub learned_visit_counts: BTreeMap<String, usize>,
    /// Ground-truth visits per ground-truth station.
    pub truth_visit_counts: BTreeMap<String, usize>,
    videos: usize,
}

/// Matches one video's predicted visits with its ground-truth segments (transitions in
/// `truth` are ignored). Frames are inclusive at both ends, so visits sharing one frame
/// overlap.
///
/// ```
/// use egomap_eval::{match_visits, PredictedVisit};
/// use egomap_format::{Segment, SegmentKind};
/// let gt = vec![
///     Segment { start_frame: 0, end_frame: 99, kind: SegmentKind::Visit, label: Some("desk".into()) },
///     Segment { start_frame: 100, end_frame: 149, kind: SegmentKind::Transition, label: None },
///     Segment { start_frame: 150, end_frame: 300, kind: SegmentKind::Visit, label: Some("kitchen".into()) },
/// ];
/// let pred = vec![PredictedVisit { video: None, start_frame: 20, end_frame: 160, station: "0".into() }];
/// let m = match_visits(&pred, &gt).unwrap();
/// assert_eq!(m.pairs.len(), 2); // overlaps both ground-truth visits
/// ```
pub fn match_visits(predicted: &[PredictedVisit], truth: &[Segment]) -> Result<Matching> {
    let mut m = Matching::default();
    m.add_video(predicted, truth)?;
    Ok(m)
}

impl Matching {
    /// Matches one more video's visits and pools them with those already here.
    pub fn add_video(&mut self, predicted: &[PredictedVisit], truth: &[Segment]) -> Result<()> {
        let video = self.videos;
        let mut gt: Vec<(usize, &Segment, &str)> = Vec::new();
        for (i, s) in truth.iter().enumerate() {
            if s.kind != SegmentKind::Visit {
                continue;
            }
            let label =
                s.label
                    .as_deref()
                    .filter(|l| !l.is_empty())
                    .ok_or(Error::MissingLabel {
                        index: i,
                        start_frame: s.start_frame,
                        end_frame: s.end_frame,
                    })?;
            gt.push((i, s, label));
        }
        // Visits are hundreds per video: the quadratic scan is cheap and obviously right.
        let mut hit = vec![false; gt.len()];
        for (p_idx, p) in predicted.iter().enumerate() {
            let mut any = false;
            for (g_idx, &(i, s, label)) in gt.iter().enumerate() {
                let lo = p.start_frame.max(s.start_frame);
                let hi = p.end_frame.min(s.end_frame);
                if lo <= hi {
                    any = true;
                    hit[g_idx] = true;
                    self.pairs.push(MatchedPair {
                        video,
                        predicted: p_idx,
                        truth: i,
                        truth_station: label.to_string(),
                        learned_station: p.station.clone(),
                        overlap_frames: hi - lo + 1,
                    });
                }
            }
            if !any {
                self.unmatched_predicted += 1;
            }
            *self
                .learned_visit_counts
                .entry(p.station.clone())
                .or_insert(0) += 1;
        }
        for &(_, _, label) in &gt {
            *self
                .truth_visit_counts
                .entry(label.to_string())
                .or_insert(0) += 1;
        }
        self.missed_truth += hit.iter().filter(|&&h| !h).count();
        self.predicted_visits += predicted.len();
        self.truth_visits += gt.len();
        self.videos += 1;
        Ok(())
    }

    /// Number of videos matched.
    pub fn videos(&self) -> usize {
        self.videos
    }
}

/// The natural order of labels (station "10" follows "9"): the one order of names,
/// [`egomap_format::natural_cmp`].
pub use egomap_format::natural_cmp;

/// A label that sorts naturally (see [`natural_cmp`]).
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) struct NaturalLabel(pub(crate) String);

impl PartialOrd for NaturalLabel {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for NaturalLabel {
    fn cmp(&self, other: &Self) -> Ordering {
        natural_cmp(&self.0, &other.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn visit(s: u64, e: u64, label: &str) -> Segment {
        Segment {
            start_frame: s,
            end_frame: e,
            kind: SegmentKind::Visit,
            label: Some(label.into()),
        }
    }

    fn trans(s: u64, e: u64) -> Segment {
        Segment {
            start_frame: s,
            end_frame: e,
            kind: SegmentKind::Transition,
            label: None,
        }
    }

    fn pred(s: u64, e: u64, st: &str) -> PredictedVisit {
        PredictedVisit {
            video: None,
            start_frame: s,
            end_frame: e,
            station: st.into(),
        }
    }

    #[test]
    fn one_pair_per_overlap() {
        let gt = vec![
            visit(0, 99, "a"),
            trans(100, 119),
            visit(120, 199, "b"),
            visit(250, 300, "a"),
        ];
        let p = vec![
            pred(10, 50, "0"),   // inside a
            pred(90, 130, "1"),  // spans a, the transition and b: two pairs
            pred(105, 115, "2"), // inside the transition only: unmatched
            pred(199, 250, "1"), // touches the last frame of b and the first of a
        ];
        let m = match_visits(&p, &gt).unwrap();
        let got: Vec<(usize, usize, &str, &str, u64)> = m
            .pairs
            .iter()
            .map(|x| {
                (
                    x.predicted,
                    x.truth,
                    &*x.truth_station,
                    &*x.learned_station,
                    x.overlap_frames,
                )
            })
            .collect();
        assert_eq!(
            got,
            vec![
                (0, 0, "a", "0", 41),
                (1, 0, "a", "1", 10),
                (1, 2, "b", "1", 11),
                (3, 2, "b", "1", 1),
                (3, 3, "a", "1", 1),
            ]
        );
        assert_eq!(m.unmatched_predicted, 1);
        assert_eq!(m.missed_truth, 0);
        assert_eq!((m.predicted_visits, m.truth_visits), (4, 3));
        assert_eq!(m.learned_visit_counts.get("1"), Some(&2));
        assert_eq!(m.truth_visit_counts.get("a"), Some(&2));
    }

    #[test]
    fn missed_and_pooled_videos() {
        let mut m =
            match_visits(&[pred(0, 10, "0")], &[visit(0, 5, "a"), visit(50, 60, "b")]).unwrap();
        assert_eq!(m.missed_truth, 1);
        m.add_video(&[pred(3, 4, "7")], &[visit(0, 9, "b")])
            .unwrap();
        assert_eq!(m.videos(), 2);
        assert_eq!(m.pairs.len(), 2);
        assert_eq!(m.pairs[1].video, 1);
        assert_eq!(m.truth_visit_counts.get("b"), Some(&2));
    }

    #[test]
    fn unlabelled_visit_is_an_error() {
        let mut g = visit(0, 5, "a");
        g.label = None;
        assert!(matches!(
            match_visits(&[], &[g]),
            Err(Error::MissingLabel { index: 0, .. })
        ));
    }
}
