//! The face's midline profile below the nose: where the lips and the chin are, in height.
//!
//! Below the nose tip the midline points alternate as the profile runs down the face: it
//! turns back to the subnasale, comes forward to the upper lip (labrale superius), back to
//! the lips' parting (stomion), forward to the lower lip (labrale inferius), back to the
//! sublabiale and forward to the chin (pogonion). That order holds whatever the mouth does;
//! the heights do not. With the jaw open the lower lip and the chin drop 1-2 cm, and
//! spheres placed where the template has them (by the nose tip) sat one feature too high:
//! the lower lip's on the upper lip, the chin's on the lower lip, the mouth corners on the
//! cheek above them (bench/accuracy: mouth corners 8 mm off on jaw-open scans).
//!
//! So the profile is read first, as the scan's cross-section by the midline plane: how far
//! forward the surface is at each height, smoothed against the scanner's noise. Its
//! alternating ridges and valleys (each counted once the profile has turned back by
//! [`PERSISTENCE`]) are named top down from the subnasale, the chin only when the profile
//! falls away under it. The whole chain, the nose tip and the six features, names itself. A
//! part of the chain does not say which part it is: below the nose the upper lip often
//! slopes back without a valley at the subnasale or a ridge at the upper lip (james), and a
//! receding chin makes no ridge of its own; counted from the top, or from the bottom, the
//! names would then slip by two. So a part is named only when its first valley lies at the
//! depth below the tip of the template's subnasale rather than of its stomion
//! ([`Profile::named_features`]).
//!
//! Each lower-face sphere is then moved to its feature ([`guide`]): the midline points' onto
//! the profile, the mouth corners' by the stomion's move in height (the corners lie where
//! the lips part), the menton's by the pogonion's, both less a slack ([`FOLLOWER_SLACK`]).
//! The subnasale keeps its sphere: it moves with the skull, not the jaw. The upper lip's is
//! placed in height between the subnasale and the stomion found (`placed_between` in the
//! parent module).

use glam::Vec3;

use super::{AlignedScan, FORWARD, Frame, UP};
use crate::template::Template;

/// The features below the nose tip, top down: a valley, then ridges and valleys in turn.
const FEATURES: [&str; 6] = ["sn", "ls", "sto", "li", "sl", "pg"];

/// Height step of the profile (template metres), far finer than its [`SMOOTHING`]: the
/// profile is sampled at each step, and a feature narrower than a step is caught by one
/// sample or two depending on where the steps fall. A mouth parted in a slit under a
/// millimetre tall is such a feature: at half-millimetre steps its 6 mm deep notch filled one
/// sample or two, the smoothed valley's depth moved 0.75 mm with where the steps fell, and
/// the stomion with it (the ICT head, its coordinates rounded anew: 2.97% of its RMS radius
/// with the subnasale's sharper lean; at this step it moves less than the mouth corners'
/// 0.20%, tests/stability_ict.rs).
/// bench/accuracy did not move (3.62%, james 3.99%).
const STEP: f32 = 0.00005;

/// How far below the nose tip the profile runs: past the chin of a face with the jaw open.
const REACH_DOWN: f32 = 0.095;

/// Surface farther behind the nose tip than this is not the face's profile (the neck under
/// the chin, the far side of the head through a hole in the front).
const REACH_BACK: f32 = 0.05;

/// Gaussian smoothing of the profile (template metres): the scanner's noise is a few tenths
/// of a millimetre, the lips' ridges and valleys millimetres wide.
const SMOOTHING: f32 = 0.001;

/// How far (template metres) the smoothed profile must turn back from an extreme for the
/// extreme to count. A closed mouth's parting can be a notch of a few tenths of a millimetre
/// in the profile when the upper lip overhangs the lower. In a prototype on bench/accuracy's
/// synthetic scans, 0.3 mm missed the stomion on 2 of 36 and 0.2 mm on none of 60.
const PERSISTENCE: f32 = 0.0002;

