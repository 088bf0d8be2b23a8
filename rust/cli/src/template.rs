//! `fidmark template show [FILE]`: what a template holds, for a person or as JSON.

use std::path::Path;

use fidmark_core::Template;
use serde_json::json;

pub fn show(file: Option<&Path>, json: bool) -> Result<(), String> {
    let template = match file {
        Some(path) => Template::load(path).map_err(|e| e.to_string())?,
        None => Template::builtin(),
    };
    if json {
        let summary = json!({
            "name": template.name,
            "description": template.description,
            "provenance": template.provenance,
            "mesh": { "vertices": template.mesh.vertex_count(), "triangles": template.mesh.triangle_count() },
            "fiducials": template.fiducials,
            "marker_sets": template.marker_sets,
        });
        println!(
            "{}",
            serde_json::to_string_pretty(&summary).map_err(|e| e.to_string())?
        );
    } else {
        print!("{}", describe(&template));
    }
    Ok(())
}

fn describe(template: &Template) -> String {
    let mut out = format!(
        "{} ({} vertices, {} triangles; metres, Z up, face toward -Y)\n  {}\n  source: {}\n  licence: {}\n\n",
        template.name,
        template.mesh.vertex_count(),
        template.mesh.triangle_count(),
        template.description,
        template.provenance.source,
        template.provenance.license,
    );
    out.push_str(&format!("fiducials ({}):\n", template.fiducials.len()));
    for f in &template.fiducials {
        let p = f.position * 1000.0;
        out.push_str(&format!(
            "  {:<6} ({:7.1}, {:7.1}, {:7.1}) mm  {}\n",
            f.name, p.x, p.y, p.z, f.description
        ));
    }
    for set in &template.marker_sets {
        out.push_str(&format!(
            "\nmarker set {} ({} markers",
            set.name,
            set.markers.len()
        ));
        if set.min_spacing > 0.0 {
            out.push_str(&format!(
                ", at least {:.0} mm apart",
                set.min_spacing * 1000.0
            ));
        }
        out.push_str(&format!("): {}\n", set.description));
        for m in &set.markers {
            let p = m.point.position * 1000.0;
            out.push_str(&format!(
                "  {:<16} ({:7.1}, {:7.1}, {:7.1}) mm  {}  [{}]\n",
                m.point.name,
                p.x,
                p.y,
                p.z,
                m.point.description,
                m.fiducials.join(", ")
            ));
        }
    }
    out
}
