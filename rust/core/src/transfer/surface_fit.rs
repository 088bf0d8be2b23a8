//! The warped template fitted to the scan's surface (the optional non-rigid step).
//!
//! The fiducial warp bends the template only where a fiducial pulls it. Between the
//! fiducials (the brows, the cheeks, the jaw, the lips' outline) the template keeps its own
//! shape, and markers there land where the template's face, not the actor's, has them. So
//! the warp is fitted again with control points spread over the template's face besides the
//! fiducials. Each round, every control point is carried by the current warp and paired with
//! the scan's closest surface point when that lies within [`REACH`] and faces the same way;
//! the next warp pulls it there, far more loosely than a fiducial ([`CONTROL_SMOOTHING`]), so
//! the fiducials still decide where the face's landmarks are and the controls only make the
//! template's surface follow the scan's between them. An unpaired control (off the scan, in a
//! hole, on hair) holds where the warp has it. The controls' sources never change, so the
//! warp's system is factored once and each round is one solve, as in an ICP whose pairs
//! follow the warp. Within [`HANDOVER`] of a fiducial the fiducials' warp is kept: there the
//! fiducial found is the better evidence.

use std::collections::HashMap;

use glam::Vec3;
use rayon::prelude::*;

use super::TemplateToScan;
use super::project::NORMAL_STEP;
use super::tps::{Warp, WarpSystem};
use crate::cleanup::normals::{normal_at, vertex_normals};
use crate::fiducials::AlignedScan;

/// Metres between control points (one per cube this size). bench/accuracy, 30 synthetic
/// scans: 8 mm placed as well at twice the cost; 12 mm lost most of james's gain.
const CONTROL_SPACING: f32 = 0.010;

/// The farthest (metres, template space) a control is paired. The fiducial warp leaves
/// the template's jaw line and brows a centimetre or two off the scan, and a short reach
/// pairs too few of them to move (bench/accuracy, 30 synthetic scans: the jaw line 25.1 mm
/// off before the fit, 23.7 / 23.1 mm with 4 / 8 mm reach in 3 rounds, 20.3 mm with 24 mm
/// in 8).
const REACH: f32 = 0.024;

/// The warp's smoothing of a control pair, against [`super::WARP_SMOOTHING`] for a
/// fiducial's: each control pulls 60 times less, so the ~900 of them shape the surface
/// between the fiducials without moving the fiducials themselves.
const CONTROL_SMOOTHING: f64 = 0.3;

/// Pairing rounds: the pairs follow the warp for a few rounds (bench/accuracy, 8 mm reach:
/// 3 rounds moved the jaw line 2.0 mm, 6 rounds 3.6 mm).
const ROUNDS: usize = 8;

/// The least cosine between the warped template's normal at a control and the scan's at
/// its closest point (about 45 degrees): a surface facing elsewhere (the other side of the
/// nose, the inside of the lips, hair) is not the same surface.
const MIN_FACING: f32 = 0.7;

/// A template point the fit pulls onto the scan, with the template's normal there.
#[derive(Clone, Copy, Debug)]
pub struct Control {
    pub position: Vec3,
    pub normal: Vec3,
}

/// The most control points: the warp's system grows with their cube. A template's face
/// region holds about 900 at [`CONTROL_SPACING`] (the built-in one 903); a larger region
/// (an artist's template of the whole head and shoulders) gets them farther apart instead.
const MAX_CONTROLS: usize = 1200;

/// One template vertex of `region` per [`CONTROL_SPACING`] cube (the lowest-numbered one,
/// so the choice depends on the template alone), with its normal; larger cubes when that
/// would make more than [`MAX_CONTROLS`].
pub fn controls(positions: &[Vec3], triangles: &[[u32; 3]], region: &[u32]) -> Vec<Control> {
    let normals = vertex_normals(positions, triangles);
    let mut spacing = CONTROL_SPACING;
    let chosen = loop {
        let chosen = one_per_cube(positions, region, spacing);
        if chosen.len() <= MAX_CONTROLS {
            break chosen;
        }
        spacing *= 1.25;
    };
    chosen
        .into_iter()
        .map(|v| Control {
            position: positions[v as usize],
            normal: normals[v as usize],
        })
        .collect()
}

/// The lowest-numbered vertex of `region` in each `spacing` cube, in vertex order.
fn one_per_cube(positions: &[Vec3], region: &[u32], spacing: f32) -> Vec<u32> {
    let mut cells: HashMap<[i32; 3], u32> = HashMap::new();
    for &v in region {
        let cell = (positions[v as usize] / spacing)
            .floor()
            .as_ivec3()
            .to_array();
        cells
            .entry(cell)
            .and_modify(|kept| *kept = (*kept).min(v))
            .or_insert(v);
    }
    let mut chosen: Vec<u32> = cells.into_values().collect();
    chosen.sort_unstable();
    chosen
}

