//! The whole method, scan in, marker positions out: cleanup, alignment to the template,
//! fiducials, self-checks of what was found ([`crate::checks`]), marker transfer. Every result
//! is reported in the scan's own coordinates and in the input mesh's own numbering, so a caller
//! can put it straight back on what it passed in.

use std::time::Instant;

use glam::Vec3;
use serde::Serialize;
use thiserror::Error;

use crate::align::target::PointTree;
use crate::align::{
    self, AlignError, AlignParams, AlignTarget, Alignment, AlignmentReport, Ball, CoverageTest,
    Similarity,
};
use crate::checks::{self, Checks};
use crate::cleanup::{self, Cleaned, CleanupError, CleanupOptions, CleanupReport, NEW};
use crate::curvature::{self, Curvature};
use crate::fiducials::{self, AlignedScan, Found};
use crate::memory::{self, OutOfMemory};
use crate::mesh::Mesh;
use crate::pieces;
use crate::surface::{Surface, SurfacePoint};
use crate::template::Template;
use crate::topology::Topology;
use crate::transfer::{self, Placed, Projection};

/// How an estimate runs.
#[derive(Clone, Debug, PartialEq)]
pub struct EstimateOptions {
    /// The template's marker set to place.
    pub markers: String,
    /// Run the cleanup first (leave it on for raw scans; off for meshes known to be one clean
    /// manifold piece, such as a retopologised head).
    pub clean: bool,
    pub cleanup: CleanupOptions,
    pub align: AlignParams,
    /// Fit the warped template to the scan's surface between the fiducials
    /// (`transfer::surface_fit`); off, markers follow the fiducials' warp alone, as in the
    /// paper.
    pub surface_fit: bool,
}

impl Default for EstimateOptions {
    fn default() -> Self {
        Self {
            markers: "mocap".into(),
            clean: true,
            cleanup: CleanupOptions::default(),
            align: AlignParams::default(),
            surface_fit: true,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Error)]
pub enum EstimateError {
    #[error("the template has no marker set '{name}' (it has: {available})")]
    UnknownMarkerSet { name: String, available: String },

    #[error("cleanup failed: {0}")]
    Cleanup(#[from] CleanupError),

    #[error("alignment failed: {0}")]
    Align(#[from] AlignError),

    #[error("this does not look like a face: {reason}")]
    NotAFace { reason: String },

    #[error(
        "the markers would be wrong: {reason}; the scan may show too little of the face, or \
         the face turned away from where the alignment put it"
    )]
    Doubtful { reason: String },

    #[error(transparent)]
    OutOfMemory(#[from] OutOfMemory),

    #[error(
        "{reason}; the scan is about {times:.1} times the size of a head and the face was not \
         found in it: if it holds more than a head (shoulders, a body), cut the head and neck \
         out of it and estimate that"
    )]
    AroundAHead {
        times: f64,
        reason: Box<EstimateError>,
    },

    #[error(
        "the scan is {pieces} separate pieces and cleanup keeps only the largest, which has \
         {vertices} vertices, too few to align (it takes {needed}); if the scan is a soup of \
         unconnected triangles, weld its vertices first (in Blender: Merge by Distance)"
    )]
    InPieces {
        pieces: usize,
        vertices: usize,
        needed: usize,
    },
}

/// A marker or fiducial on the scan.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ScanPoint {
    pub name: String,
    /// In the scan's own coordinates.
    pub position: [f32; 3],
    /// The input polygon it lies on, or -1 on a hole-fill patch.
    pub face: i64,
    /// The input vertices of the triangle it lies on (-1 for vertices the cleanup added).
    pub face_vertices: [i64; 3],
    /// Weights of `face_vertices`.
    pub barycentric: [f32; 3],
    /// The closest input vertex that is part of the clean scan.
    pub vertex: i64,
    /// 0..1.
    pub confidence: f32,
    /// The scan has no surface where the point belongs (it lies beyond a crop or over a
    /// hole); `position` is then the nearest point where the scan ends.
    pub off_scan: bool,
}

/// Milliseconds spent in each stage.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Timings {
    pub cleanup: f64,
    pub align: f64,
    pub curvature: f64,
    pub fiducials: f64,
    pub markers: f64,
    pub total: f64,
}

/// The estimate, ready to serialise (`fidmark estimate --json`).
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    /// 0..1: the alignment's confidence and the checks', the weaker.
    pub confidence: f64,
    pub markers: Vec<ScanPoint>,
    /// Names of the markers that fell off the scan (see [`ScanPoint::off_scan`]).
    pub off_scan: Vec<String>,
    pub fiducials: Vec<ScanPoint>,
    pub transform: AlignmentReport,
    pub checks: Checks,
    pub cleanup: Option<CleanupReport>,
    /// See [`Estimate::warnings`].
    pub warnings: Vec<String>,
    pub timings_ms: Timings,
}

