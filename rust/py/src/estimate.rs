//! `fidmark.estimate(scan, ...)`: the whole pipeline, its markers and fiducials as numpy
//! arrays (`fidmark.Points`), the rest as plain dicts.

use std::path::PathBuf;
use std::sync::Arc;

use fidmark_core::Mesh;
use fidmark_core::estimate::{
    self as core_estimate, Estimate, EstimateError as CoreEstimateError, EstimateOptions, ScanPoint,
};
use fidmark_core::template::Template;
use numpy::{PyArray1, PyArray2};
use pyo3::create_exception;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;

use crate::template::{PyTemplate, template_error};
use crate::{FidmarkError, OutOfMemoryError, PyMesh, arrays, mesh_error};
use fidmark_core::cleanup::CleanupError as CoreCleanupError;

create_exception!(
    fidmark,
    EstimateError,
    FidmarkError,
    "Markers could not be estimated on this scan (for instance: it does not look like a face)."
);

fn estimate_error(error: CoreEstimateError) -> PyErr {
    match error {
        CoreEstimateError::UnknownMarkerSet { .. } => PyValueError::new_err(error.to_string()),
        CoreEstimateError::OutOfMemory(_)
        | CoreEstimateError::Cleanup(CoreCleanupError::OutOfMemory(_)) => {
            OutOfMemoryError::new_err(error.to_string())
        }
        _ => EstimateError::new_err(error.to_string()),
    }
}

/// Named points on the scan (markers or fiducials), as parallel arrays.
///
/// `names` (list of str); `positions` (n, 3) float32 in the scan's coordinates; `faces` (n,)
/// int32 input polygon, -1 on a hole-fill patch; `face_vertices` (n, 3) int32 input vertices
/// of the triangle the point is on (-1 for vertices the cleanup added); `barycentric` (n, 3)
/// float32 weights of those; `vertices` (n,) int32 nearest input vertex; `confidence` (n,)
/// float32 in 0..1.
#[pyclass(module = "fidmark", name = "Points", frozen)]
pub struct PyPoints {
    points: Vec<ScanPoint>,
}

fn narrow(value: i64) -> i32 {
    i32::try_from(value).unwrap_or(-1)
}

#[pymethods]
impl PyPoints {
    #[getter]
    fn names(&self) -> Vec<String> {
        self.points.iter().map(|p| p.name.clone()).collect()
    }

    #[getter]
    fn positions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let flat: Vec<f32> = self.points.iter().flat_map(|p| p.position).collect();
        arrays::rows(py, &flat, 3)
    }

    #[getter]
    fn faces<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i32>> {
        PyArray1::from_vec(py, self.points.iter().map(|p| narrow(p.face)).collect())
    }

    #[getter]
    fn face_vertices<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<i32>>> {
        let flat: Vec<i32> = self
            .points
            .iter()
            .flat_map(|p| p.face_vertices.map(narrow))
            .collect();
        arrays::rows(py, &flat, 3)
    }

    #[getter]
    fn barycentric<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let flat: Vec<f32> = self.points.iter().flat_map(|p| p.barycentric).collect();
        arrays::rows(py, &flat, 3)
    }

    #[getter]
    fn vertices<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i32>> {
        PyArray1::from_vec(py, self.points.iter().map(|p| narrow(p.vertex)).collect())
    }

    #[getter]
    fn confidence<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        PyArray1::from_vec(py, self.points.iter().map(|p| p.confidence).collect())
    }

    /// One dict per point, as in the JSON.
    fn to_list<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        Ok(pythonize::pythonize(py, &self.points)?)
    }

    fn __len__(&self) -> usize {
        self.points.len()
    }

    fn __repr__(&self) -> String {
        let names: Vec<&str> = self
            .points
            .iter()
            .take(4)
            .map(|p| p.name.as_str())
            .collect();
        let more = if self.points.len() > 4 { ", ..." } else { "" };
        format!(
            "fidmark.Points({} points: {}{more})",
            self.points.len(),
            names.join(", ")
        )
    }
}

