//! The `fidmark` command.

mod align;
mod clean;
mod estimate;
mod number;
mod outputs;
mod template;

/// mimalloc instead of the system allocator: see the workspace manifest for why.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use fidmark_core::MeshInfo;
use fidmark_core::io::read_mesh;

#[derive(Parser)]
#[command(
    name = "fidmark",
    version,
    about = "Facial motion-capture markers on 3D face scans"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Clean a raw scan (islands, non-manifold parts, border strips and spikes, holes) and
    /// write the result; prints what each step removed.
    Clean {
        /// The raw scan, .obj or .ply.
        input: PathBuf,
        /// Where to write the clean mesh, .obj or .ply.
        output: PathBuf,
        /// Print the report as JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Find the similarity (rotation, scale, translation) that brings a scan onto a template,
    /// from any pose and in any units; prints it with its confidence. Exits non-zero when the
    /// alignment failed (not a face, too little of one, or ambiguous).
    Align {
        /// The scan, .obj or .ply.
        scan: PathBuf,
        /// The template: a template file (.json, with its face region) or a mesh (.obj, .ply).
        #[arg(long)]
        template: PathBuf,
        /// The template's face region as vertex indices START:END (END excluded); it sets the
        /// pre-scale and the coverage test. Default: a template file's face region, or the
        /// whole mesh.
        #[arg(long)]
        region: Option<String>,
        /// Keep this fraction of the scan's points in each Trimmed ICP step instead of choosing
        /// it automatically.
        #[arg(long)]
        overlap: Option<f64>,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Estimate marker positions on a face scan: cleanup, alignment to the template,
    /// fiducials, marker transfer. Prints the markers (in the scan's coordinates); exits
    /// non-zero with a message when it fails (for instance, when the scan is not a face).
    Estimate {
        /// The scan, .obj or .ply.
        scan: PathBuf,
        /// A template file (.json, as saved from Blender); default: the built-in template.
        #[arg(long)]
        template: Option<PathBuf>,
        /// The template's marker set: mocap, ibug68, or one saved in the template.
        #[arg(long, default_value = "mocap")]
        markers: String,
        /// Write the full result as JSON here.
        #[arg(long, value_name = "OUT.json")]
        json: Option<PathBuf>,
        /// Write the markers and fiducials as CSV here.
        #[arg(long, value_name = "OUT.csv")]
        csv: Option<PathBuf>,
        /// Skip the cleanup (for meshes known to be one clean manifold piece).
        #[arg(long)]
        no_clean: bool,
        /// Place markers by the fiducials' warp alone, without fitting the warped template
        /// to the scan's surface between them (the paper's method).
        #[arg(long)]
        no_surface_fit: bool,
    },
    /// The neutral template: list its fiducials and marker sets.
    Template {
        #[command(subcommand)]
        action: TemplateAction,
    },
    /// Print a mesh's size, components, boundary loops, non-manifold parts and bounding box.
    Info {
        /// An .obj or .ply file.
        scan: PathBuf,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
}

#[derive(Subcommand)]
enum TemplateAction {
    /// List the fiducials and marker sets of a template file (default: the built-in one).
    Show {
        /// A template .json file; without it, the built-in template.
        file: Option<PathBuf>,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Info { scan, json } => info(&scan, json),
        Command::Align {
            scan,
            template,
            region,
            overlap,
            json,
        } => align::run(&scan, &template, region.as_deref(), overlap, json),
        Command::Clean {
            input,
            output,
            json,
        } => clean::run(&input, &output, json),
        Command::Estimate {
            scan,
            template,
            markers,
            json,
            csv,
            no_clean,
            no_surface_fit,
        } => estimate::run(&estimate::Request {
            scan: &scan,
            template: template.as_deref(),
            markers: &markers,
            json: json.as_deref(),
            csv: csv.as_deref(),
            clean: !no_clean,
            surface_fit: !no_surface_fit,
        }),
        Command::Template {
            action: TemplateAction::Show { file, json },
        } => template::show(file.as_deref(), json),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("fidmark: {message}");
            ExitCode::FAILURE
        }
    }
}

fn info(scan: &std::path::Path, json: bool) -> Result<(), String> {
    let mesh = read_mesh(scan).map_err(|e| e.to_string())?;
    let info = MeshInfo::of(&mesh);
    if json {
        let text = serde_json::to_string_pretty(&info).map_err(|e| e.to_string())?;
        println!("{text}");
    } else {
        print!("{}", human_report(&scan.display().to_string(), &info));
    }
    Ok(())
}

fn human_report(name: &str, info: &MeshInfo) -> String {
    let [x0, y0, z0] = info.bbox_min;
    let [x1, y1, z1] = info.bbox_max;
    let rows = [
        ("vertices", grouped(info.vertices)),
        (
            "faces",
            format!(
                "{} ({} triangles)",
                grouped(info.faces),
                grouped(info.triangles)
            ),
        ),
        (
            "UVs",
            if info.has_uvs {
                "per corner".into()
            } else {
                "none".into()
            },
        ),
        (
            "components",
            format!(
                "{} (largest: {} triangles)",
                grouped(info.components),
                grouped(info.largest_component)
            ),
        ),
        ("boundary loops", grouped(info.boundary_loops)),
        ("non-manifold edges", grouped(info.non_manifold_edges)),
        ("non-manifold vertices", grouped(info.non_manifold_vertices)),
        (
            "inconsistently wound edges",
            grouped(info.inconsistently_wound_edges),
        ),
        ("unreferenced vertices", grouped(info.unreferenced_vertices)),
        (
            "bounding box",
            format!("({x0:.4}, {y0:.4}, {z0:.4}) .. ({x1:.4}, {y1:.4}, {z1:.4})"),
        ),
        (
            "size",
            format!("{:.4} x {:.4} x {:.4}", x1 - x0, y1 - y0, z1 - z0),
        ),
        ("mean edge length", format!("{:.4}", info.mean_edge_length)),
    ];
    let width = rows.iter().map(|(label, _)| label.len()).max().unwrap_or(0);
    let mut out = format!("{name}\n");
    for (label, value) in rows {
        out.push_str(&format!("  {label:<width$} {value}\n"));
    }
    out
}

/// 14388 -> "14,388".
fn grouped(n: usize) -> String {
    let digits = n.to_string();
    let mut out = String::new();
    for (i, c) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i) % 3 == 0 {
            out.push(',');
        }
        out.push(c);
    }
    out
}
