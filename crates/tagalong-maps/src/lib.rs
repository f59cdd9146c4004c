//! # tagalong-maps
//!
//! Map files and buildings: the ROS map_server occupancy format (load and save), the
//! topological lane map file (`*.topo.yaml`), the built-in worlds and a procedural building
//! generator. This crate knows nothing of sensors, the simulator, tracking or planning; it
//! turns files (or a seed) into core's [`OccupancyGrid`](tagalong_core::OccupancyGrid) and
//! [`TopoMap`](tagalong_core::TopoMap) and back.
//!
//! Every error is a [`MapError`] naming the file (or the `origin` string given for in-memory
//! input), the field and the problem. File formats are described in `docs/maps.md`.

pub mod error;
pub mod file;
/// Test fixture: the synthetic corridor's lane map.
#[doc(hidden)]
pub mod fixture;
pub mod generator;
pub mod grid_io;
mod image;
mod seed;
pub mod topo_io;
pub mod warehouse;
pub mod world;
pub mod worlds;
mod yaml;

pub use error::MapError;
pub use grid_io::{load_occupancy_grid, parse_occupancy_grid, save_occupancy_grid};
pub use topo_io::{load_topo_map, parse_topo_map, topo_map_to_string};
pub use world::World;

use std::path::Path;

const BUILTIN_NAMES: &[&str] = &["paper", "grid", "tree", "warehouse"];

/// The names [`builtin_world`] knows: `paper` (the paper's building, §IV-B, shipped in
/// `worlds/paper/`), `grid` and `tree` (the generator's defaults in each style) and
/// `warehouse` (the SLAM-like warehouse generator's default, [`warehouse`]).
pub fn builtin_world_names() -> &'static [&'static str] {
    BUILTIN_NAMES
}

mod embedded {
    pub const PAPER_YAML: &str = include_str!("../../../worlds/paper/paper.yaml");
    pub const PAPER_PGM: &[u8] = include_bytes!("../../../worlds/paper/paper.pgm");
    pub const PAPER_TOPO: &str = include_str!("../../../worlds/paper/paper.topo.yaml");
}

/// A built-in world by name (see [`builtin_world_names`]). `paper` is read from the files
/// embedded at build time, exactly as `load_world` would read them from `worlds/paper/`.
pub fn builtin_world(name: &str) -> Result<World, MapError> {
    match name {
        "paper" => {
            let grid = parse_occupancy_grid(
                embedded::PAPER_YAML,
                embedded::PAPER_PGM,
                "builtin:worlds/paper/paper.yaml",
            )?;
            let topo = parse_topo_map(
                embedded::PAPER_TOPO,
                "builtin:worlds/paper/paper.topo.yaml",
                Some(&grid),
            )?;
            Ok(World {
                name: name.to_string(),
                grid,
                topo,
            })
        }
        "grid" | "tree" => {
            let style = if name == "grid" {
                generator::BuildingStyle::Grid
            } else {
                generator::BuildingStyle::Tree
            };
            let mut world = generator::generate_building(&generator::BuildingParams {
                style,
                ..Default::default()
            })?;
            world.name = name.to_string();
            Ok(world)
        }
        "warehouse" => warehouse::generate_warehouse(&warehouse::WarehouseParams::default()),
        _ => Err(MapError::UnknownWorld {
            name: name.to_string(),
            known: BUILTIN_NAMES.join(", "),
        }),
    }
}

/// Load a world from a map_server YAML (plus its image) and a topological map file; the
/// lanes are validated against the grid. The name is the YAML's file stem.
pub fn load_world(map_yaml: &Path, topo_file: &Path) -> Result<World, MapError> {
    let grid = load_occupancy_grid(map_yaml)?;
    let topo = load_topo_map(topo_file, Some(&grid))?;
    let name = map_yaml
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "world".to_string());
    Ok(World { name, grid, topo })
}

/// The three files of a saved world: (`<name>.yaml` text, `<name>.pgm` bytes,
/// `<name>.topo.yaml` text).
pub fn encode_world(world: &World) -> Result<(String, Vec<u8>, String), MapError> {
    let name = &world.name;
    let valid = !name.is_empty()
        && name != "."
        && name != ".."
        && !name.contains(['/', '\\', '\0'])
        && !name.starts_with('.');
    if !valid {
        return Err(MapError::field(
            &format!("world {name:?}"),
            "name",
            "must be a plain file name (no path separators, not empty or hidden)",
        ));
    }
    let (yaml, pgm) = grid_io::encode_occupancy_grid(
        &world.grid,
        &format!("{name}.pgm"),
        &format!("{name}.yaml"),
    )?;
    Ok((yaml, pgm, topo_map_to_string(&world.topo)))
}

/// Save a world into `dir` (created if needed) as `<name>.yaml`, `<name>.pgm` and
/// `<name>.topo.yaml`; `load_world` reads it back identically.
pub fn save_world(world: &World, dir: &Path) -> Result<(), MapError> {
    let (yaml, pgm, topo) = encode_world(world)?;
    std::fs::create_dir_all(dir).map_err(|source| MapError::Write {
        origin: dir.display().to_string(),
        source,
    })?;
    let name = &world.name;
    for (file, bytes) in [
        (format!("{name}.pgm"), pgm.as_slice()),
        (format!("{name}.yaml"), yaml.as_bytes()),
        (format!("{name}.topo.yaml"), topo.as_bytes()),
    ] {
        let path = dir.join(file);
        std::fs::write(&path, bytes).map_err(|source| MapError::Write {
            origin: path.display().to_string(),
            source,
        })?;
    }
    Ok(())
}
