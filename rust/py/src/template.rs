//! `fidmark.Template`: the neutral template (mesh, fiducials, marker sets), loaded, checked
//! and saved by Rust.

use std::path::PathBuf;
use std::sync::Arc;

use fidmark_core::template::{Template, TemplateError as CoreTemplateError};
use pyo3::prelude::*;

use crate::guard::{self, guarded};
use crate::{FidmarkError, PyMesh};

pyo3::create_exception!(
    fidmark,
    TemplateError,
    FidmarkError,
    "A template file is missing, damaged or not understood."
);

pub(crate) fn template_error(error: CoreTemplateError) -> PyErr {
    TemplateError::new_err(error.to_string())
}

/// The neutral template: a head mesh in template space (metres, Z up, face toward -Y) with
/// fiducials and marker sets as points on its surface. `Template.builtin()` is the default.
#[pyclass(module = "fidmark", name = "Template", frozen)]
pub struct PyTemplate {
    pub(crate) inner: Arc<Template>,
}

#[pymethods]
impl PyTemplate {
    /// The template shipped with fidmark.
    #[staticmethod]
    fn builtin() -> PyResult<Self> {
        Ok(Self {
            inner: Arc::new(guarded(Template::builtin)?),
        })
    }

    /// Reads and checks a template file.
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        let template = guard::detach(py, move || Template::load(&path))?.map_err(template_error)?;
        Ok(Self {
            inner: Arc::new(template),
        })
    }

    /// Parses and checks template JSON.
    #[staticmethod]
    fn from_json(py: Python<'_>, text: String) -> PyResult<Self> {
        let template =
            guard::detach(py, move || Template::from_json(&text))?.map_err(template_error)?;
        Ok(Self {
            inner: Arc::new(template),
        })
    }

    /// The canonical JSON text of the template.
    fn to_json(&self) -> PyResult<String> {
        guarded(|| self.inner.to_json())
    }

    /// Writes the template file (atomically).
    fn save(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        let template = Arc::clone(&self.inner);
        guard::detach(py, move || template.save(&path))?.map_err(template_error)
    }

    /// A copy whose marker set `set_name` (created when missing) holds exactly these markers:
    /// `names` (list of str) at `positions` ((n, 3), template space, metres), each snapped to
    /// the template surface. Markers that keep their name keep description and fiducials.
    fn with_markers(
        &self,
        py: Python<'_>,
        set_name: &str,
        names: Vec<String>,
        positions: &Bound<'_, PyAny>,
    ) -> PyResult<Self> {
        let positions = crate::arrays::points::<3>(py, positions, "positions")?;
        if positions.len() != names.len() {
            return Err(pyo3::exceptions::PyValueError::new_err(format!(
                "{} names but {} positions",
                names.len(),
                positions.len()
            )));
        }
        let markers: Vec<(String, glam::Vec3)> = names
            .into_iter()
            .zip(positions.into_iter().map(glam::Vec3::from))
            .collect();
        let template = Arc::clone(&self.inner);
        let set_name = set_name.to_owned();
        let edited = guard::detach(py, move || template.with_markers(&set_name, &markers))?
            .map_err(template_error)?;
        Ok(Self {
            inner: Arc::new(edited),
        })
    }

    #[getter]
    fn name(&self) -> &str {
        &self.inner.name
    }

    #[getter]
    fn description(&self) -> &str {
        &self.inner.description
    }

    /// Source, licence, tool and notes, as a dict.
    #[getter]
    fn provenance<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        Ok(pythonize::pythonize(py, &self.inner.provenance)?)
    }

    /// The template's head mesh (template space, metres).
    #[getter]
    fn mesh(&self) -> PyMesh {
        PyMesh {
            inner: Arc::new(self.inner.mesh.clone()),
        }
    }

    /// Fiducials as dicts: name, description, face, barycentric, position.
    #[getter]
    fn fiducials<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        Ok(pythonize::pythonize(py, &self.inner.fiducials)?)
    }

    /// Marker sets as dicts: name, description, min_spacing, markers (each like a fiducial,
    /// plus the fiducials it is placed from).
    #[getter]
    fn marker_sets<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        Ok(pythonize::pythonize(py, &self.inner.marker_sets)?)
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other
            .cast::<PyTemplate>()
            .is_ok_and(|other| *other.get().inner == *self.inner)
    }

    fn __repr__(&self) -> String {
        let sets: Vec<String> = self
            .inner
            .marker_sets
            .iter()
            .map(|s| format!("{} ({})", s.name, s.markers.len()))
            .collect();
        format!(
            "<fidmark.Template {:?}: {} triangles, {} fiducials, marker sets {}>",
            self.inner.name,
            self.inner.mesh.triangle_count(),
            self.inner.fiducials.len(),
            sets.join(", ")
        )
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("TemplateError", m.py().get_type::<TemplateError>())?;
    m.add_class::<PyTemplate>()
}
