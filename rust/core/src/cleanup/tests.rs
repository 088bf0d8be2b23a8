//! Each step against exactly its defect, injected into a clean mesh (the ICT FaceKit head, or
//! synthetic grids and spheres), then everything at once, then the real menpo3d scan.
//!
//! A scan under test is a triangle list plus, per triangle, whether it was injected; the
//! checks are that injected triangles are gone and the true surface's are all still there.

use std::path::{Path, PathBuf};

use glam::{Vec2, Vec3};

use super::holes::max_normal_angle;
use super::*;
use crate::io::read_mesh;
use crate::mesh::Polygons;
use crate::topology::Topology;

// ---------------------------------------------------------------- fixtures

fn ict_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/ict-facekit")
}

/// The ICT head (its largest component: face, head and neck, without the eyeballs) as a
/// clean triangle mesh with UVs, or None (with the reason printed) when the data is absent.
fn ict_head_with_linings() -> Option<Scan> {
    let path = ict_dir().join("neutral.obj");
    if !path.exists() {
        eprintln!("skipped: ICT FaceKit data not found at {}", path.display());
        return None;
    }
    let mesh = read_mesh(&path).expect("ICT neutral reads");
    let labels = Topology::new(mesh.vertex_count(), mesh.triangles())
        .components()
        .labels;
    let uvs = mesh.corner_uvs().expect("ICT has UVs");
    let mut scan = Scan {
        positions: mesh.positions().to_vec(),
        ..Default::default()
    };
    for (t, tri) in mesh.triangles().iter().enumerate() {
        if labels[t] == 0 {
            let corners = mesh.triangle_corners()[t].map(|c| uvs[c as usize]);
            scan.push(*tri, corners, false);
        }
    }
    Some(scan)
}

/// [`ict_head_with_linings`] without its eye sockets' linings: what a scan of that face
/// would be.
fn ict_head() -> Option<Scan> {
    let mut scan = ict_head_with_linings()?;
    // The ICT head goes on past the eyelids into a lining of the eye sockets, which folds
    // back by more than 90 degrees within three rings of its border. No scanner sees it: a
    // scan stops at the eyelid rims. The lining (four rings from the two eye borders, the
    // two shortest loops) is cut off, so the head is what a scan of that face would be.
    let topology = scan.topology();
    let mut loops = topology.boundary_loops();
    let length = |l: &Vec<u32>| {
        (0..l.len())
            .map(|k| {
                scan.positions[l[k] as usize]
                    .distance(scan.positions[l[(k + 1) % l.len()] as usize])
            })
            .sum::<f32>()
    };
    loops.sort_by(|a, b| length(a).total_cmp(&length(b)));
    let mut front: Vec<u32> = loops.iter().take(2).flatten().copied().collect();
    let mut cut = vec![false; scan.triangles.len()];
    for _ in 0..4 {
        let mut next = Vec::new();
        for v in front {
            for &f in topology.vertex_faces(v as usize) {
                if !cut[f as usize] {
                    cut[f as usize] = true;
                    next.extend(scan.triangles[f as usize]);
                }
            }
        }
        front = next;
    }
    let keep: Vec<usize> = (0..scan.triangles.len()).filter(|&t| !cut[t]).collect();
    scan.triangles = keep.iter().map(|&t| scan.triangles[t]).collect();
    scan.uvs = keep.iter().map(|&t| scan.uvs[t]).collect();
    scan.injected = vec![false; keep.len()];
    Some(scan)
}

/// A scan being built: triangles, their UVs, and which ones are injected defects.
#[derive(Clone, Default)]
struct Scan {
    positions: Vec<Vec3>,
    triangles: Vec<[u32; 3]>,
    uvs: Vec<[Vec2; 3]>,
    injected: Vec<bool>,
}

impl Scan {
    fn push(&mut self, t: [u32; 3], uvs: [Vec2; 3], injected: bool) {
        self.triangles.push(t);
        self.uvs.push(uvs);
        self.injected.push(injected);
    }

    fn add_vertex(&mut self, p: Vec3) -> u32 {
        self.positions.push(p);
        self.positions.len() as u32 - 1
    }

    fn inject(&mut self, t: [u32; 3]) {
        self.push(t, [Vec2::ZERO; 3], true);
    }

    fn mesh(&self) -> Mesh {
        let polygons = Polygons::from_triangles(&self.triangles);
        let uvs = self.uvs.iter().flatten().copied().collect();
        Mesh::from_polygons(self.positions.clone(), polygons, Some(uvs)).expect("valid scan")
    }

    fn topology(&self) -> Topology {
        Topology::new(self.positions.len(), &self.triangles)
    }

    fn mean_edge(&self) -> f32 {
        let w = Work::from_mesh(&self.mesh());
        w.mean_edge_length()
    }

    fn normals(&self) -> Vec<Vec3> {
        normals::vertex_normals(&self.positions, &self.triangles)
    }

    /// Distance in edges of every vertex from the border (u32::MAX if unreachable).
    fn depth(&self) -> Vec<u32> {
        let topology = self.topology();
        let mut depth = vec![u32::MAX; self.positions.len()];
        let mut frontier = Vec::new();
        for e in 0..topology.edges().len() {
            if topology.is_boundary_edge(e) {
                for v in topology.edges()[e] {
                    depth[v as usize] = 0;
                    frontier.push(v);
                }
            }
        }
        let mut d = 0;
        while !frontier.is_empty() {
            d += 1;
            let mut next = Vec::new();
            for v in frontier {
                for &f in topology.vertex_faces(v as usize) {
                    for w in self.triangles[f as usize] {
                        if depth[w as usize] == u32::MAX {
                            depth[w as usize] = d;
                            next.push(w);
                        }
                    }
                }
            }
            frontier = next;
        }
        depth
    }
}

/// A small deterministic generator, so defects land at the same places on every run.
struct Lcg(u64);

impl Lcg {
    fn below(&mut self, n: usize) -> usize {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 33) as usize) % n.max(1)
    }
}

/// The report of the cleanup step called `name`.
fn step<'a>(cleaned: &'a Cleaned, name: &str) -> Option<&'a StepReport> {
    cleaned.report.steps.iter().find(|s| s.step == name)
}

/// Outcome counts of a cleanup on an injected scan.
struct Outcome {
    injected: usize,
    injected_removed: usize,
    true_faces: usize,
    true_lost: usize,
    cleaned: Cleaned,
}

impl Outcome {
    fn injected_removed_fraction(&self) -> f64 {
        self.injected_removed as f64 / self.injected.max(1) as f64
    }
    fn true_lost_fraction(&self) -> f64 {
        self.true_lost as f64 / self.true_faces.max(1) as f64
    }
    /// The bars: at least 99% of the injected faces removed, at most 0.5% of the
    /// true ones lost.
    fn assert_meets_the_bars(&self) {
        assert!(
            self.injected_removed_fraction() >= 0.99,
            "{} of {} injected removed",
            self.injected_removed,
            self.injected
        );
        assert!(
            self.true_lost_fraction() <= 0.005,
            "{} of {} true faces lost",
            self.true_lost,
            self.true_faces
        );
    }
}

fn run(scan: &Scan, options: &CleanupOptions) -> Outcome {
    let cleaned = clean(&scan.mesh(), options).expect("cleanup succeeds");
    let gone = |t: usize| cleaned.triangle_map[t] == REMOVED;
    let depth = scan.depth();
    let survivors: Vec<_> = (0..scan.triangles.len())
        .filter(|&t| scan.injected[t] && !gone(t))
        .map(|t| (t, scan.triangles[t].map(|v| depth[v as usize])))
        .collect();
    if !survivors.is_empty() {
        eprintln!("injected triangles kept (index, vertex depths): {survivors:?}");
    }
    let count = |injected: bool, removed: bool| {
        (0..scan.triangles.len())
            .filter(|&t| scan.injected[t] == injected && gone(t) == removed)
            .count()
    };
    Outcome {
        injected: scan.injected.iter().filter(|&&i| i).count(),
        injected_removed: count(true, true),
        true_faces: scan.injected.iter().filter(|&&i| !i).count(),
        true_lost: count(false, true),
        cleaned,
    }
}

