//! Robot descriptions: the shipped robots load with the OP3 / SO-101 layout, and every kind of
//! mistake in a robot file gives one clear error naming the file, the line and the key.

use danced::robot::{self, Channel, LegsMode, Protocol, RobotError, Side};
use std::path::PathBuf;

fn repo(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(rel)
}

fn fixture(name: &str) -> (RobotError, String) {
    let path = repo(&format!("tests/fixtures/robots/{name}"));
    let err = robot::load(&path).expect_err(name);
    let msg = err.to_string();
    assert!(msg.contains(name), "the message names the file: {msg}");
    (err, msg)
}

#[test]
fn humanoid_is_an_op3_with_its_ids_and_zero_pose() {
    let r = robot::load(repo("robots/humanoid.toml")).unwrap();
    assert_eq!(r.buses.len(), 1);
    assert_eq!(r.buses[0].protocol, Protocol::Dynamixel2);
    let ids = [
        ("r_sho_pitch", 1),
        ("l_sho_pitch", 2),
        ("r_sho_roll", 3),
        ("l_sho_roll", 4),
        ("r_el", 5),
        ("l_el", 6),
        ("r_hip_yaw", 7),
        ("l_hip_yaw", 8),
        ("r_hip_roll", 9),
        ("l_hip_roll", 10),
        ("r_hip_pitch", 11),
        ("l_hip_pitch", 12),
        ("r_knee", 13),
        ("l_knee", 14),
        ("r_ank_pitch", 15),
        ("l_ank_pitch", 16),
        ("r_ank_roll", 17),
        ("l_ank_roll", 18),
        ("head_pan", 19),
        ("head_tilt", 20),
    ];
    assert_eq!(r.joints.len(), 20);
    for (j, (name, id)) in r.joints.iter().zip(ids) {
        assert_eq!((j.name.as_str(), j.id), (name, id));
        assert_eq!(j.model.name, "xm430-w350");
        assert_eq!(j.model.model_number, 1020);
        assert_eq!(j.bus, 0);
        // 4096 ticks per revolution, 2048 at zero, rising ticks in the reference axis' direction.
        assert_eq!(j.to_ticks(0.0), 2048);
        assert_eq!(j.to_ticks(std::f64::consts::FRAC_PI_2), 3072);
        assert!(j.min_rad < j.rest_rad || j.rest_rad == j.min_rad);
    }
    let rest = r.rest_pose();
    assert_eq!(rest[r.joint_index("l_sho_roll").unwrap()], 1.3);
    assert_eq!(rest[r.joint_index("r_sho_roll").unwrap()], -1.3);
    assert_eq!(r.mapping.legs.mode, LegsMode::Dance);
    assert!(
        !r.torque_off_at_end,
        "a humanoid keeps holding its pose after a dance"
    );
    // The stance (hips and ankles half the knee bend) is the rest pose of the legs.
    let k = r.mapping.legs.knee_bend_rad;
    assert_eq!(rest[r.joint_index("l_knee").unwrap()], k);
    assert_eq!(rest[r.joint_index("r_knee").unwrap()], -k);
    assert_eq!(rest[r.joint_index("l_hip_pitch").unwrap()], -k / 2.0);
    assert_eq!(rest[r.joint_index("l_ank_pitch").unwrap()], k / 2.0);
    // Mirror symmetry of the mapping: left and right read the same channel with opposite scales.
    let drive = |n: &str| r.mapping.drives[r.joint_index(n).unwrap()].terms[0];
    for (l, rr) in [
        ("l_sho_pitch", "r_sho_pitch"),
        ("l_sho_roll", "r_sho_roll"),
        ("l_el", "r_el"),
        ("l_knee", "r_knee"),
    ] {
        let (a, b) = (drive(l), drive(rr));
        assert_eq!(a.scale, -b.scale, "{l} / {rr}");
    }
    assert_eq!(drive("l_el").channel, Channel::Elbow(Side::Left));
}

#[test]
fn arm_is_an_so101_on_feetech_at_1_mbaud() {
    let r = robot::load(repo("robots/arm.toml")).unwrap();
    assert_eq!(r.buses[0].protocol, Protocol::FeetechSts);
    assert_eq!(r.buses[0].baud, 1_000_000);
    let names: Vec<_> = r.joints.iter().map(|j| (j.name.as_str(), j.id)).collect();
    assert_eq!(
        names,
        [
            ("shoulder_pan", 1),
            ("shoulder_lift", 2),
            ("elbow_flex", 3),
            ("wrist_flex", 4),
            ("wrist_roll", 5),
            ("gripper", 6)
        ]
    );
    for j in &r.joints {
        assert_eq!(
            (
                j.model.name.as_str(),
                j.model.model_number,
                j.model.ticks_per_rev
            ),
            ("sts3215", 777, 4096)
        );
        assert_eq!(j.to_ticks(0.0), 2048);
        assert!(
            !r.mapping.drives[r.joint_index(&j.name).unwrap()]
                .terms
                .is_empty(),
            "{} is driven",
            j.name
        );
    }
}