/// The template's fiducials (template space), where they were found on the scan, and the
/// warp's smoothing of their pairs.
pub struct FiducialPairs<'a> {
    pub template: &'a [Vec3],
    pub found: &'a [Vec3],
    pub smoothing: f64,
}

/// How far (metres, template space) from the nearest fiducial the fiducials' warp hands
/// over to the surface fit's. At a fiducial the marker is where the fiducial was found; the
/// controls around it, each pulling to its closest point, would move it by what the warp's
/// smoothing allows (bench/accuracy: the outer eye corners 0.16-0.18 mm worse without the
/// hand-over, none with it; 20 mm kept less of the fit's gain at the eyes).
const HANDOVER: f32 = 0.010;

/// The surface fit's warp, and the template's fiducials it hands over from.
pub struct Fitted {
    warp: Warp,
    fiducials: Vec<Vec3>,
}

impl Fitted {
    /// The scan-side point of template point `p` (`moved` by the similarity, and carried
    /// `by_fiducials` alone): the fiducials' warp at a fiducial, the surface fit's from
    /// [`HANDOVER`] away, and a smooth blend between.
    pub fn apply(&self, p: Vec3, moved: Vec3, by_fiducials: Vec3) -> Vec3 {
        let nearest = self
            .fiducials
            .iter()
            .map(|f| f.distance(p))
            .fold(f32::INFINITY, f32::min);
        let t = (nearest / HANDOVER).clamp(0.0, 1.0);
        let share = t * t * (3.0 - 2.0 * t);
        by_fiducials.lerp(self.warp.apply(moved), share)
    }
}

/// The warp of `map` (the similarity and the fiducials' warp) fitted again with the
/// controls pulled onto the scan. None when the controls do not make a warp.
pub fn fit(
    scan: &AlignedScan,
    map: &TemplateToScan,
    fiducials: &FiducialPairs,
    controls: &[Control],
) -> Option<Fitted> {
    let similarity = map.similarity;
    let sources: Vec<Vec3> = fiducials
        .template
        .iter()
        .chain(controls.iter().map(|c| &c.position))
        .map(|&p| similarity.apply(p))
        .collect();
    let smoothing: Vec<f64> = (0..sources.len())
        .map(|i| {
            if i < fiducials.template.len() {
                fiducials.smoothing
            } else {
                CONTROL_SMOOTHING
            }
        })
        .collect();
    let system = WarpSystem::new(&sources, &smoothing).ok()?;
    let scan_side = ScanSide::of(scan);
    let mut warp: Option<Warp> = None;
    for _ in 0..ROUNDS {
        let carry = |p: Vec3| match &warp {
            Some(w) => w.apply(similarity.apply(p)),
            None => map.apply(p),
        };
        let targets: Vec<Vec3> = fiducials
            .found
            .iter()
            .copied()
            .chain(
                controls
                    .par_iter()
                    .map(|control| scan_side.pull(&carry, control))
                    .collect::<Vec<_>>(),
            )
            .collect();
        match system.solve(&targets) {
            Ok(solved) => warp = Some(solved),
            Err(_) => break,
        }
    }
    Some(Fitted {
        warp: warp?,
        fiducials: fiducials.template.to_vec(),
    })
}

/// What a control's pairing reads off the scan.
struct ScanSide<'a> {
    scan: &'a AlignedScan<'a>,
    /// Vertices on the scan's border.
    border: Vec<bool>,
}

impl<'a> ScanSide<'a> {
    fn of(scan: &'a AlignedScan<'a>) -> Self {
        Self {
            scan,
            border: scan.surface.topology().boundary_vertices(),
        }
    }