/// How far (template metres) the profile must fall below the chin's ridge for that ridge to
/// be the chin: a scan cut off at the chin ends on its way up to the chin or on the chin's
/// front, and then the lowest ridge is the lower lip.
const CHIN_FALL: f32 = 0.005;

/// A sphere that follows another feature's move (the mouth corners the stomion's, the
/// menton the pogonion's) moves by what that move exceeds this (template metres). On a
/// closed mouth the template's spheres are right within it; an open jaw moves the corners
/// 5-12 mm. Following every millimetre was less accurate (synthetic headline 4.37% against
/// 4.23%) and less steady: on the ICT head with its coordinates rounded anew the mouth
/// corner moved 0.38% of the head's radius, against 0.20% with this slack
/// (tests/stability_ict.rs; with the 8 mm corner spheres of before, 0.66% against 0.36%).
const FOLLOWER_SLACK: f32 = 0.003;

/// A sphere is moved by at most this much (template metres); a larger move means the profile
/// was misread (a beard, a hand), and the sphere stays where the template put it.
const MAX_SHIFT: f32 = 0.025;

/// The midline features below the nose tip that the profile showed, as points on the
/// scan's midline section.
pub struct LowerMidline {
    features: Vec<(&'static str, Vec3)>,
}

impl LowerMidline {
    /// Reads the profile below `tip` (the nose tip found).
    pub fn read(scan: &AlignedScan, frame: &Frame, template: &Template, tip: Vec3) -> Self {
        let depths = ValleyDepths::of(template, frame);
        let features = Profile::cross_section(scan, frame, tip)
            .map(|profile| {
                let profile = profile.smoothed(frame.radius(SMOOTHING));
                profile
                    .named_features(frame, depths.as_ref())
                    .into_iter()
                    .map(|(name, k)| {
                        let (height, forward) = profile.point_at(k);
                        let on_section = tip
                            + UP * (height - tip.dot(UP))
                            + FORWARD * (forward - tip.dot(FORWARD));
                        (name, on_section)
                    })
                    .collect()
            })
            .unwrap_or_default();
        Self { features }
    }

    fn point_of(&self, feature: &str) -> Option<Vec3> {
        self.features
            .iter()
            .find(|(name, _)| *name == feature)
            .map(|&(_, point)| point)
    }

    /// The sphere centre of fiducial `name`, which the frame placed at `centre`: on the
    /// profile's point for a midline feature it shows, moved to the height of the feature
    /// that guides it for the others ([`guide`]); None when no feature does.
    pub fn place(
        &self,
        name: &str,
        centre: Vec3,
        template: &Template,
        frame: &Frame,
    ) -> Option<Vec3> {
        let feature = guide(name)?;
        let point = self.point_of(feature)?;
        let own = template.fiducial(feature)?;
        let shift = (point - frame.centre(own.position)).dot(UP);
        if shift.abs() > frame.radius(MAX_SHIFT) {
            None
        } else if name == feature {
            Some(point)
        } else {
            let beyond = (shift.abs() - frame.radius(FOLLOWER_SLACK)).max(0.0);
            Some(centre + UP * beyond.copysign(shift))
        }
    }
}

/// The profile feature whose height places a fiducial's sphere, if any.
fn guide(name: &str) -> Option<&'static str> {
    Some(match name {
        "sto" | "ch_L" | "ch_R" => "sto",
        "li" => "li",
        "sl" => "sl",
        "pg" | "me" => "pg",
        _ => return None,
    })
}

/// How far below the nose tip (scan units, along the template's up) the template has its
/// subnasale and its stomion: which of the two a profile's first valley below the tip is.
/// None for a template without those fiducials, which then has only whole chains named.
struct ValleyDepths {
    subnasale: f32,
    stomion: f32,
}

impl ValleyDepths {
    fn of(template: &Template, frame: &Frame) -> Option<Self> {
        let height = |name: &str| template.fiducial(name).map(|f| f.position.dot(UP));
        let tip = height("prn")?;
        let below_tip = |name: &str| height(name).map(|h| frame.radius(tip - h));
        Some(Self {
            subnasale: below_tip("sn")?,
            stomion: below_tip("sto")?,
        })
    }

