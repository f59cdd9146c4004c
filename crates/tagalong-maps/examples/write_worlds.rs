//! Regenerate the shipped world files from their corridor descriptions:
//! `cargo run -p tagalong-maps --example write_worlds` writes `worlds/paper/` (the golden
//! test `shipped_paper_files_match_paper_layout` fails until they are rewritten).

use std::path::Path;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../worlds");
    let world = tagalong_maps::worlds::paper_layout().to_world()?;
    let dir = root.join(&world.name);
    tagalong_maps::save_world(&world, &dir)?;
    println!(
        "wrote {} ({}×{} cells, {} nodes, {} lanes)",
        dir.display(),
        world.grid.width,
        world.grid.height,
        world.topo.nodes.len(),
        world.topo.lanes.len()
    );
    Ok(())
}
