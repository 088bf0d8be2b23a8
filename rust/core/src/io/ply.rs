//! Stanford PLY, ASCII and binary, through the `ply-rs-bw` crate. Elements are parsed straight
//! into small row types (no per-vertex property maps), so large scans read quickly.
//!
//! Read: `vertex` (x, y, z of any numeric type; per-vertex UVs as s/t, u/v or texture_u/v) and
//! `face` (`vertex_indices` or `vertex_index`, optional per-corner `texcoord`); other
//! elements are skipped. Written: x, y, z as float, faces as `vertex_indices`, UVs as
//! per-corner `texcoord` (the MeshLab convention), so quads and UV seams survive a round trip.

use std::io::{BufRead, Write};

use glam::{Vec2, Vec3};
use ply_rs_bw::parser::{Parser, Reader};
use ply_rs_bw::ply::{
    Addable, ElementDef, Encoding, Header, PropertyAccess, PropertyAccessResult, PropertyDef,
    PropertyType, ScalarType,
};
use ply_rs_bw::writer::Writer;

use super::RawMesh;
use crate::mesh::{Mesh, Polygons};

/// Binary or text payload on write.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum PlyEncoding {
    Ascii,
    #[default]
    BinaryLittleEndian,
}

#[derive(Default)]
struct VertexRow {
    position: [f32; 3],
    uv: [f32; 2],
    has_uv: bool,
}

impl VertexRow {
    fn set(&mut self, name: &str, value: f64) -> PropertyAccessResult {
        let value = value as f32;
        match name {
            "x" => self.position[0] = value,
            "y" => self.position[1] = value,
            "z" => self.position[2] = value,
            "s" | "u" | "texture_u" | "texture_s" => (self.uv[0], self.has_uv) = (value, true),
            "t" | "v" | "texture_v" | "texture_t" => (self.uv[1], self.has_uv) = (value, true),
            _ => return PropertyAccessResult::Ignored,
        }
        PropertyAccessResult::Set
    }

    fn get(&self, name: &str) -> Option<f32> {
        match name {
            "x" => Some(self.position[0]),
            "y" => Some(self.position[1]),
            "z" => Some(self.position[2]),
            _ => None,
        }
    }
}

/// Every numeric type a vertex property may be declared with funnels into one setter.
impl PropertyAccess for VertexRow {
    fn new() -> Self {
        Self::default()
    }
    fn set_char(&mut self, name: &str, value: i8) -> PropertyAccessResult {
        self.set(name, value.into())
    }
    fn set_uchar(&mut self, name: &str, value: u8) -> PropertyAccessResult {
        self.set(name, value.into())
    }
    fn set_short(&mut self, name: &str, value: i16) -> PropertyAccessResult {
        self.set(name, value.into())
    }
    fn set_ushort(&mut self, name: &str, value: u16) -> PropertyAccessResult {
        self.set(name, value.into())
    }
    fn set_int(&mut self, name: &str, value: i32) -> PropertyAccessResult {
        self.set(name, value.into())
    }
    fn set_uint(&mut self, name: &str, value: u32) -> PropertyAccessResult {
        self.set(name, value.into())
    }
    fn set_float(&mut self, name: &str, value: f32) -> PropertyAccessResult {
        self.set(name, value.into())
    }
    fn set_double(&mut self, name: &str, value: f64) -> PropertyAccessResult {
        self.set(name, value)
    }
    fn get_float(&self, name: &str) -> Option<f32> {
        self.get(name)
    }
}

#[derive(Default)]
struct FaceRow {
    vertices: Vec<i64>,
    texcoord: Vec<f32>,
}

/// A binary PLY whose face rows run out of bytes is often not cut short: one row's corner
/// count is damaged, its list swallows the rows after it, and the parser only fails at the
/// file's end, far from the fault. The rows are watched as they are read, so the error can
/// name the first row whose count stands out.
#[derive(Clone, Copy, Default)]
struct FaceRowsRead {
    rows: usize,
    /// The most corners a row listed so far.
    most: usize,
    /// The first row listing many more corners than every row before it: (row, corners,
    /// most before).
    outlier: Option<(usize, usize, usize)>,
}

