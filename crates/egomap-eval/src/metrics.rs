//! Information-theoretic and pair-counting scores of a contingency table: entropies, mutual
//! information, the exact expected mutual information, AMI, NMI, ARI and purity.
//!
//! Natural logarithms throughout. Conventions follow scikit-learn (1.x) where it defines
//! them; the degenerate cases it leaves to rounding are defined here (see [`ami`]).

use std::collections::BTreeMap;
use std::fmt;
use std::str::FromStr;

use crate::special::LnFactorial;
use crate::{Contingency, Error};

/// How two entropies are combined into the normaliser of AMI and NMI (scikit-learn's
/// `average_method`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum AverageMethod {
    /// min(H(L), H(G)).
    Min,
    /// √(H(L) · H(G)).
    Geometric,
    /// (H(L) + H(G)) / 2: scikit-learn's default.
    Arithmetic,
    /// max(H(L), H(G)): the paper's eq 20 (the default here).
    #[default]
    Max,
}

impl AverageMethod {
    /// All four methods, in the order min, geometric, arithmetic, max.
    pub const ALL: [AverageMethod; 4] = [
        AverageMethod::Min,
        AverageMethod::Geometric,
        AverageMethod::Arithmetic,
        AverageMethod::Max,
    ];

    /// scikit-learn's name: "min", "geometric", "arithmetic" or "max".
    pub fn as_str(&self) -> &'static str {
        match self {
            AverageMethod::Min => "min",
            AverageMethod::Geometric => "geometric",
            AverageMethod::Arithmetic => "arithmetic",
            AverageMethod::Max => "max",
        }
    }

    /// Combines two entropies.
    pub fn average(&self, u: f64, v: f64) -> f64 {
        match self {
            AverageMethod::Min => u.min(v),
            AverageMethod::Geometric => (u * v).sqrt(),
            AverageMethod::Arithmetic => (u + v) / 2.0,
            AverageMethod::Max => u.max(v),
        }
    }
}

impl fmt::Display for AverageMethod {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for AverageMethod {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self, Error> {
        AverageMethod::ALL
            .into_iter()
            .find(|m| m.as_str() == s)
            .ok_or_else(|| Error::Invalid {
                name: "average method",
                message: format!("{s:?} (expected min, geometric, arithmetic or max)"),
            })
    }
}

/// Entropy (nats) of a labeling given its cluster sizes. Zero-size clusters are ignored;
/// no samples or one cluster give 0. (scikit-learn returns 1.0 for an empty labeling, a
/// value none of its scores ever uses; 0 is the entropy of the empty distribution.)
pub fn entropy(sizes: &[u64]) -> f64 {
    let n: u64 = sizes.iter().sum();
    let nonzero = sizes.iter().filter(|&&s| s > 0).count();
    if nonzero <= 1 {
        return 0.0;
    }
    let ln_n = (n as f64).ln();
    // Σ (s/n)(ln n − ln s): ln(a/b) as ln a − ln b, as scikit-learn does, for precision.
    sizes
        .iter()
        .filter(|&&s| s > 0)
        .map(|&s| (s as f64 / n as f64) * (ln_n - (s as f64).ln()))
        .sum()
}

/// Mutual information MI(L, G) (nats) of the table. 0 when either labeling has one
/// cluster, or there are no samples; never negative.
pub fn mutual_info(c: &Contingency) -> f64 {
    if c.rows() <= 1 || c.cols() <= 1 {
        return 0.0;
    }
    let n = c.n() as f64;
    let ln_n = n.ln();
    let mut mi = 0.0;
    for &(i, j, nij) in c.cells() {
        let p = nij as f64 / n;
        let outer = (c.row_sums()[i] as f64) * (c.col_sums()[j] as f64);
        let term = p * ((nij as f64).ln() - ln_n) + p * (2.0 * ln_n - outer.ln());
        // scikit-learn zeroes terms below machine epsilon (rounding residue of zero terms).
        if term.abs() >= f64::EPSILON {
            mi += term;
        }
    }
    mi.max(0.0)
}

/// The exact expected mutual information E\[MI\] under the permutation model (random
/// labelings with the table's row and column sums), Vinh, Epps & Bailey (JMLR 2010),
/// eq. 24a.
///
/// Every term's hypergeometric probability is evaluated in log space from a table of
/// ln k!, so nothing overflows for any sample count. Rows (and columns) with equal sums
/// contribute identical terms, so the sum runs over distinct sums with multiplicities:
/// O(distinct row sums × distinct column sums × min sum), a handful of distinct values
/// even for thousands of samples and clusters.
pub fn expected_mutual_info(c: &Contingency) -> f64 {
    if c.rows() <= 1 || c.cols() <= 1 {
        return 0.0;
    }
    let n = c.n();
    let lnf = LnFactorial::new(n as usize);
    let a = multiplicities(c.row_sums());
    let b = multiplicities(c.col_sums());
    let nf = n as f64;
    let ln_n = nf.ln();
    let mut emi = 0.0;
    for (&ai, &ma) in &a {
        let ln_a = (ai as f64).ln();
        for (&bj, &mb) in &b {
            let ln_b = (bj as f64).ln();
            // ln of a! b! (N−a)! (N−b)! / N!, the part of every term that does not vary
            // with n_ij.
            let base = lnf.get(ai) + lnf.get(bj) + lnf.get(n - ai) + lnf.get(n - bj) - lnf.get(n);
            let lo = (ai + bj).saturating_sub(n).max(1);
            let hi = ai.min(bj);
            let mut s = 0.0;
            for k in lo..=hi {
                let kf = k as f64;
                let ln_p = base
                    - lnf.get(k)
                    - lnf.get(ai - k)
                    - lnf.get(bj - k)
                    - lnf.get(n + k - ai - bj);
                s += (kf / nf) * (ln_n + kf.ln() - ln_a - ln_b) * ln_p.exp();
            }
            emi += (ma * mb) as f64 * s;
        }
    }
    emi
}

fn multiplicities(sums: &[u64]) -> BTreeMap<u64, u64> {
    let mut m = BTreeMap::new();
    for &s in sums {
        *m.entry(s).or_insert(0u64) += 1;
    }
    m
}

/// The pieces AMI is made of, computed once for all four normalisations.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InfoTerms {
    /// H(G): entropy of the rows (ground truth).
    pub h_rows: f64,
    /// H(L): entropy of the columns (prediction).
    pub h_cols: f64,
    /// MI(L, G).
    pub mi: f64,
    /// E[MI(L, G)] under the permutation model.
    pub emi: f64,
    one_to_one: bool,
    trivial: bool,
}

