//! Times `align::align` against the built-in template's face region, phase by phase
//! (profiling aid).
//!
//! Usage: cargo run --release -p fidmark-core --example profile_align -- [RUNS] [SCENARIO...]
//!
//! Scenarios (all by default, each skipped when its data is absent):
//! - `james`: menpo3d's james (.cache/data/menpo3d/james.obj, 6.4k vertices, mm), as it is.
//! - `ict`: the ICT FaceKit neutral's face region (../shared/data/ict-facekit, vertices
//!   0..=9408, cm), turned and shifted by a fixed pose.
//! - `dense`: 100k points sampled uniformly on that face region's triangles, posed the same
//!   way: the size the 300 ms target is for.
//! - `dense-ict`: the same scan against the ICT neutral head (face region as above) instead
//!   of the built-in template, as `bench/align/bench_align.py` aligns (here an exact fit: the
//!   scan is sampled from that head's own face).
//! - a path ending in `.obj` or `.ply`: that mesh's vertices, as they are (a cleaned scan, for
//!   instance).
//! - such a path after `ict:`: its vertices against the ICT neutral head, as
//!   `bench/align/bench_align.py` aligns (whose `--write DIR` writes its scans).
//!
//! Each scenario prints the median of every phase over RUNS runs, the end-to-end median
//! (target built from the template mesh, then aligned), and the pose found to the last digit,
//! so that two builds can be compared for speed and for their answer.
use std::path::Path;
use std::time::{Duration, Instant};

use fidmark_core::Template;
use fidmark_core::align::{AlignParams, AlignTarget, AlignTimings, Alignment, align_timed};
use fidmark_core::estimate::face_region;
use fidmark_core::io::read_mesh;
use glam::{DQuat, DVec3, Vec3};

/// As in the Python extension and the command (see the workspace manifest).
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() {
    let mut args = std::env::args().skip(1).peekable();
    let runs: usize = match args.peek().and_then(|a| a.parse().ok()) {
        Some(n) => {
            args.next();
            n
        }
        None => 5,
    };
    let wanted: Vec<String> = args.collect();
    let wants = |name: &str| wanted.is_empty() || wanted.iter().any(|w| w == name);

    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let template = Template::builtin();
    let region = face_region(&template);
    // Name, scan, and the template (mesh and face region) it is aligned to.
    let mut scenarios: Vec<(&str, Vec<Vec3>, fidmark_core::Mesh, Vec<u32>)> = Vec::new();
    let builtin = |name, scan| (name, scan, template.mesh.clone(), region.clone());
    if wants("james") {
        match read_mesh(root.join(".cache/data/menpo3d/james.obj")) {
            Ok(mesh) => scenarios.push(builtin("james", mesh.positions().to_vec())),
            Err(e) => eprintln!("james skipped: {e}"),
        }
    }
    let is_mesh = |w: &&String| w.ends_with(".obj") || w.ends_with(".ply");
    for path in wanted
        .iter()
        .filter(is_mesh)
        .filter(|w| !w.starts_with("ict:"))
    {
        match read_mesh(path) {
            Ok(mesh) => scenarios.push(builtin(path.as_str(), mesh.positions().to_vec())),
            Err(e) => eprintln!("{path} skipped: {e}"),
        }
    }
    let against_ict: Vec<&String> = wanted
        .iter()
        .filter(is_mesh)
        .filter(|w| w.starts_with("ict:"))
        .collect();
    if wants("ict") || wants("dense") || wants("dense-ict") || !against_ict.is_empty() {
        match read_mesh(root.join("../shared/data/ict-facekit/neutral.obj")) {
            Ok(neutral) => {
                for name in &against_ict {
                    match read_mesh(&name["ict:".len()..]) {
                        Ok(mesh) => {
                            let face_region = (0..=ICT_FACE_LAST).collect();
                            let scan = mesh.positions().to_vec();
                            scenarios.push((name.as_str(), scan, neutral.clone(), face_region));
                        }
                        Err(e) => eprintln!("{name} skipped: {e}"),
                    }
                }
                let (face, triangles) = ict_face(&neutral);
                let dense = posed(&sample_surface(&face, &triangles, 100_000));
                if wants("ict") {
                    scenarios.push(builtin("ict", posed(&face)));
                }
                if wants("dense-ict") {
                    let face_region = (0..=ICT_FACE_LAST).collect();
                    scenarios.push(("dense-ict", dense.clone(), neutral.clone(), face_region));
                }
                if wants("dense") {
                    scenarios.push(builtin("dense", dense));
                }
            }
            Err(e) => eprintln!("ict skipped: {e}"),
        }
    }

    let params = AlignParams::default();
    for (name, scan, mesh, face) in &scenarios {
        let mut totals = Vec::new();
        let mut phases: Vec<AlignTimings> = Vec::new();
        let mut last: Option<Alignment> = None;
        for _ in 0..runs {
            let start = Instant::now();
            let target = AlignTarget::from_mesh(mesh, Some(face)).expect("target");
            let built = start.elapsed();
            let (found, mut timings) = align_timed(scan, &target, &params).expect("align");
            totals.push(start.elapsed());
            // The target build is reported as part of "prepare".
            timings.prepare += built;
            phases.push(timings);
            last = Some(found);
        }
        let found = last.expect("at least one run");
        let ms = |d: Duration| d.as_secs_f64() * 1e3;
        let median = |pick: &dyn Fn(&AlignTimings) -> Duration| {
            median_ms(phases.iter().map(|t| ms(pick(t))).collect())
        };
        println!(
            "{name} ({} points): end to end median {:.1} ms over {runs} runs {:.0?}",
            scan.len(),
            median_ms(totals.iter().map(|&d| ms(d)).collect()),
            totals.iter().map(|&d| ms(d)).collect::<Vec<_>>()
        );
        println!(
            "  prepare+target {:.1} | search {:.1} ({} level(s)) | finalists {:.1} | converge {:.1} | polish {:.1} | assess {:.1} ms",
            median(&|t| t.prepare),
            median(&|t| t.search),
            phases[0].levels,
            median(&|t| t.finalists),
            median(&|t| t.converge),
            median(&|t| t.polish),
            median(&|t| t.assess),
        );
        let t = found.scan_to_template;
        println!(
            "  success {} confidence {:.3} rms {:.4} overlap {:.3} coverage {:.3} distinctness {:.2} iterations {} seeds {}",
            found.success,
            found.confidence,
            found.relative_rms,
            found.overlap,
            found.coverage,
            found.distinctness,
            found.iterations,
            found.seeds
        );
        println!("  rotation {:?} scale {:?}", t.rotation.to_array(), t.scale);
    }
}

