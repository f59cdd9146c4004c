//! Optimal gated assignment (the linear assignment problem), shared by DeepSORT's matching
//! stages and the cluster ↔ EKF association. Never greedy.
//!
//! Every row may also stay unmatched at a cost of exactly the gate, so a pair is matched only
//! when that lowers the total cost, and pairs above the gate are never matched. Costs are
//! solved as integers (f64 × 1e6) by our Jonker–Volgenant shortest augmenting path
//! ([`assign_gated`]), whose "unmatched" columns are implicit; `pathfinding`'s Kuhn–Munkres on
//! the explicitly augmented matrix is kept as the reference ([`assign_gated_kuhn_munkres`]):
//! the tests check that both reach the same total on random, tied, gated and rectangular
//! matrices.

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

/// The gated problem reduced to the rows and columns that have an allowed entry, in the
/// solvers' integer units: `n × k` (row-major), [`forbidden_cost`] where a pair is not
/// allowed. `None` when no row has an allowed entry.
struct Reduced {
    rows: Vec<usize>,
    cols: Vec<usize>,
    /// row-major, `rows.len() × cols.len()`; every allowed entry lies in `0..=gate`
    costs: Vec<i64>,
    /// the cost of leaving a row unmatched
    gate: i64,
}

/// The cost standing for a pair that may not be matched: `2 · gate + 2`. Every path through
/// one is longer than leaving the entering row unmatched (reduced costs are `>= 0`, row
/// potentials `<= gate`, column potentials `<= 0`), so the solver never takes one, and
/// the inner loop needs no branch to skip them.
fn forbidden_cost(gate: i64) -> i64 {
    gate.saturating_mul(2).saturating_add(2)
}

fn allowed(v: f64, gate: f64) -> bool {
    v.is_finite() && v <= gate
}

fn to_int(v: f64) -> i64 {
    (v.max(0.0) * COST_SCALE).round() as i64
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
    let k = cols.len();
    let gate_i = to_int(gate);
    let mut costs = vec![forbidden_cost(gate_i); rows.len() * k];
    for (i, &r) in rows.iter().enumerate() {
        let row = &mut costs[i * k..(i + 1) * k];
        for (j, &c) in cols.iter().enumerate() {
            let v = m.get(r, c);
            if allowed(v, gate) {
                row[j] = to_int(v);
            }
        }
    }
    Some(Reduced {
        rows,
        cols,
        costs,
        gate: gate_i,
    })
}

/// The real `(row, col)` pairs of a reduced assignment (`assignment[i]` = column of row `i`,
/// `k` or more: unmatched), sorted by row.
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
/// Returns `(row, col)` pairs sorted by row. An empty or fully gated matrix gives no pairs;
/// so does a NaN, infinite or negative gate. NaN and infinite entries are never paired.
/// The trackers' solver: shortest augmenting paths on the explicitly augmented matrix (the
/// first round's, unchanged, so the stack's results stay bit for bit; see the note above
/// `DenseReduced`).
pub fn assign_gated(m: &CostMatrix, gate: f64) -> Vec<(usize, usize)> {
    let Some(red) = reduce_dense(m, gate) else {
        return Vec::new();
    };
    let n = red.rows.len();
    let assignment = dense_shortest_augmenting_path(&red.weights, n, red.cols.len() + n);
    dense_pairs(m, gate, &red, &assignment)
}

/// [`assign_gated`] by Jonker–Volgenant with augmenting row reduction and implicit
/// "unmatched" columns ([`shortest_augmenting_path`]): the same total cost, 0.4× the
/// instructions at 100 × 100; where several assignments are optimal it may pick another.
pub fn assign_gated_lapjv(m: &CostMatrix, gate: f64) -> Vec<(usize, usize)> {
    let Some(red) = reduce(m, gate) else {
        return Vec::new();
    };
    let assignment = shortest_augmenting_path(&red.costs, red.rows.len(), red.cols.len(), red.gate);
    pairs_of(m, gate, &red, &assignment)
}