/// Everything an estimate produces.
#[derive(Clone, Debug)]
pub struct Estimate {
    pub marker_set: String,
    pub markers: Vec<ScanPoint>,
    pub fiducials: Vec<ScanPoint>,
    pub alignment: Alignment,
    /// The self-checks of the fiducials found ([`crate::checks`]).
    pub checks: Checks,
    /// The cleaned scan in the scan's coordinates, with its maps to the input.
    pub cleaned: Cleaned,
    /// None when the cleanup was switched off.
    pub cleanup: Option<CleanupReport>,
    /// What the user should know though the markers were placed: another piece of the scan
    /// that could be a second face ([`crate::pieces`]).
    pub warnings: Vec<String>,
    pub timings_ms: Timings,
}

impl Estimate {
    /// The JSON of [`Estimate::report`] (`fidmark estimate --json`).
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(&self.report()).expect("the report holds only plain data")
    }

    /// 0..1: how far the result can be trusted, the alignment's confidence and the checks',
    /// the weaker.
    pub fn confidence(&self) -> f64 {
        self.alignment.confidence.min(self.checks.confidence)
    }

    /// Names of the markers that fell off the scan.
    pub fn off_scan(&self) -> Vec<String> {
        self.markers
            .iter()
            .filter(|m| m.off_scan)
            .map(|m| m.name.clone())
            .collect()
    }

    pub fn report(&self) -> Report {
        Report {
            confidence: self.confidence(),
            markers: self.markers.clone(),
            off_scan: self.off_scan(),
            fiducials: self.fiducials.clone(),
            transform: self.alignment.report(),
            checks: self.checks.clone(),
            cleanup: self.cleanup.clone(),
            warnings: self.warnings.clone(),
            timings_ms: self.timings_ms.clone(),
        }
    }
}

/// Below this, an alignment's pose is not trusted enough to look for fiducials.
const MIN_FIDUCIALS: usize = 6;

/// The pipeline. `progress` is told the name of each stage as it starts.
///
/// It runs on the scan scaled by a power of two to a size of about one ([`Mesh::working_unit`]),
/// and the results are scaled back: a power of two changes no digit of a float, only its
/// exponent, so every stage sees the same numbers whatever the scan's units, and the few
/// absolute tolerances they have (a degenerate area, a float's smallest step) mean the same
/// at every scale. Without it the spike step removed 499 triangles of james at scales up to
/// 1e8, 694 at 1e9 and none from 1e10, and at 1e20 squared lengths overflowed and james got a
/// marker 14.6 mm off.
pub fn estimate(
    scan: &Mesh,
    template: &Template,
    options: &EstimateOptions,
    progress: &mut dyn FnMut(&str),
) -> Result<Estimate, EstimateError> {
    memory::check_room(scan.triangle_count())?;
    let unit = scan.working_unit();
    if unit == 1.0 {
        return estimate_in_working_units(scan, template, options, progress);
    }
    let working = scan.scaled(1.0 / unit);
    let estimate = estimate_in_working_units(&working, template, options, progress)?;
    Ok(estimate.in_units_of(unit))
}

impl Estimate {
    /// The estimate of a scan divided by `unit`, for the scan itself.
    fn in_units_of(mut self, unit: f32) -> Self {
        let scale = |p: [f32; 3]| p.map(|c| c * unit);
        for point in self.markers.iter_mut().chain(self.fiducials.iter_mut()) {
            point.position = scale(point.position);
        }
        let alignment = &mut self.alignment;
        alignment.scan_to_template.scale /= f64::from(unit);
        alignment.template_to_scan.scale *= f64::from(unit);
        alignment.template_to_scan.translation *= f64::from(unit);
        self.cleaned.mesh = self.cleaned.mesh.scaled(unit);
        self
    }
}

