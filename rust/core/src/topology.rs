//! Who touches whom: edges, their faces, each vertex's faces, components, boundary loops and
//! the places where the surface stops being a manifold.
//!
//! Everything is built by sorting and counting (no hashing, nothing quadratic), so a
//! two-million-triangle scan costs a few hundred milliseconds on two cores.

use rayon::prelude::*;

/// Compressed rows: row `i` is `items[offsets[i] .. offsets[i + 1]]`.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Rows<T = u32> {
    offsets: Vec<u32>,
    items: Vec<T>,
}

impl Rows<u32> {
    /// Groups `(row, item)` pairs into rows by counting sort; items keep their input order.
    fn from_pairs(row_count: usize, pairs: impl Iterator<Item = (u32, u32)> + Clone) -> Self {
        Self::from_pairs_with(row_count, pairs)
    }
}

impl<T: Copy + Default> Rows<T> {
    pub fn row(&self, i: usize) -> &[T] {
        &self.items[self.offsets[i] as usize..self.offsets[i + 1] as usize]
    }

    pub fn len(&self) -> usize {
        self.offsets.len() - 1
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Groups `(row, item)` pairs into rows by counting sort; items keep their input order.
    fn from_pairs_with(row_count: usize, pairs: impl Iterator<Item = (u32, T)> + Clone) -> Self {
        let mut offsets = vec![0u32; row_count + 1];
        for (row, _) in pairs.clone() {
            offsets[row as usize + 1] += 1;
        }
        for i in 0..row_count {
            offsets[i + 1] += offsets[i];
        }
        let mut cursor = offsets.clone();
        let mut items = vec![T::default(); offsets[row_count] as usize];
        for (row, item) in pairs {
            items[cursor[row as usize] as usize] = item;
            cursor[row as usize] += 1;
        }
        Self { offsets, items }
    }
}

impl Rows<u32> {
    /// Each row with its items renumbered by `renumber` and the ones it maps to `None` left
    /// out; rows left empty are dropped when `drop_empty` (then `kept[i]` is the new index
    /// of old row i, or `u32::MAX`).
    fn renumbered(
        &self,
        renumber: impl Fn(u32) -> Option<u32>,
        drop_empty: bool,
    ) -> (Self, Vec<u32>) {
        let mut offsets = Vec::with_capacity(self.offsets.len());
        // No row can grow, so items are written in place and cut to length after, without
        // a push (and its capacity check) per item.
        let mut items = vec![0u32; self.items.len()];
        let mut written = 0;
        let mut kept = Vec::with_capacity(if drop_empty { self.len() } else { 0 });
        offsets.push(0);
        for row in self.offsets.windows(2) {
            let before = written;
            for &item in &self.items[row[0] as usize..row[1] as usize] {
                if let Some(new) = renumber(item) {
                    items[written] = new;
                    written += 1;
                }
            }
            if drop_empty {
                if written == before {
                    kept.push(u32::MAX);
                    continue;
                }
                kept.push(offsets.len() as u32 - 1);
            }
            offsets.push(written as u32);
        }
        items.truncate(written);
        (Self { offsets, items }, kept)
    }
}

/// Adjacency of a triangle mesh.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Topology {
    vertex_count: usize,
    triangles: Vec<[u32; 3]>,
    /// Unique undirected edges, each as (smaller, larger) vertex.
    edges: Vec<[u32; 2]>,
    edge_faces: Rows,
    /// Edge of each triangle side: side k joins corners k and k + 1.
    face_edges: Vec<[u32; 3]>,
    vertex_faces: Rows,
}

impl Topology {
    pub fn new(vertex_count: usize, triangles: &[[u32; 3]]) -> Self {
        // The edges and the vertices' faces are independent: one per core.
        let ((edges, edge_faces, face_edges), vertex_faces) = rayon::join(
            || build_edges(vertex_count, triangles),
            || {
                Rows::from_pairs(
                    vertex_count,
                    triangles
                        .iter()
                        .enumerate()
                        .flat_map(|(f, t)| t.map(|v| (v, f as u32))),
                )
            },
        );
        Self {
            vertex_count,
            triangles: triangles.to_vec(),
            edges,
            edge_faces,
            face_edges,
            vertex_faces,
        }
    }

