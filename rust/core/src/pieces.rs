//! A scan can hold more than one face: two actors side by side, a head beside a cast, a face
//! crop saved with the full head. The cleanup keeps every large piece (and drops the small
//! ones), and the markers land on one face: a piece that could be another face is said, with
//! its size, never dropped or passed over without a word.

use glam::Vec3;

use crate::cleanup::CleanupReport;
use crate::cleanup::components::{LARGE, MIN_OTHER_PIECE};
use crate::topology::Topology;
use crate::transfer::Placed;

/// A piece the cleanup dropped is worth a word from this fraction of the face's piece's
/// triangles: below it are the islands every scanner leaves (hair tufts, an ear's rim,
/// specks), at a few percent; a second face cropped from a larger scan is well over it.
pub const DROPPED_WORTH_SAYING: f64 = 0.1;

/// A piece kept beside the face's is worth a word when it lies at least this fraction of the
/// markers' spread from every marker. Scanners part the neck from the chin, and a depth
/// camera the shoulders from the head, at a shadow: those pieces lie within 0.15 of the
/// markers' spread of the jaw's markers (benchmark's standard and frontal scans); a second
/// actor's face lies a head's width or more away.
pub const APART: f32 = 0.5;

/// What the user should know about the scan's other pieces: each large piece that lies
/// apart from the face the markers are on, and the largest piece the cleanup dropped when it
/// is not a speck. `positions` are the clean scan's, in the space of the markers' points.
pub fn warnings(
    topology: &Topology,
    positions: &[Vec3],
    markers: &[Placed],
    cleanup: Option<&CleanupReport>,
) -> Vec<String> {
    // The usual scan: the cleanup left one piece and dropped none worth a word, and its
    // report says so without a pass over the scan's edges.
    if let Some(report) = cleanup
        && report.output_components == 1
        && (report.largest_piece_removed as u64) < MIN_OTHER_PIECE as u64
    {
        return Vec::new();
    }
    let components = topology.components();
    let Some(face) = piece_of_most(&components.labels, markers) else {
        return Vec::new();
    };
    let face_size = components.sizes[face];
    let candidates: Vec<usize> = (0..components.count())
        .filter(|&label| label != face && is_large_beside(components.sizes[label], face_size))
        .collect();
    let mut said: Vec<String> = Vec::new();
    if !candidates.is_empty() {
        let gaps = gaps_to_markers(
            topology,
            positions,
            &components.labels,
            &candidates,
            markers,
        );
        let spread = spread(markers);
        said.extend(
            candidates
                .into_iter()
                .filter(|&label| gaps[label] >= APART * spread)
                .map(|label| other_piece(components.sizes[label], face_size)),
        );
    }
    if let Some(removed) = cleanup.map(|report| report.largest_piece_removed)
        && removed as f64 >= DROPPED_WORTH_SAYING * face_size as f64
        && removed >= MIN_OTHER_PIECE as usize
    {
        said.push(dropped_piece(removed, face_size));
    }
    said
}

/// The piece (component label) that holds the most markers; None without markers.
fn piece_of_most(labels: &[u32], markers: &[Placed]) -> Option<usize> {
    let mut counts: Vec<usize> = Vec::new();
    for marker in markers {
        let label = labels[marker.point.triangle as usize] as usize;
        if counts.len() <= label {
            counts.resize(label + 1, 0);
        }
        counts[label] += 1;
    }
    // Ties go to the larger piece (the lower label).
    (0..counts.len()).max_by_key(|&label| (counts[label], std::cmp::Reverse(label)))
}

/// For each of the `pieces`, by label, the distance from its nearest vertex to the nearest
/// marker (infinite for the other labels).
fn gaps_to_markers(
    topology: &Topology,
    positions: &[Vec3],
    labels: &[u32],
    pieces: &[usize],
    markers: &[Placed],
) -> Vec<f32> {
    let mut gaps = vec![f32::INFINITY; labels.iter().max().map_or(0, |&l| l as usize + 1)];
    let points: Vec<Vec3> = markers.iter().map(|m| m.point.position).collect();
    for (triangle, &label) in topology.triangles().iter().zip(labels) {
        if !pieces.contains(&(label as usize)) {
            continue;
        }
        let nearest = triangle
            .iter()
            .flat_map(|&v| {
                points
                    .iter()
                    .map(move |p| p.distance(positions[v as usize]))
            })
            .fold(f32::INFINITY, f32::min);
        let gap = &mut gaps[label as usize];
        *gap = gap.min(nearest);
    }
    gaps
}

