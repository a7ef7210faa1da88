//! Linear sum assignment, shared by the tracker's Hungarian matcher and the evaluators.
//!
//! The algorithm is the shortest-augmenting-path method of Crouse (2016), the one behind
//! scipy's `linear_sum_assignment`, including its iteration order and tie rules, so that ties
//! break the way the nuScenes devkit's do.

/// The connected groups of a bipartite graph (union-find over rows `0..rows` and columns
/// `rows..rows + cols`): no edge links two groups, so the evaluators solve each group's
/// assignment on its own.
pub struct Groups {
    parent: Vec<usize>,
    rows: usize,
}

impl Groups {
    /// The groups that `edges` (row, column) link.
    pub fn new(rows: usize, cols: usize, edges: impl IntoIterator<Item = (usize, usize)>) -> Groups {
        let mut g = Groups { parent: (0..rows + cols).collect(), rows };
        for (r, c) in edges {
            let (a, b) = (g.root(r), g.root(rows + c));
            if a != b {
                g.parent[a.max(b)] = a.min(b);
            }
        }
        g
    }

    /// The group of row `r`, named by one of its nodes.
    pub fn of_row(&mut self, r: usize) -> usize {
        self.root(r)
    }

    /// Each group's rows and columns, by the node that names it (zeros for other nodes).
    pub fn sizes(&mut self) -> Vec<(usize, usize)> {
        let mut size = vec![(0, 0); self.parent.len()];
        for x in 0..self.parent.len() {
            let r = self.root(x);
            if x < self.rows {
                size[r].0 += 1;
            } else {
                size[r].1 += 1;
            }
        }
        size
    }

    fn root(&mut self, mut x: usize) -> usize {
        while self.parent[x] != x {
            self.parent[x] = self.parent[self.parent[x]];
            x = self.parent[x];
        }
        x
    }
}

