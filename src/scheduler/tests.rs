use super::*;
use crate::retarget::TrajectoryError;

#[test]
fn frames_are_exact_at_ticks_and_linear_between() {
    let f = Trajectory::from_angles(10.0, 2, vec![0.0, 1.0, 0.5, 2.0, 1.0, 0.0]).unwrap();
    assert_eq!(f.len(), 3);
    assert!((f.duration_s() - 0.2).abs() < 1e-12);
    let mut out = [0.0; 2];
    f.pose_at(0.1, &mut out);
    assert_eq!(out, [0.5, 2.0]);
    f.pose_at(0.15, &mut out);
    assert!(
        (out[0] - 0.75).abs() < 1e-12 && (out[1] - 1.0).abs() < 1e-12,
        "{out:?}"
    );
    f.pose_at(-3.0, &mut out);
    assert_eq!(out, [0.0, 1.0]);
    f.pose_at(99.0, &mut out);
    assert_eq!(out, [1.0, 0.0]);
}

#[test]
fn bad_frames_are_refused_with_what_was_expected() {
    assert!(matches!(
        Trajectory::from_angles(100.0, 2, vec![]),
        Err(TrajectoryError::NoFrames)
    ));
    assert!(matches!(
        Trajectory::from_angles(100.0, 2, vec![0.0; 3]),
        Err(TrajectoryError::FrameSize { got: 3, .. })
    ));
    let e = Trajectory::from_angles(100.0, 2, vec![0.0, 0.0, f64::NAN, 0.0]).unwrap_err();
    assert!(
        matches!(
            e,
            TrajectoryError::NotFinite {
                index: 2,
                frame: 1,
                joint: 0,
                ..
            }
        ),
        "{e:?}"
    );
    assert!(e.to_string().contains("frame 1, joint 0"), "{e}");
    assert!(matches!(
        Trajectory::from_angles(0.0, 2, vec![0.0; 2]),
        Err(TrajectoryError::BadRate { .. })
    ));
}

#[test]
fn smooth_ramp_starts_and_ends_at_rest() {
    assert_eq!(smooth(0.0), 0.0);
    assert_eq!(smooth(1.0), 1.0);
    assert!((smooth(0.5) - 0.5).abs() < 1e-12);
    assert_eq!(smooth(-1.0), 0.0);
    assert_eq!(smooth(2.0), 1.0);
    // slope ~0 at the ends
    assert!(smooth(0.001) < 1e-5);
}