/// [`assign_gated`] solved with `pathfinding`'s Kuhn–Munkres: the reference implementation.
/// The reduced matrix is augmented with one "leave unmatched" column per row costing the
/// gate; forbidden entries cost more than every row going unmatched together, so the solver
/// never picks one.
pub fn assign_gated_kuhn_munkres(m: &CostMatrix, gate: f64) -> Vec<(usize, usize)> {
    let Some(red) = reduce(m, gate) else {
        return Vec::new();
    };
    let (n, k) = (red.rows.len(), red.cols.len());
    let forbidden = red.gate.saturating_mul(n as i64 + 1).saturating_add(1);
    let width = k + n;
    let mut w = vec![forbidden; n * width];
    for i in 0..n {
        for j in 0..k {
            let c = red.costs[i * k + j];
            if c != forbidden_cost(red.gate) {
                w[i * width + j] = c;
            }
        }
        w[i * width + k + i] = red.gate;
    }
    let w = Matrix::from_vec(n, width, w).expect("augmented matrix has n × (k + n) entries");
    let (_, assignment) = kuhn_munkres_min(&w);
    pairs_of(m, gate, &red, &assignment)
}

// The trackers' solver: the first-round shortest augmenting path on the explicitly augmented
// `n × (k + n)` matrix, kept unchanged because among several optimal assignments (exact
// ties) it picks its own, and the stack's results depend on which (`assign_gated_lapjv`,
// equally optimal, picks differently in 2 of 40 runs of `bench --suite paper --seeds 2`).

/// The gated problem as the first-round solver takes it: the reduced rows and columns and
/// the `n × (k + n)` matrix with one "unmatched" column per row costing the gate.
struct DenseReduced {
    rows: Vec<usize>,
    cols: Vec<usize>,
    /// row-major, `rows.len() × (cols.len() + rows.len())`
    weights: Vec<i64>,
}

fn reduce_dense(m: &CostMatrix, gate: f64) -> Option<DenseReduced> {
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
    Some(DenseReduced {
        rows,
        cols,
        weights,
    })
}