#[test]
fn good_fixture_reads_direction_and_zero_offset() {
    let r = robot::load(repo("tests/fixtures/robots/good.toml")).unwrap();
    let b = &r.joints[1];
    assert_eq!((b.direction, b.zero_offset_ticks), (-1, 10));
    assert_eq!(b.to_ticks(0.0), 2058);
    assert_eq!(b.to_ticks(std::f64::consts::FRAC_PI_2), 2058 - 1024);
    assert!((b.from_ticks(b.to_ticks(0.7)) - 0.7).abs() < 0.002);
    assert_eq!(r.mapping.soft_margin_rad, 0.05, "default soft margin");
}

#[test]
fn duplicate_id_names_both_joints() {
    let (e, m) = fixture("duplicate_id.toml");
    assert!(
        matches!(e, RobotError::DuplicateId { id: 3, ref other, ref key, line: 24, .. } if other == "a" && key == "joints[1].id"),
        "{m}"
    );
    assert!(m.contains("`body`"), "{m}");
}

#[test]
fn min_not_below_max() {
    let (e, m) = fixture("min_not_below_max.toml");
    assert!(
        matches!(e, RobotError::MinNotBelowMax { ref key, .. } if key == "joints[0].min_rad"),
        "{m}"
    );
    assert!(m.contains(":15:"), "line of min_rad: {m}");
}

#[test]
fn rest_outside_limits() {
    let (e, m) = fixture("rest_outside_limits.toml");
    assert!(
        matches!(e, RobotError::RestOutsideLimits { rest, .. } if rest == 1.5),
        "{m}"
    );
    assert!(m.contains("joints[0].rest_rad"), "{m}");
}

#[test]
fn unknown_bus() {
    let (e, m) = fixture("unknown_bus.toml");
    assert!(
        matches!(e, RobotError::UnknownBus { ref bus, .. } if bus == "legs"),
        "{m}"
    );
    assert!(
        m.contains("joints[0].bus") && m.contains("`body`"),
        "lists the known buses: {m}"
    );
}

#[test]
fn unknown_servo_model() {
    let (e, m) = fixture("unknown_servo_model.toml");
    assert!(
        matches!(e, RobotError::UnknownServoModel { ref model, .. } if model == "mx-28"),
        "{m}"
    );
    assert!(
        m.contains("xm430-w350") && m.contains("sts3215"),
        "lists the known models: {m}"
    );
}

#[test]
fn unknown_body_part() {
    let (e, m) = fixture("unknown_body_part.toml");
    assert!(
        matches!(e, RobotError::UnknownBodyPart { ref part, .. } if part == "left_elbow"),
        "{m}"
    );
    assert!(
        m.contains("joints[0].drive[0].part") && m.contains("left_forearm"),
        "{m}"
    );
}

#[test]
fn unknown_axis_lists_the_axes_of_the_part() {
    let (e, m) = fixture("unknown_axis.toml");
    assert!(
        matches!(e, RobotError::UnknownAxis { ref axis, .. } if axis == "roll"),
        "{m}"
    );
    assert!(m.contains("pan, tilt"), "{m}");
}

#[test]
fn id_out_of_the_protocols_range() {
    let (e, m) = fixture("id_out_of_range.toml");
    assert!(
        matches!(
            e,
            RobotError::IdOutOfRange {
                id: 253,
                max: 252,
                ..
            }
        ),
        "{m}"
    );
    let (e, m) = fixture("id_out_of_range_feetech.toml");
    assert!(
        matches!(
            e,
            RobotError::IdOutOfRange {
                id: 254,
                max: 253,
                protocol: "feetech-sts",
                ..
            }
        ),
        "{m}"
    );
}

#[test]
fn unknown_protocol() {
    let (e, m) = fixture("unknown_protocol.toml");
    assert!(
        matches!(e, RobotError::UnknownProtocol { ref protocol, .. } if protocol == "dynamixel1"),
        "{m}"
    );
    assert!(m.contains("buses[0].protocol"), "{m}");
}

#[test]
fn missing_field_names_the_key() {
    let (e, m) = fixture("missing_field.toml");
    assert!(matches!(e, RobotError::Syntax { .. }), "{m}");
    assert!(m.contains("max_rad"), "{m}");
}

