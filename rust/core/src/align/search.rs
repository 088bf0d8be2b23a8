//! Global search over rotations (the seed's icosphere scheme), the Trimmed ICP that finishes
//! its best candidate, and the confidence of the result.
//!
//! After the pre-scale both point sets are centred with unit RMS radius, so a pose is mostly a
//! rotation. Trimmed ICP only finds the rotation from nearby starts, so starts are spread over
//! all of SO(3): each direction of an icosphere, turned onto the template's +Z axis, with
//! `roll_steps` roll angles about it. Two iterations from every start (in parallel) rank them
//! and the best quarter goes on for a few more; the distinct survivors are refined around with
//! half the angle on twice the points. The best few distinct candidates are converged; if the
//! winner would not be fully trusted (residual, coverage, distinctness), the search runs again
//! one icosphere level finer.

use std::collections::HashMap;
use std::num::NonZero;
use std::time::{Duration, Instant};

use glam::{DQuat, DVec3, Vec3};
use kiddo::SquaredEuclidean;
use rayon::prelude::*;

use super::target::{AlignTarget, CoverageTest, closest, point_tree};
use super::tricp::{IcpState, PairMemory, Pairing, trimmed_icp};
use super::{AlignParams, Similarity};

/// Fewest points a scan or template may have.
pub(crate) const MIN_POINTS: usize = 16;
/// Template region points checked for coverage.
pub(crate) const COVERAGE_POINTS: usize = 2048;
/// Iterations every icosphere seed gets before the worse ones are dropped; one in
/// `SEED_KEEP` of them goes on to the full `search_iterations`. A start that is far off stays
/// far off: two iterations rank it as well as six, at a third of the cost.
const SEED_TRIAL_ITERATIONS: usize = 2;
const SEED_KEEP: usize = 4;
/// Refinement rounds after each icosphere level.
const REFINE_ROUNDS: usize = 1;
/// Fraction of the ranked candidates that survives a round (at least `MIN_SURVIVORS`).
const SURVIVING_FRACTION: usize = 32;
const MIN_SURVIVORS: usize = 4;
/// Two candidates closer than this in rotation are the same basin.
const SAME_BASIN_DEGREES: f64 = 10.0;
/// A pose this far from the result is a genuinely different answer (for distinctness).
const DIFFERENT_POSE_DEGREES: f64 = 30.0;
/// Distinct basins carried into the final Trimmed ICP.
const FINALISTS: usize = 3;

/// The search's answer: the best pose, and how much worse the best clearly different pose is.
pub(crate) struct Found {
    pub best: IcpState,
    /// Objective of the best finalist at least `DIFFERENT_POSE_DEGREES` away over that of the
    /// winner (both converged on the same sample); `None` when every finalist agreed.
    pub distinctness: Option<f64>,
    pub seeds: usize,
    pub timings: AlignTimings,
}

/// Wall-clock time of each phase of one alignment (what `examples/profile_align.rs` prints).
#[derive(Clone, Copy, Debug, Default)]
pub struct AlignTimings {
    /// Checks, pre-scale and subsampling of the scan.
    pub prepare: Duration,
    /// The global search: icosphere seeds and their refinement rounds, every level.
    pub search: Duration,
    /// Icosphere levels the search used (1 when the first was acceptable).
    pub levels: usize,
    /// Converging the distinct finalists (and the best one's half-turn) on a common sample.
    pub finalists: Duration,
    /// Trimmed ICP of the winner on the whole sample (and of the runner-up, when ambiguous).
    pub converge: Duration,
    /// The hops out of shallow local minima around the converged winner.
    pub polish: Duration,
    /// Coverage and confidence.
    pub assess: Duration,
}

/// SplitMix64's finaliser: a well-mixed 64-bit hash of `z`.
fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// `count` points of `points` (all of them when there are fewer) in a deterministic
/// pseudo-random order: the points whose indices hash (with `seed`) to the smallest keys, in
/// increasing key order. Every prefix of the result is itself an unbiased subsample, so the
/// search's small samples and the final large one are nested.
///
/// By index, so that the same scan in any pose, scale or unit gets the same sample and its
/// alignments compare exactly. By a key of each index alone, not a shuffle of all of them, so
/// that a point keeps its place when others are added after it: the cleanup's hole filling
/// appends its vertices, and on the ICT head a re-rounded copy (scaled by 1000, or with 1e-7
/// relative noise) cleans to a few vertices more. A partial Fisher-Yates shuffle, whose every
/// swap depends on the point count, reshuffled the whole sample then, and moved the pose by
/// 0.3 degrees.
///
/// Hand-written (SplitMix64 and a selection) because it is a dozen lines and keeps results
/// identical on every platform without a random-number crate.
pub(crate) fn subsample(points: &[Vec3], count: usize, seed: u64) -> Vec<Vec3> {
    let start = mix(seed);
    let mut keyed: Vec<(u64, u32)> = (0..points.len() as u32)
        .map(|i| (mix(start ^ u64::from(i)), i))
        .collect();
    let take = count.min(keyed.len());
    if take < keyed.len() {
        keyed.select_nth_unstable(take);
        keyed.truncate(take);
    }
    keyed.sort_unstable();
    keyed.iter().map(|&(_, i)| points[i as usize]).collect()
}

