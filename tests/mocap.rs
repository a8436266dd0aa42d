//! Integration tests of the motion analyzer against its public API and the `danced analyze` binary,
//! on the small BVH files in `tests/fixtures/mocap/` (written by `gen.py` there).

use danced::mocap::bvh::{self, BvhErrorKind};
use danced::mocap::{self, fk, AnalyzeOptions, BodyPart, MocapError, SkeletonProfile};
use glam::Vec3;
use std::path::{Path, PathBuf};
use std::process::Command;

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/mocap")
        .join(name)
}

fn parse(name: &str) -> bvh::Bvh {
    bvh::parse_str(&std::fs::read_to_string(fixture(name)).unwrap()).unwrap()
}

fn joint_of(b: &bvh::Bvh, p: &SkeletonProfile, part: BodyPart) -> String {
    b.joints[p.joints[part.index()]].name.clone()
}

#[test]
fn the_three_naming_conventions_parse_and_map() {
    let none = Default::default();
    let daz = parse("daz_rest.bvh");
    let p = SkeletonProfile::detect(&daz, &none).unwrap();
    assert_eq!(joint_of(&daz, &p, BodyPart::Pelvis), "hip");
    assert_eq!(joint_of(&daz, &p, BodyPart::Spine), "abdomen");
    assert_eq!(joint_of(&daz, &p, BodyPart::LeftUpperArm), "lShldr");
    assert_eq!(joint_of(&daz, &p, BodyPart::RightShin), "rShin");
    assert_eq!(joint_of(&daz, &p, BodyPart::LeftFoot), "lFoot");

    let cmu = parse("cmu_rest.bvh");
    let p = SkeletonProfile::detect(&cmu, &none).unwrap();
    assert_eq!(joint_of(&cmu, &p, BodyPart::Pelvis), "Hips");
    assert_eq!(joint_of(&cmu, &p, BodyPart::Spine), "LowerBack");
    assert_eq!(joint_of(&cmu, &p, BodyPart::Neck), "Neck");
    assert_eq!(joint_of(&cmu, &p, BodyPart::LeftUpperArm), "LeftShoulder");
    assert_eq!(joint_of(&cmu, &p, BodyPart::LeftForearm), "LeftElbow");
    assert_eq!(joint_of(&cmu, &p, BodyPart::LeftHand), "LeftWrist");
    assert_eq!(joint_of(&cmu, &p, BodyPart::LeftThigh), "LeftHip");
    assert_eq!(joint_of(&cmu, &p, BodyPart::RightShin), "RightKnee");
    assert_eq!(joint_of(&cmu, &p, BodyPart::RightFoot), "RightAnkle");

    let mix = parse("mixamo_swing.bvh");
    let p = SkeletonProfile::detect(&mix, &none).unwrap();
    // Mixamo's LeftShoulder is the collar: the upper arm is LeftArm.
    assert_eq!(
        joint_of(&mix, &p, BodyPart::LeftUpperArm),
        "mixamorig:LeftArm"
    );
    assert_eq!(
        joint_of(&mix, &p, BodyPart::LeftForearm),
        "mixamorig:LeftForeArm"
    );
    assert_eq!(
        joint_of(&mix, &p, BodyPart::RightThigh),
        "mixamorig:RightUpLeg"
    );
    assert_eq!(
        joint_of(&mix, &p, BodyPart::RightShin),
        "mixamorig:RightLeg"
    );
    assert_eq!(joint_of(&mix, &p, BodyPart::Chest), "mixamorig:Spine2");
}

#[test]
fn rest_pose_is_one_body_height_tall_and_y_up() {
    let daz = parse("daz_rest.bvh");
    let p = SkeletonProfile::detect(&daz, &Default::default()).unwrap();
    let pose = fk::pose_of_frame(&daz, &p, daz.frame(0));
    // Head end site is the top, foot end site the bottom: head joint just under 1 above the foot.
    let head_top = pose.at(BodyPart::Head).y + 0.2 / p.height;
    let foot_bottom = pose.at(BodyPart::LeftFoot).y - 0.06 / p.height;
    assert!(
        (head_top - foot_bottom - 1.0).abs() < 1e-5,
        "{head_top} {foot_bottom}"
    );
    // Left is +X on this rig; the hand is the sum of the arm's offsets.
    let hand = Vec3::new(
        0.02 + 0.069 + 0.22 + 0.176,
        0.16 + 0.09 + 0.15 - 0.015 - 0.013 + 0.006,
        0.0,
    );
    let got = pose.at(BodyPart::LeftHand) * p.height;
    assert!(
        (got.x - hand.x).abs() < 1e-5 && (got.y - hand.y).abs() < 1e-5,
        "{got}"
    );
    // In the rest pose every rotation is the identity.
    assert!(pose
        .rot
        .iter()
        .all(|q| q.abs_diff_eq(glam::Quat::IDENTITY, 1e-6)));
}

