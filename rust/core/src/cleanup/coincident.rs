//! Step 2: vertices at the very same position, welded into one. Formats that store one UV or
//! colour per vertex (PLY, glTF, and Blender's glTF import, whose "merge vertices" is off by
//! default) split a textured scan's vertices along every UV seam, and STL stores each triangle
//! on its own three vertices. The surface then falls apart along the seams into pieces the
//! component step drops: menpo3d's james, split where its UVs are, is 28 pieces, and the
//! largest covers 18% of the face. Vertices are welded only where their coordinates are
//! equal: a scanner never puts two distinct surface points at exactly one spot, and any
//! tolerance would be a guess about the scan's units.

use rayon::prelude::*;

use super::unreferenced;
use super::work::Work;

/// For each vertex, the vertex it is welded into: the first (lowest index) of the vertices at
/// its position, itself when it is alone there. None when every position is distinct.
pub fn coincident(work: &Work) -> Option<Vec<u32>> {
    // Sorted by position, then index: vertices at one position are runs, the first of each
    // its lowest index. (-0.0 and 0.0 are the same coordinate.)
    let bits = |c: f32| (c + 0.0).to_bits();
    let mut keyed: Vec<(u64, u32, u32)> = work
        .positions
        .par_iter()
        .enumerate()
        .map(|(v, p)| {
            let xy = (u64::from(bits(p.x)) << 32) | u64::from(bits(p.y));
            (xy, bits(p.z), v as u32)
        })
        .collect();
    keyed.par_sort_unstable();
    let mut into: Option<Vec<u32>> = None;
    for run in keyed.chunk_by(|a, b| (a.0, a.1) == (b.0, b.1)) {
        if let [first, rest @ ..] = run
            && !rest.is_empty()
        {
            let into = into.get_or_insert_with(|| (0..work.positions.len() as u32).collect());
            for &(_, _, v) in rest {
                into[v as usize] = first.2;
            }
        }
    }
    into
}

/// Welds the vertices at one position (see [`coincident`]): the triangles are renumbered onto
/// the first of them. Returns how many vertices were welded into another and which triangles
/// to keep: a triangle with two corners at one position had no area and now names a vertex
/// twice.
pub fn weld(work: &mut Work) -> (usize, Vec<bool>) {
    let Some(into) = coincident(work) else {
        return (0, vec![true; work.triangles.len()]);
    };
    let used = unreferenced::used(work);
    let welded = (0..into.len())
        .filter(|&v| used[v] && into[v] as usize != v)
        .count();
    work.renumber_vertices(into);
    let keep = work
        .triangles
        .iter()
        .map(|&[a, b, c]| a != b && b != c && c != a)
        .collect();
    (welded, keep)
}