/// The real `(row, col)` pairs of a dense assignment, sorted by row.
fn dense_pairs(
    m: &CostMatrix,
    gate: f64,
    red: &DenseReduced,
    assignment: &[usize],
) -> Vec<(usize, usize)> {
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

/// Minimum-cost assignment of every row of the `n × width` integer matrix `w` (row-major,
/// `n <= width`) to a distinct column; returns the column of each row. Potentials in i64
/// when every path length provably fits, else in i128: the same answer either way.
fn dense_shortest_augmenting_path(w: &[i64], n: usize, width: usize) -> Vec<usize> {
    // Potentials and path lengths are sums of at most 2n + 1 entries (an alternating path),
    // and an intermediate sums four of them: 8n + 16 entries' worth is a safe bound.
    let max = w.iter().map(|x| x.unsigned_abs()).max().unwrap_or(0);
    let fits = (max as u128) * (8 * n as u128 + 16) < i64::MAX as u128;
    if fits {
        solve_dense::<i64>(w, n, width)
    } else {
        solve_dense::<i128>(w, n, width)
    }
}

/// Jonker–Volgenant augmentation: rows enter one at a time; for each, a Dijkstra search over
/// the reduced costs `w[i][j] - u[i] - v[j]` (all `>= 0` by the dual invariants) finds the
/// cheapest alternating path to a free column, the duals are updated by the search's
/// distances, and the path is flipped. O(n² · width).
fn solve_dense<T: Potential>(w: &[i64], n: usize, width: usize) -> Vec<usize> {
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

/// Column of a row that ends unmatched.
const UNMATCHED: usize = usize::MAX;

/// Minimum-cost gated assignment of the `n × k` integer matrix `costs` (row-major, entries
/// in `0..=gate` or [`forbidden_cost`]): every row is matched to a distinct allowed column or
/// left unmatched at cost `gate`. Returns the column of each row, [`UNMATCHED`] for none.
/// Potentials in i64 when every path length provably fits, else in i128: the same answer
/// either way.
fn shortest_augmenting_path(costs: &[i64], n: usize, k: usize, gate: i64) -> Vec<usize> {
    // The row reduction lowers column potentials at most 2n times by at most the gate each;
    // after it, potentials and path lengths are sums of at most 2n + 1 entries (an
    // alternating path) each at most the forbidden cost, and an intermediate sums four of
    // them: 32n + 64 such entries' worth is a safe bound.
    let max = forbidden_cost(gate).unsigned_abs() as u128;
    let fits = max * (32 * n as u128 + 64) < i64::MAX as u128;
    if fits {
        solve::<i64>(costs, n, k, gate)
    } else {
        solve::<i128>(costs, n, k, gate)
    }
}

/// Jonker–Volgenant's augmenting row reduction, two passes over the free rows, adapted to
/// the gated problem (each row's own "unmatched" column costs the gate, potential 0, and is
/// never contested). A free row takes its cheapest column (reduced by the column
/// potentials `v`); where the second cheapest is dearer, that column's potential drops by
/// the difference, so the row's potential can be the second-cheapest value and every
/// reduced cost of the row stays `>= 0`; the row that held the column becomes free and is
/// reduced next. Column potentials only fall, columns once taken stay taken, and a matched
/// row's potential never exceeds the gate: exactly the invariants the shortest augmenting
/// paths rely on. Returns the rows left free, in order, for them. Each pass reduces at most
/// as many rows as were free at its start (the bound of the original).
#[allow(clippy::too_many_arguments)]
fn augmenting_row_reduction<T: Potential>(
    costs: &[i64],
    n: usize,
    k: usize,
    gate: T,
    u: &mut [T],
    v: &mut [T],
    col_row: &mut [usize],
    row_col: &mut [usize],
) -> Vec<usize> {
    const NONE: usize = usize::MAX;
    let mut free: Vec<usize> = (0..n).collect();
    for _pass in 0..2 {
        let budget = free.len();
        let mut next = Vec::with_capacity(free.len());
        let mut queue = free.iter().copied();
        let mut carried: Option<usize> = None;
        let mut done = 0usize;
        while let Some(i) = carried.take().or_else(|| queue.next()) {
            if done == budget {
                next.push(i);
                continue;
            }
            done += 1;
            // Cheapest and second-cheapest reduced entries of row i, its own "unmatched"
            // column (index k) included; lowest index first on ties.
            let row = &costs[i * k..(i + 1) * k];
            let (mut u1, mut j1) = (gate, k);
            let mut u2: Option<(T, usize)> = None;
            for j in 0..k {
                let h = T::from(row[j]) - v[j];
                if h < u1 || (h == u1 && j < j1) {
                    u2 = Some((u1, j1));
                    (u1, j1) = (h, j);
                } else if u2.is_none_or(|(b, _)| h < b) {
                    u2 = Some((h, j));
                }
            }
            let (u2, j2) = u2.unwrap_or((u1, k));
            if j1 == k {
                // Leaving the row unmatched is (among) the cheapest: final.
                u[i] = gate;
                row_col[i] = UNMATCHED;
                continue;
            }
            let mut take = j1;
            if u1 < u2 {
                v[j1] = v[j1] - (u2 - u1);
            } else if col_row[j1] != NONE {
                // A tie with a taken column: take the second instead (no potential moves).
                take = j2;
                if take == k {
                    u[i] = gate;
                    row_col[i] = UNMATCHED;
                    continue;
                }
            }
            u[i] = u2;
            let evicted = col_row[take];
            col_row[take] = i;
            row_col[i] = take;
            if evicted != NONE {
                row_col[evicted] = UNMATCHED;
                if u1 < u2 {
                    carried = Some(evicted);
                } else {
                    next.push(evicted);
                }
            }
        }
        free = next;
    }
    free
}

/// Where an augmenting path ends.
#[derive(Clone, Copy)]
enum Sink {
    /// a free real column
    Column(usize),
    /// the row's own "unmatched" column: the row gives up its column (or, for the entering
    /// row, stays unmatched)
    Unmatched(usize),
}

/// Jonker–Volgenant shortest augmenting path for the gated problem: rows enter one at a
/// time; for each, a Dijkstra search over the reduced costs `c[i][j] - u[i] - v[j]` (all
/// `>= 0` by the dual invariants) finds the cheapest alternating path to a free column, the
/// duals are updated by the search's distances, and the path is flipped. O(n² · k).
///
/// Each row's "unmatched" column (cost `gate`, allowed for that row alone) is implicit: it
/// stays free, with potential 0, until its row takes it, so reaching row `i` at distance `D`
/// offers the sink `D + gate - u[i]`, one scalar per search instead of `n` more columns. A
/// row that ends unmatched holds no real column, so no alternating path reaches it again.
fn solve<T: Potential>(costs: &[i64], n: usize, k: usize, gate: i64) -> Vec<usize> {
    debug_assert!(costs.len() == n * k);
    const NONE: usize = usize::MAX;
    let gate = T::from(gate);
    let mut u = vec![T::ZERO; n];
    let mut v = vec![T::ZERO; k];
    // col_row[j]: the row holding column j; row_col[i]: the column of row i.
    let mut col_row = vec![NONE; k];
    let mut row_col = vec![UNMATCHED; n];
    let mut dist = vec![T::ZERO; k];
    let mut pred = vec![0usize; k];
    // Columns not yet finalised in this search.
    let mut todo: Vec<usize> = Vec::with_capacity(k);
    // Finalised columns of this search (for the dual update).
    let mut settled: Vec<usize> = Vec::with_capacity(k);
    let free = augmenting_row_reduction(
        costs,
        n,
        k,
        gate,
        &mut u,
        &mut v,
        &mut col_row,
        &mut row_col,
    );
    for start in free {
        // A free row's potential constrains nothing: start it at 0, so that every distance
        // of the search is >= 0 (costs >= 0, column potentials <= 0).
        u[start] = T::ZERO;
        todo.clear();
        todo.extend(0..k);
        settled.clear();
        // The cheapest "leave unmatched" sink so far: the entering row's own.
        let mut unmatched = (gate - u[start], start);
        let row = &costs[start * k..(start + 1) * k];
        // Cheapest unfinalised column so far (lowest position on ties: deterministic).
        let mut best = 0usize;
        for j in 0..k {
            pred[j] = start;
            dist[j] = T::from(row[j]) - u[start] - v[j];
            if dist[j] < dist[best] {
                best = j;
            }
        }
        let (sink, shortest) = loop {
            // A real column only when strictly shorter: ties go to the unmatched sink.
            let next = todo.get(best).copied().filter(|&j| dist[j] < unmatched.0);
            let Some(j) = next else {
                break (Sink::Unmatched(unmatched.1), unmatched.0);
            };
            todo.swap_remove(best);
            let shortest = dist[j];
            if col_row[j] == NONE {
                break (Sink::Column(j), shortest);
            }
            settled.push(j);
            let i = col_row[j];
            let wi = &costs[i * k..(i + 1) * k];
            // `shortest` less the reduced cost of i's own (matched) edge, 0 by the invariants.
            let base = shortest - (T::from(wi[j]) - u[i] - v[j]);
            let ui = u[i];
            let leave = base + gate - ui;
            if leave < unmatched.0 {
                unmatched = (leave, i);
            }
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
        let mut j = match sink {
            Sink::Column(j) => j,
            Sink::Unmatched(r) if r == start => continue,
            Sink::Unmatched(r) => std::mem::replace(&mut row_col[r], UNMATCHED),
        };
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
            let lapjv = assign_gated_lapjv(&m, 1.0);
            let km = assign_gated_kuhn_munkres(&m, 1.0);
            assert_eq!(total(&m, 1.0, &jv), best, "seed {seed}");
            assert_eq!(total(&m, 1.0, &lapjv), best, "seed {seed}");
            assert_eq!(total(&m, 1.0, &km), best, "seed {seed}");
            if count == 1 {
                assert_eq!(jv, km, "seed {seed}: unique optimum");
                assert_eq!(lapjv, km, "seed {seed}: unique optimum");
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
                let lapjv = assign_gated_lapjv(&m, 0.8);
                let km = assign_gated_kuhn_munkres(&m, 0.8);
                assert_eq!(total(&m, 0.8, &jv), total(&m, 0.8, &km), "seed {seed}");
                assert_eq!(total(&m, 0.8, &lapjv), total(&m, 0.8, &km), "seed {seed}");
                if same_pairs {
                    assert_eq!(jv, km, "seed {seed}");
                    assert_eq!(lapjv, km, "seed {seed}");
                }
            }
        }
    }

    #[test]
    fn wide_and_narrow_potentials_agree() {
        for seed in 0..100u64 {
            let m = random_matrix(3 + (seed % 20) as usize, 3 + (seed % 17) as usize, 50, seed);
            let Some(red) = reduce(&m, 1.2) else { continue };
            let (n, k) = (red.rows.len(), red.cols.len());
            assert_eq!(
                solve::<i64>(&red.costs, n, k, red.gate),
                solve::<i128>(&red.costs, n, k, red.gate),
                "seed {seed}"
            );
        }
        // A gate so large that the potentials need i128: still the optimum.
        let m = random_matrix(6, 6, 1000, 7);
        let best = brute_force(&m, 1e11).0;
        assert_eq!(total(&m, 1e11, &assign_gated(&m, 1e11)), best);
        assert_eq!(total(&m, 1e11, &assign_gated_lapjv(&m, 1e11)), best);
    }

    /// Whether `pairs` is a gated matching of `m`: rows and columns used once, every pair
    /// finite and within the gate.
    fn is_gated_matching(m: &CostMatrix, gate: f64, pairs: &[(usize, usize)]) -> bool {
        let mut used_r = vec![false; m.rows];
        let mut used_c = vec![false; m.cols];
        pairs.iter().all(|&(r, c)| {
            let fresh = r < m.rows && c < m.cols && !used_r[r] && !used_c[c];
            if fresh {
                used_r[r] = true;
                used_c[c] = true;
            }
            fresh && allowed(m.get(r, c), gate)
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(400))]

        /// Same total as Kuhn–Munkres on random rectangular matrices with NaN, ±∞, negative
        /// and gated entries, and NaN / ∞ / negative gates; `levels` small gives many ties
        /// (all entries equal for 1). Same pairs where the optimum is unique: the tests above.
        #[test]
        fn jonker_volgenant_matches_kuhn_munkres(
            rows in 0usize..40,
            cols in 0usize..40,
            levels in prop_oneof![Just(1u64), 2u64..6, Just(1u64 << 40)],
            gate in prop_oneof![Just(0.0), 0.0f64..2.5, Just(f64::NAN), Just(f64::INFINITY), Just(-1.0)],
            seed in any::<u64>(),
        ) {
            let mut m = random_matrix(rows, cols, levels, seed);
            if rows > 0 && cols > 0 {
                // A negative and a −∞ entry: the first counts as 0, the second is gated.
                m.set(seed as usize % rows, (seed >> 8) as usize % cols, -0.5);
                m.set((seed >> 16) as usize % rows, (seed >> 24) as usize % cols, f64::NEG_INFINITY);
            }
            let jv = assign_gated(&m, gate);
            let lapjv = assign_gated_lapjv(&m, gate);
            let km = assign_gated_kuhn_munkres(&m, gate);
            prop_assert!(is_gated_matching(&m, gate, &jv), "{jv:?}");
            prop_assert!(is_gated_matching(&m, gate, &lapjv), "{lapjv:?}");
            prop_assert!(is_gated_matching(&m, gate, &km), "{km:?}");
            if !(gate.is_finite() && gate >= 0.0) {
                prop_assert!(jv.is_empty() && lapjv.is_empty() && km.is_empty());
            } else {
                prop_assert_eq!(total(&m, gate, &jv), total(&m, gate, &km));
                prop_assert_eq!(total(&m, gate, &lapjv), total(&m, gate, &km));
            }
        }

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
