//! Step 10: holes (chin, nostrils, eyes), filled so that the patch continues the surface.
//!
//! Every boundary loop but the one with the longest border (the scan's outer edge) is a
//! hole. Each is filled the way Liepa (2003) does it:
//! 1. triangulate the border loop: the minimum-area triangulation by dynamic programming,
//!    refusing any edge the mesh already has (it would become non-manifold); a loop of
//!    more than 128 vertices coarse to fine, since the programme is cubic in its length;
//! 2. refine: split a patch triangle at its centroid while its corners are farther apart
//!    than the edge length around them, and relax edges by Delaunay flips, so that the patch
//!    ends up with the surrounding edge length. A hole too small for that to add a vertex
//!    whose triangulation bends by more than [`FOLD_DEGREES`] (a border left jagged by the
//!    spike step: 2 of james's 18 holes) gets a vertex inside each triangle instead, for the
//!    fairing to bend, and keeps whichever patch is flatter;
//! 3. fair: the patch vertices solve the discrete bi-Laplace equation (cotangent weights),
//!    with the border and the ring of mesh vertices around it fixed, which gives a patch that
//!    meets the surface with continuous tangent planes. Where the surface around the hole
//!    turns back on itself (eyelids and lips rolling into their linings) that patch folds;
//!    it is then faired as a membrane (Laplace equation, border fixed) instead. The sparse
//!    systems, written in their symmetric positive definite form, are solved by faer's
//!    Cholesky factorisation;
//! 4. unfold the rim: on a scan, a patch that still folds does so at its rim, next to the
//!    border (on bench/accuracy's synthetic scans, none folds inside it). Its edges between
//!    two border vertices get a vertex in the middle, and edges whose quad is flatter the
//!    other way are flipped, each faired again and kept only where the patch comes out
//!    flatter. Where the surface around the hole turns back on itself (a lining behind an
//!    eyelid), a patch folds whatever its rim, and the repair is not tried.
//!
//! New vertices get UVs interpolated from the border: each is a centroid of three earlier
//! vertices, and gets the mean of their UVs.

use std::collections::{HashMap, HashSet};

use faer::Side;
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::prelude::*;
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::linalg::cholesky::{
    CholeskySymbolicParams, SymbolicCholesky, SymmetricOrdering, factorize_symbolic_cholesky,
};
use faer::sparse::{SparseColMat, SymbolicSparseColMat};
use glam::{DVec3, Vec2, Vec3};
use rayon::prelude::*;

use super::work::Work;
use super::{CleanupOptions, HoleReport, SkippedHole};
use crate::topology::{Topology, edge_key};

/// A bi-Laplace patch whose neighbouring normals differ by more than this (degrees) has
/// folded: the surface around the hole turns back on itself (eyelids and lips rolling into
/// their linings), and continuing its tangent planes bends the patch onto itself. Such a
/// patch is faired again as a membrane, which only meets the border, and the flatter of the
/// two is kept.
const FOLD_DEGREES: f32 = 30.0;

/// How a patch is faired: `Smooth` solves the bi-Laplace equation (tangent-continuous with
/// the surface around the hole), `Membrane` the Laplace equation (continuous with it only).
#[derive(Clone, Copy, PartialEq, Eq)]
enum Fairing {
    Smooth,
    Membrane,
}

/// Refinement stops after this many rounds even if a triangle could still be split.
const MAX_REFINE_ROUNDS: usize = 30;

/// Fills every hole of the working mesh; returns what was filled and what was left.
pub fn fill_all(work: &mut Work, options: &CleanupOptions) -> HoleReport {
    let topology = work.take_topology();
    let loops = topology.boundary_loops();
    let mut report = HoleReport {
        boundary_loops: loops.len(),
        ..Default::default()
    };
    if loops.len() < 2 {
        work.restore_topology(topology);
        return report;
    }
    let outer = (0..loops.len())
        .max_by(|&a, &b| {
            super::strips::loop_length(work, &loops[a])
                .total_cmp(&super::strips::loop_length(work, &loops[b]))
        })
        .expect("at least two loops");
    let context = Context::new(work, topology);
    // Holes are filled side by side: each patch reads only the unchanged mesh and keeps
    // its new vertices to itself until it is added, in loop order, so the result does not
    // depend on the number of threads.
    let holes: Vec<(usize, &Vec<u32>)> = loops
        .iter()
        .enumerate()
        .filter(|&(l, _)| l != outer)
        .collect();
    // Longest borders first, one hole per task: the largest hole (a mouth opening) is most
    // of the step's time, and started last it would leave the other core idle.
    let mut longest_first: Vec<usize> = (0..holes.len()).collect();
    longest_first.sort_by_key(|&h| std::cmp::Reverse(holes[h].1.len()));
    let mut patches: Vec<(usize, Result<Filled, String>)> = longest_first
        .par_iter()
        .with_max_len(1)
        .map(|&h| (h, fill(work, &context, holes[h].1, options)))
        .collect();
    patches.sort_unstable_by_key(|&(h, _)| h);
    for ((_, border), (_, patch)) in holes.into_iter().zip(patches) {
        match patch {
            Ok(patch) => {
                report.filled += 1;
                report.vertices_added += patch.added.len();
                report.triangles_added += patch.triangles.len();
                report.max_patch_normal_angle_degrees = report
                    .max_patch_normal_angle_degrees
                    .max(patch.max_normal_angle_degrees);
                report.max_patch_inside_normal_angle_degrees = report
                    .max_patch_inside_normal_angle_degrees
                    .max(patch.max_inside_normal_angle_degrees);
                if patch.folded() {
                    report.folded += 1;
                }
                if patch.folded_inside() {
                    report.folded_inside += 1;
                }
                patch.add_to(work);
            }
            Err(reason) => report.skipped.push(SkippedHole {
                border_vertices: border.len(),
                reason,
            }),
        }
    }
    // The patches were appended after the mesh's triangles: its topology extends to them.
    let before = &context.topology;
    let patched = before.with_appended(
        work.positions.len(),
        &work.triangles[before.triangles().len()..],
    );
    work.restore_topology(patched);
    report
}

/// What the unchanged mesh tells every hole: neighbours, edge lengths, border UVs.
struct Context {
    topology: Topology,
    /// Mean length of the mesh edges at each vertex.
    scale: Vec<f32>,
    /// UV at each boundary vertex, from the corner of the face along its outgoing border edge.
    border_uv: HashMap<u32, Vec2>,
}

impl Context {
    /// Whether the mesh has an edge between `a` and `b` (a face at `a` holds `b`).
    fn has_edge(&self, a: u32, b: u32) -> bool {
        (a as usize) < self.topology.vertex_count()
            && self
                .topology
                .vertex_faces(a as usize)
                .iter()
                .any(|&f| self.topology.triangles()[f as usize].contains(&b))
    }

    fn new(work: &Work, topology: Topology) -> Self {
        let n = work.positions.len();
        let mut degree = vec![0u32; n];
        let mut scale = vec![0.0f32; n];
        for &[a, b] in topology.edges() {
            let length = work.positions[a as usize].distance(work.positions[b as usize]);
            for v in [a, b] {
                scale[v as usize] += length;
                degree[v as usize] += 1;
            }
        }
        for (s, &d) in scale.iter_mut().zip(&degree) {
            *s /= d.max(1) as f32;
        }
        let mut border_uv = HashMap::new();
        if let Some(uvs) = &work.uvs {
            for e in 0..topology.edges().len() {
                if topology.is_boundary_edge(e) {
                    let f = topology.edge_faces(e)[0] as usize;
                    for (k, &v) in work.triangles[f].iter().enumerate() {
                        if topology.edges()[e].contains(&v) {
                            border_uv.insert(v, uvs[f][k]);
                        }
                    }
                }
            }
        }
        Self {
            topology,
            scale,
            border_uv,
        }
    }
}

