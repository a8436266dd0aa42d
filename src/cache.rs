//! A content-addressed on-disk cache of song analyses, plans and trajectories, so that a second
//! start of the same dance skips the slow work.
//!
//! The cache knows bytes and serde values, not the stages it serves: a stage keys its result and
//! encodes it (see [`crate::dance`]), the cache wraps it.
//!
//! A key is the blake3 hash of everything the result depends on (song bytes, library files, robot
//! file, algorithm, seed, frame rate, the crate version and a hash of its sources, so that a
//! rebuilt binary never reuses what other code made), built with [`KeyBuilder`]. Entries live
//! under `$DANCED_CACHE_DIR`, else `$XDG_CACHE_HOME/danced`, else `~/.cache/danced`, one file per
//! entry (`<kind>/<key>.bin`), written atomically (a temporary file renamed into place) and
//! checked on read (a blake3 of the payload in the header): a damaged entry is a miss, never a
//! wrong answer.

use serde::de::DeserializeOwned;
use serde::Serialize;
use std::io::Write;
use std::path::{Path, PathBuf};
use thiserror::Error;

const MAGIC: &[u8; 8] = b"DNCDCH01";

/// What went wrong reading inputs for a key or writing an entry.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum CacheError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("cache entry {kind}/{key}: cannot encode: {detail}")]
    Encode {
        kind: String,
        key: String,
        detail: String,
    },
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> CacheError + '_ {
    move |source| CacheError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// A cache key: the blake3 hash of a result's inputs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Key(pub [u8; 32]);

impl Key {
    /// Lower-case hex.
    pub fn hex(&self) -> String {
        blake3::Hash::from(self.0).to_hex().to_string()
    }
}

impl std::fmt::Display for Key {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.hex()[..16])
    }
}

/// Builds a key from labelled inputs (each length-prefixed, so inputs cannot run together).
#[derive(Clone, Debug)]
pub struct KeyBuilder(blake3::Hasher);

impl KeyBuilder {
    /// A key for results of kind `kind` made by this version of danced.
    pub fn new(kind: &str) -> Self {
        let mut b = KeyBuilder(blake3::Hasher::new());
        b = b
            .str("kind", kind)
            .str("version", env!("CARGO_PKG_VERSION"))
            .str("sources", env!("DANCED_SOURCE_HASH"));
        b
    }
    /// Adds bytes.
    pub fn bytes(mut self, label: &str, data: &[u8]) -> Self {
        for part in [label.as_bytes(), data] {
            self.0.update(&(part.len() as u64).to_le_bytes());
            self.0.update(part);
        }
        self
    }
    pub fn str(self, label: &str, s: &str) -> Self {
        self.bytes(label, s.as_bytes())
    }
    pub fn u64(self, label: &str, v: u64) -> Self {
        self.bytes(label, &v.to_le_bytes())
    }
    pub fn f64(self, label: &str, v: f64) -> Self {
        self.bytes(label, &v.to_bits().to_le_bytes())
    }
    /// Adds another key (a result that depends on an earlier one).
    pub fn key(self, label: &str, k: &Key) -> Self {
        self.bytes(label, &k.0)
    }
    /// Adds a file's contents (not its name or date).
    pub fn file(self, label: &str, path: &Path) -> Result<Self, CacheError> {
        let data = std::fs::read(path).map_err(io_err(path))?;
        Ok(self.bytes(label, &data))
    }
    /// Adds every regular file under `dir` (recursively, in name order): relative path and contents.
    pub fn dir(mut self, label: &str, dir: &Path) -> Result<Self, CacheError> {
        let mut files = Vec::new();
        collect(dir, dir, &mut files)?;
        files.sort();
        self = self.u64(label, files.len() as u64);
        for rel in files {
            let p = dir.join(&rel);
            self = self.str("path", &rel.to_string_lossy()).file("file", &p)?;
        }
        Ok(self)
    }
    pub fn finish(&self) -> Key {
        Key(*self.0.finalize().as_bytes())
    }
}

