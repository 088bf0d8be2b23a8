//! Step 1: vertices no triangle uses. Scanners leave them where they dropped a face; every
//! later step that removes triangles can isolate more, so they are dropped last, once.

use super::work::Work;

/// Whether a triangle refers to each vertex.
pub(super) fn used(work: &Work) -> Vec<bool> {
    let mut used = vec![false; work.positions.len()];
    for t in &work.triangles {
        for &v in t {
            used[v as usize] = true;
        }
    }
    used
}

/// Vertices no triangle refers to.
pub fn count(work: &Work) -> usize {
    used(work).iter().filter(|&&u| !u).count()
}

/// Removes the unused vertices, renumbering the triangles; returns the origin (input vertex
/// or `NEW`) of each remaining vertex.
pub fn compact(work: &mut Work) -> Vec<u32> {
    let used = used(work);
    let mut new_index = vec![u32::MAX; used.len()];
    let mut next = 0u32;
    for (v, &u) in used.iter().enumerate() {
        if u {
            new_index[v] = next;
            next += 1;
        }
    }
    fn keep<T: Copy>(items: &[T], used: &[bool]) -> Vec<T> {
        items
            .iter()
            .zip(used)
            .filter(|&(_, &u)| u)
            .map(|(x, _)| *x)
            .collect()
    }
    work.positions = keep(&work.positions, &used);
    work.vertex_origin = keep(&work.vertex_origin, &used);
    for t in &mut work.triangles {
        *t = t.map(|v| new_index[v as usize]);
    }
    work.vertex_origin.clone()
}
