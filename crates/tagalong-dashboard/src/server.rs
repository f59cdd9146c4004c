//! The server: one accept thread, one thread per connection (a dashboard has a handful of
//! clients on loopback), the latest snapshot kept as JSON text and handed to every
//! WebSocket client (a slow client skips to the newest, it never queues), and operator
//! commands forwarded to the loop that owns the stack with a channel back for the answer.
//! Each POST is its own connection and thread, so a stop goes through however far behind
//! the stream is.

use crate::command::{Command, Pending, Reply, TagRequest};
use crate::http::{read_request, Request, RequestError, Response};
use crate::snapshot::{Scene, Snapshot};
use crate::ws;
use std::io::{self, Write};
use std::net::{Shutdown, SocketAddr, TcpListener, TcpStream, ToSocketAddrs};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{mpsc, Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// The default address: loopback only.
pub const DEFAULT_ADDR: &str = "127.0.0.1:8787";

/// The page, built into the binary (nothing is fetched at run time).
const INDEX_HTML: &str = include_str!("../assets/index.html");

/// Most connections served at once; more get 503 (a browser holds two or three).
const MAX_CONNECTIONS: usize = 64;
/// How long a request waits for the loop's answer to a command, s.
const COMMAND_TIMEOUT: Duration = Duration::from_secs(5);
/// Read/write timeout of a connection (a WebSocket client that stops reading is dropped).
const IO_TIMEOUT: Duration = Duration::from_secs(5);

/// Where and how to serve.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DashboardConfig {
    /// `host:port`; default [`DEFAULT_ADDR`]. Port 0 picks a free port.
    pub addr: String,
    /// When set, every request (page, API, WebSocket) must carry it: `Authorization: Bearer
    /// T` or `?token=T`. Required for an address that is not loopback.
    pub token: Option<String>,
}

impl Default for DashboardConfig {
    fn default() -> Self {
        Self {
            addr: DEFAULT_ADDR.into(),
            token: None,
        }
    }
}

/// Why the server did not start.
#[derive(Debug, thiserror::Error)]
pub enum DashboardError {
    #[error("dashboard address {addr:?}: {why}")]
    BadAddress { addr: String, why: String },
    #[error(
        "refusing to serve the dashboard on {0}, which is not a loopback address, without a \
         token: anyone who can reach it could steer the robot. Pass --token T (or set \
         TAGALONG_TOKEN), or bind 127.0.0.1"
    )]
    NonLoopbackWithoutToken(SocketAddr),
    #[error("the dashboard token is empty")]
    EmptyToken,
    #[error("cannot listen on {addr}: {source}")]
    Bind { addr: SocketAddr, source: io::Error },
}

/// What the stream has sent (for the CPU/bandwidth measurements).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct StreamStats {
    /// Snapshots published by the loop.
    pub published: u64,
    /// WebSocket messages sent to all clients.
    pub ws_messages: u64,
    pub ws_bytes: u64,
    /// WebSocket clients connected now.
    pub ws_clients: u64,
    /// Camera frames encoded for `GET /api/camera/image`, and the time spent encoding, ns.
    pub image_encodes: u64,
    pub image_encode_ns: u64,
}

#[derive(Default)]
struct Published {
    seq: u64,
    state: Option<Arc<str>>,
    scene: Option<Arc<str>>,
}

/// A camera frame for the page: 8-bit RGB rows, `width × height × 3` bytes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RawFrame {
    pub width: u32,
    pub height: u32,
    pub rgb: Vec<u8>,
}

/// A frame encoded for a browser (JPEG, PNG, …).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EncodedImage {
    pub content_type: &'static str,
    pub bytes: Vec<u8>,
}

/// Encodes a frame; supplied by the adapter (this crate links no image codec).
pub type ImageEncoder = dyn Fn(&RawFrame) -> Result<EncodedImage, String> + Send + Sync;

/// At most one encode per this interval: requests in between get the last encoded frame
/// (a page polling fast, or several pages, cannot make the server encode at their rate).
const MIN_ENCODE_INTERVAL: Duration = Duration::from_millis(100);

/// The newest camera frame and its encoding, made only when a page asks for it.
#[derive(Default)]
struct CameraImage {
    encoder: Option<Arc<ImageEncoder>>,
    /// The newest frame and its number.
    frame: Option<(u64, Arc<RawFrame>)>,
    /// The last encoding: of which frame, when it was made.
    encoded: Option<(u64, Instant, Arc<EncodedImage>)>,
    encodes: u64,
    encode_ns: u64,
}