fn collect(root: &Path, dir: &Path, out: &mut Vec<PathBuf>) -> Result<(), CacheError> {
    for e in std::fs::read_dir(dir).map_err(io_err(dir))? {
        let e = e.map_err(io_err(dir))?;
        let p = e.path();
        let ft = e.file_type().map_err(io_err(&p))?;
        if ft.is_dir() {
            collect(root, &p, out)?;
        } else if ft.is_file() || (ft.is_symlink() && p.is_file()) {
            out.push(p.strip_prefix(root).unwrap_or(&p).to_path_buf());
        }
    }
    Ok(())
}

/// The cache folder and its entries.
#[derive(Clone, Debug)]
pub struct Cache {
    dir: PathBuf,
}

impl Cache {
    /// A cache in `dir` (created on the first write).
    pub fn at(dir: impl Into<PathBuf>) -> Cache {
        Cache { dir: dir.into() }
    }

    /// `$DANCED_CACHE_DIR`, else `$XDG_CACHE_HOME/danced`, else `$HOME/.cache/danced`.
    pub fn default_dir() -> Option<PathBuf> {
        let var = |k: &str| {
            std::env::var_os(k)
                .filter(|v| !v.is_empty())
                .map(PathBuf::from)
        };
        var("DANCED_CACHE_DIR")
            .or_else(|| var("XDG_CACHE_HOME").map(|d| d.join("danced")))
            .or_else(|| var("HOME").map(|h| h.join(".cache").join("danced")))
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }

    fn path(&self, kind: &str, key: &Key) -> PathBuf {
        self.dir.join(kind).join(format!("{}.bin", key.hex()))
    }

    /// The payload of an entry, if present and intact.
    pub fn get(&self, kind: &str, key: &Key) -> Option<Vec<u8>> {
        let path = self.path(kind, key);
        let data = std::fs::read(&path).ok()?;
        if data.len() < 40 || &data[..8] != MAGIC {
            tracing::warn!(
                "cache entry {} is damaged (bad header): ignored",
                path.display()
            );
            return None;
        }
        let payload = &data[40..];
        if blake3::hash(payload).as_bytes() != &data[8..40] {
            tracing::warn!(
                "cache entry {} is damaged (checksum): ignored",
                path.display()
            );
            return None;
        }
        Some(payload.to_vec())
    }

    /// Stores an entry atomically; returns its path.
    pub fn put(&self, kind: &str, key: &Key, payload: &[u8]) -> Result<PathBuf, CacheError> {
        let path = self.path(kind, key);
        let dir = path.parent().unwrap_or(&self.dir).to_path_buf();
        std::fs::create_dir_all(&dir).map_err(io_err(&dir))?;
        let tmp = dir.join(format!(".{}.{}.tmp", key.hex(), std::process::id()));
        let write = || -> std::io::Result<()> {
            let mut f = std::fs::File::create(&tmp)?;
            f.write_all(MAGIC)?;
            f.write_all(blake3::hash(payload).as_bytes())?;
            f.write_all(payload)?;
            f.sync_all()?;
            std::fs::rename(&tmp, &path)
        };
        write().map_err(|e| {
            let _ = std::fs::remove_file(&tmp);
            CacheError::Io {
                path: path.clone(),
                source: e,
            }
        })?;
        Ok(path)
    }

    /// A JSON entry, if present, intact and of the expected shape.
    pub fn get_json<T: DeserializeOwned>(&self, kind: &str, key: &Key) -> Option<T> {
        let data = self.get(kind, key)?;
        match serde_json::from_slice(&data) {
            Ok(v) => Some(v),
            Err(e) => {
                tracing::warn!("cache entry {kind}/{key} does not parse ({e}): ignored");
                None
            }
        }
    }

