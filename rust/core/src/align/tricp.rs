//! Trimmed ICP (Chetverikov, Svirko, Stepanov and Krsek, ICPR 2002).
//!
//! Each iteration pairs every sampled scan point with its closest template point, keeps the
//! best fraction `xi` of the pairs (the *overlap*), and solves Horn's closed form on the kept
//! pairs. Trimming is what lets a scan with hair, shoulders or missing parts align: whatever
//! has no counterpart on the template is simply not paired.
//!
//! The overlap is either fixed or chosen automatically by the TrICP objective
//! `psi(xi) = e(xi) / xi^(1 + lambda)` with `lambda = 2`, where `e(xi)` is the trimmed mean
//! squared error of the best `xi` pairs. Chetverikov et al. minimise it by running TrICP for each
//! candidate overlap; we minimise it afresh at every iteration over the current pairing, which
//! costs one selection pass per candidate overlap instead of one whole registration each, and
//! lands on the same minimum once the pairing has settled.
//!
//! The best `k` pairs are found by selection (`select_nth_unstable`), O(n), not by sorting.
//! The candidate overlaps are visited in increasing order, each selection working only on what
//! the previous one left above its split, so the prefix of the pair array is the best `k` pairs
//! for every candidate at once.

use glam::Vec3;
use rayon::prelude::*;

use super::Similarity;
use super::horn::absolute_orientation;
use super::target::{AlignTarget, Closest, NO_TRIANGLE, NO_VERTEX, close};

/// The exponent of the overlap penalty in the TrICP objective (Chetverikov et al. use 2).
const LAMBDA: i32 = 2;
/// Step between the candidate overlaps of the automatic choice.
const OVERLAP_STEP: f64 = 0.025;
/// Below this many points the pairing runs on one thread: the global search is already
/// parallel over its seeds.
const PARALLEL_PAIRING: usize = 2048;

/// How the closest template point of each scan point is found.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Pairing {
    /// The exact closest point (on the template surface, when it has one): for the final
    /// registration.
    Exact,
    /// The closest point within the query's k-d tree bucket: for ranking search candidates.
    Approximate,
}

/// How many pairs Trimmed ICP keeps.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Overlap {
    /// Chosen every iteration by the TrICP objective, never below `min`.
    Automatic { min: f64 },
    /// Always this fraction of the sampled scan points.
    Fixed(f64),
}

/// Where a run of Trimmed ICP ended.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IcpState {
    /// Normalised scan -> normalised template.
    pub transform: Similarity,
    /// Trimmed mean squared distance of the kept pairs (normalised units).
    pub mse: f64,
    /// Fraction of the points kept.
    pub overlap: f64,
    /// TrICP objective `mse / overlap^(1 + lambda)`: what candidates are ranked by.
    pub objective: f64,
    /// Horn solves performed.
    pub iterations: usize,
}

/// One closest-point pair: squared distance, scan point index, template point. A `bounded`
/// pair holds only a lower bound of the squared distance and no template point (see
/// [`Memory`]); trimming resolves every bounded pair it would keep.
#[derive(Clone, Copy, Debug)]
struct Pair {
    distance: f32,
    scan: u32,
    template: Vec3,
    bounded: bool,
}

