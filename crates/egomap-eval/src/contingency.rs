//! The contingency table of two labelings of the same samples.

use std::collections::BTreeMap;

use crate::{Error, Result};

/// Counts n_ij of samples with true label i (row) and predicted label j (column), stored
/// sparsely, with the row and column sums.
///
/// Every row and column has at least one sample: a label with no samples does not exist
/// (that is how labelings define it, and how scikit-learn's `contingency_matrix` builds it).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Contingency {
    row_sums: Vec<u64>,
    col_sums: Vec<u64>,
    /// Non-zero cells (row, column, count), sorted by row then column.
    cells: Vec<(usize, usize, u64)>,
    n: u64,
}

impl Contingency {
    /// Builds the table of two labelings of the same samples. Rows are the distinct
    /// values of `truth` in sorted order, columns those of `pred`; both are returned.
    ///
    /// ```
    /// use egomap_eval::Contingency;
    /// let (c, rows, cols) =
    ///     Contingency::from_labels(&["a", "a", "b"], &[1, 2, 2]).unwrap();
    /// assert_eq!(rows, ["a", "b"]);
    /// assert_eq!(cols, [1, 2]);
    /// assert_eq!(c.dense(), vec![vec![1, 1], vec![0, 1]]);
    /// ```
    pub fn from_labels<A: Ord + Clone, B: Ord + Clone>(
        truth: &[A],
        pred: &[B],
    ) -> Result<(Self, Vec<A>, Vec<B>)> {
        if truth.len() != pred.len() {
            return Err(Error::LengthMismatch {
                left: truth.len(),
                right: pred.len(),
            });
        }
        Ok(Self::from_pairs(
            truth.iter().cloned().zip(pred.iter().cloned()),
        ))
    }

    /// Builds the table from (true label, predicted label) pairs, one per sample (a
    /// co-occurrence). Returns the table and its sorted row and column labels.
    pub fn from_pairs<A: Ord + Clone, B: Ord + Clone>(
        pairs: impl IntoIterator<Item = (A, B)>,
    ) -> (Self, Vec<A>, Vec<B>) {
        let mut counts: BTreeMap<(A, B), u64> = BTreeMap::new();
        for p in pairs {
            *counts.entry(p).or_insert(0) += 1;
        }
        let mut rows: Vec<A> = counts.keys().map(|(a, _)| a.clone()).collect();
        rows.sort();
        rows.dedup();
        let mut cols: Vec<B> = counts.keys().map(|(_, b)| b.clone()).collect();
        cols.sort();
        cols.dedup();
        let cells = counts
            .into_iter()
            .map(|((a, b), n)| {
                // Both searches succeed: the labels were collected from these keys.
                let i = rows.binary_search(&a).unwrap_or(0);
                let j = cols.binary_search(&b).unwrap_or(0);
                (i, j, n)
            })
            .collect();
        (Self::from_cells(rows.len(), cols.len(), cells), rows, cols)
    }

    /// Builds the table from dense row-major counts (`rows * cols` values). Rows and
    /// columns whose counts are all zero are dropped (a label with no samples does not
    /// exist).
    pub fn from_dense(rows: usize, cols: usize, counts: &[u64]) -> Result<Self> {
        if counts.len() != rows * cols {
            return Err(Error::Invalid {
                name: "contingency counts",
                message: format!("{} values for a {rows} x {cols} table", counts.len()),
            });
        }
        let keep_row: Vec<bool> = (0..rows)
            .map(|i| counts[i * cols..(i + 1) * cols].iter().any(|&c| c > 0))
            .collect();
        let keep_col: Vec<bool> = (0..cols)
            .map(|j| (0..rows).any(|i| counts[i * cols + j] > 0))
            .collect();
        let row_index = compact_index(&keep_row);
        let col_index = compact_index(&keep_col);
        let mut cells = Vec::new();
        for i in 0..rows {
            for j in 0..cols {
                let c = counts[i * cols + j];
                if c > 0 {
                    cells.push((row_index[i], col_index[j], c));
                }
            }
        }
        let r = keep_row.iter().filter(|&&k| k).count();
        let c = keep_col.iter().filter(|&&k| k).count();
        Ok(Self::from_cells(r, c, cells))
    }

