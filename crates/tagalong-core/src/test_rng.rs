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
