//! What a scan is aligned to: the template's points in a k-d tree, and its face region.

use glam::{DMat3, DVec3, Vec3};
use kiddo::SquaredEuclidean;
use kiddo::immutable::float::kdtree::ImmutableKdTree;
use std::sync::atomic::{AtomicU32, Ordering};

use super::{AlignError, Normalisation, check_points, search};
use crate::cleanup::normals::vertex_normals;
use crate::mesh::Mesh;
use crate::surface::closest_on_triangle;
use crate::topology::Topology;

/// No closest vertex known yet (see [`AlignTarget::closest_point_from`]).
pub(crate) const NO_VERTEX: u32 = u32::MAX;
/// No triangle: the closest point is a vertex, or the target has no surface.
pub(crate) const NO_TRIANGLE: u32 = u32::MAX;

/// A query's closest template point, and for how long it stays that.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Closest {
    /// Squared distance from the query.
    pub distance: f32,
    pub point: Vec3,
    /// The closest vertex, whose triangles the point was sought on.
    pub vertex: u32,
    /// The triangle of `vertex`'s that the point lies on, or [`NO_TRIANGLE`].
    pub triangle: u32,
    /// How far the query may move, in any direction, with `vertex` still its closest vertex;
    /// then [`AlignTarget::closest_around`] gives its closest point as a whole search would.
    /// Zero where that is not known.
    pub vertex_steady: f32,
    /// How far it may move with `triangle` still the closest of `vertex`'s triangles too; then
    /// [`AlignTarget::closest_known`] does. At most `vertex_steady`.
    pub steady: f32,
}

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
    /// Each triangle's corners, normalised, side by side: pairing reads a triangle's corners
    /// at every step, and through the triangle's vertex indices that was three scattered reads.
    corners: Vec<[Vec3; 3]>,
    /// Region points, normalised (a subsample of at most [`search::COVERAGE_POINTS`]).
    pub(crate) region: Vec<Vec3>,
    /// How the region's coverage by the aligned scan is judged: from the fraction at which the
    /// pose fails to the one at which it is fully trusted, and what the region is called.
    pub(crate) coverage: CoverageTest,
    /// Template coordinates -> normalised coordinates (centroid and RMS radius of the region).
    pub(crate) normalisation: Normalisation,
    /// The region's axis of least spread, normalised: a face's depth (forward) axis.
    pub(crate) depth_axis: DVec3,
    /// Area-weighted vertex normals of the template surface, normalised (empty without a
    /// surface).
    pub(crate) normals: Vec<Vec3>,
    /// For finding closest vertices by walking the surface (without a surface, none).
    neighbourhoods: Option<Neighbourhoods>,
}

/// Each template vertex's neighbourhood (the vertices up to two edges away), and its
/// *clearance*: a lower bound on the distance from it to every vertex outside that.
///
/// A point `p` whose closest vertex among `v` and `v`'s neighbourhood is `v` itself, at less
/// than half `v`'s clearance, has `v` as its closest vertex of all: any vertex `w` outside is
/// at least `clearance - |p - v| > |p - v|` from it (triangle inequality). So the closest
/// vertex can be found by walking from a good guess (the last iteration's) to a local minimum
/// and, where the certificate holds, without the tree: exactly the vertex a tree query gives.
/// Two edges rather than one: a clearance of about two edge lengths certifies the pairs of
/// a scan lying a few millimetres off the template, one edge length only the closest.
///
/// On a 100k-point scan (`profile_align` dense) 58% of the pairings were certified and the
/// alignment went from about 490 to 450 ms (medians of 3 x 5 runs alternated with the tree-only
/// build), the same pose to the last digit printed. The points that stay with the tree are the
/// first iteration's of each run and those far off the template (hair, the trimmed part); of
/// those, Trimmed ICP asks the tree only for the ones trimming would keep (see its `Memory`).
///
/// Tried before and not kept: the same walk without the certificate. Faster (527 -> 251 ms),
/// but it stops short where the surface turns back, and on the ICT scenario tests clean poses
/// ended 2.9 to 3.9 degrees off with full confidence; with the tree as a fallback only beyond
/// two mean edge lengths, the 30%-cut scenario lost 13 poses in 16 actors, its hops ranked by
/// objectives the short walks spoiled.
struct Neighbourhoods {
    offsets: Vec<u32>,
    neighbours: Vec<u32>,
    /// The neighbours' positions, in the same order: a walk reads them all at every step.
    positions: Vec<Vec3>,
    /// Bits of an `f32`, NaN until first needed: only the vertices walks end at need one.
    clearance: Vec<AtomicU32>,
}

