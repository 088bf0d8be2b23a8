//! Wavefront OBJ: `v`, `vt` and `f` (with `v`, `v/vt`, `v//vn`, `v/vt/vn` and negative
//! references); everything else (normals, groups, materials, lines) is read past.
//!
//! Hand-written on purpose: the common OBJ crates re-index vertices per object in order of
//! first use and drop unreferenced ones, while fidmark reports results in the file's own
//! vertex numbering, so it must keep that numbering exactly.

use std::io::Write;

use glam::{Vec2, Vec3};

use super::RawMesh;
use crate::mesh::{Mesh, Polygons};

/// A parse failure at a 1-based line.
pub(crate) struct ObjSyntaxError {
    pub line: usize,
    pub message: String,
}

pub(crate) fn parse(text: &[u8]) -> Result<RawMesh, ObjSyntaxError> {
    let mut positions = Vec::new();
    let mut uvs: Vec<Vec2> = Vec::new();
    let mut polygons = Polygons::default();
    // UV reference of each corner; UVs are kept only when every corner has one.
    let mut corner_uv_refs: Vec<Option<u32>> = Vec::new();
    let mut face = Vec::new();
    let mut face_uvs = Vec::new();

    for (number, line) in logical_lines(text) {
        let fail = |message: String| ObjSyntaxError {
            line: number,
            message,
        };
        // Comments, group, object and material names need not be UTF-8 (a Latin-1 accent in
        // a comment is common, and Blender reads past it): only the lines fidmark reads must be
        // text.
        let data = line.split(|&b| b == b'#').next().unwrap_or(&[]);
        if !is_read(data) {
            continue;
        }
        let line = std::str::from_utf8(data).map_err(|_| fail("is not valid UTF-8 text".into()))?;
        let mut words = line.split_ascii_whitespace();
        match words.next() {
            Some("v") => positions.push(Vec3::from(parse_floats::<3>(&mut words).map_err(fail)?)),
            Some("vt") => {
                // "vt u" alone is legal (1D textures); v defaults to 0.
                let u = parse_float(words.next(), "u").map_err(fail)?;
                let v = words
                    .next()
                    .map_or(Ok(0.0), |w| parse_float(Some(w), "v"))
                    .map_err(fail)?;
                uvs.push(Vec2::new(u, v));
            }
            Some("f") => {
                face.clear();
                face_uvs.clear();
                for word in words {
                    let (v, vt) = parse_corner(word, positions.len(), uvs.len()).map_err(fail)?;
                    face.push(v);
                    face_uvs.push(vt);
                }
                if face.len() < 3 {
                    return Err(fail(format!(
                        "a face needs at least 3 corners, this one has {}",
                        face.len()
                    )));
                }
                polygons.push(&face);
                corner_uv_refs.extend_from_slice(&face_uvs);
            }
            _ => {}
        }
    }

    let corner_uvs = corner_uv_refs
        .iter()
        .map(|r| r.map(|i| uvs[i as usize]))
        .collect::<Option<Vec<Vec2>>>()
        .filter(|c| !c.is_empty());
    Ok(RawMesh {
        positions,
        polygons,
        corner_uvs,
    })
}

/// Whether a line (its comment cut off) is one fidmark reads: `v`, `vt` or `f`, or a line
/// whose keyword is not plain ASCII, which may be one of them garbled.
fn is_read(line: &[u8]) -> bool {
    let keyword = line
        .split(|b| b.is_ascii_whitespace())
        .find(|word| !word.is_empty())
        .unwrap_or(&[]);
    matches!(keyword, b"v" | b"vt" | b"f") || !keyword.is_ascii()
}

