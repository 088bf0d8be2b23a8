//! Sub-vertex refinement of the nose tip: the point between vertices where its score peaks
//! (the other fiducials are soft extremes, between vertices already).
//!
//! A rule that picks the best vertex so on a scan with 5 mm between vertices a fiducial can be
//! 2.5 mm from where the surface says it is. Around the picked vertex the score (how far along
//! a direction, or how concave) is fitted over the 2-ring by a quadratic in the tangent plane,
//! s(x, y) = a + b x + c y + d x^2 + e x y + f y^2, and the fit's maximum is taken when it is a
//! true maximum within the ring; the point is then put back on the surface.

use faer::Mat;
use faer::prelude::*;
use glam::{DVec2, Vec3};

use super::AlignedScan;
use crate::curvature::two_ring;

/// Where the score `score(vertex)` peaks near `vertex`, on the surface; the vertex itself when
/// the fit has no maximum within the 2-ring.
pub fn refine(scan: &AlignedScan, vertex: u32, score: impl Fn(u32) -> f32) -> Vec3 {
    let positions = scan.surface.positions();
    let centre = positions[vertex as usize];
    let ring = two_ring(scan.surface.topology(), vertex);
    let Some((u, v)) = tangent_frame(scan, vertex) else {
        return centre;
    };
    let samples: Vec<(DVec2, f64)> = std::iter::once(vertex)
        .chain(ring.iter().copied())
        .map(|w| {
            let d = positions[w as usize] - centre;
            (
                DVec2::new(d.dot(u) as f64, d.dot(v) as f64),
                f64::from(score(w)),
            )
        })
        .collect();
    let reach = samples.iter().map(|(p, _)| p.length()).fold(0.0, f64::max);
    match quadratic_peak(&samples) {
        Some(peak) if peak.length() < 0.75 * reach => {
            let moved = centre + u * peak.x as f32 + v * peak.y as f32;
            scan.surface.closest_point(moved).position
        }
        _ => centre,
    }
}

/// Two unit vectors spanning the tangent plane at `vertex` (from its area-weighted normal).
fn tangent_frame(scan: &AlignedScan, vertex: u32) -> Option<(Vec3, Vec3)> {
    let positions = scan.surface.positions();
    let topology = scan.surface.topology();
    let normal = topology
        .vertex_faces(vertex as usize)
        .iter()
        .map(|&t| {
            let [a, b, c] = topology.triangles()[t as usize].map(|i| positions[i as usize]);
            (b - a).cross(c - a)
        })
        .sum::<Vec3>()
        .try_normalize()?;
    let u = normal.any_orthonormal_vector();
    Some((u, normal.cross(u)))
}

/// The maximum of the least-squares quadratic through `samples` ((x, y), value), when the fit
/// is determined and curves down in every direction.
fn quadratic_peak(samples: &[(DVec2, f64)]) -> Option<DVec2> {
    if samples.len() < 6 {
        return None;
    }
    let row = |p: DVec2| [1.0, p.x, p.y, p.x * p.x, p.x * p.y, p.y * p.y];
    let design = Mat::<f64>::from_fn(samples.len(), 6, |i, j| row(samples[i].0)[j]);
    let values = Mat::<f64>::from_fn(samples.len(), 1, |i, _| samples[i].1);
    let normal = design.transpose() * &design;
    let rhs = design.transpose() * &values;
    let k = normal.full_piv_lu().solve(&rhs);
    let (b, c, d, e, f) = (k[(1, 0)], k[(2, 0)], k[(3, 0)], k[(4, 0)], k[(5, 0)]);
    // Stationary point of the fit: [2d e; e 2f] p = -[b; c]; a maximum when that Hessian is
    // negative definite.
    let determinant = 4.0 * d * f - e * e;
    if !(d < 0.0 && determinant > 0.0) {
        return None;
    }
    let peak = DVec2::new(
        -(2.0 * f * b - e * c) / determinant,
        -(2.0 * d * c - e * b) / determinant,
    );
    peak.is_finite().then_some(peak)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_peak_of_an_exact_quadratic_is_found() {
        let top = DVec2::new(0.3, -0.2);
        let samples: Vec<(DVec2, f64)> = (0..25)
            .map(|i| {
                let p = DVec2::new((i % 5) as f64 - 2.0, (i / 5) as f64 - 2.0);
                (
                    p,
                    5.0 - (p - top).length_squared() - 0.3 * (p.x - top.x) * (p.y - top.y),
                )
            })
            .collect();
        let peak = quadratic_peak(&samples).unwrap();
        assert!(peak.distance(top) < 1e-9, "{peak}");
    }

    #[test]
    fn saddles_valleys_and_too_few_samples_have_no_peak() {
        let grid = |f: &dyn Fn(DVec2) -> f64| -> Vec<(DVec2, f64)> {
            (0..25)
                .map(|i| {
                    let p = DVec2::new((i % 5) as f64 - 2.0, (i / 5) as f64 - 2.0);
                    (p, f(p))
                })
                .collect()
        };
        assert!(quadratic_peak(&grid(&|p| p.x * p.x - p.y * p.y)).is_none());
        assert!(quadratic_peak(&grid(&|p| p.length_squared())).is_none());
        assert!(quadratic_peak(&grid(&|p| -p.length_squared())[..5]).is_none());
    }
}
