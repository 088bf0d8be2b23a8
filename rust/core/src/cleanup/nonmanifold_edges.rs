//! Step 6: edges shared by more than two triangles, where hair fins and eyelash sheets leave
//! the surface.
//!
//! Seed eq. 2: from each face at the edge, a breadth-first search over manifold edges reaches
//! a facet set; the two largest sets are the surface and stay, the others go. The sets are
//! the classes of "joined through an edge with exactly two faces". Only which set is larger
//! matters, and the surface is larger than any fin: the searches from the edges' faces stop
//! once a set is known to be large ([`FacetSets::around`]), and label the whole mesh only
//! when that does not decide.
//!
//! The strip cases of the seed: when a set is reached from two or more faces at the edge, a
//! strip left the edge and reconnected to the surface further on. Its size says nothing
//! then, so the normal-angle test picks, among that set's faces at the edge, the pair that
//! continues the surface most smoothly; the other faces at the edge are cut. What remains of
//! the strip hangs on the border by its other end and is removed there, as a narrow
//! boundary strip (step 8), or as an island when it was only held by this edge.

use std::collections::VecDeque;

use glam::Vec3;

use super::work::Work;
use crate::topology::{DisjointSets, Topology};

/// Returns the number of non-manifold edges found and which triangles to keep.
///
/// One pass settles every edge: each keeps exactly two of its faces, and removing faces
/// never gives an edge more, so no edge is left with three. (The step used to check with a
/// second pass, which cost as much as the first on the whole mesh; the tests check that
/// the clean mesh is edge-manifold.)
pub fn resolve(work: &Work) -> (usize, Vec<bool>) {
    resolve_with(work, |topology, edges| {
        LARGE_SETS
            .iter()
            .find_map(|&limit| FacetSets::around(topology, edges, limit))
            .unwrap_or_else(|| FacetSets::new(topology))
    })
}

/// [`resolve`] with every face's set labelled, as before [`FacetSets::around`]: for the
/// tests that check both give the same result. Also says whether `around` would have
/// fallen back to it.
#[cfg(test)]
pub(super) fn resolve_labelling_every_face(work: &Work) -> (usize, Vec<bool>, bool) {
    let topology = work.topology();
    let edges = topology.non_manifold_edges();
    let fell_back = LARGE_SETS
        .iter()
        .all(|&limit| FacetSets::around(topology, &edges, limit).is_none());
    let (found, keep) = resolve_with(work, |topology, _| FacetSets::new(topology));
    (found, keep, fell_back)
}