    /// The topology of the faces for which `keep` holds, renumbered in order: what
    /// `Topology::new` would build from them, derived in a few linear passes instead of a
    /// sort. Cleanup steps remove faces one after the other and each needs the topology of
    /// what is left.
    pub fn retain_faces(&self, keep: &[bool]) -> Self {
        let mut face_id = vec![u32::MAX; self.triangles.len()];
        let mut next = 0;
        for (id, &k) in face_id.iter_mut().zip(keep) {
            if k {
                *id = next;
                next += 1;
            }
        }
        let renumber_face = |f: u32| Some(face_id[f as usize]).filter(|&id| id != u32::MAX);
        // The two adjacencies are independent: one per core.
        let ((vertex_faces, _), (edge_faces, edge_id)) = rayon::join(
            || self.vertex_faces.renumbered(renumber_face, false),
            || self.edge_faces.renumbered(renumber_face, true),
        );
        // Sized up front: collecting through a filter grows the vectors by doubling, and the
        // reallocations showed in the profile of every removal.
        let mut edges = Vec::with_capacity(edge_faces.len());
        edges.extend(
            self.edges
                .iter()
                .zip(&edge_id)
                .filter(|&(_, &id)| id != u32::MAX)
                .map(|(&e, _)| e),
        );
        let mut triangles = Vec::with_capacity(next as usize);
        let mut face_edges = Vec::with_capacity(next as usize);
        for (f, _) in keep.iter().enumerate().filter(|&(_, &k)| k) {
            triangles.push(self.triangles[f]);
            face_edges.push(self.face_edges[f].map(|e| edge_id[e as usize]));
        }
        Self {
            vertex_count: self.vertex_count,
            triangles,
            edges,
            edge_faces,
            face_edges,
            vertex_faces,
        }
    }

    /// The topology of these faces with `extra` appended after them, on `vertex_count`
    /// vertices (at least as many as before): what `Topology::new` would build from all of
    /// them, by merging the new faces' sides into the sorted edges in linear passes instead
    /// of grouping every side again. The hole filler appends its patches to a mesh whose
    /// topology is known, and the cleanup's final counts read the result.
    pub fn with_appended(&self, vertex_count: usize, extra: &[[u32; 3]]) -> Self {
        debug_assert!(vertex_count >= self.vertex_count);
        // The two adjacencies are independent: one per core.
        let ((edges, edge_faces, face_edges), vertex_faces) = rayon::join(
            || self.edges_with_appended(extra),
            || self.vertex_faces_with_appended(vertex_count, extra),
        );
        Self {
            vertex_count,
            triangles: [&self.triangles[..], extra].concat(),
            edges,
            edge_faces,
            face_edges,
            vertex_faces,
        }
    }

    /// For [`Self::with_appended`]: the edges, each edge's faces and each face's edges.
    fn edges_with_appended(&self, extra: &[[u32; 3]]) -> (Vec<[u32; 2]>, Rows, Vec<[u32; 3]>) {
        let first = self.triangles.len() as u32;
        // The new sides by edge, in side order within each edge.
        let mut sides: Vec<([u32; 2], u32)> = extra
            .iter()
            .zip(first..)
            .flat_map(|(t, f)| {
                (0..3u32)
                    .map(move |k| (edge_key(t[k as usize], t[(k as usize + 1) % 3]), f * 3 + k))
            })
            .collect();
        sides.sort_unstable();
        let mut edges = Vec::with_capacity(self.edges.len() + sides.len());
        let mut offsets = Vec::with_capacity(self.edges.len() + sides.len() + 1);
        let mut items = Vec::with_capacity(self.edge_faces.items.len() + sides.len());
        let mut renumbered = Vec::with_capacity(self.edges.len());
        let mut extra_edges = vec![[0u32; 3]; extra.len()];
        let (mut old, mut new) = (0, 0);
        while old < self.edges.len() || new < sides.len() {
            let key = match (self.edges.get(old), sides.get(new)) {
                (Some(&a), Some(&(b, _))) => a.min(b),
                (Some(&a), None) => a,
                (None, Some(&(b, _))) => b,
                (None, None) => unreachable!("the loop runs while either is left"),
            };
            let id = edges.len() as u32;
            edges.push(key);
            offsets.push(items.len() as u32);
            // The old faces on an edge come before the appended ones, as in face order.
            if self.edges.get(old) == Some(&key) {
                items.extend_from_slice(self.edge_faces.row(old));
                renumbered.push(id);
                old += 1;
            }
            while let Some(&(_, side)) = sides.get(new).filter(|s| s.0 == key) {
                items.push(side / 3);
                extra_edges[(side / 3 - first) as usize][(side % 3) as usize] = id;
                new += 1;
            }
        }
        offsets.push(items.len() as u32);
        let face_edges = self
            .face_edges
            .iter()
            .map(|sides| sides.map(|e| renumbered[e as usize]))
            .chain(extra_edges)
            .collect();
        (edges, Rows { offsets, items }, face_edges)
    }