fn assert_manifold_single(cleaned: &Cleaned) {
    let r = &cleaned.report;
    assert_eq!(r.output_components, 1, "{r:#?}");
    assert_eq!(r.output_non_manifold_edges, 0, "{r:#?}");
    assert_eq!(r.output_non_manifold_vertices, 0, "{r:#?}");
}

// ---------------------------------------------------------------- injectors

/// Vertices far enough from the border for a defect not to touch it, spread by `rng`.
fn interior_vertices(scan: &Scan, count: usize, min_depth: u32, rng: &mut Lcg) -> Vec<u32> {
    let depth = scan.depth();
    let candidates: Vec<u32> = (0..scan.positions.len() as u32)
        .filter(|&v| depth[v as usize] != u32::MAX && depth[v as usize] >= min_depth)
        .collect();
    let mut chosen: Vec<u32> = Vec::new();
    let spacing = 8.0 * scan.mean_edge();
    for attempt in 0.. {
        if chosen.len() == count {
            break;
        }
        assert!(
            attempt < 100_000,
            "no room for {count} defects {spacing} apart"
        );
        let v = candidates[rng.below(candidates.len())];
        let p = scan.positions[v as usize];
        if chosen
            .iter()
            .all(|&w| scan.positions[w as usize].distance(p) > spacing)
        {
            chosen.push(v);
        }
    }
    chosen
}

fn inject_unreferenced(scan: &mut Scan, count: usize) {
    for i in 0..count {
        scan.add_vertex(Vec3::new(i as f32, 100.0, 0.0));
    }
}

/// Copies of existing triangles (vertex order rotated or reversed) and zero-area triangles.
fn inject_duplicates(scan: &mut Scan, count: usize, rng: &mut Lcg) {
    let n = scan.triangles.len();
    for i in 0..count {
        let t = scan.triangles[rng.below(n)];
        scan.inject(if i % 2 == 0 {
            [t[1], t[2], t[0]]
        } else {
            [t[2], t[1], t[0]]
        });
        // A degenerate triangle: a vertex, a copy of it, and its neighbour.
        let twin = scan.add_vertex(scan.positions[t[0] as usize]);
        scan.inject([t[0], t[1], twin]);
    }
}

/// Floating islands: small grids of triangles near the surface, like hair or ear bits.
fn inject_islands(scan: &mut Scan, count: usize, rng: &mut Lcg) {
    let h = scan.mean_edge();
    for v in interior_vertices(scan, count, 3, rng) {
        let base = scan.positions[v as usize] + Vec3::new(0.0, 0.0, 5.0 * h);
        let k = 2 + rng.below(4) as u32;
        let first = scan.positions.len() as u32;
        for y in 0..=k {
            for x in 0..=k {
                scan.add_vertex(
                    base + Vec3::new(x as f32 * h, y as f32 * h, 0.3 * h * (x % 2) as f32),
                );
            }
        }
        for y in 0..k {
            for x in 0..k {
                let a = first + y * (k + 1) + x;
                scan.inject([a, a + 1, a + k + 2]);
                scan.inject([a, a + k + 2, a + k + 1]);
            }
        }
    }
}

/// Hair fins: a sheet of triangles standing on an interior edge of the surface.
fn inject_fins(scan: &mut Scan, count: usize, rng: &mut Lcg) {
    let h = scan.mean_edge();
    let normals = scan.normals();
    for v in interior_vertices(scan, count, 4, rng) {
        let topology = scan.topology();
        let f = topology.vertex_faces(v as usize)[0] as usize;
        let t = scan.triangles[f];
        let (a, b) = (t[0], t[1]);
        let n = normals[a as usize];
        let pa = scan.positions[a as usize];
        let pb = scan.positions[b as usize];
        // Two rows of the sheet above the edge.
        let c = scan.add_vertex(pa + n * h);
        let d = scan.add_vertex(pb + n * h);
        let e = scan.add_vertex(pa + n * 2.0 * h + (pb - pa) * 0.3);
        let g = scan.add_vertex(pb + n * 2.0 * h + (pb - pa) * 0.3);
        scan.inject([a, b, d]);
        scan.inject([a, d, c]);
        scan.inject([c, d, g]);
        scan.inject([c, g, e]);
    }
}

/// Hair strips reconnected at both ends: a ribbon from one interior edge to another.
fn inject_bridges(scan: &mut Scan, count: usize, rng: &mut Lcg) {
    let h = scan.mean_edge();
    let normals = scan.normals();
    let starts = interior_vertices(scan, 2 * count, 4, rng);
    for pair in starts.chunks(2) {
        let topology = scan.topology();
        let edge_at = |v: u32| {
            let t = scan.triangles[topology.vertex_faces(v as usize)[0] as usize];
            (t[0], t[1])
        };
        let (a, b) = edge_at(pair[0]);
        let (c, d) = edge_at(pair[1]);
        let lift = |p: Vec3, q: Vec3, s: f32| p + (q - p) * s;
        let mut previous = (a, b);
        let steps = 6;
        for i in 1..steps {
            let s = i as f32 / steps as f32;
            let bulge = (normals[a as usize] + normals[c as usize]).normalize_or_zero()
                * 3.0
                * h
                * (s * (1.0 - s))
                * 4.0;
            let pa = lift(scan.positions[a as usize], scan.positions[c as usize], s) + bulge;
            let pb = lift(scan.positions[b as usize], scan.positions[d as usize], s) + bulge;
            let (x, y) = (scan.add_vertex(pa), scan.add_vertex(pb));
            scan.inject([previous.0, previous.1, y]);
            scan.inject([previous.0, y, x]);
            previous = (x, y);
        }
        scan.inject([previous.0, previous.1, d]);
        scan.inject([previous.0, d, c]);
    }
}

/// Hair pyramids and bowties: fans that meet the surface in one vertex only.
fn inject_pyramids(scan: &mut Scan, count: usize, rng: &mut Lcg) {
    let h = scan.mean_edge();
    let normals = scan.normals();
    for (i, v) in interior_vertices(scan, count, 3, rng)
        .into_iter()
        .enumerate()
    {
        let p = scan.positions[v as usize];
        let n = normals[v as usize];
        let (u, w) = n.any_orthonormal_pair();
        let sides = 5;
        // A pyramid stands on the vertex (apex down) when i is even, a flat bowtie wing
        // tilted off the surface when odd.
        let (height, radius) = if i % 2 == 0 {
            (2.5 * h, 0.8 * h)
        } else {
            (0.8 * h, 1.5 * h)
        };
        let centre = p + n * height + u * (if i % 2 == 0 { 0.0 } else { 1.5 * h });
        let rim: Vec<u32> = (0..sides)
            .map(|k| {
                let a = k as f32 / sides as f32 * std::f32::consts::TAU;
                scan.add_vertex(centre + (u * a.cos() + w * a.sin()) * radius)
            })
            .collect();
        for k in 0..sides {
            scan.inject([v, rim[k], rim[(k + 1) % sides]]);
        }
    }
}