/// Unit directions of an icosphere: the icosahedron's 12 vertices, each level splitting every
/// triangle in four (12, 42, 162, 642, ... directions).
pub(crate) fn icosphere(level: u32) -> Vec<DVec3> {
    icosphere_mesh(level).0
}

/// The unit icosphere of [`icosphere`] with its triangles (outward-facing).
pub(crate) fn icosphere_mesh(level: u32) -> (Vec<DVec3>, Vec<[u32; 3]>) {
    let t = (1.0 + 5f64.sqrt()) / 2.0;
    let mut vertices: Vec<DVec3> = [
        (-1.0, t, 0.0),
        (1.0, t, 0.0),
        (-1.0, -t, 0.0),
        (1.0, -t, 0.0),
        (0.0, -1.0, t),
        (0.0, 1.0, t),
        (0.0, -1.0, -t),
        (0.0, 1.0, -t),
        (t, 0.0, -1.0),
        (t, 0.0, 1.0),
        (-t, 0.0, -1.0),
        (-t, 0.0, 1.0),
    ]
    .iter()
    .map(|&(x, y, z)| DVec3::new(x, y, z).normalize())
    .collect();
    let mut faces: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..level {
        let mut midpoints: HashMap<(u32, u32), u32> = HashMap::new();
        let mut midpoint = |a: u32, b: u32, vertices: &mut Vec<DVec3>| {
            *midpoints.entry((a.min(b), a.max(b))).or_insert_with(|| {
                vertices.push((vertices[a as usize] + vertices[b as usize]).normalize());
                vertices.len() as u32 - 1
            })
        };
        faces = faces
            .iter()
            .flat_map(|&[a, b, c]| {
                let ab = midpoint(a, b, &mut vertices);
                let bc = midpoint(b, c, &mut vertices);
                let ca = midpoint(c, a, &mut vertices);
                [[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]
            })
            .collect();
    }
    (vertices, faces)
}

/// Angle between neighbouring directions of an icosphere level, in radians.
fn icosphere_spacing(level: u32) -> f64 {
    // The icosahedron's edge subtends 63.43 degrees; each level halves it.
    63.43f64.to_radians() / f64::from(1u32 << level)
}

/// Start rotations: every icosphere direction turned onto +Z, then rolled about +Z.
pub(crate) fn seed_rotations(level: u32, roll_steps: u32) -> Vec<DQuat> {
    let rolls: Vec<DQuat> = (0..roll_steps)
        .map(|k| {
            DQuat::from_rotation_z(std::f64::consts::TAU * f64::from(k) / f64::from(roll_steps))
        })
        .collect();
    icosphere(level)
        .into_iter()
        .flat_map(|d| {
            let onto_z = DQuat::from_rotation_arc(d, DVec3::Z);
            rolls.iter().map(move |&roll| roll * onto_z)
        })
        .collect()
}

fn degrees_apart(a: &IcpState, b: &IcpState) -> f64 {
    a.transform.rotation_degrees_to(&b.transform)
}

/// The candidates ranked best first, keeping only the best of each basin.
fn distinct_ranked(mut candidates: Vec<IcpState>, limit: usize) -> Vec<IcpState> {
    candidates.sort_by(|a, b| a.objective.total_cmp(&b.objective));
    let mut kept: Vec<IcpState> = Vec::new();
    for c in candidates {
        if kept.len() == limit {
            break;
        }
        if kept
            .iter()
            .all(|k| degrees_apart(k, &c) > SAME_BASIN_DEGREES)
        {
            kept.push(c);
        }
    }
    kept
}

/// Small turns about the template axes, both ways, plus no turn at all.
fn neighbourhood(state: &IcpState, angle: f64) -> impl Iterator<Item = Similarity> + '_ {
    let turns = [DVec3::X, DVec3::Y, DVec3::Z]
        .into_iter()
        .flat_map(move |axis| [angle, -angle].map(|a| DQuat::from_axis_angle(axis, a)));
    std::iter::once(DQuat::IDENTITY)
        .chain(turns)
        .map(move |turn| {
            let t = state.transform;
            Similarity::new(
                (turn * t.rotation).normalize(),
                t.scale,
                turn * t.translation,
            )
        })
}

/// The pose turned half a turn about the template region's depth axis. A face cut along its
/// middle is nearly symmetric under that half-turn (upside down, the forehead's curve lies on
/// the chin's), and the coarse search can lose the right one of the pair before the
/// finalists: on a 30%-cut ICT actor, 5 of 11 poses converged upside down at 2.7 times the
/// right pose's objective, the right pose among no finalist. Converging the leader's half-turn
/// as a finalist too puts both sides of that symmetry to the same test. (Half-turns about the
/// other axes put the face on the back of the head, where Trimmed ICP can fit it better than
/// on the face, or shrink it to nothing.)
fn half_turn(state: &IcpState, target: &AlignTarget) -> Similarity {
    let turn = DQuat::from_axis_angle(target.depth_axis, std::f64::consts::PI);
    let t = state.transform;
    Similarity::new(
        (turn * t.rotation).normalize(),
        t.scale,
        turn * t.translation,
    )
}

