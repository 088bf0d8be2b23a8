//! Mesh files: OBJ and PLY in, OBJ and PLY out.
//!
//! Reading returns a checked [`Mesh`] or a [`FileError`] that names the file (and the line,
//! for OBJ). Writing goes to a temporary file beside the target that is renamed into place
//! when complete, so an interrupted write never leaves half a mesh behind.

mod obj;
mod ply;
mod write;

use std::fs;
use std::path::Path;

use glam::{Vec2, Vec3};

pub use self::ply::PlyEncoding;
pub use self::write::{writable_target, write_atomically, write_target, write_together};
use crate::error::FileError;
use crate::mesh::{Mesh, Polygons};

/// A file's content before it is checked as a mesh.
pub(crate) struct RawMesh {
    pub positions: Vec<Vec3>,
    pub polygons: Polygons,
    pub corner_uvs: Option<Vec<Vec2>>,
}

/// The mesh file formats fidmark reads and writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    Obj,
    Ply(PlyEncoding),
}

impl Format {
    /// The format a path's extension names (case-insensitive); PLY is written binary.
    pub fn from_path(path: &Path) -> Result<Self, FileError> {
        let extension = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        match extension.as_deref() {
            Some("obj") => Ok(Format::Obj),
            Some("ply") => Ok(Format::Ply(PlyEncoding::default())),
            _ => Err(FileError::UnsupportedFormat {
                path: path.to_owned(),
            }),
        }
    }
}

/// Reads an OBJ or PLY file, chosen by extension.
pub fn read_mesh(path: impl AsRef<Path>) -> Result<Mesh, FileError> {
    let path = path.as_ref();
    let format = Format::from_path(path)?;
    let io_error = |source| FileError::Io {
        action: "read",
        path: path.into(),
        source,
    };
    let size = fs::metadata(path).map_err(io_error)?.len();
    // A binary PLY is the denser: it may be text, and is then counted as more triangles.
    let binary = matches!(format, Format::Ply(_));
    crate::memory::check_room_to_read(size, binary).map_err(|source| FileError::TooLarge {
        path: path.into(),
        source,
    })?;
    let bytes = fs::read(path).map_err(io_error)?;
    parse_mesh(&bytes, format, path)
}

/// Parses file content already in memory; `path` only names it in errors.
pub fn parse_mesh(bytes: &[u8], format: Format, path: &Path) -> Result<Mesh, FileError> {
    if bytes.is_empty() {
        return Err(FileError::Empty { path: path.into() });
    }
    let bytes = without_byte_order_mark(bytes);
    let raw = match format {
        Format::Obj => obj::parse(bytes).map_err(|e| FileError::Obj {
            path: path.into(),
            line: e.line,
            message: e.message,
        })?,
        Format::Ply(_) => ply::parse(bytes).map_err(|message| FileError::Ply {
            path: path.into(),
            message,
        })?,
    };
    Mesh::from_polygons(raw.positions, raw.polygons, raw.corner_uvs).map_err(|source| {
        FileError::Mesh {
            path: path.into(),
            source,
        }
    })
}

/// The UTF-8 byte-order mark some Windows tools write at the start of a text file (OBJ, an
/// ASCII PLY's header, a template's JSON) is not part of the text: read as such, it turned
/// an OBJ's first vertex line into an unknown keyword and shifted every face by one vertex.
pub(crate) fn without_byte_order_mark(bytes: &[u8]) -> &[u8] {
    bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(bytes)
}

/// Writes a mesh in the given format, atomically.
pub fn write_mesh(path: impl AsRef<Path>, mesh: &Mesh, format: Format) -> Result<(), FileError> {
    let path = path.as_ref();
    write_atomically(path, |out| match format {
        Format::Obj => obj::write(mesh, out),
        Format::Ply(encoding) => ply::write(mesh, encoding, out).map_err(std::io::Error::other),
    })
}

#[cfg(test)]
mod tests;
