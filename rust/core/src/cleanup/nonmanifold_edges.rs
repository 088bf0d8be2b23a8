//! Step 4: edges shared by more than two triangles, where hair fins and eyelash sheets leave
//! the surface.
//!
//! Seed eq. 2: from each face at the edge, a breadth-first search over manifold edges reaches
//! a facet set; the two largest sets are the surface and stay, the others go. The search is
//! done once for the whole mesh (the sets are the classes of "joined through an edge with
//! exactly two faces"), which gives the same sets as one search per edge at linear cost.
//!
//! The strip cases of the seed: when a set is reached from two or more faces at the edge, a
//! strip left the edge and reconnected to the surface further on. Its size says nothing
//! then, so the normal-angle test picks, among that set's faces at the edge, the pair that
//! continues the surface most smoothly; the other faces at the edge are cut. What remains of
//! the strip hangs on the border by its other end and is removed there, as a narrow
//! boundary strip (step 6), or as an island when it was only held by this edge.

use std::collections::VecDeque;

use glam::Vec3;

use super::work::Work;
use crate::topology::Topology;

/// Returns the number of non-manifold edges found and which triangles to keep.
///
/// One pass settles every edge: each keeps exactly two of its faces, and removing faces
/// never gives an edge more, so no edge is left with three. (The step used to check with a
/// second pass, which cost as much as the first on the whole mesh; the tests check that
/// the clean mesh is edge-manifold.)
pub fn resolve(work: &Work) -> (usize, Vec<bool>) {
    let topology = work.topology();
    let edges = topology.non_manifold_edges();
    let mut keep = vec![true; work.triangles.len()];
    if edges.is_empty() {
        return (0, keep);
    }
    let sets = FacetSets::new(topology);
    let mut drop = vec![false; keep.len()];
    for &e in &edges {
        for f in faces_to_drop(work, topology, &sets, e as usize) {
            drop[f as usize] = true;
        }
    }
    for (f, keep) in keep.iter_mut().enumerate() {
        // A losing set goes whole: everything reached from the dropped face.
        *keep = !sets.dropped_whole(f, &drop);
    }
    (edges.len(), keep)
}

/// Faces joined through manifold edges (exactly two faces), labelled.
struct FacetSets {
    label: Vec<u32>,
    size: Vec<u32>,
    /// Sets to remove entirely (eq. 2 losers), decided per edge.
    whole: std::cell::RefCell<Vec<bool>>,
}

impl FacetSets {
    fn new(topology: &Topology) -> Self {
        let faces = topology.triangles().len();
        let mut label = vec![u32::MAX; faces];
        let mut size = Vec::new();
        let mut queue = VecDeque::new();
        for start in 0..faces {
            if label[start] != u32::MAX {
                continue;
            }
            let id = size.len() as u32;
            label[start] = id;
            queue.push_back(start);
            let mut count = 0;
            while let Some(f) = queue.pop_front() {
                count += 1;
                for e in topology.face_edges(f) {
                    let neighbours = topology.edge_faces(e as usize);
                    if neighbours.len() != 2 {
                        continue;
                    }
                    for &g in neighbours {
                        if label[g as usize] == u32::MAX {
                            label[g as usize] = id;
                            queue.push_back(g as usize);
                        }
                    }
                }
            }
            size.push(count);
        }
        let whole = std::cell::RefCell::new(vec![false; size.len()]);
        Self { label, size, whole }
    }

    fn dropped_whole(&self, face: usize, drop: &[bool]) -> bool {
        drop[face] || self.whole.borrow()[self.label[face] as usize]
    }
}

/// Faces (topology indices) to cut at non-manifold edge `e`; marks losing sets as whole.
fn faces_to_drop(work: &Work, topology: &Topology, sets: &FacetSets, e: usize) -> Vec<u32> {
    let faces = topology.edge_faces(e);
    let mut by_set: Vec<(u32, Vec<u32>)> = Vec::new();
    for &f in faces {
        let set = sets.label[f as usize];
        match by_set.iter_mut().find(|(s, _)| *s == set) {
            Some((_, members)) => members.push(f),
            None => by_set.push((set, vec![f])),
        }
    }
    // Largest set first (eq. 2); ties by label, so the choice does not depend on face order.
    by_set.sort_by_key(|(s, _)| (std::cmp::Reverse(sets.size[*s as usize]), *s));

    let edge = topology.edges()[e];
    let wing = |f: u32| wing(work, topology, f, edge);
    let kept: [u32; 2] = if by_set[0].1.len() >= 2 {
        // The largest set passes through the edge twice or more: a reconnected strip.
        smoothest_pair(&by_set[0].1, &wing)
    } else {
        let first = by_set[0].1[0];
        let w0 = wing(first);
        // The second set's face that continues the first most smoothly.
        let second = *by_set[1]
            .1
            .iter()
            .max_by(|&&a, &&b| smoothness(w0, wing(a)).total_cmp(&smoothness(w0, wing(b))))
            .expect("a set has a face");
        [first, second]
    };
    let kept_sets = [sets.label[kept[0] as usize], sets.label[kept[1] as usize]];
    let mut whole = sets.whole.borrow_mut();
    for (set, _) in &by_set {
        if !kept_sets.contains(set) {
            whole[*set as usize] = true;
        }
    }
    faces
        .iter()
        .copied()
        .filter(|f| !kept.contains(f))
        .collect()
}

/// The pair of faces that continue each other most smoothly.
fn smoothest_pair(faces: &[u32], wing: &impl Fn(u32) -> Vec3) -> [u32; 2] {
    let mut best = ([faces[0], faces[1]], f32::NEG_INFINITY);
    for (i, &a) in faces.iter().enumerate() {
        for &b in &faces[i + 1..] {
            let s = smoothness(wing(a), wing(b));
            if s > best.1 {
                best = ([a, b], s);
            }
        }
    }
    best.0
}

/// 1 when two faces lie flat in one plane on either side of the edge, -1 when one is
/// folded back onto the other. This is the angle between their normals, measured without
/// trusting their orientation, which hair fins often have flipped.
fn smoothness(wing_a: Vec3, wing_b: Vec3) -> f32 {
    -wing_a.dot(wing_b)
}

/// Unit direction, perpendicular to the edge, from the edge to face `f`'s third vertex.
fn wing(work: &Work, topology: &Topology, f: u32, edge: [u32; 2]) -> Vec3 {
    let t = topology.triangles()[f as usize];
    let apex = *t
        .iter()
        .find(|&&v| v != edge[0] && v != edge[1])
        .expect("a triangle has a third vertex");
    let [a, b, c] = [edge[0], edge[1], apex].map(|v| work.positions[v as usize]);
    let axis = (b - a).normalize_or_zero();
    let out = c - a;
    (out - axis * out.dot(axis)).normalize_or_zero()
}