/// `iterations` of Trimmed ICP from every start, approximately paired: enough to rank them.
fn run_all(
    starts: &[Similarity],
    points: &[Vec3],
    target: &AlignTarget,
    params: &AlignParams,
    iterations: usize,
) -> Vec<IcpState> {
    starts
        .par_iter()
        .map(|&start| {
            trimmed_icp(
                points,
                target,
                start,
                params.overlap,
                Pairing::Approximate,
                iterations,
                0.0,
                false,
                &mut PairMemory::default(),
            )
        })
        .collect()
}

/// The icosphere seeds of one level, with early rejection: every seed runs
/// `SEED_TRIAL_ITERATIONS`, the best `1 / SEED_KEEP` the rest of `search_iterations`.
fn run_seeds(
    starts: &[Similarity],
    points: &[Vec3],
    target: &AlignTarget,
    params: &AlignParams,
) -> Vec<IcpState> {
    if params.search_iterations <= SEED_TRIAL_ITERATIONS {
        return run_all(starts, points, target, params, params.search_iterations);
    }
    let mut trials = run_all(starts, points, target, params, SEED_TRIAL_ITERATIONS);
    trials.sort_by(|a, b| a.objective.total_cmp(&b.objective));
    trials.truncate((trials.len() / SEED_KEEP).max(MIN_SURVIVORS));
    let kept: Vec<Similarity> = trials.iter().map(|t| t.transform).collect();
    let remaining = params.search_iterations - SEED_TRIAL_ITERATIONS;
    run_all(&kept, points, target, params, remaining)
}

/// Trimmed ICP to convergence from `start`, at the caller's overlap, exactly paired, until it
/// stops improving.
///
/// Holding the overlap high first (0.95, then 0.85) smooths the objective on a face-only scan,
/// but a raw scan's head, neck and ears then pull the pose off the face: 3 of the accuracy
/// benchmark's 60 synthetic head scans ended with under half the face region covered. So the
/// overlap is never forced up; the polish deals with the shallow minima instead.
///
/// `memory`: what earlier runs on the same points learnt of their pairing (see
/// [`PairMemory`]); this run adds to it.
pub(crate) fn converge(
    points: &[Vec3],
    target: &AlignTarget,
    start: Similarity,
    params: &AlignParams,
    memory: &mut PairMemory,
) -> IcpState {
    converge_within(points, target, start, params, params.max_iterations, memory)
}

/// [`converge`], for at most `iterations` (and never more than `params.max_iterations`).
fn converge_within(
    points: &[Vec3],
    target: &AlignTarget,
    start: Similarity,
    params: &AlignParams,
    iterations: usize,
    memory: &mut PairMemory,
) -> IcpState {
    trimmed_icp(
        points,
        target,
        start,
        params.overlap,
        Pairing::Exact,
        iterations.min(params.max_iterations),
        params.tolerance,
        true,
        memory,
    )
}

/// One icosphere level of the global search: every seed, then the refinement rounds around
/// the distinct survivors. Returns the last round's candidates and how many starts were tried.
fn search_level(
    level: u32,
    sample: &[Vec3],
    target: &AlignTarget,
    params: &AlignParams,
) -> (Vec<IcpState>, usize) {
    let starts: Vec<Similarity> = seed_rotations(level, params.roll_steps)
        .into_iter()
        .map(|q| Similarity::new(q, 1.0, DVec3::ZERO))
        .collect();
    let mut tried = starts.len();
    let mut points = params.search_points.min(sample.len());
    let mut results = run_seeds(&starts, &sample[..points], target, params);
    let mut angle = icosphere_spacing(level) / 2.0;
    for _ in 0..REFINE_ROUNDS {
        let survivors = distinct_ranked(
            results,
            (starts.len() / SURVIVING_FRACTION).max(MIN_SURVIVORS),
        );
        let around: Vec<Similarity> = survivors
            .iter()
            .flat_map(|s| neighbourhood(s, angle))
            .collect();
        tried += around.len();
        points = (points * 2).min(sample.len());
        results = run_all(
            &around,
            &sample[..points],
            target,
            params,
            params.search_iterations,
        );
        angle /= 2.0;
    }
    (results, tried)
}

/// The best few distinct candidates of the search, converged on one common sample (exactly
/// paired, so that their objectives compare): the best, and how much worse the best clearly
/// different one is.
struct Finalists {
    winner: IcpState,
    /// The best finalist at least `DIFFERENT_POSE_DEGREES` from the winner.
    runner_up: Option<IcpState>,
}

