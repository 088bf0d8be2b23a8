//! Step 5: only the largest connected component is the face (seed eq. 1: the component with
//! the most triangles). Hair, ear bits and the odd floating speck are smaller islands.

use super::work::Work;

/// Returns the number of components dropped and which triangles to keep.
pub fn largest(work: &Work) -> (usize, Vec<bool>) {
    let components = work.topology().components();
    let keep = components.labels.iter().map(|&label| label == 0).collect();
    (components.count().saturating_sub(1), keep)
}
