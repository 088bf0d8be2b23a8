//! Canonical pose (section 2.3 of the seed paper): the similarity transform that brings a scan
//! onto the neutral template, from any starting rotation and in any units.
//!
//! 1. Pre-scale and centring ([`Normalisation`]): both point sets are moved so that their
//!    centroid is at the origin and their RMS radius is 1. Millimetres, centimetres and metres
//!    then look alike, and only the rotation is left to find.
//! 2. Global search ([`search`]): the seed's icosphere scheme. Every icosphere direction, with
//!    a few roll angles about it, seeds a rotation; two Trimmed ICP iterations from each (in
//!    parallel) drop the worse three quarters, a few more rank the rest, and the distinct
//!    survivors are refined around. The best few distinct candidates are converged, with the
//!    best one's half-turn about the face's depth axis (a cut face is nearly symmetric under
//!    it); if the winner's residual, coverage or distinctness is not good enough to trust, the
//!    search goes one icosphere level finer.
//! 3. Trimmed ICP ([`tricp`], Chetverikov et al. 2002) from the winner to convergence, with
//!    Besl and McKay's extrapolation of steps that keep pointing the same way, stopping when
//!    the objective stops improving. Each step solves Horn's closed form with the symmetric
//!    scale ([`horn`]). A face unlike the template, or cut short, has several minima close
//!    together along the directions where it can slide over the template, so starts moved
//!    along those directions (and along scale) are tried too and the best minimum kept
//!    (`search::polish`): then every starting pose ends in the same one. When a clearly
//!    different finalist fits nearly as well, it is finished the same way and the two are
//!    compared on the whole sample.
//! 4. Confidence ([`Alignment::confidence`]): the trimmed residual, how much of the template's
//!    face region the scan covers, and whether a clearly different rotation fits as well. A
//!    cube, a hand or half a face reports failure instead of a pose.
//!
//! The estimate goes on from there with two steps of its own: the pose settled on the scan
//! inside a ball round the template head ([`focus`]), so that shoulders, a body or a crop do not
//! pull it, and, when the search finds no face at all, the head looked for at the scan's ends
//! ([`locate`]).

mod focus;
mod horn;
pub mod locate;
pub(crate) mod search;
pub(crate) mod target;
mod tricp;

use glam::{DMat3, DMat4, DQuat, DVec3, Vec3};
use serde::Serialize;
use thiserror::Error;

pub use self::focus::{Ball, FOCUS_ROUNDS, focus};
pub use self::horn::{HornError, absolute_orientation};
pub use self::search::AlignTimings;
/// Fewest points a scan may have to be aligned.
pub(crate) use self::search::MIN_POINTS as MIN_SCAN_POINTS;
pub use self::target::{AlignTarget, CoverageTest};
pub use self::tricp::Overlap;

/// `x -> scale * rotation * x + translation`, in f64 so that chains of them stay exact for
/// scans far from the origin or in very small or large units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Similarity {
    pub rotation: DQuat,
    pub scale: f64,
    pub translation: DVec3,
}

impl Similarity {
    pub const IDENTITY: Self = Self {
        rotation: DQuat::IDENTITY,
        scale: 1.0,
        translation: DVec3::ZERO,
    };

    pub fn new(rotation: DQuat, scale: f64, translation: DVec3) -> Self {
        Self {
            rotation,
            scale,
            translation,
        }
    }

    pub(crate) fn from_f64(rotation: DQuat, scale: f64, translation: DVec3) -> Self {
        Self::new(rotation, scale, translation)
    }

    /// Uniform scaling by `scale` about the origin, then a shift.
    pub fn scaling(scale: f64, translation: DVec3) -> Self {
        Self::new(DQuat::IDENTITY, scale, translation)
    }

    pub fn apply(&self, p: Vec3) -> Vec3 {
        self.apply_f64(p.as_dvec3()).as_vec3()
    }

    pub fn apply_f64(&self, p: DVec3) -> DVec3 {
        self.scale * (self.rotation * p) + self.translation
    }

    /// The transform that undoes this one.
    pub fn inverse(&self) -> Self {
        let rotation = self.rotation.inverse();
        let scale = 1.0 / self.scale;
        Self::new(rotation, scale, -(scale * (rotation * self.translation)))
    }

    /// `self` after `first`: `x -> self(first(x))`.
    pub fn after(&self, first: &Self) -> Self {
        Self::new(
            (self.rotation * first.rotation).normalize(),
            self.scale * first.scale,
            self.apply_f64(first.translation),
        )
    }

    /// The 3x3 linear part `scale * R`, in f32 for applying to many points.
    pub(crate) fn linear_f32(&self) -> glam::Mat3 {
        (DMat3::from_quat(self.rotation) * self.scale).as_mat3()
    }