/// Narrow strips hanging off the outer border: ladders of quads grown from border edges.
fn inject_border_strips(scan: &mut Scan, count: usize, length: usize, rng: &mut Lcg) {
    let h = scan.mean_edge();
    let topology = scan.topology();
    let loops = topology.boundary_loops();
    let border_length = |l: &Vec<u32>| {
        (0..l.len())
            .map(|k| {
                scan.positions[l[k] as usize]
                    .distance(scan.positions[l[(k + 1) % l.len()] as usize])
            })
            .sum::<f32>()
    };
    // The outer border is the loop with the longest border in space.
    let outer = loops
        .iter()
        .max_by(|a, b| border_length(a).total_cmp(&border_length(b)))
        .expect("the scan has a border")
        .clone();
    let normals = scan.normals();
    let step = outer.len() / count;
    let offset = rng.below(step);
    for i in 0..count {
        let k = offset + i * step;
        let (a, b) = (outer[k], outer[(k + 1) % outer.len()]);
        let (pa, pb) = (scan.positions[a as usize], scan.positions[b as usize]);
        // Outward in the surface: perpendicular to the edge and to the normal.
        let n = normals[a as usize];
        let mut out = (pb - pa).cross(n).normalize_or_zero();
        // Pointing away from the surface's faces at the edge.
        let f = topology.vertex_faces(a as usize)[0] as usize;
        let centroid = scan.triangles[f]
            .iter()
            .map(|&v| scan.positions[v as usize])
            .sum::<Vec3>()
            / 3.0;
        if out.dot(centroid - pa) > 0.0 {
            out = -out;
        }
        // The boundary edge a -> b is run by the surface face, so the strip runs b -> a.
        // Its rungs are as far apart as the edge is long: a strip one edge wide.
        let (mut x, mut y) = (b, a);
        let rung = pa.distance(pb);
        for s in 1..=length {
            let bend = n * 0.2 * h * (s as f32).sin();
            let nx = scan.add_vertex(pb + out * (s as f32 * rung) + bend);
            let ny = scan.add_vertex(pa + out * (s as f32 * rung) + bend);
            scan.inject([x, y, ny]);
            scan.inject([x, ny, nx]);
            (x, y) = (nx, ny);
        }
    }
}

/// Spike vertices near the border: thrown out along the normal by a few of their own edge
/// lengths. Their triangles count as injected.
fn inject_spikes(scan: &mut Scan, count: usize, rng: &mut Lcg) {
    let h = scan.mean_edge();
    let local_edge = |scan: &Scan, topology: &Topology, v: u32| {
        let faces = topology.vertex_faces(v as usize);
        let total: f32 = faces
            .iter()
            .flat_map(|&f| scan.triangles[f as usize])
            .map(|w| scan.positions[w as usize].distance(scan.positions[v as usize]))
            .sum();
        total / (2 * faces.len()).max(1) as f32
    };
    let depth = scan.depth();
    let normals = scan.normals();
    let topology = scan.topology();
    let near: Vec<u32> = (0..scan.positions.len() as u32)
        .filter(|&v| (1..=2).contains(&depth[v as usize]))
        .collect();
    let mut chosen: Vec<u32> = Vec::new();
    for attempt in 0.. {
        if chosen.len() == count {
            break;
        }
        assert!(attempt < 100_000, "no room for {count} spikes");
        let v = near[rng.below(near.len())];
        let p = scan.positions[v as usize];
        if chosen
            .iter()
            .all(|&w| scan.positions[w as usize].distance(p) > 6.0 * h)
        {
            chosen.push(v);
        }
    }
    for v in chosen {
        let lift = 4.0 * local_edge(scan, &topology, v);
        scan.positions[v as usize] += normals[v as usize] * lift;
        for &f in topology.vertex_faces(v as usize) {
            scan.injected[f as usize] = true;
        }
    }
}

/// Holes: every triangle within `rings` rings of a few interior vertices is cut out. The cut
/// triangles are gone from the scan, so they are neither injected nor true faces.
fn punch_holes(scan: &mut Scan, count: usize, rings: usize, rng: &mut Lcg) -> usize {
    let centres = interior_vertices(scan, count, (rings + 4) as u32, rng);
    let topology = scan.topology();
    let mut cut = vec![false; scan.triangles.len()];
    for c in centres {
        let mut front = vec![c];
        for _ in 0..rings {
            let mut next = Vec::new();
            for v in front {
                for &f in topology.vertex_faces(v as usize) {
                    if !cut[f as usize] {
                        cut[f as usize] = true;
                        next.extend(scan.triangles[f as usize]);
                    }
                }
            }
            front = next;
        }
    }
    let keep: Vec<usize> = (0..scan.triangles.len()).filter(|&t| !cut[t]).collect();
    scan.triangles = keep.iter().map(|&t| scan.triangles[t]).collect();
    scan.uvs = keep.iter().map(|&t| scan.uvs[t]).collect();
    scan.injected = keep.iter().map(|&t| scan.injected[t]).collect();
    count
}

/// An icosphere of radius `r`, `levels` times subdivided.
fn icosphere(r: f32, levels: u32) -> Scan {
    let (directions, triangles) = crate::align::search::icosphere_mesh(levels);
    let positions: Vec<Vec3> = directions.iter().map(|d| d.as_vec3()).collect();
    let mut scan = Scan {
        positions: positions.iter().map(|p| *p * r).collect(),
        ..Default::default()
    };
    for t in triangles {
        let uv = t.map(|v| Vec2::new(positions[v as usize].x, positions[v as usize].y));
        scan.push(t, uv, false);
    }
    scan
}

/// An n x n vertex grid, two triangles per cell: a disk.
fn grid(n: u32) -> Scan {
    let mut scan = Scan::default();
    for y in 0..n {
        for x in 0..n {
            scan.add_vertex(Vec3::new(
                x as f32,
                y as f32,
                0.1 * ((x as f32) * 0.3).sin(),
            ));
        }
    }
    for y in 0..n - 1 {
        for x in 0..n - 1 {
            let v = y * n + x;
            let uv = |w: u32| Vec2::new((w % n) as f32, (w / n) as f32) / n as f32;
            scan.push([v, v + 1, v + n + 1], [v, v + 1, v + n + 1].map(uv), false);
            scan.push([v, v + n + 1, v + n], [v, v + n + 1, v + n].map(uv), false);
        }
    }
    scan
}

// ---------------------------------------------------------------- one step each

#[test]
fn clean_mesh_loses_nothing() {
    let scan = grid(30);
    let outcome = run(&scan, &CleanupOptions::default());
    assert_eq!(outcome.true_lost, 0);
    assert_eq!(outcome.cleaned.mesh.triangle_count(), scan.triangles.len());
    assert!(
        outcome
            .cleaned
            .triangle_origin
            .iter()
            .enumerate()
            .all(|(i, &o)| o == i as u32)
    );
    assert_eq!(outcome.cleaned.report.output_boundary_loops, 1);
}

#[test]
fn unreferenced_vertices_are_dropped() {
    let mut scan = grid(12);
    inject_unreferenced(&mut scan, 7);
    let cleaned = run(&scan, &CleanupOptions::default()).cleaned;
    assert_eq!(cleaned.mesh.vertex_count(), 144);
    assert!(cleaned.vertex_map[144..].iter().all(|&m| m == REMOVED));
    assert!(
        cleaned.vertex_map[..144]
            .iter()
            .enumerate()
            .all(|(i, &m)| m == i as u32)
    );
    assert_eq!(cleaned.report.steps[0].found, 7);
}

#[test]
fn duplicate_and_degenerate_triangles_are_removed() {
    let mut scan = grid(20);
    inject_duplicates(&mut scan, 10, &mut Lcg(1));
    let outcome = run(&scan, &CleanupOptions::default());
    assert_eq!(outcome.injected_removed, outcome.injected);
    assert_eq!(outcome.true_lost, 0);
    // The degenerate ones are on a vertex and its copy at the same position: the weld takes
    // them.
    let removed = |name| step(&outcome.cleaned, name).map(|s| s.triangles_removed);
    assert_eq!(removed("vertices at one position, welded"), Some(10));
    assert_eq!(removed("duplicate and degenerate triangles"), Some(10));
    assert_manifold_single(&outcome.cleaned);
}