#[test]
fn an_unmappable_rig_lists_the_missing_parts_and_an_override_fixes_it() {
    let text = std::fs::read_to_string(fixture("daz_rest.bvh"))
        .unwrap()
        .replace("lShin", "lKneeBone");
    let b = bvh::parse_str(&text).unwrap();
    let e = SkeletonProfile::detect(&b, &Default::default()).unwrap_err();
    let msg = e.to_string();
    assert!(msg.contains("left_shin"), "{msg}");
    assert!(!msg.contains("right_shin"), "{msg}");
    let mut over = mocap::SkeletonOverrides::new();
    over.insert(BodyPart::LeftShin, "lKneeBone".into());
    let p = SkeletonProfile::detect(&b, &over).unwrap();
    assert_eq!(joint_of(&b, &p, BodyPart::LeftShin), "lKneeBone");
    // Through the options of analyze too, as TOML.
    let opts: AnalyzeOptions = toml::from_str("[skeleton]\nleft_shin = \"lKneeBone\"\n").unwrap();
    assert!(mocap::analyze(vec![("knee".into(), b)], &opts).is_ok());
}

fn swing_graph(name: &str) -> danced::mocap::MotionGraph {
    mocap::load_library(&[fixture(name)], &AnalyzeOptions::default()).unwrap()
}

/// Golden counts on the swing fixture: the same 1 s swing three times (frames 0, 30, 60, 90 equal).
/// The distance matrix has two zero diagonals (lags 30 and 60) whose local minima are at their
/// starts, (0, 30) and (0, 60), and (0, 90) is a pair of its own: cuts at 30 and 60, figures [0,30]
/// [30,60] [60,90]; the pairs give 0→0 (frame 30 is frame 0), 1→0 (frame 60 is frame 0) and 2→0
/// (frame 90 is frame 0) besides the continuations 0→1, 1→2.
#[test]
fn golden_counts_on_the_swing_fixture() {
    let g = swing_graph("mixamo_swing.bvh");
    assert_eq!(g.clips.len(), 1);
    assert_eq!(g.clips[0].poses.len(), 91);
    let spans: Vec<(usize, usize)> = g
        .figures
        .iter()
        .map(|f| (f.start_frame, f.end_frame))
        .collect();
    assert_eq!(spans, vec![(0, 30), (30, 60), (60, 90)]);
    let next: Vec<Vec<usize>> = g
        .next
        .iter()
        .map(|es| es.iter().map(|e| e.to).collect())
        .collect();
    assert_eq!(next, vec![vec![0, 1], vec![0, 2], vec![0]]);
    assert_eq!(g.transition_count(), 3);
    assert!(g.dead_ends().is_empty());
    assert_eq!(g.largest_scc(), vec![0, 1, 2]);
    for e in g.next.iter().flatten() {
        assert!(e.distance < 1e-3 && e.rot_y.abs() < 1e-3, "{e:?}");
    }
    // The accents: the mean speed of the watched parts is least once a period, at frame 22.
    let frames = |g: &danced::mocap::MotionGraph| -> Vec<usize> {
        g.figures
            .iter()
            .flat_map(|f| f.moves.iter().map(|m| m.frame))
            .collect()
    };
    assert_eq!(frames(&g), vec![22, 52, 82]);
    // The velocity turns: each arm and leg turns twice a period; the turns come in four groups a
    // period, each merged into its strongest move: frames 6, 15, 21, 30, 36, ... (0 and 90 lack
    // the velocity window).
    let opts: AnalyzeOptions = toml::from_str("move_measure = \"turns\"\n").unwrap();
    let turns = mocap::load_library(&[fixture("mixamo_swing.bvh")], &opts).unwrap();
    assert_eq!(
        frames(&turns),
        vec![6, 15, 21, 30, 36, 45, 51, 60, 66, 75, 81]
    );
    for f in g.figures.iter().chain(&turns.figures) {
        assert!(f
            .moves
            .iter()
            .all(|m| m.frame >= f.start_frame && m.frame <= f.end_frame));
        assert!(f.moves.iter().all(|m| (0.0..=1.0).contains(&m.strength)));
    }
}

