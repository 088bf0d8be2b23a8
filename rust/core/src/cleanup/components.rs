//! Step 5: the face is in the large connected pieces (seed eq. 1 keeps only the largest, the
//! component with the most triangles). Hair, ear bits and the odd floating speck are small
//! islands and go. But a depth camera facing a bust sees the chin in front of the neck, and
//! the depth edge there parts the head from the shoulders: the shoulders, the larger piece,
//! would be kept and the face dropped (4 of 5 frontal benchmark scans). So every piece of at
//! least [`LARGE`] of the largest's triangles is kept, and the alignment finds the face among
//! them as it does on a connected bust.

use super::work::Work;

/// A piece is kept when it has at least this fraction of the largest piece's triangles: a
/// head apart from its shoulders has about half of theirs; the islands scanners leave
/// (hair tufts, an ear's rim, specks) have a few percent.
pub const LARGE: f64 = 0.25;
/// And a piece besides the largest has at least this many triangles: a scan that falls apart
/// into triangles or slivers (unwelded, or unreadable) keeps one of them, and the estimate
/// then says the scan is in pieces.
pub const MIN_OTHER_PIECE: u32 = 100;

/// The pieces a component step drops.
pub struct Dropped {
    pub count: usize,
    /// Triangles of the largest of them (0 when none is).
    pub largest: usize,
}

/// Returns the pieces dropped and which triangles to keep.
pub fn large(work: &Work) -> (Dropped, Vec<bool>) {
    let components = work.topology().components();
    let kept = kept_pieces(&components.sizes);
    let keep = components
        .labels
        .iter()
        .map(|&label| (label as usize) < kept)
        .collect();
    let dropped = Dropped {
        count: components.count() - kept,
        largest: components.sizes.get(kept).map_or(0, |&size| size as usize),
    };
    (dropped, keep)
}

/// How many of the pieces (sizes largest first) are large enough to keep.
fn kept_pieces(sizes: &[u32]) -> usize {
    let largest = sizes.first().copied().unwrap_or(0) as f64;
    let others = sizes
        .iter()
        .skip(1)
        .take_while(|&&size| size >= MIN_OTHER_PIECE && size as f64 >= LARGE * largest)
        .count();
    sizes.len().min(1) + others
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pieces_of_a_quarter_of_the_largest_and_a_hundred_triangles_are_kept() {
        assert_eq!(kept_pieces(&[]), 0);
        assert_eq!(kept_pieces(&[10]), 1);
        assert_eq!(kept_pieces(&[650, 350, 20, 3]), 2);
        assert_eq!(kept_pieces(&[1000, 250, 240]), 2);
        assert_eq!(kept_pieces(&[400, 100, 99]), 2);
        assert_eq!(kept_pieces(&[400, 99]), 1);
        // A soup of separate triangles keeps one.
        assert_eq!(kept_pieces(&[1; 500]), 1);
    }
}
