//! Writing files so that a reader never sees half of one, nor a new file beside an old one
//! it belongs with.
//!
//! Each file is written to a hidden sibling (`.name.<pid>.partial`), flushed to the disk,
//! and renamed over the target. A symbolic link at the target is followed (its target is
//! written, the link kept), and what is not a regular file (a folder, a device, a pipe) is
//! refused rather than replaced. A process killed mid-write leaves its partial file behind;
//! the next write to that target removes it.

use std::fs;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::error::FileError;

/// Writes `fill`'s bytes to `path`, whole or not at all.
pub fn write_atomically(
    path: &Path,
    fill: impl FnOnce(&mut BufWriter<fs::File>) -> std::io::Result<()>,
) -> Result<(), FileError> {
    let target = writable_target(path)?;
    let partial = write_partial(&target, fill).map_err(|source| io_error(path, source))?;
    fs::rename(&partial, &target).map_err(|source| {
        let _ = fs::remove_file(&partial);
        io_error(path, source)
    })
}

/// Writes several files that belong together (a report and its table): every one is
/// written and flushed before any is renamed into place, and they are renamed in the order
/// given, so a run stopped at any point leaves all the old files, or the first ones new and
/// the rest old, never a file cut short. A reader that must know the files are of one run
/// checks what the last one says of the others (fidmark's JSON names its CSV's digest).
pub fn write_together(files: &[(&Path, &[u8])]) -> Result<(), FileError> {
    let mut targets = Vec::with_capacity(files.len());
    for &(path, _) in files {
        targets.push(writable_target(path)?);
    }
    let mut partials: Vec<PathBuf> = Vec::with_capacity(files.len());
    let forget = |partials: &[PathBuf]| {
        for partial in partials {
            let _ = fs::remove_file(partial);
        }
    };
    for (&(path, bytes), target) in files.iter().zip(&targets) {
        match write_partial(target, |out| out.write_all(bytes)) {
            Ok(partial) => partials.push(partial),
            Err(source) => {
                forget(&partials);
                return Err(io_error(path, source));
            }
        }
    }
    for (at, ((path, _), (partial, target))) in
        files.iter().zip(partials.iter().zip(&targets)).enumerate()
    {
        if let Err(source) = fs::rename(partial, target) {
            forget(&partials[at..]);
            return Err(io_error(path, source));
        }
    }
    Ok(())
}

/// Where a write to `path` lands: the file a symbolic link there points to (followed to
/// its end, to a file that may not exist yet), or the path itself.
pub fn write_target(path: &Path) -> PathBuf {
    let mut path = path.to_owned();
    // A loop of links ends here, and the write then fails naming it.
    for _ in 0..MAX_LINKS {
        // Fails for anything but a link.
        let Ok(next) = fs::read_link(&path) else {
            break;
        };
        path = match path.parent() {
            Some(folder) => folder.join(next),
            None => next,
        };
    }
    path
}

/// Links followed at most (as many as Linux follows).
const MAX_LINKS: usize = 40;

/// The write target of `path` ([`write_target`]), refused when something other than a
/// regular file is there.
pub fn writable_target(path: &Path) -> Result<PathBuf, FileError> {
    let target = write_target(path);
    match fs::metadata(&target) {
        Ok(metadata) if !metadata.is_file() => Err(FileError::NotAFile { path: path.into() }),
        _ => Ok(target),
    }
}

/// Fills this process's partial sibling of `target` and flushes it to the disk; returns it.
fn write_partial(
    target: &Path,
    fill: impl FnOnce(&mut BufWriter<fs::File>) -> std::io::Result<()>,
) -> std::io::Result<PathBuf> {
    remove_stale_partials(target);
    let partial = partial_sibling(target, std::process::id());
    let written = (|| {
        let mut out = BufWriter::new(fs::File::create(&partial)?);
        fill(&mut out)?;
        out.flush()?;
        out.get_ref().sync_all()
    })();
    match written {
        Ok(()) => Ok(partial),
        Err(error) => {
            let _ = fs::remove_file(&partial);
            Err(error)
        }
    }
}

fn partial_sibling(target: &Path, pid: u32) -> PathBuf {
    target.with_file_name(format!(".{}.{pid}.partial", file_name(target)))
}

