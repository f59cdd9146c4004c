//! tagalong-eval (work in progress).