/// Runs Trimmed ICP from `start` for at most `iterations` Horn solves. With a positive
/// `tolerance` it stops early, after [`PATIENCE`] iterations in a row that did not lower the
/// TrICP objective by that fraction, and returns the best state it saw; with none it runs all
/// the iterations and returns the last. The returned transform is always the one its MSE was
/// measured at.
///
/// With `accelerate`, plain ICP's slow crawl along a shallow valley is shortened as Besl and
/// McKay (1992) proposed: when two successive steps point the same way (within
/// [`ACCELERATION_DEGREES`] in the parameter space of rotation vector, translation and log
/// scale) and shrink, their geometric series is summed and the pose it leads to is tried; it
/// replaces the plain step only when its TrICP objective is lower. Without it, starts a few
/// degrees apart stop at the iteration cap in different places of the same valley.
///
/// `memory` is what exact pairing learnt of each point in earlier runs on the same points (or a
/// prefix of them), and what this run learns (see [`PairMemory`]).
#[allow(clippy::too_many_arguments)]
pub fn trimmed_icp(
    points: &[Vec3],
    target: &AlignTarget,
    start: Similarity,
    overlap: Overlap,
    pairing: Pairing,
    iterations: usize,
    tolerance: f64,
    accelerate: bool,
    memory: &mut PairMemory,
) -> IcpState {
    let mut pairs = Vec::with_capacity(points.len());
    let mut spare = Vec::with_capacity(points.len());
    let (mut from, mut to) = (Vec::new(), Vec::new());
    let memory = memory.for_points(points.len());
    let mut evaluate = |transform: Similarity, pairs: &mut Vec<Pair>, solves: usize| {
        pair_up(points, target, &transform, pairing, memory, pairs);
        let (kept, mse) = trim_exactly(points, target, &transform, memory, pairs, overlap);
        let fraction = kept as f64 / points.len() as f64;
        (
            IcpState {
                transform,
                mse,
                overlap: fraction,
                objective: mse / fraction.powi(1 + LAMBDA),
                iterations: solves,
            },
            kept,
        )
    };
    let (mut state, mut kept) = evaluate(start, &mut pairs, 0);
    let mut progress = Progress::new(&state);
    let mut last_step: Option<Step> = None;
    loop {
        progress.record(&state, tolerance);
        let settled = tolerance > 0.0 && progress.stalled >= PATIENCE;
        if state.iterations == iterations || settled || state.mse == 0.0 {
            return progress.result(&state, tolerance);
        }
        from.clear();
        to.clear();
        for pair in &pairs[..kept] {
            from.push(points[pair.scan as usize]);
            to.push(pair.template);
        }
        let next = match absolute_orientation(&from, &to, None) {
            Ok(next) => next,
            // The kept pairs collapsed onto one point: nothing better can be solved for.
            Err(_) => return progress.result(&state, tolerance),
        };
        let solves = state.iterations + 1;
        let step = Step::between(&state.transform, &next);
        let (mut candidate, mut candidate_kept) = evaluate(next, &mut spare, solves);
        std::mem::swap(&mut pairs, &mut spare);
        last_step = match last_step {
            Some(before) if accelerate => match step.extrapolation(&before) {
                Some(factor) => {
                    let jump = step.scaled(factor).applied_to(&next);
                    let (ahead, ahead_kept) = evaluate(jump, &mut spare, solves);
                    if ahead.objective < candidate.objective {
                        std::mem::swap(&mut pairs, &mut spare);
                        (candidate, candidate_kept) = (ahead, ahead_kept);
                        None
                    } else {
                        Some(step)
                    }
                }
                None => Some(step),
            },
            _ => Some(step),
        };
        (state, kept) = (candidate, candidate_kept);
    }
}

/// Iterations in a row without a significant improvement after which Trimmed ICP stops.
const PATIENCE: usize = 5;

/// The best state so far, and for how many iterations the objective has not dropped by the
/// tolerance below it.
///
/// Once the pairs have settled, Trimmed ICP crawls along a shallow valley: each step moves the
/// pose by thousandths of a degree, and the objective drifts up and down rather than settling,
/// as kept pairs swap in and out of the trimmed set (on menpo3d's james it stayed within 0.1%
/// of its value at iteration 20 for the next 80, never changing by less than 1e-8 from one
/// iteration to the next, the old stopping rule). Waiting for it to stop changing does not
/// end; stopping when it has stopped *improving*, and keeping the best pose seen, does.
struct Progress {
    best: IcpState,
    /// The objective the next significant improvement must beat.
    mark: f64,
    stalled: usize,
}

impl Progress {
    fn new(start: &IcpState) -> Self {
        Self {
            best: *start,
            mark: start.objective,
            stalled: 0,
        }
    }

    /// What a run that ends at `last` returns: with a tolerance the best state seen, else the
    /// last (the search ranks starts after a fixed number of iterations). Either way it counts
    /// all the Horn solves done.
    fn result(&self, last: &IcpState, tolerance: f64) -> IcpState {
        let mut result = if tolerance > 0.0 { self.best } else { *last };
        result.iterations = last.iterations;
        result
    }

