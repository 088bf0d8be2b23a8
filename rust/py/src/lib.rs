//! fidmark's Python binding: numpy arrays in and out, the GIL released while Rust computes,
//! and every Rust error raised as a `fidmark` exception carrying the same message.

mod align;
mod arrays;
mod clean;
mod curvature;
mod estimate;
mod guard;
mod template;

/// mimalloc instead of the system allocator: see the workspace manifest for why.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

use std::path::PathBuf;
use std::sync::Arc;

use fidmark_core::io::{self, Format, PlyEncoding};
use fidmark_core::{
    FileError as CoreFileError, Mesh, MeshError as CoreMeshError, MeshInfo, Polygons,
};
use glam::{Vec2, Vec3};
use numpy::{PyArray1, PyArray2};
use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;

create_exception!(
    fidmark,
    FidmarkError,
    PyException,
    "Base class of every error fidmark raises."
);
create_exception!(
    fidmark,
    MeshError,
    FidmarkError,
    "The arrays do not describe a mesh fidmark can use."
);
create_exception!(
    fidmark,
    FileError,
    FidmarkError,
    "A mesh file could not be read or written."
);

create_exception!(
    fidmark,
    OutOfMemoryError,
    FidmarkError,
    "The scan needs more memory than this process may have; the message says how much. \
     Raised before the work starts, so the interpreter (and Blender) go on."
);

/// The k of an (M, k) array-like, where it has a shape.
fn row_length(rows: &Bound<'_, PyAny>) -> Option<usize> {
    rows.getattr("shape").ok()?.get_item(1).ok()?.extract().ok()
}

pub(crate) fn mesh_error(error: CoreMeshError) -> PyErr {
    MeshError::new_err(error.to_string())
}

fn file_error(error: CoreFileError) -> PyErr {
    match error {
        // A file that parsed but is not a valid mesh is a mesh problem, named with its file.
        CoreFileError::Mesh { .. } => MeshError::new_err(error.to_string()),
        CoreFileError::TooLarge { .. } => OutOfMemoryError::new_err(error.to_string()),
        _ => FileError::new_err(error.to_string()),
    }
}

/// A checked mesh: polygons as given, plus their triangulation.
///
/// Mesh(positions, faces=None, *, loop_start=None, loop_total=None, corner_vert=None, uvs=None)
///
/// positions: (N, 3) numbers. Faces either as `faces`, an (M, k) integer array of k-gons
/// (k = 3 for triangles), or Blender-style as `loop_start` (+ optional `loop_total`) and
/// `corner_vert`. `uvs`: optional (C, 2) UV per corner.
#[pyclass(module = "fidmark", name = "Mesh", frozen)]
pub struct PyMesh {
    pub(crate) inner: Arc<Mesh>,
}

#[pymethods]
impl PyMesh {
    #[new]
    #[pyo3(signature = (positions, faces=None, *, loop_start=None, loop_total=None, corner_vert=None, uvs=None))]
    fn new(
        py: Python<'_>,
        positions: &Bound<'_, PyAny>,
        faces: Option<&Bound<'_, PyAny>>,
        loop_start: Option<&Bound<'_, PyAny>>,
        loop_total: Option<&Bound<'_, PyAny>>,
        corner_vert: Option<&Bound<'_, PyAny>>,
        uvs: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        // Before any copy: a mesh too large for the process is refused, not an abort.
        let corners = match (faces, corner_vert) {
            (Some(faces), _) => faces.len().unwrap_or(0) * row_length(faces).unwrap_or(4),
            (None, Some(corners)) => corners.len().unwrap_or(0),
            (None, None) => 0,
        };
        fidmark_core::memory::check_room_to_build(corners)
            .map_err(|e| OutOfMemoryError::new_err(e.to_string()))?;
        let positions = arrays::points::<3>(py, positions, "positions")?;
        let polygons = arrays::polygons(py, faces, loop_start, loop_total, corner_vert)?;
        let uvs = uvs
            .map(|uvs| arrays::points::<2>(py, uvs, "uvs"))
            .transpose()?;
        let mesh = guard::detach(py, || {
            let positions: Vec<Vec3> = positions.iter().map(|&p| Vec3::from(p)).collect();
            let polygons = Polygons::from_signed(
                &polygons.loop_start,
                &polygons.loop_total,
                &polygons.corner_vert,
                positions.len(),
            )?;
            let uvs = uvs.map(|uvs| uvs.iter().map(|&uv| Vec2::from(uv)).collect());
            Mesh::from_polygons(positions, polygons, uvs)
        })?;
        Ok(Self {
            inner: Arc::new(mesh.map_err(mesh_error)?),
        })
    }

