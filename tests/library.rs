//! Checks on the shipped default motion library `config/library/`: the generator reproduces the
//! committed files byte for byte; the files parse as BVH with the agreed skeleton; there are enough
//! figures and minutes; clips start, end and pass through hub poses that are equal wherever they
//! occur, and the hubs connect every clip into one strongly connected graph; the motion stays in a
//! humanoid's range (elbows, shoulders, feet on the floor); there are dance moves in the arms, hips,
//! head and knees.

#[allow(dead_code)]
#[path = "../examples/make_library/mod.rs"]
mod generator;

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use generator::body::{j, Frame, ANKLE_HEIGHT, FOOT_HALF_SPACING, JOINTS};
use glam::DVec3;

fn dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("config/library")
}

fn read(name: &str) -> String {
    let p = dir().join(name);
    std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("reading {}: {e}", p.display()))
}

fn generated() -> generator::Output {
    generator::generate(&read("figures.toml")).expect("figures.toml generates")
}

fn bvh_files() -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir())
        .expect("config/library exists")
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".bvh"))
        .collect();
    v.sort();
    v
}

#[test]
fn the_generator_reproduces_the_committed_files_byte_for_byte() {
    let out = generated();
    for (name, text) in out.files() {
        let committed = read(&name);
        assert!(
            committed == text,
            "config/library/{name} differs from the generator's output: run `cargo run --example make_library`"
        );
    }
    let expected: BTreeSet<String> = out.figures.iter().map(|g| g.file.clone()).collect();
    let found: BTreeSet<String> = bvh_files().into_iter().collect();
    assert_eq!(
        found, expected,
        "BVH files in config/library that the generator does not make, or misses"
    );
}

#[test]
fn the_generator_is_deterministic() {
    let (a, b) = (generated(), generated());
    assert_eq!(a.files(), b.files());
}

/// A small reader of the shipped files (they are the project's own, fixed format): joint names in
/// hierarchy order, channel count, frame count, frame time and every frame's values.
struct Bvh {
    joints: Vec<String>,
    channels: usize,
    frame_time: f64,
    frames: Vec<Vec<f64>>,
}

fn parse(name: &str) -> Bvh {
    let text = read(name);
    let (head, motion) = text
        .split_once("MOTION\n")
        .unwrap_or_else(|| panic!("{name}: no MOTION section"));
    let mut joints = Vec::new();
    let mut channels = 0;
    for line in head.lines() {
        let t: Vec<&str> = line.split_whitespace().collect();
        match t.first() {
            Some(&"ROOT") | Some(&"JOINT") => joints.push(t[1].to_string()),
            Some(&"CHANNELS") => channels += t[1].parse::<usize>().unwrap(),
            _ => {}
        }
    }
    let mut lines = motion.lines();
    let frames_n: usize = lines
        .next()
        .unwrap()
        .strip_prefix("Frames: ")
        .unwrap()
        .parse()
        .unwrap();
    let frame_time: f64 = lines
        .next()
        .unwrap()
        .strip_prefix("Frame Time: ")
        .unwrap()
        .parse()
        .unwrap();
    let frames: Vec<Vec<f64>> = lines
        .map(|l| {
            let v: Vec<f64> = l
                .split(' ')
                .map(|x| {
                    x.parse()
                        .unwrap_or_else(|_| panic!("{name}: `{x}` is not a number"))
                })
                .collect();
            assert_eq!(
                v.len(),
                channels,
                "{name}: a frame with {} values, expected {channels}",
                v.len()
            );
            v
        })
        .collect();
    assert_eq!(frames.len(), frames_n, "{name}: Frames: says {frames_n}");
    Bvh {
        joints,
        channels,
        frame_time,
        frames,
    }
}