    fn record(&mut self, state: &IcpState, tolerance: f64) {
        if state.iterations == 0 {
            return;
        }
        if state.objective < self.best.objective {
            self.best = *state;
        }
        if state.objective < self.mark * (1.0 - tolerance) {
            self.mark = state.objective;
            self.stalled = 0;
        } else {
            self.stalled += 1;
        }
    }
}

/// Two successive steps closer than this in direction are extrapolated.
const ACCELERATION_DEGREES: f64 = 10.0;
/// The longest extrapolation, in steps.
const MAX_EXTRAPOLATION: f64 = 25.0;

/// A change of pose in the parameters (rotation vector, translation, log scale); in the
/// normalised frames all three are of order one.
#[derive(Clone, Copy, Debug)]
struct Step {
    rotation: glam::DVec3,
    translation: glam::DVec3,
    log_scale: f64,
}

impl Step {
    fn between(a: &Similarity, b: &Similarity) -> Self {
        Self {
            rotation: (b.rotation * a.rotation.inverse())
                .normalize()
                .to_scaled_axis(),
            translation: b.translation - a.translation,
            log_scale: (b.scale / a.scale).ln(),
        }
    }

    fn dot(&self, other: &Self) -> f64 {
        self.rotation.dot(other.rotation)
            + self.translation.dot(other.translation)
            + self.log_scale * other.log_scale
    }

    fn scaled(&self, factor: f64) -> Self {
        Self {
            rotation: self.rotation * factor,
            translation: self.translation * factor,
            log_scale: self.log_scale * factor,
        }
    }

    fn applied_to(&self, t: &Similarity) -> Similarity {
        Similarity::new(
            (glam::DQuat::from_scaled_axis(self.rotation) * t.rotation).normalize(),
            t.scale * self.log_scale.exp(),
            t.translation + self.translation,
        )
    }

    /// How many more of this step the shrinking series `before, self, ...` still has to go
    /// (`r / (1 - r)` for the ratio `r` of their lengths), when the two point the same way.
    fn extrapolation(&self, before: &Self) -> Option<f64> {
        let (length, before_length) = (self.dot(self).sqrt(), before.dot(before).sqrt());
        if !(length > 0.0 && before_length > length) {
            return None;
        }
        let cosine = self.dot(before) / (length * before_length);
        if cosine < ACCELERATION_DEGREES.to_radians().cos() {
            return None;
        }
        let ratio = length / before_length;
        Some((ratio / (1.0 - ratio)).min(MAX_EXTRAPOLATION))
    }
}

/// What the exact pairing remembers of one scan point from one call to the next: its closest
/// template vertex, where the walk to the next one starts, and where the point last was paired
/// exactly and how far from the template it lay then.
///
/// The distance to the template changes no faster than the point moves, so a point now at `q`
/// lies at least `distance - |q - at|` from the template. Points far off it (the 30% a face
/// scan's automatic overlap trims away against the template, more with hair) are where the
/// walk cannot prove its end the closest vertex and the k-d tree is asked, at every iteration
/// of every run: two fifths of the alignment's time. Their bound alone is enough wherever it
/// shows they are trimmed; only the ones trimming would keep are then paired exactly
/// ([`trim_exactly`]), so the kept pairs, the overlap and the objective are those of exact
/// pairing. On a 100k-point scan (`profile_align` dense) the alignment went from about 427 to
/// 332 ms, the polish from about 260 to 185 ms.
///
/// But for rare pairs: a pair's distance is to the triangles around its closest vertex, which
/// miss the closest surface point where the surface folds back within an edge or two, and where
/// the closest vertex then changes, that distance can drop faster than the point moved, below
/// its bound. On a grid crumpled by up to an edge length, 12 of 1,986 bounds exceeded their
/// pair's distance; on `profile_align`'s 100k-point scans, resolving more of the bounded pairs
/// changed the course of the alignment by 0.05 degrees. A bound that always holds, the
/// distance to the closest vertex less the longest edge near it, is too weak to spare the
/// tree: 25% slower.
///
/// And a point that has moved only a little since it was last paired by a certified walk
/// still has the same closest vertex, as far as that walk could tell
/// ([`Closest::vertex_steady`]): it is paired on that vertex's triangles without a walk, and
/// when it moved less still, on the one triangle its pair was on ([`Closest::steady`]).
#[derive(Clone, Copy)]
struct Memory {
    guess: u32,
    /// Where the point was when last paired exactly, and its distance (not squared) then;
    /// NaN before the first time.
    at: Vec3,
    distance: f32,
    /// The triangle its closest point was on then, and how far from `at` it may move with its
    /// closest vertex still `guess` and with its closest point still on that triangle.
    triangle: u32,
    vertex_steady: f32,
    steady: f32,
}

