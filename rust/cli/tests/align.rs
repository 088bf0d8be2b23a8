//! `fidmark align` on the ICT FaceKit neutral head (MIT), read from ../shared where present.

mod common;

use std::path::Path;

use common::{fidmark, ict_neutral};

use fidmark_core::Mesh;
use fidmark_core::io::{Format, PlyEncoding, read_mesh, write_mesh};
use glam::{Quat, Vec3};

#[test]
fn a_turned_millimetre_copy_of_the_template_comes_back() {
    let Some(template) = ict_neutral() else {
        return;
    };
    let mesh = read_mesh(&template).unwrap();
    // The template in millimetres (it is in centimetres), upside down and turned.
    let turn = Quat::from_axis_angle(Vec3::new(1.0, 0.3, -0.2).normalize(), 2.5);
    let moved: Vec<Vec3> = mesh
        .positions()
        .iter()
        .map(|&p| turn * (10.0 * p) + Vec3::new(500.0, -20.0, 3.0))
        .collect();
    let scan = Mesh::from_polygons(moved, mesh.polygons().clone(), None).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let scan_path = dir.path().join("scan.ply");
    write_mesh(
        &scan_path,
        &scan,
        Format::Ply(PlyEncoding::BinaryLittleEndian),
    )
    .unwrap();

    let json = Path::new("--json");
    let (ok, out, err) = fidmark(&[
        Path::new("align"),
        &scan_path,
        Path::new("--template"),
        &template,
        json,
    ]);
    assert!(ok, "{err}");
    let report: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(report["success"], true);
    let scale = report["scale"].as_f64().unwrap();
    assert!((scale - 0.1).abs() < 1e-3, "scale {scale}");
    let q = &report["rotation"];
    let found = Quat::from_xyzw(
        q[0].as_f64().unwrap() as f32,
        q[1].as_f64().unwrap() as f32,
        q[2].as_f64().unwrap() as f32,
        q[3].as_f64().unwrap() as f32,
    );
    assert!(
        found.angle_between(turn.inverse()).to_degrees() < 0.5,
        "{found:?}"
    );

    let (ok, text, _) = fidmark(&[
        Path::new("align"),
        &scan_path,
        Path::new("--template"),
        &template,
    ]);
    assert!(
        ok && text.contains("aligned (confidence") && text.contains("matrix"),
        "{text}"
    );
}

#[test]
fn a_cube_is_refused_with_the_reason() {
    let Some(template) = ict_neutral() else {
        return;
    };
    let corners: Vec<Vec3> = (0..8)
        .map(|i| Vec3::new((i & 1) as f32, ((i >> 1) & 1) as f32, ((i >> 2) & 1) as f32))
        .collect();
    let quads = [
        [0u32, 2, 3, 1],
        [4, 5, 7, 6],
        [0, 1, 5, 4],
        [2, 6, 7, 3],
        [0, 4, 6, 2],
        [1, 3, 7, 5],
    ];
    // Subdivide each side into a grid, so the cube has as many points as a small scan.
    let n = 20;
    let mut points = Vec::new();
    let mut faces = Vec::new();
    for q in quads {
        let [a, b, c, d] = q.map(|i| corners[i as usize]);
        let base = points.len() as u32;
        for i in 0..=n {
            for j in 0..=n {
                let (u, v) = (i as f32 / n as f32, j as f32 / n as f32);
                points.push(a.lerp(b, u).lerp(d.lerp(c, u), v) * 20.0);
            }
        }
        for i in 0..n {
            for j in 0..n {
                let k = base + (i * (n + 1) + j) as u32;
                faces.push([k, k + (n + 1) as u32, k + 1]);
                faces.push([k + 1, k + (n + 1) as u32, k + (n + 2) as u32]);
            }
        }
    }
    let cube = Mesh::from_triangles(points, &faces).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cube.obj");
    write_mesh(&path, &cube, Format::Obj).unwrap();
    let (ok, out, err) = fidmark(&[
        Path::new("align"),
        &path,
        Path::new("--template"),
        &template,
    ]);
    assert!(!ok, "{out}");
    assert!(
        out.contains("FAILED") && err.contains("alignment failed"),
        "{out}\n{err}"
    );
}