#[test]
fn only_the_largest_component_stays() {
    let mut scan = grid(40);
    inject_islands(&mut scan, 6, &mut Lcg(2));
    let outcome = run(&scan, &CleanupOptions::default());
    assert_eq!(outcome.injected_removed, outcome.injected);
    assert_eq!(outcome.true_lost, 0);
    let components = step(&outcome.cleaned, "small components");
    assert_eq!(components.map(|s| s.found), Some(6));
}

#[test]
fn a_piece_a_quarter_the_size_of_the_largest_stays() {
    // A depth camera parts a bust's head from its shoulders: both pieces are kept.
    let mut scan = grid(40);
    let shoulders = scan.positions.len() as u32;
    let head = grid(22);
    for p in &head.positions {
        scan.add_vertex(*p + Vec3::new(0.0, 50.0, 0.0));
    }
    for (t, uv) in head.triangles.iter().zip(&head.uvs) {
        scan.push(t.map(|v| v + shoulders), *uv, false);
    }
    let outcome = run(&scan, &CleanupOptions::default());
    assert_eq!(outcome.true_lost, 0);
    assert_eq!(outcome.cleaned.report.output_components, 2);
}

#[test]
fn faces_that_join_far_apart_vertices_are_refused() {
    // A grid whose faces refer to the wrong vertices here and there, as when an OBJ lost a
    // vertex line and its faces shifted by one: most of james's faces then join neighbours
    // in the file's order, which are near, and a tenth join vertices far apart.
    let scan = grid(30);
    let count = scan.positions.len();
    let mut positions = scan.positions.clone();
    let mut rng = Lcg(5);
    for _ in 0..count / 20 {
        let (a, b) = (rng.below(count), rng.below(count));
        positions.swap(a, b);
    }
    let shifted = scan.triangles.clone();
    let mesh = Mesh::from_triangles(positions, &shifted).unwrap();
    let err = clean(&mesh, &CleanupOptions::default()).unwrap_err();
    assert!(matches!(err, CleanupError::Scrambled { .. }), "{err}");
    assert!(
        err.to_string()
            .contains("faces refer to the wrong vertices"),
        "{err}"
    );
}

#[test]
fn fins_on_non_manifold_edges_are_removed() {
    let mut scan = grid(30);
    inject_fins(&mut scan, 5, &mut Lcg(3));
    assert_eq!(scan.topology().non_manifold_edges().len(), 5);
    let outcome = run(&scan, &CleanupOptions::default());
    assert_eq!(outcome.injected_removed, outcome.injected);
    assert_eq!(outcome.true_lost, 0);
    assert_manifold_single(&outcome.cleaned);
}

#[test]
fn strips_reconnected_at_both_ends_are_removed() {
    let mut scan = grid(40);
    inject_bridges(&mut scan, 3, &mut Lcg(4));
    assert_eq!(scan.topology().non_manifold_edges().len(), 6);
    let outcome = run(&scan, &CleanupOptions::default());
    assert_eq!(outcome.injected_removed, outcome.injected);
    assert_eq!(outcome.true_lost, 0);
    assert_manifold_single(&outcome.cleaned);
}

/// Facet sets searched only around the non-manifold edges (stopped once large) decide as
/// labelling every face does: on a surface larger than a search's limit, with fins and
/// bridges, and with a large sheet on an edge, where the searches fall back to labelling.
#[test]
fn facet_sets_searched_around_the_edges_decide_as_labelling_every_face() {
    let mut fins = grid(80);
    inject_fins(&mut fins, 12, &mut Lcg(21));
    inject_bridges(&mut fins, 4, &mut Lcg(22));
    // And a ladder of 200 faces standing on one edge: a set larger than the first search
    // limit, smaller than the second.
    let (a, b) = (fins.triangles[3000][0], fins.triangles[3000][1]);
    let (mut low_a, mut low_b) = (a, b);
    for k in 1..=100 {
        let up = Vec3::new(0.0, 0.0, k as f32 * 0.5);
        let (pa, pb) = (fins.positions[a as usize], fins.positions[b as usize]);
        let (high_a, high_b) = (fins.add_vertex(pa + up), fins.add_vertex(pb + up));
        fins.inject([low_a, low_b, high_b]);
        fins.inject([low_a, high_b, high_a]);
        (low_a, low_b) = (high_a, high_b);
    }
    // A copy of the surface folded up along one column of its vertices, which it shares:
    // the surface's and the copy's halves on either side meet at that column's edges, and
    // two of the four are larger than a search's limit.
    let mut sheets = grid(50);
    let faces = sheets.triangles.len();
    let copied: Vec<u32> = (0..sheets.positions.len())
        .map(|v| {
            let p = sheets.positions[v];
            if p.x == 20.0 {
                v as u32
            } else {
                sheets.add_vertex(p + Vec3::new(0.0, 0.0, 1.0 + (p.x - 20.0).abs()))
            }
        })
        .collect();
    for f in 0..faces {
        let t = sheets.triangles[f].map(|v| copied[v as usize]);
        sheets.inject(t);
    }
    for (name, scan) in [("fins and bridges", &fins), ("stacked sheets", &sheets)] {
        let work = Work::from_mesh(&scan.mesh());
        let (found, keep) = nonmanifold_edges::resolve(&work);
        let (found_all, keep_all, fell_back) =
            nonmanifold_edges::resolve_labelling_every_face(&work);
        assert!(found > 0, "{name}");
        assert_eq!((found, &keep), (found_all, &keep_all), "{name}");
        assert_eq!(fell_back, name == "stacked sheets", "{name}");
    }
}

#[test]
fn pyramids_and_bowties_lose_their_fan() {
    let mut scan = grid(30);
    inject_pyramids(&mut scan, 6, &mut Lcg(5));
    assert_eq!(scan.topology().non_manifold_vertices().len(), 6);
    let outcome = run(&scan, &CleanupOptions::default());
    assert_eq!(outcome.injected_removed, outcome.injected);
    assert_eq!(outcome.true_lost, 0);
    assert_manifold_single(&outcome.cleaned);
}

#[test]
fn comparable_fans_are_told_apart_by_their_outer_polygon() {
    // Two fans of equal area at vertex 0: a flat hexagon (the skin) and a tall, narrow
    // pyramid of the same area standing on it (hair). The pyramid's rim polygon is small.
    let mut scan = Scan::default();
    let centre = scan.add_vertex(Vec3::ZERO);
    let ring = |scan: &mut Scan, radius: f32, z: f32| -> Vec<u32> {
        (0..6)
            .map(|k| {
                let a = k as f32 / 6.0 * std::f32::consts::TAU;
                scan.add_vertex(Vec3::new(radius * a.cos(), radius * a.sin(), z))
            })
            .collect()
    };
    let skin = ring(&mut scan, 1.0, 0.0);
    // Height chosen so that the pyramid has about 1.2 times the hexagon's area.
    let hair = ring(&mut scan, 0.25, 4.15);
    for k in 0..6 {
        scan.push([centre, skin[k], skin[(k + 1) % 6]], [Vec2::ZERO; 3], false);
    }
    for k in 0..6 {
        scan.inject([centre, hair[(k + 1) % 6], hair[k]]);
    }
    let mesh = scan.mesh();
    let work = Work::from_mesh(&mesh);
    let area = |range: std::ops::Range<usize>| range.map(|t| work.area(t)).sum::<f32>();
    let (skin_area, hair_area) = (area(0..6), area(6..12));
    // By area alone the hair would win; the outer polygon must decide.
    assert!(
        hair_area > skin_area && hair_area < 2.0 * skin_area,
        "{skin_area} {hair_area}"
    );
    let (_, keep, _) = nonmanifold_vertices::resolve(&work, &CleanupOptions::default(), None);
    assert_eq!(keep, [[true; 6], [false; 6]].concat());
}

