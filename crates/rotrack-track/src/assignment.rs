//! Linear assignment.
//!
//! [`solve_dense`] is a shortest-augmenting-path (Hungarian, with potentials) solver for dense
//! rectangular problems. [`match_with_limit`] reproduces `lap.lapjv(cost, extend_cost=True,
//! cost_limit=limit)`: the optimum of the problem extended with "unmatched" at cost `limit / 2` per
//! side, so a pair is matched only if its cost is below `limit`. Since pairs at or above the limit are
//! never used, the problem splits into the connected components of the below-limit pairs, each solved
//! on its own (most components in tracking are a single pair).

/// Solves the rectangular minimum-cost assignment for a row-major `rows x cols` cost matrix.
///
/// Returns, for each row, the column assigned to it; exactly `min(rows, cols)` rows are assigned.
/// Costs must not be NaN.
pub fn solve_dense(cost: &[f64], rows: usize, cols: usize) -> Vec<Option<usize>> {
    assert_eq!(cost.len(), rows * cols, "cost matrix has the wrong length");
    if rows == 0 || cols == 0 {
        return vec![None; rows];
    }
    if rows <= cols {
        hungarian(cost, rows, cols)
    } else {
        let mut t = vec![0.0; rows * cols];
        for r in 0..rows {
            for c in 0..cols {
                t[c * rows + r] = cost[r * cols + c];
            }
        }
        let col_to_row = hungarian(&t, cols, rows);
        let mut out = vec![None; rows];
        for (c, r) in col_to_row.into_iter().enumerate() {
            if let Some(r) = r {
                out[r] = Some(c);
            }
        }
        out
    }
}

/// Hungarian method with potentials for `n <= m` (every row gets a column).
fn hungarian(a: &[f64], n: usize, m: usize) -> Vec<Option<usize>> {
    let inf = f64::INFINITY;
    let mut u = vec![0.0; n + 1];
    let mut v = vec![0.0; m + 1];
    let mut p = vec![0usize; m + 1];
    let mut way = vec![0usize; m + 1];
    let mut minv = vec![inf; m + 1];
    let mut used = vec![false; m + 1];
    for i in 1..=n {
        p[0] = i;
        let mut j0 = 0usize;
        minv.iter_mut().for_each(|x| *x = inf);
        used.iter_mut().for_each(|x| *x = false);
        loop {
            used[j0] = true;
            let i0 = p[j0];
            let mut delta = inf;
            let mut j1 = 0usize;
            let row = &a[(i0 - 1) * m..i0 * m];
            for j in 1..=m {
                if !used[j] {
                    let cur = row[j - 1] - u[i0] - v[j];
                    if cur < minv[j] {
                        minv[j] = cur;
                        way[j] = j0;
                    }
                    if minv[j] < delta {
                        delta = minv[j];
                        j1 = j;
                    }
                }
            }
            for j in 0..=m {
                if used[j] {
                    u[p[j]] += delta;
                    v[j] -= delta;
                } else {
                    minv[j] -= delta;
                }
            }
            j0 = j1;
            if p[j0] == 0 {
                break;
            }
        }
        loop {
            let j1 = way[j0];
            p[j0] = p[j1];
            j0 = j1;
            if j0 == 0 {
                break;
            }
        }
    }
    let mut ans = vec![None; n];
    for j in 1..=m {
        if p[j] != 0 {
            ans[p[j] - 1] = Some(j - 1);
        }
    }
    ans
}

/// The result of a thresholded assignment.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct LimitedMatching {
    /// Matched `(row, col)` pairs in increasing row order.
    pub matches: Vec<(usize, usize)>,
    /// Unmatched rows, increasing.
    pub unmatched_rows: Vec<usize>,
    /// Unmatched columns, increasing.
    pub unmatched_cols: Vec<usize>,
}

/// Reusable buffers for [`match_with_limit`], so the per-frame path does not allocate.
#[derive(Debug, Default)]
pub struct MatchScratch {
    parent: Vec<usize>,
    comp_rows: Vec<usize>,
    comp_cols: Vec<usize>,
    ext: Vec<f64>,
    row_match: Vec<Option<usize>>,
    col_used: Vec<bool>,
}

fn find(parent: &mut [usize], mut x: usize) -> usize {
    while parent[x] != x {
        parent[x] = parent[parent[x]];
        x = parent[x];
    }
    x
}