/// Minimum-cost assignment of a dense row-major `rows × cols` cost matrix. Returns `(row, col)`
/// pairs sorted by row; `min(rows, cols)` pairs. Costs must be finite.
pub fn linear_sum_assignment(cost: &[f64], rows: usize, cols: usize) -> Vec<(usize, usize)> {
    assert_eq!(cost.len(), rows * cols, "cost matrix has the wrong size");
    if rows == 0 || cols == 0 {
        return Vec::new();
    }
    let transpose = cols < rows;
    let (nr, nc) = if transpose { (cols, rows) } else { (rows, cols) };
    let c: Vec<f64> = if transpose {
        let mut t = vec![0.0; rows * cols];
        for i in 0..rows {
            for j in 0..cols {
                t[j * rows + i] = cost[i * cols + j];
            }
        }
        t
    } else {
        cost.to_vec()
    };

    let mut u = vec![0.0; nr];
    let mut v = vec![0.0; nc];
    let mut spc = vec![f64::INFINITY; nc];
    let mut path = vec![usize::MAX; nc];
    let mut col4row = vec![usize::MAX; nr];
    let mut row4col = vec![usize::MAX; nc];
    let mut sr = vec![false; nr];
    let mut sc = vec![false; nc];
    let mut remaining = vec![0usize; nc];

    for cur_row in 0..nr {
        // Dijkstra-like search for the shortest augmenting path from cur_row.
        let mut min_val = 0.0;
        let mut num_remaining = nc;
        for (it, r) in remaining.iter_mut().enumerate() {
            // Reverse order, as scipy does (it matches Matlab's results).
            *r = nc - it - 1;
        }
        sr.iter_mut().for_each(|x| *x = false);
        sc.iter_mut().for_each(|x| *x = false);
        spc.iter_mut().for_each(|x| *x = f64::INFINITY);
        let mut i = cur_row;
        let sink = loop {
            let mut index = usize::MAX;
            let mut lowest = f64::INFINITY;
            sr[i] = true;
            for (it, &j) in remaining[..num_remaining].iter().enumerate() {
                let r = min_val + c[i * nc + j] - u[i] - v[j];
                if r < spc[j] {
                    path[j] = i;
                    spc[j] = r;
                }
                // Among equal minima prefer a free column: it ends the search.
                if spc[j] < lowest || (spc[j] == lowest && row4col[j] == usize::MAX) {
                    lowest = spc[j];
                    index = it;
                }
            }
            min_val = lowest;
            assert!(min_val.is_finite(), "cost matrix is infeasible (non-finite costs)");
            let j = remaining[index];
            sc[j] = true;
            num_remaining -= 1;
            remaining[index] = remaining[num_remaining];
            if row4col[j] == usize::MAX {
                break j;
            }
            i = row4col[j];
        };

        // Update the dual variables.
        u[cur_row] += min_val;
        for r in 0..nr {
            if sr[r] && r != cur_row {
                u[r] += min_val - spc[col4row[r]];
            }
        }
        for j in 0..nc {
            if sc[j] {
                v[j] -= min_val - spc[j];
            }
        }
        // Augment along the path.
        let mut j = sink;
        loop {
            let r = path[j];
            row4col[j] = r;
            std::mem::swap(&mut col4row[r], &mut j);
            if r == cur_row {
                break;
            }
        }
    }

    if transpose {
        let mut out: Vec<(usize, usize)> = col4row.iter().enumerate().map(|(j, &i)| (i, j)).collect();
        out.sort_unstable();
        out
    } else {
        col4row.iter().enumerate().map(|(i, &j)| (i, j)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn total(cost: &[f64], cols: usize, a: &[(usize, usize)]) -> f64 {
        a.iter().map(|&(i, j)| cost[i * cols + j]).sum()
    }

    fn brute_force(cost: &[f64], rows: usize, cols: usize) -> f64 {
        // Enumerate injective maps from the smaller side.
        fn rec(cost: &[f64], rows: usize, cols: usize, i: usize, used: &mut Vec<bool>, acc: f64, best: &mut f64) {
            if i == rows {
                *best = best.min(acc);
                return;
            }
            for j in 0..cols {
                if !used[j] {
                    used[j] = true;
                    rec(cost, rows, cols, i + 1, used, acc + cost[i * cols + j], best);
                    used[j] = false;
                }
            }
        }
        let mut best = f64::INFINITY;
        if rows <= cols {
            rec(cost, rows, cols, 0, &mut vec![false; cols], 0.0, &mut best);
        } else {
            let mut t = vec![0.0; rows * cols];
            for i in 0..rows {
                for j in 0..cols {
                    t[j * rows + i] = cost[i * cols + j];
                }
            }
            rec(&t, cols, rows, 0, &mut vec![false; rows], 0.0, &mut best);
        }
        best
    }

    #[test]
    fn scipy_doc_example() {
        let cost = [4.0, 1.0, 3.0, 2.0, 0.0, 5.0, 3.0, 2.0, 2.0];
        let a = linear_sum_assignment(&cost, 3, 3);
        assert_eq!(a, vec![(0, 1), (1, 0), (2, 2)]);
        assert_eq!(total(&cost, 3, &a), 5.0);
    }

    #[test]
    fn ties_break_like_scipy() {
        // scipy.optimize.linear_sum_assignment(np.zeros((2,2))) -> rows [0,1], cols [0,1]
        // and np.ones((2,3)) -> cols [0,1]; values checked against scipy 1.17.
        assert_eq!(linear_sum_assignment(&[0.0; 4], 2, 2), vec![(0, 0), (1, 1)]);
        assert_eq!(linear_sum_assignment(&[1.0; 6], 2, 3), vec![(0, 0), (1, 1)]);
        assert_eq!(linear_sum_assignment(&[1.0; 6], 3, 2), vec![(0, 0), (1, 1)]);
    }

    proptest::proptest! {
        #[test]
        fn optimal_on_small_random_matrices(rows in 1usize..5, cols in 1usize..5, seed in proptest::collection::vec(0u8..10, 25)) {
            let cost: Vec<f64> = (0..rows * cols).map(|k| seed[k] as f64).collect();
            let a = linear_sum_assignment(&cost, rows, cols);
            proptest::prop_assert_eq!(a.len(), rows.min(cols));
            let mut used_r = vec![false; rows];
            let mut used_c = vec![false; cols];
            for &(i, j) in &a {
                proptest::prop_assert!(!used_r[i] && !used_c[j]);
                used_r[i] = true;
                used_c[j] = true;
            }
            proptest::prop_assert_eq!(total(&cost, cols, &a), brute_force(&cost, rows, cols));
        }
    }
}