    /// The 4x4 homogeneous matrix, column-major (glam's layout).
    pub fn to_matrix(&self) -> DMat4 {
        DMat4::from_scale_rotation_translation(
            DVec3::splat(self.scale),
            self.rotation,
            self.translation,
        )
    }

    /// Rotation angle, in degrees, between this transform's rotation and another's.
    pub fn rotation_degrees_to(&self, other: &Self) -> f64 {
        self.rotation.angle_between(other.rotation).to_degrees()
    }
}

/// How the alignment runs. The defaults are what the tests and benchmark measure.
#[derive(Clone, Debug, PartialEq)]
pub struct AlignParams {
    /// Fraction of scan points kept as pairs: automatic (the TrICP objective picks it each
    /// iteration) or fixed. The automatic floor is 0.7, not Chetverikov's 0.4: the template is a
    /// whole head, so every true face point has a counterpart and only hair, shoulders and
    /// noise need trimming, while a low floor lets the fit slide onto whichever part of a
    /// differently shaped face fits best (on ICT actors, a floor of 0.4 moved the scale by up to
    /// 5% between starting poses; 0.7 keeps it within 1%).
    pub overlap: Overlap,
    /// Icosphere subdivision level of the first search round: 0 gives 12 directions, 1 gives
    /// 42, 2 gives 162 (each times `roll_steps`).
    pub icosphere_level: u32,
    /// Roll angles sampled about each icosphere direction.
    pub roll_steps: u32,
    /// The finest icosphere level the search may go to when no candidate is acceptable.
    pub max_icosphere_level: u32,
    /// Scan points used by each seed of the global search.
    pub search_points: usize,
    /// Scan points used by the final Trimmed ICP (larger scans are subsampled). The finalists
    /// of the search and the polish use the same points, so their objectives compare. Fewer
    /// are faster but leave more shallow minima: with 768 instead of 2048, 7% more of the
    /// 30%-cut ICT poses stopped a degree or two (or 1-3% in scale) from the best fit.
    pub refine_points: usize,
    /// Iterations from each seed of the global search (the worse three quarters of the first
    /// level's seeds are dropped after two).
    pub search_iterations: usize,
    /// Iteration cap of each Trimmed ICP run to convergence.
    pub max_iterations: usize,
    /// Trimmed ICP runs to convergence stop after 5 iterations in a row that did not lower the
    /// TrICP objective by this fraction, keeping the best pose seen.
    pub tolerance: f64,
    /// Trimmed RMS residual, as a fraction of the template region's RMS radius, up to which the
    /// search's converged winner is good enough to stop searching (when it also covers the
    /// face region and no clearly different pose fits nearly as well). The confidence falls
    /// below one half beyond it, so a finer search is only spent on poses that would fail.
    pub acceptable_rms: f64,
    /// Seed of the deterministic subsampling.
    pub seed: u64,
}

impl Default for AlignParams {
    fn default() -> Self {
        Self {
            overlap: Overlap::Automatic { min: 0.7 },
            icosphere_level: 1,
            roll_steps: 8,
            max_icosphere_level: 2,
            search_points: 192,
            refine_points: 2048,
            search_iterations: 6,
            max_iterations: 100,
            tolerance: 1e-3,
            acceptable_rms: 0.045,
            seed: 0x05ee_df1d,
        }
    }
}

