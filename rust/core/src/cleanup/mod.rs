//! Scan cleanup: section 2.2 of the seed paper, what makes a raw structured-light scan usable.
//!
//! A raw scan has isolated vertices, duplicate triangles, floating islands (hair, ear bits),
//! non-manifold edges and vertices in hair and eyelashes, narrow strips hanging on the border,
//! spike vertices near the border and holes (chin, nostrils, eyes). Each of those is one
//! module here, run in the paper's order by [`clean`]:
//!
//! 1. [`unreferenced`]: vertices no triangle uses (and those a later step isolates);
//! 2. [`coincident`]: vertices at the very same position (split at UV seams, or an STL's
//!    triangles) are welded (not in the paper);
//! 3. [`duplicates`]: the same triangle twice, and triangles without area;
//! 4. [`orientation`]: triangles wound against their neighbours are turned to agree (not in
//!    the paper, whose scans come wound one way);
//! 5. [`components`]: the large connected components hold the face (eq. 1 keeps only the
//!    largest; a depth camera parts a bust's head from its shoulders at the chin);
//! 6. [`nonmanifold_edges`]: edges with more than two faces keep the two largest facet sets
//!    (eq. 2);
//! 7. [`nonmanifold_vertices`]: bowties and "pyramids" lose their smaller fan;
//! 8. [`strips`]: narrow strips of hair or ear on the border are cut off at their neck;
//! 9. [`spikes`]: triangles near the border whose normal breaks from the inner rings;
//! 10. [`holes`]: every hole but the outer border is triangulated, refined and faired;
//! 11. [`normals`]: vertex normals of the clean mesh.
//!
//! Steps that remove triangles can split off new islands or pinch new bowties, so the
//! component and vertex-manifold steps run again after them. The working mesh keeps, for
//! every vertex and triangle, where it came from, so the result carries old -> new maps.

pub mod coincident;
pub mod components;
pub mod duplicates;
pub mod holes;
pub mod nonmanifold_edges;
pub mod nonmanifold_vertices;
pub mod normals;
pub mod orientation;
pub mod spikes;
pub mod strips;
pub mod unreferenced;
mod work;

#[cfg(test)]
mod tests;

use glam::Vec3;
use serde::Serialize;
use thiserror::Error;

use crate::error::MeshError;
use crate::mesh::Mesh;
pub use work::Work;

/// Thresholds of every step. Defaults are the paper's where it gives one (3 rings and
/// 30 degrees for spikes, a strip search range of about the square root of the loop length);
/// the others are ours, chosen so that a clean face loses nothing, and documented per field.
/// One test is ours only, and off by default: the spike's height (`spike_min_height`).
#[derive(Clone, Debug, PartialEq, Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CleanupOptions {
    /// A triangle whose area is below this fraction of the squared mean edge length is
    /// degenerate (a needle or a point). Scanners never make such triangles on purpose.
    pub degenerate_area_ratio: f32,
    /// Two fans at a non-manifold vertex are "comparable" when the smaller has at least this
    /// fraction of the larger's area; then the one whose outer polygon is smaller goes.
    pub comparable_fan_area_ratio: f32,
    /// Search range along a boundary loop, as a multiple of the square root of its length.
    pub strip_search_factor: f32,
    /// A pair of boundary vertices is a strip's neck when the way along the loop between
    /// them is at least this many times their distance in space.
    pub strip_min_ratio: f32,
    /// Only pairs at least this many edges apart along the loop are considered, so the
    /// ordinary corners of a border never count.
    pub strip_min_offset: usize,
    /// A cut-off part larger than this fraction of the mesh's triangles is not a strip.
    pub strip_max_fraction: f32,
    /// Look for strips on every boundary loop, not only on the outer one. Off by default:
    /// inner loops are holes, and filling a hole makes any strip across it surface again.
    pub strips_on_all_loops: bool,
    /// Rings of triangles next to the border checked for spikes.
    pub spike_rings: usize,
    /// Largest angle, in degrees, between a border triangle's normal and the normal
    /// extrapolated from the ring inside it.
    pub spike_max_angle_degrees: f32,
    /// A spike triangle also stands out of the surface: its corners spread along the inner
    /// ring's normal by more than this many of that ring's mean edge lengths. 0 (the
    /// default) is the seed's angle test alone, which on a noisy border takes tilted
    /// triangles of true surface for spikes; 1 keeps them, and cuts far fewer holes into the
    /// border, but is not the default yet: the accuracy benchmark's estimates are worse with
    /// it (see [`spikes`]).
    pub spike_min_height: f32,
    /// Fill holes (every boundary loop but the one with the longest border).
    pub fill_holes: bool,
    /// Holes with more border vertices than this are left open and reported: an opening
    /// that long is a missing part of the scan rather than a hole, and a patch over it would
    /// be invented surface, refined and faired at a cost that grows with its area.
    pub max_hole_vertices: usize,
    /// Refine the patch to the surrounding edge length and fair it (bi-Laplacian); when off,
    /// holes are only triangulated.
    pub fair_holes: bool,
}

