//! tagalong-tracking (work in progress).
