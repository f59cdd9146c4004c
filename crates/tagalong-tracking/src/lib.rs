//! # tagalong-tracking
//!
//! This crate knows nothing of the runtime, the simulator, files or clocks: it turns camera
//! boxes and LiDAR scans (with the poses and stamps the caller hands in) into a stable, tagged
//! target in the map frame (paper §III-A, §III-B).
//!
//! Units, each a module: [`deepsort`] (image-space identities), [`tagging`], [`homography`]
//! (pixel → ground seed), [`lifecycle`] (when a LiDAR track is a person), [`cloud_to_scan`] (3D cloud → planar scan), [`clustering`] (scan →
//! person-like clusters), [`body`] (centre and radius of a partly seen body), [`person_ekf`] (the paper's 4-state EKF), [`people`] (one EKF per
//! person), [`identity`] (identities kept past the prune, re-identified), [`target`] (the target's state machine and re-acquisition), [`perception`] (the
//! top-level struct the runtime calls) and [`motchallenge`] (MOTChallenge text in and out).

pub mod assignment;
pub mod body;
pub mod cloud_to_scan;
pub mod clustering;
pub mod deepsort;
pub mod homography;
pub mod identity;
pub mod lifecycle;
pub mod motchallenge;
pub mod people;
pub mod perception;
pub mod person_ekf;
pub mod tagging;
pub mod target;
