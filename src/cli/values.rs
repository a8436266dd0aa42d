//! How the library's enums are spelled on the command line: [`clap::ValueEnum`] for each, here in
//! the command line's module so that the library types carry no clap derive. The names are the
//! ones the types serialize to and print (`Method::name`, …); the help lines are the variants' docs.

use crate::beats::Method;
use crate::clock::ClockKind;
use crate::scheduler::EStopAction;
use crate::setup::calibrate::Pose;
use clap::builder::PossibleValue;
use clap::ValueEnum;

/// `impl ValueEnum for TYPE`, one `Variant => "name": "help"` per variant.
macro_rules! value_enum {
    ($ty:ty { $($variant:ident => $name:literal : $help:literal),+ $(,)? }) => {
        impl ValueEnum for $ty {
            fn value_variants<'a>() -> &'a [Self] {
                &[$(<$ty>::$variant),+]
            }
            fn to_possible_value(&self) -> Option<PossibleValue> {
                Some(match self {
                    $(<$ty>::$variant => PossibleValue::new($name).help($help)),+
                })
            }
        }
    };
}

value_enum!(Method {
    Paper => "paper": "The seed paper's Find-Beats (the baseline)",
    Default => "default": "The default tracker: onsets, tempo path, dynamic programming",
});

value_enum!(ClockKind {
    Audio => "audio": "The sound device's playback position (falls back to wall when there is no working device)",
    Wall => "wall": "Monotonic time",
    Lockstep => "lockstep": "One tick per completed write-then-read cycle (the simulator)",
});

value_enum!(EStopAction {
    Hold => "hold": "Send nothing more: every servo holds its last goal, torque on",
    TorqueOff => "torque-off": "Torque off on every bus",
});

value_enum!(Pose {
    Rest => "rest": "Every joint at its `rest_rad`",
    Zero => "zero": "Every joint at 0 rad",
});

#[cfg(test)]
mod tests {
    use super::*;

    /// The command line's names are the names the types serialize to.
    fn names_match_serde<T: ValueEnum + serde::Serialize>() {
        for v in T::value_variants() {
            let name = v.to_possible_value().unwrap().get_name().to_string();
            assert_eq!(serde_json::to_string(v).unwrap(), format!("\"{name}\""));
            assert!(T::from_str(&name, false).is_ok());
        }
    }

    #[test]
    fn every_name_is_the_serialized_name() {
        names_match_serde::<Method>();
        names_match_serde::<ClockKind>();
        names_match_serde::<EStopAction>();
        names_match_serde::<Pose>();
    }
}
