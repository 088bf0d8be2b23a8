//! The mesh while it is being cleaned: triangles that remember where they came from.

use std::sync::OnceLock;

use glam::{DVec3, Vec2, Vec3};

use super::NEW;
use crate::error::MeshError;
use crate::mesh::{Mesh, Polygons};
use crate::topology::Topology;

/// A triangle soup with provenance. Steps remove triangles (never vertices: the last step
/// drops the vertices nobody uses) and the hole filler appends vertices and triangles.
#[derive(Clone, Debug)]
pub struct Work {
    pub positions: Vec<Vec3>,
    /// Input vertex of each vertex, or [`NEW`].
    pub vertex_origin: Vec<u32>,
    pub triangles: Vec<[u32; 3]>,
    /// Input triangle of each triangle, or [`NEW`].
    pub triangle_origin: Vec<u32>,
    /// UV of each triangle corner, when the input had UVs.
    pub uvs: Option<Vec<[Vec2; 3]>>,
    /// For each input vertex, the input vertex it was welded into (itself if none), once
    /// vertices at one position have been welded.
    pub welded_into: Option<Vec<u32>>,
    /// Topology of the triangles as they are: building it is most of a step's cost, and
    /// most steps find nothing to remove, so it is kept until the triangles change.
    topology: OnceLock<Topology>,
}

impl Work {
    pub fn from_mesh(mesh: &Mesh) -> Self {
        let uvs = mesh.corner_uvs().map(|uvs| {
            mesh.triangle_corners()
                .iter()
                .map(|c| c.map(|k| uvs[k as usize]))
                .collect()
        });
        Self {
            positions: mesh.positions().to_vec(),
            vertex_origin: (0..mesh.vertex_count() as u32).collect(),
            triangles: mesh.triangles().to_vec(),
            triangle_origin: (0..mesh.triangle_count() as u32).collect(),
            uvs,
            welded_into: None,
            topology: OnceLock::new(),
        }
    }

    pub fn topology(&self) -> &Topology {
        self.topology
            .get_or_init(|| Topology::new(self.positions.len(), &self.triangles))
    }

    /// Takes the topology of the triangles out (building it if need be), leaving none: for a
    /// step that appends triangles and hands back the topology of the result
    /// ([`Work::restore_topology`]), and for the final counts.
    pub fn take_topology(&mut self) -> Topology {
        self.topology
            .take()
            .unwrap_or_else(|| Topology::new(self.positions.len(), &self.triangles))
    }

    /// Puts back the topology of the triangles as they are now.
    pub fn restore_topology(&mut self, topology: Topology) {
        debug_assert_eq!(topology.triangles(), &self.triangles[..]);
        self.topology = OnceLock::from(topology);
    }

    /// Keeps the triangles whose flag is set, in order.
    pub fn retain_triangles(&mut self, keep: &[bool]) {
        debug_assert_eq!(keep.len(), self.triangles.len());
        if keep.iter().all(|&k| k) {
            return;
        }
        // A topology already built follows the removal rather than being built again.
        let topology = std::mem::take(&mut self.topology);
        if let Some(topology) = topology.get() {
            self.topology = OnceLock::from(topology.retain_faces(keep));
        }
        fn retain<T: Copy>(items: &mut Vec<T>, keep: &[bool]) {
            let mut i = 0;
            items.retain(|_| {
                i += 1;
                keep[i - 1]
            });
        }
        retain(&mut self.triangles, keep);
        retain(&mut self.triangle_origin, keep);
        if let Some(uvs) = &mut self.uvs {
            retain(uvs, keep);
        }
    }

    /// Renumbers the triangles' corners through `into` (an input vertex for each input
    /// vertex), before any vertex is added: the vertices a corner no longer names stay, unused.
    pub fn renumber_vertices(&mut self, into: Vec<u32>) {
        debug_assert_eq!(into.len(), self.positions.len());
        self.topology = OnceLock::new();
        for t in &mut self.triangles {
            *t = t.map(|v| into[v as usize]);
        }
        self.welded_into = Some(into);
    }

