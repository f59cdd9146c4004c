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

/// The gated problem reduced to the rows and columns that have an allowed entry, as an
/// integer `n × (k + n)` matrix (row-major): `k` real columns then one "unmatched" column per
/// row costing the gate. `None` when no row has an allowed entry.
struct Reduced {
    rows: Vec<usize>,
    cols: Vec<usize>,
    /// row-major, `rows.len() × (cols.len() + rows.len())`
    weights: Vec<i64>,
}

fn allowed(v: f64, gate: f64) -> bool {
    v.is_finite() && v <= gate
}

fn reduce(m: &CostMatrix, gate: f64) -> Option<Reduced> {
    if m.rows == 0 || m.cols == 0 || !gate.is_finite() || gate < 0.0 {
        return None;
    }
    // Drop rows and columns with no allowed entry: smaller problem, same answer.
    let rows: Vec<usize> = (0..m.rows)
        .filter(|&r| (0..m.cols).any(|c| allowed(m.get(r, c), gate)))
        .collect();
    if rows.is_empty() {
        return None;
    }
    let cols: Vec<usize> = (0..m.cols)
        .filter(|&c| (0..m.rows).any(|r| allowed(m.get(r, c), gate)))
        .collect();
    let n = rows.len();
    let k = cols.len();
    let to_int = |v: f64| (v.max(0.0) * COST_SCALE).round() as i64;
    let gate_i = to_int(gate);
    // Forbidden entries cost more than every row going unmatched together, so no solver picks
    // one (the dummy columns always offer a feasible, cheaper completion).
    let forbidden = gate_i.saturating_mul(n as i64 + 1).saturating_add(1);
    let width = k + n;
    let mut weights = vec![forbidden; n * width];
    for (i, &r) in rows.iter().enumerate() {
        let row = &mut weights[i * width..(i + 1) * width];
        for (j, &c) in cols.iter().enumerate() {
            let v = m.get(r, c);
            if allowed(v, gate) {
                row[j] = to_int(v);
            }
        }
        row[k + i] = gate_i;
    }
    Some(Reduced {
        rows,
        cols,
        weights,
    })
}

/// The real `(row, col)` pairs of a reduced assignment (`assignment[i]` = column of row `i`),
/// sorted by row.
fn pairs_of(m: &CostMatrix, gate: f64, red: &Reduced, assignment: &[usize]) -> Vec<(usize, usize)> {
    let k = red.cols.len();
    let mut pairs: Vec<(usize, usize)> = assignment
        .iter()
        .enumerate()
        .filter(|&(_, &j)| j < k)
        .filter(|&(i, &j)| allowed(m.get(red.rows[i], red.cols[j]), gate))
        .map(|(i, &j)| (red.rows[i], red.cols[j]))
        .collect();
    pairs.sort_unstable();
    pairs
}

/// Minimum-cost assignment of rows to columns where only entries `<= gate` may be paired.
/// Returns `(row, col)` pairs sorted by row. An empty or fully gated matrix gives no pairs.
/// Jonker–Volgenant shortest augmenting path; see the module docs.
pub fn assign_gated(m: &CostMatrix, gate: f64) -> Vec<(usize, usize)> {
    let Some(red) = reduce(m, gate) else {
        return Vec::new();
    };
    let n = red.rows.len();
    let assignment = shortest_augmenting_path(&red.weights, n, red.cols.len() + n);
    pairs_of(m, gate, &red, &assignment)
}

/// [`assign_gated`] solved with `pathfinding`'s Kuhn–Munkres: the reference implementation.
pub fn assign_gated_kuhn_munkres(m: &CostMatrix, gate: f64) -> Vec<(usize, usize)> {
    let Some(red) = reduce(m, gate) else {
        return Vec::new();
    };
    let n = red.rows.len();
    let w = Matrix::from_vec(n, red.cols.len() + n, red.weights.clone())
        .expect("reduced matrix has n × (k + n) entries");
    let (_, assignment) = kuhn_munkres_min(&w);
    pairs_of(m, gate, &red, &assignment)
}

/// Signed integers wide enough for the solver's potentials.
trait Potential:
    Copy + Ord + From<i64> + std::ops::Add<Output = Self> + std::ops::Sub<Output = Self>
{
    const ZERO: Self;
}
impl Potential for i64 {
    const ZERO: Self = 0;
}
impl Potential for i128 {
    const ZERO: Self = 0;
}

