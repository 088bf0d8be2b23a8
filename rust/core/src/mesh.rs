//! The mesh model: what a scan is once it has been checked.
//!
//! Scans arrive as polygons (Blender's quads and n-gons, OBJ faces of any size) with optional
//! per-corner attributes such as UVs. Geometry works on triangles, so the mesh keeps both: the
//! polygons exactly as given, and triangles that each remember the polygon and the corners they
//! were cut from. That map is what lets a result found on a triangle be reported on the user's
//! own faces, and what lets UVs survive the trip.

use glam::{Vec2, Vec3};

use crate::error::MeshError;

/// Indices are stored as `u32`; counts beyond it are refused rather than truncated.
const INDEX_LIMIT: usize = u32::MAX as usize;

/// Faces as Blender stores them: polygon `p` is the run of corners
/// `loop_start[p] .. loop_start[p] + loop_total[p]`, and each corner names a vertex.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Polygons {
    pub loop_start: Vec<u32>,
    pub loop_total: Vec<u32>,
    pub corner_vert: Vec<u32>,
}

impl Polygons {
    /// Polygons from a triangle list, corners laid out three by three.
    pub fn from_triangles(triangles: &[[u32; 3]]) -> Self {
        Self::from_lists(triangles.iter())
    }

    /// Polygons from one vertex list per face.
    pub fn from_lists<L: AsRef<[u32]>>(faces: impl IntoIterator<Item = L>) -> Self {
        let mut polygons = Self::default();
        for face in faces {
            polygons.push(face.as_ref());
        }
        polygons
    }

    /// Appends one polygon after the existing ones.
    pub fn push(&mut self, vertices: &[u32]) {
        self.loop_start.push(self.corner_vert.len() as u32);
        self.loop_total.push(vertices.len() as u32);
        self.corner_vert.extend_from_slice(vertices);
    }

    /// Polygons from signed arrays (what numpy and Blender hand over), refusing negative
    /// entries with the position of the first one instead of wrapping them around.
    pub fn from_signed(
        loop_start: &[i64],
        loop_total: &[i64],
        corner_vert: &[i64],
        vertex_count: usize,
    ) -> Result<Self, MeshError> {
        if loop_total.len() != loop_start.len() {
            return Err(MeshError::LengthMismatch {
                what: "loop_total",
                got: loop_total.len(),
                expected: loop_start.len(),
            });
        }
        Ok(Self {
            loop_start: to_unsigned("loop_start", loop_start)?,
            loop_total: to_unsigned("loop_total", loop_total)?,
            corner_vert: to_unsigned_vertices(corner_vert, loop_start, loop_total, vertex_count)?,
        })
    }

    /// Number of polygons.
    pub fn len(&self) -> usize {
        self.loop_start.len()
    }

    pub fn is_empty(&self) -> bool {
        self.loop_start.is_empty()
    }

    /// Corner indices of polygon `p`.
    pub fn corner_range(&self, p: usize) -> std::ops::Range<usize> {
        let start = self.loop_start[p] as usize;
        start..start + self.loop_total[p] as usize
    }

    /// Vertex indices of polygon `p`, in order.
    pub fn vertices(&self, p: usize) -> &[u32] {
        &self.corner_vert[self.corner_range(p)]
    }
}

fn to_unsigned(what: &'static str, values: &[i64]) -> Result<Vec<u32>, MeshError> {
    values
        .iter()
        .enumerate()
        .map(|(index, &value)| {
            u32::try_from(value).map_err(|_| {
                if value < 0 {
                    MeshError::NegativeValue { what, index, value }
                } else {
                    MeshError::ValueTooLarge {
                        what,
                        index,
                        value,
                        limit: INDEX_LIMIT,
                    }
                }
            })
        })
        .collect()
}

