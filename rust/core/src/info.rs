//! A summary of a mesh's size, shape and defects: what `fidmark info` prints.

use glam::Vec3;
use serde::Serialize;

use crate::mesh::Mesh;
use crate::topology::Topology;

/// Counts a user checks before trusting a scan.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MeshInfo {
    pub vertices: usize,
    pub faces: usize,
    pub triangles: usize,
    pub corners: usize,
    pub has_uvs: bool,
    pub components: usize,
    /// Triangles in the largest component.
    pub largest_component: usize,
    pub boundary_loops: usize,
    pub non_manifold_edges: usize,
    pub non_manifold_vertices: usize,
    /// Edges between two triangles wound against each other (the cleanup turns them to
    /// agree).
    pub inconsistently_wound_edges: usize,
    pub unreferenced_vertices: usize,
    pub bbox_min: [f32; 3],
    pub bbox_max: [f32; 3],
    /// Mean edge length, in the file's units: tells mm from m at a glance.
    pub mean_edge_length: f32,
}

impl MeshInfo {
    pub fn of(mesh: &Mesh) -> Self {
        let topology = Topology::new(mesh.vertex_count(), mesh.triangles());
        Self::from_parts(mesh, &topology)
    }

    pub fn from_parts(mesh: &Mesh, topology: &Topology) -> Self {
        let components = topology.components();
        let (bbox_min, bbox_max) = bounding_box(mesh.positions());
        Self {
            vertices: mesh.vertex_count(),
            faces: mesh.polygon_count(),
            triangles: mesh.triangle_count(),
            corners: mesh.polygons().corner_vert.len(),
            has_uvs: mesh.corner_uvs().is_some(),
            components: components.count(),
            largest_component: components.sizes.first().copied().unwrap_or(0) as usize,
            boundary_loops: topology.boundary_loops().len(),
            non_manifold_edges: topology.non_manifold_edges().len(),
            non_manifold_vertices: topology.non_manifold_vertices().len(),
            inconsistently_wound_edges: topology.inconsistently_wound_edges(),
            unreferenced_vertices: topology.unreferenced_vertices().len(),
            bbox_min: bbox_min.to_array(),
            bbox_max: bbox_max.to_array(),
            mean_edge_length: mean_edge_length(mesh),
        }
    }
}

/// Smallest and largest corner of the points' axis-aligned box.
pub(crate) fn bounding_box(points: &[Vec3]) -> (Vec3, Vec3) {
    points
        .iter()
        .fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(lo, hi), &p| {
            (lo.min(p), hi.max(p))
        })
}

/// Mean length of the polygons' own edges (not the triangulation's diagonals).
fn mean_edge_length(mesh: &Mesh) -> f32 {
    let polygons = mesh.polygons();
    let mut edges: Vec<(u32, u32)> = (0..polygons.len())
        .flat_map(|p| {
            let v = polygons.vertices(p);
            (0..v.len()).map(move |i| {
                let (a, b) = (v[i], v[(i + 1) % v.len()]);
                (a.min(b), a.max(b))
            })
        })
        .collect();
    edges.sort_unstable();
    edges.dedup();
    let p = mesh.positions();
    let total: f64 = edges
        .iter()
        .map(|&(a, b)| p[a as usize].distance(p[b as usize]) as f64)
        .sum();
    (total / edges.len().max(1) as f64) as f32
}