#[test]
fn narrow_border_strips_are_cut_off() {
    let mut scan = grid(60);
    inject_border_strips(&mut scan, 4, 6, &mut Lcg(6));
    let outcome = run(&scan, &CleanupOptions::default());
    outcome.assert_meets_the_bars();
    let strips = step(&outcome.cleaned, "narrow boundary strips");
    assert!(strips.is_some_and(|s| s.found >= 4), "{strips:?}");
}

#[test]
fn spikes_near_the_border_are_removed() {
    let Some(mut scan) = ict_head() else { return };
    inject_spikes(&mut scan, 10, &mut Lcg(7));
    let outcome = run(&scan, &CleanupOptions::default());
    outcome.assert_meets_the_bars();
}

/// A border roughened by noise of a third of an edge length either way: the angle test alone
/// (the default) takes some of its tilted triangles for spikes, the spike's height keeps them
/// all.
#[test]
fn border_noise_is_not_taken_for_spikes() {
    let mut scan = grid(40);
    let depth = scan.depth();
    let mut rng = Lcg(11);
    for (p, &d) in scan.positions.iter_mut().zip(&depth) {
        if d <= 3 {
            p.z += 0.7 * (rng.below(1001) as f32 / 1000.0 - 0.5);
        }
    }
    let angle_alone = CleanupOptions {
        fill_holes: false,
        ..CleanupOptions::default()
    };
    let with_height = CleanupOptions {
        spike_min_height: 1.0,
        ..angle_alone.clone()
    };
    let spikes = |cleaned: &Cleaned| {
        step(cleaned, "spike triangles near the border").map_or(0, |s| s.triangles_removed)
    };
    assert!(
        spikes(&run(&scan, &angle_alone).cleaned) > 0,
        "the noise tilts triangles"
    );
    let outcome = run(&scan, &with_height);
    assert_eq!(spikes(&outcome.cleaned), 0);
    assert_eq!(outcome.true_lost, 0);
}

/// Spikes thrown out near the border are found by the height test too.
#[test]
fn spikes_near_the_border_are_removed_by_the_height_test() {
    let Some(mut scan) = ict_head() else { return };
    inject_spikes(&mut scan, 10, &mut Lcg(7));
    let options = CleanupOptions {
        spike_min_height: 1.0,
        ..CleanupOptions::default()
    };
    run(&scan, &options).assert_meets_the_bars();
}

#[test]
fn holes_are_filled_leaving_only_the_outer_border() {
    let mut scan = grid(40);
    punch_holes(&mut scan, 4, 2, &mut Lcg(8));
    assert_eq!(scan.topology().boundary_loops().len(), 5);
    let outcome = run(&scan, &CleanupOptions::default());
    let cleaned = &outcome.cleaned;
    assert_eq!(outcome.true_lost, 0);
    assert_eq!(cleaned.report.holes.filled, 4);
    assert_eq!(cleaned.report.output_boundary_loops, 1);
    assert_manifold_single(cleaned);
    // Patches are refined: new vertices, each marked as new, with UVs inside the grid's.
    assert!(cleaned.report.holes.vertices_added > 0);
    let new = cleaned.vertex_origin.iter().filter(|&&o| o == NEW).count();
    assert_eq!(new, cleaned.report.holes.vertices_added);
    let uvs = cleaned.mesh.corner_uvs().expect("UVs kept");
    assert!(
        uvs.iter()
            .all(|uv| uv.x >= 0.0 && uv.x <= 1.0 && uv.y >= 0.0 && uv.y <= 1.0)
    );
    assert!(
        cleaned.report.holes.max_patch_normal_angle_degrees < 20.0,
        "{:?}",
        cleaned.report.holes
    );
    assert_eq!(cleaned.report.holes.folded, 0);
}

/// A flat ring of `n` vertices (radius 1) inside a ring of `n` (radius 2), joined by a band
/// of triangles: the inner circle is a hole of `n` border vertices.
fn annulus(n: u32) -> Scan {
    let mut scan = Scan::default();
    let angle = |k: u32| std::f32::consts::TAU * k as f32 / n as f32;
    for r in [1.0, 2.0] {
        for k in 0..n {
            scan.add_vertex(Vec3::new(r * angle(k).cos(), r * angle(k).sin(), 0.0));
        }
    }
    let uv = [Vec2::ZERO; 3];
    for k in 0..n {
        let (i, j) = (k, (k + 1) % n);
        scan.push([i, n + i, n + j], uv, false);
        scan.push([i, n + j, j], uv, false);
    }
    scan
}

#[test]
fn a_long_hole_is_triangulated_coarse_to_fine_without_gaps_or_overlaps() {
    // 300 border vertices: over the 128 the exact programme takes at once.
    let n = 300;
    let scan = annulus(n);
    let options = CleanupOptions {
        fair_holes: false,
        ..Default::default()
    };
    let cleaned = run(&scan, &options).cleaned;
    assert_eq!(cleaned.report.holes.filled, 1, "{:?}", cleaned.report.holes);
    assert_eq!(cleaned.report.holes.triangles_added, n as usize - 2);
    assert_eq!(cleaned.report.output_boundary_loops, 1);
    assert_manifold_single(&cleaned);
    // A triangulation of a flat convex polygon covers exactly its area, with every triangle
    // facing the band's way; any gap or overlap would change the sum.
    let positions = cleaned.mesh.positions();
    let (mut area, mut facing_down) = (0.0f64, 0);
    for (t, &origin) in cleaned
        .mesh
        .triangles()
        .iter()
        .zip(&cleaned.triangle_origin)
    {
        if origin == NEW {
            let [a, b, c] = t.map(|v| positions[v as usize].as_dvec3());
            let normal = (b - a).cross(c - a);
            area += 0.5 * normal.length();
            facing_down += usize::from(normal.z < 0.0);
        }
    }
    let polygon = 0.5 * n as f64 * (std::f64::consts::TAU / n as f64).sin();
    assert!(
        (area - polygon).abs() < 1e-4 * polygon,
        "{area} against {polygon}"
    );
    assert_eq!(facing_down, 0);
}

#[test]
fn a_long_hole_in_a_rippled_grid_is_refilled_smoothly() {
    let mut scan = grid(90);
    punch_holes(&mut scan, 1, 28, &mut Lcg(11));
    let loops = scan.topology().boundary_loops();
    assert!(loops.iter().any(|l| l.len() > 128), "the hole is long");
    let cleaned = run(&scan, &CleanupOptions::default()).cleaned;
    assert_eq!(cleaned.report.holes.filled, 1, "{:?}", cleaned.report.holes);
    assert_eq!(cleaned.report.output_boundary_loops, 1);
    assert_manifold_single(&cleaned);
    assert!(
        cleaned.report.holes.max_patch_normal_angle_degrees < 20.0,
        "{:?}",
        cleaned.report.holes
    );
    assert_eq!(cleaned.report.holes.folded, 0);
    // The grid ripples 0.1 up and down, with a period shorter than the hole is wide, which
    // no fair patch reproduces; it must not bulge out of the ripple's band by much either
    // (0.118 with the exact triangulation of the whole loop, 0.123 coarse to fine).
    let new = (0..cleaned.mesh.vertex_count()).filter(|&v| cleaned.vertex_origin[v] == NEW);
    let worst = new
        .map(|v| cleaned.mesh.positions()[v].z.abs())
        .fold(0.0, f32::max);
    assert!(worst <= 0.15, "patch leaves the ripple by {worst}");
}

