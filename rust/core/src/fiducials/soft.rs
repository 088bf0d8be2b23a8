//! Soft extremes: a fiducial as the weighted mean of its candidates, not the one best vertex.
//!
//! "The most anterior point", "the most concave point" picked as one vertex is a hard choice:
//! where two vertices a few millimetres apart score nearly alike (the nasion's flat-bottomed
//! profile, the lateral end of the lip fissure), rounding the input anew flips the choice and
//! the fiducial jumps by their distance. Here every candidate gets the weight
//! `area * exp(log_weight)`, where the rule's score, divided by a softness in the score's own
//! template-space units, makes up `log_weight` (with the logarithms of its smooth gates: the
//! taper of the search sphere, of the midline band, of "is convex" or "is among the most
//! concave"). The weighted mean of the candidates' positions, put back on the surface, moves
//! continuously with the scores: a near tie gives a point between the two, not one of them.
//! Vertex areas make it the same on a fine and a coarse tessellation of the same surface.

use glam::Vec3;

use super::AlignedScan;

/// A candidate vertex and the logarithm of its weight (before its area).
pub type Weighted = (u32, f32);

/// The weighted mean of the candidates, on the surface, and the vertex closest to it. None
/// when no candidate has any weight.
pub fn soft_extreme(scan: &AlignedScan, candidates: &[Weighted]) -> Option<(u32, Vec3)> {
    let top = candidates
        .iter()
        .map(|&(_, l)| l)
        .filter(|l| l.is_finite())
        .fold(f32::NEG_INFINITY, f32::max);
    if !top.is_finite() {
        return None;
    }
    let positions = scan.surface.positions();
    let (mut sum, mut total) = (glam::DVec3::ZERO, 0.0f64);
    for &(v, l) in candidates {
        if !l.is_finite() {
            continue;
        }
        let w = f64::from(vertex_area(scan, v)) * f64::from(l - top).exp();
        sum += w * positions[v as usize].as_dvec3();
        total += w;
    }
    // total is positive unless every weight underflowed (or an area is not a number).
    if total.is_nan() || total <= 0.0 {
        return None;
    }
    let mean = (sum / total).as_vec3();
    let on_surface = scan.surface.closest_point(mean).position;
    Some((scan.surface.closest_vertex(on_surface), on_surface))
}

/// A third of the area of the triangles around `v`: the surface it stands for.
fn vertex_area(scan: &AlignedScan, v: u32) -> f32 {
    let positions = scan.surface.positions();
    let topology = scan.surface.topology();
    topology
        .vertex_faces(v as usize)
        .iter()
        .map(|&t| {
            let [a, b, c] = topology.triangles()[t as usize].map(|i| positions[i as usize]);
            (b - a).cross(c - a).length() / 6.0
        })
        .sum()
}

/// Logarithm of a weight that is 1 up to `(1 - fade) * limit` and falls smoothly to 0 at
/// `limit`: a search region's edge without a cliff.
pub fn ln_taper(distance: f32, limit: f32, fade: f32) -> f32 {
    let t = ((limit - distance) / (fade * limit)).clamp(0.0, 1.0);
    (t * t * (3.0 - 2.0 * t)).ln()
}

/// Logarithm of the logistic function, `ln(1 / (1 + exp(-x)))`, without overflow: a smooth
/// "x > 0" gate.
pub fn ln_sigmoid(x: f32) -> f32 {
    if x >= 0.0 {
        -(-x).exp().ln_1p()
    } else {
        x - x.exp().ln_1p()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn taper_and_gate_are_smooth_logarithms() {
        assert_eq!(ln_taper(0.5, 1.0, 0.25), 0.0);
        assert!(ln_taper(0.9, 1.0, 0.25) < 0.0 && ln_taper(0.9, 1.0, 0.25) > -2.0);
        assert_eq!(ln_taper(1.0, 1.0, 0.25), f32::NEG_INFINITY);
        assert!((ln_sigmoid(0.0) - 0.5f32.ln()).abs() < 1e-6);
        assert!(ln_sigmoid(50.0).abs() < 1e-6);
        assert!((ln_sigmoid(-50.0) + 50.0).abs() < 1e-4);
    }
}