fn resolve_with(
    work: &Work,
    sets_of: impl Fn(&Topology, &[u32]) -> FacetSets,
) -> (usize, Vec<bool>) {
    let topology = work.topology();
    let edges = topology.non_manifold_edges();
    let mut keep = vec![true; work.triangles.len()];
    if edges.is_empty() {
        return (0, keep);
    }
    let sets = sets_of(topology, &edges);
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

/// Faces joined through manifold edges (exactly two faces), in sets; sets are ranked by
/// [`Rank`].
struct FacetSets {
    /// The search that reached each face (`u32::MAX`: none did).
    label: Vec<u32>,
    /// The set of each search: searches that met are one set, named by one of them.
    joined: Vec<u32>,
    /// Per set.
    rank: Vec<Rank>,
    /// Sets to remove entirely (eq. 2 losers), decided per edge.
    whole: std::cell::RefCell<Vec<bool>>,
}

/// Larger sets rank first, then the set whose first face comes first, so that the choice
/// does not depend on the order of the faces at an edge.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
struct Rank {
    size: std::cmp::Reverse<u32>,
    first_face: u32,
}

/// Faces a search from an edge's face labels before its set counts as large (see
/// [`FacetSets::around`]), tried in turn until no edge has two large sets. Hair fins and
/// eyelash sheets are tens to hundreds of faces; every non-manifold edge on the surface
/// costs a search of the limit's size, so it starts small.
const LARGE_SETS: [u32; 2] = [64, 1024];

impl FacetSets {
    /// Every face labelled: the sets are searched from each face in turn.
    fn new(topology: &Topology) -> Self {
        let faces = topology.triangles().len();
        let mut label = vec![u32::MAX; faces];
        let mut rank = Vec::new();
        for start in 0..faces as u32 {
            if label[start as usize] == u32::MAX {
                let id = rank.len() as u32;
                let searched = search(topology, start, id, &mut label, u32::MAX);
                rank.push(searched.rank());
            }
        }
        Self::of_searches(label, (0..rank.len() as u32).collect(), rank)
    }

    /// Only the sets at the non-manifold `edges`, each searched from the edges' faces and
    /// stopped after `limit` faces. A search that ends before, meeting no other, is a
    /// whole set, its size and first face exact. One that is stopped, or runs into the faces
    /// of an earlier one (which can only be a stopped one: a whole set has no faces left to
    /// meet), is part of a large set, the surface, which outranks every small one. That is
    /// all eq. 2 asks as long as no edge has two large sets; when one has (two searches of
    /// the surface that never met look alike), None: the sets are then told apart by
    /// labelling every face ([`Self::new`]).
    ///
    /// Labelling every face took 22-25 ms on the cleanup benchmark's 350k-triangle scan,
    /// whose 200 non-manifold edges hold hair fins of a few faces each; these searches take
    /// 2-3 ms there.
    fn around(topology: &Topology, edges: &[u32], limit: u32) -> Option<Self> {
        let mut label = vec![u32::MAX; topology.triangles().len()];
        let (mut rank, mut large) = (Vec::new(), Vec::new());
        // Searches that met are one set. There is at most one search per face at an edge.
        let starts = edges
            .iter()
            .map(|&e| topology.edge_faces(e as usize).len())
            .sum();
        let mut sets = DisjointSets::new(starts);
        for &e in edges {
            for &start in topology.edge_faces(e as usize) {
                if label[start as usize] != u32::MAX {
                    continue;
                }
                let id = rank.len() as u32;
                let searched = search(topology, start, id, &mut label, limit);
                for &other in &searched.met {
                    sets.union(id as usize, other as usize);
                }
                large.push(searched.count >= limit || !searched.met.is_empty());
                rank.push(searched.rank());
            }
        }
        let joined: Vec<u32> = (0..rank.len()).map(|id| sets.find(id) as u32).collect();
        let one_large_set_at_every_edge = edges.iter().all(|&e| {
            let searches = topology
                .edge_faces(e as usize)
                .iter()
                .map(|&f| label[f as usize]);
            let mut large_sets = searches
                .filter(|&s| large[s as usize])
                .map(|s| joined[s as usize]);
            let first = large_sets.next();
            large_sets.all(|s| Some(s) == first)
        });
        if !one_large_set_at_every_edge {
            return None;
        }
        // A large set outranks every small one, and is never compared with another.
        for (r, _) in rank.iter_mut().zip(&large).filter(|(_, large)| **large) {
            r.size = std::cmp::Reverse(u32::MAX);
        }
        Some(Self::of_searches(label, joined, rank))
    }

    fn of_searches(label: Vec<u32>, joined: Vec<u32>, rank: Vec<Rank>) -> Self {
        let whole = std::cell::RefCell::new(vec![false; rank.len()]);
        Self {
            label,
            joined,
            rank,
            whole,
        }
    }

    /// The set of a face that a search reached (every face at a non-manifold edge).
    fn of(&self, face: u32) -> u32 {
        self.joined[self.label[face as usize] as usize]
    }

    fn dropped_whole(&self, face: usize, drop: &[bool]) -> bool {
        let label = self.label[face];
        drop[face]
            || (label != u32::MAX && self.whole.borrow()[self.joined[label as usize] as usize])
    }
}

/// Where a [`search`] stopped: how many faces it labelled, the first of them (the lowest
/// index), and the other searches whose faces it ran into.
struct Searched {
    count: u32,
    first_face: u32,
    met: Vec<u32>,
}

impl Searched {
    fn rank(&self) -> Rank {
        Rank {
            size: std::cmp::Reverse(self.count),
            first_face: self.first_face,
        }
    }
}

/// Breadth-first search over manifold edges from `start`, labelling the faces it reaches
/// `id`, until it has labelled `limit` faces.
fn search(topology: &Topology, start: u32, id: u32, label: &mut [u32], limit: u32) -> Searched {
    let mut queue = VecDeque::from([start]);
    label[start as usize] = id;
    let mut searched = Searched {
        count: 1,
        first_face: start,
        met: Vec::new(),
    };
    while let Some(f) = queue.pop_front() {
        for e in topology.face_edges(f as usize) {
            let neighbours = topology.edge_faces(e as usize);
            if neighbours.len() != 2 {
                continue;
            }
            for &g in neighbours {
                let other = label[g as usize];
                if other == u32::MAX {
                    if searched.count == limit {
                        return searched;
                    }
                    label[g as usize] = id;
                    queue.push_back(g);
                    searched.count += 1;
                    searched.first_face = searched.first_face.min(g);
                } else if other != id && !searched.met.contains(&other) {
                    searched.met.push(other);
                }
            }
        }
    }
    searched
}

/// Faces (topology indices) to cut at non-manifold edge `e`; marks losing sets as whole.
fn faces_to_drop(work: &Work, topology: &Topology, sets: &FacetSets, e: usize) -> Vec<u32> {
    let faces = topology.edge_faces(e);
    let mut by_set: Vec<(u32, Vec<u32>)> = Vec::new();
    for &f in faces {
        let set = sets.of(f);
        match by_set.iter_mut().find(|(s, _)| *s == set) {
            Some((_, members)) => members.push(f),
            None => by_set.push((set, vec![f])),
        }
    }
    // Largest set first (eq. 2).
    by_set.sort_by_key(|(s, _)| sets.rank[*s as usize]);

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
    let kept_sets = [sets.of(kept[0]), sets.of(kept[1])];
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