/// The TrICP objective made fair between poses of different scale, for comparing clearly
/// different poses. The objective measures squared distances in the template's frame, so a
/// pose that shrinks the scan to half its size also shrinks its squared misfits to a quarter
/// for the same relative fit: a cleaned ICT actor's half-scale, turned-around pose came within
/// 1.37 times the right pose's objective, and made a right pose look doubtful. Divided by the
/// scale, it is the misfit of Horn's symmetric scale: the geometric mean of the misfit
/// measured in the template's frame and in the scan's.
fn scale_fair_objective(state: &IcpState) -> f64 {
    state.objective / state.transform.scale
}

/// How much worse `other` fits than `best`, fairly across their scales.
fn objective_ratio(other: &IcpState, best: &IcpState) -> f64 {
    scale_fair_objective(other) / scale_fair_objective(best).max(f64::MIN_POSITIVE)
}

impl Finalists {
    fn of(pool: &[IcpState], points: &[Vec3], target: &AlignTarget, params: &AlignParams) -> Self {
        let distinct = distinct_ranked(pool.to_vec(), FINALISTS);
        // The best candidate's half-turn runs alongside the finalists (the search's best
        // candidate is the one its winner converges from, nearly always).
        let starts: Vec<Similarity> = distinct
            .iter()
            .map(|c| c.transform)
            .chain(distinct.first().map(|best| half_turn(best, target)))
            .collect();
        let finalists: Vec<IcpState> = starts
            .par_iter()
            .map(|&start| converge(points, target, start, params, &mut PairMemory::default()))
            .collect();
        let by_objective = |a: &&IcpState, b: &&IcpState| {
            scale_fair_objective(a).total_cmp(&scale_fair_objective(b))
        };
        let winner = *finalists
            .iter()
            .min_by(by_objective)
            .expect("the search always has a candidate");
        let runner_up = finalists
            .iter()
            .filter(|c| degrees_apart(c, &winner) > DIFFERENT_POSE_DEGREES)
            .min_by(by_objective)
            .copied();
        Self { winner, runner_up }
    }

    /// Objective of the best finalist at least `DIFFERENT_POSE_DEGREES` from the winner over
    /// the winner's; `None` when every finalist agreed.
    fn distinctness(&self) -> Option<f64> {
        self.runner_up
            .map(|runner_up| objective_ratio(&runner_up, &self.winner))
    }

    /// Whether a clearly different finalist fits nearly as well as the winner: so nearly that
    /// the confidence would doubt the pose.
    fn ambiguous(&self) -> bool {
        self.distinctness()
            .is_some_and(|ratio| ratio < DISTINCTNESS_TRUSTED)
    }

    /// Whether the winner is good enough to stop searching: residual at most `acceptable_rms`,
    /// and coverage and distinctness where the confidence fully trusts them. A pose that
    /// would be reported as doubtful gets a finer search first.
    fn trusted(&self, points: &[Vec3], target: &AlignTarget, params: &AlignParams) -> bool {
        let quality = assess(points, target, &self.winner, self.distinctness());
        quality.relative_rms <= params.acceptable_rms
            && quality.coverage >= target.coverage.trusted
            && quality.distinctness >= DISTINCTNESS_TRUSTED
    }
}

/// The global search, level by level until its winner is trusted; then Trimmed ICP to
/// convergence from the winner and the polish around it.
pub(crate) fn find_pose(sample: &[Vec3], target: &AlignTarget, params: &AlignParams) -> Found {
    let mut timings = AlignTimings::default();
    let mut clock = Instant::now();
    let mut lap = move || std::mem::replace(&mut clock, Instant::now()).elapsed();
    let finalist_sample = &sample[..(params.search_points * 4).min(sample.len())];
    let mut pool = Vec::new();
    let mut seeds = 0;
    let mut level = params.icosphere_level;
    let finalists = loop {
        let (results, tried) = search_level(level, sample, target, params);
        seeds += tried;
        pool.extend(results);
        timings.levels += 1;
        timings.search += lap();
        let finalists = Finalists::of(&pool, finalist_sample, target, params);
        timings.finalists += lap();
        if level >= params.max_icosphere_level || finalists.trusted(finalist_sample, target, params)
        {
            break finalists;
        }
        level += 1;
    };
    let mut finish = |start: &IcpState| {
        let mut memory = PairMemory::default();
        let converged = converge(sample, target, start.transform, params, &mut memory);
        timings.converge += lap();
        let (polished, turns) = polish(sample, target, converged, memory, params);
        timings.polish += lap();
        seeds += turns;
        polished
    };
    let mut best = finish(&finalists.winner);
    let mut distinctness = finalists.distinctness();
    // On the finalists' small sample and before the polish, the right pose can look no
    // better than a wrong one (a 30%-cut ICT actor's right pose sits 8 degrees from a minimum
    // that fits no better than its upside-down pose; the polish then more than halves its
    // objective). So when a clearly different finalist is close, it is finished on the whole
    // sample too, and the two compared there: the better wins, and their ratio is the
    // distinctness.
    if let Some(runner_up) = finalists.runner_up.filter(|_| finalists.ambiguous()) {
        let other = finish(&runner_up);
        if degrees_apart(&other, &best) > DIFFERENT_POSE_DEGREES {
            let (winner, second) = if scale_fair_objective(&other) < scale_fair_objective(&best) {
                (other, best)
            } else {
                (best, other)
            };
            best = winner;
            distinctness = Some(objective_ratio(&second, &best));
        }
    }
    Found {
        best,
        distinctness,
        seeds,
        timings,
    }
}