/// A row stands out when it lists more than this many times the corners of every row before
/// it (and more than [`OUTLIER_CORNERS`]): scans are triangles and quads.
const OUTLIER_RATIO: usize = 4;
const OUTLIER_CORNERS: usize = 16;

thread_local! {
    static FACE_ROWS: std::cell::Cell<FaceRowsRead> = std::cell::Cell::default();
}

impl FaceRowsRead {
    fn row_started() {
        FACE_ROWS.with(|read| {
            let mut now = read.get();
            now.rows += 1;
            read.set(now);
        });
    }

    fn corners(corners: usize) {
        FACE_ROWS.with(|read| {
            let mut now = read.get();
            if now.outlier.is_none() && is_outlier(corners, now.most) {
                now.outlier = Some((now.rows - 1, corners, now.most));
            }
            now.most = now.most.max(corners);
            read.set(now);
        });
    }

    /// Starts watching a new face element; returns what was watched before.
    fn take() -> Self {
        FACE_ROWS.with(|read| read.take())
    }
}

impl FaceRow {
    fn set_indices<T: Into<i64>>(&mut self, name: &str, values: Vec<T>) -> PropertyAccessResult {
        if !matches!(name, "vertex_indices" | "vertex_index") {
            return PropertyAccessResult::Ignored;
        }
        FaceRowsRead::corners(values.len());
        self.vertices = values.into_iter().map(Into::into).collect();
        PropertyAccessResult::Set
    }

    fn set_texcoord(&mut self, name: &str, values: Vec<f32>) -> PropertyAccessResult {
        if name != "texcoord" {
            return PropertyAccessResult::Ignored;
        }
        self.texcoord = values;
        PropertyAccessResult::Set
    }
}

impl PropertyAccess for FaceRow {
    fn new() -> Self {
        FaceRowsRead::row_started();
        Self::default()
    }
    fn set_list_char(&mut self, name: &str, values: Vec<i8>) -> PropertyAccessResult {
        self.set_indices(name, values)
    }
    fn set_list_uchar(&mut self, name: &str, values: Vec<u8>) -> PropertyAccessResult {
        self.set_indices(name, values)
    }
    fn set_list_short(&mut self, name: &str, values: Vec<i16>) -> PropertyAccessResult {
        self.set_indices(name, values)
    }
    fn set_list_ushort(&mut self, name: &str, values: Vec<u16>) -> PropertyAccessResult {
        self.set_indices(name, values)
    }
    fn set_list_int(&mut self, name: &str, values: Vec<i32>) -> PropertyAccessResult {
        self.set_indices(name, values)
    }
    fn set_list_uint(&mut self, name: &str, values: Vec<u32>) -> PropertyAccessResult {
        self.set_indices(name, values)
    }
    fn set_list_float(&mut self, name: &str, values: Vec<f32>) -> PropertyAccessResult {
        self.set_texcoord(name, values)
    }
    fn set_list_double(&mut self, name: &str, values: Vec<f64>) -> PropertyAccessResult {
        self.set_texcoord(name, values.into_iter().map(|v| v as f32).collect())
    }
}

/// Rows written out: indices already checked, so stored unsigned.
struct FaceOut<'a> {
    vertices: &'a [u32],
    texcoord: Vec<f32>,
}

impl PropertyAccess for FaceOut<'_> {
    fn new() -> Self {
        unreachable!("rows for writing are built from a mesh, never parsed")
    }
    fn get_list_uint(&self, name: &str) -> Option<&[u32]> {
        (name == "vertex_indices").then_some(self.vertices)
    }
    fn get_list_float(&self, name: &str) -> Option<&[f32]> {
        (name == "texcoord").then_some(&self.texcoord[..])
    }
}

/// Any other element (edges, materials, ...) is read past.
struct Skipped;

impl PropertyAccess for Skipped {
    fn new() -> Self {
        Skipped
    }
}