impl Default for CleanupOptions {
    fn default() -> Self {
        Self {
            degenerate_area_ratio: 1e-6,
            comparable_fan_area_ratio: 0.5,
            strip_search_factor: 1.0,
            strip_min_ratio: 2.5,
            strip_min_offset: 3,
            strip_max_fraction: 0.05,
            strips_on_all_loops: false,
            spike_rings: 3,
            spike_max_angle_degrees: 30.0,
            spike_min_height: 0.0,
            fill_holes: true,
            max_hole_vertices: 800,
            fair_holes: true,
        }
    }
}

impl CleanupOptions {
    fn check(&self) -> Result<(), CleanupError> {
        let bad = |name: &'static str, value: f64, expected: &'static str| {
            Err(CleanupError::InvalidOption {
                name,
                value,
                expected,
            })
        };
        let finite_in = |v: f32, lo: f32, hi: f32| v.is_finite() && v >= lo && v <= hi;
        if !finite_in(self.degenerate_area_ratio, 0.0, 1.0) {
            return bad(
                "degenerate_area_ratio",
                self.degenerate_area_ratio as f64,
                "in [0, 1]",
            );
        }
        if !finite_in(self.comparable_fan_area_ratio, 0.0, 1.0) {
            return bad(
                "comparable_fan_area_ratio",
                self.comparable_fan_area_ratio as f64,
                "in [0, 1]",
            );
        }
        if !finite_in(self.strip_search_factor, 0.0, 1e3) {
            return bad(
                "strip_search_factor",
                self.strip_search_factor as f64,
                "in [0, 1000]",
            );
        }
        if !finite_in(self.strip_min_ratio, 1.0, 1e6) {
            return bad("strip_min_ratio", self.strip_min_ratio as f64, "at least 1");
        }
        if self.strip_min_offset < 2 {
            return bad(
                "strip_min_offset",
                self.strip_min_offset as f64,
                "at least 2",
            );
        }
        if !finite_in(self.strip_max_fraction, 0.0, 0.5) {
            return bad(
                "strip_max_fraction",
                self.strip_max_fraction as f64,
                "in [0, 0.5]",
            );
        }
        if !finite_in(self.spike_max_angle_degrees, 0.0, 180.0) {
            return bad(
                "spike_max_angle_degrees",
                self.spike_max_angle_degrees as f64,
                "in [0, 180]",
            );
        }
        if !finite_in(self.spike_min_height, 0.0, 1e3) {
            return bad(
                "spike_min_height",
                self.spike_min_height as f64,
                "in [0, 1000]",
            );
        }
        if self.max_hole_vertices < 3 || self.max_hole_vertices > 5000 {
            return bad(
                "max_hole_vertices",
                self.max_hole_vertices as f64,
                "in [3, 5000]",
            );
        }
        Ok(())
    }
}

/// Why a scan could not be cleaned.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum CleanupError {
    #[error(transparent)]
    OutOfMemory(#[from] crate::memory::OutOfMemory),

    #[error("cleanup option {name} is {value}, but it must be {expected}")]
    InvalidOption {
        name: &'static str,
        value: f64,
        expected: &'static str,
    },

    #[error(
        "nothing is left after {step}: every triangle of the scan was removed; \
         check that the file is a surface scan and not a point cloud or a soup of triangles"
    )]
    NothingLeft { step: &'static str },

    #[error(
        "the scan lies far from the origin: its coordinates reach {reach:.2e}, where 32-bit \
         floats are {step:.1e} apart, {share:.0}% of its typical edge length ({edge:.1e}), so \
         its shape is rounded away; move it to the origin and export it again (in Blender: \
         Object > Set Origin > Origin to Geometry)"
    )]
    FarFromOrigin {
        reach: f32,
        step: f32,
        edge: f32,
        share: f32,
    },

    #[error(
        "{percent:.1}% of the scan's edges are over {FAR_EDGE} times its median edge length \
         ({median:.3e}): its faces join vertices that lie far apart, as they do when a file's \
         faces refer to the wrong vertices (a vertex line lost or unreadable, or indices off \
         by one); check that the file opens as a surface in Blender"
    )]
    Scrambled { percent: f32, median: f32 },

    #[error("the cleaned mesh is invalid ({0}); this is a bug in fidmark, please report it")]
    Internal(MeshError),
}

