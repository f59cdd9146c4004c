//! A tiny seeded generator for tests that draw random maps and inputs (xorshift64). Tests
//! only: it is no statistical RNG, and the core's algorithms take their RNGs from the caller.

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
