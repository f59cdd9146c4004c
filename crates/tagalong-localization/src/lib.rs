//! tagalong-localization (work in progress).