    /// Where the next warp should take `control`: the scan's closest point to where `carry`
    /// puts it, when near, facing alike and not at the scan's border (where the closest point
    /// of a control beyond the scan's end would be); else where `carry` puts it.
    fn pull(&self, carry: &impl Fn(Vec3) -> Vec3, control: &Control) -> Vec3 {
        let warped = carry(control.position);
        let warped_normal =
            (carry(control.position + control.normal * NORMAL_STEP) - warped).normalize_or_zero();
        let surface = self.scan.surface;
        let closest = surface.closest_point(warped);
        // A vertex on no triangle has no normal to compare (cleanup leaves none).
        let Some(&corners) = surface
            .topology()
            .triangles()
            .get(closest.triangle as usize)
        else {
            return warped;
        };
        let scan_normal = normal_at(self.scan.normals, corners, closest.barycentric);
        let near = closest.position.distance(warped) <= REACH;
        let inside = corners.iter().all(|&v| !self.border[v as usize]);
        if near && inside && scan_normal.dot(warped_normal) >= MIN_FACING {
            closest.position
        } else {
            warped
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::align::Similarity;
    use crate::surface::Surface;
    use crate::topology::Topology;

    /// A 12 cm square sheet (1 mm grid, facing +Z) with a Gaussian bump 1 cm high and 1 cm
    /// wide at `bump_x`, y = 6 cm.
    fn sheet(bump_x: f32, keep_x_below: f32) -> (Vec<Vec3>, Vec<[u32; 3]>) {
        let n = 121;
        let positions: Vec<Vec3> = (0..n * n)
            .map(|i| {
                let (x, y) = ((i % n) as f32 * 0.001, (i / n) as f32 * 0.001);
                let r2 = (x - bump_x).powi(2) + (y - 0.06).powi(2);
                Vec3::new(x, y, 0.01 * (-r2 / (2.0 * 0.01f32.powi(2))).exp())
            })
            .collect();
        let triangles: Vec<[u32; 3]> = (0..(n - 1) * n)
            .filter(|i| i % n != n - 1)
            .flat_map(|i| [[i, i + 1, i + n + 1], [i, i + n + 1, i + n]])
            .filter(|t| t.iter().all(|&v| positions[v as usize].x < keep_x_below))
            .collect();
        (positions, triangles)
    }

    /// The template sheet fitted to `scan`, its corners as fiducials found where they are.
    fn fitted(scan: (Vec<Vec3>, Vec<[u32; 3]>)) -> TemplateToScan {
        let (template, template_triangles) = sheet(0.06, 1.0);
        let region: Vec<u32> = (0..template.len() as u32).collect();
        let controls = controls(&template, &template_triangles, &region);
        let (positions, triangles) = scan;
        let topology = Topology::new(positions.len(), &triangles);
        let surface = Surface::new(&positions, &topology);
        let normals = vertex_normals(&positions, &triangles);
        let aligned = AlignedScan {
            surface: &surface,
            normals: &normals,
            curvature: &[],
            spacing: 0.001,
        };
        let corners = [
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(0.12, 0.0, 0.0),
            Vec3::new(0.0, 0.12, 0.0),
            Vec3::new(0.12, 0.12, 0.0),
        ];
        let fiducials = FiducialPairs {
            template: &corners,
            found: &corners,
            smoothing: 0.005,
        };
        let unwarped = TemplateToScan {
            similarity: Similarity::IDENTITY,
            warp: None,
            surface: None,
        };
        TemplateToScan {
            surface: fit(&aligned, &unwarped, &fiducials, &controls),
            ..unwarped
        }
    }

    #[test]
    fn the_template_follows_a_feature_the_fiducials_do_not_place() {
        // The scan's bump is 5 mm to the side of the template's; the fiducials, at the
        // corners, say nothing about it. The loose controls take the template's apex most
        // of the way (3.4 mm when this was written).
        let map = fitted(sheet(0.065, 1.0));
        let apex = map.apply(Vec3::new(0.06, 0.06, 0.01));
        let scan_apex = Vec3::new(0.065, 0.06, 0.01);
        assert!(apex.distance(scan_apex) < 0.0025, "{apex}");
        // The corners, fiducials, go where the fiducials say.
        let corner = map.apply(Vec3::ZERO);
        assert!(corner.length() < 1e-6, "{corner}");
    }

    #[test]
    fn a_large_region_gets_its_controls_farther_apart() {
        // A 12 cm sheet holds about 150 at 10 mm; a 1.2 m one would hold 100 times as many.
        let (small, triangles) = sheet(0.06, 1.0);
        let region: Vec<u32> = (0..small.len() as u32).collect();
        let count = controls(&small, &triangles, &region).len();
        assert!((100..=200).contains(&count), "{count}");
        let large: Vec<Vec3> = small.iter().map(|&p| p * 10.0).collect();
        let count = controls(&large, &triangles, &region).len();
        assert!(
            (MAX_CONTROLS / 2..=MAX_CONTROLS).contains(&count),
            "{count}"
        );
    }

    #[test]
    fn a_template_fitted_to_its_own_surface_stays_put_also_where_the_scan_ends() {
        // The scan is the template itself, cut off at x = 8 cm: the controls on it are
        // paired with themselves, and those beyond it hold.
        let map = fitted(sheet(0.06, 0.08));
        for p in [
            Vec3::new(0.06, 0.06, 0.01),
            Vec3::new(0.03, 0.09, 0.0),
            Vec3::new(0.11, 0.02, 0.0),
            Vec3::new(0.115, 0.1, 0.0),
        ] {
            assert!(map.apply(p).distance(p) < 1e-4, "{p} -> {}", map.apply(p));
        }
    }
}
