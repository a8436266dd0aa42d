//! The command-line surface of `danced` (see the README): one module per subcommand, each with its
//! validated `Args` and a `run` that returns an error for `main` to print as one line.

pub mod analyze;
pub mod beats;
pub mod calibrate;
pub mod dance_args;
pub mod doctor;
pub mod export;
pub mod main_job;
pub mod plan;
pub mod scan;
pub mod serve;
pub mod setup;
mod values;
