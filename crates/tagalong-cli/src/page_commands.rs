//! The dashboard page's operator commands as the stack's inputs, and how they are answered
//! and noted on the timeline: the same words for `tagalong sim --serve` (serve_cmd) and
//! `tagalong ros --serve` (ros_serve). Each dashboard applies the input its own way (to the
//! stack, or through the node's recorded operator port).

use tagalong_dashboard::snapshot::EventKind;
use tagalong_dashboard::{Reply, Snapshot, TagRequest, Timeline};
use tagalong_runtime::{Input, InputError};

/// The stack's input for the page's tag request, and what was clicked, in words. A person's
/// track id must be one of the people the page was last shown (`shown`); else the refusal.
pub(crate) fn tag_input(
    req: TagRequest,
    shown: Option<&Snapshot>,
) -> Result<(Input, String), String> {
    Ok(match req {
        TagRequest::TrackId(id) => {
            let people = shown.map_or(&[][..], |s| &s.people[..]);
            if !people.iter().any(|p| p.id == id) {
                let ids: Vec<String> = people.iter().map(|p| p.id.to_string()).collect();
                return Err(format!(
                    "no tracked person with id {id} (tracked now: {})",
                    if ids.is_empty() {
                        "nobody".into()
                    } else {
                        ids.join(", ")
                    }
                ));
            }
            (Input::TagPerson(id), format!("person {id} on the map"))
        }
        TagRequest::ImageTrackId(id) => (Input::TagImageTrack(id), format!("image track {id}")),
        TagRequest::Pixel([u, v]) => (
            Input::TagAtPixel { u, v },
            format!("pixel ({u:.0}, {v:.0})"),
        ),
        TagRequest::Map([x, y]) => (
            Input::TagAtMap { x, y },
            format!("map point ({x:.2}, {y:.2})"),
        ),
    })
}

/// Why the stack refused the tag input made from a click on `what`.
pub(crate) fn tag_failure(e: &InputError, what: &str) -> String {
    match e {
        InputError::Tag(e) => format!("tagged nobody: {e} (clicked {what})"),
        e => format!("tagged nobody: {e}"),
    }
}

/// A tag that took, at `t` (s): the page's answer names the target (`target`, the person
/// now carrying it) and the timeline says tagged, or re-tagged when it moved the tag.
pub(crate) fn tagged(
    timeline: &mut Timeline,
    t: f64,
    retagged: bool,
    target: Option<u64>,
    what: &str,
) -> Reply {
    let who = target.map_or("the target".to_string(), |id| format!("person {id}"));
    let (kind, verb) = match retagged {
        true => (EventKind::Retagged, "re-tagged"),
        false => (EventKind::Tagged, "tagged"),
    };
    let msg = format!("{verb} {who} (clicked {what})");
    timeline.note(t, kind, msg.clone());
    Reply {
        track_id: target,
        ..Reply::ok(msg)
    }
}

/// A tag that did not take, at `t` (s): noted and refused with `why`.
pub(crate) fn tag_refused(timeline: &mut Timeline, t: f64, why: String) -> Reply {
    timeline.note(t, EventKind::TagFailed, why.clone());
    Reply::refused(why)
}

/// The operator's stop, applied at `t` (s).
pub(crate) fn stopped(timeline: &mut Timeline, t: f64) -> Reply {
    timeline.note(
        t,
        EventKind::Operator,
        "stop pressed: the supervisor sends zero",
    );
    Reply::ok("stopped: the safety supervisor sends zero until resumed")
}

/// The operator's resume, applied at `t` (s).
pub(crate) fn resumed(timeline: &mut Timeline, t: f64) -> Reply {
    timeline.note(t, EventKind::Operator, "resume pressed");
    Reply::ok("resumed: the planner's command goes through the supervisor again")
}