#[test]
fn units_do_not_matter() {
    let m = swing_graph("mixamo_swing.bvh");
    let i = swing_graph("mixamo_swing_inches.bvh");
    let key = |g: &danced::mocap::MotionGraph| -> Vec<_> {
        g.figures
            .iter()
            .map(|f| {
                (
                    f.start_frame,
                    f.end_frame,
                    f.moves
                        .iter()
                        .map(|m| (m.frame, m.part))
                        .collect::<Vec<_>>(),
                )
            })
            .collect()
    };
    assert_eq!(key(&m), key(&i));
    let (ms, is) = (&m.figures[1].moves, &i.figures[1].moves);
    assert!(ms
        .iter()
        .zip(is)
        .all(|(a, b)| (a.strength - b.strength).abs() < 1e-4));
    let a = m.clips[0].poses[17].at(BodyPart::RightHand);
    let b = i.clips[0].poses[17].at(BodyPart::RightHand);
    assert!((a - b).length() < 1e-4, "{a} vs {b}");
}

#[test]
fn a_clip_played_twice_has_a_transition_at_the_seam() {
    // One period of the swing (frames 0..29), then the same 30 rows again.
    let text = std::fs::read_to_string(fixture("mixamo_swing.bvh")).unwrap();
    let (head, rows) = text.split_once("MOTION").unwrap();
    let rows: Vec<&str> = rows.lines().skip(3).take(30).collect();
    let twice = format!(
        "{head}MOTION\nFrames: 60\nFrame Time: 0.0333333\n{}\n{}\n",
        rows.join("\n"),
        rows.join("\n")
    );
    let b = bvh::parse_str(&twice).unwrap();
    let g = mocap::analyze(vec![("twice".into(), b)], &AnalyzeOptions::default()).unwrap();
    // The seam is frame 30 (= frame 0): a cut there, and the figure ending there may start over.
    let ending = g
        .figures
        .iter()
        .position(|f| f.end_frame == 30)
        .expect("a cut at the seam");
    let starting = g.figures.iter().position(|f| f.start_frame == 0).unwrap();
    let e = g.next[ending]
        .iter()
        .find(|e| e.to == starting)
        .expect("a transition back to frame 0");
    assert!(e.distance < 1e-4);
}

#[test]
fn frame_time_override_and_library_toml() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(fixture("mixamo_swing.bvh"), dir.path().join("b.bvh")).unwrap();
    std::fs::copy(fixture("daz_rest.bvh"), dir.path().join("a.bvh")).unwrap();
    std::fs::write(dir.path().join("notes.txt"), "not a clip").unwrap();
    let g = mocap::load_library(&[dir.path().to_path_buf()], &AnalyzeOptions::default()).unwrap();
    let names: Vec<&str> = g.clips.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(names, ["a", "b"]);
    assert!((g.clips[1].frame_time_s - 1.0 / 30.0).abs() < 1e-6);
    std::fs::write(dir.path().join("library.toml"), "fps = 60\n").unwrap();
    let g = mocap::load_library(&[dir.path().to_path_buf()], &AnalyzeOptions::default()).unwrap();
    assert_eq!(g.clips[1].frame_time_s, 1.0 / 60.0);
    // The options win over library.toml.
    let opts = AnalyzeOptions {
        fps: Some(24.0),
        ..Default::default()
    };
    let g = mocap::load_library(&[dir.path().to_path_buf()], &opts).unwrap();
    assert_eq!(g.clips[1].frame_time_s, 1.0 / 24.0);
    // A bad library.toml names the file and the field.
    std::fs::write(dir.path().join("library.toml"), "fsp = 60\n").unwrap();
    let e = mocap::load_library(&[dir.path().to_path_buf()], &opts)
        .unwrap_err()
        .to_string();
    assert!(e.contains("library.toml") && e.contains("fsp"), "{e}");
}

