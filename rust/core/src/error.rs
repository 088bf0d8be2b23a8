//! Errors are values: each says what was wrong with the input and, where it helps, what to do.

use std::path::PathBuf;

use thiserror::Error;

/// Why a set of arrays is not a mesh fidmark can work on.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum MeshError {
    #[error("the mesh has no vertices")]
    NoVertices,

    #[error("the mesh has no faces; a scan needs at least one polygon")]
    NoFaces,

    #[error(
        "vertex {vertex} has a non-finite coordinate ({x}, {y}, {z}); \
         {count} vertices that faces use are NaN or infinite"
    )]
    NonFiniteVertex {
        vertex: usize,
        x: f32,
        y: f32,
        z: f32,
        count: usize,
    },

    #[error("{what} has {got} entries but {expected} were expected")]
    LengthMismatch {
        what: &'static str,
        got: usize,
        expected: usize,
    },

    #[error("{what} must be non-negative, but entry {index} is {value}")]
    NegativeValue {
        what: &'static str,
        index: usize,
        value: i64,
    },

    #[error("{what} entry {index} is {value}, more than fidmark's limit of {limit}")]
    ValueTooLarge {
        what: &'static str,
        index: usize,
        value: i64,
        limit: usize,
    },

    #[error(
        "polygon {polygon} uses corners {start}..{end} but the mesh has only {corner_count} corners"
    )]
    CornersOutOfRange {
        polygon: usize,
        start: u64,
        end: u64,
        corner_count: usize,
    },

    #[error("polygon {polygon} has {corners} corners; a face needs at least 3")]
    TooFewCorners { polygon: usize, corners: u32 },

    #[error("polygon {polygon} refers to vertex {vertex} but the mesh has {vertex_count} vertices")]
    VertexOutOfRange {
        polygon: usize,
        vertex: i64,
        vertex_count: usize,
    },

    #[error(
        "every polygon of the mesh ({polygons}) repeats a vertex, so it has no surface; a face \
         needs 3 distinct vertices"
    )]
    NoSurface { polygons: usize },

    #[error("UV of corner {corner} is not finite ({u}, {v})")]
    NonFiniteUv { corner: usize, u: f32, v: f32 },

    #[error("the mesh has {count} {what}, more than fidmark's limit of {limit}")]
    TooLarge {
        what: &'static str,
        count: usize,
        limit: usize,
    },
}

/// Why a mesh file could not be read or written.
#[derive(Debug, Error)]
pub enum FileError {
    #[error("cannot {action} {path}: {source}")]
    Io {
        action: &'static str,
        path: PathBuf,
        source: std::io::Error,
    },

    #[error("{path} is empty")]
    Empty { path: PathBuf },

    #[error(
        "cannot write {path}: it exists and is not a regular file (a folder, a device or a \
         pipe); give the path of a file"
    )]
    NotAFile { path: PathBuf },

    #[error("{path}: unsupported file type; fidmark reads and writes .obj and .ply")]
    UnsupportedFormat { path: PathBuf },

    #[error("{path}, line {line}: {message}")]
    Obj {
        path: PathBuf,
        line: usize,
        message: String,
    },

    #[error("{path}: {message}")]
    Ply { path: PathBuf, message: String },

    #[error("{path}: {source}")]
    Mesh { path: PathBuf, source: MeshError },

    #[error("{path}: {source}")]
    TooLarge {
        path: PathBuf,
        source: crate::memory::OutOfMemory,
    },
}
