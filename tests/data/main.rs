//! The data suite: tests that read real third-party data from `../shared/data/` (never copied into
//! the repository). Run with `cargo test --features shared-data --test data`. Every test here fails,
//! naming what is missing, when that folder is absent: none passes silently.

use std::path::PathBuf;

mod beats;
mod bus;
mod mocap;
mod retarget;
mod synth;

/// `../shared/data/<rel>`, or a panic that says what is missing. `DANCED_SHARED_DATA` overrides
/// the folder.
pub fn shared(rel: &str) -> PathBuf {
    let root = std::env::var_os("DANCED_SHARED_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data"));
    let p = root.join(rel);
    assert!(
        p.exists(),
        "the data suite needs {} (the shared data folder beside the repository, or DANCED_SHARED_DATA)",
        p.display()
    );
    p
}