    /// (N, 3) float32 vertex positions (a new array).
    #[getter]
    fn positions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        arrays::rows(
            py,
            bytemuck::cast_slice::<Vec3, f32>(self.inner.positions()),
            3,
        )
    }

    /// (T, 3) int32 vertex indices of the triangulation.
    #[getter]
    fn triangles<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<i32>>> {
        arrays::index_rows(py, self.inner.triangles().as_flattened(), 3)
    }

    /// (T, 3) int32: the input corners each triangle was cut from.
    #[getter]
    fn triangle_corners<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<i32>>> {
        arrays::index_rows(py, self.inner.triangle_corners().as_flattened(), 3)
    }

    /// (T,) int32: the input polygon of each triangle.
    #[getter]
    fn triangle_polygon<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i32>> {
        arrays::indices(py, self.inner.triangle_polygon())
    }

    /// (P,) int32: first corner of each polygon.
    #[getter]
    fn loop_start<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i32>> {
        arrays::indices(py, &self.inner.polygons().loop_start)
    }

    /// (P,) int32: corner count of each polygon.
    #[getter]
    fn loop_total<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i32>> {
        arrays::indices(py, &self.inner.polygons().loop_total)
    }

    /// (C,) int32: vertex of each corner.
    #[getter]
    fn corner_vert<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i32>> {
        arrays::indices(py, &self.inner.polygons().corner_vert)
    }

    /// (C, 2) float32 UV per corner, or None.
    #[getter]
    fn uvs<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray2<f32>>>> {
        self.inner
            .corner_uvs()
            .map(|uvs| arrays::rows(py, bytemuck::cast_slice::<Vec2, f32>(uvs), 2))
            .transpose()
    }

    #[getter]
    fn vertex_count(&self) -> usize {
        self.inner.vertex_count()
    }

    #[getter]
    fn face_count(&self) -> usize {
        self.inner.polygon_count()
    }

    #[getter]
    fn triangle_count(&self) -> usize {
        self.inner.triangle_count()
    }

    /// Counts, components, boundary loops, non-manifold parts and bounding box, as a dict
    /// (the same keys as `fidmark info --json`).
    fn info<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let mesh = Arc::clone(&self.inner);
        let info = guard::detach(py, move || MeshInfo::of(&mesh))?;
        Ok(pythonize::pythonize(py, &info)?)
    }

    /// Writes the mesh as .obj or .ply (by extension); PLY is binary unless `binary=False`.
    #[pyo3(signature = (path, *, binary=true))]
    fn save(&self, py: Python<'_>, path: PathBuf, binary: bool) -> PyResult<()> {
        let format = match Format::from_path(&path).map_err(file_error)? {
            Format::Ply(_) if !binary => Format::Ply(PlyEncoding::Ascii),
            format => format,
        };
        let mesh = Arc::clone(&self.inner);
        guard::detach(py, move || io::write_mesh(&path, &mesh, format))?.map_err(file_error)
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other
            .cast::<PyMesh>()
            .is_ok_and(|other| *other.get().inner == *self.inner)
    }

    fn __repr__(&self) -> String {
        format!(
            "<fidmark.Mesh: {} vertices, {} faces, {} triangles{}>",
            self.inner.vertex_count(),
            self.inner.polygon_count(),
            self.inner.triangle_count(),
            if self.inner.corner_uvs().is_some() {
                ", UVs"
            } else {
                ""
            }
        )
    }
}

/// Reads an .obj or .ply file.
#[pyfunction]
fn load(py: Python<'_>, path: PathBuf) -> PyResult<PyMesh> {
    let mesh = guard::detach(py, move || io::read_mesh(&path))?.map_err(file_error)?;
    Ok(PyMesh {
        inner: Arc::new(mesh),
    })
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("FidmarkError", py.get_type::<FidmarkError>())?;
    m.add("MeshError", py.get_type::<MeshError>())?;
    m.add("FileError", py.get_type::<FileError>())?;
    m.add("OutOfMemoryError", py.get_type::<OutOfMemoryError>())?;
    m.add_class::<PyMesh>()?;
    template::register(m)?;
    clean::register(m)?;
    align::register(m)?;
    curvature::register(m)?;
    estimate::register(m)?;
    m.add_function(wrap_pyfunction!(load, m)?)?;
    m.add_function(wrap_pyfunction!(guard::_panic_for_test, m)?)?;
    Ok(())
}
