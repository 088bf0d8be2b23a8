//! Times `Topology::new` on one mesh file (profiling aid).
//! Usage: cargo run --release -p fidmark-core --example profile_topology -- MESH [RUNS]
use std::time::Instant;

use fidmark_core::topology::Topology;

/// As in the Python extension and the command (see the workspace manifest).
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() {
    let mut args = std::env::args().skip(1);
    let path = args.next().expect("usage: profile_topology MESH [RUNS]");
    let runs: usize = args
        .next()
        .map(|r| r.parse().expect("RUNS is a number"))
        .unwrap_or(9);
    let mesh = fidmark_core::io::read_mesh(&path).expect("readable mesh");
    let triangles = mesh.triangles();
    let mut times = Vec::new();
    let mut edges = 0;
    for _ in 0..runs {
        let start = Instant::now();
        let topology = Topology::new(mesh.vertex_count(), triangles);
        times.push(start.elapsed().as_secs_f64() * 1e3);
        edges = topology.edges().len();
    }
    times.sort_by(f64::total_cmp);
    println!(
        "{} triangles, {edges} edges: Topology::new median {:.1} ms ({times:.0?})",
        triangles.len(),
        times[runs / 2]
    );
}