pub(crate) fn parse(source: impl BufRead) -> Result<RawMesh, String> {
    let mut reader = Reader::new(source);
    let header = Parser::<VertexRow>::new()
        .read_header(&mut reader)
        .map_err(|e| e.to_string())?;
    check_elements(&header)?;
    let mut vertices = Vec::new();
    let mut faces = Vec::new();
    for (name, element) in &header.elements {
        if element.properties.is_empty() && header.encoding != Encoding::Ascii {
            // Rows of nothing take no bytes: there is nothing to read, however many the
            // header declares (reading them one by one took minutes for a count of 4e10).
            continue;
        }
        let result = match name.as_str() {
            "vertex" => Parser::<VertexRow>::new()
                .read_payload_for_element(&mut reader, element, &header)
                .map(|rows| vertices = rows)
                .map_err(|e| describe(&e.to_string())),
            "face" => {
                FaceRowsRead::take();
                Parser::<FaceRow>::new()
                    .read_payload_for_element(&mut reader, element, &header)
                    .map(|rows| faces = rows)
                    .map_err(|e| faces_failed(&e.to_string(), element.count))
            }
            _ => Parser::<Skipped>::new()
                .read_payload_for_element(&mut reader, element, &header)
                .map(drop)
                .map_err(|e| describe(&e.to_string())),
        };
        result.map_err(|reason| format!("element '{name}': {reason}"))?;
    }
    if !header.elements.contains_key("vertex") {
        return Err("the header declares no 'vertex' element".into());
    }
    rows_to_mesh_data(vertices, faces)
}

/// Rows are made in memory before their bytes are read, so a vertex or face element whose
/// rows hold nothing fidmark reads would turn a tiny file declaring billions of them into
/// billions of empty rows (an allocation failure that aborts the process). Such a header is
/// refused instead: it cannot describe a mesh.
fn check_elements(header: &Header) -> Result<(), String> {
    for (name, element) in &header.elements {
        if element.count == 0 {
            continue;
        }
        let has = |property: &str| element.properties.contains_key(property);
        match name.as_str() {
            "vertex" if !(has("x") && has("y") && has("z")) => {
                return Err("the 'vertex' element lacks one of the properties x, y and z".into());
            }
            "face" if !(has("vertex_indices") || has("vertex_index")) => {
                return Err("the 'face' element has no 'vertex_indices' property".into());
            }
            _ => {}
        }
    }
    Ok(())
}

/// The face rows' error, pointing at the row whose corner count stands out when one does.
fn faces_failed(message: &str, declared: usize) -> String {
    let mut read = FaceRowsRead::take();
    let ended = is_short_read(message);
    // The damaged row is often the last one: its list runs past the file's end, and the
    // parser says how far into the list it got.
    if let Some(reached) = list_reached(message)
        && read.outlier.is_none()
        && is_outlier(reached, read.most)
    {
        read.outlier = Some((read.rows - 1, reached, read.most));
    }
    match read.outlier {
        Some((row, corners, most)) if ended => format!(
            "the file ends inside face {} of {declared}, but the fault is likely at face \
             {row}: it lists {corners} corners or more where the faces before it list at most \
             {most}, so its count is damaged and its list swallowed the faces after it",
            read.rows - 1
        ),
        _ if ended => format!(
            "the file ends early (truncated?), inside face {} of {declared}: {message}",
            read.rows.saturating_sub(1)
        ),
        _ => message.to_string(),
    }
}

/// How many items of a list the parser read before the file ended, from its message
/// ("Couldn't find a list element at index N").
fn list_reached(message: &str) -> Option<usize> {
    let (_, after) = message.split_once("list element at index ")?;
    let digits: String = after.chars().take_while(char::is_ascii_digit).collect();
    digits.parse().ok()
}

fn is_outlier(corners: usize, most_before: usize) -> bool {
    most_before > 0 && corners > OUTLIER_CORNERS && corners > OUTLIER_RATIO * most_before
}

fn is_short_read(message: &str) -> bool {
    message.contains("fill whole buffer") || message.contains("Unexpected end")
}

/// Short reads surface as "failed to fill whole buffer"; say what that means for a PLY.
fn describe(message: &str) -> String {
    if is_short_read(message) {
        format!("the file ends early (truncated?): {message}")
    } else {
        message.to_string()
    }
}

