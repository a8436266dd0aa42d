//! Retargeting against the public API with hand-built poses and dances: golden poses on both robots,
//! invariance to where the dancer stands and faces, blending across figure boundaries, and property
//! tests that every frame of any dance is within every joint's limits and speed limit.

use danced::mocap::{BodyPart as P, BodyPose, Clip, Edge, Figure, MotionGraph};
use danced::retarget::{self, RetargetOptions, Retargeter, Trajectory};
use danced::robot::{self, LegsMode, Robot};
use danced::synth::{Choreography, Segment, WarpKnot};
use glam::{Quat, Vec3};
use proptest::prelude::*;
use std::f64::consts::{FRAC_PI_2, PI};

fn load(name: &str) -> Robot {
    robot::load(format!("{}/robots/{name}.toml", env!("CARGO_MANIFEST_DIR"))).unwrap()
}

/// A stick figure, body height ~1, facing world +Z (left = +X, up = +Y) before `yaw` about the
/// vertical and a shift on the floor. Arm directions are given in the body frame (x forward,
/// y left, z up).
#[derive(Clone, Copy)]
struct Stick {
    l_upper: Vec3,
    l_fore: Vec3,
    r_upper: Vec3,
    r_fore: Vec3,
    yaw: f32,
    shift: Vec3,
    scale: f32,
}

fn body_to_world(v: Vec3) -> Vec3 {
    // body x forward -> world +Z, body y left -> world +X, body z up -> world +Y
    Vec3::new(v.y, v.z, v.x)
}

impl Stick {
    fn new(l_upper: Vec3, l_fore: Vec3, r_upper: Vec3, r_fore: Vec3) -> Stick {
        Stick {
            l_upper,
            l_fore,
            r_upper,
            r_fore,
            yaw: 0.0,
            shift: Vec3::ZERO,
            scale: 1.0,
        }
    }
    fn pose(&self) -> BodyPose {
        let turn = Quat::from_rotation_y(self.yaw);
        let place = |body: Vec3| turn * (body_to_world(body) * self.scale) + self.shift;
        let mut pos = [Vec3::ZERO; 17];
        let mut set = |p: P, v: Vec3| pos[p.index()] = place(v);
        set(P::Pelvis, Vec3::new(0.0, 0.0, 0.5));
        set(P::Spine, Vec3::new(0.0, 0.0, 0.6));
        set(P::Chest, Vec3::new(0.0, 0.0, 0.7));
        set(P::Neck, Vec3::new(0.0, 0.0, 0.85));
        set(P::Head, Vec3::new(0.0, 0.0, 0.9));
        for (s, up, fore, sh, el, ha) in [
            (
                1.0,
                self.l_upper,
                self.l_fore,
                P::LeftUpperArm,
                P::LeftForearm,
                P::LeftHand,
            ),
            (
                -1.0,
                self.r_upper,
                self.r_fore,
                P::RightUpperArm,
                P::RightForearm,
                P::RightHand,
            ),
        ] {
            let shoulder = Vec3::new(0.0, 0.1 * s, 0.82);
            let elbow = shoulder + up.normalize() * 0.16;
            set(sh, shoulder);
            set(el, elbow);
            set(ha, elbow + fore.normalize() * 0.14);
        }
        for (s, th, sh, ft) in [
            (1.0, P::LeftThigh, P::LeftShin, P::LeftFoot),
            (-1.0, P::RightThigh, P::RightShin, P::RightFoot),
        ] {
            set(th, Vec3::new(0.0, 0.05 * s, 0.48));
            set(sh, Vec3::new(0.0, 0.05 * s, 0.26));
            set(ft, Vec3::new(0.0, 0.05 * s, 0.04));
        }
        BodyPose {
            pos,
            rot: [Quat::IDENTITY; 17],
        }
    }
}

const LEFT: Vec3 = Vec3::Y;
const RIGHT: Vec3 = Vec3::NEG_Y;
const DOWN: Vec3 = Vec3::NEG_Z;
const FWD: Vec3 = Vec3::X;

fn t_pose() -> Stick {
    Stick::new(LEFT, LEFT, RIGHT, RIGHT)
}
fn arms_down() -> Stick {
    Stick::new(DOWN, DOWN, DOWN, DOWN)
}
fn arms_forward() -> Stick {
    Stick::new(FWD, FWD, FWD, FWD)
}
fn elbows_bent() -> Stick {
    Stick::new(DOWN, FWD, DOWN, FWD)
}