/// Trimmed ICP to convergence from `start` and, with `hops`, the polish around it: the global
/// search's finish, for a pose already found (the focus on the face, `super::focus`).
/// Returns the pose and the starts tried.
pub(crate) fn settle(
    sample: &[Vec3],
    target: &AlignTarget,
    start: Similarity,
    params: &AlignParams,
    hops: bool,
) -> (IcpState, usize) {
    let mut memory = PairMemory::default();
    let converged = converge(sample, target, start, params, &mut memory);
    if hops {
        polish(sample, target, converged, memory, params)
    } else {
        (converged, 0)
    }
}

/// Hops tried at most, each from the best pose so far.
const POLISH_ROUNDS: usize = 2;
/// Iterations a hop gets to show that it leads somewhere better. Fifteen left a hop short of
/// the better minimum it was heading for: on the ICT scenario tests 30 took the 30%-cut poses
/// that landed from 187 to 195 of 200 and the hair ones from 195 to 199, for about 90 ms more
/// on a 100k-point scan.
const POLISH_ITERATIONS: usize = 30;
/// Iterations every hop gets before all but the `HOPS_CONTINUED` most promising are dropped.
/// Running all 20 hops the whole way took the polish from 265 to 530 ms on a 100k-point
/// scan; 12 and 6 take 275 ms and land as many ICT scenario poses (clean, 30% cut, hair:
/// 200, 198, 200 of 200), where 8 and 6 lost three clean ones (a hop to a better minimum
/// 8 degrees off still looked worse than the others after 8 iterations).
///
/// The trials run on the whole sample: ranked on the finalists' 768 points they took the
/// polish from 300 to 175 ms on a 100k-point scan, but picked the wrong hop often enough that
/// 16 of the 200 clean ICT scenario poses ended silently wrong. Paired by walks to a local
/// minimum without the certificate (no tree queries; see `AlignTarget`), they took the
/// polish down by a third, and ranked the hops wrongly too: one clean actor's poses ended
/// 8 degrees off at full confidence, and 2 of the 30%-cut ones silently wrong. Six
/// point-to-plane Gauss-Newton steps instead of the twelve Horn solves halved the polish
/// (548 -> 287 ms side by side on a busy machine), but landed 199 clean poses (1 silently
/// wrong) and 190 cut ones (2 silently wrong).
const HOP_TRIAL_ITERATIONS: usize = 12;
const HOPS_CONTINUED: usize = 6;
/// A better hop closer than this to the best pose is the same minimum, further converged.
const SAME_MINIMUM_DEGREES: f64 = 1.0;
/// The pose changes the fit constrains least that a hop follows, and how far along each
/// (both ways), in the normalised frames' units: radians of turn, RMS radii of shift, and
/// natural log of scale, so that 0.2 is about 11 degrees, or a fifth of the face's radius.
const SLIDING_DIRECTIONS: usize = 4;
const SLIDING_STEPS: [f64; 2] = [0.1, 0.2];
/// Relative scale changes (both ways, about the template region's centre) tried as hops too:
/// a cut face can fit nearly as well a few percent larger or smaller, and a hop along scale
/// alone finds that minimum where the mixed sliding directions do not.
const SCALE_STEPS: [f64; 2] = [0.03, 0.06];
/// Without template normals (a point-only target), turns about the template axes, in degrees.
const TURN_DEGREES: [f64; 2] = [4.0, 8.0];

