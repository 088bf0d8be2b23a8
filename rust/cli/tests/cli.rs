//! The `fidmark` binary as a user runs it. Bad scans, files and templates, the same list for
//! every layer, are tried on it by the Python tests (tests/test_bad_inputs.py).

mod common;

use common::{fidmark, ict_neutral};

#[test]
fn info_on_the_ict_neutral_head() {
    let Some(path) = ict_neutral() else { return };
    let (ok, stdout, stderr) = fidmark(&["info", path.to_str().unwrap()]);
    assert!(ok, "{stderr}");
    let row = |label: &str| {
        let line = stdout
            .lines()
            .find_map(|l| l.trim_start().strip_prefix(label));
        line.map(|value| value.trim().to_owned())
    };
    assert_eq!(row("vertices").as_deref(), Some("14,388"), "{stdout}");
    let faces = row("faces");
    assert_eq!(
        faces.as_deref(),
        Some("14,340 (28,552 triangles)"),
        "{stdout}"
    );
    let wound = row("inconsistently wound edges");
    assert_eq!(wound.as_deref(), Some("0"), "{stdout}");

    let (ok, stdout, _) = fidmark(&["info", "--json", path.to_str().unwrap()]);
    assert!(ok);
    let json: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(json["vertices"], 14388);
    assert_eq!(json["faces"], 14340);
    // Head, two eyeballs and two small inner pieces, as an independent count in Python found.
    assert_eq!(json["components"], 5);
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
    for key in [
        "confidence",
        "markers",
        "off_scan",
        "fiducials",
        "transform",
        "checks",
        "cleanup",
        "timings_ms",
    ] {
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
        Some("kind,name,x,y,z,face,vertex,confidence,off_scan")
    );
    assert_eq!(
        rows.lines().filter(|l| l.starts_with("marker,")).count(),
        68
    );
}

#[test]
fn estimate_without_the_surface_fit_moves_markers_but_not_fiducials() {
    let Some(path) = ict_neutral() else { return };
    let dir = tempfile::tempdir().unwrap();
    let report = |name: &str, extra: &[&str]| -> serde_json::Value {
        let out = dir.path().join(name);
        let mut args = vec!["estimate", path.to_str().unwrap(), "--markers", "ibug68"];
        args.extend_from_slice(&["--json", out.to_str().unwrap()]);
        args.extend_from_slice(extra);
        let (ok, _, stderr) = fidmark(&args);
        assert!(ok, "{stderr}");
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap()
    };
    let fitted = report("fitted.json", &[]);
    let alone = report("alone.json", &["--no-surface-fit"]);
    assert_eq!(fitted["fiducials"], alone["fiducials"]);
    assert_ne!(fitted["markers"], alone["markers"]);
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
