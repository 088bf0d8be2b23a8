//! Point queries on a triangle surface: the closest surface point, the triangles near a
//! point, and where a line through a point meets the surface.
//!
//! The queries start from a k-d tree over the vertices (kiddo): every triangle that can hold
//! the answer has a vertex within reach of the query, so only the triangles around the
//! vertices found are tested, never the whole mesh.

use glam::Vec3;
use kiddo::SquaredEuclidean;
use std::num::NonZero;

use crate::align::target::{PointTree, point_tree};
use crate::topology::Topology;

/// A point on one triangle of a surface.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfacePoint {
    pub triangle: u32,
    /// Weights of the triangle's three vertices; they sum to 1.
    pub barycentric: [f32; 3],
    pub position: Vec3,
}

/// A triangle mesh prepared for point queries.
pub struct Surface<'a> {
    positions: &'a [Vec3],
    topology: &'a Topology,
    tree: PointTree,
}

impl<'a> Surface<'a> {
    pub fn new(positions: &'a [Vec3], topology: &'a Topology) -> Self {
        Self::with_tree(positions, topology, point_tree(positions))
    }

    /// The surface with the tree of an earlier [`Surface`] over the same positions
    /// ([`Surface::into_tree`]), which is not built again.
    pub(crate) fn with_tree(
        positions: &'a [Vec3],
        topology: &'a Topology,
        tree: PointTree,
    ) -> Self {
        Self {
            positions,
            topology,
            tree,
        }
    }

    /// The vertices' k-d tree, for [`Surface::with_tree`].
    pub(crate) fn into_tree(self) -> PointTree {
        self.tree
    }

    pub fn positions(&self) -> &[Vec3] {
        self.positions
    }

    pub fn topology(&self) -> &Topology {
        self.topology
    }

    /// The vertex closest to `p`.
    pub fn closest_vertex(&self, p: Vec3) -> u32 {
        self.tree
            .nearest_one::<SquaredEuclidean>(&p.to_array())
            .item
    }

    /// Every vertex within `radius` of `p`, in no particular order.
    pub fn vertices_within(&self, p: Vec3, radius: f32) -> Vec<u32> {
        self.tree
            .within_unsorted::<SquaredEuclidean>(&p.to_array(), radius * radius)
            .into_iter()
            .map(|n| n.item)
            .collect()
    }

    /// The triangles with a vertex within `radius` of `p`, each once.
    pub fn triangles_near(&self, p: Vec3, radius: f32) -> Vec<u32> {
        let mut triangles: Vec<u32> = self
            .vertices_within(p, radius)
            .into_iter()
            .flat_map(|v| self.topology.vertex_faces(v as usize).iter().copied())
            .collect();
        triangles.sort_unstable();
        triangles.dedup();
        triangles
    }

    fn corners(&self, t: u32) -> [Vec3; 3] {
        self.topology.triangles()[t as usize].map(|v| self.positions[v as usize])
    }

    /// The closest point of the surface to `p`. It lies on a triangle around one of the few
    /// vertices closest to `p` unless the surface folds back within a few edge lengths, which
    /// a clean scan does not.
    pub fn closest_point(&self, p: Vec3) -> SurfacePoint {
        let few = NonZero::new(8).expect("8 is not zero");
        let mut triangles: Vec<u32> = self
            .tree
            .nearest_n::<SquaredEuclidean>(&p.to_array(), few)
            .into_iter()
            .flat_map(|n| self.topology.vertex_faces(n.item as usize).iter().copied())
            .collect();
        triangles.sort_unstable();
        triangles.dedup();
        self.closest_among(p, &triangles)
            .unwrap_or_else(|| self.vertex_point(self.closest_vertex(p)))
    }

    /// The closest point to `p` on the given triangles.
    pub fn closest_among(&self, p: Vec3, triangles: &[u32]) -> Option<SurfacePoint> {
        triangles
            .iter()
            .map(|&t| {
                let [a, b, c] = self.corners(t);
                let barycentric = closest_on_triangle(p, a, b, c);
                let position = a * barycentric[0] + b * barycentric[1] + c * barycentric[2];
                let point = SurfacePoint {
                    triangle: t,
                    barycentric,
                    position,
                };
                (position.distance_squared(p), point)
            })
            .min_by(|x, y| x.0.total_cmp(&y.0))
            .map(|(_, point)| point)
    }