/// A graph of one clip per pose list, one figure per clip, every figure may follow every other.
fn graph_of(clips: Vec<Vec<BodyPose>>, frame_time_s: f64) -> MotionGraph {
    let n = clips.len();
    let mut g = MotionGraph::default();
    for (i, poses) in clips.into_iter().enumerate() {
        let end = poses.len() - 1;
        g.clips.push(Clip {
            name: format!("clip{i}"),
            frame_time_s,
            poses,
        });
        g.figures.push(Figure {
            id: i,
            clip: i,
            start_frame: 0,
            end_frame: end,
            moves: vec![],
            legs: Default::default(),
        });
    }
    for _ in 0..n {
        g.next.push(
            (0..n)
                .map(|to| Edge {
                    to,
                    rot_y: 0.0,
                    offset_xz: [0.0, 0.0],
                    distance: 0.0,
                })
                .collect(),
        );
    }
    g
}

/// Segments playing `figures` back to back at normal speed.
fn dance(g: &MotionGraph, figures: &[usize]) -> Choreography {
    let mut t = 0.0;
    let mut segments = vec![];
    for &f in figures {
        let d = g.duration_s(f);
        segments.push(Segment::at_own_speed(f, t, d));
        t += d;
    }
    Choreography {
        duration_s: t,
        segments,
    }
}

/// The raw mapped pose of a held stick figure.
fn map(robot: &Robot, stick: Stick, legs: Option<LegsMode>) -> Vec<f64> {
    let g = graph_of(vec![vec![stick.pose(); 2]], 0.5);
    let c = dance(&g, &[0]);
    let opts = RetargetOptions {
        legs,
        ..Default::default()
    };
    Retargeter::new(robot, &g, &c, &opts).pose_at(0.2)
}

fn angle(robot: &Robot, pose: &[f64], name: &str) -> f64 {
    pose[robot.joint_index(name).unwrap()]
}

fn assert_near(got: f64, want: f64, tol: f64, what: &str) {
    assert!(
        (got - want).abs() <= tol,
        "{what}: got {got:.4}, want {want:.4}"
    );
}

#[test]
fn t_pose_gives_the_op3_zero_pose() {
    let r = load("humanoid");
    let pose = map(&r, t_pose(), Some(LegsMode::Mocap));
    for (j, a) in r.joints.iter().zip(&pose) {
        assert_near(*a, 0.0, 1e-4, &j.name);
    }
}

#[test]
fn arms_down_gives_the_op3_shoulder_roll() {
    let r = load("humanoid");
    let pose = map(&r, arms_down(), Some(LegsMode::Stance));
    assert_near(angle(&r, &pose, "l_sho_roll"), 1.3, 1e-3, "l_sho_roll");
    assert_near(angle(&r, &pose, "r_sho_roll"), -1.3, 1e-3, "r_sho_roll");
    for n in [
        "l_sho_pitch",
        "r_sho_pitch",
        "l_el",
        "r_el",
        "head_pan",
        "head_tilt",
    ] {
        assert_near(angle(&r, &pose, n), 0.0, 1e-4, n);
    }
    // The stance legs are the rest pose.
    for n in [
        "l_hip_pitch",
        "r_hip_pitch",
        "l_knee",
        "r_knee",
        "l_ank_pitch",
        "r_ank_pitch",
        "l_hip_roll",
    ] {
        assert_near(
            angle(&r, &pose, n),
            r.joints[r.joint_index(n).unwrap()].rest_rad,
            1e-9,
            n,
        );
    }
}

#[test]
fn arms_forward_and_elbows_bent_follow_the_op3_axes() {
    let r = load("humanoid");
    let pose = map(&r, arms_forward(), None);
    // Positive l_sho_pitch swings a hanging arm backwards about +y; r_sho_pitch's axis is -y.
    assert_near(
        angle(&r, &pose, "l_sho_pitch"),
        -FRAC_PI_2,
        1e-4,
        "l_sho_pitch",
    );
    assert_near(
        angle(&r, &pose, "r_sho_pitch"),
        FRAC_PI_2,
        1e-4,
        "r_sho_pitch",
    );
    assert_near(angle(&r, &pose, "l_sho_roll"), 1.3, 1e-3, "l_sho_roll");
    let pose = map(&r, elbows_bent(), None);
    assert_near(angle(&r, &pose, "l_el"), FRAC_PI_2, 1e-4, "l_el");
    assert_near(angle(&r, &pose, "r_el"), -FRAC_PI_2, 1e-4, "r_el");
}