impl InfoTerms {
    /// Computes entropies, MI and EMI of a table.
    pub fn new(c: &Contingency) -> Self {
        InfoTerms {
            h_rows: entropy(c.row_sums()),
            h_cols: entropy(c.col_sums()),
            mi: mutual_info(c),
            emi: expected_mutual_info(c),
            one_to_one: c.is_one_to_one(),
            trivial: c.rows() == c.cols() && c.rows() <= 1,
        }
    }

    /// AMI with the given normalisation; see [`ami`].
    pub fn ami(&self, method: AverageMethod) -> f64 {
        // scikit-learn: both labelings one cluster (or no samples) is a perfect match.
        if self.trivial {
            return 1.0;
        }
        let normaliser = method.average(self.h_rows, self.h_cols);
        let denominator = normaliser - self.emi;
        // The denominator is zero in exact arithmetic only when EMI reaches the
        // normaliser, i.e. when every permutation gives the same MI: both labelings are
        // all singletons, or (min normalisation) one of them is. There AMI is 0/0 and
        // scikit-learn returns rounding noise divided by epsilon; we define it: 1 for
        // the same partition, else 0 (the paper: "zero when the number of nodes ... is
        // equal to the number of visits").
        if denominator.abs() <= 1e-12 * normaliser.max(1.0) {
            return if self.one_to_one { 1.0 } else { 0.0 };
        }
        // Keep scikit-learn's sign-preserving floor.
        let denominator = if denominator < 0.0 {
            denominator.min(-f64::EPSILON)
        } else {
            denominator.max(f64::EPSILON)
        };
        (self.mi - self.emi) / denominator
    }

    /// NMI with the given normalisation; see [`nmi`].
    pub fn nmi(&self, method: AverageMethod) -> f64 {
        if self.trivial {
            return 1.0;
        }
        if self.mi == 0.0 {
            return 0.0;
        }
        self.mi / method.average(self.h_rows, self.h_cols)
    }
}