    /// Whether a valley `depth` below the tip lies nearer the subnasale's depth than the
    /// stomion's.
    fn nearer_subnasale(&self, depth: f32) -> bool {
        (depth - self.subnasale).abs() <= (depth - self.stomion).abs()
    }
}

/// How far forward the midline section is at heights `top`, `top - step`, ... .
struct Profile {
    top: f32,
    step: f32,
    forward: Vec<f32>,
}

impl Profile {
    /// The scan cut by the midline plane: each triangle the plane crosses gives a segment,
    /// and every height step the segment spans takes the segment's forwardness there if it
    /// is the farthest forward yet (the profile is the face's silhouette from the side).
    /// Heights no segment reaches are interpolated from their neighbours. None when the cut
    /// misses the face below the tip.
    ///
    /// Heights and forwardness are along the template's axes, in which the alignment put the
    /// scan upright, not the frame's: the similarity fitted to a round's fiducials tilts by
    /// several degrees (7 on a jaw-open synthetic scan), and a tilt decides which of the
    /// lips' ridges stand out in the profile.
    fn cross_section(scan: &AlignedScan, frame: &Frame, tip: Vec3) -> Option<Self> {
        let (up, forward_axis) = (UP, FORWARD);
        let step = frame.radius(STEP);
        let top = tip.dot(up);
        let bins = (frame.radius(REACH_DOWN) / step).ceil() as usize + 1;
        let nearest_forward = tip.dot(forward_axis) - frame.radius(REACH_BACK);
        let mut forward = vec![f32::NEG_INFINITY; bins];
        let positions = scan.surface.positions();
        for corners in scan.surface.topology().triangles() {
            let p = corners.map(|v| positions[v as usize]);
            let Some([a, b]) = plane_cut(p, frame.midline_point, frame.midline_normal) else {
                continue;
            };
            let (ha, hb) = (a.dot(up), b.dot(up));
            let (fa, fb) = (a.dot(forward_axis), b.dot(forward_axis));
            if fa.max(fb) < nearest_forward {
                continue;
            }
            let first = ((top - ha.max(hb)) / step).ceil().max(0.0) as usize;
            let last = ((top - ha.min(hb)) / step).floor();
            if last < 0.0 {
                continue;
            }
            let last = (last as usize).min(bins - 1);
            for (k, value) in forward.iter_mut().enumerate().take(last + 1).skip(first) {
                let height = top - k as f32 * step;
                let t = if hb != ha {
                    (height - ha) / (hb - ha)
                } else {
                    0.5
                };
                *value = value.max(fa + t * (fb - fa));
            }
        }
        fill_gaps(&mut forward)?;
        Some(Self { top, step, forward })
    }

    fn smoothed(&self, sigma: f32) -> Self {
        let sigma_bins = sigma / self.step;
        let reach = (3.0 * sigma_bins).ceil() as isize;
        let kernel: Vec<f32> = (-reach..=reach)
            .map(|i| (-0.5 * (i as f32 / sigma_bins).powi(2)).exp())
            .collect();
        let total: f32 = kernel.iter().sum();
        let last = self.forward.len() as isize - 1;
        let forward = (0..=last)
            .map(|k| {
                kernel
                    .iter()
                    .zip(-reach..=reach)
                    .map(|(w, i)| w * self.forward[(k + i).clamp(0, last) as usize])
                    .sum::<f32>()
                    / total
            })
            .collect();
        Self {
            top: self.top,
            step: self.step,
            forward,
        }
    }