    /// For [`Self::with_appended`]: each vertex's faces, its old ones, then its appended
    /// ones, in face order.
    fn vertex_faces_with_appended(&self, vertex_count: usize, extra: &[[u32; 3]]) -> Rows {
        let first = self.triangles.len() as u32;
        let mut corners: Vec<(u32, u32)> = extra
            .iter()
            .zip(first..)
            .flat_map(|(t, f)| t.map(|v| (v, f)))
            .collect();
        corners.sort_unstable();
        let mut offsets = Vec::with_capacity(vertex_count + 1);
        let mut items = Vec::with_capacity(self.vertex_faces.items.len() + corners.len());
        let mut next = corners.iter().peekable();
        for v in 0..vertex_count as u32 {
            offsets.push(items.len() as u32);
            if (v as usize) < self.vertex_count {
                items.extend_from_slice(self.vertex_faces.row(v as usize));
            }
            while let Some(&(_, f)) = next.next_if(|c| c.0 == v) {
                items.push(f);
            }
        }
        offsets.push(items.len() as u32);
        Rows { offsets, items }
    }

    pub fn vertex_count(&self) -> usize {
        self.vertex_count
    }

    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.triangles
    }

    pub fn edges(&self) -> &[[u32; 2]] {
        &self.edges
    }

    pub fn edge_faces(&self, edge: usize) -> &[u32] {
        self.edge_faces.row(edge)
    }

    pub fn face_edges(&self, face: usize) -> [u32; 3] {
        self.face_edges[face]
    }

    /// Each vertex's neighbours: the other ends of its edges.
    pub fn vertex_neighbours(&self) -> Rows {
        let ends = self.edges.iter().flat_map(|&[a, b]| [(a, b), (b, a)]);
        Rows::from_pairs(self.vertex_count, ends)
    }

    pub fn vertex_faces(&self, vertex: usize) -> &[u32] {
        self.vertex_faces.row(vertex)
    }

    /// Per vertex, whether it lies on a boundary edge.
    pub fn boundary_vertices(&self) -> Vec<bool> {
        let mut on_boundary = vec![false; self.vertex_count()];
        for (e, edge) in self.edges().iter().enumerate() {
            if self.is_boundary_edge(e) {
                on_boundary[edge[0] as usize] = true;
                on_boundary[edge[1] as usize] = true;
            }
        }
        on_boundary
    }

    pub fn is_boundary_edge(&self, edge: usize) -> bool {
        self.edge_faces(edge).len() == 1
    }

    /// Vertices no triangle uses.
    pub fn unreferenced_vertices(&self) -> Vec<u32> {
        (0..self.vertex_count as u32)
            .filter(|&v| self.vertex_faces(v as usize).is_empty())
            .collect()
    }

    /// Edges shared by more than two triangles.
    pub fn non_manifold_edges(&self) -> Vec<u32> {
        (0..self.edges.len() as u32)
            .filter(|&e| self.edge_faces(e as usize).len() > 2)
            .collect()
    }

    /// Vertices whose triangles form more than one fan (bowties, "pyramids" of hair). Fans
    /// are joined through every edge at the vertex, non-manifold ones included, so a vertex
    /// that is only bad because it lies on a non-manifold edge is not counted twice.
    pub fn non_manifold_vertices(&self) -> Vec<u32> {
        (0..self.vertex_count as u32)
            .into_par_iter()
            .filter(|&v| self.fan_count(v) > 1)
            .collect()
    }

    /// Number of edge-connected fans of triangles around vertex `v`.
    ///
    /// Each edge at `v` joins all its faces once. A vertex's faces are in ascending order
    /// (`Rows::from_pairs` keeps the triangles' order), so a face's place among them is a
    /// search, not a scan: a vertex of a hostile mesh can have a million faces, or a million
    /// faces on one of its edges, and this stays O(d log d) in its face count d.
    pub fn fan_count(&self, v: u32) -> usize {
        let faces = self.vertex_faces(v as usize);
        if faces.len() < 2 {
            return faces.len();
        }
        if self.link_is_one_path_or_cycle(v, faces) {
            return 1;
        }
        let mut edges: Vec<u32> = faces
            .iter()
            .flat_map(|&f| self.edges_at_vertex(f as usize, v))
            .collect();
        edges.sort_unstable();
        edges.dedup();
        // Every face on an edge at `v` has `v`, so it is among `faces`.
        let local = |g: u32| faces.partition_point(|&h| h < g);
        let mut fans = DisjointSets::new(faces.len());
        for e in edges {
            let around = self.edge_faces(e as usize);
            let first = local(around[0]);
            for &g in &around[1..] {
                fans.union(first, local(g));
            }
        }
        fans.count()
    }

    /// Whether `v`'s faces make one manifold fan, read off its link: the edges opposite `v`
    /// in its faces, joining its neighbours. One fan is a link where every neighbour has at
    /// most two link edges (an edge at `v` has at most two faces) and all are connected.
    /// This reads only the corners of `v`'s faces, one memory read per face, where a walk
    /// around `v` reads each face's sides and each side's faces too (on a 350k-triangle scan
    /// the walk was a tenth of the cleanup's time). A vertex with more faces than a small
    /// table holds, or a face with a repeated corner, is walked around instead.
    fn link_is_one_path_or_cycle(&self, v: u32, faces: &[u32]) -> bool {
        const MOST_FACES: usize = 16;
        if faces.len() > MOST_FACES {
            return self.is_one_manifold_fan(v, faces);
        }
        // Neighbours in order of first appearance, with their link degrees and a union-find
        // parent each: at most two new ones per face. On the stack, not a `DisjointSets`,
        // which would allocate for every vertex of the mesh.
        let mut neighbours = [0u32; 2 * MOST_FACES];
        let mut degree = [0u8; 2 * MOST_FACES];
        let mut parent = [0u8; 2 * MOST_FACES];
        let mut count = 0;
        let slot = |w: u32, neighbours: &mut [u32], count: &mut usize| -> usize {
            match neighbours[..*count].iter().position(|&u| u == w) {
                Some(i) => i,
                None => {
                    neighbours[*count] = w;
                    *count += 1;
                    *count - 1
                }
            }
        };
        fn root(parent: &[u8], mut i: usize) -> usize {
            while parent[i] as usize != i {
                i = parent[i] as usize;
            }
            i
        }
        let mut components = 0;
        for &f in faces {
            let t = self.triangles[f as usize];
            let k = t
                .iter()
                .position(|&w| w == v)
                .expect("vertex belongs to its face");
            let (a, b) = (t[(k + 1) % 3], t[(k + 2) % 3]);
            if a == v || b == v || a == b {
                // A face with a repeated corner has no link edge: the walk decides.
                return self.is_one_manifold_fan(v, faces);
            }
            let (i, j) = (
                slot(a, &mut neighbours, &mut count),
                slot(b, &mut neighbours, &mut count),
            );
            for n in [i, j] {
                if degree[n] == 0 {
                    parent[n] = n as u8;
                    components += 1;
                }
                degree[n] += 1;
                if degree[n] > 2 {
                    return false;
                }
            }
            let (ri, rj) = (root(&parent, i), root(&parent, j));
            if ri != rj {
                parent[ri] = rj as u8;
                components -= 1;
            }
        }
        components == 1
    }

    /// Whether walking around `v` from its first face, across edges with two faces each,
    /// reaches all of its faces: the case of almost every vertex, answered without the
    /// allocations of the general count. False where the walk meets an edge with more
    /// than two faces or leaves faces out, which the general count then sorts out.
    fn is_one_manifold_fan(&self, v: u32, faces: &[u32]) -> bool {
        let start = faces[0];
        let mut reached = 1;
        for first_edge in self.edges_at_vertex(start as usize, v) {
            let (mut face, mut edge) = (start, first_edge);
            loop {
                let around = self.edge_faces(edge as usize);
                match around {
                    [_] => break,
                    &[a, b] => face = if a == face { b } else { a },
                    _ => return false,
                }
                if face == start {
                    // Closed: the walk went all the way round.
                    return reached == faces.len();
                }
                reached += 1;
                if reached > faces.len() {
                    return false;
                }
                let [e1, e2] = self.edges_at_vertex(face as usize, v);
                edge = if e1 == edge { e2 } else { e1 };
            }
        }
        reached == faces.len()
    }

    /// The two edges of triangle `face` that meet at vertex `v`.
    fn edges_at_vertex(&self, face: usize, v: u32) -> [u32; 2] {
        let t = self.triangles[face];
        let k = t
            .iter()
            .position(|&w| w == v)
            .expect("vertex belongs to its face");
        let sides = self.face_edges[face];
        // Side k leaves corner k, side k - 1 arrives at it.
        [sides[k], sides[(k + 2) % 3]]
    }

    /// Connected components of triangles joined by edges.
    pub fn components(&self) -> Components {
        let mut sets = DisjointSets::new(self.triangles.len());
        for e in 0..self.edges.len() {
            let faces = self.edge_faces(e);
            for &g in &faces[1..] {
                sets.union(faces[0] as usize, g as usize);
            }
        }
        Components::from_sets(&mut sets)
    }

    /// Closed loops of boundary edges, each as its vertex sequence. Loops are walked along
    /// the faces' orientation; where the orientation is inconsistent (flipped faces) or a
    /// boundary vertex is shared by several loops, any unused boundary edge at the current
    /// vertex continues the walk, so every boundary edge lies on exactly one returned loop.
    pub fn boundary_loops(&self) -> Vec<Vec<u32>> {
        self.boundary_loops_among(0..self.edges.len() as u32, |_| true)
    }

    /// The boundary loops of the faces for which `alive` holds, as if the others were gone,
    /// looking only at `edges` (ascending): a step that removes faces round after round asks
    /// this, with the edges that were on the border or on a removed face, instead of
    /// rebuilding the topology every round.
    pub fn boundary_loops_among(
        &self,
        edges: impl Iterator<Item = u32>,
        alive: impl Fn(u32) -> bool,
    ) -> Vec<Vec<u32>> {
        let boundary: Vec<[u32; 2]> = edges
            .map(|e| e as usize)
            .filter_map(|e| {
                let mut faces = self.edge_faces(e).iter().filter(|&&f| alive(f));
                match (faces.next(), faces.next()) {
                    (Some(&f), None) => Some(self.oriented_side(f as usize, e)),
                    _ => None,
                }
            })
            .collect();
        let outgoing = Rows::from_pairs(
            self.vertex_count,
            boundary
                .iter()
                .enumerate()
                .map(|(i, &[a, _])| (a, i as u32)),
        );
        let incoming = Rows::from_pairs(
            self.vertex_count,
            boundary
                .iter()
                .enumerate()
                .map(|(i, &[_, b])| (b, i as u32)),
        );
        let mut used = vec![false; boundary.len()];
        let mut loops = Vec::new();
        for start in 0..boundary.len() {
            if used[start] {
                continue;
            }
            let mut chain = vec![boundary[start][0]];
            let mut at = boundary[start][1];
            used[start] = true;
            loop {
                let next_forward = outgoing
                    .row(at as usize)
                    .iter()
                    .find(|&&i| !used[i as usize]);
                let next = next_forward
                    .map(|&i| (i, boundary[i as usize][1]))
                    .or_else(|| {
                        incoming
                            .row(at as usize)
                            .iter()
                            .find(|&&i| !used[i as usize])
                            .map(|&i| (i, boundary[i as usize][0]))
                    });
                match next {
                    Some((i, to)) => {
                        used[i as usize] = true;
                        chain.push(at);
                        at = to;
                    }
                    None => break,
                }
            }
            if at != chain[0] {
                chain.push(at);
            }
            loops.push(chain);
        }
        loops
    }

    /// Edges between two triangles wound against each other: both run along it the same
    /// way (as listed), so one of them faces the other way.
    pub fn inconsistently_wound_edges(&self) -> usize {
        (0..self.edges.len())
            .into_par_iter()
            .filter(|&e| match *self.edge_faces(e) {
                [f, g] => self.oriented_side(f as usize, e) == self.oriented_side(g as usize, e),
                _ => false,
            })
            .count()
    }

    /// Edge `edge` as face `face` traverses it.
    pub(crate) fn oriented_side(&self, face: usize, edge: usize) -> [u32; 2] {
        let side = self.face_edges[face]
            .iter()
            .position(|&e| e as usize == edge)
            .expect("edge of face");
        let t = self.triangles[face];
        [t[side], t[(side + 1) % 3]]
    }
}