/// Adjusted mutual information, AMI = (MI − E\[MI\]) / (avg(H(L), H(G)) − E\[MI\]), with the
/// exact E\[MI\] of Vinh, Epps & Bailey (2010). The paper's eq 20 is `AverageMethod::Max`.
///
/// 1 for identical partitions, about 0 for independent ones, can be negative. Edge cases
/// (scikit-learn's where it defines them): no samples, or both labelings a single
/// cluster, give 1; one labeling a single cluster and the other not gives 0. Where the
/// denominator vanishes (both labelings all singletons; with `Min`, either one all
/// singletons) the value is 1 for the same partition and 0 otherwise.
///
/// ```
/// use egomap_eval::{ami, AverageMethod, Contingency};
/// let (c, _, _) = Contingency::from_labels(&[0, 0, 1, 1], &[5, 5, 7, 7]).unwrap();
/// assert!((ami(&c, AverageMethod::Max) - 1.0).abs() < 1e-12);
/// ```
pub fn ami(c: &Contingency, method: AverageMethod) -> f64 {
    InfoTerms::new(c).ami(method)
}

/// Normalised mutual information MI / avg(H(L), H(G)). As scikit-learn: 1 when both
/// labelings are one cluster (or there are no samples), 0 when MI is 0.
pub fn nmi(c: &Contingency, method: AverageMethod) -> f64 {
    let t = InfoTerms {
        h_rows: entropy(c.row_sums()),
        h_cols: entropy(c.col_sums()),
        mi: mutual_info(c),
        emi: 0.0,
        one_to_one: c.is_one_to_one(),
        trivial: c.rows() == c.cols() && c.rows() <= 1,
    };
    t.nmi(method)
}

/// Adjusted Rand index (Hubert & Arabie 1985), in scikit-learn's pair-confusion form with
/// exact integer counts. 1 for identical partitions, including no samples and both
/// labelings a single cluster (scikit-learn's convention).
pub fn ari(c: &Contingency) -> f64 {
    let n = c.n() as i128;
    let sum_sq: i128 = c
        .cells()
        .iter()
        .map(|&(_, _, x)| (x as i128) * (x as i128))
        .sum();
    // Σ_ij n_ij b_j and Σ_ij n_ij a_i.
    let dot_cols: i128 = c
        .cells()
        .iter()
        .map(|&(_, j, x)| x as i128 * c.col_sums()[j] as i128)
        .sum();
    let dot_rows: i128 = c
        .cells()
        .iter()
        .map(|&(i, _, x)| x as i128 * c.row_sums()[i] as i128)
        .sum();
    // Ordered pair counts: tp together in both, fp together only in the prediction, fn
    // together only in the truth, tn apart in both.
    let tp = sum_sq - n;
    let fp = dot_cols - sum_sq;
    let fn_ = dot_rows - sum_sq;
    let tn = n * n - fp - fn_ - sum_sq;
    if fn_ == 0 && fp == 0 {
        return 1.0;
    }
    let num = 2 * (tp * tn - fn_ * fp);
    let den = (tp + fn_) * (fn_ + tn) + (tp + fp) * (fp + tn);
    num as f64 / den as f64
}

/// Purity: the fraction of samples whose predicted cluster's majority true label is their
/// own, Σ_j max_i n_ij / N. 1 when there are no samples (nothing is impure). Its mirror,
/// inverse purity, is `purity(&c.transposed())`.
pub fn purity(c: &Contingency) -> f64 {
    if c.n() == 0 {
        return 1.0;
    }
    let mut best = vec![0u64; c.cols()];
    for &(_, j, x) in c.cells() {
        best[j] = best[j].max(x);
    }
    best.iter().sum::<u64>() as f64 / c.n() as f64
}

/// One value per normalisation.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct PerAverage {
    /// min(H(L), H(G)).
    pub min: f64,
    /// √(H(L) H(G)).
    pub geometric: f64,
    /// (H(L) + H(G)) / 2.
    pub arithmetic: f64,
    /// max(H(L), H(G)) (the paper's).
    pub max: f64,
}

impl PerAverage {
    fn from_fn(f: impl Fn(AverageMethod) -> f64) -> Self {
        PerAverage {
            min: f(AverageMethod::Min),
            geometric: f(AverageMethod::Geometric),
            arithmetic: f(AverageMethod::Arithmetic),
            max: f(AverageMethod::Max),
        }
    }

    /// The value for one method.
    pub fn get(&self, m: AverageMethod) -> f64 {
        match m {
            AverageMethod::Min => self.min,
            AverageMethod::Geometric => self.geometric,
            AverageMethod::Arithmetic => self.arithmetic,
            AverageMethod::Max => self.max,
        }
    }
}

