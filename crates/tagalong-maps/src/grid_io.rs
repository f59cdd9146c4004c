//! The ROS map_server / map_saver occupancy map format: a YAML file naming an image.
//!
//! Semantics follow map_server exactly: with `v` the pixel's mean colour value, the
//! occupancy probability is `p = (255 − v) / 255` (or `v / 255` with `negate`);
//! `p > occupied_thresh` → occupied, `p < free_thresh` → free, otherwise unknown (trinary).
//! Image row 0 is the top of the map; core's grid row 0 is the bottom, so rows are flipped.

use crate::error::MapError;
use crate::file::{read_limited, read_to_string_limited, MAX_IMAGE_BYTES, MAX_MAP_YAML_BYTES};
use crate::image;
use crate::yaml::{self, Obj};
use serde_yaml::Value;
use std::path::{Path, PathBuf};
use tagalong_core::{
    OccupancyGrid, OccupancyState, Pose2, GRID_RESOLUTION_RANGE_M, MAX_GRID_CELLS,
    MAX_MAP_COORDINATE_M,
};

/// How pixel values become cell states (map_server's `mode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum MapMode {
    /// Thresholds give free / occupied, everything between is unknown.
    #[default]
    Trinary,
    /// As trinary, and any pixel that is not fully opaque is unknown. map_server would keep
    /// the band between the thresholds as a probability; a tri-state grid holds it as unknown.
    Scale,
    /// The pixel value is the occupancy in percent (0 free … 100 occupied, above 100
    /// unknown); the thresholds are applied to `v / 100`. `negate` is ignored, as in Nav2.
    Raw,
}

/// The contents of a map_server YAML file.
#[derive(Debug, Clone, PartialEq)]
pub struct MapServerYaml {
    /// Image path as written (relative to the YAML file's folder unless absolute).
    pub image: String,
    /// m per cell, > 0.
    pub resolution: f64,
    /// Map-frame pose of the lower-left corner of the image (x m, y m, yaw rad).
    pub origin: Pose2,
    pub negate: bool,
    /// In [0, 1], > `free_thresh`.
    pub occupied_thresh: f64,
    /// In [0, 1].
    pub free_thresh: f64,
    pub mode: MapMode,
}

/// What map_saver writes in trinary mode: occupied 0, free 254, unknown 205.
pub const PIXEL_OCCUPIED: u8 = 0;
pub const PIXEL_FREE: u8 = 254;
pub const PIXEL_UNKNOWN: u8 = 205;
/// Thresholds map_saver writes for trinary maps. 0.196 (not Nav2's 0.25 load default) keeps
/// the 205 pixel (p = 50/255 ≈ 0.19608) unknown on reload; ROS 1 map_saver.cpp and Nav2
/// since PR #5278 write these fixed values.
pub const SAVE_OCCUPIED_THRESH: f64 = 0.65;
pub const SAVE_FREE_THRESH: f64 = 0.196;

const KEYS: &[&str] = &[
    "image",
    "resolution",
    "origin",
    "negate",
    "occupied_thresh",
    "free_thresh",
    "mode",
];