/// [`estimate`] on the scan in its working units.
fn estimate_in_working_units(
    scan: &Mesh,
    template: &Template,
    options: &EstimateOptions,
    progress: &mut dyn FnMut(&str),
) -> Result<Estimate, EstimateError> {
    let started = Instant::now();
    let mut timings = Timings::default();
    let mut lap = {
        let mut last = Instant::now();
        move || {
            let ms = last.elapsed().as_secs_f64() * 1e3;
            last = Instant::now();
            ms
        }
    };
    let set =
        template
            .marker_set(&options.markers)
            .ok_or_else(|| EstimateError::UnknownMarkerSet {
                name: options.markers.clone(),
                available: template
                    .marker_sets
                    .iter()
                    .map(|s| s.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
            })?;

    progress("cleanup");
    let cleaned = if options.clean {
        cleanup::clean(scan, &options.cleanup)?
    } else {
        as_is(scan)
    };
    let report = options.clean.then(|| cleaned.report.clone());
    if options.clean {
        enough_left_to_align(scan, &cleaned.mesh)?;
    }
    timings.cleanup = lap();

    progress("align");
    let face = face_region(template);
    let topology = Topology::new(cleaned.mesh.vertex_count(), cleaned.mesh.triangles());
    let mut features = StageTimes::default();
    let posed = pose_on_template(
        cleaned.mesh.positions(),
        template,
        &face,
        &options.align,
        &mut |alignment| {
            pose(
                &cleaned.mesh,
                &topology,
                template,
                alignment,
                &mut features,
                progress,
            )
        },
    )?;
    timings.align = lap() - features.curvature - features.fiducials;
    timings.curvature = features.curvature;
    timings.fiducials = features.fiducials;
    let Posed {
        alignment,
        positions,
        normals,
        curvature,
        spacing,
        tree,
        found,
        checks,
    } = posed;
    let surface = Surface::with_tree(&positions, &topology, tree);
    let aligned = AlignedScan {
        surface: &surface,
        normals: &normals,
        curvature: &curvature,
        spacing,
    };

    progress("markers");
    let region = options.surface_fit.then_some(face.as_slice());
    let map = transfer::fit(&aligned, template, &found, region).ok_or_else(|| {
        EstimateError::NotAFace {
            reason: "the fiducial points found do not fit the template's".into(),
        }
    })?;
    let placed = transfer::place_markers(&aligned, template, set, &found, &map);
    let warnings = pieces::warnings(&topology, &positions, &placed, report.as_ref());
    let scan_side = ScanSide::new(&cleaned, scan);
    let trust = alignment.confidence.min(checks.confidence) as f32;
    let markers = placed.iter().map(|p| scan_side.point(p, trust)).collect();
    let fiducials = found
        .iter()
        .map(|f| scan_side.point(&fiducial_as_placed(&surface, f), trust))
        .collect();
    timings.markers = lap();
    timings.total = started.elapsed().as_secs_f64() * 1e3;

    Ok(Estimate {
        marker_set: set.name.clone(),
        markers,
        fiducials,
        alignment,
        checks,
        cleaned,
        cleanup: report,
        warnings,
        timings_ms: timings,
    })
}

/// Cleanup keeps the large connected pieces of a scan (seed eq. 1: the largest). When the
/// scan is all separate pieces, as a soup of unwelded triangles is, that is a triangle or two, and
/// the alignment's own complaint ("the scan has 3 points") would not say why a scan of
/// millions of vertices has 3, nor what to do about it. (The pieces are only counted on this
/// path, where the estimate is over anyway.)
fn enough_left_to_align(scan: &Mesh, cleaned: &Mesh) -> Result<(), EstimateError> {
    if cleaned.vertex_count() >= align::MIN_SCAN_POINTS {
        return Ok(());
    }
    let pieces = Topology::new(scan.vertex_count(), scan.triangles())
        .components()
        .count();
    if pieces > 1 {
        return Err(EstimateError::InPieces {
            pieces,
            vertices: cleaned.vertex_count(),
            needed: align::MIN_SCAN_POINTS,
        });
    }
    Ok(())
}

/// Poses the scan on the template: the global search against the template's face region,
/// the right start for a face-only scan, then the pose settled on the face alone
/// ([`align::focus`]). A scan of the whole head and neck starts too small against the face
/// region (its RMS radius is the head's), so when that fails the search is run against the
/// whole template too; and when that fails as well, the scan may hold much more than a head
/// (shoulders, a body), and the head is looked for in balls cut from it ([`find_the_head`]).
///
/// A pose is taken only when `judge` finds the fiducials on it and they pass their checks: a
/// whole head's neck can pull the whole-template fit into a pose that passes the alignment's
/// own tests and still puts the template's eyes beside the scan's (whole_head, upper_body and
/// full_body actor 2: "only 4 of 18 fiducial points were found"), and the next way of
/// searching finds the head. When no pose is taken, the refusal is the most confident
/// pose's.
fn pose_on_template(
    scan: &[Vec3],
    template: &Template,
    face_region: &[u32],
    params: &AlignParams,
    judge: &mut dyn FnMut(Alignment) -> Result<Posed, EstimateError>,
) -> Result<Posed, EstimateError> {
    let mut trials = Trials::default();
    let face = AlignTarget::from_mesh(&template.mesh, Some(face_region))?;
    let searched = align::align(scan, &face, params)?;
    // The face target serves the settle too, its coverage judged on the face's core.
    let settle = Settle {
        target: face.with_coverage_of(&face_core(template), CoverageTest::FACE_CORE)?,
        head: template_ball(template),
    };
    let first = settle.from(scan, &searched, align::FOCUS_ROUNDS, params)?;
    if let Some(posed) = trials.judge(first, judge) {
        return Ok(posed);
    }
    let head = AlignTarget::from_mesh(&template.mesh, None)?;
    let second = settle.from(
        scan,
        &align::align(scan, &head, params)?,
        align::FOCUS_ROUNDS,
        params,
    )?;
    if let Some(posed) = trials.judge(second, judge) {
        return Ok(posed);
    }
    match find_the_head(scan, &head, &settle, params, &mut trials, judge)? {
        Some(posed) => Ok(posed),
        None => {
            let times = trials
                .scale
                .map(|(_, scale)| heads_across(scan, &settle.head, scale));
            let refusal = trials.refusal();
            Err(match times {
                Some(times) if times >= MORE_THAN_A_HEAD => EstimateError::AroundAHead {
                    times,
                    reason: Box::new(refusal),
                },
                _ => refusal,
            })
        }
    }
}

/// A scan this many times the template head's size holds more than a head (an upper body is
/// about 2.3, a full body 7): when the face is not found in it, the refusal says so, for the
/// reason a face was not found is then most likely all that surrounds it.
const MORE_THAN_A_HEAD: f64 = 2.0;

/// How many times the template head's radius the scan's is, at `scale` (scan to template).
fn heads_across(scan: &[Vec3], head: &Ball, scale: f64) -> f64 {
    f64::from(Ball::around(scan).radius) * scale / f64::from(head.radius)
}

/// The poses [`pose_on_template`] tried and did not take: the most confident that failed the
/// alignment's tests, and the most confident that passed them but not the judge, with why.
#[derive(Default)]
struct Trials {
    failed: Option<Alignment>,
    judged: Option<(f64, EstimateError)>,
    /// The scale (scan to template) of the most confident pose tried, and its confidence.
    scale: Option<(f64, f64)>,
}

impl Trials {
    /// The pose as `judge` takes it, or None (and it is remembered).
    fn judge(
        &mut self,
        alignment: Alignment,
        judge: &mut dyn FnMut(Alignment) -> Result<Posed, EstimateError>,
    ) -> Option<Posed> {
        if self.scale.is_none_or(|(c, _)| alignment.confidence > c) {
            self.scale = Some((alignment.confidence, alignment.scan_to_template.scale));
        }
        if !alignment.success {
            self.failed = Some(match self.failed.take() {
                Some(before) => more_confident(before, alignment),
                None => alignment,
            });
            return None;
        }
        let confidence = alignment.confidence;
        match judge(alignment) {
            Ok(posed) => Some(posed),
            Err(why) => {
                self.doubt(confidence, why);
                None
            }
        }
    }

    /// A pose the judge took that is still not trusted, with why.
    fn doubt(&mut self, confidence: f64, why: EstimateError) {
        if self.judged.as_ref().is_none_or(|(c, _)| confidence > *c) {
            self.judged = Some((confidence, why));
        }
    }

    /// Why no pose was taken: the judge's word on the most confident pose it saw, or else
    /// the alignment's problems with the most confident pose.
    fn refusal(self) -> EstimateError {
        match (self.judged, self.failed) {
            (Some((_, why)), _) => why,
            (None, Some(failed)) => EstimateError::NotAFace {
                reason: failed.problems.join("; "),
            },
            (None, None) => EstimateError::NotAFace {
                reason: "no pose of the template fits the scan".into(),
            },
        }
    }
}

/// The scan posed on the template by one alignment, and the fiducials found on it.
struct Posed {
    alignment: Alignment,
    /// The cleaned scan's vertices in template space.
    positions: Vec<Vec3>,
    normals: Vec<Vec3>,
    curvature: Vec<Curvature>,
    /// Mean edge length, in template units.
    spacing: f32,
    /// The k-d tree of `positions` the fiducials were found with, kept for the markers.
    tree: PointTree,
    found: Vec<Found>,
    checks: Checks,
}

/// Milliseconds spent on curvature and fiducials, over every pose tried.
#[derive(Default)]
struct StageTimes {
    curvature: f64,
    fiducials: f64,
}

/// The scan posed by `alignment`: its curvature, its fiducials, and their checks. Refused
/// when too few fiducials are found or they fail the checks.
fn pose(
    scan: &Mesh,
    topology: &Topology,
    template: &Template,
    alignment: Alignment,
    times: &mut StageTimes,
    progress: &mut dyn FnMut(&str),
) -> Result<Posed, EstimateError> {
    progress("curvature");
    let started = Instant::now();
    let to_template = alignment.scan_to_template;
    let positions: Vec<Vec3> = scan
        .positions()
        .iter()
        .map(|&p| to_template.apply(p))
        .collect();
    let (normals, inward) = outward_normals(&positions, topology, &face_ball(template));
    let curvature = outward_curvature(&positions, topology, inward);
    times.curvature += started.elapsed().as_secs_f64() * 1e3;

    progress("fiducials");
    let started = Instant::now();
    let spacing = mean_edge_length(&positions, topology);
    let surface = Surface::new(&positions, topology);
    let found = find_fiducials(
        &AlignedScan {
            surface: &surface,
            normals: &normals,
            curvature: &curvature,
            spacing,
        },
        template,
    );
    let tree = surface.into_tree();
    times.fiducials += started.elapsed().as_secs_f64() * 1e3;
    let found_count = found.iter().filter(|f| f.confidence > 0.0).count();
    if found_count < MIN_FIDUCIALS {
        return Err(EstimateError::NotAFace {
            reason: format!(
                "only {found_count} of {} fiducial points were found on the scan",
                found.len()
            ),
        });
    }
    let checks = checks::check(template, &found);
    if checks.confidence < 0.5 {
        return Err(EstimateError::Doubtful {
            reason: checks.problems.join("; "),
        });
    }
    Ok(Posed {
        alignment,
        positions,
        normals,
        curvature,
        spacing,
        tree,
        found,
        checks,
    })
}

/// The template side of [`align::focus`]: the target the pose is settled on (coverage judged
/// on the face's core) and the ball cut from the scan round the whole template head, which
/// leaves out shoulders and bodies and gets the scale right. (A second round on the front of
/// the head only, tried after it, took james's points 17-67 from 3.8 to 5.0%.)
struct Settle {
    target: AlignTarget,
    head: Ball,
}

impl Settle {
    /// The pose from `start` settled on the head's ball, cutting it again for at most
    /// `rounds` rounds (one is enough to rank the starts of [`find_the_head`]).
    fn from(
        &self,
        scan: &[Vec3],
        start: &Alignment,
        rounds: usize,
        params: &AlignParams,
    ) -> Result<Alignment, AlignError> {
        align::focus(scan, &self.target, start, &self.head, rounds, params)
    }
}

fn more_confident(a: Alignment, b: Alignment) -> Alignment {
    if b.confidence > a.confidence { b } else { a }
}

/// How confident a pose [`find_the_head`] finds must be (the alignment's and the checks', the
/// weaker) to be taken.
const HEAD_FOUND: f64 = 0.9;

/// The head in a scan that holds much more ([`align::locate`]): the contents of every ball that
/// may hold the head are aligned on their own with a quicker search, and the fits that look
/// like a face are settled on the whole scan and judged. The first pose taken that is
/// [`HEAD_FOUND`] confident is the answer. One less confident is not taken: of the many balls
/// tried, one may hold a part of a head that passes for a face (low_res held actor00: 86 mm
/// off, alignment confidence 0.86, the checks' 0.74, was taken when any judged pose was).
/// Every pose is judged, not only the most confident: the back of a whole head can fit the
/// face as well as the face does (whole_head actor 2: alignment confidence 0.99, 2 of 18
/// fiducials found), and the search goes on past it.
fn find_the_head(
    scan: &[Vec3],
    head: &AlignTarget,
    settle: &Settle,
    params: &AlignParams,
    trials: &mut Trials,
    judge: &mut dyn FnMut(Alignment) -> Result<Posed, EstimateError>,
) -> Result<Option<Posed>, AlignError> {
    let quick = AlignParams {
        icosphere_level: 0,
        max_icosphere_level: 0,
        refine_points: params.refine_points / 4,
        ..params.clone()
    };
    for ball in align::locate::head_balls(scan, params.seed) {
        let inside: Vec<Vec3> = scan.iter().copied().filter(|&p| ball.contains(p)).collect();
        if inside.len() < align::MIN_SCAN_POINTS.max(quick.refine_points)
            || inside.len() * 10 > scan.len() * 9
        {
            continue;
        }
        // Against the whole head first: a ball round a body's head holds all of it. Then
        // against the face, as a face crop is: a ball on a frontal bust holds only the front
        // of the head and some of the shoulders, which the whole head cannot cover 70% of
        // (frontal 0-4: 0 of 5 found with the head, 5 of 5 with the face; full_body 0-4: 3 of
        // 5 with the head, 0 with the face).
        let Some(coarse) = [head, &settle.target]
            .into_iter()
            .map(|target| align::align(&inside, target, &quick))
            .find(|fit| fit.as_ref().map_or(true, promising))
            .transpose()?
        else {
            continue;
        };
        // Settled with the full sample: a quarter of it is too sparse on a body's small head
        // to show the face's core covered (full_body 0: 70% with it, 85% without).
        let trial = settle.from(scan, &coarse, 1, params)?;
        if !trial.success {
            trials.judge(trial, judge);
            continue;
        }
        // The full settle can slide a head found on a bust down onto its shoulders
        // (upper_body 1: the face's core covered 81% before, 74% after): the better is kept.
        let settled = settle.from(scan, &trial, align::FOCUS_ROUNDS, params)?;
        let Some(posed) = trials.judge(more_confident(trial, settled), judge) else {
            continue;
        };
        let confidence = posed.alignment.confidence.min(posed.checks.confidence);
        if confidence >= HEAD_FOUND {
            return Ok(Some(posed));
        }
        trials.doubt(
            confidence,
            EstimateError::Doubtful {
                reason: format!(
                    "the face was found only in a part cut from the scan, with confidence \
                     {confidence:.2}, too low to trust a pose found that way"
                ),
            },
        );
    }
    Ok(None)
}

/// A ball's quick fit worth settling: it passed, or it covers most of its target (the whole
/// head, or the face's core). Settling takes longer than the fit, and a ball round a hand or
/// a shoulder neither passes nor covers the head.
fn promising(coarse: &Alignment) -> bool {
    coarse.success || coarse.coverage >= PROMISING_COVERAGE
}

/// See [`promising`]: a ball round the head of a full body covered 95% of the template head
/// with its quick fit; the balls round its hands and feet 0-60%.
const PROMISING_COVERAGE: f64 = 0.8;

/// The ball the pose is settled on ([`align::focus`]): the smallest around the template's
/// bounding box centre that holds all of the template. Scan points inside it have their
/// counterparts on the template (shoulders, a body or a neck longer than the template's are
/// outside), and the rest of the head inside it anchors the scale: a ball around the face
/// alone let an open jaw, which lies below the template's chin, stretch the fit by a fifth.
pub fn template_ball(template: &Template) -> Ball {
    Ball::around(template.mesh.positions())
}

/// The ball round the template's fiducials, reaching 1.3 times as far as the farthest: the
/// face as face datasets crop it.
pub fn face_ball(template: &Template) -> Ball {
    let points: Vec<Vec3> = template.fiducials.iter().map(|f| f.position).collect();
    let centre = points.iter().copied().sum::<Vec3>() / points.len().max(1) as f32;
    let farthest = points
        .iter()
        .map(|p| p.distance(centre))
        .fold(0.0, f32::max);
    Ball {
        centre,
        radius: 1.3 * farthest,
    }
}

/// The core of the template's face: the eyes, the nose, the mouth and the chin, from the
/// fiducials' span (between the outer eye corners and a little beyond, from the lowest
/// fiducial to the highest, in front of the eye corners' depth). Every face scan a marker set
/// can be placed on covers it, however tightly it is cropped; its coverage is what says
/// whether a scan is enough of a face.
pub fn face_core(template: &Template) -> Vec<u32> {
    let (low, high) = fiducial_bounds(template);
    let (centre, size) = ((low + high) / 2.0, high - low);
    // The face looks toward -Y: "behind" is larger Y.
    let back = high.y + 0.25 * size.x;
    let core = vertices_where(template, |p| {
        (p.x - centre.x).abs() <= 0.6 * size.x && (low.z..=high.z).contains(&p.z) && p.y <= back
    });
    if core.len() >= 100 {
        core
    } else {
        face_region(template)
    }
}

/// The corners of the box round the template's fiducials.
fn fiducial_bounds(template: &Template) -> (Vec3, Vec3) {
    let points = template.fiducials.iter().map(|f| f.position);
    let low = points.clone().fold(Vec3::INFINITY, Vec3::min);
    let high = points.fold(Vec3::NEG_INFINITY, Vec3::max);
    (low, high)
}

/// The template's vertices whose positions `keep` holds.
fn vertices_where(template: &Template, keep: impl Fn(Vec3) -> bool) -> Vec<u32> {
    template
        .mesh
        .positions()
        .iter()
        .enumerate()
        .filter(|(_, p)| keep(**p))
        .map(|(i, _)| i as u32)
        .collect()
}

/// Rounds of the fiducial search: each after the first places its spheres by the similarity
/// fitted to the fiducials the round before found where the template's pose put their
/// spheres. Not those the midline profile placed (the lips and chin where the jaw put them):
/// on a face with the mouth open they would tilt and stretch the fit by several degrees and
/// millimetres, and every other sphere with it (bench/accuracy: 5.41% against 4.71%).
const FIDUCIAL_ROUNDS: usize = 3;

fn find_fiducials(scan: &AlignedScan, template: &Template) -> Vec<Found> {
    let mut guess = Similarity::IDENTITY;
    let mut found = fiducials::find(scan, template, &guess);
    for _ in 1..FIDUCIAL_ROUNDS {
        let posed: Vec<Found> = found
            .iter()
            .filter(|f| !f.placed_by_profile)
            .cloned()
            .collect();
        let Some(fitted) = transfer::fit_similarity(template, &posed) else {
            break;
        };
        guess = fitted;
        found = fiducials::find(scan, template, &guess);
    }
    found
}

/// The part of the template a face scan covers, from its fiducials: a little wider than the
/// outer eye corners on each side, from the upper neck to the top of the forehead, and in
/// front of the ears. It sets the alignment's pre-scale, so a face-only scan starts at the
/// right size. (Narrower, chin-to-brow regions made 5 of 10 random poses of the ICT face
/// settle upside down.)
pub fn face_region(template: &Template) -> Vec<u32> {
    let (low, high) = fiducial_bounds(template);
    let (centre, size) = ((low + high) / 2.0, high - low);
    let half_width = size.x;
    let (bottom, top) = (low.z - 0.5 * size.z, high.z + 0.6 * size.z);
    // The face looks toward -Y: "behind" is larger Y.
    let back = high.y + size.x;
    let region = vertices_where(template, |p| {
        (p.x - centre.x).abs() <= half_width && p.z >= bottom && p.z <= top && p.y <= back
    });
    if region.len() >= 100 {
        region
    } else {
        (0..template.mesh.vertex_count() as u32).collect()
    }
}

/// A mesh taken as it is (no cleanup): triangles, and maps that are the identity.
fn as_is(mesh: &Mesh) -> Cleaned {
    let identity = |n: usize| (0..n as u32).collect::<Vec<u32>>();
    let triangles = mesh.triangles();
    let clean = Mesh::from_triangles(mesh.positions().to_vec(), triangles)
        .expect("a valid mesh's triangles make a valid mesh");
    Cleaned {
        normals: cleanup::normals::vertex_normals(mesh.positions(), triangles),
        mesh: clean,
        vertex_map: identity(mesh.vertex_count()),
        triangle_map: identity(mesh.triangle_count()),
        vertex_origin: identity(mesh.vertex_count()),
        triangle_origin: identity(mesh.triangle_count()),
        report: CleanupReport::default(),
    }
}

/// Vertex normals turned outward, and whether the winding had them inward. Scans come with
/// either winding; after alignment the face looks toward -Y, so the mean normal of the face
/// (the vertices in the ball round the template's fiducials) says which way out is. Of the
/// face only: over a whole head, a bust or a body the normals point every way and their mean
/// is nearly nothing, and taking it for the face's turned the normals, and the curvature's
/// signs, inward on some whole-head scans (eye and mouth corners 6-10 mm off).
fn outward_normals(positions: &[Vec3], topology: &Topology, face: &Ball) -> (Vec<Vec3>, bool) {
    let mut normals = cleanup::normals::vertex_normals(positions, topology.triangles());
    let reach = face.radius * face.radius;
    let facing: f32 = positions
        .iter()
        .zip(&normals)
        .filter(|(p, _)| p.distance_squared(face.centre) <= reach)
        .map(|(_, n)| -n.y)
        .sum();
    let inward = facing < 0.0;
    if inward {
        normals.iter_mut().for_each(|n| *n = -*n);
    }
    (normals, inward)
}

/// Curvature signed for outward normals (`inward`: the winding's normals point in).
fn outward_curvature(positions: &[Vec3], topology: &Topology, inward: bool) -> Vec<Curvature> {
    let mut curvature = curvature::curvatures(positions, topology);
    if inward {
        curvature.iter_mut().for_each(|c| *c = c.flipped());
    }
    curvature
}

fn mean_edge_length(positions: &[Vec3], topology: &Topology) -> f32 {
    let edges = topology.edges();
    let total: f64 = edges
        .iter()
        .map(|&[a, b]| f64::from(positions[a as usize].distance(positions[b as usize])))
        .sum();
    (total / edges.len().max(1) as f64) as f32
}

fn fiducial_as_placed(surface: &Surface, found: &Found) -> Placed {
    let point = surface.closest_point(found.position);
    Placed {
        name: found.name.clone(),
        point,
        confidence: found.confidence,
        projection: Projection::Nearest,
    }
}

/// Carries points on the clean scan back to the input: its coordinates and numbering.
struct ScanSide<'a> {
    cleaned: &'a Cleaned,
    input: &'a Mesh,
}