    /// Where the line `origin + s * direction` meets the surface within `reach` of `origin`
    /// (on either side), the crossing nearest `origin` first.
    pub fn line_hit(&self, origin: Vec3, direction: Vec3, reach: f32) -> Option<SurfacePoint> {
        let direction = direction.normalize_or_zero();
        if direction == Vec3::ZERO {
            return None;
        }
        // Triangles the segment can cross have a vertex within reach of some point of it;
        // covering the segment with balls of radius `reach` centred on three points of it
        // (ends and middle, each ball reaching past the next centre) finds them all, as long
        // as no triangle has an edge longer than `reach`.
        let mut triangles: Vec<u32> = [-0.5f32, 0.5]
            .iter()
            .flat_map(|&s| self.triangles_near(origin + direction * (s * reach), reach))
            .collect();
        triangles.sort_unstable();
        triangles.dedup();
        triangles
            .iter()
            .filter_map(|&t| {
                let [a, b, c] = self.corners(t);
                let (s, barycentric) = line_triangle(origin, direction, a, b, c)?;
                let position = origin + direction * s;
                let point = SurfacePoint {
                    triangle: t,
                    barycentric,
                    position,
                };
                (s.abs() <= reach).then_some((s.abs(), point))
            })
            .min_by(|x, y| x.0.total_cmp(&y.0))
            .map(|(_, point)| point)
    }

    /// A vertex as a surface point (on any of its triangles).
    pub fn vertex_point(&self, v: u32) -> SurfacePoint {
        let position = self.positions[v as usize];
        let Some(&t) = self.topology.vertex_faces(v as usize).first() else {
            return SurfacePoint {
                triangle: u32::MAX,
                barycentric: [1.0, 0.0, 0.0],
                position,
            };
        };
        let corner = self.topology.triangles()[t as usize]
            .iter()
            .position(|&u| u == v);
        let mut barycentric = [0.0; 3];
        barycentric[corner.unwrap_or(0)] = 1.0;
        SurfacePoint {
            triangle: t,
            barycentric,
            position,
        }
    }
}

