//! Helpers shared by the integration tests: locating the shared real captures, which are
//! read from `$TWINFUSE_SHARED_DATA` (required when set; tests skip when it is unset).
#![allow(dead_code)]

use std::path::PathBuf;

/// `$TWINFUSE_SHARED_DATA/<rel>`, or `None` (the caller skips) when the variable is unset.
/// Panics when the variable is set and the file is missing: CI must not skip silently.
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