/// A patch under construction. Vertices below `base` are the mesh's; the patch's own new
/// vertices are numbered from `base` on and live in `added` until the patch is added to the
/// mesh.
struct Patch<'a> {
    mesh: &'a [Vec3],
    base: u32,
    added: Vec<Vec3>,
    triangles: Vec<[u32; 3]>,
    /// The mesh's edge-length scales and border UVs.
    context: &'a Context,
    /// Edge-length scale and UV at every new vertex.
    added_scale: Vec<f32>,
    added_uv: Vec<Vec2>,
}

impl Patch<'_> {
    fn position(&self, v: u32) -> Vec3 {
        match v.checked_sub(self.base) {
            Some(i) => self.added[i as usize],
            None => self.mesh[v as usize],
        }
    }

    /// Adds a vertex with its edge-length scale and UV; returns its number.
    fn add_vertex(&mut self, position: Vec3, scale: f32, uv: Vec2) -> u32 {
        self.added.push(position);
        self.added_scale.push(scale);
        self.added_uv.push(uv);
        self.base + self.added.len() as u32 - 1
    }

    // Scales and UVs of new vertices are looked up in vectors, not in maps: the refinement
    // reads them for every triangle in every round.
    fn scale(&self, v: u32) -> f32 {
        match v.checked_sub(self.base) {
            Some(i) => self.added_scale[i as usize],
            None => self.context.scale[v as usize],
        }
    }

    fn uv(&self, v: u32) -> Vec2 {
        match v.checked_sub(self.base) {
            Some(i) => self.added_uv[i as usize],
            None => self
                .context
                .border_uv
                .get(&v)
                .copied()
                .unwrap_or(Vec2::ZERO),
        }
    }

    fn max_normal_angle(&self) -> f32 {
        max_normal_angle(|v| self.position(v), &self.triangles)
    }

    /// The same inside the rim: between triangles with no corner on the border.
    fn max_inside_normal_angle(&self) -> f32 {
        max_normal_angle_inside(|v| self.position(v), &self.triangles, self.base)
    }

    /// A copy of what the repairs of a folded patch change.
    fn shape(&self) -> Shape {
        Shape {
            triangles: self.triangles.clone(),
            added: self.added.clone(),
            added_scale: self.added_scale.clone(),
            added_uv: self.added_uv.clone(),
        }
    }

    fn restore(&mut self, shape: Shape) {
        self.triangles = shape.triangles;
        self.added = shape.added;
        self.added_scale = shape.added_scale;
        self.added_uv = shape.added_uv;
    }

    /// Drops every new vertex (the triangles must no longer use them).
    fn forget_added_vertices(&mut self) {
        self.added.clear();
        self.added_scale.clear();
        self.added_uv.clear();
    }

    /// Splits triangle `t` at `centre` (its centroid, with edge-length scale `scale`): the
    /// new vertex gets the mean of the corners' UVs. Returns the three triangles.
    fn split_at_centroid(&mut self, t: [u32; 3], centre: Vec3, scale: f32) -> [[u32; 3]; 3] {
        let uv = t.iter().map(|&v| self.uv(v)).sum::<Vec2>() / 3.0;
        let m = self.add_vertex(centre, scale, uv);
        [[t[0], t[1], m], [t[1], t[2], m], [t[2], t[0], m]]
    }

    fn finish(self, surrounding_normal_angle_degrees: f32) -> Filled {
        Filled {
            max_normal_angle_degrees: self.max_normal_angle(),
            max_inside_normal_angle_degrees: self.max_inside_normal_angle(),
            surrounding_normal_angle_degrees,
            uvs: self
                .triangles
                .iter()
                .map(|t| t.map(|v| self.uv(v)))
                .collect(),
            base: self.base,
            added: self.added,
            triangles: self.triangles,
        }
    }
}

/// A patch's triangles and new vertices, kept while a repair is tried.
struct Shape {
    triangles: Vec<[u32; 3]>,
    added: Vec<Vec3>,
    added_scale: Vec<f32>,
    added_uv: Vec<Vec2>,
}

/// A filled hole, ready to be added to the mesh.
struct Filled {
    base: u32,
    added: Vec<Vec3>,
    triangles: Vec<[u32; 3]>,
    uvs: Vec<[Vec2; 3]>,
    max_normal_angle_degrees: f32,
    /// The same angle inside the patch's rim: between two triangles neither of which has a
    /// border vertex.
    max_inside_normal_angle_degrees: f32,
    /// The same angle over the mesh's triangles at the hole's border: how sharply the
    /// surface already bends where the patch meets it.
    surrounding_normal_angle_degrees: f32,
}

impl Filled {
    /// Whether the patch folds: its neighbouring normals differ by more than
    /// [`FOLD_DEGREES`], and by more than the surface's own at the border (a small hole in
    /// an ear's rim cannot be flatter than the rim).
    fn folded(&self) -> bool {
        self.max_normal_angle_degrees > FOLD_DEGREES.max(self.surrounding_normal_angle_degrees)
    }

    /// Whether the patch folds inside its rim, where no triangle touches the border.
    fn folded_inside(&self) -> bool {
        self.max_inside_normal_angle_degrees
            > FOLD_DEGREES.max(self.surrounding_normal_angle_degrees)
    }

    /// Adds the new vertices and the triangles to the mesh, renumbering the new vertices
    /// after the mesh's current last one.
    fn add_to(self, work: &mut Work) {
        let first = work.positions.len() as u32;
        let renumber = |v: u32| match v.checked_sub(self.base) {
            Some(i) => first + i,
            None => v,
        };
        for &q in &self.added {
            work.add_vertex(q);
        }
        for (t, uvs) in self.triangles.iter().zip(&self.uvs) {
            work.add_triangle(t.map(renumber), *uvs);
        }
    }
}

/// Fills one hole: the patch's new vertices and triangles, or why the hole is left open.
fn fill(
    work: &Work,
    context: &Context,
    border: &[u32],
    options: &CleanupOptions,
) -> Result<Filled, String> {
    if border.len() > options.max_hole_vertices {
        return Err(format!(
            "its border has more than max_hole_vertices = {} vertices",
            options.max_hole_vertices
        ));
    }
    if border.iter().collect::<HashSet<_>>().len() != border.len() {
        return Err("its border touches itself".into());
    }
    // The border is walked along its faces' orientation; the patch runs it the other way.
    let ring: Vec<u32> = border.iter().rev().copied().collect();
    let triangles = triangulate(&work.positions, context, &ring)
        .ok_or("every triangulation of it would repeat an edge the mesh already has")?;
    let mut patch = Patch {
        mesh: &work.positions,
        base: work.positions.len() as u32,
        added: Vec::new(),
        triangles,
        context,
        added_scale: Vec::new(),
        added_uv: Vec::new(),
    };
    if options.fair_holes {
        refine(context, &mut patch);
        if !patch.added.is_empty() {
            fair_flattest(work, context, &ring, &mut patch)?;
        } else if patch.max_normal_angle() > FOLD_DEGREES {
            // A hole too small for the refinement to add a vertex is only its border
            // triangulated, and a border that is not flat folds that: a vertex inside each
            // triangle gives the fairing room to bend the patch gently. The flatter of the
            // two patches is kept (the unsplit one too when the split one cannot be faired).
            // Folded patches on 12 of bench/accuracy's synthetic scans: 217 -> 100. Of those
            // left, 45 are in the nostrils, at the eyes and at the mouth, where the surface
            // rolls in; 49 away from the face (ears, neck, the hair's edge), some of them on
            // a spike vertex the spike step kept (one 7 mm off the surface). James: 2 -> 0.
            let unsplit = patch.max_normal_angle();
            let triangles = patch.triangles.clone();
            split_every_triangle(context, &mut patch);
            let faired = fair_flattest(work, context, &ring, &mut patch);
            if faired.is_err() || patch.max_normal_angle() >= unsplit {
                patch.triangles = triangles;
                patch.forget_added_vertices();
            }
        }
    }
    let surrounding = surrounding_normal_angle(work, context, &ring);
    if options.fair_holes
        && patch.max_normal_angle() > FOLD_DEGREES
        && patch.max_inside_normal_angle() <= FOLD_DEGREES
        && surrounding < TURNED_BACK_DEGREES
    {
        unfold_rim(work, context, &ring, &mut patch);
    }
    Ok(patch.finish(surrounding))
}

