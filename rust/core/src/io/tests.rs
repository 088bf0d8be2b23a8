use super::*;
use crate::error::MeshError;
use glam::Vec3;

fn obj(text: &str) -> Result<Mesh, FileError> {
    parse_mesh(text.as_bytes(), Format::Obj, Path::new("scan.obj"))
}

fn ply(bytes: &[u8]) -> Result<Mesh, FileError> {
    parse_mesh(
        bytes,
        Format::Ply(PlyEncoding::Ascii),
        Path::new("scan.ply"),
    )
}

const QUAD_WITH_UVS: &str = "\
# a quad and a triangle, UVs on every corner
v 0 0 0
v 1 0 0
v 1 1 0
v 0 1 0
v 2 0 0
vt 0 0
vt 1 0
vt 1 1
vt 0 1
vn 0 0 1
f 1/1/1 2/2/1 3/3/1 4/4/1
f -4/-3 -1/-2 \\
  -3/-1
";

#[test]
fn obj_keeps_polygons_uvs_and_vertex_order() {
    let mesh = obj(QUAD_WITH_UVS).unwrap();
    assert_eq!(mesh.vertex_count(), 5);
    assert_eq!(mesh.polygon_count(), 2);
    assert_eq!(mesh.triangle_count(), 3);
    assert_eq!(mesh.polygons().vertices(1), &[1, 4, 2]);
    let uvs = mesh.corner_uvs().expect("every corner has a UV");
    assert_eq!(uvs.len(), 7);
    assert_eq!(uvs[5], Vec2::new(1.0, 1.0));
    assert_eq!(uvs[6], Vec2::new(0.0, 1.0));
}

#[test]
fn obj_errors_name_file_and_line() {
    let err = obj("v 0 0 0\nv 1 0 0\nv 0 1 nan-ish\nf 1 2 3\n").unwrap_err();
    assert_eq!(
        err.to_string(),
        "scan.obj, line 3: 'nan-ish' is not a number"
    );
    let err = obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 0\n").unwrap_err();
    assert!(
        err.to_string()
            .contains("line 4: vertex index 0 is invalid"),
        "{err}"
    );
    let err = obj("v 0 0 0\nv 1 0 0\nf 1 2\n").unwrap_err();
    assert!(err.to_string().contains("at least 3 corners"), "{err}");
    let err = obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 -4\n").unwrap_err();
    assert!(
        err.to_string()
            .ends_with("line 4: vertex index -4 points before the first vertex"),
        "{err}"
    );
    // Past u32 is not "before the first vertex" (what this used to say).
    let err = obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9999999999\n").unwrap_err();
    assert!(
        err.to_string().ends_with(
            "line 4: vertex index 9999999999 is more than fidmark's limit of 4294967295"
        ),
        "{err}"
    );
}

#[test]
fn obj_mesh_errors_come_through_with_the_file_name() {
    let err = obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n").unwrap_err();
    assert_eq!(
        err.to_string(),
        "scan.obj: polygon 0 refers to vertex 8 but the mesh has 3 vertices"
    );
    let err = obj("v 0 0 0\nv 1 0 nan\nv 0 1 0\nf 1 2 3\n").unwrap_err();
    assert!(matches!(
        err,
        FileError::Mesh {
            source: MeshError::NonFiniteVertex { vertex: 1, .. },
            ..
        }
    ));
    let err = obj("v 0 0 0\n").unwrap_err();
    assert!(matches!(
        err,
        FileError::Mesh {
            source: MeshError::NoFaces,
            ..
        }
    ));
    let err = obj("").unwrap_err();
    assert_eq!(err.to_string(), "scan.obj is empty");
}

#[test]
fn obj_round_trip_is_identical() {
    let mesh = obj(QUAD_WITH_UVS).unwrap();
    let mut bytes = Vec::new();
    obj::write(&mesh, &mut bytes).unwrap();
    assert_eq!(
        parse_mesh(&bytes, Format::Obj, Path::new("x.obj")).unwrap(),
        mesh
    );
}

#[test]
fn ply_round_trip_is_identical_in_both_encodings() {
    let mesh = obj(QUAD_WITH_UVS).unwrap();
    for encoding in [PlyEncoding::Ascii, PlyEncoding::BinaryLittleEndian] {
        let mut bytes = Vec::new();
        ply::write(&mesh, encoding, &mut bytes).unwrap();
        assert_eq!(ply(&bytes).unwrap(), mesh, "{encoding:?}");
    }
}

