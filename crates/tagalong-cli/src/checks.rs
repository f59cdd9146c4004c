//! Checks every subcommand runs before any work: output paths are writable, numeric flags are
//! in range, and input files are read with a size limit. Every error names the flag or path.

use anyhow::{bail, Context, Result};
use std::path::Path;

/// Largest text input the CLI reads (configuration, detections, embeddings), bytes.
pub const MAX_TEXT_INPUT_BYTES: u64 = 256 << 20;
/// Largest value of a count flag (`--seeds`, `--jobs`, `--losses`, …).
pub const MAX_COUNT: u64 = 100_000;
/// Longest simulated duration a flag may ask for, s (one day).
pub const MAX_DURATION_S: f64 = 86_400.0;

/// `--out DIR`: create the folder (refusing a path that exists and is not a folder) and probe
/// that a file can be written in it, so a run never finds out at its end.
pub fn prepare_out_dir(flag: &str, dir: &Path) -> Result<()> {
    if dir.exists() && !dir.is_dir() {
        bail!(
            "{flag} {}: exists and is not a folder (give a folder path)",
            dir.display()
        );
    }
    std::fs::create_dir_all(dir)
        .with_context(|| format!("{flag} {}: cannot create the folder", dir.display()))?;
    probe_writable(flag, dir)
}

/// `--out FILE`: refuse a folder, create the file's parent folder and probe that a file can be
/// written there. An existing file is overwritten (as before).
pub fn prepare_out_file(flag: &str, file: &Path) -> Result<()> {
    if file.is_dir() {
        bail!("{flag} {}: is a folder (give a file path)", file.display());
    }
    let parent = match file.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    if parent.exists() && !parent.is_dir() {
        bail!(
            "{flag} {}: its parent {} is not a folder",
            file.display(),
            parent.display()
        );
    }
    std::fs::create_dir_all(parent).with_context(|| {
        format!(
            "{flag} {}: cannot create the folder {}",
            file.display(),
            parent.display()
        )
    })?;
    probe_writable(flag, parent)
}

fn probe_writable(flag: &str, dir: &Path) -> Result<()> {
    let probe = dir.join(format!(".tagalong-write-probe-{}", std::process::id()));
    std::fs::write(&probe, b"")
        .with_context(|| format!("{flag} {}: the folder is not writable", dir.display()))?;
    // The probe is ours; failing to remove it only leaves an empty file behind.
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

/// Read a text input with [`MAX_TEXT_INPUT_BYTES`] as the limit.
pub fn read_text(flag: &str, path: &Path) -> Result<String> {
    tagalong_maps::file::read_to_string_limited(path, MAX_TEXT_INPUT_BYTES)
        .with_context(|| format!("{flag} {}: cannot read", path.display()))
}

/// A finite value in `[min, max]` (`positive` excludes `min`).
pub fn finite_in(flag: &str, value: f64, min: f64, max: f64, positive: bool) -> Result<f64> {
    let ok = value.is_finite() && value <= max && if positive { value > min } else { value >= min };
    if !ok {
        let lower = if positive { "(" } else { "[" };
        bail!("{flag} {value}: must be a finite number in {lower}{min}, {max}]");
    }
    Ok(value)
}

/// A count in `[min, MAX_COUNT]`.
pub fn count_in(flag: &str, value: u64, min: u64) -> Result<u64> {
    if !(min..=MAX_COUNT).contains(&value) {
        bail!("{flag} {value}: must be in [{min}, {MAX_COUNT}]");
    }
    Ok(value)
}

/// `--duration`: finite, positive, at most [`MAX_DURATION_S`].
pub fn duration(flag: &str, value: f64) -> Result<f64> {
    finite_in(flag, value, 0.0, MAX_DURATION_S, true)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numeric_checks_name_the_flag() {
        let e = duration("--duration", f64::NAN).unwrap_err().to_string();
        assert!(e.contains("--duration") && e.contains("NaN"), "{e}");
        assert!(duration("--duration", 0.0).is_err());
        assert!(duration("--duration", 1e9).is_err());
        assert_eq!(duration("--duration", 30.0).unwrap(), 30.0);
        assert!(finite_in("--score", 1.0, 0.0, 1.0, false).is_ok());
        assert!(finite_in("--score", 1.01, 0.0, 1.0, false).is_err());
        assert!(count_in("--seeds", 0, 1).is_err());
        assert!(count_in("--seeds", MAX_COUNT + 1, 1).is_err());
    }

    #[test]
    fn out_dir_refuses_a_file_and_names_it() {
        let dir = std::env::temp_dir().join(format!("tagalong-checks-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("a-file");
        std::fs::write(&file, "x").unwrap();
        let e = prepare_out_dir("--out", &file).unwrap_err().to_string();
        assert!(e.contains("a-file") && e.contains("--out"), "{e}");
        prepare_out_dir("--out", &dir.join("new/sub")).unwrap();
        assert!(dir.join("new/sub").is_dir());
        let e = prepare_out_file("--out", &dir).unwrap_err().to_string();
        assert!(e.contains("is a folder"), "{e}");
        prepare_out_file("--out", &dir.join("f/tracks.txt")).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