/// Where the mesh's own triangles at a hole's border meet at more than this (degrees), the
/// surface around the hole turns back on itself, as the ICT head's linings behind the eyelids
/// and lips do (108-109 degrees): a patch folds there whatever its rim, and repairing the rim
/// only made it different, and different again when the input was rounded anew
/// (tests/stability_ict.rs: the nose tip found 0.86% of the head's radius away).
const TURNED_BACK_DEGREES: f32 = 90.0;

/// Where a faired patch still folds only at its rim (inside it, on bench/accuracy's
/// synthetic scans, none does; around the ICT head's linings some do, and are left as they
/// are): rim triangles with all three corners on the border, which the fairing cannot move,
/// and rim edges that join the border at the wrong vertex. Two repairs are tried in turn,
/// each faired again and kept only if the patch comes out flatter: a vertex in the middle of
/// every edge between two border vertices; then, for a few rounds, flips of the edges whose
/// quad is flatter the other way. On 12 synthetic scans, folded patches 90 -> 59 of 1,806
/// (the middle vertices alone: 73; the flips without fairing again: 60, one of them folded
/// inside its rim; also where the surface turns back: 57).
fn unfold_rim(work: &Work, context: &Context, ring: &[u32], patch: &mut Patch) {
    const FLIP_ROUNDS: usize = 3;
    let mut flattest = patch.max_normal_angle();
    let before = patch.shape();
    let split = split_border_chords(patch) && fair_flattest(work, context, ring, patch).is_ok();
    match split.then(|| patch.max_normal_angle()) {
        Some(angle) if angle < flattest => flattest = angle,
        _ => patch.restore(before),
    }
    for _ in 0..FLIP_ROUNDS {
        let before = patch.shape();
        if !flip_toward_flatter(context, patch) {
            break;
        }
        let faired = patch.added.is_empty() || fair_flattest(work, context, ring, patch).is_ok();
        let angle = patch.max_normal_angle();
        if !faired || angle >= flattest {
            patch.restore(before);
            break;
        }
        flattest = angle;
    }
}

/// Fairs the patch's new vertices smoothly, or, where that folds, as a membrane if that
/// comes out flatter.
fn fair_flattest(
    work: &Work,
    context: &Context,
    ring: &[u32],
    patch: &mut Patch,
) -> Result<(), String> {
    let flat = patch.added.clone();
    fair(&work.triangles, context, ring, patch, Fairing::Smooth)?;
    let smooth = patch.max_normal_angle();
    if smooth > FOLD_DEGREES {
        // Folded: fair the flat patch again as a membrane, and keep the flatter one.
        let faired = std::mem::replace(&mut patch.added, flat);
        fair(&work.triangles, context, ring, patch, Fairing::Membrane)?;
        if patch.max_normal_angle() >= smooth {
            patch.added = faired;
        }
    }
    Ok(())
}

/// The largest angle between the normals of two neighbouring mesh triangles at the loop
/// `ring`'s vertices.
fn surrounding_normal_angle(work: &Work, context: &Context, ring: &[u32]) -> f32 {
    let mut faces: Vec<u32> = ring
        .iter()
        .flat_map(|&v| context.topology.vertex_faces(v as usize).iter().copied())
        .collect();
    faces.sort_unstable();
    faces.dedup();
    let triangles: Vec<[u32; 3]> = faces.iter().map(|&f| work.triangles[f as usize]).collect();
    max_normal_angle(|v| work.positions[v as usize], &triangles)
}

/// Border loops longer than this are triangulated coarse to fine. The least-area
/// triangulation is cubic in the loop's length: a 677-vertex mouth opening is 52 million
/// splits (40 ms, a third of the whole hole step).
const MAX_TRIANGULATED_LOOP: usize = 128;

/// The least-area triangulation of the loop `ring`, oriented along it, or `None` when it
/// cannot be had without repeating a mesh edge.
///
/// A loop longer than [`MAX_TRIANGULATED_LOOP`] is triangulated coarse to fine: first
/// every s-th of its vertices (s as small as keeps that loop within the limit), then each
/// coarse triangle's own polygon, its corners with the loop's vertices between those that
/// are neighbours on the coarse loop. The coarse triangulation follows the shape of the
/// whole opening and each fine one the border between its corners; the patch is refined and
/// faired across both afterwards.
fn triangulate(positions: &[Vec3], context: &Context, ring: &[u32]) -> Option<Vec<[u32; 3]>> {
    // The least-area triangulation of a loop, as triangles of its vertices.
    let least_area = |polygon: &[u32]| -> Option<Vec<[u32; 3]>> {
        let triangles = min_area_triangulation(positions, context, polygon)?;
        Some(
            triangles
                .into_iter()
                .map(|t| t.map(|k| polygon[k]))
                .collect(),
        )
    };
    let n = ring.len();
    if n <= MAX_TRIANGULATED_LOOP {
        return least_area(ring);
    }
    let step = n.div_ceil(MAX_TRIANGULATED_LOOP);
    let corners: Vec<u32> = ring.iter().step_by(step).copied().collect();
    let last = corners.len() - 1;
    // The ring from corner `from` (a place in it) up to `to`, without `to`: the loop's
    // vertices between two coarse neighbours, or only `from` across a coarse chord.
    let stretch = |from: usize, to: usize| -> Vec<u32> {
        let neighbours = to == from + step || (from == last * step && to == 0);
        if neighbours {
            (from..if to == 0 { n } else { to })
                .map(|k| ring[k])
                .collect()
        } else {
            vec![ring[from]]
        }
    };
    let coarse_to_fine = || {
        let mut triangles = Vec::with_capacity(n - 2);
        for coarse in min_area_triangulation(positions, context, &corners)? {
            // Corner c is the ring's vertex c * step.
            let [i, k, j] = coarse.map(|c| c * step);
            let piece: Vec<u32> = [stretch(i, k), stretch(k, j), stretch(j, i)].concat();
            triangles.extend(least_area(&piece)?);
        }
        Some(triangles)
    };
    // Where the mesh's own edges between border vertices leave the coarse loop or a piece
    // no triangulation, the whole loop may still have one: the exact programme decides.
    coarse_to_fine().or_else(|| least_area(ring))
}

/// Minimum-area triangulation of a closed polygon (Barequet-Sharir / Liepa dynamic
/// programme; cubic in the polygon's length, so [`triangulate`] gives it a long loop only
/// when coarse to fine fails): `cost[i][j]` is the least area that triangulates the polygon
/// from vertex i to vertex j. An edge that already exists in the mesh between two
/// non-consecutive border vertices costs infinity. Triangles come out as places in `ring`,
/// oriented along it.
fn min_area_triangulation(
    positions: &[Vec3],
    context: &Context,
    ring: &[u32],
) -> Option<Vec<[usize; 3]>> {
    let n = ring.len();
    if n == 3 {
        return Some(vec![[0, 1, 2]]);
    }
    let points: Vec<Vec3> = ring.iter().map(|&v| positions[v as usize]).collect();
    let axes = Axes::new(&points);
    let chord_ok = |i: usize, j: usize| {
        j == i + 1 || (i == 0 && j == n - 1) || !context.has_edge(ring[i], ring[j])
    };
    let mut table = Table::new(n);
    // Stretches in order of length: each depends only on shorter ones.
    for gap in 2..n {
        for i in 0..n - gap {
            if chord_ok(i, i + gap) {
                let best = table.best_split(&axes, i, i + gap);
                table.set(i, i + gap, best);
            }
        }
    }
    table.triangles()
}