    /// The features with their steps, named top down from the subnasale.
    ///
    /// The whole chain, the nose tip and six features, names itself. A part of it does not
    /// say which part it is, and is named only when its first valley below the tip lies
    /// nearer the template's subnasale depth than its stomion's: then what is missing is the
    /// lower end (a receding chin makes no ridge, a scan may end at the chin). A deeper first
    /// valley is the stomion under an upper lip sloping back from the nose with no subnasale
    /// valley or upper-lip ridge (james), and that chain is left unnamed: named from the
    /// stomion down, james's eye points (36-47) were placed 1.6 mm worse (the rounds' fit
    /// leaves points the profile placed out, and james's pose then rests on its upper face
    /// alone) and its 17-67 mean went from 4.34 to 5.49%. None either when the profile shows more
    /// extremes than there are features (a ripple the persistence let through, a beard).
    /// The chin is named only when the profile falls away below it: a scan cut off at the
    /// chin ends on its front or on the way up to it.
    fn named_features(
        &self,
        frame: &Frame,
        depths: Option<&ValleyDepths>,
    ) -> Vec<(&'static str, usize)> {
        let extremes = self.extremes(frame);
        // The first extreme is the nose tip, at the profile's top.
        let below_tip = extremes.get(1..).unwrap_or_default();
        let Some(&valley) = below_tip.first() else {
            return Vec::new();
        };
        if below_tip.len() > FEATURES.len() {
            return Vec::new();
        }
        let whole = below_tip.len() == FEATURES.len();
        let depth = valley as f32 * self.step;
        if !whole && !depths.is_some_and(|d| d.nearer_subnasale(depth)) {
            return Vec::new();
        }
        let mut named: Vec<(&'static str, usize)> = FEATURES
            .iter()
            .copied()
            .zip(below_tip.iter().copied())
            .collect();
        if let Some(&("pg", chin)) = named.last() {
            let below_chin = self.forward[chin..]
                .iter()
                .copied()
                .fold(f32::INFINITY, f32::min);
            if below_chin > self.forward[chin] - frame.radius(CHIN_FALL) {
                named.pop();
            }
        }
        named
    }

    /// The steps of the profile's alternating ridges and valleys, top down, starting with a
    /// ridge (the nose tip). An extreme counts once the profile has turned from it by
    /// [`PERSISTENCE`], so noise and small bumps on a slope make none.
    fn extremes(&self, frame: &Frame) -> Vec<usize> {
        let persistence = frame.radius(PERSISTENCE);
        let mut found = Vec::new();
        let mut ridge = true;
        let mut best = 0;
        for (k, &value) in self.forward.iter().enumerate() {
            let beyond = if ridge {
                value > self.forward[best]
            } else {
                value < self.forward[best]
            };
            let turned = if ridge {
                value < self.forward[best] - persistence
            } else {
                value > self.forward[best] + persistence
            };
            if beyond {
                best = k;
            } else if turned {
                found.push(best);
                ridge = !ridge;
                best = k;
            }
        }
        found
    }

    /// The height and forwardness of the extreme at step `k`: the vertex of the parabola
    /// through it and its neighbours, so that the point moves smoothly with the surface
    /// rather than a step at a time.
    fn point_at(&self, k: usize) -> (f32, f32) {
        let (offset, forward) = match (k.checked_sub(1), self.forward.get(k + 1)) {
            (Some(before), Some(&c)) => {
                let (a, b) = (self.forward[before], self.forward[k]);
                let curvature = a - 2.0 * b + c;
                let x = if curvature != 0.0 {
                    (0.5 * (a - c) / curvature).clamp(-0.5, 0.5)
                } else {
                    0.0
                };
                (x, b + 0.5 * (c - a) * x + 0.5 * curvature * x * x)
            }
            _ => (0.0, self.forward[k]),
        };
        (self.top - (k as f32 + offset) * self.step, forward)
    }
}

/// Where the plane through `point` with unit `normal` cuts the triangle `p`: the segment
/// between its two crossed edges, or None when the triangle lies on one side.
fn plane_cut(p: [Vec3; 3], point: Vec3, normal: Vec3) -> Option<[Vec3; 2]> {
    let side = p.map(|q| (q - point).dot(normal));
    let mut cut = [Vec3::ZERO; 2];
    let mut count = 0;
    for (a, b) in [(0, 1), (1, 2), (2, 0)] {
        if (side[a] < 0.0) != (side[b] < 0.0) {
            let t = side[a] / (side[a] - side[b]);
            cut[count] = p[a].lerp(p[b], t);
            count += 1;
        }
    }
    (count == 2).then_some(cut)
}

/// Interpolates the heights no segment reached between their neighbours and drops those
/// after the last one reached. Fails when no height below the top was reached.
fn fill_gaps(forward: &mut Vec<f32>) -> Option<()> {
    let reached: Vec<usize> = (0..forward.len())
        .filter(|&k| forward[k].is_finite())
        .collect();
    let (&first, &last) = (reached.first()?, reached.last()?);
    if last == 0 {
        return None;
    }
    forward.truncate(last + 1);
    for k in 0..first {
        forward[k] = forward[first];
    }
    for pair in reached.windows(2) {
        let (a, b) = (pair[0], pair[1]);
        for k in a + 1..b {
            let t = (k - a) as f32 / (b - a) as f32;
            forward[k] = forward[a] + t * (forward[b] - forward[a]);
        }
    }
    Some(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn identity_frame() -> Frame {
        Frame {
            guess: crate::align::Similarity::IDENTITY,
            midline_point: Vec3::ZERO,
            midline_normal: Vec3::X,
        }
    }

    /// A profile through `knots` (millimetres below the tip, millimetres forward), straight
    /// between them, sampled every half millimetre down to the last knot.
    fn through(knots: &[(f32, f32)]) -> Profile {
        let end = knots.last().unwrap().0;
        let forward = (0..=(end / 0.5) as usize)
            .map(|k| {
                let depth = k as f32 * 0.5;
                let i = knots.iter().rposition(|&(d, _)| d <= depth).unwrap();
                let (d0, f0) = knots[i];
                let (d1, f1) = knots[(i + 1).min(knots.len() - 1)];
                let t = if d1 > d0 {
                    (depth - d0) / (d1 - d0)
                } else {
                    0.0
                };
                0.001 * (f0 + t * (f1 - f0))
            })
            .collect();
        Profile {
            top: 0.0,
            step: 0.0005,
            forward,
        }
    }

    /// The nose tip, the subnasale 20 mm below it, the upper lip at 26, the lips' parting at
    /// 32, the lower lip at 36, the labiomental fold at 46, the chin at 56, and the fall
    /// under the chin.
    const WHOLE_CHAIN: [(f32, f32); 9] = [
        (0.0, 0.0),
        (20.0, -16.0),
        (26.0, -12.0),
        (32.0, -15.0),
        (36.0, -12.0),
        (46.0, -18.0),
        (56.0, -15.0),
        (70.0, -30.0),
        (75.0, -33.0),
    ];

    /// The template's valleys as deep below the tip as [`WHOLE_CHAIN`]'s.
    const DEPTHS: ValleyDepths = ValleyDepths {
        subnasale: 0.020,
        stomion: 0.032,
    };

    fn named(knots: &[(f32, f32)]) -> Vec<&'static str> {
        through(knots)
            .named_features(&identity_frame(), Some(&DEPTHS))
            .into_iter()
            .map(|(name, _)| name)
            .collect()
    }

    #[test]
    fn the_whole_chain_names_the_lower_face() {
        let profile = through(&WHOLE_CHAIN);
        let named = profile.named_features(&identity_frame(), Some(&DEPTHS));
        assert_eq!(named.len(), FEATURES.len(), "{named:?}");
        for (i, &(name, k)) in named.iter().enumerate() {
            assert_eq!(name, FEATURES[i]);
            let (depth, _) = WHOLE_CHAIN[i + 1];
            let (height, _) = profile.point_at(k);
            assert!((height + 0.001 * depth).abs() < 0.0005, "{name}: {height}");
        }
    }

    /// A profile along [`WHOLE_CHAIN`] that ends at `end` mm below the tip.
    fn ending_at(end: f32) -> Vec<(f32, f32)> {
        let last = through(&WHOLE_CHAIN).forward[(end / 0.5) as usize];
        WHOLE_CHAIN
            .iter()
            .copied()
            .filter(|&(d, _)| d < end)
            .chain([(end, 1000.0 * last)])
            .collect()
    }

    #[test]
    fn a_chain_missing_its_lower_end_is_named_from_the_subnasale() {
        // A scan ending on the chin's front, 2 mm below its ridge (not the fall under the
        // chin), names all but the chin.
        assert_eq!(named(&ending_at(58.0)), ["sn", "ls", "sto", "li", "sl"]);
        // Ending on the way up to the chin, or a receding chin with no ridge of its own: the
        // last extreme is the labiomental fold.
        assert_eq!(named(&ending_at(50.0)), ["sn", "ls", "sto", "li", "sl"]);
        // Ending below the lower lip.
        assert_eq!(named(&ending_at(40.0)), ["sn", "ls", "sto", "li"]);
    }

    #[test]
    fn a_template_without_subnasale_or_stomion_has_only_whole_chains_named() {
        let without = |knots: &[(f32, f32)]| through(knots).named_features(&identity_frame(), None);
        assert_eq!(without(&WHOLE_CHAIN).len(), FEATURES.len());
        assert!(without(&ending_at(50.0)).is_empty());
    }

    #[test]
    fn a_chain_whose_first_valley_is_not_the_subnasale_names_nothing() {
        // The upper lip sloping back from the nose with no valley or ridge (as on james):
        // the first valley is the stomion, 32 mm below the tip.
        let sloping: Vec<(f32, f32)> = [(0.0, 0.0), (30.0, -14.0)]
            .into_iter()
            .chain(WHOLE_CHAIN[3..].iter().copied())
            .collect();
        assert!(named(&sloping).is_empty());
        // More extremes than features: a ripple on the chin.
        let rippled: Vec<(f32, f32)> = WHOLE_CHAIN[..7]
            .iter()
            .copied()
            .chain([(60.0, -18.0), (63.0, -16.0), (70.0, -30.0), (75.0, -33.0)])
            .collect();
        assert!(named(&rippled).is_empty(), "{:?}", named(&rippled));
    }

    #[test]
    fn extremes_alternate_and_ignore_wiggles_below_the_persistence() {
        // A ridge at 2, a valley at 5 and a ridge at 8; the rise of 0.0001 at 4, on the way
        // down, is below the persistence and no extreme.
        let forward = vec![
            0.0, 0.002, 0.003, 0.0021, 0.0022, 0.0, 0.0012, 0.002, 0.003, 0.0028, 0.002,
        ];
        let profile = Profile {
            top: 0.0,
            step: 0.001,
            forward,
        };
        assert_eq!(profile.extremes(&identity_frame()), vec![2, 5, 8]);
    }

    #[test]
    fn gaps_are_bridged_and_the_unreached_end_dropped() {
        let mut forward = vec![
            f32::NEG_INFINITY,
            1.0,
            f32::NEG_INFINITY,
            3.0,
            f32::NEG_INFINITY,
        ];
        fill_gaps(&mut forward).unwrap();
        assert_eq!(forward, vec![1.0, 1.0, 2.0, 3.0]);
        assert!(fill_gaps(&mut vec![f32::NEG_INFINITY; 3]).is_none());
    }

    #[test]
    fn a_plane_cuts_a_crossing_triangle_in_a_segment_and_misses_one_beside_it() {
        let crossing = [
            Vec3::new(-1.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 2.0),
        ];
        let [a, b] = plane_cut(crossing, Vec3::ZERO, Vec3::X).unwrap();
        assert!(a.abs_diff_eq(Vec3::ZERO, 1e-6), "{a}");
        assert!(b.abs_diff_eq(Vec3::new(0.0, 0.0, 1.0), 1e-6), "{b}");
        let beside = crossing.map(|p| p + Vec3::X * 2.0);
        assert!(plane_cut(beside, Vec3::ZERO, Vec3::X).is_none());
    }
}
