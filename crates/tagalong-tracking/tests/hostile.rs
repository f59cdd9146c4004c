//! Hostile MOTChallenge input: NaN or non-positive boxes and non-finite embeddings are
//! errors naming line and column; frame numbers far apart run in a bounded number of steps
//! with the same result as close ones; a frame with more detections than the documented
//! limit is refused before the assignment allocates for it.

use std::time::{Duration, Instant};
use tagalong_tracking::deepsort::DeepSortConfig;
use tagalong_tracking::motchallenge::{
    parse_embeddings, parse_mot, run_tracker_on_sequence, MotError, MAX_DETECTIONS_PER_FRAME,
    MAX_EMBEDDING_DIM,
};

fn parse_err(text: &str) -> (usize, usize, String) {
    match parse_mot(text).unwrap_err() {
        MotError::Parse {
            line,
            column,
            message,
        } => (line, column, message),
        other => panic!("expected a parse error, got {other}"),
    }
}

#[test]
fn nan_and_negative_boxes_are_errors_naming_line_and_column() {
    let ok = "1,-1,10,20,30,60,0.9\n";
    assert_eq!(
        parse_err(&format!("{ok}2,-1,nan,20,30,60,0.9\n")),
        (2, 3, "bb_left must be a finite number, got NaN".to_string())
    );
    assert_eq!(
        parse_err(&format!("{ok}2,-1,10,20,-30,60,0.9\n")),
        (
            2,
            5,
            "bb_width must be a positive number, got -30".to_string()
        )
    );
    assert_eq!(parse_err("1,-1,10,20,30,0,0.9\n").1, 6);
    assert_eq!(parse_err("1,-1,10,inf,30,60,0.9\n").1, 4);
    assert_eq!(parse_err("1,-1,10,20,30,60,NaN\n").1, 7);
    assert_eq!(parse_err("1,-1,10,20,30,60,0.9,-1,inf,-1\n").1, 9);
    // Negative corners (boxes leaving the image) and negative scores (DPM) stay valid.
    assert_eq!(parse_mot("1,-1,-5,-7,30,60,-0.4\n").unwrap().len(), 1);
}

#[test]
fn frames_far_apart_run_in_bounded_time_with_the_same_tracks() {
    // The case: frames 1 and 4294967295 used to step through every frame between.
    let rows = |last: u32| {
        let mut t = String::new();
        for f in 1..=4 {
            t.push_str(&format!("{f},-1,{},100,40,120,0.9\n", 100 + 5 * f));
        }
        for f in 0..4 {
            t.push_str(&format!(
                "{},-1,{},100,40,120,0.9\n",
                last - 3 + f,
                300 + 5 * f
            ));
        }
        parse_mot(&t).unwrap()
    };
    let t0 = Instant::now();
    let far =
        run_tracker_on_sequence(&rows(u32::MAX), None, DeepSortConfig::default(), 30.0).unwrap();
    assert!(t0.elapsed() < Duration::from_secs(5), "{:?}", t0.elapsed());
    let near = run_tracker_on_sequence(&rows(1004), None, DeepSortConfig::default(), 30.0).unwrap();
    assert!(!far.is_empty());
    assert_eq!(far.len(), near.len());
    let shift = u32::MAX - 1004;
    for (a, b) in far.iter().zip(&near) {
        let expect = if b.frame > 100 {
            b.frame + shift
        } else {
            b.frame
        };
        assert_eq!(a.frame, expect);
        // Equal up to the float precision of stamps near 1.4e8 s (frame / fps).
        assert!((a.bbox.x_min - b.bbox.x_min).abs() < 1e-3, "{a:?} {b:?}");
        assert!((a.bbox.y_max - b.bbox.y_max).abs() < 1e-3, "{a:?} {b:?}");
    }
}

#[test]
fn a_frame_with_more_detections_than_the_limit_is_refused() {
    // The case: 20 000 detections in one frame allocated 6.4 GB in the assignment.
    let mut text = String::new();
    for k in 0..20_000 {
        text.push_str(&format!("1,-1,{},{},10,20,0.9\n", k % 1000, k / 1000));
    }
    let rows = parse_mot(&text).unwrap();
    let t0 = Instant::now();
    let e = run_tracker_on_sequence(&rows, None, DeepSortConfig::default(), 30.0).unwrap_err();
    assert_eq!(
        e,
        MotError::TooManyDetections {
            frame: 1,
            count: 20_000,
            limit: MAX_DETECTIONS_PER_FRAME
        }
    );
    assert!(t0.elapsed() < Duration::from_secs(5));
    // At the limit the frame runs.
    let at_limit = &rows[..MAX_DETECTIONS_PER_FRAME];
    assert!(run_tracker_on_sequence(at_limit, None, DeepSortConfig::default(), 30.0).is_ok());
}

#[test]
fn embeddings_must_be_finite_and_bounded() {
    let e = parse_embeddings("0.1,0.2\n0.3,nan\n").unwrap_err();
    assert!(
        matches!(
            e,
            MotError::Parse {
                line: 2,
                column: 2,
                ..
            }
        ),
        "{e}"
    );
    let e = parse_embeddings("inf\n").unwrap_err();
    assert!(e.to_string().contains("must be finite"), "{e}");
    let long = vec!["0.5"; MAX_EMBEDDING_DIM + 1].join(",");
    let e = parse_embeddings(&long).unwrap_err();
    assert!(
        matches!(e, MotError::Parse { line: 1, column, .. } if column == MAX_EMBEDDING_DIM + 1),
        "{e}"
    );
    let ok = vec!["0.5"; MAX_EMBEDDING_DIM].join(",");
    assert_eq!(
        parse_embeddings(&ok).unwrap()[0].as_ref().unwrap().len(),
        MAX_EMBEDDING_DIM
    );
}

#[test]
fn hostile_sequences_stay_under_one_gib_of_peak_memory() {
    // A whole frame at the limit plus a far-apart frame, and an over-limit frame refused.
    let mut text = String::new();
    for k in 0..MAX_DETECTIONS_PER_FRAME {
        text.push_str(&format!(
            "1,-1,{},{},10,20,0.9\n",
            12 * (k % 100),
            25 * (k / 100)
        ));
    }
    text.push_str("4294967295,-1,5,5,10,20,0.9\n");
    let rows = parse_mot(&text).unwrap();
    assert!(run_tracker_on_sequence(&rows, None, DeepSortConfig::default(), 30.0).is_ok());
    let many: Vec<_> = (0..5).flat_map(|_| rows.iter().cloned()).collect();
    assert!(run_tracker_on_sequence(&many, None, DeepSortConfig::default(), 30.0).is_err());
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    if let Some(kb) = status
        .lines()
        .find(|l| l.starts_with("VmHWM:"))
        .and_then(|l| l.split_whitespace().nth(1))
        .and_then(|v| v.parse::<u64>().ok())
    {
        assert!(kb < 1 << 20, "peak RSS {} MiB", kb >> 10);
    }
}
