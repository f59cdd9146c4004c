//! Optimal gated assignment (the linear assignment problem), shared by DeepSORT's matching
//! stages and the cluster ↔ EKF association. Never greedy.
//!
//! The cost matrix is augmented with one "leave unmatched" column per row that costs exactly
//! the gate, so a pair is matched only when that lowers the total cost, and pairs above the
//! gate are never matched. Solved with the Kuhn–Munkres algorithm from `pathfinding` on integer
//! costs (f64 × 1e6).

use pathfinding::prelude::{kuhn_munkres_min, Matrix};

/// Scale from f64 costs to the solver's integers.
const COST_SCALE: f64 = 1e6;

/// A dense `rows × cols` cost matrix, row-major. Entries that are NaN, infinite or above the
/// gate are forbidden.
#[derive(Debug, Clone, PartialEq)]
pub struct CostMatrix {
    pub rows: usize,
    pub cols: usize,
    pub costs: Vec<f64>,
}

impl CostMatrix {
    /// A matrix filled with `fill`.
    pub fn new(rows: usize, cols: usize, fill: f64) -> Self {
        Self {
            rows,
            cols,
            costs: vec![fill; rows * cols],
        }
    }

    /// Build from a function of (row, col).
    pub fn from_fn(rows: usize, cols: usize, mut f: impl FnMut(usize, usize) -> f64) -> Self {
        let mut costs = Vec::with_capacity(rows * cols);
        for r in 0..rows {
            for c in 0..cols {
                costs.push(f(r, c));
            }
        }
        Self { rows, cols, costs }
    }

    pub fn get(&self, r: usize, c: usize) -> f64 {
        self.costs[r * self.cols + c]
    }

    pub fn set(&mut self, r: usize, c: usize, v: f64) {
        self.costs[r * self.cols + c] = v;
    }
}

/// Minimum-cost assignment of rows to columns where only entries `<= gate` may be paired.
/// Returns `(row, col)` pairs sorted by row. An empty or fully gated matrix gives no pairs.
pub fn assign_gated(m: &CostMatrix, gate: f64) -> Vec<(usize, usize)> {
    if m.rows == 0 || m.cols == 0 || !gate.is_finite() || gate < 0.0 {
        return Vec::new();
    }
    let allowed = |v: f64| v.is_finite() && v <= gate;
    // Drop rows and columns with no allowed entry: smaller problem, same answer.
    let rows: Vec<usize> = (0..m.rows)
        .filter(|&r| (0..m.cols).any(|c| allowed(m.get(r, c))))
        .collect();
    let cols: Vec<usize> = (0..m.cols)
        .filter(|&c| (0..m.rows).any(|r| allowed(m.get(r, c))))
        .collect();
    if rows.is_empty() {
        return Vec::new();
    }
    let n = rows.len();
    let k = cols.len();
    let to_int = |v: f64| (v.max(0.0) * COST_SCALE).round() as i64;
    let gate_i = to_int(gate);
    // Forbidden entries cost more than every row going unmatched together, so the solver
    // never picks one (the dummy columns always offer a feasible, cheaper completion).
    let forbidden = gate_i.saturating_mul(n as i64 + 1).saturating_add(1);
    let mut w = Matrix::new(n, k + n, forbidden);
    for (i, &r) in rows.iter().enumerate() {
        for (j, &c) in cols.iter().enumerate() {
            let v = m.get(r, c);
            if allowed(v) {
                w[(i, j)] = to_int(v);
            }
        }
        w[(i, k + i)] = gate_i;
    }
    let (_, assignment) = kuhn_munkres_min(&w);
    let mut pairs: Vec<(usize, usize)> = assignment
        .iter()
        .enumerate()
        .filter(|&(_, &j)| j < k)
        .filter(|&(i, &j)| allowed(m.get(rows[i], cols[j])))
        .map(|(i, &j)| (rows[i], cols[j]))
        .collect();
    pairs.sort_unstable();
    pairs
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn optimal_not_greedy() {
        // Greedy would take (0,0)=1 then (1,1)=10; optimal is (0,1)+(1,0) = 2+2.
        let m = CostMatrix {
            rows: 2,
            cols: 2,
            costs: vec![1.0, 2.0, 2.0, 10.0],
        };
        assert_eq!(assign_gated(&m, 20.0), vec![(0, 1), (1, 0)]);
    }

    #[test]
    fn gated_pairs_are_never_matched() {
        let m = CostMatrix {
            rows: 2,
            cols: 2,
            costs: vec![0.5, 5.0, f64::NAN, 5.0],
        };
        assert_eq!(assign_gated(&m, 1.0), vec![(0, 0)]);
        assert!(assign_gated(&CostMatrix::new(3, 0, 0.0), 1.0).is_empty());
    }

    proptest! {
        #[test]
        fn assignment_is_a_gated_matching(rows in 0usize..7, cols in 0usize..7, seed in any::<u64>()) {
            let mut s = seed;
            let m = CostMatrix::from_fn(rows, cols, |_, _| {
                s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                ((s >> 33) % 1000) as f64 / 500.0
            });
            let pairs = assign_gated(&m, 1.0);
            let mut used_r = vec![false; rows];
            let mut used_c = vec![false; cols];
            for &(r, c) in &pairs {
                prop_assert!(!used_r[r] && !used_c[c]);
                used_r[r] = true;
                used_c[c] = true;
                prop_assert!(m.get(r, c) <= 1.0);
            }
        }
    }
}
