//! Histogram bins over (x, y, θ): KLD-sampling's particle bound (Fox, "Adapting the sample
//! size in particle filters through KLD-sampling", IJRR 2003, eq. 12) and the clustering of
//! occupied bins Nav2 AMCL uses to report the pose of the heaviest hypothesis.

use super::Particle;
use std::collections::{HashMap, HashSet};
use std::hash::{BuildHasherDefault, Hasher};
use tagalong_core::{floor_i64, wrap_angle, Pose2};

/// A bin's integer coordinates `(ix, iy, iθ)`.
pub(crate) type BinKey = (i64, i64, i64);

/// Largest |bin index| in x and y: poses beyond ±2⁴⁰ bins (5·10¹¹ m at 0.5 m bins; only
/// hostile odometry gets there) share the edge bin, so that a neighbour `key ± 1` never
/// overflows.
const MAX_BIN: f64 = (1u64 << 40) as f64;

/// Bin sizes: `xy` metres, `theta` radians; the θ axis wraps around.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct BinSpec {
    xy: f64,
    theta: f64,
    n_theta: i64,
}

impl BinSpec {
    pub(crate) fn new(xy: f64, theta: f64) -> Self {
        let xy = if xy.is_finite() && xy > 0.0 { xy } else { 0.5 };
        let theta = if theta.is_finite() && theta > 0.0 {
            theta
        } else {
            10f64.to_radians()
        };
        let n_theta = (std::f64::consts::TAU / theta).ceil().clamp(1.0, 1e9) as i64;
        Self { xy, theta, n_theta }
    }

    pub(crate) fn key(&self, p: Pose2) -> BinKey {
        // `as` maps NaN to 0 and saturates; the clamp keeps room for the neighbours.
        let bin = |v: f64| floor_bin(v / self.xy);
        let a = floor_bin((wrap_angle(p.theta) + std::f64::consts::PI) / self.theta);
        (bin(p.x), bin(p.y), a.rem_euclid(self.n_theta))
    }
}

/// `v.floor().clamp(-MAX_BIN, MAX_BIN) as i64`, with the integer floor ([`floor_i64`], no
/// libm call) where `|v| < MAX_BIN` (< 2⁵², where it is exact and the clamp changes
/// nothing); NaN, infinities and the rest take the original expression.
#[inline]
fn floor_bin(v: f64) -> i64 {
    if v.abs() < MAX_BIN {
        floor_i64(v)
    } else {
        v.floor().clamp(-MAX_BIN, MAX_BIN) as i64
    }
}

/// KLD-sampling's number of particles for `k` occupied bins, so that with probability
/// `1 - δ` the KL divergence between the sample and the true posterior stays below `err`.
/// `z` is the standard-normal upper quantile `z_{1-δ}`; like Nav2 (`pf_resample_limit`) the
/// configured `pf_z` is used as that quantile directly. Clamped to `[min, max]`.
pub(crate) fn kld_particle_bound(k: usize, err: f64, z: f64, min: usize, max: usize) -> usize {
    if k <= 1 {
        return min.min(max);
    }
    let k1 = (k - 1) as f64;
    let b = 2.0 / (9.0 * k1);
    let x = 1.0 - b + b.sqrt() * z;
    let n = (k1 / (2.0 * err) * x * x * x).ceil();
    if !n.is_finite() {
        return max;
    }
    (n as usize).clamp(min.min(max), max)
}

/// Incremental count of occupied bins while particles are drawn (KLD-sampling's `k`).
#[derive(Debug, Clone, Default)]
pub(crate) struct BinCounter {
    occupied: HashSet<BinKey, BuildHasherDefault<BinHasher>>,
}

/// A cheap multiplicative hash for bin keys (the multiply-rotate mix of rustc's `FxHasher`,
/// written here): the counter reads only the number of distinct keys, which no hash
/// function changes, so SipHash's protection buys nothing on this path.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct BinHasher(u64);

impl Hasher for BinHasher {
    fn finish(&self) -> u64 {
        self.0
    }

    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u64(b as u64);
        }
    }

    fn write_u64(&mut self, v: u64) {
        self.0 = (self.0.rotate_left(5) ^ v).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }

    fn write_i64(&mut self, v: i64) {
        self.write_u64(v as u64);
    }
}

impl BinCounter {
    pub(crate) fn clear(&mut self) {
        self.occupied.clear();
    }

    /// Insert the pose's bin; returns the number of distinct bins so far. Only the count is
    /// read, so the set's iteration order never matters.
    pub(crate) fn insert(&mut self, spec: &BinSpec, p: Pose2) -> usize {
        self.occupied.insert(spec.key(p));
        self.occupied.len()
    }
}