struct Shared {
    token: Option<String>,
    published: Mutex<Published>,
    changed: Condvar,
    commands: mpsc::Sender<Pending>,
    shutdown: AtomicBool,
    connections: AtomicUsize,
    ws_messages: AtomicU64,
    ws_bytes: AtomicU64,
    ws_clients: AtomicU64,
    camera: Mutex<CameraImage>,
}

/// A running dashboard server. Dropping it stops accepting connections.
pub struct Dashboard {
    shared: Arc<Shared>,
    commands: mpsc::Receiver<Pending>,
    local_addr: SocketAddr,
    accept: Option<JoinHandle<()>>,
}

impl Dashboard {
    /// Bind and start serving. A non-loopback address without a token is refused.
    pub fn start(cfg: &DashboardConfig) -> Result<Self, DashboardError> {
        let addr = cfg
            .addr
            .to_socket_addrs()
            .map_err(|e| DashboardError::BadAddress {
                addr: cfg.addr.clone(),
                why: e.to_string(),
            })?
            .next()
            .ok_or_else(|| DashboardError::BadAddress {
                addr: cfg.addr.clone(),
                why: "resolves to no address".into(),
            })?;
        if cfg.token.as_deref() == Some("") {
            return Err(DashboardError::EmptyToken);
        }
        if !addr.ip().is_loopback() && cfg.token.is_none() {
            return Err(DashboardError::NonLoopbackWithoutToken(addr));
        }
        let listener =
            TcpListener::bind(addr).map_err(|source| DashboardError::Bind { addr, source })?;
        let local_addr = listener
            .local_addr()
            .map_err(|source| DashboardError::Bind { addr, source })?;
        let (tx, rx) = mpsc::channel();
        let shared = Arc::new(Shared {
            token: cfg.token.clone(),
            published: Mutex::new(Published::default()),
            changed: Condvar::new(),
            commands: tx,
            shutdown: AtomicBool::new(false),
            connections: AtomicUsize::new(0),
            ws_messages: AtomicU64::new(0),
            ws_bytes: AtomicU64::new(0),
            ws_clients: AtomicU64::new(0),
            camera: Mutex::new(CameraImage::default()),
        });
        let s = shared.clone();
        let accept = std::thread::Builder::new()
            .name("dashboard-accept".into())
            .spawn(move || accept_loop(listener, s))
            .map_err(|source| DashboardError::Bind { addr, source })?;
        Ok(Self {
            shared,
            commands: rx,
            local_addr,
            accept: Some(accept),
        })
    }

    pub fn local_addr(&self) -> SocketAddr {
        self.local_addr
    }

    /// The page's address (with the token, when there is one).
    pub fn url(&self) -> String {
        match &self.shared.token {
            Some(t) => format!("http://{}/?token={}", self.local_addr, percent_encode(t)),
            None => format!("http://{}/", self.local_addr),
        }
    }

    /// Set the map (`GET /api/map`).
    pub fn set_scene(&self, scene: &Scene) {
        let json: Arc<str> = serde_json::to_string(scene).unwrap_or_default().into();
        self.shared.lock().scene = Some(json);
    }

    /// Publish a tick: `/api/state` answers it and every WebSocket client gets it.
    pub fn publish(&self, snapshot: &Snapshot) {
        // Serialising plain data with finite-or-null floats cannot fail.
        let json: Arc<str> = serde_json::to_string(snapshot).unwrap_or_default().into();
        let mut p = self.shared.lock();
        p.seq += 1;
        p.state = Some(json);
        drop(p);
        self.shared.changed.notify_all();
    }

    /// The next operator command, if one is waiting.
    pub fn try_command(&self) -> Option<Pending> {
        self.commands.try_recv().ok()
    }

    /// Wait up to `timeout` for the next operator command.
    pub fn wait_command(&self, timeout: Duration) -> Option<Pending> {
        self.commands.recv_timeout(timeout).ok()
    }

    /// The codec for `GET /api/camera/image` (without one, it answers 404).
    pub fn set_image_encoder(&self, encoder: Arc<ImageEncoder>) {
        self.shared.camera().encoder = Some(encoder);
    }

