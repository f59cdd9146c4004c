//! tagalong-maps (work in progress).
