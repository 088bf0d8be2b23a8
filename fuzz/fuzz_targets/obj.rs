//! The OBJ reader on arbitrary bytes: any input gives a mesh or an error, never a panic, and
//! a mesh it gives is one the rest of fidmark can summarise.
#![no_main]

use std::path::Path;

use fidmark_core::io::{Format, parse_mesh};
use fidmark_core::MeshInfo;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(mesh) = parse_mesh(data, Format::Obj, Path::new("fuzz.obj")) {
        let info = MeshInfo::of(&mesh);
        assert_eq!(info.vertices, mesh.vertex_count());
    }
});
