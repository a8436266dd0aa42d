//! The legs of a dancing humanoid: where its feet go, how its weight moves between them and the
//! joint angles that do it, planned offline for the whole song.
//!
//! - [`contacts`]: foot contacts and leg phases (stand, weight shift, step, turn, squat) of a capture.
//! - [`gate`]: which leg mode each figure of a library gets on a robot (a gate file the simulator
//!   builds).
//! - [`ik`]: closed-form inverse kinematics of a 6-joint leg (the OP3's).
//! - [`zmp`]: ZMP preview control on the cart-table model (the CoM path for a ZMP reference).
//! - [`plan`]: the legs of a whole song: weight shifts and steps on the beat, balanced offline.
//! - [`steps`]: where the robot puts its feet down, from where the dancer's stand.

pub mod contacts;
pub mod gate;
pub mod ik;
pub mod plan;
pub mod steps;
pub mod zmp;

/// Changes whenever the legs' plan for the same inputs changes (part of cached trajectories' keys).
pub const VERSION: &str = "dance-legs-3";
