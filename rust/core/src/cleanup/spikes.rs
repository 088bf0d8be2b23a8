//! Step 9: spike triangles near the border. Scanners see the surface at a grazing angle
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
//!
//! A spike also stands out of the surface, which the angle alone does not ask. With
//! `spike_min_height` above 0 (off by default), a triangle is removed only when its corners
//! also spread along the inner ring's normal by more than that many of the ring's mean edge
//! lengths. A spike vertex is thrown several edge lengths out, and every triangle around it
//! stands that high; a triangle of true surface that the scanner's noise tilts at a grazing
//! border stands less than its own extent. On 12 of the accuracy benchmark's synthetic scans
//! (0.15 mm noise at 1.2 mm spacing, 20 spike vertices each, 1.2 million triangles in all):
//!
//! | test | triangles removed as spikes | spike vertices left | holes filled (folded) | all steps removed |
//! |---|---|---|---|---|
//! | angle alone (the seed, the default) | 24,756 | 57 of 240 | 1,916 (217) | 6.6% |
//! | angle and a height of 1 | 1,364 | 24 of 240 | 330 (46) | 4.1% |
//!
//! The angle alone takes about 17 times the spikes' own triangles and leaves the border so
//! ragged that the later steps cut most of those holes. The height is not the default
//! because the estimates downstream do worse on what it keeps (bench/accuracy, full run:
//! synthetic headline 3.27 -> 3.36%, james 3.92 -> 5.21%): on one synthetic scan the midline
//! profile names the lower lip at the chin (its mouth corners 25-34% off), and james's
//! alignment settles 5 degrees from its pose on the default cleanup, its fiducials with it.
//! James's pose is not steady under such changes: with the medoid voted by area (below) the
//! cleanup differs by one triangle, the pose is 8 degrees from this one, 3 from the default's,
//! and james is at 3.86%; the relative RMS is 0.037 in all three.

use std::collections::VecDeque;

use glam::Vec3;
use rayon::prelude::*;

use super::CleanupOptions;
use super::work::Work;

/// Passes of the test at most, each from the border the last one left (see [`find`]).
const MAX_PASSES: usize = 3;

/// Returns the number of spike triangles and which triangles to keep.
///
/// With the spike's height, the test runs again from the border it leaves, until a pass
/// finds nothing: a spike's triangles on the inner rings are judged against rings that hold
/// its other triangles, whose normals can outvote the surface's, and a pass that removes the
/// spike's outer triangles leaves the vertex on the new border with the inner ones still
/// attached. On 12 synthetic scans of the accuracy benchmark (240 spike vertices) one pass
/// left 70 of the spikes, three passes 24. With the angle alone, as the seed has it, one
/// pass: another would eat further into the noisy border the first one leaves.
pub fn find(work: &Work, options: &CleanupOptions) -> (usize, Vec<bool>) {
    let mut keep = vec![true; work.triangles.len()];
    if options.spike_rings == 0 {
        return (0, keep);
    }
    let test = Test::of(options);
    let passes = if test.min_height > 0.0 { MAX_PASSES } else { 1 };
    let mut found = 0;
    for _ in 0..passes {
        let ring = rings_from_border(work, &keep, options.spike_rings);
        let spikes = one_pass(work, &test, options.spike_rings, &ring, &mut keep);
        found += spikes;
        if spikes == 0 {
            break;
        }
    }
    (found, keep)
}

