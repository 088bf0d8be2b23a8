//! Step 11: vertex normals of the clean mesh, area weighted (each triangle's cross product
//! counts with its length, twice its area), so slivers left near the border do not tilt them.
//! Every vertex gets one: a full pass is linear and cheaper than tracking what changed.

use glam::Vec3;

pub fn vertex_normals(positions: &[Vec3], triangles: &[[u32; 3]]) -> Vec<Vec3> {
    let mut normals = vec![Vec3::ZERO; positions.len()];
    for t in triangles {
        let [a, b, c] = t.map(|v| positions[v as usize]);
        let n = (b - a).cross(c - a);
        for &v in t {
            normals[v as usize] += n;
        }
    }
    normals.iter().map(|n| n.normalize_or_zero()).collect()
}

/// The normal at a point of a triangle (its `corners`, with barycentric weights `w`): the
/// corners' vertex normals blended.
pub fn normal_at(normals: &[Vec3], corners: [u32; 3], w: [f32; 3]) -> Vec3 {
    (0..3)
        .map(|k| normals[corners[k] as usize] * w[k])
        .sum::<Vec3>()
        .normalize_or_zero()
}
