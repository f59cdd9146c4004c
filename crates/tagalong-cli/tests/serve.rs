//! `tagalong sim --serve` end to end, over loopback: the binary serves the live state of a
//! run paced at real time, a stop goes through the safety supervisor, and the flags are
//! checked before anything starts (a non-loopback address without a token, a bad rate).

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use tagalong_dashboard::test_client::request;

fn scratch(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("tagalong-serve-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// Kills the server when the test ends, however it ends.
struct Server(std::process::Child);

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

#[test]
fn sim_serve_streams_the_run_at_real_time_and_stops_through_the_supervisor() {
    let out = scratch("live");
    let mut child = Command::new(env!("CARGO_BIN_EXE_tagalong"))
        .args([
            "sim",
            "--serve",
            "127.0.0.1:0",
            "--operator",
            "none",
            "--duration",
            "60",
        ])
        .arg("--out")
        .arg(&out)
        .stderr(Stdio::piped())
        .stdout(Stdio::null())
        .spawn()
        .expect("start");
    let stderr = child.stderr.take().expect("stderr");
    let server = Server(child);
    let mut line = String::new();
    BufReader::new(stderr)
        .read_line(&mut line)
        .expect("the address line");
    let addr = line
        .trim()
        .strip_prefix("dashboard: http://")
        .and_then(|r| r.strip_suffix('/'))
        .unwrap_or_else(|| panic!("unexpected first line {line:?}"))
        .to_string();
    let state = |addr: &str| -> serde_json::Value {
        let (code, body) = request(addr, "GET", "/api/state", &[], "");
        if code != 200 {
            return serde_json::Value::Null;
        }
        serde_json::from_str(&body).expect("state JSON")
    };
    let t0 = Instant::now();
    let mut first = serde_json::Value::Null;
    while first.is_null() && t0.elapsed() < Duration::from_secs(30) {
        std::thread::sleep(Duration::from_millis(100));
        first = state(&addr);
    }
    let (sim0, wall0) = (first["t"].as_f64().expect("t"), Instant::now());
    assert_eq!(
        first["target"]["state"], "untagged",
        "--operator none: nobody tagged"
    );
    assert!(first["people"].is_array() && first["robot"]["x"].is_f64());
    std::thread::sleep(Duration::from_secs(2));
    let later = state(&addr);
    let sim_dt = later["t"].as_f64().unwrap() - sim0;
    let wall_dt = wall0.elapsed().as_secs_f64();
    // Paced at real time (1×): never ahead of the wall clock (by more than the tick and the
    // request's own delay), and not far behind it even on a loaded test machine.
    assert!(
        sim_dt <= wall_dt + 0.3 && sim_dt >= 0.5 * wall_dt,
        "{sim_dt:.2} s simulated in {wall_dt:.2} s"
    );
    let (code, body) = request(&addr, "POST", "/api/stop", &[], "");
    assert_eq!(code, 200, "{body}");
    std::thread::sleep(Duration::from_millis(400));
    let stopped = state(&addr);
    assert_eq!(stopped["safety"]["state"], "operator_stop");
    assert_eq!(stopped["command"], serde_json::json!([0.0, 0.0]));
    let (code, body) = request(&addr, "POST", "/api/tag", &[], r#"{"track_id": 999999}"#);
    assert_eq!(code, 422, "{body}");
    assert!(body.contains("no tracked person with id 999999"), "{body}");
    drop(server);
}

#[test]
fn serve_flags_are_checked_before_anything_starts() {
    let run = |args: &[&str]| {
        let out = Command::new(env!("CARGO_BIN_EXE_tagalong"))
            .args(args)
            .env_remove("TAGALONG_TOKEN")
            .output()
            .expect("run");
        assert!(!out.status.success(), "{args:?} succeeded");
        String::from_utf8_lossy(&out.stderr).into_owned()
    };
    let dir = scratch("flags");
    let d = dir.to_str().unwrap();
    let e = run(&["sim", "--serve", "0.0.0.0:0", "--duration", "1", "--out", d]);
    assert!(
        e.contains("not a loopback address") && e.contains("--token"),
        "{e}"
    );
    let e = run(&["sim", "--serve", "127.0.0.1:0", "--rate", "0", "--out", d]);
    assert!(e.contains("--rate"), "{e}");
    let e = run(&["sim", "--serve", "127.0.0.1:0", "--token", "", "--out", d]);
    assert!(e.contains("token is empty"), "{e}");
}
