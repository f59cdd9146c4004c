//! tagalong-runtime (work in progress).
