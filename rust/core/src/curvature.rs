//! Curvature by paraboloid fitting (Surazhsky, Magid, Soldea, Elber and Rivlin, "A
//! comparison of Gaussian and mean curvature estimation methods on triangular meshes", 2003):
//! around each vertex, the 2-ring is expressed in a frame whose third axis is the vertex
//! normal, and the height over the tangent plane is fitted by least squares with
//!
//!   h(x, y) = a x^2 + b x y + c y^2 + d x + e y.
//!
//! The linear terms absorb the error of the estimated normal, so the curvatures come from the
//! fitted surface's own first and second fundamental forms rather than from assuming the
//! normal is exact. Where the 2-ring has too few points for five unknowns (mesh borders, tiny
//! meshes) the fit drops to the three quadratic terms; below that, the vertex reports zero
//! curvature and `fitted = false`.
//!
//! Signs: curvature is positive where the surface bends away from its normal, so with
//! outward normals a cap (nose tip, chin) is positive in both directions and has shape index
//! +1, a cup (eye corner, the nasion's hollow) -1, a saddle 0.

use glam::{DVec2, DVec3, Vec3};
use rayon::prelude::*;

use crate::cleanup::normals::vertex_normals;
use crate::topology::Topology;

/// Curvature at one vertex.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Curvature {
    /// Principal curvatures, `k1 >= k2`, in 1 / (mesh units).
    pub k1: f32,
    pub k2: f32,
    /// Principal directions (unit, tangent to the fitted surface).
    pub dir1: Vec3,
    pub dir2: Vec3,
    /// False where the neighbourhood was too small to fit.
    pub fitted: bool,
}

impl Curvature {
    pub fn mean(&self) -> f32 {
        0.5 * (self.k1 + self.k2)
    }

    pub fn gaussian(&self) -> f32 {
        self.k1 * self.k2
    }

    /// The same curvature seen from the other side of the surface (normal reversed).
    pub fn flipped(&self) -> Self {
        Self {
            k1: -self.k2,
            k2: -self.k1,
            dir1: self.dir2,
            dir2: self.dir1,
            fitted: self.fitted,
        }
    }

    /// Koenderink's shape index in [-1, 1]: -1 cup, -0.5 rut, 0 saddle, 0.5 ridge, 1 cap.
    /// Undefined for a plane (both curvatures zero); reported as 0 there.
    pub fn shape_index(&self) -> f32 {
        if self.k1 == self.k2 {
            return if self.k1 == 0.0 {
                0.0
            } else {
                self.k1.signum()
            };
        }
        std::f32::consts::FRAC_2_PI * ((self.k1 + self.k2) / (self.k1 - self.k2)).atan()
    }
}

/// Curvature at every vertex of a triangle mesh (in parallel).
pub fn curvatures(positions: &[Vec3], topology: &Topology) -> Vec<Curvature> {
    let normals = vertex_normals(positions, topology.triangles());
    (0..positions.len())
        .into_par_iter()
        .map(|v| {
            let ring = two_ring(topology, v as u32);
            fit_paraboloid(
                positions[v],
                normals[v],
                ring.iter().map(|&w| positions[w as usize]),
            )
        })
        .collect()
}

/// The vertices within two edges of `v`, without `v` itself.
pub fn two_ring(topology: &Topology, v: u32) -> Vec<u32> {
    let one_ring = ring_of(topology, std::iter::once(v));
    let mut ring = ring_of(topology, one_ring.iter().copied());
    ring.retain(|&w| w != v);
    ring
}

fn ring_of(topology: &Topology, centres: impl Iterator<Item = u32>) -> Vec<u32> {
    let mut ring: Vec<u32> = centres
        .flat_map(|c| topology.vertex_faces(c as usize).iter())
        .flat_map(|&f| topology.triangles()[f as usize])
        .collect();
    ring.sort_unstable();
    ring.dedup();
    ring
}

/// Fits the height function around `centre` and reads off its principal curvatures.
pub fn fit_paraboloid(
    centre: Vec3,
    normal: Vec3,
    neighbours: impl Iterator<Item = Vec3>,
) -> Curvature {
    let n = normal.as_dvec3().normalize_or_zero();
    if n == DVec3::ZERO {
        return Curvature::default();
    }
    let (u, w) = n.any_orthonormal_pair();
    let local: Vec<DVec3> = neighbours
        .map(|q| {
            let d = (q - centre).as_dvec3();
            DVec3::new(d.dot(u), d.dot(w), d.dot(n))
        })
        .collect();
    let Some([a, b, c, d, e]) = least_squares_height(&local) else {
        return Curvature::default();
    };
    principal_curvatures([a, b, c, d, e], u, w, n)
}

