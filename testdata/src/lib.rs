//! Test-only helper shared by every crate of the workspace: where the real captures of
//! `../shared/data` are. CI sets `TWINFUSE_SHARED_DATA`, so a missing file there is a failure;
//! on a fresh machine without it the tests that need those files skip with a message.

use std::path::PathBuf;

/// `$TWINFUSE_SHARED_DATA/<rel>`, or `None` (the caller skips) when the variable is unset.
///
/// # Panics
/// When the variable is set and `rel` does not exist under it: CI must never skip silently.
pub fn shared_data(rel: &str) -> Option<PathBuf> {
    let Some(root) = std::env::var_os("TWINFUSE_SHARED_DATA") else {
        eprintln!("TWINFUSE_SHARED_DATA unset: skipping the part of this test that needs {rel}");
        return None;
    };
    let path = PathBuf::from(root).join(rel);
    assert!(
        path.exists(),
        "TWINFUSE_SHARED_DATA is set but {} is missing",
        path.display()
    );
    Some(path)
}
