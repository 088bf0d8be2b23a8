//! Step 4: triangles wound against their neighbours. A scan merged from several views, or
//! exported by a tool that does not keep the winding, can have some triangles turned the
//! other way: their normals point into the head, the edge they share with a neighbour runs
//! the same way in both, and every step that reads orientation (the border walks of strips and
//! holes, the normals, the curvature's signs) reads those triangles wrongly. On menpo3d's james
//! with 30% of its triangles turned at random, the markers moved by up to 16 mm.
//!
//! Two triangles sharing an edge (and only they) agree when they run along it in opposite
//! directions. From the first triangle of each connected part, every triangle reached across
//! such edges is given the winding that agrees with the one it was reached from; of the two
//! windings a part can have, it keeps the one most of its area had. A part that cannot agree
//! all round (a Möbius band) keeps what the first triangles to reach each triangle decided.

use std::collections::VecDeque;

use super::work::Work;

/// Returns the number of triangles to turn round, and which.
pub fn disagreeing(work: &Work) -> (usize, Vec<bool>) {
    let topology = work.topology();
    let count = work.triangles.len();
    // Nearly every scan is wound alike all over: one parallel pass over the edges says so.
    if topology.inconsistently_wound_edges() == 0 {
        return (0, vec![false; count]);
    }
    let mut turn: Vec<Option<bool>> = vec![None; count];
    let mut queue = VecDeque::new();
    let mut part = Vec::new();
    for seed in 0..count {
        if turn[seed].is_some() {
            continue;
        }
        turn[seed] = Some(false);
        queue.push_back(seed);
        part.clear();
        while let Some(t) = queue.pop_front() {
            part.push(t);
            let turned = turn[t] == Some(true);
            for edge in topology.face_edges(t).map(|e| e as usize) {
                // Only a manifold edge says how its two triangles should be wound.
                let &[a, b] = topology.edge_faces(edge) else {
                    continue;
                };
                let other = if a as usize == t { b } else { a } as usize;
                if turn[other].is_some() {
                    continue;
                }
                // Listed as they are, the two agree if they run along the edge apart; `other`
                // is turned if it does not agree with `t` as `t` will be wound.
                let alike = topology.oriented_side(t, edge) == topology.oriented_side(other, edge);
                turn[other] = Some(alike != turned);
                queue.push_back(other);
            }
        }
        keep_the_winding_of_most_area(work, &part, &mut turn);
    }
    let turn: Vec<bool> = turn.into_iter().map(|t| t == Some(true)).collect();
    (turn.iter().filter(|&&t| t).count(), turn)
}

/// Of the two windings that make a part agree, the one that turns the lesser area.
fn keep_the_winding_of_most_area(work: &Work, part: &[usize], turn: &mut [Option<bool>]) {
    let (mut turned, mut total) = (0.0f64, 0.0f64);
    for &t in part {
        let area = f64::from(work.area(t));
        total += area;
        if turn[t] == Some(true) {
            turned += area;
        }
    }
    if turned > 0.5 * total {
        for &t in part {
            turn[t] = turn[t].map(|x| !x);
        }
    }
}