fn median_ms(mut values: Vec<f64>) -> f64 {
    values.sort_by(f64::total_cmp);
    values[values.len() / 2]
}

/// Last vertex of the ICT FaceKit face region (meta.json's `regions.face`).
const ICT_FACE_LAST: u32 = 9408;

/// The ICT neutral's face region: its vertices, and the triangles among them.
fn ict_face(neutral: &fidmark_core::Mesh) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let count = ICT_FACE_LAST as usize + 1;
    let face = neutral.positions()[..count].to_vec();
    let triangles = neutral
        .triangles()
        .iter()
        .copied()
        .filter(|t| t.iter().all(|&v| v <= ICT_FACE_LAST))
        .collect();
    (face, triangles)
}

/// A fixed, unremarkable pose: 130 degrees about a skew axis, 10 x larger, shifted.
fn posed(points: &[Vec3]) -> Vec<Vec3> {
    let rotation =
        DQuat::from_axis_angle(DVec3::new(1.0, -2.0, 0.5).normalize(), 130f64.to_radians());
    let shift = DVec3::new(40.0, -7.0, 300.0);
    points
        .iter()
        .map(|p| (10.0 * (rotation * p.as_dvec3()) + shift).as_vec3())
        .collect()
}

/// `count` points uniformly distributed over the triangles (area-weighted), deterministic.
fn sample_surface(points: &[Vec3], triangles: &[[u32; 3]], count: usize) -> Vec<Vec3> {
    let area = |t: &[u32; 3]| {
        let [a, b, c] = t.map(|v| points[v as usize]);
        (b - a).cross(c - a).length() / 2.0
    };
    let mut cumulative = Vec::with_capacity(triangles.len());
    let mut total = 0.0f64;
    for t in triangles {
        total += f64::from(area(t));
        cumulative.push(total);
    }
    let mut state = 0x0123_4567_89ab_cdefu64;
    let mut uniform = move || {
        // SplitMix64, to 53-bit floats.
        state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    };
    (0..count)
        .map(|_| {
            let pick = uniform() * total;
            let t = cumulative
                .partition_point(|&c| c < pick)
                .min(triangles.len() - 1);
            let [a, b, c] = triangles[t].map(|v| points[v as usize]);
            let (mut u, mut v) = (uniform() as f32, uniform() as f32);
            if u + v > 1.0 {
                (u, v) = (1.0 - u, 1.0 - v);
            }
            a + u * (b - a) + v * (c - a)
        })
        .collect()
}
