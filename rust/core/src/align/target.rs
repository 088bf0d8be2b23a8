//! What a scan is aligned to: the template's points in a k-d tree, and its face region.

use glam::{DMat3, DVec3, Vec3};
use kiddo::SquaredEuclidean;
use kiddo::immutable::float::kdtree::ImmutableKdTree;

use super::{AlignError, Normalisation, check_points, search};
use crate::cleanup::normals::vertex_normals;
use crate::mesh::Mesh;
use crate::surface::closest_on_triangle;
use crate::topology::Topology;

/// A k-d tree over 3-D points, items numbered as the input slice.
pub(crate) type PointTree = ImmutableKdTree<f32, u32, 3, 32>;

pub(crate) fn point_tree(points: &[Vec3]) -> PointTree {
    let coordinates: Vec<[f32; 3]> = points.iter().map(|p| p.to_array()).collect();
    PointTree::new_from_slice(&coordinates)
}

/// Squared distance to, and index of, the closest point of `tree`.
pub(crate) fn closest(tree: &PointTree, p: Vec3) -> (f32, u32) {
    let found = tree.nearest_one::<SquaredEuclidean>(&p.to_array());
    (found.distance, found.item)
}

/// A close point of `tree`, not always the closest: the best of the one leaf bucket the query
/// falls in. An order of magnitude cheaper than [`closest`] for queries far from the points,
/// which is where every wrong start of the global search puts them.
pub(crate) fn close(tree: &PointTree, p: Vec3) -> (f32, u32) {
    let found = tree.approx_nearest_one::<SquaredEuclidean>(&p.to_array());
    (found.distance, found.item)
}

/// The template side of an alignment, built once and reused for every scan.
///
/// The *region* is the part of the template a face scan is expected to cover (the face, not
/// the back of the head or the eyeballs). Its centroid and RMS radius set the pre-scale, so a
/// face-only scan starts at the right size against a whole-head template, and its coverage by
/// the aligned scan is part of the confidence. Without a region the whole template is used.
pub struct AlignTarget {
    /// Template points, normalised.
    pub(crate) points: Vec<Vec3>,
    pub(crate) tree: PointTree,
    /// The template's triangles, when it is a mesh: pairs then land on the surface, not only
    /// on its vertices.
    pub(crate) surface: Option<Topology>,
    /// Region points, normalised (a subsample of at most [`search::COVERAGE_POINTS`]).
    pub(crate) region: Vec<Vec3>,
    /// Template coordinates -> normalised coordinates (centroid and RMS radius of the region).
    pub(crate) normalisation: Normalisation,
    /// The region's axis of least spread, normalised: a face's depth (forward) axis.
    pub(crate) depth_axis: DVec3,
    /// Area-weighted vertex normals of the template surface, normalised (empty without a
    /// surface).
    pub(crate) normals: Vec<Vec3>,
}

impl AlignTarget {
    /// A target from template points and, optionally, the indices of its face region.
    pub fn new(points: &[Vec3], region: Option<&[u32]>) -> Result<Self, AlignError> {
        check_points(points, "template", search::MIN_POINTS)?;
        let region_points: Vec<Vec3> = match region {
            None => points.to_vec(),
            Some(indices) => indices
                .iter()
                .map(|&i| {
                    points
                        .get(i as usize)
                        .copied()
                        .ok_or(AlignError::RegionOutOfRange {
                            index: i as usize,
                            count: points.len(),
                        })
                })
                .collect::<Result<_, _>>()?,
        };
        check_points(&region_points, "template region", search::MIN_POINTS)?;
        let normalisation = Normalisation::of(&region_points, "template region")?;
        let normalised = normalisation.apply(points);
        let region = search::subsample(
            &normalisation.apply(&region_points),
            search::COVERAGE_POINTS,
            1,
        );
        Ok(Self {
            tree: point_tree(&normalised),
            points: normalised,
            surface: None,
            depth_axis: least_spread_axis(&region),
            region,
            normalisation,
            normals: Vec::new(),
        })
    }

