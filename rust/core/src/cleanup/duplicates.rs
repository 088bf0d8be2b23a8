//! Step 3: the same triangle twice (same three vertices, in any order) and triangles without
//! area. Both make an edge look non-manifold and break every normal and area computation.

use rayon::prelude::*;

use super::CleanupOptions;
use super::work::Work;

/// Returns the number of triangles found and which triangles to keep.
pub fn find(work: &Work, options: &CleanupOptions) -> (usize, Vec<bool>) {
    // Copies share all three edges, so every copy lies among the faces of its first edge
    // with all the copies before it: a triangle with an earlier copy there goes, and the
    // first of a run (in input order) stays. The topology is the one the next steps use
    // (it follows the removal), so this costs no grouping of its own.
    let topology = work.topology();
    let sorted = |t: usize| {
        let mut key = work.triangles[t];
        key.sort_unstable();
        key
    };
    let mut keep: Vec<bool> = (0..work.triangles.len())
        .into_par_iter()
        .map(|t| {
            let first_edge = topology.face_edges(t)[0] as usize;
            let key = sorted(t);
            !topology
                .edge_faces(first_edge)
                .iter()
                .take_while(|&&f| (f as usize) < t)
                .any(|&f| sorted(f as usize) == key)
        })
        .collect();
    let min_area = options.degenerate_area_ratio * work.mean_edge_length().powi(2);
    let degenerate: Vec<bool> = (0..work.triangles.len())
        .into_par_iter()
        .map(|t| work.area(t) <= min_area)
        .collect();
    for (k, d) in keep.iter_mut().zip(degenerate) {
        *k &= !d;
    }
    let found = keep.iter().filter(|&&k| !k).count();
    (found, keep)
}
