//! Times `cleanup::clean` and each of its steps on one mesh file (profiling aid).
//! Usage: cargo run --release -p fidmark-core --example profile_clean -- SCAN [RUNS] [HOLE_RUNS]
//! With HOLE_RUNS, hole filling alone is also timed that many times, on copies of the mesh
//! it gets (its share of the time is the largest and the noisiest).
use std::time::Instant;

use fidmark_core::cleanup::{
    self, CleanupOptions, Work, coincident, components, duplicates, holes, nonmanifold_edges,
    nonmanifold_vertices, orientation, spikes, strips,
};

/// As in the Python extension and the command (see the workspace manifest).
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() {
    let mut args = std::env::args().skip(1);
    let path = args
        .next()
        .expect("usage: profile_clean SCAN [RUNS] [HOLE_RUNS]");
    let runs: usize = args
        .next()
        .map(|r| r.parse().expect("RUNS is a number"))
        .unwrap_or(5);
    let hole_runs: usize = args
        .next()
        .map(|r| r.parse().expect("HOLE_RUNS is a number"))
        .unwrap_or(0);
    let mesh = fidmark_core::io::read_mesh(&path).expect("readable mesh");
    let options = CleanupOptions::default();
    let mut times = Vec::new();
    for _ in 0..runs {
        let start = Instant::now();
        let cleaned = cleanup::clean(&mesh, &options).expect("clean");
        times.push(start.elapsed().as_secs_f64() * 1e3);
        if times.len() == 1 {
            println!("holes: {:?}", cleaned.report.holes);
        }
    }
    times.sort_by(f64::total_cmp);
    println!(
        "clean: median {:.1} ms over {runs} runs ({times:.0?})",
        times[runs / 2]
    );

    let mut work = Work::from_mesh(&mesh);
    let mut lap = Instant::now();
    let mut step = |name: &str, work: &mut Work, keep: Option<Vec<bool>>| {
        if let Some(keep) = keep {
            work.retain_triangles(&keep);
        }
        println!("  {name:<28} {:7.1} ms", lap.elapsed().as_secs_f64() * 1e3);
        lap = Instant::now();
    };
    let keep = coincident::weld(&mut work).1;
    step("weld", &mut work, Some(keep));
    let keep = duplicates::find(&work, &options).1;
    step("duplicates", &mut work, Some(keep));
    let turned = orientation::disagreeing(&work).1;
    work.turn(&turned);
    step("orientation", &mut work, None);
    let keep = components::large(&work).1;
    step("components", &mut work, Some(keep));
    let keep = nonmanifold_edges::resolve(&work).1;
    step("non-manifold edges", &mut work, Some(keep));
    let (_, keep, mut pinched) = nonmanifold_vertices::resolve(&work, &options, None);
    step("non-manifold vertices", &mut work, Some(keep));
    // As `clean` does, the second bowtie pass looks only at the vertices of the triangles
    // removed in between.
    let removed = |work: &Work, keep: &[bool]| -> Vec<u32> {
        let dropped = work.triangles.iter().zip(keep).filter(|&(_, &k)| !k);
        dropped.flat_map(|(t, _)| *t).collect()
    };
    let keep = components::large(&work).1;
    pinched.extend(removed(&work, &keep));
    step("components 2", &mut work, Some(keep));
    let keep = strips::cut(&work, &options).1;
    pinched.extend(removed(&work, &keep));
    step("strips", &mut work, Some(keep));
    let keep = spikes::find(&work, &options).1;
    pinched.extend(removed(&work, &keep));
    step("spikes", &mut work, Some(keep));
    pinched.sort_unstable();
    pinched.dedup();
    let keep = nonmanifold_vertices::resolve(&work, &options, Some(&pinched)).1;
    step("non-manifold vertices 2", &mut work, Some(keep));
    let keep = components::large(&work).1;
    step("components 3", &mut work, Some(keep));
    let _ = work.topology();
    step("(topology for holes)", &mut work, None);
    let before_holes = (hole_runs > 0).then(|| work.clone());
    let report = holes::fill_all(&mut work, &options);
    step("holes", &mut work, None);
    if let Some(before_holes) = before_holes {
        let mut times: Vec<f64> = (0..hole_runs)
            .map(|_| {
                let mut copy = before_holes.clone();
                let start = Instant::now();
                holes::fill_all(&mut copy, &options);
                start.elapsed().as_secs_f64() * 1e3
            })
            .collect();
        times.sort_by(f64::total_cmp);
        println!(
            "  holes alone: min {:.1} median {:.1} ms over {hole_runs} runs",
            times[0],
            times[hole_runs / 2]
        );
    }
    println!(
        "  filled {} skipped {}",
        report.filled,
        report.skipped.len()
    );
}
