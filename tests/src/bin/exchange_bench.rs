//! Cost of the per-step exchange through iceoryx2 against in-process copying.
//!
//! For each case, the coupler side (this process) drives a `scripted_participant` (fluid role,
//! echo model) through `--iters` steps: send the step input (`forces` sparse forces with ids),
//! receive the state (`points` positions, velocities and ids). Reported per step, as medians:
//! - `round trip`: send_step + recv_state as the coupler sees it;
//! - `compute`: the participant's own advance + report time (from the state header);
//! - `exchange` = round trip − compute: what the transport adds;
//! - `coupler CPU`: CPU time of the coupler's thread in send_step + recv_state (its copies and
//!   syscalls; not the time it waits for a CPU or for the participant; the participant's
//!   transport work mirrors it);
//! - `in-process copy`: copying the same step input and state once each inside one process
//!   (what the in-process mode does instead of the exchange).
//!
//! ```text
//! cargo build --release -p fsi-tests --bins && target/release/exchange_bench [--iters N]
//! ```

use fsi_tests::echo::{initial_position, test_force, ScriptSetup};
use protocol::naming::RunPrefix;
use protocol::participant::{StateReport, StepInput};
use protocol::transport::{cleanup_prefix, CouplerLink};
use protocol::Role;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Copies into reused buffers (what a transport-free exchange costs at least).
fn copy_input(src: &StepInput, dst: &mut StepInput) {
    dst.clear();
    dst.step = src.step;
    dst.forces.extend_from_slice(&src.forces);
    dst.force_ids.extend_from_slice(&src.force_ids);
    dst.mesh_positions.extend_from_slice(&src.mesh_positions);
}

fn copy_report(src: &StateReport, dst: &mut StateReport) {
    dst.clear();
    dst.step = src.step;
    dst.positions.extend_from_slice(&src.positions);
    dst.velocities.extend_from_slice(&src.velocities);
    dst.ids.extend_from_slice(&src.ids);
}

/// CPU time of the calling thread [s] (excludes time spent waiting for a CPU or the peer).
fn thread_cpu() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes into the timespec we own.
    unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

struct Case {
    name: &'static str,
    points: usize,
    forces: usize,
    /// Busy time of the participant per step [ms] (0: the echo model only).
    compute_ms: f64,
}

fn run_case(exe: &std::path::Path, case: &Case, iters: usize) -> Result<(), String> {
    let prefix = RunPrefix::unique();
    let result = (|| {
        let mut link = CouplerLink::create(&prefix, Role::Fluid, 3).map_err(|e| e.to_string())?;
        let mut child = Command::new(exe)
            .args(["--prefix", prefix.as_str(), "--role", "fluid"])
            .args(["--compute-ms", &case.compute_ms.to_string()])
            .stdin(Stdio::null())
            .spawn()
            .map_err(|e| format!("cannot start {}: {e}", exe.display()))?;
        let mut alive = || match child.try_wait() {
            Ok(Some(s)) => Err(format!("exited ({s})")),
            _ => Ok(()),
        };
        let t = Duration::from_secs(30);
        link.wait_hello(t, &mut alive).map_err(|e| e.to_string())?;
        let setup = ScriptSetup {
            points: case.points as u64,
            dt: 1e-3,
        };
        link.setup(
            protocol::codec::encode(&setup).unwrap(),
            None,
            t,
            &mut alive,
        )
        .map_err(|e| e.to_string())?;
        let mut state = StateReport::default();
        link.recv_state(0, t, &mut alive, &mut state)
            .map_err(|e| e.to_string())?;
        let stride = (case.points / case.forces.max(1)).max(1);
        let mut input = StepInput {
            dt: 1e-3,
            force_ids: (0..case.forces).map(|k| (k * stride) as u32).collect(),
            forces: (0..case.forces).map(|k| test_force(k, 0)).collect(),
            ..Default::default()
        };
        let (mut rt, mut compute, mut cpu) = (Vec::new(), Vec::new(), Vec::new());
        for s in 0..(iters as u64 + 20) {
            input.step = s;
            let t0 = Instant::now();
            let c0 = thread_cpu();
            link.send_step(&input).map_err(|e| e.to_string())?;
            link.recv_state(s + 1, t, &mut alive, &mut state)
                .map_err(|e| e.to_string())?;
            if s >= 20 {
                rt.push(t0.elapsed().as_secs_f64());
                cpu.push(thread_cpu() - c0);
                compute.push(state.compute_seconds);
            }
        }
        link.shutdown(t, &mut alive).map_err(|e| e.to_string())?;
        let _ = child.wait();

        // In-process: the same data copied once each way.
        let report = StateReport {
            positions: (0..case.points).map(initial_position).collect(),
            velocities: (0..case.points).map(initial_position).collect(),
            ids: (0..case.points as u32).collect(),
            ..Default::default()
        };
        let mut input_copy = StepInput::default();
        let mut report_copy = StateReport::default();
        let mut copy = Vec::new();
        for _ in 0..iters {
            let t0 = Instant::now();
            copy_input(&input, &mut input_copy);
            copy_report(&report, &mut report_copy);
            std::hint::black_box((&input_copy, &report_copy));
            copy.push(t0.elapsed().as_secs_f64());
        }
        let (rt, compute, copy) = (median(&mut rt), median(&mut compute), median(&mut copy));
        let cpu = median(&mut cpu);
        let exchange = rt - compute;
        println!(
            "{:<22} points {:>8} forces {:>8}: round trip {:>9.1} µs, compute {:>9.1} µs, \
             exchange {:>9.1} µs (coupler CPU {:>7.1} µs), in-process copy {:>8.1} µs",
            case.name,
            case.points,
            case.forces,
            rt * 1e6,
            compute * 1e6,
            exchange * 1e6,
            cpu * 1e6,
            copy * 1e6
        );
        Ok(())
    })();
    let _ = cleanup_prefix(&prefix);
    result
}

fn main() {
    let mut iters = 300usize;
    let args: Vec<String> = std::env::args().collect();
    if let Some(i) = args.iter().position(|a| a == "--iters") {
        iters = args
            .get(i + 1)
            .and_then(|v| v.parse().ok())
            .unwrap_or(iters);
    }
    let exe = std::env::current_exe()
        .expect("own path")
        .with_file_name("scripted_participant");
    let case = |name, points, forces, compute_ms| Case {
        name,
        points,
        forces,
        compute_ms,
    };
    let cases = [
        case("paper scene (1728)", 1728, 200, 0.0),
        case("paper scene, 1 ms step", 1728, 200, 1.0),
        case("1e3 all forces", 1_000, 1_000, 0.0),
        case("1e5 all forces", 100_000, 100_000, 0.0),
        case("1e5 sparse forces", 100_000, 5_000, 0.0),
        case("1e5 sparse, 50 ms step", 100_000, 5_000, 50.0),
    ];
    let only = args
        .iter()
        .position(|a| a == "--only")
        .and_then(|i| args.get(i + 1).cloned());
    for case in cases
        .iter()
        .filter(|c| only.as_ref().is_none_or(|o| c.name.contains(o.as_str())))
    {
        let n = if case.points >= 100_000 {
            iters / 3
        } else {
            iters
        };
        if let Err(e) = run_case(&exe, case, n.max(10)) {
            eprintln!("exchange_bench: {}: {e}", case.name);
            std::process::exit(1);
        }
    }
}
