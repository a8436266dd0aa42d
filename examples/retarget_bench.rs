//! Benchmark: retarget a whole 4-minute song at 100 Hz onto the 20-joint humanoid (and the arm).
//!
//! `cargo run --release --example retarget_bench` — prints the median of several runs of
//! `danced::retarget::trajectory` over a synthetic library (8 clips of 4 s at 60 fps, moving arms,
//! head and legs, in varied body frames) and a choreography of 2-second segments with time warps, so
//! every tick crosses the real code paths (time warp, pose interpolation, measurement, cross-fades,
//! limits, look-ahead speed limit). Bound: under 50 ms for the humanoid.
//!
//! When `../shared/data` is there (or `DANCED_SHARED_DATA`), it also times the real case: the CMU
//! salsa library (60 fps, 14,762 frames) planned (greedy) on the annotated beats of
//! `freedoom/D_DDTBL2` (223 s).

use danced::mocap::{BodyPart as P, BodyPose, Clip, Edge, Figure, MotionGraph};
use danced::retarget::{self, RetargetOptions};
use danced::synth::{Choreography, Segment, WarpKnot};
use glam::{Quat, Vec3};
use std::time::Instant;

fn pose(t: f32, c: f32) -> BodyPose {
    let turn = Quat::from_rotation_y(c * 0.7 + 0.3 * t);
    let place = |v: Vec3| turn * Vec3::new(v.y, v.z, v.x) + Vec3::new(c, 0.0, 0.5 * t);
    let mut pos = [Vec3::ZERO; 17];
    let mut rot = [Quat::IDENTITY; 17];
    let s = (t * (2.0 + c)).sin();
    let w = (t * 3.1 + c).cos();
    let mut set = |p: P, v: Vec3| pos[p.index()] = place(v);
    set(P::Pelvis, Vec3::new(0.0, 0.0, 0.5 + 0.02 * s));
    set(P::Spine, Vec3::new(0.0, 0.0, 0.6));
    set(P::Chest, Vec3::new(0.05 * s, 0.03 * w, 0.7));
    set(P::Neck, Vec3::new(0.05 * s, 0.04 * w, 0.85));
    set(P::Head, Vec3::new(0.05 * s, 0.04 * w, 0.9));
    for (k, (side, sh, el, ha)) in [
        (1.0, P::LeftUpperArm, P::LeftForearm, P::LeftHand),
        (-1.0, P::RightUpperArm, P::RightForearm, P::RightHand),
    ]
    .into_iter()
    .enumerate()
    {
        let ph = t * (1.5 + k as f32) + c;
        let shoulder = Vec3::new(0.0, 0.1 * side, 0.82);
        let up = Vec3::new(ph.sin(), 0.3 * side, -ph.cos().abs() - 0.2).normalize();
        let elbow = shoulder + up * 0.16;
        let fore = (up + Vec3::new(0.6, 0.0, 0.4 * ph.sin())).normalize();
        set(sh, shoulder);
        set(el, elbow);
        set(ha, elbow + fore * 0.14);
    }
    for (side, th, sn, ft) in [
        (1.0, P::LeftThigh, P::LeftShin, P::LeftFoot),
        (-1.0, P::RightThigh, P::RightShin, P::RightFoot),
    ] {
        set(th, Vec3::new(0.0, 0.05 * side, 0.48));
        set(sn, Vec3::new(0.04 * s * side, 0.05 * side, 0.26));
        set(ft, Vec3::new(0.02 * w, 0.06 * side, 0.04));
    }
    rot[P::Head.index()] = Quat::from_rotation_y(0.4 * w) * Quat::from_rotation_x(0.2 * s);
    BodyPose { pos, rot }
}

fn library() -> MotionGraph {
    let mut g = MotionGraph::default();
    for c in 0..8 {
        let poses = (0..240).map(|f| pose(f as f32 / 60.0, c as f32)).collect();
        g.clips.push(Clip {
            name: format!("synthetic{c}"),
            frame_time_s: 1.0 / 60.0,
            poses,
        });
        // Two figures per clip, sharing the boundary frame.
        for (start, end) in [(0, 120), (120, 239)] {
            let id = g.figures.len();
            g.figures.push(Figure {
                id,
                clip: c,
                start_frame: start,
                end_frame: end,
                moves: vec![],
                legs: Default::default(),
            });
        }
    }
    let n = g.figures.len();
    g.next = (0..n)
        .map(|_| {
            (0..n)
                .map(|to| Edge {
                    to,
                    rot_y: 0.3,
                    offset_xz: [0.1, 0.0],
                    distance: 1.0,
                })
                .collect()
        })
        .collect();
    g
}

fn song(g: &MotionGraph, seconds: f64) -> Choreography {
    let mut segments = vec![];
    let mut t = 0.0;
    let mut k = 0usize;
    while t < seconds {
        let f = (k * 7) % g.figures.len();
        let d = g.duration_s(f);
        let len = 2.0 + 0.1 * (k % 5) as f64;
        segments.push(Segment {
            figure: f,
            start_s: t,
            end_s: t + len,
            warp: vec![
                WarpKnot {
                    song_s: t,
                    local_s: 0.0,
                },
                WarpKnot {
                    song_s: t + 0.4 * len,
                    local_s: 0.5 * d,
                },
                WarpKnot {
                    song_s: t + len,
                    local_s: d,
                },
            ],
        });
        t += len;
        k += 1;
    }
    Choreography {
        duration_s: t,
        segments,
    }
}

/// CPU time of this thread, seconds (less sensitive than the wall clock to other processes on a
/// loaded machine).
fn cpu_s() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes into the timespec we own.
    unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}