/// Corner vertices get the polygon-level message users understand ("polygon 17 refers to
/// vertex -1"), so a bad entry is traced back to the polygon that holds it.
fn to_unsigned_vertices(
    corner_vert: &[i64],
    loop_start: &[i64],
    loop_total: &[i64],
    vertex_count: usize,
) -> Result<Vec<u32>, MeshError> {
    let valid = 0..(vertex_count.min(INDEX_LIMIT) as i64);
    match corner_vert.iter().position(|v| !valid.contains(v)) {
        None => Ok(corner_vert.iter().map(|&v| v as u32).collect()),
        Some(corner) => {
            let polygon = loop_start
                .iter()
                .zip(loop_total)
                .position(|(&s, &t)| s <= corner as i64 && (corner as i64) < s.saturating_add(t))
                .unwrap_or(0);
            Err(MeshError::VertexOutOfRange {
                polygon,
                vertex: corner_vert[corner],
                vertex_count,
            })
        }
    }
}

/// A checked scan: finite positions, polygons of at least three distinct in-range vertices,
/// and their triangulation.
#[derive(Clone, Debug, PartialEq)]
pub struct Mesh {
    positions: Vec<Vec3>,
    polygons: Polygons,
    corner_uvs: Option<Vec<Vec2>>,
    triangles: Vec<[u32; 3]>,
    triangle_corners: Vec<[u32; 3]>,
    triangle_polygon: Vec<u32>,
}

impl Mesh {
    /// Checks the arrays and triangulates every polygon.
    pub fn from_polygons(
        positions: Vec<Vec3>,
        polygons: Polygons,
        corner_uvs: Option<Vec<Vec2>>,
    ) -> Result<Self, MeshError> {
        check_positions(&positions)?;
        check_polygons(&polygons, positions.len())?;
        check_used_positions_are_finite(&positions, &polygons)?;
        if let Some(uvs) = &corner_uvs {
            check_uvs(uvs, polygons.corner_vert.len())?;
        }
        let (triangle_corners, triangle_polygon) = triangulate(&positions, &polygons);
        // Every stage needs a surface; polygons that are all degenerate have none.
        if triangle_corners.is_empty() {
            return Err(MeshError::NoSurface {
                polygons: polygons.len(),
            });
        }
        let triangles = triangle_corners
            .iter()
            .map(|c| c.map(|corner| polygons.corner_vert[corner as usize]))
            .collect();
        Ok(Self {
            positions,
            polygons,
            corner_uvs,
            triangles,
            triangle_corners,
            triangle_polygon,
        })
    }

    /// A mesh made of triangles only.
    pub fn from_triangles(positions: Vec<Vec3>, triangles: &[[u32; 3]]) -> Result<Self, MeshError> {
        Self::from_polygons(positions, Polygons::from_triangles(triangles), None)
    }

    pub fn positions(&self) -> &[Vec3] {
        &self.positions
    }

    pub fn polygons(&self) -> &Polygons {
        &self.polygons
    }

    /// UV per corner (same numbering as `polygons().corner_vert`), when the input had them.
    pub fn corner_uvs(&self) -> Option<&[Vec2]> {
        self.corner_uvs.as_deref()
    }

    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.triangles
    }

    /// For each triangle, the three input corners it was cut from.
    pub fn triangle_corners(&self) -> &[[u32; 3]] {
        &self.triangle_corners
    }

    /// For each triangle, the input polygon it belongs to.
    pub fn triangle_polygon(&self) -> &[u32] {
        &self.triangle_polygon
    }

    pub fn vertex_count(&self) -> usize {
        self.positions.len()
    }

    pub fn polygon_count(&self) -> usize {
        self.polygons.len()
    }

    pub fn triangle_count(&self) -> usize {
        self.triangles.len()
    }

    /// The power of two nearest the mesh's size (the largest extent of the box round the
    /// vertices its faces use): the estimate and the cleanup work on the mesh divided by it.
    pub fn working_unit(&self) -> f32 {
        let (mut low, mut high) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
        for &v in self.triangles().iter().flatten() {
            let p = self.positions()[v as usize];
            low = low.min(p);
            high = high.max(p);
        }
        let extent = (high - low).max_element();
        if !(extent.is_finite() && extent > 0.0) {
            return 1.0;
        }
        // Clamped so that the unit and its inverse are finite normal floats.
        2f32.powi(extent.log2().round().clamp(-120.0, 120.0) as i32)
    }

    /// The same mesh with every position multiplied by `factor`: exactly, when it is a power
    /// of two (and nothing overflows).
    pub fn scaled(&self, factor: f32) -> Self {
        Self {
            positions: self.positions.iter().map(|&p| p * factor).collect(),
            polygons: self.polygons.clone(),
            corner_uvs: self.corner_uvs.clone(),
            triangles: self.triangles.clone(),
            triangle_corners: self.triangle_corners.clone(),
            triangle_polygon: self.triangle_polygon.clone(),
        }
    }

    /// The three corner positions of triangle `t`.
    pub fn triangle_points(&self, t: usize) -> [Vec3; 3] {
        self.triangles[t].map(|v| self.positions[v as usize])
    }
}

