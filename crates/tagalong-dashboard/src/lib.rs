//! # tagalong-dashboard
//!
//! The operator's live view, served by the binary itself: a small HTTP/1.1 + WebSocket
//! server over `std::net` with the page built in (no build step, nothing fetched at run
//! time). It knows nothing of the simulator or of ROS: an adapter that owns the stack
//! publishes a [`Snapshot`] per tick (built from the runtime's `TickRecord`) and the
//! [`Scene`] once, and takes the operator's [`Command`]s back (tag by track id, pixel or map
//! point; stop and resume; the simulator's pause, step and rate), answering each with a
//! [`Reply`].
//!
//! API (docs/dashboard.md): `GET /` the page, `GET /api/state`, `GET /api/map`,
//! `POST /api/tag` (`{"track_id": N}`, `{"image_track_id": N}`, `{"pixel": [u, v]}`,
//! `{"map": [x, y]}`), `POST /api/stop`, `POST /api/resume`, `POST /api/sim/{pause,play,step}`,
//! `POST /api/sim/rate` (`{"rate": x}`), `GET /ws` (one JSON snapshot per message),
//! `GET /api/camera/image` (the newest camera frame, encoded when asked, by the adapter's
//! codec; 404 without frames).
//! Loopback by default; with a token every request must carry it (`Authorization: Bearer T`
//! or `?token=T`) or gets 401, and a non-loopback address without one is refused at start.

pub mod command;
pub mod http;
pub mod server;
pub mod snapshot;
/// Test client: one HTTP request over loopback and its whole answer.
#[doc(hidden)]
pub mod test_client;
pub mod ws;

pub use command::{Command, Pending, Reply, TagRequest};
pub use server::{
    Dashboard, DashboardConfig, DashboardError, EncodedImage, ImageEncoder, RawFrame, StreamStats,
    DEFAULT_ADDR,
};
pub use snapshot::{
    CameraView, Event, EventKind, Scene, SimView, Snapshot, SnapshotOptions, Timeline,
};
