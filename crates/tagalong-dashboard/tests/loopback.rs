//! The dashboard over real loopback sockets: the API answers what was published, commands
//! reach the loop and its answer comes back, the token rules hold for every route and the
//! WebSocket, a non-loopback address without a token is refused, the stream sends the
//! newest snapshot, and a stop is answered while a WebSocket client lags.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::time::Duration;
use tagalong_dashboard::command::{Command, Reply, TagRequest};
use tagalong_dashboard::snapshot::{PersonView, PlanView, PoseView, SafetyView, TargetView};
use tagalong_dashboard::test_client::request;
use tagalong_dashboard::ws;
use tagalong_dashboard::{Dashboard, DashboardConfig, DashboardError, Snapshot};

fn start(token: Option<&str>) -> Dashboard {
    Dashboard::start(&DashboardConfig {
        addr: "127.0.0.1:0".into(),
        token: token.map(str::to_string),
    })
    .expect("start")
}

fn snapshot(t: f64, people: &[(u64, f64, f64)], target: Option<u64>) -> Snapshot {
    Snapshot {
        t,
        robot: PoseView {
            x: 1.0,
            y: 2.0,
            theta: 0.5,
        },
        command: [0.0, 0.0],
        safety: SafetyView {
            state: "ok".into(),
            detail: None,
        },
        target: TargetView {
            track_id: target,
            image_track_id: None,
            state: if target.is_some() {
                "tracking"
            } else {
                "untagged"
            }
            .into(),
            x: None,
            y: None,
        },
        people: people
            .iter()
            .map(|&(id, x, y)| PersonView {
                id,
                x,
                y,
                heading: 0.0,
                speed: 0.0,
                measured: true,
                is_target: Some(id) == target,
            })
            .collect(),
        prediction: None,
        plan: PlanView {
            outcome: "holding".into(),
            chosen: None,
            sampled: Vec::new(),
            sampled_total: 0,
            rejections: Vec::new(),
        },
        camera: None,
        events: Vec::new(),
        sim: None,
    }
}

fn json(s: &str) -> serde_json::Value {
    serde_json::from_str(s).unwrap_or_else(|e| panic!("{e}: {s}"))
}

/// Run `client` on a thread while this thread plays the loop, answering each command with
/// `answer`; returns the commands seen.
fn with_loop<T: Send + 'static>(
    d: &Dashboard,
    client: impl FnOnce() -> T + Send + 'static,
    answer: impl Fn(&Command) -> Reply,
) -> (T, Vec<Command>) {
    let h = std::thread::spawn(client);
    let mut seen = Vec::new();
    while !h.is_finished() {
        if let Some(p) = d.wait_command(Duration::from_millis(20)) {
            seen.push(p.command);
            let r = answer(&p.command);
            p.answer(r);
        }
    }
    (h.join().expect("client"), seen)
}

