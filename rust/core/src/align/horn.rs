//! Horn's closed-form absolute orientation with unit quaternions (J. Opt. Soc. Am. A, 1987),
//! weighted, with the symmetric scale.
//!
//! Given pairs `a_i -> b_i` with weights `w_i`, the similarity `b = s R a + t` that minimises the
//! weighted squared error is found in three independent steps: the centroids give the
//! translation, the eigenvector of the largest eigenvalue of a 4x4 symmetric matrix built from
//! the cross-covariance gives the rotation, and the scale is the ratio of the RMS spreads about
//! the centroids. That symmetric scale (Horn's section 2.D) is what the seed paper found best: it
//! does not depend on the rotation, and swapping the roles of the two sets inverts it exactly,
//! where the one-sided least-squares scale shrinks the moving set whenever pairs are noisy.
//!
//! Sums are accumulated in f64: a scan's coordinates may be millions of units from the origin
//! before it is centred.

use glam::{DMat3, DQuat, DVec3, Vec3};

use super::Similarity;

/// Why a set of pairs determines no similarity.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum HornError {
    /// Fewer than three pairs with positive weight.
    TooFewPairs,
    /// All moving points coincide (after weighting): no scale or rotation can be read off.
    Degenerate,
}

/// The similarity that carries `from[i]` onto `to[i]` in the weighted least-squares sense,
/// with the symmetric scale. `weights`, when given, has one non-negative entry per pair.
pub fn absolute_orientation(
    from: &[Vec3],
    to: &[Vec3],
    weights: Option<&[f32]>,
) -> Result<Similarity, HornError> {
    debug_assert_eq!(from.len(), to.len());
    let weight = |i: usize| weights.map_or(1.0, |w| f64::from(w[i]));
    let pairs = || (0..from.len()).filter(move |&i| weight(i) > 0.0);
    if pairs().take(3).count() < 3 {
        return Err(HornError::TooFewPairs);
    }

    let (mut total, mut sum_a, mut sum_b) = (0.0, DVec3::ZERO, DVec3::ZERO);
    for i in pairs() {
        let w = weight(i);
        total += w;
        sum_a += w * from[i].as_dvec3();
        sum_b += w * to[i].as_dvec3();
    }
    let (centre_a, centre_b) = (sum_a / total, sum_b / total);

    // Cross-covariance M = sum w a' b'^T and the two spreads, about the centroids.
    let (mut m, mut spread_a, mut spread_b) = (DMat3::ZERO, 0.0, 0.0);
    for i in pairs() {
        let w = weight(i);
        let a = from[i].as_dvec3() - centre_a;
        let b = to[i].as_dvec3() - centre_b;
        m += DMat3::from_cols(a * b.x, a * b.y, a * b.z) * w;
        spread_a += w * a.length_squared();
        spread_b += w * b.length_squared();
    }
    if spread_a <= f64::MIN_POSITIVE || spread_b <= f64::MIN_POSITIVE {
        return Err(HornError::Degenerate);
    }

    let rotation = rotation_from_cross_covariance(&m);
    let scale = (spread_b / spread_a).sqrt();
    let translation = centre_b - scale * (rotation * centre_a);
    Ok(Similarity::from_f64(rotation, scale, translation))
}

/// Horn's eq. 4.9: the unit quaternion maximising `q^T N q` is the eigenvector of the largest
/// eigenvalue of the symmetric 4x4 `N` built from the cross-covariance `m` (entries
/// `S_xy = sum a'_x b'_y`).
fn rotation_from_cross_covariance(m: &DMat3) -> DQuat {
    // m.col(j)[i] = S_ij (a index i, b index j).
    let s = |i: usize, j: usize| m.col(j)[i];
    let (sxx, sxy, sxz) = (s(0, 0), s(0, 1), s(0, 2));
    let (syx, syy, syz) = (s(1, 0), s(1, 1), s(1, 2));
    let (szx, szy, szz) = (s(2, 0), s(2, 1), s(2, 2));
    let n = [
        [sxx + syy + szz, syz - szy, szx - sxz, sxy - syx],
        [syz - szy, sxx - syy - szz, sxy + syx, szx + sxz],
        [szx - sxz, sxy + syx, -sxx + syy - szz, syz + szy],
        [sxy - syx, szx + sxz, syz + szy, -sxx - syy + szz],
    ];
    let q = largest_eigenvector(n);
    // Horn orders the quaternion (w, x, y, z).
    DQuat::from_xyzw(q[1], q[2], q[3], q[0]).normalize()
}