#[test]
fn bad_files_name_the_file_and_line() {
    let dir = tempfile::tempdir().unwrap();
    let good = std::fs::read_to_string(fixture("mixamo_swing.bvh")).unwrap();
    type Check = fn(&BvhErrorKind) -> bool;
    let cases: Vec<(&str, String, Check)> = vec![
        ("truncated", good[..good.len() / 2].to_string(), |k| {
            matches!(
                k,
                BvhErrorKind::FrameWidth { .. } | BvhErrorKind::FrameCount { declared: 91, .. }
            )
        }),
        ("zero", good.replace("Frames: 91", "Frames: 0"), |k| {
            *k == BvhErrorKind::ZeroFrames
        }),
        (
            "time",
            good.replace("Frame Time: 0.033333", "Frame Time: 0"),
            |k| *k == BvhErrorKind::BadFrameTime { value: 0.0 },
        ),
        (
            "nan",
            good.replacen("0.0000 1.0000", "0.0000 one", 1),
            |k| matches!(k, BvhErrorKind::NotANumber { .. }),
        ),
        ("width", good.replacen("0.0000 1.0000", "1.0000", 1), |k| {
            matches!(k, BvhErrorKind::FrameWidth { frame: 0, .. })
        }),
        (
            "nojoints",
            "HIERARCHY\nMOTION\nFrames: 1\nFrame Time: 0.1\n1\n".into(),
            |k| *k == BvhErrorKind::NoJoints,
        ),
    ];
    for (name, text, check) in &cases {
        let p = dir.path().join(format!("{name}.bvh"));
        std::fs::write(&p, text).unwrap();
        let e =
            mocap::load_library(std::slice::from_ref(&p), &AnalyzeOptions::default()).unwrap_err();
        let MocapError::Bvh { path, source } = &e else {
            panic!("{name}: {e}")
        };
        assert_eq!(path, &p);
        assert!(source.line > 0);
        assert!(check(&source.kind), "{name}: {e}");
        assert!(
            e.to_string()
                .starts_with(&format!("{}:{}:", p.display(), source.line)),
            "{e}"
        );
    }
}

