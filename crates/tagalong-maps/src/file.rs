//! Whole-file reads with a size limit. Every file this crate (and the simulator's scenario
//! loader) reads goes through [`read_limited`]: a path naming a device (`/dev/zero`), a FIFO
//! or a folder is refused with a clear error instead of being read until memory runs out,
//! and a regular file larger than its limit is refused before it is read.

use std::io::Read;
use std::path::Path;

/// Largest map_server YAML file, bytes (the format has seven short keys).
pub const MAX_MAP_YAML_BYTES: u64 = 1 << 20;
/// Largest occupancy image file, bytes: an ASCII PGM of [`tagalong_core::MAX_GRID_CELLS`]
/// cells takes up to 4 bytes a cell.
pub const MAX_IMAGE_BYTES: u64 = 256 << 20;
/// Largest topological map file, bytes (≈ 100 000 nodes; its parsed YAML tree takes about
/// 30 × the text).
pub const MAX_TOPO_BYTES: u64 = 4 << 20;

/// Read the whole of `path`, refusing anything that is not a regular file and any file over
/// `limit` bytes. Errors are `std::io::Error`s whose message says which limit was hit.
pub fn read_limited(path: &Path, limit: u64) -> std::io::Result<Vec<u8>> {
    let file = std::fs::File::open(path)?;
    // The opened file's own metadata: what is read is what was checked.
    let meta = file.metadata()?;
    if !meta.is_file() {
        let what = if meta.is_dir() {
            "a folder"
        } else {
            "a device, FIFO or socket"
        };
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!("not a regular file ({what})"),
        ));
    }
    let too_large = |size: u64| {
        std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("file is too large ({size} bytes; the limit is {limit} bytes)"),
        )
    };
    if meta.len() > limit {
        return Err(too_large(meta.len()));
    }
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    // A file that grows while it is read stops one byte past the limit.
    file.take(limit.saturating_add(1)).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > limit {
        return Err(too_large(bytes.len() as u64));
    }
    Ok(bytes)
}

/// [`read_limited`] for UTF-8 text.
pub fn read_to_string_limited(path: &Path, limit: u64) -> std::io::Result<String> {
    String::from_utf8(read_limited(path, limit)?).map_err(|e| {
        std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("not UTF-8 text: {}", e.utf8_error()),
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn devices_folders_and_oversized_files_are_refused() {
        let e = read_limited(Path::new("/dev/zero"), 1 << 20).unwrap_err();
        assert!(e.to_string().contains("not a regular file"), "{e}");
        let e = read_limited(Path::new("/"), 1 << 20).unwrap_err();
        assert!(e.to_string().contains("folder"), "{e}");
        let dir = std::env::temp_dir().join(format!("tagalong-read-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("f.txt");
        std::fs::write(&p, b"0123456789").unwrap();
        assert_eq!(read_limited(&p, 10).unwrap(), b"0123456789");
        let e = read_limited(&p, 9).unwrap_err();
        assert!(
            e.to_string()
                .contains("too large (10 bytes; the limit is 9"),
            "{e}"
        );
        std::fs::write(&p, [0xff, 0xfe]).unwrap();
        assert!(read_to_string_limited(&p, 10)
            .unwrap_err()
            .to_string()
            .contains("not UTF-8"));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
