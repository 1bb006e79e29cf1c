//! Maximum-weight bipartite matching on non-negative scores, as TrackEval's
//! `linear_sum_assignment(-score)` followed by dropping the zero-score pairs.
//!
//! Pairs of score 0 never count, so the problem splits into the connected components of the
//! positive pairs; each is solved with [`rotrack_track::assignment::solve_dense`]. In tracking most
//! components are a single pair, which makes the per-frame matching nearly linear.

use rotrack_track::assignment::solve_dense;

/// Reusable buffers, so the per-frame path does not allocate.
#[derive(Debug, Default)]
pub(crate) struct Matcher {
    parent: Vec<usize>,
    comp_rows: Vec<usize>,
    comp_cols: Vec<usize>,
    sub: Vec<f64>,
    roots: Vec<usize>,
    order: Vec<usize>,
}

fn find(parent: &mut [usize], mut x: usize) -> usize {
    while parent[x] != x {
        parent[x] = parent[parent[x]];
        x = parent[x];
    }
    x
}

impl Matcher {
    /// Appends to `out` the `(row, col)` pairs of a maximum-total-score matching of the row-major
    /// `rows x cols` matrix `score`, keeping only pairs with `score > min_score` (`min_score >= 0`).
    pub(crate) fn max_weight(
        &mut self,
        score: &[f64],
        rows: usize,
        cols: usize,
        min_score: f64,
        out: &mut Vec<(usize, usize)>,
    ) {
        debug_assert_eq!(score.len(), rows * cols);
        out.clear();
        if rows == 0 || cols == 0 {
            return;
        }
        // Union-find over rows (0..rows) and columns (rows..rows+cols) joined by positive pairs.
        self.parent.clear();
        self.parent.extend(0..rows + cols);
        let mut any = false;
        for r in 0..rows {
            for c in 0..cols {
                if score[r * cols + c] > 0.0 {
                    any = true;
                    let a = find(&mut self.parent, r);
                    let b = find(&mut self.parent, rows + c);
                    if a != b {
                        self.parent[a] = b;
                    }
                }
            }
        }
        if !any {
            return;
        }
        self.roots.clear();
        for x in 0..rows + cols {
            let root = find(&mut self.parent, x);
            self.roots.push(root);
        }
        // Group rows and columns by component (stable sort keeps rows before columns).
        self.order.clear();
        self.order.extend(0..rows + cols);
        let roots = &self.roots;
        self.order.sort_by_key(|&x| roots[x]);
        let mut start = 0;
        while start < self.order.len() {
            let root = self.roots[self.order[start]];
            let mut end = start;
            while end < self.order.len() && self.roots[self.order[end]] == root {
                end += 1;
            }
            self.comp_rows.clear();
            self.comp_cols.clear();
            for &x in &self.order[start..end] {
                if x < rows {
                    self.comp_rows.push(x);
                } else {
                    self.comp_cols.push(x - rows);
                }
            }
            start = end;
            if self.comp_rows.is_empty() || self.comp_cols.is_empty() {
                continue;
            }
            if self.comp_rows.len() == 1 && self.comp_cols.len() == 1 {
                let (r, c) = (self.comp_rows[0], self.comp_cols[0]);
                if score[r * cols + c] > min_score {
                    out.push((r, c));
                }
                continue;
            }
            let (n, m) = (self.comp_rows.len(), self.comp_cols.len());
            self.sub.clear();
            for &r in &self.comp_rows {
                for &c in &self.comp_cols {
                    self.sub.push(-score[r * cols + c]);
                }
            }
            for (i, assigned) in solve_dense(&self.sub, n, m).into_iter().enumerate() {
                if let Some(j) = assigned {
                    let (r, c) = (self.comp_rows[i], self.comp_cols[j]);
                    if score[r * cols + c] > min_score {
                        out.push((r, c));
                    }
                }
            }
        }
        out.sort_unstable();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_the_optimum_not_the_greedy_pairs() {
        // Greedy would take (0,0)=0.9 and leave 0.1; the optimum is 0.8 + 0.7.
        let score = [0.9, 0.8, 0.7, 0.1];
        let mut m = Matcher::default();
        let mut out = Vec::new();
        m.max_weight(&score, 2, 2, 0.0, &mut out);
        assert_eq!(out, vec![(0, 1), (1, 0)]);
    }

    #[test]
    fn splits_components_and_drops_low_pairs() {
        // Two separate components and an empty row; the pair of score 0.2 is under min_score.
        #[rustfmt::skip]
        let score = [
            0.6, 0.0, 0.0,
            0.0, 0.0, 0.2,
            0.0, 0.0, 0.0,
        ];
        let mut m = Matcher::default();
        let mut out = Vec::new();
        m.max_weight(&score, 3, 3, 0.3, &mut out);
        assert_eq!(out, vec![(0, 0)]);
        m.max_weight(&score, 3, 3, 0.0, &mut out);
        assert_eq!(out, vec![(0, 0), (1, 2)]);
        m.max_weight(&[], 0, 4, 0.0, &mut out);
        assert!(out.is_empty());
    }
}