#[test]
fn every_file_has_the_agreed_skeleton_and_enough_motion() {
    let files = bvh_files();
    assert!(
        files.len() >= 30,
        "at least 30 figures, found {}",
        files.len()
    );
    let want = [
        "Hips",
        "Spine",
        "Spine1",
        "Neck",
        "Head",
        "LeftShoulder",
        "LeftArm",
        "LeftForeArm",
        "LeftHand",
        "RightShoulder",
        "RightArm",
        "RightForeArm",
        "RightHand",
        "LeftUpLeg",
        "LeftLeg",
        "LeftFoot",
        "LeftToeBase",
        "RightUpLeg",
        "RightLeg",
        "RightFoot",
        "RightToeBase",
    ];
    let index: toml::Value = toml::from_str(&read("index.toml")).unwrap();
    let fps = index["fps"].as_integer().unwrap() as f64;
    let mut total = 0.0;
    for f in &files {
        let b = parse(f);
        assert_eq!(b.joints, want, "{f}: joints");
        assert_eq!(b.channels, 6 + 3 * 20, "{f}: channels");
        assert!(
            (b.frame_time - 1.0 / fps).abs() < 1e-6,
            "{f}: frame time {} at {fps} fps",
            b.frame_time
        );
        let secs = (b.frames.len() - 1) as f64 * b.frame_time;
        assert!(secs >= 3.0, "{f}: only {secs} s");
        // Metres, about 1.7 m tall: the root stays at hip height.
        for row in &b.frames {
            assert!((0.80..1.0).contains(&row[1]), "{f}: hips at {} m", row[1]);
        }
        total += secs;
    }
    assert!(
        total >= 180.0,
        "at least 3 minutes of motion, found {total:.1} s"
    );
    let listed = index["total_s"].as_float().unwrap();
    assert!(
        (listed - total).abs() < 0.01,
        "index.toml says {listed} s, the files hold {total} s"
    );
}

/// The channel values that make up a pose: everything but where the body stands and which way it
/// faces (root X/Z position and root yaw), angles modulo 360 degrees.
fn pose_key(row: &[f64]) -> Vec<i64> {
    row.iter()
        .enumerate()
        .filter(|(i, _)| ![0, 2, 5].contains(i))
        .map(|(i, v)| {
            if i == 1 {
                (v * 1e4).round() as i64
            } else {
                ((v * 1e3).round() as i64).rem_euclid(360_000)
            }
        })
        .collect()
}

#[test]
fn clips_start_end_and_pass_through_hub_poses_that_are_equal_everywhere() {
    let index: toml::Value = toml::from_str(&read("index.toml")).unwrap();
    let fps = index["fps"].as_integer().unwrap() as f64;
    let mut hubs: BTreeMap<String, Vec<i64>> = BTreeMap::new();
    let mut seen = 0;
    let mut check = |hub: &str, row: &[f64], at: String| {
        // Hubs stand upright: no pelvis tilt (root Z and X rotation zero).
        assert!(
            row[3].abs() < 1e-9 && row[4].abs() < 1e-9,
            "{at}: pelvis tilted at a hub"
        );
        let k = pose_key(row);
        let first = hubs.entry(hub.to_string()).or_insert_with(|| k.clone());
        assert!(*first == k, "{at}: not the same pose as the first `{hub}`");
        seen += 1;
    };
    for fig in index["figure"].as_array().unwrap() {
        let file = fig["file"].as_str().unwrap();
        let b = parse(file);
        let bpm = fig["bpm"]
            .as_float()
            .or_else(|| fig["bpm"].as_integer().map(|i| i as f64))
            .unwrap();
        check(
            fig["start"].as_str().unwrap(),
            &b.frames[0],
            format!("{file} first frame"),
        );
        check(
            fig["end"].as_str().unwrap(),
            b.frames.last().unwrap(),
            format!("{file} last frame"),
        );
        let passes = fig["hub_passes"].as_array().unwrap();
        assert!(!passes.is_empty(), "{file}: passes through no hub");
        for p in passes {
            let beat = p["beat"]
                .as_float()
                .or_else(|| p["beat"].as_integer().map(|i| i as f64))
                .unwrap();
            let frame = (beat * fps * 60.0 / bpm).round() as usize;
            check(
                p["hub"].as_str().unwrap(),
                &b.frames[frame],
                format!("{file} beat {beat} (frame {frame})"),
            );
        }
    }
    assert!(
        hubs.len() >= 3,
        "a few shared hubs, found {:?}",
        hubs.keys()
    );
    let distinct: BTreeSet<&Vec<i64>> = hubs.values().collect();
    assert_eq!(distinct.len(), hubs.len(), "two hubs are the same pose");
    assert!(seen > 100, "only {seen} hub frames");
}