#[test]
fn ply_reads_double_coordinates_and_other_elements() {
    let text = b"ply\nformat ascii 1.0\ncomment test\nelement vertex 3\nproperty double x\n\
property double y\nproperty double z\nproperty uchar red\nelement face 1\n\
property list uchar int vertex_index\nelement edge 1\nproperty int vertex1\nproperty int vertex2\n\
end_header\n0 0 0 255\n1 0 0 0\n0 1 0 0\n3 0 1 2\n0 1\n";
    let mesh = ply(text).unwrap();
    assert_eq!(mesh.vertex_count(), 3);
    assert_eq!(mesh.triangles(), &[[0, 1, 2]]);
}

#[test]
fn truncated_ply_is_reported_not_panicked() {
    let mesh = obj(QUAD_WITH_UVS).unwrap();
    let mut bytes = Vec::new();
    ply::write(&mesh, PlyEncoding::BinaryLittleEndian, &mut bytes).unwrap();
    for cut in [bytes.len() - 3, bytes.len() / 2, 40, 5] {
        let err = ply(&bytes[..cut]).unwrap_err();
        assert!(matches!(err, FileError::Ply { .. }), "cut at {cut}: {err}");
    }
    let err = ply(b"not a ply at all").unwrap_err();
    assert!(matches!(err, FileError::Ply { .. }), "{err}");
}

#[test]
fn ply_rows_without_properties_cost_nothing() {
    // Found by fuzzing (a slow unit, then its variants): 60-byte headers declaring billions
    // of rows that hold nothing. A vertex or face element like that made billions of empty
    // rows (the allocation failure aborted the process); any other element was read row by
    // row for minutes.
    let binary = |elements: &str| {
        format!("ply\nformat binary_little_endian 1.0\n{elements}end_header\n").into_bytes()
    };
    let xyz = "property float x\nproperty float y\nproperty float z\n";
    let started = std::time::Instant::now();
    let err = ply(&binary("element vertex 3000000000\n")).unwrap_err();
    assert!(
        err.to_string()
            .contains("lacks one of the properties x, y and z"),
        "{err}"
    );
    let err = ply(&binary(&format!(
        "element vertex 3\n{xyz}element face 3000000000\n"
    )))
    .unwrap_err();
    assert!(
        err.to_string().contains("no 'vertex_indices' property"),
        "{err}"
    );
    let mut file = binary(&format!(
        "element vertex 3\n{xyz}element junk 42949672952\n\
         element face 1\nproperty list uchar int vertex_indices\n"
    ));
    for p in [[0f32, 0., 0.], [1., 0., 0.], [0., 1., 0.]] {
        file.extend(p.iter().flat_map(|c| c.to_le_bytes()));
    }
    file.push(3);
    file.extend([0i32, 1, 2].iter().flat_map(|i| i.to_le_bytes()));
    assert_eq!(ply(&file).unwrap().triangle_count(), 1);
    assert!(
        started.elapsed().as_secs() < 5,
        "took {:?}",
        started.elapsed()
    );
    // An element with no rows needs no properties.
    let mut empty = binary(&format!("element vertex 3\n{xyz}element face 0\n"));
    empty.extend([0u8; 36]);
    assert!(matches!(
        ply(&empty).unwrap_err(),
        FileError::Mesh {
            source: MeshError::NoFaces,
            ..
        }
    ));
}

#[test]
fn ply_face_out_of_range_is_reported() {
    let text = b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n\
property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n\
0 0 0\n1 0 0\n0 1 0\n3 0 1 -2\n";
    let err = ply(text).unwrap_err();
    assert_eq!(
        err.to_string(),
        "scan.ply: face 0 refers to vertex -2 but the file has 3 vertices"
    );
}

#[test]
fn writes_are_atomic_and_leave_no_partial_file() {
    let dir = tempfile::tempdir().unwrap();
    let target = dir.path().join("mesh.ply");
    let mesh = obj(QUAD_WITH_UVS).unwrap();
    write_mesh(&target, &mesh, Format::Ply(PlyEncoding::BinaryLittleEndian)).unwrap();
    assert_eq!(read_mesh(&target).unwrap(), mesh);
    let failed = write_atomically(&target, |_| Err(std::io::Error::other("disk full")));
    assert!(failed.is_err());
    assert_eq!(
        read_mesh(&target).unwrap(),
        mesh,
        "the old file is untouched"
    );
    let names: Vec<_> = fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names.len(), 1, "no partial file is left: {names:?}");
}

#[test]
fn unknown_extension_and_missing_file() {
    let err = read_mesh("scan.stl").unwrap_err();
    assert!(err.to_string().contains("unsupported file type"), "{err}");
    let err = read_mesh("/nonexistent/scan.obj").unwrap_err();
    assert!(
        err.to_string()
            .starts_with("cannot read /nonexistent/scan.obj"),
        "{err}"
    );
}