/// The diagonal of the markers' bounding box: the face's size, in their space.
fn spread(markers: &[Placed]) -> f32 {
    let (low, high) = markers.iter().fold(
        (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
        |(low, high), m| (low.min(m.point.position), high.max(m.point.position)),
    );
    (high - low).length()
}

/// Whether a piece is as large as the cleanup keeps beside the largest one.
fn is_large_beside(size: u32, face_size: u32) -> bool {
    size >= MIN_OTHER_PIECE && size as f64 >= LARGE * face_size as f64
}

fn other_piece(size: u32, face_size: u32) -> String {
    format!(
        "the scan has another separate piece of {size} triangles ({}% of the {face_size} of \
         the piece the markers are on), apart from the face; if it is a second face, \
         estimate it in a file of its own",
        percent(size as f64, face_size as f64)
    )
}

fn dropped_piece(size: usize, face_size: u32) -> String {
    format!(
        "the cleanup dropped a separate piece of {size} triangles ({}% of the {face_size} of \
         the piece the markers are on); if it is a second face, estimate it in a file of its own",
        percent(size as f64, face_size as f64)
    )
}

fn percent(part: f64, whole: f64) -> String {
    format!("{:.0}", 100.0 * part / whole.max(1.0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::surface::SurfacePoint;
    use crate::transfer::Projection;
    use glam::Vec3;

    /// Separate fans of `sizes[p]` triangles round their own centre vertex, fan `p` at
    /// `x = offsets[p]`, of radius 1.
    fn fans(sizes: &[u32], offsets: &[f32]) -> (Vec<Vec3>, Vec<[u32; 3]>) {
        let (mut positions, mut triangles) = (Vec::new(), Vec::new());
        for (&size, &x) in sizes.iter().zip(offsets) {
            let centre = positions.len() as u32;
            positions.push(Vec3::new(x, 0.0, 0.0));
            for k in 0..=size {
                let angle = k as f32 / size as f32 * std::f32::consts::PI;
                positions.push(Vec3::new(x + angle.cos(), angle.sin(), 0.0));
            }
            triangles.extend((0..size).map(|k| [centre, centre + 1 + k, centre + 2 + k]));
        }
        (positions, triangles)
    }

    fn on_triangle(triangle: u32, positions: &[Vec3], triangles: &[[u32; 3]]) -> Placed {
        Placed {
            name: format!("m{triangle}"),
            point: SurfacePoint {
                triangle,
                barycentric: [0.0, 1.0, 0.0],
                position: positions[triangles[triangle as usize][1] as usize],
            },
            confidence: 1.0,
            projection: Projection::Line,
        }
    }

    fn warnings_of(
        sizes: &[u32],
        offsets: &[f32],
        marker_triangles: &[u32],
        removed: usize,
    ) -> Vec<String> {
        let (positions, triangles) = fans(sizes, offsets);
        let topology = Topology::new(positions.len(), &triangles);
        let markers: Vec<Placed> = marker_triangles
            .iter()
            .map(|&t| on_triangle(t, &positions, &triangles))
            .collect();
        let report = CleanupReport {
            largest_piece_removed: removed,
            ..Default::default()
        };
        warnings(&topology, &positions, &markers, Some(&report))
    }

    #[test]
    fn one_piece_and_specks_are_not_worth_a_word() {
        // Markers at both ends of the fan's half circle: a spread of 2.
        assert!(warnings_of(&[1000], &[0.0], &[0, 999], 0).is_empty());
        assert!(warnings_of(&[1000], &[0.0], &[0, 999], 99).is_empty());
        // A piece under a quarter of the face's is not another face.
        assert!(warnings_of(&[1000, 200], &[0.0, 10.0], &[0, 999], 0).is_empty());
    }

    #[test]
    fn a_large_piece_beside_the_face_is_the_neck_not_a_second_face() {
        // 0.5 from the markers' nearest end, a quarter of their spread.
        assert!(warnings_of(&[1000, 800], &[0.0, 2.5], &[0, 999], 0).is_empty());
    }

    #[test]
    fn a_second_face_apart_is_named_with_its_size() {
        // Markers on the smaller piece (triangles 1000..): the larger lies 8 away.
        let said = warnings_of(&[1000, 800], &[10.0, 0.0], &[1000, 1799], 0);
        assert_eq!(said.len(), 1, "{said:?}");
        assert!(said[0].contains("another separate piece of 1000 triangles (125% of the 800"));
    }

    #[test]
    fn a_large_piece_the_cleanup_dropped_is_named_with_its_size() {
        let said = warnings_of(&[1000], &[0.0], &[0, 999], 150);
        assert_eq!(said.len(), 1, "{said:?}");
        assert!(said[0].contains("dropped a separate piece of 150 triangles (15% of the 1000"));
    }
}