#[test]
fn angles_do_not_depend_on_where_the_dancer_stands_faces_or_how_tall() {
    let r = load("humanoid");
    let a = load("arm");
    for base in [
        t_pose(),
        arms_down(),
        arms_forward(),
        elbows_bent(),
        Stick::new(
            Vec3::new(0.5, 0.3, 0.6),
            FWD,
            Vec3::new(0.2, -0.8, -0.3),
            Vec3::Z,
        ),
    ] {
        let mut moved = base;
        moved.yaw = 2.1;
        moved.shift = Vec3::new(3.0, 0.0, -1.5);
        moved.scale = 1.7;
        for robot in [&r, &a] {
            let (p, q) = (
                map(robot, base, Some(LegsMode::Mocap)),
                map(robot, moved, Some(LegsMode::Mocap)),
            );
            for (j, (x, y)) in robot.joints.iter().zip(p.iter().zip(&q)) {
                assert_near(*y, *x, 1e-4, &j.name);
            }
        }
    }
}

#[test]
fn head_turn_and_nod_against_the_chest() {
    let r = load("humanoid");
    let mut pose = arms_down().pose();
    // Turn the head 0.4 rad to the dancer's left (about world +Y, the body's up).
    pose.rot[P::Head.index()] = Quat::from_rotation_y(0.4);
    let g = graph_of(vec![vec![pose; 2]], 0.5);
    let c = dance(&g, &[0]);
    let p = Retargeter::new(&r, &g, &c, &RetargetOptions::default()).pose_at(0.1);
    assert_near(angle(&r, &p, "head_pan"), 0.4, 1e-4, "head_pan");
    assert_near(angle(&r, &p, "head_tilt"), 0.0, 1e-4, "head_tilt");
    // Chin up: rotate about the body's right axis (world -X), so the face turns towards +Y.
    pose.rot[P::Head.index()] = Quat::from_rotation_x(-0.3);
    let g = graph_of(vec![vec![pose; 2]], 0.5);
    let p = Retargeter::new(&r, &g, &c, &RetargetOptions::default()).pose_at(0.1);
    assert_near(angle(&r, &p, "head_tilt"), 0.3, 1e-4, "head_tilt");
}

/// Two figures of 1 s at 50 fps that disagree completely: arms down, then arms forward.
fn arms_down_then_forward() -> MotionGraph {
    graph_of(
        vec![
            vec![arms_down().pose(); 51],
            vec![arms_forward().pose(); 51],
        ],
        0.02,
    )
}

#[test]
fn figure_boundaries_cross_fade_and_speed_stays_within_limits() {
    let r = load("humanoid");
    let g = arms_down_then_forward();
    let c = dance(&g, &[0, 1, 0]);
    let rt = Retargeter::new(&r, &g, &c, &RetargetOptions::default());
    let j = r.joint_index("l_sho_pitch").unwrap();
    let at = |t: f64| rt.pose_at(t)[j];
    // Away from the boundary at 1 s each figure is itself; at it, half-way.
    assert_near(at(0.5), 0.0, 1e-6, "figure 0");
    assert_near(at(1.5), -FRAC_PI_2, 1e-6, "figure 1");
    assert_near(at(1.0), -FRAC_PI_2 / 2.0, 1e-6, "boundary");
    // Continuous: no jump larger than the fade's slope allows.
    let steps: Vec<f64> = (0..300)
        .map(|k| (at(k as f64 * 0.01 + 0.01) - at(k as f64 * 0.01)).abs())
        .collect();
    assert!(
        steps.iter().all(|&s| s < 0.1),
        "max step {:?}",
        steps.iter().cloned().fold(0.0, f64::max)
    );
    let traj = retarget::trajectory(&r, &g, &c, 100.0);
    assert_within_limits(&r, &traj);
    assert!(
        traj.stats.speed_limited[j] > 0,
        "a quarter turn in 0.3 s is faster than 4 rad/s"
    );
    // Arrives on time: at the middle of figure 1 the joint is where the dancer is.
    assert_near(traj.frame_at(1.5)[j], -FRAC_PI_2, 1e-6, "arrived");
}

#[test]
fn a_boundary_inside_one_clip_keeps_the_motion_at_its_speed() {
    let r = load("humanoid");
    // One clip whose left arm swings forward at a steady 0.3 rad/s, cut into two figures that meet
    // at 1 s: the cross-fade plays both on through the clip's frames, so the arm neither slows at
    // the boundary (an accent off the beat) nor jumps.
    let poses: Vec<BodyPose> = (0..=100)
        .map(|k| {
            let a = 0.006 * k as f32;
            let mut s = arms_down();
            s.l_upper = DOWN * a.cos() + FWD * a.sin();
            s.l_fore = s.l_upper;
            s.pose()
        })
        .collect();
    let mut g = graph_of(vec![poses], 0.02);
    g.figures[0].end_frame = 50;
    let mut second = g.figures[0].clone();
    (second.id, second.start_frame, second.end_frame) = (1, 50, 100);
    g.figures.push(second);
    g.next = vec![g.next[0].clone(), vec![]];
    g.next[0][0].to = 1;
    let c = dance(&g, &[0, 1]);
    let rt = Retargeter::new(&r, &g, &c, &RetargetOptions::default());
    let j = r.joint_index("l_sho_pitch").unwrap();
    let speed = |t: f64| (rt.pose_at(t + 0.01)[j] - rt.pose_at(t - 0.01)[j]).abs() / 0.02;
    let away = speed(0.5);
    assert_near(away, 0.3, 0.01, "the swing's speed");
    for k in 0..=40 {
        let t = 0.8 + 0.01 * k as f64;
        assert_near(speed(t), away, 0.02 * away, &format!("speed at {t:.2} s"));
    }
}

