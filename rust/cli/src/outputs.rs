//! The files a command writes, checked before any work is done: a typo in a folder's name, an
//! output that names the scan itself, or two outputs at one path would otherwise cost a whole
//! estimate and then lose data (`--json scan.obj` replaced the scan, `--json x --csv x` kept
//! only the CSV).

use std::fs;
use std::path::{Path, PathBuf};

use fidmark_core::io::writable_target;

/// An output path of `-` is standard output.
pub fn is_stdout(path: &Path) -> bool {
    path.as_os_str() == "-"
}

/// Where each of `outputs` (the command's flag for it, and its path) is written: the path
/// itself, or the file a symbolic link at it points to (the link is kept, its target written);
/// `-` (standard output) stays `-`, and only one output may be it.
/// Refused: an output at the input's file, two outputs at one file, an output whose folder
/// does not exist, and one that exists but is not a regular file (a folder, a device, a pipe).
pub fn check(input: &Path, outputs: &[(&str, &Path)]) -> Result<Vec<PathBuf>, String> {
    let mut resolved: Vec<PathBuf> = Vec::with_capacity(outputs.len());
    for &(flag, path) in outputs {
        if is_stdout(path) {
            if let Some(before) = outputs[..resolved.len()]
                .iter()
                .position(|o| is_stdout(o.1))
            {
                return Err(format!(
                    "{flag} - and {} - both name standard output; give one of them a file",
                    outputs[before].0
                ));
            }
            resolved.push(path.to_owned());
            continue;
        }
        let target = writable_target(path).map_err(|e| format!("{flag} {e}"))?;
        let folder = match target.parent() {
            Some(folder) if !folder.as_os_str().is_empty() => folder,
            _ => Path::new("."),
        };
        if !folder.is_dir() {
            return Err(format!(
                "{flag} {}: the folder {} does not exist",
                path.display(),
                folder.display()
            ));
        }
        if same_file(&target, input) {
            return Err(format!(
                "{flag} {}: that is the scan being read; give another path",
                path.display()
            ));
        }
        if let Some(before) = resolved
            .iter()
            .position(|other| !is_stdout(other) && same_path(other, &target))
        {
            return Err(format!(
                "{flag} {} and {} {} name the same file; give each its own",
                path.display(),
                outputs[before].0,
                outputs[before].1.display()
            ));
        }
        resolved.push(target);
    }
    Ok(resolved)
}

/// Whether two paths name one existing file (through links and `..`).
fn same_file(a: &Path, b: &Path) -> bool {
    match (fs::canonicalize(a), fs::canonicalize(b)) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    }
}

/// Whether two output paths, which may not exist yet, name one file.
fn same_path(a: &Path, b: &Path) -> bool {
    let absolute = |p: &Path| -> PathBuf {
        let folder = p
            .parent()
            .filter(|f| !f.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        let folder = fs::canonicalize(folder).unwrap_or_else(|_| folder.to_owned());
        folder.join(p.file_name().unwrap_or_default())
    };
    absolute(a) == absolute(b)
}
