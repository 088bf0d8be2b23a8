//! The full cleanup on small arbitrary meshes: any mesh fidmark accepts is cleaned or refused
//! with a `CleanupError` that is not a bug, and what comes out keeps its promises (a valid
//! mesh, finite normals, maps that agree with each other).
#![no_main]

use arbitrary::Arbitrary;
use fidmark_core::cleanup::{self, CleanupError, CleanupOptions, NEW, REMOVED};
use fidmark_core::{Mesh, Polygons};
use glam::Vec3;
use libfuzzer_sys::fuzz_target;

const MAX_VERTICES: usize = 64;
const MAX_FACES: usize = 128;

#[derive(Arbitrary, Debug)]
enum Coordinates {
    /// Small integers times a power of ten: coincident points, collinear and coplanar
    /// triangles, scans in any units, all reachable.
    Grid { points: Vec<[i8; 3]>, exponent: i8 },
    /// Any finite float, huge and tiny ones included (overflow inside the geometry).
    Raw(Vec<[f32; 3]>),
}

#[derive(Arbitrary, Debug)]
struct Input {
    coordinates: Coordinates,
    /// Vertex indices per face, taken modulo the vertex count; triangles mostly, some quads
    /// and n-gons.
    faces: Vec<Vec<u8>>,
    /// Bits that switch the optional steps (0: the defaults).
    switches: u8,
}

fn positions(coordinates: Coordinates) -> Vec<Vec3> {
    match coordinates {
        Coordinates::Grid { points, exponent } => {
            let scale = 10f32.powi((exponent % 8) as i32);
            points.iter().map(|p| Vec3::from(p.map(|c| c as f32 * scale))).collect()
        }
        Coordinates::Raw(points) => points.iter().map(|&p| Vec3::from(p)).collect(),
    }
}

fn options(switches: u8) -> CleanupOptions {
    let mut options = CleanupOptions::default();
    if switches & 1 != 0 {
        options.fair_holes = false;
    }
    if switches & 2 != 0 {
        options.fill_holes = false;
    }
    if switches & 4 != 0 {
        options.strips_on_all_loops = true;
    }
    options
}

fuzz_target!(|input: Input| {
    let positions = positions(input.coordinates);
    if positions.is_empty() || positions.len() > MAX_VERTICES || input.faces.len() > MAX_FACES {
        return;
    }
    let n = positions.len();
    let faces: Vec<Vec<u32>> = input
        .faces
        .iter()
        .filter(|f| (3..=8).contains(&f.len()))
        .map(|f| f.iter().map(|&v| v as u32 % n as u32).collect())
        .collect();
    let Ok(mesh) = Mesh::from_polygons(positions, Polygons::from_lists(&faces), None) else { return };
    if mesh.triangle_count() > MAX_FACES {
        return;
    }
    let cleaned = match cleanup::clean(&mesh, &options(input.switches)) {
        Ok(cleaned) => cleaned,
        Err(CleanupError::NothingLeft { .. }) => return,
        Err(error) => panic!("cleanup failed on a valid mesh: {error}"),
    };

    let out = &cleaned.mesh;
    assert_eq!(cleaned.normals.len(), out.vertex_count());
    assert!(cleaned.normals.iter().all(|n| n.is_finite()), "non-finite normal");
    assert_eq!(cleaned.vertex_map.len(), mesh.vertex_count());
    assert_eq!(cleaned.triangle_map.len(), mesh.triangle_count());
    assert_eq!(cleaned.vertex_origin.len(), out.vertex_count());
    assert_eq!(cleaned.triangle_origin.len(), out.triangle_count());
    for (new, &old) in cleaned.vertex_origin.iter().enumerate() {
        if old != NEW {
            assert_eq!(cleaned.vertex_map[old as usize], new as u32);
            assert_eq!(out.positions()[new], mesh.positions()[old as usize]);
        }
    }
    for (old, &new) in cleaned.vertex_map.iter().enumerate() {
        if new != REMOVED {
            assert_eq!(cleaned.vertex_origin[new as usize], old as u32);
        }
    }
    for (new, &old) in cleaned.triangle_origin.iter().enumerate() {
        if old != NEW {
            assert_eq!(cleaned.triangle_map[old as usize], new as u32);
            // A kept triangle joins the same vertices as before (orientation aside).
            let mut before = mesh.triangles()[old as usize].map(|v| cleaned.vertex_map[v as usize]);
            let mut after = out.triangles()[new];
            before.sort_unstable();
            after.sort_unstable();
            assert_eq!(before, after, "clean triangle {new} is not input triangle {old}");
        }
    }
    let report = &cleaned.report;
    assert_eq!(report.output_vertices, out.vertex_count());
    assert_eq!(report.output_triangles, out.triangle_count());
});