/// Parse and validate map_server YAML text. `origin` names the file in errors.
pub fn parse_map_yaml(text: &str, origin: &str) -> Result<MapServerYaml, MapError> {
    let root = yaml::parse(text, origin)?;
    let obj = Obj::new(&root, origin, String::new())?;
    obj.deny_unknown(KEYS)?;

    let image = obj.str("image")?.to_string();
    if image.trim().is_empty() {
        return Err(MapError::field(
            origin,
            "image",
            "must name an image file, got an empty string",
        ));
    }
    let resolution = obj.f64("resolution")?;
    if !(resolution.is_finite() && resolution > 0.0) {
        return Err(MapError::field(
            origin,
            "resolution",
            format!("must be a positive number, got {resolution}"),
        ));
    }
    let (res_lo, res_hi) = GRID_RESOLUTION_RANGE_M;
    if !(res_lo..=res_hi).contains(&resolution) {
        return Err(MapError::field(
            origin,
            "resolution",
            format!("must be in [{res_lo}, {res_hi}] m per cell, got {resolution:?}"),
        ));
    }
    let o = yaml::as_seq(obj.req("origin")?, origin, "origin")?;
    if o.len() != 3 {
        return Err(MapError::field(
            origin,
            "origin",
            format!(
                "must be a list of 3 numbers [x, y, yaw], got {} items",
                o.len()
            ),
        ));
    }
    let mut xyz = [0.0; 3];
    for (k, v) in o.iter().enumerate() {
        let f = format!("origin[{k}]");
        xyz[k] = yaml::as_f64(v, origin, &f)?;
        if !xyz[k].is_finite() {
            return Err(MapError::field(
                origin,
                f,
                format!("must be a finite number, got {}", xyz[k]),
            ));
        }
        if k < 2 && xyz[k].abs() > MAX_MAP_COORDINATE_M {
            return Err(MapError::field(
                origin,
                f,
                format!("must be within ±{MAX_MAP_COORDINATE_M} m, got {:?}", xyz[k]),
            ));
        }
    }
    let negate = match obj.req("negate")? {
        Value::Bool(b) => *b,
        Value::Number(n) if n.as_i64() == Some(0) => false,
        Value::Number(n) if n.as_i64() == Some(1) => true,
        other => {
            return Err(MapError::field(
                origin,
                "negate",
                format!("must be 0, 1, true or false, got {}", yaml::describe(other)),
            ))
        }
    };
    let thresh = |key: &str| -> Result<f64, MapError> {
        let t = obj.f64(key)?;
        if !(t.is_finite() && (0.0..=1.0).contains(&t)) {
            return Err(MapError::field(
                origin,
                key,
                format!("must be a number in [0, 1], got {t}"),
            ));
        }
        Ok(t)
    };
    let occupied_thresh = thresh("occupied_thresh")?;
    let free_thresh = thresh("free_thresh")?;
    if free_thresh >= occupied_thresh {
        return Err(MapError::field(
            origin,
            "free_thresh",
            format!("must be below occupied_thresh ({occupied_thresh}), got {free_thresh}"),
        ));
    }
    let mode = match obj.opt_str("mode")? {
        None | Some("trinary") => MapMode::Trinary,
        Some("scale") => MapMode::Scale,
        Some("raw") => MapMode::Raw,
        Some(other) => {
            return Err(MapError::field(
                origin,
                "mode",
                format!("unsupported mode {other:?} (expected trinary, scale or raw)"),
            ))
        }
    };
    Ok(MapServerYaml {
        image,
        resolution,
        origin: Pose2::new(xyz[0], xyz[1], xyz[2]),
        negate,
        occupied_thresh,
        free_thresh,
        mode,
    })
}

/// The cell state of one pixel, exactly as map_server thresholds it.
pub fn classify_pixel(
    meta: &MapServerYaml,
    value: f64,
    maxval: f64,
    opaque: bool,
) -> OccupancyState {
    let p = match meta.mode {
        MapMode::Raw => {
            let v8 = (value * 255.0 / maxval).round();
            if v8 > 100.0 {
                return OccupancyState::Unknown;
            }
            v8 / 100.0
        }
        MapMode::Trinary | MapMode::Scale => {
            if meta.negate {
                value / maxval
            } else {
                (maxval - value) / maxval
            }
        }
    };
    if meta.mode == MapMode::Scale && !opaque {
        OccupancyState::Unknown
    } else if p > meta.occupied_thresh {
        OccupancyState::Occupied
    } else if p < meta.free_thresh {
        OccupancyState::Free
    } else {
        OccupancyState::Unknown
    }
}

/// Decode the image and threshold every pixel into a grid (at most [`MAX_GRID_CELLS`] cells,
/// refused from the header before anything is allocated).
fn grid_from_image(meta: &MapServerYaml, bytes: &[u8]) -> Result<OccupancyGrid, String> {
    let img = image::decode(bytes, MAX_GRID_CELLS, &mut |v, maxval, opaque| {
        classify_pixel(meta, v, maxval, opaque)
    })?;
    let (w, h) = (img.width, img.height);
    let mut cells = img.cells;
    // Image row 0 is the top of the map, grid row 0 the bottom: flip the rows in place.
    for row in 0..h / 2 {
        let (top, bottom) = cells.split_at_mut((h - 1 - row) * w);
        top[row * w..(row + 1) * w].swap_with_slice(&mut bottom[..w]);
    }
    Ok(OccupancyGrid {
        resolution: meta.resolution,
        origin: meta.origin,
        width: w,
        height: h,
        cells,
    })
}

/// Build a grid from map_server YAML text and the bytes of the image it names (the `image`
/// field is then only used in messages). For embedded worlds and tests.
pub fn parse_occupancy_grid(
    yaml_text: &str,
    image_bytes: &[u8],
    origin: &str,
) -> Result<OccupancyGrid, MapError> {
    let meta = parse_map_yaml(yaml_text, origin)?;
    grid_from_image(&meta, image_bytes).map_err(|problem| MapError::Image {
        origin: origin.to_string(),
        image: meta.image.clone(),
        problem,
    })
}