fn danced(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_danced"))
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn analyze_prints_the_counts_and_json_has_the_figures() {
    let f = fixture("mixamo_swing.bvh");
    let out = danced(&["analyze", f.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    for want in [
        "clips        1",
        "frames       91",
        "figures      3",
        "transitions  3",
        "dead ends    0",
        "largest SCC  3",
    ] {
        assert!(text.contains(want), "{want:?} not in\n{text}");
    }
    let out = danced(&["analyze", f.to_str().unwrap(), "--json", "--fps", "60"]);
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["frames"], 91);
    assert_eq!(v["figure_count"], 3);
    assert_eq!(v["clips"][0]["frame_time_s"].as_f64().unwrap(), 1.0 / 60.0);
    assert_eq!(v["figures"][1]["start_frame"], 30);
    assert_eq!(v["figures"][1]["next"], serde_json::json!([0, 2]));
    assert!(v["figures"][0]["moves"]
        .as_array()
        .unwrap()
        .iter()
        .all(|m| m.as_u64().unwrap() < 31));
    assert_eq!(v["dead_ends"], 0);
}

#[test]
fn analyze_fails_with_one_clear_line() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("bad.bvh");
    let good = std::fs::read_to_string(fixture("mixamo_swing.bvh")).unwrap();
    std::fs::write(
        &p,
        good.replace(
            "CHANNELS 3 Zrotation Xrotation Yrotation",
            "CHANNELS 3 Zrotation Xrotation Qrotation",
        ),
    )
    .unwrap();
    let out = danced(&["analyze", p.to_str().unwrap()]);
    assert!(!out.status.success());
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(
        err.contains("bad.bvh:9:") && err.contains("Qrotation"),
        "{err}"
    );
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    let out = danced(&["analyze"]);
    assert!(!out.status.success());
}

/// The Daz rest rig of the fixtures, 30 fps, `secs` long: standing, and every `every_s` seconds the
/// left knee bends (up to 70° and back over 0.6 s), lifting the left foot off the floor.
fn lifting_bvh(secs: f64, every_s: f64) -> String {
    let text = std::fs::read_to_string(fixture("daz_rest.bvh")).unwrap();
    let b = bvh::parse_str(&text).unwrap();
    let shin = b.joints.iter().find(|j| j.name == "lShin").unwrap();
    let x = shin.first_channel
        + shin
            .channels
            .iter()
            .position(|c| *c == bvh::Channel::Xrotation)
            .unwrap();
    let n = (secs * 30.0) as usize;
    let mut out = text[..text.find("MOTION").unwrap()].to_string();
    out += &format!("MOTION\nFrames: {n}\nFrame Time: 0.0333333\n");
    for k in 0..n {
        let t = k as f64 / 30.0;
        let phase = t % every_s - 1.0;
        let mut row = vec![0.0f64; b.channel_count];
        if (0.0..0.6).contains(&phase) {
            row[x] = 70.0 * (std::f64::consts::PI * phase / 0.6).sin();
        }
        let line: Vec<String> = row.iter().map(|v| format!("{v:.4}")).collect();
        out += &line.join(" ");
        out += "\n";
    }
    out
}

#[test]
fn a_lifted_foot_is_a_step_stored_with_its_figure_and_reported_by_the_plan() {
    let b = bvh::parse_str(&lifting_bvh(8.0, 2.0)).unwrap();
    let g = mocap::analyze(vec![("lift".into(), b)], &AnalyzeOptions::default()).unwrap();
    use danced::legs::contacts::PhaseKind;
    let dt = g.clips[0].frame_time_s;
    // Lifts at 1-1.6 s, 3-3.6 s, 5-5.6 s, 7-7.6 s of the clip.
    let lifted = |f: &mocap::Figure, a: f64, b: f64| {
        let (s, e) = (f.start_frame as f64 * dt, f.end_frame as f64 * dt);
        s < b && e > a
    };
    let mut steps = 0;
    for f in &g.figures {
        let lifts = (0..4).any(|i| lifted(f, 2.0 * i as f64 + 1.1, 2.0 * i as f64 + 1.5));
        let has_step = f.legs.phases.iter().any(|p| p.kind == PhaseKind::Step);
        assert_eq!(has_step, lifts, "figure {}: {:?}", f.id, f.legs);
        // the right foot never leaves the floor
        assert_eq!(f.legs.down[1].len(), 1, "{:?}", f.legs.down);
        let len = (f.end_frame - f.start_frame) as f64 * dt;
        assert!((f.legs.down[1][0].end_s - len).abs() < 1e-9);
        if let Some(p) = f.legs.phases.last() {
            assert!((p.end_s - len).abs() < 1e-9, "phases cover the figure");
        }
        steps += has_step as usize;
    }
    assert!(steps > 0, "no figure steps: {:?}", g.figures);

    // Reported per segment by `danced plan --json`, in song time.
    let dir = tempfile::tempdir().unwrap();
    let lib = dir.path().join("lib");
    std::fs::create_dir(&lib).unwrap();
    std::fs::write(lib.join("lift.bvh"), lifting_bvh(8.0, 2.0)).unwrap();
    let beats: String = (1..=24).map(|i| format!("{}\n", i as f64 * 0.5)).collect();
    std::fs::write(dir.path().join("song.beats"), beats).unwrap();
    let out = danced(&[
        "plan",
        "--beats",
        dir.path().join("song.beats").to_str().unwrap(),
        "--library",
        lib.to_str().unwrap(),
        "--algorithm",
        "greedy",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let segs = r["segments"].as_array().unwrap();
    let mut step_s = 0.0;
    for s in segs {
        let ph = s["leg_phases"].as_array().unwrap();
        assert!(!ph.is_empty(), "{s}");
        let (a, b) = (s["start_s"].as_f64().unwrap(), s["end_s"].as_f64().unwrap());
        assert!((ph[0]["start_s"].as_f64().unwrap() - a).abs() < 1e-6, "{s}");
        assert!(
            (ph.last().unwrap()["end_s"].as_f64().unwrap() - b).abs() < 1e-6,
            "{s}"
        );
        for p in ph {
            let (ps, pe) = (p["start_s"].as_f64().unwrap(), p["end_s"].as_f64().unwrap());
            assert!(a - 1e-6 <= ps && ps <= pe && pe <= b + 1e-6, "{s}");
            if p["phase"] == "step" {
                step_s += pe - ps;
            }
        }
        let fig = &g.figures[s["figure"].as_u64().unwrap() as usize];
        let stores_step = fig.legs.phases.iter().any(|p| p.kind == PhaseKind::Step);
        assert_eq!(ph.iter().any(|p| p["phase"] == "step"), stores_step, "{s}");
    }
    assert!(step_s > 0.0, "no step in the plan: {}", r["segments"]);
}
