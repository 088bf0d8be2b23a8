//! Step 7: spike triangles near the border. Scanners see the surface at a grazing angle
//! there and throw vertices out of it; their triangles stand up from the surface.
//!
//! Rings of triangles are counted from the border inwards (ring 0 touches a boundary
//! vertex). Working from the innermost checked ring outwards, each triangle's normal is
//! compared with the normal extrapolated from the two rings inside it: if the next ring's
//! normal is n1 and the one after n2, the surface turns by n1 - n2 per ring, so the
//! prediction is n1 + (n1 - n2). A rim that curves steadily (eyelids, lips turning into the
//! mouth) is followed; a spike, which turns at once, is not. A triangle more than the
//! threshold (30 degrees, seed) off the prediction is removed. Ring normals are robust means
//! over the triangle's neighbours in that ring, which have been checked themselves.

use std::collections::VecDeque;

use glam::Vec3;
use rayon::prelude::*;

use super::CleanupOptions;
use super::work::Work;

/// Returns the number of spike triangles and which triangles to keep.
pub fn find(work: &Work, options: &CleanupOptions) -> (usize, Vec<bool>) {
    let rings = options.spike_rings;
    let mut keep = vec![true; work.triangles.len()];
    if rings == 0 {
        return (0, keep);
    }
    let topology = work.topology();
    // Vertex distance (in edges) from the border, up to `rings` + 1 (the extrapolation
    // looks two rings further in).
    let mut depth = vec![u32::MAX; work.positions.len()];
    let mut queue = VecDeque::new();
    for e in 0..topology.edges().len() {
        if topology.is_boundary_edge(e) {
            for v in topology.edges()[e] {
                if depth[v as usize] != 0 {
                    depth[v as usize] = 0;
                    queue.push_back(v);
                }
            }
        }
    }
    while let Some(v) = queue.pop_front() {
        if depth[v as usize] as usize > rings {
            continue;
        }
        for &f in topology.vertex_faces(v as usize) {
            for w in work.triangles[f as usize] {
                if depth[w as usize] == u32::MAX {
                    depth[w as usize] = depth[v as usize] + 1;
                    queue.push_back(w);
                }
            }
        }
    }
    let ring_of = |t: usize| {
        work.triangles[t]
            .iter()
            .map(|&v| depth[v as usize])
            .min()
            .unwrap_or(u32::MAX)
    };
    let ring: Vec<u32> = (0..work.triangles.len()).map(ring_of).collect();
    let cos_max = options.spike_max_angle_degrees.to_radians().cos();

    let mut found = 0;
    for r in (0..rings as u32).rev() {
        let members: Vec<usize> = (0..ring.len()).filter(|&t| ring[t] == r).collect();
        // A ring's triangles are judged against the rings inside it only, so side by side.
        let spikes: Vec<usize> = members
            .into_par_iter()
            .filter(|&t| {
                let predicted = predicted_normal(work, topology, &ring, &keep, t, cos_max);
                predicted != Vec3::ZERO && work.unit_normal(t).dot(predicted) < cos_max
            })
            .collect();
        found += spikes.len();
        for t in spikes {
            keep[t] = false;
        }
    }
    (found, keep)
}

/// The normal rings r + 1 and r + 2 predict for triangle `t` of ring r (zero when nothing
/// can be said, and then nothing is removed). With no kept neighbour inside it (a corner of
/// the border, or all of them spikes), a triangle is compared with its kept neighbours of
/// any ring, without extrapolation.
fn predicted_normal(
    work: &Work,
    topology: &crate::topology::Topology,
    ring: &[u32],
    keep: &[bool],
    t: usize,
    cos_max: f32,
) -> Vec3 {
    let r = ring[t];
    let next = neighbours(work, topology, &[t], |g| keep[g] && ring[g] > r);
    if next.is_empty() {
        let any = neighbours(work, topology, &[t], |g| keep[g] && g != t);
        return robust_normal(work, &any, cos_max);
    }
    let n1 = robust_normal(work, &next, cos_max);
    let after = neighbours(work, topology, &next, |g| keep[g] && ring[g] > r + 1);
    let n2 = robust_normal(work, &after, cos_max);
    if n2 == Vec3::ZERO {
        n1
    } else {
        (2.0 * n1 - n2).normalize_or(n1)
    }
}

/// Triangles sharing a vertex with any of `faces` that pass `accept`.
fn neighbours(
    work: &Work,
    topology: &crate::topology::Topology,
    faces: &[usize],
    accept: impl Fn(usize) -> bool,
) -> Vec<usize> {
    let mut found: Vec<usize> = Vec::new();
    // A scan's vertices have a handful of faces and a scan is fastest without hashing; a
    // vertex with thousands (a fan-filled cap) made the linear membership test quadratic.
    let mut seen: Option<std::collections::HashSet<usize>> = None;
    for &f in faces {
        for v in work.triangles[f] {
            for &g in topology.vertex_faces(v as usize) {
                let g = g as usize;
                if !accept(g) {
                    continue;
                }
                let new = match &mut seen {
                    Some(seen) => seen.insert(g),
                    None if found.len() < LINEAR_LIMIT => !found.contains(&g),
                    None => {
                        let mut set: std::collections::HashSet<usize> =
                            found.iter().copied().collect();
                        let new = set.insert(g);
                        seen = Some(set);
                        new
                    }
                };
                if new {
                    found.push(g);
                }
            }
        }
    }
    found
}

/// Up to this many faces, membership is a linear scan and every normal is a medoid candidate.
const LINEAR_LIMIT: usize = 64;

/// Neighbours of a spike are often spikes too, so their normal is taken robustly: the medoid
/// of their normals (the one that agrees best with the others, by area), then the
/// area-weighted mean of those within the threshold of it.
fn robust_normal(work: &Work, faces: &[usize], cos_max: f32) -> Vec3 {
    let normals: Vec<(Vec3, f32)> = faces
        .iter()
        .map(|&g| (work.unit_normal(g), work.area(g)))
        .filter(|(n, _)| *n != Vec3::ZERO)
        .collect();
    let agreement = |n: Vec3| {
        normals
            .iter()
            .map(|&(m, a)| a * n.dot(m).max(0.0))
            .sum::<f32>()
    };
    // The medoid search is quadratic in the face count; past LINEAR_LIMIT faces (a vertex
    // with thousands of faces made the step cubic: a fan of 4000 triangles took minutes)
    // only an evenly spread sample of LINEAR_LIMIT normals are candidates, each still scored
    // against all of them.
    let stride = normals.len().div_ceil(LINEAR_LIMIT).max(1);
    let candidates = normals.iter().step_by(stride);
    let Some(&(medoid, _)) = candidates.max_by(|a, b| agreement(a.0).total_cmp(&agreement(b.0)))
    else {
        return Vec3::ZERO;
    };
    normals
        .iter()
        .filter(|(n, _)| n.dot(medoid) >= cos_max)
        .map(|&(n, a)| n * a)
        .sum::<Vec3>()
        .normalize_or_zero()
}
