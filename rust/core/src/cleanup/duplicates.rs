//! Step 2: the same triangle twice (same three vertices, in any order) and triangles without
//! area. Both make an edge look non-manifold and break every normal and area computation.

use rayon::prelude::*;

use super::CleanupOptions;
use super::work::Work;
use crate::topology::Rows;

/// Returns the number of triangles found and which triangles to keep.
pub fn find(work: &Work, options: &CleanupOptions) -> (usize, Vec<bool>) {
    let mut keep = vec![true; work.triangles.len()];
    // Copies share their sorted vertex triple. The triangles are grouped by their smallest
    // vertex (a counting sort, linear), and each vertex's few triangles sorted by the other
    // two: copies end up next to each other in input order, and the first stays. (A
    // comparison sort of all the triples was most of this step's time.)
    let by_lowest = Rows::from_pairs_with(
        work.positions.len(),
        work.triangles.iter().enumerate().map(|(t, tri)| {
            let mut key = *tri;
            key.sort_unstable();
            (key[0], ([key[1], key[2]], t as u32))
        }),
    );
    let mut row = Vec::new();
    for v in 0..by_lowest.len() {
        let triangles = by_lowest.row(v);
        if triangles.len() < 2 {
            continue;
        }
        row.clear();
        row.extend_from_slice(triangles);
        // Stable: a run of copies keeps its input order.
        row.sort_by_key(|&(rest, _)| rest);
        for pair in row.windows(2) {
            if pair[0].0 == pair[1].0 {
                keep[pair[1].1 as usize] = false;
            }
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
