//! The fiducial search must not jump when the input is merely re-rounded. Scaling the ICT
//! FaceKit neutral head by 1000 (every f32 coordinate rounds anew) or adding 1e-7 relative
//! noise is the same face; the fiducials, mapped back, must stay where they were to within a
//! small share of the face's size. (Scaling by 1024, a power of two, rounds nothing and is no
//! test.) The alignment itself moves a little under such a perturbation (a few tenths of a
//! degree); a fiducial defined by the surface moves about as much, one decided by a hard
//! choice between distant vertices jumps millimetres.

mod ict_actors;

use fidmark_core::Mesh;
use fidmark_core::estimate::{Estimate, EstimateOptions, estimate};
use fidmark_core::{Template, estimate::ScanPoint};
use glam::Vec3;
use ict_actors::{Ict, Rng};

/// Largest fiducial move allowed, as a fraction of the scan's RMS radius (8.7 cm for the ICT
/// head: 0.44 mm).
const BOUND: f32 = 0.005;

fn run(mesh: &Mesh, template: &Template) -> Estimate {
    estimate(mesh, template, &EstimateOptions::default(), &mut |_| {}).expect("the ICT head")
}

fn rms_radius(points: &[Vec3]) -> f32 {
    let centroid = points.iter().copied().sum::<Vec3>() / points.len() as f32;
    (points
        .iter()
        .map(|p| p.distance_squared(centroid))
        .sum::<f32>()
        / points.len() as f32)
        .sqrt()
}

/// The largest move of a fiducial (and of a marker), with the fiducial's name, after undoing
/// the scale.
fn moves(base: &Estimate, other: &Estimate, factor: f32) -> (f32, String, f32) {
    let offset = |a: &ScanPoint, b: &ScanPoint| {
        assert_eq!(a.name, b.name);
        (Vec3::from_array(b.position) / factor).distance(Vec3::from_array(a.position))
    };
    let (worst, name) = base
        .fiducials
        .iter()
        .zip(&other.fiducials)
        .map(|(a, b)| (offset(a, b), a.name.clone()))
        .max_by(|x, y| x.0.total_cmp(&y.0))
        .unwrap();
    let markers = base
        .markers
        .iter()
        .zip(&other.markers)
        .map(|(a, b)| offset(a, b))
        .fold(0.0, f32::max);
    (worst, name, markers)
}

#[test]
fn fiducials_do_not_jump_when_the_input_is_rounded_anew() {
    let Some(ict) = Ict::load() else {
        return;
    };
    let template = Template::builtin();
    let head = &ict.neutral;
    let size = rms_radius(head.positions());
    let base = run(head, &template);

    let scaled = |factor: f32| {
        let positions = head.positions().iter().map(|&p| p * factor).collect();
        Mesh::from_triangles(positions, head.triangles()).unwrap()
    };
    let mut rng = Rng::new(7);
    let mut jitter = || 1.0 + 1e-7 * rng.normal() as f32;
    let noisy = Mesh::from_triangles(
        head.positions()
            .iter()
            .map(|&p| p * Vec3::new(jitter(), jitter(), jitter()))
            .collect(),
        head.triangles(),
    )
    .unwrap();

    let mut failures = Vec::new();
    for (what, mesh, factor) in [
        ("x1000", scaled(1000.0), 1000.0),
        ("1e-7 noise", noisy, 1.0),
    ] {
        let (worst, name, markers) = moves(&base, &run(&mesh, &template), factor);
        println!(
            "{what}: fiducials move up to {:.3}% of the RMS radius ({name}), markers {:.3}%",
            100.0 * worst / size,
            100.0 * markers / size
        );
        if worst > BOUND * size {
            failures.push(format!("{what}: {name} moved {:.3}%", 100.0 * worst / size));
        }
    }
    assert!(failures.is_empty(), "{failures:?}");
}