/// Kept inside every steady distance, in the normalised frame (where the template region's RMS
/// radius is one): far above the rounding of its arithmetic (single precision at coordinates of
/// order one, about 1e-7), so that a point paired on its remembered triangle always gets the
/// pair a whole search would give it.
const STEADY_MARGIN: f32 = 1e-5;

/// What exact pairing has learnt of every scan point of a sample (see [`Memory`]), handed from
/// one Trimmed ICP run to the next on the same points.
///
/// What it holds stays true whatever pose the next run starts from: a guess is only where a
/// walk starts, and a bound holds wherever the point has moved since. So a run that starts
/// near where another ended (the polish's hops, the continuation of a hop's trial, the
/// final convergence) walks from that run's closest vertices and bounds its far points at
/// once, instead of asking the k-d tree for every point of its first pairing.
///
/// With the steady pairs of [`Memory`], measured by cachegrind (deterministic, where the
/// shared machine's wall clock varied by 20% from minute to minute) on one alignment of
/// `profile_align`, against the build before, with the same pose to within 1e-15:
/// a scan of `bench/align/bench_align.py` 4.42 -> 4.26 G instructions (-4%) and
/// 38.9 -> 33.2 M L1 data misses (-15%); the 100k-point scan against the ICT head it was
/// sampled from (`dense-ict`) -21% instructions, -32% misses (wall medians 346 -> 286 ms);
/// against the built-in template (`dense`) -6% and -23% (these two with the reading of the
/// meshes counted in).
#[derive(Clone, Default)]
pub(crate) struct PairMemory(Vec<Memory>);

impl PairMemory {
    /// The memory of `count` points, nothing known of those not seen before.
    fn for_points(&mut self, count: usize) -> &mut [Memory] {
        self.0.resize(count.max(self.0.len()), Memory::NONE);
        &mut self.0[..count]
    }
}

/// How much of a bound a pair is given: less than all of it, so that rounding never makes a
/// bound exceed the distance.
const BOUND_MARGIN: f32 = 1.0 - 1e-4;

impl Memory {
    const NONE: Self = Self {
        guess: NO_VERTEX,
        at: Vec3::ZERO,
        distance: f32::NAN,
        triangle: NO_TRIANGLE,
        vertex_steady: 0.0,
        steady: 0.0,
    };

    /// The exact pair of the point now at `q`, from the k-d tree (its walk did not certify a
    /// closest vertex), remembered.
    fn pair_by_tree(&mut self, target: &AlignTarget, q: Vec3, scan: u32) -> Pair {
        let found = target.closest_point(q);
        self.learn(q, &found);
        Pair::exact(found.distance, scan, found.point)
    }

    fn learn(&mut self, q: Vec3, found: &Closest) {
        self.guess = found.vertex;
        self.at = q;
        self.distance = found.distance.sqrt();
        self.triangle = found.triangle;
        self.vertex_steady = found.vertex_steady;
        self.steady = found.steady;
    }

    /// The exact pair of the point now at `q` without a walk, when it has not moved far
    /// enough from where it was last paired to have another closest vertex: from its
    /// remembered triangle when that is still the closest, else from the vertex's triangles
    /// (learnt, so its steady distances are then measured from `q`).
    fn steady_pair(&mut self, target: &AlignTarget, q: Vec3) -> Option<(f32, Vec3)> {
        let moved = q.distance(self.at);
        if moved + STEADY_MARGIN < self.steady {
            return Some(target.closest_known(self.guess, self.triangle, q));
        }
        if moved + STEADY_MARGIN < self.vertex_steady {
            // Still inside the ball where `guess` is the closest vertex: so is the ball about
            // `q` of what is left of its radius.
            let found = target.closest_around(self.guess, q, self.vertex_steady - moved);
            self.learn(q, &found);
            return Some((found.distance, found.point));
        }
        None
    }

