//! Multi-object tracking metrics: CLEAR-MOT (MOTA, MOTP, FP, FN, ID switches,
//! fragmentations; Bernardin & Stiefelhagen, "Evaluating multiple object tracking performance:
//! the CLEAR MOT metrics", 2008) and the identity metrics IDF1/IDP/IDR (Ristani et al.,
//! "Performance measures and a data set for multi-target, multi-camera tracking", 2016).
//!
//! Generic over what is tracked (ground positions, image boxes) through a distance function
//! and a threshold: ground positions with Euclidean distance ≤ 0.5 m, boxes with
//! `1 − IoU ≤ 0.5`. Pure and deterministic; the assignment is an exact Hungarian algorithm.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// One frame: ground-truth objects and hypotheses, each `(id, value)`.
#[derive(Debug, Clone, PartialEq)]
pub struct MotFrame<T> {
    pub gt: Vec<(u64, T)>,
    pub hyp: Vec<(u64, T)>,
}

/// The metrics over a sequence.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MotSummary {
    /// Ground-truth object instances (Σ_t g_t).
    pub num_gt: usize,
    /// Matches (Σ_t c_t).
    pub num_matches: usize,
    pub false_positives: usize,
    /// Misses.
    pub false_negatives: usize,
    pub id_switches: usize,
    /// Times a ground-truth trajectory's tracking is interrupted and resumed (py-motmetrics'
    /// definition: MISS onsets between its first and last match).
    pub fragmentations: usize,
    /// 1 − (FN + FP + IDSW) / num_gt (1 when there is no ground truth and no error).
    pub mota: f64,
    /// Mean distance of the matches (same unit as the distance function; for boxes 1 − IoU).
    /// NaN when nothing matched.
    pub motp: f64,
    pub idtp: usize,
    pub idfp: usize,
    pub idfn: usize,
    /// 2·IDTP / (2·IDTP + IDFP + IDFN).
    pub idf1: f64,
    /// IDTP / (IDTP + IDFP).
    pub idp: f64,
    /// IDTP / (IDTP + IDFN).
    pub idr: f64,
}

/// Cost that stands for "forbidden" in the Hungarian matrix.
const FORBIDDEN: f64 = 1e12;

