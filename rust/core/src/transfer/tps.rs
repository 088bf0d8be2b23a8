//! Thin-plate spline warp in 3-D (Bookstein 1989, with the 3-D kernel U(r) = r): the smoothest
//! map (least bending energy) that carries each source point exactly onto its target, made of
//! an affine part and one radial term per point.

use faer::Mat;
use faer::linalg::solvers::PartialPivLu;
use faer::prelude::*;
use glam::{DVec3, Vec3};

/// A fitted warp; apply it with [`Warp::apply`].
#[derive(Clone, Debug)]
pub struct Warp {
    sources: Vec<DVec3>,
    /// Radial coefficient per source point.
    radial: Vec<DVec3>,
    /// Affine part: `constant + x * linear[0] + y * linear[1] + z * linear[2]`.
    constant: DVec3,
    linear: [DVec3; 3],
}

#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum WarpError {
    #[error("a thin-plate warp needs at least 4 point pairs, got {0}")]
    TooFewPoints(usize),
    #[error("the warp's points lie in a plane or coincide, so they do not fix a 3-D map")]
    Degenerate,
}

impl Warp {
    /// The warp carrying `sources[i]` onto `targets[i]`. `smoothing` (>= 0, in the squared
    /// units of the points' distances) trades exactness for smoothness: 0 interpolates.
    pub fn fit(sources: &[Vec3], targets: &[Vec3], smoothing: f64) -> Result<Self, WarpError> {
        WarpSystem::new(sources, &vec![smoothing; sources.len()])?.solve(targets)
    }

    pub fn apply(&self, p: Vec3) -> Vec3 {
        self.apply_f64(p.as_dvec3()).as_vec3()
    }

    fn apply_f64(&self, p: DVec3) -> DVec3 {
        let affine =
            self.constant + self.linear[0] * p.x + self.linear[1] * p.y + self.linear[2] * p.z;
        self.sources
            .iter()
            .zip(&self.radial)
            .fold(affine, |sum, (s, w)| sum + *w * kernel(p.distance(*s)))
    }
}

/// The linear system of a warp from fixed source points, factored once, so that warps to
/// many sets of targets cost one solve each.
pub struct WarpSystem {
    sources: Vec<DVec3>,
    smoothing: Vec<f64>,
    lu: PartialPivLu<f64>,
}

impl WarpSystem {
    /// `smoothing[i]` (>= 0, in the squared units of the points' distances) trades pair i's
    /// exactness for smoothness: 0 interpolates it, and a pair with more smoothing pulls the
    /// warp less.
    pub fn new(sources: &[Vec3], smoothing: &[f64]) -> Result<Self, WarpError> {
        let n = sources.len();
        if n < 4 || smoothing.len() != n {
            return Err(WarpError::TooFewPoints(n.min(smoothing.len())));
        }
        let sources: Vec<DVec3> = sources.iter().map(|p| p.as_dvec3()).collect();
        if !spans_volume(&sources) {
            return Err(WarpError::Degenerate);
        }
        // [K + s I, P; P^T, 0] [w; a] = [y; 0], with P = [1, x, y, z].
        let affine = |i: usize, j: usize| -> f64 {
            match j {
                0 => 1.0,
                _ => sources[i][j - 1],
            }
        };
        let matrix = Mat::<f64>::from_fn(n + 4, n + 4, |i, j| match (i < n, j < n) {
            // U(r) = r is conditionally negative definite: the bending energy is -w^T K w, so
            // smoothing enters the diagonal with a minus sign.
            (true, true) if i == j => -smoothing[i],
            (true, true) => kernel(sources[i].distance(sources[j])),
            (true, false) => affine(i, j - n),
            (false, true) => affine(j, i - n),
            (false, false) => 0.0,
        });
        Ok(Self {
            lu: matrix.partial_piv_lu(),
            smoothing: smoothing.to_vec(),
            sources,
        })
    }

    /// The warp carrying each source onto its target (one per source).
    pub fn solve(&self, targets: &[Vec3]) -> Result<Warp, WarpError> {
        let n = self.sources.len();
        if targets.len() != n {
            return Err(WarpError::TooFewPoints(n.min(targets.len())));
        }
        let rhs = Mat::<f64>::from_fn(
            n + 4,
            3,
            |i, k| if i < n { f64::from(targets[i][k]) } else { 0.0 },
        );
        let solution = self.lu.solve(&rhs);
        let row = |i: usize| DVec3::new(solution[(i, 0)], solution[(i, 1)], solution[(i, 2)]);
        let warp = Warp {
            radial: (0..n).map(row).collect(),
            constant: row(n),
            linear: [row(n + 1), row(n + 2), row(n + 3)],
            sources: self.sources.clone(),
        };
        // Coincident sources make the system singular too; that shows as a failed fit: a
        // solution that is not finite, or a pair meant to be exact that is not.
        let finite = warp.radial.iter().all(|w| w.is_finite())
            && warp.constant.is_finite()
            && warp.linear.iter().all(|l| l.is_finite());
        let fits = finite
            && targets
                .iter()
                .zip(&warp.sources)
                .zip(&self.smoothing)
                .filter(|(_, smoothing)| **smoothing == 0.0)
                .all(|((t, s), _)| {
                    warp.apply_f64(*s).distance(t.as_dvec3())
                        <= 1e-6 * (1.0 + t.as_dvec3().length())
                });
        if fits {
            Ok(warp)
        } else {
            Err(WarpError::Degenerate)
        }
    }
}