    /// The newest camera frame. Nothing is encoded here: `GET /api/camera/image` encodes it
    /// when a page asks (at most once per frame and per 100 ms). Returns the URL to put in
    /// the snapshot's `camera.image_url` (it changes with each frame, so the page reloads).
    pub fn publish_frame(&self, frame: RawFrame) -> String {
        let mut c = self.shared.camera();
        let seq = c.frame.as_ref().map_or(0, |(s, _)| s + 1);
        c.frame = Some((seq, Arc::new(frame)));
        format!("/api/camera/image?frame={seq}")
    }

    pub fn stats(&self) -> StreamStats {
        let (image_encodes, image_encode_ns) = {
            let c = self.shared.camera();
            (c.encodes, c.encode_ns)
        };
        StreamStats {
            image_encodes,
            image_encode_ns,
            published: self.shared.lock().seq,
            ws_messages: self.shared.ws_messages.load(Ordering::Relaxed),
            ws_bytes: self.shared.ws_bytes.load(Ordering::Relaxed),
            ws_clients: self.shared.ws_clients.load(Ordering::Relaxed),
        }
    }
}

impl Drop for Dashboard {
    fn drop(&mut self) {
        self.shared.shutdown.store(true, Ordering::SeqCst);
        self.shared.changed.notify_all();
        // Wake the accept thread.
        let _ = TcpStream::connect_timeout(&self.local_addr, Duration::from_millis(200));
        if let Some(h) = self.accept.take() {
            let _ = h.join();
        }
    }
}