/// Refuses a scan whose coordinates lie so far from the origin that 32-bit floats round
/// them to steps of a good share of its edges. Such a scan (a georeferenced one, or one
/// moved kilometres off in its own units) has lost its shape before fidmark sees it, and
/// every later step would fail in its own misleading way ("nothing is left after spike
/// triangles", "does not look like a face"). It is judged on the piece the cleanup keeps:
/// a stray vertex or island far off costs the scan nothing, since it is dropped anyway.
fn check_precision(work: &Work, edge: f32) -> Result<(), CleanupError> {
    let reach = work
        .triangles
        .iter()
        .flatten()
        .map(|&v| work.positions[v as usize].abs().max_element())
        .fold(0.0f32, f32::max);
    // The spacing of floats just below `reach` is at most this.
    let step = reach * f32::EPSILON;
    if step > MAX_ROUNDING_SHARE * edge {
        return Err(CleanupError::FarFromOrigin {
            reach,
            step,
            edge,
            share: 100.0 * step / edge,
        });
    }
    Ok(())
}

/// Refuses a scan whose faces join vertices far apart. A scanned surface's edges are all of
/// a size: on the benchmark's scans and james no more than 1 in 10,000 is over
/// [`FAR_EDGE`] times the median (spikes, bridged gaps). An OBJ whose first vertex line was
/// lost (read past as an unknown keyword, as a byte-order mark made it) has every face shifted
/// by one vertex: 11% of james's edges are, and the mesh is otherwise valid, so it would be
/// aligned, and once was given markers 9-22 mm off with confidence 1.
fn check_edges_join_neighbours(work: &Work, median: f32) -> Result<(), CleanupError> {
    let positions = &work.positions;
    let far = work
        .triangles
        .iter()
        .flat_map(|&[a, b, c]| [[a, b], [b, c], [c, a]])
        .filter(|&[a, b]| positions[a as usize].distance(positions[b as usize]) > FAR_EDGE * median)
        .count();
    let edges = 3 * work.triangles.len();
    if far as f64 > MAX_FAR_EDGES * edges as f64 {
        return Err(CleanupError::Scrambled {
            percent: 100.0 * far as f32 / edges as f32,
            median,
        });
    }
    Ok(())
}

/// See [`check_edges_join_neighbours`].
pub const FAR_EDGE: f32 = 10.0;
/// See [`check_edges_join_neighbours`]: a hundred times what real scans have, a fifth of what
/// a shifted james has.
const MAX_FAR_EDGES: f64 = 0.02;

/// See [`check_precision`]. A scan whose float spacing is 8% of its edges still gives the
/// same markers (the ICT scan moved 10^4 times its size off); at 80% it fails.
const MAX_ROUNDING_SHARE: f32 = 0.2;

/// The median length of the triangles' first edges (None when it is zero: degenerate
/// meshes are left to the steps that remove them).
fn median_edge_length(work: &Work) -> Option<f32> {
    let positions = &work.positions;
    let mut lengths: Vec<f32> = work
        .triangles
        .iter()
        .map(|&[a, b, _]| positions[a as usize].distance(positions[b as usize]))
        .collect();
    if lengths.is_empty() {
        return None;
    }
    let middle = lengths.len() / 2;
    let (_, &mut median, _) = lengths.select_nth_unstable_by(middle, f32::total_cmp);
    (median > 0.0).then_some(median)
}

/// What one step found and removed.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct StepReport {
    pub step: &'static str,
    /// Defects found: vertices, triangles, edges, strips... as the step counts them.
    pub found: usize,
    pub triangles_removed: usize,
}

