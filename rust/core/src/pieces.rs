//! A scan can hold more than one face: two actors side by side, a head beside a cast, a face
//! crop saved with the full head. The cleanup keeps every large piece (and drops the small
//! ones), and the markers land on one face: a piece that could be another face is said, with
//! its size, never dropped or passed over without a word.

use crate::cleanup::components::{LARGE, MIN_OTHER_PIECE};
use crate::cleanup::CleanupReport;
use crate::topology::Topology;
use crate::transfer::Placed;

/// A piece the cleanup dropped is worth a word from this fraction of the face's piece's
/// triangles: below it are the islands every scanner leaves (hair tufts, an ear's rim,
/// specks), at a few percent; a second face cropped from a larger scan is well over it.
pub const DROPPED_WORTH_SAYING: f64 = 0.1;

/// What the user should know about the scan's other pieces: each large piece besides the one
/// the markers are on, and the largest piece the cleanup dropped when it is not a speck.
pub fn warnings(
    topology: &Topology,
    markers: &[Placed],
    cleanup: Option<&CleanupReport>,
) -> Vec<String> {
    let components = topology.components();
    let Some(face) = piece_of_most(&components.labels, markers) else {
        return Vec::new();
    };
    let face_size = components.sizes[face];
    let mut said: Vec<String> = components
        .sizes
        .iter()
        .enumerate()
        .filter(|&(label, &size)| label != face && is_large_beside(size, face_size))
        .map(|(_, &size)| other_piece(size, face_size))
        .collect();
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

/// Whether a piece is as large as the cleanup keeps beside the largest one.
fn is_large_beside(size: u32, face_size: u32) -> bool {
    size >= MIN_OTHER_PIECE && size as f64 >= LARGE * face_size as f64
}

fn other_piece(size: u32, face_size: u32) -> String {
    format!(
        "the scan has another separate piece of {size} triangles ({}% of the {face_size} of \
         the piece the markers are on) that got no markers; if it is a second face, estimate \
         it in a file of its own",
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

    /// `pieces` separate fans, fan `p` of `sizes[p]` triangles round its own centre vertex.
    fn fans(sizes: &[u32]) -> (usize, Vec<[u32; 3]>) {
        let mut triangles = Vec::new();
        let mut next = 0u32;
        for &size in sizes {
            let centre = next;
            for k in 0..size {
                triangles.push([centre, centre + 1 + k, centre + 2 + k]);
            }
            next += size + 2;
        }
        (next as usize, triangles)
    }

    fn on_triangle(triangle: u32) -> Placed {
        Placed {
            name: format!("m{triangle}"),
            point: SurfacePoint {
                triangle,
                barycentric: [1.0, 0.0, 0.0],
                position: Vec3::ZERO,
            },
            confidence: 1.0,
            projection: Projection::Line,
        }
    }

    fn warnings_of(sizes: &[u32], marker_triangles: &[u32], removed: usize) -> Vec<String> {
        let (vertices, triangles) = fans(sizes);
        let topology = Topology::new(vertices, &triangles);
        let markers: Vec<Placed> = marker_triangles.iter().map(|&t| on_triangle(t)).collect();
        let report = CleanupReport {
            largest_piece_removed: removed,
            ..Default::default()
        };
        warnings(&topology, &markers, Some(&report))
    }

    #[test]
    fn one_piece_and_specks_are_not_worth_a_word() {
        assert!(warnings_of(&[1000], &[0, 5], 0).is_empty());
        assert!(warnings_of(&[1000], &[0, 5], 99).is_empty());
        // A piece under a quarter of the face's is not another face kept.
        assert!(warnings_of(&[1000, 200], &[0, 5], 0).is_empty());
    }

    #[test]
    fn a_second_face_kept_is_named_with_its_size() {
        // Markers on the smaller piece (triangles 1000..): the larger got none.
        let said = warnings_of(&[1000, 800], &[1000, 1001, 3], 0);
        assert_eq!(said.len(), 1, "{said:?}");
        assert!(said[0].contains("another separate piece of 1000 triangles (125% of the 800"));
    }

    #[test]
    fn a_large_piece_the_cleanup_dropped_is_named_with_its_size() {
        let said = warnings_of(&[1000], &[0], 150);
        assert_eq!(said.len(), 1, "{said:?}");
        assert!(said[0].contains("dropped a separate piece of 150 triangles (15% of the 1000"));
    }
}
