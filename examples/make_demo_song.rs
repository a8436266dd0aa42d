//! Renders the project's demo song (see `danced::songgen::demo`) and writes it with its exact beat
//! times:
//!
//! `cargo run --release --example make_demo_song [-- OUT_DIR]` → `OUT_DIR/demo.wav` (22.05 kHz mono
//! 16-bit) and `OUT_DIR/demo.beats` (`time<TAB>beat_in_bar`), `OUT_DIR` defaulting to `config/songs`.
//! Rendering is seeded, so the output is the same on every run.

use std::path::PathBuf;

fn main() -> anyhow::Result<()> {
    let out_dir = std::env::args()
        .nth(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("config/songs"));
    std::fs::create_dir_all(&out_dir)?;
    let song = danced::songgen::demo();
    let wav_path = out_dir.join("demo.wav");
    song.write_wav(&wav_path)?;
    std::fs::write(out_dir.join("demo.beats"), &song.beats_text)?;
    println!(
        "wrote {} ({:.2} s) and demo.beats",
        wav_path.display(),
        song.duration_s()
    );
    Ok(())
}
