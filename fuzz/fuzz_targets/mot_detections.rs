//! MOTChallenge detections: any text must parse to rows (then run through DeepSORT, bounded
//! however far apart the frames are) or give a `MotError`.
#![no_main]
use libfuzzer_sys::fuzz_target;
use tagalong_tracking::deepsort::DeepSortConfig;
use tagalong_tracking::motchallenge::{parse_mot, run_tracker_on_sequence};

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    if let Ok(rows) = parse_mot(&text) {
        let _ = run_tracker_on_sequence(&rows, None, DeepSortConfig::default(), 30.0);
    }
});
