//! The PLY reader (ASCII and binary headers alike) on arbitrary bytes.
#![no_main]

use std::path::Path;

use fidmark_core::io::{Format, PlyEncoding, parse_mesh};
use fidmark_core::MeshInfo;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    // The encoding only matters for writing; the header says how the payload is stored.
    if let Ok(mesh) = parse_mesh(data, Format::Ply(PlyEncoding::default()), Path::new("fuzz.ply")) {
        let info = MeshInfo::of(&mesh);
        assert_eq!(info.vertices, mesh.vertex_count());
    }
});