/// Tarjan-free strong connectivity: every node reaches every node, by search from each.
fn strongly_connected(n: usize, edges: &[(usize, usize)]) -> bool {
    (0..n).all(|s| {
        let mut seen = vec![false; n];
        let mut stack = vec![s];
        seen[s] = true;
        while let Some(u) = stack.pop() {
            for &(a, b) in edges {
                if a == u && !seen[b] {
                    seen[b] = true;
                    stack.push(b);
                }
            }
        }
        seen.iter().all(|&x| x)
    })
}

#[test]
fn the_pieces_between_hubs_form_one_strongly_connected_graph() {
    // A piece runs from one hub frame of a clip to the next; piece A may follow piece B when A starts
    // on the hub B ends on (the analyzer finds these as exact frame matches).
    let out = generated();
    let mut pieces: Vec<(String, String)> = Vec::new();
    for g in &out.figures {
        let hubs: Vec<&String> = g
            .figure
            .keys
            .iter()
            .filter_map(|k| k.hub.as_ref())
            .collect();
        assert_eq!(hubs.first().unwrap(), &&g.figure.start);
        assert_eq!(hubs.last().unwrap(), &&g.figure.end);
        for w in hubs.windows(2) {
            pieces.push((w[0].clone(), w[1].clone()));
        }
    }
    let edges: Vec<(usize, usize)> = (0..pieces.len())
        .flat_map(|a| (0..pieces.len()).map(move |b| (a, b)))
        .filter(|&(a, b)| pieces[a].1 == pieces[b].0)
        .collect();
    assert!(
        strongly_connected(pieces.len(), &edges),
        "pieces {pieces:?}"
    );
}

fn angle_deg(a: DVec3, b: DVec3) -> f64 {
    a.normalize()
        .dot(b.normalize())
        .clamp(-1.0, 1.0)
        .acos()
        .to_degrees()
}