    /// A target from a mesh; `region` (vertex indices) as in [`AlignTarget::new`]. Scan points
    /// are paired with the closest point of the template's surface.
    pub fn from_mesh(mesh: &Mesh, region: Option<&[u32]>) -> Result<Self, AlignError> {
        let mut target = Self::new(mesh.positions(), region)?;
        target.surface = Some(Topology::new(mesh.vertex_count(), mesh.triangles()));
        // For the polish's sliding hops (`search::sliding_hops`).
        target.normals = vertex_normals(&target.points, mesh.triangles());
        Ok(target)
    }

    /// Squared distance to, and position of, the closest template point to `p`: on the surface
    /// when there is one (among the triangles around the closest vertex, which is where the
    /// closest surface point lies unless the surface folds back within one edge length).
    ///
    /// Tried and not kept: finding the closest vertex by walking from each scan point's closest
    /// vertex at the previous ICP iteration (steps to the closest closer neighbour) instead of
    /// searching the tree. It halved the alignment of a 100k-point scan (`profile_align`
    /// dense: 527 -> 251 ms, the pose within 0.02 degrees), but the walk stops short where the
    /// surface turns back, and on the ICT scenario tests (run partly) at least six clean poses
    /// then ended 2.9 to 3.9 degrees off with full confidence. With the tree as a fallback
    /// wherever the walk ended farther than two mean edge lengths from the point, dense took
    /// 339 ms and the hair scenario still landed 200 of 200, but the 30%-cut one lost at least
    /// 13 poses in its first 16 actors, most 3 to 6 degrees off and reported as success: its
    /// hops are ranked by objectives that the short walks spoil.
    pub(crate) fn closest_point(&self, p: Vec3) -> (f32, Vec3) {
        let (distance, vertex) = closest(&self.tree, p);
        let vertex_point = self.points[vertex as usize];
        let Some(surface) = &self.surface else {
            return (distance, vertex_point);
        };
        surface
            .vertex_faces(vertex as usize)
            .iter()
            .fold((distance, vertex_point), |best, &t| {
                let [a, b, c] = surface.triangles()[t as usize].map(|v| self.points[v as usize]);
                let w = closest_on_triangle(p, a, b, c);
                let q = a * w[0] + b * w[1] + c * w[2];
                let d = q.distance_squared(p);
                if d < best.0 { (d, q) } else { best }
            })
    }

    /// Number of template points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }
}

/// The eigenvector of the smallest eigenvalue of the points' covariance (about the origin,
/// where the normalised region is centred): power iteration on `trace * I - C`, whose
/// largest eigenvector it is.
fn least_spread_axis(points: &[Vec3]) -> DVec3 {
    let covariance = points.iter().fold(DMat3::ZERO, |c, p| {
        let p = p.as_dvec3();
        c + DMat3::from_cols(p * p.x, p * p.y, p * p.z)
    }) / points.len() as f64;
    let trace = covariance.x_axis.x + covariance.y_axis.y + covariance.z_axis.z;
    let flipped = DMat3::from_diagonal(DVec3::splat(trace)) - covariance;
    let mut axis = DVec3::new(0.3, 0.5, 0.8).normalize();
    for _ in 0..200 {
        axis = (flipped * axis).normalize_or(DVec3::Z);
    }
    axis
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pairs_land_between_vertices_on_a_mesh() {
        let grid: Vec<Vec3> = (0..100)
            .map(|i| Vec3::new((i % 10) as f32, (i / 10) as f32, 0.0))
            .collect();
        let triangles: Vec<[u32; 3]> = (0..81)
            .filter(|i| i % 10 != 9)
            .flat_map(|i| [[i, i + 1, i + 11], [i, i + 11, i + 10]])
            .collect();
        let mesh = Mesh::from_triangles(grid, &triangles).unwrap();
        let target = AlignTarget::from_mesh(&mesh, None).unwrap();
        // A point just above the middle of a cell is on the surface, not on a vertex.
        let above = target
            .normalisation
            .forward
            .apply(Vec3::new(4.5, 4.4, 0.01));
        let (distance, _) = target.closest_point(above);
        let scale = target.normalisation.forward.scale as f32;
        assert!(target.depth_axis.abs().dot(DVec3::Z) > 0.999);
        assert!(
            distance.sqrt() < 0.011 * scale,
            "{}",
            distance.sqrt() / scale
        );
    }
}