fn rows_to_mesh_data(vertices: Vec<VertexRow>, faces: Vec<FaceRow>) -> Result<RawMesh, String> {
    let vertex_count = vertices.len();
    let vertex_uvs = vertices.iter().all(|v| v.has_uv) && !vertices.is_empty();
    let mut polygons = Polygons::default();
    let mut corner_uvs = Vec::new();
    let face_uvs = faces
        .iter()
        .all(|f| f.texcoord.len() == 2 * f.vertices.len())
        && !faces.is_empty();
    for (index, face) in faces.iter().enumerate() {
        let as_u32: Result<Vec<u32>, String> = face
            .vertices
            .iter()
            .map(|&v| {
                u32::try_from(v).ok().filter(|&v| (v as usize) < vertex_count).ok_or_else(|| {
                    format!("face {index} refers to vertex {v} but the file has {vertex_count} vertices")
                })
            })
            .collect();
        let as_u32 = as_u32?;
        if face_uvs {
            corner_uvs.extend(
                face.texcoord
                    .chunks_exact(2)
                    .map(|uv| Vec2::new(uv[0], uv[1])),
            );
        } else if vertex_uvs {
            corner_uvs.extend(as_u32.iter().map(|&v| Vec2::from(vertices[v as usize].uv)));
        }
        polygons.push(&as_u32);
    }
    let positions = vertices.iter().map(|v| Vec3::from(v.position)).collect();
    let corner_uvs = (face_uvs || vertex_uvs).then_some(corner_uvs);
    Ok(RawMesh {
        positions,
        polygons,
        corner_uvs,
    })
}

pub(crate) fn write(
    mesh: &Mesh,
    encoding: PlyEncoding,
    out: &mut impl Write,
) -> Result<(), String> {
    let polygons = mesh.polygons();
    let mut header = Header::new();
    header.encoding = match encoding {
        PlyEncoding::Ascii => Encoding::Ascii,
        PlyEncoding::BinaryLittleEndian => Encoding::BinaryLittleEndian,
    };
    header
        .comments
        .push(format!("written by fidmark {}", env!("CARGO_PKG_VERSION")));

    let mut vertex = ElementDef::new("vertex".into());
    for axis in ["x", "y", "z"] {
        vertex.properties.add(PropertyDef::new(
            axis.into(),
            PropertyType::Scalar(ScalarType::Float),
        ));
    }
    vertex.count = mesh.vertex_count();
    header.elements.add(vertex);

    // uchar counts hold up to 255 corners; wider polygons need a wider count type.
    let longest = polygons.loop_total.iter().copied().max().unwrap_or(0);
    let count_type = if longest > 255 {
        ScalarType::UInt
    } else {
        ScalarType::UChar
    };
    let mut face = ElementDef::new("face".into());
    face.properties.add(PropertyDef::new(
        "vertex_indices".into(),
        PropertyType::List(count_type.clone(), ScalarType::UInt),
    ));
    if mesh.corner_uvs().is_some() {
        let count_type = if 2 * longest > 255 {
            ScalarType::UInt
        } else {
            ScalarType::UChar
        };
        face.properties.add(PropertyDef::new(
            "texcoord".into(),
            PropertyType::List(count_type, ScalarType::Float),
        ));
    }
    face.count = polygons.len();
    header.elements.add(face);

    let vertex_rows: Vec<VertexRow> = mesh
        .positions()
        .iter()
        .map(|p| VertexRow {
            position: p.to_array(),
            ..Default::default()
        })
        .collect();
    let face_rows: Vec<FaceOut> = (0..polygons.len())
        .map(|p| FaceOut {
            vertices: polygons.vertices(p),
            texcoord: mesh
                .corner_uvs()
                .map(|uvs| {
                    uvs[polygons.corner_range(p)]
                        .iter()
                        .flat_map(|uv| uv.to_array())
                        .collect()
                })
                .unwrap_or_default(),
        })
        .collect();

    let err = |e: std::io::Error| e.to_string();
    Writer::<VertexRow>::new()
        .write_header(out, &header)
        .map_err(err)?;
    Writer::<VertexRow>::new()
        .write_payload_of_element(out, &vertex_rows, &header.elements["vertex"], &header)
        .map_err(err)?;
    Writer::<FaceOut>::new()
        .write_payload_of_element(out, &face_rows, &header.elements["face"], &header)
        .map_err(err)?;
    Ok(())
}