    /// The lower bound of the squared distance from `q` to the template, when there is one.
    fn bound(&self, q: Vec3) -> Option<f32> {
        let bound = (self.distance - q.distance(self.at)) * BOUND_MARGIN;
        (bound > 0.0).then_some(bound * bound)
    }
}

impl Pair {
    fn exact(distance: f32, scan: u32, template: Vec3) -> Self {
        Self {
            distance,
            scan,
            template,
            bounded: false,
        }
    }

    fn bounded(bound: f32, scan: u32) -> Self {
        Self {
            distance: bound,
            scan,
            template: Vec3::NAN,
            bounded: true,
        }
    }
}

/// Closest template point of every transformed scan point: exact, or with `Pairing::Exact`
/// a lower bound of the distance where no walk certifies the closest vertex and the point's
/// [`Memory`] gives one.
fn pair_up(
    points: &[Vec3],
    target: &AlignTarget,
    transform: &Similarity,
    pairing: Pairing,
    memory: &mut [Memory],
    pairs: &mut Vec<Pair>,
) {
    let place = placement(transform);
    let pair = |(i, (&p, memory)): (usize, (&Vec3, &mut Memory))| {
        let q = place(p);
        let scan = i as u32;
        match pairing {
            Pairing::Exact => {
                if let Some((distance, template)) = memory.steady_pair(target, q) {
                    return Pair::exact(distance, scan, template);
                }
                match target.certified_closest_point(q, memory.guess) {
                    Some(found) => {
                        memory.learn(q, &found);
                        Pair::exact(found.distance, scan, found.point)
                    }
                    None => match memory.bound(q) {
                        Some(bound) => Pair::bounded(bound, scan),
                        None => memory.pair_by_tree(target, q, scan),
                    },
                }
            }
            Pairing::Approximate => {
                let (distance, vertex) = close(&target.tree, q);
                Pair::exact(distance, scan, target.points[vertex as usize])
            }
        }
    };
    pairs.clear();
    if points.len() >= PARALLEL_PAIRING {
        let with_memory = points.par_iter().zip(memory.par_iter_mut());
        pairs.par_extend(with_memory.enumerate().map(pair));
    } else {
        let with_memory = points.iter().zip(memory.iter_mut());
        pairs.extend(with_memory.enumerate().map(pair));
    }
}

/// Where `transform` takes a scan point, in single precision (the pairing's arithmetic, the
/// same for every pair of one pose).
fn placement(transform: &Similarity) -> impl Fn(Vec3) -> Vec3 + Sync {
    let linear = transform.linear_f32();
    let shift = transform.translation.as_vec3();
    move |p| linear * p + shift
}

/// Pairs exactly every bounded pair among `kept`; returns whether there was one (the pairs
/// must then be trimmed again).
fn resolve(
    points: &[Vec3],
    target: &AlignTarget,
    transform: &Similarity,
    memory: &mut [Memory],
    kept: &mut [Pair],
) -> bool {
    let place = placement(transform);
    let mut any = false;
    for pair in kept.iter_mut().filter(|p| p.bounded) {
        let i = pair.scan as usize;
        *pair = memory[i].pair_by_tree(target, place(points[i]), pair.scan);
        any = true;
    }
    any
}

/// Trims `pairs` as exact pairing would: the bounded pairs among the kept ones are paired
/// exactly ([`resolve`]) and the pairs trimmed again, until none is kept. Returns how many are
/// kept (in front) and their mean squared distance.
fn trim_exactly(
    points: &[Vec3],
    target: &AlignTarget,
    transform: &Similarity,
    memory: &mut [Memory],
    pairs: &mut [Pair],
    overlap: Overlap,
) -> (usize, f64) {
    // Each round pairs at least one more point exactly, so the rounds end.
    loop {
        let (kept, mse) = trim(pairs, overlap);
        if !resolve(points, target, transform, memory, &mut pairs[..kept]) {
            return (kept, mse);
        }
    }
}