/// The result of `fidmark.estimate`.
///
/// `markers`, `fiducials`: `fidmark.Points`; `marker_set`: its name; `transform`: dict (the
/// alignment: rotation, scale, 4x4 `scan_to_template` / `template_to_scan`, confidence...);
/// `cleanup`: dict report or None; `timings_ms`: dict per stage; `clean_mesh`: the cleaned
/// scan (`fidmark.Mesh`, scan coordinates); `to_json()`: the CLI's JSON.
#[pyclass(module = "fidmark", name = "Estimate", frozen)]
pub struct PyEstimate {
    inner: Arc<Estimate>,
}

#[pymethods]
impl PyEstimate {
    #[getter]
    fn markers(&self) -> PyPoints {
        PyPoints {
            points: self.inner.markers.clone(),
        }
    }

    #[getter]
    fn fiducials(&self) -> PyPoints {
        PyPoints {
            points: self.inner.fiducials.clone(),
        }
    }

    #[getter]
    fn marker_set(&self) -> &str {
        &self.inner.marker_set
    }

    #[getter]
    fn transform<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        Ok(pythonize::pythonize(py, &self.inner.alignment.report())?)
    }

    /// The self-checks of the fiducials found: counts, the turn, scale and misfit of their
    /// similarity onto the template's, their asymmetry, `confidence` and `problems`.
    #[getter]
    fn checks<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        Ok(pythonize::pythonize(py, &self.inner.checks)?)
    }

    /// 0..1: the alignment's confidence and the checks', the weaker.
    #[getter]
    fn confidence(&self) -> f64 {
        self.inner.confidence()
    }

    /// Names of the markers that fell off the scan: it has no surface where they belong (a
    /// crop, a hole); they sit where the scan ends, with a low confidence.
    #[getter]
    fn off_scan(&self) -> Vec<String> {
        self.inner.off_scan()
    }

    /// What to know though the markers were placed: another piece of the scan that could be
    /// a second face, with its size. Empty when there is nothing to say.
    #[getter]
    fn warnings(&self) -> Vec<String> {
        self.inner.warnings.clone()
    }

    #[getter]
    fn cleanup<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        Ok(pythonize::pythonize(py, &self.inner.cleanup)?)
    }

    #[getter]
    fn timings_ms<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        Ok(pythonize::pythonize(py, &self.inner.timings_ms)?)
    }

    #[getter]
    fn clean_mesh(&self) -> PyMesh {
        PyMesh {
            inner: Arc::new(self.inner.cleaned.mesh.clone()),
        }
    }

    fn to_json(&self) -> String {
        self.inner.to_json()
    }

    fn __repr__(&self) -> String {
        format!(
            "fidmark.Estimate({} '{}' markers, {} off the scan, confidence {:.2})",
            self.inner.markers.len(),
            self.inner.marker_set,
            self.inner.off_scan().len(),
            self.inner.confidence()
        )
    }
}

/// The scan: a Mesh, or positions with faces.
fn scan_mesh(
    py: Python<'_>,
    scan: &Bound<'_, PyAny>,
    faces: Option<&Bound<'_, PyAny>>,
) -> PyResult<Arc<Mesh>> {
    if let Ok(mesh) = scan.cast::<PyMesh>() {
        if faces.is_some() {
            return Err(PyTypeError::new_err(
                "faces must not be given with a fidmark.Mesh",
            ));
        }
        return Ok(Arc::clone(&mesh.get().inner));
    }
    let Some(faces) = faces else {
        return Err(PyTypeError::new_err(
            "estimate needs a fidmark.Mesh, or positions and faces",
        ));
    };
    let positions: Vec<glam::Vec3> = arrays::points::<3>(py, scan, "positions")?
        .into_iter()
        .map(glam::Vec3::from)
        .collect();
    let polygons = arrays::polygons(py, Some(faces), None, None, None)?;
    let polygons = fidmark_core::Polygons::from_signed(
        &polygons.loop_start,
        &polygons.loop_total,
        &polygons.corner_vert,
        positions.len(),
    )
    .map_err(mesh_error)?;
    Ok(Arc::new(
        Mesh::from_polygons(positions, polygons, None).map_err(mesh_error)?,
    ))
}

