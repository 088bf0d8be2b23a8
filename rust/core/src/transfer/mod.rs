//! Marker transfer (section 2.4 of the paper): carry the template's markers onto the scan.
//!
//! 1. A similarity fit of the template's fiducials onto those found on the scan (Horn's
//!    closed form on the few pairs: the paper's ICP on known correspondences converges to it
//!    in one step), weighted by each fiducial's confidence.
//! 2. A thin-plate spline warp ([`tps`]) that then brings every template fiducial onto its
//!    match, lightly regularised ([`WARP_SMOOTHING`]) so that detection noise does not bend
//!    the template; every marker moves with the template around it.
//! 3. The warp fitted again to the scan's surface between the fiducials ([`surface_fit`]),
//!    so that markers away from every fiducial (brows, jaw line, lip outline) follow the
//!    actor's face rather than the template's.
//! 4. Projection of each warped marker onto the scan ([`project`]).

pub mod project;
pub mod surface_fit;
pub mod tps;

use glam::Vec3;

use crate::align::{Similarity, absolute_orientation};
use crate::cleanup::normals::{normal_at, vertex_normals};
use crate::fiducials::{AlignedScan, Found};
use crate::surface::SurfacePoint;
use crate::template::{MarkerSet, Template};

pub use self::project::Projection;
use self::tps::Warp;

/// A marker (or fiducial) placed on the scan, in template space.
#[derive(Clone, Debug, PartialEq)]
pub struct Placed {
    pub name: String,
    pub point: SurfacePoint,
    pub confidence: f32,
    pub projection: Projection,
}

/// Template space -> the scan's shape: the similarity, then the fiducials' warp when there
/// was one, handed over to the surface fit's away from the fiducials when there was one.
pub struct TemplateToScan {
    similarity: Similarity,
    warp: Option<Warp>,
    surface: Option<surface_fit::Fitted>,
}

impl TemplateToScan {
    pub fn apply(&self, p: Vec3) -> Vec3 {
        let moved = self.similarity.apply(p);
        let by_fiducials = self.warp.as_ref().map_or(moved, |warp| warp.apply(moved));
        match &self.surface {
            Some(fitted) => fitted.apply(p, moved, by_fiducials),
            None => by_fiducials,
        }
    }

    /// Whether the fiducials fixed a warp (at least 4 found, not in one plane), or only the
    /// similarity.
    pub fn is_warped(&self) -> bool {
        self.warp.is_some()
    }
}

/// The similarity that carries the template's fiducials onto the found ones (weighted by
/// confidence). None when fewer than three were found.
///
/// One wrong fiducial would pull the fit, so pairs that land much farther from their match
/// than the rest (more than [`OUTLIER_FACTOR`] times the median distance) are dropped and the
/// fit is made again without them.
pub fn fit_similarity(template: &Template, found: &[Found]) -> Option<Similarity> {
    let (from, to, mut weights) = pairs(template, found);
    let first = absolute_orientation(&from, &to, Some(&weights)).ok()?;
    let residuals: Vec<f32> = from
        .iter()
        .zip(&to)
        .map(|(&f, &t)| first.apply(f).distance(t))
        .collect();
    let mut sorted = residuals.clone();
    sorted.sort_by(f32::total_cmp);
    let limit = OUTLIER_FACTOR * sorted[sorted.len() / 2];
    for (weight, residual) in weights.iter_mut().zip(&residuals) {
        if *residual > limit {
            *weight = 0.0;
        }
    }
    absolute_orientation(&from, &to, Some(&weights))
        .ok()
        .or(Some(first))
}

/// See [`fit_similarity`].
const OUTLIER_FACTOR: f32 = 3.0;