    pub fn put_json<T: Serialize>(
        &self,
        kind: &str,
        key: &Key,
        value: &T,
    ) -> Result<PathBuf, CacheError> {
        let data = serde_json::to_vec(value).map_err(|e| CacheError::Encode {
            kind: kind.into(),
            key: key.hex(),
            detail: e.to_string(),
        })?;
        self.put(kind, key, &data)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_change_with_any_input_and_not_otherwise() {
        let a = KeyBuilder::new("plan")
            .str("algorithm", "greedy")
            .u64("seed", 1)
            .finish();
        let b = KeyBuilder::new("plan")
            .str("algorithm", "greedy")
            .u64("seed", 1)
            .finish();
        let c = KeyBuilder::new("plan")
            .str("algorithm", "greedy")
            .u64("seed", 2)
            .finish();
        let d = KeyBuilder::new("beats")
            .str("algorithm", "greedy")
            .u64("seed", 1)
            .finish();
        // Length prefixes: "ab"+"c" is not "a"+"bc".
        let e = KeyBuilder::new("x").str("ab", "c").finish();
        let f = KeyBuilder::new("x").str("a", "bc").finish();
        assert_eq!(a, b);
        assert_ne!(a, c);
        assert_ne!(a, d);
        assert_ne!(e, f);
        assert_eq!(a.hex().len(), 64);
    }

    #[test]
    fn entries_round_trip_and_damage_is_a_miss() {
        let tmp = tempfile::tempdir().unwrap();
        let cache = Cache::at(tmp.path().join("c"));
        let k = KeyBuilder::new("t").str("x", "1").finish();
        assert_eq!(cache.get("beats", &k), None);
        let path = cache.put_json("beats", &k, &vec![1.5f64, 2.5]).unwrap();
        assert_eq!(
            cache.get_json::<Vec<f64>>("beats", &k),
            Some(vec![1.5, 2.5])
        );
        assert_eq!(
            cache.get_json::<String>("beats", &k),
            None,
            "wrong shape is a miss"
        );
        // Flip a payload byte: the checksum catches it.
        let mut raw = std::fs::read(&path).unwrap();
        let last = raw.len() - 1;
        raw[last] ^= 0x55;
        std::fs::write(&path, &raw).unwrap();
        assert_eq!(cache.get("beats", &k), None);
        // Truncated header.
        std::fs::write(&path, b"DNCD").unwrap();
        assert_eq!(cache.get("beats", &k), None);
    }

    #[test]
    fn a_trajectory_round_trips_through_an_entry() {
        let t = crate::retarget::Trajectory::from_angles(
            100.0,
            3,
            (0..300).map(|i| (i as f64 * 0.37).sin()).collect(),
        )
        .unwrap();
        let tmp = tempfile::tempdir().unwrap();
        let cache = Cache::at(tmp.path());
        let k = KeyBuilder::new("trajectory").finish();
        cache.put("trajectory", &k, &t.to_bytes()).unwrap();
        let back = crate::retarget::Trajectory::from_bytes(&cache.get("trajectory", &k).unwrap());
        assert_eq!(back, Some(t));
    }

    #[test]
    fn a_library_key_covers_names_and_contents() {
        let tmp = tempfile::tempdir().unwrap();
        let d = tmp.path();
        std::fs::create_dir(d.join("sub")).unwrap();
        std::fs::write(d.join("a.bvh"), "one").unwrap();
        std::fs::write(d.join("sub/b.bvh"), "two").unwrap();
        let k1 = KeyBuilder::new("lib").dir("library", d).unwrap().finish();
        assert_eq!(
            k1,
            KeyBuilder::new("lib").dir("library", d).unwrap().finish()
        );
        std::fs::write(d.join("sub/b.bvh"), "two!").unwrap();
        let k2 = KeyBuilder::new("lib").dir("library", d).unwrap().finish();
        assert_ne!(k1, k2);
        std::fs::rename(d.join("a.bvh"), d.join("c.bvh")).unwrap();
        assert_ne!(
            k2,
            KeyBuilder::new("lib").dir("library", d).unwrap().finish()
        );
        let e = KeyBuilder::new("lib")
            .dir("library", &d.join("missing"))
            .unwrap_err();
        assert!(e.to_string().contains("missing"), "{e}");
    }
}
