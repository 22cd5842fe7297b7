//! Transition counts with a uniform prior count (paper §6.5), and log-space helpers.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

/// Observed transition counts between states named by stable ids. The probability of a
/// transition is `(prior + c_ij) / (n · prior + Σ_j c_ij)` over the n states that exist now
/// (MAP estimate with a uniform prior, §6.5); only observed counts are stored.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub(crate) struct Counts {
    /// (from, to) → count, ordered so iteration is deterministic.
    pub(crate) map: BTreeMap<(u32, u32), u64>,
}

impl Counts {
    pub(crate) fn inc(&mut self, from: u32, to: u32) {
        *self.map.entry((from, to)).or_insert(0) += 1;
    }

    pub(crate) fn get(&self, from: u32, to: u32) -> u64 {
        self.map.get(&(from, to)).copied().unwrap_or(0)
    }

    /// Drop every count into or out of `id`.
    pub(crate) fn remove_state(&mut self, id: u32) {
        self.map.retain(|&(a, b), _| a != id && b != id);
    }

    /// The transition structure over `ids` (in this order) for fast prediction.
    pub(crate) fn sparse(&self, ids: &[u32], prior: f64) -> SparseTrans {
        let n = ids.len();
        let pos: BTreeMap<u32, usize> = ids.iter().enumerate().map(|(i, &id)| (id, i)).collect();
        let mut row = vec![n as f64 * prior; n];
        let mut entries = Vec::new();
        for (&(a, b), &c) in &self.map {
            if let (Some(&i), Some(&j)) = (pos.get(&a), pos.get(&b)) {
                row[i] += c as f64;
                entries.push((i, j, c as f64));
            }
        }
        SparseTrans {
            inv_row: row.iter().map(|r| 1.0 / r).collect(),
            entries,
            prior,
        }
    }
}

/// A row-stochastic matrix `(prior + c_ij) / row_i` held as its sparse part.
#[derive(Clone, Debug, Default)]
pub(crate) struct SparseTrans {
    pub(crate) inv_row: Vec<f64>,
    pub(crate) entries: Vec<(usize, usize, f64)>,
    pub(crate) prior: f64,
}

impl SparseTrans {
    /// `out_j = Σ_i p_i · T_ij` for a distribution `p` over the states, in O(n + nnz).
    pub(crate) fn propagate(&self, p: &[f64], out: &mut [f64]) {
        let base: f64 = p
            .iter()
            .zip(&self.inv_row)
            .map(|(pi, r)| pi * r)
            .sum::<f64>()
            * self.prior;
        out.iter_mut().for_each(|o| *o = base);
        for &(i, j, c) in &self.entries {
            out[j] += p[i] * self.inv_row[i] * c;
        }
    }

    /// One transition probability T_ij of row `i`, given the observed count c_ij.
    pub(crate) fn prob(&self, i: usize, count: u64) -> f64 {
        (self.prior + count as f64) * self.inv_row[i]
    }
}

/// log Σ exp(x), safe for any finite inputs; −inf only for an empty slice.
pub(crate) fn log_sum_exp(x: &[f64]) -> f64 {
    let m = x.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if !m.is_finite() {
        return m;
    }
    m + x.iter().map(|v| (v - m).exp()).sum::<f64>().ln()
}

/// Index of the largest value, first one on ties (deterministic).
pub(crate) fn argmax(x: &[f64]) -> usize {
    let mut best = 0;
    for (i, &v) in x.iter().enumerate() {
        if v > x[best] {
            best = i;
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sparse_propagation_matches_dense_and_is_stochastic() {
        let mut c = Counts::default();
        c.inc(7, 7);
        c.inc(7, 7);
        c.inc(7, 9);
        c.inc(9, 3);
        c.inc(4, 7); // an id not among the states: ignored
        let ids = [3, 7, 9];
        let t = c.sparse(&ids, 5.0);
        let p = [0.2, 0.5, 0.3];
        let mut out = [0.0; 3];
        t.propagate(&p, &mut out);
        for (j, &oj) in out.iter().enumerate() {
            let want: f64 = (0..3)
                .map(|i| p[i] * t.prob(i, c.get(ids[i], ids[j])))
                .sum();
            assert!((oj - want).abs() < 1e-15);
        }
        assert!((out.iter().sum::<f64>() - 1.0).abs() < 1e-15);
        // Row of id 7: counts 2 (self) and 1 (to 9) over prior 5 each of 3 states.
        assert!((t.prob(1, 2) - 7.0 / 18.0).abs() < 1e-15);
    }

    #[test]
    fn log_sum_exp_survives_huge_magnitudes() {
        let v = log_sum_exp(&[-1e7, -1e7 - 1.0, -2e7]);
        assert!((v - (-1e7 + (1.0 + (-1f64).exp()).ln())).abs() < 1e-6);
        assert_eq!(argmax(&[1.0, 3.0, 3.0]), 1);
    }
}
