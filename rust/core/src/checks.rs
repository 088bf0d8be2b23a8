//! Does the result look like the template's face? Self-checks run after the fiducials are
//! found, so that a wrong pose or wrong features are refused with a reason instead of being
//! reported as a success.
//!
//! The alignment's own confidence judges the pose by the surface (residual, coverage of the
//! face's core, distinctness). A pose a few centimetres off can still fit a surface well (the
//! chin on the template's mouth, the nose on its brow), but the fiducials found under it then
//! do not sit as a face's do. So the found fiducials are compared with the template's under
//! the similarity that fits them best:
//!
//! - how many were found at all (a wrong pose leaves many spheres empty);
//! - how far that similarity turns and scales the template (the alignment already brought the
//!   scan onto it, so a right result needs only a few degrees and percent);
//! - how far the fiducials lie from the template's after it (their misfit), and how far the
//!   left ones lie from the right ones mirrored across the template's midline (a face is
//!   nearly symmetric; features found on the wrong parts rarely are).
//!
//! Lengths are measured in units of the template's eye span (outer corner to outer corner),
//! so that the checks read the same on any template.

use glam::Vec3;
use serde::Serialize;

use crate::align::Similarity;
use crate::align::search::{ramp, weakest};
use crate::fiducials::Found;
use crate::template::Template;
use crate::transfer;

/// What the checks measured, and what they make of it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Checks {
    /// Fiducials found (confidence above zero), of `fiducials`.
    pub fiducials_found: usize,
    pub fiducials: usize,
    /// Turn, in degrees, of the similarity that fits the template's fiducials onto those found.
    pub fiducial_turn_degrees: f64,
    /// Its scale (1 when the alignment's scale was right).
    pub fiducial_scale: f64,
    /// RMS distance of the found fiducials from the template's after that similarity, in eye
    /// spans.
    pub fiducial_misfit: f64,
    /// RMS distance of each found left fiducial, mirrored across the template's midline, from
    /// its right twin (after the similarity), in eye spans.
    pub asymmetry: f64,
    /// 0..1, the weakest check; below one half the result is refused.
    pub confidence: f64,
    /// Why the confidence is low, when it is.
    pub problems: Vec<String>,
}

/// Runs the checks on the fiducials found on the aligned scan (template space).
pub fn check(template: &Template, found: &[Found]) -> Checks {
    let present: Vec<&Found> = found.iter().filter(|f| f.confidence > 0.0).collect();
    let span = eye_span(template);
    let fit = transfer::fit_similarity(template, found);
    let (turn, scale, misfit, asymmetry) = match fit {
        Some(fit) => {
            let back = fit.inverse();
            let in_template: Vec<(&str, Vec3)> = present
                .iter()
                .map(|f| (f.name.as_str(), back.apply(f.position)))
                .collect();
            (
                fit.rotation_degrees_to(&Similarity::IDENTITY),
                fit.scale,
                misfit(template, &in_template) / span,
                asymmetry(template, &in_template) / span,
            )
        }
        None => (180.0, 0.0, f64::INFINITY, f64::INFINITY),
    };
    let mut checks = Checks {
        fiducials_found: present.len(),
        fiducials: found.len(),
        fiducial_turn_degrees: turn,
        fiducial_scale: scale,
        fiducial_misfit: misfit,
        asymmetry,
        confidence: 1.0,
        problems: Vec::new(),
    };
    (checks.confidence, checks.problems) = judge(&checks);
    checks
}

/// Fraction of the fiducials found from which the result is trusted, and below which not.
const FOUND_TRUSTED: f64 = 0.8;
const FOUND_FAILS: f64 = 0.5;
/// Turns of the fiducials' similarity (degrees): the right results of the benchmark's scan
/// kinds turn by 0.7-8 degrees.
const TURN_TRUSTED: f64 = 10.0;
const TURN_FAILS: f64 = 16.0;
/// Scale of the fiducials' similarity, as |ln scale|: the right results are within 10%.
const SCALE_TRUSTED: f64 = 0.12;
const SCALE_FAILS: f64 = 0.22;
/// Misfit and asymmetry, in eye spans: the right results stay under 0.075 and 0.085.
const MISFIT_TRUSTED: f64 = 0.09;
const MISFIT_FAILS: f64 = 0.14;
const ASYMMETRY_TRUSTED: f64 = 0.1;
const ASYMMETRY_FAILS: f64 = 0.16;

