//! Config values as the models use them: hostile numbers (NaN, ±inf, negative noise levels)
//! become harmless instead of poisoning a whole run.

/// `x`, or 0 when it is not finite.
pub(crate) fn finite_or_zero(x: f64) -> f64 {
    if x.is_finite() {
        x
    } else {
        0.0
    }
}

/// `x` clamped to ≥ 0, or 0 when it is not finite (a standard deviation, a rate).
pub(crate) fn nonneg(x: f64) -> f64 {
    if x.is_finite() {
        x.max(0.0)
    } else {
        0.0
    }
}
