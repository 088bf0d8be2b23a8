//! Step 8: narrow strips of hair or ear hanging on the border.
//!
//! Walking along a boundary loop, a strip shows as two boundary vertices that are close in
//! space but far apart along the loop: the loop runs out along one side of the strip and
//! back along the other. Pairs are searched up to about the square root of the loop's
//! length along it (seed). The best pair (the largest ratio of way along the loop to
//! distance in space) is the strip's neck; the mesh is cut along the shortest path between
//! the two vertices and the part beyond it, the one holding the loop between them, removed.

use std::cmp::Reverse;
use std::collections::{BinaryHeap, HashMap, HashSet};

use super::CleanupOptions;
use super::work::Work;
use crate::topology::{Topology, edge_key};

/// Rounds of cutting; each round cuts every strip whose stretch of loop no earlier cut of
/// the round touched, then looks at the border again.
const MAX_ROUNDS: usize = 16;

/// A candidate neck: loop `loop_index`, from position `start` to `start + offset` along it.
#[derive(Clone, Copy, Debug)]
struct Neck {
    loop_index: usize,
    start: usize,
    offset: usize,
    ratio: f32,
}

/// The mesh as it stood at the start of a round: the step's topology, with the faces cut in
/// earlier rounds left out. (Rebuilding the topology every round was most of the step's
/// time on a large scan.)
struct Remaining<'a> {
    topology: &'a Topology,
    alive: Vec<bool>,
    /// Edges that can be on the border: the step's first border and the sides of every
    /// face cut since, ascending.
    border_candidates: Vec<u32>,
}

impl Remaining<'_> {
    fn vertex_faces(&self, v: u32) -> impl Iterator<Item = u32> + '_ {
        self.topology
            .vertex_faces(v as usize)
            .iter()
            .copied()
            .filter(|&f| self.alive[f as usize])
    }

    fn edge_faces(&self, e: u32) -> impl Iterator<Item = u32> + '_ {
        self.topology
            .edge_faces(e as usize)
            .iter()
            .copied()
            .filter(|&f| self.alive[f as usize])
    }

    fn boundary_loops(&self) -> Vec<Vec<u32>> {
        self.topology
            .boundary_loops_among(self.border_candidates.iter().copied(), |f| {
                self.alive[f as usize]
            })
    }
}

/// Returns the number of strips cut and which triangles to keep.
pub fn cut(work: &Work, options: &CleanupOptions) -> (usize, Vec<bool>) {
    let topology = work.topology();
    let mut alive = vec![true; work.triangles.len()];
    let mut alive_count = alive.len();
    let mut border_candidates: Vec<u32> = (0..topology.edges().len() as u32)
        .filter(|&e| topology.is_boundary_edge(e as usize))
        .collect();
    // A neck that could not be cut is asked again every round while others are cut. Its
    // answer depends only on the faces around the vertices its search read, so it is kept
    // until a face at one of them is cut.
    let mut failed: HashMap<(u32, u32, usize), Failure> = HashMap::new();
    let mut last_cut_at = vec![None::<usize>; work.positions.len()];
    let mut strips = 0;
    for round in 0..MAX_ROUNDS {
        border_candidates.sort_unstable();
        border_candidates.dedup();
        let remaining = Remaining {
            topology,
            alive: alive.clone(),
            border_candidates: std::mem::take(&mut border_candidates),
        };
        let loops = searched_loops(work, &remaining, options);
        let mut necks: Vec<Neck> = loops
            .iter()
            .enumerate()
            .flat_map(|(l, lp)| necks_of(work, l, lp, options))
            .collect();
        necks.sort_by(|a, b| b.ratio.total_cmp(&a.ratio));
        let max_faces = (options.strip_max_fraction * alive_count as f32) as usize;
        let mut touched: Vec<Vec<bool>> = loops.iter().map(|lp| vec![false; lp.len()]).collect();
        let mut cut_this_round = 0;
        for neck in necks {
            let lp = &loops[neck.loop_index];
            let n = lp.len();
            let span = (0..=neck.offset).map(|k| (neck.start + k) % n);
            if span.clone().any(|k| touched[neck.loop_index][k]) {
                continue;
            }
            let key = (
                lp[neck.start],
                lp[(neck.start + neck.offset) % n],
                neck.offset,
            );
            if failed
                .get(&key)
                .is_some_and(|failure| failure.still_holds(&last_cut_at))
            {
                continue;
            }
            let faces = match part_beyond(work, &remaining, lp, neck, max_faces) {
                Ok(faces) => faces,
                Err(read) => {
                    failed.insert(key, Failure { round, read });
                    continue;
                }
            };
            for k in span {
                touched[neck.loop_index][k] = true;
            }
            for f in faces {
                for v in work.triangles[f as usize] {
                    last_cut_at[v as usize] = Some(round);
                }
                alive[f as usize] = false;
                alive_count -= 1;
                border_candidates.extend(topology.face_edges(f as usize));
            }
            cut_this_round += 1;
        }
        border_candidates.extend(remaining.border_candidates);
        if cut_this_round == 0 {
            break;
        }
        strips += cut_this_round;
    }
    (strips, alive)
}

