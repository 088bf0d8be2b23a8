//! `fidmark.align(scan, template, ...)`: the canonical-pose stage, its transforms as numpy
//! arrays.

use std::sync::Arc;

use fidmark_core::Mesh;
use fidmark_core::align::{
    self as core_align, AlignError as CoreAlignError, AlignParams, AlignTarget, Overlap,
};
use glam::{DMat4, Vec3};
use numpy::PyArray2;
use pyo3::create_exception;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::{FidmarkError, PyMesh, arrays};

create_exception!(
    fidmark,
    AlignError,
    FidmarkError,
    "A scan could not be aligned to the template."
);

fn align_error(error: CoreAlignError) -> PyErr {
    match error {
        CoreAlignError::BadParameter { .. } => PyValueError::new_err(error.to_string()),
        _ => AlignError::new_err(error.to_string()),
    }
}

/// What `scan` and `template` may be: a Mesh (shared, not copied) or an (N, 3) array.
enum Shape {
    Mesh(Arc<Mesh>),
    Points(Vec<Vec3>),
}

impl Shape {
    fn from_python(py: Python<'_>, obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Self> {
        if let Ok(mesh) = obj.cast::<PyMesh>() {
            return Ok(Self::Mesh(Arc::clone(&mesh.get().inner)));
        }
        let rows = arrays::points::<3>(py, obj, name)?;
        Ok(Self::Points(rows.into_iter().map(Vec3::from).collect()))
    }

    fn points(&self) -> &[Vec3] {
        match self {
            Self::Mesh(mesh) => mesh.positions(),
            Self::Points(points) => points,
        }
    }

    /// A template Mesh is paired on its surface, bare points on themselves.
    fn target(&self, region: Option<&[u32]>) -> Result<AlignTarget, CoreAlignError> {
        match self {
            Self::Mesh(mesh) => AlignTarget::from_mesh(mesh, region),
            Self::Points(points) => AlignTarget::new(points, region),
        }
    }
}

/// Template vertex indices (any shape, flattened), checked like every other index array,
/// so floats are refused rather than truncated.
fn region_indices(py: Python<'_>, obj: &Bound<'_, PyAny>) -> PyResult<Vec<u32>> {
    let flat = py.import("numpy")?.call_method1("ravel", (obj,))?;
    let values = arrays::index_list(py, &flat, "region")
        .map_err(|e| AlignError::new_err(e.value(py).to_string()))?;
    values
        .iter()
        .enumerate()
        .map(|(i, &v)| {
            u32::try_from(v).map_err(|_| {
                AlignError::new_err(format!("region entry {i} is {v}, not a vertex index"))
            })
        })
        .collect()
}

fn matrix<'py>(py: Python<'py>, m: DMat4) -> PyResult<Bound<'py, PyArray2<f64>>> {
    arrays::rows(py, &m.transpose().to_cols_array(), 4)
}

/// Finds the similarity that brings `scan` (a Mesh or (N, 3) points, any units and pose)
/// onto `template` (a Mesh or points).
///
/// `region`: template vertex indices of its face region (sets the pre-scale and the coverage
/// test; default: all of it). `overlap`: a fixed fraction of scan points to keep in each Trimmed
/// ICP step instead of the automatic choice. Returns a dict: `success`, `confidence`,
/// `problems`, `rotation` (quaternion x, y, z, w), `scale`, `translation`, the (4, 4) float64
/// matrices `scan_to_template` and `template_to_scan`, `rms`, `relative_rms`, `overlap`,
/// `coverage`, `distinctness`, `iterations`, `seeds`. A shape that is not a face is not an
/// exception: it comes back with `success` False and the reasons in `problems`.
#[pyfunction]
#[pyo3(signature = (scan, template, *, region=None, overlap=None, icosphere_level=None, seed=None))]
pub fn align<'py>(
    py: Python<'py>,
    scan: &Bound<'py, PyAny>,
    template: &Bound<'py, PyAny>,
    region: Option<&Bound<'py, PyAny>>,
    overlap: Option<f64>,
    icosphere_level: Option<u32>,
    seed: Option<u64>,
) -> PyResult<Bound<'py, PyDict>> {
    let scan = Shape::from_python(py, scan, "scan")?;
    let template = Shape::from_python(py, template, "template")?;
    let region = region.map(|r| region_indices(py, r)).transpose()?;
    let mut params = AlignParams::default();
    if let Some(fraction) = overlap {
        params.overlap = Overlap::Fixed(fraction);
    }
    if let Some(level) = icosphere_level {
        params.icosphere_level = level;
        params.max_icosphere_level = params.max_icosphere_level.max(level);
    }
    if let Some(seed) = seed {
        params.seed = seed;
    }
    let found = crate::guard::detach(py, move || {
        core_align::align(scan.points(), &template.target(region.as_deref())?, &params)
    })?
    .map_err(align_error)?;

    let result = pythonize::pythonize(py, &found.report())?.cast_into::<PyDict>()?;
    result.set_item(
        "scan_to_template",
        matrix(py, found.scan_to_template.to_matrix())?,
    )?;
    result.set_item(
        "template_to_scan",
        matrix(py, found.template_to_scan.to_matrix())?,
    )?;
    Ok(result)
}

/// Adds `align` and `AlignError` to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("AlignError", m.py().get_type::<AlignError>())?;
    m.add_function(wrap_pyfunction!(align, m)?)?;
    Ok(())
}
