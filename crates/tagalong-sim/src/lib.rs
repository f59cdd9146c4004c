//! tagalong-sim (work in progress).
