//! Tagging (paper §III-A-2): the operator picks the person to follow, by image-track id or by
//! clicking a pixel (the smallest box containing it, so a click on a person in front of
//! another picks the nearer, smaller-looking one only when it is inside). A click whose
//! tightest box is a track not confirmed yet is refused rather than handed to a bigger box
//! around it: that box is somebody else (a person just come back into view is still
//! tentative for a few frames). The simulator's scenarios tag through the same calls.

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
}

/// Check that `id` names a confirmed track.
pub fn check_tag(tracks: &[ImageTrackView], id: u64) -> Result<(), TagError> {
    match tracks.iter().find(|t| t.id == id) {
        None => Err(TagError::UnknownTrack(id)),
        Some(t) if !t.confirmed => Err(TagError::NotConfirmed(id)),
        Some(_) => Ok(()),
    }
}

/// The track with the smallest box containing `(u, v)` (confirmed tracks, and tentative ones
/// seen in the latest frame); ties go to the lower id. `NotConfirmed` when that box is
/// tentative: the click is on someone the image tracker has not confirmed yet, and the
/// confirmed box around it belongs to another person.
pub fn track_at_pixel(tracks: &[ImageTrackView], u: f64, v: f64) -> Result<u64, TagError> {
    if !(u.is_finite() && v.is_finite()) {
        return Err(TagError::NonFinitePixel);
    }
    let tightest = tracks
        .iter()
        .filter(|t| (t.confirmed || t.time_since_update == 0) && t.bbox.is_finite())
        .filter(|t| t.bbox.contains(u, v))
        .min_by(|a, b| {
            a.bbox
                .area()
                .total_cmp(&b.bbox.area())
                .then(a.id.cmp(&b.id))
        })
        .ok_or(TagError::NoTrackAtPixel { u, v })?;
    if tightest.confirmed {
        Ok(tightest.id)
    } else {
        Err(TagError::NotConfirmed(tightest.id))
    }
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
    fn pixel_picks_the_smallest_box_containing_it_and_refuses_a_tentative_one() {
        let tracks = [
            view(1, PixelBox::new(0.0, 0.0, 400.0, 700.0), true),
            view(2, PixelBox::new(100.0, 100.0, 200.0, 400.0), true),
            view(3, PixelBox::new(120.0, 120.0, 160.0, 200.0), false),
        ];
        assert_eq!(track_at_pixel(&tracks, 150.0, 300.0), Ok(2));
        assert_eq!(track_at_pixel(&tracks, 350.0, 600.0), Ok(1));
        // The click is on track 3, still tentative: not given to track 2 around it.
        assert_eq!(
            track_at_pixel(&tracks, 150.0, 150.0),
            Err(TagError::NotConfirmed(3))
        );
        // A tentative track not seen in the latest frame is no box to click on.
        let mut stale = tracks;
        stale[2].time_since_update = 2;
        assert_eq!(track_at_pixel(&stale, 150.0, 150.0), Ok(2));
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
}