/// Assigns rows to columns minimising total cost where leaving a row or a column unmatched costs
/// `limit / 2` each, as `lap.lapjv(cost, extend_cost=True, cost_limit=limit)` does. A pair is matched
/// only if its cost is strictly below `limit`.
pub fn match_with_limit(
    cost: &[f64],
    rows: usize,
    cols: usize,
    limit: f64,
    scratch: &mut MatchScratch,
) -> LimitedMatching {
    debug_assert_eq!(cost.len(), rows * cols);
    let s = scratch;
    s.parent.clear();
    s.parent.extend(0..rows + cols);
    let mut any_edge = vec![false; rows];
    for r in 0..rows {
        for c in 0..cols {
            if cost[r * cols + c] < limit {
                any_edge[r] = true;
                let (a, b) = (find(&mut s.parent, r), find(&mut s.parent, rows + c));
                if a != b {
                    s.parent[a] = b;
                }
            }
        }
    }
    s.row_match.clear();
    s.row_match.resize(rows, None);
    s.col_used.clear();
    s.col_used.resize(cols, false);

    // Visit each component once, from its first row.
    let mut done_root = vec![false; rows + cols];
    for r0 in 0..rows {
        if !any_edge[r0] {
            continue;
        }
        let root = find(&mut s.parent, r0);
        if done_root[root] {
            continue;
        }
        done_root[root] = true;
        s.comp_rows.clear();
        s.comp_cols.clear();
        for (r, &has_edge) in any_edge.iter().enumerate().skip(r0) {
            if has_edge && find(&mut s.parent, r) == root {
                s.comp_rows.push(r);
            }
        }
        for c in 0..cols {
            if find(&mut s.parent, rows + c) == root {
                s.comp_cols.push(c);
            }
        }
        let (nr, nc) = (s.comp_rows.len(), s.comp_cols.len());
        if nr == 1 && nc == 1 {
            s.row_match[s.comp_rows[0]] = Some(s.comp_cols[0]);
            continue;
        }
        // The extended square problem of lap: [[C, L/2], [L/2, 0]].
        let n = nr + nc;
        s.ext.clear();
        s.ext.resize(n * n, limit / 2.0);
        for (i, &r) in s.comp_rows.iter().enumerate() {
            for (j, &c) in s.comp_cols.iter().enumerate() {
                s.ext[i * n + j] = cost[r * cols + c];
            }
        }
        for i in nr..n {
            for j in nc..n {
                s.ext[i * n + j] = 0.0;
            }
        }
        let sol = hungarian(&s.ext, n, n);
        for (i, &r) in s.comp_rows.iter().enumerate() {
            if let Some(j) = sol[i] {
                if j < nc {
                    let c = s.comp_cols[j];
                    if cost[r * cols + c] < limit {
                        s.row_match[r] = Some(c);
                    }
                }
            }
        }
    }
    let mut out = LimitedMatching::default();
    for (r, m) in s.row_match.iter().enumerate() {
        match m {
            Some(c) => {
                out.matches.push((r, *c));
                s.col_used[*c] = true;
            }
            None => out.unmatched_rows.push(r),
        }
    }
    out.unmatched_cols
        .extend((0..cols).filter(|&c| !s.col_used[c]));
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn brute_force_limited(cost: &[f64], rows: usize, cols: usize, limit: f64) -> f64 {
        // Enumerate all partial matchings (small sizes only).
        fn rec(
            r: usize,
            rows: usize,
            cols: usize,
            cost: &[f64],
            limit: f64,
            used: &mut Vec<bool>,
        ) -> f64 {
            if r == rows {
                return used.iter().filter(|u| !**u).count() as f64 * limit / 2.0;
            }
            let mut best = limit / 2.0 + rec(r + 1, rows, cols, cost, limit, used);
            for c in 0..cols {
                if !used[c] && cost[r * cols + c] < limit {
                    used[c] = true;
                    best = best.min(cost[r * cols + c] + rec(r + 1, rows, cols, cost, limit, used));
                    used[c] = false;
                }
            }
            best
        }
        rec(0, rows, cols, cost, limit, &mut vec![false; cols])
    }

    fn total(cost: &[f64], cols: usize, m: &LimitedMatching, limit: f64) -> f64 {
        m.matches
            .iter()
            .map(|&(r, c)| cost[r * cols + c])
            .sum::<f64>()
            + (m.unmatched_rows.len() + m.unmatched_cols.len()) as f64 * limit / 2.0
    }

    #[test]
    fn dense_solver_finds_optimum() {
        let cost = [4.0, 1.0, 3.0, 2.0, 0.0, 5.0, 3.0, 2.0, 2.0];
        let sol = solve_dense(&cost, 3, 3);
        let total: f64 = sol
            .iter()
            .enumerate()
            .map(|(r, c)| cost[r * 3 + c.unwrap()])
            .sum();
        assert_eq!(total, 5.0);
        // rectangular both ways
        let cost = [1.0, 9.0, 9.0, 9.0, 1.0, 9.0];
        assert_eq!(solve_dense(&cost, 2, 3), vec![Some(0), Some(1)]);
        let cost_t = [1.0, 9.0, 9.0, 1.0, 9.0, 9.0];
        assert_eq!(solve_dense(&cost_t, 3, 2), vec![Some(0), Some(1), None]);
    }

    #[test]
    fn limited_matching_is_optimal_on_random_problems() {
        let mut rng = rotrack_testkit::Lcg(12345);
        let mut rnd = || rng.unit();
        for _ in 0..300 {
            let rows = (rnd() * 5.0) as usize;
            let cols = (rnd() * 5.0) as usize;
            let cost: Vec<f64> = (0..rows * cols)
                .map(|_| if rnd() < 0.4 { 1.0 } else { rnd() })
                .collect();
            let limit = 0.3 + rnd() * 0.6;
            let m = match_with_limit(&cost, rows, cols, limit, &mut MatchScratch::default());
            let best = brute_force_limited(&cost, rows, cols, limit);
            assert!((total(&cost, cols, &m, limit) - best).abs() < 1e-9);
            for &(r, c) in &m.matches {
                assert!(cost[r * cols + c] < limit);
            }
            assert_eq!(m.matches.len() + m.unmatched_rows.len(), rows);
            assert_eq!(m.matches.len() + m.unmatched_cols.len(), cols);
        }
    }

    #[test]
    fn limited_matching_prefers_global_optimum_over_greedy() {
        // Greedy would take (0,0)=0.1 and leave row 1 unmatched; optimum takes (0,1) and (1,0).
        let cost = [0.1, 0.2, 0.25, 0.9];
        let m = match_with_limit(&cost, 2, 2, 0.5, &mut MatchScratch::default());
        assert_eq!(m.matches, vec![(0, 1), (1, 0)]);
    }
}