#[test]
fn other_mistakes() {
    let (e, m) = fixture("duplicate_name.toml");
    assert!(
        matches!(e, RobotError::DuplicateName { ref name, .. } if name == "a"),
        "{m}"
    );
    let (e, m) = fixture("limit_beyond_servo.toml");
    assert!(
        matches!(e, RobotError::BadValue { ref key, .. } if key == "joints[0].min_rad"),
        "{m}"
    );
    let (e, m) = fixture("bad_direction.toml");
    assert!(
        matches!(e, RobotError::BadValue { ref key, .. } if key == "joints[0].direction"),
        "{m}"
    );
    let (e, m) = fixture("unknown_key.toml");
    assert!(
        matches!(e, RobotError::Syntax { .. }) && m.contains("max_speed"),
        "{m}"
    );
    let (e, m) = fixture("not_toml.toml");
    assert!(
        matches!(e, RobotError::Syntax { line, .. } if line >= 9),
        "{m}"
    );
    let (e, m) = fixture("no_joints.toml");
    assert!(matches!(e, RobotError::Empty { .. }), "{m}");
    let e = robot::load(repo("tests/fixtures/robots/absent.toml")).unwrap_err();
    assert!(matches!(e, RobotError::Io { .. }) && e.to_string().contains("absent.toml"));
}

#[test]
fn parse_str_names_the_given_file() {
    let text = std::fs::read_to_string(repo("tests/fixtures/robots/unknown_bus.toml")).unwrap();
    let e = robot::parse_str(&text, "inline.toml").unwrap_err();
    assert!(e.to_string().starts_with("inline.toml:"), "{e}");
}

mod never_panics {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(200))]

        /// Any edit of a real robot file gives a robot or an error naming the file, never a panic.
        #[test]
        fn parse_str_on_mutated_robot_files(cut in 0usize..6000, len in 0usize..40, junk in "[ -~\n]{0,20}") {
            let text = std::fs::read_to_string(repo("robots/humanoid.toml")).unwrap();
            let bytes = text.as_bytes();
            let a = cut.min(bytes.len());
            let b = (a + len).min(bytes.len());
            let mut edited = String::from_utf8_lossy(&bytes[..a]).into_owned();
            edited.push_str(&junk);
            edited.push_str(&String::from_utf8_lossy(&bytes[b..]));
            if let Err(e) = robot::parse_str(&edited, "edited.toml") {
                prop_assert!(e.to_string().starts_with("edited.toml"), "{}", e);
            }
        }
    }
}

#[test]
fn a_robots_moves_are_on_the_parts_its_joints_follow() {
    use danced::mocap::BodyPart as P;
    let h = robot::load(repo("robots/humanoid.toml")).unwrap();
    // the legs follow their own plan (weight shifts and steps), not the capture: the arms and the head dance
    let stance = [
        P::Head,
        P::LeftForearm,
        P::LeftHand,
        P::RightForearm,
        P::RightHand,
    ];
    assert_eq!(h.move_parts(), stance);
    let text = std::fs::read_to_string(repo("robots/humanoid.toml"))
        .unwrap()
        .replacen("mode = \"dance\"", "mode = \"mocap\"", 1);
    let m = robot::parse_str(&text, "humanoid-mocap.toml").unwrap();
    let parts = m.move_parts();
    for p in stance
        .into_iter()
        .chain([P::Pelvis, P::LeftShin, P::RightFoot])
    {
        assert!(parts.contains(&p), "{p:?} in {parts:?}");
    }
    let arm = robot::load(repo("robots/arm.toml")).unwrap();
    assert_eq!(
        arm.move_parts(),
        [P::Head, P::LeftHand, P::RightForearm, P::RightHand]
    );
}

#[test]
fn the_look_ahead_includes_the_servos_tracking_lag() {
    let h = robot::load(repo("robots/humanoid.toml")).unwrap();
    assert_eq!(
        h.tracking_lag_s,
        robot::default_tracking_lag_s("xm430-w350")
    );
    assert!(h.tracking_lag_s > 0.04, "an XM430 trails a moving goal");
    assert!(
        (h.latency_s - h.tracking_lag_s).abs() < 1e-12,
        "the file's audio latency is 0"
    );
    let text = std::fs::read_to_string(repo("robots/humanoid.toml")).unwrap();
    let own = text.replacen(
        "latency_s = 0.0 ",
        "latency_s = 0.01\ntracking_lag_s = 0.02 ",
        1,
    );
    let r = robot::parse_str(&own, "lag.toml").unwrap();
    assert!((r.tracking_lag_s - 0.02).abs() < 1e-12 && (r.latency_s - 0.03).abs() < 1e-12);
    let bad = text.replacen("latency_s = 0.0 ", "tracking_lag_s = -0.1 ", 1);
    let e = robot::parse_str(&bad, "lag.toml").unwrap_err().to_string();
    assert!(
        e.contains("lag.toml") && e.contains("tracking_lag_s"),
        "{e}"
    );
}