/// A neck found not to be a strip in round `round`, having read the faces around `read`.
struct Failure {
    round: usize,
    read: Vec<u32>,
}

impl Failure {
    /// Whether the answer still holds: no face around a vertex it read was cut in its round
    /// (it saw the mesh as the round started) or since.
    fn still_holds(&self, last_cut_at: &[Option<usize>]) -> bool {
        self.read
            .iter()
            .all(|&v| last_cut_at[v as usize].is_none_or(|r| r < self.round))
    }
}

/// The outer loop (longest border in space), or every loop when asked.
fn searched_loops(work: &Work, remaining: &Remaining, options: &CleanupOptions) -> Vec<Vec<u32>> {
    let mut loops = remaining.boundary_loops();
    if !options.strips_on_all_loops && loops.len() > 1 {
        let outer = (0..loops.len())
            .max_by(|&a, &b| loop_length(work, &loops[a]).total_cmp(&loop_length(work, &loops[b])))
            .expect("at least one loop");
        loops = vec![loops.swap_remove(outer)];
    }
    loops
}

pub(crate) fn loop_length(work: &Work, lp: &[u32]) -> f32 {
    let p = |k: usize| work.positions[lp[k % lp.len()] as usize];
    (0..lp.len()).map(|k| p(k).distance(p(k + 1))).sum()
}

/// For each loop vertex, the best partner within the search range, if it makes a neck.
fn necks_of(work: &Work, loop_index: usize, lp: &[u32], options: &CleanupOptions) -> Vec<Neck> {
    let n = lp.len();
    let range = ((options.strip_search_factor * (n as f32).sqrt()) as usize).min(n / 2);
    if range < options.strip_min_offset {
        return Vec::new();
    }
    let p = |k: usize| work.positions[lp[k % n] as usize];
    // Cumulative length along the loop, so the way between any two vertices is a subtraction.
    let mut along = vec![0.0f32; 2 * n + 1];
    for k in 0..2 * n {
        along[k + 1] = along[k] + p(k).distance(p(k + 1));
    }
    let mut necks = Vec::new();
    for start in 0..n {
        let best = (options.strip_min_offset..=range)
            .map(|offset| {
                let distance = p(start).distance(p(start + offset)).max(f32::MIN_POSITIVE);
                (offset, (along[start + offset] - along[start]) / distance)
            })
            .max_by(|a, b| a.1.total_cmp(&b.1));
        if let Some((offset, ratio)) = best {
            if ratio >= options.strip_min_ratio {
                necks.push(Neck {
                    loop_index,
                    start,
                    offset,
                    ratio,
                });
            }
        }
    }
    necks
}