/// Minimum-cost assignment of every row of the `n × width` integer matrix `w` (row-major,
/// `n <= width`) to a distinct column; returns the column of each row. Potentials in i64
/// when every path length provably fits, else in i128: the same answer either way.
fn shortest_augmenting_path(w: &[i64], n: usize, width: usize) -> Vec<usize> {
    // Potentials and path lengths are sums of at most 2n + 1 entries (an alternating path),
    // and an intermediate sums four of them: 8n + 16 entries' worth is a safe bound.
    let max = w.iter().map(|x| x.unsigned_abs()).max().unwrap_or(0);
    let fits = (max as u128) * (8 * n as u128 + 16) < i64::MAX as u128;
    if fits {
        solve::<i64>(w, n, width)
    } else {
        solve::<i128>(w, n, width)
    }
}

/// Jonker–Volgenant augmentation: rows enter one at a time; for each, a Dijkstra search over
/// the reduced costs `w[i][j] - u[i] - v[j]` (all `>= 0` by the dual invariants) finds the
/// cheapest alternating path to a free column, the duals are updated by the search's
/// distances, and the path is flipped. O(n² · width).
fn solve<T: Potential>(w: &[i64], n: usize, width: usize) -> Vec<usize> {
    debug_assert!(n <= width && w.len() == n * width);
    const NONE: usize = usize::MAX;
    let mut u = vec![T::ZERO; n];
    let mut v = vec![T::ZERO; width];
    // col_row[j]: the row holding column j; row_col[i]: the column of row i.
    let mut col_row = vec![NONE; width];
    let mut row_col = vec![NONE; n];
    let mut dist = vec![T::ZERO; width];
    let mut pred = vec![0usize; width];
    // Columns not yet finalised in this search.
    let mut todo: Vec<usize> = Vec::with_capacity(width);
    // Finalised columns of this search (for the dual update).
    let mut settled: Vec<usize> = Vec::with_capacity(width);
    for start in 0..n {
        todo.clear();
        todo.extend(0..width);
        settled.clear();
        let row = &w[start * width..(start + 1) * width];
        // Cheapest unfinalised column so far (lowest position on ties: deterministic).
        let mut best = 0usize;
        for j in 0..width {
            dist[j] = T::from(row[j]) - u[start] - v[j];
            pred[j] = start;
            if dist[j] < dist[best] {
                best = j;
            }
        }
        let (sink, shortest) = loop {
            let j = todo.swap_remove(best);
            let shortest = dist[j];
            if col_row[j] == NONE {
                break (j, shortest);
            }
            settled.push(j);
            let i = col_row[j];
            let wi = &w[i * width..(i + 1) * width];
            let base = shortest - T::from(wi[j]) + u[i] + v[j];
            let ui = u[i];
            best = 0;
            for t in 0..todo.len() {
                let c = todo[t];
                let d = base + T::from(wi[c]) - ui - v[c];
                if d < dist[c] {
                    dist[c] = d;
                    pred[c] = i;
                }
                if dist[c] < dist[todo[best]] {
                    best = t;
                }
            }
        };
        // Dual update: settled columns (and the rows on them) move by how much shorter than
        // the sink's distance they were.
        for &j in &settled {
            let delta = shortest - dist[j];
            v[j] = v[j] - delta;
            let r = col_row[j];
            u[r] = u[r] + delta;
        }
        u[start] = u[start] + shortest;
        // Flip the augmenting path back to the starting row.
        let mut j = sink;
        loop {
            let i = pred[j];
            col_row[j] = i;
            let prev = row_col[i];
            row_col[i] = j;
            if i == start {
                break;
            }
            j = prev;
        }
    }
    row_col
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

    /// Integer total of a gated assignment: matched costs plus the gate for every unmatched
    /// row, in the solvers' own units.
    fn total(m: &CostMatrix, gate: f64, pairs: &[(usize, usize)]) -> i64 {
        let to_int = |v: f64| (v.max(0.0) * COST_SCALE).round() as i64;
        let matched: i64 = pairs.iter().map(|&(r, c)| to_int(m.get(r, c))).sum();
        matched + to_int(gate) * (m.rows - pairs.len()) as i64
    }

    /// Every gated matching of a small matrix, by brute force: (optimal total, how many
    /// matchings reach it).
    fn brute_force(m: &CostMatrix, gate: f64) -> (i64, usize) {
        fn go(
            m: &CostMatrix,
            gate: f64,
            r: usize,
            used: &mut Vec<bool>,
            pairs: &mut Vec<(usize, usize)>,
            best: &mut (i64, usize),
        ) {
            if r == m.rows {
                let t = total(m, gate, pairs);
                if t < best.0 {
                    *best = (t, 1);
                } else if t == best.0 {
                    best.1 += 1;
                }
                return;
            }
            go(m, gate, r + 1, used, pairs, best);
            for c in 0..m.cols {
                if !used[c] && allowed(m.get(r, c), gate) {
                    used[c] = true;
                    pairs.push((r, c));
                    go(m, gate, r + 1, used, pairs, best);
                    pairs.pop();
                    used[c] = false;
                }
            }
        }
        let mut best = (i64::MAX, 0);
        go(
            m,
            gate,
            0,
            &mut vec![false; m.cols],
            &mut Vec::new(),
            &mut best,
        );
        best
    }

    /// A seeded random gated matrix: `levels` distinct cost values (few levels, many ties),
    /// some NaN / infinite entries.
    fn random_matrix(rows: usize, cols: usize, levels: u64, seed: u64) -> CostMatrix {
        let mut s = seed;
        CostMatrix::from_fn(rows, cols, |_, _| {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            match (s >> 60) as u8 {
                0 => f64::NAN,
                1 => f64::INFINITY,
                _ => ((s >> 20) % levels) as f64 / levels as f64 * 2.0,
            }
        })
    }

    #[test]
    fn jonker_volgenant_is_optimal_on_small_matrices() {
        for seed in 0..400u64 {
            let rows = (seed % 6) as usize + 1;
            let cols = ((seed / 6) % 6) as usize + 1;
            let levels = [3, 10, 1_000_000][(seed % 3) as usize];
            let m = random_matrix(rows, cols, levels, seed);
            let (best, count) = brute_force(&m, 1.0);
            let jv = assign_gated(&m, 1.0);
            let km = assign_gated_kuhn_munkres(&m, 1.0);
            assert_eq!(total(&m, 1.0, &jv), best, "seed {seed}");
            assert_eq!(total(&m, 1.0, &km), best, "seed {seed}");
            if count == 1 {
                assert_eq!(jv, km, "seed {seed}: unique optimum");
            }
        }
    }

    #[test]
    fn jonker_volgenant_matches_kuhn_munkres_on_large_matrices() {
        for seed in 0..60u64 {
            let rows = 5 + (seed * 7 % 60) as usize;
            let cols = 5 + (seed * 13 % 60) as usize;
            // Few levels: ties, so only the totals must agree. Many levels: the optimum is
            // unique in practice, so the pairs must agree too.
            for (levels, same_pairs) in [(4, false), (1 << 40, true)] {
                let m = random_matrix(rows, cols, levels, seed);
                let jv = assign_gated(&m, 0.8);
                let km = assign_gated_kuhn_munkres(&m, 0.8);
                assert_eq!(total(&m, 0.8, &jv), total(&m, 0.8, &km), "seed {seed}");
                if same_pairs {
                    assert_eq!(jv, km, "seed {seed}");
                }
            }
        }
    }

    #[test]
    fn wide_and_narrow_potentials_agree() {
        for seed in 0..100u64 {
            let m = random_matrix(3 + (seed % 20) as usize, 3 + (seed % 17) as usize, 50, seed);
            let Some(red) = reduce(&m, 1.2) else { continue };
            let n = red.rows.len();
            let width = red.cols.len() + n;
            assert_eq!(
                solve::<i64>(&red.weights, n, width),
                solve::<i128>(&red.weights, n, width),
                "seed {seed}"
            );
        }
        // A gate so large that the potentials need i128: still the optimum.
        let m = random_matrix(6, 6, 1000, 7);
        let pairs = assign_gated(&m, 1e11);
        assert_eq!(total(&m, 1e11, &pairs), brute_force(&m, 1e11).0);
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
