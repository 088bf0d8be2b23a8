//! Where the head is in a scan that holds much more: a bust with the shoulders and chest, an
//! upper body, a whole body.
//!
//! The global search pre-scales the scan by its own size, which for a body is the body's,
//! and Trimmed ICP must pair most of the scan: the template then lands on the chest or the
//! shoulders, or spreads over them. But a head is always at an end of what was scanned (the
//! top of a bust or a body), and it is a fraction of the scan's size that does not depend on
//! the units. So balls are cut around the scan's extremities, in a few sizes, each pulled back
//! from its extremity so that it holds a head-sized end of the scan; every ball's contents are
//! aligned on their own, and the best fit found is where the head is. A bust is the exception:
//! its head is near its middle and the shoulders reach farther than the crown, so balls of a
//! bust head's sizes are also centred on points spread over the whole scan.

use glam::Vec3;

use super::Ball;
use super::search;

/// Points spread over the scan by farthest-point sampling, among which the extremities are
/// looked for: enough that every end of a body (head, hands, feet, shoulders) has one.
const SPREAD_POINTS: usize = 64;
/// Scan points the spread is drawn from.
const SAMPLE_POINTS: usize = 4096;
/// An extremity is farther from the scan's centre than each of its nearest spread points.
const NEIGHBOURS: usize = 5;
/// Ball radii, as fractions of the scan's bounding radius: from a bust (the head about half
/// the scan's radius) to a standing body (about a tenth). A ball a little larger than the
/// head still aligns (trimming drops the neck and shoulders in it); steps of a factor 1.5 keep
/// one of them within that of every head size between.
const RADII: [f32; 5] = [0.6, 0.4, 0.27, 0.18, 0.12];
/// Extremities tried, the farthest from the scan's centre first. A bust's crown is often
/// behind its shoulders' tips, and an upper body's is behind its elbows and hands, the fifth
/// or sixth of them: all of a body's ends are tried (it has no more than eight).
const ENDS: usize = 8;
/// How far a ball's centre is pulled back from its extremity toward the scan's centre, as a
/// fraction of its radius: the extremity (the crown) is on the head's surface, its centre
/// is inward.
const PULL_BACK: f32 = 0.75;
/// A bust's head is not at an end: its centre is about a head's radius from the bust's, and
/// the shoulders' tips reach farther than the crown. Balls centred on the spread points, of
/// the sizes a bust's head has, hold it from any point on the face.
const OVER_THE_SCAN: usize = 16;
const BUST_RADII: [f32; 2] = [0.4, 0.27];

/// Balls that may hold the head, the likeliest first: for each size from the largest, the
/// balls round the extremities from the farthest from the scan's centre.
pub fn head_balls(scan: &[Vec3], seed: u64) -> Vec<Ball> {
    let sample = search::subsample(scan, SAMPLE_POINTS, seed);
    if sample.len() < search::MIN_POINTS {
        return Vec::new();
    }
    let centre = sample.iter().copied().sum::<Vec3>() / sample.len() as f32;
    let bounding = sample
        .iter()
        .map(|p| p.distance(centre))
        .fold(0.0, f32::max);
    let spread = spread(&sample, SPREAD_POINTS);
    let mut ends = extremities(&spread, centre);
    ends.truncate(ENDS);
    let round_ends = RADII.iter().flat_map(|&fraction| {
        let radius = fraction * bounding;
        ends.iter().map(move |&end| {
            let inward = (centre - end).normalize_or_zero();
            let pull = (PULL_BACK * radius).min(end.distance(centre));
            Ball {
                centre: end + inward * pull,
                radius,
            }
        })
    });
    // The first spread points are spread the widest: every part of the scan is within about
    // a third of its radius of one of them.
    let over_the_scan = BUST_RADII.iter().flat_map(|&fraction| {
        spread[..OVER_THE_SCAN.min(spread.len())]
            .iter()
            .map(move |&point| Ball {
                centre: point,
                radius: fraction * bounding,
            })
    });
    round_ends.chain(over_the_scan).collect()
}

/// `count` points spread over `points` by farthest-point sampling, from the first.
fn spread(points: &[Vec3], count: usize) -> Vec<Vec3> {
    let mut nearest = vec![f32::INFINITY; points.len()];
    let mut chosen = vec![points[0]];
    while chosen.len() < count.min(points.len()) {
        let last = *chosen.last().expect("one point is chosen");
        let mut farthest = (0, -1.0);
        for (i, p) in points.iter().enumerate() {
            nearest[i] = nearest[i].min(p.distance_squared(last));
            if nearest[i] > farthest.1 {
                farthest = (i, nearest[i]);
            }
        }
        chosen.push(points[farthest.0]);
    }
    chosen
}

/// The spread points farther from `centre` than each of their nearest neighbours, farthest
/// first.
fn extremities(spread: &[Vec3], centre: Vec3) -> Vec<Vec3> {
    let reach = |p: &Vec3| p.distance(centre);
    let mut ends: Vec<Vec3> = spread
        .iter()
        .filter(|p| {
            let mut others: Vec<&Vec3> = spread.iter().filter(|q| q != p).collect();
            others.sort_by(|a, b| a.distance(**p).total_cmp(&b.distance(**p)));
            others.iter().take(NEIGHBOURS).all(|q| reach(q) <= reach(p))
        })
        .copied()
        .collect();
    ends.sort_by(|a, b| reach(b).total_cmp(&reach(a)));
    ends
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A blob on a stick: a sphere of radius 1 at the top of a long thin bar.
    fn lollipop() -> Vec<Vec3> {
        let mut points = Vec::new();
        for i in 0..40 {
            for j in 0..40 {
                let (theta, phi) = (
                    std::f32::consts::PI * (i as f32 + 0.5) / 40.0,
                    std::f32::consts::TAU * j as f32 / 40.0,
                );
                points.push(
                    Vec3::new(
                        theta.sin() * phi.cos(),
                        theta.sin() * phi.sin(),
                        theta.cos(),
                    ) + Vec3::Z * 6.0,
                );
            }
        }
        for i in 0..2000 {
            let t = i as f32 / 2000.0;
            points.push(Vec3::new(
                0.2 * (t * 50.0).cos(),
                0.2 * (t * 50.0).sin(),
                5.0 - 10.0 * t,
            ));
        }
        points
    }

    #[test]
    fn a_ball_round_an_end_holds_the_blob() {
        let points = lollipop();
        let balls = head_balls(&points, 1);
        assert!(!balls.is_empty());
        // Some ball holds the whole blob and little of the stick.
        let blob = |p: &Vec3| p.z > 4.9;
        let fits = balls.iter().any(|ball| {
            let inside: Vec<&Vec3> = points.iter().filter(|p| ball.contains(**p)).collect();
            let blob_inside = inside.iter().filter(|p| blob(p)).count();
            blob_inside == points.iter().filter(|p| blob(p)).count()
                && blob_inside * 2 > inside.len()
        });
        assert!(fits, "no ball holds the blob: {balls:?}");
    }

    #[test]
    fn spread_points_are_distinct() {
        let points = lollipop();
        let spread = spread(&points, 20);
        for (i, a) in spread.iter().enumerate() {
            for b in &spread[i + 1..] {
                assert!(a.distance(*b) > 0.0);
            }
        }
    }
}