    fn from_cells(rows: usize, cols: usize, mut cells: Vec<(usize, usize, u64)>) -> Self {
        cells.sort_unstable();
        let mut row_sums = vec![0u64; rows];
        let mut col_sums = vec![0u64; cols];
        for &(i, j, c) in &cells {
            row_sums[i] += c;
            col_sums[j] += c;
        }
        let n = row_sums.iter().sum();
        Contingency {
            row_sums,
            col_sums,
            cells,
            n,
        }
    }

    /// Number of samples (co-occurrences).
    pub fn n(&self) -> u64 {
        self.n
    }

    /// Number of rows (distinct true labels).
    pub fn rows(&self) -> usize {
        self.row_sums.len()
    }

    /// Number of columns (distinct predicted labels).
    pub fn cols(&self) -> usize {
        self.col_sums.len()
    }

    /// Row sums a_i: samples per true label.
    pub fn row_sums(&self) -> &[u64] {
        &self.row_sums
    }

    /// Column sums b_j: samples per predicted label.
    pub fn col_sums(&self) -> &[u64] {
        &self.col_sums
    }

    /// Non-zero cells (row, column, count), sorted by row then column.
    pub fn cells(&self) -> &[(usize, usize, u64)] {
        &self.cells
    }

    /// The count of one cell.
    pub fn get(&self, row: usize, col: usize) -> u64 {
        self.cells
            .binary_search_by(|&(i, j, _)| (i, j).cmp(&(row, col)))
            .map(|k| self.cells[k].2)
            .unwrap_or(0)
    }

    /// The table as dense rows (for display and small tables).
    pub fn dense(&self) -> Vec<Vec<u64>> {
        let mut d = vec![vec![0u64; self.cols()]; self.rows()];
        for &(i, j, c) in &self.cells {
            d[i][j] = c;
        }
        d
    }

    /// The same table with rows and columns swapped.
    pub fn transposed(&self) -> Self {
        let cells = self.cells.iter().map(|&(i, j, c)| (j, i, c)).collect();
        Self::from_cells(self.cols(), self.rows(), cells)
    }

    /// True when the two labelings are the same partition up to renaming: every row and
    /// every column has exactly one non-zero cell (an empty table counts).
    pub fn is_one_to_one(&self) -> bool {
        self.cells.len() == self.rows() && self.cells.len() == self.cols()
    }
}

fn compact_index(keep: &[bool]) -> Vec<usize> {
    let mut next = 0;
    keep.iter()
        .map(|&k| {
            let i = next;
            if k {
                next += 1;
            }
            i
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sums_and_cells() {
        let (c, rows, cols) =
            Contingency::from_labels(&[0, 0, 1, 1, 1, 2], &['x', 'y', 'y', 'y', 'z', 'z']).unwrap();
        assert_eq!(rows, [0, 1, 2]);
        assert_eq!(cols, ['x', 'y', 'z']);
        assert_eq!(c.n(), 6);
        assert_eq!(c.row_sums(), [2, 3, 1]);
        assert_eq!(c.col_sums(), [1, 3, 2]);
        assert_eq!(c.dense(), vec![vec![1, 1, 0], vec![0, 2, 1], vec![0, 0, 1]]);
        assert_eq!(c.get(1, 1), 2);
        assert_eq!(c.get(2, 0), 0);
        assert!(!c.is_one_to_one());
        assert_eq!(
            c.transposed().dense(),
            vec![vec![1, 0, 0], vec![1, 2, 0], vec![0, 1, 1]]
        );
    }

    #[test]
    fn dense_drops_empty_labels() {
        let c = Contingency::from_dense(3, 3, &[2, 0, 0, 0, 0, 0, 0, 0, 3]).unwrap();
        assert_eq!(c.rows(), 2);
        assert_eq!(c.cols(), 2);
        assert_eq!(c.dense(), vec![vec![2, 0], vec![0, 3]]);
        assert!(c.is_one_to_one());
        assert!(Contingency::from_dense(2, 2, &[1, 2, 3]).is_err());
    }

    #[test]
    fn length_mismatch_is_an_error() {
        let e = Contingency::from_labels(&[1, 2], &[1]).unwrap_err();
        assert!(matches!(e, Error::LengthMismatch { left: 2, right: 1 }));
    }

    #[test]
    fn empty_table() {
        let (c, rows, cols) = Contingency::from_labels::<u8, u8>(&[], &[]).unwrap();
        assert_eq!((c.n(), c.rows(), c.cols()), (0, 0, 0));
        assert!(rows.is_empty() && cols.is_empty());
        assert!(c.is_one_to_one());
    }
}
