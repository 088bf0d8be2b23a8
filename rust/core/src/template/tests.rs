use serde_json::{Value, json};

use super::*;

fn builtin_json() -> Value {
    serde_json::from_str(DEFAULT_TEMPLATE).unwrap()
}

/// The error a modified copy of the default template gives.
fn error_after(edit: impl FnOnce(&mut Value)) -> String {
    let mut document = builtin_json();
    edit(&mut document);
    Template::from_json(&document.to_string())
        .unwrap_err()
        .to_string()
}

#[test]
fn builtin_template_has_the_promised_content() {
    let template = Template::builtin();
    assert_eq!(template.name, "makehuman-neutral");
    for name in [
        "prn", "sn", "n", "en_L", "en_R", "ex_L", "ex_R", "al_L", "al_R", "ch_L", "ch_R", "pg",
    ] {
        assert!(template.fiducial(name).is_some(), "fiducial {name}");
    }
    let ibug = template.marker_set("ibug68").unwrap();
    let names: Vec<&str> = ibug.markers.iter().map(|m| m.point.name.as_str()).collect();
    let expected: Vec<String> = (0..68).map(|i| format!("ibug_{i:02}")).collect();
    assert_eq!(names, expected);
    let mocap = template.marker_set("mocap").unwrap();
    assert!(
        (50..=64).contains(&mocap.markers.len()),
        "{} markers",
        mocap.markers.len()
    );
    assert!(mocap.min_spacing >= 0.008);
    assert!(
        mocap.spacing_violations().is_empty(),
        "{:?}",
        mocap.spacing_violations()
    );
    assert!(template.provenance.license.contains("CC0"));
}

#[test]
fn builtin_template_is_in_template_space() {
    let template = Template::builtin();
    let at = |name: &str| template.fiducial(name).unwrap().position;
    // Z up: eyes above the nose tip above the chin. Face toward -Y: the nose tip is the
    // most anterior fiducial. +X is the actor's left.
    assert!(at("en_L").z > at("prn").z && at("prn").z > at("pg").z);
    assert!(
        template
            .fiducials
            .iter()
            .all(|f| f.position.y >= at("prn").y)
    );
    assert!(at("ex_L").x > 0.0 && at("ex_R").x < 0.0);
    // Metres: an adult's eye corners are some 9-11 cm apart.
    let width = at("ex_L").distance(at("ex_R"));
    assert!(
        (0.07..0.12).contains(&width),
        "outer canthal width {width} m"
    );
}

#[test]
fn round_trip_is_identical() {
    let template = Template::builtin();
    let text = template.to_json();
    assert_eq!(
        text, DEFAULT_TEMPLATE,
        "the committed file is in canonical form"
    );
    let again = Template::from_json(&text).unwrap();
    assert_eq!(again, template);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("t.json");
    template.save(&path).unwrap();
    assert_eq!(Template::load(&path).unwrap(), template);
    assert_eq!(std::fs::read_to_string(&path).unwrap(), text);
}

#[test]
fn wrong_format_and_version() {
    assert!(error_after(|d| d["version"] = json!(2)).contains("template version 2 is not known"));
    assert!(error_after(|d| d["format"] = json!("obj")).contains("not a fidmark template"));
    let err = Template::from_json("{\"vertices\": []}")
        .unwrap_err()
        .to_string();
    assert!(err.contains("not a fidmark template"), "{err}");
    let err = Template::from_json("not json").unwrap_err().to_string();
    assert!(err.starts_with("not valid template JSON"), "{err}");
    assert!(error_after(|d| d["units"] = json!("cm")).contains("units must be \"m\""));
    assert!(error_after(|d| d["surprise"] = json!(1)).contains("unknown field `surprise`"));
}

#[test]
fn bad_surface_points() {
    let err = error_after(|d| d["fiducials"][0]["face"] = json!(9_999_999));
    assert!(err.contains("face 9999999 does not exist"), "{err}");
    let err = error_after(|d| d["fiducials"][1]["barycentric"] = json!([0.5, 0.7, 0.1]));
    assert!(
        err.contains("must each lie in [0, 1] and sum to 1"),
        "{err}"
    );
    let err = error_after(|d| d["marker_sets"][0]["markers"][3]["position"][0] = json!(1.0));
    assert!(
        err.contains("from the surface point its face and weights give"),
        "{err}"
    );
    // NaN is not JSON; a file that spells it some other way is refused by the parser.
    let err = error_after(|d| d["fiducials"][0]["position"][0] = json!("NaN"));
    assert!(err.starts_with("not valid template JSON"), "{err}");
    let err = error_after(|d| d["fiducials"][0]["position"][0] = json!(1e39));
    assert!(
        err.contains("not finite") || err.contains("not valid template JSON"),
        "{err}"
    );
}

#[test]
fn names_must_be_unique_and_references_resolve() {
    let err = error_after(|d| d["fiducials"][1]["name"] = d["fiducials"][0]["name"].clone());
    assert!(err.contains("appears more than once"), "{err}");
    let err = error_after(|d| {
        let first = d["marker_sets"][0]["markers"][0]["name"].clone();
        d["marker_sets"][0]["markers"][1]["name"] = first;
    });
    assert!(err.contains("marker of set \"mocap\""), "{err}");
    let err = error_after(|d| d["marker_sets"][1]["name"] = json!("mocap"));
    assert!(
        err.contains("marker set \"mocap\" appears more than once"),
        "{err}"
    );
    let err = error_after(|d| d["marker_sets"][0]["markers"][0]["fiducials"] = json!(["nowhere"]));
    assert!(err.contains("refers to fiducial \"nowhere\""), "{err}");
}

#[test]
fn damaged_mesh_data() {
    let err = error_after(|d| d["mesh"]["vertex_count"] = json!(10));
    assert!(err.contains("template mesh positions"), "{err}");
    let err = error_after(|d| d["mesh"]["triangle_count"] = json!(usize::MAX / 2));
    assert!(err.contains("template mesh triangles"), "{err}");
    let err = error_after(|d| d["mesh"]["positions"] = json!("@@@@"));
    assert!(err.contains("template mesh positions"), "{err}");
    // A triangle pointing past the vertices: rewrite the first index to a huge one.
    let err = error_after(|d| {
        use base64::Engine;
        let engine = base64::engine::general_purpose::STANDARD;
        let mut bytes = engine
            .decode(d["mesh"]["triangles"].as_str().unwrap())
            .unwrap();
        bytes[..4].copy_from_slice(&4_000_000u32.to_le_bytes());
        d["mesh"]["triangles"] = json!(engine.encode(bytes));
    });
    assert!(err.contains("polygon 0 refers to vertex 4000000"), "{err}");
}

#[test]
fn hostile_files() {
    let deep = format!("{}{}", "[".repeat(100_000), "]".repeat(100_000));
    let err = Template::from_json(&deep).unwrap_err().to_string();
    assert!(err.starts_with("not valid template JSON"), "{err}");

    // A 1 GB file is refused by its size before a byte of it is read.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("huge.json");
    std::fs::File::create(&path)
        .unwrap()
        .set_len(1 << 30)
        .unwrap();
    let err = Template::load(&path).unwrap_err().to_string();
    assert!(err.contains("more than the"), "{err}");

    let err = Template::load(dir.path().join("absent.json"))
        .unwrap_err()
        .to_string();
    assert!(err.starts_with("cannot read template"), "{err}");
}

#[test]
fn a_byte_order_mark_before_the_json_is_read_past() {
    let json = Template::builtin().to_json();
    let marked = format!("\u{feff}{json}");
    assert_eq!(Template::from_json(&marked).unwrap(), Template::builtin());
}