#[test]
fn a_small_skew_hole_gets_vertices_to_bend_and_comes_out_flatter() {
    // One grid cell taken out of a saddle: a hole of four border vertices, one of them out
    // of the others' plane, too small for the refinement to add a vertex. Its two triangles
    // alone bend by over 30 degrees (as james's folded patches did); with a vertex in each,
    // faired, the patch bends less.
    const K: f32 = 0.6;
    let n = 13;
    let mut scan = grid(n);
    let centre = 6.0;
    let saddle = |p: Vec3| {
        let (dx, dy) = (p.x - centre, p.y - centre);
        K * dx * dy * (-(dx * dx + dy * dy) / 8.0).exp()
    };
    for p in &mut scan.positions {
        p.z = saddle(*p);
    }
    let cell = (6 * (n - 1) + 6) as usize;
    let cut = [scan.triangles[2 * cell], scan.triangles[2 * cell + 1]];
    let cut_angle = max_normal_angle(|v| scan.positions[v as usize], &cut);
    assert!(cut_angle > 30.0, "the cell bends by {cut_angle} degrees");
    let keep: Vec<usize> = (0..scan.triangles.len())
        .filter(|&t| t / 2 != cell)
        .collect();
    scan.triangles = keep.iter().map(|&t| scan.triangles[t]).collect();
    scan.uvs = keep.iter().map(|&t| scan.uvs[t]).collect();
    scan.injected = vec![false; keep.len()];
    // The saddle bends as sharply as a spike would: the spike step is left out.
    let options = CleanupOptions {
        spike_rings: 0,
        ..CleanupOptions::default()
    };
    let cleaned = run(&scan, &options).cleaned;
    let holes = &cleaned.report.holes;
    assert_eq!(holes.filled, 1, "{holes:?}");
    assert_manifold_single(&cleaned);
    assert!(holes.vertices_added > 0, "{holes:?}");
    assert_eq!(holes.folded, 0, "{holes:?}");
    assert!(
        holes.max_patch_normal_angle_degrees < 0.8 * cut_angle,
        "{holes:?}, the cell cut out bent by {cut_angle} degrees"
    );
    // The new vertices stay near the saddle the cell was cut from.
    for v in (0..cleaned.mesh.vertex_count()).filter(|&v| cleaned.vertex_origin[v] == NEW) {
        let p = cleaned.mesh.positions()[v];
        assert!((p.z - saddle(p)).abs() < 0.1, "{p} off the saddle");
    }
}

#[test]
fn a_hole_in_a_sphere_is_refilled_on_the_sphere() {
    let r = 3.0;
    let mut scan = icosphere(r, 4);
    // The outer border: a large cut at the bottom. The hole: a cap of about 32 degrees
    // (half-angle). A bi-Laplacian patch is a polynomial one, so its error grows with the
    // fourth power of the cap's angle: about 4% of r at 41 degrees.
    let keep: Vec<usize> = (0..scan.triangles.len())
        .filter(|&t| {
            let z = scan.triangles[t]
                .iter()
                .map(|&v| scan.positions[v as usize].z)
                .sum::<f32>()
                / 3.0
                / r;
            z > -0.5 && z < 0.85
        })
        .collect();
    scan.triangles = keep.iter().map(|&t| scan.triangles[t]).collect();
    scan.uvs = keep.iter().map(|&t| scan.uvs[t]).collect();
    scan.injected = vec![false; keep.len()];
    let cleaned = run(&scan, &CleanupOptions::default()).cleaned;
    assert_eq!(cleaned.report.holes.filled, 1, "{:?}", cleaned.report.holes);
    let new: Vec<Vec3> = (0..cleaned.mesh.vertex_count())
        .filter(|&v| cleaned.vertex_origin[v] == NEW)
        .map(|v| cleaned.mesh.positions()[v])
        .collect();
    assert!(
        new.len() > 20,
        "the cap is refined ({} new vertices)",
        new.len()
    );
    let worst = new
        .iter()
        .map(|p| (p.length() - r).abs())
        .fold(0.0, f32::max);
    assert!(worst <= 0.02 * r, "worst radial error {worst} for r = {r}");
    assert!(
        cleaned.report.holes.max_patch_normal_angle_degrees < 15.0,
        "{:?}",
        cleaned.report.holes
    );
    assert_eq!(cleaned.report.holes.folded, 0);
}

#[test]
fn openings_whose_surface_turns_back_are_filled_and_reported_as_folded() {
    // The ICT head's eye and mouth openings end in linings that roll in behind the lids and
    // lips; their borders double back at the corners, where any patch folds. The holes are
    // still closed (one boundary loop, manifold), and the report says which patches fold:
    // at their rims, where the border's corners are, not inside them.
    let Some(scan) = ict_head_with_linings() else {
        return;
    };
    let cleaned = run(&scan, &CleanupOptions::default()).cleaned;
    let holes = &cleaned.report.holes;
    assert_eq!(cleaned.report.output_boundary_loops, 1, "{holes:?}");
    assert_manifold_single(&cleaned);
    assert!(holes.folded >= 1, "{holes:?}");
    assert!(holes.folded < holes.filled, "{holes:?}");
    assert!(holes.max_patch_normal_angle_degrees > 30.0, "{holes:?}");
    assert_eq!(holes.folded_inside, 0, "{holes:?}");
    assert!(
        holes.max_patch_inside_normal_angle_degrees > 0.0,
        "{holes:?}"
    );
}

#[test]
fn bad_options_are_refused() {
    let scan = grid(4);
    let options = CleanupOptions {
        spike_max_angle_degrees: f32::NAN,
        ..Default::default()
    };
    let err = clean(&scan.mesh(), &options).unwrap_err();
    assert!(matches!(
        err,
        CleanupError::InvalidOption {
            name: "spike_max_angle_degrees",
            ..
        }
    ));
    assert!(err.to_string().contains("spike_max_angle_degrees"));
}

#[test]
fn a_soup_of_degenerate_triangles_is_an_error_not_a_panic() {
    let positions = vec![Vec3::ZERO, Vec3::X, Vec3::X * 2.0];
    let mesh = Mesh::from_triangles(positions, &[[0, 1, 2]]).unwrap();
    let err = clean(&mesh, &CleanupOptions::default()).unwrap_err();
    assert!(matches!(err, CleanupError::NothingLeft { .. }), "{err}");
}

#[test]
fn a_scan_far_from_the_origin_is_refused_by_name_until_it_is_only_far() {
    let moved = |offset: f32| {
        let mut scan = grid(30);
        scan.positions
            .iter_mut()
            .for_each(|p| *p += Vec3::splat(offset));
        scan.mesh()
    };
    // Unit edges: 10^4 off, floats are about 0.001 apart, and the grid cleans as it would at
    // the origin; 10^7 off, they are 1 apart, and it is refused with the reason.
    let near = clean(&moved(1e4), &CleanupOptions::default()).expect("cleans");
    assert_eq!(near.mesh.triangle_count(), grid(30).triangles.len());
    let err = clean(&moved(1e7), &CleanupOptions::default()).unwrap_err();
    assert!(matches!(err, CleanupError::FarFromOrigin { .. }), "{err}");
    assert!(err.to_string().contains("far from the origin"), "{err}");
}

#[test]
fn a_stray_island_far_from_the_origin_does_not_refuse_the_scan() {
    // Judged on the piece kept: the far-off triangle is dropped as a small component.
    let mut scan = grid(30);
    let far = Vec3::splat(1e7);
    let corners = [far, far + Vec3::X, far + Vec3::Y].map(|p| scan.add_vertex(p));
    scan.inject(corners);
    let outcome = run(&scan, &CleanupOptions::default());
    assert_eq!(outcome.injected_removed, 1);
    assert_eq!(outcome.true_lost, 0);
}

// ---------------------------------------------------------------- all at once, real scans

