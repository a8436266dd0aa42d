//! The legs' gate file, read by the commands as a user runs them: `danced plan --json` and
//! `danced export` report each segment's leg mode, and a gate file changes it.

use std::path::Path;
use std::process::Command;

fn danced(cache: &Path) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_danced"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"))
        .env("DANCED_CACHE_DIR", cache)
        .env("DANCED_LOG", "warn");
    c
}

fn run(c: &mut Command) -> std::process::Output {
    let out = c.output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn json(out: &std::process::Output) -> serde_json::Value {
    serde_json::from_slice(&out.stdout).expect("stdout is one JSON document")
}

/// Beats at 100 BPM for 20 s.
fn beats(dir: &Path) -> std::path::PathBuf {
    let p = dir.join("song.beats");
    let text: String = (0..34)
        .map(|k| format!("{:.3}\n", 0.5 + 0.6 * k as f64))
        .collect();
    std::fs::write(&p, text).unwrap();
    p
}

/// A small library: three clips of the shipped one.
fn library(dir: &Path) -> std::path::PathBuf {
    let lib = dir.join("lib");
    std::fs::create_dir(&lib).unwrap();
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/library");
    for f in [
        "05_side_sway.bvh",
        "07_knee_bounce.bvh",
        "22_march.bvh",
        "library.toml",
    ] {
        std::fs::copy(shipped.join(f), lib.join(f)).unwrap();
    }
    lib
}

/// Each figure's gate key (`CLIP:FIRST-LAST`) from `danced analyze --json`.
fn figure_keys(cache: &Path, lib: &Path) -> Vec<String> {
    let a = json(&run(danced(cache)
        .args(["analyze", "--json", "--library"])
        .arg(lib)));
    let clips: Vec<String> = a["clips"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["name"].as_str().unwrap().to_string())
        .collect();
    a["figures"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| {
            format!(
                "{}:{}-{}",
                clips[f["clip"].as_u64().unwrap() as usize],
                f["start_frame"],
                f["end_frame"]
            )
        })
        .collect()
}

fn plan(cache: &Path, lib: &Path, beats: &Path, extra: &[&str]) -> serde_json::Value {
    json(&run(danced(cache)
        .args(["plan", "--robot", "robots/humanoid.toml", "--json"])
        .args(["--algorithm", "probabilistic", "--beats"])
        .arg(beats)
        .arg("--library")
        .arg(lib)
        .args(extra)))
}

fn modes(plan: &serde_json::Value) -> Vec<String> {
    plan["segments"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["leg_mode"].as_str().expect("a leg_mode").to_string())
        .collect()
}

#[test]
fn plan_and_export_report_each_segments_leg_mode_and_a_gate_file_changes_it() {
    let tmp = tempfile::tempdir().unwrap();
    let cache = tmp.path().join("cache");
    let beats = beats(tmp.path());
    let lib = library(tmp.path());
    let keys = figure_keys(&cache, &lib);

    // Without a gate file every figure dances, and the report says so.
    let plain = plan(&cache, &lib, &beats, &[]);
    assert_eq!(plain["gate"], "none");
    let m = modes(&plain);
    assert!(m.len() > 4 && m.iter().all(|x| x == "dance"), "{m:?}");

    // A gate that puts the second segment's figure in stance and a later other one's in slowed.
    let segs = plain["segments"].as_array().unwrap();
    let fig = |k: usize| segs[k]["figure"].as_u64().unwrap() as usize;
    let stance = fig(1);
    let slowed = (3..segs.len())
        .map(fig)
        .find(|f| *f != stance)
        .expect("another figure");
    let gate = tmp.path().join("gate.toml");
    std::fs::write(
        &gate,
        format!(
            "robot = \"humanoid\"\n\n[[figure]]\nkey = \"{}\"\nmode = \"stance\"\nstands = false\n\n\
             [[figure]]\nkey = \"{}\"\nmode = \"slowed\"\nstands = true\n",
            keys[stance], keys[slowed]
        ),
    )
    .unwrap();
    let gated = plan(&cache, &lib, &beats, &["--gate", gate.to_str().unwrap()]);
    assert_eq!(gated["gate"], gate.display().to_string());
    let gsegs = gated["segments"].as_array().unwrap();
    assert_eq!(gsegs.len(), segs.len(), "the gate changed the plan itself");
    for (s, mode) in gsegs.iter().zip(modes(&gated)) {
        let f = s["figure"].as_u64().unwrap() as usize;
        let want = if f == stance {
            "stance"
        } else if f == slowed {
            "slowed"
        } else {
            "dance"
        };
        assert_eq!(mode, want, "segment of figure {f}");
    }
    // Fewer steps than the plain plan: none through the stance segment, fewer in the slowed one.
    let steps = |p: &serde_json::Value| p["robot"]["legs"]["steps"].as_u64().unwrap();
    assert!(
        steps(&gated) < steps(&plain),
        "{} {}",
        steps(&gated),
        steps(&plain)
    );

    // export writes the same modes with each segment's figure key.
    let out = tmp.path().join("dance.json");
    run(danced(&cache)
        .args([
            "export",
            "--robot",
            "robots/humanoid.toml",
            "--algorithm",
            "probabilistic",
        ])
        .arg("--beats")
        .arg(&beats)
        .arg("--library")
        .arg(&lib)
        .arg("--gate")
        .arg(&gate)
        .arg("--out")
        .arg(&out));
    let e: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    assert_eq!(e["gate"], gate.display().to_string());
    let esegs = e["segments"].as_array().unwrap();
    assert_eq!(esegs.len(), gsegs.len());
    for (a, b) in esegs.iter().zip(gsegs) {
        assert_eq!(a["leg_mode"], b["leg_mode"]);
        assert_eq!(
            a["key"],
            keys[b["figure"].as_u64().unwrap() as usize].as_str()
        );
    }
}

#[test]
fn a_bad_or_missing_gate_file_is_one_clear_error() {
    let tmp = tempfile::tempdir().unwrap();
    let cache = tmp.path().join("cache");
    let beats = beats(tmp.path());
    let gate = tmp.path().join("gate.toml");
    std::fs::write(
        &gate,
        "robot = \"humanoid\"\n[[figure]]\nkey = \"x:0-1\"\nmode = \"hop\"\n",
    )
    .unwrap();
    for (g, want) in [
        (gate.clone(), "line 4"),
        (tmp.path().join("none.toml"), "--gate"),
    ] {
        let out = danced(&cache)
            .args([
                "plan",
                "--robot",
                "robots/humanoid.toml",
                "--json",
                "--beats",
            ])
            .arg(&beats)
            .arg("--gate")
            .arg(&g)
            .output()
            .unwrap();
        assert!(!out.status.success());
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.contains(want) && err.contains(g.file_name().unwrap().to_str().unwrap()),
            "{err}"
        );
        assert!(!err.contains("panicked"), "{err}");
    }
}
