//! `fidmark estimate SCAN`: the whole pipeline on one scan; markers to stdout, JSON and CSV.

use std::io::Write;
use std::path::Path;

use fidmark_core::estimate::{Estimate, EstimateOptions, Report, ScanPoint, estimate};
use fidmark_core::io::{read_mesh, write_together};
use fidmark_core::template::Template;
use serde::Serialize;
use sha2::{Digest, Sha256};

use crate::number::significant;
use crate::outputs;

pub struct Request<'a> {
    pub scan: &'a Path,
    pub template: Option<&'a Path>,
    pub markers: &'a str,
    pub json: Option<&'a Path>,
    pub csv: Option<&'a Path>,
    pub clean: bool,
    pub surface_fit: bool,
}

pub fn run(request: &Request) -> Result<(), String> {
    let named: Vec<(&str, &Path)> = [("--json", request.json), ("--csv", request.csv)]
        .into_iter()
        .filter_map(|(flag, path)| path.map(|p| (flag, p)))
        .collect();
    let mut targets = outputs::check(request.scan, &named)?.into_iter();
    let mut target = |given: Option<&Path>| given.and_then(|_| targets.next());
    let (json, csv) = (target(request.json), target(request.csv));
    let mesh = read_mesh(request.scan).map_err(|e| e.to_string())?;
    let template = match request.template {
        Some(path) => Template::load(path).map_err(|e| e.to_string())?,
        None => Template::builtin(),
    };
    let options = EstimateOptions {
        markers: request.markers.to_owned(),
        clean: request.clean,
        surface_fit: request.surface_fit,
        ..Default::default()
    };
    let found = estimate(&mesh, &template, &options, &mut |stage| {
        eprintln!("fidmark: {stage}...")
    })
    .map_err(|e| format!("{}: {e}", request.scan.display()))?;
    let csv_text = csv.as_ref().map(|_| csv_rows(&found));
    let json_text = json.as_ref().map(|_| {
        let named = csv.as_deref().zip(csv_text.as_deref());
        json_naming_its_csv(&found, named)
    });
    write_outputs(
        [(json.as_deref(), json_text), (csv.as_deref(), csv_text)],
        request.scan,
    )?;
    // The markers are also read on the terminal; when the JSON or CSV goes to standard
    // output, this reading goes to standard error, out of a pipe's way.
    let report = human_report(&request.scan.display().to_string(), &found);
    if named.iter().any(|(_, path)| outputs::is_stdout(path)) {
        eprint!("{report}");
    } else {
        print!("{report}");
    }
    for warning in &found.warnings {
        eprintln!("fidmark: warning: {}: {warning}", request.scan.display());
    }
    Ok(())
}

/// The estimate's JSON; with a CSV written beside it, the CSV's name and SHA-256 digest, so
/// a reader can tell the pair is of one run (a run killed between their renames leaves a new
/// CSV beside the old JSON, and the digest then disagrees).
fn json_naming_its_csv(found: &Estimate, csv: Option<(&Path, &str)>) -> String {
    #[derive(Serialize)]
    struct WithCsv {
        #[serde(flatten)]
        report: Report,
        #[serde(skip_serializing_if = "Option::is_none")]
        csv: Option<CsvFile>,
    }
    #[derive(Serialize)]
    struct CsvFile {
        file: String,
        sha256: String,
    }
    let csv = csv
        .filter(|(path, _)| !outputs::is_stdout(path))
        .map(|(path, text)| CsvFile {
            file: path
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default(),
            sha256: hex(&Sha256::digest(text.as_bytes())),
        });
    let report = found.report();
    serde_json::to_string_pretty(&WithCsv { report, csv })
        .expect("the report holds only plain data")
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// The outputs each to its file, or to standard output for `-`. The files are written
/// together, the CSV renamed into place before the JSON that names it.
fn write_outputs(
    [json, csv]: [(Option<&Path>, Option<String>); 2],
    scan: &Path,
) -> Result<(), String> {
    let mut files: Vec<(&Path, &[u8])> = Vec::new();
    for (path, text) in [&csv, &json] {
        if let (Some(path), Some(text)) = (path, text) {
            if outputs::is_stdout(path) {
                std::io::stdout().write_all(text.as_bytes()).map_err(|e| {
                    format!("{}: cannot write standard output: {e}", scan.display())
                })?;
            } else {
                files.push((path, text.as_bytes()));
            }
        }
    }
    write_together(&files).map_err(|e| e.to_string())
}

/// One row per marker, then per fiducial: `kind,name,x,y,z,face,vertex,confidence,off_scan`
/// (`off_scan` 1 where the scan has no surface for the point).
fn csv_rows(found: &Estimate) -> String {
    let mut out = String::from("kind,name,x,y,z,face,vertex,confidence,off_scan\n");
    let mut rows = |kind: &str, points: &[ScanPoint]| {
        for p in points {
            let [x, y, z] = p.position;
            out += &format!(
                "{kind},{},{x},{y},{z},{},{},{:.4},{}\n",
                p.name,
                p.face,
                p.vertex,
                p.confidence,
                u8::from(p.off_scan)
            );
        }
    };
    rows("marker", &found.markers);
    rows("fiducial", &found.fiducials);
    out
}

fn human_report(name: &str, found: &Estimate) -> String {
    let t = &found.timings_ms;
    let mut out = format!(
        "{name}: {} '{}' markers, confidence {:.2}, scale {} to template metres\n",
        found.markers.len(),
        found.marker_set,
        found.confidence(),
        significant(found.alignment.scan_to_template.scale),
    );
    for p in &found.markers {
        let [x, y, z] = p.position;
        out += &format!(
            "  {:<16} {x:>11.4} {y:>11.4} {z:>11.4}  conf {:.2}\n",
            p.name, p.confidence
        );
    }
    let missing: Vec<&str> = found
        .fiducials
        .iter()
        .filter(|f| f.confidence == 0.0)
        .map(|f| f.name.as_str())
        .collect();
    if !missing.is_empty() {
        out += &format!("fiducials not found: {}\n", missing.join(", "));
    }
    let off_scan = found.off_scan();
    if !off_scan.is_empty() {
        out += &format!(
            "off the scan ({}): {}\n",
            off_scan.len(),
            off_scan.join(", ")
        );
    }
    out += &format!(
        "time: {:.0} ms (cleanup {:.0}, align {:.0}, curvature {:.0}, fiducials {:.0}, markers {:.0})\n",
        t.total, t.cleanup, t.align, t.curvature, t.fiducials, t.markers
    );
    out
}