fn check_positions(positions: &[Vec3]) -> Result<(), MeshError> {
    if positions.is_empty() {
        return Err(MeshError::NoVertices);
    }
    if positions.len() > INDEX_LIMIT {
        return Err(MeshError::TooLarge {
            what: "vertices",
            count: positions.len(),
            limit: INDEX_LIMIT,
        });
    }
    Ok(())
}

/// Refuses a non-finite coordinate on a vertex that a face uses. Vertices no face uses are
/// never computed with (the cleanup drops them first and counts them as unreferenced), and
/// exporters leave NaN in such placeholders: a scan is not refused for them.
fn check_used_positions_are_finite(
    positions: &[Vec3],
    polygons: &Polygons,
) -> Result<(), MeshError> {
    if positions.iter().all(|p| p.is_finite()) {
        return Ok(());
    }
    let mut used = vec![false; positions.len()];
    for &v in &polygons.corner_vert {
        used[v as usize] = true;
    }
    let bad = |v: usize| used[v] && !positions[v].is_finite();
    let Some(vertex) = (0..positions.len()).find(|&v| bad(v)) else {
        return Ok(());
    };
    let p = positions[vertex];
    Err(MeshError::NonFiniteVertex {
        vertex,
        x: p.x,
        y: p.y,
        z: p.z,
        count: (0..positions.len()).filter(|&v| bad(v)).count(),
    })
}

fn check_polygons(polygons: &Polygons, vertex_count: usize) -> Result<(), MeshError> {
    if polygons.is_empty() {
        return Err(MeshError::NoFaces);
    }
    if polygons.loop_total.len() != polygons.loop_start.len() {
        return Err(MeshError::LengthMismatch {
            what: "loop_total",
            got: polygons.loop_total.len(),
            expected: polygons.loop_start.len(),
        });
    }
    let corner_count = polygons.corner_vert.len();
    for (polygon, (&start, &total)) in polygons
        .loop_start
        .iter()
        .zip(&polygons.loop_total)
        .enumerate()
    {
        let end = start as u64 + total as u64;
        if end > corner_count as u64 {
            return Err(MeshError::CornersOutOfRange {
                polygon,
                start: start as u64,
                end,
                corner_count,
            });
        }
        if total < 3 {
            return Err(MeshError::TooFewCorners {
                polygon,
                corners: total,
            });
        }
        let vertices = polygons.vertices(polygon);
        if let Some(&vertex) = vertices.iter().find(|&&v| v as usize >= vertex_count) {
            return Err(MeshError::VertexOutOfRange {
                polygon,
                vertex: vertex as i64,
                vertex_count,
            });
        }
    }
    Ok(())
}

fn check_uvs(uvs: &[Vec2], corner_count: usize) -> Result<(), MeshError> {
    if uvs.len() != corner_count {
        return Err(MeshError::LengthMismatch {
            what: "UVs",
            got: uvs.len(),
            expected: corner_count,
        });
    }
    match uvs.iter().position(|uv| !uv.is_finite()) {
        Some(corner) => Err(MeshError::NonFiniteUv {
            corner,
            u: uvs[corner].x,
            v: uvs[corner].y,
        }),
        None => Ok(()),
    }
}

