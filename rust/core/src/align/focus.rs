//! The pose settled on the face alone.
//!
//! The global search fits the whole scan, and what surrounds the face pulls it: a scan of the
//! whole head with the neck and shoulders has far more surface than the template, and Trimmed
//! ICP, which must pair most of the scan (the overlap floor), stretches and tilts the template
//! to reach it (17-24% too large, 20-35 degrees of tilt, on whole-head scans). A face-only
//! crop has less surface than the template's face region, and the pre-scale starts it at the
//! wrong size.
//!
//! Once the search has put the face roughly where it belongs, only the scan inside a ball
//! around the template's face ([`Ball`]) is fitted again, against the whole template
//! head, and the ball is cut again from the new pose until it stops moving. Every scan point
//! in the ball then has a counterpart on the template (the template is a whole head), so the
//! one-way distance Trimmed ICP measures is fair whatever the scan holds outside the ball or
//! lacks inside it, and the scale comes out of the face itself.

use glam::Vec3;

use super::search::MIN_POINTS;
use super::{AlignError, AlignParams, AlignTarget, Alignment, Similarity, settle};

/// A ball: the part of the template the pose is settled on (template coordinates), or a part
/// of a scan that may hold its head (the scan's, [`super::locate`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ball {
    pub centre: Vec3,
    pub radius: f32,
}

impl Ball {
    /// The smallest ball round the points' bounding box centre that holds them all.
    pub fn around(points: &[Vec3]) -> Self {
        let (low, high) = crate::info::bounding_box(points);
        let centre = (low + high) / 2.0;
        let radius = points
            .iter()
            .map(|p| p.distance(centre))
            .fold(0.0, f32::max);
        Ball { centre, radius }
    }

    pub fn contains(&self, p: Vec3) -> bool {
        p.distance_squared(self.centre) <= self.radius * self.radius
    }
}

/// Rounds of cutting the ball and fitting again at most (what [`focus`] is usually given).
/// The first round moves the pose most; the cut ball then changes only at its rim.
pub const FOCUS_ROUNDS: usize = 3;
/// A round that moves the ball by less than this fraction of its radius has settled.
const SETTLED: f64 = 0.003;

/// Settles `start` (scan -> template) on the scan inside `ball`, cutting it again for at most
/// `rounds` rounds; see the module documentation.
/// The result keeps `start`'s distinctness (how clearly the search preferred its rotation),
/// and its coverage is of `target`'s region. When too little of the scan lies in the ball,
/// `start` is returned as it is.
pub fn focus(
    scan: &[Vec3],
    target: &AlignTarget,
    start: &Alignment,
    ball: &Ball,
    rounds: usize,
    params: &AlignParams,
) -> Result<Alignment, AlignError> {
    let mut pose = start.scan_to_template;
    let mut settled: Option<Alignment> = None;
    for round in 0..rounds {
        let inside = inside_ball(scan, &pose, ball);
        if inside.len() < MIN_POINTS {
            break;
        }
        // The hops out of shallow minima are for the first fit; later rounds start at a
        // minimum and only follow the ball's rim.
        let next = settle(
            &inside,
            target,
            &pose,
            Some(start.distinctness),
            params,
            round == 0,
        )?;
        let moved = ball_motion(&pose, &next.scan_to_template, ball);
        pose = next.scan_to_template;
        settled = Some(next);
        if moved < SETTLED {
            break;
        }
    }
    Ok(match settled {
        Some(mut alignment) => {
            alignment.seeds += start.seeds;
            alignment
        }
        None => start.clone(),
    })
}

/// The scan points that `pose` puts inside the ball.
fn inside_ball(scan: &[Vec3], pose: &Similarity, ball: &Ball) -> Vec<Vec3> {
    scan.iter()
        .copied()
        .filter(|&p| ball.contains(pose.apply(p)))
        .collect()
}

/// How far the scan under `after` lies from where `before` put it, over the ball (its centre
/// and the ends of its three axes), as a fraction of the ball's radius.
fn ball_motion(before: &Similarity, after: &Similarity, ball: &Ball) -> f64 {
    let change = after.after(&before.inverse());
    let r = ball.radius;
    [Vec3::ZERO, Vec3::X * r, Vec3::Y * r, Vec3::Z * r]
        .into_iter()
        .map(|offset| {
            let q = ball.centre + offset;
            f64::from(change.apply(q).distance(q))
        })
        .fold(0.0, f64::max)
        / f64::from(r)
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DQuat;

    #[test]
    fn a_pose_that_does_not_change_does_not_move_the_ball() {
        let ball = Ball {
            centre: Vec3::new(0.0, -0.15, 0.69),
            radius: 0.09,
        };
        let pose = Similarity::new(DQuat::from_rotation_z(0.3), 2.0, glam::DVec3::X);
        assert!(ball_motion(&pose, &pose, &ball) < 1e-6);
        // A 1% larger scale moves the ball's far points by about 1% of their distance from
        // the origin.
        let larger = Similarity::new(pose.rotation, pose.scale * 1.01, pose.translation);
        assert!(ball_motion(&pose, &larger, &ball) > 0.05);
    }

    #[test]
    fn only_the_points_inside_the_ball_are_cut() {
        let ball = Ball {
            centre: Vec3::ZERO,
            radius: 1.0,
        };
        let points = [Vec3::ZERO, Vec3::X * 0.5, Vec3::X * 2.0, Vec3::Y * 1.5];
        let halved = Similarity::scaling(0.5, glam::DVec3::ZERO);
        assert_eq!(inside_ball(&points, &Similarity::IDENTITY, &ball).len(), 2);
        assert_eq!(inside_ball(&points, &halved, &ball).len(), 4);
    }
}