/// The triangulation's table: `cost[i * n + j]` for i < j, with `below[j * n + i]` holding
/// the same value so that the loop over splits k reads both of its terms, `cost[i][k]` and
/// `cost[k][j]`, from consecutive memory; `split[i * n + j]` is the best k.
struct Table {
    n: usize,
    cost: Vec<f32>,
    below: Vec<f32>,
    split: Vec<u32>,
}

impl Table {
    fn new(n: usize) -> Self {
        let mut table = Self {
            n,
            cost: vec![f32::INFINITY; n * n],
            below: vec![f32::INFINITY; n * n],
            split: vec![u32::MAX; n * n],
        };
        for i in 0..n - 1 {
            table.cost[i * n + i + 1] = 0.0;
            table.below[(i + 1) * n + i] = 0.0;
        }
        table
    }

    fn set(&mut self, i: usize, j: usize, best: Best) {
        let n = self.n;
        self.cost[i * n + j] = best.value;
        self.below[j * n + i] = best.value;
        self.split[i * n + j] = best.k;
    }

    /// The cheapest split k of the stretch from i to j: `cost[i][k] + cost[k][j]` plus the
    /// area of triangle (i, k, j). Most of a large hole is nearly flat, where every split
    /// costs about the same and no bound prunes them, so their values are computed a block
    /// at a time.
    fn best_split(&self, axes: &Axes, i: usize, j: usize) -> Best {
        let n = self.n;
        let a = axes.point(i);
        let e = axes.point(j) - a;
        let splits = i + 1..j;
        let whole = splits.len() - splits.len() % SPLIT_BLOCK;
        let left = &self.cost[i * n + splits.start..][..whole];
        let right = &self.below[j * n + splits.start..][..whole];
        let mut best = Best {
            value: f32::INFINITY,
            k: u32::MAX,
        };
        let blocks = blocks(left)
            .zip(blocks(right))
            .zip(axes.blocks(splits.start..splits.start + whole));
        for (first, ((left, right), points)) in (splits.start..).step_by(SPLIT_BLOCK).zip(blocks) {
            let values = block_values(left, right, points, a, e);
            // The best only falls, so a block with nothing at or below it holds no winner.
            if values.iter().fold(false, |any, &v| any | (v <= best.value)) {
                for (k, v) in (first..).zip(values) {
                    best.consider(k, v);
                }
            }
        }
        for k in splits.start + whole..j {
            let area = 0.5 * (axes.point(k) - a).cross(e).length();
            best.consider(k, self.cost[i * n + k] + self.cost[k * n + j] + area);
        }
        best
    }

    /// The triangles of the best triangulation (as places in the polygon), or `None` when
    /// every one repeats a mesh edge.
    fn triangles(&self) -> Option<Vec<[usize; 3]>> {
        let n = self.n;
        if !self.cost[n - 1].is_finite() {
            return None;
        }
        let mut triangles = Vec::with_capacity(n - 2);
        let mut stack = vec![(0usize, n - 1)];
        while let Some((i, j)) = stack.pop() {
            if j <= i + 1 {
                continue;
            }
            let k = self.split[i * n + j] as usize;
            triangles.push([i, k, j]);
            stack.push((i, k));
            stack.push((k, j));
        }
        Some(triangles)
    }
}

/// The cheapest split of a stretch of border so far.
struct Best {
    value: f32,
    k: u32,
}

impl Best {
    /// Takes split `k` of value `v` if it is cheaper; ties go to the smaller k.
    fn consider(&mut self, k: usize, v: f32) {
        let k = k as u32;
        if v < self.value || (v == self.value && k < self.k) {
            self.value = v;
            self.k = k;
        }
    }
}

/// Splits of the triangulation's inner loop computed side by side (two SSE registers).
const SPLIT_BLOCK: usize = 8;

type Block<'a> = &'a [f32; SPLIT_BLOCK];

/// `values` (a whole number of blocks long) block by block.
fn blocks(values: &[f32]) -> impl Iterator<Item = Block<'_>> {
    values
        .chunks_exact(SPLIT_BLOCK)
        .map(|block| block.try_into().expect("chunks_exact gives whole blocks"))
}

/// The border's points one array per axis, so that consecutive splits are consecutive lanes.
struct Axes {
    x: Vec<f32>,
    y: Vec<f32>,
    z: Vec<f32>,
}

impl Axes {
    fn new(points: &[Vec3]) -> Self {
        Self {
            x: points.iter().map(|p| p.x).collect(),
            y: points.iter().map(|p| p.y).collect(),
            z: points.iter().map(|p| p.z).collect(),
        }
    }

    fn point(&self, k: usize) -> Vec3 {
        Vec3::new(self.x[k], self.y[k], self.z[k])
    }

    /// The points of `ks` (a whole number of blocks), block by block and axis by axis.
    fn blocks(
        &self,
        ks: std::ops::Range<usize>,
    ) -> impl Iterator<Item = (Block<'_>, Block<'_>, Block<'_>)> {
        blocks(&self.x[ks.clone()])
            .zip(blocks(&self.y[ks.clone()]))
            .zip(blocks(&self.z[ks]))
            .map(|((x, y), z)| (x, y, z))
    }
}

/// `left[k] + right[k] + area(a, p_k, a + e)` for a block of splits: the arithmetic of
/// `0.5 * (p - a).cross(e).length()` in glam, operation for operation, so that the values are
/// the scalar loop's to the bit, written over fixed-size arrays so that it compiles to vector
/// instructions.
fn block_values(
    left: Block,
    right: Block,
    (x, y, z): (Block, Block, Block),
    a: Vec3,
    e: Vec3,
) -> [f32; SPLIT_BLOCK] {
    std::array::from_fn(|k| {
        let (dx, dy, dz) = (x[k] - a.x, y[k] - a.y, z[k] - a.z);
        let cx = dy * e.z - e.y * dz;
        let cy = dz * e.x - e.z * dx;
        let cz = dx * e.y - e.x * dy;
        let area = 0.5 * ((cx * cx) + (cy * cy) + (cz * cz)).sqrt();
        left[k] + right[k] + area
    })
}

/// Liepa's refinement: a triangle is split at its centroid when the centroid is farther
/// (by sqrt 2) from each corner than both the corner's and the centroid's edge-length
/// scale; after each round of splits, edges are flipped toward a Delaunay patch.
fn refine(context: &Context, patch: &mut Patch) {
    const DENSITY: f32 = std::f32::consts::SQRT_2;
    for _ in 0..MAX_REFINE_ROUNDS {
        let mut split_any = false;
        let current = std::mem::take(&mut patch.triangles);
        let mut next = Vec::with_capacity(current.len() * 3);
        for &t in &current {
            let [a, b, c] = t.map(|v| patch.position(v));
            let centre = (a + b + c) / 3.0;
            let scales = t.map(|v| patch.scale(v));
            let scale = scales.iter().sum::<f32>() / 3.0;
            let splits = scales.iter().zip([a, b, c]).all(|(&s, corner)| {
                let d = DENSITY * centre.distance(corner);
                d > scale && d > s
            });
            if splits {
                next.extend(patch.split_at_centroid(t, centre, scale));
                split_any = true;
            } else {
                next.push(t);
            }
        }
        patch.triangles = next;
        if !split_any {
            break;
        }
        relax(context, patch);
    }
    relax(context, patch);
}