/// Cuts every polygon into triangles; returns each triangle's corners and polygon.
fn triangulate(positions: &[Vec3], polygons: &Polygons) -> (Vec<[u32; 3]>, Vec<u32>) {
    let triangle_count: usize = polygons.loop_total.iter().map(|&n| n as usize - 2).sum();
    let mut corners = Vec::with_capacity(triangle_count);
    let mut owner = Vec::with_capacity(triangle_count);
    for p in 0..polygons.len() {
        let first = polygons.loop_start[p];
        // Scans are mostly triangles already: no allocation for them.
        if let &[a, b, c] = polygons.vertices(p)
            && distinct([a, b, c])
        {
            corners.push([first, first + 1, first + 2]);
            owner.push(p as u32);
            continue;
        }
        let vertices = polygons.vertices(p);
        let kept = corners_without_repeats(vertices);
        let points: Vec<Vec3> = kept
            .iter()
            .map(|&k| positions[vertices[k as usize] as usize])
            .collect();
        for local in triangulate_polygon(&points) {
            let triangle = local.map(|i| kept[i as usize]);
            if distinct(triangle.map(|k| vertices[k as usize])) {
                corners.push(triangle.map(|k| first + k));
                owner.push(p as u32);
            }
        }
    }
    if polygons.loop_total.contains(&4) {
        split_twin_quads_the_other_way(polygons, &mut corners, &owner);
    }
    (corners, owner)
}

/// The corners (local indices) of a polygon that remain when a corner repeating the vertex
/// before it (cyclically) is dropped: some exporters write a triangle as the quad `a b b c`.
/// A polygon that touches itself elsewhere (`a b c a d e`) keeps both visits; its triangles
/// that would use a vertex twice are dropped after the cut. A polygon with fewer than 3
/// distinct vertices yields no triangle: it is degenerate, and the cleanup would drop it.
fn corners_without_repeats(vertices: &[u32]) -> Vec<u32> {
    let n = vertices.len();
    (0..n)
        .filter(|&k| vertices[k] != vertices[(k + n - 1) % n])
        .map(|k| k as u32)
        .collect()
}

fn distinct([a, b, c]: [u32; 3]) -> bool {
    a != b && b != c && a != c
}

/// Two quads folded around a valence-2 vertex share three vertices; cut both along the
/// diagonal between the shared outer two and they yield the same triangle twice, which reads
/// as a non-manifold edge that the user's mesh does not have. Such quads are cut along their
/// other diagonal instead, through the valence-2 vertex, as Blender does.
fn split_twin_quads_the_other_way(polygons: &Polygons, corners: &mut [[u32; 3]], owner: &[u32]) {
    let vertex_set = |c: &[u32; 3]| {
        let mut v = c.map(|corner| polygons.corner_vert[corner as usize]);
        v.sort_unstable();
        v
    };
    let mut keyed: Vec<([u32; 3], u32)> = corners
        .iter()
        .enumerate()
        .map(|(t, c)| (vertex_set(c), t as u32))
        .collect();
    keyed.sort_unstable();
    let mut twins: Vec<u32> = keyed
        .windows(2)
        .filter(|w| w[0].0 == w[1].0 && owner[w[0].1 as usize] != owner[w[1].1 as usize])
        .flat_map(|w| [owner[w[0].1 as usize], owner[w[1].1 as usize]])
        .filter(|&p| polygons.loop_total[p as usize] == 4)
        .collect();
    twins.sort_unstable();
    twins.dedup();
    for p in twins {
        let first = polygons.loop_start[p as usize];
        // A quad's two triangles are adjacent in `corners`, found by its owner index.
        let at = owner.partition_point(|&o| o < p);
        let [a, b] = [&corners[at], &corners[at + 1]].map(|c| c.map(|corner| corner - first));
        let along_02 = a.contains(&0) && a.contains(&2) && b.contains(&0) && b.contains(&2);
        let other: [[u32; 3]; 2] = if along_02 {
            [[1, 2, 3], [1, 3, 0]]
        } else {
            [[0, 1, 2], [0, 2, 3]]
        };
        corners[at] = other[0].map(|i| first + i);
        corners[at + 1] = other[1].map(|i| first + i);
    }
}

