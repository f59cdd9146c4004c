//! tagalong-prediction (work in progress).
