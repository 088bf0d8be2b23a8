//! What the CLI test files share: running the binary, and the ICT FaceKit head.

use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Runs `fidmark ARGS...`: whether it succeeded, its stdout and its stderr.
pub fn fidmark<S: AsRef<OsStr>>(args: &[S]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_fidmark"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into(),
        String::from_utf8_lossy(&out.stderr).into(),
    )
}

/// The ICT FaceKit neutral head (MIT) from ../shared, or None (and a note) where it is absent.
pub fn ict_neutral() -> Option<PathBuf> {
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/ict-facekit/neutral.obj");
    if !path.exists() {
        eprintln!("skipped: ../shared/data/ict-facekit is absent");
        return None;
    }
    Some(path)
}
