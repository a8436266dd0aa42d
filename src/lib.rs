//! `danced` makes a servo robot dance to any song.
//!
//! The pipeline (see `DESIGN.md` in the shared folder and the README): decode a song
//! ([`audio`]), find its beats ([`beats`]), analyse a motion-capture library into a transition graph
//! of dance figures ([`mocap`]), synthesise a choreography that puts the dance moves on the beats
//! ([`synth`]), map it onto a robot's servos within their limits ([`robot`], [`retarget`]) and stream
//! it to the servo buses ([`protocol`], [`bus`]) on the song's clock ([`clock`], [`scheduler`]),
//! under operators' orders over a local socket ([`control`]).
//!
//! Everything up to [`retarget`] is pure: data in, data out, deterministic for a given seed.

pub mod audio;
pub mod beats;
pub mod bus;
pub mod cache;
pub mod cli;
pub mod clock;
pub mod control;
pub mod dance;
pub mod legs;
pub mod mocap;
pub mod protocol;
pub mod retarget;
pub mod robot;
pub mod scheduler;
pub mod setup;
pub mod songgen;
pub mod synth;
