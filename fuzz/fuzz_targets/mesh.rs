//! Mesh construction from arbitrary arrays, as numpy and Blender hand them over (signed
//! Blender-style polygons, optional per-corner UVs), then the summary and topology of every
//! mesh that is accepted.
#![no_main]

use arbitrary::Arbitrary;
use fidmark_core::{Mesh, MeshInfo, Polygons, Topology};
use glam::{Vec2, Vec3};
use libfuzzer_sys::fuzz_target;

#[derive(Arbitrary, Debug)]
enum Positions {
    /// Any floats, non-finite ones included.
    Raw(Vec<[f32; 3]>),
    /// Small integers: coincident, collinear and coplanar corners, which is where
    /// triangulating n-gons gets hard.
    Grid(Vec<[i8; 3]>),
}

#[derive(Arbitrary, Debug)]
enum Faces {
    /// The three signed arrays exactly as given.
    Signed { loop_start: Vec<i64>, loop_total: Vec<i64>, corner_vert: Vec<i64> },
    /// Polygon sizes with contiguous runs of corners, the way Blender lays them out, so most
    /// inputs get past the array checks to the triangulation and topology.
    Runs { sizes: Vec<u8>, corner_vert: Vec<u8> },
}

#[derive(Arbitrary, Debug)]
struct Input {
    positions: Positions,
    faces: Faces,
    uvs: Option<Vec<[f32; 2]>>,
}

fn arrays(faces: Faces) -> (Vec<i64>, Vec<i64>, Vec<i64>) {
    match faces {
        Faces::Signed { loop_start, loop_total, corner_vert } => (loop_start, loop_total, corner_vert),
        Faces::Runs { sizes, corner_vert } => {
            let mut start = 0i64;
            let loop_start = sizes
                .iter()
                .map(|&n| {
                    let s = start;
                    start += n as i64;
                    s
                })
                .collect();
            let loop_total = sizes.iter().map(|&n| n as i64).collect();
            (loop_start, loop_total, corner_vert.iter().map(|&v| v as i64).collect())
        }
    }
}

fuzz_target!(|input: Input| {
    let positions: Vec<Vec3> = match input.positions {
        Positions::Raw(p) => p.iter().map(|&p| Vec3::from(p)).collect(),
        Positions::Grid(p) => p.iter().map(|p| Vec3::from(p.map(f32::from))).collect(),
    };
    let (loop_start, loop_total, corner_vert) = arrays(input.faces);
    // Ear clipping is quadratic in a polygon's size: keep executions fast.
    if positions.len() > 256 || corner_vert.len() > 1024 || loop_start.len() > 512 {
        return;
    }
    let Ok(polygons) = Polygons::from_signed(&loop_start, &loop_total, &corner_vert, positions.len())
    else {
        return;
    };
    let uvs = input.uvs.map(|uvs| uvs.iter().map(|&uv| Vec2::from(uv)).collect());
    let Ok(mesh) = Mesh::from_polygons(positions, polygons, uvs) else { return };

    // What the triangulation promises: n - 2 triangles per n-gon, each of its own polygon's
    // corners, naming the vertices of those corners.
    let polygons = mesh.polygons();
    let expected: usize = polygons.loop_total.iter().map(|&n| n as usize - 2).sum();
    assert_eq!(mesh.triangle_count(), expected);
    for (t, corners) in mesh.triangle_corners().iter().enumerate() {
        let p = mesh.triangle_polygon()[t] as usize;
        let range = polygons.corner_range(p);
        for (k, &c) in corners.iter().enumerate() {
            assert!(range.contains(&(c as usize)), "triangle {t} uses corner {c} outside polygon {p}");
            assert_eq!(mesh.triangles()[t][k], polygons.corner_vert[c as usize]);
        }
        assert!(corners[0] != corners[1] && corners[1] != corners[2] && corners[0] != corners[2]);
    }

    let info = MeshInfo::of(&mesh);
    assert_eq!(info.triangles, mesh.triangle_count());
    let topology = Topology::new(mesh.vertex_count(), mesh.triangles());
    let boundary_edges = (0..topology.edges().len()).filter(|&e| topology.is_boundary_edge(e)).count();
    let loops = topology.boundary_loops();
    // Every boundary edge lies on exactly one loop.
    assert_eq!(loops.iter().map(Vec::len).sum::<usize>(), boundary_edges);
    for l in &loops {
        assert!(l.iter().all(|&v| (v as usize) < mesh.vertex_count()));
    }
    let components = topology.components();
    assert_eq!(components.sizes.iter().map(|&s| s as usize).sum::<usize>(), mesh.triangle_count());
});
