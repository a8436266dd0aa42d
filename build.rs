//! Build script: a hash of the crate's sources, so that the cache of analyses and plans
//! (`src/cache.rs`) never serves a result made by other code than the binary's own.

use std::hash::{Hash, Hasher};
use std::path::{Path, PathBuf};

fn files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() {
            files(&p, out);
        } else {
            out.push(p);
        }
    }
}

fn main() {
    println!("cargo:rerun-if-changed=src");
    let mut all = Vec::new();
    files(Path::new("src"), &mut all);
    all.sort();
    // SipHash with fixed keys: the same sources give the same hash on every build.
    let mut h = std::hash::DefaultHasher::new();
    for p in &all {
        p.to_string_lossy().hash(&mut h);
        std::fs::read(p).unwrap_or_default().hash(&mut h);
    }
    println!("cargo:rustc-env=DANCED_SOURCE_HASH={:016x}", h.finish());
}
