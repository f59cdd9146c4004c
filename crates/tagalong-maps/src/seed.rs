//! A generator seed in a file. TOML integers are signed 64-bit, so a `u64` seed above
//! `i64::MAX` (half of all seeds a random draw gives) cannot be written as one: such a seed
//! is written as a decimal string, and either form reads back. Used as
//! `#[serde(with = "crate::seed")]`.

use serde::de::{self, Visitor};
use serde::{Deserializer, Serializer};

pub fn serialize<S: Serializer>(seed: &u64, s: S) -> Result<S::Ok, S::Error> {
    match i64::try_from(*seed) {
        Ok(v) => s.serialize_i64(v),
        Err(_) => s.serialize_str(&seed.to_string()),
    }
}

pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<u64, D::Error> {
    struct Seed;
    impl Visitor<'_> for Seed {
        type Value = u64;
        fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            f.write_str("a seed: an integer 0 ..= 18446744073709551615, or one as a decimal string")
        }
        fn visit_u64<E: de::Error>(self, v: u64) -> Result<u64, E> {
            Ok(v)
        }
        fn visit_i64<E: de::Error>(self, v: i64) -> Result<u64, E> {
            u64::try_from(v).map_err(|_| E::custom(format!("seed {v} is negative")))
        }
        fn visit_str<E: de::Error>(self, v: &str) -> Result<u64, E> {
            v.trim()
                .parse()
                .map_err(|_| E::custom(format!("seed {v:?} is not a whole number 0 ..= 2^64 - 1")))
        }
    }
    d.deserialize_any(Seed)
}

#[cfg(test)]
mod tests {
    use serde::{Deserialize, Serialize};

    #[derive(Debug, PartialEq, Serialize, Deserialize)]
    struct Holder {
        #[serde(with = "crate::seed")]
        seed: u64,
    }

    #[test]
    fn every_seed_round_trips_through_toml_and_yaml_and_bad_ones_are_named() {
        for seed in [0, 1, i64::MAX as u64, i64::MAX as u64 + 1, u64::MAX] {
            let h = Holder { seed };
            let toml_text = toml::to_string(&h).expect("toml");
            assert_eq!(
                toml::from_str::<Holder>(&toml_text).unwrap(),
                h,
                "{toml_text}"
            );
            let yaml_text = serde_yaml::to_string(&h).expect("yaml");
            assert_eq!(
                serde_yaml::from_str::<Holder>(&yaml_text).unwrap(),
                h,
                "{yaml_text}"
            );
        }
        // Small seeds stay plain integers.
        assert_eq!(
            toml::to_string(&Holder { seed: 7 }).unwrap().trim(),
            "seed = 7"
        );
        for bad in [
            "seed = -1",
            "seed = \"x\"",
            "seed = \"18446744073709551616\"",
            "seed = 1.5",
        ] {
            let e = toml::from_str::<Holder>(bad).unwrap_err().to_string();
            assert!(e.contains("seed"), "{bad}: {e}");
        }
    }
}