fn judge(checks: &Checks) -> (f64, Vec<String>) {
    let found = checks.fiducials_found as f64 / checks.fiducials.max(1) as f64;
    let tests = [
        (
            ramp(found, FOUND_FAILS, FOUND_TRUSTED),
            format!(
                "only {} of {} fiducial points were found",
                checks.fiducials_found, checks.fiducials
            ),
        ),
        (
            ramp(checks.fiducial_turn_degrees, TURN_FAILS, TURN_TRUSTED),
            format!(
                "the fiducial points found are turned {:.0} degrees from where the pose puts the template's",
                checks.fiducial_turn_degrees
            ),
        ),
        (
            ramp(checks.fiducial_scale.ln().abs(), SCALE_FAILS, SCALE_TRUSTED),
            format!(
                "the fiducial points found span {:.0}% of the template's at the pose's scale",
                100.0 * checks.fiducial_scale
            ),
        ),
        (
            ramp(checks.fiducial_misfit, MISFIT_FAILS, MISFIT_TRUSTED),
            format!(
                "the fiducial points found do not sit as the template's do ({:.0}% of the eye span off)",
                100.0 * checks.fiducial_misfit
            ),
        ),
        (
            ramp(checks.asymmetry, ASYMMETRY_FAILS, ASYMMETRY_TRUSTED),
            format!(
                "the fiducial points found are not left-right symmetric ({:.0}% of the eye span off)",
                100.0 * checks.asymmetry
            ),
        ),
    ];
    weakest(tests)
}

/// The distance between the template's outer eye corners, or, without them, the span of its
/// fiducials: the unit of the checks' lengths.
fn eye_span(template: &Template) -> f64 {
    if let (Some(left), Some(right)) = (template.fiducial("ex_L"), template.fiducial("ex_R")) {
        let span = f64::from(left.position.distance(right.position));
        if span > 0.0 {
            return span;
        }
    }
    let points: Vec<Vec3> = template.fiducials.iter().map(|f| f.position).collect();
    let low = points.iter().copied().fold(Vec3::INFINITY, Vec3::min);
    let high = points.iter().copied().fold(Vec3::NEG_INFINITY, Vec3::max);
    f64::from((high - low).length()).max(f64::MIN_POSITIVE)
}

/// RMS distance of the found fiducials (in the template's frame) from the template's own.
fn misfit(template: &Template, found: &[(&str, Vec3)]) -> f64 {
    rms(found.iter().filter_map(|(name, p)| {
        template
            .fiducial(name)
            .map(|t| f64::from(t.position.distance(*p)))
    }))
}

/// RMS distance between each found `_L` fiducial mirrored across the template's midline
/// plane and its found `_R` twin. The midline plane is the one the template's own twins are
/// mirrored across (through their midpoints, normal along their mean difference); a
/// template without twins has no asymmetry to measure (0).
fn asymmetry(template: &Template, found: &[(&str, Vec3)]) -> f64 {
    let Some(mirror) = midline_mirror(template) else {
        return 0.0;
    };
    let position = |name: &str| found.iter().find(|(n, _)| *n == name).map(|(_, p)| *p);
    rms(found.iter().filter_map(|(name, left)| {
        let twin = name.strip_suffix("_L")?;
        let right = position(&format!("{twin}_R"))?;
        Some(f64::from(mirror(*left).distance(right)))
    }))
}

