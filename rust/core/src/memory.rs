//! Room for the work, checked before it starts. Rust ends the process when an allocation
//! fails, and in Python that is the interpreter, in Blender the artist's unsaved scene. The
//! stages allocate as they go (hundreds of arrays the size of the scan), so instead of making
//! each allocation fallible, the need is compared, up front, with what the process may have:
//! a scan that cannot fit gets an error saying how much it needs.
//!
//! What the estimate needs grows with the scan's triangles: a peak of about
//! [`BASE`] + [`PER_TRIANGLE`] bytes each, resident (measured with the command: 156 MB at
//! 170k triangles, 289 MB at 455k, 647 MB at 1.67M). Under an address-space limit
//! (`ulimit -v`) the allocator's reservations count too, so that limit must hold
//! [`ADDRESS_SPACE`] times the need and more. Asking the allocator for the whole need at once does not tell: mimalloc reserves
//! address space ahead of use and gives way under a limit, so the answer depends on what it
//! happened to hold.
//!
//! The limits read (Linux): the address-space limit, the memory limit of the process's
//! control group (a container's), and the memory the system has available with its swap.
//! Elsewhere nothing is checked.

use thiserror::Error;

/// Resident bytes of an estimate besides the scan: the template, the program.
pub const BASE: u64 = 100 << 20;
/// Peak resident bytes of an estimate per triangle of the scan.
pub const PER_TRIANGLE: u64 = 330;
/// An address-space limit must hold this many times the resident need, and
/// [`ADDRESS_SPACE_BASE`] more: the program's own reservations (measured under `ulimit -v`:
/// 170k triangles aborted under 293 MB and a 455k under 390 MB, 1.67M under 830 MB).
pub const ADDRESS_SPACE: f64 = 1.4;
pub const ADDRESS_SPACE_BASE: u64 = 150 << 20;

/// The scan needs more memory than this process may have.
#[derive(Clone, Debug, PartialEq, Eq, Error)]
#[error(
    "{what} needs about {} MB of memory, and {why}; close other programs, raise the limit, \
     or decimate the scan (a face needs no more than a million triangles)",
    megabytes(*needed)
)]
pub struct OutOfMemory {
    /// The work: "the estimate of a scan of N triangles", "reading this N MB file".
    pub what: String,
    /// Bytes.
    pub needed: u64,
    pub why: String,
}

fn megabytes(bytes: u64) -> u64 {
    bytes.div_ceil(1 << 20)
}

/// The resident bytes work on `triangles` needs at its peak.
pub fn need(triangles: usize) -> u64 {
    BASE.saturating_add(PER_TRIANGLE.saturating_mul(triangles as u64))
}

/// Checks that the process may have what work on `triangles` needs.
pub fn check_room(triangles: usize) -> Result<(), OutOfMemory> {
    check_against(triangles, &Limits::of_this_process())
}

/// Peak resident bytes of reading a mesh file, per byte of it: the file, its mesh and its
/// triangulation (measured: a 31.7 MB binary PLY of 1.67M triangles peaks at 349 MB with
/// `fidmark info`, its 67.9 MB OBJ at 359 MB).
pub const READ_PER_BINARY_BYTE: u64 = 10;
pub const READ_PER_TEXT_BYTE: u64 = 5;

/// Checks that the process may have what reading a file of `bytes` needs.
pub fn check_room_to_read(bytes: u64, binary: bool) -> Result<(), OutOfMemory> {
    let per_byte = if binary {
        READ_PER_BINARY_BYTE
    } else {
        READ_PER_TEXT_BYTE
    };
    let needed = BASE.saturating_add(per_byte.saturating_mul(bytes));
    let what = format!("reading this {} MB file", megabytes(bytes));
    check_need(what, needed, &Limits::of_this_process())
}

/// Peak resident bytes of building a mesh from arrays, per corner (a quad's 4, a triangle's
/// 3): the arrays' copies, the polygons and their triangulation.
pub const BUILD_PER_CORNER: u64 = 40;

/// Checks that the process may have what building a mesh of `corners` needs.
pub fn check_room_to_build(corners: usize) -> Result<(), OutOfMemory> {
    let needed = BASE.saturating_add(BUILD_PER_CORNER.saturating_mul(corners as u64));
    let what = format!("a mesh of {corners} polygon corners");
    check_need(what, needed, &Limits::of_this_process())
}

