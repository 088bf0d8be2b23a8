//! Alignment on synthetic ICT FaceKit actors: a known similarity must be recovered from any
//! rotation, scale and translation, also with part of the scan cut away and with hair-like
//! outliers; and shapes that are not a (whole enough) face must say that they failed.
//!
//! They read ../shared/data/ict-facekit and skip where it is absent. The three scenario tests
//! run 220 global searches each and are marked ignored, to be run in release mode:
//! `cargo test --release -p fidmark-core --test align_ict -- --include-ignored`; a smoke test
//! runs the same three scenarios on 2 actors x 2 poses every time.

mod ict_actors;

use fidmark_core::align::{
    AlignParams, AlignTarget, Alignment, Similarity, absolute_orientation, align, refine,
};
use glam::Vec3;
use ict_actors::{Ict, Rng, add_hair, cut_away, transformed};

/// Random actors per scenario, and random poses of each: 200 uniformly random rotations.
const ACTORS: usize = 20;
const POSES_PER_ACTOR: usize = 10;

/// How a face scan is spoiled before it is posed.
#[derive(Clone, Copy, Debug)]
enum Spoil {
    Clean,
    CutAway,
    Hair,
}

/// A spoiled actor face in the actor's own frame, and its correspondence pose.
///
/// An actor's face is not the neutral's, so no similarity puts it exactly on the neutral. Its
/// correspondence pose (Horn on all face vertices, correspondences known) says roughly where
/// it belongs.
struct Actor {
    scan: Vec<Vec3>,
    procrustes: Similarity,
}

fn actor(ict: &Ict, rng: &mut Rng, spoil: Spoil) -> Actor {
    let actor = ict.actor(rng);
    let face = &actor[ict.face.clone()];
    let procrustes =
        absolute_orientation(face, &ict.neutral.positions()[ict.face.clone()], None).unwrap();
    let scan = match spoil {
        Spoil::Clean => face.to_vec(),
        Spoil::CutAway => cut_away(face, 0.3, rng),
        Spoil::Hair => add_hair(face, 0.2, rng),
    };
    Actor { scan, procrustes }
}

/// How much worse than the reference's objective a converged run may fit and still be a fit
/// the data cannot tell from it. Runs that land on the reference converge to objectives up to
/// 1.4% worse than it (30%-cut scenario, 20 actors x 10 poses): that is the resolution of
/// "best". A cut face can have two minima a few degrees apart whose objectives differ by less
/// (30%-cut actor 3: 0.3%, 4 degrees and 2.5% in scale apart, the reference 8 degrees from
/// the correspondence pose and the other minimum 4). A run that stops in such a minimum has
/// not landed, but it is no silent failure either: no objective could have told it wrong.
const TIE: f64 = 0.01;

/// Rotation error in degrees and relative scale error.
fn errors(found: &Similarity, expected: &Similarity) -> (f64, f64) {
    (
        found.rotation_degrees_to(expected),
        (found.scale / expected.scale - 1.0).abs(),
    )
}

/// The Trimmed ICP objective of a converged alignment (trimmed MSE over overlap cubed). Every
/// run on one scan uses the same sample of its points (the subsample is by index), so the
/// objectives of its runs are comparable.
fn objective(found: &Alignment) -> f64 {
    found.relative_rms.powi(2) / found.overlap.powi(3)
}

fn landed(found: &Similarity, expected: &Similarity) -> Result<(), String> {
    let (rotation, scale) = errors(found, expected);
    if rotation <= 2.0 && scale <= 0.01 {
        return Ok(());
    }
    Err(format!(
        "{rotation:.2} degrees, scale off {:.2}%",
        100.0 * scale
    ))
}

fn describe(found: &Alignment, reference: f64) -> String {
    format!(
        "confidence {:.2}, objective {:.4} x the reference's, rms {:.4}, coverage {:.2}, distinctness {:.2}",
        found.confidence,
        objective(found) / reference,
        found.relative_rms,
        found.coverage,
        found.distinctness
    )
}

fn median(mut values: Vec<f64>) -> f64 {
    values.sort_by(f64::total_cmp);
    values[values.len() / 2]
}