/// The mean and covariance of one cluster of particles.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ClusterStats {
    pub(crate) mean: Pose2,
    /// `[x, y, θ]` covariance, m² / m·rad / rad².
    pub(crate) cov: [[f64; 3]; 3],
    /// Total (normalised) weight of the cluster.
    pub(crate) weight: f64,
}

/// Reusable buffers for [`Clusterer::heaviest`].
#[derive(Debug, Clone, Default)]
pub(crate) struct Clusterer {
    /// A bin's number in order of first appearance.
    first_seen: HashMap<BinKey, u32, BuildHasherDefault<BinHasher>>,
    /// The distinct bins with their first-appearance numbers, sorted by key.
    keyed: Vec<(BinKey, u32)>,
    /// First-appearance number → rank among the sorted keys.
    rank: Vec<u32>,
    bins: Vec<BinKey>,
    parent: Vec<u32>,
    bin_of: Vec<u32>,
    sums: Vec<[f64; 4]>,
}

impl Clusterer {
    /// Group particles whose bins touch (26-neighbourhood, θ wrapping) and return the
    /// statistics of the heaviest group, as Nav2 AMCL reports its estimate. Deterministic:
    /// bins are numbered by their sorted keys (a hash map only finds a key's number), and
    /// ties go to the lowest bin.
    pub(crate) fn heaviest(
        &mut self,
        particles: &[Particle],
        spec: &BinSpec,
    ) -> Option<ClusterStats> {
        if particles.is_empty() {
            return None;
        }
        // Each particle's bin, numbered first in order of appearance (a hash lookup per
        // particle), then renumbered by the rank of its key among the few distinct keys:
        // `bins` is sorted and `bin_of` holds ranks, whatever the hash function (the map
        // is never iterated). Sorting the keys rather than all particles keeps the cost
        // at one hash lookup a particle.
        self.first_seen.clear();
        self.bins.clear();
        self.bin_of.clear();
        for p in particles {
            let key = spec.key(p.map_from_base);
            let next = self.bins.len() as u32;
            let id = *self.first_seen.entry(key).or_insert(next);
            if id == next {
                self.bins.push(key);
            }
            self.bin_of.push(id);
        }
        self.keyed.clear();
        self.keyed
            .extend(self.bins.iter().enumerate().map(|(id, &k)| (k, id as u32)));
        self.keyed.sort_unstable();
        self.rank.clear();
        self.rank.resize(self.bins.len(), 0);
        for (r, &(key, id)) in self.keyed.iter().enumerate() {
            self.bins[r] = key;
            self.rank[id as usize] = r as u32;
        }
        for b in &mut self.bin_of {
            *b = self.rank[*b as usize];
        }
        self.parent.clear();
        self.parent.extend(0..self.bins.len() as u32);
        // Touching is symmetric, and which pair is joined first does not matter (a root is
        // always its component's lowest bin), so each bin looks only at the half of its 26
        // neighbours in `HALF_NEIGHBOURS`: every touching pair is still found from one side.
        join_touching(&self.bins, &mut self.parent, spec.n_theta, &HALF_NEIGHBOURS);
        // Σw, Σw·x, Σw·y per root; the heading mean needs Σw·cos, Σw·sin: two passes keep the
        // accumulator small.
        self.sums.clear();
        self.sums.resize(self.bins.len(), [0.0; 4]);
        for (i, p) in particles.iter().enumerate() {
            let r = find(&mut self.parent, self.bin_of[i]) as usize;
            let s = &mut self.sums[r];
            s[0] += p.weight;
            s[1] += p.weight * p.map_from_base.x;
            s[2] += p.weight * p.map_from_base.y;
        }
        let (best, total) =
            self.sums
                .iter()
                .enumerate()
                .fold((0usize, f64::NEG_INFINITY), |acc, (i, s)| {
                    if s[0] > acc.1 {
                        (i, s[0])
                    } else {
                        acc
                    }
                });
        if total.is_nan() || total <= 0.0 {
            return None;
        }
        let (mx, my) = (self.sums[best][1] / total, self.sums[best][2] / total);
        let (mut sc, mut ss) = (0.0, 0.0);
        for (i, p) in particles.iter().enumerate() {
            if find(&mut self.parent, self.bin_of[i]) as usize == best {
                sc += p.weight * p.map_from_base.theta.cos();
                ss += p.weight * p.map_from_base.theta.sin();
            }
        }
        let mt = ss.atan2(sc);
        let mut cov = [[0.0; 3]; 3];
        for (i, p) in particles.iter().enumerate() {
            if find(&mut self.parent, self.bin_of[i]) as usize != best {
                continue;
            }
            let d = [
                p.map_from_base.x - mx,
                p.map_from_base.y - my,
                wrap_angle(p.map_from_base.theta - mt),
            ];
            for r in 0..3 {
                for c in 0..3 {
                    cov[r][c] += p.weight * d[r] * d[c];
                }
            }
        }
        for row in &mut cov {
            for v in row.iter_mut() {
                *v /= total;
            }
        }
        Some(ClusterStats {
            mean: Pose2::new(mx, my, mt),
            cov,
            weight: total,
        })
    }
}