/// Eigenvector of the largest eigenvalue of a symmetric 4x4 matrix, by cyclic Jacobi
/// rotations. Hand-written because the whole need is one fixed 4x4 symmetric problem: Jacobi is
/// unconditionally stable, converges quadratically, and pulls in no linear-algebra crate.
fn largest_eigenvector(mut a: [[f64; 4]; 4]) -> [f64; 4] {
    let mut v = [[0.0; 4]; 4];
    for (i, row) in v.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    for _sweep in 0..50 {
        let off: f64 = (0..4)
            .flat_map(|p| (p + 1..4).map(move |q| (p, q)))
            .map(|(p, q)| a[p][q] * a[p][q])
            .sum();
        let diag: f64 = (0..4).map(|i| a[i][i] * a[i][i]).sum();
        if off <= 1e-30 * diag.max(f64::MIN_POSITIVE) {
            break;
        }
        for p in 0..3 {
            for q in p + 1..4 {
                if a[p][q].abs() <= f64::MIN_POSITIVE {
                    continue;
                }
                // The rotation angle that zeroes a[p][q] (Golub & Van Loan, algorithm 8.4.1).
                let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for row in a.iter_mut() {
                    let (akp, akq) = (row[p], row[q]);
                    row[p] = c * akp - s * akq;
                    row[q] = s * akp + c * akq;
                }
                // Two rows at once, so by index.
                #[allow(clippy::needless_range_loop)]
                for k in 0..4 {
                    let (apk, aqk) = (a[p][k], a[q][k]);
                    a[p][k] = c * apk - s * aqk;
                    a[q][k] = s * apk + c * aqk;
                }
                for row in v.iter_mut() {
                    let (vp, vq) = (row[p], row[q]);
                    row[p] = c * vp - s * vq;
                    row[q] = s * vp + c * vq;
                }
            }
        }
    }
    let best = (0..4)
        .max_by(|&i, &j| a[i][i].total_cmp(&a[j][j]))
        .unwrap_or(0);
    [v[0][best], v[1][best], v[2][best], v[3][best]]
}

#[cfg(test)]
mod tests {
    use glam::DQuat as Quat;

    use super::*;

    fn cloud() -> Vec<Vec3> {
        // An irregular set, no symmetry: a twisted helix with a bump.
        (0..40)
            .map(|i| {
                let t = i as f32 * 0.37;
                Vec3::new(
                    t.cos() * (1.0 + 0.1 * t),
                    t.sin() * 0.6,
                    0.2 * t + (3.0 * t).sin() * 0.1,
                )
            })
            .collect()
    }

    #[test]
    fn recovers_an_exact_similarity() {
        let truth = Similarity::new(
            Quat::from_axis_angle(DVec3::new(1.0, -2.0, 0.5).normalize(), 2.7),
            37.5,
            DVec3::new(-1200.0, 40.0, 7.0),
        );
        let from = cloud();
        let to: Vec<Vec3> = from.iter().map(|&p| truth.apply(p)).collect();
        let found = absolute_orientation(&from, &to, None).unwrap();
        assert!(
            found.rotation.angle_between(truth.rotation) < 1e-5,
            "{found:?}"
        );
        assert!((found.scale / truth.scale - 1.0).abs() < 1e-6);
        for (&a, &b) in from.iter().zip(&to) {
            assert!(
                found.apply(a).distance(b) < 1e-3,
                "{} vs {b}",
                found.apply(a)
            );
        }
    }

    #[test]
    fn symmetric_scale_inverts_exactly_when_the_sets_swap() {
        let from = cloud();
        // Noisy pairs: the least-squares scale would differ between the two directions.
        let to: Vec<Vec3> = from
            .iter()
            .enumerate()
            .map(|(i, &p)| 3.0 * p + Vec3::new((i as f32 * 1.7).sin(), (i as f32).cos(), 0.3) * 0.2)
            .collect();
        let forward = absolute_orientation(&from, &to, None).unwrap();
        let backward = absolute_orientation(&to, &from, None).unwrap();
        assert!((forward.scale * backward.scale - 1.0).abs() < 1e-6);
        assert!(forward.rotation.angle_between(backward.rotation.inverse()) < 1e-5);
    }

    #[test]
    fn zero_weights_drop_pairs() {
        let from = cloud();
        let truth = Similarity::new(Quat::from_rotation_z(0.4), 2.0, DVec3::X);
        let mut to: Vec<Vec3> = from.iter().map(|&p| truth.apply(p)).collect();
        to[3] = Vec3::splat(1e4); // an outlier, weighted out
        let mut weights = vec![1.0; from.len()];
        weights[3] = 0.0;
        let found = absolute_orientation(&from, &to, Some(&weights)).unwrap();
        assert!(found.rotation.angle_between(truth.rotation) < 1e-5);
        assert!((found.scale - 2.0).abs() < 1e-5);
    }

    #[test]
    fn half_turns_are_found() {
        // A rotation by pi is where naive quaternion-from-matrix formulas lose precision.
        let from = cloud();
        for axis in [
            DVec3::X,
            DVec3::Y,
            DVec3::Z,
            DVec3::new(1.0, 1.0, 0.0).normalize(),
        ] {
            let truth = Similarity::new(
                Quat::from_axis_angle(axis, std::f64::consts::PI),
                1.0,
                DVec3::ZERO,
            );
            let to: Vec<Vec3> = from.iter().map(|&p| truth.apply(p)).collect();
            let found = absolute_orientation(&from, &to, None).unwrap();
            assert!(
                found.rotation.angle_between(truth.rotation) < 1e-4,
                "axis {axis}"
            );
        }
    }

    #[test]
    fn degenerate_input_is_an_error() {
        let p = vec![Vec3::ONE; 5];
        assert_eq!(
            absolute_orientation(&p, &cloud()[..5], None),
            Err(HornError::Degenerate)
        );
        assert_eq!(
            absolute_orientation(&p[..2], &p[..2], None),
            Err(HornError::TooFewPairs)
        );
    }
}
