//! Checks a template before anything uses it: every surface point on a real triangle with
//! sane weights and a position that matches them, names unique, references resolved.

use std::collections::HashSet;
use std::path::PathBuf;

use thiserror::Error;

use super::file::{COORDINATES, UNITS};
use super::{SurfacePoint, Template};
use crate::error::{FileError, MeshError};
use crate::info::bounding_box;

/// Barycentric weights may stray this far outside [0, 1] and from summing to one (f32 noise
/// from an editor snapping a point onto an edge).
const BARYCENTRIC_SLACK: f32 = 1e-3;
/// A stored position may differ from the one its face and weights give by this share of the
/// mesh's bounding-box diagonal.
const POSITION_SLACK: f32 = 1e-4;

#[derive(Debug, Error)]
pub enum TemplateError {
    #[error("cannot read template {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },

    #[error("{0}")]
    Write(FileError),

    #[error("the template file is {bytes} bytes, more than the {limit} bytes a template can be")]
    TooLarge { bytes: u64, limit: u64 },

    #[error("not valid template JSON: {0}")]
    Json(String),

    #[error("this is not a fidmark template (its \"format\" is not \"fidmark-template\")")]
    NotATemplate,

    #[error(
        "template version {version} is not known to this fidmark (it reads version {known}); \
         update fidmark or re-save the template with the version that made it"
    )]
    UnknownVersion { version: u32, known: u32 },

    #[error("template units must be \"{expected}\", found \"{found}\"")]
    Units {
        found: String,
        expected: &'static str,
    },

    #[error("template coordinates must be \"{expected}\", found \"{found}\"")]
    Coordinates {
        found: String,
        expected: &'static str,
    },

    #[error("template mesh {what}: {message}")]
    MeshData { what: &'static str, message: String },

    #[error("template mesh: {0}")]
    Mesh(MeshError),

    #[error("{what} \"{name}\": {message}")]
    Point {
        what: String,
        name: String,
        message: String,
    },

    #[error("{what} \"{name}\" appears more than once")]
    DuplicateName { what: String, name: String },

    #[error(
        "marker \"{marker}\" of set \"{set}\" refers to fiducial \"{fiducial}\", which the template does not have"
    )]
    UnknownFiducial {
        set: String,
        marker: String,
        fiducial: String,
    },
}

pub(super) fn conventions(units: &str, coordinates: &str) -> Result<(), TemplateError> {
    if units != UNITS {
        return Err(TemplateError::Units {
            found: units.into(),
            expected: UNITS,
        });
    }
    if coordinates != COORDINATES {
        return Err(TemplateError::Coordinates {
            found: coordinates.into(),
            expected: COORDINATES,
        });
    }
    Ok(())
}

pub(super) fn template(template: &Template) -> Result<(), TemplateError> {
    let diagonal = bounding_diagonal(template);
    unique_names(
        "fiducial",
        template.fiducials.iter().map(|f| f.name.as_str()),
    )?;
    for fiducial in &template.fiducials {
        surface_point(template, "fiducial", fiducial, diagonal)?;
    }
    unique_names(
        "marker set",
        template.marker_sets.iter().map(|s| s.name.as_str()),
    )?;
    for set in &template.marker_sets {
        let what = format!("marker of set \"{}\"", set.name);
        unique_names(&what, set.markers.iter().map(|m| m.point.name.as_str()))?;
        if !(set.min_spacing.is_finite() && set.min_spacing >= 0.0) {
            return Err(TemplateError::Point {
                what: "marker set".into(),
                name: set.name.clone(),
                message: format!(
                    "min_spacing must be a distance >= 0, found {}",
                    set.min_spacing
                ),
            });
        }
        for marker in &set.markers {
            surface_point(template, &what, &marker.point, diagonal)?;
            if let Some(missing) = marker
                .fiducials
                .iter()
                .find(|f| template.fiducial(f).is_none())
            {
                return Err(TemplateError::UnknownFiducial {
                    set: set.name.clone(),
                    marker: marker.point.name.clone(),
                    fiducial: missing.clone(),
                });
            }
        }
    }
    Ok(())
}

fn bounding_diagonal(template: &Template) -> f32 {
    let (lo, hi) = bounding_box(template.mesh.positions());
    lo.distance(hi)
}

fn unique_names<'a>(what: &str, names: impl Iterator<Item = &'a str>) -> Result<(), TemplateError> {
    let mut seen = HashSet::new();
    for name in names {
        if name.is_empty() {
            return Err(TemplateError::Point {
                what: what.into(),
                name: String::new(),
                message: "has an empty name".into(),
            });
        }
        if !seen.insert(name) {
            return Err(TemplateError::DuplicateName {
                what: what.into(),
                name: name.into(),
            });
        }
    }
    Ok(())
}

fn surface_point(
    template: &Template,
    what: &str,
    point: &SurfacePoint,
    diagonal: f32,
) -> Result<(), TemplateError> {
    let fail = |message: String| TemplateError::Point {
        what: what.into(),
        name: point.name.clone(),
        message,
    };
    let triangles = template.mesh.triangle_count();
    if point.face as usize >= triangles {
        return Err(fail(format!(
            "face {} does not exist; the mesh has {triangles} triangles",
            point.face
        )));
    }
    let b = point.barycentric;
    let sum: f32 = b.iter().sum();
    let in_range = b
        .iter()
        .all(|w| w.is_finite() && (-BARYCENTRIC_SLACK..=1.0 + BARYCENTRIC_SLACK).contains(w));
    if !in_range || (sum - 1.0).abs() > BARYCENTRIC_SLACK {
        return Err(fail(format!(
            "barycentric weights {b:?} must each lie in [0, 1] and sum to 1"
        )));
    }
    if !point.position.is_finite() {
        return Err(fail(format!("position {} is not finite", point.position)));
    }
    let expected = template.surface_position(point.face, b);
    let off = expected.distance(point.position);
    if off > POSITION_SLACK * diagonal {
        return Err(fail(format!(
            "position {} is {off:.6} m from the surface point its face and weights give ({expected})",
            point.position
        )));
    }
    Ok(())
}
