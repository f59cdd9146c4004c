//! Time as a value. The core never reads a clock: every stamp is handed in by the caller (the
//! simulator's fixed-step clock, a ROS 2 message header, a replayed log).

use serde::{Deserialize, Serialize};

/// A point in time, in seconds since an arbitrary epoch chosen by the source (simulation start,
/// ROS time). Plain `f64` seconds keep arithmetic readable; at 1e-9 s resolution an `f64`
/// holds ~100 days exactly enough for our rates.
#[derive(Debug, Clone, Copy, PartialEq, PartialOrd, Default, Serialize, Deserialize)]
#[serde(transparent)]
pub struct Stamp(pub f64);

impl Stamp {
    /// The stamp `secs` seconds after the epoch.
    pub const fn from_secs(secs: f64) -> Self {
        Self(secs)
    }

    /// Seconds since the epoch.
    pub const fn secs(self) -> f64 {
        self.0
    }

    /// Seconds elapsed from `earlier` to `self` (negative when time went backwards).
    pub fn since(self, earlier: Stamp) -> f64 {
        self.0 - earlier.0
    }

    /// This stamp moved by `dt` seconds.
    pub fn offset(self, dt: f64) -> Stamp {
        Stamp(self.0 + dt)
    }

    /// Whether the stamp is a finite number (hostile inputs may carry NaN).
    pub fn is_finite(self) -> bool {
        self.0.is_finite()
    }
}
