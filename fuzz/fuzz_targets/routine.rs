//! Fuzz target: arbitrary text as a routine file (`routines/*.toml`) against the shipped
//! configuration folders. It gives a routine whose song and library lie inside the configured
//! folders, or an error naming the file, never a panic.
#![no_main]

use danced::control::config::{Config, Idle, WhilePlaying};
use libfuzzer_sys::fuzz_target;
use std::path::{Path, PathBuf};

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let root = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../config"));
    let cfg = Config {
        robot: root.join("robot.toml"),
        socket: None,
        socket_group: None,
        songs_dir: root.join("songs"),
        libraries_dir: root.clone(),
        routines_dir: root.join("routines"),
        idle: Idle::Hold,
        while_playing: WhilePlaying::Refuse,
        port: None,
        synth: Default::default(),
    };
    let file = Path::new("fuzz.toml");
    match cfg.routine_from(file, text) {
        Ok(r) => {
            let song = r.spec.song.as_deref().expect("a routine names its song");
            assert!(
                song.starts_with(&cfg.songs_dir) && song.is_file(),
                "{}",
                song.display()
            );
            let library = &r.spec.library;
            assert!(library.starts_with(&cfg.libraries_dir) && library.is_dir());
            assert!(!r.name.is_empty() && !r.name.contains('/'));
            assert!(r.spec.fps.map_or(true, |f| f.is_finite() && f > 0.0));
        }
        Err(e) => assert!(e.to_string().contains("fuzz.toml"), "{e}"),
    }
});