/// Least-squares coefficients of h = a x^2 + b xy + c y^2 + d x + e y, scaled so the system
/// is well conditioned whatever the mesh units; the linear terms are left out (zero) when
/// there are fewer than seven points, and the fit fails below three.
fn least_squares_height(points: &[DVec3]) -> Option<[f64; 5]> {
    let unknowns = match points.len() {
        0..=2 => return None,
        3..=6 => 3,
        _ => 5,
    };
    // Dividing x, y, h by the ring's size makes every unknown order one.
    let scale = points
        .iter()
        .map(|p| p.truncate().length())
        .fold(0.0, f64::max);
    if scale == 0.0 {
        return None;
    }
    let mut normal_matrix = [[0.0; 5]; 5];
    let mut rhs = [0.0; 5];
    for p in points {
        let (x, y, h) = (p.x / scale, p.y / scale, p.z / scale);
        let row = [x * x, x * y, y * y, x, y];
        for i in 0..unknowns {
            rhs[i] += row[i] * h;
            for j in 0..unknowns {
                normal_matrix[i][j] += row[i] * row[j];
            }
        }
    }
    let solved = solve(&mut normal_matrix, &mut rhs, unknowns)?;
    // Back to mesh units: h/s = A (x/s)^2 + ... + D (x/s) => a = A / s, d = D.
    Some([
        solved[0] / scale,
        solved[1] / scale,
        solved[2] / scale,
        solved[3],
        solved[4],
    ])
}

/// Gaussian elimination with partial pivoting on the leading `n` x `n` block. Hand-written:
/// one 5 x 5 solve per vertex, where a general linear-algebra crate's setup would cost more
/// than the solve itself.
fn solve(m: &mut [[f64; 5]; 5], rhs: &mut [f64; 5], n: usize) -> Option<[f64; 5]> {
    let largest = (0..n).map(|i| m[i][i].abs()).fold(0.0, f64::max);
    for col in 0..n {
        let pivot = (col..n).max_by(|&i, &j| m[i][col].abs().total_cmp(&m[j][col].abs()))?;
        if m[pivot][col].abs() <= 1e-12 * largest.max(f64::MIN_POSITIVE) {
            return None;
        }
        m.swap(col, pivot);
        rhs.swap(col, pivot);
        for row in col + 1..n {
            let factor = m[row][col] / m[col][col];
            // Two rows at once, so by index.
            #[allow(clippy::needless_range_loop)]
            for k in col..n {
                m[row][k] -= factor * m[col][k];
            }
            rhs[row] -= factor * rhs[col];
        }
    }
    let mut x = [0.0; 5];
    for row in (0..n).rev() {
        let tail: f64 = (row + 1..n).map(|k| m[row][k] * x[k]).sum();
        x[row] = (rhs[row] - tail) / m[row][row];
    }
    Some(x)
}