fn file_name(path: &Path) -> String {
    path.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// Removes the partial files of `target` that writers which no longer run left behind (a
/// killed run). A live writer's partial file is left alone: two processes may write one
/// target at once, and the last rename wins.
fn remove_stale_partials(target: &Path) {
    let folder = match target.parent() {
        Some(folder) if !folder.as_os_str().is_empty() => folder,
        _ => Path::new("."),
    };
    let Ok(entries) = fs::read_dir(folder) else {
        return;
    };
    let prefix = format!(".{}.", file_name(target));
    for entry in entries.flatten() {
        let name = entry.file_name();
        let Some(pid) = name
            .to_str()
            .and_then(|n| n.strip_prefix(&prefix))
            .and_then(|rest| rest.strip_suffix(".partial"))
            .and_then(|pid| pid.parse::<u32>().ok())
        else {
            continue;
        };
        if pid != std::process::id() && !is_running(pid, &entry.path()) {
            let _ = fs::remove_file(entry.path());
        }
    }
}

/// Whether process `pid` may still be writing `partial`: where the system lists its
/// processes in /proc, whether it is listed; elsewhere, whether the file changed in the
/// last day.
fn is_running(pid: u32, partial: &Path) -> bool {
    if Path::new("/proc/self").exists() {
        return Path::new(&format!("/proc/{pid}")).exists();
    }
    let age = fs::metadata(partial)
        .and_then(|m| m.modified())
        .ok()
        .and_then(|modified| modified.elapsed().ok());
    age.is_none_or(|age| age.as_secs() < STALE_AFTER_SECONDS)
}

const STALE_AFTER_SECONDS: u64 = 24 * 60 * 60;

fn io_error(path: &Path, source: std::io::Error) -> FileError {
    FileError::Io {
        action: "write",
        path: path.into(),
        source,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(folder: &Path) -> Vec<String> {
        let mut names: Vec<String> = fs::read_dir(folder)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        names
    }

    #[test]
    fn a_failed_write_leaves_the_old_file_and_no_partial_one() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("out.json");
        fs::write(&target, "old").unwrap();
        let failed = write_atomically(&target, |out| {
            out.write_all(b"half of the new")?;
            Err(std::io::Error::other("disk full"))
        });
        assert!(failed.is_err());
        assert_eq!(fs::read_to_string(&target).unwrap(), "old");
        assert_eq!(names(dir.path()), ["out.json"]);
    }

    #[test]
    fn a_killed_writers_partial_file_is_removed_by_the_next_write() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("out.json");
        // No process has a pid this large (Linux's limit is 2^22).
        let stale = partial_sibling(&target, 4_000_000_000);
        let other = dir.path().join(".other.json.4000000000.partial");
        fs::write(&stale, "left by a killed run").unwrap();
        fs::write(&other, "another target's").unwrap();
        write_atomically(&target, |out| out.write_all(b"new")).unwrap();
        assert_eq!(fs::read_to_string(&target).unwrap(), "new");
        let mut expected = vec![".other.json.4000000000.partial", "out.json"];
        if !Path::new("/proc/self").exists() {
            // Without /proc only day-old partial files are stale.
            expected.insert(0, ".out.json.4000000000.partial");
        }
        assert_eq!(names(dir.path()), expected);
    }

    #[test]
    fn a_link_is_followed_and_kept_and_what_is_no_file_refused() {
        let dir = tempfile::tempdir().unwrap();
        let real = dir.path().join("real.json");
        let link = dir.path().join("link.json");
        #[cfg(unix)]
        {
            std::os::unix::fs::symlink("real.json", &link).unwrap();
            write_atomically(&link, |out| out.write_all(b"through the link")).unwrap();
            assert!(
                fs::symlink_metadata(&link)
                    .unwrap()
                    .file_type()
                    .is_symlink()
            );
            assert_eq!(fs::read_to_string(&real).unwrap(), "through the link");
        }
        let err = write_atomically(dir.path(), |out| out.write_all(b"x")).unwrap_err();
        assert!(
            err.to_string().contains("exists and is not a regular file"),
            "{err}"
        );
    }

    #[test]
    fn files_written_together_are_renamed_in_order_after_all_are_written() {
        let dir = tempfile::tempdir().unwrap();
        let (csv, json) = (dir.path().join("m.csv"), dir.path().join("m.json"));
        fs::write(&csv, "old csv").unwrap();
        fs::write(&json, "old json").unwrap();
        // The second can not be written (its folder is missing): the first stays old too.
        let missing = dir.path().join("missing").join("m.json");
        let failed = write_together(&[(&csv, b"new csv"), (&missing, b"new json")]);
        assert!(failed.is_err());
        assert_eq!(fs::read_to_string(&csv).unwrap(), "old csv");
        assert_eq!(names(dir.path()), ["m.csv", "m.json"]);
        write_together(&[(&csv, b"new csv"), (&json, b"new json")]).unwrap();
        assert_eq!(fs::read_to_string(&csv).unwrap(), "new csv");
        assert_eq!(fs::read_to_string(&json).unwrap(), "new json");
        assert_eq!(names(dir.path()), ["m.csv", "m.json"]);
    }
}