/// The faces cut off by the shortest path across the neck, when they are a strip: fewer
/// than `max_faces`, separated from the rest by the path. Otherwise the vertices whose faces
/// the search read: the answer stays the same until one of those faces is cut.
fn part_beyond(
    work: &Work,
    remaining: &Remaining,
    lp: &[u32],
    neck: Neck,
    max_faces: usize,
) -> Result<Vec<u32>, Vec<u32>> {
    let n = lp.len();
    let from = lp[neck.start];
    let to = lp[(neck.start + neck.offset) % n];
    let (path, mut read) = shortest_path(work, remaining, from, to);
    let Some(path) = path else {
        return Err(read);
    };
    let barrier: HashSet<[u32; 2]> = path.windows(2).map(|w| edge_key(w[0], w[1])).collect();

    // Start from the faces on the loop between the two neck vertices.
    let span_edges: HashSet<[u32; 2]> = (0..neck.offset)
        .map(|k| edge_key(lp[(neck.start + k) % n], lp[(neck.start + k + 1) % n]))
        .collect();
    let mut seen: HashSet<u32> = HashSet::new();
    let mut stack: Vec<u32> = Vec::new();
    let span = lp_span(lp, neck);
    read.extend(&span);
    for &v in &span {
        for f in remaining.vertex_faces(v) {
            let t = work.triangles[f as usize];
            let on_span = (0..3).any(|s| {
                let key = edge_key(t[s], t[(s + 1) % 3]);
                span_edges.contains(&key) && !barrier.contains(&key)
            });
            if on_span && seen.insert(f) {
                stack.push(f);
            }
        }
    }
    // Flood over edges that are not on the path.
    while let Some(f) = stack.pop() {
        if seen.len() > max_faces {
            read.extend(seen.iter().flat_map(|&f| work.triangles[f as usize]));
            return Err(read);
        }
        for e in remaining.topology.face_edges(f as usize) {
            let [a, b] = remaining.topology.edges()[e as usize];
            if barrier.contains(&[a, b]) {
                continue;
            }
            for g in remaining.edge_faces(e) {
                if seen.insert(g) {
                    stack.push(g);
                }
            }
        }
    }
    if seen.is_empty() || seen.len() > max_faces {
        read.extend(seen.iter().flat_map(|&f| work.triangles[f as usize]));
        return Err(read);
    }
    Ok(seen.into_iter().collect())
}

fn lp_span(lp: &[u32], neck: Neck) -> Vec<u32> {
    (0..=neck.offset)
        .map(|k| lp[(neck.start + k) % lp.len()])
        .collect()
}

/// The shortest path over mesh edges, by length: A* with the straight-line distance to `to`
/// as its estimate (never more than the true remainder, so the path is a shortest one). A
/// neck is a few edges long, so the search stays local; most candidate necks are notches in
/// the border, though, whose only path runs around the notch, and plain Dijkstra explored
/// the whole disc of that radius. It is bounded all the same, at the vertices a strip could
/// hold.
/// Also returns the vertices it settled, whose faces it read.
fn shortest_path(
    work: &Work,
    remaining: &Remaining,
    from: u32,
    to: u32,
) -> (Option<Vec<u32>>, Vec<u32>) {
    const MAX_SETTLED: usize = 200_000;
    let p = |v: u32| work.positions[v as usize];
    let mut distance: HashMap<u32, f32> = HashMap::from([(from, 0.0)]);
    let mut previous: HashMap<u32, u32> = HashMap::new();
    let estimate = |v: u32| p(v).distance(p(to));
    let mut heap = BinaryHeap::from([(Reverse(Ordered(estimate(from))), from)]);
    let mut settled = Vec::new();
    while let Some((Reverse(Ordered(priority)), v)) = heap.pop() {
        let d = distance[&v];
        if v == to {
            let mut path = vec![to];
            while let Some(&u) = previous.get(path.last().expect("non-empty")) {
                path.push(u);
            }
            return (Some(path), settled);
        }
        if priority > d + estimate(v) {
            continue; // a stale entry: v was reached more cheaply since
        }
        if settled.len() == MAX_SETTLED {
            return (None, settled);
        }
        settled.push(v);
        for f in remaining.vertex_faces(v) {
            for w in work.triangles[f as usize] {
                if w == v {
                    continue;
                }
                let dw = d + p(v).distance(p(w));
                if distance.get(&w).is_none_or(|&old| dw < old) {
                    distance.insert(w, dw);
                    previous.insert(w, v);
                    heap.push((Reverse(Ordered(dw + estimate(w))), w));
                }
            }
        }
    }
    (None, settled)
}

/// A total order on distances for the heap (they are never NaN: positions are finite).
#[derive(Clone, Copy, PartialEq)]
struct Ordered(f32);

impl Eq for Ordered {}

impl PartialOrd for Ordered {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Ordered {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.0.total_cmp(&other.0)
    }
}
