//! The template file: pretty JSON for everything a person reads or edits (names,
//! descriptions, fiducials, markers), the mesh as base64 little-endian arrays inside the same
//! file, so a template is one self-contained file that diffs sensibly where it matters.

use std::path::Path;

use base64::Engine;
use base64::engine::general_purpose::STANDARD as BASE64;
use glam::Vec3;
use serde::{Deserialize, Serialize};

use super::validate::{self, TemplateError};
use super::{Marker, MarkerSet, Provenance, SurfacePoint, Template};
use crate::io::write_atomically;
use crate::mesh::Mesh;

pub(super) const FORMAT: &str = "fidmark-template";
pub(super) const VERSION: u32 = 1;
/// The default template is about 1 MB; anything this large is not a template.
pub(super) const MAX_FILE_BYTES: u64 = 64 << 20;

/// Read first, on its own, so that a file from a newer fidmark is refused by its version
/// rather than by whichever new field the strict parse trips over.
#[derive(Deserialize)]
struct Header {
    format: Option<String>,
    version: Option<u32>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct TemplateFile {
    format: String,
    version: u32,
    name: String,
    #[serde(default)]
    description: String,
    units: String,
    coordinates: String,
    provenance: ProvenanceFile,
    fiducials: Vec<PointFile>,
    marker_sets: Vec<MarkerSetFile>,
    mesh: MeshFile,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ProvenanceFile {
    source: String,
    license: String,
    #[serde(default)]
    tool: String,
    #[serde(default)]
    notes: String,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct PointFile {
    name: String,
    #[serde(default)]
    description: String,
    face: u32,
    barycentric: [f32; 3],
    position: [f32; 3],
    #[serde(default, skip_serializing_if = "Option::is_none")]
    fiducials: Option<Vec<String>>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct MarkerSetFile {
    name: String,
    #[serde(default)]
    description: String,
    #[serde(default)]
    min_spacing: f32,
    markers: Vec<PointFile>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct MeshFile {
    vertex_count: usize,
    triangle_count: usize,
    /// float32 x, y, z per vertex, little-endian, base64.
    positions: String,
    /// uint32 a, b, c per triangle, little-endian, base64.
    triangles: String,
}

pub(super) const UNITS: &str = "m";
pub(super) const COORDINATES: &str = "Z up, face toward -Y, X toward the actor's left";

pub(super) fn read(path: &Path) -> Result<Template, TemplateError> {
    let io_error = |source| TemplateError::Io {
        path: path.into(),
        source,
    };
    let size = std::fs::metadata(path).map_err(io_error)?.len();
    if size > MAX_FILE_BYTES {
        return Err(TemplateError::TooLarge {
            bytes: size,
            limit: MAX_FILE_BYTES,
        });
    }
    let text = std::fs::read_to_string(path).map_err(io_error)?;
    parse(&text)
}

pub(super) fn parse(text: &str) -> Result<Template, TemplateError> {
    if text.len() as u64 > MAX_FILE_BYTES {
        return Err(TemplateError::TooLarge {
            bytes: text.len() as u64,
            limit: MAX_FILE_BYTES,
        });
    }
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let header: Header =
        serde_json::from_str(text).map_err(|e| TemplateError::Json(e.to_string()))?;
    if header.format.as_deref() != Some(FORMAT) {
        return Err(TemplateError::NotATemplate);
    }
    match header.version {
        Some(VERSION) => {}
        Some(version) => {
            return Err(TemplateError::UnknownVersion {
                version,
                known: VERSION,
            });
        }
        None => return Err(TemplateError::Json("missing field `version`".into())),
    }
    let file: TemplateFile =
        serde_json::from_str(text).map_err(|e| TemplateError::Json(e.to_string()))?;
    from_file(file)
}

fn from_file(file: TemplateFile) -> Result<Template, TemplateError> {
    validate::conventions(&file.units, &file.coordinates)?;
    let mesh = decode_mesh(&file.mesh)?;
    let fiducials: Vec<SurfacePoint> = file.fiducials.into_iter().map(|p| point(p).0).collect();
    let marker_sets = file
        .marker_sets
        .into_iter()
        .map(|set| MarkerSet {
            name: set.name,
            description: set.description,
            min_spacing: set.min_spacing,
            markers: set
                .markers
                .into_iter()
                .map(|p| {
                    let (point, fiducials) = point(p);
                    Marker {
                        point,
                        fiducials: fiducials.unwrap_or_default(),
                    }
                })
                .collect(),
        })
        .collect();
    let template = Template {
        name: file.name,
        description: file.description,
        provenance: Provenance {
            source: file.provenance.source,
            license: file.provenance.license,
            tool: file.provenance.tool,
            notes: file.provenance.notes,
        },
        mesh,
        fiducials,
        marker_sets,
    };
    validate::template(&template)?;
    Ok(template)
}

fn point(p: PointFile) -> (SurfacePoint, Option<Vec<String>>) {
    let point = SurfacePoint {
        name: p.name,
        description: p.description,
        face: p.face,
        barycentric: p.barycentric,
        position: Vec3::from(p.position),
    };
    (point, p.fiducials)
}

fn decode_mesh(mesh: &MeshFile) -> Result<Mesh, TemplateError> {
    let positions: Vec<f32> = decode_array(
        &mesh.positions,
        "positions",
        mesh.vertex_count.checked_mul(3),
    )?;
    let triangles: Vec<u32> = decode_array(
        &mesh.triangles,
        "triangles",
        mesh.triangle_count.checked_mul(3),
    )?;
    let positions = positions.chunks_exact(3).map(Vec3::from_slice).collect();
    let triangles: Vec<[u32; 3]> = triangles
        .chunks_exact(3)
        .map(|t| [t[0], t[1], t[2]])
        .collect();
    Mesh::from_triangles(positions, &triangles).map_err(TemplateError::Mesh)
}

/// A base64 little-endian array of exactly `expected` 4-byte values (`None`: a count too
/// large to hold).
fn decode_array<T: bytemuck::Pod>(
    text: &str,
    what: &'static str,
    expected: Option<usize>,
) -> Result<Vec<T>, TemplateError> {
    // Checked before decoding, so a hostile count cannot make us allocate.
    let expected_bytes = expected
        .and_then(|n| n.checked_mul(4))
        .filter(|&b| b as u64 <= MAX_FILE_BYTES);
    let decoded_len = text.len() / 4 * 3;
    let Some(expected_bytes) = expected_bytes.filter(|&b| decoded_len.abs_diff(b) <= 2) else {
        return Err(TemplateError::MeshData {
            what,
            message: "its count does not match the data it holds".into(),
        });
    };
    let bytes = BASE64.decode(text).map_err(|e| TemplateError::MeshData {
        what,
        message: format!("not valid base64: {e}"),
    })?;
    if bytes.len() != expected_bytes {
        return Err(TemplateError::MeshData {
            what,
            message: format!("holds {} bytes, {expected_bytes} expected", bytes.len()),
        });
    }
    // Little-endian on disk; `from_le_bytes` per value keeps this right on any machine.
    Ok(bytes
        .chunks_exact(4)
        .map(|c| bytemuck::cast(u32::from_le_bytes([c[0], c[1], c[2], c[3]])))
        .collect())
}

fn encode_array<T: bytemuck::Pod>(values: &[T]) -> String {
    let bytes: Vec<u8> = values
        .iter()
        .flat_map(|&v| bytemuck::cast::<T, u32>(v).to_le_bytes())
        .collect();
    BASE64.encode(bytes)
}

fn point_file(point: &SurfacePoint, fiducials: Option<&[String]>) -> PointFile {
    PointFile {
        name: point.name.clone(),
        description: point.description.clone(),
        face: point.face,
        barycentric: point.barycentric,
        position: point.position.to_array(),
        fiducials: fiducials.map(<[String]>::to_vec),
    }
}

fn to_file(template: &Template) -> TemplateFile {
    let mesh = &template.mesh;
    TemplateFile {
        format: FORMAT.into(),
        version: VERSION,
        name: template.name.clone(),
        description: template.description.clone(),
        units: UNITS.into(),
        coordinates: COORDINATES.into(),
        provenance: ProvenanceFile {
            source: template.provenance.source.clone(),
            license: template.provenance.license.clone(),
            tool: template.provenance.tool.clone(),
            notes: template.provenance.notes.clone(),
        },
        fiducials: template
            .fiducials
            .iter()
            .map(|f| point_file(f, None))
            .collect(),
        marker_sets: template
            .marker_sets
            .iter()
            .map(|set| MarkerSetFile {
                name: set.name.clone(),
                description: set.description.clone(),
                min_spacing: set.min_spacing,
                markers: set
                    .markers
                    .iter()
                    .map(|m| point_file(&m.point, Some(&m.fiducials)))
                    .collect(),
            })
            .collect(),
        mesh: MeshFile {
            vertex_count: mesh.vertex_count(),
            triangle_count: mesh.triangle_count(),
            positions: encode_array(bytemuck::cast_slice::<Vec3, f32>(mesh.positions())),
            triangles: encode_array(mesh.triangles().as_flattened()),
        },
    }
}

pub(super) fn render(template: &Template) -> String {
    let mut text = serde_json::to_string_pretty(&to_file(template)).expect("template serialises");
    text.push('\n');
    text
}

pub(super) fn write(template: &Template, path: &Path) -> Result<(), TemplateError> {
    let text = render(template);
    write_atomically(path, |out| std::io::Write::write_all(out, text.as_bytes()))
        .map_err(TemplateError::Write)
}