/// Where the trimmed objective has several minima close together, the one Trimmed ICP settles
/// in is not always the best. From the converged winner, hops along the directions where the
/// fit is loosest ([`sliding_hops`]) and along scale are converged too and the best objective
/// kept, until no hop finds a better minimum. (On ICT actors a hop still improved the
/// objective, by 1 to 13%, in a third of the runs.)
///
/// Every run starts from the pairing memory of the run it continues from (`memory` is the
/// converged best's): the hops start a small step from it.
fn polish(
    points: &[Vec3],
    target: &AlignTarget,
    mut best: IcpState,
    mut memory: PairMemory,
    params: &AlignParams,
) -> (IcpState, usize) {
    let mut tried_starts = 0;
    for _ in 0..POLISH_ROUNDS {
        let starts = hops(points, target, &best);
        tried_starts += starts.len();
        let run = |start: Similarity, iterations: usize, mut memory: PairMemory| {
            let state = converge_within(points, target, start, params, iterations, &mut memory);
            (state, memory)
        };
        let by_objective = |a: &(IcpState, PairMemory), b: &(IcpState, PairMemory)| {
            a.0.objective.total_cmp(&b.0.objective)
        };
        // Every hop a few iterations, the most promising to the full count.
        let mut trials: Vec<(IcpState, PairMemory)> = starts
            .par_iter()
            .map(|&start| run(start, HOP_TRIAL_ITERATIONS, memory.clone()))
            .collect();
        trials.sort_by(by_objective);
        trials.truncate(HOPS_CONTINUED);
        let (tried, tried_memory) = trials
            .into_par_iter()
            .map(|(trial, memory)| {
                run(
                    trial.transform,
                    POLISH_ITERATIONS - HOP_TRIAL_ITERATIONS,
                    memory,
                )
            })
            .min_by(by_objective)
            .expect("there are hops to try");
        // A hop part of the way down is no better than where it is heading, so beating the
        // converged best already means a better minimum.
        if tried.objective >= best.objective * (1.0 - 1e-4) {
            break;
        }
        // A better minimum elsewhere may have better ones around it in turn; the same minimum,
        // further converged, does not.
        let elsewhere = degrees_apart(&tried, &best) > SAME_MINIMUM_DEGREES;
        memory = tried_memory;
        best = converge(points, target, tried.transform, params, &mut memory);
        if !elsewhere {
            break;
        }
    }
    (best, tried_starts)
}

/// The starts the polish converges from `state`: sliding hops (turns about the template axes
/// when the target has no normals), and scale hops.
fn hops(points: &[Vec3], target: &AlignTarget, state: &IcpState) -> Vec<Similarity> {
    let mut hops = sliding_hops(points, target, state).unwrap_or_else(|| {
        TURN_DEGREES
            .iter()
            .flat_map(|d| neighbourhood(state, d.to_radians()).skip(1))
            .collect()
    });
    let t = state.transform;
    hops.extend(
        SCALE_STEPS
            .iter()
            .flat_map(|step| [1.0 + step, 1.0 / (1.0 + step)])
            .map(|k| Similarity::new(t.rotation, t.scale * k, t.translation * k)),
    );
    hops
}

/// A small change of pose about the aligned scan's centre `c`: turn by the rotation vector
/// `turn`, shift by `shift`, scale by `exp(log_scale)`. A scan point now at `q` moves by
/// about `turn x (q - c) + shift + log_scale (q - c)`: seven parameters, one row of the
/// point-to-plane Jacobian per kept pair.
type Motion = [f64; 7];

/// Hops along the pose changes that the kept pairs constrain least.
///
/// A face cut short, or unlike the template, can slide along itself: turned a few degrees
/// and shifted a centimetre so that a different part of it lies on the template, at nearly
/// the same residual. Other minima lie along those valleys, and turns about fixed axes
/// through the template's centre miss them (a 30%-cut ICT actor's right pose was 11 degrees
/// of pitch and 2 cm down from the wrong minimum its searches stopped in, out of reach of
/// turns of 4 to 24 degrees). The valleys are the eigenvectors of smallest eigenvalue of the
/// point-to-plane Gauss-Newton matrix `sum J^T J` over the kept pairs (`J = n . d(q)/d(motion)`,
/// with `n` the template normal at the pair): the motions that move points along the
/// surface rather than off it. On the ICT scenario tests, hops along the four softest
/// directions, with the scale hops, took the 30%-cut poses that land from 188 to 198 of 200
/// (and the clean ones from 199 to 200). With the earlier shuffled sample, where the same
/// hops landed 200, turns of 4 and 8 degrees about the axes plus the scale hops landed 192,
/// and turns of 8 and 12 degrees 195 at 60% more polish time.
///
/// `None` when the target has no normals (a point-only target) or the matrix has no
/// eigenvectors.
fn sliding_hops(
    points: &[Vec3],
    target: &AlignTarget,
    state: &IcpState,
) -> Option<Vec<Similarity>> {
    if target.normals.is_empty() {
        return None;
    }
    let t = state.transform;
    let centre = t.translation;
    let mut rows: Vec<(f32, Motion)> = points
        .iter()
        .map(|&p| {
            let q = t.apply(p);
            let (distance, vertex) = closest(&target.tree, q);
            let n = target.normals[vertex as usize].as_dvec3();
            let r = q.as_dvec3() - centre;
            let turn = r.cross(n);
            (distance, [turn.x, turn.y, turn.z, n.x, n.y, n.z, n.dot(r)])
        })
        .collect();
    // The pairs the fit keeps: trimmed at its own overlap.
    let kept = ((state.overlap * rows.len() as f64) as usize).clamp(1, rows.len());
    rows.select_nth_unstable_by(kept - 1, |a, b| a.0.total_cmp(&b.0));
    let mut normal_matrix = faer::Mat::<f64>::zeros(7, 7);
    for (_, j) in &rows[..kept] {
        for a in 0..7 {
            for b in 0..7 {
                normal_matrix[(a, b)] += j[a] * j[b];
            }
        }
    }
    // Eigenvalues in nondecreasing order: the first columns are the loosest motions.
    let eigen = normal_matrix.self_adjoint_eigen(faer::Side::Lower).ok()?;
    let directions = eigen.U();
    let hops = (0..SLIDING_DIRECTIONS)
        .flat_map(|e| {
            SLIDING_STEPS
                .iter()
                .flat_map(move |&step| [step, -step])
                .map(move |step| -> Motion { std::array::from_fn(|i| step * directions[(i, e)]) })
        })
        .map(|m| {
            // About the scan's centre, which is where its normalised origin lands.
            let turn = DQuat::from_scaled_axis(DVec3::new(m[0], m[1], m[2]));
            Similarity::new(
                (turn * t.rotation).normalize(),
                t.scale * m[6].exp(),
                t.translation + DVec3::new(m[3], m[4], m[5]),
            )
        })
        .collect();
    Some(hops)
}