/// The 13 offsets `(dx, dy, dθ)` with `dx > 0`, or `dx = 0` and `dy > 0`, or `dx = dy = 0`
/// and `dθ = +1`. For two touching bins with `(dx, dy) ≠ (0, 0)`, one of them sees the other
/// at a positive `(dx, dy)` and tries all three `dθ` (θ-closeness is symmetric); with
/// `(dx, dy) = (0, 0)` one is the other's `θ + 1` (modulo the wrap).
const HALF_NEIGHBOURS: [(i64, i64, i64); 13] = [
    (1, -1, -1),
    (1, -1, 0),
    (1, -1, 1),
    (1, 0, -1),
    (1, 0, 0),
    (1, 0, 1),
    (1, 1, -1),
    (1, 1, 0),
    (1, 1, 1),
    (0, 1, -1),
    (0, 1, 0),
    (0, 1, 1),
    (0, 0, 1),
];

/// Union every bin of the sorted `bins` with its neighbours at `offsets` that are occupied.
fn join_touching(bins: &[BinKey], parent: &mut [u32], n_theta: i64, offsets: &[(i64, i64, i64)]) {
    for (b, &(x, y, a)) in bins.iter().enumerate() {
        for &(dx, dy, da) in offsets {
            let n = (x + dx, y + dy, (a + da).rem_euclid(n_theta));
            if let Ok(j) = bins.binary_search(&n) {
                union(parent, b as u32, j as u32);
            }
        }
    }
}

fn find(parent: &mut [u32], mut i: u32) -> u32 {
    while parent[i as usize] != i {
        let g = parent[parent[i as usize] as usize];
        parent[i as usize] = g;
        i = g;
    }
    i
}