/// Moves the kept pairs to the front; returns how many are kept and their mean squared distance.
fn trim(pairs: &mut [Pair], overlap: Overlap) -> (usize, f64) {
    let n = pairs.len();
    let count = |xi: f64| ((xi * n as f64).ceil() as usize).clamp(3.min(n), n);
    match overlap {
        Overlap::Fixed(xi) => {
            let k = count(xi);
            select_smallest(pairs, k);
            (k, mean_distance(&pairs[..k]))
        }
        Overlap::Automatic { min } => {
            // Candidate overlaps min, min + step, ..., 1, each a prefix of the one after it.
            let steps = ((1.0 - min) / OVERLAP_STEP).ceil() as usize;
            let candidates = (0..=steps).map(|j| count((min + j as f64 * OVERLAP_STEP).min(1.0)));
            let (mut done, mut sum) = (0, 0.0);
            let (mut best_k, mut best_psi, mut best_sum) = (n, f64::INFINITY, 0.0);
            for k in candidates {
                if k <= done {
                    continue;
                }
                select_smallest(&mut pairs[done..], k - done);
                sum += pairs[done..k]
                    .iter()
                    .map(|p| f64::from(p.distance))
                    .sum::<f64>();
                done = k;
                let xi = k as f64 / n as f64;
                let psi = (sum / k as f64) / xi.powi(1 + LAMBDA);
                if psi < best_psi {
                    (best_k, best_psi, best_sum) = (k, psi, sum);
                }
            }
            // The best prefix is already in front: later selections only reordered its tail.
            (best_k, best_sum / best_k as f64)
        }
    }
}

/// Puts the `k` closest pairs (in any order) before the others.
fn select_smallest(pairs: &mut [Pair], k: usize) {
    if k > 0 && k < pairs.len() {
        pairs.select_nth_unstable_by(k - 1, |a, b| a.distance.total_cmp(&b.distance));
    }
}

