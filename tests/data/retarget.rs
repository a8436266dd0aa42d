//! Data-suite tests for `danced::retarget`: golden poses built on both real rigs of
//! `../shared/data/motion/` (their hierarchies, joint rotations set here), and the bounds a dance must keep
//! over the CMU salsa library and the default library planned on real songs, for both robots.

use super::shared;
use danced::beats::{Beat, BeatTrack};
use danced::mocap::{
    self, bvh::Bvh, fk, AnalyzeOptions, BodyPart as P, BodyPose, MotionGraph, SkeletonProfile,
};
use danced::retarget::{self, RetargetOptions, Retargeter, Trajectory};
use danced::robot::{self, Robot};
use danced::synth::{self, Algorithm, Choreography, Segment, SynthOptions};
use glam::{EulerRot, Quat, Vec3};
use std::f64::consts::FRAC_PI_2;
use std::path::PathBuf;

fn load_robot(name: &str) -> Robot {
    robot::load(format!("{}/robots/{name}.toml", env!("CARGO_MANIFEST_DIR"))).unwrap()
}

/// A rig whose joint rotations the test sets so that body-part bones point where it wants.
struct Rig {
    bvh: Bvh,
    profile: SkeletonProfile,
    values: Vec<f32>,
}

impl Rig {
    fn open(rel: &str) -> Rig {
        let bvh = mocap::read_bvh(&shared(rel)).unwrap();
        let profile = SkeletonProfile::detect(&bvh, &Default::default()).unwrap();
        let values = vec![0.0; bvh.frame(0).len()];
        Rig {
            bvh,
            profile,
            values,
        }
    }
    fn joint(&self, p: P) -> usize {
        self.profile.joints[p.index()]
    }
    fn world(&self) -> Vec<fk::JointWorld> {
        let mut w = Vec::new();
        fk::joint_transforms(&self.bvh, &self.values, &mut w);
        w
    }
    /// The body frame of the rest pose: (forward, left), world up is +Y.
    fn frame(&self) -> (Vec3, Vec3) {
        let w = self.world();
        let l = w[self.joint(P::LeftUpperArm)].pos - w[self.joint(P::RightUpperArm)].pos;
        let left = Vec3::new(l.x, 0.0, l.z).normalize();
        (left.cross(Vec3::Y), left)
    }
    /// Turns the joint of `part` so the bone to `child` points along `dir` (world).
    fn aim(&mut self, part: P, child: P, dir: Vec3) {
        let w = self.world();
        let j = self.joint(part);
        let cur = (w[self.joint(child)].pos - w[j].pos).normalize();
        let delta = Quat::from_rotation_arc(cur, dir.normalize());
        let parent = self.bvh.joints[j]
            .parent
            .map_or(Quat::IDENTITY, |p| w[p].rot);
        let local = (parent.inverse() * delta * w[j].rot).normalize();
        self.set_local(j, local);
        let after = self.world();
        let got = (after[self.joint(child)].pos - after[j].pos).normalize();
        assert!(
            got.angle_between(dir.normalize()) < 1e-3,
            "aim {part:?}: got {got}, want {dir}"
        );
    }
    /// Writes a local rotation into the joint's three rotation channels, in their file order.
    fn set_local(&mut self, j: usize, q: Quat) {
        let joint = &self.bvh.joints[j];
        let rot: Vec<(usize, char)> = joint
            .channels
            .iter()
            .enumerate()
            .filter(|(_, c)| c.is_rotation())
            .map(|(k, c)| {
                let a = c.axis();
                (
                    k,
                    if a.x != 0.0 {
                        'X'
                    } else if a.y != 0.0 {
                        'Y'
                    } else {
                        'Z'
                    },
                )
            })
            .collect();
        assert_eq!(
            rot.len(),
            3,
            "joint {} has three rotation channels",
            joint.name
        );
        let order: String = rot.iter().map(|r| r.1).collect();
        let er = match order.as_str() {
            "XYZ" => EulerRot::XYZ,
            "XZY" => EulerRot::XZY,
            "YXZ" => EulerRot::YXZ,
            "YZX" => EulerRot::YZX,
            "ZXY" => EulerRot::ZXY,
            "ZYX" => EulerRot::ZYX,
            o => panic!("rotation order {o}"),
        };
        let (a, b, c) = q.to_euler(er);
        let axis = |ch: char| match ch {
            'X' => Vec3::X,
            'Y' => Vec3::Y,
            _ => Vec3::Z,
        };
        // The FK composes channels in file order: check the decomposition before using it.
        let back = Quat::from_axis_angle(axis(rot[0].1), a)
            * Quat::from_axis_angle(axis(rot[1].1), b)
            * Quat::from_axis_angle(axis(rot[2].1), c);
        assert!(back.dot(q).abs() > 1.0 - 1e-5, "euler {order} of {q}");
        for ((k, _), v) in rot.iter().zip([a, b, c]) {
            self.values[joint.first_channel + k] = v.to_degrees();
        }
    }
    fn reset(&mut self) {
        self.values.iter_mut().for_each(|v| *v = 0.0);
    }
    /// Both arms: upper arms along `upper(side)`, forearms along `fore(side)` (side +1 left).
    fn arms(
        &mut self,
        upper: impl Fn(f32, Vec3, Vec3) -> Vec3,
        fore: impl Fn(f32, Vec3, Vec3) -> Vec3,
    ) -> BodyPose {
        self.reset();
        let (fwd, left) = self.frame();
        for (s, sh, el, ha) in [
            (1.0, P::LeftUpperArm, P::LeftForearm, P::LeftHand),
            (-1.0, P::RightUpperArm, P::RightForearm, P::RightHand),
        ] {
            self.aim(sh, el, upper(s, fwd, left));
            self.aim(el, ha, fore(s, fwd, left));
        }
        fk::pose_of_frame(&self.bvh, &self.profile, &self.values)
    }
}