/// Every score of one contingency table (rows: ground truth, columns: prediction).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Scores {
    /// Samples (co-occurrences).
    pub n: u64,
    /// Distinct ground-truth labels.
    pub truth_clusters: usize,
    /// Distinct predicted labels.
    pub pred_clusters: usize,
    /// H(G), nats.
    pub h_truth: f64,
    /// H(L), nats.
    pub h_pred: f64,
    /// MI(L, G), nats.
    pub mi: f64,
    /// E[MI(L, G)], nats.
    pub emi: f64,
    /// AMI under each normalisation (`ami.max` is the paper's eq 20).
    pub ami: PerAverage,
    /// NMI under each normalisation.
    pub nmi: PerAverage,
    /// Adjusted Rand index.
    pub ari: f64,
    /// Purity of the predicted clusters (Σ_j max_i n_ij / N).
    pub purity: f64,
    /// Inverse purity: purity of the ground-truth clusters w.r.t. the prediction.
    pub inverse_purity: f64,
}

impl Scores {
    /// Computes every score of the table.
    pub fn new(c: &Contingency) -> Self {
        let t = InfoTerms::new(c);
        Scores {
            n: c.n(),
            truth_clusters: c.rows(),
            pred_clusters: c.cols(),
            h_truth: t.h_rows,
            h_pred: t.h_cols,
            mi: t.mi,
            emi: t.emi,
            ami: PerAverage::from_fn(|m| t.ami(m)),
            nmi: PerAverage::from_fn(|m| t.nmi(m)),
            ari: ari(c),
            purity: purity(c),
            inverse_purity: purity(&c.transposed()),
        }
    }