/// `actors` random actors, each aligned unposed and in `poses` random poses.
///
/// The reference of an actor is the best fit of its scan that any run found: the lowest
/// objective among the unposed alignment, every posed alignment carried back to the unposed
/// frame, and a Trimmed ICP refine from the correspondence pose. A pose lands when its
/// alignment, carried back, is within 2 degrees and 1% of that reference; one that stopped in
/// a worse minimum elsewhere does not. Every run that does not land must report failure,
/// unless it fits within [`TIE`] of the reference (a tie, counted as not landed).
fn run(spoil: Spoil, seed: u64, actors: usize, poses: usize) {
    let Some(ict) = Ict::load() else { return };
    let target = AlignTarget::from_mesh(&ict.neutral, Some(&ict.face_indices())).unwrap();
    let params = AlignParams::default();
    let mut rng = Rng::new(seed);
    let (mut good, mut reported, mut ties, mut offsets) = (0, 0, 0, Vec::new());
    let mut silent_failures = Vec::new();
    for a in 0..actors {
        let actor = actor(&ict, &mut rng, spoil);
        // (what, alignment, unposed scan -> template)
        let mut runs: Vec<(String, Alignment, Similarity)> = Vec::new();
        let unposed = align(&actor.scan, &target, &params).unwrap();
        let t = unposed.scan_to_template;
        runs.push(("unposed".into(), unposed, t));
        for p in 0..poses {
            let pose = rng.similarity();
            let found = align(&transformed(&actor.scan, &pose), &target, &params).unwrap();
            let back = found.scan_to_template.after(&pose);
            runs.push((format!("pose {p}"), found, back));
        }
        let polished = refine(&actor.scan, &target, &actor.procrustes, &params).unwrap();
        let reference = runs
            .iter()
            .map(|r| (objective(&r.1), r.2))
            .chain(std::iter::once((
                objective(&polished),
                polished.scan_to_template,
            )))
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .unwrap();
        let offset = errors(&reference.1, &actor.procrustes);
        offsets.push(offset);
        assert!(
            offset.0 < 10.0 && offset.1 < 0.1,
            "actor {a}: the best fit is {offset:?} from the correspondence pose"
        );
        for (i, (what, found, back)) in runs.iter().enumerate() {
            match landed(back, &reference.1) {
                Ok(()) => good += usize::from(i > 0),
                Err(why) => {
                    let line =
                        format!("actor {a}, {what}: {why}, {}", describe(found, reference.0));
                    println!("{spoil:?} miss: {line}");
                    if !found.success {
                        reported += 1;
                    } else if objective(found) <= reference.0 * (1.0 + TIE) {
                        ties += 1;
                    } else {
                        silent_failures.push(line);
                    }
                }
            }
        }
    }
    let total = actors * poses;
    let offset_degrees = median(offsets.iter().map(|o| o.0).collect());
    let offset_scale = median(offsets.iter().map(|o| o.1).collect());
    println!(
        "{spoil:?}: {good}/{total} poses landed within 2 degrees and 1% of the best fit; \
         {reported} runs reported failure, {ties} tied the best fit elsewhere, {} silently \
         wrong; best fit vs correspondence pose: \
         median {offset_degrees:.2} degrees, {:.2}% scale",
        silent_failures.len(),
        100.0 * offset_scale
    );
    assert!(
        silent_failures.is_empty(),
        "{spoil:?}: wrong poses reported as success:\n{}",
        silent_failures.join("\n")
    );
    assert!(
        good * 100 >= total * 99,
        "{spoil:?}: only {good} of {total} poses landed"
    );
}

/// A few poses of each scenario, cheap enough for every `cargo test`.
#[test]
fn recovers_random_similarities_smoke() {
    run(Spoil::Clean, 11, 2, 2);
    run(Spoil::CutAway, 12, 2, 2);
    run(Spoil::Hair, 13, 2, 2);
}

#[test]
#[ignore = "heavy (660 global searches in all): cargo test --release -p fidmark-core --test align_ict -- --include-ignored"]
fn recovers_random_similarities_of_actors() {
    run(Spoil::Clean, 1, ACTORS, POSES_PER_ACTOR);
}

#[test]
#[ignore = "heavy (660 global searches in all): cargo test --release -p fidmark-core --test align_ict -- --include-ignored"]
fn recovers_actors_with_thirty_percent_cut_away() {
    run(Spoil::CutAway, 2, ACTORS, POSES_PER_ACTOR);
}

#[test]
#[ignore = "heavy (660 global searches in all): cargo test --release -p fidmark-core --test align_ict -- --include-ignored"]
fn recovers_actors_with_hair_like_outliers() {
    run(Spoil::Hair, 3, ACTORS, POSES_PER_ACTOR);
}

