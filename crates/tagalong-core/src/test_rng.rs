//! Seeded generators and random test maps for the randomized tests of several crates
//! (xorshift64). Tests only: it is no statistical RNG, and the core's algorithms take their
//! RNGs from the caller.

/// The raw xorshift64 stream started at `seed` (non-zero).
pub fn xorshift64(seed: u64) -> impl FnMut() -> u64 {
    let mut state = seed.max(1);
    move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    }
}

/// `next(m)`: the next number of [`xorshift64`] reduced to `0..m`.
pub fn xorshift_below(seed: u64) -> impl FnMut(u64) -> u64 {
    let mut raw = xorshift64(seed);
    move |m: u64| raw() % m.max(1)
}

/// Draws `count` rectangles in a `w × h` grid of cells for a test map: each a random corner
/// and sides below `max_side` cells, clipped to the grid. For each one, `pick(next)` chooses
/// what to paint (it may draw from the generator itself), and `set(ix, iy, value)` is called
/// for every cell inside it.
pub fn random_rectangles<N: FnMut(u64) -> u64, S: Copy>(
    next: &mut N,
    (w, h): (usize, usize),
    count: u64,
    max_side: u64,
    mut pick: impl FnMut(&mut dyn FnMut(u64) -> u64) -> S,
    mut set: impl FnMut(usize, usize, S),
) {
    for _ in 0..count {
        let (x0, y0) = (next(w as u64) as usize, next(h as u64) as usize);
        let (x1, y1) = (
            (x0 + next(max_side) as usize).min(w),
            (y0 + next(max_side) as usize).min(h),
        );
        let value = pick(next);
        for iy in y0..y1 {
            for ix in x0..x1 {
                set(ix, iy, value);
            }
        }
    }
}

/// `count` random cells of a `w × h` grid, each handed to `set(ix, iy)`.
pub fn random_cells(
    next: &mut impl FnMut(u64) -> u64,
    (w, h): (usize, usize),
    count: u64,
    mut set: impl FnMut(usize, usize),
) {
    for _ in 0..count {
        let ix = next(w as u64) as usize;
        let iy = next(h as u64) as usize;
        set(ix, iy);
    }
}

/// Floats that break rounding code: signed zeros, halves, the edges of exact integer
/// arithmetic (2⁵²), values past `i64`'s range, tiny and huge magnitudes, infinities and NaN,
/// then `n` random bit patterns, `n` fractions in [−4096, 4096) and `n` in [−1.5, 1.5).
pub fn awkward_f64s(n: usize) -> Vec<f64> {
    let mut v = vec![
        0.0,
        -0.0,
        0.5,
        -0.5,
        1.0,
        -1.0,
        -1e-300,
        1e-300,
        4_503_599_627_370_495.5,
        -4_503_599_627_370_495.5,
        4_503_599_627_370_496.0,
        -4_503_599_627_370_496.0,
        9.3e18,
        -9.3e18,
        1e300,
        -1e300,
        f64::MIN_POSITIVE,
        -f64::MIN_POSITIVE,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NAN,
        -f64::NAN,
    ];
    let mut s = 0x9e37_79b9_7f4a_7c15u64;
    for _ in 0..n {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        v.push(f64::from_bits(s));
        v.push((s >> 11) as f64 / (1u64 << 40) as f64 - 4096.0);
        v.push(((s >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 3.0);
    }
    v
}
