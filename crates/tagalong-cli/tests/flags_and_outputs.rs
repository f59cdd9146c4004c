//! The built binary refuses bad flags and unusable outputs before any work: it exits non-zero
//! within seconds, and its message names the flag or the path.

use std::path::PathBuf;
use std::process::Command;
use std::time::{Duration, Instant};

/// A fresh scratch folder for one test.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("tagalong-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch folder");
    dir
}

/// Run `tagalong args…`; assert it fails quickly and return its stderr.
fn fails(args: &[&str]) -> String {
    let t0 = Instant::now();
    let out = Command::new(env!("CARGO_BIN_EXE_tagalong"))
        .args(args)
        .output()
        .expect("run tagalong");
    let took = t0.elapsed();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(
        !out.status.success(),
        "tagalong {args:?} succeeded; stderr: {stderr}"
    );
    // Before any work: a simulated run of the default scenario takes far longer.
    assert!(
        took < Duration::from_secs(10),
        "tagalong {args:?} took {took:?} to fail"
    );
    stderr
}

#[test]
fn an_existing_file_as_out_is_refused_by_name() {
    let dir = scratch("file-out");
    let file = dir.join("not-a-folder");
    std::fs::write(&file, "x").unwrap();
    let f = file.to_str().unwrap();
    for args in [
        vec!["sim", "--out", f],
        vec!["bench", "--seeds", "1", "--out", f],
        vec!["predict-eval", "--losses", "5", "--out", f],
        vec!["world", "write", "paper", f],
        vec!["world", "generate", "--out", f],
    ] {
        let e = fails(&args);
        assert!(
            e.contains("not-a-folder") && e.contains("not a folder"),
            "{args:?}: {e}"
        );
    }
    // A file output given a folder.
    let e = fails(&[
        "scenario",
        "show",
        "paper-6",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(e.contains("is a folder") && e.contains("--out"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn an_unwritable_out_is_refused_before_the_run() {
    // /proc refuses new folders and files, for root too.
    let e = fails(&["sim", "--out", "/proc/tagalong-test/out"]);
    assert!(
        e.contains("/proc/tagalong-test/out") && e.contains("--out"),
        "{e}"
    );
    let e = fails(&["world", "draw", "paper", "/proc/tagalong-test.svg"]);
    assert!(e.contains("/proc"), "{e}");
    let e = fails(&["models", "fetch", "--cache", "/proc/tagalong-test-cache"]);
    assert!(
        e.contains("--cache") && e.contains("/proc/tagalong-test-cache"),
        "{e}"
    );
}

#[test]
fn a_nan_score_is_refused() {
    let dir = scratch("score");
    let e = fails(&[
        "detect",
        "--score",
        "nan",
        "--out",
        dir.join("o").to_str().unwrap(),
        dir.to_str().unwrap(),
    ]);
    assert!(e.contains("--score") && e.contains("NaN"), "{e}");
    let e = fails(&["detect", "--score", "1.5", "--out", "o", "x.png"]);
    assert!(e.contains("--score"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_durations_and_counts_are_refused() {
    let dir = scratch("numbers");
    let out = dir.join("o");
    let o = out.to_str().unwrap();
    let e = fails(&["predict-eval", "--duration", "nan", "--out", o]);
    assert!(e.contains("--duration") && e.contains("NaN"), "{e}");
    assert!(!out.join("prediction.md").exists());
    let e = fails(&["sim", "--duration=-1", "--out", o]);
    assert!(e.contains("--duration"), "{e}");
    let e = fails(&["bench", "--seeds", "0", "--out", o]);
    assert!(e.contains("--seeds"), "{e}");
    let e = fails(&["bench", "--jobs", "0", "--out", o]);
    assert!(e.contains("--jobs"), "{e}");
    let e = fails(&["bench", "--duration", "inf", "--out", o]);
    assert!(e.contains("--duration"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn track_detections_refuses_the_image_only_flags() {
    let dir = scratch("track");
    let det = dir.join("det.txt");
    std::fs::write(&det, "1,-1,10,10,20,40,0.9,-1,-1,-1\n").unwrap();
    let d = det.to_str().unwrap();
    let out = dir.join("tracks.txt");
    let o = out.to_str().unwrap();
    for (flag, value) in [
        ("--model", Some("m.onnx")),
        ("--score", Some("0.5")),
        ("--threads", Some("2")),
        ("--config", Some("c.toml")),
        ("--embedder-model", Some("e.onnx")),
        ("--no-frames", None),
        ("--max-frames", Some("10")),
    ] {
        let mut args = vec!["track", "--detections", d, "--out", o, flag];
        args.extend(value);
        let e = fails(&args);
        assert!(
            e.contains(flag) && e.contains("--detections"),
            "{flag}: {e}"
        );
    }
    // Without them it runs and writes the tracks file.
    let ok = Command::new(env!("CARGO_BIN_EXE_tagalong"))
        .args(["track", "--detections", d, "--out", o])
        .output()
        .unwrap();
    assert!(
        ok.status.success(),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
    assert!(out.is_file());
    // A tracks file given an existing folder is refused by name.
    let e = fails(&["track", "--detections", d, "--out", dir.to_str().unwrap()]);
    assert!(e.contains("is a folder"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn world_generate_refuses_sizes_the_generator_would_clamp() {
    let e = fails(&["world", "generate", "--cols", "1", "--out", "unused"]);
    assert!(e.contains("--cols"), "{e}");
    let e = fails(&["world", "generate", "--rows", "0", "--out", "unused"]);
    assert!(e.contains("--rows"), "{e}");
    assert!(!std::path::Path::new("unused").exists());
}