fn union(parent: &mut [u32], a: u32, b: u32) {
    let (ra, rb) = (find(parent, a), find(parent, b));
    // The lower index becomes the root, so roots do not depend on visiting order.
    if ra < rb {
        parent[rb as usize] = ra;
    } else if rb < ra {
        parent[ra as usize] = rb;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn integer_floor_equals_the_float_floor_and_clamp() {
        use rand::{Rng, SeedableRng};
        let reference = |v: f64| v.floor().clamp(-MAX_BIN, MAX_BIN) as i64;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut cases = vec![
            0.0,
            -0.0,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            MAX_BIN,
            -MAX_BIN,
            MAX_BIN - 0.5,
            -MAX_BIN + 0.5,
            f64::MIN_POSITIVE,
            -f64::MIN_POSITIVE,
            1e300,
            -1e300,
        ];
        for k in -5..=5 {
            let k = k as f64;
            // The neighbouring floats of k (k = 0 aside: its neighbours are subnormal).
            let up = |x: f64| {
                f64::from_bits(if x > 0.0 {
                    x.to_bits() + 1
                } else {
                    x.to_bits() - 1
                })
            };
            let down = |x: f64| {
                f64::from_bits(if x > 0.0 {
                    x.to_bits() - 1
                } else {
                    x.to_bits() + 1
                })
            };
            cases.extend([k, k - 1e-12, k + 1e-12]);
            if k != 0.0 {
                cases.extend([up(k), down(k)]);
            }
        }
        for _ in 0..100_000 {
            let scale = 10f64.powi(rng.gen_range(-3..14));
            cases.push(rng.gen_range(-1.0..1.0) * scale);
        }
        for v in cases {
            assert_eq!(floor_bin(v), reference(v), "{v:e}");
        }
    }

    #[test]
    fn half_the_neighbours_join_the_same_clusters_as_all_26() {
        use rand::{Rng, SeedableRng};
        let mut all = Vec::new();
        for dx in -1..=1 {
            for dy in -1..=1 {
                for da in -1..=1 {
                    all.push((dx, dy, da));
                }
            }
        }
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        for case in 0..400 {
            let n_theta = [1, 2, 3, 4, 36][case % 5];
            let side = rng.gen_range(1..8);
            let mut bins: Vec<BinKey> = (0..rng.gen_range(0..60))
                .map(|_| {
                    (
                        rng.gen_range(-side..=side),
                        rng.gen_range(-side..=side),
                        rng.gen_range(0..n_theta),
                    )
                })
                .collect();
            bins.sort_unstable();
            bins.dedup();
            let roots = |offsets: &[(i64, i64, i64)]| {
                let mut parent: Vec<u32> = (0..bins.len() as u32).collect();
                join_touching(&bins, &mut parent, n_theta, offsets);
                (0..bins.len() as u32)
                    .map(|i| find(&mut parent, i))
                    .collect::<Vec<_>>()
            };
            assert_eq!(roots(&HALF_NEIGHBOURS), roots(&all), "case {case}");
        }
    }

    #[test]
    fn kld_bound_grows_with_occupied_bins_and_is_clamped() {
        let a = kld_particle_bound(10, 0.05, 0.99, 0, usize::MAX);
        let b = kld_particle_bound(100, 0.05, 0.99, 0, usize::MAX);
        assert!(b > a && a > 0);
        assert_eq!(kld_particle_bound(1, 0.05, 0.99, 500, 2000), 500);
        assert_eq!(kld_particle_bound(100_000, 0.05, 0.99, 500, 2000), 2000);
    }

    #[test]
    fn heaviest_cluster_wins_over_a_lighter_far_one() {
        let spec = BinSpec::new(0.5, 10f64.to_radians());
        let mut ps: Vec<Particle> = (0..30)
            .map(|i| Particle {
                map_from_base: Pose2::new(1.0 + 0.01 * i as f64, 1.0, 0.1),
                weight: 0.025,
            })
            .collect();
        ps.extend((0..10).map(|_| Particle {
            map_from_base: Pose2::new(8.0, 8.0, 3.0),
            weight: 0.025,
        }));
        let s = Clusterer::default().heaviest(&ps, &spec).unwrap();
        assert!((s.mean.x - 1.145).abs() < 1e-9 && (s.mean.y - 1.0).abs() < 1e-9);
        assert!((s.weight - 0.75).abs() < 1e-12);
    }

    #[test]
    fn clusters_wrap_across_plus_minus_pi() {
        let spec = BinSpec::new(0.5, 10f64.to_radians());
        let pi = std::f64::consts::PI;
        let ps = [
            Particle {
                map_from_base: Pose2::new(1.0, 1.0, pi - 0.01),
                weight: 0.5,
            },
            Particle {
                map_from_base: Pose2::new(1.0, 1.0, -pi + 0.01),
                weight: 0.5,
            },
        ];
        let s = Clusterer::default().heaviest(&ps, &spec).unwrap();
        assert!((s.weight - 1.0).abs() < 1e-12);
        assert!(wrap_angle(s.mean.theta - pi).abs() < 1e-9);
    }

    /// The bins and each particle's bin are those of sorting every particle by its key (the
    /// first version), so the statistics computed from them are the same bits: clouds of one
    /// to five clusters, headings across ±π, NaN and far-away poses, repeated keys.
    #[test]
    fn numbering_bins_by_first_appearance_gives_the_sorted_bins_bit_for_bit() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(17);
        let spec = BinSpec::new(0.5, 10f64.to_radians());
        let mut c = Clusterer::default();
        for case in 0..300 {
            let centres: Vec<Pose2> = (0..rng.gen_range(1..=5))
                .map(|_| {
                    Pose2::new(
                        rng.gen_range(-20.0..20.0),
                        rng.gen_range(-20.0..20.0),
                        rng.gen_range(-3.2..3.2),
                    )
                })
                .collect();
            let n = rng.gen_range(1..2500);
            let ps: Vec<Particle> = (0..n)
                .map(|i| {
                    let m = centres[i % centres.len()];
                    let spread = if case % 3 == 0 { 0.05 } else { 1.5 };
                    let mut pose = Pose2::new(
                        m.x + rng.gen_range(-spread..spread),
                        m.y + rng.gen_range(-spread..spread),
                        m.theta + rng.gen_range(-0.3..0.3),
                    );
                    if rng.gen_bool(0.002) {
                        pose.x = [f64::NAN, 1e30, -1e30][i % 3];
                    }
                    Particle {
                        map_from_base: pose,
                        weight: rng.gen_range(0.0..1.0),
                    }
                })
                .collect();
            let stats = c.heaviest(&ps, &spec);
            let mut keyed: Vec<(BinKey, u32)> = ps
                .iter()
                .enumerate()
                .map(|(i, p)| (spec.key(p.map_from_base), i as u32))
                .collect();
            keyed.sort_unstable();
            let mut bins: Vec<BinKey> = Vec::new();
            let mut bin_of = vec![0u32; ps.len()];
            for &(key, i) in &keyed {
                if bins.last() != Some(&key) {
                    bins.push(key);
                }
                bin_of[i as usize] = (bins.len() - 1) as u32;
            }
            assert_eq!(c.bins, bins, "case {case}");
            assert_eq!(c.bin_of, bin_of, "case {case}");
            assert!(stats.is_some(), "case {case}");
        }
    }
}
