//! fidmark-core: automatic placement of facial motion-capture markers on 3D face scans.
//!
//! All geometry lives here, as plain data in and plain data out; nothing in this crate knows
//! about Python or Blender. The pipeline (cleanup, alignment, fiducials, markers) is built on
//! the mesh model and topology below.

pub mod align;
pub mod checks;
pub mod cleanup;
pub mod curvature;
pub mod error;
pub mod estimate;
pub mod fiducials;
pub mod info;
pub mod io;
pub mod memory;
pub mod mesh;
pub mod pieces;
pub mod surface;
pub mod template;
pub mod topology;
pub mod transfer;

pub use error::{FileError, MeshError};
pub use info::MeshInfo;
pub use mesh::{Mesh, Polygons};
pub use template::{Template, TemplateError};
pub use topology::Topology;
