//! `fluid-proc`: the SPH gas solver as a co-simulation participant. Started by `coupler run`
//! with `--prefix P`; speaks the exchange protocol through the SDK of the `protocol` crate.

use clap::Parser;
use protocol::sdk::{main_exit_code, run_participant, usage_error, ParticipantOptions};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "fluid-proc",
    version,
    about = "Compressible SPH gas solver (co-simulation participant; started by `coupler run`)"
)]
struct Cli {
    /// Service prefix of the run (given by the coupler).
    #[arg(long)]
    prefix: String,
    /// Give up when the coupler sends nothing for this long.
    #[arg(long, default_value_t = 120.0)]
    idle_timeout_seconds: f64,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let options = match ParticipantOptions::new(&cli.prefix, cli.idle_timeout_seconds) {
        Ok(o) => o,
        Err(e) => return usage_error(&e),
    };
    main_exit_code(run_participant(fluid::FluidParticipant::new(), &options))
}