#[test]
fn the_api_serves_the_published_state_and_commands_reach_the_loop_and_back() {
    let d = start(None);
    let addr = d.local_addr();
    assert_eq!(request(addr, "GET", "/api/state", &[], "").0, 503);
    d.publish(&snapshot(1.5, &[(3, 4.0, 5.0), (8, -1.0, 2.0)], None));
    let (code, body) = request(addr, "GET", "/api/state", &[], "");
    assert_eq!(code, 200);
    let v = json(&body);
    assert_eq!(v["t"], 1.5);
    assert_eq!(v["target"]["track_id"], serde_json::Value::Null);
    assert_eq!(v["target"]["state"], "untagged");
    assert_eq!(v["people"][0]["id"], 3);
    assert_eq!(v["people"][1]["x"], -1.0);
    assert_eq!(v["robot"]["theta"], 0.5);
    assert_eq!(v["safety"]["state"], "ok");
    let (page, _) = request(addr, "GET", "/", &[], "");
    assert_eq!(page, 200);

    let ((tag, refused, stop, resume, rate), seen) = with_loop(
        &d,
        move || {
            (
                request(addr, "POST", "/api/tag", &[], r#"{"track_id": 3}"#),
                request(addr, "POST", "/api/tag", &[], r#"{"pixel": [10, 20]}"#),
                request(addr, "POST", "/api/stop", &[], ""),
                request(addr, "POST", "/api/resume", &[], ""),
                request(addr, "POST", "/api/sim/rate", &[], r#"{"rate": 2}"#),
            )
        },
        |c| match c {
            Command::Tag(TagRequest::TrackId(id)) => Reply {
                track_id: Some(*id),
                ..Reply::ok("tagged")
            },
            Command::Tag(_) => Reply::refused("no confirmed box contains pixel (10, 20)"),
            _ => Reply::ok("done"),
        },
    );
    assert_eq!(
        seen,
        vec![
            Command::Tag(TagRequest::TrackId(3)),
            Command::Tag(TagRequest::Pixel([10.0, 20.0])),
            Command::Stop,
            Command::Resume,
            Command::Rate(2.0),
        ]
    );
    assert_eq!(tag.0, 200);
    assert_eq!(json(&tag.1)["track_id"], 3);
    assert_eq!(refused.0, 422, "a tag that tagged nobody says so");
    assert!(json(&refused.1)["message"]
        .as_str()
        .unwrap()
        .contains("no confirmed box"));
    assert_eq!((stop.0, resume.0, rate.0), (200, 200, 200));
}

#[test]
fn bad_requests_get_clear_errors_and_never_reach_the_loop() {
    let d = start(None);
    let addr = d.local_addr();
    let (code, body) = request(addr, "POST", "/api/tag", &[], r#"{"track": 1}"#);
    assert_eq!(code, 400);
    assert!(body.contains("track_id"), "{body}");
    assert_eq!(
        request(addr, "POST", "/api/tag", &[], r#"{"map": [1]}"#).0,
        400
    );
    assert_eq!(
        request(addr, "POST", "/api/sim/rate", &[], r#"{"rate": -1}"#).0,
        400
    );
    assert_eq!(request(addr, "GET", "/api/stop", &[], "").0, 405);
    assert_eq!(request(addr, "GET", "/nope", &[], "").0, 404);
    // A page on another site posting to the dashboard is refused.
    let evil = [("Origin", "http://evil.example")];
    assert_eq!(request(addr, "POST", "/api/stop", &evil, "").0, 403);
    let mut raw = TcpStream::connect(addr).unwrap();
    raw.write_all(b"NONSENSE\r\n\r\n").unwrap();
    let mut out = String::new();
    raw.read_to_string(&mut out).unwrap();
    assert!(out.starts_with("HTTP/1.1 400"), "{out}");
    assert!(d.try_command().is_none(), "nothing reached the loop");
}

#[test]
fn with_a_token_every_route_and_the_websocket_need_it() {
    let d = start(Some("s3cret"));
    let addr = d.local_addr();
    d.publish(&snapshot(1.0, &[], None));
    for (method, path) in [
        ("GET", "/"),
        ("GET", "/api/state"),
        ("GET", "/api/map"),
        ("POST", "/api/stop"),
        ("POST", "/api/resume"),
        ("POST", "/api/tag"),
        ("GET", "/ws"),
    ] {
        assert_eq!(
            request(addr, method, path, &[], "").0,
            401,
            "{method} {path}"
        );
        let wrong = [("Authorization", "Bearer s3cres")];
        assert_eq!(
            request(addr, method, path, &wrong, "").0,
            401,
            "{method} {path}"
        );
        let q = format!("{path}?token=nope");
        assert_eq!(request(addr, method, &q, &[], "").0, 401, "{method} {q}");
    }
    assert!(
        d.try_command().is_none(),
        "no unauthorised command reached the loop"
    );
    let bearer = [("Authorization", "Bearer s3cret")];
    assert_eq!(request(addr, "GET", "/api/state", &bearer, "").0, 200);
    assert_eq!(request(addr, "GET", "/?token=s3cret", &[], "").0, 200);
    assert_eq!(
        request(addr, "GET", "/api/state?token=s3cret", &[], "").0,
        200
    );
    let (r, seen) = with_loop(
        &d,
        move || {
            request(
                addr,
                "POST",
                "/api/stop",
                &[("Authorization", "Bearer s3cret")],
                "",
            )
        },
        |_| Reply::ok("stopped"),
    );
    assert_eq!((r.0, seen), (200, vec![Command::Stop]));
    let mut ws = ws_connect(addr, "/ws?token=s3cret").expect("upgrade with the token");
    assert!(read_text(&mut ws).contains("\"t\":1.0"));
    assert_eq!(d.url(), format!("http://{addr}/?token=s3cret"));
}

#[test]
fn a_non_loopback_address_without_a_token_is_refused_at_start() {
    let cfg = |addr: &str, token: Option<&str>| DashboardConfig {
        addr: addr.into(),
        token: token.map(str::to_string),
    };
    let e = Dashboard::start(&cfg("0.0.0.0:0", None))
        .err()
        .expect("refused");
    assert!(matches!(e, DashboardError::NonLoopbackWithoutToken(_)));
    assert!(e.to_string().contains("--token"), "{e}");
    assert!(matches!(
        Dashboard::start(&cfg("127.0.0.1:0", Some(""))).err(),
        Some(DashboardError::EmptyToken)
    ));
    assert!(matches!(
        Dashboard::start(&cfg("not an address", None)).err(),
        Some(DashboardError::BadAddress { .. })
    ));
    let ok = Dashboard::start(&cfg("0.0.0.0:0", Some("t"))).expect("with a token it serves");
    drop(ok);
}

/// Open a WebSocket; checks the server's accept key.
fn ws_connect(addr: SocketAddr, path: &str) -> Result<BufReader<TcpStream>, String> {
    let mut s = TcpStream::connect(addr).map_err(|e| e.to_string())?;
    s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    let key = "dGhlIHNhbXBsZSBub25jZQ==";
    write!(
        s,
        "GET {path} HTTP/1.1\r\nHost: {addr}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n\r\n"
    )
    .unwrap();
    let mut r = BufReader::new(s);
    let mut status = String::new();
    r.read_line(&mut status).unwrap();
    if !status.starts_with("HTTP/1.1 101") {
        return Err(status);
    }
    let mut accept = None;
    loop {
        let mut l = String::new();
        r.read_line(&mut l).unwrap();
        if l == "\r\n" {
            break;
        }
        if let Some(v) = l.strip_prefix("Sec-WebSocket-Accept: ") {
            accept = Some(v.trim().to_string());
        }
    }
    assert_eq!(accept.as_deref(), Some(ws::accept_key(key).as_str()));
    Ok(r)
}

/// Read one server frame (unmasked) as text.
fn read_text(r: &mut impl Read) -> String {
    let mut h = [0u8; 2];
    r.read_exact(&mut h).unwrap();
    assert_eq!(h[1] & 0x80, 0, "server frames are not masked");
    let len = match h[1] & 0x7F {
        126 => {
            let mut b = [0u8; 2];
            r.read_exact(&mut b).unwrap();
            u16::from_be_bytes(b) as usize
        }
        127 => {
            let mut b = [0u8; 8];
            r.read_exact(&mut b).unwrap();
            u64::from_be_bytes(b) as usize
        }
        n => n as usize,
    };
    let mut p = vec![0u8; len];
    r.read_exact(&mut p).unwrap();
    assert_eq!(h[0] & 0x0F, 0x1, "a text frame");
    String::from_utf8(p).unwrap()
}

fn client_frame(op: u8, payload: &[u8]) -> Vec<u8> {
    let mask = [9u8, 8, 7, 6];
    let mut v = vec![0x80 | op, 0x80 | payload.len() as u8];
    v.extend_from_slice(&mask);
    v.extend(payload.iter().enumerate().map(|(i, b)| b ^ mask[i % 4]));
    v
}

#[test]
fn the_websocket_streams_each_snapshot_and_a_lagging_client_skips_to_the_newest() {
    let d = start(None);
    let addr = d.local_addr();
    d.publish(&snapshot(0.1, &[(1, 0.0, 0.0)], None));
    let mut ws = ws_connect(addr, "/ws").expect("upgrade");
    let first = json(&read_text(&mut ws));
    assert_eq!(first["t"], 0.1, "the current state comes at once");
    d.publish(&snapshot(0.2, &[(1, 0.0, 0.0)], Some(1)));
    let second = json(&read_text(&mut ws));
    assert_eq!(
        (second["t"].clone(), second["target"]["track_id"].clone()),
        (0.2.into(), 1.into())
    );
    // Many ticks while the client does not read: it gets the newest, not a queue of all.
    for k in 0..200 {
        d.publish(&snapshot(1.0 + k as f64, &[], None));
    }
    let mut got = Vec::new();
    loop {
        let v = json(&read_text(&mut ws));
        got.push(v["t"].as_f64().unwrap());
        if v["t"] == 200.0 {
            break;
        }
    }
    assert!(got.windows(2).all(|w| w[0] < w[1]), "in order: {got:?}");
    assert!(
        got.len() < 200,
        "skipped to the newest ({} frames)",
        got.len()
    );
    // Ping is answered with pong; close with close.
    ws.get_mut().write_all(&client_frame(0x9, b"hi")).unwrap();
    let mut h = [0u8; 4];
    ws.read_exact(&mut h).unwrap();
    assert_eq!(&h, &[0x8A, 2, b'h', b'i']);
    ws.get_mut().write_all(&client_frame(0x8, b"")).unwrap();
    let mut c = [0u8; 2];
    ws.read_exact(&mut c).unwrap();
    assert_eq!(c[0], 0x88);
    let t0 = std::time::Instant::now();
    while d.stats().ws_clients > 0 && t0.elapsed() < Duration::from_secs(5) {
        std::thread::sleep(Duration::from_millis(10));
    }
    assert_eq!(d.stats().ws_clients, 0, "the connection is released");
}

#[test]
fn a_stop_is_answered_while_a_websocket_client_lags() {
    let d = start(None);
    let addr = d.local_addr();
    // A client that upgrades and never reads; the snapshots (~1 MB each) fill its socket.
    let _stalled = ws_connect(addr, "/ws").expect("upgrade");
    let people: Vec<(u64, f64, f64)> = (0..12_000).map(|i| (i, i as f64, 0.0)).collect();
    let big = snapshot(1.0, &people, None);
    for _ in 0..8 {
        d.publish(&big);
    }
    let ((code, body), seen) = with_loop(
        &d,
        move || request(addr, "POST", "/api/stop", &[], ""),
        |_| Reply::ok("stopped"),
    );
    assert_eq!(code, 200, "{body}");
    assert_eq!(seen, vec![Command::Stop]);
}