/// Steps a walk takes at most before the tree is asked instead.
const MAX_WALK: usize = 8;

/// Where a certified walk ended: the closest vertex, its squared distance, and how far the
/// query may move with it still the closest.
struct Walked {
    distance: f32,
    vertex: u32,
    vertex_steady: f32,
}

impl Neighbourhoods {
    fn new(topology: &Topology, points: &[Vec3]) -> Self {
        let n = topology.vertex_count();
        let ring = topology.vertex_neighbours();
        // The two-ring: each vertex's neighbours and theirs, once each (`seen` holds the
        // vertex whose row last took a vertex), sorted for the clearance's lookups.
        let mut offsets = Vec::with_capacity(n + 1);
        offsets.push(0u32);
        let mut neighbours = Vec::new();
        let mut seen = vec![u32::MAX; n];
        for v in 0..n as u32 {
            let start = neighbours.len();
            seen[v as usize] = v;
            for &w in ring.row(v as usize) {
                for x in std::iter::once(w).chain(ring.row(w as usize).iter().copied()) {
                    if seen[x as usize] != v {
                        seen[x as usize] = v;
                        neighbours.push(x);
                    }
                }
            }
            neighbours[start..].sort_unstable();
            offsets.push(neighbours.len() as u32);
        }
        let positions = neighbours.iter().map(|&w| points[w as usize]).collect();
        Self {
            offsets,
            neighbours,
            positions,
            clearance: (0..n).map(|_| AtomicU32::new(f32::NAN.to_bits())).collect(),
        }
    }

    fn of(&self, v: u32) -> &[u32] {
        &self.neighbours[self.range(v)]
    }

    /// The neighbours of `v` and their positions.
    fn with_positions(&self, v: u32) -> impl Iterator<Item = (u32, Vec3)> + '_ {
        let range = self.range(v);
        self.neighbours[range.clone()]
            .iter()
            .copied()
            .zip(self.positions[range].iter().copied())
    }

    fn range(&self, v: u32) -> std::ops::Range<usize> {
        self.offsets[v as usize] as usize..self.offsets[v as usize + 1] as usize
    }

    /// See [`Neighbourhoods`]; computed on first use from the tree and kept.
    fn clearance(&self, v: u32, points: &[Vec3], tree: &PointTree) -> f32 {
        let known = f32::from_bits(self.clearance[v as usize].load(Ordering::Relaxed));
        if !known.is_nan() {
            return known;
        }
        let around = self.of(v);
        // The neighbourhood, the vertex itself and one vertex more: when the mesh has more,
        // one of those found lies outside, and the first is the nearest outside.
        let count = (around.len() + 2).min(points.len());
        let found = tree.nearest_n::<SquaredEuclidean>(
            &points[v as usize].to_array(),
            std::num::NonZero::new(count).expect("a target has points"),
        );
        let clearance = found
            .iter()
            .find(|f| f.item != v && around.binary_search(&f.item).is_err())
            .map_or(f32::INFINITY, |f| f.distance.sqrt());
        self.clearance[v as usize].store(clearance.to_bits(), Ordering::Relaxed);
        clearance
    }
}

/// How much of a target's region an aligned scan must cover: at `fails` or less the pose is
/// not trusted at all, from `trusted` on fully; `what` names the region in the problem.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CoverageTest {
    pub fails: f64,
    pub trusted: f64,
    pub what: &'static str,
}