/// Groups the 3F triangle sides by their undirected edge (smaller vertex, larger vertex):
/// a counting sort by the smaller vertex, then a sort of each vertex's few sides by the
/// larger one. Runs of equal keys are the edges, in ascending order, and each run's faces
/// come in side order. Two linear passes over the sides instead of a comparison sort of all
/// of them: this is rebuilt after every cleanup step, so it is on the cleanup's hot path.
fn build_edges(
    vertex_count: usize,
    triangles: &[[u32; 3]],
) -> (Vec<[u32; 2]>, Rows, Vec<[u32; 3]>) {
    let sides = triangles.iter().enumerate().flat_map(|(f, t)| {
        (0..3).map(move |k| {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            (a.min(b), (a.max(b), (f * 3 + k) as u32))
        })
    });
    let by_low = Rows::from_pairs_with(vertex_count, sides);
    let mut edges = Vec::with_capacity(by_low.items.len() / 2 + 1);
    let mut offsets = Vec::with_capacity(by_low.items.len() / 2 + 2);
    let mut items = Vec::with_capacity(by_low.items.len());
    let mut face_edges = vec![[0u32; 3]; triangles.len()];
    let mut row: Vec<(u32, u32)> = Vec::new();
    for low in 0..vertex_count {
        row.clear();
        row.extend_from_slice(by_low.row(low));
        // Sides arrive in side order, so a stable sort by the larger vertex keeps it.
        row.sort_by_key(|&(high, _)| high);
        for (i, &(high, side)) in row.iter().enumerate() {
            if i == 0 || row[i - 1].0 != high {
                offsets.push(items.len() as u32);
                edges.push([low as u32, high]);
            }
            let edge = edges.len() as u32 - 1;
            items.push(side / 3);
            face_edges[side as usize / 3][side as usize % 3] = edge;
        }
    }
    offsets.push(items.len() as u32);
    (edges, Rows { offsets, items }, face_edges)
}