#[test]
fn the_motion_stays_in_a_humanoid_robots_range() {
    for g in generated().figures {
        let name = &g.file;
        for (i, f) in g.frames.iter().enumerate() {
            let (pos, rot) = f.world();
            let at = format!("{name} frame {i}");
            let chest = rot[j::SPINE1];
            for (arm, fore, hand, side) in [
                (j::L_ARM, j::L_FOREARM, j::L_HAND, 1.0),
                (j::R_ARM, j::R_FOREARM, j::R_HAND, -1.0),
            ] {
                let upper = pos[fore] - pos[arm];
                let lower = pos[hand] - pos[fore];
                let bend = angle_deg(upper, lower);
                assert!(bend <= 150.5, "{at}: elbow bent {bend:.0} degrees");
                // Upper arm in the chest frame: never far behind the back, never across to the other side behind.
                let d = (chest.inverse() * upper).normalize();
                assert!(d.z > -0.55, "{at}: upper arm behind the back ({d})");
                assert!(
                    side * d.x > -0.5 || d.z > 0.3,
                    "{at}: upper arm across the body ({d})"
                );
                // The hand never goes inside the chest or below the knees.
                let h = chest.inverse() * (pos[hand] - pos[j::SPINE1]);
                assert!(
                    !(h.x.abs() < 0.12 && h.z.abs() < 0.08 && h.y > -0.3 && h.y < 0.25),
                    "{at}: hand inside the torso ({h})"
                );
                assert!(
                    pos[hand].y > pos[j::L_LEG].y.min(pos[j::R_LEG].y),
                    "{at}: hand below the knees"
                );
            }
            // Torso and head stay near upright.
            let up = rot[j::HEAD] * DVec3::Y;
            assert!(
                angle_deg(up, DVec3::Y) < 45.0,
                "{at}: head tipped {:.0}",
                angle_deg(up, DVec3::Y)
            );
            let chest_up = chest * DVec3::Y;
            assert!(angle_deg(chest_up, DVec3::Y) < 32.0, "{at}: chest tipped");
            // Feet: never below the floor, never higher than a small lift, one always planted, small steps.
            let (l, r) = (pos[j::L_FOOT], pos[j::R_FOOT]);
            for a in [l, r] {
                assert!(
                    a.y >= ANKLE_HEIGHT - 1e-6 && a.y <= ANKLE_HEIGHT + 0.151,
                    "{at}: ankle at {:.3} m",
                    a.y
                );
            }
            assert!(
                l.y.min(r.y) < ANKLE_HEIGHT + 1e-6,
                "{at}: both feet off the floor"
            );
            let spread = DVec3::new(l.x - r.x, 0.0, l.z - r.z).length();
            assert!(
                spread > 1.2 * FOOT_HALF_SPACING && spread < 0.6,
                "{at}: feet {spread:.2} m apart"
            );
            // Knees bend forward and not too deep.
            for (up_leg, leg, foot) in [
                (j::L_UPLEG, j::L_LEG, j::L_FOOT),
                (j::R_UPLEG, j::R_LEG, j::R_FOOT),
            ] {
                let knee = angle_deg(pos[leg] - pos[up_leg], pos[foot] - pos[leg]);
                assert!(knee < 95.0, "{at}: knee bent {knee:.0}");
            }
        }
        assert_eq!(g.frames[0].rot.len(), JOINTS.len());
    }
}

/// The frames where a point's velocity turns by more than 90 degrees (`v[i-1] . v[i] < 0`) while it
/// moves at more than `min_speed` m/s on both sides, or where its speed has a minimum and rises by
/// more than `min_speed` on both sides before the next one (it stops or turns: an accent) — what
/// the analyzer calls a dance move.
fn turns(points: &[DVec3], fps: f64, min_speed: f64) -> usize {
    let v: Vec<DVec3> = points.windows(2).map(|w| (w[1] - w[0]) * fps).collect();
    let s: Vec<f64> = v.iter().map(|x| x.length()).collect();
    let minima: Vec<usize> = (1..s.len().saturating_sub(1))
        .filter(|&i| s[i] < s[i - 1] && s[i] <= s[i + 1])
        .collect();
    let max = |r: &[f64]| r.iter().cloned().fold(f64::MIN, f64::max);
    let mut at: BTreeSet<usize> = BTreeSet::new();
    for (k, &i) in minima.iter().enumerate() {
        let lo = if k > 0 { minima[k - 1] } else { 0 };
        let hi = minima.get(k + 1).copied().unwrap_or(s.len() - 1);
        if max(&s[lo..=i]).min(max(&s[i..=hi])) - s[i] > min_speed {
            at.insert(i);
        }
    }
    for i in 1..v.len() {
        if v[i - 1].dot(v[i]) < 0.0 && s[i - 1] > min_speed && s[i] > min_speed {
            at.insert(i);
        }
    }
    at.len()
}

/// Positions of every joint in the body's floor frame (relative to the hips on the floor, turned
/// by the hips' heading).
fn body_frame(f: &Frame) -> [DVec3; 21] {
    let (pos, rot) = f.world();
    let fwd = rot[j::HIPS] * DVec3::Z;
    let yaw = fwd.x.atan2(fwd.z);
    let floor = DVec3::new(pos[j::HIPS].x, 0.0, pos[j::HIPS].z);
    pos.map(|p| glam::DQuat::from_rotation_y(-yaw) * (p - floor))
}