/// Exact min-cost assignment of every row to a distinct column (`rows ≤ cols`), the
/// potentials form of the Hungarian algorithm (Kuhn 1955; Jonker–Volgenant style shortest
/// augmenting paths). `cost[r][c]` must be finite. Returns the column of each row.
fn hungarian(cost: &[Vec<f64>], cols: usize) -> Vec<usize> {
    let n = cost.len();
    debug_assert!(n <= cols);
    let m = cols;
    let mut u = vec![0.0; n + 1];
    let mut v = vec![0.0; m + 1];
    let mut p = vec![0usize; m + 1];
    let mut way = vec![0usize; m + 1];
    for i in 1..=n {
        p[0] = i;
        let mut j0 = 0usize;
        let mut minv = vec![f64::INFINITY; m + 1];
        let mut used = vec![false; m + 1];
        loop {
            used[j0] = true;
            let i0 = p[j0];
            let mut delta = f64::INFINITY;
            let mut j1 = 0usize;
            for j in 1..=m {
                if !used[j] {
                    let cur = cost[i0 - 1][j - 1] - u[i0] - v[j];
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
    let mut ans = vec![0usize; n];
    for j in 1..=m {
        if p[j] != 0 {
            ans[p[j] - 1] = j - 1;
        }
    }
    ans
}

/// Min-cost matching of `rows × cols` where only entries `<= gate` may pair (each row may
/// stay unmatched at cost `gate`). Returns `(row, col)` pairs.
fn gated_matching(dist: &[Vec<f64>], cols: usize, gate: f64) -> Vec<(usize, usize)> {
    let n = dist.len();
    if n == 0 || cols == 0 {
        return Vec::new();
    }
    let ok = |d: f64| d.is_finite() && d <= gate;
    let cost: Vec<Vec<f64>> = (0..n)
        .map(|r| {
            let mut row: Vec<f64> = dist[r]
                .iter()
                .map(|&d| if ok(d) { d } else { FORBIDDEN })
                .collect();
            row.extend((0..n).map(|k| if k == r { gate } else { FORBIDDEN }));
            row
        })
        .collect();
    hungarian(&cost, cols + n)
        .into_iter()
        .enumerate()
        .filter(|&(r, c)| c < cols && ok(dist[r][c]))
        .collect()
}

/// Evaluate a sequence. A ground truth and a hypothesis may match when
/// `distance(gt, hyp) <= threshold`. Ids need only be unique within a frame.
pub fn evaluate<T>(
    frames: &[MotFrame<T>],
    distance: impl Fn(&T, &T) -> f64,
    threshold: f64,
) -> MotSummary {
    // ---- CLEAR-MOT ----
    let mut last_match: BTreeMap<u64, u64> = BTreeMap::new(); // gt → hyp, last ever
    let mut prev: BTreeMap<u64, u64> = BTreeMap::new(); // correspondences of frame t−1
    let (mut num_gt, mut matches, mut fp, mut fn_, mut idsw) =
        (0usize, 0usize, 0usize, 0usize, 0usize);
    let mut dist_sum = 0.0;
    // Per gt: (frame index, matched?) for fragmentations.
    let mut history: BTreeMap<u64, Vec<bool>> = BTreeMap::new();
    // Identity: per (gt, hyp) number of frames matched within threshold, and trajectory sizes.
    let mut pair_counts: BTreeMap<(u64, u64), usize> = BTreeMap::new();
    let mut gt_len: BTreeMap<u64, usize> = BTreeMap::new();
    let mut hyp_len: BTreeMap<u64, usize> = BTreeMap::new();

    for f in frames {
        num_gt += f.gt.len();
        let mut gt_used = vec![false; f.gt.len()];
        let mut hyp_used = vec![false; f.hyp.len()];
        let mut now: BTreeMap<u64, u64> = BTreeMap::new();
        // 1. Keep last frame's correspondences that are still valid.
        for (gi, (gid, g)) in f.gt.iter().enumerate() {
            let Some(&hid) = prev.get(gid) else { continue };
            if let Some(hi) = f.hyp.iter().position(|(id, _)| *id == hid) {
                let d = distance(g, &f.hyp[hi].1);
                if !hyp_used[hi] && d.is_finite() && d <= threshold {
                    gt_used[gi] = true;
                    hyp_used[hi] = true;
                    now.insert(*gid, hid);
                    matches += 1;
                    dist_sum += d;
                }
            }
        }
        // 2. Optimal matching of the rest; a new partner is a mismatch.
        let g_idx: Vec<usize> = (0..f.gt.len()).filter(|&i| !gt_used[i]).collect();
        let h_idx: Vec<usize> = (0..f.hyp.len()).filter(|&i| !hyp_used[i]).collect();
        let dist: Vec<Vec<f64>> = g_idx
            .iter()
            .map(|&gi| {
                h_idx
                    .iter()
                    .map(|&hi| distance(&f.gt[gi].1, &f.hyp[hi].1))
                    .collect()
            })
            .collect();
        for (r, c) in gated_matching(&dist, h_idx.len(), threshold) {
            let (gi, hi) = (g_idx[r], h_idx[c]);
            let (gid, hid) = (f.gt[gi].0, f.hyp[hi].0);
            gt_used[gi] = true;
            hyp_used[hi] = true;
            if last_match.get(&gid).is_some_and(|&h| h != hid) {
                idsw += 1;
            }
            now.insert(gid, hid);
            matches += 1;
            dist_sum += dist[r][c];
        }
        fp += hyp_used.iter().filter(|u| !**u).count();
        fn_ += gt_used.iter().filter(|u| !**u).count();
        for (gi, (gid, _)) in f.gt.iter().enumerate() {
            history.entry(*gid).or_default().push(gt_used[gi]);
        }
        for (g, h) in &now {
            last_match.insert(*g, *h);
        }
        prev = now;

        // Identity bookkeeping.
        for (gid, g) in &f.gt {
            *gt_len.entry(*gid).or_default() += 1;
            for (hid, h) in &f.hyp {
                let d = distance(g, h);
                if d.is_finite() && d <= threshold {
                    *pair_counts.entry((*gid, *hid)).or_default() += 1;
                }
            }
        }
        for (hid, _) in &f.hyp {
            *hyp_len.entry(*hid).or_default() += 1;
        }
    }
    let fragmentations = history
        .values()
        .map(|h| {
            let (Some(first), Some(last)) = (h.iter().position(|&m| m), h.iter().rposition(|&m| m))
            else {
                return 0;
            };
            (first + 1..=last).filter(|&i| h[i - 1] && !h[i]).count()
        })
        .sum();

    // ---- Identity (IDF1): max Σ m(τ, γ) over one-to-one trajectory matchings ----
    let gts: Vec<u64> = gt_len.keys().copied().collect();
    let hyps: Vec<u64> = hyp_len.keys().copied().collect();
    let idtp = if gts.is_empty() || hyps.is_empty() {
        0
    } else {
        // Rows = ground truths, columns = hypotheses + one "unmatched" per ground truth.
        let cost: Vec<Vec<f64>> = gts
            .iter()
            .map(|g| {
                let mut row: Vec<f64> = hyps
                    .iter()
                    .map(|h| -(pair_counts.get(&(*g, *h)).copied().unwrap_or(0) as f64))
                    .collect();
                row.extend(std::iter::repeat_n(0.0, gts.len()));
                row
            })
            .collect();
        hungarian(&cost, hyps.len() + gts.len())
            .into_iter()
            .enumerate()
            .filter(|&(_, c)| c < hyps.len())
            .map(|(r, c)| pair_counts.get(&(gts[r], hyps[c])).copied().unwrap_or(0))
            .sum()
    };
    let total_gt: usize = gt_len.values().sum();
    let total_hyp: usize = hyp_len.values().sum();
    let (idfn, idfp) = (total_gt - idtp, total_hyp - idtp);
    let ratio = |a: usize, b: usize| if b == 0 { 0.0 } else { a as f64 / b as f64 };
    MotSummary {
        num_gt,
        num_matches: matches,
        false_positives: fp,
        false_negatives: fn_,
        id_switches: idsw,
        fragmentations,
        mota: if num_gt == 0 {
            if fp == 0 {
                1.0
            } else {
                f64::NEG_INFINITY
            }
        } else {
            1.0 - (fn_ + fp + idsw) as f64 / num_gt as f64
        },
        motp: if matches == 0 {
            f64::NAN
        } else {
            dist_sum / matches as f64
        },
        idtp,
        idfp,
        idfn,
        idf1: ratio(2 * idtp, 2 * idtp + idfp + idfn),
        idp: ratio(idtp, idtp + idfp),
        idr: ratio(idtp, idtp + idfn),
    }
}

/// Euclidean distance for ground positions (use with threshold 0.5 m).
pub fn euclidean(a: &tagalong_core::Point2, b: &tagalong_core::Point2) -> f64 {
    a.distance(*b)
}

/// `1 − IoU` for boxes (use with threshold 0.5, i.e. IoU ≥ 0.5).
pub fn iou_distance(a: &tagalong_core::PixelBox, b: &tagalong_core::PixelBox) -> f64 {
    1.0 - a.iou(b)
}

#[cfg(test)]
mod tests {
    use super::*;
    use tagalong_core::{PixelBox, Point2};

    fn p(x: f64, y: f64) -> Point2 {
        Point2::new(x, y)
    }

    /// Hand-computed case (threshold 0.5 m):
    ///
    /// | frame | gt 1    | gt 2    | hypotheses                        |
    /// |-------|---------|---------|-----------------------------------|
    /// | 0     | (0,0)   | (5,0)   | 10 (0.1,0), 20 (5.2,0)            |
    /// | 1     | (1,0)   | (5,1)   | 10 (1.1,0), 20 (5,1.3)            |
    /// | 2     | (2,0)   | (5,2)   | 10 (2,0.4)                        |
    /// | 3     | (3,0)   | (5,3)   | 20 (3.1,0), 30 (5,3.2)            |
    /// | 4     | (4,0)   | —       | 20 (4,0), 40 (9,9)                |
    ///
    /// CLEAR-MOT: 9 gt instances, 8 matches with distances 0.1+0.2+0.1+0.3+0.4+0.1+0.2+0 = 1.4
    /// → MOTP 0.175; FN 1 (gt 2 in frame 2), FP 1 (40), ID switches 2 (frame 3: gt 1 10→20,
    /// gt 2 20→30) → MOTA = 1 − 4/9 = 5/9; gt 2 is interrupted once (frame 2) → 1 fragmentation.
    /// IDF1: m(1,10)=3, m(1,20)=2, m(2,20)=2, m(2,30)=1; the best one-to-one matching is
    /// 1↔10, 2↔20 with IDTP 5; |gt| = 9, |hyp| = 9 → IDFN 4, IDFP 4, IDF1 = 10/18 = 5/9.
    #[test]
    fn hand_computed_clear_mot_and_idf1() {
        let frames = vec![
            MotFrame {
                gt: vec![(1, p(0.0, 0.0)), (2, p(5.0, 0.0))],
                hyp: vec![(10, p(0.1, 0.0)), (20, p(5.2, 0.0))],
            },
            MotFrame {
                gt: vec![(1, p(1.0, 0.0)), (2, p(5.0, 1.0))],
                hyp: vec![(10, p(1.1, 0.0)), (20, p(5.0, 1.3))],
            },
            MotFrame {
                gt: vec![(1, p(2.0, 0.0)), (2, p(5.0, 2.0))],
                hyp: vec![(10, p(2.0, 0.4))],
            },
            MotFrame {
                gt: vec![(1, p(3.0, 0.0)), (2, p(5.0, 3.0))],
                hyp: vec![(20, p(3.1, 0.0)), (30, p(5.0, 3.2))],
            },
            MotFrame {
                gt: vec![(1, p(4.0, 0.0))],
                hyp: vec![(20, p(4.0, 0.0)), (40, p(9.0, 9.0))],
            },
        ];
        let s = evaluate(&frames, euclidean, 0.5);
        assert_eq!(s.num_gt, 9);
        assert_eq!(s.num_matches, 8);
        assert_eq!(
            (
                s.false_negatives,
                s.false_positives,
                s.id_switches,
                s.fragmentations
            ),
            (1, 1, 2, 1)
        );
        assert!((s.mota - 5.0 / 9.0).abs() < 1e-12, "{}", s.mota);
        assert!((s.motp - 0.175).abs() < 1e-9, "{}", s.motp);
        assert_eq!((s.idtp, s.idfp, s.idfn), (5, 4, 4));
        assert!((s.idf1 - 5.0 / 9.0).abs() < 1e-12);
        assert!((s.idp - 5.0 / 9.0).abs() < 1e-12 && (s.idr - 5.0 / 9.0).abs() < 1e-12);
    }

    #[test]
    fn perfect_tracking_on_boxes_scores_one() {
        let b = |x: f64| PixelBox::from_tlwh(x, 0.0, 10.0, 20.0);
        let frames: Vec<MotFrame<PixelBox>> = (0..5)
            .map(|k| MotFrame {
                gt: vec![(1, b(k as f64)), (2, b(100.0))],
                hyp: vec![(7, b(k as f64 + 1.0)), (8, b(100.0))],
            })
            .collect();
        let s = evaluate(&frames, iou_distance, 0.5);
        assert_eq!(
            (s.false_negatives, s.false_positives, s.id_switches),
            (0, 0, 0)
        );
        assert_eq!(s.mota, 1.0);
        assert_eq!(s.idf1, 1.0);
    }

    #[test]
    fn continuing_correspondence_is_kept_over_a_closer_newcomer() {
        // Frame 1: hyp 20 is closer to gt 1 than hyp 10, but 10 is still within the
        // threshold, so B&S keep 1↔10 and count no switch.
        let frames = vec![
            MotFrame {
                gt: vec![(1, p(0.0, 0.0))],
                hyp: vec![(10, p(0.0, 0.0))],
            },
            MotFrame {
                gt: vec![(1, p(1.0, 0.0))],
                hyp: vec![(10, p(1.4, 0.0)), (20, p(1.0, 0.0))],
            },
        ];
        let s = evaluate(&frames, euclidean, 0.5);
        assert_eq!((s.id_switches, s.false_positives), (0, 1));
    }

    #[test]
    fn hungarian_is_optimal() {
        let c = vec![
            vec![4.0, 1.0, 3.0],
            vec![2.0, 0.0, 5.0],
            vec![3.0, 2.0, 2.0],
        ];
        let a = hungarian(&c, 3);
        let total: f64 = a.iter().enumerate().map(|(r, &k)| c[r][k]).sum();
        assert_eq!(total, 5.0);
    }
}
