//! `fidmark.clean(mesh, **options)`: the cleanup stage, its maps as numpy arrays.

use std::sync::Arc;

use fidmark_core::cleanup::{self, CleanupError as CoreCleanupError, CleanupOptions};
use glam::Vec3;
use numpy::PyArray2;
use pyo3::create_exception;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::{FidmarkError, OutOfMemoryError, PyMesh, arrays};

create_exception!(
    fidmark,
    CleanupError,
    FidmarkError,
    "A scan could not be cleaned."
);

fn cleanup_error(error: CoreCleanupError) -> PyErr {
    match error {
        CoreCleanupError::InvalidOption { .. } => PyValueError::new_err(error.to_string()),
        CoreCleanupError::OutOfMemory(_) => OutOfMemoryError::new_err(error.to_string()),
        _ => CleanupError::new_err(error.to_string()),
    }
}

/// Cleans a raw scan: unreferenced vertices, vertices at one position (welded), duplicate
/// and degenerate triangles, triangles wound against their neighbours (turned to agree),
/// small components, non-manifold edges and vertices, narrow border strips, spikes near the
/// border, and holes (all but the outer border, filled and faired).
///
/// Keyword options override `CleanupOptions` defaults (e.g. `spike_max_angle_degrees=25`,
/// `fill_holes=False`). Returns a dict: `mesh` (the clean Mesh, triangles with UVs),
/// `report` (dict), `normals` (N, 3) float32, and int32 maps: `vertex_map` and
/// `triangle_map` (input -> clean, -1 where removed; a welded vertex maps where the vertex it
/// was welded into does), `vertex_origin` and `triangle_origin` (clean -> input, -1 for
/// hole-fill vertices and triangles).
#[pyfunction]
#[pyo3(signature = (mesh, **options))]
pub fn clean<'py>(
    py: Python<'py>,
    mesh: &Bound<'py, PyMesh>,
    options: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let options: CleanupOptions = match options {
        Some(options) => pythonize::depythonize(options.as_any())
            .map_err(|e| PyValueError::new_err(format!("invalid cleanup option: {e}")))?,
        None => CleanupOptions::default(),
    };
    let input = Arc::clone(&mesh.get().inner);
    let cleaned = crate::guard::detach(py, move || cleanup::clean(&input, &options))?
        .map_err(cleanup_error)?;

    let result = PyDict::new(py);
    let normals: Bound<'py, PyArray2<f32>> =
        arrays::rows(py, bytemuck::cast_slice::<Vec3, f32>(&cleaned.normals), 3)?;
    result.set_item("report", pythonize::pythonize(py, &cleaned.report)?)?;
    result.set_item("normals", normals)?;
    result.set_item("vertex_map", arrays::indices(py, &cleaned.vertex_map))?;
    result.set_item("triangle_map", arrays::indices(py, &cleaned.triangle_map))?;
    result.set_item("vertex_origin", arrays::indices(py, &cleaned.vertex_origin))?;
    result.set_item(
        "triangle_origin",
        arrays::indices(py, &cleaned.triangle_origin),
    )?;
    result.set_item(
        "mesh",
        PyMesh {
            inner: Arc::new(cleaned.mesh),
        },
    )?;
    Ok(result)
}

/// Adds `clean` and `CleanupError` to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("CleanupError", m.py().get_type::<CleanupError>())?;
    m.add_function(wrap_pyfunction!(clean, m)?)?;
    Ok(())
}