/// An undirected edge as (smaller, larger) vertex, the way `Topology::edges` lists it.
pub(crate) fn edge_key(a: u32, b: u32) -> [u32; 2] {
    [a.min(b), a.max(b)]
}

/// Triangle components, labelled by decreasing size (label 0 is the largest).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Components {
    /// Component of each triangle.
    pub labels: Vec<u32>,
    /// Triangle count of each component, largest first.
    pub sizes: Vec<u32>,
}

impl Components {
    fn from_sets(sets: &mut DisjointSets) -> Self {
        let n = sets.parent.len();
        // The usual case after the first cleanup pass: one component, nothing to rank.
        if sets.count() == 1 {
            return Self {
                labels: vec![0; n],
                sizes: vec![n as u32],
            };
        }
        let roots: Vec<usize> = (0..n).map(|i| sets.find(i)).collect();
        let mut size_of_root = vec![0u32; n];
        let mut first_of_root = vec![usize::MAX; n];
        for (i, &r) in roots.iter().enumerate() {
            size_of_root[r] += 1;
            first_of_root[r] = first_of_root[r].min(i);
        }
        let mut by_size: Vec<usize> = (0..n).filter(|&r| size_of_root[r] > 0).collect();
        // Ties broken by first triangle, so labels depend neither on the sort's mood nor on
        // which triangle the unions made the root.
        by_size.sort_by_key(|&r| (std::cmp::Reverse(size_of_root[r]), first_of_root[r]));
        let mut label_of_root = vec![u32::MAX; n];
        for (label, &r) in by_size.iter().enumerate() {
            label_of_root[r] = label as u32;
        }
        Self {
            labels: roots.iter().map(|&r| label_of_root[r]).collect(),
            sizes: by_size.iter().map(|&r| size_of_root[r]).collect(),
        }
    }

