//! Real data: the ICT FaceKit neutral head (MIT), read from ../shared where present.

use std::path::Path;

use fidmark_core::io::{Format, PlyEncoding, read_mesh, write_mesh};
use fidmark_core::{MeshInfo, Topology};

fn ict_neutral() -> Option<fidmark_core::Mesh> {
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/ict-facekit/neutral.obj");
    if !path.exists() {
        eprintln!("skipped: ../shared/data/ict-facekit is absent");
        return None;
    }
    Some(read_mesh(path).unwrap())
}

#[test]
fn neutral_head_counts() {
    let Some(mesh) = ict_neutral() else { return };
    assert_eq!(mesh.vertex_count(), 14_388);
    assert_eq!(mesh.polygon_count(), 14_340);
    // 14,212 quads and 128 triangles.
    assert_eq!(mesh.triangle_count(), 28_552);
    assert!(mesh.corner_uvs().is_some());
    let info = MeshInfo::of(&mesh);
    assert_eq!(info.components, 5, "head, two eyeballs, two inner pieces");
    assert_eq!(info.non_manifold_edges, 0);
    assert_eq!(info.unreferenced_vertices, 0);
    // Centimetres: a head is some 20-30 units tall.
    let height = info.bbox_max[1] - info.bbox_min[1];
    assert!((15.0..40.0).contains(&height), "height {height}");
}

#[test]
fn ply_and_obj_round_trips_are_identical() {
    let Some(mesh) = ict_neutral() else { return };
    let dir = tempfile::tempdir().unwrap();
    for (name, format) in [
        ("a.ply", Format::Ply(PlyEncoding::BinaryLittleEndian)),
        ("b.ply", Format::Ply(PlyEncoding::Ascii)),
        ("c.obj", Format::Obj),
    ] {
        let path = dir.path().join(name);
        write_mesh(&path, &mesh, format).unwrap();
        assert_eq!(read_mesh(&path).unwrap(), mesh, "{name}");
    }
}

#[test]
fn every_boundary_edge_is_on_one_loop() {
    let Some(mesh) = ict_neutral() else { return };
    let topology = Topology::new(mesh.vertex_count(), mesh.triangles());
    let boundary_edges = (0..topology.edges().len())
        .filter(|&e| topology.is_boundary_edge(e))
        .count();
    let loops = topology.boundary_loops();
    let on_loops: usize = loops.iter().map(|l| l.len()).sum();
    assert_eq!(on_loops, boundary_edges);
    assert!(loops.iter().all(|l| l.len() >= 3));
}

/// The ICT nose tip (its 68-point markup's point 30) is a cap and the hollow of the nasal
/// root above it (point 27) bends the other way along the profile.
#[test]
fn nose_tip_is_a_cap_on_the_real_head() {
    let Some(mesh) = ict_neutral() else { return };
    let meta = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/ict-facekit/meta.json"),
    )
    .unwrap();
    let meta: serde_json::Value = serde_json::from_str(&meta).unwrap();
    let landmark = |i: usize| meta["landmarks_multipie68"][i].as_u64().unwrap() as usize;
    let topology = Topology::new(mesh.vertex_count(), mesh.triangles());
    let k = fidmark_core::curvature::curvatures(mesh.positions(), &topology);
    let tip = k[landmark(30)];
    assert!(
        tip.fitted && tip.shape_index() > 0.5 && tip.mean() > 0.0,
        "nose tip {tip:?}"
    );
    let root = k[landmark(27)];
    assert!(root.k2 < 0.0, "nasal root {root:?}");
}