/// Splits every interior patch edge whose two ends are on the border at its midpoint (the
/// new vertex gets their mean edge-length scale and UV); false when there is none.
fn split_border_chords(patch: &mut Patch) -> bool {
    let chords: Vec<[u32; 2]> = interior_edges(&sorted_sides(&patch.triangles))
        .map(|(edge, _)| edge)
        .filter(|edge| edge.iter().all(|&v| v < patch.base))
        .collect();
    if chords.is_empty() {
        return false;
    }
    let mut middle: HashMap<[u32; 2], u32> = HashMap::with_capacity(chords.len());
    for [a, b] in chords {
        let centre = (patch.position(a) + patch.position(b)) / 2.0;
        let scale = (patch.scale(a) + patch.scale(b)) / 2.0;
        let uv = (patch.uv(a) + patch.uv(b)) / 2.0;
        middle.insert([a, b], patch.add_vertex(centre, scale, uv));
    }
    let current = std::mem::take(&mut patch.triangles);
    for t in current {
        // m[k]: the vertex in the middle of side k (corners k and k + 1), if it was split.
        let m: [Option<u32>; 3] =
            std::array::from_fn(|k| middle.get(&edge_key(t[k], t[(k + 1) % 3])).copied());
        patch.triangles.extend(split_sides(t, m));
    }
    true
}

/// Triangle `t` with the sides that have a middle vertex `m[k]` split there, orientation
/// kept: one split side makes two triangles, two make three, three make four.
fn split_sides(t: [u32; 3], m: [Option<u32>; 3]) -> Vec<[u32; 3]> {
    let corner = |k: usize| t[k % 3];
    match m {
        [None, None, None] => vec![t],
        [Some(a), Some(b), Some(c)] => vec![[t[0], a, c], [a, t[1], b], [c, b, t[2]], [a, b, c]],
        _ => {
            let split = |k: usize| m[k % 3];
            let count = m.iter().flatten().count();
            if count == 1 {
                let k = (0..3).find(|&k| split(k).is_some()).expect("one side");
                let mk = split(k).expect("split");
                vec![
                    [corner(k), mk, corner(k + 2)],
                    [mk, corner(k + 1), corner(k + 2)],
                ]
            } else {
                // Sides k and k + 1 are split, side k + 2 is not.
                let k = (0..3)
                    .find(|&k| split(k).is_some() && split(k + 1).is_some())
                    .expect("two neighbouring sides");
                let (mk, next) = (split(k).expect("split"), split(k + 1).expect("split"));
                vec![
                    [mk, corner(k + 1), next],
                    [corner(k), mk, next],
                    [corner(k), next, corner(k + 2)],
                ]
            }
        }
    }
}

/// Flips interior patch edges where the largest angle between neighbouring normals over
/// the flip's two triangles and their four neighbours falls, sweeping the patch until no
/// flip helps (at most a few sweeps); false when nothing was flipped. A flip that would make
/// an edge the patch or the mesh already has, or a triangle with no area, is refused.
fn flip_toward_flatter(context: &Context, patch: &mut Patch) -> bool {
    const SWEEPS: usize = 10;
    let sides = sorted_sides(&patch.triangles);
    let mut adjacency = Adjacency::new(&patch.triangles, &sides);
    let mut edges = PatchEdges::new(&sides);
    let mut flipped_any = false;
    for _ in 0..SWEEPS {
        let mut flipped = false;
        for f in 0..patch.triangles.len() {
            for side in 0..3 {
                let Some(g) = adjacency.across(f, side) else {
                    continue;
                };
                let Some(quad) = Quad::around(patch, &adjacency, f, side, g) else {
                    continue;
                };
                if edges.may_make(context, quad.c, quad.d)
                    && quad.flatter_flipped(patch)
                    && adjacency.flip(&mut patch.triangles, f, side, g)
                {
                    edges.flipped([quad.a, quad.b], [quad.c, quad.d]);
                    flipped = true;
                }
            }
        }
        flipped_any |= flipped;
        if !flipped {
            break;
        }
    }
    flipped_any
}

/// Two patch triangles f = (a, b, c) and g = (b, a, d) across their shared side (a, b), with
/// the triangles across their four other sides.
struct Quad {
    a: u32,
    b: u32,
    c: u32,
    d: u32,
    /// Across (b, c), (c, a), (a, d) and (d, b).
    around: [Option<usize>; 4],
}

impl Quad {
    fn around(
        patch: &Patch,
        adjacency: &Adjacency,
        f: usize,
        side: usize,
        g: usize,
    ) -> Option<Self> {
        let t = patch.triangles[f];
        let (a, b, c) = (t[side], t[(side + 1) % 3], t[(side + 2) % 3]);
        let u = patch.triangles[g];
        let sg = (0..3).find(|&k| u[k] == b && u[(k + 1) % 3] == a)?;
        let d = u[(sg + 2) % 3];
        (c != d).then(|| Self {
            a,
            b,
            c,
            d,
            around: [
                adjacency.across(f, (side + 1) % 3),
                adjacency.across(f, (side + 2) % 3),
                adjacency.across(g, (sg + 1) % 3),
                adjacency.across(g, (sg + 2) % 3),
            ],
        })
    }

    /// Whether (c, a, d) and (d, b, c) meet each other and the four neighbours at a smaller
    /// largest normal angle than (a, b, c) and (b, a, d) do, and both have an area.
    fn flatter_flipped(&self, patch: &Patch) -> bool {
        let normal = |t: [u32; 3]| {
            let [p, q, r] = t.map(|v| patch.position(v));
            (q - p).cross(r - p)
        };
        let [bc, ca, ad, db] = self.around.map(|h| h.map(|h| normal(patch.triangles[h])));
        let worst = |f: Vec3, g: Vec3, pairs: [(Vec3, Option<Vec3>); 4]| {
            pairs
                .iter()
                .filter_map(|&(x, y)| Some(x.angle_between(y?)))
                .fold(f.angle_between(g), f32::max)
        };
        let (f, g) = (
            normal([self.a, self.b, self.c]),
            normal([self.b, self.a, self.d]),
        );
        let before = worst(f, g, [(f, bc), (f, ca), (g, ad), (g, db)]);
        let (f, g) = (
            normal([self.c, self.a, self.d]),
            normal([self.d, self.b, self.c]),
        );
        // No area: a cross product below a millionth of the squared diagonal.
        let tiny = 1e-6
            * patch
                .position(self.c)
                .distance_squared(patch.position(self.d));
        if f.length() <= tiny || g.length() <= tiny {
            return false;
        }
        let after = worst(f, g, [(f, ca), (f, ad), (g, db), (g, bc)]);
        after < before - 1e-3
    }
}

/// Splits every patch triangle at its centroid, then relaxes the edges.
fn split_every_triangle(context: &Context, patch: &mut Patch) {
    let current = std::mem::take(&mut patch.triangles);
    let mut next = Vec::with_capacity(current.len() * 3);
    for t in current {
        let [a, b, c] = t.map(|v| patch.position(v));
        let scale = t.iter().map(|&v| patch.scale(v)).sum::<f32>() / 3.0;
        next.extend(patch.split_at_centroid(t, (a + b + c) / 3.0, scale));
    }
    patch.triangles = next;
    relax(context, patch);
}

