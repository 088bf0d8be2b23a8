//! numpy in, numpy out. Whatever array-like the caller hands over is normalised by numpy
//! itself (one vectorised call each, never a Python loop over elements), checked for shape and
//! kind with a message that names the argument, then copied into Rust-owned memory.

use numpy::{Element, PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::IntoPyDict;

use crate::MeshError;

/// Faces as Blender's three arrays, signed as numpy hands them over; checked in Rust.
pub struct SignedPolygons {
    pub loop_start: Vec<i64>,
    pub loop_total: Vec<i64>,
    pub corner_vert: Vec<i64>,
}

fn numpy(py: Python<'_>) -> PyResult<Bound<'_, PyModule>> {
    py.import("numpy")
}

/// `np.asarray(obj)` with its dtype kind ('f', 'i', 'u', ...) and shape.
fn inspect<'py>(
    py: Python<'py>,
    obj: &Bound<'py, PyAny>,
    name: &str,
) -> PyResult<(Bound<'py, PyAny>, String, Vec<usize>)> {
    refuse_masked(py, obj, name)?;
    let array = numpy(py)?
        .call_method1("asarray", (obj,))
        .map_err(|e| MeshError::new_err(format!("{name} is not array-like: {e}")))?;
    let kind: String = array.getattr("dtype")?.getattr("kind")?.extract()?;
    let shape: Vec<usize> = array.getattr("shape")?.extract()?;
    Ok((array, kind, shape))
}

/// `np.asarray` drops a masked array's mask, so the values under it would be used as if they
/// were data. A mask that hides nothing is harmless.
fn refuse_masked(py: Python<'_>, obj: &Bound<'_, PyAny>, name: &str) -> PyResult<()> {
    let ma = numpy(py)?.getattr("ma")?;
    if !ma
        .call_method1("isMaskedArray", (obj,))?
        .extract::<bool>()?
    {
        return Ok(());
    }
    let masked: usize = ma.call_method1("count_masked", (obj,))?.extract()?;
    if masked == 0 {
        return Ok(());
    }
    Err(MeshError::new_err(format!(
        "{name} is a masked array with {masked} masked entries, and fidmark has no use for a \
         mask: fill them (numpy.ma.filled) or leave those elements out"
    )))
}

fn contiguous<'py>(
    py: Python<'py>,
    array: &Bound<'py, PyAny>,
    dtype: &str,
) -> PyResult<Bound<'py, PyAny>> {
    let kwargs = [("dtype", dtype)].into_py_dict(py)?;
    numpy(py)?.call_method("ascontiguousarray", (array,), Some(&kwargs))
}

/// An (N, W) array of numbers as float32 rows. An empty input gives no rows, so that the mesh
/// check can say "the mesh has no vertices" instead of complaining about a shape.
pub fn points<const W: usize>(
    py: Python<'_>,
    obj: &Bound<'_, PyAny>,
    name: &str,
) -> PyResult<Vec<[f32; W]>> {
    let (array, kind, shape) = inspect(py, obj, name)?;
    if shape.iter().product::<usize>() == 0 {
        return Ok(Vec::new());
    }
    if !matches!(kind.as_str(), "f" | "i" | "u") || shape.len() != 2 || shape[1] != W {
        return Err(MeshError::new_err(format!(
            "{name} must be an (N, {W}) array of numbers, got shape {} of dtype kind '{kind}'",
            shape_text(&shape)
        )));
    }
    let array = contiguous(py, &array, "float32")?;
    let array: PyReadonlyArray2<f32> = array.extract()?;
    let flat = array
        .as_slice()
        .map_err(|e| MeshError::new_err(e.to_string()))?;
    Ok(flat
        .chunks_exact(W)
        .map(|row| std::array::from_fn(|i| row[i]))
        .collect())
}

/// An integer array as int64 (flattened), and its shape.
fn integers(
    py: Python<'_>,
    obj: &Bound<'_, PyAny>,
    name: &str,
    ndim: usize,
) -> PyResult<(Vec<i64>, Vec<usize>)> {
    let (array, kind, shape) = inspect(py, obj, name)?;
    let empty = shape.iter().product::<usize>() == 0;
    if !empty && (!matches!(kind.as_str(), "i" | "u") || shape.len() != ndim) {
        let wanted = if ndim == 1 { "a 1-D" } else { "an (M, k)" };
        return Err(MeshError::new_err(format!(
            "{name} must be {wanted} array of integers, got shape {} of dtype kind '{kind}'",
            shape_text(&shape)
        )));
    }
    if empty {
        return Ok((Vec::new(), shape));
    }
    let itemsize: usize = array.getattr("dtype")?.getattr("itemsize")?.extract()?;
    let values = if kind == "u" && itemsize == 8 {
        // Cast to int64, uint64 past int64's range would wrap around to negative numbers and
        // be reported as such; it is read as it is and refused where it stands instead.
        let flat = flat_values::<u64>(py, &array, "uint64")?;
        flat.iter()
            .enumerate()
            .map(|(i, &v)| i64::try_from(v).map_err(|_| too_large(name, i, v, &shape)))
            .collect::<PyResult<Vec<i64>>>()?
    } else {
        flat_values::<i64>(py, &array, "int64")?
    };
    Ok((values, shape))
}

