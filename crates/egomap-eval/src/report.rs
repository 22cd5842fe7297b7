//! `evaluate`: matching, contingency table and every score, with a printable report.

use std::fmt;

use egomap_format::Segment;

use crate::matching::NaturalLabel;
use crate::{
    match_visits, AverageMethod, Contingency, Error, Matching, PredictedVisit, Result, Scores,
};

/// The evaluation of a learned map's visits against the ground truth.
#[derive(Clone, Debug, PartialEq)]
pub struct EvalReport {
    /// Every score of the contingency table.
    pub scores: Scores,
    /// The contingency table: rows are ground-truth stations, columns learned stations,
    /// cells co-occurrence counts (matched visit pairs).
    pub contingency: Contingency,
    /// Row labels of `contingency` (ground-truth stations, natural order).
    pub truth_stations: Vec<String>,
    /// Column labels of `contingency` (learned stations that matched, natural order).
    pub learned_stations: Vec<String>,
    /// The matching the table was built from.
    pub matching: Matching,
}

/// Evaluates one video: matches `predicted` visits with the ground-truth `truth` segments
/// (§7.3) and scores the resulting contingency table. Fails with [`Error::NoOverlap`] when
/// nothing matches, since every score of an empty table is a convention, not a result.
pub fn evaluate(predicted: &[PredictedVisit], truth: &[Segment]) -> Result<EvalReport> {
    evaluate_matching(match_visits(predicted, truth)?)
}

/// Scores a matching (for several videos pooled, build it with [`Matching::add_video`]).
pub fn evaluate_matching(matching: Matching) -> Result<EvalReport> {
    if matching.pairs.is_empty() {
        return Err(Error::NoOverlap {
            predicted: matching.predicted_visits,
            ground_truth: matching.truth_visits,
        });
    }
    let (contingency, rows, cols) = Contingency::from_pairs(matching.pairs.iter().map(|p| {
        (
            NaturalLabel(p.truth_station.clone()),
            NaturalLabel(p.learned_station.clone()),
        )
    }));
    Ok(EvalReport {
        scores: Scores::new(&contingency),
        contingency,
        truth_stations: rows.into_iter().map(|l| l.0).collect(),
        learned_stations: cols.into_iter().map(|l| l.0).collect(),
        matching,
    })
}

impl EvalReport {
    /// Everything, for programs: every score at full precision, the counts, the contingency
    /// table (rows: ground-truth stations, columns: learned) and the matched pairs.
    pub fn to_json(&self) -> serde_json::Value {
        let m = &self.matching;
        serde_json::json!({
            "ami": self.scores.ami.max,
            "scores": self.scores,
            "truth_stations": self.truth_stations,
            "learned_stations": self.learned_stations,
            "learned_station_count": self.learned_station_count(),
            "truth_station_count": self.truth_station_count(),
            // Rows: truth_stations, columns: learned_stations.
            "contingency": self.contingency.dense(),
            "matched_pairs": m.pairs,
            "predicted_visits": m.predicted_visits,
            "truth_visits": m.truth_visits,
            "unmatched_predicted": m.unmatched_predicted,
            "missed_truth": m.missed_truth,
            "degenerate": self.degenerate(),
        })
    }

    /// Why the scores mean little, if they do: a table with one row or one column (one
    /// station on either side) scores by convention, not by agreement.
    pub fn degenerate(&self) -> Option<String> {
        let (r, c) = (self.contingency.rows(), self.contingency.cols());
        if r < 2 || c < 2 {
            Some(format!(
                "{} matched pair(s) over {r} ground-truth and {c} learned station(s): with one \
                 station on either side the scores are conventions, not a result",
                self.matching.pairs.len()
            ))
        } else {
            None
        }
    }

    /// The paper's score: AMI with max(H(L), H(G)) normalisation (eq 20).
    pub fn ami(&self) -> f64 {
        self.scores.ami.max
    }

    /// Learned stations with at least one visit (matched or not).
    pub fn learned_station_count(&self) -> usize {
        self.matching.learned_visit_counts.len()
    }

    /// Ground-truth stations with at least one visit.
    pub fn truth_station_count(&self) -> usize {
        self.matching.truth_visit_counts.len()
    }