/// Flips interior patch edges whose two opposite angles add up to more than pi (the
/// Delaunay criterion) until none does, or until a flip budget runs out (on a curved patch
/// flips need not settle). A flip that would make an edge the patch or the mesh already has
/// (between two border vertices) is refused.
///
/// The patch's triangle adjacency is built once and follows every flip locally: a flip
/// changes two triangles and stacks the four sides around them, so a call costs one sort of
/// the patch's sides and then time in proportion to the flips. (Sorting the sides again for
/// every round of flips, once after each round of splits, was most of the refinement's time
/// on a mouth opening.)
fn relax(context: &Context, patch: &mut Patch) {
    let sides = sorted_sides(&patch.triangles);
    let mut adjacency = Adjacency::new(&patch.triangles, &sides);
    let mut edges = PatchEdges::new(&sides);
    // Sides to look at, as (triangle, side): a stack, every interior edge in key order
    // first, then the sides around each flip, looked at before the rest.
    let mut pending: Vec<(usize, usize)> = interior_edges(&sides)
        .map(|(edge, [f, _])| (f, side_index(patch.triangles[f], edge)))
        .collect();
    pending.reverse();
    let mut budget = 20 * pending.len();
    while let Some((f, side)) = pending.pop() {
        if budget == 0 {
            break;
        }
        let Some(g) = adjacency.across(f, side) else {
            continue;
        };
        let t = patch.triangles[f];
        let (a, b, c) = (t[side], t[(side + 1) % 3], t[(side + 2) % 3]);
        let d = *patch.triangles[g]
            .iter()
            .find(|&&v| v != a && v != b)
            .expect("third vertex");
        if c == d {
            continue;
        }
        // The angles first: most sides looked at are already Delaunay, and the tests for
        // an edge that exists already cost more (in the profile, half of the relaxation).
        let p = |v: u32| patch.position(v);
        let angle = |o: u32| (p(a) - p(o)).angle_between(p(b) - p(o));
        if angle(c) + angle(d) <= std::f32::consts::PI + 1e-4 {
            continue;
        }
        if !edges.may_make(context, c, d) || !adjacency.flip(&mut patch.triangles, f, side, g) {
            continue;
        }
        budget -= 1;
        edges.flipped([a, b], [c, d]);
        // The quad's four outer sides may no longer be Delaunay.
        pending.extend([(f, 0), (f, 1), (g, 0), (g, 1)]);
    }
}

/// The patch's edges while flips change them: the ones it started with, and those the flips
/// made and unmade since, so that a flip never makes an edge the patch (or, between two border
/// vertices, the mesh) already has.
struct PatchEdges {
    /// Sorted, from `sorted_sides`.
    present: Vec<[u32; 2]>,
    made: HashSet<[u32; 2]>,
    unmade: HashSet<[u32; 2]>,
}

impl PatchEdges {
    fn new(sides: &[([u32; 2], usize)]) -> Self {
        let mut present: Vec<[u32; 2]> = sides.iter().map(|&(e, _)| e).collect();
        present.dedup();
        Self {
            present,
            made: HashSet::new(),
            unmade: HashSet::new(),
        }
    }

    /// Whether a flip may make the edge (c, d).
    fn may_make(&self, context: &Context, c: u32, d: u32) -> bool {
        let edge = edge_key(c, d);
        let exists = self.made.contains(&edge)
            || (!self.unmade.contains(&edge) && self.present.binary_search(&edge).is_ok());
        !exists && !context.has_edge(c, d)
    }

    /// A flip replaced the edge `old` by `new`.
    fn flipped(&mut self, [a, b]: [u32; 2], [c, d]: [u32; 2]) {
        let (old, new) = (edge_key(a, b), edge_key(c, d));
        self.made.remove(&old);
        self.unmade.insert(old);
        self.unmade.remove(&new);
        self.made.insert(new);
    }
}

/// Which side of triangle `t` (side k joins corners k and k + 1) is the undirected `edge`.
fn side_index(t: [u32; 3], edge: [u32; 2]) -> usize {
    (0..3)
        .find(|&k| edge_key(t[k], t[(k + 1) % 3]) == edge)
        .expect("the edge is a side of the triangle")
}

/// The triangle across each side of each patch triangle (none across the border).
struct Adjacency {
    across: Vec<[u32; 3]>,
}

impl Adjacency {
    const NONE: u32 = u32::MAX;

    fn new(triangles: &[[u32; 3]], sides: &[([u32; 2], usize)]) -> Self {
        let mut across = vec![[Self::NONE; 3]; triangles.len()];
        for (edge, [f, g]) in interior_edges(sides) {
            across[f][side_index(triangles[f], edge)] = g as u32;
            across[g][side_index(triangles[g], edge)] = f as u32;
        }
        Self { across }
    }

    fn across(&self, f: usize, side: usize) -> Option<usize> {
        Some(self.across[f][side])
            .filter(|&g| g != Self::NONE)
            .map(|g| g as usize)
    }

    /// Flips the side `side` of triangle `f`, shared with `g`: f = (a, b, c) and
    /// g = (b, a, d) become (c, a, d) and (d, b, c), orientation kept, and the triangles
    /// around them follow. False (nothing changed) where `g` runs the side the same way as
    /// `f`: the two are inconsistently oriented and a flip would not keep either's.
    fn flip(&mut self, triangles: &mut [[u32; 3]], f: usize, side: usize, g: usize) -> bool {
        let t = triangles[f];
        let (a, b, c) = (t[side], t[(side + 1) % 3], t[(side + 2) % 3]);
        let u = triangles[g];
        let Some(sg) = (0..3).find(|&k| u[k] == b && u[(k + 1) % 3] == a) else {
            return false;
        };
        let d = u[(sg + 2) % 3];
        let (bc, ca) = (
            self.across[f][(side + 1) % 3],
            self.across[f][(side + 2) % 3],
        );
        let (ad, db) = (self.across[g][(sg + 1) % 3], self.across[g][(sg + 2) % 3]);
        triangles[f] = [c, a, d];
        triangles[g] = [d, b, c];
        self.across[f] = [ca, ad, g as u32];
        self.across[g] = [db, bc, f as u32];
        self.repoint(triangles, ad, edge_key(a, d), f as u32);
        self.repoint(triangles, bc, edge_key(b, c), g as u32);
        true
    }

    /// Triangle `h`'s side along `edge` now has `to` across it.
    fn repoint(&mut self, triangles: &[[u32; 3]], h: u32, edge: [u32; 2], to: u32) {
        if h != Self::NONE {
            let k = side_index(triangles[h as usize], edge);
            self.across[h as usize][k] = to;
        }
    }
}

/// Every triangle side by its undirected edge, sorted: runs of one key are an edge's faces,
/// in face order. (The relaxation rebuilds this after every round of flips; a hash map
/// rebuilt that often cost more than the flips.)
fn sorted_sides(triangles: &[[u32; 3]]) -> Vec<([u32; 2], usize)> {
    let mut sides: Vec<([u32; 2], usize)> = triangles
        .iter()
        .enumerate()
        .flat_map(|(f, t)| (0..3).map(move |s| (edge_key(t[s], t[(s + 1) % 3]), f)))
        .collect();
    sides.sort_unstable();
    sides
}

/// The edges with exactly two faces, in key order, from `sorted_sides`.
fn interior_edges(
    sides: &[([u32; 2], usize)],
) -> impl Iterator<Item = ([u32; 2], [usize; 2])> + '_ {
    sides
        .chunk_by(|x, y| x.0 == y.0)
        .filter(|run| run.len() == 2)
        .map(|run| (run[0].0, [run[0].1, run[1].1]))
}

