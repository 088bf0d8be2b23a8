//! `fidmark clean IN OUT`: the cleanup stage on a file, its report printed.

use std::path::Path;

use fidmark_core::cleanup::{self, CleanupOptions, CleanupReport};
use fidmark_core::io::{Format, read_mesh, write_mesh};

use crate::outputs;

/// Cleans `input`, writes the clean mesh to `output` (format by extension) and prints the
/// report, as text or JSON.
pub fn run(input: &Path, output: &Path, json: bool) -> Result<(), String> {
    // Checked before the work, so a typo in the output name costs nothing.
    let format = Format::from_path(output).map_err(|e| e.to_string())?;
    let target = outputs::check(input, &[("output", output)])?.remove(0);
    let mesh = read_mesh(input).map_err(|e| e.to_string())?;
    let cleaned = cleanup::clean(&mesh, &CleanupOptions::default())
        .map_err(|e| format!("{}: {e}", input.display()))?;
    write_mesh(&target, &cleaned.mesh, format).map_err(|e| e.to_string())?;
    if json {
        let text = serde_json::to_string_pretty(&cleaned.report).map_err(|e| e.to_string())?;
        println!("{text}");
    } else {
        print!("{}", human_report(input, output, &cleaned.report));
    }
    Ok(())
}

fn human_report(input: &Path, output: &Path, r: &CleanupReport) -> String {
    let mut out = format!("{} -> {}\n", input.display(), output.display());
    for step in &r.steps {
        out.push_str(&format!(
            "  {:<52} {:>7} found, {:>7} triangles removed\n",
            step.step, step.found, step.triangles_removed
        ));
    }
    let h = &r.holes;
    out.push_str(&format!(
        "  holes: {} filled ({} vertices, {} triangles added), {} left open\n",
        h.filled,
        h.vertices_added,
        h.triangles_added,
        h.skipped.len()
    ));
    if h.folded > 0 {
        out.push_str(&format!(
            concat!(
                "    {} patch(es) fold at their rims, where the border is jagged or the surface",
                " turns back on itself (neighbouring normals up to {:.0} degrees apart; inside",
                " the rims up to {:.0})\n"
            ),
            h.folded, h.max_patch_normal_angle_degrees, h.max_patch_inside_normal_angle_degrees
        ));
    }
    if h.folded_inside > 0 {
        out.push_str(&format!(
            "    {} of them fold inside their rims too\n",
            h.folded_inside
        ));
    }
    for skipped in &h.skipped {
        out.push_str(&format!(
            "    left open: {} border vertices, {}\n",
            skipped.border_vertices, skipped.reason
        ));
    }
    out.push_str(&format!(
        "  vertices {} -> {} ({:.2}% of the input's removed)\n",
        r.input_vertices, r.output_vertices, r.vertices_removed_percent
    ));
    out.push_str(&format!(
        "  triangles {} -> {} ({:.2}% of the input's removed)\n",
        r.input_triangles, r.output_triangles, r.faces_removed_percent
    ));
    out.push_str(&format!(
        "  result: {} component(s), {} boundary loop(s), {} non-manifold edges, {} non-manifold vertices\n",
        r.output_components, r.output_boundary_loops, r.output_non_manifold_edges, r.output_non_manifold_vertices
    ));
    out
}
