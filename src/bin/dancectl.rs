//! `dancectl`: tells a running `danced serve` what to do over its local socket (owner: issue 8).

use std::process::ExitCode;

const USAGE: &str = "usage: dancectl [--socket PATH] play ROUTINE | stop | estop | status | list | watch";

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.iter().any(|a| a == "--help" || a == "-h") {
        println!("{USAGE}");
        return ExitCode::SUCCESS;
    }
    eprintln!("dancectl: the control socket is not built yet\n{USAGE}");
    ExitCode::FAILURE
}