/// The ring of every kept triangle (`u32::MAX` past `rings` + 2 and for removed ones):
/// ring 0 touches a vertex of the kept triangles' border.
fn rings_from_border(work: &Work, keep: &[bool], rings: usize) -> Vec<u32> {
    let topology = work.topology();
    let kept_faces = |v: u32| {
        topology
            .vertex_faces(v as usize)
            .iter()
            .filter(|&&f| keep[f as usize])
    };
    // Vertex distance (in edges) from the border, up to `rings` + 1 (the extrapolation
    // looks two rings further in).
    let mut depth = vec![u32::MAX; work.positions.len()];
    let mut queue = VecDeque::new();
    for e in 0..topology.edges().len() {
        let kept = topology
            .edge_faces(e)
            .iter()
            .filter(|&&f| keep[f as usize])
            .count();
        if kept == 1 {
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
        for &f in kept_faces(v) {
            for w in work.triangles[f as usize] {
                if depth[w as usize] == u32::MAX {
                    depth[w as usize] = depth[v as usize] + 1;
                    queue.push_back(w);
                }
            }
        }
    }
    (0..work.triangles.len())
        .map(|t| match keep[t] {
            true => work.triangles[t].iter().map(|&v| depth[v as usize]).min(),
            false => None,
        })
        .map(|r| r.unwrap_or(u32::MAX))
        .collect()
}

/// What makes a triangle a spike.
struct Test {
    /// Cosine of the largest angle off the predicted normal.
    cos_max: f32,
    /// The least height, in mean edge lengths of the ring inside (0: the angle alone).
    min_height: f32,
}

impl Test {
    fn of(options: &CleanupOptions) -> Self {
        Self {
            cos_max: options.spike_max_angle_degrees.to_radians().cos(),
            min_height: options.spike_min_height,
        }
    }

    /// Whether the robust normals' medoid is voted by area (see [`robust_normal`]): with the
    /// angle alone, as the seed has it.
    fn votes_by_area(&self) -> bool {
        self.min_height == 0.0
    }

    /// Whether triangle `t` stands out of the surface `prediction` says it continues. With the
    /// angle alone, as the seed has it, every triangle does (one without area too).
    fn stands_out(&self, work: &Work, t: usize, prediction: &Prediction) -> bool {
        self.min_height == 0.0
            || height_along(work, t, prediction.surface_normal)
                > self.min_height * prediction.spacing
    }
}

/// One pass of the test over rings `rings - 1` down to 0; marks the spikes it finds in `keep`
/// and returns how many.
fn one_pass(work: &Work, test: &Test, rings: usize, ring: &[u32], keep: &mut [bool]) -> usize {
    let topology = work.topology();
    let mut found = 0;
    for r in (0..rings as u32).rev() {
        let members: Vec<usize> = (0..ring.len()).filter(|&t| ring[t] == r).collect();
        // A ring's triangles are judged against the rings inside it only, so side by side.
        let spikes: Vec<usize> = members
            .into_par_iter()
            .filter(|&t| {
                predict(work, topology, ring, keep, t, test).is_some_and(|p| {
                    work.unit_normal(t).dot(p.normal) < test.cos_max && test.stands_out(work, t, &p)
                })
            })
            .collect();
        found += spikes.len();
        for t in spikes {
            keep[t] = false;
        }
    }
    found
}

/// How far triangle `t`'s corners spread along the unit `direction`: how high it stands
/// out of a surface with that normal.
fn height_along(work: &Work, t: usize, direction: Vec3) -> f32 {
    let [a, b, c] = work.points(t).map(|p| p.dot(direction));
    a.max(b).max(c) - a.min(b).min(c)
}

/// What the rings inside a triangle say of the surface it should continue.
struct Prediction {
    /// The normal extrapolated for the triangle.
    normal: Vec3,
    /// The normal of the ring next to it, unextrapolated: the surface it would stand out of.
    /// The extrapolation doubles the rings' noise, which would tilt a height measured along
    /// it.
    surface_normal: Vec3,
    /// The mean edge length of that ring's triangles (those the normal is the mean of): the
    /// scale a spike's height is measured in, local because a scan is finer on the face than
    /// on the back of the head. 0 with the angle alone, which does not read it.
    spacing: f32,
}

/// What rings r + 1 and r + 2 predict for triangle `t` of ring r (`None` when nothing can
/// be said, and then nothing is removed). With no kept neighbour inside it (a corner of the
/// border, or all of them spikes), a triangle is compared with its kept neighbours of any
/// ring, without extrapolation.
fn predict(
    work: &Work,
    topology: &crate::topology::Topology,
    ring: &[u32],
    keep: &[bool],
    t: usize,
    test: &Test,
) -> Option<Prediction> {
    let r = ring[t];
    let next = neighbours(work, topology, &[t], |g| keep[g] && ring[g] > r);
    let unextrapolated = |faces: &[usize]| {
        let (normal, spacing) = robust_normal(work, faces, test);
        (normal != Vec3::ZERO).then_some(Prediction {
            normal,
            surface_normal: normal,
            spacing,
        })
    };
    if next.is_empty() {
        let any = neighbours(work, topology, &[t], |g| keep[g] && g != t);
        return unextrapolated(&any);
    }
    let inner = unextrapolated(&next)?;
    let after = neighbours(work, topology, &next, |g| keep[g] && ring[g] > r + 1);
    let (n2, _) = robust_normal(work, &after, test);
    if n2 == Vec3::ZERO {
        return Some(inner);
    }
    let n1 = inner.normal;
    Some(Prediction {
        normal: (2.0 * n1 - n2).normalize_or(n1),
        ..inner
    })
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
/// of their normals (the one that agrees best with the others), then the area-weighted mean
/// of those within the threshold of it. Also returns the mean edge length of those (a
/// spike's own long edges left out).
///
/// With the angle alone the medoid's votes are by area. With the height they are one per
/// triangle: a spike's triangles are long, and by area its neighbours' normal was the spike's
/// often enough that 76 of the 240 spike vertices of 12 synthetic scans stayed, against 24
/// (the angle alone leaves 57 with area votes, 60 with one each).
fn robust_normal(work: &Work, faces: &[usize], test: &Test) -> (Vec3, f32) {
    let normals: Vec<(Vec3, f32, usize)> = faces
        .iter()
        .map(|&g| (work.unit_normal(g), work.area(g), g))
        .filter(|(n, _, _)| *n != Vec3::ZERO)
        .collect();
    let agreement = |n: Vec3| {
        normals
            .iter()
            .map(|&(m, a, _)| if test.votes_by_area() { a } else { 1.0 } * n.dot(m).max(0.0))
            .sum::<f32>()
    };
    // The medoid search is quadratic in the face count; past LINEAR_LIMIT faces (a vertex
    // with thousands of faces made the step cubic: a fan of 4000 triangles took minutes)
    // only an evenly spread sample of LINEAR_LIMIT normals are candidates, each still scored
    // against all of them.
    let stride = normals.len().div_ceil(LINEAR_LIMIT).max(1);
    let candidates = normals.iter().step_by(stride);
    let Some(&(medoid, _, _)) = candidates.max_by(|a, b| agreement(a.0).total_cmp(&agreement(b.0)))
    else {
        return (Vec3::ZERO, 0.0);
    };
    let agreeing: Vec<&(Vec3, f32, usize)> = normals
        .iter()
        .filter(|(n, _, _)| n.dot(medoid) >= test.cos_max)
        .collect();
    let normal = agreeing
        .iter()
        .map(|&&(n, a, _)| n * a)
        .sum::<Vec3>()
        .normalize_or_zero();
    // The spacing only scales the height test; the angle alone does not read it.
    if test.min_height == 0.0 {
        return (normal, 0.0);
    }
    let edges: f32 = agreeing
        .iter()
        .map(|&&(_, _, g)| {
            let [a, b, c] = work.points(g);
            a.distance(b) + b.distance(c) + c.distance(a)
        })
        .sum();
    (normal, edges / (3 * agreeing.len()).max(1) as f32)
}