/// The ICT head with holes punched and every defect injected, drawn from `seed`.
fn ict_head_with_every_defect(seed: u64) -> Option<Scan> {
    let mut scan = ict_head()?;
    let rng = &mut Lcg(seed);
    // Holes first: they only take true faces away. Then the defects.
    punch_holes(&mut scan, 5, 2, rng);
    inject_spikes(&mut scan, 8, rng);
    inject_border_strips(&mut scan, 3, 4, rng);
    inject_fins(&mut scan, 8, rng);
    inject_bridges(&mut scan, 2, rng);
    inject_pyramids(&mut scan, 8, rng);
    inject_islands(&mut scan, 10, rng);
    inject_duplicates(&mut scan, 20, rng);
    inject_unreferenced(&mut scan, 15);
    Some(scan)
}

#[test]
fn every_defect_at_once_on_the_ict_head() {
    let Some(scan) = ict_head_with_every_defect(42) else {
        return;
    };
    let loops_before = scan.topology().boundary_loops().len();
    let outcome = run(&scan, &CleanupOptions::default());
    let report = &outcome.cleaned.report;
    eprintln!("{}", serde_json::to_string_pretty(report).unwrap());
    eprintln!(
        "injected removed {} of {}, true faces lost {} of {}",
        outcome.injected_removed, outcome.injected, outcome.true_lost, outcome.true_faces
    );
    outcome.assert_meets_the_bars();
    assert_manifold_single(&outcome.cleaned);
    assert!(loops_before > 1);
    assert_eq!(report.output_boundary_loops, 1, "{:?}", report.holes);
    assert_eq!(report.holes.folded_inside, 0, "{:?}", report.holes);
}

/// The scan with every triangle wound the other way (and its UVs with it).
fn reversed(scan: &Scan) -> Scan {
    turned(scan, |_| true)
}

/// The scan with the triangles `which` picks wound the other way round.
fn turned(scan: &Scan, mut which: impl FnMut(usize) -> bool) -> Scan {
    let mut turned = scan.clone();
    for (i, (t, uvs)) in turned.triangles.iter_mut().zip(&mut turned.uvs).enumerate() {
        if which(i) {
            t.swap(1, 2);
            uvs.swap(1, 2);
        }
    }
    turned
}

/// The mesh's triangles, those `which` picks wound the other way round (without UVs).
fn turned_mesh(mesh: &Mesh, mut which: impl FnMut(usize) -> bool) -> Mesh {
    let triangles: Vec<[u32; 3]> = mesh
        .triangles()
        .iter()
        .enumerate()
        .map(|(i, &[a, b, c])| if which(i) { [a, c, b] } else { [a, b, c] })
        .collect();
    Mesh::from_triangles(mesh.positions().to_vec(), &triangles).unwrap()
}

/// About `percent`% of the triangles, picked at random.
fn some_of(percent: usize, seed: u64) -> impl FnMut(usize) -> bool {
    let mut rng = Lcg(seed);
    move |_| rng.below(100) < percent
}

/// A triangle as its corners from the smallest on: the same triangle, wound the same way,
/// whichever corner it was listed from.
fn from_smallest(t: [u32; 3]) -> [u32; 3] {
    let first = (0..3).min_by_key(|&k| t[k]).expect("three corners");
    [0, 1, 2].map(|k| t[(first + k) % 3])
}

/// A scan does not choose its triangles' winding: cleaning it wound the other way must keep
/// the same triangles and fill the holes with the same patches, wound the other way too.
fn assert_cleans_the_same_either_way(mesh: &Mesh, turned: &Mesh, scale: f32) {
    assert_cleans_alike(mesh, turned, scale, true);
}

/// `other` (the same triangles as `mesh`, some wound the other way) cleans to the same
/// vertices, triangles and patches as `mesh`, wound as `mesh` is, or all the other way when
/// `turned_round`.
fn assert_cleans_alike(mesh: &Mesh, other: &Mesh, scale: f32, turned_round: bool) {
    let options = CleanupOptions::default();
    let a = clean(mesh, &options).expect("cleanup succeeds");
    let b = clean(other, &options).expect("cleanup succeeds");
    assert!(a.report.holes.filled > 0 && a.report.steps.iter().any(|s| s.found > 0));
    let differ = |x: &[u32], y: &[u32]| {
        x.len().abs_diff(y.len()) + x.iter().zip(y).filter(|(p, q)| p != q).count()
    };
    assert_eq!(
        differ(&a.vertex_origin, &b.vertex_origin),
        0,
        "vertices kept"
    );
    assert_eq!(
        differ(&a.triangle_origin, &b.triangle_origin),
        0,
        "triangles kept"
    );
    for (p, q) in a.mesh.positions().iter().zip(b.mesh.positions()) {
        assert!(p.distance(*q) <= 1e-4 * scale, "{p} against {q}");
    }
    let (ta, tb) = (a.mesh.triangles(), b.mesh.triangles());
    assert_eq!(ta.len(), tb.len());
    for (&[a, b, c], &u) in ta.iter().zip(tb) {
        let wound = if turned_round { [a, c, b] } else { [a, b, c] };
        assert_eq!(from_smallest(wound), from_smallest(u));
    }
}

#[test]
fn the_cleanup_does_not_depend_on_the_winding() {
    let Some(scan) = ict_head_with_every_defect(7) else {
        return;
    };
    assert_cleans_the_same_either_way(&scan.mesh(), &reversed(&scan).mesh(), scan.mean_edge());
}

/// A UV seam down the middle of a grid, its vertices split as formats with one UV per vertex
/// store them: two pieces that touch only along the seam, until its copies are welded.
#[test]
fn vertices_split_at_a_seam_are_welded() {
    let n = 12;
    let scan = grid(n);
    let mut split = scan.clone();
    let seam = 6;
    let copies: Vec<(u32, u32)> = (0..n)
        .map(|y| {
            let v = y * n + seam;
            (v, split.add_vertex(scan.positions[v as usize]))
        })
        .collect();
    let copy_of = |v: u32| copies.iter().find(|c| c.0 == v).map_or(v, |c| c.1);
    for t in &mut split.triangles {
        if t.iter().any(|&v| v % n > seam) {
            *t = t.map(copy_of);
        }
    }
    assert_eq!(split.topology().components().count(), 2);
    let options = CleanupOptions::default();
    let (whole, welded) = (
        clean(&scan.mesh(), &options).unwrap(),
        clean(&split.mesh(), &options).unwrap(),
    );
    let weld = step(&welded, "vertices at one position, welded");
    assert_eq!(weld.map(|s| s.found), Some(n as usize));
    assert_eq!(welded.mesh.triangles(), whole.mesh.triangles());
    assert_eq!(welded.mesh.positions(), whole.mesh.positions());
    for (v, copy) in copies {
        assert_eq!(
            welded.vertex_map[copy as usize],
            welded.vertex_map[v as usize]
        );
    }
    let isolated = step(&welded, "vertices isolated by the steps above");
    assert_eq!(isolated.map(|s| s.found), Some(0));
}

/// Vertices at one position with a triangle between them: the triangle had no area, and goes.
#[test]
fn a_triangle_on_two_vertices_at_one_position_goes_when_they_are_welded() {
    let mut scan = grid(8);
    let twin = scan.add_vertex(scan.positions[10]);
    scan.push([10, 11, twin], [Vec2::ZERO; 3], true);
    let cleaned = clean(&scan.mesh(), &CleanupOptions::default()).unwrap();
    let weld = step(&cleaned, "vertices at one position, welded");
    assert_eq!(weld.map(|s| (s.found, s.triangles_removed)), Some((1, 1)));
    assert_eq!(cleaned.mesh.triangle_count(), scan.triangles.len() - 1);
}