    /// Computes every score of two labelings of the same samples.
    pub fn from_labels<A: Ord + Clone, B: Ord + Clone>(
        truth: &[A],
        pred: &[B],
    ) -> crate::Result<Self> {
        Ok(Self::new(&Contingency::from_labels(truth, pred)?.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(truth: &[u32], pred: &[u32]) -> Contingency {
        Contingency::from_labels(truth, pred).unwrap().0
    }

    /// E[MI] by brute force: the mean MI over every permutation of the prediction.
    fn brute_force_emi(truth: &[u32], pred: &[u32]) -> f64 {
        let mut p = pred.to_vec();
        let n = p.len();
        let mut total = 0.0;
        let mut count = 0u64;
        // Heap's algorithm.
        let mut c = vec![0usize; n];
        total += mutual_info(&table(truth, &p));
        count += 1;
        let mut i = 0;
        while i < n {
            if c[i] < i {
                if i % 2 == 0 {
                    p.swap(0, i);
                } else {
                    p.swap(c[i], i);
                }
                total += mutual_info(&table(truth, &p));
                count += 1;
                c[i] += 1;
                i = 0;
            } else {
                c[i] = 0;
                i += 1;
            }
        }
        total / count as f64
    }

    #[test]
    fn hand_computed_three_samples() {
        // truth a a b, pred x y y: table [[1,1],[0,1]].
        let c = table(&[0, 0, 1], &[0, 1, 1]);
        let h = 3f64.ln() - 2.0 / 3.0 * 2f64.ln();
        let mi = 1.6875f64.ln() / 3.0;
        // x lands on an `a` with probability 2/3 (MI as observed), else on `b` (MI = H).
        let emi = 2.0 / 3.0 * mi + h / 3.0;
        let s = Scores::new(&c);
        assert!((s.h_truth - h).abs() < 1e-15);
        assert!((s.h_pred - h).abs() < 1e-15);
        assert!((s.mi - mi).abs() < 1e-15);
        assert!((s.emi - emi).abs() < 1e-15);
        // (MI − EMI)/(H − EMI) = −(H − MI)/3 / (2(H − MI)/3) = −1/2 for every average.
        for m in AverageMethod::ALL {
            assert!((s.ami.get(m) + 0.5).abs() < 1e-12, "{m}: {}", s.ami.get(m));
            assert!((s.nmi.get(m) - mi / h).abs() < 1e-12);
        }
        // Pairs: none together in both, one in each alone, expected 1/3, max 1: −1/2.
        assert!((s.ari + 0.5).abs() < 1e-15);
        assert!((s.purity - 2.0 / 3.0).abs() < 1e-15);
        assert!((s.inverse_purity - 2.0 / 3.0).abs() < 1e-15);
    }

    #[test]
    fn hand_computed_constant_mi_gives_zero() {
        // truth a a a b, pred x x y y: every permutation gives the same MI, so EMI = MI.
        let c = table(&[0, 0, 0, 1], &[0, 0, 1, 1]);
        let mi = 0.5 * (4.0f64 / 3.0).ln() + 0.25 * (2.0f64 / 3.0).ln() + 0.25 * 2f64.ln();
        assert!((mutual_info(&c) - mi).abs() < 1e-15);
        assert!((expected_mutual_info(&c) - mi).abs() < 1e-15);
        for m in AverageMethod::ALL {
            assert!(ami(&c, m).abs() < 1e-12);
        }
        assert!(ari(&c).abs() < 1e-15);
        assert!((entropy(c.row_sums()) - (4f64.ln() - 0.75 * 3f64.ln())).abs() < 1e-15);
    }

    #[test]
    fn emi_matches_permutation_average() {
        let cases: [(&[u32], &[u32]); 5] = [
            (&[0, 0, 1, 1, 2], &[0, 0, 0, 1, 1]),
            (&[0, 0, 0, 1, 1, 2, 2], &[0, 1, 1, 1, 2, 2, 3]),
            (&[0, 1, 2, 3, 0, 1], &[0, 0, 0, 1, 1, 2]),
            (&[0, 0, 0, 0, 0, 1, 2, 3], &[0, 0, 1, 1, 2, 2, 3, 3]),
            (&[0, 0, 1, 1, 1, 1, 1, 2], &[0, 1, 0, 1, 0, 1, 0, 1]),
        ];
        for (t, p) in cases {
            let want = brute_force_emi(t, p);
            let got = expected_mutual_info(&table(t, p));
            assert!((got - want).abs() < 1e-12, "{t:?} {p:?}: {got} vs {want}");
            // EMI is symmetric in its arguments.
            let swapped = expected_mutual_info(&table(p, t));
            assert!((swapped - got).abs() < 1e-13);
        }
    }

    #[test]
    fn normalisations_order() {
        // With H(G) ≠ H(L) and AMI > 0, a larger normaliser gives a smaller AMI.
        let c = table(
            &[0, 0, 0, 1, 1, 1, 2, 2, 2, 3, 3, 3],
            &[0, 0, 0, 1, 1, 1, 1, 1, 1, 2, 2, 3],
        );
        let s = Scores::new(&c);
        assert!(s.h_truth > s.h_pred);
        assert!(s.ami.min > s.ami.geometric);
        assert!(s.ami.geometric > s.ami.arithmetic);
        assert!(s.ami.arithmetic > s.ami.max);
        assert!(s.ami.max > 0.0);
        assert!(s.nmi.min > s.nmi.max);
        // NMI(max) is MI / H(G) here.
        assert!((s.nmi.max - s.mi / s.h_truth).abs() < 1e-15);
    }

    #[test]
    fn identical_partitions_score_one() {
        let t = [3, 3, 1, 1, 1, 7, 2, 2, 9, 9, 9, 9];
        let p = [0, 0, 5, 5, 5, 1, 4, 4, 8, 8, 8, 8];
        let s = Scores::from_labels(&t, &p).unwrap();
        for m in AverageMethod::ALL {
            assert!((s.ami.get(m) - 1.0).abs() < 1e-12);
            assert!((s.nmi.get(m) - 1.0).abs() < 1e-12);
        }
        assert_eq!(s.ari, 1.0);
        assert_eq!(s.purity, 1.0);
    }

    #[test]
    fn edge_case_empty() {
        let s = Scores::from_labels::<u8, u8>(&[], &[]).unwrap();
        assert_eq!(
            (s.ami.max, s.ami.min, s.nmi.arithmetic, s.ari),
            (1.0, 1.0, 1.0, 1.0)
        );
        assert_eq!((s.mi, s.emi, s.h_truth, s.h_pred), (0.0, 0.0, 0.0, 0.0));
        assert_eq!(s.purity, 1.0);
    }

    #[test]
    fn edge_case_one_cluster() {
        // Both one cluster: perfect match by convention.
        let s = Scores::from_labels(&[1, 1, 1, 1], &[2, 2, 2, 2]).unwrap();
        assert_eq!((s.ami.max, s.nmi.max, s.ari), (1.0, 1.0, 1.0));
        // One side one cluster: AMI 0 (the paper: a one-node map scores zero), NMI 0.
        let s = Scores::from_labels(&[0, 0, 1, 1, 2], &[7, 7, 7, 7, 7]).unwrap();
        for m in AverageMethod::ALL {
            assert_eq!(s.ami.get(m), 0.0, "{m}");
            assert_eq!(s.nmi.get(m), 0.0, "{m}");
        }
        assert_eq!(s.ari, 0.0);
        assert_eq!(s.emi, 0.0);
        assert!((s.purity - 0.4).abs() < 1e-15);
        assert_eq!(s.inverse_purity, 1.0);
    }

    #[test]
    fn edge_case_all_singletons() {
        // Prediction all singletons, truth not: MI = EMI = H(G), AMI 0 for every average.
        let truth = [0, 0, 0, 1, 1, 2, 2, 2, 2, 3];
        let pred: Vec<u32> = (0..10).collect();
        let s = Scores::from_labels(&truth, &pred).unwrap();
        assert!((s.mi - s.h_truth).abs() < 1e-12);
        assert!((s.emi - s.h_truth).abs() < 1e-12);
        for m in AverageMethod::ALL {
            assert!(s.ami.get(m).abs() < 1e-12, "{m}: {}", s.ami.get(m));
        }
        assert_eq!(s.ari, 0.0);
        assert_eq!(s.purity, 1.0);
        // Both all singletons: the same partition, AMI defined as 1 (0/0 otherwise).
        let s = Scores::from_labels(&pred, &pred).unwrap();
        assert!((s.emi - 10f64.ln()).abs() < 1e-12);
        for m in AverageMethod::ALL {
            assert_eq!(s.ami.get(m), 1.0);
        }
        assert_eq!(s.ari, 1.0);
    }

    #[test]
    fn thousands_of_samples_stay_finite() {
        // Large, skewed tables: EMI must stay finite and within [0, min H].
        let n = 5000u32;
        let truth: Vec<u32> = (0..n).map(|i| (i * 7919 % 101).min(i % 13)).collect();
        let pred: Vec<u32> = (0..n).map(|i| (i * 104_729) % 997).collect();
        let s = Scores::from_labels(&truth, &pred).unwrap();
        assert!(s.emi.is_finite() && s.emi > 0.0);
        assert!(s.emi <= s.h_truth.min(s.h_pred) + 1e-12);
        assert!(s.ami.max.abs() < 0.05, "unrelated labelings: {}", s.ami.max);
        let singletons: Vec<u32> = (0..n).collect();
        let s = Scores::from_labels(&truth, &singletons).unwrap();
        assert!(s.ami.max.abs() < 1e-9);
    }

    proptest::proptest! {
        #[test]
        fn invariants_hold(
            pairs in proptest::collection::vec((0u32..6, 0u32..9), 0..120),
            shift in 1u32..50,
        ) {
            let truth: Vec<u32> = pairs.iter().map(|p| p.0).collect();
            let pred: Vec<u32> = pairs.iter().map(|p| p.1).collect();
            let c = table(&truth, &pred);
            let s = Scores::new(&c);
            let hmin = s.h_truth.min(s.h_pred);
            proptest::prop_assert!(s.mi >= 0.0 && s.mi <= hmin + 1e-12);
            proptest::prop_assert!(s.emi >= 0.0 && s.emi <= hmin + 1e-12);
            for m in AverageMethod::ALL {
                proptest::prop_assert!(s.ami.get(m) <= 1.0 + 1e-12);
                proptest::prop_assert!(s.nmi.get(m) >= 0.0 && s.nmi.get(m) <= 1.0 + 1e-12);
            }
            proptest::prop_assert!(s.ari <= 1.0 + 1e-12);
            // Symmetric in its arguments (every average is symmetric).
            let t = Scores::new(&c.transposed());
            for m in AverageMethod::ALL {
                proptest::prop_assert!((s.ami.get(m) - t.ami.get(m)).abs() < 1e-12);
            }
            proptest::prop_assert!((s.ari - t.ari).abs() < 1e-15);
            // Renaming the labels (here reversing their order) changes nothing.
            let renamed: Vec<u32> = pred.iter().map(|p| 500 + shift - p * 7).collect();
            let r = Scores::from_labels(&truth, &renamed).unwrap();
            proptest::prop_assert!((r.ami.max - s.ami.max).abs() < 1e-12);
            proptest::prop_assert!((r.emi - s.emi).abs() < 1e-12);
            proptest::prop_assert_eq!(r.ari, s.ari);
            proptest::prop_assert_eq!(r.purity, s.purity);
        }
    }

    #[test]
    fn average_method_parses() {
        for m in AverageMethod::ALL {
            assert_eq!(m.as_str().parse::<AverageMethod>().unwrap(), m);
        }
        assert!("mean".parse::<AverageMethod>().is_err());
        assert_eq!(AverageMethod::default(), AverageMethod::Max);
    }
}
