//! A minimal coupler process for the test "the coupler dies, the participant notices": creates
//! the structure services, starts the participant, runs the handshake, the setup and a few
//! steps, prints `ready <participant pid> <prefix>` and then idles until it is killed.
//!
//! With `--external` it starts no participant: it prints `prefix <P>` first and waits for a
//! participant started by someone else (so that the participant's parent is not the coupler).
//!
//! ```text
//! scripted_coupler (--participant EXE | --external) [--steps N] [-- participant args…]
//! ```

use fsi_tests::echo::ScriptSetup;
use protocol::naming::RunPrefix;
use protocol::participant::{StateReport, StepInput};
use protocol::transport::CouplerLink;
use protocol::Role;
use std::io::Write;
use std::process::{Command, ExitCode, Stdio};
use std::time::Duration;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut exe = None;
    let mut steps = 3u64;
    let mut extra = Vec::new();
    let mut external = false;
    let mut i = 0;
    while i < args.len() {
        match args[i].as_str() {
            "--participant" => {
                exe = args.get(i + 1).cloned();
                i += 2;
            }
            "--steps" => {
                steps = args.get(i + 1).and_then(|s| s.parse().ok()).unwrap_or(3);
                i += 2;
            }
            "--external" => {
                external = true;
                i += 1;
            }
            "--" => {
                extra = args[i + 1..].to_vec();
                break;
            }
            other => {
                eprintln!("scripted_coupler: unknown argument '{other}'");
                return ExitCode::from(2);
            }
        }
    }
    if exe.is_none() && !external {
        eprintln!("scripted_coupler: --participant EXE or --external is required");
        return ExitCode::from(2);
    }
    let prefix = RunPrefix::unique();
    let result = (|| -> Result<u32, String> {
        let mut link =
            CouplerLink::create(&prefix, Role::Structure, 11).map_err(|e| e.to_string())?;
        let mut child = match &exe {
            Some(exe) if !external => Some(
                Command::new(exe)
                    .arg("--prefix")
                    .arg(prefix.as_str())
                    .args(&extra)
                    .stdin(Stdio::null())
                    .stdout(Stdio::null())
                    .spawn()
                    .map_err(|e| format!("cannot start {exe}: {e}"))?,
            ),
            _ => {
                println!("prefix {prefix}");
                let _ = std::io::stdout().flush();
                None
            }
        };
        let pid = child.as_ref().map_or(0, |c| c.id());
        let mut alive = || match child.as_mut().map(|c| c.try_wait()) {
            Some(Ok(Some(s))) => Err(format!("exited ({s})")),
            _ => Ok(()),
        };
        let t = Duration::from_secs(20);
        link.wait_hello(t, &mut alive).map_err(|e| e.to_string())?;
        let payload = protocol::codec::encode(&ScriptSetup {
            points: 10,
            dt: 0.5,
        })
        .unwrap();
        link.setup(payload, None, t, &mut alive)
            .map_err(|e| e.to_string())?;
        let mut state = StateReport::default();
        link.recv_state(0, t, &mut alive, &mut state)
            .map_err(|e| e.to_string())?;
        for s in 0..steps {
            let input = StepInput {
                step: s,
                dt: 0.5,
                ..Default::default()
            };
            link.send_step(&input).map_err(|e| e.to_string())?;
            link.recv_state(s + 1, t, &mut alive, &mut state)
                .map_err(|e| e.to_string())?;
        }
        println!("ready {pid} {prefix}");
        let _ = std::io::stdout().flush();
        // Idle with the link open until killed.
        loop {
            std::thread::sleep(Duration::from_secs(3600));
        }
    })();
    match result {
        Ok(_) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("scripted_coupler: {e}");
            ExitCode::from(1)
        }
    }
}