/// Triangles of one polygon as local corner indices.
fn triangulate_polygon(points: &[Vec3]) -> Vec<[u32; 3]> {
    match points.len() {
        0..=2 => Vec::new(),
        3 => vec![[0, 1, 2]],
        4 => split_quad(points),
        _ => ear_clip(points),
    }
}

/// A quad is split along its shorter diagonal (on a curved scan that keeps both halves
/// closest to the surface the four points sample), unless that diagonal runs outside a
/// concave quad: then one half would face backwards, and two quads folded around a
/// valence-2 vertex would both yield the same triangle, making a false non-manifold edge.
fn split_quad(points: &[Vec3]) -> Vec<[u32; 3]> {
    const ALONG_02: [[u32; 3]; 2] = [[0, 1, 2], [0, 2, 3]];
    const ALONG_13: [[u32; 3]; 2] = [[1, 2, 3], [1, 3, 0]];
    let normal = newell_normal(points);
    let faces_forward = |halves: &[[u32; 3]; 2]| {
        halves.iter().all(|t| {
            let [a, b, c] = t.map(|i| points[i as usize]);
            (b - a).cross(c - a).dot(normal) > 0.0
        })
    };
    let shorter_02 = points[0].distance_squared(points[2]) <= points[1].distance_squared(points[3]);
    let (short, long) = if shorter_02 {
        (ALONG_02, ALONG_13)
    } else {
        (ALONG_13, ALONG_02)
    };
    if faces_forward(&short) || !faces_forward(&long) {
        short.to_vec()
    } else {
        long.to_vec()
    }
}

/// Ear clipping in the polygon's best-fit plane, so concave n-gons come out right. O(n^2)
/// for the n-gons a scan or a Blender model has. A polygon too degenerate to have a proper
/// ear still yields n - 2 triangles: the best remaining corner is clipped anyway.
///
/// A self-intersecting or otherwise hostile polygon can make the ear search cubic (a random
/// 8000-gon took seconds, a 100k-gon would take hours), so the search has a budget of point
/// tests: once spent, the rest of the polygon is fanned from its most convex corner in linear
/// time. Ordinary polygons never come near the budget; a convex one reaches it past about
/// 11,000 corners, and fanning it is then exact.
fn ear_clip(points: &[Vec3]) -> Vec<[u32; 3]> {
    let normal = newell_normal(points);
    let (u, v) = normal.normalize_or(Vec3::Z).any_orthonormal_pair();
    let flat: Vec<Vec2> = points
        .iter()
        .map(|p| Vec2::new(p.dot(u), p.dot(v)))
        .collect();
    let mut remaining: Vec<u32> = (0..points.len() as u32).collect();
    let mut triangles = Vec::with_capacity(points.len() - 2);
    let mut budget = EAR_SEARCH_BUDGET;
    while remaining.len() > 3 {
        let n = remaining.len();
        let corner_at = |i: usize| {
            [
                remaining[(i + n - 1) % n],
                remaining[i],
                remaining[(i + 1) % n],
            ]
        };
        let mut ear = None;
        for i in 0..n {
            if budget == 0 {
                fan(&flat, &remaining, &mut triangles);
                return triangles;
            }
            if is_ear(&flat, &remaining, corner_at(i), &mut budget) {
                ear = Some(i);
                break;
            }
        }
        let ear = ear.unwrap_or_else(|| most_convex(&flat, &remaining));
        triangles.push(corner_at(ear));
        remaining.remove(ear);
    }
    triangles.push([remaining[0], remaining[1], remaining[2]]);
    triangles
}

/// A corner is an ear when it turns the polygon's way and no other remaining corner lies in
/// its triangle. Each point test is paid from `budget`.
fn is_ear(flat: &[Vec2], remaining: &[u32], corner: [u32; 3], budget: &mut usize) -> bool {
    *budget = budget.saturating_sub(1);
    let [a, b, c] = corner.map(|k| flat[k as usize]);
    if cross2(b - a, c - b) <= 0.0 {
        return false;
    }
    for &k in remaining {
        if corner.contains(&k) {
            continue;
        }
        *budget = budget.saturating_sub(1);
        if inside_triangle(flat[k as usize], a, b, c) {
            return false;
        }
    }
    true
}