/// The array's values in C order, as `dtype`.
fn flat_values<T: Element + Copy>(
    py: Python<'_>,
    array: &Bound<'_, PyAny>,
    dtype: &str,
) -> PyResult<Vec<T>> {
    let flat = contiguous(py, array, dtype)?.call_method0("ravel")?;
    let flat: PyReadonlyArray1<T> = flat.extract()?;
    Ok(flat
        .as_slice()
        .map_err(|e| MeshError::new_err(e.to_string()))?
        .to_vec())
}

fn too_large(name: &str, flat_index: usize, value: u64, shape: &[usize]) -> PyErr {
    let at = match shape {
        [_, width] => format!("{}, {}", flat_index / width, flat_index % width),
        _ => flat_index.to_string(),
    };
    MeshError::new_err(format!(
        "{name}[{at}] is {value}, more than fidmark's limit of {}",
        u32::MAX
    ))
}

/// A 1-D integer array (any integer dtype) as int64; floats and other kinds are refused.
pub fn index_list(py: Python<'_>, obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec<i64>> {
    Ok(integers(py, obj, name, 1)?.0)
}

/// Faces from either an (M, k) array of k-gons or Blender's loop_start/loop_total/corner_vert.
pub fn polygons(
    py: Python<'_>,
    faces: Option<&Bound<'_, PyAny>>,
    loop_start: Option<&Bound<'_, PyAny>>,
    loop_total: Option<&Bound<'_, PyAny>>,
    corner_vert: Option<&Bound<'_, PyAny>>,
) -> PyResult<SignedPolygons> {
    let blender_style = loop_start.is_some() || loop_total.is_some() || corner_vert.is_some();
    match (faces, blender_style) {
        (Some(_), true) => Err(MeshError::new_err(
            "give faces either as `faces` or as `loop_start`/`corner_vert`, not both",
        )),
        (None, false) => Err(MeshError::new_err(
            "no faces given: pass `faces` (M, k) or `loop_start` and `corner_vert`",
        )),
        (Some(faces), false) => {
            let (corner_vert, shape) = integers(py, faces, "faces", 2)?;
            let (count, width) = match shape.as_slice() {
                [m, k] => (*m, *k),
                _ => (0, 0),
            };
            Ok(SignedPolygons {
                loop_start: (0..count).map(|p| (p * width) as i64).collect(),
                loop_total: vec![width as i64; count],
                corner_vert,
            })
        }
        (None, true) => {
            let (Some(loop_start), Some(corner_vert)) = (loop_start, corner_vert) else {
                return Err(MeshError::new_err(
                    "Blender-style faces need both `loop_start` and `corner_vert`",
                ));
            };
            let loop_start = integers(py, loop_start, "loop_start", 1)?.0;
            let corner_vert = integers(py, corner_vert, "corner_vert", 1)?.0;
            let loop_total = match loop_total {
                Some(totals) => integers(py, totals, "loop_total", 1)?.0,
                None => totals_from_starts(&loop_start, corner_vert.len())?,
            };
            Ok(SignedPolygons {
                loop_start,
                loop_total,
                corner_vert,
            })
        }
    }
}

/// Blender lays polygons out back to back, so each one's size is the gap to the next start.
/// Starts that do not increase give no sizes; that is said in terms of `loop_start`, which the
/// caller passed, rather than of the negative sizes it would make.
fn totals_from_starts(loop_start: &[i64], corner_count: usize) -> PyResult<Vec<i64>> {
    let ends = loop_start
        .iter()
        .skip(1)
        .copied()
        .chain(std::iter::once(corner_count as i64));
    loop_start
        .iter()
        .zip(ends)
        .enumerate()
        .map(|(i, (&start, end))| {
            if start < 0 {
                Err(MeshError::new_err(format!(
                    "loop_start must be non-negative, but entry {i} is {start}"
                )))
            } else if start <= end {
                Ok(end - start)
            } else if i + 1 == loop_start.len() {
                Err(MeshError::new_err(format!(
                    "loop_start entry {i} is {start}, past the {corner_count} corners of corner_vert"
                )))
            } else {
                Err(MeshError::new_err(format!(
                    "loop_start must increase when loop_total is not given (each polygon runs \
                     up to the next one's start), but entry {} is {end}, below entry {i} ({start})",
                    i + 1
                )))
            }
        })
        .collect()
}

fn shape_text(shape: &[usize]) -> String {
    let inner: Vec<String> = shape.iter().map(ToString::to_string).collect();
    if shape.len() == 1 {
        format!("({},)", inner[0])
    } else {
        format!("({})", inner.join(", "))
    }
}

/// A flat slice as a (len / width, width) array.
pub fn rows<'py, T: Element + Copy>(
    py: Python<'py>,
    flat: &[T],
    width: usize,
) -> PyResult<Bound<'py, PyArray2<T>>> {
    PyArray1::from_slice(py, flat).reshape([flat.len() / width, width])
}

/// Indices as int32, the type Blender's attribute arrays use.
pub fn indices<'py>(py: Python<'py>, values: &[u32]) -> Bound<'py, PyArray1<i32>> {
    PyArray1::from_vec(py, values.iter().map(|&v| v as i32).collect())
}

pub fn index_rows<'py>(
    py: Python<'py>,
    flat: &[u32],
    width: usize,
) -> PyResult<Bound<'py, PyArray2<i32>>> {
    indices(py, flat).reshape([flat.len() / width, width])
}