/// Holes found, filled and left open.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct HoleReport {
    /// Boundary loops before filling, the outer border included.
    pub boundary_loops: usize,
    pub filled: usize,
    /// Holes left open, each with its border vertex count and why.
    pub skipped: Vec<SkippedHole>,
    pub vertices_added: usize,
    pub triangles_added: usize,
    /// Largest angle, in degrees, between the normals of two neighbouring patch triangles.
    pub max_patch_normal_angle_degrees: f32,
    /// Patches that still fold after the membrane fallback and the rim's repair (see
    /// `holes`):
    /// neighbouring normals more than 30 degrees apart, and farther apart than those of the
    /// mesh's triangles at the hole's border (a small hole in an ear's rim is as sharp as the
    /// rim). On scans this is at the patch's rim, where the border is jagged (59 of 1,806
    /// patches on 12 of bench/accuracy's synthetic scans, none on james); on a mesh whose
    /// surface turns back on itself around a hole, as a lining behind an eyelid or a lip
    /// does, inside the patch too.
    pub folded: usize,
    /// The largest angle between neighbouring normals inside the patches' rims: between
    /// two patch triangles neither of which has a vertex on the hole's border. A rim
    /// triangle's shape is partly the border's (a jagged or needle-sharp border makes any
    /// patch sharp there); inside the rim the shape is the fairing's alone.
    pub max_patch_inside_normal_angle_degrees: f32,
    /// Patches that fold inside their rims (the same test as `folded`, over the triangles
    /// that do not touch the border).
    pub folded_inside: usize,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SkippedHole {
    pub border_vertices: usize,
    pub reason: String,
}

/// Counts per step and in all.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct CleanupReport {
    pub input_vertices: usize,
    pub input_triangles: usize,
    pub output_vertices: usize,
    pub output_triangles: usize,
    pub steps: Vec<StepReport>,
    /// Input vertices not in the clean mesh, in per cent of the input's.
    pub vertices_removed_percent: f64,
    /// Input triangles not in the clean mesh, in per cent of the input's.
    pub faces_removed_percent: f64,
    pub holes: HoleReport,
    pub output_components: usize,
    /// Triangles of the largest separate piece the cleanup dropped (0 when none was).
    pub largest_piece_removed: usize,
    pub output_boundary_loops: usize,
    pub output_non_manifold_edges: usize,
    pub output_non_manifold_vertices: usize,
}

/// Marks a vertex or triangle of the clean mesh that no input element became (hole fill).
pub const NEW: u32 = u32::MAX;
/// Marks an input vertex or triangle that is not in the clean mesh.
pub const REMOVED: u32 = u32::MAX;

/// The clean mesh and how it relates to the input.
#[derive(Clone, Debug)]
pub struct Cleaned {
    /// A triangle mesh (one polygon per triangle), with per-corner UVs when the input had them.
    pub mesh: Mesh,
    /// Area-weighted unit normal of every clean vertex.
    pub normals: Vec<Vec3>,
    /// For each input vertex, its index in the clean mesh, or [`REMOVED`]; a vertex welded
    /// into another at the same position maps where that one does.
    pub vertex_map: Vec<u32>,
    /// For each input triangle (`Mesh::triangles` of the input), its clean index or [`REMOVED`].
    pub triangle_map: Vec<u32>,
    /// For each clean vertex, the input vertex it is, or [`NEW`] for a hole-fill vertex.
    pub vertex_origin: Vec<u32>,
    /// For each clean triangle, the input triangle it is, or [`NEW`] for a hole-fill triangle.
    pub triangle_origin: Vec<u32>,
    pub report: CleanupReport,
}

/// Runs every cleanup step on a scan. The steps run on the scan scaled by a power of two to a
/// size of about one ([`Mesh::working_unit`]: exact, and the same numbers at every scale), and
/// the clean mesh is scaled back.
pub fn clean(mesh: &Mesh, options: &CleanupOptions) -> Result<Cleaned, CleanupError> {
    crate::memory::check_room(mesh.triangle_count())?;
    let unit = mesh.working_unit();
    if unit == 1.0 {
        return clean_in_working_units(mesh, options);
    }
    match clean_in_working_units(&mesh.scaled(1.0 / unit), options) {
        Ok(mut cleaned) => {
            cleaned.mesh = cleaned.mesh.scaled(unit);
            Ok(cleaned)
        }
        Err(error) => Err(error.in_units_of(unit)),
    }
}