/// Whether the points fix an affine map of space: some four of them make a tetrahedron of
/// real volume (the two farthest apart, the farthest from their line, the farthest from
/// that plane).
fn spans_volume(points: &[DVec3]) -> bool {
    let a = points[0];
    let farthest = |score: &dyn Fn(DVec3) -> f64| {
        points
            .iter()
            .copied()
            .max_by(|p, q| score(*p).total_cmp(&score(*q)))
            .unwrap_or(a)
    };
    let b = farthest(&|p| p.distance_squared(a));
    let size = a.distance(b);
    let line = (b - a).normalize_or_zero();
    let c = farthest(&|p| (p - a).reject_from_normalized(line).length_squared());
    let normal = (b - a).cross(c - a).normalize_or_zero();
    let d = farthest(&|p| (p - a).dot(normal).abs());
    size > 0.0 && (d - a).dot(normal).abs() > 1e-6 * size
}

/// The 3-D biharmonic kernel.
fn kernel(r: f64) -> f64 {
    r
}

#[cfg(test)]
mod tests {
    use super::*;

    fn corners() -> Vec<Vec3> {
        vec![
            Vec3::ZERO,
            Vec3::X,
            Vec3::Y,
            Vec3::Z,
            Vec3::new(1.0, 1.0, 0.3),
            Vec3::new(0.2, 0.7, 0.9),
        ]
    }

    #[test]
    fn an_affine_map_is_reproduced_everywhere() {
        let map = |p: Vec3| Vec3::new(2.0 * p.x + 0.5 * p.y + 1.0, -p.z + 3.0, 0.5 * p.x + p.y);
        let sources = corners();
        let targets: Vec<Vec3> = sources.iter().map(|&p| map(p)).collect();
        let warp = Warp::fit(&sources, &targets, 0.0).unwrap();
        for p in [Vec3::new(0.3, 0.3, 0.3), Vec3::new(-2.0, 5.0, 1.0)] {
            assert!(warp.apply(p).distance(map(p)) < 1e-4, "{p}");
        }
    }

    #[test]
    fn sources_land_exactly_on_their_targets_and_the_warp_is_smooth_between() {
        let sources = corners();
        let mut targets = sources.clone();
        targets[4] += Vec3::new(0.0, 0.0, 0.2);
        let warp = Warp::fit(&sources, &targets, 0.0).unwrap();
        for (s, t) in sources.iter().zip(&targets) {
            assert!(warp.apply(*s).distance(*t) < 1e-5);
        }
        // Near the moved point the warp moves almost as much; far away, little.
        let near = warp.apply(Vec3::new(0.95, 0.95, 0.3)) - Vec3::new(0.95, 0.95, 0.3);
        assert!(near.z > 0.1, "{near}");
    }

    #[test]
    fn smoothing_leaves_the_points_near_but_not_on_their_targets() {
        let sources = corners();
        let mut targets = sources.clone();
        targets[4] += Vec3::new(0.0, 0.0, 0.2);
        let warp = Warp::fit(&sources, &targets, 1.0).unwrap();
        let moved = warp.apply(sources[4]).z - sources[4].z;
        assert!(moved > 0.0 && moved < 0.2, "{moved}");
    }

    #[test]
    fn one_factored_system_solves_for_each_set_of_targets() {
        let sources = corners();
        let smoothing = [0.0, 0.0, 0.5, 0.0, 0.1, 0.0];
        let system = WarpSystem::new(&sources, &smoothing).unwrap();
        for lift in [0.2, -0.4] {
            let mut targets = sources.clone();
            targets[4] += Vec3::new(0.1, 0.0, lift);
            targets[2] += Vec3::new(0.0, lift, 0.0);
            let warp = system.solve(&targets).unwrap();
            // Exact where the smoothing is 0, short of the target where it is not.
            assert!(warp.apply(sources[0]).distance(targets[0]) < 1e-5);
            assert!(warp.apply(sources[4]).distance(targets[4]) > 1e-3);
            assert!(warp.apply(sources[4]).distance(targets[4]) < 0.15);
        }
    }

    #[test]
    fn too_few_or_coplanar_points_are_refused() {
        let three = &corners()[..3];
        assert_eq!(
            Warp::fit(three, three, 0.0).unwrap_err(),
            WarpError::TooFewPoints(3)
        );
        let flat: Vec<Vec3> = (0..6)
            .map(|i| Vec3::new(i as f32, (i * i) as f32, 0.0))
            .collect();
        assert_eq!(
            Warp::fit(&flat, &flat, 0.0).unwrap_err(),
            WarpError::Degenerate
        );
    }
}
