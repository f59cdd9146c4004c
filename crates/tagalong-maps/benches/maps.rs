//! Map loading and generation costs: the embedded paper world (1200 × 800 PGM decode plus
//! topology validation against the grid), the default generated building, and a 10 000-
//! junction topology (the brief asks for well under a second).

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use tagalong_maps::generator::{generate_building, generate_topology, BuildingParams};
use tagalong_maps::{builtin_world, encode_world};

fn bench(c: &mut Criterion) {
    c.bench_function("builtin_world(paper)", |b| {
        b.iter(|| builtin_world(black_box("paper")).unwrap())
    });
    let paper = builtin_world("paper").unwrap();
    c.bench_function("encode_world(paper)", |b| {
        b.iter(|| encode_world(black_box(&paper)).unwrap())
    });
    c.bench_function("generate_building(default)", |b| {
        b.iter(|| generate_building(black_box(&BuildingParams::default())).unwrap())
    });
    let big = BuildingParams {
        cols: 100,
        rows: 100,
        ..Default::default()
    };
    c.bench_function("generate_topology(100x100)", |b| {
        b.iter(|| generate_topology(black_box(&big)))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
