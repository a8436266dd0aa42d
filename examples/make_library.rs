//! Generates the default motion library `config/library/` from its keyframe descriptions
//! `config/library/figures.toml`: one BVH file per figure, the settings `library.toml` and the
//! index `index.toml`.
//!
//! `cargo run --example make_library` writes the files; `-- --check` only compares them with what
//! is committed and fails when they differ; `-- --dir D` uses another folder.

#[path = "make_library/mod.rs"]
mod generator;

use std::path::PathBuf;

use anyhow::{bail, Context};

fn main() -> anyhow::Result<()> {
    let mut dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("config/library");
    let mut check = false;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--check" => check = true,
            "--dir" => dir = args.next().context("--dir needs a folder")?.into(),
            other => bail!("unknown argument `{other}` (expected --check or --dir DIR)"),
        }
    }
    let src = dir.join("figures.toml");
    let text =
        std::fs::read_to_string(&src).with_context(|| format!("reading {}", src.display()))?;
    let out = generator::generate(&text).with_context(|| format!("in {}", src.display()))?;
    let mut stale = Vec::new();
    for (name, body) in out.files() {
        let path = dir.join(&name);
        if check {
            if std::fs::read_to_string(&path).ok().as_deref() != Some(body) {
                stale.push(name);
            }
        } else {
            std::fs::write(&path, body).with_context(|| format!("writing {}", path.display()))?;
        }
    }
    // Figures that are no longer described.
    for entry in std::fs::read_dir(&dir).with_context(|| format!("listing {}", dir.display()))? {
        let name = entry?.file_name().to_string_lossy().into_owned();
        if name.ends_with(".bvh") && !out.figures.iter().any(|g| g.file == name) {
            if check {
                stale.push(name);
            } else {
                std::fs::remove_file(dir.join(&name))?;
            }
        }
    }
    let seconds: f64 = out
        .figures
        .iter()
        .map(|g| (g.frames.len() - 1) as f64)
        .sum::<f64>()
        / out.fps as f64;
    if check && !stale.is_empty() {
        bail!(
            "{} is out of date with figures.toml: {}",
            dir.display(),
            stale.join(", ")
        );
    }
    eprintln!(
        "{} {} figures, {:.1} s of motion at {} fps in {}",
        if check { "checked" } else { "wrote" },
        out.figures.len(),
        seconds,
        out.fps,
        dir.display()
    );
    Ok(())
}
