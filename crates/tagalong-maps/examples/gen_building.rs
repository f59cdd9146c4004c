//! Write a generated building: `cargo run -p tagalong-maps --example gen_building -- OUT_DIR
//! [SEED] [grid|tree]` → OUT_DIR/gen-<style>-<seed>.{yaml,pgm,topo.yaml}.

use tagalong_maps::generator::{generate_building, BuildingParams, BuildingStyle};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let dir = args
        .get(1)
        .ok_or("usage: gen_building OUT_DIR [SEED] [grid|tree]")?;
    let seed = args.get(2).map(|s| s.parse()).transpose()?.unwrap_or(0);
    let style = match args.get(3).map(String::as_str) {
        Some("tree") => BuildingStyle::Tree,
        _ => BuildingStyle::Grid,
    };
    let world = generate_building(&BuildingParams {
        seed,
        style,
        ..Default::default()
    })?;
    tagalong_maps::save_world(&world, std::path::Path::new(dir))?;
    println!(
        "wrote {dir}/{}.* ({} nodes, {} lanes)",
        world.name,
        world.topo.nodes.len(),
        world.topo.lanes.len()
    );
    Ok(())
}