/// Median wall-clock milliseconds of `runs` runs (the median CPU milliseconds are printed too).
fn median_ms(runs: usize, f: impl FnMut()) -> f64 {
    median_wall_cpu_ms(runs, f).0
}

/// Median wall-clock and median CPU milliseconds of `runs` runs (the CPU one is printed).
fn median_wall_cpu_ms(runs: usize, mut f: impl FnMut()) -> (f64, f64) {
    let mut wall = Vec::new();
    let mut cpu = Vec::new();
    for _ in 0..runs {
        let (t, c) = (Instant::now(), cpu_s());
        f();
        cpu.push((cpu_s() - c) * 1e3);
        wall.push(t.elapsed().as_secs_f64() * 1e3);
    }
    wall.sort_by(f64::total_cmp);
    cpu.sort_by(f64::total_cmp);
    print!("[cpu {:.1} ms] ", cpu[cpu.len() / 2]);
    (wall[wall.len() / 2], cpu[cpu.len() / 2])
}

fn salsa(root: &str) {
    let data =
        std::env::var("DANCED_SHARED_DATA").unwrap_or_else(|_| format!("{root}/../shared/data"));
    let data = std::path::PathBuf::from(data);
    if !data.join("motion/cmu-salsa").exists() {
        println!(
            "(no shared data at {}: skipping the salsa case)",
            data.display()
        );
        return;
    }
    let opts = danced::mocap::AnalyzeOptions {
        fps: Some(60.0),
        ..Default::default()
    };
    let graph = danced::mocap::load_library(&[data.join("motion/cmu-salsa")], &opts).unwrap();
    let text = std::fs::read_to_string(data.join("music/freedoom/D_DDTBL2.beats")).unwrap();
    let times = danced::beats::load_beats_file(&text).unwrap();
    let track = danced::beats::BeatTrack {
        duration_s: times[times.len() - 1] + 0.4,
        tempo_bpm: 145.0,
        half_way_onset: None,
        beats: times
            .iter()
            .map(|&t| danced::beats::Beat { t, strength: 1.0 })
            .collect(),
    };
    let plan = danced::synth::plan(
        &track,
        &graph,
        &Default::default(),
        danced::synth::Algorithm::Greedy,
        1,
    )
    .unwrap();
    let frames: usize = graph.clips.iter().map(|c| c.poses.len()).sum();
    for name in ["humanoid", "arm"] {
        let robot = danced::robot::load(format!("{root}/robots/{name}.toml")).unwrap();
        let opts = RetargetOptions {
            beats: times.clone(),
            ..Default::default()
        };
        let mut n = 0;
        let ms = median_ms(15, || {
            let t = retarget::trajectory_with(&robot, &graph, &plan, &opts, 100.0);
            n = t.len();
            std::hint::black_box(t);
        });
        println!(
            "{name:9} salsa ({frames} clip frames) on D_DDTBL2, {} segments: {} joints x {n} frames at 100 Hz: median {ms:.1} ms",
            plan.segments.len(),
            robot.joints.len()
        );
    }
}

fn main() {
    let root = env!("CARGO_MANIFEST_DIR");
    let g = library();
    let c = song(&g, 240.0);
    let beats: Vec<f64> = (0..)
        .map(|k| k as f64 * 60.0 / 128.0)
        .take_while(|&t| t < 240.0)
        .collect();
    println!(
        "song {:.1} s, {} segments, library {} figures",
        c.duration_s,
        c.segments.len(),
        g.figures.len()
    );
    for name in ["humanoid", "arm"] {
        let robot = danced::robot::load(format!("{root}/robots/{name}.toml")).unwrap();
        let mut cpu_by_legs = Vec::new();
        for (what, legs) in [
            ("stance", danced::robot::LegsMode::Stance),
            ("mocap legs", danced::robot::LegsMode::Mocap),
            ("dance legs", danced::robot::LegsMode::Dance),
        ] {
            let opts = RetargetOptions {
                beats: beats.clone(),
                legs: Some(legs),
                ..Default::default()
            };
            let mut frames = 0;
            let (ms, cpu) = median_wall_cpu_ms(15, || {
                let t = retarget::trajectory_with(&robot, &g, &c, &opts, 100.0);
                frames = t.len();
                std::hint::black_box(t);
            });
            cpu_by_legs.push(cpu);
            println!(
                "{name:9} {what:10} {} joints x {frames} frames at 100 Hz: median {ms:.1} ms ({:.2} us/frame, {:.1} ms per minute of music)",
                robot.joints.len(),
                ms * 1e3 / frames as f64,
                ms * 60.0 / c.duration_s
            );
        }
        if name == "humanoid" {
            // The legs' share of planning: the dance legs' CPU over the stance's, per minute.
            let legs_s = (cpu_by_legs[2] - cpu_by_legs[0]) * 1e-3 * 60.0 / c.duration_s;
            println!(
                "{name:9} planning with dance legs: {legs_s:.4} s of CPU per minute of music over stance (the whole retargeting {:.4} s)",
                cpu_by_legs[2] * 1e-3 * 60.0 / c.duration_s
            );
        }
        let t = retarget::trajectory(&robot, &g, &c, 100.0);
        let mut sink = 0.0;
        let lookups = 1_000_000;
        let ms = median_ms(5, || {
            for i in 0..lookups {
                sink += t.frame_at(i as f64 * 2.4e-4)[0];
            }
        });
        std::hint::black_box(sink);
        println!(
            "{name:9} frame_at: {:.1} ns per lookup",
            ms * 1e6 / lookups as f64
        );
    }
    salsa(root);
}