/// The numbers the confidence is made of.
pub(crate) struct Quality {
    pub relative_rms: f64,
    pub coverage: f64,
    pub coverage_test: CoverageTest,
    pub distinctness: f64,
}

/// Distinctness from which the confidence trusts it fully.
const DISTINCTNESS_TRUSTED: f64 = 1.5;

/// Distinctness reported when no clearly different pose was found at all.
const DISTINCTNESS_CAP: f64 = 100.0;

/// Measures how far the found pose can be trusted.
pub(crate) fn assess(
    sample: &[Vec3],
    target: &AlignTarget,
    best: &IcpState,
    distinctness: Option<f64>,
) -> Quality {
    let moved: Vec<Vec3> = sample.iter().map(|&p| best.transform.apply(p)).collect();
    let tree = point_tree(&moved);

    // Sample spacing: the median distance from a scan point to its nearest other scan point.
    let two = NonZero::new(2).expect("2 is not zero");
    let mut spacing: Vec<f32> = moved
        .par_iter()
        .map(|p| {
            tree.nearest_n::<SquaredEuclidean>(&p.to_array(), two)
                .last()
                .map_or(0.0, |n| n.distance)
        })
        .collect();
    let middle = spacing.len() / 2;
    let spacing = f64::from(*spacing.select_nth_unstable_by(middle, f32::total_cmp).1).sqrt();

    // A template region point is covered when aligned scan points lie on it.
    let reach = 2.0 * spacing + 2.0 * best.mse.sqrt();
    let reach_squared = (reach * reach) as f32;
    let covered = target
        .region
        .par_iter()
        .filter(|&&p| closest(&tree, p).0 <= reach_squared)
        .count();

    let distinctness = distinctness
        .unwrap_or(DISTINCTNESS_CAP)
        .min(DISTINCTNESS_CAP);
    Quality {
        relative_rms: best.mse.sqrt(),
        coverage: covered as f64 / target.region.len() as f64,
        coverage_test: target.coverage,
        distinctness,
    }
}

/// `1` at `good`, `0` at `bad`, linear between (either may be the larger); NaN counts as bad.
pub(crate) fn ramp(value: f64, bad: f64, good: f64) -> f64 {
    let t = ((value - bad) / (good - bad)).clamp(0.0, 1.0);
    if t.is_nan() { 0.0 } else { t }
}

/// A confidence made of tests, each a ramp from failure (0) to trust (1) with the problem it
/// names: the weakest test, and the problems of every test below one half.
pub(crate) fn weakest(tests: impl IntoIterator<Item = (f64, String)>) -> (f64, Vec<String>) {
    let mut confidence: f64 = 1.0;
    let mut problems = Vec::new();
    for (score, problem) in tests {
        confidence = confidence.min(score);
        if score < 0.5 {
            problems.push(problem);
        }
    }
    (confidence, problems)
}