/// A scan merged from several views can have triangles wound against their neighbours:
/// turned to agree, it cleans as it would had they all been wound alike.
#[test]
fn triangles_wound_against_their_neighbours_are_turned_to_agree() {
    let Some(scan) = ict_head_with_every_defect(7) else {
        return;
    };
    let mixed = turned(&scan, some_of(30, 3));
    let cleaned = clean(&mixed.mesh(), &CleanupOptions::default()).unwrap();
    let turned_round = step(&cleaned, "triangles wound against their neighbours");
    let wound_against = mixed
        .triangles
        .iter()
        .zip(&scan.triangles)
        .filter(|(a, b)| a != b)
        .count();
    // Injected duplicates wound against their original are removed before this step.
    assert!(
        turned_round.is_some_and(|s| s.found > wound_against * 9 / 10 && s.found <= wound_against),
        "{turned_round:?} of {wound_against}"
    );
    assert_cleans_alike(&scan.mesh(), &mixed.mesh(), scan.mean_edge(), false);
}

#[test]
fn james_with_triangles_wound_every_which_way_cleans_as_james() {
    let Some(mesh) = james() else { return };
    let scale = Work::from_mesh(&mesh).mean_edge_length();
    assert_cleans_alike(&mesh, &turned_mesh(&mesh, some_of(30, 5)), scale, false);
}

/// Of the two windings that make a part agree, the part keeps the one most of its area has.
#[test]
fn a_part_keeps_the_winding_most_of_its_area_has() {
    let scan = grid(12);
    let mostly_turned = turned(&scan, |i| i % 10 < 7);
    let (found, turn) = orientation::disagreeing(&Work::from_mesh(&mostly_turned.mesh()));
    // The 30% not turned are the ones to turn.
    assert_eq!(found, turn.iter().filter(|&&t| t).count());
    assert!(turn.iter().enumerate().all(|(i, &t)| t == (i % 10 >= 7)));
    let all_turned = turned(&scan, |_| true);
    assert_eq!(
        orientation::disagreeing(&Work::from_mesh(&all_turned.mesh())).0,
        0
    );
}

/// A Möbius band cannot be wound to agree all round: the step turns what it can and the
/// cleanup goes on.
#[test]
fn a_moebius_band_is_cleaned_without_a_panic() {
    let mut band = Scan::default();
    let n = 40u32;
    for i in 0..n {
        let a = std::f32::consts::TAU * i as f32 / n as f32;
        for s in [-1.0f32, 1.0] {
            let (r, h) = (5.0 + s * (a / 2.0).cos(), s * (a / 2.0).sin());
            band.add_vertex(Vec3::new(r * a.cos(), r * a.sin(), h));
        }
    }
    for i in 0..n {
        let (a, b) = (2 * i, 2 * i + 1);
        // The last strip joins the first with its sides swapped: the half twist.
        let (c, d) = if i + 1 == n {
            (1, 0)
        } else {
            (2 * i + 2, 2 * i + 3)
        };
        band.push([a, c, b], [Vec2::ZERO; 3], false);
        band.push([b, c, d], [Vec2::ZERO; 3], false);
    }
    let work = Work::from_mesh(&band.mesh());
    let (found, turn) = orientation::disagreeing(&work);
    assert_eq!(turn.len(), band.triangles.len());
    assert!(found < band.triangles.len());
    assert!(clean(&band.mesh(), &CleanupOptions::default()).is_ok());
}

/// James's border, unlike the injected strips, has necks whose best partner one way along
/// the loop is not the best the other way, and its holes are triangulated from where their
/// loops start.
#[test]
fn james_cleans_the_same_either_way() {
    let Some(mesh) = james() else { return };
    let scale = Work::from_mesh(&mesh).mean_edge_length();
    assert_cleans_the_same_either_way(&mesh, &turned_mesh(&mesh, |_| true), scale);
}

/// The menpo3d scan, when scripts/setup.sh has downloaded it.
fn james() -> Option<Mesh> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../.cache/data/menpo3d/james.obj");
    if !path.exists() {
        eprintln!(
            "skipped: {} not found (scripts/setup.sh downloads it)",
            path.display()
        );
        return None;
    }
    Some(read_mesh(&path).unwrap())
}

#[test]
fn james_cleans_to_one_manifold_component() {
    let Some(mesh) = james() else { return };
    let cleaned = clean(&mesh, &CleanupOptions::default()).unwrap();
    eprintln!("{}", serde_json::to_string_pretty(&cleaned.report).unwrap());
    assert_manifold_single(&cleaned);
    assert!(
        cleaned.report.faces_removed_percent < 13.0,
        "{}",
        cleaned.report.faces_removed_percent
    );
    // None of its 18 holes' patches folds inside its rim, and one at most at the rim: a
    // small hole on the neck, 8 cm from the nearest landmark, that the spike step leaves
    // jagged (40 degrees between two patch triangles).
    assert_eq!(
        cleaned.report.holes.folded_inside, 0,
        "{:?}",
        cleaned.report.holes
    );
    assert!(
        cleaned.report.holes.folded <= 1,
        "{:?}",
        cleaned.report.holes
    );
}

/// Two half-discs of `n` triangles each around vertex 0, meeting only there (a bowtie), the
/// second listed in reverse order.
fn big_bowtie(n: u32) -> Mesh {
    let mut positions = vec![Vec3::ZERO];
    let mut triangles = Vec::new();
    for (side, z) in [(1.0f32, 0.0f32), (-1.0, 0.5)] {
        let first = positions.len() as u32;
        positions.extend((0..=n).map(|i| {
            let a = std::f32::consts::PI * i as f32 / n as f32;
            Vec3::new(a.cos(), side * a.sin(), z)
        }));
        let fan: Vec<[u32; 3]> = (0..n).map(|i| [0, first + i, first + i + 1]).collect();
        if side > 0.0 {
            triangles.extend(fan);
        } else {
            triangles.extend(fan.into_iter().rev());
        }
    }
    Mesh::from_triangles(positions, &triangles).unwrap()
}

#[test]
fn a_bowtie_of_big_fans_is_resolved_in_bounded_time() {
    // The fans at a vertex were found by a label sweep repeated until stable: each sweep
    // quadratic in the vertex's face count, and as many sweeps as the fan is long when its
    // triangles come in reverse order. The step alone (in `clean` the smaller component goes
    // first, so no bowtie of two islands reaches it).
    let work = Work::from_mesh(&big_bowtie(20_000));
    let started = std::time::Instant::now();
    let (found, keep, _) = nonmanifold_vertices::resolve(&work, &CleanupOptions::default(), None);
    assert_eq!(found, 1);
    assert_eq!(
        keep.iter().filter(|&&k| !k).count(),
        20_000,
        "one fan loses its triangles"
    );
    let seconds = started.elapsed().as_secs_f64();
    assert!(seconds < 30.0, "took {seconds:.1} s");
}

#[test]
fn spikes_next_to_a_vertex_with_thousands_of_faces_take_bounded_time() {
    // Every triangle of a fan touches its centre, so each one's neighbours were all of them,
    // deduplicated by a linear scan and ranked by a quadratic medoid: cubic, a fan of 4000
    // triangles (a fan-filled cap) took two minutes in a test build.
    let n = 4000u32;
    let mut positions = vec![Vec3::ZERO];
    positions.extend((0..=n).map(|i| {
        let a = std::f32::consts::PI * i as f32 / n as f32;
        Vec3::new(a.cos(), a.sin(), 0.0)
    }));
    let fan: Vec<[u32; 3]> = (0..n).map(|i| [0, i + 1, i + 2]).collect();
    let mesh = Mesh::from_triangles(positions, &fan).unwrap();
    let started = std::time::Instant::now();
    let cleaned = clean(&mesh, &CleanupOptions::default()).unwrap();
    assert_eq!(
        cleaned.mesh.triangle_count(),
        n as usize,
        "a flat fan has no spikes"
    );
    let seconds = started.elapsed().as_secs_f64();
    assert!(seconds < 30.0, "took {seconds:.1} s");
}