impl CleanupError {
    /// The error of a scan divided by `unit`, for the scan itself.
    fn in_units_of(self, unit: f32) -> Self {
        match self {
            CleanupError::FarFromOrigin {
                reach,
                step,
                edge,
                share,
            } => CleanupError::FarFromOrigin {
                reach: reach * unit,
                step: step * unit,
                edge: edge * unit,
                share,
            },
            CleanupError::Scrambled { percent, median } => CleanupError::Scrambled {
                percent,
                median: median * unit,
            },
            other => other,
        }
    }
}

fn clean_in_working_units(mesh: &Mesh, options: &CleanupOptions) -> Result<Cleaned, CleanupError> {
    options.check()?;
    let mut work = Work::from_mesh(mesh);
    let mut report = CleanupReport {
        input_vertices: mesh.vertex_count(),
        input_triangles: mesh.triangle_count(),
        ..Default::default()
    };
    let mut removed = |work: &mut Work, step: &'static str, found: usize, keep: Vec<bool>| {
        let before = work.triangles.len();
        work.retain_triangles(&keep);
        report.steps.push(StepReport {
            step,
            found,
            triangles_removed: before - work.triangles.len(),
        });
        if work.triangles.is_empty() {
            Err(CleanupError::NothingLeft { step })
        } else {
            Ok(())
        }
    };

    let mut largest_piece_removed = 0;
    let unreferenced_at_input = unreferenced::count(&work);
    let all = vec![true; work.triangles.len()];
    removed(
        &mut work,
        "unreferenced vertices",
        unreferenced_at_input,
        all,
    )?;
    let (welded, keep) = coincident::weld(&mut work);
    removed(&mut work, "vertices at one position, welded", welded, keep)?;
    let (found, keep) = duplicates::find(&work, options);
    removed(&mut work, "duplicate and degenerate triangles", found, keep)?;
    let (found, turned) = orientation::disagreeing(&work);
    work.turn(&turned);
    let all = vec![true; work.triangles.len()];
    removed(
        &mut work,
        "triangles wound against their neighbours",
        found,
        all,
    )?;
    // The steps that walk the border (strips, holes) go along its faces' orientation, and
    // where a loop starts and which way it runs decides between necks and triangulations that
    // come out alike: james wound the other way lost 129 triangles to strips instead of 94,
    // and its fiducials moved by up to 0.7 mm. A scan does not choose its winding, so the
    // steps see the triangles wound outward, and the input's winding is given back at the end.
    let inward = work.wound_inward();
    if inward {
        work.turn_round();
    }
    let (dropped, keep) = components::large(&work);
    largest_piece_removed = largest_piece_removed.max(dropped.largest);
    removed(&mut work, "small components", dropped.count, keep)?;
    // Both checks measure the scan by its median edge (None: all degenerate, which the later
    // steps remove).
    if let Some(median) = median_edge_length(&work) {
        check_precision(&work, median)?;
        check_edges_join_neighbours(&work, median)?;
    }
    let (found, keep) = nonmanifold_edges::resolve(&work);
    removed(&mut work, "non-manifold edges", found, keep)?;
    let (found, keep, unresolved) = nonmanifold_vertices::resolve(&work, options, None);
    removed(&mut work, "non-manifold vertices", found, keep)?;
    // From here on a bowtie can only be pinched at a vertex of a removed triangle (or be
    // one the rounds above left): those are the only ones the second pass looks at.
    let mut pinched = unresolved;
    let (dropped, keep) = components::large(&work);
    largest_piece_removed = largest_piece_removed.max(dropped.largest);
    pinched.extend(vertices_removed(&work, &keep));
    removed(&mut work, "components split off", dropped.count, keep)?;
    let (found, keep) = strips::cut(&work, options);
    pinched.extend(vertices_removed(&work, &keep));
    removed(&mut work, "narrow boundary strips", found, keep)?;
    let (found, keep) = spikes::find(&work, options);
    pinched.extend(vertices_removed(&work, &keep));
    removed(&mut work, "spike triangles near the border", found, keep)?;
    // Cutting strips and spikes can pinch the border into bowties and cut off islands.
    pinched.sort_unstable();
    pinched.dedup();
    let (found, keep, _) = nonmanifold_vertices::resolve(&work, options, Some(&pinched));
    removed(
        &mut work,
        "non-manifold vertices left by border removals",
        found,
        keep,
    )?;
    let (dropped, keep) = components::large(&work);
    largest_piece_removed = largest_piece_removed.max(dropped.largest);
    removed(
        &mut work,
        "components split off by border removals",
        dropped.count,
        keep,
    )?;

    report.largest_piece_removed = largest_piece_removed;
    if options.fill_holes {
        report.holes = holes::fill_all(&mut work, options);
    }
    // The welded vertices' copies are unused too, and were counted when welded.
    let isolated = unreferenced::count(&work) - unreferenced_at_input - welded;
    report.steps.push(StepReport {
        step: "vertices isolated by the steps above",
        found: isolated,
        triangles_removed: 0,
    });
    finish(mesh, work, report, inward)
}

