//! `struct-proc`: the bundled structure solvers as a co-simulation participant. Started by
//! `coupler run` with `--prefix P`; `--model` picks the model.

use clap::Parser;
use protocol::sdk::{main_exit_code, run_participant, usage_error, ParticipantOptions};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "struct-proc",
    version,
    about = "Structure solvers for the co-simulation: membrane FEM (default), rigid, mass-spring (started by `coupler run`)"
)]
struct Cli {
    /// Structure model: membrane, rigid or mass-spring.
    #[arg(long, default_value = "membrane")]
    model: String,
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
    let model = match membrane::models::by_name(&cli.model) {
        Ok(m) => m,
        Err(e) => return usage_error(&format!("--model: {e}")),
    };
    main_exit_code(run_participant(model, &options))
}
