//! Step 7: vertices where two or more fans of triangles meet only at a point: bowties, and
//! the "pyramids" a tuft of hair makes over the skin.
//!
//! The fan with the larger area is the surface; the others lose their triangles at the
//! vertex. When two fans have comparable areas, area alone cannot tell skin from hair: a
//! pyramid of hair can have as much area as the skin under it, but it stands up from the
//! surface, so the polygon its rim spans (its "outer polygon") is small. Then the fan whose
//! outer polygon has the smaller area goes.

use rayon::prelude::*;

use glam::Vec3;

use super::CleanupOptions;
use super::work::Work;
use crate::topology::DisjointSets;

const MAX_ROUNDS: usize = 8;

/// Returns the number of non-manifold vertices found, which triangles to keep, and the
/// vertices still non-manifold when the rounds ran out.
///
/// With `among` (sorted, each once) only those vertices are looked at: removing triangles
/// can pinch a new bowtie only at one of their vertices, so after a step that removed a few,
/// those are the only candidates and the whole mesh need not be walked.
pub fn resolve(
    work: &Work,
    options: &CleanupOptions,
    among: Option<&[u32]>,
) -> (usize, Vec<bool>, Vec<u32>) {
    let mut alive = vec![true; work.triangles.len()];
    let mut found = 0;
    // Only the first round needs the whole mesh's topology: removing fans can pinch a new
    // bowtie only at a vertex of a removed triangle, so later rounds look at those alone.
    let topology = work.topology();
    let mut vertices = match among {
        None => topology.non_manifold_vertices(),
        Some(among) => among
            .par_iter()
            .copied()
            .filter(|&v| topology.fan_count(v) > 1)
            .collect(),
    };
    for _ in 0..MAX_ROUNDS {
        if vertices.is_empty() {
            break;
        }
        found += vertices.len();
        let alive_faces = |v: u32, alive: &[bool]| -> Vec<u32> {
            topology
                .vertex_faces(v as usize)
                .iter()
                .copied()
                .filter(|&f| alive[f as usize])
                .collect()
        };
        let losers: Vec<u32> = vertices
            .par_iter()
            .flat_map_iter(|&v| {
                losing_faces(
                    work,
                    v,
                    &alive_faces(v, &alive),
                    options.comparable_fan_area_ratio,
                )
            })
            .collect();
        let mut touched: Vec<u32> = Vec::new();
        for t in losers {
            if alive[t as usize] {
                alive[t as usize] = false;
                touched.extend(work.triangles[t as usize]);
            }
        }
        touched.sort_unstable();
        touched.dedup();
        vertices = touched
            .into_par_iter()
            .filter(|&v| fans_at(work, v, &alive_faces(v, &alive)).len() > 1)
            .collect();
    }
    (found, alive, vertices)
}

/// One edge-connected fan of triangles around a vertex.
struct Fan {
    faces: Vec<u32>,
    area: f32,
    /// Area of the polygon the fan's rim spans: half the length of the summed vector areas,
    /// which is the rim's own vector area, so no rim ordering is needed.
    outer_area: f32,
}

/// Working triangles of every fan at `v` but the one that stays.
fn losing_faces(work: &Work, v: u32, faces: &[u32], comparable: f32) -> Vec<u32> {
    let mut fans = fans_at(work, v, faces);
    if fans.len() < 2 {
        return Vec::new();
    }
    fans.sort_by(|a, b| b.area.total_cmp(&a.area));
    let winner =
        if fans[1].area >= comparable * fans[0].area && fans[1].outer_area > fans[0].outer_area {
            1
        } else {
            0
        };
    fans.iter()
        .enumerate()
        .filter(|&(i, _)| i != winner)
        .flat_map(|(_, fan)| fan.faces.iter().copied())
        .collect()
}

/// Groups the triangles at `v` into fans: two triangles are in one fan when they share an
/// edge at `v`, that is, a second vertex.
fn fans_at(work: &Work, v: u32, faces: &[u32]) -> Vec<Fan> {
    let n = faces.len();
    let others: Vec<[u32; 2]> = faces
        .iter()
        .map(|&t| {
            let tri = work.triangles[t as usize];
            let k = tri
                .iter()
                .position(|&w| w == v)
                .expect("vertex on its face");
            [tri[(k + 1) % 3], tri[(k + 2) % 3]]
        })
        .collect();
    // Triangles that share a second vertex are in one fan: sort the (vertex, triangle) pairs
    // so each vertex's triangles sit together, and join them. (A label sweep repeated until
    // stable was quadratic per sweep, with up to one sweep per triangle: cubic in the vertex's
    // face count.)
    let mut by_vertex: Vec<(u32, usize)> = others
        .iter()
        .enumerate()
        .flat_map(|(i, o)| o.map(|w| (w, i)))
        .collect();
    by_vertex.sort_unstable();
    let mut sets = DisjointSets::new(n);
    for pair in by_vertex.windows(2) {
        if pair[0].0 == pair[1].0 {
            sets.union(pair[0].1, pair[1].1);
        }
    }
    // Fans in the order of their first triangle.
    let mut fans: Vec<Fan> = Vec::new();
    let mut fan_of_label = vec![usize::MAX; n];
    for (i, &t) in faces.iter().enumerate() {
        let label = sets.find(i);
        if fan_of_label[label] == usize::MAX {
            fan_of_label[label] = fans.len();
            fans.push(Fan {
                faces: Vec::new(),
                area: 0.0,
                outer_area: 0.0,
            });
        }
        let fan = &mut fans[fan_of_label[label]];
        fan.faces.push(t);
        fan.area += work.area(t as usize);
    }
    for fan in &mut fans {
        let sum: Vec3 = fan
            .faces
            .iter()
            .map(|&t| work.area_normal(t as usize))
            .sum();
        fan.outer_area = 0.5 * sum.length();
    }
    fans
}