/// Reflection across the template's midline plane, from its `_L`/`_R` fiducial twins.
fn midline_mirror(template: &Template) -> Option<impl Fn(Vec3) -> Vec3> {
    let twins: Vec<(Vec3, Vec3)> = template
        .fiducials
        .iter()
        .filter_map(|left| {
            let twin = left.name.strip_suffix("_L")?;
            let right = template.fiducial(&format!("{twin}_R"))?;
            Some((left.position, right.position))
        })
        .collect();
    if twins.is_empty() {
        return None;
    }
    let across = twins
        .iter()
        .map(|(l, r)| *l - *r)
        .sum::<Vec3>()
        .normalize_or_zero();
    if across == Vec3::ZERO {
        return None;
    }
    let middle = twins.iter().map(|(l, r)| (*l + *r) / 2.0).sum::<Vec3>() / twins.len() as f32;
    Some(move |p: Vec3| p - 2.0 * (p - middle).dot(across) * across)
}

fn rms(values: impl Iterator<Item = f64>) -> f64 {
    let (sum, count) = values.fold((0.0, 0usize), |(s, n), v| (s + v * v, n + 1));
    if count == 0 {
        0.0
    } else {
        (sum / count as f64).sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn found_at(template: &Template, moved: impl Fn(&str, Vec3) -> Vec3) -> Vec<Found> {
        template
            .fiducials
            .iter()
            .map(|f| Found {
                name: f.name.clone(),
                vertex: Some(0),
                position: moved(&f.name, f.position),
                confidence: 1.0,
                placed_by_profile: false,
            })
            .collect()
    }

    #[test]
    fn the_template_own_fiducials_pass_every_check() {
        let template = Template::builtin();
        let checks = check(&template, &found_at(&template, |_, p| p));
        assert_eq!(checks.fiducials_found, checks.fiducials);
        assert!(checks.fiducial_turn_degrees < 1e-3, "{checks:?}");
        assert!((checks.fiducial_scale - 1.0).abs() < 1e-5, "{checks:?}");
        assert!(
            checks.fiducial_misfit < 1e-5 && checks.asymmetry < 1e-5,
            "{checks:?}"
        );
        assert_eq!(checks.confidence, 1.0);
        assert!(checks.problems.is_empty());
    }

    #[test]
    fn features_found_on_the_wrong_parts_are_named() {
        let template = Template::builtin();
        // The left eye corners found 2 cm lower than the right ones: not a face's layout.
        let lopsided = found_at(&template, |name, p| {
            if name.starts_with("ex_L") || name.starts_with("en_L") {
                p - Vec3::Z * 0.02
            } else {
                p
            }
        });
        let checks = check(&template, &lopsided);
        assert!(checks.asymmetry > ASYMMETRY_TRUSTED, "{checks:?}");
        assert!(
            checks.problems.iter().any(|p| p.contains("symmetric")),
            "{:?}",
            checks.problems
        );
        // Most fiducials not found at all.
        let mut sparse = found_at(&template, |_, p| p);
        sparse.iter_mut().skip(6).for_each(|f| f.confidence = 0.0);
        let checks = check(&template, &sparse);
        assert!(checks.confidence < 0.5, "{checks:?}");
        assert!(
            checks.problems[0].starts_with("only 6 of"),
            "{:?}",
            checks.problems
        );
    }

    #[test]
    fn a_turned_or_shrunk_layout_is_not_trusted() {
        let template = Template::builtin();
        let centre = Vec3::new(0.0, -0.15, 0.69);
        let turned = found_at(&template, |_, p| {
            centre + glam::Quat::from_rotation_x(25f32.to_radians()) * (p - centre)
        });
        let checks = check(&template, &turned);
        assert!(
            (checks.fiducial_turn_degrees - 25.0).abs() < 0.5,
            "{checks:?}"
        );
        assert!(checks.confidence < 0.5);
        let shrunk = found_at(&template, |_, p| centre + (p - centre) * 0.7);
        assert!(check(&template, &shrunk).confidence < 0.5);
    }
}