/// With the neutral's own face as the scan the truth is exact: the inverse of the pose.
#[test]
fn recovers_the_exact_pose_of_the_neutral_face() {
    let Some(ict) = Ict::load() else { return };
    let target = AlignTarget::from_mesh(&ict.neutral, Some(&ict.face_indices())).unwrap();
    let face = &ict.neutral.positions()[ict.face.clone()];
    let mut rng = Rng::new(4);
    for i in 0..20 {
        let pose = rng.similarity();
        let found = align(&transformed(face, &pose), &target, &AlignParams::default()).unwrap();
        let (rotation, scale) = errors(&found.scan_to_template, &pose.inverse());
        assert!(
            rotation < 0.2 && scale < 0.002,
            "pose {i}: {rotation} degrees, {scale} scale"
        );
        assert!(
            found.success && found.relative_rms < 0.005,
            "pose {i}: {found:?}"
        );
        // Back again: template -> scan undoes scan -> template.
        let p = Vec3::new(1.0, 2.0, 3.0);
        let back = found
            .template_to_scan
            .apply(found.scan_to_template.apply(p));
        assert!(back.distance(p) < 1e-3 * p.length(), "{back}");
    }
}

/// Points on the surface of a box of the given size, about `n` of them.
fn box_surface(size: Vec3, centre: Vec3, n: usize) -> Vec<Vec3> {
    let area = 2.0 * (size.x * size.y + size.y * size.z + size.z * size.x);
    let step = (area / n as f32).sqrt();
    let mut points = Vec::new();
    for axis in 0..3 {
        let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
        let (nu, nv) = (
            (size[u] / step).ceil() as usize,
            (size[v] / step).ceil() as usize,
        );
        for side in [-0.5, 0.5] {
            for i in 0..=nu {
                for j in 0..=nv {
                    let mut p = Vec3::ZERO;
                    p[axis] = side * size[axis];
                    p[u] = (i as f32 / nu as f32 - 0.5) * size[u];
                    p[v] = (j as f32 / nv as f32 - 0.5) * size[v];
                    points.push(centre + p);
                }
            }
        }
    }
    points
}

/// A hand-like shape: a palm and five fingers, as boxes, about face-sized.
fn hand() -> Vec<Vec3> {
    let mut points = box_surface(Vec3::new(9.0, 10.0, 3.0), Vec3::ZERO, 3000);
    for (k, x) in [-3.3f32, -1.1, 1.1, 3.3].into_iter().enumerate() {
        let length = [7.0, 8.0, 7.5, 6.0][k];
        points.extend(box_surface(
            Vec3::new(1.8, length, 1.8),
            Vec3::new(x, 5.0 + length / 2.0, 0.0),
            800,
        ));
    }
    points.extend(box_surface(
        Vec3::new(5.0, 2.0, 2.0),
        Vec3::new(-6.5, -1.0, 0.5),
        600,
    ));
    points
}

#[test]
fn shapes_that_are_not_a_whole_face_report_failure() {
    let Some(ict) = Ict::load() else { return };
    let target = AlignTarget::from_mesh(&ict.neutral, Some(&ict.face_indices())).unwrap();
    let face = &ict.neutral.positions()[ict.face.clone()];
    let half_face: Vec<Vec3> = face.iter().copied().filter(|p| p.x > 0.0).collect();
    let mut rng = Rng::new(5);
    let shapes = [
        ("cube", box_surface(Vec3::splat(16.0), Vec3::ZERO, 8000)),
        ("hand", hand()),
        ("half a face", half_face),
        ("a sphere", ict_actors_sphere(8000)),
    ];
    for (name, shape) in shapes {
        for _ in 0..3 {
            let pose = rng.similarity();
            let found = align(
                &transformed(&shape, &pose),
                &target,
                &AlignParams::default(),
            )
            .unwrap();
            assert!(!found.success, "{name} reported success: {found:?}");
            assert!(
                !found.problems.is_empty(),
                "{name}: failure without a reason"
            );
            println!(
                "{name}: confidence {:.2}: {}",
                found.confidence,
                found.problems.join("; ")
            );
        }
    }
}

/// Points on a sphere the size of a head: no pose of it is better than another.
fn ict_actors_sphere(n: usize) -> Vec<Vec3> {
    let golden = std::f32::consts::PI * (3.0 - 5f32.sqrt());
    (0..n)
        .map(|i| {
            let y = 1.0 - 2.0 * (i as f32 + 0.5) / n as f32;
            let r = (1.0 - y * y).sqrt();
            let phi = golden * i as f32;
            10.0 * Vec3::new(r * phi.cos(), y, r * phi.sin())
        })
        .collect()
}