#[test]
fn trajectory_frames_and_lookups() {
    let r = load("arm");
    let g = graph_of(
        vec![(0..40)
            .map(|k| Stick::new(Vec3::new(0.1 * k as f32, 0.2, -1.0), FWD, DOWN, DOWN).pose())
            .collect()],
        0.05,
    );
    let c = dance(&g, &[0, 0]);
    let traj = retarget::trajectory(&r, &g, &c, 50.0);
    assert_eq!(traj.joints(), 6);
    assert_eq!(traj.len(), (c.duration_s * 50.0).round() as usize + 1);
    assert_eq!(traj.frame_at(0.0), traj.frame(0));
    assert_eq!(traj.frame_at(0.5), traj.frame(25));
    assert_eq!(traj.frame_at(0.519), traj.frame(25));
    assert_eq!(traj.frame_at(-3.0), traj.frame(0));
    assert_eq!(traj.frame_at(1e9), traj.frame(traj.len() - 1));
    assert_eq!(traj.rest, r.rest_pose());
    let json = traj.to_json();
    assert_eq!(json["joints"].as_array().unwrap().len(), 6);
    assert_eq!(json["frames"][25][0].as_f64().unwrap(), 0.5);
    assert_eq!(json["frames"][25].as_array().unwrap().len(), 7);
    let csv = traj.to_csv(&r);
    let mut lines = csv.lines();
    assert!(lines.next().unwrap().starts_with("t,shoulder_pan_rad,"));
    assert_eq!(lines.count(), traj.len());
}

#[test]
fn empty_dance_is_the_rest_pose() {
    let r = load("humanoid");
    let g = MotionGraph::default();
    let c = Choreography::default();
    assert_eq!(
        Retargeter::new(&r, &g, &c, &RetargetOptions::default()).pose_at(3.0),
        r.rest_pose()
    );
    let t = retarget::trajectory(&r, &g, &c, 100.0);
    assert_eq!(t.len(), 1);
    assert_eq!(t.frame_at(5.0), &r.rest_pose()[..]);
}

#[test]
fn stance_bounces_on_the_beat() {
    let r = load("humanoid");
    let g = graph_of(vec![vec![arms_down().pose(); 101]], 0.04);
    let c = dance(&g, &[0]);
    let opts = RetargetOptions {
        beats: vec![0.5, 1.0, 1.5, 2.0, 2.5, 3.0],
        legs: Some(LegsMode::Stance),
        ..Default::default()
    };
    let rt = Retargeter::new(&r, &g, &c, &opts);
    let k = r.joint_index("l_knee").unwrap();
    let bend = r.mapping.legs.knee_bend_rad;
    assert_near(
        rt.pose_at(1.0)[k],
        bend + r.mapping.legs.bounce_rad,
        1e-9,
        "deepest on the beat",
    );
    assert_near(rt.pose_at(1.25)[k], bend, 1e-9, "straightest between beats");
    let traj = retarget::trajectory_with(&r, &g, &c, &opts, 100.0);
    assert_within_limits(&r, &traj);
}

#[test]
fn mocap_legs_keep_the_pelvis_over_the_feet() {
    let r = load("humanoid");
    // The dancer steps both feet 0.1 forward: the common offset is taken out.
    let mut pose = arms_down().pose();
    for p in [P::LeftShin, P::LeftFoot, P::RightShin, P::RightFoot] {
        pose.pos[p.index()].z += if p == P::LeftFoot || p == P::RightFoot {
            0.1
        } else {
            0.05
        };
    }
    let g = graph_of(vec![vec![pose; 2]], 0.5);
    let c = dance(&g, &[0]);
    let p = Retargeter::new(
        &r,
        &g,
        &c,
        &RetargetOptions {
            legs: Some(LegsMode::Mocap),
            ..Default::default()
        },
    )
    .pose_at(0.1);
    // Feet under the hips: the hip flexes as much as the ankle (equal thigh and shin), instead of
    // the 0.2 rad more a foot 0.1 ahead of the hip would need.
    assert_near(
        -angle(&r, &p, "l_hip_pitch"),
        angle(&r, &p, "l_ank_pitch"),
        0.01,
        "left",
    );
    assert_near(
        angle(&r, &p, "r_hip_pitch"),
        -angle(&r, &p, "r_ank_pitch"),
        0.01,
        "right",
    );
    assert!(
        angle(&r, &p, "l_knee") > 0.1,
        "the longer human leg bends the robot's knee"
    );
}