impl<'a> ScanSide<'a> {
    fn new(cleaned: &'a Cleaned, input: &'a Mesh) -> Self {
        Self { cleaned, input }
    }

    fn point(&self, placed: &Placed, trust: f32) -> ScanPoint {
        let SurfacePoint {
            triangle,
            barycentric,
            ..
        } = placed.point;
        let clean_corners = self.cleaned.mesh.triangles()[triangle as usize];
        let corners = clean_corners.map(|v| self.cleaned.mesh.positions()[v as usize]);
        let position =
            corners[0] * barycentric[0] + corners[1] * barycentric[1] + corners[2] * barycentric[2];
        let origin = self.cleaned.triangle_origin[triangle as usize];
        let face = if origin == NEW {
            -1
        } else {
            i64::from(self.input.triangle_polygon()[origin as usize])
        };
        let face_vertices = clean_corners.map(|v| match self.cleaned.vertex_origin[v as usize] {
            NEW => -1,
            old => i64::from(old),
        });
        ScanPoint {
            name: placed.name.clone(),
            position: position.to_array(),
            face,
            face_vertices,
            barycentric,
            vertex: self.nearest_input_vertex(position, &face_vertices, &barycentric),
            confidence: (placed.confidence * trust).clamp(0.0, 1.0),
            off_scan: placed.projection == Projection::OffScan,
        }
    }

