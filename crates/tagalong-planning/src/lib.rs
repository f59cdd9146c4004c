//! tagalong-planning (work in progress).