/// Why an alignment could not be attempted. A face that does not fit is not an error: it is an
/// [`Alignment`] with low confidence.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum AlignError {
    #[error("the {what} has {count} points; alignment needs at least {needed}")]
    TooFewPoints {
        what: &'static str,
        count: usize,
        needed: usize,
    },

    #[error("the {what} has a non-finite coordinate at point {index}")]
    NonFinite { what: &'static str, index: usize },

    #[error("all points of the {what} coincide: it has no size to align")]
    NoExtent { what: &'static str },

    #[error("the template region names point {index} but the template has {count} points")]
    RegionOutOfRange { index: usize, count: usize },

    #[error("{what} must be {expected}, got {value}")]
    BadParameter {
        what: &'static str,
        expected: &'static str,
        value: f64,
    },
}

/// The pose of a scan in template space, and how far to trust it.
#[derive(Clone, Debug, PartialEq)]
pub struct Alignment {
    /// Carries scan coordinates into template coordinates.
    pub scan_to_template: Similarity,
    /// Carries template coordinates (markers, regions) into scan coordinates.
    pub template_to_scan: Similarity,
    /// Trimmed RMS distance of the kept pairs, in template units.
    pub rms: f64,
    /// The same, as a fraction of the template region's RMS radius.
    pub relative_rms: f64,
    /// Fraction of the (sampled) scan points kept as pairs.
    pub overlap: f64,
    /// Fraction of the template region that has scan points on it after alignment.
    pub coverage: f64,
    /// Objective of the best clearly different rotation over that of the result, each divided
    /// by its scale so that poses of different size compare: near 1 means another pose fits
    /// as well (a symmetric or featureless shape), large means unambiguous.
    pub distinctness: f64,
    /// 0..1: how much the pose can be trusted. Below one half it is reported as a failure.
    pub confidence: f64,
    /// `confidence >= 0.5`.
    pub success: bool,
    /// Why the confidence is low, when it is.
    pub problems: Vec<String>,
    /// Iterations of the final Trimmed ICP.
    pub iterations: usize,
    /// Rotations tried by the global search.
    pub seeds: usize,
}

/// What [`Alignment`] serialises to (`fidmark align --json`, `fidmark.align()`).
#[derive(Clone, Debug, Serialize)]
pub struct AlignmentReport {
    pub success: bool,
    pub confidence: f64,
    pub problems: Vec<String>,
    /// Unit quaternion (x, y, z, w) of scan -> template.
    pub rotation: [f64; 4],
    pub scale: f64,
    pub translation: [f64; 3],
    /// Row-major 4x4 matrices.
    pub scan_to_template: [[f64; 4]; 4],
    pub template_to_scan: [[f64; 4]; 4],
    pub rms: f64,
    pub relative_rms: f64,
    pub overlap: f64,
    pub coverage: f64,
    pub distinctness: f64,
    pub iterations: usize,
    pub seeds: usize,
}

impl Alignment {
    pub fn report(&self) -> AlignmentReport {
        let rows = |m: DMat4| m.transpose().to_cols_array_2d();
        let t = &self.scan_to_template;
        AlignmentReport {
            success: self.success,
            confidence: self.confidence,
            problems: self.problems.clone(),
            rotation: t.rotation.to_array(),
            scale: t.scale,
            translation: t.translation.to_array(),
            scan_to_template: rows(t.to_matrix()),
            template_to_scan: rows(self.template_to_scan.to_matrix()),
            rms: self.rms,
            relative_rms: self.relative_rms,
            overlap: self.overlap,
            coverage: self.coverage,
            distinctness: self.distinctness,
            iterations: self.iterations,
            seeds: self.seeds,
        }
    }
}

/// A point set moved to centroid 0 and RMS radius 1 (the unit-agnostic pre-scale).
#[derive(Clone, Debug)]
pub(crate) struct Normalisation {
    /// Original -> normalised coordinates.
    pub forward: Similarity,
}

impl Normalisation {
    pub fn of(points: &[Vec3], what: &'static str) -> Result<Self, AlignError> {
        let n = points.len() as f64;
        let centre = points.iter().map(|p| p.as_dvec3()).sum::<DVec3>() / n;
        let spread = points
            .iter()
            .map(|p| (p.as_dvec3() - centre).length_squared())
            .sum::<f64>()
            / n;
        let radius = spread.sqrt();
        // Written so that a NaN radius fails too.
        #[allow(clippy::neg_cmp_op_on_partial_ord)]
        if !(radius > 1e-30 * centre.length().max(1.0)) {
            return Err(AlignError::NoExtent { what });
        }
        Ok(Self {
            forward: Similarity::scaling(1.0 / radius, -centre / radius),
        })
    }

    pub fn apply(&self, points: &[Vec3]) -> Vec<Vec3> {
        points.iter().map(|&p| self.forward.apply(p)).collect()
    }
}

pub(crate) fn check_points(
    points: &[Vec3],
    what: &'static str,
    needed: usize,
) -> Result<(), AlignError> {
    if points.len() < needed {
        return Err(AlignError::TooFewPoints {
            what,
            count: points.len(),
            needed,
        });
    }
    match points.iter().position(|p| !p.is_finite()) {
        Some(index) => Err(AlignError::NonFinite { what, index }),
        None => Ok(()),
    }
}

/// Brings `scan` (any units, any pose) onto `target`. See the module documentation.
pub fn align(
    scan: &[Vec3],
    target: &AlignTarget,
    params: &AlignParams,
) -> Result<Alignment, AlignError> {
    align_timed(scan, target, params).map(|(alignment, _)| alignment)
}

/// [`align`], also returning how long each of its phases took (for profiling).
pub fn align_timed(
    scan: &[Vec3],
    target: &AlignTarget,
    params: &AlignParams,
) -> Result<(Alignment, AlignTimings), AlignError> {
    let started = std::time::Instant::now();
    let (normalisation, sample) = prepare(scan, params)?;
    let prepared = started.elapsed();
    let mut found = search::find_pose(&sample, target, params);
    found.timings.prepare = prepared;
    let assessing = std::time::Instant::now();
    let alignment = conclude(&sample, &normalisation, target, &found);
    found.timings.assess = assessing.elapsed();
    Ok((alignment, found.timings))
}

/// Trimmed ICP from a known rough pose (`start`: scan -> template), without the global search:
/// for a scan whose pose is already about right. The result has no distinctness test.
pub fn refine(
    scan: &[Vec3],
    target: &AlignTarget,
    start: &Similarity,
    params: &AlignParams,
) -> Result<Alignment, AlignError> {
    settle(scan, target, start, None, params, false)
}

/// Trimmed ICP of `scan` from `start` (scan -> template) to convergence, and the polish's hops
/// around it with `hops`, concluded with the given distinctness.
fn settle(
    scan: &[Vec3],
    target: &AlignTarget,
    start: &Similarity,
    distinctness: Option<f64>,
    params: &AlignParams,
    hops: bool,
) -> Result<Alignment, AlignError> {
    let (normalisation, sample) = prepare(scan, params)?;
    let start = target
        .normalisation
        .forward
        .after(&start.after(&normalisation.forward.inverse()));
    let (best, seeds) = search::settle(&sample, target, start, params, hops);
    Ok(conclude(
        &sample,
        &normalisation,
        target,
        &search::Found {
            best,
            distinctness,
            seeds,
            timings: AlignTimings::default(),
        },
    ))
}

/// Checks, pre-scales and subsamples the scan.
fn prepare(scan: &[Vec3], params: &AlignParams) -> Result<(Normalisation, Vec<Vec3>), AlignError> {
    params.check()?;
    check_points(scan, "scan", search::MIN_POINTS)?;
    let normalisation = Normalisation::of(scan, "scan")?;
    // Subsampled before normalising: a 100k-point scan only has its sample moved.
    let sample = normalisation.apply(&search::subsample(scan, params.refine_points, params.seed));
    Ok((normalisation, sample))
}

/// The found pose in the caller's units, and its confidence.
fn conclude(
    sample: &[Vec3],
    normalisation: &Normalisation,
    target: &AlignTarget,
    found: &search::Found,
) -> Alignment {
    let quality = search::assess(sample, target, &found.best, found.distinctness);
    // Normalised scan -> normalised template, between the two pre-scales.
    let scan_to_template = target
        .normalisation
        .forward
        .inverse()
        .after(&found.best.transform.after(&normalisation.forward));
    let (confidence, problems) = quality.confidence();
    Alignment {
        scan_to_template,
        template_to_scan: scan_to_template.inverse(),
        rms: found.best.mse.sqrt() / target.normalisation.forward.scale,
        relative_rms: quality.relative_rms,
        overlap: found.best.overlap,
        coverage: quality.coverage,
        distinctness: quality.distinctness,
        confidence,
        success: confidence >= 0.5,
        problems,
        iterations: found.best.iterations,
        seeds: found.seeds,
    }
}

impl AlignParams {
    fn check(&self) -> Result<(), AlignError> {
        let bad = |what, expected, value: f64| {
            Err(AlignError::BadParameter {
                what,
                expected,
                value,
            })
        };
        match self.overlap {
            Overlap::Automatic { min } if !(0.05..=1.0).contains(&min) => {
                return bad("the minimum overlap", "in 0.05..=1", min);
            }
            Overlap::Fixed(f) if !(0.05..=1.0).contains(&f) => {
                return bad("the overlap", "in 0.05..=1", f);
            }
            _ => {}
        }
        if self.roll_steps == 0 {
            return bad("roll_steps", "at least 1", 0.0);
        }
        if self.icosphere_level > 4 || self.max_icosphere_level > 4 {
            return bad(
                "the icosphere level",
                "at most 4",
                self.icosphere_level.max(self.max_icosphere_level) as f64,
            );
        }
        if self.search_points < search::MIN_POINTS || self.refine_points < self.search_points {
            return bad(
                "search_points",
                "at least 16 and no more than refine_points",
                self.search_points as f64,
            );
        }
        if self.search_iterations == 0 || self.max_iterations == 0 {
            return bad("the iteration counts", "at least 1", 0.0);
        }
        // Written so that NaN fails too.
        #[allow(clippy::neg_cmp_op_on_partial_ord)]
        if !(self.tolerance > 0.0) || !(self.acceptable_rms > 0.0) {
            return bad(
                "tolerance and acceptable_rms",
                "positive",
                self.tolerance.min(self.acceptable_rms),
            );
        }
        Ok(())
    }
}