/// Solves the bi-Laplace equation for the patch's new vertices. The Laplacian at a vertex
/// reaches its neighbours, and from the border into the mesh around the hole; those
/// positions are fixed, which is what bends the patch into the surrounding surface.
///
/// Weights are cotangents, recomputed from the last solution a few times: uniform
/// ("umbrella") weights make the patch sag wherever its edges are shorter or longer than
/// the mesh's, and the first patch is flat, so its own cotangents are only a start.
///
/// The normalised Laplacian is `L = D^-1 K`, with `K` the symmetric matrix of cotangent
/// weights and `D` their sums. Each equation is multiplied by its vertex's sum: `L L x = 0`
/// becomes `K D^-1 K x = 0` and `L x = 0` becomes `-K x = 0`, the same solutions, but over
/// the new vertices both systems are symmetric positive definite (the weights are positive),
/// so a sparse Cholesky factorisation solves them, at about a third of the cost of the LU the
/// unscaled systems needed.
fn fair(
    mesh_triangles: &[[u32; 3]],
    context: &Context,
    ring: &[u32],
    patch: &mut Patch,
    fairing: Fairing,
) -> Result<(), String> {
    const ROUNDS: usize = 3;
    let n = patch.added.len();
    let stencil = Stencil::new(mesh_triangles, context, ring, patch);
    let mut symbolic: Option<SymbolicCholesky<usize>> = None;
    for _ in 0..ROUNDS {
        let positions: Vec<DVec3> = stencil
            .vertices
            .iter()
            .map(|&v| patch.position(v).as_dvec3())
            .collect();
        let rows: Vec<LaplacianRow> = stencil
            .faces
            .iter()
            .zip(0..)
            .map(|(faces, w)| laplacian_row(&positions, w, faces))
            .collect();
        let (matrix, rhs) = assemble(&rows, n, &positions, fairing);
        // Every round has the same pattern (the patch's triangles do not change, and every
        // coefficient is kept, even one that happens to vanish), so the ordering and symbolic
        // factorisation are done once.
        let symbolic = match &symbolic {
            Some(symbolic) => symbolic,
            None => symbolic.insert(order_supernodal(&matrix)?),
        };
        let solution = solve_positive_definite(symbolic, &matrix, rhs)?;
        for (i, added) in patch.added.iter_mut().enumerate() {
            let q = Vec3::new(
                solution[(i, 0)] as f32,
                solution[(i, 1)] as f32,
                solution[(i, 2)] as f32,
            );
            if !q.is_finite() {
                return Err("the fairing solve gave non-finite positions".into());
            }
            *added = q;
        }
    }
    Ok(())
}

/// The vertices and triangles a fairing system reads, numbered for it: the patch's new
/// vertices first (0..n, the unknowns), then the border in ring order, then the mesh
/// vertices around the border.
struct Stencil {
    /// Mesh (or patch) vertex of each number.
    vertices: Vec<u32>,
    /// Triangles around each new and border vertex (the patch's, and the mesh's at the
    /// border), in this numbering: a Laplacian row each.
    faces: Vec<Vec<[u32; 3]>>,
}

impl Stencil {
    fn new(mesh_triangles: &[[u32; 3]], context: &Context, ring: &[u32], patch: &Patch) -> Self {
        let n = patch.added.len();
        let mut vertices: Vec<u32> = (0..n as u32).map(|i| patch.base + i).collect();
        vertices.extend(ring);
        let mut numbers: HashMap<u32, u32> =
            ring.iter().zip(n as u32..).map(|(&v, i)| (v, i)).collect();
        let mut number = |v: u32| match v.checked_sub(patch.base) {
            Some(i) => i,
            None => *numbers.entry(v).or_insert_with(|| {
                vertices.push(v);
                vertices.len() as u32 - 1
            }),
        };
        let mut faces: Vec<Vec<[u32; 3]>> = vec![Vec::new(); n + ring.len()];
        for t in &patch.triangles {
            let local = t.map(&mut number);
            for v in local {
                faces[v as usize].push(local);
            }
        }
        for (i, &v) in ring.iter().enumerate() {
            for &f in context.topology.vertex_faces(v as usize) {
                let local = mesh_triangles[f as usize].map(&mut number);
                faces[n + i].push(local);
            }
        }
        Self { vertices, faces }
    }
}

/// The fairing system over the `n` unknowns, from the Laplacian rows of the stencil:
/// the upper triangle of its symmetric matrix, and the right-hand side the fixed vertices
/// at `positions` give.
fn assemble(
    rows: &[LaplacianRow],
    n: usize,
    positions: &[DVec3],
    fairing: Fairing,
) -> (SparseColMat<usize, f64>, Mat<f64>) {
    const NONE: u32 = u32::MAX;
    let mut rhs = Mat::<f64>::zeros(n, 3);
    // One equation (a row) at a time, its coefficients summed in a dense accumulator:
    // `slot[z]` is where vertex z's coefficient is, in `coefficients`.
    let mut slot = vec![NONE; positions.len()];
    let mut coefficients: Vec<(u32, f64)> = Vec::new();
    let (mut column_starts, mut row_indices, mut values) = (vec![0], Vec::new(), Vec::new());
    let mut upper: Vec<(u32, f64)> = Vec::new();
    for (row, laplacian) in rows[..n].iter().enumerate() {
        let mut add = |z: u32, c: f64| match slot[z as usize] {
            NONE => {
                slot[z as usize] = coefficients.len() as u32;
                coefficients.push((z, c));
            }
            k => coefficients[k as usize].1 += c,
        };
        match fairing {
            // (K D^-1 K x)_u = sum over w of K_uw * K(x)_w / D_w.
            Fairing::Smooth => {
                for &(w, kuw) in &laplacian.weights {
                    // A neighbour of a new vertex is new or on the border: it has a row.
                    let next = &rows[w as usize];
                    let scale = kuw / next.total;
                    for &(z, kwz) in &next.weights {
                        add(z, scale * kwz);
                    }
                }
            }
            // -K(x)_u = 0: the patch meets the border, not the ring around it.
            Fairing::Membrane => {
                for &(z, kuz) in &laplacian.weights {
                    add(z, -kuz);
                }
            }
        }
        upper.clear();
        for &(z, c) in &coefficients {
            slot[z as usize] = NONE;
            if (z as usize) < n {
                // Equation `row`'s coefficients at unknowns up to `row` are the lower
                // triangle's row, so the upper triangle's column: all the factorisation reads.
                if z as usize <= row {
                    upper.push((z, c));
                }
            } else {
                let q = positions[z as usize];
                for axis in 0..3 {
                    rhs[(row, axis)] -= c * q[axis];
                }
            }
        }
        coefficients.clear();
        upper.sort_unstable_by_key(|&(z, _)| z);
        row_indices.extend(upper.iter().map(|&(z, _)| z as usize));
        values.extend(upper.iter().map(|&(_, c)| c));
        column_starts.push(row_indices.len());
    }
    // Sorted and without repeats by construction, which the checked constructor asserts.
    let pattern = SymbolicSparseColMat::new_checked(n, n, column_starts, None, row_indices);
    (SparseColMat::new(pattern, values), rhs)
}

/// The fill-reducing ordering (AMD) and symbolic Cholesky factorisation of a fairing
/// system, always supernodal: faer's own choice for these patches is the simplicial one,
/// which took twice as long to factorise a mouth opening's bi-Laplacian (3,100 unknowns,
/// 5.8 against 2.9 ms per round).
fn order_supernodal(matrix: &SparseColMat<usize, f64>) -> Result<SymbolicCholesky<usize>, String> {
    let params = CholeskySymbolicParams {
        supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SUPERNODAL,
        ..Default::default()
    };
    factorize_symbolic_cholesky(
        matrix.symbolic(),
        Side::Upper,
        SymmetricOrdering::Amd,
        params,
    )
    .map_err(|e| format!("the fairing system could not be ordered ({e:?})"))
}

/// Solves `matrix x = rhs` by the Cholesky factorisation of `matrix` (its upper triangle)
/// with the pattern `symbolic`.
fn solve_positive_definite(
    symbolic: &SymbolicCholesky<usize>,
    matrix: &SparseColMat<usize, f64>,
    mut rhs: Mat<f64>,
) -> Result<Mat<f64>, String> {
    let par = Par::Seq;
    let scratch = symbolic
        .factorize_numeric_llt_scratch::<f64>(par, Default::default())
        .or(symbolic.solve_in_place_scratch::<f64>(rhs.ncols(), par));
    let mut buffer = MemBuffer::try_new(scratch)
        .map_err(|_| "no memory for the fairing system's factorisation".to_string())?;
    let stack = MemStack::new(&mut buffer);
    let mut factor = vec![0.0; symbolic.len_val()];
    let llt = symbolic
        .factorize_numeric_llt(
            &mut factor,
            matrix.as_ref(),
            Side::Upper,
            Default::default(),
            par,
            stack,
            Default::default(),
        )
        .map_err(|e| format!("the fairing system is not positive definite ({e:?})"))?;
    llt.solve_in_place_with_conj(faer::Conj::No, rhs.as_mut(), par, stack);
    Ok(rhs)
}

