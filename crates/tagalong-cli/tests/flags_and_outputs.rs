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

/// Run `tagalong args…` with its address space limited to 1 GiB (`ulimit -v`): an input that
/// made it allocate more would abort it (a signal, no exit code) instead of answering.
fn under_one_gib(args: &[&str]) -> std::process::Output {
    let t0 = Instant::now();
    let out = Command::new("sh")
        .arg("-c")
        .arg("ulimit -v 1048576 && exec \"$0\" \"$@\"")
        .arg(env!("CARGO_BIN_EXE_tagalong"))
        .args(args)
        .output()
        .expect("run tagalong under sh");
    assert!(
        out.status.code().is_some(),
        "tagalong {args:?} was killed ({:?}); stderr: {}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        t0.elapsed() < Duration::from_secs(60),
        "tagalong {args:?} took {:?}",
        t0.elapsed()
    );
    out
}

#[test]
fn hostile_files_get_a_clear_answer_within_one_gib_of_memory() {
    let dir = scratch("hostile-gib");
    let path = |name: &str| dir.join(name).to_string_lossy().into_owned();
    let topo = path("t.topo.yaml");
    std::fs::write(
        &topo,
        "nodes:\n  - { id: A, x: 1.0, y: 1.0, kind: end }\n  - { id: B, x: 2.0, y: 1.0, kind: end }\nedges:\n  - [A, B]\n",
    )
    .unwrap();
    // A 30-byte PGM claiming 16000 × 16000 pixels, and /dev/zero as the image.
    std::fs::write(path("big.pgm"), b"P5\n16000 16000\n255\n0123456789").unwrap();
    let yaml = |image: &str| {
        format!("image: {image}\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n")
    };
    std::fs::write(path("big.yaml"), yaml("big.pgm")).unwrap();
    std::fs::write(path("zero.yaml"), yaml("/dev/zero")).unwrap();
    for (map, expect) in [("big.yaml", "too large"), ("zero.yaml", "/dev/zero")] {
        let out = under_one_gib(&["world", "check", &path(map), &topo]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(
            !out.status.success() && stderr.contains(expect),
            "{map}: {stderr}"
        );
    }
    // Configurations that allocated 32 GB or never finished: refused by field.
    for (field, line) in [
        ("amcl.max_particles", "[amcl]\nmax_particles = 1000000000\n"),
        (
            "perception.deepsort.max_age",
            "[perception.deepsort]\nmax_age = 1000000000\n",
        ),
        (
            "perception.clustering.wall_dilation_cells",
            "[perception.clustering]\nwall_dilation_cells = 1000000000\n",
        ),
    ] {
        let cfg = path("hostile.toml");
        std::fs::write(&cfg, line).unwrap();
        for cmd in ["sim", "bench"] {
            let out = under_one_gib(&[cmd, "--config", &cfg, "--out", &path("out")]);
            let stderr = String::from_utf8_lossy(&out.stderr);
            assert!(
                !out.status.success() && stderr.contains(field),
                "{cmd} {field}: {stderr}"
            );
        }
    }
    // A detections file with frames 1 and 2³² − 1: a bounded run, not a loop over every frame.
    let dets = path("dets.txt");
    std::fs::write(&dets, "1,-1,5,5,10,20,0.9\n4294967295,-1,5,5,10,20,0.9\n").unwrap();
    let out = under_one_gib(&["track", "--detections", &dets, "--out", &path("track")]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Every flag is used or refused: `sim`'s pace, token and predictor flags are refused where
/// nothing would use them, and the message says which mode does.
#[test]
fn sim_refuses_the_flags_its_mode_would_ignore() {
    let e = fails(&["sim", "--rate", "4", "--out", "unused"]);
    assert!(
        e.contains("--rate") && e.contains("--serve") && e.contains("--ros"),
        "{e}"
    );
    let e = fails(&[
        "sim",
        "--operator",
        "none",
        "--tag-at",
        "3",
        "--out",
        "unused",
    ]);
    assert!(
        e.contains("--tag-at") && e.contains("--operator none"),
        "{e}"
    );
    let e = fails(&["sim", "--tag-at", "NaN", "--out", "unused"]);
    assert!(e.contains("--tag-at") && e.contains("finite"), "{e}");
    let e = fails(&["sim", "--token", "T", "--out", "unused"]);
    assert!(e.contains("--token") && e.contains("--serve"), "{e}");
    let e = fails(&["sim", "--ros", "--token", "T", "--out", "unused"]);
    assert!(
        e.contains("--token") && e.contains("sim --ros` serves nothing"),
        "{e}"
    );
    let e = fails(&["sim", "--ros", "--predictor", "cv", "--out", "unused"]);
    assert!(
        e.contains("--predictor cv") && e.contains("--config"),
        "{e}"
    );
    let e = fails(&["sim", "--ros", "--trace-candidates", "--out", "unused"]);
    assert!(
        e.contains("--trace-candidates") && e.contains("/tagalong/record"),
        "{e}"
    );
    // clap's own `requires`: the wire's record and domain need --ros.
    for args in [
        vec!["sim", "--ros-record", "x.mcap"],
        vec!["sim", "--ros-domain", "3"],
    ] {
        let e = fails(&args);
        assert!(e.contains("--ros"), "{args:?}: {e}");
    }
    // Nothing was written: the refusals come before any work.
    assert!(!std::path::Path::new("unused").exists());
}

/// `tagalong ros`: the dashboard's and the camera's options need their mode, and a
/// dashboard on a non-loopback address without a token is refused before the node goes on
/// the wire (no DDS socket is opened: the refusal comes first).
#[test]
fn ros_refuses_options_without_their_mode_and_an_open_dashboard_without_a_token() {
    for (args, needs) in [
        (vec!["ros", "--world", "paper", "--token", "T"], "--serve"),
        (
            vec!["ros", "--world", "paper", "--camera-model", "m.onnx"],
            "--camera",
        ),
        (
            vec!["ros", "--world", "paper", "--camera-input-size", "416"],
            "--camera",
        ),
        (
            vec!["ros", "--world", "paper", "--camera-config", "v.toml"],
            "--camera",
        ),
    ] {
        let e = fails(&args);
        assert!(e.contains(needs), "{args:?}: {e}");
    }
    let out = Command::new(env!("CARGO_BIN_EXE_tagalong"))
        .args(["ros", "--world", "paper", "--serve", "0.0.0.0:0"])
        .env_remove("TAGALONG_TOKEN")
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        e.contains("not a loopback address") && e.contains("--token"),
        "{e}"
    );
}

#[test]
fn a_bench_case_name_is_a_scenario_and_a_wrong_one_is_refused_by_name() {
    // The name a `generated` report gives case 28 is that case's building.
    let out = Command::new(env!("CARGO_BIN_EXE_tagalong"))
        .args(["scenario", "show", "generated-tree-s28"])
        .output()
        .expect("run tagalong");
    let toml = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(toml.contains("name = \"generated-tree-s28\""), "{toml}");
    // Case 28 draws a tree-style building: its grid name is no case.
    let e = fails(&["scenario", "show", "generated-grid-s28"]);
    assert!(
        e.contains("generated-grid-s28") && e.contains("style seed N draws"),
        "{e}"
    );
}

/// A case that cannot be built stops the bench before any run, naming it: here a corridor
/// with no room for its crowd, listed after a case that runs (in a debug build one 240 s run
/// alone takes longer than `fails` allows).
#[test]
fn bench_names_a_case_that_cannot_be_built_before_any_run() {
    let dir = scratch("bench-unbuildable");
    let crowded = dir.join("crowded.toml");
    std::fs::write(
        &crowded,
        "name = \"crowded\"\n[world]\nkind = \"corridor\"\nlength_m = 6.0\nwidth_m = 1.2\n\
         [crowd]\ncount = 40\n",
    )
    .unwrap();
    let out = dir.join("o");
    let suite = format!("paper-4,{}", crowded.display());
    let e = fails(&[
        "bench",
        "--suite",
        &suite,
        "--seeds",
        "1",
        "--predictors",
        "map",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(
        e.contains("crowded") && e.contains("seed 1") && e.contains("before any run"),
        "{e}"
    );
    assert!(e.contains("crowd.count"), "{e}");
    assert!(!out.join("report.md").exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `world check` accepts a lane over unknown cells (only occupied ones are walls) but warns
/// about it, naming the lane and where: people cannot walk there and the planner keeps out.
/// A world without such a lane gets no warning.
#[test]
fn world_check_warns_of_a_lane_over_unknown_cells() {
    let dir = scratch("lane-unknown");
    let path = |name: &str| dir.join(name).to_string_lossy().into_owned();
    // 8 m × 3 m at 0.05 m, free, with a grey (unknown) patch at x 5.0–5.5 over both walking
    // lines of the corridor A–B (2 m wide at y = 1.5 m: the lines at y = 1.0 and 2.0 m).
    let (w, h) = (160usize, 60usize);
    let mut pixels = vec![254u8; w * h];
    for row in 0..h {
        for col in 0..w {
            let (x, y) = (col as f64 * 0.05, (h - 1 - row) as f64 * 0.05);
            if (5.0..5.5).contains(&x) && (0.8..2.2).contains(&y) {
                pixels[row * w + col] = 205;
            }
        }
    }
    let mut pgm = format!("P5\n{w} {h}\n255\n").into_bytes();
    pgm.extend_from_slice(&pixels);
    std::fs::write(path("m.pgm"), pgm).unwrap();
    std::fs::write(
        path("m.yaml"),
        "image: m.pgm\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n",
    )
    .unwrap();
    std::fs::write(
        path("m.topo.yaml"),
        "walking_side: left\nnodes:\n  - { id: A, x: 1.0, y: 1.5, kind: end }\n  - { id: B, x: 7.0, y: 1.5, kind: end }\ncorridors:\n  - { between: [A, B], width: 2.0 }\n",
    )
    .unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_tagalong"))
        .args(["world", "check", &path("m.yaml"), &path("m.topo.yaml")])
        .output()
        .expect("run tagalong");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(
        stderr.contains("warning: ")
            && stderr.contains("lane from \"A\" to \"B\" runs over unknown cells near (5.0"),
        "{stderr}"
    );
    // Both lanes cross the patch.
    assert_eq!(
        stderr.matches("runs over unknown cells").count(),
        2,
        "{stderr}"
    );
    // The built-in paper world's lanes are clear.
    let paper = dir.join("paper");
    let wrote = Command::new(env!("CARGO_BIN_EXE_tagalong"))
        .args(["world", "write", "paper", paper.to_str().unwrap()])
        .output()
        .expect("run tagalong");
    assert!(wrote.status.success());
    let out = Command::new(env!("CARGO_BIN_EXE_tagalong"))
        .args([
            "world",
            "check",
            paper.join("paper.yaml").to_str().unwrap(),
            paper.join("paper.topo.yaml").to_str().unwrap(),
        ])
        .output()
        .expect("run tagalong");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success() && !stderr.contains("warning"),
        "{stderr}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
