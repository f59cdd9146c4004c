//! MOTChallenge embeddings side file: any text must parse or give a `MotError`; with a
//! matching detections file, the tracker must run on it.
#![no_main]
use libfuzzer_sys::fuzz_target;
use tagalong_tracking::deepsort::DeepSortConfig;
use tagalong_tracking::motchallenge::{parse_embeddings, parse_mot, run_tracker_on_sequence};

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    if let Ok(emb) = parse_embeddings(&text) {
        let dets: String = (0..emb.len())
            .map(|k| format!("{},-1,{},100,40,120,0.9\n", 1 + k / 3, 50 * (k % 3)))
            .collect();
        let rows = parse_mot(&dets).expect("generated rows parse");
        let _ = run_tracker_on_sequence(&rows, Some(&emb), DeepSortConfig::default(), 30.0);
    }
});