fn map(robot: &Robot, pose: BodyPose) -> Vec<f64> {
    let g = MotionGraph {
        clips: vec![mocap::Clip {
            name: "still".into(),
            frame_time_s: 0.5,
            poses: vec![pose; 2],
        }],
        figures: vec![mocap::Figure {
            id: 0,
            clip: 0,
            start_frame: 0,
            end_frame: 1,
            moves: vec![],
            legs: Default::default(),
        }],
        next: vec![vec![]],
    };
    let c = Choreography {
        duration_s: 0.5,
        segments: vec![Segment::at_own_speed(0, 0.0, 0.5)],
    };
    Retargeter::new(robot, &g, &c, &RetargetOptions::default()).pose_at(0.25)
}

#[test]
fn golden_poses_agree_across_both_rigs() {
    let humanoid = load_robot("humanoid");
    let arm = load_robot("arm");
    let mut rigs = [
        Rig::open("motion/cmu-salsa/60_01_scaled.bvh"),
        Rig::open("motion/cmu-131/131_03.bvh"),
    ];
    let down = |_: f32, _: Vec3, _: Vec3| Vec3::NEG_Y;
    let out = |s: f32, _: Vec3, l: Vec3| l * s;
    let fwd = |_: f32, f: Vec3, _: Vec3| f;
    type Dir = fn(f32, Vec3, Vec3) -> Vec3;
    type GoldenPose<'a> = (&'a str, Dir, Dir, &'a [(&'a str, f64)]);
    let poses: [GoldenPose; 4] = [
        (
            "T-pose",
            out,
            out,
            &[
                ("l_sho_pitch", 0.0),
                ("l_sho_roll", 0.0),
                ("r_sho_roll", 0.0),
                ("l_el", 0.0),
                ("r_el", 0.0),
            ],
        ),
        (
            "arms down",
            down,
            down,
            &[
                ("l_sho_pitch", 0.0),
                ("l_sho_roll", 1.3),
                ("r_sho_roll", -1.3),
                ("l_el", 0.0),
            ],
        ),
        (
            "arms forward",
            fwd,
            fwd,
            &[
                ("l_sho_pitch", -FRAC_PI_2),
                ("r_sho_pitch", FRAC_PI_2),
                ("l_sho_roll", 1.3),
            ],
        ),
        (
            "elbows bent 90",
            down,
            fwd,
            &[
                ("l_sho_roll", 1.3),
                ("l_el", FRAC_PI_2),
                ("r_el", -FRAC_PI_2),
            ],
        ),
    ];
    let tol = 10f64.to_radians();
    for (name, upper, fore, expect) in poses {
        let mapped: Vec<(Vec<f64>, Vec<f64>)> = rigs
            .iter_mut()
            .map(|r| {
                let pose = r.arms(upper, fore);
                (map(&humanoid, pose), map(&arm, pose))
            })
            .collect();
        for (j, joint) in humanoid
            .joints
            .iter()
            .enumerate()
            .filter(|(_, j)| j.name.contains("sho") || j.name.ends_with("_el"))
        {
            let (a, b) = (mapped[0].0[j], mapped[1].0[j]);
            // Pitch is undefined in the T-pose (the shoulder's gimbal point): skip it there.
            if name == "T-pose" && joint.name.contains("pitch") {
                continue;
            }
            assert!(
                (a - b).abs() < tol,
                "{name}: {} salsa {a:.3} vs cmu-131 {b:.3}",
                joint.name
            );
        }
        for (j, joint) in arm
            .joints
            .iter()
            .enumerate()
            .filter(|(_, j)| j.name == "shoulder_lift" || j.name == "elbow_flex")
        {
            let (a, b) = (mapped[0].1[j], mapped[1].1[j]);
            assert!(
                (a - b).abs() < tol,
                "{name}: arm {} salsa {a:.3} vs cmu-131 {b:.3}",
                joint.name
            );
        }
        for &(jn, want) in expect {
            let j = humanoid.joint_index(jn).unwrap();
            for (k, m) in mapped.iter().enumerate() {
                assert!(
                    (m.0[j] - want).abs() < tol,
                    "{name}: rig {k} {jn} = {:.3}, expected {want}",
                    m.0[j]
                );
            }
        }
    }
}

