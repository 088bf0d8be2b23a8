//! `fidmark.curvature(mesh)`: per-vertex curvature by paraboloid fitting on the 2-ring, as
//! numpy arrays.

use std::sync::Arc;

use fidmark_core::Mesh;
use fidmark_core::Topology;
use fidmark_core::curvature::{self as core_curvature, Curvature};
use glam::Vec3;
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::{MeshError, PyMesh, arrays};

/// Curvature at every vertex of `mesh` (a Mesh; polygons are used as their triangulation),
/// by least-squares fitting of a paraboloid to each vertex's 2-ring, as the pipeline's
/// fiducial search does.
///
/// Returns a dict of numpy arrays, one row per vertex: `k1`, `k2` (N,) float32 principal
/// curvatures with k1 >= k2, in 1 / (mesh units); `d1`, `d2` (N, 3) float32 unit principal
/// directions; `mean` (k1 + k2) / 2, `gaussian` k1 * k2 and `shape_index` (Koenderink's, in
/// [-1, 1], 0 on a plane) (N,) float32; `fitted` (N,) bool, False where the 2-ring was too
/// small to fit (unreferenced vertices, isolated triangles), whose values are all zero.
///
/// Sign: relative to the vertex normals of the triangles' winding (counter-clockwise seen
/// from the front, right-hand rule). Curvature is positive where the surface bends away
/// from the normal: a sphere wound outward gives k1 = k2 = +1/r and shape index +1 (a cap),
/// wound inward -1/r and -1 (a cup). Reversing the winding negates and swaps k1 and k2.
///
/// Raises MeshError if `mesh` is not a Mesh or no vertex could be fitted at all.
#[pyfunction]
pub fn curvature<'py>(py: Python<'py>, mesh: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyDict>> {
    let mesh = checked_mesh(mesh)?;
    let curvatures = crate::guard::detach(py, move || {
        let topology = Topology::new(mesh.vertex_count(), mesh.triangles());
        core_curvature::curvatures(mesh.positions(), &topology)
    })?;
    if !curvatures.iter().any(|c| c.fitted) {
        return Err(MeshError::new_err(format!(
            "curvature could not be fitted at any of the {} vertices: each needs at least 3 \
             neighbours within two edges and a non-degenerate triangle around it",
            curvatures.len()
        )));
    }
    as_arrays(py, &curvatures)
}

fn checked_mesh(obj: &Bound<'_, PyAny>) -> PyResult<Arc<Mesh>> {
    match obj.cast::<PyMesh>() {
        Ok(mesh) => Ok(Arc::clone(&mesh.get().inner)),
        Err(_) => Err(MeshError::new_err(format!(
            "curvature needs a fidmark.Mesh, got {}; build one with fidmark.Mesh(positions, faces)",
            obj.get_type().name()?
        ))),
    }
}

fn as_arrays<'py>(py: Python<'py>, curvatures: &[Curvature]) -> PyResult<Bound<'py, PyDict>> {
    let column = |value: fn(&Curvature) -> f32| {
        PyArray1::from_vec(py, curvatures.iter().map(value).collect())
    };
    let directions = |direction: fn(&Curvature) -> Vec3| -> PyResult<Bound<'py, PyArray2<f32>>> {
        let flat: Vec<Vec3> = curvatures.iter().map(direction).collect();
        arrays::rows(py, bytemuck::cast_slice::<Vec3, f32>(&flat), 3)
    };
    let result = PyDict::new(py);
    result.set_item("k1", column(|c| c.k1))?;
    result.set_item("k2", column(|c| c.k2))?;
    result.set_item("d1", directions(|c| c.dir1)?)?;
    result.set_item("d2", directions(|c| c.dir2)?)?;
    result.set_item("mean", column(Curvature::mean))?;
    result.set_item("gaussian", column(Curvature::gaussian))?;
    result.set_item("shape_index", column(Curvature::shape_index))?;
    let fitted: Vec<bool> = curvatures.iter().map(|c| c.fitted).collect();
    result.set_item("fitted", PyArray1::from_vec(py, fitted))?;
    Ok(result)
}

/// Adds `curvature` to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(curvature, m)?)?;
    Ok(())
}