    /// The ground-truth station a learned station shares most co-occurrences with (ties:
    /// the first in natural order), e.g. to name the nodes of a [`crate::MapGraph`].
    pub fn majority_truth(&self, learned: &str) -> Option<&str> {
        let j = self.learned_stations.iter().position(|s| s == learned)?;
        let mut best: Option<(u64, usize)> = None;
        for &(i, jj, c) in self.contingency.cells() {
            if jj == j && best.is_none_or(|(bc, _)| c > bc) {
                best = Some((c, i));
            }
        }
        best.map(|(_, i)| self.truth_stations[i].as_str())
    }

    /// The contingency table as text, ground-truth stations as rows. Columns beyond
    /// `max_cols` are summed into one "other" column so wide tables stay readable.
    pub fn contingency_table(&self, max_cols: usize) -> String {
        let d = self.contingency.dense();
        let shown = self.learned_stations.len().min(max_cols.max(1));
        let extra = self.learned_stations.len() > shown;
        let mut header: Vec<String> = self.learned_stations[..shown].to_vec();
        if extra {
            header.push("other".into());
        }
        header.push("total".into());
        let rw = self
            .truth_stations
            .iter()
            .map(|s| s.chars().count())
            .max()
            .unwrap_or(0)
            .max("truth \\ learned".len());
        let mut rows: Vec<Vec<String>> = Vec::new();
        for (i, row) in d.iter().enumerate() {
            let mut r: Vec<String> = row[..shown].iter().map(|c| cell(*c)).collect();
            if extra {
                r.push(cell(row[shown..].iter().sum()));
            }
            r.push(self.contingency.row_sums()[i].to_string());
            rows.push(r);
        }
        let mut totals: Vec<String> = self.contingency.col_sums()[..shown]
            .iter()
            .map(|c| c.to_string())
            .collect();
        if extra {
            totals.push(
                self.contingency.col_sums()[shown..]
                    .iter()
                    .sum::<u64>()
                    .to_string(),
            );
        }
        totals.push(self.contingency.n().to_string());
        let widths: Vec<usize> = (0..header.len())
            .map(|j| {
                std::iter::once(&header[j])
                    .chain(rows.iter().map(|r| &r[j]))
                    .chain(std::iter::once(&totals[j]))
                    .map(|s| s.chars().count())
                    .max()
                    .unwrap_or(1)
            })
            .collect();
        let mut out = String::new();
        let line = |out: &mut String, name: &str, cells: &[String]| {
            out.push_str(&format!("{name:<rw$}"));
            for (c, w) in cells.iter().zip(&widths) {
                out.push_str(&format!("  {c:>w$}"));
            }
            out.push('\n');
        };
        line(&mut out, "truth \\ learned", &header);
        for (name, r) in self.truth_stations.iter().zip(&rows) {
            line(&mut out, name, r);
        }
        line(&mut out, "total", &totals);
        out
    }
}

fn cell(c: u64) -> String {
    if c == 0 {
        ".".into()
    } else {
        c.to_string()
    }
}