/// Point tests the ear search of one polygon may make (about a tenth of a second).
const EAR_SEARCH_BUDGET: usize = 1 << 26;

/// The remaining polygon as a fan from its most convex corner, in the polygon's order.
fn fan(flat: &[Vec2], remaining: &[u32], triangles: &mut Vec<[u32; 3]>) {
    let n = remaining.len();
    let apex = most_convex(flat, remaining);
    let at = |j: usize| remaining[(apex + j) % n];
    triangles.extend((1..n - 1).map(|j| [at(0), at(j), at(j + 1)]));
}

fn most_convex(flat: &[Vec2], remaining: &[u32]) -> usize {
    let n = remaining.len();
    let turn = |i: usize| {
        let [a, b, c] = [
            remaining[(i + n - 1) % n],
            remaining[i],
            remaining[(i + 1) % n],
        ]
        .map(|k| flat[k as usize]);
        cross2(b - a, c - b)
    };
    (0..n)
        .max_by(|&i, &j| turn(i).total_cmp(&turn(j)))
        .unwrap_or(0)
}

/// Newell's normal: robust for non-planar and concave polygons; its length is twice the area.
pub(crate) fn newell_normal(points: &[Vec3]) -> Vec3 {
    let n = points.len();
    (0..n).fold(Vec3::ZERO, |acc, i| {
        acc + points[i].cross(points[(i + 1) % n])
    })
}

fn cross2(a: Vec2, b: Vec2) -> f32 {
    a.x * b.y - a.y * b.x
}

