//! Scenario TOML: any text must give a validated scenario (which serialises and parses back
//! equal) or a `ScenarioError`.
#![no_main]
use libfuzzer_sys::fuzz_target;
use tagalong_sim::Scenario;

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    if let Ok(s) = Scenario::from_toml_str(&text, "fuzz.toml") {
        let again = s.to_toml_string();
        let back = Scenario::from_toml_str(&again, "again.toml");
        assert_eq!(back.ok().as_ref(), Some(&s), "{again}");
    }
});