impl Shared {
    fn camera(&self) -> std::sync::MutexGuard<'_, CameraImage> {
        self.camera.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// `GET /api/camera/image`: the newest frame, encoded now unless the last encoding is of
    /// it or younger than [`MIN_ENCODE_INTERVAL`]. The encoding runs on the asking
    /// connection's thread, outside the lock.
    fn camera_image(&self) -> Response {
        let (encoder, seq, frame) = {
            let c = self.camera();
            let Some((seq, frame)) = c.frame.clone() else {
                return Response::error(404, "no camera image yet (no frame has arrived, or this run has only simulated boxes)");
            };
            let Some(encoder) = c.encoder.clone() else {
                return Response::error(404, "this dashboard's owner encodes no camera images");
            };
            if let Some((done, at, img)) = &c.encoded {
                if *done == seq || at.elapsed() < MIN_ENCODE_INTERVAL {
                    return image_response(img);
                }
            }
            (encoder, seq, frame)
        };
        let t0 = Instant::now();
        let encoded = encoder(&frame);
        let took = t0.elapsed();
        match encoded {
            Ok(img) => {
                let img = Arc::new(img);
                let mut c = self.camera();
                c.encodes += 1;
                c.encode_ns += took.as_nanos() as u64;
                if c.encoded.as_ref().is_none_or(|(done, _, _)| *done <= seq) {
                    c.encoded = Some((seq, Instant::now(), img.clone()));
                }
                image_response(&img)
            }
            Err(why) => Response::error(500, &format!("encoding the camera frame: {why}")),
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Published> {
        // A panicked holder leaves plain data behind: keep serving it.
        self.published.lock().unwrap_or_else(|e| e.into_inner())
    }
}

fn image_response(img: &EncodedImage) -> Response {
    Response::new(200, img.content_type, img.bytes.clone()).with_header("Cache-Control", "no-store")
}

fn percent_encode(s: &str) -> String {
    s.bytes()
        .map(|b| match b {
            b'A'..=b'Z' | b'a'..=b'z' | b'0'..=b'9' | b'-' | b'_' | b'.' | b'~' => {
                char::from(b).to_string()
            }
            _ => format!("%{b:02X}"),
        })
        .collect()
}

fn accept_loop(listener: TcpListener, shared: Arc<Shared>) {
    for stream in listener.incoming() {
        if shared.shutdown.load(Ordering::SeqCst) {
            break;
        }
        let Ok(stream) = stream else { continue };
        if shared.connections.fetch_add(1, Ordering::SeqCst) >= MAX_CONNECTIONS {
            shared.connections.fetch_sub(1, Ordering::SeqCst);
            let _ = Response::error(503, "too many connections").write_to(&mut &stream);
            continue;
        }
        let s = shared.clone();
        let spawned = std::thread::Builder::new()
            .name("dashboard-conn".into())
            .spawn(move || {
                handle(stream, &s);
                s.connections.fetch_sub(1, Ordering::SeqCst);
            });
        if spawned.is_err() {
            shared.connections.fetch_sub(1, Ordering::SeqCst);
        }
    }
}

/// Constant-time comparison (the token must not leak through timing).
fn same(a: &str, b: &str) -> bool {
    a.len() == b.len()
        && a.bytes()
            .zip(b.bytes())
            .fold(0u8, |acc, (x, y)| acc | (x ^ y))
            == 0
}

fn authorised(shared: &Shared, req: &Request) -> bool {
    let Some(token) = &shared.token else {
        return true;
    };
    let bearer = req
        .header("authorization")
        .and_then(|h| h.strip_prefix("Bearer "))
        .is_some_and(|t| same(t.trim(), token));
    bearer || req.query_param("token").is_some_and(|t| same(&t, token))
}

/// A browser's cross-site request names another origin: refused, so that a web page the
/// operator visits cannot post to a dashboard on loopback.
fn cross_site(req: &Request) -> bool {
    match (req.header("origin"), req.header("host")) {
        (Some(origin), Some(host)) => {
            origin != format!("http://{host}") && origin != format!("https://{host}")
        }
        (Some(_), None) => true,
        _ => false,
    }
}

fn handle(stream: TcpStream, shared: &Shared) {
    let _ = stream.set_read_timeout(Some(IO_TIMEOUT));
    let _ = stream.set_write_timeout(Some(IO_TIMEOUT));
    let _ = stream.set_nodelay(true);
    let req = match read_request(&stream) {
        Ok(r) => r,
        Err(RequestError::Closed) => return,
        Err(RequestError::HeadTooLarge | RequestError::BodyTooLarge) => {
            let _ = Response::error(413, "request too large").write_to(&mut &stream);
            return;
        }
        Err(e) => {
            let _ = Response::error(400, &e.to_string()).write_to(&mut &stream);
            return;
        }
    };
    if !authorised(shared, &req) {
        let r = Response::error(
            401,
            "this dashboard needs its token: Authorization: Bearer T, or ?token=T",
        )
        .with_header("WWW-Authenticate", "Bearer");
        let _ = r.write_to(&mut &stream);
        return;
    }
    if cross_site(&req) {
        let _ = Response::error(403, "cross-origin request refused").write_to(&mut &stream);
        return;
    }
    if req.path == "/ws" && req.method == "GET" {
        websocket(stream, &req, shared);
        return;
    }
    let resp = route(&req, shared);
    let _ = resp.write_to(&mut &stream);
}

fn route(req: &Request, shared: &Shared) -> Response {
    let get = req.method == "GET";
    let post = req.method == "POST";
    match req.path.as_str() {
        "/" | "/index.html" if get => {
            Response::new(200, "text/html; charset=utf-8", INDEX_HTML.as_bytes())
        }
        "/api/state" if get => match shared.lock().state.clone() {
            Some(s) => Response::json(200, s.as_bytes()),
            None => Response::error(503, "no tick published yet"),
        },
        "/api/map" if get => match shared.lock().scene.clone() {
            Some(s) => Response::json(200, s.as_bytes()),
            None => Response::error(503, "no map yet"),
        },
        "/api/camera/image" if get => shared.camera_image(),
        "/api/tag" if post => match TagRequest::parse(&req.body) {
            Ok(t) => command(shared, Command::Tag(t)),
            Err(why) => Response::error(400, &why),
        },
        "/api/stop" if post => command(shared, Command::Stop),
        "/api/resume" if post => command(shared, Command::Resume),
        "/api/sim/pause" if post => command(shared, Command::Pause),
        "/api/sim/play" if post => command(shared, Command::Play),
        "/api/sim/step" if post => command(shared, Command::Step),
        "/api/sim/rate" if post => {
            #[derive(serde::Deserialize)]
            #[serde(deny_unknown_fields)]
            struct Rate {
                rate: f64,
            }
            match serde_json::from_slice::<Rate>(&req.body) {
                Ok(r) if r.rate.is_finite() && r.rate > 0.0 && r.rate <= 100.0 => {
                    command(shared, Command::Rate(r.rate))
                }
                Ok(_) => Response::error(400, "rate must be in (0, 100]"),
                Err(e) => Response::error(400, &format!("{e}; expected {{\"rate\": x}}")),
            }
        }
        "/" | "/index.html" | "/api/state" | "/api/map" | "/api/camera/image" | "/api/tag"
        | "/api/stop" | "/api/resume" | "/api/sim/pause" | "/api/sim/play" | "/api/sim/step"
        | "/api/sim/rate" | "/ws" => Response::error(405, "method not allowed"),
        _ => Response::error(404, "not found"),
    }
}

/// Forward a command to the loop and wait for its answer: 200 when done, 422 when refused
/// (a tag that tagged nobody, with why), 503 when the loop does not answer.
fn command(shared: &Shared, c: Command) -> Response {
    let (pending, rx) = Pending::new(c);
    if shared.commands.send(pending).is_err() {
        return Response::error(503, "the dashboard's owner has stopped");
    }
    match rx.recv_timeout(COMMAND_TIMEOUT) {
        Ok(reply) => Response::json(
            if reply.ok { 200 } else { 422 },
            serde_json::to_string(&reply).unwrap_or_default(),
        ),
        Err(_) => Response::json(
            503,
            serde_json::to_string(&Reply::refused("the control loop did not answer in time"))
                .unwrap_or_default(),
        ),
    }
}

fn websocket(stream: TcpStream, req: &Request, shared: &Shared) {
    let upgrade = req
        .header("upgrade")
        .is_some_and(|u| u.eq_ignore_ascii_case("websocket"));
    let Some(key) = req.header("sec-websocket-key").filter(|_| upgrade) else {
        let _ = Response::error(400, "expected a WebSocket upgrade").write_to(&mut &stream);
        return;
    };
    let head = format!(
        "HTTP/1.1 101 Switching Protocols\r\nUpgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Accept: {}\r\n\r\n",
        ws::accept_key(key)
    );
    if (&stream).write_all(head.as_bytes()).is_err() {
        return;
    }
    let Ok(reader) = stream.try_clone() else {
        return;
    };
    let writer = Arc::new(Mutex::new(stream));
    let closed = Arc::new(AtomicBool::new(false));
    shared.ws_clients.fetch_add(1, Ordering::Relaxed);
    // The reader answers pings and closes; it never blocks the writer for long.
    let (w, c) = (writer.clone(), closed.clone());
    let _ = reader.set_read_timeout(None);
    let reader_thread = std::thread::Builder::new()
        .name("dashboard-ws-read".into())
        .spawn(move || {
            let mut r = reader;
            loop {
                match ws::read_frame(&mut r) {
                    Ok(f) if f.op == ws::Opcode::Ping => {
                        let mut s = w.lock().unwrap_or_else(|e| e.into_inner());
                        if ws::write_frame(&mut *s, ws::Opcode::Pong, &f.payload).is_err() {
                            break;
                        }
                    }
                    Ok(f) if f.op == ws::Opcode::Close => {
                        let mut s = w.lock().unwrap_or_else(|e| e.into_inner());
                        let _ = ws::write_frame(&mut *s, ws::Opcode::Close, &[]);
                        break;
                    }
                    Ok(_) => {}
                    Err(_) => break,
                }
            }
            c.store(true, Ordering::SeqCst);
        });
    let mut last = 0u64;
    loop {
        let next = {
            let mut p = shared.lock();
            while p.seq == last
                && !closed.load(Ordering::SeqCst)
                && !shared.shutdown.load(Ordering::SeqCst)
            {
                p = shared
                    .changed
                    .wait_timeout(p, Duration::from_millis(250))
                    .map(|(g, _)| g)
                    .unwrap_or_else(|e| e.into_inner().0);
            }
            if closed.load(Ordering::SeqCst) || shared.shutdown.load(Ordering::SeqCst) {
                break;
            }
            last = p.seq;
            p.state.clone()
        };
        let Some(json) = next else { continue };
        let mut s = writer.lock().unwrap_or_else(|e| e.into_inner());
        if ws::write_frame(&mut *s, ws::Opcode::Text, json.as_bytes()).is_err() {
            break;
        }
        shared.ws_messages.fetch_add(1, Ordering::Relaxed);
        shared
            .ws_bytes
            .fetch_add(json.len() as u64, Ordering::Relaxed);
    }
    closed.store(true, Ordering::SeqCst);
    if let Ok(s) = writer.lock() {
        let _ = s.shutdown(Shutdown::Both);
    }
    if let Ok(h) = reader_thread {
        let _ = h.join();
    }
    shared.ws_clients.fetch_sub(1, Ordering::Relaxed);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tokens_compare_whole() {
        assert!(same("abc", "abc"));
        assert!(!same("abc", "abd"));
        assert!(!same("abc", "ab"));
        assert!(!same("", "a"));
    }

    #[test]
    fn percent_encoding_round_trips_through_the_decoder() {
        let t = "a b&c=d/é";
        assert_eq!(
            crate::http::percent_decode(&percent_encode(t)).as_deref(),
            Some(t)
        );
    }
}