fn obj_bytes(bytes: &[u8]) -> Result<Mesh, FileError> {
    parse_mesh(bytes, Format::Obj, Path::new("scan.obj"))
}

#[test]
fn a_byte_order_mark_is_not_part_of_the_text() {
    let plain = obj(QUAD_WITH_UVS).unwrap();
    let marked = [b"\xEF\xBB\xBF".as_slice(), QUAD_WITH_UVS.as_bytes()].concat();
    assert_eq!(obj_bytes(&marked).unwrap(), plain);
    // A BOM before a first line that is data: the first vertex was once lost to it.
    let first_is_data = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
    let marked = [b"\xEF\xBB\xBF".as_slice(), first_is_data.as_bytes()].concat();
    assert_eq!(obj_bytes(&marked).unwrap(), obj(first_is_data).unwrap());
    let ascii_ply = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n\
        property float y\nproperty float z\nelement face 1\n\
        property list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
    let marked = [b"\xEF\xBB\xBF".as_slice(), ascii_ply.as_bytes()].concat();
    assert_eq!(ply(&marked).unwrap(), ply(ascii_ply.as_bytes()).unwrap());
}

#[test]
fn names_and_comments_need_not_be_utf8() {
    let plain = obj(QUAD_WITH_UVS).unwrap();
    // Latin-1 "é" (0xE9) in a comment, an object name and a material name.
    let latin1 = [
        b"# scann\xE9 le lundi\no visage_\xE9t\xE9\nusemtl peau\xE9\n".as_slice(),
        QUAD_WITH_UVS.as_bytes(),
    ]
    .concat();
    assert_eq!(obj_bytes(&latin1).unwrap(), plain);
    // In a line fidmark reads, it is still an error, at that line.
    let bad = b"v 0 0 0\nv 1 0 0\nv 0 1 \xE9\nf 1 2 3\n";
    let err = obj_bytes(bad).unwrap_err().to_string();
    assert!(err.contains("line 3: is not valid UTF-8 text"), "{err}");
}

#[test]
fn lines_may_end_in_cr_alone() {
    let plain = obj(QUAD_WITH_UVS).unwrap();
    assert_eq!(obj(&QUAD_WITH_UVS.replace('\n', "\r")).unwrap(), plain);
    assert_eq!(obj(&QUAD_WITH_UVS.replace('\n', "\r\n")).unwrap(), plain);
    // Line numbers count CR-ended lines too.
    let err = obj("v 0 0 0\rv 1 0 0\rv 0 1 x\rf 1 2 3\r")
        .unwrap_err()
        .to_string();
    assert!(err.contains("line 3: 'x' is not a number"), "{err}");
}

#[test]
fn a_damaged_face_count_is_named_not_taken_for_a_cut_file() {
    // A strip of 150 triangles; face 100's corner count is turned from 3 into 200, and its
    // list runs past the file's end (the parser got 162 of them).
    let positions = (0..152)
        .map(|i| Vec3::new(i as f32 / 2.0, (i % 2) as f32, 0.0))
        .collect();
    let triangles: Vec<[u32; 3]> = (0..150).map(|i| [i, i + 1, i + 2]).collect();
    let mesh = Mesh::from_triangles(positions, &triangles).unwrap();
    let mut bytes = Vec::new();
    ply::write(&mesh, PlyEncoding::BinaryLittleEndian, &mut bytes).unwrap();
    let payload = bytes
        .windows(11)
        .position(|w| w == b"end_header\n")
        .unwrap()
        + 11;
    // Vertices are 3 floats; faces a byte of count and 3 unsigned ints.
    let count_of_face_100 = payload + 152 * 12 + 100 * 13;
    assert_eq!(bytes[count_of_face_100], 3);
    bytes[count_of_face_100] = 200;
    let err = ply(&bytes).unwrap_err().to_string();
    assert!(
        err.contains(
            "the fault is likely at face 100: it lists 162 corners or more where \
                      the faces before it list at most 3"
        ),
        "{err}"
    );
    // Face 10 of 20 corners fits in the file: it swallows the next faces, whose garbage
    // counts end the file later. The fault is still named.
    bytes[count_of_face_100] = 3;
    bytes[payload + 152 * 12 + 10 * 13] = 20;
    let err = ply(&bytes).unwrap_err().to_string();
    assert!(
        err.contains("the fault is likely at face 10: it lists 20 corners"),
        "{err}"
    );
    // A file cut short says so, and where.
    let mut bytes = Vec::new();
    ply::write(&mesh, PlyEncoding::BinaryLittleEndian, &mut bytes).unwrap();
    let err = ply(&bytes[..payload + 152 * 12 + 120 * 13 + 5])
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("the file ends early (truncated?), inside face 120 of 150"),
        "{err}"
    );
}
