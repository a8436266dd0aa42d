//! Renders one song of the seeded generator (`danced::songgen`) with its exact beats:
//!
//! `cargo run --release --example make_song -- OUT.wav [--seed N] [--style JSON | --suite I]`
//!
//! writes `OUT.wav` (mono 16-bit) and `OUT.beats`. `--style` takes a `songgen::Style` as JSON (any
//! field left out keeps its default, e.g. `'{"feel": "reggae", "bpm": 84, "room": [0.8, 0.3]}'`);
//! `--suite I` renders song I of the benchmark's synthetic suite (its seed and style); `--list`
//! prints the suite.

use danced::songgen::{self, Style};
use std::path::PathBuf;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let value = |flag: &str| {
        args.iter()
            .position(|a| a == flag)
            .and_then(|i| args.get(i + 1))
            .cloned()
    };
    if args.iter().any(|a| a == "--list") {
        // The benchmark's suite (72 songs) and its development set (80 after them).
        for (i, s) in songgen::suite(152).iter().enumerate() {
            println!(
                "{i:2} {} seed {} {} {}",
                s.name,
                s.seed,
                if s.tune { "tune" } else { "held-out" },
                serde_json::to_string(&s.style)?
            );
        }
        return Ok(());
    }
    let out = args
        .first()
        .filter(|a| !a.starts_with("--"))
        .map(PathBuf::from)
        .ok_or_else(|| {
            anyhow::anyhow!(
                "usage: make_song OUT.wav [--seed N] [--style JSON | --suite I] | --list"
            )
        })?;
    let (seed, style) = if let Some(i) = value("--suite") {
        let i: usize = i.parse()?;
        let s = songgen::suite(48)
            .into_iter()
            .nth(i)
            .ok_or_else(|| anyhow::anyhow!("--suite: expected 0-47, found {i}"))?;
        (s.seed, s.style)
    } else {
        let seed: u64 = value("--seed").map(|s| s.parse()).transpose()?.unwrap_or(1);
        let style: Style = match value("--style") {
            Some(j) => serde_json::from_str(&j)
                .map_err(|e| anyhow::anyhow!("--style: expected a songgen style as JSON: {e}"))?,
            None => Style::default(),
        };
        (seed, style)
    };
    let song = songgen::render(seed, &style);
    song.write_wav(&out)?;
    let beats = out.with_extension("beats");
    std::fs::write(&beats, &song.beats_text)?;
    println!(
        "wrote {} ({:.2} s, {} beats) and {}",
        out.display(),
        song.duration_s(),
        song.beats.len(),
        beats.display()
    );
    Ok(())
}