/// Principal curvatures and directions of the graph (x, y, h(x, y)) at the origin, from its
/// fundamental forms: the shape operator is I^-1 II in the (x, y) parameters.
fn principal_curvatures([a, b, c, d, e]: [f64; 5], u: DVec3, w: DVec3, n: DVec3) -> Curvature {
    let (fx, fy, fxx, fxy, fyy) = (d, e, 2.0 * a, b, 2.0 * c);
    let g = (1.0 + fx * fx + fy * fy).sqrt();
    let (ee, ff, gg) = (1.0 + fx * fx, fx * fy, 1.0 + fy * fy);
    // Negated so that bending away from the normal (a cap under an outward normal) is positive.
    let (l, m, nn) = (-fxx / g, -fxy / g, -fyy / g);
    let det = ee * gg - ff * ff;
    // S = I^-1 II.
    let s11 = (gg * l - ff * m) / det;
    let s12 = (gg * m - ff * nn) / det;
    let s21 = (ee * m - ff * l) / det;
    let s22 = (ee * nn - ff * m) / det;
    let half_trace = 0.5 * (s11 + s22);
    let discriminant = (0.25 * (s11 - s22).powi(2) + s12 * s21).max(0.0).sqrt();
    let (k1, k2) = (half_trace + discriminant, half_trace - discriminant);
    let direction_for = |k: f64| {
        // An eigenvector of S in parameter space, lifted to 3-D along the fitted surface.
        let p = if s12.abs() > 1e-12 || (s11 - k).abs() > 1e-12 {
            DVec2::new(s12, k - s11)
        } else {
            DVec2::new(k - s22, s21)
        };
        let p = if p.length_squared() < 1e-24 {
            DVec2::X
        } else {
            p
        };
        (p.x * (u + fx * n) + p.y * (w + fy * n)).normalize_or(u)
    };
    let dir1 = direction_for(k1);
    // The second direction is the first turned a quarter in the tangent plane.
    let tangent_normal = (u + fx * n).cross(w + fy * n).normalize_or(n);
    let dir2 = tangent_normal.cross(dir1).normalize_or(w);
    Curvature {
        k1: k1 as f32,
        k2: k2 as f32,
        dir1: dir1.as_vec3(),
        dir2: dir2.as_vec3(),
        fitted: true,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A (2n+1)^2 grid over [-r, r]^2 lifted onto `height`, two triangles per cell.
    fn height_field(
        n: i32,
        r: f32,
        height: impl Fn(f32, f32) -> f32,
    ) -> (Vec<Vec3>, Vec<[u32; 3]>) {
        let side = (2 * n + 1) as u32;
        let mut positions = Vec::new();
        for j in -n..=n {
            for i in -n..=n {
                let (x, y) = (r * i as f32 / n as f32, r * j as f32 / n as f32);
                positions.push(Vec3::new(x, y, height(x, y)));
            }
        }
        let mut triangles = Vec::new();
        for j in 0..side - 1 {
            for i in 0..side - 1 {
                let v = j * side + i;
                triangles.push([v, v + 1, v + side + 1]);
                triangles.push([v, v + side + 1, v + side]);
            }
        }
        (positions, triangles)
    }

    fn at_centre(n: i32, r: f32, height: impl Fn(f32, f32) -> f32) -> Curvature {
        let (positions, triangles) = height_field(n, r, height);
        let topology = Topology::new(positions.len(), &triangles);
        let centre = (2 * n + 1) * n + n;
        curvatures(&positions, &topology)[centre as usize]
    }

    #[test]
    fn sphere_cap_has_equal_positive_curvatures() {
        // The top of a sphere of radius 2 seen from outside (normal +z): a cap.
        let k = at_centre(10, 0.3, |x, y| (4.0 - x * x - y * y).sqrt());
        assert!(
            (k.k1 - 0.5).abs() < 0.01 && (k.k2 - 0.5).abs() < 0.01,
            "{k:?}"
        );
        assert!((k.shape_index() - 1.0).abs() < 0.02);
        assert!((k.gaussian() - 0.25).abs() < 0.01);
    }

    #[test]
    fn cylinder_has_one_curved_direction() {
        // A cylinder of radius 1 along y, seen from outside: a ridge across x.
        let k = at_centre(10, 0.3, |x, _| (1.0 - x * x).sqrt());
        assert!((k.k1 - 1.0).abs() < 0.02 && k.k2.abs() < 0.02, "{k:?}");
        assert!(
            k.dir1.x.abs() > 0.99,
            "the curved direction is across the axis: {:?}",
            k.dir1
        );
        assert!((k.shape_index() - 0.5).abs() < 0.02);
    }

    #[test]
    fn saddle_and_plane() {
        let k = at_centre(10, 0.2, |x, y| 0.5 * (x * x - y * y));
        assert!(
            (k.k1 - 1.0).abs() < 0.02 && (k.k2 + 1.0).abs() < 0.02,
            "{k:?}"
        );
        assert!(k.shape_index().abs() < 0.02);
        let k = at_centre(5, 1.0, |_, _| 0.0);
        assert!(k.k1.abs() < 1e-5 && k.k2.abs() < 1e-5 && k.fitted);
    }

    #[test]
    fn tilted_normal_is_absorbed_by_the_linear_terms() {
        // A sphere cap off its apex: the vertex normal estimate is still good, but the fit
        // must not depend on it being exact.
        let k = at_centre(10, 0.3, |x, y| (4.0 - (x + 0.6).powi(2) - y * y).sqrt());
        assert!(
            (k.k1 - 0.5).abs() < 0.02 && (k.k2 - 0.5).abs() < 0.02,
            "{k:?}"
        );
    }

    #[test]
    fn units_do_not_matter_beyond_scaling() {
        let metres = at_centre(8, 0.3, |x, y| (4.0 - x * x - y * y).sqrt());
        let millimetres = at_centre(8, 300.0, |x, y| (4.0e6 - x * x - y * y).sqrt());
        assert!(
            (metres.k1 - 1000.0 * millimetres.k1).abs() < 1e-3,
            "{metres:?} {millimetres:?}"
        );
    }

    #[test]
    fn tiny_neighbourhoods_degrade_gracefully() {
        let positions = vec![Vec3::ZERO, Vec3::X, Vec3::Y];
        let topology = Topology::new(3, &[[0, 1, 2]]);
        let k = curvatures(&positions, &topology);
        assert!(k.iter().all(|k| !k.fitted && k.k1 == 0.0));
    }
}
