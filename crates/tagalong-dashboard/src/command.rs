//! What the operator asks for through the page or the API, and the answer the loop gives.
//! The dashboard only parses and forwards: the adapter that owns the stack (the simulator's
//! closed loop, a ROS 2 node) turns each [`Command`] into `tagalong_runtime::Input`s and
//! answers with a [`Reply`].

use serde::{Deserialize, Serialize};
use std::sync::mpsc;

/// Who to tag. JSON: `{"track_id": N}`, `{"image_track_id": N}`, `{"pixel": [u, v]}`
/// or `{"map": [x, y]}`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum TagRequest {
    /// A tracked person's id, as in `people[].id` of the state (LiDAR person track).
    TrackId(u64),
    /// A camera image track's id, as in `camera.tracks[].id`.
    ImageTrackId(u64),
    /// A pixel (u, v) of the camera image: the smallest confirmed box containing it.
    Pixel([f64; 2]),
    /// A map point (x, y), m: the tracked person nearest it.
    Map([f64; 2]),
}

impl TagRequest {
    /// Parse a request body; the error says what was wrong, for the 400 answer.
    pub fn parse(body: &[u8]) -> Result<Self, String> {
        let r: TagRequest = serde_json::from_slice(body).map_err(|e| {
            format!(
                "{e}; expected {{\"track_id\": N}}, {{\"image_track_id\": N}}, {{\"pixel\": [u, v]}} or {{\"map\": [x, y]}}"
            )
        })?;
        match r {
            TagRequest::Pixel(p) | TagRequest::Map(p) if !p.iter().all(|c| c.is_finite()) => {
                Err("coordinates must be finite numbers".into())
            }
            r => Ok(r),
        }
    }
}

/// One operator command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Command {
    Tag(TagRequest),
    /// Zero the command through the safety supervisor until [`Command::Resume`].
    Stop,
    Resume,
    /// Simulator only: hold simulated time.
    Pause,
    /// Simulator only: run on after a pause.
    Play,
    /// Simulator only: run one control tick, then hold.
    Step,
    /// Simulator only: simulated seconds per wall second (> 0).
    Rate(f64),
}

/// The loop's answer to a command.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Reply {
    pub ok: bool,
    /// What happened, or why nothing did (shown on the page).
    pub message: String,
    /// For a tag: the person now tagged (`people[].id`), when known.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub track_id: Option<u64>,
}

impl Reply {
    pub fn ok(message: impl Into<String>) -> Self {
        Self {
            ok: true,
            message: message.into(),
            track_id: None,
        }
    }

    pub fn refused(message: impl Into<String>) -> Self {
        Self {
            ok: false,
            message: message.into(),
            track_id: None,
        }
    }
}

/// A command waiting for the loop, with the way back to the request that sent it.
#[derive(Debug)]
pub struct Pending {
    pub command: Command,
    reply: mpsc::Sender<Reply>,
}

impl Pending {
    pub(crate) fn new(command: Command) -> (Self, mpsc::Receiver<Reply>) {
        let (tx, rx) = mpsc::channel();
        (Self { command, reply: tx }, rx)
    }

    /// Answer the request (a request that already gave up waiting is not an error).
    pub fn answer(self, reply: Reply) {
        let _ = self.reply.send(reply);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tag_requests_parse_in_each_form_and_bad_ones_say_why() {
        assert_eq!(
            TagRequest::parse(br#"{"track_id": 7}"#),
            Ok(TagRequest::TrackId(7))
        );
        assert_eq!(
            TagRequest::parse(br#"{"pixel": [320.5, 200]}"#),
            Ok(TagRequest::Pixel([320.5, 200.0]))
        );
        assert_eq!(
            TagRequest::parse(br#"{"map": [1, -2.5]}"#),
            Ok(TagRequest::Map([1.0, -2.5]))
        );
        assert_eq!(
            TagRequest::parse(br#"{"image_track_id": 3}"#),
            Ok(TagRequest::ImageTrackId(3))
        );
        for bad in [
            &br#"{"track_id": -1}"#[..],
            br#"{"pixel": [1]}"#,
            br#"{"map": [1, 2], "x": 1}"#,
            br#"{}"#,
            b"not json",
            br#"{"map": [1e999, 0]}"#,
        ] {
            let e = TagRequest::parse(bad).unwrap_err();
            assert!(!e.is_empty(), "{}", String::from_utf8_lossy(bad));
        }
    }
}