/// Lines with their 1-based numbers, a trailing backslash joining a line to the next. Lines
/// end in LF or CR LF, or, in a file that has no LF at all, in CR (classic Mac OS).
fn logical_lines(text: &[u8]) -> impl Iterator<Item = (usize, std::borrow::Cow<'_, [u8]>)> {
    let end = if text.contains(&b'\n') { b'\n' } else { b'\r' };
    let mut lines = text.split(move |&b| b == end).enumerate().peekable();
    std::iter::from_fn(move || {
        let (i, first) = lines.next()?;
        let first = first.strip_suffix(b"\r").unwrap_or(first);
        if !first.ends_with(b"\\") {
            return Some((i + 1, std::borrow::Cow::Borrowed(first)));
        }
        let mut joined = first[..first.len() - 1].to_vec();
        for (_, next) in lines.by_ref() {
            let next = next.strip_suffix(b"\r").unwrap_or(next);
            joined.push(b' ');
            match next.strip_suffix(b"\\") {
                Some(more) => joined.extend_from_slice(more),
                None => {
                    joined.extend_from_slice(next);
                    break;
                }
            }
        }
        Some((i + 1, std::borrow::Cow::Owned(joined)))
    })
}

fn parse_float(word: Option<&str>, what: &str) -> Result<f32, String> {
    let word = word.ok_or_else(|| format!("missing coordinate {what}"))?;
    word.parse::<f32>()
        .map_err(|_| format!("'{word}' is not a number"))
}

fn parse_floats<'a, const N: usize>(
    words: &mut impl Iterator<Item = &'a str>,
) -> Result<[f32; N], String> {
    const AXES: [&str; 3] = ["x", "y", "z"];
    let mut out = [0.0; N];
    for (i, slot) in out.iter_mut().enumerate() {
        *slot = parse_float(words.next(), AXES[i])?;
    }
    Ok(out)
}

/// One face corner `v[/vt[/vn]]` as 0-based vertex and UV indices.
fn parse_corner(
    word: &str,
    vertex_count: usize,
    uv_count: usize,
) -> Result<(u32, Option<u32>), String> {
    let mut parts = word.split('/');
    let v = resolve(parts.next().unwrap_or(""), vertex_count, "vertex")?
        .ok_or_else(|| format!("face corner '{word}' has no vertex"))?;
    let vt = resolve(parts.next().unwrap_or(""), uv_count, "texture coordinate")?;
    if let Some(vt) = vt.filter(|&vt| vt as usize >= uv_count) {
        return Err(format!(
            "texture coordinate {} is used before it is defined",
            vt + 1
        ));
    }
    Ok((v, vt))
}

/// An OBJ reference (1-based, or negative counting back from the latest) as a 0-based index.
fn resolve(text: &str, count: usize, what: &str) -> Result<Option<u32>, String> {
    if text.is_empty() {
        return Ok(None);
    }
    let n: i64 = text
        .parse()
        .map_err(|_| format!("'{text}' is not a {what} index"))?;
    let index = match n {
        0 => return Err(format!("{what} index 0 is invalid: OBJ indices start at 1")),
        n if n > 0 => n - 1,
        n => count as i64 + n,
    };
    // Forward references to vertices defined later are legal OBJ; the mesh check reports any
    // that are never defined. Negative references must already exist.
    if index < 0 {
        return Err(format!("{what} index {n} points before the first {what}"));
    }
    if index > u32::MAX as i64 {
        return Err(format!(
            "{what} index {n} is more than fidmark's limit of {}",
            u32::MAX
        ));
    }
    Ok(Some(index as u32))
}

/// Writes positions, UVs (when present) and the original polygons.
pub(crate) fn write(mesh: &Mesh, out: &mut impl Write) -> std::io::Result<()> {
    writeln!(out, "# written by fidmark {}", env!("CARGO_PKG_VERSION"))?;
    for p in mesh.positions() {
        writeln!(out, "v {} {} {}", p.x, p.y, p.z)?;
    }
    let polygons = mesh.polygons();
    if let Some(uvs) = mesh.corner_uvs() {
        for uv in uvs {
            writeln!(out, "vt {} {}", uv.x, uv.y)?;
        }
    }
    let mut line = String::new();
    for p in 0..polygons.len() {
        line.clear();
        line.push('f');
        for corner in polygons.corner_range(p) {
            let v = polygons.corner_vert[corner] + 1;
            match mesh.corner_uvs() {
                Some(_) => line.push_str(&format!(" {v}/{}", corner + 1)),
                None => line.push_str(&format!(" {v}")),
            }
        }
        writeln!(out, "{line}")?;
    }
    Ok(())
}