    pub fn count(&self) -> usize {
        self.sizes.len()
    }
}

/// Union-find with path halving and union by size.
pub(crate) struct DisjointSets {
    /// u32, not usize: the sets are the triangles of a mesh, and half the bytes is half the
    /// cache misses of a pass over a scan's 350k triangles.
    parent: Vec<u32>,
    size: Vec<u32>,
    sets: usize,
}

impl DisjointSets {
    pub(crate) fn new(n: usize) -> Self {
        Self {
            parent: (0..n as u32).collect(),
            size: vec![1; n],
            sets: n,
        }
    }

    pub(crate) fn find(&mut self, i: usize) -> usize {
        let mut i = i as u32;
        while self.parent[i as usize] != i {
            self.parent[i as usize] = self.parent[self.parent[i as usize] as usize];
            i = self.parent[i as usize];
        }
        i as usize
    }

    pub(crate) fn union(&mut self, a: usize, b: usize) {
        let (mut a, mut b) = (self.find(a), self.find(b));
        if a == b {
            return;
        }
        if self.size[a] < self.size[b] {
            std::mem::swap(&mut a, &mut b);
        }
        self.parent[b] = a as u32;
        self.size[a] += self.size[b];
        self.sets -= 1;
    }

    fn count(&self) -> usize {
        self.sets
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A square of two triangles.
    fn square() -> Vec<[u32; 3]> {
        vec![[0, 1, 2], [0, 2, 3]]
    }

    #[test]
    fn square_has_five_edges_one_boundary_loop() {
        let topo = Topology::new(4, &square());
        assert_eq!(topo.edges().len(), 5);
        assert_eq!(topo.components().count(), 1);
        let loops = topo.boundary_loops();
        assert_eq!(loops.len(), 1);
        assert_eq!(loops[0].len(), 4);
        assert!(topo.non_manifold_edges().is_empty());
        assert!(topo.non_manifold_vertices().is_empty());
    }

    #[test]
    fn closed_tetrahedron_has_no_boundary() {
        let tets = [[0, 2, 1], [0, 1, 3], [1, 2, 3], [2, 0, 3]];
        let topo = Topology::new(4, &tets);
        assert!(topo.boundary_loops().is_empty());
        assert_eq!(topo.edges().len(), 6);
    }

    #[test]
    fn three_faces_on_an_edge_are_non_manifold() {
        let fin = [[0, 1, 2], [1, 0, 3], [0, 1, 4]];
        let topo = Topology::new(5, &fin);
        assert_eq!(topo.non_manifold_edges().len(), 1);
        assert!(
            topo.non_manifold_vertices().is_empty(),
            "edge vertices are not counted twice"
        );
    }

    #[test]
    fn bowtie_vertex_and_two_components() {
        // Two triangles meeting only at vertex 0.
        let bowtie = [[0, 1, 2], [0, 3, 4]];
        let topo = Topology::new(6, &bowtie);
        assert_eq!(topo.non_manifold_vertices(), vec![0]);
        let components = topo.components();
        assert_eq!(components.count(), 2);
        assert_eq!(components.sizes, vec![1, 1]);
        assert_eq!(topo.unreferenced_vertices(), vec![5]);
        // The boundary through the bowtie is walked as one figure-eight or two triangles;
        // either way every boundary edge is used exactly once.
        let used: usize = topo.boundary_loops().iter().map(|l| l.len()).sum();
        assert_eq!(used, 6);
    }

    #[test]
    fn components_of_equal_size_are_labelled_by_their_first_triangle() {
        // Two components of three triangles. In the first, triangles 3 and 4 are joined
        // before triangle 0 joins them, so the unions make 3 its root; the second's root is
        // its first triangle, 1. The one holding triangle 0 is still label 0.
        let triangles = [
            [1, 2, 9],
            [20, 21, 22],
            [20, 22, 23],
            [0, 1, 2],
            [0, 2, 3],
            [21, 20, 24],
        ];
        let components = Topology::new(25, &triangles).components();
        assert_eq!(components.sizes, vec![3, 3]);
        assert_eq!(components.labels, vec![0, 1, 1, 0, 0, 1]);
    }

    #[test]
    fn fans_are_read_off_the_link_as_the_walk_counts_them() {
        // Around vertex 0: a closed fan of four (a pyramid's apex), an open fan of two,
        // both together (two fans, each one alone), and a fin: three faces on edge 0-1.
        let closed = [[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 1]];
        let open = [[0, 5, 6], [0, 6, 7]];
        let fin = [[0, 1, 2], [0, 2, 3], [0, 1, 8]];
        for (faces, fans) in [
            (closed.to_vec(), 1),
            (open.to_vec(), 1),
            ([&closed[..], &open[..]].concat(), 2),
            (fin.to_vec(), 1),
        ] {
            let topo = Topology::new(9, &faces);
            assert_eq!(topo.fan_count(0), fans, "{faces:?}");
            let around = topo.vertex_faces(0);
            assert_eq!(
                topo.link_is_one_path_or_cycle(0, around),
                topo.is_one_manifold_fan(0, around),
                "{faces:?}"
            );
        }
    }

    #[test]
    fn fans_of_a_vertex_with_a_huge_valence_are_counted_quickly() {
        // Scanning a vertex's faces for each neighbour was quadratic in its valence: a fan of
        // 40k triangles took 2 s, so 400k would take minutes, and so would a "book" of faces
        // on one of its edges.
        let n = 400_000u32;
        let started = std::time::Instant::now();
        let mut fan: Vec<[u32; 3]> = (0..n).map(|i| [0, i + 1, i + 2]).collect();
        // A second fan at vertex 0, joined to nothing: a bowtie.
        fan.extend((0..1000).map(|i| [0, n + 3 + i, n + 4 + i]));
        let topo = Topology::new(n as usize + 1004, &fan);
        assert_eq!(topo.fan_count(0), 2);
        assert_eq!(topo.non_manifold_vertices(), vec![0]);
        let book: Vec<[u32; 3]> = (0..n).map(|i| [0, 1, i + 2]).collect();
        let topo = Topology::new(n as usize + 2, &book);
        assert_eq!(topo.fan_count(0), 1);
        assert_eq!(topo.non_manifold_edges().len(), 1);
        let seconds = started.elapsed().as_secs_f64();
        assert!(seconds < 30.0, "took {seconds:.1} s");
    }

    /// A 6x6 vertex grid, two triangles per cell (vertices 0..36).
    fn grid_6x6() -> Vec<[u32; 3]> {
        let mut triangles = Vec::new();
        for y in 0..5u32 {
            for x in 0..5u32 {
                let v = y * 6 + x;
                triangles.push([v, v + 1, v + 7]);
                triangles.push([v, v + 7, v + 6]);
            }
        }
        triangles
    }

    #[test]
    fn appended_faces_give_the_topology_built_from_all() {
        // A 6x6 grid with a fin and a bowtie; then faces appended on old edges, on new ones,
        // on a face repeated, and on new vertices, in every split of the list.
        let mut triangles = grid_6x6();
        triangles.extend([[0, 1, 36], [14, 37, 38]]);
        triangles.extend([
            [1, 0, 39],
            [39, 40, 0],
            [40, 41, 39],
            [2, 3, 9],
            [5, 11, 41],
        ]);
        let all = Topology::new(42, &triangles);
        for kept in [0, 10, 50, 52, 55, triangles.len()] {
            let vertices = triangles[..kept]
                .iter()
                .flatten()
                .max()
                .map_or(0, |&v| v + 1);
            let before = Topology::new(vertices as usize, &triangles[..kept]);
            assert_eq!(
                before.with_appended(42, &triangles[kept..]),
                all,
                "first {kept} faces, then the rest"
            );
        }
    }

    #[test]
    fn retained_faces_give_the_topology_built_from_them() {
        // A 6x6 grid with fins on some edges and a bowtie, thinned by a pattern that
        // leaves some edges and vertices without faces.
        let mut triangles = grid_6x6();
        triangles.extend([[0, 1, 36], [7, 8, 37], [14, 38, 39]]);
        let topology = Topology::new(40, &triangles);
        for step in [2, 3, 7] {
            let keep: Vec<bool> = (0..triangles.len()).map(|f| f % step != 1).collect();
            let kept: Vec<[u32; 3]> = triangles
                .iter()
                .zip(&keep)
                .filter(|&(_, &k)| k)
                .map(|(&t, _)| t)
                .collect();
            assert_eq!(
                topology.retain_faces(&keep),
                Topology::new(40, &kept),
                "every {step}th"
            );
        }
        let none = vec![false; triangles.len()];
        assert_eq!(topology.retain_faces(&none), Topology::new(40, &[]));
    }

    #[test]
    fn grid_with_a_hole_has_two_loops() {
        // 4x4 vertex grid, 3x3 quads, centre quad missing.
        let mut tris = Vec::new();
        for y in 0..3u32 {
            for x in 0..3u32 {
                if (x, y) == (1, 1) {
                    continue;
                }
                let v = y * 4 + x;
                tris.push([v, v + 1, v + 5]);
                tris.push([v, v + 5, v + 4]);
            }
        }
        let topo = Topology::new(16, &tris);
        let mut lengths: Vec<usize> = topo.boundary_loops().iter().map(|l| l.len()).collect();
        lengths.sort();
        assert_eq!(lengths, vec![4, 12]);
    }
}