#[test]
fn there_are_sharp_dance_moves_in_the_arms_hips_head_and_knees() {
    let out = generated();
    let fps = out.fps as f64;
    let mut per_part: BTreeMap<&str, usize> = BTreeMap::new();
    let mut total_s = 0.0;
    for g in &out.figures {
        let mut in_figure = 0;
        let body: Vec<[DVec3; 21]> = g.frames.iter().map(body_frame).collect();
        for (part, joint) in [
            ("left hand", j::L_HAND),
            ("right hand", j::R_HAND),
            ("left elbow", j::L_FOREARM),
            ("right elbow", j::R_FOREARM),
            ("hips", j::HIPS),
            ("head", j::HEAD),
            ("left knee", j::L_LEG),
            ("right knee", j::R_LEG),
        ] {
            let pts: Vec<DVec3> = body.iter().map(|b| b[joint]).collect();
            let n = turns(&pts, fps, 0.1);
            *per_part.entry(part).or_default() += n;
            in_figure += n;
        }
        // A figure whose every accent is a hit (the motion comes to rest on the beat and leaves
        // again) has no turn at speed, and its moves are its hits.
        let hits = g
            .figure
            .keys
            .iter()
            .filter(|k| k.ease == generator::figures::Ease::Hit)
            .count();
        assert!(in_figure + hits > 0, "{}: no sharp moves", g.file);
        total_s += (g.frames.len() - 1) as f64 / fps;
    }
    for (part, n) in &per_part {
        assert!(
            *n as f64 / total_s > 0.1,
            "{part}: only {n} moves in {total_s:.0} s"
        );
    }
}

#[test]
fn hits_fall_on_the_beats_of_each_figure() {
    let out = generated();
    for g in &out.figures {
        let frames_per_beat = out.fps as f64 * 60.0 / g.figure.bpm;
        for k in &g.figure.keys {
            if k.ease == generator::figures::Ease::Hit {
                let off = (k.frame as f64 - k.beat * frames_per_beat).abs();
                assert!(
                    off <= 0.5,
                    "{}: hit at beat {} is {off} frames off its beat",
                    g.file,
                    k.beat
                );
                assert!(
                    (k.beat * 2.0).fract() == 0.0,
                    "{}: hit at beat {}, not on a beat or half beat",
                    g.file,
                    k.beat
                );
            }
        }
    }
}