/// The vertices of the triangles `keep` drops.
fn vertices_removed<'a>(work: &'a Work, keep: &'a [bool]) -> impl Iterator<Item = u32> + 'a {
    work.triangles
        .iter()
        .zip(keep)
        .filter(|&(_, &k)| !k)
        .flat_map(|(t, _)| *t)
}

/// Drops unused vertices, builds the clean mesh, its normals, maps and final counts. With
/// `inward`, the steps worked on the triangles turned round, and they are turned back.
fn finish(
    input: &Mesh,
    mut work: Work,
    mut report: CleanupReport,
    inward: bool,
) -> Result<Cleaned, CleanupError> {
    // The final counts read the working mesh's topology (kept up to date by every step,
    // the hole filler included): dropping the unused vertices changes none of them. The
    // clean mesh and its normals are built meanwhile.
    let topology = work.take_topology();
    let (counts, built) = rayon::join(
        || OutputCounts::of(&topology),
        || -> Result<_, CleanupError> {
            // The counts do not depend on the winding: the triangles can be turned back.
            if inward {
                work.turn_round();
            }
            let vertex_origin = unreferenced::compact(&mut work);
            let mesh = work.to_mesh().map_err(CleanupError::Internal)?;
            let normals = normals::vertex_normals(mesh.positions(), mesh.triangles());
            Ok((vertex_origin, mesh, normals))
        },
    );
    let (vertex_origin, mesh, normals) = built?;

    let mut vertex_map = vec![REMOVED; input.vertex_count()];
    for (new, &old) in vertex_origin.iter().enumerate() {
        if old != NEW {
            vertex_map[old as usize] = new as u32;
        }
    }
    // A welded vertex is where the vertex it was welded into is.
    if let Some(into) = &work.welded_into {
        for (v, &w) in into.iter().enumerate() {
            if w as usize != v {
                vertex_map[v] = vertex_map[w as usize];
            }
        }
    }
    let triangle_origin = work.triangle_origin.clone();
    let mut triangle_map = vec![REMOVED; input.triangle_count()];
    for (new, &old) in triangle_origin.iter().enumerate() {
        if old != NEW {
            triangle_map[old as usize] = new as u32;
        }
    }
    let percent = |kept: usize, total: usize| 100.0 * (total - kept) as f64 / total.max(1) as f64;
    let kept_vertices = vertex_origin.iter().filter(|&&o| o != NEW).count();
    let kept_triangles = triangle_origin.iter().filter(|&&o| o != NEW).count();
    report.vertices_removed_percent = percent(kept_vertices, input.vertex_count());
    report.faces_removed_percent = percent(kept_triangles, input.triangle_count());
    report.output_vertices = mesh.vertex_count();
    report.output_triangles = mesh.triangle_count();
    report.output_components = counts.components;
    report.output_boundary_loops = counts.boundary_loops;
    report.output_non_manifold_edges = counts.non_manifold_edges;
    report.output_non_manifold_vertices = counts.non_manifold_vertices;
    Ok(Cleaned {
        mesh,
        normals,
        vertex_map,
        triangle_map,
        vertex_origin,
        triangle_origin,
        report,
    })
}

/// What the report says about the clean mesh's topology.
struct OutputCounts {
    components: usize,
    boundary_loops: usize,
    non_manifold_edges: usize,
    non_manifold_vertices: usize,
}

impl OutputCounts {
    fn of(topology: &crate::topology::Topology) -> Self {
        let (components, (boundary_loops, non_manifold_edges)) = rayon::join(
            || topology.components().count(),
            || {
                (
                    topology.boundary_loops().len(),
                    topology.non_manifold_edges().len(),
                )
            },
        );
        Self {
            components,
            boundary_loops,
            non_manifold_edges,
            non_manifold_vertices: topology.non_manifold_vertices().len(),
        }
    }
}