/// Load a map_server map: the YAML file and the image it names (relative to its folder).
pub fn load_occupancy_grid(yaml_path: &Path) -> Result<OccupancyGrid, MapError> {
    let origin = yaml_path.display().to_string();
    let text =
        read_to_string_limited(yaml_path, MAX_MAP_YAML_BYTES).map_err(|source| MapError::Read {
            origin: origin.clone(),
            source,
        })?;
    let meta = parse_map_yaml(&text, &origin)?;
    let image_path = resolve_image(yaml_path, &meta.image);
    let bytes = read_limited(&image_path, MAX_IMAGE_BYTES).map_err(|e| MapError::Image {
        origin: origin.clone(),
        image: meta.image.clone(),
        problem: format!("cannot read {}: {e}", image_path.display()),
    })?;
    grid_from_image(&meta, &bytes).map_err(|problem| MapError::Image {
        origin: origin.clone(),
        image: meta.image.clone(),
        problem,
    })
}

fn resolve_image(yaml_path: &Path, image: &str) -> PathBuf {
    let p = Path::new(image);
    if p.is_absolute() {
        p.to_path_buf()
    } else {
        yaml_path.parent().unwrap_or(Path::new("")).join(p)
    }
}

/// Check that a grid can be written and read back.
fn check_savable(grid: &OccupancyGrid, origin: &str) -> Result<(), MapError> {
    let bad = |problem: String| MapError::InvalidGrid {
        origin: origin.to_string(),
        problem,
    };
    if grid.width == 0 || grid.height == 0 {
        return Err(bad(format!(
            "zero-size grid ({}×{})",
            grid.width, grid.height
        )));
    }
    if grid.cells.len() != grid.width * grid.height {
        return Err(bad(format!(
            "grid holds {} cells but is {}×{}",
            grid.cells.len(),
            grid.width,
            grid.height
        )));
    }
    if !(grid.resolution.is_finite() && grid.resolution > 0.0) {
        return Err(bad(format!(
            "resolution must be a positive number, got {}",
            grid.resolution
        )));
    }
    if !grid.origin.is_finite() {
        return Err(bad(format!("origin must be finite, got {:?}", grid.origin)));
    }
    Ok(())
}

/// The YAML text and PGM bytes map_saver would write for `grid`, with the image named
/// `image_name`.
pub fn encode_occupancy_grid(
    grid: &OccupancyGrid,
    image_name: &str,
    origin: &str,
) -> Result<(String, Vec<u8>), MapError> {
    check_savable(grid, origin)?;
    let (w, h) = (grid.width, grid.height);
    let mut rows = Vec::with_capacity(w * h);
    for row in 0..h {
        let iy = h - 1 - row;
        rows.extend(grid.cells[iy * w..(iy + 1) * w].iter().map(|c| match c {
            OccupancyState::Occupied => PIXEL_OCCUPIED,
            OccupancyState::Free => PIXEL_FREE,
            OccupancyState::Unknown => PIXEL_UNKNOWN,
        }));
    }
    let pgm = image::encode_pgm(
        w,
        h,
        &rows,
        &format!("CREATOR: tagalong-maps {:.3} m/pix", grid.resolution),
    );
    let o = grid.origin;
    let yaml = format!(
        "image: {}\nmode: trinary\nresolution: {}\norigin: [{}, {}, {}]\nnegate: 0\noccupied_thresh: {}\nfree_thresh: {}\n",
        yaml::quote(image_name),
        yaml::float(grid.resolution),
        yaml::float(o.x),
        yaml::float(o.y),
        yaml::float(o.theta),
        yaml::float(SAVE_OCCUPIED_THRESH),
        yaml::float(SAVE_FREE_THRESH),
    );
    Ok((yaml, pgm))
}