/// The summary: matching counts, station counts and every score. The alternate form
/// (`{:#}`) appends the contingency table (at most 30 columns; see
/// [`EvalReport::contingency_table`] for another width).
impl fmt::Display for EvalReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let s = &self.scores;
        let m = &self.matching;
        writeln!(f, "visit matching (paper §7.3)")?;
        writeln!(f, "  co-occurrences (matched pairs)  {}", m.pairs.len())?;
        writeln!(
            f,
            "  predicted visits                {}  ({} overlap no ground-truth visit)",
            m.predicted_visits, m.unmatched_predicted
        )?;
        writeln!(
            f,
            "  ground-truth visits             {}  ({} overlapped by no predicted visit)",
            m.truth_visits, m.missed_truth
        )?;
        writeln!(
            f,
            "  stations                        ground truth {}, learned {} ({} matched)",
            self.truth_station_count(),
            self.learned_station_count(),
            self.learned_stations.len()
        )?;
        writeln!(f, "scores (natural logs)")?;
        writeln!(f, "  AMI (max, eq 20)  {:>8.4}", s.ami.max)?;
        write!(f, "  AMI               ")?;
        for meth in [
            AverageMethod::Min,
            AverageMethod::Geometric,
            AverageMethod::Arithmetic,
        ] {
            write!(f, " {meth} {:.4}", s.ami.get(meth))?;
        }
        writeln!(f)?;
        write!(f, "  NMI               ")?;
        for meth in AverageMethod::ALL {
            write!(f, " {meth} {:.4}", s.nmi.get(meth))?;
        }
        writeln!(f)?;
        writeln!(f, "  ARI               {:>8.4}", s.ari)?;
        writeln!(
            f,
            "  purity            {:>8.4}   inverse purity {:.4}",
            s.purity, s.inverse_purity
        )?;
        writeln!(
            f,
            "  MI {:.4}  E[MI] {:.4}  H(ground truth) {:.4}  H(learned) {:.4}",
            s.mi, s.emi, s.h_truth, s.h_pred
        )?;
        if f.alternate() {
            writeln!(f, "contingency table (co-occurrences)")?;
            f.write_str(&self.contingency_table(30))?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use egomap_format::SegmentKind;

    fn visit(s: u64, e: u64, label: &str) -> Segment {
        Segment {
            start_frame: s,
            end_frame: e,
            kind: SegmentKind::Visit,
            label: Some(label.into()),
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
    fn perfect_map_scores_one() {
        let gt: Vec<Segment> = (0..9)
            .map(|i| {
                visit(
                    i * 100,
                    i * 100 + 79,
                    ["desk", "kitchen", "lab"][(i % 3) as usize],
                )
            })
            .collect();
        let p: Vec<PredictedVisit> = (0..9)
            .map(|i| {
                pred(
                    i * 100 + 2,
                    i * 100 + 75,
                    ["10", "2", "7"][(i % 3) as usize],
                )
            })
            .collect();
        let r = evaluate(&p, &gt).unwrap();
        assert!((r.ami() - 1.0).abs() < 1e-12);
        assert_eq!(r.learned_stations, ["2", "7", "10"]);
        assert_eq!(r.truth_stations, ["desk", "kitchen", "lab"]);
        assert_eq!(r.contingency.get(0, 2), 3); // desk ↔ 10
        let text = r.to_string();
        assert!(text.contains("AMI (max, eq 20)    1.0000"), "{text}");
        assert!(!text.contains("desk"), "{text}");
        let full = format!("{r:#}");
        assert!(full.starts_with(&text) && full.contains("desk"), "{full}");
    }

    #[test]
    fn merged_stations_lower_the_score() {
        let gt: Vec<Segment> = (0..12)
            .map(|i| {
                visit(
                    i * 100,
                    i * 100 + 79,
                    ["a", "b", "c", "d"][(i % 4) as usize],
                )
            })
            .collect();
        // c and d merged into one learned station.
        let p: Vec<PredictedVisit> = (0..12)
            .map(|i| {
                pred(
                    i * 100,
                    i * 100 + 79,
                    ["0", "1", "2", "2"][(i % 4) as usize],
                )
            })
            .collect();
        let r = evaluate(&p, &gt).unwrap();
        assert!(r.ami() > 0.3 && r.ami() < 0.95, "{}", r.ami());
        assert_eq!((r.truth_station_count(), r.learned_station_count()), (4, 3));
        assert!((r.scores.purity - 0.75).abs() < 1e-12);
        assert_eq!(r.majority_truth("0"), Some("a"));
        assert_eq!(r.majority_truth("2"), Some("c"));
        assert_eq!(r.majority_truth("9"), None);
        assert_eq!(r.scores.inverse_purity, 1.0);
    }

    #[test]
    fn nothing_matches_is_an_error() {
        let e = evaluate(&[pred(500, 600, "0")], &[visit(0, 10, "a")]).unwrap_err();
        assert!(matches!(
            e,
            Error::NoOverlap {
                predicted: 1,
                ground_truth: 1
            }
        ));
    }

    #[test]
    fn wide_tables_fold_columns() {
        let gt = vec![visit(0, 1000, "a")];
        let p: Vec<PredictedVisit> = (0..40)
            .map(|i| pred(i * 20, i * 20 + 5, &i.to_string()))
            .collect();
        let r = evaluate(&p, &gt).unwrap();
        let t = r.contingency_table(5);
        let header = t.lines().next().unwrap();
        assert!(
            header.contains("other") && header.contains("total") && !header.contains(" 5 "),
            "{t}"
        );
        let row: Vec<&str> = t.lines().nth(1).unwrap().split_whitespace().collect();
        assert_eq!(row, ["a", "1", "1", "1", "1", "1", "35", "40"], "{t}");
    }
}