fn beats_track(rel: &str) -> BeatTrack {
    beats_at(&shared(rel))
}

/// The annotated beats of a `*.beats` file as a beat track (strength 1), ending one beat after the
/// last.
fn beats_at(path: &std::path::Path) -> BeatTrack {
    let text = std::fs::read_to_string(path).unwrap();
    let times = danced::beats::load_beats_file(&text).unwrap();
    let period = (times[times.len() - 1] - times[0]) / (times.len() - 1) as f64;
    BeatTrack {
        duration_s: times[times.len() - 1] + period,
        tempo_bpm: 60.0 / period,
        half_way_onset: None,
        beats: times.iter().map(|&t| Beat { t, strength: 1.0 }).collect(),
    }
}

fn library(dir: PathBuf, fps: Option<f64>) -> MotionGraph {
    // (a directory: its `library.toml` is read too)
    mocap::load_library(
        &[dir],
        &AnalyzeOptions {
            fps,
            ..Default::default()
        },
    )
    .unwrap()
}

/// Checks a trajectory against the bounds a dance must keep and returns the worst arm-joint clamped share.
fn check(robot: &Robot, traj: &Trajectory, what: &str) -> f64 {
    let mut over = 0;
    let mut fast = 0;
    for (k, f) in traj.frames().enumerate() {
        for (j, joint) in robot.joints.iter().enumerate() {
            if !(f[j] >= joint.min_rad && f[j] <= joint.max_rad) {
                over += 1;
            }
            if k > 0
                && (f[j] - traj.frame(k - 1)[j]).abs()
                    > joint.max_speed_rad_s / traj.tick_hz + 1e-12
            {
                fast += 1;
            }
        }
    }
    assert_eq!(
        (over, fast),
        (0, 0),
        "{what}: frames out of limits, steps over speed"
    );
    let s = &traj.stats;
    let mut worst: f64 = 0.0;
    for (j, joint) in robot.joints.iter().enumerate() {
        let is_arm =
            robot.joints.len() <= 6 || joint.name.contains("sho") || joint.name.ends_with("_el");
        eprintln!(
            "{what:40} {:14} clamped {:5.1}%  speed-limited {:5.1}%",
            joint.name,
            100.0 * s.clamped_share(j),
            100.0 * s.speed_limited_share(j)
        );
        if is_arm {
            worst = worst.max(s.clamped_share(j));
        }
    }
    worst
}

fn bounds_on(graph: &MotionGraph, lib: &str, song: &str, track: &BeatTrack) {
    let plan = synth::plan(track, graph, &SynthOptions::default(), Algorithm::Greedy, 1).unwrap();
    for name in ["humanoid", "arm"] {
        let robot = load_robot(name);
        let opts = RetargetOptions {
            beats: track.times(),
            ..Default::default()
        };
        let traj = retarget::trajectory_with(&robot, graph, &plan, &opts, robot.tick_hz);
        let worst = check(&robot, &traj, &format!("{lib} on {song}, {name}"));
        assert!(
            worst < 0.10,
            "{lib} on {song}, {name}: an arm joint is clamped on {:.1}% of frames",
            100.0 * worst
        );
    }
}

#[test]
fn salsa_library_on_d_ddtbl2_keeps_the_bounds() {
    let graph = library(shared("motion/cmu-salsa"), Some(60.0));
    bounds_on(
        &graph,
        "cmu-salsa",
        "D_DDTBL2",
        &beats_track("music/freedoom/D_DDTBL2.beats"),
    );
}

fn repo_dir(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(rel)
}

#[test]
fn salsa_library_on_the_demo_song_keeps_the_bounds() {
    let graph = library(shared("motion/cmu-salsa"), Some(60.0));
    bounds_on(
        &graph,
        "cmu-salsa",
        "demo",
        &beats_at(&repo_dir("config/songs/demo.beats")),
    );
}

#[test]
fn default_library_on_the_demo_song_keeps_the_bounds() {
    let graph = library(repo_dir("config/library"), None);
    bounds_on(
        &graph,
        "default",
        "demo",
        &beats_at(&repo_dir("config/songs/demo.beats")),
    );
}

#[test]
fn default_library_on_d_ddtbl2_keeps_the_bounds() {
    // The clips one by one (their own frame times): the library's `library.toml` is read by the
    // motion analysis only for a directory.
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("config/library");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "bvh"))
        .collect();
    files.sort();
    let graph = mocap::load_library(&files, &AnalyzeOptions::default()).unwrap();
    bounds_on(
        &graph,
        "default",
        "D_DDTBL2",
        &beats_track("music/freedoom/D_DDTBL2.beats"),
    );
}