impl Quality {
    /// Confidence is the weakest of three tests, each a ramp from failure (0) to trust (1);
    /// every test below one half is named.
    pub fn confidence(&self) -> (f64, Vec<String>) {
        let tests = [
            (
                ramp(self.relative_rms, 0.06, 0.03),
                format!(
                    "the residual is high ({:.1}% of the template's radius): the scan's shape does not match the template",
                    100.0 * self.relative_rms
                ),
            ),
            (
                ramp(
                    self.coverage,
                    self.coverage_test.fails,
                    self.coverage_test.trusted,
                ),
                format!(
                    "the scan covers only {:.0}% of {}: too little of a face to place it",
                    100.0 * self.coverage,
                    self.coverage_test.what
                ),
            ),
            (
                ramp(self.distinctness, 1.1, DISTINCTNESS_TRUSTED),
                format!(
                    "a clearly different rotation fits almost as well (objective ratio {:.2}): the pose is ambiguous",
                    self.distinctness
                ),
            ),
        ];
        weakest(tests)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn icosphere_levels_have_the_known_vertex_counts() {
        for (level, count) in [(0, 12), (1, 42), (2, 162)] {
            let v = icosphere(level);
            assert_eq!(v.len(), count);
            assert!(v.iter().all(|d| (d.length() - 1.0).abs() < 1e-12));
        }
    }

    #[test]
    fn seeds_cover_all_rotations() {
        // Every rotation must be within reach of some seed: the largest gap from random
        // rotations to their nearest seed, at level 1 with 8 rolls.
        let seeds = seed_rotations(1, 8);
        let mut worst: f64 = 0.0;
        for i in 0..500 {
            let f = |k: u64| ((i * 7919 + k * 104_729) % 10_007) as f64 / 10_007.0;
            let q = DQuat::from_axis_angle(
                DVec3::new(f(1) - 0.5, f(2) - 0.5, f(3) - 0.5).normalize_or(DVec3::X),
                f(4) * std::f64::consts::PI,
            );
            let nearest = seeds
                .iter()
                .map(|s| s.angle_between(q))
                .fold(f64::INFINITY, f64::min);
            worst = worst.max(nearest);
        }
        assert!(
            worst.to_degrees() < 35.0,
            "a rotation is {:.1} degrees from every seed",
            worst.to_degrees()
        );
    }

    #[test]
    fn subsamples_keep_their_points_when_others_are_appended() {
        // Points appended (a hole filled with more vertices) may displace sample points but
        // never bring in other old ones: the rest of the sample stays as it was.
        let points: Vec<Vec3> = (0..3000).map(|i| Vec3::splat(i as f32)).collect();
        let before = subsample(&points, 200, 3);
        let more: Vec<Vec3> = (0..3005).map(|i| Vec3::splat(i as f32)).collect();
        let after = subsample(&more, 200, 3);
        let displaced = after.iter().filter(|p| p.x >= 3000.0).count();
        assert!(
            after
                .iter()
                .filter(|p| p.x < 3000.0)
                .all(|p| before.contains(p)),
            "an old point came in that was not sampled before"
        );
        assert_eq!(
            before.iter().filter(|p| after.contains(p)).count(),
            200 - displaced
        );
        assert_ne!(
            subsample(&points, 200, 4),
            before,
            "the seed picks the sample"
        );
    }

    #[test]
    fn a_shrunk_pose_does_not_pass_for_a_close_second() {
        // The cleaned ICT actor's case: the runner-up, turned around at 0.466 times the
        // winner's scale, had only 1.37 times its objective, which read as an ambiguous pose.
        let state = |scale: f64, objective: f64| IcpState {
            transform: Similarity::new(DQuat::IDENTITY, scale, DVec3::ZERO),
            mse: objective,
            overlap: 1.0,
            objective,
            iterations: 0,
        };
        let (winner, shrunk) = (state(1.0, 1.0), state(0.466, 1.37));
        assert!(objective_ratio(&shrunk, &winner) > DISTINCTNESS_TRUSTED);
        // At the same scale the same objectives compare as they are.
        let same_size = state(1.0, 1.37);
        assert!((objective_ratio(&same_size, &winner) - 1.37).abs() < 1e-12);
    }

    #[test]
    fn sliding_hops_follow_a_flat_target_along_itself() {
        // On a plane, shifting along it, turning about its normal and scaling about a point
        // on it cost nothing, so the four loosest motions keep every point on the plane; and
        // a hop really moves the points.
        let mesh = super::super::target::tests::unit_grid(30);
        let target = AlignTarget::from_mesh(&mesh, None).unwrap();
        let points: Vec<Vec3> = target.points.iter().step_by(7).copied().collect();
        let state = IcpState {
            transform: Similarity::IDENTITY,
            mse: 0.0,
            overlap: 1.0,
            objective: 0.0,
            iterations: 0,
        };
        let hops = sliding_hops(&points, &target, &state).expect("the target has normals");
        assert_eq!(hops.len(), SLIDING_DIRECTIONS * SLIDING_STEPS.len() * 2);
        for hop in &hops {
            let moved: Vec<Vec3> = points.iter().map(|&p| hop.apply(p)).collect();
            let off_plane = moved.iter().map(|p| p.z.abs()).fold(0.0, f32::max);
            let travel = points
                .iter()
                .zip(&moved)
                .map(|(a, b)| a.distance(*b))
                .fold(0.0, f32::max);
            assert!(off_plane < 1e-4, "a hop left the plane by {off_plane}");
            assert!(travel > 0.05, "a hop moved the points by only {travel}");
        }
        let point_target = AlignTarget::new(mesh.positions(), None).unwrap();
        assert!(sliding_hops(&points, &point_target, &state).is_none());
    }

    #[test]
    fn subsamples_are_nested_and_distinct() {
        let points: Vec<Vec3> = (0..1000).map(|i| Vec3::splat(i as f32)).collect();
        let a = subsample(&points, 100, 7);
        let b = subsample(&points, 300, 7);
        assert_eq!(a[..], b[..100]);
        let mut seen: Vec<f32> = b.iter().map(|p| p.x).collect();
        seen.sort_by(f32::total_cmp);
        seen.dedup();
        assert_eq!(seen.len(), 300);
        assert_eq!(subsample(&points[..10], 50, 1).len(), 10);
    }
}
