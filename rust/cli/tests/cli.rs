//! The `fidmark` binary as a user runs it.

mod common;

use common::{fidmark, ict_neutral};

#[test]
fn info_on_the_ict_neutral_head() {
    let Some(path) = ict_neutral() else { return };
    let (ok, stdout, stderr) = fidmark(&["info", path.to_str().unwrap()]);
    assert!(ok, "{stderr}");
    assert!(stdout.contains("vertices               14,388"), "{stdout}");
    assert!(
        stdout.contains("faces                  14,340 (28,552 triangles)"),
        "{stdout}"
    );

    let (ok, stdout, _) = fidmark(&["info", "--json", path.to_str().unwrap()]);
    assert!(ok);
    let json: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(json["vertices"], 14388);
    assert_eq!(json["faces"], 14340);
    // Head, two eyeballs and two small inner pieces, as an independent count in Python found.
    assert_eq!(json["components"], 5);
}

#[test]
fn bad_files_exit_non_zero_with_a_message() {
    let dir = tempfile::tempdir().unwrap();
    let cases: [(&str, &[u8], &str); 5] = [
        ("empty.obj", b"", "empty.obj is empty"),
        ("nan.obj", b"v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n", "vertex 1 has a non-finite coordinate"),
        ("range.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n", "polygon 0 refers to vertex 3 but the mesh has 3 vertices"),
        ("one.obj", b"v 0 0 0\n", "the mesh has no faces"),
        ("cut.ply", b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nend_header\n\0\0\0\0", "ends early"),
    ];
    let out = dir.path().join("out.ply");
    for (name, content, expected) in cases {
        let path = dir.path().join(name);
        std::fs::write(&path, content).unwrap();
        let input = path.to_str().unwrap();
        // Every command that reads a scan refuses it the same way, and writes nothing.
        // (`align` needs a template file; tests/align.rs refuses its bad scans.)
        let commands: [&[&str]; 3] = [
            &["info", input],
            &["clean", input, out.to_str().unwrap()],
            &["estimate", input],
        ];
        for args in commands {
            let (ok, stdout, stderr) = fidmark(args);
            assert!(!ok, "{name} should fail in {args:?}");
            assert!(stdout.is_empty(), "{args:?}: {stdout}");
            assert!(
                stderr.starts_with("fidmark: ") && stderr.contains(expected),
                "{name} in {args:?}: {stderr}"
            );
            assert!(!out.exists(), "{args:?} wrote {out:?}");
        }
    }
    let (ok, _, stderr) = fidmark(&["estimate", "no/such/scan.obj"]);
    assert!(
        !ok && stderr.contains("cannot read no/such/scan.obj"),
        "{stderr}"
    );
}

#[test]
fn malformed_and_hostile_templates_are_refused_with_the_reason() {
    let Some(face) = ict_neutral() else { return };
    let dir = tempfile::tempdir().unwrap();
    let deep = format!("{}{}", "[".repeat(100_000), "]".repeat(100_000));
    let cases: [(&str, String, &str); 5] = [
        ("junk.json", "not json".into(), "not valid template JSON"),
        ("deep.json", deep, "not valid template JSON"),
        (
            "version.json",
            r#"{"format":"fidmark-template","version":99}"#.into(),
            "template version 99 is not known",
        ),
        ("empty.json", String::new(), "not valid template JSON"),
        ("object.json", "{}".into(), "this is not a fidmark template"),
    ];
    for (name, content, expected) in cases {
        let path = dir.path().join(name);
        std::fs::write(&path, content).unwrap();
        for command in ["estimate", "align"] {
            let (ok, stdout, stderr) = fidmark(&[
                command,
                face.to_str().unwrap(),
                "--template",
                path.to_str().unwrap(),
            ]);
            assert!(!ok && stdout.is_empty(), "{name} in {command}: {stdout}");
            assert!(stderr.contains(expected), "{name} in {command}: {stderr}");
        }
    }
}

#[test]
fn estimate_writes_json_and_csv_for_a_face() {
    let Some(path) = ict_neutral() else { return };
    let dir = tempfile::tempdir().unwrap();
    let (json, csv) = (dir.path().join("out.json"), dir.path().join("out.csv"));
    let (ok, stdout, stderr) = fidmark(&[
        "estimate",
        path.to_str().unwrap(),
        "--markers",
        "ibug68",
        "--json",
        json.to_str().unwrap(),
        "--csv",
        csv.to_str().unwrap(),
    ]);
    assert!(ok, "{stderr}");
    assert!(stdout.contains("68 'ibug68' markers"), "{stdout}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    for key in ["markers", "fiducials", "transform", "cleanup", "timings_ms"] {
        assert!(report.get(key).is_some(), "{key}");
    }
    let first = &report["markers"][0];
    assert_eq!(first["name"], "ibug_00");
    for key in ["position", "face", "barycentric", "vertex", "confidence"] {
        assert!(first.get(key).is_some(), "{key}");
    }
    let rows = std::fs::read_to_string(&csv).unwrap();
    assert_eq!(
        rows.lines().next(),
        Some("kind,name,x,y,z,face,vertex,confidence")
    );
    assert_eq!(
        rows.lines().filter(|l| l.starts_with("marker,")).count(),
        68
    );
}

#[test]
fn estimate_refuses_what_is_not_a_face_and_unknown_marker_sets() {
    let dir = tempfile::tempdir().unwrap();
    // A closed box of 6 x 6 x 6 cells per side, well above the alignment's minimum size.
    let n = 6;
    let mut obj = String::new();
    let mut count = 0;
    for axis in 0..3 {
        for side in [0.0, 1.0] {
            let base = count;
            for i in 0..=n {
                for j in 0..=n {
                    let (u, v) = (i as f32 / n as f32, j as f32 / n as f32);
                    let p = match axis {
                        0 => [side, u, v],
                        1 => [u, side, v],
                        _ => [u, v, side],
                    };
                    obj += &format!("v {} {} {}\n", p[0], p[1], p[2]);
                    count += 1;
                }
            }
            for i in 0..n {
                for j in 0..n {
                    let a = base + i * (n + 1) + j + 1;
                    obj += &format!("f {} {} {} {}\n", a, a + 1, a + n + 2, a + n + 1);
                }
            }
        }
    }
    let path = dir.path().join("box.obj");
    std::fs::write(&path, obj).unwrap();
    let (ok, stdout, stderr) = fidmark(&["estimate", path.to_str().unwrap()]);
    assert!(!ok && stdout.is_empty(), "{stdout}");
    assert!(stderr.contains("does not look like a face"), "{stderr}");

    let Some(face) = ict_neutral() else { return };
    let (ok, _, stderr) = fidmark(&["estimate", face.to_str().unwrap(), "--markers", "nope"]);
    assert!(!ok);
    assert!(
        stderr.contains("no marker set 'nope'") && stderr.contains("mocap"),
        "{stderr}"
    );
}

#[test]
fn align_takes_a_template_file_with_its_face_region() {
    let Some(face) = ict_neutral() else { return };
    let dir = tempfile::tempdir().unwrap();
    let template = dir.path().join("template.json");
    fidmark_core::Template::builtin().save(&template).unwrap();
    let (ok, stdout, stderr) = fidmark(&[
        "align",
        face.to_str().unwrap(),
        "--template",
        template.to_str().unwrap(),
        "--json",
    ]);
    assert!(ok, "{stderr}");
    let report: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(report["success"], true);
    // ICT is in cm, the template in metres, and ICT's head a little larger.
    let scale = report["scale"].as_f64().unwrap();
    assert!((0.0085..0.0105).contains(&scale), "{scale}");
}
