//! Tagging (paper §III-A-2): the operator picks the person to follow, by image-track id or by
//! clicking a pixel (the smallest confirmed box containing it, so a click on a person in
//! front of another picks the nearer, smaller-looking one only when it is inside). The
//! simulator's scenarios tag through the same calls.

use serde::{Deserialize, Serialize};
use tagalong_core::PixelBox;
use thiserror::Error;

/// What a dashboard needs of an image track.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ImageTrackView {
    pub id: u64,
    /// Filtered box, px.
    pub bbox: PixelBox,
    pub confirmed: bool,
    /// Frames since the last matched detection.
    pub time_since_update: u32,
    /// Whether this is the target's image track.
    pub is_target: bool,
}

/// Why a tag request failed.
#[derive(Debug, Clone, Copy, PartialEq, Error)]
pub enum TagError {
    #[error("no image track with id {0}")]
    UnknownTrack(u64),
    #[error("image track {0} is not confirmed yet")]
    NotConfirmed(u64),
    #[error("no confirmed box contains pixel ({u}, {v})")]
    NoTrackAtPixel { u: f64, v: f64 },
    #[error("pixel is not finite")]
    NonFinitePixel,
    /// No person seen by the camera lies within `radius_m` of the clicked map point;
    /// `nearest_m` is the distance to the nearest one, when there is one.
    #[error("no person seen by the camera within {radius_m} m of ({x:.2}, {y:.2}){}", match nearest_m {
        Some(d) => format!(" (the nearest is {d:.2} m away)"),
        None => " (the camera sees nobody)".to_string(),
    })]
    NoPersonNearPoint {
        x: f64,
        y: f64,
        radius_m: f64,
        nearest_m: Option<f64>,
    },
    #[error("map point is not finite")]
    NonFinitePoint,
    #[error("no tracked person with id {0}")]
    UnknownPerson(u64),
    /// The person is tracked by the LiDAR but no confirmed camera box lies on it, so there is
    /// no appearance to follow it by.
    #[error("person {0} is not seen by the camera (no confirmed box on it)")]
    PersonNotSeenByCamera(u64),
}

/// How far from a clicked map point a person may be and still be tagged by it, m (RViz's
/// "Publish Point" lands on the floor, not on the person's centre).
pub const TAG_AT_MAP_RADIUS_M: f64 = 1.5;

/// The confirmed track whose ground position (map frame) is nearest `point`, within
/// [`TAG_AT_MAP_RADIUS_M`]; ties go to the lower id. `positions` pairs image-track ids with
/// where the tracker places them on the floor.
pub fn track_near_point(
    tracks: &[ImageTrackView],
    positions: &[(u64, tagalong_core::Point2)],
    point: tagalong_core::Point2,
) -> Result<u64, TagError> {
    if !point.is_finite() {
        return Err(TagError::NonFinitePoint);
    }
    let nearest = positions
        .iter()
        .filter(|(id, p)| p.is_finite() && tracks.iter().any(|t| t.id == *id && t.confirmed))
        .map(|(id, p)| (*id, p.distance(point)))
        .min_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
    match nearest {
        Some((id, d)) if d <= TAG_AT_MAP_RADIUS_M => Ok(id),
        other => Err(TagError::NoPersonNearPoint {
            x: point.x,
            y: point.y,
            radius_m: TAG_AT_MAP_RADIUS_M,
            nearest_m: other.map(|(_, d)| d),
        }),
    }
}

/// Check that `id` names a confirmed track.
pub fn check_tag(tracks: &[ImageTrackView], id: u64) -> Result<(), TagError> {
    match tracks.iter().find(|t| t.id == id) {
        None => Err(TagError::UnknownTrack(id)),
        Some(t) if !t.confirmed => Err(TagError::NotConfirmed(id)),
        Some(_) => Ok(()),
    }
}

/// The confirmed track with the smallest box containing `(u, v)`; ties go to the lower id.
pub fn track_at_pixel(tracks: &[ImageTrackView], u: f64, v: f64) -> Result<u64, TagError> {
    if !(u.is_finite() && v.is_finite()) {
        return Err(TagError::NonFinitePixel);
    }
    tracks
        .iter()
        .filter(|t| t.confirmed && t.bbox.is_finite() && t.bbox.contains(u, v))
        .min_by(|a, b| {
            a.bbox
                .area()
                .total_cmp(&b.bbox.area())
                .then(a.id.cmp(&b.id))
        })
        .map(|t| t.id)
        .ok_or(TagError::NoTrackAtPixel { u, v })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn view(id: u64, b: PixelBox, confirmed: bool) -> ImageTrackView {
        ImageTrackView {
            id,
            bbox: b,
            confirmed,
            time_since_update: 0,
            is_target: false,
        }
    }

    #[test]
    fn pixel_picks_the_smallest_confirmed_box_containing_it() {
        let tracks = [
            view(1, PixelBox::new(0.0, 0.0, 400.0, 700.0), true),
            view(2, PixelBox::new(100.0, 100.0, 200.0, 400.0), true),
            view(3, PixelBox::new(120.0, 120.0, 160.0, 200.0), false),
        ];
        assert_eq!(track_at_pixel(&tracks, 150.0, 150.0), Ok(2));
        assert_eq!(track_at_pixel(&tracks, 350.0, 600.0), Ok(1));
        assert!(matches!(
            track_at_pixel(&tracks, 900.0, 10.0),
            Err(TagError::NoTrackAtPixel { .. })
        ));
        assert_eq!(
            track_at_pixel(&tracks, f64::NAN, 1.0),
            Err(TagError::NonFinitePixel)
        );
    }

    #[test]
    fn tagging_requires_a_confirmed_track() {
        let tracks = [view(1, PixelBox::new(0.0, 0.0, 1.0, 1.0), false)];
        assert_eq!(check_tag(&tracks, 1), Err(TagError::NotConfirmed(1)));
        assert_eq!(check_tag(&tracks, 9), Err(TagError::UnknownTrack(9)));
    }

    #[test]
    fn a_map_point_picks_the_nearest_confirmed_track_within_the_radius() {
        use tagalong_core::Point2;
        let b = PixelBox::new(0.0, 0.0, 10.0, 10.0);
        let tracks = [view(1, b, true), view(2, b, false), view(3, b, true)];
        let at = [
            (1, Point2::new(2.0, 0.0)),
            (2, Point2::new(0.1, 0.0)), // nearest, but not confirmed
            (3, Point2::new(0.0, 1.0)),
            (4, Point2::new(0.0, 0.0)), // no such track
        ];
        assert_eq!(track_near_point(&tracks, &at, Point2::new(0.0, 0.0)), Ok(3));
        assert_eq!(track_near_point(&tracks, &at, Point2::new(1.8, 0.1)), Ok(1));
        match track_near_point(&tracks, &at, Point2::new(5.0, 0.0)) {
            Err(
                e @ TagError::NoPersonNearPoint {
                    nearest_m: Some(d), ..
                },
            ) => {
                assert!((d - 3.0).abs() < 1e-9);
                assert!(e.to_string().contains("nearest is 3.00 m away"), "{e}");
            }
            other => panic!("{other:?}"),
        }
        assert!(matches!(
            track_near_point(&[], &[], Point2::new(0.0, 0.0)),
            Err(TagError::NoPersonNearPoint {
                nearest_m: None,
                ..
            })
        ));
        assert_eq!(
            track_near_point(&tracks, &at, Point2::new(f64::INFINITY, 0.0)),
            Err(TagError::NonFinitePoint)
        );
    }
}