    /// The triangle's input vertex of largest weight; on a patch of new vertices, the closest
    /// input vertex of the clean scan.
    fn nearest_input_vertex(&self, position: Vec3, corners: &[i64; 3], weights: &[f32; 3]) -> i64 {
        let best = (0..3)
            .filter(|&k| corners[k] >= 0)
            .max_by(|&a, &b| weights[a].total_cmp(&weights[b]));
        if let Some(k) = best {
            return corners[k];
        }
        // A linear scan: only points inside a patch get here, a few per scan at most.
        let clean = self.cleaned.mesh.positions();
        self.cleaned
            .vertex_origin
            .iter()
            .enumerate()
            .filter(|&(_, &o)| o != NEW)
            .min_by(|(a, _), (b, _)| {
                clean[*a]
                    .distance_squared(position)
                    .total_cmp(&clean[*b].distance_squared(position))
            })
            .map_or(-1, |(_, &o)| i64::from(o))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_scan_is_measured_in_heads_at_the_poses_scale() {
        let head = Ball {
            centre: Vec3::ZERO,
            radius: 0.1,
        };
        // A body 1.7 long in metres; a pose that scales it by 1 (a template in metres).
        let body = [Vec3::new(0.0, -0.85, 0.0), Vec3::new(0.1, 0.85, 0.05)];
        let times = heads_across(&body, &head, 1.0);
        // Half its bounding box's diagonal: 0.852, 8.52 heads of radius 0.1.
        assert!((times - 8.52).abs() < 0.01, "{times}");
        // The same in millimetres, with the pose's scale 1/1000.
        let in_mm = body.map(|p| p * 1000.0);
        assert!((heads_across(&in_mm, &head, 1e-3) - times).abs() < 1e-3);
    }

    /// Triangles that share no vertex, as an unwelded (STL-style) export writes a surface.
    fn soup(count: usize) -> Mesh {
        let positions: Vec<Vec3> = (0..count)
            .flat_map(|i| {
                let at = Vec3::new(i as f32 * 2.0, (i % 7) as f32, 0.0);
                [at, at + Vec3::X, at + Vec3::Y]
            })
            .collect();
        let triangles: Vec<[u32; 3]> = (0..count as u32)
            .map(|i| [3 * i, 3 * i + 1, 3 * i + 2])
            .collect();
        Mesh::from_triangles(positions, &triangles).unwrap()
    }

    /// A square grid of `n` x `n` cells of side `size` in the plane y = `y`, centred on
    /// (`x`, `z`), wound so that its normals point toward +Y.
    fn sheet(n: u32, size: f32, x: f32, y: f32, z: f32, first: u32) -> (Vec<Vec3>, Vec<[u32; 3]>) {
        let step = size / n as f32;
        let positions = (0..=n)
            .flat_map(|i| (0..=n).map(move |j| (i, j)))
            .map(|(i, j)| {
                Vec3::new(
                    x - size / 2.0 + i as f32 * step,
                    y,
                    z - size / 2.0 + j as f32 * step,
                )
            })
            .collect();
        let at = |i: u32, j: u32| first + i * (n + 1) + j;
        let triangles = (0..n)
            .flat_map(|i| (0..n).map(move |j| (i, j)))
            .flat_map(|(i, j)| {
                [
                    [at(i, j), at(i, j + 1), at(i + 1, j)],
                    [at(i + 1, j), at(i, j + 1), at(i + 1, j + 1)],
                ]
            })
            .collect();
        (positions, triangles)
    }

    #[test]
    fn outward_is_decided_by_the_face_not_by_what_surrounds_it() {
        // The face, wound inward (normals toward +Y, into the head), and far more surface
        // outside the face ball wound the other way (a back, shoulders): the face decides.
        let ball = face_ball(&Template::builtin());
        let (mut positions, mut triangles) =
            sheet(10, 0.1, ball.centre.x, ball.centre.y, ball.centre.z, 0);
        let (far, far_triangles) = sheet(40, 1.0, 0.0, 1.0, 0.0, positions.len() as u32);
        positions.extend(far);
        triangles.extend(far_triangles.iter().map(|&[a, b, c]| [a, c, b]));
        let topology = Topology::new(positions.len(), &triangles);
        let (normals, inward) = outward_normals(&positions, &topology, &ball);
        assert!(inward);
        assert!(normals[0].y < -0.99, "{:?}", normals[0]);
    }

    #[test]
    fn a_scan_in_separate_pieces_is_refused_saying_so() {
        let options = EstimateOptions::default();
        let err = estimate(&soup(500), &Template::builtin(), &options, &mut |_| {}).unwrap_err();
        assert_eq!(
            err,
            EstimateError::InPieces {
                pieces: 500,
                vertices: 3,
                needed: align::MIN_SCAN_POINTS
            }
        );
        assert!(err.to_string().contains("Merge by Distance"), "{err}");

        // Without cleanup nothing keeps only a piece: the alignment has all the points.
        let options = EstimateOptions {
            clean: false,
            ..options
        };
        let err = estimate(&soup(2), &Template::builtin(), &options, &mut |_| {}).unwrap_err();
        assert!(matches!(err, EstimateError::Align(_)), "{err}");
    }
}