/// Save `grid` as map_saver does: `yaml_path` plus a P5 PGM beside it with the same stem
/// (`maps/x.yaml` → `maps/x.pgm`). `load_occupancy_grid` reads it back identically.
pub fn save_occupancy_grid(grid: &OccupancyGrid, yaml_path: &Path) -> Result<(), MapError> {
    let origin = yaml_path.display().to_string();
    let stem = yaml_path
        .file_stem()
        .and_then(|s| s.to_str())
        .filter(|s| !s.is_empty());
    let Some(stem) = stem else {
        return Err(MapError::InvalidGrid {
            origin,
            problem: "the YAML path needs a UTF-8 file name".to_string(),
        });
    };
    let image_name = format!("{stem}.pgm");
    let (yaml_text, pgm) = encode_occupancy_grid(grid, &image_name, &origin)?;
    let image_path = yaml_path.with_file_name(&image_name);
    std::fs::write(&image_path, pgm).map_err(|source| MapError::Write {
        origin: image_path.display().to_string(),
        source,
    })?;
    std::fs::write(yaml_path, yaml_text).map_err(|source| MapError::Write { origin, source })?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const YAML: &str = "image: m.pgm\nresolution: 0.05\norigin: [1.0, -2.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n";

    fn err(text: &str) -> String {
        parse_map_yaml(text, "maps/x.yaml").unwrap_err().to_string()
    }

    #[test]
    fn errors_name_file_field_and_problem() {
        let e = err(&YAML.replace("0.05", "-0.05"));
        assert_eq!(
            e,
            "maps/x.yaml: field `resolution`: must be a positive number, got -0.05"
        );
        assert!(err(&YAML.replace("negate: 0\n", ""))
            .contains("field `negate`: missing required field"));
        assert!(err(&format!("{YAML}colour: red\n")).contains("field `colour`: unknown field"));
        assert!(err(&YAML.replace("0.65", ".nan")).contains("field `occupied_thresh`"));
        assert!(err(&YAML.replace("0.65", "1.5")).contains("in [0, 1]"));
        assert!(err(&YAML.replace("0.196", "0.7")).contains("field `free_thresh`: must be below"));
        assert!(
            err(&YAML.replace("[1.0, -2.0, 0.0]", "[1.0, .inf, 0]")).contains("field `origin[1]`")
        );
        assert!(err(&YAML.replace("[1.0, -2.0, 0.0]", "[1.0, 2.0]")).contains("3 numbers"));
        assert!(err(&format!("{YAML}mode: fancy\n")).contains("unsupported mode"));
        assert!(err("image: [").contains("invalid YAML"));
        assert!(err("").contains("expected a mapping"));
    }

    #[test]
    fn thresholds_follow_map_server_exactly() {
        let meta = parse_map_yaml(YAML, "x").unwrap();
        let c = |v: f64| classify_pixel(&meta, v, 255.0, true);
        assert_eq!(c(0.0), OccupancyState::Occupied);
        assert_eq!(c(254.0), OccupancyState::Free);
        assert_eq!(c(205.0), OccupancyState::Unknown);
        // p = 0.65 exactly is not above the threshold: unknown.
        assert_eq!(c(255.0 - 0.65 * 255.0), OccupancyState::Unknown);
        let neg = MapServerYaml {
            negate: true,
            ..meta.clone()
        };
        assert_eq!(classify_pixel(&neg, 0.0, 255.0, true), OccupancyState::Free);
        let raw = MapServerYaml {
            mode: MapMode::Raw,
            ..meta.clone()
        };
        assert_eq!(
            classify_pixel(&raw, 100.0, 255.0, true),
            OccupancyState::Occupied
        );
        assert_eq!(classify_pixel(&raw, 0.0, 255.0, true), OccupancyState::Free);
        assert_eq!(
            classify_pixel(&raw, 255.0, 255.0, true),
            OccupancyState::Unknown
        );
        let scale = MapServerYaml {
            mode: MapMode::Scale,
            ..meta
        };
        assert_eq!(
            classify_pixel(&scale, 254.0, 255.0, false),
            OccupancyState::Unknown
        );
        assert_eq!(
            classify_pixel(&scale, 254.0, 255.0, true),
            OccupancyState::Free
        );
    }

    #[test]
    fn image_row_zero_is_the_top_of_the_map() {
        // 1×2 image: top pixel black (occupied), bottom white (free).
        let g = parse_occupancy_grid(YAML, b"P2 1 2 255 0 255", "x.yaml").unwrap();
        assert_eq!(
            g.cells,
            vec![OccupancyState::Free, OccupancyState::Occupied]
        );
        assert_eq!(g.origin, Pose2::new(1.0, -2.0, 0.0));
    }

    #[test]
    fn image_errors_name_the_image() {
        let e = parse_occupancy_grid(YAML, b"P5 4 4 255\n\0\0", "maps/x.yaml").unwrap_err();
        assert!(
            e.to_string()
                .starts_with("maps/x.yaml: image \"m.pgm\": image size mismatch"),
            "{e}"
        );
    }
}