    pub fn add_vertex(&mut self, position: Vec3) -> u32 {
        self.topology = OnceLock::new();
        self.positions.push(position);
        self.vertex_origin.push(NEW);
        self.positions.len() as u32 - 1
    }

    pub fn add_triangle(&mut self, triangle: [u32; 3], uvs: [Vec2; 3]) {
        self.topology = OnceLock::new();
        self.triangles.push(triangle);
        self.triangle_origin.push(NEW);
        if let Some(all) = &mut self.uvs {
            all.push(uvs);
        }
    }

    /// Whether the triangles, taken together, are wound inward: their area normals point
    /// toward the middle of the scan (the mean of the triangles' centroids) rather than away
    /// from it, so that the volume they sweep with it is negative. A face scan's middle lies
    /// behind the face, a head's inside it. In f64, where a triangle's centroid and normal
    /// come out the same, up to sign, whichever way it is wound.
    pub fn wound_inward(&self) -> bool {
        // One pass: sum (centroid - middle) . normal = sum centroid . normal - middle . sum normal.
        let (mut centroids, mut normals, mut moment) = (DVec3::ZERO, DVec3::ZERO, 0.0f64);
        for t in &self.triangles {
            let [a, b, c] = t.map(|v| self.positions[v as usize].as_dvec3());
            let (centroid, normal) = ((a + b + c) / 3.0, (b - a).cross(c - a));
            centroids += centroid;
            normals += normal;
            moment += centroid.dot(normal);
        }
        let middle = centroids / self.triangles.len().max(1) as f64;
        moment - middle.dot(normals) < 0.0
    }

    /// Winds every triangle the other way round (its UVs with it).
    pub fn turn_round(&mut self) {
        self.turn(&vec![true; self.triangles.len()]);
    }

    /// Winds the triangles whose flag is set the other way round (their UVs with them).
    pub fn turn(&mut self, which: &[bool]) {
        debug_assert_eq!(which.len(), self.triangles.len());
        if !which.contains(&true) {
            return;
        }
        self.topology = OnceLock::new();
        for (t, _) in self.triangles.iter_mut().zip(which).filter(|(_, w)| **w) {
            t.swap(1, 2);
        }
        if let Some(uvs) = &mut self.uvs {
            for (uv, _) in uvs.iter_mut().zip(which).filter(|(_, w)| **w) {
                uv.swap(1, 2);
            }
        }
    }

    pub fn points(&self, t: usize) -> [Vec3; 3] {
        self.triangles[t].map(|v| self.positions[v as usize])
    }

    /// Twice the area times the unit normal.
    pub fn area_normal(&self, t: usize) -> Vec3 {
        let [a, b, c] = self.points(t);
        (b - a).cross(c - a)
    }

    pub fn area(&self, t: usize) -> f32 {
        0.5 * self.area_normal(t).length()
    }

    pub fn unit_normal(&self, t: usize) -> Vec3 {
        self.area_normal(t).normalize_or_zero()
    }

    /// Mean length of the triangles' edges (each side counted once per triangle).
    pub fn mean_edge_length(&self) -> f32 {
        let total: f64 = (0..self.triangles.len())
            .map(|t| {
                let [a, b, c] = self.points(t);
                (a.distance(b) + b.distance(c) + c.distance(a)) as f64
            })
            .sum();
        (total / (3 * self.triangles.len()).max(1) as f64) as f32
    }

    /// The working mesh as a checked triangle mesh, UVs per corner.
    pub fn to_mesh(&self) -> Result<Mesh, MeshError> {
        let polygons = Polygons::from_triangles(&self.triangles);
        let uvs = self
            .uvs
            .as_ref()
            .map(|uvs| uvs.iter().flatten().copied().collect());
        Mesh::from_polygons(self.positions.clone(), polygons, uvs)
    }
}