/// What the process may have, in bytes; None where there is no limit or it cannot be read.
#[derive(Clone, Copy, Debug, Default)]
struct Limits {
    address_space: Option<u64>,
    group_room: Option<u64>,
    available: Option<u64>,
}

fn check_against(triangles: usize, limits: &Limits) -> Result<(), OutOfMemory> {
    let what = format!("work on a scan of {triangles} triangles");
    check_need(what, need(triangles), limits)
}

fn check_need(what: String, needed: u64, limits: &Limits) -> Result<(), OutOfMemory> {
    let refuse = |why: String| Err(OutOfMemory { what, needed, why });
    if let Some(limit) = limits.address_space
        && (limit as f64) < ADDRESS_SPACE * needed as f64 + ADDRESS_SPACE_BASE as f64
    {
        return refuse(format!(
            "the process may have {} MB of address space (ulimit -v)",
            megabytes(limit)
        ));
    }
    if let Some(room) = limits.group_room
        && room < needed
    {
        return refuse(format!(
            "the memory limit of the process's group (its container) leaves {} MB",
            megabytes(room)
        ));
    }
    if let Some(available) = limits.available
        && available < needed
    {
        return refuse(format!(
            "the system has {} MB available, its swap included",
            megabytes(available)
        ));
    }
    Ok(())
}

impl Limits {
    fn of_this_process() -> Self {
        Self {
            address_space: address_space_limit(),
            group_room: room_in_group_limit(),
            available: available_memory(),
        }
    }
}

/// The soft address-space limit, from /proc/self/limits ("Max address space  N  M  bytes").
fn address_space_limit() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/self/limits").ok()?;
    let line = text.lines().find(|l| l.starts_with("Max address space"))?;
    line.split_whitespace().nth(3)?.parse().ok() // "unlimited" does not parse
}

/// What the process's control group (cgroup v2) still allows, when it has a limit. There
/// the kernel does not refuse an allocation but kills the process when its pages are used;
/// only the limit, read beforehand, can tell.
fn room_in_group_limit() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/self/cgroup").ok()?;
    let path = text.lines().find_map(|line| line.strip_prefix("0::"))?;
    let group = std::path::Path::new("/sys/fs/cgroup").join(path.trim_start_matches('/'));
    let read = |name: &str| std::fs::read_to_string(group.join(name)).ok();
    let limit: u64 = read("memory.max")?.trim().parse().ok()?; // "max": no limit
    let used: u64 = read("memory.current")?.trim().parse().ok()?;
    Some(limit.saturating_sub(used))
}

/// MemAvailable plus SwapFree, from /proc/meminfo.
fn available_memory() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let kilobytes = |key: &str| -> Option<u64> {
        let line = text.lines().find(|l| l.starts_with(key))?;
        line.split_whitespace().nth(1)?.parse().ok()
    };
    Some((kilobytes("MemAvailable:")? + kilobytes("SwapFree:").unwrap_or(0)) * 1024)
}

#[cfg(test)]
mod tests {
    use super::*;

    const GB: u64 = 1 << 30;

    #[test]
    fn each_limit_refuses_a_scan_too_large_for_it_and_says_which() {
        let million = 1_000_000;
        // 5M triangles under a 1 GB address-space limit (the process aborted before).
        let limits = Limits {
            address_space: Some(GB),
            ..Default::default()
        };
        let err = check_against(5 * million, &limits).unwrap_err();
        assert_eq!(err.needed, need(5 * million));
        let message = err.to_string();
        assert!(
            message.starts_with("work on a scan of 5000000 triangles needs about 1674 MB"),
            "{message}"
        );
        assert!(
            message.contains("1024 MB of address space (ulimit -v)"),
            "{message}"
        );
        // 1.67M triangles run under 1.2 GB: they are let through.
        let roomy = Limits {
            address_space: Some(GB * 6 / 5),
            ..Default::default()
        };
        check_against(1_666_797, &roomy).unwrap();
        let group = Limits {
            group_room: Some(GB / 2),
            ..Default::default()
        };
        let err = check_against(2 * million, &group).unwrap_err().to_string();
        assert!(err.contains("its container) leaves 512 MB"), "{err}");
        let system = Limits {
            available: Some(GB / 4),
            ..Default::default()
        };
        let err = check_against(million, &system).unwrap_err().to_string();
        assert!(err.contains("the system has 256 MB available"), "{err}");
        check_against(100 * million, &Limits::default()).unwrap();
    }

    #[test]
    fn an_ordinary_scan_has_room_here() {
        check_room(200_000).unwrap();
    }
}
