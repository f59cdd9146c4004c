//! Test client: one HTTP/1.1 request and its whole answer (the server closes each
//! connection after answering), for this crate's loopback tests and the tests of the
//! dashboards in `tagalong-cli`. Not part of the dashboard's interface.

use std::fmt::Display;
use std::io::{Read, Write};
use std::net::{TcpStream, ToSocketAddrs};
use std::time::Duration;

/// How long a test waits for an answer before it fails.
const READ_TIMEOUT: Duration = Duration::from_secs(10);

/// `method path` to `addr` with `headers` and `body`: (status, head, body). The head is
/// the status line and the headers; the status is 0 when the answer has no status line.
/// Panics (a test failure) when it cannot connect or the answer does not end in time.
pub fn exchange(
    addr: impl ToSocketAddrs + Display,
    method: &str,
    path: &str,
    headers: &[(&str, &str)],
    body: &str,
) -> (u16, String, Vec<u8>) {
    let mut req = format!(
        "{method} {path} HTTP/1.1\r\nHost: {addr}\r\nContent-Length: {}\r\n",
        body.len()
    );
    for (n, v) in headers {
        req.push_str(&format!("{n}: {v}\r\n"));
    }
    req.push_str("\r\n");
    req.push_str(body);
    let mut s = TcpStream::connect(addr).expect("connect");
    s.set_read_timeout(Some(READ_TIMEOUT))
        .expect("a read timeout");
    s.write_all(req.as_bytes()).expect("the request sent");
    let mut out = Vec::new();
    s.read_to_end(&mut out).expect("response");
    let (head, rest) = match out.windows(4).position(|w| w == b"\r\n\r\n") {
        Some(split) => (&out[..split], &out[split + 4..]),
        None => (&out[..], &[][..]),
    };
    let head = String::from_utf8_lossy(head).into_owned();
    let status = head
        .split_whitespace()
        .nth(1)
        .and_then(|c| c.parse().ok())
        .unwrap_or(0);
    (status, head, rest.to_vec())
}

/// [`exchange`] for a text answer: (status, body as text).
pub fn request(
    addr: impl ToSocketAddrs + Display,
    method: &str,
    path: &str,
    headers: &[(&str, &str)],
    body: &str,
) -> (u16, String) {
    let (status, _, body) = exchange(addr, method, path, headers, body);
    (status, String::from_utf8_lossy(&body).into_owned())
}