/// Fits the map that carries the template onto the scan: the similarity and the warp that
/// bring the template's fiducials onto the found ones, then, given the template vertices to
/// spread control points over (`surface_region`), the warp fitted to the scan's surface
/// between them ([`surface_fit`]). None when fewer than three fiducials were found.
pub fn fit(
    scan: &AlignedScan,
    template: &Template,
    found: &[Found],
    surface_region: Option<&[u32]>,
) -> Option<TemplateToScan> {
    let (from, to, weights) = pairs(template, found);
    let similarity = absolute_orientation(&from, &to, Some(&weights)).ok()?;
    let moved: Vec<Vec3> = from.iter().map(|&p| similarity.apply(p)).collect();
    let warp = Warp::fit(&moved, &to, WARP_SMOOTHING).ok();
    let mut map = TemplateToScan {
        similarity,
        warp,
        surface: None,
    };
    let (Some(region), true) = (surface_region, map.is_warped()) else {
        return Some(map);
    };
    let controls =
        surface_fit::controls(template.mesh.positions(), template.mesh.triangles(), region);
    let fiducials = surface_fit::FiducialPairs {
        template: &from,
        found: &to,
        smoothing: WARP_SMOOTHING,
    };
    map.surface = surface_fit::fit(scan, &map, &fiducials, &controls);
    Some(map)
}

/// How far the warp may leave each fiducial short of its match (in the kernel's units,
/// template metres). Found fiducials are a few millimetres off at worst, and an exact
/// interpolation bends the template to follow that noise; this much smoothing took the eye
/// points from 4.7 to 2.3 mm mean error on bench/accuracy's synthetic scans (james 17-67 from
/// 4.91% to 4.60%).
const WARP_SMOOTHING: f64 = 0.005;

/// Template and found positions of the found fiducials, with their confidences.
fn pairs(template: &Template, found: &[Found]) -> (Vec<Vec3>, Vec<Vec3>, Vec<f32>) {
    let pairs: Vec<(Vec3, Vec3, f32)> = found
        .iter()
        .filter(|f| f.confidence > 0.0)
        .filter_map(|f| {
            Some((
                template.fiducial(&f.name)?.position,
                f.position,
                f.confidence,
            ))
        })
        .collect();
    let from: Vec<Vec3> = pairs.iter().map(|p| p.0).collect();
    let to: Vec<Vec3> = pairs.iter().map(|p| p.1).collect();
    let weights: Vec<f32> = pairs.iter().map(|p| p.2).collect();
    (from, to, weights)
}

/// Places every marker of `set` on the scan.
pub fn place_markers(
    scan: &AlignedScan,
    template: &Template,
    set: &MarkerSet,
    found: &[Found],
    map: &TemplateToScan,
) -> Vec<Placed> {
    let normals = vertex_normals(template.mesh.positions(), template.mesh.triangles());
    let template_normal =
        |face: u32, w: [f32; 3]| normal_at(&normals, template.mesh.triangles()[face as usize], w);
    let confidence_of = |names: &[String]| -> f32 {
        let used: Vec<f32> = found
            .iter()
            .filter(|f| names.is_empty() || names.contains(&f.name))
            .map(|f| f.confidence)
            .collect();
        if used.is_empty() {
            0.0
        } else {
            used.iter().sum::<f32>() / used.len() as f32
        }
    };
    set.markers
        .iter()
        .map(|marker| {
            let point = &marker.point;
            let normal = template_normal(point.face, point.barycentric);
            let neighbours: Vec<Vec3> = marker
                .fiducials
                .iter()
                .filter_map(|name| found.iter().find(|f| &f.name == name && f.confidence > 0.0))
                .map(|f| f.position)
                .collect();
            let (hit, projection) =
                project::onto_scan(scan, map, point.position, normal, &neighbours);
            let fidelity = match projection {
                Projection::Line => 1.0,
                Projection::Nearest => 0.7,
                // Where the scan ends, not where the marker is.
                Projection::OffScan => 0.2,
            };
            Placed {
                name: point.name.clone(),
                point: hit,
                confidence: confidence_of(&marker.fiducials) * fidelity,
                projection,
            }
        })
        .collect()
}
