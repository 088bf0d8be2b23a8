//! `fidmark align SCAN --template FILE`: the similarity that brings a scan onto the template.

use std::path::Path;

use fidmark_core::align::{AlignParams, AlignTarget, Alignment, Overlap, align};
use fidmark_core::estimate::face_region;
use fidmark_core::io::read_mesh;
use fidmark_core::template::Template;

use crate::number::significant;

/// Which template vertices are its face region, as `START:END` (END excluded).
fn parse_region(text: &str, vertex_count: usize) -> Result<Vec<u32>, String> {
    let bad = || {
        format!("--region must be START:END with 0 <= START < END <= {vertex_count}, got '{text}'")
    };
    let (start, end) = text.split_once(':').ok_or_else(bad)?;
    let start: usize = start.trim().parse().map_err(|_| bad())?;
    let end: usize = end.trim().parse().map_err(|_| bad())?;
    if start >= end || end > vertex_count {
        return Err(bad());
    }
    Ok((start as u32..end as u32).collect())
}

pub fn run(
    scan: &Path,
    template: &Path,
    region: Option<&str>,
    overlap: Option<f64>,
    json: bool,
) -> Result<(), String> {
    let scan_mesh = read_mesh(scan).map_err(|e| e.to_string())?;
    // A template file brings its own face region; a bare mesh is used whole unless told.
    let (template_mesh, default_region) = if template.extension().is_some_and(|e| e == "json") {
        let template = Template::load(template).map_err(|e| e.to_string())?;
        let region = face_region(&template);
        (template.mesh, Some(region))
    } else {
        (read_mesh(template).map_err(|e| e.to_string())?, None)
    };
    let region = match region {
        Some(r) => Some(parse_region(r, template_mesh.vertex_count())?),
        None => default_region,
    };
    let target =
        AlignTarget::from_mesh(&template_mesh, region.as_deref()).map_err(|e| e.to_string())?;
    let mut params = AlignParams::default();
    if let Some(fraction) = overlap {
        params.overlap = Overlap::Fixed(fraction);
    }
    let found = align(scan_mesh.positions(), &target, &params).map_err(|e| e.to_string())?;
    if json {
        let text = serde_json::to_string_pretty(&found.report()).map_err(|e| e.to_string())?;
        println!("{text}");
    } else {
        print!("{}", human_report(&scan.display().to_string(), &found));
    }
    if found.success {
        Ok(())
    } else {
        Err(format!("alignment failed: {}", found.problems.join("; ")))
    }
}

fn human_report(name: &str, found: &Alignment) -> String {
    let t = &found.scan_to_template;
    let (axis, angle) = t.rotation.to_axis_angle();
    let matrix = found.report().scan_to_template;
    let mut out = format!("{name} -> template\n");
    let verdict = if found.success { "aligned" } else { "FAILED" };
    let rows = [
        (
            "result",
            format!("{verdict} (confidence {:.2})", found.confidence),
        ),
        (
            "rotation",
            format!(
                "{:.3} degrees about ({:.4}, {:.4}, {:.4})",
                angle.to_degrees(),
                axis.x,
                axis.y,
                axis.z
            ),
        ),
        ("scale", significant(t.scale)),
        (
            "translation",
            format!(
                "({:.6}, {:.6}, {:.6})",
                t.translation.x, t.translation.y, t.translation.z
            ),
        ),
        (
            "trimmed RMS",
            format!(
                "{:.6} template units ({:.2}% of its radius)",
                found.rms,
                100.0 * found.relative_rms
            ),
        ),
        (
            "overlap",
            format!("{:.1}% of the scan", 100.0 * found.overlap),
        ),
        (
            "coverage",
            format!(
                "{:.1}% of the template's face region",
                100.0 * found.coverage
            ),
        ),
    ];
    for (label, value) in rows {
        out.push_str(&format!("  {label:<13} {value}\n"));
    }
    out.push_str("  matrix (scan -> template, row-major):\n");
    for row in matrix {
        out.push_str(&format!(
            "    {:>14.6} {:>14.6} {:>14.6} {:>14.6}\n",
            row[0], row[1], row[2], row[3]
        ));
    }
    for problem in &found.problems {
        out.push_str(&format!("  problem: {problem}\n"));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn regions_are_checked() {
        assert_eq!(parse_region("2:5", 10).unwrap(), vec![2, 3, 4]);
        for bad in ["5:2", "0:11", "a:3", "3", "-1:4"] {
            assert!(
                parse_region(bad, 10).unwrap_err().contains("--region"),
                "{bad}"
            );
        }
    }
}