fn assert_within_limits(robot: &Robot, traj: &Trajectory) {
    for (k, f) in traj.frames().enumerate() {
        for (j, joint) in robot.joints.iter().enumerate() {
            let a = f[j];
            assert!(
                a.is_finite() && a >= joint.min_rad && a <= joint.max_rad,
                "frame {k} {}: {a}",
                joint.name
            );
            if k > 0 {
                let step = (a - traj.frame(k - 1)[j]).abs();
                assert!(
                    step <= joint.max_speed_rad_s / traj.tick_hz + 1e-12,
                    "frame {k} {}: step {step}",
                    joint.name
                );
            }
        }
    }
}

fn arb_vec() -> impl Strategy<Value = Vec3> {
    (-1.0f32..1.0, -1.0f32..1.0, -1.0f32..1.0).prop_map(|(x, y, z)| Vec3::new(x, y, z))
}

fn arb_pose() -> impl Strategy<Value = BodyPose> {
    (
        proptest::collection::vec(arb_vec(), 17),
        proptest::collection::vec((arb_vec(), -PI..PI), 17),
        0.0f32..1.0,
    )
        .prop_map(|(pos, rot, wild)| {
            let mut p = t_pose().pose();
            for k in 0..17 {
                // Mostly a jittered body, sometimes anything at all (degenerate bones included).
                p.pos[k] = if wild > 0.8 {
                    pos[k]
                } else {
                    p.pos[k] + pos[k] * 0.3
                };
                let axis = rot[k].0.try_normalize().unwrap_or(Vec3::Y);
                p.rot[k] = Quat::from_axis_angle(axis, rot[k].1 as f32);
            }
            p
        })
}

fn arb_dance() -> impl Strategy<Value = (MotionGraph, Choreography)> {
    (
        proptest::collection::vec(proptest::collection::vec(arb_pose(), 2..6), 1..4),
        proptest::collection::vec((0usize..8, 0.05f64..1.5, 0.3f64..3.0), 1..6),
    )
        .prop_map(|(clips, segs)| {
            let g = graph_of(clips, 0.1);
            let mut t = 0.0;
            let mut segments = vec![];
            for (f, len, speed) in segs {
                let f = f % g.figures.len();
                let d = g.duration_s(f);
                // A warp with a knot in the middle: two speeds.
                let mid = (len * 0.5, (d * 0.5 * speed).min(d));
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
                            song_s: t + mid.0,
                            local_s: mid.1,
                        },
                        WarpKnot {
                            song_s: t + len,
                            local_s: d,
                        },
                    ],
                });
                t += len;
            }
            (
                g,
                Choreography {
                    duration_s: t,
                    segments,
                },
            )
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn every_frame_is_within_limits_and_speed_limits((g, c) in arb_dance(), mocap in any::<bool>(), hz in prop_oneof![Just(50.0), Just(100.0), Just(333.0)]) {
        for name in ["humanoid", "arm"] {
            let r = load(name);
            let opts = RetargetOptions {
                legs: Some(if mocap { LegsMode::Mocap } else { LegsMode::Stance }),
                beats: (0..20).map(|k| k as f64 * 0.4).collect(),
                ..Default::default()
            };
            let traj = retarget::trajectory_with(&r, &g, &c, &opts, hz);
            prop_assert_eq!(traj.len(), (c.duration_s * hz + 1e-9).floor() as usize + 1);
            assert_within_limits(&r, &traj);
        }
    }

    #[test]
    fn raw_pose_is_finite_for_any_pose(pose in arb_pose(), t in -1.0f64..2.0) {
        let g = graph_of(vec![vec![pose; 2]], 0.5);
        let c = dance(&g, &[0]);
        for name in ["humanoid", "arm"] {
            let r = load(name);
            let opts = RetargetOptions { legs: Some(LegsMode::Mocap), ..Default::default() };
            let p = Retargeter::new(&r, &g, &c, &opts).pose_at(t);
            prop_assert!(p.iter().all(|a| a.is_finite()), "{:?}", p);
        }
    }
}

