//! Step 2: the same triangle twice (same three vertices, in any order) and triangles without
//! area. Both make an edge look non-manifold and break every normal and area computation.

use rayon::prelude::*;

use super::CleanupOptions;
use super::work::Work;

/// Returns the number of triangles found and which triangles to keep.
pub fn find(work: &Work, options: &CleanupOptions) -> (usize, Vec<bool>) {
    let mut keep = vec![true; work.triangles.len()];
    // Sorting the triangles by their sorted vertex triple puts copies next to each other;
    // the first of a run (in input order) stays.
    let mut keys: Vec<([u32; 3], u32)> = work
        .triangles
        .par_iter()
        .enumerate()
        .map(|(t, tri)| {
            let mut key = *tri;
            key.sort_unstable();
            (key, t as u32)
        })
        .collect();
    keys.par_sort_unstable();
    for pair in keys.windows(2) {
        if pair[0].0 == pair[1].0 {
            keep[pair[1].1 as usize] = false;
        }
    }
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