#[test]
fn the_motion_analyzer_finds_one_strongly_connected_graph_with_moves() {
    let g = danced::mocap::load_library(&[dir()], &danced::mocap::AnalyzeOptions::default())
        .expect("the library loads and analyses");
    let n = g.figures.len();
    let scc = g.largest_scc();
    let secs: f64 = (0..n).map(|f| g.duration_s(f)).sum();
    let moves: usize = g.figures.iter().map(|f| f.moves.len()).sum();
    let mean = secs / n as f64;
    eprintln!(
        "clips {}, figures {n}, transitions {}, dead ends {}, largest SCC {}, moves {moves} ({:.2}/s), mean figure {mean:.2} s",
        g.clips.len(),
        g.transition_count(),
        g.dead_ends().len(),
        scc.len(),
        moves as f64 / secs
    );
    let mut parts = std::collections::BTreeMap::new();
    for f in &g.figures {
        for m in &f.moves {
            *parts.entry(format!("{:?}", m.part)).or_insert(0usize) += 1;
        }
    }
    eprintln!("moves by part: {parts:?}");
    assert!(n >= 36, "figures: {n}");
    assert_eq!(
        scc.len(),
        n,
        "every figure in one strongly connected component"
    );
    assert!(g.dead_ends().is_empty());
    assert!(
        moves as f64 / secs > 1.5,
        "moves per second {}",
        moves as f64 / secs
    );

    // The library serves its purpose: a plan on the shipped demo song puts moves on its beats, and
    // the humanoid follows it within its limits.
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join("config/songs/demo.beats"))
        .expect("the demo song's beats");
    let beats: Vec<danced::beats::Beat> = danced::beats::load_beats_file(&text)
        .unwrap()
        .into_iter()
        .map(|t| danced::beats::Beat { t, strength: 1.0 })
        .collect();
    let track = danced::beats::BeatTrack {
        duration_s: beats.last().unwrap().t + 1.0,
        tempo_bpm: danced::beats::tempo_of(&beats),
        half_way_onset: None,
        beats,
    };
    // The graph the daemon plans with for the humanoid: its moves are the accents of the
    // humanoid's joints.
    let robot = danced::robot::load(root.join("robots/humanoid.toml")).unwrap();
    let g = danced::dance::library_graph(&dir(), None, Some(&robot), None).unwrap();
    let opts = danced::synth::SynthOptions::default();
    let plan = danced::synth::plan(&track, &g, &opts, danced::synth::Algorithm::Greedy, 1).unwrap();
    let m = danced::synth::metrics(&track, &g, &plan);
    eprintln!("demo song, greedy: {m:?}");
    assert!(
        m.coverage_fraction > 0.999,
        "coverage {}",
        m.coverage_fraction
    );
    assert!(
        m.matched_beats as f64 >= 0.8 * m.song_beats as f64,
        "matched {} of {} beats",
        m.matched_beats,
        m.song_beats
    );
    assert!(
        m.avg_speed_deviation <= 0.15,
        "speed deviation {}",
        m.avg_speed_deviation
    );
    let tr = danced::retarget::trajectory(&robot, &g, &plan, robot.tick_hz);
    for j in 0..tr.stats.joints.len() {
        let share = tr.stats.clamped_share(j);
        assert!(
            share < 0.05,
            "{} clamped in {:.1}% of the frames",
            tr.stats.joints[j],
            100.0 * share
        );
    }
}

/// The accents of the arms and the head (local minima of their mean joint speed, as the simulator
/// measures a dance as performed) of every figure at its own tempo: (on a beat, on the "and").
fn upper_body_accents() -> (usize, usize) {
    let index: toml::Value = toml::from_str(&read("index.toml")).unwrap();
    let fps = index["fps"].as_integer().unwrap() as f64;
    let (mut on, mut and) = (0, 0);
    for fig in index["figure"].as_array().unwrap() {
        let b = parse(fig["file"].as_str().unwrap());
        let beat_s = 60.0
            / fig["bpm"]
                .as_float()
                .or(fig["bpm"].as_integer().map(|x| x as f64))
                .unwrap();
        let cols: Vec<usize> = b
            .joints
            .iter()
            .enumerate()
            .filter(|(_, n)| {
                ["LeftArm", "LeftForeArm", "RightArm", "RightForeArm", "Head"].contains(&n.as_str())
            })
            .flat_map(|(k, _)| (0..3).map(move |c| 6 + 3 * (k - 1) + c))
            .collect();
        // speed[i]: at frame i + 1, by central differences
        let speed: Vec<f64> = b
            .frames
            .windows(3)
            .map(|w| {
                cols.iter().map(|&c| (w[2][c] - w[0][c]).abs()).sum::<f64>()
                    / (2.0 * cols.len() as f64)
            })
            .collect();
        let mut minima = Vec::new();
        for i in 1..speed.len().saturating_sub(1) {
            if speed[i] < speed[i - 1] && speed[i] <= speed[i + 1] {
                minima.push(i);
            }
        }
        for (k, &i) in minima.iter().enumerate() {
            let lo = if k > 0 { minima[k - 1] } else { 0 };
            let hi = minima.get(k + 1).copied().unwrap_or(speed.len() - 1);
            let rise = |r: &[f64]| r.iter().cloned().fold(f64::MIN, f64::max) - speed[i];
            // 0.05 rad/s, the simulator's threshold, in degrees per frame
            if rise(&speed[lo..=i]).min(rise(&speed[i..=hi])) < 0.05f64.to_degrees() / fps {
                continue;
            }
            let phase = ((i + 1) as f64 / fps / beat_s).fract();
            let frame_in_beats = 1.01 / fps / beat_s;
            if phase.min(1.0 - phase) <= frame_in_beats {
                on += 1;
            } else if (phase - 0.5).abs() <= frame_in_beats {
                and += 1;
            }
        }
    }
    (on, and)
}