fn mean_distance(pairs: &[Pair]) -> f64 {
    pairs.iter().map(|p| f64::from(p.distance)).sum::<f64>() / pairs.len().max(1) as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pairs(distances: &[f32]) -> Vec<Pair> {
        distances
            .iter()
            .enumerate()
            .map(|(i, &d)| Pair::exact(d, i as u32, Vec3::ZERO))
            .collect()
    }

    #[test]
    fn fixed_overlap_keeps_the_closest_pairs() {
        let mut p = pairs(&[9.0, 1.0, 8.0, 2.0, 7.0, 3.0, 6.0, 4.0, 5.0, 0.0]);
        let (k, mse) = trim(&mut p, Overlap::Fixed(0.3));
        assert_eq!(k, 3);
        let mut kept: Vec<f32> = p[..k].iter().map(|p| p.distance).collect();
        kept.sort_by(f32::total_cmp);
        assert_eq!(kept, vec![0.0, 1.0, 2.0]);
        assert!((mse - 1.0).abs() < 1e-12);
    }

    #[test]
    fn automatic_overlap_cuts_where_the_outliers_start() {
        // 70 good pairs with small residuals, 30 far outliers, shuffled.
        let mut d: Vec<f32> = (0..70)
            .map(|i| 0.01 + 0.0001 * i as f32)
            .chain((0..30).map(|i| 5.0 + i as f32))
            .collect();
        d.reverse();
        d.swap(3, 80);
        let mut p = pairs(&d);
        let (k, mse) = trim(&mut p, Overlap::Automatic { min: 0.4 });
        assert_eq!(k, 70, "kept {k}");
        assert!(p[..k].iter().all(|p| p.distance < 1.0));
        assert!(mse < 0.02);
    }

    #[test]
    fn bounded_pairs_trim_as_exact_pairs_do() {
        // A plane, 400 scan points just off it and 200 far above it: once paired exactly,
        // the far ones are only bounded at the next pose, 4 units lower (where some of them
        // come close to the plane), and the pairs trimming keeps are exactly those of
        // pairing every point exactly.
        let mesh = super::super::target::tests::unit_grid(30);
        let target = AlignTarget::from_mesh(&mesh, None).unwrap();
        let raw = (0..600).map(|i| {
            let (x, y) = (3.0 + (i % 23) as f32, 3.0 + ((i * 7) % 23) as f32);
            let z = if i < 400 {
                0.05 * ((i % 5) as f32 - 2.0)
            } else {
                5.0 + (i % 9) as f32
            };
            // Heights all different: a tie at the trimming's cut may go either way.
            Vec3::new(x, y, z + 0.0001 * i as f32)
        });
        let points: Vec<Vec3> = raw.map(|p| target.normalisation.forward.apply(p)).collect();
        let overlap = Overlap::Automatic { min: 0.4 };
        let mut memory = vec![Memory::NONE; points.len()];
        let mut pairs = Vec::new();
        pair_up(
            &points,
            &target,
            &Similarity::IDENTITY,
            Pairing::Exact,
            &mut memory,
            &mut pairs,
        );
        assert!(pairs.iter().all(|p| !p.bounded));

        let unit = target.normalisation.forward.scale;
        let moved = Similarity::new(
            glam::DQuat::from_rotation_z(0.02),
            1.01,
            glam::DVec3::new(0.01, -0.005, -4.0 * unit),
        );
        pair_up(
            &points,
            &target,
            &moved,
            Pairing::Exact,
            &mut memory,
            &mut pairs,
        );
        let bounded = pairs.iter().filter(|p| p.bounded).count();
        assert!(bounded >= 150, "only {bounded} pairs bounded");
        let (kept, mse) = trim_exactly(&points, &target, &moved, &mut memory, &mut pairs, overlap);

        let mut exact = Vec::new();
        let mut fresh = vec![Memory::NONE; points.len()];
        pair_up(
            &points,
            &target,
            &moved,
            Pairing::Exact,
            &mut fresh,
            &mut exact,
        );
        let (exact_kept, exact_mse) = trim(&mut exact, overlap);
        let indices = |pairs: &[Pair]| {
            let mut scan: Vec<u32> = pairs.iter().map(|p| p.scan).collect();
            scan.sort_unstable();
            scan
        };
        assert_eq!(kept, exact_kept);
        assert_eq!(indices(&pairs[..kept]), indices(&exact[..exact_kept]));
        assert!(pairs[..kept].iter().all(|p| !p.bounded));
        assert!(
            (mse - exact_mse).abs() <= 1e-6 * exact_mse,
            "{mse} against {exact_mse}"
        );
    }

    #[test]
    fn a_run_that_starts_from_another_runs_memory_ends_where_a_fresh_one_does() {
        // Scan points on and off the bumpy sheets (a fifth of them far above), a first run,
        // then a second from a pose turned and shifted from where the first ended: with the
        // first's memory it pairs, and so ends, as a fresh run does.
        let target = super::super::target::tests::folded_sheets(0.3);
        let mut random = super::super::target::tests::random_numbers(987_654_321);
        let points: Vec<Vec3> = target
            .points
            .iter()
            .step_by(2)
            .enumerate()
            .map(|(i, &p)| {
                let lift = if i % 5 == 0 {
                    0.5
                } else {
                    0.02 * (random() - 0.5)
                };
                p + Vec3::new(0.0, 0.0, lift)
            })
            .collect();
        let overlap = Overlap::Automatic { min: 0.7 };
        let start = Similarity::new(glam::DQuat::from_rotation_y(0.05), 1.02, glam::DVec3::ZERO);
        let run = |from: Similarity, memory: &mut PairMemory| {
            trimmed_icp(
                &points,
                &target,
                from,
                overlap,
                Pairing::Exact,
                30,
                1e-3,
                true,
                memory,
            )
        };
        let mut memory = PairMemory::default();
        let first = run(start, &mut memory);
        assert!(
            memory.0.iter().any(|m| m.steady > 0.0),
            "nothing steady was learnt"
        );
        let t = first.transform;
        let hop = Similarity::new(
            (glam::DQuat::from_rotation_x(0.04) * t.rotation).normalize(),
            t.scale * 0.98,
            t.translation + glam::DVec3::new(0.01, 0.0, 0.0),
        );
        let carried = run(hop, &mut memory);
        let fresh = run(hop, &mut PairMemory::default());
        assert_eq!(carried.iterations, fresh.iterations);
        assert!(
            (carried.objective - fresh.objective).abs() <= 1e-6 * fresh.objective,
            "{} against {}",
            carried.objective,
            fresh.objective
        );
        assert!(carried.transform.rotation_degrees_to(&fresh.transform) < 1e-4);
    }

    #[test]
    fn automatic_overlap_keeps_everything_when_all_pairs_are_alike() {
        let mut p = pairs(&[1.0; 50]);
        assert_eq!(trim(&mut p, Overlap::Automatic { min: 0.4 }).0, 50);
    }
}