/// The template: None (built-in), a fidmark.Template, or a path to a template file.
fn template_of(py: Python<'_>, template: Option<&Bound<'_, PyAny>>) -> PyResult<Arc<Template>> {
    let Some(template) = template.filter(|t| !t.is_none()) else {
        return Ok(Arc::new(Template::builtin()));
    };
    if let Ok(t) = template.cast::<PyTemplate>() {
        return Ok(Arc::clone(&t.get().inner));
    }
    let path: PathBuf = template
        .extract()
        .map_err(|_| PyTypeError::new_err("template must be None, a fidmark.Template or a path"))?;
    let loaded =
        crate::guard::detach(py, move || Template::load(&path))?.map_err(template_error)?;
    Ok(Arc::new(loaded))
}

/// Estimates marker positions on a face scan: cleanup, alignment to the template, fiducials,
/// marker transfer.
///
/// `scan`: a `fidmark.Mesh`, or (N, 3) positions with `faces` ((M, k) integer array).
/// `template`: None (the built-in one), a `fidmark.Template` or a template file path.
/// `markers`: the template's marker set ("mocap", "ibug68", or one an artist saved).
/// `clean`: run the cleanup first (keep True for raw scans).
/// `surface_fit`: fit the warped template to the scan's surface between the fiducials (keep
/// True; False places markers by the fiducials' warp alone, as the paper does).
/// `progress`: optional callable(stage: str, fraction: float), called as each stage starts.
/// Raises `EstimateError` when the scan does not look like a face or cannot be aligned.
#[pyfunction]
#[pyo3(signature = (scan, faces=None, *, template=None, markers="mocap", clean=true, surface_fit=true, progress=None))]
// Each argument is one of the Python signature's keywords.
#[allow(clippy::too_many_arguments)]
pub fn estimate(
    py: Python<'_>,
    scan: &Bound<'_, PyAny>,
    faces: Option<&Bound<'_, PyAny>>,
    template: Option<&Bound<'_, PyAny>>,
    markers: &str,
    clean: bool,
    surface_fit: bool,
    progress: Option<Py<PyAny>>,
) -> PyResult<PyEstimate> {
    let mesh = scan_mesh(py, scan, faces)?;
    let template = template_of(py, template)?;
    let options = EstimateOptions {
        markers: markers.to_owned(),
        clean,
        surface_fit,
        ..Default::default()
    };
    let mut callback_error: Option<PyErr> = None;
    let result = crate::guard::detach(py, || {
        let mut report = |stage: &str| {
            let (Some(callback), None) = (&progress, &callback_error) else {
                return;
            };
            let fraction =
                STAGES.iter().position(|s| *s == stage).unwrap_or(0) as f64 / STAGES.len() as f64;
            if let Err(e) = Python::attach(|py| callback.call1(py, (stage, fraction)).map(drop)) {
                callback_error = Some(e);
            }
        };
        core_estimate::estimate(&mesh, &template, &options, &mut report)
    })?;
    if let Some(error) = callback_error {
        return Err(error);
    }
    Ok(PyEstimate {
        inner: Arc::new(result.map_err(estimate_error)?),
    })
}

/// The stages in the order `progress` hears of them.
const STAGES: [&str; 5] = ["cleanup", "align", "curvature", "fiducials", "markers"];

/// Adds `estimate`, `Estimate`, `Points` and `EstimateError` to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("EstimateError", m.py().get_type::<EstimateError>())?;
    m.add_class::<PyPoints>()?;
    m.add_class::<PyEstimate>()?;
    m.add_function(wrap_pyfunction!(estimate, m)?)?;
    Ok(())
}
