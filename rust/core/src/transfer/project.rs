//! Projection of a warped marker onto the scan surface.
//!
//! The paper projects each marker along the normal N of the plane of its neighbouring
//! fiducials, and its eq. 4 writes the distance to minimise as the dot product of N with the
//! difference of two points that both lie on the line, which cancels to a plane distance. What
//! it means is the surface point nearest to the marker on the line through it along N, and
//! that is what is computed: the line's crossing with the scan nearest the marker (by
//! line-triangle intersection), or, where the line misses the surface within reach or meets
//! it much farther away than the surface's closest point (a hole edge, a grazing line, the
//! slit of a closed mouth), the scan's closest point to the marker.
//!
//! The plane of the neighbouring fiducials only stands for the surface's normal where it
//! faces the same way: eye-corner and nasion planes lie almost horizontal across the face.
//! Where a marker has fewer than three fiducials, or their plane leans more than
//! [`MAX_PLANE_TILT_DEGREES`] from the warped template's own normal at the marker, the
//! template's normal (carried through the warp) is used instead.

use glam::Vec3;

use super::TemplateToScan;
use crate::fiducials::AlignedScan;
use crate::surface::SurfacePoint;

/// How far (metres, template space) along the line a crossing is looked for.
const REACH: f32 = 0.015;

/// Beyond this tilt the fiducials' plane is not taken for the surface normal.
const MAX_PLANE_TILT_DEGREES: f32 = 30.0;

/// The step (metres) used to carry a normal through the warp.
pub(super) const NORMAL_STEP: f32 = 0.002;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Projection {
    /// Along the line through the marker.
    Line,
    /// To the closest surface point (the line missed).
    Nearest,
    /// The scan has no surface where the marker belongs (a crop or a hole there): the closest
    /// surface point is farther than [`OFF_SCAN`], and is only where the scan ends.
    OffScan,
}

/// Metres (template space): a warped marker farther than this from every point of the scan
/// has fallen off it. The surface fit leaves the warped template within a few millimetres of
/// the scan wherever the scan has surface.
pub const OFF_SCAN: f32 = 0.008;

/// Warps a template point (with its template normal) and projects it onto the scan.
pub fn onto_scan(
    scan: &AlignedScan,
    map: &TemplateToScan,
    template_point: Vec3,
    template_normal: Vec3,
    neighbours: &[Vec3],
) -> (SurfacePoint, Projection) {
    let warped = map.apply(template_point);
    let warped_normal =
        (map.apply(template_point + template_normal * NORMAL_STEP) - warped).normalize_or_zero();
    let direction = plane_normal(neighbours, warped_normal).unwrap_or(warped_normal);
    let nearest = scan.surface.closest_point(warped);
    let near = nearest.position.distance(warped);
    if near > OFF_SCAN {
        return (nearest, Projection::OffScan);
    }
    match scan.surface.line_hit(warped, direction, REACH) {
        Some(hit) if hit.position.distance(warped) <= LINE_SLACK * near + LINE_ALLOWANCE => {
            (hit, Projection::Line)
        }
        _ => (nearest, Projection::Nearest),
    }
}

/// A crossing of the line counts only when it is at most this many times as far from the
/// marker as the surface's closest point (plus [`LINE_ALLOWANCE`]): a line that grazes the
/// surface, or passes through the slit of a closed mouth, meets it far away, and that point
/// is no projection of the marker.
const LINE_SLACK: f32 = 2.0;

/// Metres; see [`LINE_SLACK`].
const LINE_ALLOWANCE: f32 = 0.001;

/// The normal of the plane of the first three `points`, turned to face like `surface_normal`,
/// when it leans from it by at most [`MAX_PLANE_TILT_DEGREES`].
fn plane_normal(points: &[Vec3], surface_normal: Vec3) -> Option<Vec3> {
    let [a, b, c] = points.get(..3)?.try_into().ok()?;
    let mut normal = (b - a).cross(c - a).normalize_or_zero();
    if normal.dot(surface_normal) < 0.0 {
        normal = -normal;
    }
    let upright = normal.dot(surface_normal) >= MAX_PLANE_TILT_DEGREES.to_radians().cos();
    (normal != Vec3::ZERO && upright).then_some(normal)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fiducial_plane_counts_only_when_it_faces_like_the_surface() {
        let facing = [Vec3::ZERO, Vec3::X, Vec3::Y];
        assert_eq!(plane_normal(&facing, Vec3::Z), Some(Vec3::Z));
        // Turned to agree with the surface's side.
        assert_eq!(
            plane_normal(&[Vec3::ZERO, Vec3::Y, Vec3::X], Vec3::Z),
            Some(Vec3::Z)
        );
        // Lying across the surface, too few points, or collinear: not used.
        assert_eq!(plane_normal(&facing, Vec3::X), None);
        assert_eq!(plane_normal(&facing[..2], Vec3::Z), None);
        assert_eq!(
            plane_normal(&[Vec3::ZERO, Vec3::X, Vec3::X * 2.0], Vec3::Z),
            None
        );
    }
}