/// Barycentric weights of the point of triangle `abc` closest to `p` (Ericson, Real-Time
/// Collision Detection, 5.1.5): Voronoi regions of the vertices, then of the edges, else the
/// interior. Hand-written: glam has no such query and it is twenty lines.
pub(crate) fn closest_on_triangle(p: Vec3, a: Vec3, b: Vec3, c: Vec3) -> [f32; 3] {
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(ap), ac.dot(ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return [1.0, 0.0, 0.0];
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(bp), ac.dot(bp));
    if d3 >= 0.0 && d4 <= d3 {
        return [0.0, 1.0, 0.0];
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let s = d1 / (d1 - d3);
        return [1.0 - s, s, 0.0];
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(cp), ac.dot(cp));
    if d6 >= 0.0 && d5 <= d6 {
        return [0.0, 0.0, 1.0];
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let s = d2 / (d2 - d6);
        return [1.0 - s, 0.0, s];
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && d4 - d3 >= 0.0 && d5 - d6 >= 0.0 {
        let s = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return [0.0, 1.0 - s, s];
    }
    let denominator = va + vb + vc;
    if denominator.abs() <= f32::MIN_POSITIVE {
        return [1.0, 0.0, 0.0]; // a degenerate triangle: its vertices were already considered
    }
    let (v, w) = (vb / denominator, vc / denominator);
    [1.0 - v - w, v, w]
}

/// Where the line `origin + s * direction` crosses triangle `abc`: the signed parameter `s`
/// and the barycentric weights (Möller and Trumbore 1997, without the `s >= 0` test: a line,
/// not a ray). None when the line misses or runs parallel to the triangle.
pub(crate) fn line_triangle(
    origin: Vec3,
    direction: Vec3,
    a: Vec3,
    b: Vec3,
    c: Vec3,
) -> Option<(f32, [f32; 3])> {
    let (e1, e2) = (b - a, c - a);
    let p = direction.cross(e2);
    let determinant = e1.dot(p);
    if determinant.abs() <= 1e-12 * e1.length_squared().max(e2.length_squared()) {
        return None;
    }
    let inverse = 1.0 / determinant;
    let t = origin - a;
    let u = t.dot(p) * inverse;
    let q = t.cross(e1);
    let v = direction.dot(q) * inverse;
    // A small tolerance so that a line through an edge hits one of its two triangles.
    const EDGE: f32 = -1e-6;
    if u < EDGE || v < EDGE || u + v > 1.0 - EDGE {
        return None;
    }
    Some((e2.dot(q) * inverse, [1.0 - u - v, u, v]))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(n: u32, spacing: f32) -> (Vec<Vec3>, Topology) {
        let positions: Vec<Vec3> = (0..n * n)
            .map(|i| Vec3::new((i % n) as f32 * spacing, (i / n) as f32 * spacing, 0.0))
            .collect();
        let triangles: Vec<[u32; 3]> = (0..(n - 1) * n)
            .filter(|i| i % n != n - 1)
            .flat_map(|i| [[i, i + 1, i + n + 1], [i, i + n + 1, i + n]])
            .collect();
        let topology = Topology::new(positions.len(), &triangles);
        (positions, topology)
    }

    #[test]
    fn closest_point_on_a_triangle_in_every_region() {
        let (a, b, c) = (Vec3::ZERO, Vec3::X, Vec3::Y);
        let cases = [
            (Vec3::new(0.2, 0.2, 1.0), Vec3::new(0.2, 0.2, 0.0)), // interior
            (Vec3::new(-1.0, -1.0, 0.5), a),                      // vertex regions
            (Vec3::new(2.0, -0.5, 0.0), b),
            (Vec3::new(-0.2, 3.0, 0.0), c),
            (Vec3::new(0.5, -1.0, 0.0), Vec3::new(0.5, 0.0, 0.0)), // edge regions
            (Vec3::new(-1.0, 0.5, 0.0), Vec3::new(0.0, 0.5, 0.0)),
            (Vec3::new(1.0, 1.0, 0.0), Vec3::new(0.5, 0.5, 0.0)),
        ];
        for (p, expected) in cases {
            let w = closest_on_triangle(p, a, b, c);
            let q = a * w[0] + b * w[1] + c * w[2];
            assert!(q.distance(expected) < 1e-6, "{p}: {q}");
            assert!((w.iter().sum::<f32>() - 1.0).abs() < 1e-6);
        }
    }

    #[test]
    fn closest_surface_point_lies_between_vertices() {
        let (positions, topology) = grid(10, 1.0);
        let surface = Surface::new(&positions, &topology);
        let hit = surface.closest_point(Vec3::new(3.3, 4.6, 2.0));
        assert!(
            hit.position.distance(Vec3::new(3.3, 4.6, 0.0)) < 1e-5,
            "{hit:?}"
        );
        let [a, b, c] = surface.corners(hit.triangle);
        let q = a * hit.barycentric[0] + b * hit.barycentric[1] + c * hit.barycentric[2];
        assert!(q.distance(hit.position) < 1e-5);
    }

    #[test]
    fn a_line_meets_the_surface_on_either_side_of_its_origin() {
        let (positions, topology) = grid(10, 1.0);
        let surface = Surface::new(&positions, &topology);
        let oblique = Vec3::new(0.3, 0.1, 1.0);
        for origin in [Vec3::new(4.25, 5.5, 1.5), Vec3::new(4.25, 5.5, -1.5)] {
            let hit = surface
                .line_hit(origin, oblique, 3.0)
                .expect("crosses the plane");
            let expected = origin - oblique * (origin.z / oblique.z);
            assert!(
                hit.position.distance(expected) < 1e-5,
                "{hit:?} vs {expected}"
            );
        }
        // Out of reach, or running alongside: no crossing.
        assert!(
            surface
                .line_hit(Vec3::new(4.0, 4.0, 5.0), Vec3::Z, 3.0)
                .is_none()
        );
        assert!(
            surface
                .line_hit(Vec3::new(4.0, 4.0, 0.5), Vec3::X, 3.0)
                .is_none()
        );
    }

    #[test]
    fn lines_through_edges_and_vertices_still_hit() {
        let (positions, topology) = grid(6, 1.0);
        let surface = Surface::new(&positions, &topology);
        for origin in [
            Vec3::new(2.0, 2.0, 1.0),
            Vec3::new(2.5, 2.5, 1.0),
            Vec3::new(2.0, 2.5, 1.0),
        ] {
            let hit = surface.line_hit(origin, -Vec3::Z, 2.0).expect("hits");
            assert!(hit.position.distance(origin.with_z(0.0)) < 1e-5);
        }
    }
}
