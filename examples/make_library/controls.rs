//! The authoring controls of a pose: a fixed set of named scalars (degrees or centimetres) that the
//! keyframes set and the interpolation blends, with their allowed ranges and left/right mirroring.

/// How a control changes under a left/right mirror.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mirror {
    /// Swapped with the control of the same name on the other side (`l_*` <-> `r_*`).
    Swap,
    /// Negated (a lateral offset, a roll or a yaw).
    Negate,
    /// Unchanged (forward/backward or up/down).
    Keep,
}

/// One control: its name in the keyframe files, allowed range, unit and mirroring.
#[derive(Clone, Copy, Debug)]
pub struct Control {
    pub name: &'static str,
    pub min: f64,
    pub max: f64,
    pub unit: &'static str,
    pub mirror: Mirror,
    pub doc: &'static str,
}

macro_rules! controls {
    ($($id:ident = $name:literal, $min:expr, $max:expr, $unit:literal, $mirror:ident, $doc:literal;)*) => {
        /// Index of every control in [`Pose::0`].
        #[allow(non_camel_case_types, clippy::upper_case_acronyms)]
        #[derive(Clone, Copy, Debug, PartialEq, Eq)]
        pub enum C { $($id),* }
        /// Every control, in index order.
        pub const CONTROLS: &[Control] = &[
            $(Control { name: $name, min: $min, max: $max, unit: $unit, mirror: Mirror::$mirror, doc: $doc }),*
        ];
    };
}

controls! {
    Turn = "turn", f64::NEG_INFINITY, f64::INFINITY, "deg", Negate,
        "heading of the whole body, + turns to the dancer's left (seen from above: counter-clockwise); relative to the heading where the section starts, accumulates over repeats; not part of a pose";
    Sway = "sway", -10.0, 10.0, "cm", Negate, "hips moved to the dancer's left (+) or right (-) over the feet";
    Shift = "shift", -8.0, 8.0, "cm", Keep, "hips moved forward (+) or back (-) over the feet";
    Bounce = "bounce", 0.0, 14.0, "cm", Keep, "hips lowered by bending the knees (feet stay planted)";
    HipRoll = "hip_roll", -12.0, 12.0, "deg", Negate, "pelvis tilt, + raises the left hip";
    HipYaw = "hip_yaw", -35.0, 35.0, "deg", Negate, "pelvis turned to the left (+) against the feet";
    Lean = "lean", -15.0, 30.0, "deg", Keep, "torso bent forward (+) or back (-), split over Spine and Spine1";
    Side = "side", -20.0, 20.0, "deg", Negate, "torso bent towards the left (+) or right (-)";
    Twist = "twist", -40.0, 40.0, "deg", Negate, "chest turned to the left (+) against the hips";
    Nod = "nod", -25.0, 35.0, "deg", Keep, "head down (+) or up (-), split over Neck and Head";
    Tilt = "tilt", -25.0, 25.0, "deg", Negate, "head tilted towards the left shoulder (+)";
    Look = "look", -60.0, 60.0, "deg", Negate, "head turned to the left (+)";
    LRaise = "l_raise", 0.0, 180.0, "deg", Swap, "upper arm elevation in the chest frame: 0 hangs down, 90 horizontal, 180 straight up";
    LFwd = "l_fwd", -30.0, 120.0, "deg", Swap, "upper arm azimuth: 0 out to the side, 90 forward, 120 across the chest, negative slightly behind";
    LRoll = "l_roll", -30.0, 120.0, "deg", Swap, "upper arm rotation about itself: 0 folds the forearm forward, 90 folds it up (arm horizontal) or outward (arm down)";
    LElbow = "l_elbow", 0.0, 150.0, "deg", Swap, "elbow bend, 0 straight";
    LWrist = "l_wrist", -60.0, 60.0, "deg", Swap, "hand bent in the elbow's plane";
    LShrug = "l_shrug", 0.0, 25.0, "deg", Swap, "shoulder (collar) raised";
    RRaise = "r_raise", 0.0, 180.0, "deg", Swap, "as l_raise, right arm";
    RFwd = "r_fwd", -30.0, 120.0, "deg", Swap, "as l_fwd, right arm";
    RRoll = "r_roll", -30.0, 120.0, "deg", Swap, "as l_roll, right arm";
    RElbow = "r_elbow", 0.0, 150.0, "deg", Swap, "as l_elbow, right arm";
    RWrist = "r_wrist", -60.0, 60.0, "deg", Swap, "as l_wrist, right hand";
    RShrug = "r_shrug", 0.0, 25.0, "deg", Swap, "as l_shrug, right shoulder";
    LFootX = "l_foot_x", -4.0, 25.0, "cm", Swap, "left foot moved outward (+, to the left) from its place";
    LFootZ = "l_foot_z", -20.0, 25.0, "cm", Swap, "left foot moved forward (+) or back (-)";
    LLift = "l_lift", 0.0, 15.0, "cm", Swap, "left foot lifted off the floor";
    LToeOut = "l_toe_out", -10.0, 30.0, "deg", Swap, "left foot turned toe-out (+)";
    RFootX = "r_foot_x", -4.0, 25.0, "cm", Swap, "as l_foot_x, right foot (+ is to the right)";
    RFootZ = "r_foot_z", -20.0, 25.0, "cm", Swap, "as l_foot_z, right foot";
    RLift = "r_lift", 0.0, 15.0, "cm", Swap, "as l_lift, right foot";
    RToeOut = "r_toe_out", -10.0, 30.0, "deg", Swap, "as l_toe_out, right foot";
}

/// Number of controls.
pub const N: usize = CONTROLS.len();

/// The value of every control at one instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose(pub [f64; N]);

impl Default for Pose {
    fn default() -> Self {
        Pose([0.0; N])
    }
}

impl Pose {
    pub fn get(&self, c: C) -> f64 {
        self.0[c as usize]
    }
}

/// Index of a control by name.
pub fn index_of(name: &str) -> Option<usize> {
    CONTROLS.iter().position(|c| c.name == name)
}

/// The control a value moves to under a left/right mirror, and the sign it takes.
pub fn mirrored(i: usize) -> (usize, f64) {
    let c = &CONTROLS[i];
    match c.mirror {
        Mirror::Keep => (i, 1.0),
        Mirror::Negate => (i, -1.0),
        Mirror::Swap => {
            let other = if let Some(rest) = c.name.strip_prefix("l_") {
                format!("r_{rest}")
            } else {
                format!("l_{}", &c.name[2..])
            };
            (
                index_of(&other).expect("every l_ control has an r_ twin"),
                1.0,
            )
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mirroring_twice_is_the_identity() {
        for (i, c) in CONTROLS.iter().enumerate() {
            let (j, s) = mirrored(i);
            let (k, t) = mirrored(j);
            assert_eq!((k, s * t), (i, 1.0), "{}", c.name);
        }
    }

    #[test]
    fn enum_order_matches_the_table() {
        assert_eq!(CONTROLS[C::LRaise as usize].name, "l_raise");
        assert_eq!(CONTROLS[C::RToeOut as usize].name, "r_toe_out");
        assert_eq!(CONTROLS[C::Turn as usize].name, "turn");
    }
}