impl CoverageTest {
    /// The template's face region reaches to the ears and the forehead, which a scan of the
    /// face may lack: two thirds of it is plenty.
    pub const FACE_REGION: Self = Self {
        fails: 0.5,
        trusted: 0.65,
        what: "the template's face region",
    };
    /// The face's core (eyes, nose, mouth, chin) is on every face scan, however cropped;
    /// a right pose covers 0.9 to 1 of it, a pose a centimetre or two off about two thirds.
    pub const FACE_CORE: Self = Self {
        fails: 0.7,
        trusted: 0.85,
        what: "the face's core (eyes, nose, mouth and chin)",
    };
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
            corners: Vec::new(),
            depth_axis: least_spread_axis(&region),
            region,
            coverage: CoverageTest::FACE_REGION,
            normalisation,
            normals: Vec::new(),
            neighbourhoods: None,
        })
    }

    /// A target from a mesh; `region` (vertex indices) as in [`AlignTarget::new`]. Scan points
    /// are paired with the closest point of the template's surface.
    pub fn from_mesh(mesh: &Mesh, region: Option<&[u32]>) -> Result<Self, AlignError> {
        let mut target = Self::new(mesh.positions(), region)?;
        let topology = Topology::new(mesh.vertex_count(), mesh.triangles());
        target.neighbourhoods = Some(Neighbourhoods::new(&topology, &target.points));
        target.corners = topology
            .triangles()
            .iter()
            .map(|t| t.map(|v| target.points[v as usize]))
            .collect();
        target.surface = Some(topology);
        // For the polish's sliding hops (`search::sliding_hops`).
        target.normals = vertex_normals(&target.points, mesh.triangles());
        Ok(target)
    }

    /// The same target, with coverage judged on the template points `indices` instead of the
    /// region (the pre-scale stays the region's): the face's core, which every face scan
    /// must cover, where the region reaches to the ears and the forehead.
    pub fn with_coverage_of(
        mut self,
        indices: &[u32],
        test: CoverageTest,
    ) -> Result<Self, AlignError> {
        let points = indices
            .iter()
            .map(|&i| {
                self.points
                    .get(i as usize)
                    .copied()
                    .ok_or(AlignError::RegionOutOfRange {
                        index: i as usize,
                        count: self.points.len(),
                    })
            })
            .collect::<Result<Vec<_>, _>>()?;
        check_points(&points, "template region", search::MIN_POINTS)?;
        self.region = search::subsample(&points, search::COVERAGE_POINTS, 1);
        self.coverage = test;
        Ok(self)
    }

    /// The closest template point to `p`: on the surface when there is one (among the
    /// triangles around the closest vertex, which is where the closest surface point lies
    /// unless the surface folds back within one edge length). Asks the k-d tree, and leaves
    /// `steady` unknown.
    pub(crate) fn closest_point(&self, p: Vec3) -> Closest {
        let (distance, vertex) = closest(&self.tree, p);
        self.closest_point_around(p, vertex, distance, 0.0)
    }

    /// [`AlignTarget::closest_point`], starting from a guess of the closest vertex (the one
    /// found for the same scan point at the last iteration, or [`NO_VERTEX`]). See
    /// [`Neighbourhoods`].
    #[cfg(test)]
    pub(crate) fn closest_point_from(&self, p: Vec3, guess: u32) -> Closest {
        self.certified_closest_point(p, guess)
            .unwrap_or_else(|| self.closest_point(p))
    }

    /// [`AlignTarget::closest_point`] where a walk from `guess` certifies the closest vertex
    /// without the tree, with how long it stays the closest; `None` where only the tree could
    /// tell.
    pub(crate) fn certified_closest_point(&self, p: Vec3, guess: u32) -> Option<Closest> {
        let walked = self.walk(p, guess)?;
        Some(self.closest_point_around(p, walked.vertex, walked.distance, walked.vertex_steady))
    }

    /// The closest vertex to `p`, by walking from `guess`, when the walk's end is certainly
    /// the closest.
    fn walk(&self, p: Vec3, guess: u32) -> Option<Walked> {
        let around = self.neighbourhoods.as_ref()?;
        let mut vertex = guess;
        let mut distance = p.distance_squared(*self.points.get(guess as usize)?);
        for _ in 0..MAX_WALK {
            // The closest of the neighbourhood (the vertex itself is not in it).
            let (nearest, nearest_distance) = around.with_positions(vertex).fold(
                (NO_VERTEX, f32::INFINITY),
                |best, (w, position)| {
                    let d = p.distance_squared(position);
                    if d < best.1 { (w, d) } else { best }
                },
            );
            if nearest_distance >= distance {
                let clearance = around.clearance(vertex, &self.points, &self.tree);
                let own = distance.sqrt();
                // The margin keeps rounding from ever deciding otherwise than the tree.
                let clear = 2.0 * own < clearance * (1.0 - 1e-5);
                // Moved by m, the query is at most own + m from the vertex and at least
                // (runner-up - m) from every other one, the nearest outside the
                // neighbourhood being at least (clearance - own) away.
                let runner_up = nearest_distance.sqrt().min(clearance - own);
                let vertex_steady = (runner_up - own) / 2.0;
                return clear.then_some(Walked {
                    distance,
                    vertex,
                    vertex_steady,
                });
            }
            (vertex, distance) = (nearest, nearest_distance);
        }
        None
    }

    /// [`AlignTarget::closest_point`] when the closest vertex (at squared distance
    /// `distance`) is already known, and stays the closest while the query moves less than
    /// `vertex_steady`.
    fn closest_point_around(
        &self,
        p: Vec3,
        vertex: u32,
        distance: f32,
        vertex_steady: f32,
    ) -> Closest {
        let vertex_point = self.points[vertex as usize];
        let at_vertex = Closest {
            distance,
            point: vertex_point,
            vertex,
            triangle: NO_TRIANGLE,
            vertex_steady,
            steady: 0.0,
        };
        let Some(surface) = &self.surface else {
            return Closest {
                steady: vertex_steady,
                ..at_vertex
            };
        };
        // The closest point over the vertex's triangles, and the squared distance of the
        // closest other triangle. (The vertex itself lies on all of them: it is their closest
        // point only where every one of them has it so.)
        let (best, runner_up) = surface.vertex_faces(vertex as usize).iter().fold(
            (at_vertex, f32::INFINITY),
            |(best, runner_up), &t| {
                let (d, q) = self.closest_on(t, p);
                if d < best.distance {
                    let beaten = if best.triangle == NO_TRIANGLE {
                        f32::INFINITY
                    } else {
                        best.distance
                    };
                    let closer = Closest {
                        distance: d,
                        point: q,
                        triangle: t,
                        ..best
                    };
                    (closer, beaten.min(runner_up))
                } else {
                    (best, d.min(runner_up))
                }
            },
        );
        if best.triangle == NO_TRIANGLE || vertex_steady <= 0.0 {
            return best;
        }
        // Distances to triangles change no faster than the query moves, so the closest of
        // them stays the closest while it moves less than half their difference.
        let triangle_steady = (runner_up.sqrt() - best.distance.sqrt()) / 2.0;
        Closest {
            steady: vertex_steady.min(triangle_steady),
            ..best
        }
    }

    /// [`AlignTarget::closest_point`] when `vertex` is known to be the closest vertex, and to
    /// stay so while `p` moves less than `vertex_steady`.
    pub(crate) fn closest_around(&self, vertex: u32, p: Vec3, vertex_steady: f32) -> Closest {
        let distance = p.distance_squared(self.points[vertex as usize]);
        self.closest_point_around(p, vertex, distance, vertex_steady)
    }

    /// Squared distance from `p` to, and position of, its closest template point when that is
    /// known to be on `triangle`, or to be `vertex` itself where `triangle` is [`NO_TRIANGLE`]
    /// (see [`Closest::steady`]).
    pub(crate) fn closest_known(&self, vertex: u32, triangle: u32, p: Vec3) -> (f32, Vec3) {
        if triangle == NO_TRIANGLE {
            let point = self.points[vertex as usize];
            (p.distance_squared(point), point)
        } else {
            self.closest_on(triangle, p)
        }
    }

    /// Squared distance from `p` to, and the point of, triangle `t`'s closest to it.
    fn closest_on(&self, t: u32, p: Vec3) -> (f32, Vec3) {
        let [a, b, c] = self.corners[t as usize];
        let w = closest_on_triangle(p, a, b, c);
        let q = a * w[0] + b * w[1] + c * w[2];
        (q.distance_squared(p), q)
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
pub(crate) mod tests {
    use super::*;

    /// The plane z = 0 over an n x n grid of unit cells' corners, two triangles a cell.
    pub(crate) fn unit_grid(n: usize) -> Mesh {
        let positions: Vec<Vec3> = (0..n * n)
            .map(|i| Vec3::new((i % n) as f32, (i / n) as f32, 0.0))
            .collect();
        let cell = |x: usize, y: usize| (y * n + x) as u32;
        let triangles: Vec<[u32; 3]> = (0..n - 1)
            .flat_map(|y| (0..n - 1).map(move |x| (x, y)))
            .flat_map(|(x, y)| {
                [
                    [cell(x, y), cell(x + 1, y), cell(x + 1, y + 1)],
                    [cell(x, y), cell(x + 1, y + 1), cell(x, y + 1)],
                ]
            })
            .collect();
        Mesh::from_triangles(positions, &triangles).unwrap()
    }

    /// Two sheets joined along one side (a fold), a fifth of an edge apart there and opening
    /// up away from it, and points around them: every pairing agrees with the tree's, and the
    /// walk certifies many of them.
    #[test]
    fn walks_find_the_closest_vertex_the_tree_finds() {
        let target = folded_sheets(0.0);
        let mut random = random_numbers(12345);
        let (mut walked, mut guess) = (0, NO_VERTEX);
        for _ in 0..20_000 {
            let raw = around_the_sheets(&mut random);
            let p = target.normalisation.forward.apply(raw);
            let tree = target.closest_point(p);
            let Closest {
                distance,
                point,
                vertex,
                ..
            } = target.closest_point_from(p, guess);
            assert_eq!((distance, point), (tree.distance, tree.point), "at {raw}");
            walked += usize::from(target.walk(p, guess).is_some());
            // Every other query starts from the last answer, the others from a random vertex.
            guess = if random() < 0.5 {
                vertex
            } else {
                (random() * 287.0) as u32
            };
        }
        assert!(walked > 4_000, "only {walked} walks certified");
    }

    /// Two sheets joined along one side (a fold), a fifth of an edge apart there and opening
    /// up away from it, both with bumps of height `bump`.
    pub(crate) fn folded_sheets(bump: f32) -> AlignTarget {
        let n = 12u32;
        let mut points = Vec::new();
        for sheet in 0..2 {
            for i in 0..n * n {
                let (x, y) = ((i % n) as f32, (i / n) as f32);
                let z = sheet as f32 * (0.2 + 0.4 * x) + bump * (x * 1.3).sin() * (y * 0.9).cos();
                points.push(Vec3::new(x + 0.3 * sheet as f32, y, z));
            }
        }
        let mut triangles = Vec::new();
        for sheet in 0..2 {
            let o = sheet * n * n;
            for i in (0..(n - 1) * n).filter(|i| i % n != n - 1) {
                triangles.push([o + i, o + i + 1, o + i + n + 1]);
                triangles.push([o + i, o + i + n + 1, o + i + n]);
            }
        }
        // The fold: the sheets' first columns joined.
        for j in 0..n - 1 {
            let (a, b) = (j * n, (j + 1) * n);
            triangles.push([a, b, n * n + a]);
            triangles.push([b, n * n + b, n * n + a]);
        }
        let mesh = Mesh::from_triangles(points, &triangles).unwrap();
        AlignTarget::from_mesh(&mesh, None).unwrap()
    }

    /// A random point in a box around [`folded_sheets`], in the sheets' own units.
    fn around_the_sheets(random: &mut impl FnMut() -> f32) -> Vec3 {
        Vec3::new(
            random() * 14.0 - 1.0,
            random() * 14.0 - 1.0,
            random() * 3.0 - 1.0,
        )
    }

    /// Uniform numbers in [0, 1) from a linear congruential generator seeded with `seed`.
    pub(crate) fn random_numbers(seed: u64) -> impl FnMut() -> f32 {
        let mut state = seed;
        move || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 40) as f32 / (1u64 << 24) as f32
        }
    }

    #[test]
    fn a_query_moved_less_than_its_steady_distances_keeps_its_pair() {
        // Pair a point by a certified walk, move it a random way by up to (and nearly) each of
        // its steady distances, and pair it again as the shortcut would: the tree's pair.
        // Bumpy, so that the closest triangle changes from place to place.
        let target = folded_sheets(0.3);
        let mut random = random_numbers(987_654_321);
        let unit = target.normalisation.forward.scale as f32;
        let (mut by_triangle, mut by_vertex) = (0, 0);
        for _ in 0..20_000 {
            let raw = around_the_sheets(&mut random);
            let p = target.normalisation.forward.apply(raw);
            let start = target.closest_point(p).vertex;
            let Some(found) = target.certified_closest_point(p, start) else {
                continue;
            };
            assert!(found.steady <= found.vertex_steady);
            let direction =
                Vec3::new(random() - 0.5, random() - 0.5, random() - 0.5).normalize_or(Vec3::X);
            let step = 0.999 * random().max(0.5);
            if found.steady > 1e-4 * unit {
                let q = p + direction * (step * found.steady);
                let tree = target.closest_point(q);
                let (distance, point) = target.closest_known(found.vertex, found.triangle, q);
                assert_eq!((distance, point), (tree.distance, tree.point), "at {raw}");
                by_triangle += 1;
            }
            if found.vertex_steady > 1e-4 * unit {
                let q = p + direction * (step * found.vertex_steady);
                let tree = target.closest_point(q);
                let again = target.closest_around(found.vertex, q, 0.0);
                assert_eq!(
                    (again.distance, again.point),
                    (tree.distance, tree.point),
                    "at {raw}"
                );
                by_vertex += 1;
            }
        }
        assert!(
            by_triangle > 2_000 && by_vertex > 2_000,
            "only {by_triangle} and {by_vertex} steady pairs tried"
        );
    }

    #[test]
    fn pairs_land_between_vertices_on_a_mesh() {
        let target = AlignTarget::from_mesh(&unit_grid(10), None).unwrap();
        // A point just above the middle of a cell is on the surface, not on a vertex.
        let above = target
            .normalisation
            .forward
            .apply(Vec3::new(4.5, 4.4, 0.01));
        let distance = target.closest_point(above).distance;
        let scale = target.normalisation.forward.scale as f32;
        assert!(target.depth_axis.abs().dot(DVec3::Z) > 0.999);
        assert!(
            distance.sqrt() < 0.011 * scale,
            "{}",
            distance.sqrt() / scale
        );
    }
}