fn inside_triangle(p: Vec2, a: Vec2, b: Vec2, c: Vec2) -> bool {
    cross2(b - a, p - a) >= 0.0 && cross2(c - b, p - b) >= 0.0 && cross2(a - c, p - c) >= 0.0
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square() -> Vec<Vec3> {
        vec![Vec3::ZERO, Vec3::X, Vec3::new(1.0, 1.0, 0.0), Vec3::Y]
    }

    #[test]
    fn quads_become_two_triangles_that_remember_their_polygon() {
        let mesh =
            Mesh::from_polygons(square(), Polygons::from_lists([[0u32, 1, 2, 3]]), None).unwrap();
        assert_eq!(mesh.triangle_count(), 2);
        assert_eq!(mesh.triangle_polygon(), &[0, 0]);
        let used: std::collections::BTreeSet<u32> =
            mesh.triangle_corners().iter().flatten().copied().collect();
        assert_eq!(used.len(), 4);
    }

    #[test]
    fn concave_quad_is_split_through_its_reflex_corner() {
        // A dart: corner 2 points inward, so only the diagonal 0-2 lies inside, even though
        // 1-3 is shorter.
        let arrow = [(0., 0.), (2., -0.5), (1.9, 0.), (2., 0.5)]
            .map(|(x, y)| Vec3::new(x, y, 0.0))
            .to_vec();
        let mesh =
            Mesh::from_polygons(arrow, Polygons::from_lists([[0u32, 1, 2, 3]]), None).unwrap();
        for t in 0..2 {
            let [a, b, c] = mesh.triangle_points(t);
            assert!((b - a).cross(c - a).z > 0.0, "triangle {t} faces backwards");
        }
    }

    #[test]
    fn quads_folded_around_a_valence_two_vertex_make_no_twin_triangles() {
        // Vertex 1 has only the two quads around it, and 0-2 is each quad's shorter
        // diagonal; cutting both along it would give triangle 0-1-2 twice.
        let points = [
            (0., 0., 0.),
            (0.25, 0., 0.3),
            (0.5, 0., 0.),
            (0.25, -2., 0.),
            (0.25, 2., 0.),
        ]
        .map(|(x, y, z)| Vec3::new(x, y, z))
        .to_vec();
        let quads = Polygons::from_lists([[0u32, 3, 2, 1], [0, 1, 2, 4]]);
        let mesh = Mesh::from_polygons(points, quads, None).unwrap();
        let topology = crate::topology::Topology::new(5, mesh.triangles());
        assert!(
            topology.non_manifold_edges().is_empty(),
            "{:?}",
            mesh.triangles()
        );
    }

    #[test]
    fn concave_ngon_is_triangulated_inside_its_outline() {
        // An L shape: fan triangulation from corner 0 would put a triangle outside it.
        let l = [(0., 0.), (2., 0.), (2., 1.), (1., 1.), (1., 2.), (0., 2.)]
            .map(|(x, y)| Vec3::new(x, y, 0.0))
            .to_vec();
        let mesh =
            Mesh::from_polygons(l, Polygons::from_lists([[0u32, 1, 2, 3, 4, 5]]), None).unwrap();
        assert_eq!(mesh.triangle_count(), 4);
        let area: f32 = (0..4)
            .map(|t| {
                let [a, b, c] = mesh.triangle_points(t);
                0.5 * (b - a).cross(c - a).z
            })
            .sum();
        assert!(
            (area - 3.0).abs() < 1e-5,
            "triangles cover {area}, the L covers 3"
        );
    }

    #[test]
    fn errors_name_the_offending_polygon_and_vertex() {
        let err = Mesh::from_triangles(square(), &[[0, 1, 9]]).unwrap_err();
        assert_eq!(
            err.to_string(),
            "polygon 0 refers to vertex 9 but the mesh has 4 vertices"
        );
        let err = Mesh::from_triangles(vec![Vec3::ZERO], &[]).unwrap_err();
        assert_eq!(err, MeshError::NoFaces);
        let err = Mesh::from_triangles(vec![], &[]).unwrap_err();
        assert_eq!(err, MeshError::NoVertices);
        let mut nan = square();
        nan[2].y = f32::NAN;
        let err = Mesh::from_triangles(nan, &[[0, 1, 2]]).unwrap_err();
        assert!(matches!(
            err,
            MeshError::NonFiniteVertex {
                vertex: 2,
                count: 1,
                ..
            }
        ));
    }

    #[test]
    fn non_finite_vertices_no_face_uses_are_not_refused() {
        let mut positions = square();
        positions[3] = Vec3::NAN;
        let mesh = Mesh::from_triangles(positions.clone(), &[[0, 1, 2]]).unwrap();
        assert_eq!(mesh.vertex_count(), 4);
        positions[1].x = f32::INFINITY;
        let err = Mesh::from_triangles(positions, &[[0, 1, 2]]).unwrap_err();
        assert!(matches!(
            err,
            MeshError::NonFiniteVertex {
                vertex: 1,
                count: 1,
                ..
            }
        ));
    }

    #[test]
    fn signed_input_is_refused_where_negative() {
        let err = Polygons::from_signed(&[0], &[3], &[0, -1, 2], 4).unwrap_err();
        assert!(matches!(
            err,
            MeshError::VertexOutOfRange {
                polygon: 0,
                vertex: -1,
                ..
            }
        ));
        let err = Polygons::from_signed(&[0, -3], &[3, 3], &[0, 1, 2], 4).unwrap_err();
        assert!(matches!(
            err,
            MeshError::NegativeValue {
                what: "loop_start",
                index: 1,
                ..
            }
        ));

        let err = Polygons::from_signed(&[0, 3], &[3, 1 << 40], &[0, 1, 2], 4).unwrap_err();
        assert_eq!(
            err.to_string(),
            "loop_total entry 1 is 1099511627776, more than fidmark's limit of 4294967295"
        );
    }

    /// Corners scattered at random (xorshift), so the polygon crosses itself everywhere.
    fn scattered(n: usize) -> Vec<Vec3> {
        let mut state = 0x9E37_79B9_7F4A_7C15u64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 40) as f32 / (1u64 << 24) as f32
        };
        (0..n).map(|_| Vec3::new(next(), next(), 0.0)).collect()
    }

    #[test]
    fn huge_self_intersecting_polygon_is_triangulated_in_bounded_time() {
        // Almost no corner of such a polygon is an ear, so the plain ear search was cubic:
        // a random 8000-gon took 8 s, so a 20000-gon about two minutes.
        let n = 20_000;
        let started = std::time::Instant::now();
        let corners: Vec<u32> = (0..n as u32).collect();
        let mesh =
            Mesh::from_polygons(scattered(n), Polygons::from_lists([corners]), None).unwrap();
        assert_eq!(mesh.triangle_count(), n - 2);
        for t in mesh.triangles() {
            assert!(t[0] != t[1] && t[1] != t[2] && t[0] != t[2], "{t:?}");
        }
        let mut used: Vec<u32> = mesh.triangles().iter().flatten().copied().collect();
        used.sort_unstable();
        used.dedup();
        assert_eq!(used.len(), n, "every corner is in some triangle");
        let seconds = started.elapsed().as_secs_f64();
        assert!(seconds < 30.0, "took {seconds:.1} s");
    }

    #[test]
    fn huge_convex_polygon_is_still_cut_inside_its_outline() {
        // Past the search budget the rest is fanned from a convex corner: exact for a convex
        // polygon, so the triangles cover the disc once.
        let n = 20_000;
        let circle: Vec<Vec3> = (0..n)
            .map(|i| {
                let a = std::f32::consts::TAU * i as f32 / n as f32;
                Vec3::new(a.cos(), a.sin(), 0.0)
            })
            .collect();
        let corners: Vec<u32> = (0..n as u32).collect();
        let mesh = Mesh::from_polygons(circle, Polygons::from_lists([corners]), None).unwrap();
        assert_eq!(mesh.triangle_count(), n - 2);
        let mut area = 0.0f64;
        for t in 0..mesh.triangle_count() {
            let [a, b, c] = mesh.triangle_points(t);
            let twice = (b - a).cross(c - a).z;
            // f32 noise aside (neighbouring corners are 3e-4 apart on the unit circle).
            assert!(twice > -1e-9, "triangle {t} faces backwards ({twice})");
            area += 0.5 * twice as f64;
        }
        assert!((area - std::f64::consts::PI).abs() < 1e-3, "area {area}");
    }

    #[test]
    fn a_polygon_repeating_a_vertex_keeps_its_distinct_corners() {
        // A triangle written as the quad `0 1 1 2`, a triangle with a vertex twice, and a
        // polygon of one vertex: the first is the triangle it means, the others yield none;
        // a mesh of nothing but those has no surface.
        let polygons = Polygons::from_lists([vec![0, 1, 1, 2], vec![0, 2, 2], vec![3, 3, 3]]);
        let mesh = Mesh::from_polygons(square(), polygons, None).unwrap();
        assert_eq!(mesh.triangles(), &[[0, 1, 2]]);
        assert_eq!(mesh.triangle_polygon(), &[0]);
        assert_eq!(
            mesh.polygons().len(),
            3,
            "the input's polygons are kept as they were"
        );
        let degenerate = Polygons::from_lists([vec![0, 2, 2], vec![3, 3, 3]]);
        let err = Mesh::from_polygons(square(), degenerate, None).unwrap_err();
        assert_eq!(err, MeshError::NoSurface { polygons: 2 });
        // A long polygon pinched at one vertex (it visits vertex 5 twice): every triangle
        // it is cut into has three distinct vertices.
        let mut corners: Vec<u32> = (0..1000).collect();
        corners[950] = 5;
        let mesh =
            Mesh::from_polygons(scattered(1000), Polygons::from_lists([corners]), None).unwrap();
        assert!(!mesh.triangles().is_empty());
        assert!(mesh.triangles().iter().all(|&t| distinct(t)));
    }

    #[test]
    fn polygon_runs_past_the_corner_array() {
        let polygons = Polygons {
            loop_start: vec![0, 2],
            loop_total: vec![3, 3],
            corner_vert: vec![0, 1, 2, 3],
        };
        let err = Mesh::from_polygons(square(), polygons, None).unwrap_err();
        assert_eq!(
            err.to_string(),
            "polygon 1 uses corners 2..5 but the mesh has only 4 corners"
        );
    }
}