/// Row `w` of the cotangent Laplacian before normalisation: `K(x)_w = sum_z c_wz (x_z -
/// x_w)`, as the weights `c_wz` and `-total` at `w` itself, and `total = sum_z c_wz`, what
/// the normalised Laplacian divides it by.
struct LaplacianRow {
    weights: Vec<(u32, f64)>,
    total: f64,
}

/// Row `w` of the cotangent Laplacian, from the triangles around `w`. Cotangents of obtuse
/// angles are negative and would let the system lose its diagonal dominance (and its
/// definiteness); they are clamped to a small positive weight.
fn laplacian_row(positions: &[DVec3], w: u32, faces: &[[u32; 3]]) -> LaplacianRow {
    const MIN_WEIGHT: f64 = 0.05;
    let p = |v: u32| positions[v as usize];
    let mut weights: Vec<(u32, f64)> = Vec::new();
    let mut add = |z: u32, c: f64| match weights.iter_mut().find(|(y, _)| *y == z) {
        Some((_, total)) => *total += c,
        None => weights.push((z, c)),
    };
    for t in faces {
        let k = t.iter().position(|&v| v == w).expect("w is on its faces");
        let (a, b) = (t[(k + 1) % 3], t[(k + 2) % 3]);
        let cot = |o: u32, x: u32, y: u32| {
            let (u, v) = (p(x) - p(o), p(y) - p(o));
            u.dot(v) / u.cross(v).length().max(1e-12)
        };
        // Edge (w, a) is opposite b, edge (w, b) opposite a.
        add(a, 0.5 * cot(b, w, a));
        add(b, 0.5 * cot(a, w, b));
    }
    for (_, c) in &mut weights {
        *c = c.max(MIN_WEIGHT);
    }
    let total: f64 = weights.iter().map(|(_, c)| c).sum();
    weights.push((w, -total));
    LaplacianRow { weights, total }
}

/// Largest angle between the normals of two patch triangles that share an edge.
pub(super) fn max_normal_angle(position: impl Fn(u32) -> Vec3, triangles: &[[u32; 3]]) -> f32 {
    max_normal_angle_where(position, triangles, |_| true)
}

/// Largest angle between the normals of two patch triangles that share an edge, neither of
/// them with a corner below `base` (on the hole's border: a patch's only mesh vertices).
fn max_normal_angle_inside(
    position: impl Fn(u32) -> Vec3,
    triangles: &[[u32; 3]],
    base: u32,
) -> f32 {
    max_normal_angle_where(position, triangles, |t| t.iter().all(|&v| v >= base))
}

/// Largest angle between the normals of two triangles that share an edge, over the pairs
/// whose triangles both pass `counts`.
fn max_normal_angle_where(
    position: impl Fn(u32) -> Vec3,
    triangles: &[[u32; 3]],
    counts: impl Fn(&[u32; 3]) -> bool,
) -> f32 {
    let normal = |t: &[u32; 3]| {
        let [a, b, c] = t.map(&position);
        (b - a).cross(c - a).normalize_or_zero()
    };
    interior_edges(&sorted_sides(triangles))
        .filter(|&(_, [f, g])| counts(&triangles[f]) && counts(&triangles[g]))
        .map(|(_, [f, g])| {
            normal(&triangles[f])
                .angle_between(normal(&triangles[g]))
                .to_degrees()
        })
        .fold(0.0, f32::max)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::Mesh;

    /// A long quad a-b-c-d, its corners c and d raised: split along the long diagonal a-b
    /// its halves meet at 22.6 degrees, along the short one c-d at 11.4. With `mesh_edge`,
    /// the mesh around it already has the edge c-d (a triangle c-d-e).
    fn quad_patch(mesh_edge: bool) -> (Work, Vec<[u32; 3]>) {
        let positions = vec![
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(4.0, 0.0, 0.0),
            Vec3::new(2.0, 1.0, 0.2),
            Vec3::new(2.0, -1.0, 0.2),
            Vec3::new(9.0, 0.0, 0.0),
        ];
        let triangles = if mesh_edge { [2, 3, 4] } else { [1, 4, 2] };
        let mesh = Mesh::from_triangles(positions, &[triangles]).expect("a valid mesh");
        (Work::from_mesh(&mesh), vec![[0, 1, 2], [1, 0, 3]])
    }

    fn flipped(mesh_edge: bool) -> (bool, f32, f32, Vec<[u32; 3]>) {
        let (mut work, triangles) = quad_patch(mesh_edge);
        let topology = work.take_topology();
        let context = Context::new(&work, topology);
        let mut patch = Patch {
            mesh: &work.positions,
            base: work.positions.len() as u32,
            added: Vec::new(),
            triangles,
            context: &context,
            added_scale: Vec::new(),
            added_uv: Vec::new(),
        };
        let before = patch.max_normal_angle();
        let any = flip_toward_flatter(&context, &mut patch);
        (any, before, patch.max_normal_angle(), patch.triangles)
    }

    #[test]
    fn an_edge_is_flipped_where_its_quad_is_flatter_the_other_way() {
        let (any, before, after, triangles) = flipped(false);
        assert!(any);
        assert!(
            (before - 22.6).abs() < 0.1 && (after - 11.4).abs() < 0.1,
            "{before} -> {after}"
        );
        let has = |a: u32, b: u32| triangles.iter().any(|t| t.contains(&a) && t.contains(&b));
        assert!(has(2, 3) && !has(0, 1), "{triangles:?}");
    }

    #[test]
    fn a_flip_that_would_repeat_a_mesh_edge_is_refused() {
        let (any, before, after, triangles) = flipped(true);
        assert!(!any);
        assert_eq!(before, after);
        assert_eq!(triangles, vec![[0, 1, 2], [1, 0, 3]]);
    }

    /// Every way of splitting a triangle's sides keeps its area and orientation (the pieces'
    /// area vectors add up to the whole's) and uses each half side exactly once.
    #[test]
    fn split_sides_tiles_the_triangle_in_its_orientation() {
        let corners = [
            Vec3::ZERO,
            Vec3::new(4.0, 0.0, 1.0),
            Vec3::new(1.0, 3.0, 0.0),
        ];
        let t = [0u32, 1, 2];
        let area_vector = |t: &[u32; 3], p: &[Vec3]| {
            let [a, b, c] = t.map(|v| p[v as usize]);
            (b - a).cross(c - a)
        };
        for mask in 0..8u32 {
            let mut positions = corners.to_vec();
            let m: [Option<u32>; 3] = std::array::from_fn(|k| {
                (mask >> k & 1 == 1).then(|| {
                    positions.push((corners[k] + corners[(k + 1) % 3]) / 2.0);
                    positions.len() as u32 - 1
                })
            });
            let pieces = split_sides(t, m);
            assert_eq!(pieces.len(), 1 + mask.count_ones() as usize, "mask {mask}");
            let total: Vec3 = pieces.iter().map(|p| area_vector(p, &positions)).sum();
            let whole = area_vector(&t, &positions);
            assert!(
                (total - whole).length() < 1e-5,
                "mask {mask}: {total} != {whole}"
            );
            for piece in &pieces {
                let own = area_vector(piece, &positions);
                assert!(
                    own.dot(whole) > 0.0,
                    "mask {mask}: {piece:?} is turned over"
                );
            }
            // The triangle's border, its split sides as two halves, is walked once each way
            // round: every directed border side appears once, and no inner side is unpaired.
            let sides: Vec<[u32; 2]> = pieces
                .iter()
                .flat_map(|p| (0..3).map(move |k| [p[k], p[(k + 1) % 3]]))
                .collect();
            let unpaired = sides
                .iter()
                .filter(|[a, b]| !sides.contains(&[*b, *a]))
                .count();
            assert_eq!(unpaired, 3 + mask.count_ones() as usize, "mask {mask}");
        }
    }
}