/// A click track: `seconds` of 120 BPM clicks at 22.05 kHz.
fn click_song(path: &std::path::Path, seconds: f64) {
    let spec = hound::WavSpec {
        channels: 1,
        sample_rate: 22050,
        bits_per_sample: 16,
        sample_format: hound::SampleFormat::Int,
    };
    let mut w = hound::WavWriter::create(path, spec).unwrap();
    let n = (seconds * 22050.0) as usize;
    for i in 0..n {
        let t = i as f64 / 22050.0;
        let since = t % 0.5;
        let v = if since < 0.03 {
            (-since * 120.0).exp() * (t * 2.0 * PI * 880.0).sin() * 0.8
        } else {
            0.0
        };
        w.write_sample((v * 32767.0) as i16).unwrap();
    }
    w.finalize().unwrap();
}

fn export_fixture() -> (tempfile::TempDir, std::path::PathBuf, std::path::PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let song = dir.path().join("clicks.wav");
    click_song(&song, 12.0);
    let lib = dir.path().join("lib");
    std::fs::create_dir(&lib).unwrap();
    for f in [
        "05_side_sway.bvh",
        "14_arm_wave.bvh",
        "29_overhead_sway.bvh",
    ] {
        std::fs::copy(
            format!("{}/config/library/{f}", env!("CARGO_MANIFEST_DIR")),
            lib.join(f),
        )
        .unwrap();
    }
    (dir, song, lib)
}

