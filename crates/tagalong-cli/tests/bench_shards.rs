//! `bench --shard K/N` in separate processes + `bench merge` give the same results as one
//! unsharded bench (apart from timing figures), and the merge refuses shards that do not make
//! one suite, naming the shard.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Seed 6 of both: each run has scored events in its first 45 s, so the report compares the
/// predictors (seed 1 of paper-6 and paper-7 had none once walkers stepped round a waiting
/// robot, session 17).
const SUITE: [&str; 10] = [
    "--suite",
    "paper-7,paper-11",
    "--seeds",
    "1",
    "--seed-offset",
    "5",
    "--predictors",
    "map,belief",
    "--duration",
    "45",
];

fn tagalong(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tagalong"))
        .args(args)
        .env("RUST_BACKTRACE", "0")
        .output()
        .expect("run tagalong")
}

fn bench(out: &Path, extra: &[&str]) -> Output {
    let out_s = out.display().to_string();
    let mut args: Vec<&str> = vec!["bench"];
    args.extend(SUITE);
    args.extend(extra);
    args.extend(["--jobs", "1", "--out", &out_s]);
    tagalong(&args)
}

fn bench_ok(out: &Path, extra: &[&str]) {
    let o = bench(out, extra);
    assert!(
        o.status.success(),
        "bench {extra:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

fn merge(dirs: &[&Path], out: &Path) -> Output {
    let mut args: Vec<String> = vec!["bench".into(), "merge".into()];
    args.extend(dirs.iter().map(|d| d.display().to_string()));
    args.extend(["--out".into(), out.display().to_string()]);
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    tagalong(&refs)
}

fn refused(o: Output) -> String {
    assert!(!o.status.success(), "should have been refused");
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// results.json without the timing figures (wall time, workers, tick latencies).
fn results_without_timing(dir: &Path) -> serde_json::Value {
    fn strip(v: &mut serde_json::Value) {
        match v {
            serde_json::Value::Object(m) => {
                for k in [
                    "wall_seconds",
                    "workers",
                    "tick_latency_us",
                    "tick_latency_p50_us",
                    "tick_latency_p99_us",
                ] {
                    m.remove(k);
                }
                m.values_mut().for_each(strip);
            }
            serde_json::Value::Array(a) => a.iter_mut().for_each(strip),
            _ => {}
        }
    }
    let text = std::fs::read_to_string(dir.join("results.json")).expect("results.json");
    let mut v: serde_json::Value = serde_json::from_str(&text).expect("json");
    strip(&mut v);
    v
}

/// The files of a folder (name, bytes), sorted.
fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .map(|it| {
            it.flatten()
                .map(|e| {
                    let bytes = std::fs::read(e.path()).expect("read");
                    (e.file_name().to_string_lossy().into_owned(), bytes)
                })
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

#[test]
fn three_shards_in_separate_processes_merge_into_the_unsharded_result() {
    let root = std::env::temp_dir().join(format!("tagalong-shards-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let whole = root.join("whole");
    bench_ok(&whole, &[]);
    let shards: Vec<PathBuf> = (1..=3).map(|k| root.join(format!("shard-{k}"))).collect();
    for (k, dir) in shards.iter().enumerate() {
        bench_ok(dir, &["--shard", &format!("{}/3", k + 1)]);
        assert!(dir.join("partial.json").is_file());
    }
    let merged = root.join("merged");
    // Given in another order on purpose: the merge restores the canonical order.
    let o = merge(&[&shards[2], &shards[0], &shards[1]], &merged);
    assert!(
        o.status.success(),
        "merge: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert_eq!(
        results_without_timing(&whole),
        results_without_timing(&merged)
    );
    for plot in [
        "reacquisition_rate.svg",
        "time_to_reacquire_cdf.svg",
        "occlusion_durations.svg",
    ] {
        assert_eq!(
            std::fs::read(whole.join(plot)).expect("plot"),
            std::fs::read(merged.join(plot)).expect("plot"),
            "{plot}"
        );
    }
    assert_eq!(
        files(&whole.join("events")),
        files(&merged.join("events")),
        "event pictures"
    );
    // The report compares the predictors on the same cases, and `bench compare` does the same
    // from results.json; given two runs of one suite it compares each predictor with itself.
    let report = std::fs::read_to_string(whole.join("report.md")).expect("report");
    assert!(
        report.contains("## Predictors compared on the same cases"),
        "{report}"
    );
    assert!(report.contains("| belief − map | 2 |"), "{report}");
    let whole_json = whole.join("results.json").display().to_string();
    let o = tagalong(&["bench", "compare", &whole_json]);
    let table = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let line = |t: &str, start: &str| t.lines().find(|l| l.starts_with(start)).map(str::to_owned);
    // The rate columns agree with the report's (the began-held ones are not in results.json).
    let cols = |l: Option<String>| l.map(|l| l.split('|').take(6).collect::<Vec<_>>().join("|"));
    assert_eq!(
        cols(line(&table, "| belief − map |")),
        cols(line(&report, "| belief − map |")),
        "{table}"
    );
    let merged_json = merged.join("results.json").display().to_string();
    let o = tagalong(&["bench", "compare", &whole_json, &merged_json]);
    let table = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let same = line(&table, "| merged/map − whole/map |").unwrap_or_else(|| panic!("{table}"));
    assert!(
        same.contains("| +0.0 pt | +0.0 … +0.0 pt | 0 % |"),
        "{same}"
    );
    let e = refused(tagalong(&["bench", "compare", &whole_json, &whole_json]));
    assert!(e.contains("share a folder name"), "{e}");

    // The merge's refusals, each naming the shard.
    let e = refused(merge(&[&shards[0], &shards[2]], &root.join("m1")));
    assert!(e.contains("shard 2 of 3 missing"), "{e}");
    let e = refused(merge(
        &[&shards[0], &shards[1], &shards[1], &shards[2]],
        &root.join("m2"),
    ));
    assert!(e.contains("shard 2/3 given twice"), "{e}");
    // A shard of another suite (other predictors).
    let other = root.join("other-2");
    let o = tagalong(&[
        "bench",
        "--suite",
        "paper-7,paper-11",
        "--seeds",
        "1",
        "--seed-offset",
        "5",
        "--predictors",
        "map",
        "--duration",
        "45",
        "--shard",
        "2/3",
        "--jobs",
        "1",
        "--out",
        &other.display().to_string(),
    ]);
    assert!(o.status.success());
    let e = refused(merge(&[&shards[0], &other, &shards[2]], &root.join("m3")));
    assert!(e.contains("other-2") && e.contains("another suite"), "{e}");
    // A shard of another version of the tool.
    let old = root.join("old-3");
    std::fs::create_dir_all(&old).expect("mkdir");
    let text = std::fs::read_to_string(shards[2].join("partial.json")).expect("partial");
    let version = format!("\"tool_version\":\"{}\"", env!("CARGO_PKG_VERSION"));
    assert!(text.contains(&version));
    std::fs::write(
        old.join("partial.json"),
        text.replace(&version, "\"tool_version\":\"0.0.1\""),
    )
    .expect("write");
    let e = refused(merge(&[&shards[0], &shards[1], &old], &root.join("m4")));
    assert!(e.contains("old-3") && e.contains("tool_version"), "{e}");
    // A folder without a partial result.
    let e = refused(merge(&[&root.join("nowhere")], &root.join("m5")));
    assert!(e.contains("nowhere"), "{e}");
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn a_bad_shard_argument_is_refused_before_any_run() {
    let dir = std::env::temp_dir().join(format!("tagalong-shard-arg-{}", std::process::id()));
    for bad in ["0/3", "4/3", "1/0", "two/3"] {
        let e = refused(bench(&dir, &["--shard", bad]));
        assert!(e.contains("--shard"), "{bad}: {e}");
    }
    assert!(!dir.join("partial.json").exists());
}