#[test]
fn the_arms_and_head_accent_the_beat_not_the_and() {
    let (on, and) = upper_body_accents();
    assert!(on > 150, "only {on} accents on the beats");
    assert!(
        on >= 2 * and,
        "{on} accents on the beats, {and} on the \"and\": eighth-note accents"
    );
}

/// Every figure's accents as the analyzer finds them on the humanoid's joints (the minima of the
/// mean speed of the joints that follow the dancer, `retarget::watched_angles`), at the figure's
/// own tempo: `(file, strength on the beats, strength off them, accents on, accents off)`, an
/// accent within an eighth of a beat of a beat counting as on it.
fn accents_on_the_humanoid() -> Vec<(String, f64, f64, usize, usize)> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let robot = danced::robot::load(root.join("robots/humanoid.toml")).unwrap();
    let index: toml::Value = toml::from_str(&read("index.toml")).unwrap();
    let fps = index["fps"].as_integer().unwrap() as f64;
    let opts = danced::mocap::AnalyzeOptions {
        move_parts: robot.move_parts(),
        ..Default::default()
    };
    let angles = danced::retarget::watched_angles(&robot, None);
    let watch = danced::mocap::moves::Watch {
        coords: &angles,
        min_rise: danced::retarget::WATCHED_MIN_RISE_RAD_S,
    };
    let mut out = Vec::new();
    for fig in index["figure"].as_array().unwrap() {
        let file = fig["file"].as_str().unwrap();
        let bpm = fig["bpm"]
            .as_float()
            .or(fig["bpm"].as_integer().map(|x| x as f64))
            .unwrap();
        let input = danced::mocap::load_inputs(&[dir().join(file)])
            .unwrap()
            .pop()
            .unwrap();
        let profile = danced::mocap::SkeletonProfile::detect(&input.bvh, &input.skeleton).unwrap();
        let poses = danced::mocap::fk::clip_poses(&input.bvh, &profile);
        let moves = danced::mocap::moves::detect_moves_watching(
            &poses,
            1.0 / fps,
            &opts.move_params(),
            Some(&watch),
        );
        let (mut s_on, mut s_off, mut on, mut off) = (0.0, 0.0, 0, 0);
        for m in &moves {
            let phase = (m.frame as f64 / fps * bpm / 60.0).fract();
            if phase.min(1.0 - phase) <= 0.125 {
                s_on += m.strength as f64;
                on += 1;
            } else {
                s_off += m.strength as f64;
                off += 1;
            }
        }
        out.push((file.to_string(), s_on, s_off, on, off));
    }
    out
}

#[test]
fn every_figure_accents_its_beats_more_than_the_time_between_them_on_the_humanoid() {
    let all = accents_on_the_humanoid();
    let mut bad = Vec::new();
    for (file, s_on, s_off, on, off) in &all {
        eprintln!("{file}: on the beat {on} ({s_on:.1}), off it {off} ({s_off:.1})");
        if s_on <= s_off {
            bad.push(file.clone());
        }
    }
    assert_eq!(all.len(), 36);
    assert!(
        bad.is_empty(),
        "figures whose accents off the beat outweigh those on it: {bad:?}"
    );
}