fn danced(args: &[&std::ffi::OsStr]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_danced"))
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn export_writes_json_within_limits_and_csv_with_ticks() {
    let (dir, song, lib) = export_fixture();
    let robot_path = format!("{}/robots/humanoid.toml", env!("CARGO_MANIFEST_DIR"));
    let r = load("humanoid");
    for ext in ["json", "csv"] {
        let out = dir.path().join(format!("dance.{ext}"));
        let o = danced(&[
            "export".as_ref(),
            "--song".as_ref(),
            song.as_os_str(),
            "--robot".as_ref(),
            robot_path.as_ref(),
            "--library".as_ref(),
            lib.as_os_str(),
            "--algorithm".as_ref(),
            "greedy".as_ref(),
            "--out".as_ref(),
            out.as_os_str(),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let text = std::fs::read_to_string(&out).unwrap();
        if ext == "json" {
            let v: serde_json::Value = serde_json::from_str(&text).unwrap();
            assert_eq!(v["robot"], "op3-humanoid");
            assert_eq!(v["tick_hz"], 100.0);
            let joints = v["joints"].as_array().unwrap();
            assert_eq!(joints.len(), 20);
            assert_eq!(
                (joints[0]["name"].as_str(), joints[0]["id"].as_u64()),
                (Some("r_sho_pitch"), Some(1))
            );
            let frames = v["frames"].as_array().unwrap();
            assert!(frames.len() >= 1100, "12 s at 100 Hz: {}", frames.len());
            let mut prev: Option<Vec<f64>> = None;
            for (k, f) in frames.iter().enumerate() {
                let f: Vec<f64> = f
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|x| x.as_f64().unwrap())
                    .collect();
                assert!((f[0] - k as f64 / 100.0).abs() < 1e-9);
                for (j, joint) in joints.iter().enumerate() {
                    let (lo, hi, v) = (
                        joint["min_rad"].as_f64().unwrap(),
                        joint["max_rad"].as_f64().unwrap(),
                        f[j + 1],
                    );
                    assert!(v >= lo && v <= hi, "frame {k} joint {j}: {v}");
                    if let Some(p) = &prev {
                        assert!(
                            (v - p[j + 1]).abs()
                                <= joint["max_speed_rad_s"].as_f64().unwrap() / 100.0 + 1e-9
                        );
                    }
                }
                prev = Some(f);
            }
        } else {
            let mut lines = text.lines();
            let head: Vec<&str> = lines.next().unwrap().split(',').collect();
            assert_eq!(head.len(), 1 + 2 * 20);
            assert_eq!(
                (head[1], head[21]),
                ("r_sho_pitch_rad", "r_sho_pitch_ticks")
            );
            let row: Vec<f64> = lines
                .nth(100)
                .unwrap()
                .split(',')
                .map(|x| x.parse().unwrap())
                .collect();
            assert_eq!(row[0], 1.0);
            for j in 0..20 {
                assert_eq!(
                    row[21 + j] as i32,
                    r.joints[j].to_ticks(row[1 + j]),
                    "ticks of joint {j}"
                );
            }
        }
    }
}

#[test]
fn export_refuses_bad_input_with_one_clear_line() {
    let (dir, song, lib) = export_fixture();
    let bad_robot = format!(
        "{}/tests/fixtures/robots/unknown_bus.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let out = dir.path().join("x.json");
    let o = danced(&[
        "export".as_ref(),
        "--song".as_ref(),
        song.as_os_str(),
        "--robot".as_ref(),
        bad_robot.as_ref(),
        "--library".as_ref(),
        lib.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
    ]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("unknown_bus.toml:") && err.contains("unknown bus `legs`"),
        "{err}"
    );
    assert!(!out.exists());
    let robot_path = format!("{}/robots/arm.toml", env!("CARGO_MANIFEST_DIR"));
    let txt = dir.path().join("x.txt");
    let o = danced(&[
        "export".as_ref(),
        "--song".as_ref(),
        song.as_os_str(),
        "--robot".as_ref(),
        robot_path.as_ref(),
        "--out".as_ref(),
        txt.as_os_str(),
    ]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains(".csv or .json"));
}

#[test]
fn dance_legs_step_on_the_beat_within_limits_from_the_stance() {
    let r = load("humanoid");
    let g = graph_of(vec![vec![arms_down().pose(); 201]], 0.05);
    let c = dance(&g, &[0]);
    let beats: Vec<f64> = (0..16).map(|k| 0.5 + 0.6 * k as f64).collect();
    let opts = RetargetOptions {
        beats: beats.clone(),
        legs: Some(LegsMode::Dance),
        ..Default::default()
    };
    let rt = Retargeter::new(&r, &g, &c, &opts);
    let plan = rt.leg_plan().expect("a leg plan in dance mode");
    assert!(plan.touchdowns.iter().filter(|t| t.stepped).count() >= 5);
    // Before the first transfer the legs are the stance, which is the rest pose.
    let p0 = rt.pose_at(0.2);
    for n in [
        "l_hip_pitch",
        "r_knee",
        "l_ank_pitch",
        "r_hip_roll",
        "l_ank_roll",
    ] {
        let rest = r.joints[r.joint_index(n).unwrap()].rest_rad;
        assert_near(angle(&r, &p0, n), rest, 2e-3, n);
    }
    // The hips roll both ways (weight shifts) and each knee bends more than the stance (steps).
    let traj = retarget::trajectory_with(&r, &g, &c, &opts, 100.0);
    assert_within_limits(&r, &traj);
    let col = |n: &str| -> Vec<f64> {
        let j = r.joint_index(n).unwrap();
        traj.frames().map(|f| f[j]).collect()
    };
    let roll = col("l_hip_roll");
    let (lo, hi) = roll
        .iter()
        .fold((0.0f64, 0.0f64), |(a, b), x| (a.min(*x), b.max(*x)));
    assert!(lo < -0.05 && hi > 0.05, "hip roll {lo}..{hi}");
    let lk = col("l_knee").iter().cloned().fold(0.0, f64::max);
    let rk = col("r_knee").iter().cloned().fold(0.0, f64::min);
    assert!(lk > 0.75 && rk < -0.75, "knees {lk} {rk}");
}

/// A song at 16 kHz with a drum hit at each of `hits` (seconds): a low thump and a burst of noise.
fn drum_song(hits: &[f64], seconds: f64) -> danced::audio::Pcm {
    let sr = 16_000u32;
    let n = (seconds * sr as f64) as usize;
    let mut samples = vec![0.0f32; n];
    let mut seed = 12345u64;
    for &h in hits {
        let s0 = (h * sr as f64).round() as usize;
        for i in 0..(sr as usize / 10).min(n.saturating_sub(s0)) {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let noise = ((seed >> 33) as f64 / (1u64 << 31) as f64) - 1.0;
            let t = i as f64 / sr as f64;
            let thump = (2.0 * PI * 80.0 * t).sin();
            samples[s0 + i] += (0.5 * (0.6 * noise + thump) * (-t * 40.0).exp()) as f32;
        }
    }
    danced::audio::Pcm {
        samples,
        sample_rate: sr,
    }
}

fn grid(bpm: f64, from: f64, to: f64) -> Vec<f64> {
    (0..)
        .map(|k| from + k as f64 * 60.0 / bpm)
        .take_while(|t| *t < to)
        .collect()
}

/// The touchdowns (time, foot's column, whether it stepped) of the humanoid's dance legs on
/// `beats` (seconds) with the beat track's half-way onset, the feet in place.
fn humanoid_legs(
    beats: &[f64],
    half_way_onset: Option<f64>,
    seconds: f64,
) -> Vec<(f64, usize, bool)> {
    let r = load("humanoid");
    let frames = (seconds / 0.05) as usize + 1;
    let g = graph_of(vec![vec![arms_down().pose(); frames]], 0.05);
    let c = dance(&g, &[0]);
    let opts = RetargetOptions {
        beats: beats.to_vec(),
        half_way_onset,
        legs: Some(LegsMode::Dance),
        ..Default::default()
    };
    let rt = Retargeter::new(&r, &g, &c, &opts);
    let plan = rt.leg_plan().expect("a leg plan in dance mode");
    assert_eq!(plan.clamped, 0);
    plan.touchdowns
        .iter()
        .map(|t| (t.t, t.foot.col(), t.stepped))
        .collect()
}

/// A slow song (80 BPM) whose beats alone sound: the tracker finds them, finds no pulse half-way
/// between them, and the legs touch down on its beats only. A beat list with nothing measured
/// half-way between its beats is taken as a fast song's at half tempo, and half its touchdowns
/// fall half-way between two beats, on the slow song's "and".
#[test]
fn a_slow_song_without_a_pulse_half_way_touches_down_on_its_beats() {
    let song = grid(80.0, 0.5, 39.5);
    let track = danced::beats::track(&drum_song(&song, 40.0), danced::beats::Method::Default);
    assert!((track.tempo_bpm - 80.0).abs() < 1.0, "{}", track.tempo_bpm);
    let half_way = track.half_way_onset.expect("measured");
    assert!(half_way < danced::legs::plan::HALF_WAY_PULSE, "{half_way}");
    let beats = track.times();
    let on_a_beat = |t: f64| beats.iter().any(|b| (b - t).abs() < 1e-9);
    let legs = humanoid_legs(&beats, track.half_way_onset, 40.0);
    assert!(legs.len() >= 15, "{} touchdowns", legs.len());
    for &(t, _, _) in &legs {
        assert!(on_a_beat(t), "a touchdown at {t} s, not on a beat");
    }
    let unmeasured = humanoid_legs(&beats, None, 40.0);
    let off = unmeasured
        .iter()
        .filter(|&&(t, _, _)| !on_a_beat(t))
        .count();
    assert!(3 * off >= unmeasured.len(), "{off} of {}", unmeasured.len());
}

/// A fast song (160 BPM, a hit on every beat) given at half tempo (every other beat, as a
/// tracker may take it): the half-way onset measured on the song says its half-way points are
/// beats, and each foot touches down in every 7 of the song's beats (a beat to spare in 8), on
/// the song's beats.
#[test]
fn a_fast_song_at_half_tempo_lifts_each_foot_in_every_eight_of_its_beats() {
    let song = grid(160.0, 0.5, 39.5);
    let pcm = drum_song(&song, 40.0);
    let half: Vec<f64> = song.iter().step_by(2).copied().collect();
    let half_way = danced::beats::half_way_onset(&pcm, &half).expect("measured");
    assert!(half_way >= danced::legs::plan::HALF_WAY_PULSE, "{half_way}");
    let legs = humanoid_legs(&half, Some(half_way), 40.0);
    for &(t, _, _) in &legs {
        assert!(
            song.iter().any(|b| (b - t).abs() < 1e-9),
            "a touchdown at {t} s, not on a beat of the song"
        );
    }
    let (first, last) = (legs[0].0, legs[legs.len() - 1].0);
    for col in 0..2 {
        let downs: Vec<f64> = legs
            .iter()
            .filter(|&&(_, c, stepped)| c == col && stepped)
            .map(|&(t, _, _)| t)
            .collect();
        for (i, &a) in song.iter().enumerate() {
            let Some(&z) = song.get(i + 7) else { break };
            if a < first || z > last {
                continue;
            }
            assert!(
                downs.iter().any(|&t| t > a && t <= z),
                "foot {col}: no touchdown in the 7 beats from {a} s"
            );
        }
    }
}

#[test]
fn the_watched_trajectory_is_what_the_whole_trajectory_sends_the_watched_joints() {
    let r = load("humanoid");
    let g = arms_down_then_forward();
    let c = dance(&g, &[0, 1, 0]);
    let legs = Some(LegsMode::Stance);
    let opts = RetargetOptions {
        legs,
        ..RetargetOptions::default()
    };
    let full = retarget::trajectory_with(&r, &g, &c, &opts, 100.0);
    let (angles, joints) = retarget::watched_trajectory(&r, &g, &c, legs, 100.0);
    let watched = retarget::watched_joints(&r, legs);
    assert_eq!(joints, watched.len());
    assert_eq!(angles.len(), full.len() * joints);
    let mut worst: f64 = 0.0;
    for k in 0..full.len() {
        for (c, &j) in watched.iter().enumerate() {
            worst = worst.max((angles[k * joints + c] - full.frame(k)[j]).abs());
        }
    }
    assert!(worst < 1e-9, "largest difference {worst} rad");
    assert!(
        full.stats.speed_limited.iter().any(|&n| n > 0),
        "the dance should reach the speed limits"
    );
}
